"""Speed and memory benchmark of gym_suspension against Gymnasium's classic envs.

Usage::

    python benchmarks/bench.py [--quick | --smoke] [--json out.json] [--markdown table.md]

Measures, in one run: each id's single env through ``gym.make`` (with Gymnasium's default
wrappers) against ``gym.make("Pendulum-v1")`` (with its own), and both bare; the
vector env at 1 to 65536 cars against Gymnasium's ``CartPoleVectorEnv`` (step alone,
and full episodes with next-step autoresets that draw fresh roads); the peak memory of
reset + one episode at 4096 and 65536 cars (tracemalloc and RSS, each in a fresh
subprocess); and, when the ``baselines`` package is importable, the synthesis time of the
exact full-information controller and of the clairvoyant optimum. Timings are the best
of several repeats, so a busy machine inflates them less; the load average is printed.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import gym_suspension  # noqa: E402,F401  (registers the env)
from benchmarks.machine import blas_report, blas_text, cpu_model  # noqa: E402
from gym_suspension.envs.quarter_vector import QuarterCarVectorEnv  # noqa: E402
from gym_suspension.physics import kernel as vehicle_kernel  # noqa: E402

ENV_ID = "gym_suspension/QuarterCar-v0"
CAR_COUNTS = (1, 16, 256, 4096, 65536)
SMOKE_CAR_COUNTS = (1, 16)  # --smoke: checks that the benchmark runs, measures nothing
STEP_TARGET = 3.0  # vector step vs CartPoleVectorEnv, at each of 1, 16, 256 and 4096 cars
TARGET_CARS = (1, 16, 256, 4096)


def best_of(run: Callable[[], float], repeats: int) -> float:
    """Smallest of ``repeats`` results of ``run`` (each returns seconds per unit)."""
    return min(run() for _ in range(repeats))


def kernel_width() -> int | None:
    """Bits of the vectors the compiled step's blocks of vehicles use (None: not built)."""
    return None if vehicle_kernel.compiled is None else vehicle_kernel.compiled.vector_width()


# ----- single env --------------------------------------------------------------------------
# Each id's single-step target against Pendulum-v1, both made by gym.make with Gymnasium's
# defaults (passive env checker, order enforcing; Pendulum also its TimeLimit).
SINGLE_TARGETS = {"QuarterCar-v0": 12.0, "HalfCar-v0": 8.0, "FullCar-v0": 4.0,
                  "TrackedVehicle-v0": 4.0}  # fmt: skip
PENDULUM_STEPS = 200  # Pendulum-v1's time limit
PENDULUM_ALONE = 150  # its steps timed without a reset, well inside the limit


def per_step(env: gym.Env, action: np.ndarray, count: int, with_reset: bool) -> float:
    """Seconds per step of ``count`` steps after a reset (the reset timed too if
    ``with_reset``). ``env.step`` is looked up once, as a tight training loop would."""
    env.reset(seed=0)
    if with_reset:
        t0 = time.perf_counter()
        env.reset()
        step = env.step  # after the reset: the bare env binds each episode's step function
    else:
        step = env.step
        t0 = time.perf_counter()
    for _ in range(count):
        step(action)
    return (time.perf_counter() - t0) / count


def single_env(quick: bool, smoke: bool) -> dict[str, dict[str, float]]:
    """Each id's single env against Pendulum-v1, by id (see :func:`single_env_of`)."""
    repeats = 2 if smoke else (3 if quick else 7)
    pend = gym.make("Pendulum-v1")
    return {name: single_env_of(f"gym_suspension/{name}", pend, repeats, smoke)
            for name in SINGLE_TARGETS}  # fmt: skip


