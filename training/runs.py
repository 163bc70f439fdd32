"""The work behind train.py: plan a run, train with SB3, evaluate against the baselines.

Roads: the training cars draw their roads from their own generators (seeded by the run
seed); periodic validation uses road seeds from ``VALIDATION_SEED_BASE`` and the final
comparison road seeds from :data:`baselines.evaluate.EVAL_SEED_BASE`, so the agent is
scored on roads it never saw.

``run_config.json`` records everything the final comparison depends on (road seeds, env
options, torch threads, library versions), so :func:`reevaluate_run` (``train.py
--eval-only``) reproduces ``report.json``; it writes into ``RUN/reevaluation/`` and never
touches the run's own report and figures.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
import platform
import time
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from baselines.evaluate import (
    EVAL_SEED_BASE,
    baseline_controllers,
    limited_controllers,
    markdown_table,
    road_kwargs,
    run_evaluation,
    write_report,
)
from baselines.rollout import ControllerSpec, evaluate_controllers, summarize
from baselines.vehicle_evaluate import parse_env_items
from gym_suspension import ENV_ID, VEHICLE_ENV_IDS
from gym_suspension.envs.config import VehicleConfig, make_vehicle_config
from gym_suspension.envs.quarter_config import EnvConfig, make_config
from training.agents import AgentPolicy, algorithm_class
from training.presets import (
    TRAINABLE_ALGORITHMS,
    TRAINABLE_ENV_IDS,
    TRAINABLE_OBS_MODES,
    merge_hyperparams,
    parse_hyperparams,
    resolve_preset,
    sb3_kwargs,
)

VALIDATION_SEED_BASE = 2_000_000
DEFAULT_FINAL_EPISODES = 10
DEFAULT_TORCH_THREADS = 1
REEVALUATION_DIR = "reevaluation"
"""Sub-folder of a run that receives the output of :func:`reevaluate_run`."""


@dataclass
class RunPlan:
    """A validated training run (everything is checked before any training starts)."""

    algo: str
    obs_mode: str
    env_id: str
    preset: dict[str, Any]
    hyperparams: dict[str, Any]
    env_kwargs: dict[str, Any]
    total_timesteps: int
    n_envs: int
    seed: int
    device: str
    torch_threads: int
    norm_obs: bool
    norm_reward: bool
    run_dir: Path
    eval_freq: int
    eval_episodes: int
    final_episodes: int
    checkpoint_freq: int
    vector: bool
    progress: bool
    tensorboard: bool
    backend: str = "sb3"
    """``sb3`` (Stable-Baselines3, torch) or ``jax`` (rejax on the pure-JAX env)."""


def kernel_threads() -> int:
    """Threads the compiled vector step may use for 1024+ vehicles (1 without it)."""
    from gym_suspension.physics import kernel as vehicle_kernel

    return 1 if vehicle_kernel.compiled is None else int(vehicle_kernel.compiled.threads())


def _positive(name: str, value: Any, *, allow_zero: bool = False) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return value


def plan_run(args: Any) -> RunPlan:
    """Validate the command line and resolve presets; raises before any training."""
    algo = str(args.algo).lower()
    if algo not in TRAINABLE_ALGORITHMS:
        raise ValueError(
            f"--algo must be one of {TRAINABLE_ALGORITHMS} (the algorithms with presets), "
            f"got {args.algo!r}"
        )
    if args.obs_mode not in TRAINABLE_OBS_MODES:
        raise ValueError(
            f"--obs-mode must be one of {TRAINABLE_OBS_MODES} (modes with an analytic "
            f"baseline to compare against), got {args.obs_mode!r}"
        )
    env_id = str(getattr(args, "env_id", ENV_ID))
    if env_id not in TRAINABLE_ENV_IDS:
        raise ValueError(f"--env-id must be one of {TRAINABLE_ENV_IDS}, got {env_id!r}")
    env_kwargs = {**road_kwargs(args), **parse_env_items(args.env)}
    if "obs_mode" in env_kwargs:
        raise ValueError("give the observation mode with --obs-mode, not --env obs_mode=...")
    vehicle = vehicle_of(env_id, env_kwargs)
    preset = resolve_preset(algo, args.obs_mode, args.preset, vehicle)
    # --hyperparams: a JSON object over the preset's (nested dicts merged), names checked.
    overrides = parse_hyperparams(getattr(args, "hyperparams", None), algo)
    preset["hyperparams"] = merge_hyperparams(preset["hyperparams"], overrides)
    preset["hyperparams_overrides"] = overrides
    # Every env option checked now, by the env's own configuration.
    if vehicle is None:
        make_config({**env_kwargs, "obs_mode": args.obs_mode})
    else:
        make_vehicle_config({**env_kwargs, "obs_mode": args.obs_mode}, "--env", vehicle)
    total = args.total_timesteps if args.total_timesteps is not None else preset["total_timesteps"]
    n_envs = args.n_envs if args.n_envs is not None else preset["n_envs"]
    threads = DEFAULT_TORCH_THREADS if args.torch_threads is None else args.torch_threads
    final = DEFAULT_FINAL_EPISODES if args.final_episodes is None else args.final_episodes
    _positive("--total-timesteps", total)
    _positive("--n-envs", n_envs)
    _positive("--torch-threads", threads)
    _positive("--eval-freq", args.eval_freq, allow_zero=True)
    _positive("--eval-episodes", args.eval_episodes)
    _positive("--final-episodes", final)
    _positive("--checkpoint-freq", args.checkpoint_freq, allow_zero=True)
    backend = _check_backend(args, algo, preset["hyperparams"], env_kwargs, vehicle, n_envs)
    if isinstance(args.seed, bool) or not isinstance(args.seed, int) or args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed!r}")
    name = args.run_name or (
        f"{env_id.split('/')[-1]}-{args.obs_mode}__{algo}__{args.seed}__"
        f"{datetime.now():%Y%m%d-%H%M%S}"
    )
    run_dir = Path(args.out) / name
    if run_dir.exists() and any(run_dir.iterdir()):
        raise ValueError(f"run folder {run_dir} exists and is not empty; pick another --run-name")
    return RunPlan(
        algo=algo,
        obs_mode=args.obs_mode,
        env_id=env_id,
        preset=preset,
        hyperparams=preset["hyperparams"],
        env_kwargs=env_kwargs,
        total_timesteps=int(total),
        n_envs=int(n_envs),
        seed=int(args.seed),
        device=args.device,
        torch_threads=int(threads),
        norm_obs=preset["norm_obs"] if args.norm_obs is None else bool(args.norm_obs),
        norm_reward=preset["norm_reward"] if args.norm_reward is None else bool(args.norm_reward),
        run_dir=run_dir,
        eval_freq=int(args.eval_freq),
        eval_episodes=int(args.eval_episodes),
        final_episodes=int(final),
        checkpoint_freq=int(args.checkpoint_freq),
        vector=bool(args.vector),
        progress=bool(args.progress),
        tensorboard=bool(args.tensorboard),
        backend=backend,
    )


BACKENDS = ("sb3", "jax")
"""train.py's training libraries: Stable-Baselines3 (torch) and rejax (the JAX env)."""


