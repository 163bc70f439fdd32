"""The work behind train.py: plan a run, train it with SB3, re-evaluate a saved one.

The final comparison against the baselines, and the report it writes, are
:mod:`training.run.report`'s.

Roads: the training cars draw their roads from their own generators (seeded by the run
seed); periodic validation uses road seeds from ``VALIDATION_SEED_BASE`` and the final
comparison road seeds from :data:`baselines.evaluation.common.EVAL_SEED_BASE`, so the agent is
scored on roads it never saw.

``run_config.json`` records everything the final comparison depends on (road seeds, env
options, torch threads, library versions), so :func:`reevaluate_run` (``train.py
--eval-only``) reproduces ``report.json``; it writes into ``RUN/reevaluation/`` and never
touches the run's own report and figures.
"""

from __future__ import annotations

import importlib.util
import json
import math
import platform
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

from baselines.evaluation.common import EVAL_SEED_BASE, ControllerSpec
from baselines.evaluation.metrics import summarize
from baselines.evaluation.options import parse_env_items, road_kwargs
from baselines.evaluation.quarter import quarter_rollouts
from gym_suspension import ENV_ID
from gym_suspension.envs.config import make_vehicle_config
from gym_suspension.envs.quarter_config import make_quarter_config
from gym_suspension.vehicles.registry import resolve_env_id
from training.run.agents import AgentPolicy, algorithm_class
from training.run.presets import (
    TRAINABLE_ALGORITHMS,
    TRAINABLE_ENV_IDS,
    TRAINABLE_OBS_MODES,
    merge_hyperparams,
    parse_hyperparams,
    resolve_preset,
    sb3_kwargs,
)
from training.run.report import (
    DEFAULT_FINAL_EPISODES,
    REEVALUATION_DIR,
    evaluate_run,
    family_env_id,
    final_evaluation_settings,
    read_run_file,
    require_model,
    vehicle_of,
    write_run_report,
)

VALIDATION_SEED_BASE = 2_000_000
DEFAULT_TORCH_THREADS = 1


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
    residual: str | None = None
    """``--residual``: the law the agent's action is added to (:mod:`training.run.residual`)."""
    bc_from: str | None = None
    """``--bc-from``: the law the policy imitates before training (:mod:`training.run.clone`)."""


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


def env_items_with_road(args: Any) -> dict[str, Any]:
    """``--env`` items with ``--road`` as their ``road`` (ValueError if both give one)."""
    items = parse_env_items(args.env)
    road = getattr(args, "road", None)
    if road is not None:
        if "road" in items:
            raise ValueError(
                f"give the road once: --road {road!r} or --env road={items['road']!r}, not both"
            )
        items["road"] = road
    return items


def plan_run(args: Any) -> RunPlan:
    """Validate the command line and resolve presets; raises before any training."""
    algo, env_id = _checked_choices(args)
    env_kwargs = {**road_kwargs(args), **env_items_with_road(args)}
    if "obs_mode" in env_kwargs:
        raise ValueError("give the observation mode with --obs-mode, not --env obs_mode=...")
    vehicle = vehicle_of(env_id, env_kwargs)
    preset = _preset_with_overrides(args, algo, vehicle)
    # Every env option checked now, by the env's own configuration (the id's defaults too).
    if vehicle is None:
        make_quarter_config({**env_kwargs, "obs_mode": args.obs_mode})
    else:
        _, made = resolve_env_id(family_env_id(env_id), env_kwargs)
        make_vehicle_config({**made, "obs_mode": args.obs_mode}, "--env", vehicle)
    total, n_envs, threads, final = _checked_counts(args, preset)
    residual = _check_law_option(args, "residual", env_id, env_kwargs)
    bc_from = _check_law_option(args, "bc_from", env_id, env_kwargs)
    backend = _check_backend(args, algo, preset["hyperparams"], env_kwargs, env_id, n_envs)
    if isinstance(args.seed, bool) or not isinstance(args.seed, int) or args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed!r}")
    run_dir = _new_run_dir(args, env_id, algo)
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
        residual=residual,
        bc_from=bc_from,
    )