def single_env_of(env_id: str, pend: gym.Env, repeats: int, smoke: bool) -> dict[str, float]:
    """Microseconds per step of ``gym.make(env_id)`` and of Pendulum-v1, both with their
    default wrappers: steps alone, whole episodes with their reset, and, to show what the
    wrappers cost, the bare envs (``env.unwrapped``). Measured in alternation, best of
    ``repeats``, so that a background load slows both alike."""
    env = gym.make(env_id)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    a_pend = np.zeros(1, dtype=np.float32)
    T = env.unwrapped.n_episode_steps
    alone = 500 if smoke else T - 1
    cases: dict[str, Callable[[], float]] = {
        "step_us": lambda: per_step(env, action, alone, False),
        "pendulum_step_us": lambda: per_step(pend, a_pend, PENDULUM_ALONE, False),
        "episode_step_us": lambda: per_step(env, action, T, True),
        "pendulum_episode_step_us": lambda: per_step(pend, a_pend, PENDULUM_STEPS, True),
        "bare_step_us": lambda: per_step(env.unwrapped, action, alone, False),
        "pendulum_bare_step_us": lambda: per_step(pend.unwrapped, a_pend, PENDULUM_ALONE, False),
    }
    best = dict.fromkeys(cases, math.inf)
    for _ in range(repeats):
        for key, run in cases.items():
            best[key] = min(best[key], run())
    env.close()
    out = {key: seconds * 1e6 for key, seconds in best.items()}
    out["ratio"] = out["pendulum_step_us"] / out["step_us"]
    out["episode_ratio"] = out["pendulum_episode_step_us"] / out["episode_step_us"]
    out["bare_ratio"] = out["pendulum_bare_step_us"] / out["bare_step_us"]
    return out


# ----- vector env --------------------------------------------------------------------------
def vector_env(n: int, quick: bool) -> dict[str, float]:
    """QuarterCarVectorEnv against CartPoleVectorEnv with ``n`` envs.

    The two are measured in alternation, repeat after repeat, so that a background load
    slows both alike; each figure is the best of its repeats.
    """
    big = n >= 65536
    repeats = 2 if big else (3 if quick else 5)
    venv = QuarterCarVectorEnv(n)
    T = venv.n_episode_steps
    action = np.zeros((n, 1), dtype=np.float32)
    alone = min(T - 1, 50 if big else (100 if quick else 400))
    cart = CartPoleVectorEnv(num_envs=n)
    cart.reset(seed=0)
    rng = np.random.default_rng(0)
    pool = [rng.integers(0, 2, size=n) for _ in range(16)]

    def step_alone() -> float:
        venv.reset(seed=0)
        step = venv.step
        t0 = time.perf_counter()
        for _ in range(alone):
            step(action)
        return (time.perf_counter() - t0) / alone

    def full_episode() -> float:
        venv.reset(seed=1)
        step = venv.step
        count = T + 1  # the episode and its autoreset step, which draws fresh roads
        t0 = time.perf_counter()
        for _ in range(count):
            step(action)
        return (time.perf_counter() - t0) / count

    def cart_steps(count: int) -> float:
        step = cart.step
        t0 = time.perf_counter()
        for i in range(count):
            step(pool[i & 15])  # CartPole autoresets as its poles fall
        return (time.perf_counter() - t0) / count

    qc_step = qc_episode = cart_step = math.inf
    for _ in range(repeats):
        qc_step = min(qc_step, step_alone())
        cart_step = min(cart_step, cart_steps(alone))
    for _ in range(1 if big else (2 if quick else 3)):
        qc_episode = min(qc_episode, full_episode())
        cart_step = min(cart_step, cart_steps(alone))
    venv.close()
    return {
        "num_envs": n,
        "qc_step_us": qc_step * 1e6,
        "qc_episode_step_us": qc_episode * 1e6,
        "cartpole_step_us": cart_step * 1e6,
        "qc_steps_per_s": n / qc_step,
        "qc_episode_steps_per_s": n / qc_episode,
        "cartpole_steps_per_s": n / cart_step,
        "step_ratio": cart_step / qc_step,
        "episode_ratio": cart_step / qc_episode,
    }