def _check_backend(
    args: Any,
    algo: str,
    hyperparams: dict[str, Any],
    env_kwargs: dict[str, Any],
    vehicle: str | None,
    n_envs: int,
) -> str:
    """``args.backend`` (default sb3), checked: for jax, everything rejax and the JAX env
    cannot do raises now (the JAX env checks its own options), before any training."""
    backend = str(getattr(args, "backend", "sb3"))
    if backend not in BACKENDS:
        raise ValueError(f"--backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "jax":
        from training import jax_options

        jax_options.check_supported(algo, hyperparams, env_kwargs)
        jax_options.rollout_size(n_envs, hyperparams)
        jax_options.check_env(vehicle or "quarter", {**env_kwargs, "obs_mode": args.obs_mode})
    return backend


def parse_seeds(text: str | None, default: int) -> list[int]:
    """``--seeds``: ``"0-4"``, ``"0,3,7"`` or a mix (``"0-2,9"``); None gives ``[default]``."""
    if text is None:
        return [default]
    seeds: list[int] = []
    try:
        for part in str(text).split(","):
            first, _, last = part.strip().partition("-")
            seeds += list(range(int(first), int(last or first) + 1))
    except ValueError as e:
        raise ValueError(f"--seeds must look like 0-4 or 0,3,7, got {text!r}") from e
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds must name distinct seeds >= 0, got {text!r}")
    return seeds


def plan_runs(args: Any) -> list[RunPlan]:
    """One plan per seed of ``--seeds`` (else ``--seed``), each with its own run folder.

    With several seeds a ``--run-name`` gets ``__SEED`` appended; the default names hold
    the seed already.
    """
    import copy

    seeds = parse_seeds(getattr(args, "seeds", None), args.seed)
    plans = []
    for seed in seeds:
        one = copy.copy(args)
        one.seed = seed
        if args.run_name and len(seeds) > 1:
            one.run_name = f"{args.run_name}__{seed}"
        plans.append(plan_run(one))
    return plans


def make_training_env(plan: RunPlan) -> Any:
    """SB3 VecEnv of ``n_envs`` cars (the batched numpy env when asked).

    Wrapped in VecNormalize only when observations or rewards are normalised: with both
    off it would pass everything through unchanged, and its (unused) statistics would
    still be saved as if the agent depended on them.
    """
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    kwargs = {**plan.env_kwargs, "obs_mode": plan.obs_mode}
    vehicle = vehicle_of(plan.env_id, plan.env_kwargs)
    if plan.vector:
        from gym_suspension.envs.sb3 import QuarterCarVecEnv, VehicleVecEnv

        if vehicle is None:
            venv = QuarterCarVecEnv(num_envs=plan.n_envs, **kwargs)
        else:
            venv = VehicleVecEnv(vehicle, plan.n_envs, **kwargs)
        venv.seed(plan.seed)
        venv = VecMonitor(venv)
    else:
        from stable_baselines3.common.env_util import make_vec_env

        venv = make_vec_env(plan.env_id, n_envs=plan.n_envs, seed=plan.seed, env_kwargs=kwargs)
    if not (plan.norm_obs or plan.norm_reward):
        return venv
    gamma = plan.hyperparams.get("gamma", 0.99)
    return VecNormalize(venv, norm_obs=plan.norm_obs, norm_reward=plan.norm_reward, gamma=gamma)


def collection_step(plan: RunPlan) -> tuple[int, str]:
    """Timesteps SB3 collects between two budget checks, and why.

    SB3 checks ``total_timesteps`` only between rollouts (PPO) or between collection
    rounds (SAC, TD3), so it trains the budget rounded up to a multiple of this.
    """
    if plan.algo == "ppo":
        n_steps = int(plan.hyperparams.get("n_steps", 2048))
        return plan.n_envs * n_steps, (
            f"PPO trains whole rollouts of {plan.n_envs} cars x {n_steps} steps"
        )
    freq = plan.hyperparams.get("train_freq", 1)
    if isinstance(freq, int):
        return plan.n_envs * freq, (
            f"{plan.algo.upper()} collects {freq} steps per car ({plan.n_envs} cars) "
            "between updates"
        )
    return plan.n_envs, f"{plan.algo.upper()} steps all {plan.n_envs} cars at once"


def expected_timesteps(plan: RunPlan) -> int:
    """The timesteps SB3 will train for ``plan.total_timesteps`` (see :func:`collection_step`)."""
    step, _ = collection_step(plan)
    return math.ceil(plan.total_timesteps / step) * step


def plan_notes(plan: RunPlan) -> list[str]:
    """What the run will do that its options do not say: budget rounding, no updates."""
    notes = []
    expected = expected_timesteps(plan)
    if expected != plan.total_timesteps:
        _, why = collection_step(plan)
        notes.append(f"--total-timesteps {plan.total_timesteps} trains {expected} steps: {why}")
    starts = plan.hyperparams.get("learning_starts")
    if plan.algo != "ppo" and starts is not None and expected <= starts:
        notes.append(
            f"learning_starts={starts} >= the {expected} steps to train: the networks will "
            "never be updated"
        )
    return notes


def software_versions() -> dict[str, Any]:
    """Versions of what the numbers depend on (torch and numpy kernels, SB3, the env)."""
    from importlib import metadata

    versions: dict[str, Any] = {"python": platform.python_version()}
    for dist in ("numpy", "torch", "stable-baselines3", "gymnasium", "gym-suspension"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    # The compiled and the Python step agree only to rounding (README, "Training agents").
    versions["compiled_step"] = (
        importlib.util.find_spec("gym_suspension.physics._kernel") is not None
    )
    return versions


def _n_updates(model: Any) -> int:
    # SB3's train/n_updates counter: gradient steps (SAC, TD3) or epochs (PPO); 0 = untrained.
    return int(getattr(model, "_n_updates", 0))


def agent_spec(model: Any, plan: RunPlan, normalizer: Any) -> ControllerSpec:
    agent = AgentPolicy(
        model,
        algo=plan.algo,
        obs_mode=plan.obs_mode,
        obs_normalizer=normalizer,
        env_kwargs=plan.env_kwargs,
    )
    return ControllerSpec(plan.obs_mode, lambda env: agent.bind(env), f"agent ({plan.algo})")


def _validation_seeds(plan: RunPlan) -> list[int]:
    return list(range(VALIDATION_SEED_BASE, VALIDATION_SEED_BASE + plan.eval_episodes))


def _final_seeds(plan: RunPlan) -> list[int]:
    return list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + plan.final_episodes))