def _check_law_option(args: Any, field: str, env_id: str, env_kwargs: dict[str, Any]) -> str | None:
    """A law option (``--residual``, ``--bc-from``) checked: SB3, a law of the obs mode."""
    name = getattr(args, field, None)
    if name is None:
        return None
    option = "--" + field.replace("_", "-")
    if field == "bc_from" and getattr(args, "residual", None) is not None:
        raise ValueError(
            f"--bc-from {name!r} and --residual {args.residual!r} do not combine: a residual "
            "agent starts at its law already (its zero action is the law's)"
        )
    backend = str(getattr(args, "backend", "sb3"))
    if backend != "sb3":
        raise ValueError(
            f"{option} {name!r} needs --backend sb3; --backend {backend} has no {option}"
        )
    from training.run.residual import check_residual

    check_residual(name, env_id, env_kwargs, args.obs_mode, option)
    return str(name)


def _checked_choices(args: Any) -> tuple[str, str]:
    """``--algo``, ``--obs-mode`` and ``--env-id`` checked; the algorithm and the env id."""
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
    return algo, env_id


def _preset_with_overrides(args: Any, algo: str, vehicle: str | None) -> dict[str, Any]:
    """The run's preset, with the ``--hyperparams`` overrides merged into its hyperparams."""
    preset = resolve_preset(algo, args.obs_mode, args.preset, vehicle)
    # --hyperparams: a JSON object over the preset's (nested dicts merged), names checked.
    overrides = parse_hyperparams(getattr(args, "hyperparams", None), algo)
    preset["hyperparams"] = merge_hyperparams(preset["hyperparams"], overrides)
    preset["hyperparams_overrides"] = overrides
    return preset


def _checked_counts(args: Any, preset: Mapping[str, Any]) -> tuple[int, int, int, int]:
    """Every count option checked; the budget, cars, torch threads and test roads."""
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
    return total, n_envs, threads, final


def _new_run_dir(args: Any, env_id: str, algo: str) -> Path:
    """The run folder (``--run-name``, else a name with the time); refuses a non-empty one."""
    name = args.run_name or (
        f"{env_id.split('/')[-1]}-{args.obs_mode}__{algo}__{args.seed}__"
        f"{datetime.now():%Y%m%d-%H%M%S}"
    )
    run_dir = Path(args.out) / name
    if run_dir.exists() and any(run_dir.iterdir()):
        raise ValueError(f"run folder {run_dir} exists and is not empty; pick another --run-name")
    return run_dir


BACKENDS = ("sb3", "jax")
"""train.py's training libraries: Stable-Baselines3 (torch) and rejax (the JAX env)."""


