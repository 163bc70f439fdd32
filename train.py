"""Train a Stable-Baselines3 agent on the quarter car and compare it with the analytic optimum.

    python train.py                                   # PPO on `state`, the default preset
    python train.py --obs-mode preview                # PPO with 1 s of road preview
    python train.py --algo sac --total-timesteps 50000
    python train.py --eval-only runs/<run>            # re-evaluate a saved run
    python train.py --backend jax --seeds 0-4         # rejax PPO, 5 seeds in one jitted call

Each run writes a folder ``<out>/<env>__<algo>__<seed>__<time>`` with ``model.zip``
(the best model on the held-out validation roads), ``final_model.zip``,
``run_config.json`` (how the agent was trained and evaluated), ``report.json`` /
``report.md`` (the agent, every analytic baseline and the clairvoyant optimum on the same
unseen roads), ``learning_curve.png``, ``time_history.png``, TensorBoard logs,
checkpoints and, when observations or rewards are normalised, ``vecnormalize.pkl``.
Each validation point is printed as one line on stdout.

``--eval-only RUN`` repeats the final comparison with the run's recorded settings and
writes it to ``RUN/reevaluation/``; the run's own files stay as they are.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gym_suspension import ENV_ID
from training.cli import dataclass_parser, option
from training.run.presets import (
    PRESETS,
    TRAINABLE_ALGORITHMS,
    TRAINABLE_ENV_IDS,
    TRAINABLE_OBS_MODES,
)


@dataclass
class TrainArgs:
    """Command-line options of train.py (each field is one --flag)."""

    env_id: str = option(
        ENV_ID,
        "environment: the quarter car or a vehicle of the family, any version; the half car, "
        "full car and tracked vehicle's v1 (cost weights normalised by the passive RMS) for "
        "new work, v0 to compare with the task suite and committed results",
        choices=TRAINABLE_ENV_IDS,
    )
    algo: str = option(
        "ppo",
        "SB3 algorithm (the algorithms with presets; any case)",
        choices=TRAINABLE_ALGORITHMS,
        type=str.lower,
    )
    obs_mode: str = option(
        "state",
        "observation mode to learn from (each has an analytic baseline to compare against)",
        choices=TRAINABLE_OBS_MODES,
    )
    preset: str | None = option(
        None,
        "hyperparameter preset",
        default_help="ALGO-VEHICLE-OBS_MODE for a vehicle, else ALGO-OBS_MODE, else ALGO-state",
        choices=sorted(PRESETS),
    )
    hyperparams: str | None = option(
        None,
        "JSON object merged over the preset's hyperparameters (nested dicts such as "
        'policy_kwargs key by key), e.g. \'{"learning_rate": 1e-3, "policy_kwargs": '
        "{\"net_arch\": [256, 256]}}'; names are the SB3 constructor's, plus "
        "action_noise_std (SAC/TD3: std of Gaussian exploration noise on the actions)",
        default_help="the preset's as they are",
        metavar="JSON",
    )
    total_timesteps: int | None = option(
        None,
        "environment steps to train; SB3 rounds up to whole rollouts (PPO: n_envs x n_steps)",
        default_help="the preset's",
    )
    n_envs: int | None = option(None, "parallel cars", default_help="the preset's")
    seed: int = option(0, "seed of the agent, the training roads and torch")
    seeds: str | None = option(
        None,
        "several seeds, e.g. 0-4 or 0,3,7, a run folder each: with --backend jax trained in "
        "one vmapped call, with sb3 one after another",
        default_help="--seed",
    )
    backend: str = option(
        "sb3",
        "training library: sb3 (Stable-Baselines3, torch, the numpy env) or jax (rejax PPO "
        "on the pure-JAX env, the whole loop jitted; needs the jax extra and rejax)",
        choices=("sb3", "jax"),
    )
    residual: str | None = option(
        None,
        "a baseline law of the run's observation mode (e.g. lqr) whose action the agent's is "
        "added to before the env clips the sum to the action bound; the report scores the "
        "agent plus the law (SB3 backend)",
        default_help="none: the agent's action alone",
        metavar="LAW",
    )
    bc_from: str | None = option(
        None,
        "a baseline law of the run's observation mode (e.g. lqr) the policy imitates before "
        "training: the law drives the cars, the policy's deterministic action is fitted to "
        "its actions (SB3 backend)",
        default_help="none: the policy starts untrained",
        metavar="LAW",
    )
    device: str = option("cpu", "torch device")
    torch_threads: int | None = option(
        None,
        "torch.set_num_threads",
        default_help="1, the fastest for small MLPs on CPU; with --eval-only the run's",
    )
    norm_obs: bool | None = option(None, "VecNormalize observations", default_help="the preset's")
    norm_reward: bool | None = option(None, "VecNormalize rewards", default_help="the preset's")
    road_standard: str = option("paper", "road standard: paper or iso8608")
    road_class: str = option("D", "road class letter")
    speed: float = option(20.0, "vehicle speed, m/s")
    dt: float = option(0.01, "control period, s")
    env: list[str] = option(
        None,
        "extra env keyword arguments as KEY=JSON, e.g. --env max_force=3000",
        default_help="none",
        nargs="*",
    )
    road: str | None = option(
        None,
        "the road to train and be scored on, as the envs' road keyword takes it (the same "
        "as --env road=SPEC): events such as 'speed_bump(at=10)', on a random road "
        "'iso8608:C+bump(height=0.08,length=0.5,at=50)', or the path of a .csv/.npy/.npz "
        "profile",
        default_help="the random road of --road-standard and --road-class",
        metavar="SPEC",
    )
    out: str = option("runs", "folder that receives the run folder")
    run_name: str | None = option(
        None, "run folder name", default_help="QuarterCar-v0-OBS_MODE__ALGO__SEED__TIME"
    )
    eval_freq: int = option(100_000, "evaluate on the validation roads every this many steps")
    eval_episodes: int = option(3, "validation roads per periodic evaluation")
    final_episodes: int | None = option(
        None,
        "unseen test roads of the final comparison",
        default_help="10; with --eval-only the run's, recorded in its run_config.json",
    )
    checkpoint_freq: int = option(500_000, "save a checkpoint every this many steps (0: never)")
    vector: bool = option(True, "use the batched numpy vector env (else SB3's DummyVecEnv)")
    progress: bool = option(True, "show progress bars")
    tensorboard: bool = option(True, "write TensorBoard logs")
    eval_only: str | None = option(
        None,
        "repeat the final comparison of the saved run RUN into RUN/reevaluation/ and exit "
        "(of the other options only --final-episodes, --torch-threads and --progress apply)",
        default_help="train a new run",
        metavar="RUN",
    )


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser: one option per :class:`TrainArgs` field."""
    return dataclass_parser(
        TrainArgs,
        prog="train.py",
        description="Train an SB3 agent on gym_suspension/QuarterCar-v0 and compare it "
        "with the analytic baselines and the clairvoyant optimum on unseen roads.",
        negatable=True,
    )