def validation_line(point: Mapping[str, Any], best: Mapping[str, Any]) -> str:
    """One validation point as train.py prints it (stdout, one line per point)."""
    mark = " (new best)" if best is point else ""
    return (
        f"validation at {point['timesteps']} steps ({point['n_updates']} updates): "
        f"J/J* {point['optimality_ratio']:.4f}, mean cost {point['mean_cost']:.4f}; "
        f"best J/J* {best['optimality_ratio']:.4f} at {best['timesteps']} steps{mark}"
    )


def _callbacks(plan: RunPlan, curve: list[dict[str, Any]]) -> list[Any]:
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    class ValidationCallback(BaseCallback):
        """Scores the policy on held-out roads; logs and prints J/J*, keeps the best model."""

        def __init__(self) -> None:
            super().__init__()
            self._next = plan.eval_freq
            self.best: dict[str, Any] | None = None  # the curve point of best_model.zip

        def _on_step(self) -> bool:
            if plan.eval_freq and self.num_timesteps >= self._next:
                self._next += plan.eval_freq
                # An unchanged policy scores the same on the same roads: SB3 updates only
                # between rollouts, and off-policy agents not before learning_starts.
                if not curve or curve[-1]["n_updates"] != _n_updates(self.model):
                    self.validate()
            return True

        def validate(self) -> None:
            normalizer = self.model.get_vec_normalize_env()
            spec = agent_spec(self.model, plan, normalizer)
            summary = validation_summary(plan, spec)
            ratio = summary["optimality_ratio"]["mean"]
            cost = summary["mean_cost"]["mean"]
            self.logger.record("eval/optimality_ratio", ratio)
            self.logger.record("eval/mean_cost", cost)
            # n_updates tells which policy was scored: SB3 calls _on_step while it
            # collects, so a point can come before the update of its own rollout.
            point = {
                "timesteps": int(self.num_timesteps),
                "n_updates": _n_updates(self.model),
                "optimality_ratio": ratio,
                "mean_cost": cost,
            }
            curve.append(point)
            if self.best is None or ratio < self.best["optimality_ratio"]:
                self.best = point
                self.model.save(plan.run_dir / "best_model.zip")
                if normalizer is not None:
                    normalizer.save(str(plan.run_dir / "best_vecnormalize.pkl"))
            # Flushed: a batch job's stdout is a file, block-buffered until exit otherwise.
            print(validation_line(point, self.best), flush=True)

    callbacks: list[Any] = [ValidationCallback()]
    if plan.checkpoint_freq:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(1, plan.checkpoint_freq // plan.n_envs),
                save_path=str(plan.run_dir / "checkpoints"),
                name_prefix="model",
                save_vecnormalize=True,
            )
        )
    return callbacks