# ----- the vehicle family ------------------------------------------------------------------
def vehicle_family(quick: bool, smoke: bool) -> dict[str, Any]:
    """The vector steps of the half car, full car and 6-station tracked vehicle at 4096
    vehicles against CartPoleVectorEnv (the full car's on one and two threads; alternating,
    best of repeats), and the full car's controller synthesis."""
    repeats = 2 if smoke else (3 if quick else 7)
    n = 16 if smoke else 4096
    venvs, actions = family_vector_envs(n, smoke)
    cart = CartPoleVectorEnv(num_envs=n)
    cart.reset(seed=0)
    pool = [np.random.default_rng(i).integers(0, 2, size=n) for i in range(16)]
    count = 20 if smoke else 200

    def vehicle_steps(key: str = "full") -> float:
        venv, action = venvs[key], actions[key]
        if int(venv.step_index[0]) + count > venv.n_episode_steps:
            venv.reset(seed=1)  # stay inside the episode: a step alone, no autoreset
        t0 = time.perf_counter()
        for _ in range(count):
            venv.step(action)
        return (time.perf_counter() - t0) / count

    def cart_steps() -> float:
        t0 = time.perf_counter()
        for i in range(count):
            cart.step(pool[i & 15])
        return (time.perf_counter() - t0) / count

    # The compiled step can split 1024+ vehicles over two threads (GYM_SUSPENSION_THREADS=2,
    # see vehicle_kernel.default_threads): one thread and two alternate, beside CartPole.
    kernel = vehicle_kernel.compiled
    two = kernel is not None and n >= 1024
    thread_counts = [1, 2] if two else [1]
    default = kernel.threads() if two else 1
    best = dict.fromkeys(thread_counts, math.inf)
    others = dict.fromkeys([k for k in venvs if k != "full"], math.inf)
    theirs = math.inf
    try:
        for _ in range(repeats):
            for threads in thread_counts:
                if two:
                    kernel.threads(threads)
                best[threads] = min(best[threads], vehicle_steps())
            if two:
                kernel.threads(default)
            for key in others:
                others[key] = min(others[key], vehicle_steps(key))
            theirs = min(theirs, cart_steps())
    finally:
        if two:
            kernel.threads(default)
    out = family_vector_results(n, best, others, theirs, default)
    out["full_synthesis"] = full_car_synthesis(repeats)
    return out


def family_vector_envs(n: int, smoke: bool) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The reset vector envs of ``n`` vehicles by key (the full car first; alone with
    ``smoke``) and a zero action for each."""
    from gym_suspension.envs.vector import (
        FullCarVectorEnv,
        HalfCarVectorEnv,
        TrackedVehicleVectorEnv,
    )

    venvs = {"full": FullCarVectorEnv(n)}  # the target's vehicle first
    if not smoke:
        venvs.update(half=HalfCarVectorEnv(n), tracked=TrackedVehicleVectorEnv(n))
    actions = {}
    for key, venv in venvs.items():
        venv.reset(seed=0)
        actions[key] = np.zeros(venv.action_space.shape, dtype=np.float32)
    return venvs, actions


def family_vector_results(
    n: int, best: dict[int, float], others: dict[str, float], theirs: float, default: int
) -> dict[str, Any]:
    """The family's vector figures (µs per step, ratios to CartPole) from the best seconds
    per step: the full car's by thread count (``default`` its own), the others', CartPole's."""
    out: dict[str, Any] = {}
    ours = best[default]
    out["other_vectors"] = {
        key: {"num_envs": n, "step_us": v * 1e6, "ratio": theirs / v} for key, v in others.items()
    }
    out["full_vector"] = {
        "num_envs": n,
        "step_us": ours * 1e6,
        "cartpole_step_us": theirs * 1e6,
        "ratio": theirs / ours,
        "threads": default,
        "step_us_by_threads": {str(k): v * 1e6 for k, v in best.items()},
        "ratio_by_threads": {str(k): theirs / v for k, v in best.items()},
    }
    return out


def full_car_synthesis(repeats: int) -> dict[str, float] | None:
    """The full car's controller synthesis (discrete LQR and Theorem 1, 200 harmonics on two
    tracks) and its clairvoyant J* over a 2000-step episode, best of ``repeats``."""
    try:
        from baselines import control
    except ImportError:
        return None
    env = gym.make("gym_suspension/FullCar-v0")
    env.reset(seed=0)
    model = env.unwrapped.model
    inputs = env.unwrapped.episode_inputs
    T = env.unwrapped.n_episode_steps

    def synthesis() -> float:
        t0 = time.perf_counter()
        control.vehicle_lqr(model)
        control.theorem1(model, control.vehicle_exosystem(model))
        return time.perf_counter() - t0

    def optimum() -> float:
        t0 = time.perf_counter()
        control.clairvoyant_optimum(
            model, inputs.disturbance[:T], inputs.height[:T], env.unwrapped.state
        )
        return time.perf_counter() - t0

    return {"synthesis_ms": best_of(synthesis, repeats) * 1e3,
            "clairvoyant_ms": best_of(optimum, repeats) * 1e3, "steps": T}  # fmt: skip


# ----- memory (each in its own process so RSS is clean) -------------------------------------
def _rss_kb(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field):
            return int(line.split()[1])
    return 0


