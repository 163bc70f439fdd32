"""train.py's JAX backend: PPO, SAC and TD3 by rejax on the pure-JAX env, seeds in one call.

The env (:class:`~gym_suspension.functional.gymnax_env.SuspensionGymnax`) and the whole
training loop run inside one jitted function, ``jax.vmap``-ed over the seeds' keys. The
agent follows SB3's PPO where rejax's defaults differ, so the presets (written for SB3)
mean the same here:

- networks: separate policy and value MLPs, orthogonal initialisation (hidden layers gain
  sqrt(2), policy head 0.01, value head 1), zero biases, ``tanh``; a state-independent log
  std starting at ``log_std_init``;
- Adam with SB3's epsilon 1e-5 and gradients clipped to ``max_grad_norm`` (0.5);
- the rollout: ``n_envs`` x ``n_steps``, minibatches of ``batch_size``, ``n_epochs``;
- rewards normalised by the running std of the discounted return (VecNormalize's rule,
  with the preset's gamma) when the preset normalises them.

SAC and TD3 run SB3's off-policy loop on rejax's networks (:mod:`training.run.jax_offpolicy`).

What rejax's PPO does its own way: it clips the value update to ``clip_range`` and treats the
road's end as terminal (SB3 bootstraps there). Snapshots of the policy are taken every
``eval_freq`` steps inside the jitted loop; train.py scores them afterwards with the exact
numpy evaluation on the validation roads and keeps the best, as its SB3 path does.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from training.run.jax_options import (
    HYPERPARAMS,
    PPO_HYPERPARAMS,
    ent_coef_start,
    library_versions,
    policy_kwargs,
    rollout_size,
)
from training.run.numpy_policy import MODEL_FILE, NumpyPolicy


@dataclass(frozen=True)
class Schedule:
    """Rollouts to train: ``chunks`` snapshots ``chunk`` rollouts apart, then ``rest``."""

    rollout: int
    chunk: int
    chunks: int
    rest: int

    @property
    def timesteps(self) -> int:
        return self.rollout * (self.chunk * self.chunks + self.rest)


def schedule(total: int, rollout: int, eval_freq: int) -> Schedule:
    """Whole rollouts covering ``total`` (as SB3 rounds), a snapshot every ``eval_freq``."""
    rollouts = math.ceil(total / rollout)
    chunk = min(rollouts, max(1, math.ceil(eval_freq / rollout))) if eval_freq else rollouts
    return Schedule(rollout, chunk, rollouts // chunk, rollouts % chunk)


def make_algo(
    env_id: str,
    env_kwargs: dict[str, Any],
    n_envs: int,
    hyperparams: dict[str, Any],
    *,
    norm_obs: bool = False,
    norm_reward: bool = False,
    bootstrap_truncation: bool = True,
    clip_value: bool = False,
    algo: str = "ppo",
) -> Any:
    """rejax's ``algo`` (PPO with SB3's networks, :class:`training.run.jax_agents.SB3PPO`; SAC
    and TD3 with SB3's loops, :mod:`training.run.jax_offpolicy`) on the JAX env.

    ``env_id`` is a family id (numpy or JAX, any version): the env takes its registered
    defaults (``HalfCar-v1``'s cost weights) under ``env_kwargs``, which include
    ``obs_mode``. ``hyperparams`` take SB3's names (the presets').
    """
    from gym_suspension.functional.gymnax_env import SuspensionGymnax
    from training.run.jax_agents import BootstrapTruncation

    env = SuspensionGymnax.from_env_id(env_id, **env_kwargs)
    params = env.default_params
    if bootstrap_truncation:
        env = BootstrapTruncation(env)
    common = {"env": env, "env_params": params, "num_envs": n_envs,
              "normalize_observations": norm_obs, "normalize_rewards": norm_reward,
              "skip_initial_evaluation": True}  # fmt: skip
    if algo == "ppo":
        return _make_ppo(common, hyperparams, clip_value)
    return _make_off_policy(algo, common, hyperparams)


def _make_ppo(common: dict[str, Any], hyperparams: dict[str, Any], clip_value: bool) -> Any:
    from training.run.jax_agents import SB3PPO

    hp = {**PPO_HYPERPARAMS, **hyperparams}
    policy = policy_kwargs("ppo", hyperparams)
    _, minibatches = rollout_size(common["num_envs"], hp)
    return SB3PPO.create(
        **common, clip_value=clip_value,
        num_steps=int(hp["n_steps"]), num_minibatches=minibatches,
        num_epochs=int(hp["n_epochs"]), learning_rate=float(hp["learning_rate"]),
        gamma=float(hp["gamma"]), gae_lambda=float(hp["gae_lambda"]),
        clip_eps=float(hp["clip_range"]), ent_coef=float(hp["ent_coef"]),
        vf_coef=float(hp["vf_coef"]), max_grad_norm=float(hp["max_grad_norm"]),
        reward_normalization_discount=float(hp["gamma"]),  # VecNormalize's: the preset's gamma
        agent_kwargs={"hidden_layer_sizes": tuple(policy["net_arch"]),
                      "activation": policy["activation_fn"],
                      "log_std_init": float(policy["log_std_init"]),
                      "ortho_init": bool(policy["ortho_init"])},
    )  # fmt: skip


def _make_off_policy(algo: str, common: dict[str, Any], hyperparams: dict[str, Any]) -> Any:
    """SB3's SAC or TD3 loop (:mod:`training.run.jax_offpolicy`) with the SB3 hyperparameters."""
    from training.run.jax_offpolicy import OFF_POLICY_CLASSES

    hp = {**HYPERPARAMS[algo], **hyperparams}
    policy = policy_kwargs(algo, hyperparams)
    config = {
        **common, "buffer_size": int(hp["buffer_size"]),
        "fill_buffer": int(hp["learning_starts"]), "batch_size": int(hp["batch_size"]),
        "num_epochs": int(hp["gradient_steps"]), "train_freq": int(hp["train_freq"]),
        "learning_rate": float(hp["learning_rate"]), "gamma": float(hp["gamma"]),
        "polyak": 1.0 - float(hp["tau"]),
        "reward_normalization_discount": float(hp["gamma"]),
        "agent_kwargs": {"hidden_layer_sizes": tuple(policy["net_arch"]),
                         "activation": policy["activation_fn"]},
    }  # fmt: skip
    if algo == "sac":
        start, learned = ent_coef_start(hp["ent_coef"])
        config.update(ent_coef_init=start, learn_ent_coef=learned)
    else:
        config.update(
            policy_delay=int(hp["policy_delay"]),
            exploration_noise=float(hp["action_noise_std"]),
            target_noise=float(hp["target_policy_noise"]),
            target_noise_clip=float(hp["target_noise_clip"]),
        )
    return OFF_POLICY_CLASSES[algo].create(**config)