def _check_backend(
    args: Any,
    algo: str,
    hyperparams: dict[str, Any],
    env_kwargs: dict[str, Any],
    env_id: str,
    n_envs: int,
) -> str:
    """``args.backend`` (default sb3), checked: for jax, everything rejax and the JAX env
    cannot do raises now (the JAX env checks its own options), before any training."""
    backend = str(getattr(args, "backend", "sb3"))
    if backend not in BACKENDS:
        raise ValueError(f"--backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "jax":
        from training.run import jax_options

        jax_options.check_supported(algo, hyperparams, env_kwargs)
        jax_options.rollout_size(n_envs, hyperparams)
        jax_options.check_env(family_env_id(env_id), {**env_kwargs, "obs_mode": args.obs_mode})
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
        if args.run_name:
            one.run_name = seed_run_name(args.run_name, seed, len(seeds))
        plans.append(plan_run(one))
    return plans


def seed_run_name(run_name: str, seed: int, n_seeds: int) -> str:
    """The run folder of ``seed`` of a ``--run-name RUN_NAME`` call of ``n_seeds`` seeds:
    ``RUN_NAME__SEED``, or ``RUN_NAME`` itself for a single seed."""
    return f"{run_name}__{seed}" if n_seeds > 1 else run_name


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
            venv = VehicleVecEnv.from_env_id(family_env_id(plan.env_id), plan.n_envs, **kwargs)
        venv.seed(plan.seed)
        venv = VecMonitor(venv)
    else:
        from stable_baselines3.common.env_util import make_vec_env

        venv = make_vec_env(plan.env_id, n_envs=plan.n_envs, seed=plan.seed, env_kwargs=kwargs)
    if plan.residual is not None:  # below VecNormalize: the law sees raw observations
        from training.run.residual import check_residual, residual_vec_env

        law = check_residual(plan.residual, plan.env_id, plan.env_kwargs, plan.obs_mode)
        venv = residual_vec_env(venv, law, plan.residual)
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
    # The compiled and the Python step agree only to rounding.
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
    spec = ControllerSpec(plan.obs_mode, lambda env: agent.bind(env), f"agent ({plan.algo})")
    if plan.residual is None:
        return spec
    from training.run.residual import check_residual, residual_spec

    law = check_residual(plan.residual, plan.env_id, plan.env_kwargs, plan.obs_mode)
    return residual_spec(spec, law, plan.residual)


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
    _start_run(plan)
    venv = make_training_env(plan)
    model = _new_model(plan, venv)
    clone_mse = _warm_start(model, plan, venv)
    write_run_config(plan)
    curve: list[dict[str, Any]] = []
    callbacks = _callbacks(plan, curve)
    validator = callbacks[0]
    start = time.perf_counter()
    interrupted = _learn(model, plan, callbacks)
    _ignore_stop_requests()
    train_time = time.perf_counter() - start
    done = int(model.num_timesteps)
    n_updates = _n_updates(model)
    _save_final_model(model, plan.run_dir)
    last = curve[-1] if curve else None
    if not interrupted and plan.eval_freq and (last is None or last["n_updates"] != n_updates):
        # Score the final policy too, so "best" covers it: the last scheduled point may
        # have come before the last update (PPO validates while it collects a rollout).
        validator.validate()
    chosen = _choose_model(plan.run_dir)
    model_point = validator.best or {"timesteps": done, "n_updates": n_updates}
    training = _training_section(
        plan, done, n_updates, train_time, interrupted, chosen, model_point
    )
    training.update(trained_env(plan, venv.get_attr("config")[0]))
    if plan.bc_from is not None:
        training.update(bc_from=plan.bc_from, bc_mse=clone_mse)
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


def _warm_start(model: Any, plan: RunPlan, venv: Any) -> float | None:
    """``--bc-from``: clone the law into ``model``'s policy; the fit's mean squared error."""
    if plan.bc_from is None:
        return None
    from training.run.clone import BC_STEPS, behaviour_clone
    from training.run.residual import check_residual

    law = check_residual(plan.bc_from, plan.env_id, plan.env_kwargs, plan.obs_mode, "--bc-from")
    mse = behaviour_clone(model, plan.algo, venv, law)
    print(f"behaviour cloning: {BC_STEPS} steps of {plan.bc_from}, fit mse {mse:.3g}", flush=True)
    return mse


def _start_run(plan: RunPlan) -> None:
    """Set torch's threads and every seed, make the run folder, print the plan's notes."""
    import torch

    torch.set_num_threads(plan.torch_threads)
    from stable_baselines3.common.utils import set_random_seed

    set_random_seed(plan.seed)
    plan.run_dir.mkdir(parents=True, exist_ok=True)
    for note in plan_notes(plan):
        print(f"note: {note}", flush=True)


def _new_model(plan: RunPlan, venv: Any) -> Any:
    """The plan's untrained SB3 model on ``venv``."""
    cls = algorithm_class(plan.algo)
    tb = str(plan.run_dir / "tensorboard") if plan.tensorboard else None
    # SB3 edits policy_kwargs in place; the plan keeps the preset as configured.
    return cls(
        "MlpPolicy",
        venv,
        seed=plan.seed,
        device=plan.device,
        verbose=0,
        tensorboard_log=tb,
        **sb3_kwargs(plan.hyperparams, int(venv.action_space.shape[0])),
    )


def _learn(model: Any, plan: RunPlan, callbacks: list[Any]) -> bool:
    """Train the plan's budget; whether an interruption (Ctrl-C, SIGTERM) cut it short."""
    try:
        model.learn(
            plan.total_timesteps, callback=callbacks, progress_bar=plan.progress, tb_log_name="run"
        )
    except KeyboardInterrupt:
        print("\ninterrupted: saving what was trained so far")
        return True
    return False


def _save_final_model(model: Any, run_dir: Path) -> None:
    """final_model.zip, and final_vecnormalize.pkl when the env is normalised."""
    model.save(run_dir / "final_model.zip")
    normalizer = model.get_vec_normalize_env()
    if normalizer is not None:
        normalizer.save(str(run_dir / "final_vecnormalize.pkl"))


def _training_section(
    plan: RunPlan,
    done: int,
    n_updates: int,
    train_time: float,
    interrupted: bool,
    chosen: str,
    model_point: Mapping[str, Any],
) -> dict[str, Any]:
    """The report's ``training`` section of an SB3 run."""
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
    if plan.residual is not None:
        training["residual"] = plan.residual
    return training


def trained_env(plan: RunPlan, config: Any) -> dict[str, Any]:
    """What the report's ``training`` section records of the env the agent trained on: its
    id and the cost weights of its configuration ``config`` (the id's registered defaults
    under the run's options: ``HalfCar-v1``'s, unless ``--env cost_weights=...``)."""
    return {"env_id": plan.env_id, "cost_weights": asdict(config.cost_weights)}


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
    if plan.residual is not None:  # the final comparison scores the agent plus this law
        config["residual"] = plan.residual
    if plan.bc_from is not None:
        config["bc_from"] = plan.bc_from
    if plan.backend == "jax":  # AgentPolicy.load reads the exported policy by this key
        from training.run.jax_options import library_versions
        from training.run.numpy_policy import MODEL_FILE

        config.update(backend="jax", library="rejax")
        config["final_evaluation"]["model"] = MODEL_FILE
        config["versions"].update(library_versions())
    (plan.run_dir / "run_config.json").write_text(json.dumps(config, indent=2))


def validation_summary(plan: RunPlan, spec: ControllerSpec) -> dict[str, Any]:
    """The agent's metrics (mean over the validation roads) on the plan's env."""
    if vehicle_of(plan.env_id, plan.env_kwargs) is None:
        runs = quarter_rollouts({"agent": spec}, plan.env_kwargs, _validation_seeds(plan))
        return summarize(runs.per_episode["agent"])
    from baselines.evaluation import vehicles

    document = vehicles.run_evaluation(
        plan.env_id,
        {"agent": spec},
        plan.env_kwargs,
        episodes=plan.eval_episodes,
        seed_base=VALIDATION_SEED_BASE,
        references=False,  # no clairvoyant semi-active search at every validation
    )
    return document["controllers"]["agent"]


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
    require_model(run_dir)
    config = read_run_file(run_dir / "run_config.json")
    settings = final_evaluation_settings(run_dir)
    n = settings["episodes"] if episodes is None else _positive("--final-episodes", episodes)
    threads = config.get("torch_threads", DEFAULT_TORCH_THREADS)
    threads = _positive("--torch-threads", threads if torch_threads is None else torch_threads)
    _print_reevaluation_notes(run_dir, config, settings, n)
    import torch

    torch.set_num_threads(threads)
    out = run_dir / REEVALUATION_DIR
    document = evaluate_run(
        run_dir,
        episodes=n,
        seed_base=settings["seed_base"],
        out_dir=out,
        progress=progress,
        training=None,
    )
    _print_reproduction(run_dir, out, document)
    return document


def _print_reevaluation_notes(
    run_dir: Path, config: Mapping[str, Any], settings: Mapping[str, Any], n: int
) -> None:
    """Which test roads the re-evaluation scores, and why its numbers may not reproduce."""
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


def _print_reproduction(run_dir: Path, out: Path, document: Mapping[str, Any]) -> None:
    """Where the re-evaluation was written, and whether it reproduced the agent's cost."""
    names = ", ".join(sorted(p.name for p in out.iterdir() if p.is_file()))
    print(f"\nre-evaluation written to {out}/ ({names}); the run's own files are unchanged")
    original = read_run_file(run_dir / "report.json").get("controllers", {}).get("agent")
    if original is not None:
        before = original["mean_cost"]["mean"]
        now = document["controllers"]["agent"]["mean_cost"]["mean"]
        verdict = "reproduced" if now == before else f"differs by {now - before:+.3g}"
        print(f"agent mean cost {now:.6f}, report.json {before:.6f}: {verdict}")
