"""Run the benchmark: tasks x algorithms x seeds as Ray Tune trials, then the leaderboard.

    python sweep.py                                       # every task and algorithm, 5 seeds
    python sweep.py --tasks quarter-state --algos ppo --seeds 3
    python sweep.py --address auto                        # join a running Ray cluster
    python sweep.py --backend jax --tasks quarter-state   # rejax: a trial trains all seeds
    python sweep.py --aggregate results/sweep             # rebuild the leaderboard only

Each trial is an ordinary ``train.py`` run (its command is in
``OUT/trials/<trial>/trial.json``, so any trial reproduces alone); with ``--backend jax``
a trial is one ``train.py --backend jax --seeds 0-(N-1)`` call per task and algorithm, a
run folder per seed. Results, the
``train.py`` run folders (models, checkpoints, reports) and Tune's experiment state go
under ``--out``; the leaderboard (``leaderboard.json``, ``leaderboard.md``, ``figures/``)
is written there at the end. Run the same command again to resume an interrupted sweep:
finished trials are kept. A failing trial is retried ``--max-failures`` times, then
reported as failed. On a multi-node cluster every node needs this repository at the
same path with the project installed, and ``--out`` on a shared file system.

Needs the ``sweep`` extra: ``pip install -e ".[sweep]"``. The task suite is
:data:`training.protocol.tasks.SUITE` (``--list-tasks`` prints it).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

from training.cli import dataclass_parser, option
from training.protocol.tasks import SUITE, SUITE_VERSION, Task


@dataclass
class SweepArgs:
    """Command-line options of sweep.py (each field is one --flag)."""

    tasks: list[str] | None = option(
        None,
        f"tasks of the suite (version {SUITE_VERSION}): {', '.join(SUITE)}",
        default_help="all; with --resume the sweep's",
        nargs="+",
        metavar="TASK",
    )
    algos: list[str] | None = option(
        None,
        "train.py algorithms (any case)",
        default_help="every algorithm with a preset; with --resume the sweep's",
        nargs="+",
        metavar="ALGO",
    )
    seeds: int | None = option(
        None, "seeds per task and algorithm: 0 .. N-1", default_help="5; with --resume the sweep's"
    )
    total_timesteps: int | None = option(
        None,
        "training steps of every trial instead of each task's budget",
        default_help="each task's budget",
    )
    torch_threads: int | None = option(
        None, "train.py --torch-threads of every trial", default_help="1"
    )
    backend: str | None = option(
        None,
        "train.py --backend: sb3 (a trial per seed) or jax (a trial per task and algorithm "
        "that trains all its seeds in one vmapped call; ppo, sac, td3 on random roads)",
        default_help="sb3; with --resume the sweep's",
        choices=("sb3", "jax"),
    )
    out: str = option(
        "results/sweep", "sweep folder: results, run folders, Tune state, leaderboard"
    )
    address: str | None = option(
        None,
        "Ray cluster to join: auto, HOST:PORT or ray://HOST:PORT",
        default_help="start a local Ray instance",
    )
    max_concurrent: int | None = option(
        None, "at most this many trials at once", default_help="as many as the CPUs allow"
    )
    cpus_per_trial: float = option(1.0, "CPUs reserved for each trial")
    max_failures: int = option(1, "retries of a failing trial before it is reported as failed")
    resume: bool = option(
        False, "continue the sweep stored in --out as it is (its tasks, algorithms, seeds, backend)"
    )
    retry_failed: bool = option(False, "on a resumed sweep, run the failed trials again")
    stop_after: int | None = option(
        None,
        "stop the sweep (as Ctrl-C would) after N trials ended; run again to resume",
        default_help="run every trial",
        metavar="N",
    )
    bootstrap_reps: int = option(10_000, "bootstrap replications of the leaderboard's CIs")
    verbose: int = option(1, "Ray Tune's verbosity: 0 silent, 1 status table, 2 every result")
    aggregate: str | None = option(
        None,
        "only rebuild the leaderboard of the finished trials in DIR: a sweep folder, or a "
        "folder of sweep folders for one leaderboard of them all and each one's own (no Ray "
        "needed)",
        default_help="run the sweep",
        metavar="DIR",
    )
    list_tasks: bool = option(False, "print the task suite and exit")


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser: one option per :class:`SweepArgs` field."""
    return dataclass_parser(
        SweepArgs,
        prog="sweep.py",
        description="Run tasks x algorithms x seeds of the benchmark as Ray Tune trials "
        "(each an ordinary train.py run) and aggregate them into a leaderboard (rliable).",
        negatable=False,
    )


def parse_args(argv: list[str] | None = None) -> SweepArgs:
    return SweepArgs(**vars(build_parser().parse_args(argv)))


def _budgets(task: Task) -> str:
    """``1000000 steps (sac 300000, td3 300000)``: the budget and its per-algorithm changes."""
    extra = ", ".join(f"{algo} {steps}" for algo, steps in task.algo_budgets.items())
    return f"{task.total_timesteps} steps" + (f" ({extra})" if extra else "")


def _print_suite() -> None:
    print(f"task suite version {SUITE_VERSION}:")
    for task in SUITE.values():
        print(
            f"  {task.name}: {task.obs_mode}, {_budgets(task)}, reference "
            f"{task.reference}, {task.test_episodes} test roads - {task.description}"
        )


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.list_tasks:
        _print_suite()
        return 0
    from training.protocol.trial_files import SweepError
    from training.sweep.driver import run_sweep

    try:
        if args.aggregate is not None:
            from training.sweep.leaderboard import write_leaderboard

            board = write_leaderboard(args.aggregate, reps=args.bootstrap_reps)
            print((Path(args.aggregate) / "leaderboard.md").read_text())
            print(f"leaderboard rebuilt from {board['trials']['finished']} finished trials")
            return 0
        outcome = run_sweep(
            args.out,
            tasks=args.tasks,
            algos=args.algos,
            seeds=args.seeds,
            total_timesteps=args.total_timesteps,
            torch_threads=args.torch_threads,
            backend=args.backend,
            address=args.address,
            max_concurrent=args.max_concurrent,
            cpus_per_trial=args.cpus_per_trial,
            max_failures=args.max_failures,
            retry_failed=args.retry_failed,
            resume=args.resume,
            stop_after=args.stop_after,
            bootstrap_reps=args.bootstrap_reps,
            verbose=args.verbose,
        )
    except (SweepError, ValueError, ImportError) as e:
        print(f"sweep.py: error: {e}", file=sys.stderr)
        return 2
    print((outcome.out / "leaderboard.md").read_text())
    total = len(outcome.rows)
    finished, failed = outcome.count("finished"), outcome.count("failed")
    print(
        f"{finished} of {total} trials finished, {failed} failed "
        f"({outcome.seconds:.0f} s); results in {outcome.out}"
    )
    if finished + failed < total:
        print("the sweep stopped before every trial ran: run the same command to resume it")
        return 0 if args.stop_after is not None else 130
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