def train(plan: RunPlan) -> Path:
    """Train, save, evaluate against every baseline; returns the run folder."""
    import torch

    torch.set_num_threads(plan.torch_threads)
    from stable_baselines3.common.utils import set_random_seed

    set_random_seed(plan.seed)
    plan.run_dir.mkdir(parents=True, exist_ok=True)
    for note in plan_notes(plan):
        print(f"note: {note}", flush=True)
    venv = make_training_env(plan)
    cls = algorithm_class(plan.algo)
    tb = str(plan.run_dir / "tensorboard") if plan.tensorboard else None
    # SB3 edits policy_kwargs in place; the plan keeps the preset as configured.
    model = cls(
        "MlpPolicy",
        venv,
        seed=plan.seed,
        device=plan.device,
        verbose=0,
        tensorboard_log=tb,
        **sb3_kwargs(plan.hyperparams, int(venv.action_space.shape[0])),
    )
    write_run_config(plan)
    curve: list[dict[str, Any]] = []
    callbacks = _callbacks(plan, curve)
    validator = callbacks[0]
    interrupted = False
    start = time.perf_counter()
    try:
        model.learn(
            plan.total_timesteps, callback=callbacks, progress_bar=plan.progress, tb_log_name="run"
        )
    except KeyboardInterrupt:
        interrupted = True
        print("\ninterrupted: saving what was trained so far")
    _ignore_stop_requests()
    train_time = time.perf_counter() - start
    done = int(model.num_timesteps)
    n_updates = _n_updates(model)
    model.save(plan.run_dir / "final_model.zip")
    normalizer = model.get_vec_normalize_env()
    if normalizer is not None:
        normalizer.save(str(plan.run_dir / "final_vecnormalize.pkl"))
    last = curve[-1] if curve else None
    if not interrupted and plan.eval_freq and (last is None or last["n_updates"] != n_updates):
        # Score the final policy too, so "best" covers it: the last scheduled point may
        # have come before the last update (PPO validates while it collects a rollout).
        validator.validate()
    chosen = _choose_model(plan.run_dir)
    model_point = validator.best or {"timesteps": done, "n_updates": n_updates}
    training = {
        "algo": plan.algo,
        "obs_mode": plan.obs_mode,
        "hyperparams": plan.hyperparams,
        "hyperparams_overrides": plan.preset.get("hyperparams_overrides", {}),
        "n_envs": plan.n_envs,
        "seed": plan.seed,
        "total_timesteps_requested": plan.total_timesteps,
        "total_timesteps_trained": done,
        "n_updates": n_updates,
        "train_time_s": train_time,
        "steps_per_s": done / max(train_time, 1e-9),
        "interrupted": interrupted,
        "torch_threads": plan.torch_threads,
        "kernel_threads": kernel_threads(),
        "device": plan.device,
        "vector_env": plan.vector,
        "norm_obs": plan.norm_obs,
        "norm_reward": plan.norm_reward,
        "model": chosen,
        "model_timesteps": int(model_point["timesteps"]),
        "model_n_updates": int(model_point["n_updates"]),
        "warnings": _training_warnings(plan, done, n_updates, model_point, interrupted),
    }
    if done != plan.total_timesteps:
        training["timesteps_note"] = collection_step(plan)[1]
    write_run_config(plan, trained=training)
    (plan.run_dir / "learning_curve.json").write_text(json.dumps(curve, indent=2))
    document = evaluate_run(
        plan.run_dir,
        episodes=plan.final_episodes,
        seed_base=EVAL_SEED_BASE,
        out_dir=plan.run_dir,
        progress=plan.progress,
        training=training,
    )
    document["training"]["wall_time_s"] = time.perf_counter() - start
    write_run_report(document, plan.run_dir)
    venv.close()
    return plan.run_dir