def parse_args(argv: list[str] | None = None) -> TrainArgs:
    return TrainArgs(**vars(build_parser().parse_args(argv)))


def _stop_on_sigterm(signum: int, frame: Any) -> None:
    """SIGTERM (a scheduler stopping the run) ends training as Ctrl-C does.

    Training stops, what was trained is saved and evaluated, and the report says it was
    interrupted. Later SIGTERMs are ignored while that happens (SIGKILL still ends it).
    """
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    print("\nSIGTERM: stopping training", flush=True)
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.backend == "jax":
        from training.run.jax_options import avoid_cpu_pool_hang

        avoid_cpu_pool_hang()  # before anything starts JAX's CPU backend
    from training.run import session as training

    try:
        if args.eval_only and args.hyperparams is not None:
            raise ValueError(
                "--hyperparams does not apply to --eval-only: the run is re-evaluated with "
                "the model and hyperparameters it recorded in run_config.json"
            )
        if args.eval_only:
            training.reevaluate_run(
                Path(args.eval_only),
                episodes=args.final_episodes,
                torch_threads=args.torch_threads,
                progress=args.progress,
            )
            return 0
        plans = training.plan_runs(args)
    except (TypeError, ValueError, FileNotFoundError) as e:
        print(f"train.py: error: {e}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    if plans[0].backend == "jax":
        from training.run import jax_backend

        for run_dir in jax_backend.train_runs(plans):
            _print_jax_summary(run_dir)
        return 0
    for plan in plans:
        previous = signal.signal(signal.SIGTERM, _stop_on_sigterm)
        try:
            run_dir = training.train(plan)
        finally:
            signal.signal(signal.SIGTERM, previous)
        print(f"\nrun folder: {run_dir}  ({time.perf_counter() - start:.0f} s)")
        _print_summary(run_dir)
    return 0


def _print_summary(run_dir: Path) -> None:
    summary = json.loads((run_dir / "report.json").read_text())["training"]
    print(
        f"training: {summary['total_timesteps_trained']} steps "
        f"({summary['total_timesteps_requested']} requested), {summary['n_updates']} SB3 "
        f"updates, at {summary['steps_per_s']:.0f} steps/s; model.zip: {summary['model']}"
    )
    for warning in summary["warnings"]:
        print(f"warning: {warning}")


def _print_jax_summary(run_dir: Path) -> None:
    """One --backend jax run: the exact evaluation's standing and the call's timings."""
    report = json.loads((run_dir / "report.json").read_text())
    summary, agent = report["training"], report["controllers"]["agent"]
    print(
        f"\nrun folder: {run_dir}\ntraining (rejax): {summary['total_timesteps_trained']} "
        f"steps ({summary['total_timesteps_requested']} requested), {summary['n_updates']} "
        f"updates, {summary['train_time_s']:.1f} s for {summary['seeds_in_call']} seed(s) "
        f"(+{summary['compile_time_s']:.1f} s compiling); model.npz: {summary['model']}; "
        f"agent mean cost {agent['mean_cost']['mean']:.4f}, J/J* "
        f"{agent['optimality_ratio']['mean']:.4f}"
    )


if __name__ == "__main__":
    sys.exit(main())