def memory_child(n: int, steps: int | None) -> dict[str, float]:
    rss0 = _rss_kb("VmRSS:")
    tracemalloc.start()
    venv = QuarterCarVectorEnv(n)
    venv.reset(seed=0)
    action = np.zeros((n, 1), dtype=np.float32)
    count = venv.n_episode_steps + 1 if steps is None else steps  # incl. the autoreset
    for _ in range(count):
        venv.step(action)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "num_envs": n,
        "steps": count,
        "tracemalloc_peak_mb": peak / 2**20,
        "rss_increase_mb": (_rss_kb("VmHWM:") - rss0) / 1024,
    }


def memory(n: int, quick: bool) -> dict[str, float]:
    cmd = [sys.executable, __file__, "--memory-child", str(n)]
    if quick:
        cmd += ["--memory-steps", "50"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


# ----- baselines -----------------------------------------------------------------------------
def baselines(quick: bool) -> dict[str, float] | None:
    try:
        from baselines import lq, riccati
    except ImportError:
        return None
    from gym_suspension.envs.quarter_config import make_quarter_config
    from gym_suspension.road.random_phase import RoadProfile

    config = make_quarter_config({})
    m = config.model
    G, F = RoadProfile.random(np.random.default_rng(0)).exosystem()
    repeats = 3 if quick else 10

    def synthesis() -> float:
        t0 = time.perf_counter()
        law = lq.continuous_lq(m.A, m.B, m.Q, m.R, m.N)
        lq.exact_feedforward(m.A, m.B, m.D, G, F, m.Q, m.R, m.N, lq=law)
        return time.perf_counter() - t0

    env = gym.make(ENV_ID)
    env.reset(seed=0)
    d = env.unwrapped.episode_inputs.disturbance[: config.n_episode_steps]

    def clairvoyant(cold: bool) -> float:
        if cold:
            riccati.clear_gain_cache()  # time the Riccati recursion too
        t0 = time.perf_counter()
        riccati.matrix_clairvoyant_optimum(m.Ad, m.Bd, m.Q, m.R, m.N, d, np.zeros(4))
        return time.perf_counter() - t0

    return {
        "synthesis_ms": best_of(synthesis, repeats) * 1e3,
        "clairvoyant_cold_ms": best_of(lambda: clairvoyant(True), repeats) * 1e3,
        "clairvoyant_warm_ms": best_of(lambda: clairvoyant(False), repeats) * 1e3,
        "clairvoyant_steps": int(d.shape[0]),
    }


# ----- report ----------------------------------------------------------------------------------
def verdict(value: float, target: float, higher_is_better: bool) -> str:
    ok = value >= target if higher_is_better else value <= target
    return "met" if ok else "MISSED"


def single_rows(single: dict[str, dict[str, float]]) -> list[tuple[str, ...]]:
    """Per id: the step of ``gym.make(id)`` against ``gym.make("Pendulum-v1")`` (the target),
    whole episodes with their resets, and the two bare envs' steps."""
    rows: list[tuple[str, ...]] = []
    for name, r in single.items():
        aim = SINGLE_TARGETS[name]
        rows += [
            (f"single env step, {name} (gym.make)", f"{r['step_us']:.2f} µs",
             "Pendulum-v1 (gym.make)", f"{r['pendulum_step_us']:.2f} µs", f"{r['ratio']:.1f}x",
             f">= {aim:g}x", verdict(r["ratio"], aim, True)),
            (f"single env, episodes with resets, {name} (gym.make)",
             f"{r['episode_step_us']:.2f} µs", "Pendulum-v1 (gym.make)",
             f"{r['pendulum_episode_step_us']:.2f} µs", f"{r['episode_ratio']:.1f}x", "", ""),
            (f"single env step, {name} (env.unwrapped)", f"{r['bare_step_us']:.2f} µs",
             "Pendulum-v1 (env.unwrapped)", f"{r['pendulum_bare_step_us']:.2f} µs",
             f"{r['bare_ratio']:.1f}x", "", ""),
        ]  # fmt: skip
    return rows


def report_rows(results: dict[str, Any]) -> list[tuple[str, ...]]:
    """(measure, ours, reference, reference value, ratio, target, verdict) per line."""
    base = results["baselines"]
    rows = single_rows(results["single"])
    rows += vector_rows(results["vector"])
    rows += memory_rows(results["memory"])
    family = results.get("family")
    if family is not None:
        rows += family_rows(family)
    if base is not None:
        rows += baseline_rows(base)
    return rows


def vector_rows(vector: list[dict[str, float]]) -> list[tuple[str, ...]]:
    """Per car count: the quarter car's vector step, then its episodes with autoresets."""
    rows: list[tuple[str, ...]] = []
    for v in vector:
        n = v["num_envs"]
        aim = n in TARGET_CARS
        cars = f"{n} car" + ("s" if n > 1 else "")
        rows.append((f"vector step, {cars}", f"{v['qc_step_us']:.1f} µs",
                     "CartPoleVectorEnv", f"{v['cartpole_step_us']:.1f} µs",
                     f"{v['step_ratio']:.2f}x", f">= {STEP_TARGET:g}x" if aim else "",
                     verdict(v["step_ratio"], STEP_TARGET, True) if aim else ""))  # fmt: skip
        episode_target = n == 4096
        rows.append((f"vector episodes with autoreset and fresh roads, {cars}",
                     f"{v['qc_episode_steps_per_s'] / 1e6:.2f} M steps/s", "CartPoleVectorEnv",
                     f"{v['cartpole_steps_per_s'] / 1e6:.2f} M steps/s",
                     f"{v['episode_ratio']:.2f}x", ">= 1.5x" if episode_target else "",
                     verdict(v["episode_ratio"], 1.5, True) if episode_target else ""))  # fmt: skip
    return rows


def memory_rows(memory: list[dict[str, float]]) -> list[tuple[str, ...]]:
    """Per car count: the peak memory of reset + one episode (the target at 4096 cars)."""
    rows: list[tuple[str, ...]] = []
    for m in memory:
        at_target = m["num_envs"] == 4096
        peak = max(m["tracemalloc_peak_mb"], m["rss_increase_mb"])
        rows.append((f"peak memory, {m['num_envs']} cars",
                     f"{m['tracemalloc_peak_mb']:.0f} MB (tracemalloc)", "RSS increase",
                     f"{m['rss_increase_mb']:.0f} MB", "", "<= 400 MB" if at_target else "",
                     verdict(peak, 400.0, False) if at_target else ""))  # fmt: skip
    return rows


def family_rows(family: dict[str, Any]) -> list[tuple[str, ...]]:
    """The full car's vector step (its default threads, then the others), the other
    vehicles' steps, and the full car's synthesis and clairvoyant J* when measured."""
    rows: list[tuple[str, ...]] = []
    fv = family["full_vector"]
    threads = fv.get("threads", 1)
    rows.append((f"vector step, {fv['num_envs']} full cars ({threads} thread"
                 f"{'s' if threads > 1 else ''}, the default)", f"{fv['step_us']:.1f} µs",
                 "CartPoleVectorEnv", f"{fv['cartpole_step_us']:.1f} µs",
                 f"{fv['ratio']:.2f}x", ">= 1x", verdict(fv["ratio"], 1.0, True)))  # fmt: skip
    for count, us in fv.get("step_us_by_threads", {}).items():
        if int(count) != threads:
            rows.append((f"vector step, {fv['num_envs']} full cars ({count} thread"
                         f"{'s' if int(count) > 1 else ''})", f"{us:.1f} µs",
                         "CartPoleVectorEnv", f"{fv['cartpole_step_us']:.1f} µs",
                         f"{fv['ratio_by_threads'][count]:.2f}x", "", ""))  # fmt: skip
    labels = {"half": "half cars", "tracked": "6-station tracked vehicles"}
    for key, r in family.get("other_vectors", {}).items():
        rows.append((f"vector step, {r['num_envs']} {labels[key]}", f"{r['step_us']:.1f} µs",
                     "CartPoleVectorEnv", f"{fv['cartpole_step_us']:.1f} µs",
                     f"{r['ratio']:.2f}x", "", ""))  # fmt: skip
    fs = family.get("full_synthesis")
    if fs is not None:
        rows.append(
            (
                "full car synthesis (LQR + Theorem 1)",
                f"{fs['synthesis_ms']:.0f} ms",
                "",
                "",
                "",
                "<= 150 ms",
                verdict(fs["synthesis_ms"], 150.0, False),
            )
        )
        rows.append((f"full car clairvoyant J*, {fs['steps']} steps",
                     f"{fs['clairvoyant_ms']:.0f} ms", "", "", "", "<= 500 ms",
                     verdict(fs["clairvoyant_ms"], 500.0, False)))  # fmt: skip
    return rows


def baseline_rows(base: dict[str, float]) -> list[tuple[str, ...]]:
    """The quarter car's controller synthesis and clairvoyant optimum against their targets."""
    rows: list[tuple[str, ...]] = []
    rows.append(("controller synthesis", f"{base['synthesis_ms']:.1f} ms", "", "", "",
                 "<= 20 ms", verdict(base["synthesis_ms"], 20.0, False)))  # fmt: skip
    rows.append((f"clairvoyant optimum, {base['clairvoyant_steps']} steps",
                 f"{base['clairvoyant_cold_ms']:.1f} ms", "with cached gains",
                 f"{base['clairvoyant_warm_ms']:.1f} ms", "", "<= 100 ms",
                 verdict(base["clairvoyant_cold_ms"], 100.0, False)))  # fmt: skip
    return rows


HEADER = ("measure", "ours", "reference", "reference value", "ratio", "target", "")


def plain_table(rows: list[tuple[str, ...]]) -> str:
    widths = [max(len(str(r[i])) for r in [HEADER, *rows]) for i in range(len(HEADER))]
    lines = [HEADER, tuple("-" * w for w in widths), *rows]
    return "\n".join(
        "  ".join(str(c).ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in lines
    )


def markdown_table(rows: list[tuple[str, ...]], results: dict[str, Any]) -> str:
    """The performance page: the table, with the machine and the BLAS it ran on."""
    lines = [
        "# Performance",
        "",
        'Written by `make bench ARGS="--markdown docs/performance.md"` (benchmarks/bench.py):',
        "every ratio is against a reference measured in the same run, on the machine below.",
        "",
        "| " + " | ".join(HEADER[:-1]) + " | |",
        "|" + "---|" * len(HEADER),
    ]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += [
        "",
        f"One `make bench` run on {results['cpu']} ({results['blas']['cpus']} cores), "
        f"Python {results['python']}, numpy {results['numpy']}, gymnasium "
        f"{results['gymnasium']}; BLAS {blas_text(results['blas'])}; compiled step with "
        f"{results['kernel_vector_bits']}-bit vectors.",
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--quick", action="store_true", help="fewer repeats")
    parser.add_argument(
        "--smoke", action="store_true", help="check that it runs: 1 and 16 cars, no memory"
    )
    parser.add_argument("--json", type=Path, help="write the results here")
    parser.add_argument("--markdown", type=Path, help="write the performance page here")
    parser.add_argument("--memory-child", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--memory-steps", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.memory_child:
        print(json.dumps(memory_child(args.memory_child, args.memory_steps)))
        return
    quick = args.quick or args.smoke
    results: dict[str, Any] = {
        "cpu": cpu_model(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "load_average": os.getloadavg(),
        "blas": blas_report(),
        "kernel_vector_bits": kernel_width(),
        "kernel_threads": None
        if vehicle_kernel.compiled is None
        else vehicle_kernel.compiled.threads(),
        "quick": args.quick,
        "smoke": args.smoke,
    }
    print("CPU:", results["cpu"])
    print("BLAS:", json.dumps(results["blas"]))
    print(
        "compiled step's vectors (bits):",
        results["kernel_vector_bits"],
        "| threads for 1024+ vehicles:",
        results["kernel_threads"],
    )
    print(f"load average at start: {results['load_average']}")
    results["single"] = single_env(quick, args.smoke)
    counts = SMOKE_CAR_COUNTS if args.smoke else CAR_COUNTS
    results["vector"] = [vector_env(n, quick) for n in counts]
    results["memory"] = [] if args.smoke else [memory(n, quick) for n in (4096, 65536)]
    results["family"] = vehicle_family(quick, args.smoke)
    results["baselines"] = baselines(quick)
    results["load_average_end"] = os.getloadavg()
    rows = report_rows(results)
    print(plain_table(rows))
    print(f"load average at end: {results['load_average_end']}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
        print(f"wrote {args.json}")
    if args.markdown:
        args.markdown.write_text(markdown_table(rows, results))
        print(f"wrote {args.markdown}")


if __name__ == "__main__":
    main()