def _ignore_stop_requests() -> None:
    """After training, SIGTERM (train.py's stop request) no longer cuts the run short.

    train.py turns SIGTERM into a KeyboardInterrupt to stop training; one that arrives
    while the run saves and evaluates what it trained is ignored, so the report is written.
    """
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _training_warnings(
    plan: RunPlan,
    done: int,
    n_updates: int,
    model_point: Mapping[str, Any],
    interrupted: bool,
) -> list[str]:
    """What a reader of the report must know before trusting the agent's numbers."""
    warnings = []
    if interrupted:
        warnings.append(
            f"training was interrupted after {done} of {plan.total_timesteps} requested steps"
        )
    if n_updates == 0:
        starts = plan.hyperparams.get("learning_starts")
        why = f" (learning_starts={starts}, {done} steps trained)" if starts is not None else ""
        warnings.append(
            f"the agent never got a gradient update{why}: model.zip is the untrained initial policy"
        )
    elif int(model_point["n_updates"]) == 0:
        warnings.append(
            "model.zip is the untrained initial policy: it scored best on the validation "
            f"roads (at {model_point['timesteps']} steps, before any gradient update); "
            f"final_model.zip holds the policy after {n_updates} updates"
        )
    return warnings


def _choose_model(run_dir: Path) -> str:
    """model.zip: the best validated model if any, else the final one."""
    import shutil

    best = run_dir / "best_model.zip"
    source = best if best.exists() else run_dir / "final_model.zip"
    shutil.copyfile(source, run_dir / "model.zip")
    stats = run_dir / ("best_vecnormalize.pkl" if best.exists() else "final_vecnormalize.pkl")
    if stats.exists():
        shutil.copyfile(stats, run_dir / "vecnormalize.pkl")
    return "best on validation roads" if best.exists() else "final"


def write_run_config(plan: RunPlan, trained: Mapping[str, Any] | None = None) -> None:
    """run_config.json: how the agent was trained and how its final comparison is made.

    Written before training (``total_timesteps_trained`` still null) and again after it.
    """
    config = {
        "algo": plan.algo,
        "obs_mode": plan.obs_mode,
        "env_id": plan.env_id,
        "env_kwargs": plan.env_kwargs,
        "seed": plan.seed,
        "hyperparams": plan.hyperparams,
        "hyperparams_overrides": plan.preset.get("hyperparams_overrides", {}),
        "n_envs": plan.n_envs,
        "total_timesteps_requested": plan.total_timesteps,
        "total_timesteps_expected": expected_timesteps(plan),
        "total_timesteps_trained": None if trained is None else trained["total_timesteps_trained"],
        "n_updates": None if trained is None else trained["n_updates"],
        "norm_obs": plan.norm_obs,
        "norm_reward": plan.norm_reward,
        "vecnormalize": plan.norm_obs or plan.norm_reward,
        "vector_env": plan.vector,
        "device": plan.device,
        "torch_threads": plan.torch_threads,
        "validation": {
            "eval_freq": plan.eval_freq,
            "episodes": plan.eval_episodes,
            "road_seeds": _validation_seeds(plan),
        },
        "final_evaluation": {
            "episodes": plan.final_episodes,
            "road_seeds": _final_seeds(plan),
            "model": "model.zip",
            "deterministic_actions": True,
        },
        "versions": software_versions(),
    }
    if plan.backend == "jax":  # AgentPolicy.load reads the exported policy by this key
        from training.jax_options import library_versions
        from training.numpy_policy import MODEL_FILE

        config.update(backend="jax", library="rejax")
        config["final_evaluation"]["model"] = MODEL_FILE
        config["versions"].update(library_versions())
    (plan.run_dir / "run_config.json").write_text(json.dumps(config, indent=2))