def updates_per_rollout(algo: str, hyperparams: dict[str, Any]) -> int:
    """SB3's update count per rollout: PPO's epochs, SAC/TD3's gradient steps."""
    if algo == "ppo":
        return int(hyperparams.get("n_epochs", PPO_HYPERPARAMS["n_epochs"]))
    return int(hyperparams.get("gradient_steps", HYPERPARAMS[algo]["gradient_steps"]))


HEADS = {"ppo": "clip", "sac": "tanh", "td3": "tanh"}
"""How each algorithm's exported policy maps its last layer to the action."""


def _policy_snapshot(ts: Any) -> dict[str, Any]:
    """What the exported policy needs: the actor's weights and the observation statistics."""
    snap = {"params": ts.actor_ts.params}
    if hasattr(ts, "obs_rms_state"):
        snap["obs_mean"], snap["obs_var"] = ts.obs_rms_state.mean, ts.obs_rms_state.var
    return snap


def train_function(algo: Any, plan: Schedule) -> Callable[[Any], tuple[Any, Any]]:
    """key -> (final snapshot, snapshots every ``plan.chunk`` rollouts), to jit and vmap.

    rejax's own ``train`` runs its evaluation callback between chunks; this loop takes
    snapshots there instead (scored later by the exact numpy evaluation) and ends after
    exactly the rollouts SB3 would train (``plan.rest`` after the last snapshot).
    """
    import jax

    def iterate(ts: Any, n: int) -> Any:
        return jax.lax.fori_loop(0, n, lambda _, t: algo.train_iteration(t), ts)

    def run(key: Any) -> tuple[Any, Any]:
        ts = algo.init_state(key)

        def chunk(ts: Any, _: Any) -> tuple[Any, Any]:
            ts = iterate(ts, plan.chunk)
            return ts, _policy_snapshot(ts)

        ts, snapshots = jax.lax.scan(chunk, ts, None, plan.chunks)
        ts = iterate(ts, plan.rest) if plan.rest else ts
        return _policy_snapshot(ts), snapshots

    return run


@dataclass
class TrainResult:
    """Per-seed snapshots (numpy, leading axis the seed) and the timings of the call."""

    final: dict[str, Any]
    snapshots: dict[str, Any]
    compile_time_s: float
    train_time_s: float
    env_config: Any = None
    """The configuration of the JAX env trained on (:func:`train_plans` sets it)."""


