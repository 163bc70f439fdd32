"""Throughput of SB3 training on the quarter car's vector env against the number of cars.

Usage::

    python benchmarks/bench_training.py [--n-envs 8 16 32 64 128 256] [--rollouts 2]
                                        [--sac-n-envs 4 16 64] [--sac-steps 6000]
                                        [--td3-n-envs 4] [--jax-seeds 1 10]
                                        [--jax-off-policy sac td3] [--jax-off-steps 20000]
                                        [--markdown table.md] [--json out.json]

For each ``n_envs`` it measures, with one torch thread:

- **PPO**: the ``ppo-state`` preset with the rollout size kept at the preset's
  (8 cars x 2048 steps = 16384 transitions, so ``n_steps = 16384 / n_envs``): the same
  gradient work per transition at every size, only the collection changes. It trains
  ``--rollouts`` rollouts and reports training steps per second.
- **SAC** (at ``--sac-n-envs``) and **TD3** (at ``--td3-n-envs``): the ``sac-state`` and
  ``td3-state`` presets with their ratio of gradient steps to transitions kept
  (``gradient_steps = train_freq * n_envs / 4``), ``learning_starts`` lowered to one
  collection round, ``--sac-steps`` steps.
- **the JAX backend** (train.py ``--backend jax``, rejax): PPO at the preset's 8 cars and
  rollout with ``--jax-seeds`` seeds in one vmapped call (``--jax-rollouts`` rollouts),
  and SAC/TD3 (``--jax-off-policy``) at the preset's 4 cars with the SB3 rows' settings,
  ``--jax-off-steps`` steps; each against the SB3 row of the same algorithm and cars.
- **the env alone**: ``VecEnv.step`` with random actions (steps per second, all cars).
- **the share of training time spent in ``env.step``** (the SB3 VecEnv's
  ``step_async`` + ``step_wait``, timed by a wrapper): the env is the bottleneck only
  when this share is large.

Prints the CPU, the BLAS and the libraries with its table (other work on the machine lowers
every rate; the JSON records the load average).
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from benchmarks.machine import blas_report, blas_text, cpu_model, library_versions  # noqa: E402
from training.run.presets import PRESETS  # noqa: E402

QUARTER_ID = "gym_suspension/QuarterCar-v1"
"""The JAX rows' env: the family's quarter car (what train.py's JAX backend trains for it)."""
PPO_ROLLOUT = 8 * 2048
"""Transitions per PPO rollout in ``ppo-state`` (8 cars x 2048 steps), kept at every size."""
SAC_GRADIENT_RATIO = 0.25
"""Gradient steps per transition of ``sac-state`` and ``td3-state`` (4 per 4 steps of 4 cars,
16 per 16 steps of 4 cars)."""
DEFAULT_N_ENVS = (8, 16, 32, 64, 128, 256)
DEFAULT_SAC_N_ENVS = (4, 16, 64)
LIBRARIES = ("stable-baselines3", "torch", "jax", "jaxlib", "rejax", "flax", "optax")
JAX_TARGETS = {("ppo", 1): 20.0, ("ppo", 10): 40.0, ("sac", 1): 10.0, ("td3", 1): 10.0}
"""Speed-up targets of the JAX backend over SB3 (same algorithm, networks and cars): PPO
one seed 20x, ten seeds in one call 40x in total, SAC and TD3 10x."""


def _timed(venv: Any) -> Any:
    """``venv`` wrapped so that the time spent in its step is accumulated in ``.seconds``."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class TimedVecEnv(VecEnvWrapper):
        def __init__(self) -> None:
            super().__init__(venv)
            self.seconds = 0.0

        def reset(self) -> Any:
            return self.venv.reset()

        def step_async(self, actions: np.ndarray) -> None:
            start = time.perf_counter()
            self.venv.step_async(actions)
            self.seconds += time.perf_counter() - start

        def step_wait(self) -> Any:
            start = time.perf_counter()
            result = self.venv.step_wait()
            self.seconds += time.perf_counter() - start
            return result

    return TimedVecEnv()


def _vec_env(n_envs: int, seed: int = 0) -> Any:
    from stable_baselines3.common.vec_env import VecMonitor

    from gym_suspension.envs.sb3 import QuarterCarVecEnv

    venv = QuarterCarVecEnv(num_envs=n_envs, obs_mode="state")
    venv.seed(seed)
    return VecMonitor(venv)


def env_rate(n_envs: int, min_steps: int = 20_000) -> float:
    """Environment steps per second of ``VecEnv.step`` alone (random actions)."""
    venv = _vec_env(n_envs)
    venv.reset()
    rng = np.random.default_rng(0)
    calls = max(20, -(-min_steps // n_envs))
    actions = rng.uniform(-1, 1, (calls, n_envs, 1)).astype(np.float32)
    start = time.perf_counter()
    for a in actions:
        venv.step(a)
    seconds = time.perf_counter() - start
    venv.close()
    return calls * n_envs / seconds


def train_rate(algo: str, n_envs: int, steps: int, hyperparams: dict[str, Any]) -> dict[str, Any]:
    """Train ``steps`` steps; training steps/s and the share of time in env.step."""
    from training.run.agents import algorithm_class

    venv = _timed(_vec_env(n_envs))
    preset = PRESETS[f"{algo}-state"]
    if preset["norm_reward"]:
        from stable_baselines3.common.vec_env import VecNormalize

        env: Any = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=hyperparams["gamma"])
    else:
        env = venv
    model = algorithm_class(algo)("MlpPolicy", env, seed=0, device="cpu", **hyperparams)
    start = time.perf_counter()
    model.learn(steps)
    seconds = time.perf_counter() - start
    env.close()
    return {
        "steps": int(model.num_timesteps),
        "seconds": seconds,
        "steps_per_s": model.num_timesteps / seconds,
        "env_share": venv.seconds / seconds,
    }


def ppo_row(n_envs: int, rollouts: int) -> dict[str, Any]:
    if PPO_ROLLOUT % n_envs:
        raise ValueError(f"--n-envs {n_envs} does not divide the rollout size {PPO_ROLLOUT}")
    hyper = copy.deepcopy(PRESETS["ppo-state"]["hyperparams"])
    hyper["n_steps"] = PPO_ROLLOUT // n_envs
    result = train_rate("ppo", n_envs, rollouts * PPO_ROLLOUT, hyper)
    return {"algo": "ppo", "n_envs": n_envs, "n_steps": hyper["n_steps"], **result}


def off_policy_hyperparams(algo: str, n_envs: int) -> dict[str, Any]:
    """``ALGO-state``'s hyperparameters with the gradient ratio kept at ``n_envs``."""
    hyper = copy.deepcopy(PRESETS[f"{algo}-state"]["hyperparams"])
    freq = int(hyper["train_freq"])
    hyper["gradient_steps"] = max(1, round(freq * n_envs * SAC_GRADIENT_RATIO))
    hyper["learning_starts"] = freq * n_envs
    return hyper


def sac_row(n_envs: int, steps: int, algo: str = "sac") -> dict[str, Any]:
    """SB3's SAC (or TD3) at ``n_envs``: see :func:`off_policy_hyperparams`."""
    from training.run.presets import sb3_kwargs

    hyper = off_policy_hyperparams(algo, n_envs)
    result = train_rate(algo, n_envs, steps, sb3_kwargs(hyper, 1))  # TD3's action noise
    row = {"algo": algo, "n_envs": n_envs, "gradient_steps": hyper["gradient_steps"]}
    return {**row, **result}


def jax_ppo_row(n_seeds: int, rollouts: int) -> dict[str, Any]:
    """rejax PPO (train.py's JAX backend) at ``ppo-state``: ``n_seeds`` in one vmapped call."""
    from training.run import jax_backend

    preset = PRESETS["ppo-state"]
    n_envs = preset["n_envs"]
    algo = jax_backend.make_algo(
        QUARTER_ID, {"obs_mode": "state"}, n_envs, preset["hyperparams"],
        norm_reward=preset["norm_reward"],
    )  # fmt: skip
    steps = jax_backend.schedule(rollouts * PPO_ROLLOUT, PPO_ROLLOUT, 0)
    result = jax_backend.train_seeds(algo, steps, list(range(n_seeds)))
    total = steps.timesteps * n_seeds
    return {
        "algo": "ppo (rejax)", "base": "ppo", "n_envs": n_envs, "n_steps": PPO_ROLLOUT // n_envs,
        "seeds": n_seeds, "steps": total, "seconds": result.train_time_s,
        "compile_s": result.compile_time_s, "steps_per_s": total / result.train_time_s,
    }  # fmt: skip


def jax_off_policy_row(algo: str, n_envs: int, steps: int) -> dict[str, Any]:
    """rejax SAC or TD3 (train.py's JAX backend) with the SB3 row's hyperparameters."""
    from training.run import jax_backend

    hyper = off_policy_hyperparams(algo, n_envs)
    made = jax_backend.make_algo(
        QUARTER_ID, {"obs_mode": "state"}, n_envs, hyper,
        norm_reward=PRESETS[f"{algo}-state"]["norm_reward"], algo=algo,
    )  # fmt: skip
    rollout = n_envs * int(hyper["train_freq"])
    result = jax_backend.train_seeds(made, jax_backend.schedule(steps, rollout, 0), [0])
    trained = -(-steps // rollout) * rollout
    return {
        "algo": f"{algo} (rejax)", "base": algo, "n_envs": n_envs,
        "n_steps": int(hyper["train_freq"]), "seeds": 1, "steps": trained,
        "seconds": result.train_time_s, "compile_s": result.compile_time_s,
        "steps_per_s": trained / result.train_time_s,
    }  # fmt: skip


def jax_markdown(doc: dict[str, Any]) -> str:
    """The JAX rows beside the SB3 row of the same algorithm and number of cars."""
    sb3 = {(r["algo"], r["n_envs"]): r["steps_per_s"] for r in doc["rows"]}
    lines = [
        "",
        "| trainer | cars x steps | seeds in one call | train steps/s (all seeds) | "
        "compile (s) | vs SB3, same algo and cars | target |",
        "|---|---|---:|---:|---:|---:|---|",
    ]
    for r in doc["jax_rows"]:
        algo = r.get("base", "ppo")
        base = sb3.get((algo, r["n_envs"]))
        ratio = f"{r['steps_per_s'] / base:.1f}x" if base else "-"
        target = JAX_TARGETS.get((algo, r["seeds"]))
        verdict = "" if target is None or not base else (
            f">= {target:.0f}x: {'met' if r['steps_per_s'] / base >= target else 'MISSED'}"
        )  # fmt: skip
        lines.append(
            f"| {r['algo']} | {r['n_envs']} x {r['n_steps']} | {r['seeds']} | "
            f"{r['steps_per_s']:.0f} | {r['compile_s']:.1f} | {ratio} | {verdict} |"
        )
    return "\n".join(lines) + "\n"


def markdown(doc: dict[str, Any]) -> str:
    lines = [
        "# Training throughput",
        "",
        "Written by `python benchmarks/bench_training.py --markdown docs/training_performance.md`"
        ": SB3 and the JAX backend (rejax) training on the quarter car, one run on one "
        "machine, every ratio against the SB3 row measured in the same run.",
        "",
        "| algo | n_envs | train steps/s | env.step alone, steps/s | time in env.step |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in doc["rows"]:
        lines.append(
            f"| {r['algo']} | {r['n_envs']} | {r['steps_per_s']:.0f} | {r['env_steps_per_s']:.0f} "
            f"| {100 * r['env_share']:.1f} % |"
        )
    if doc.get("jax_rows"):
        lines.append(jax_markdown(doc))
    versions = ", ".join(f"{k} {v}" for k, v in doc.get("versions", {}).items() if v)
    lines += [
        "",
        f"CPU: {doc['cpu']} ({doc['blas']['cpus']} cores); 1 torch thread; BLAS "
        f"{blas_text(doc['blas'])}; {versions}.",
    ]
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    """The benchmark's options (the module docstring's usage)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n-envs", type=int, nargs="*", default=list(DEFAULT_N_ENVS))
    p.add_argument("--rollouts", type=int, default=2, help="PPO rollouts per size")
    p.add_argument("--sac-n-envs", type=int, nargs="*", default=list(DEFAULT_SAC_N_ENVS))
    p.add_argument("--sac-steps", type=int, default=6000, help="SAC steps per size")
    p.add_argument(
        "--jax-seeds",
        type=int,
        nargs="*",
        default=[1, 10],
        help="seed counts of the JAX backend's PPO rows (none: skip them)",
    )
    p.add_argument("--jax-rollouts", type=int, default=6, help="PPO rollouts per JAX seed")
    p.add_argument("--td3-n-envs", type=int, nargs="*", default=[4])
    p.add_argument(
        "--jax-off-policy", nargs="*", default=["sac", "td3"], choices=["sac", "td3"],
        help="the JAX backend's off-policy rows, at 4 cars (none: skip them)",
    )  # fmt: skip
    p.add_argument("--jax-off-steps", type=int, default=20_000, help="steps per JAX SAC/TD3 row")
    p.add_argument("--markdown", type=Path, default=None, help="write the table here")
    p.add_argument("--json", type=Path, default=None, help="write the measurements here")
    return p


def main(argv: list[str] | None = None) -> int:
    p = build_parser()
    args = p.parse_args(argv)
    sizes = (("--n-envs", args.n_envs), ("--sac-n-envs", args.sac_n_envs),
             ("--td3-n-envs", args.td3_n_envs))  # fmt: skip
    for flag, values in sizes:
        if any(n < 1 for n in values):
            p.error(f"{flag} takes integers >= 1, got {values}")
    if args.rollouts < 1 or args.sac_steps < 1:
        p.error("--rollouts and --sac-steps must be >= 1")
    import torch

    from training.run.jax_options import avoid_cpu_pool_hang

    avoid_cpu_pool_hang()  # as train.py --backend jax runs
    torch.set_num_threads(1)
    doc: dict[str, Any] = {"cpu": cpu_model(), "blas": blas_report(), "rows": []}
    doc["load_start"] = os.getloadavg()[0]
    print(f"CPU: {doc['cpu']}; BLAS {blas_text(doc['blas'])}", flush=True)
    jobs = [("ppo", n) for n in args.n_envs] + [("sac", n) for n in args.sac_n_envs]
    jobs += [("td3", n) for n in args.td3_n_envs]
    for algo, n in jobs:
        row = ppo_row(n, args.rollouts) if algo == "ppo" else sac_row(n, args.sac_steps, algo)
        row["env_steps_per_s"] = env_rate(n)
        doc["rows"].append(row)
        print(
            f"{algo} n_envs={n:4d}: {row['steps_per_s']:7.0f} train steps/s, env alone "
            f"{row['env_steps_per_s']:9.0f} steps/s, {100 * row['env_share']:.1f} % in env.step",
            flush=True,
        )
    doc["versions"] = library_versions(LIBRARIES)
    doc["jax_rows"] = _jax_rows(args.jax_seeds, args.jax_rollouts)
    doc["jax_rows"] += _jax_off_policy_rows(args.jax_off_policy, args.jax_off_steps)
    doc["load_end"] = os.getloadavg()[0]
    table = markdown(doc)
    print("\n" + table)
    if args.markdown:
        args.markdown.write_text(table)
    if args.json:
        args.json.write_text(json.dumps(doc, indent=2))
    return 0


def _jax_rows(seed_counts: list[int], rollouts: int) -> list[dict[str, Any]]:
    if not seed_counts:
        return []
    if importlib.util.find_spec("rejax") is None:
        print("rejax is not installed: no JAX backend rows", flush=True)
        return []
    rows = []
    for n in seed_counts:
        rows.append(jax_ppo_row(n, rollouts))
        print(
            f"ppo (rejax) {n} seed(s): {rows[-1]['steps_per_s']:7.0f} train steps/s (all "
            f"seeds), compile {rows[-1]['compile_s']:.1f} s",
            flush=True,
        )
    return rows


def _jax_off_policy_rows(algos: list[str], steps: int) -> list[dict[str, Any]]:
    if not algos or importlib.util.find_spec("rejax") is None:
        return []
    rows = []
    for algo in algos:
        rows.append(jax_off_policy_row(algo, 4, steps))
        print(
            f"{algo} (rejax) 4 cars: {rows[-1]['steps_per_s']:7.0f} train steps/s, compile "
            f"{rows[-1]['compile_s']:.1f} s",
            flush=True,
        )
    return rows


if __name__ == "__main__":
    sys.exit(main())