def _read_json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.exists() else {}


def _require_model(run_dir: Path) -> None:
    # model.npz: the exported policy of a --backend jax run.
    if not (run_dir / "model.zip").exists() and not (run_dir / "model.npz").exists():
        raise FileNotFoundError(f"{run_dir} holds no model.zip (not a train.py run folder?)")


def evaluate_run(
    run_dir: Path,
    *,
    episodes: int = DEFAULT_FINAL_EPISODES,
    seed_base: int = EVAL_SEED_BASE,
    out_dir: Path | None = None,
    progress: bool = True,
    training: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Agent of ``run_dir`` vs every baseline and the optimum on unseen roads; writes files.

    Parameters
    ----------
    run_dir
        A train.py run folder (``model.zip``, ``run_config.json``).
    episodes, seed_base
        The test roads: seeds ``seed_base`` .. ``seed_base + episodes - 1``.
    out_dir
        Receives ``report.json``, ``report.md``, ``learning_curve.png`` and
        ``time_history.png`` (replacing earlier ones there); default
        ``run_dir / "reevaluation"``, so the run's own report is only rewritten when
        asked for explicitly.
    progress
        Show a progress bar.
    training
        The report's ``training`` section; default the one of ``run_dir/report.json``.

    Returns
    -------
    dict
        The report document (as in ``report.json``).
    """
    run_dir = Path(run_dir)
    out = run_dir / REEVALUATION_DIR if out_dir is None else Path(out_dir)
    _require_model(run_dir)
    agent = AgentPolicy.load(run_dir)
    agent_spec = ControllerSpec(
        agent.obs_mode, lambda env: agent.bind(env), f"agent ({agent.algo}, {agent.obs_mode})"
    )
    env_id = _read_json(run_dir / "run_config.json").get("env_id", ENV_ID)
    if vehicle_of(env_id, agent.env_kwargs) is not None:
        return _evaluate_vehicle_run(
            run_dir, env_id, agent, agent_spec, episodes, seed_base, out, training
        )
    controllers = dict(baseline_controllers())
    controllers["agent"] = agent_spec
    document = run_evaluation(
        controllers,
        agent.env_kwargs,
        episodes=episodes,
        seed_base=seed_base,
        progress=progress,
        keep_trajectories=True,
        limited=limited_controllers(),  # MPC and J/J*_c join when max_force binds
    )
    trajectories = document.pop("_trajectories")
    document["per_road"] = per_road_costs(trajectories, document["config"]["road_seeds"])
    _attach_training(document, run_dir, training)
    write_run_report(document, out)
    from training import figures as training_figures

    training_figures.learning_curve(document, out / "learning_curve.png")
    training_figures.time_history(document, trajectories, out / "time_history.png")
    print(markdown_table(document))
    _print_standing(document)
    return document


def per_road_costs(trajectories: Mapping[str, Any], road_seeds: list[int]) -> dict[str, Any]:
    """Every controller's mean cost J and J/J* on each test road (the report's ``per_road``).

    ``trajectories[name]`` holds one rollout per seed of ``road_seeds``, in that order.
    """
    controllers = {}
    for name, runs in trajectories.items():
        costs = [float(np.mean(t.cost)) for t in runs]
        controllers[name] = {
            "mean_cost": costs,
            "optimality_ratio": [c / t.optimal_mean_cost for c, t in zip(costs, runs, strict=True)],
        }
    return {"road_seeds": [int(s) for s in road_seeds], "controllers": controllers}


def _attach_training(
    document: dict[str, Any], run_dir: Path, training: Mapping[str, Any] | None
) -> None:
    """The report's training section (default: the run's report.json) and learning curve."""
    if training is None:
        training = _read_json(run_dir / "report.json").get("training", {})
    document["training"] = dict(training)
    curve_path = run_dir / "learning_curve.json"
    document["learning_curve"] = json.loads(curve_path.read_text()) if curve_path.exists() else []


FAMILY_ONLY_OPTIONS = frozenset(f.name for f in dataclasses.fields(VehicleConfig)) - frozenset(
    f.name for f in dataclasses.fields(EnvConfig)
)
"""Env options that only the family's code takes (actuator variants, nonlinear elements)."""