def train_seeds(algo: Any, plan: Schedule, seeds: Sequence[int]) -> TrainResult:
    """Train every seed in one jitted, vmapped call; compilation timed apart from training."""
    import jax

    keys = jax.numpy.stack([jax.random.PRNGKey(int(s)) for s in seeds])
    start = time.perf_counter()
    compiled = jax.jit(jax.vmap(train_function(algo, plan))).lower(keys).compile()
    compile_time = time.perf_counter() - start
    start = time.perf_counter()
    final, snapshots = jax.block_until_ready(compiled(keys))
    train_time = time.perf_counter() - start
    to_numpy = lambda tree: jax.tree.map(np.asarray, tree)  # noqa: E731
    return TrainResult(to_numpy(final), to_numpy(snapshots), compile_time, train_time)


def flatten(tree: dict[str, Any], prefix: str = "") -> dict[str, npt.NDArray[Any]]:
    """A nested dict of arrays as ``{"a/b/c": array}`` (what ``np.savez`` stores)."""
    flat: dict[str, npt.NDArray[Any]] = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(flatten(value, f"{prefix}{key}/"))
        else:
            flat[f"{prefix}{key}"] = np.asarray(value)
    return flat


def seed_slice(tree: dict[str, Any], index: int) -> dict[str, Any]:
    """One seed's (or one snapshot's) entry of arrays with a leading batch axis."""
    return {k: seed_slice(v, index) if isinstance(v, dict) else np.asarray(v)[index]
            for k, v in tree.items()}  # fmt: skip


def _same_but_seed(plans: Sequence[Any]) -> None:
    """One vmapped call trains one configuration: the plans may differ only in the seed."""
    import dataclasses

    ignore = {"seed", "run_dir"}
    first = {k: v for k, v in dataclasses.asdict(plans[0]).items() if k not in ignore}
    for plan in plans[1:]:
        if {k: v for k, v in dataclasses.asdict(plan).items() if k not in ignore} != first:
            raise ValueError("the seeds of one --backend jax call must share every other option")


def train_plans(plans: Sequence[Any]) -> tuple[TrainResult, Schedule]:
    """Train the plans' seeds in one call (what :func:`train_runs` scores and reports)."""
    from training.run.report import family_env_id

    _same_but_seed(plans)
    plan = plans[0]
    algo = make_algo(
        family_env_id(plan.env_id), {**plan.env_kwargs, "obs_mode": plan.obs_mode}, plan.n_envs,
        plan.hyperparams, norm_obs=plan.norm_obs, norm_reward=plan.norm_reward, algo=plan.algo,
    )  # fmt: skip
    rollout, _ = rollout_size(plan.n_envs, plan.hyperparams)
    steps = schedule(plan.total_timesteps, rollout, plan.eval_freq)
    print(
        f"rejax {plan.algo.upper()}: {len(plans)} seed(s) {[p.seed for p in plans]} in one "
        "jitted call, "
        f"{steps.timesteps} steps each; compiling...", flush=True,
    )  # fmt: skip
    result = train_seeds(algo, steps, [p.seed for p in plans])
    result.env_config = algo.env.config
    print(
        f"compiled in {result.compile_time_s:.1f} s, trained in {result.train_time_s:.1f} s "
        f"({steps.timesteps * len(plans) / result.train_time_s:.0f} steps/s, all seeds)",
        flush=True,
    )
    return result, steps


def _candidates(
    result: TrainResult, index: int, steps: Schedule, activation: str, head: str = "clip"
) -> list[Any]:
    """(rollouts trained, policy) of seed ``index``: every snapshot, then the final policy."""
    snapshots = seed_slice(result.snapshots, index)
    out = [((j + 1) * steps.chunk,
            NumpyPolicy(flatten(seed_slice(snapshots, j)), activation, head=head))
           for j in range(steps.chunks)]  # fmt: skip
    if steps.rest:
        final = NumpyPolicy(flatten(seed_slice(result.final, index)), activation, head=head)
        out.append((steps.chunks * steps.chunk + steps.rest, final))
    return out


def _validate(plan: Any, candidates: list[Any]) -> tuple[list[dict[str, Any]], int]:
    """The learning curve (train.py's points, the exact numpy validation) and the best index.

    Without validation (``--eval-freq 0``) the curve is empty and the final policy chosen.
    """
    from training.run import session as runs

    if not plan.eval_freq:
        return [], len(candidates) - 1
    n_updates = updates_per_rollout(plan.algo, plan.hyperparams)
    curve: list[dict[str, Any]] = []
    best = 0
    for i, (rollouts, policy) in enumerate(candidates):
        summary = runs.validation_summary(plan, runs.agent_spec(policy, plan, None))
        curve.append({
            "timesteps": rollouts * rollout_size(plan.n_envs, plan.hyperparams)[0],
            "n_updates": rollouts * n_updates,  # SB3's count: PPO's epochs, else steps
            "optimality_ratio": summary["optimality_ratio"]["mean"],
            "mean_cost": summary["mean_cost"]["mean"],
        })  # fmt: skip
        if curve[i]["optimality_ratio"] < curve[best]["optimality_ratio"]:
            best = i
        print(runs.validation_line(curve[i], curve[best]), flush=True)
    return curve, best


