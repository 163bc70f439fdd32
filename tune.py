"""Tune an algorithm's hyperparameters on a task of the suite: Ray Tune, Optuna, ASHA.

    python tune.py --task quarter-state --algo sac --trials 12
    python tune.py --task quarter-state --algo td3 --trials 12 --resume

Each trial is an ordinary train.py run with ``--hyperparams`` sampled by Optuna's TPE
from the algorithm's space (training/sweep/search_space.py); ASHA stops trials whose
validation J/J* falls behind. The record (``search.json``, ``search.md``) goes to
``--out`` (default ``results/tuning/ALGO-TASK``); see training/sweep/tune.py.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from training.sweep.tune import (
    DEFAULT_EVAL_EPISODES,
    DEFAULT_EVAL_FREQ,
    DEFAULT_GRACE_STEPS,
    DEFAULT_SEED,
    run_search,
)


def build_parser() -> argparse.ArgumentParser:
    from training.protocol.tasks import SUITE
    from training.sweep.search_space import SEARCH_SPACES

    p = argparse.ArgumentParser(
        prog="tune.py",
        description="Hyperparameter search (Optuna TPE + ASHA on Ray Tune) of one algorithm "
        "on one task; each trial is a train.py run.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--task", required=True, help=f"task of the suite: {', '.join(SUITE)}")
    p.add_argument(
        "--algo", required=True, type=str.lower, help=f"algorithm: {', '.join(SEARCH_SPACES)}"
    )
    p.add_argument("--trials", type=int, default=12, help="configurations to try")
    p.add_argument(
        "--max-steps", type=int, default=None, help="steps per trial (default: the task's budget)"
    )
    p.add_argument(
        "--grace-steps",
        type=int,
        default=DEFAULT_GRACE_STEPS,
        help="ASHA: no trial is stopped before this many steps",
    )
    p.add_argument("--eval-freq", type=int, default=DEFAULT_EVAL_FREQ, help="validation period")
    p.add_argument(
        "--eval-episodes", type=int, default=DEFAULT_EVAL_EPISODES, help="validation roads"
    )
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="TPE and train.py seed")
    p.add_argument("--out", default=None, help="search folder (default: results/tuning/ALGO-TASK)")
    p.add_argument("--max-concurrent", type=int, default=1, help="trials at once")
    p.add_argument("--address", default=None, help="Ray cluster (default: a local instance)")
    p.add_argument(
        "--time-budget", type=float, default=None, help="stop the search after this many seconds"
    )
    p.add_argument("--resume", action="store_true", help="continue the search in --out")
    p.add_argument("--verbose", type=int, default=1, help="Ray Tune verbosity (0, 1, 2)")
    return p


def main(argv: list[str] | None = None) -> int:
    from training.protocol.trial_files import SweepError

    args = build_parser().parse_args(argv)
    out = Path(args.out or f"results/tuning/{args.algo}-{args.task}")
    try:
        document = run_search(
            out,
            task=args.task,
            algo=args.algo,
            trials=args.trials,
            max_steps=args.max_steps,
            grace_steps=args.grace_steps,
            eval_freq=args.eval_freq,
            eval_episodes=args.eval_episodes,
            seed=args.seed,
            max_concurrent=args.max_concurrent,
            address=args.address,
            resume=args.resume,
            time_budget_s=args.time_budget,
            verbose=args.verbose,
        )
    except (SweepError, ImportError) as e:
        print(f"tune.py: error: {e}", file=sys.stderr)
        return 2
    best = document.get("best")
    print(f"\nsearch record: {out / 'search.json'}, {out / 'search.md'}")
    if best:
        test = best["test"] or {}
        print(
            f"best: trial {best['trial_id']} ({best['stop']}), best validation J/J* "
            f"{best['best_validation_ratio']}, test J/J* {test.get('optimality_ratio')}, "
            f"x {test.get('reference')} {test.get('ratio_to_reference')}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