def vehicle_of(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> str | None:
    """The family vehicle a run trains and is evaluated on, None for the quarter car's own path.

    ``"half"``, ``"full"``, ``"tracked"`` for their env ids; ``"quarter"`` for the quarter
    car with an option of :data:`FAMILY_ONLY_OPTIONS` (e.g. ``actuator="semi_active"``),
    whose baselines and references come from the family's evaluation; None for the
    quarter car otherwise (its own evaluation and table).
    """
    for vehicle, vehicle_id in VEHICLE_ENV_IDS.items():
        if env_id == vehicle_id:
            return vehicle
    if env_id == ENV_ID and env_kwargs and FAMILY_ONLY_OPTIONS & set(env_kwargs):
        return "quarter"
    return None


def validation_summary(plan: RunPlan, spec: ControllerSpec) -> dict[str, Any]:
    """The agent's metrics (mean over the validation roads) on the plan's env."""
    if vehicle_of(plan.env_id, plan.env_kwargs) is None:
        metrics, _ = evaluate_controllers(
            {"agent": spec}, plan.env_kwargs, _validation_seeds(plan), progress=False
        )
        return summarize(metrics["agent"])
    from baselines import vehicle_evaluate

    document = vehicle_evaluate.run_evaluation(
        plan.env_id,
        {"agent": spec},
        plan.env_kwargs,
        episodes=plan.eval_episodes,
        seed_base=VALIDATION_SEED_BASE,
        references=False,  # no clairvoyant semi-active search at every validation
    )
    return document["controllers"]["agent"]


def _evaluate_vehicle_run(
    run_dir: Path,
    env_id: str,
    agent: AgentPolicy,
    agent_spec: ControllerSpec,
    episodes: int,
    seed_base: int,
    out: Path,
    training: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """:func:`evaluate_run` for the vehicle family: every vehicle baseline and the agent."""
    from baselines import vehicle_evaluate

    controllers = {**vehicle_evaluate.vehicle_controllers(), "agent": agent_spec}
    limited = vehicle_evaluate.limited_controllers()  # MPC, J*_c replay: when max_force binds
    if vehicle_evaluate.is_semi_active(agent.env_kwargs):  # its laws and both references
        controllers = {**vehicle_evaluate.semi_active_evaluation_controllers(), "agent": agent_spec}
        limited = {}  # MPC commands forces, not dampings
    document = vehicle_evaluate.run_evaluation(
        env_id, controllers, agent.env_kwargs, episodes=episodes, seed_base=seed_base,
        progress=False, limited=limited,
    )  # fmt: skip
    document.pop("_policies", None)
    _attach_training(document, run_dir, training)
    write_run_report(document, out)
    from training import figures as training_figures

    training_figures.learning_curve(document, out / "learning_curve.png")
    print(vehicle_evaluate.markdown_table(document))
    _print_standing(document)
    return document


def final_evaluation_settings(run_dir: Path) -> dict[str, Any]:
    """Test roads of a run's final comparison: ``{"episodes", "seed_base", "source"}``.

    From ``run_config.json``; runs from before it recorded them fall back to the road
    seeds of ``report.json``, then to the default 10 roads.
    """
    run_dir = Path(run_dir)
    recorded = _read_json(run_dir / "run_config.json").get("final_evaluation")
    if recorded:
        seeds, source = recorded["road_seeds"], "run_config.json"
    else:
        seeds = _read_json(run_dir / "report.json").get("config", {}).get("road_seeds")
        source = "report.json"
    if not seeds:
        seeds = list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + DEFAULT_FINAL_EPISODES))
        source = "the default (the run records none)"
    seeds = [int(s) for s in seeds]
    if seeds != list(range(seeds[0], seeds[0] + len(seeds))):
        raise ValueError(
            f"{run_dir / source} lists road seeds {seeds}; the evaluation takes consecutive seeds"
        )
    return {"episodes": len(seeds), "seed_base": seeds[0], "source": source}