def _save_models(plan: Any, candidates: list[Any], best: int) -> str:
    """final_model.npz, best_model.npz (with validation) and model.npz, the chosen one."""
    candidates[-1][1].save(plan.run_dir / "final_model.npz")
    chosen = candidates[best][1]
    if plan.eval_freq:
        chosen.save(plan.run_dir / "best_model.npz")
    chosen.save(plan.run_dir / MODEL_FILE)
    return _model_note(plan)


def _training_section(
    plan: Any, result: TrainResult, steps: Schedule, point: dict[str, Any], n_seeds: int
) -> dict[str, Any]:
    """The report's ``training`` section: the SB3 runs' keys, plus the backend's own."""
    n_updates = updates_per_rollout(plan.algo, plan.hyperparams)
    rollouts = steps.chunks * steps.chunk + steps.rest
    return {
        "algo": plan.algo, "obs_mode": plan.obs_mode, "backend": "jax", "library": "rejax",
        "library_versions": library_versions(), "hyperparams": plan.hyperparams,
        "hyperparams_overrides": plan.preset.get("hyperparams_overrides", {}),
        "n_envs": plan.n_envs, "seed": plan.seed,
        "total_timesteps_requested": plan.total_timesteps,
        "total_timesteps_trained": steps.timesteps, "n_updates": rollouts * n_updates,
        # One call trained every seed: its time is shared, the rate is this seed's share.
        "compile_time_s": result.compile_time_s, "train_time_s": result.train_time_s,
        "seeds_in_call": n_seeds, "steps_per_s": steps.timesteps / result.train_time_s,
        "steps_per_s_all_seeds": n_seeds * steps.timesteps / result.train_time_s,
        "interrupted": False, "device": _jax_device(), "norm_obs": plan.norm_obs,
        "norm_reward": plan.norm_reward, "model": _model_note(plan),
        "model_timesteps": int(point["timesteps"]), "model_n_updates": int(point["n_updates"]),
        "warnings": [],
    }  # fmt: skip


def _model_note(plan: Any) -> str:
    return "best on validation roads" if plan.eval_freq else "final"


def _jax_device() -> str:
    import jax

    return str(jax.devices()[0].platform)


def write_run(plan: Any, result: TrainResult, index: int, steps: Schedule, n_seeds: int) -> Path:
    """Seed ``index``'s run folder: validation, models, run_config, the exact final report."""
    from baselines.evaluation.common import EVAL_SEED_BASE
    from training.run import report as run_report
    from training.run import session as runs

    start = time.perf_counter()
    activation = policy_kwargs(plan.algo, plan.hyperparams)["activation_fn"]
    candidates = _candidates(result, index, steps, activation, HEADS[plan.algo])
    print(f"\nseed {plan.seed}: validating {len(candidates)} snapshot(s)", flush=True)
    curve, best = _validate(plan, candidates)
    _save_models(plan, candidates, best)
    rollout = rollout_size(plan.n_envs, plan.hyperparams)[0]
    n_updates = updates_per_rollout(plan.algo, plan.hyperparams)
    point = (
        curve[best]
        if curve
        else {"timesteps": steps.timesteps, "n_updates": steps.timesteps // rollout * n_updates}
    )
    training = _training_section(plan, result, steps, point, n_seeds)
    training.update(runs.trained_env(plan, result.env_config))
    if steps.timesteps != plan.total_timesteps:
        training["timesteps_note"] = runs.collection_step(plan)[1]
    runs.write_run_config(plan, trained=training)
    (plan.run_dir / "learning_curve.json").write_text(json.dumps(curve, indent=2))
    document = run_report.evaluate_run(
        plan.run_dir, episodes=plan.final_episodes, seed_base=EVAL_SEED_BASE,
        out_dir=plan.run_dir, progress=plan.progress, training=training,
    )  # fmt: skip
    document["training"]["evaluation_time_s"] = time.perf_counter() - start
    run_report.write_run_report(document, plan.run_dir)
    return plan.run_dir


def train_runs(plans: Sequence[Any]) -> list[Path]:
    """``train.py --backend jax``: every seed in one call, then a run folder per seed."""
    from training.run import session as runs

    for plan in plans:
        plan.run_dir.mkdir(parents=True, exist_ok=True)
        runs.write_run_config(plan)
    for note in runs.plan_notes(plans[0]):
        print(f"note: {note}", flush=True)
    result, steps = train_plans(plans)
    return [write_run(plan, result, i, steps, len(plans)) for i, plan in enumerate(plans)]