def reevaluate_run(
    run_dir: Path,
    *,
    episodes: int | None = None,
    torch_threads: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """``train.py --eval-only``: the run's final comparison again, into ``RUN/reevaluation/``.

    Parameters
    ----------
    run_dir
        A train.py run folder; none of its files is modified.
    episodes
        Test roads; default the run's (so the numbers reproduce ``report.json``).
    torch_threads
        ``torch.set_num_threads``; default the run's.
    progress
        Show a progress bar.

    Returns
    -------
    dict
        The re-evaluation document (as in ``RUN/reevaluation/report.json``).
    """
    run_dir = Path(run_dir)
    _require_model(run_dir)
    config = _read_json(run_dir / "run_config.json")
    settings = final_evaluation_settings(run_dir)
    n = settings["episodes"] if episodes is None else _positive("--final-episodes", episodes)
    threads = config.get("torch_threads", DEFAULT_TORCH_THREADS)
    threads = _positive("--torch-threads", threads if torch_threads is None else torch_threads)
    first = settings["seed_base"]
    print(
        f"re-evaluating {run_dir} on {n} test roads (seeds {first}-{first + n - 1}; the run's "
        f"{settings['episodes']} from {settings['source']})",
        flush=True,
    )
    if n != settings["episodes"]:
        print(
            f"note: --final-episodes {n} is not the run's {settings['episodes']}: the numbers "
            "will not match report.json"
        )
    recorded = config.get("versions", {})
    changed = [
        f"{k} {recorded[k]} -> {v}"
        for k, v in software_versions().items()
        if k in recorded and recorded[k] != v
    ]
    if changed:
        print(f"note: not the run's software ({', '.join(changed)}): numbers may differ slightly")
    import torch

    torch.set_num_threads(threads)
    out = run_dir / REEVALUATION_DIR
    document = evaluate_run(
        run_dir, episodes=n, seed_base=first, out_dir=out, progress=progress, training=None
    )
    names = ", ".join(sorted(p.name for p in out.iterdir() if p.is_file()))
    print(f"\nre-evaluation written to {out}/ ({names}); the run's own files are unchanged")
    original = _read_json(run_dir / "report.json").get("controllers", {}).get("agent")
    if original is not None:
        before = original["mean_cost"]["mean"]
        now = document["controllers"]["agent"]["mean_cost"]["mean"]
        verdict = "reproduced" if now == before else f"differs by {now - before:+.3g}"
        print(f"agent mean cost {now:.6f}, report.json {before:.6f}: {verdict}")
    return document


def write_run_report(document: Mapping[str, Any], out_dir: Path) -> None:
    """report.json / report.md, the Markdown with a section on the training."""
    env_id = document.get("config", {}).get("env_id", ENV_ID)
    if "vehicle" not in document.get("config", {}):  # the quarter car's own evaluation
        write_report(document, out_dir, stem="report")
    else:
        from baselines import vehicle_evaluate

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        public = {k: v for k, v in document.items() if not k.startswith("_")}
        (out / "report.json").write_text(json.dumps(public, indent=2, default=str))
        title = f"# {env_id}: the agent against every analytic baseline\n\n"
        (out / "report.md").write_text(title + vehicle_evaluate.markdown_table(document))
    with (Path(out_dir) / "report.md").open("a") as f:
        f.write(training_markdown(document.get("training", {})))


def training_markdown(training: Mapping[str, Any]) -> str:
    """The "Training" section of report.md: budget, updates, which model, warnings."""
    if not training:
        return ""
    lines = [
        "\n## Training\n",
        f"- {training.get('algo', '?')} on `{training.get('obs_mode', '?')}`, "
        f"{training.get('n_envs', '?')} cars, seed {training.get('seed', '?')}",
    ]
    trained = training.get("total_timesteps_trained", training.get("timesteps"))
    budget = f"- timesteps: {training.get('total_timesteps_requested', '?')} requested, "
    budget += f"{trained} trained"
    if "timesteps_note" in training:
        budget += f" ({training['timesteps_note']})"
    lines.append(budget)
    jax = training.get("backend") == "jax"
    if jax:
        lines.append(
            f"- backend: jax ({training.get('library')}), {training.get('seeds_in_call')} "
            f"seed(s) in one call: {training.get('train_time_s', 0):.1f} s of training, "
            f"{training.get('compile_time_s', 0):.1f} s of compiling"
        )
    if "n_updates" in training:
        kind = "PPO epochs" if jax else "SB3 updates (train/n_updates)"
        lines.append(f"- {kind}: {training['n_updates']}")
    if "model" in training:
        where = ""
        if "model_timesteps" in training:
            where = (
                f" (at {training['model_timesteps']} steps, {training['model_n_updates']} updates)"
            )
        lines.append(f"- {'model.npz' if jax else 'model.zip'}: {training['model']}{where}")
    lines += [f"- **warning:** {w}" for w in training.get("warnings", [])]
    return "\n".join(lines) + "\n"


def _print_standing(document: Mapping[str, Any]) -> None:
    c = document["controllers"]
    agent = c["agent"]["mean_cost"]["mean"]
    lines = [f"\nagent mean cost {agent:.4f}, J/J* {c['agent']['optimality_ratio']['mean']:.3f}"]
    for name in ("lqr", "preview_lq", "optimal_alpha0", "sensor_lqg", "passive"):
        if name in c:
            lines.append(f"  vs {name}: cost ratio {agent / c[name]['mean_cost']['mean']:.3f}")
    for name in ("clipped_lqr", "skyhook_continuous", "active_lqr", "semi_active_best"):
        if name in c:  # semi-active dampers: the laws and both references
            lines.append(f"  vs {name}: cost ratio {agent / c[name]['mean_cost']['mean']:.3f}")
    print("\n".join(lines))
