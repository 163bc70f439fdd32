"""Hyperparameter search of one algorithm on one task: Ray Tune, Optuna's TPE and ASHA.

Each trial is an ordinary ``train.py`` run (the machinery of :mod:`training.sweep.driver`) with
the sampled hyperparameters given as ``--hyperparams`` JSON over the algorithm's preset.
The validation J/J* that ``train.py`` prints every ``eval_freq`` steps is reported to
Tune; ASHA stops trials whose validation J/J* is not among the best ``1/reduction``
at a rung (``grace_steps``, then ``reduction`` times more). A stopped ``train.py`` gets
SIGTERM, saves and evaluates what it trained (its report says ``interrupted``).

Layout of a search folder ``OUT``:

- ``search.json``: the search (task, algorithm, space, budgets, seed) and, once written,
  every trial (its sampled config, the ``--hyperparams`` it ran, steps reached, the last
  and best validation J/J*, the test-road J/J* of its report and its ratio to the task's
  reference, how it ended, wall time) and the best trial;
- ``search.md``: the trials sorted best first and the best config;
- ``trials/TRIAL_ID/``: ``trial.json``, ``train.log``, ``train.err``, ``run/`` (as in a
  sweep); ``tune/``: Ray Tune's experiment state (for ``resume``).

Trials are ranked by the J/J* of their final comparison on the task's test roads (the
full-budget trials first), then by their best validation J/J*.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from training.protocol.tasks import SUITE, Task, run_scores, select_tasks
from training.protocol.trial_files import (
    RUN_NAME,
    TRAIN_SCRIPT,
    TRIAL_FILE,
    TRIALS_DIR,
    SweepError,
    require,
)
from training.sweep.driver import can_restore, ray_session
from training.sweep.search_record import SEARCH_FILE, score_summary, write_record
from training.sweep.search_space import (
    SEARCH_SPACES,
    decode,
    describe_space,
    preset_point,
    tune_space,
)
from training.sweep.trial_process import execute_train_py

TUNE_NAME = "tune"
METRIC = "validation_ratio"
DEFAULT_EVAL_FREQ = 25_000
DEFAULT_EVAL_EPISODES = 2
DEFAULT_GRACE_STEPS = 50_000
DEFAULT_REDUCTION = 3
DEFAULT_SEED = 0
KEEP_CHILDREN = "RAY_kill_child_processes_on_worker_exit"
"""Ray's setting (an environment variable of the instance it starts) that kills a
worker's child processes when the worker exits."""


@dataclass
class SearchSpec:
    """What a search runs: its identity, stored in ``search.json``."""

    task: Task
    algo: str
    trials: int
    max_steps: int
    grace_steps: int
    reduction: int = DEFAULT_REDUCTION
    eval_freq: int = DEFAULT_EVAL_FREQ
    eval_episodes: int = DEFAULT_EVAL_EPISODES
    seed: int = DEFAULT_SEED
    created: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat())

    def identity(self) -> dict[str, Any]:
        """Everything that decides the trials (not ``created``)."""
        return {
            "task": self.task.to_dict(),
            "algo": self.algo,
            "trials": self.trials,
            "max_steps": self.max_steps,
            "grace_steps": self.grace_steps,
            "reduction": self.reduction,
            "eval_freq": self.eval_freq,
            "eval_episodes": self.eval_episodes,
            "seed": self.seed,
            "space": describe_space(self.algo),
        }

    def to_json(self) -> dict[str, Any]:
        return {**self.identity(), "created": self.created}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> SearchSpec:
        keys = ("trials", "max_steps", "grace_steps", "reduction", "eval_freq", "eval_episodes")
        return cls(
            task=Task.from_dict(data["task"]),
            algo=str(data["algo"]),
            **{k: int(data[k]) for k in keys},
            seed=int(data["seed"]),
            created=str(data.get("created", "")),
        )

    def command(self, config: Mapping[str, Any], folder: Path, python: str) -> list[str]:
        """The ``train.py`` command of the trial with the sampled ``config``."""
        overrides, norm_reward = decode(self.algo, config)
        args = self.task.train_args(self.algo, self.seed, total_timesteps=self.max_steps)
        args += ["--eval-freq", str(self.eval_freq), "--eval-episodes", str(self.eval_episodes)]
        args += ["--checkpoint-freq", "0", "--no-tensorboard"]
        args += ["--norm-reward" if norm_reward else "--no-norm-reward"]
        args += ["--hyperparams", json.dumps(overrides, sort_keys=True)]
        return [python, str(TRAIN_SCRIPT), *args, "--out", str(folder), "--run-name", RUN_NAME]


def _count(flag: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise SweepError(f"{flag} must be an integer >= {minimum}, got {value!r}")
    return value


def plan_search(
    out: Path,
    *,
    task: str,
    algo: str,
    trials: int,
    max_steps: int | None = None,
    grace_steps: int = DEFAULT_GRACE_STEPS,
    eval_freq: int = DEFAULT_EVAL_FREQ,
    eval_episodes: int = DEFAULT_EVAL_EPISODES,
    seed: int = DEFAULT_SEED,
    resume: bool = False,
    suite: Mapping[str, Task] = SUITE,
) -> tuple[SearchSpec, bool]:
    """Check the request against ``out``; the spec and whether it resumes a search there.

    Parameters
    ----------
    out : Path
        The search folder (see the module docstring).
    task, algo : str
        A task of ``suite`` and an algorithm of :data:`SEARCH_SPACES`.
    trials : int
        Configurations to try (the first is the algorithm's preset).
    max_steps : int, optional
        Training steps per trial; default the task's budget for ``algo``.
    grace_steps : int
        ASHA's first rung: no trial is stopped before it trained this many steps.
    eval_freq, eval_episodes : int
        Validation every ``eval_freq`` steps on ``eval_episodes`` held-out roads.
    seed : int
        Seed of the TPE sampler and ``train.py --seed`` of every trial.
    resume : bool
        Continue the search stored in ``out``.
    suite : mapping of str to Task
        Where the task name is looked up.

    Raises
    ------
    SweepError
        An unknown task or algorithm (listing those that exist), a count < 1, a grace
        period beyond the budget, a folder that holds something else (another search, a
        sweep, other files), ``resume`` without a search.
    """
    spec = _new_spec(
        task, algo, trials, max_steps, grace_steps, eval_freq, eval_episodes, seed, suite
    )
    return _match_folder(Path(out), spec, resume)


def _new_spec(
    task: str,
    algo: str,
    trials: int,
    max_steps: int | None,
    grace_steps: int,
    eval_freq: int,
    eval_episodes: int,
    seed: int,
    suite: Mapping[str, Task],
) -> SearchSpec:
    """The search the options ask for, each option checked."""
    if algo not in SEARCH_SPACES:
        raise SweepError(
            f"--algo: no search space for {algo!r}; tune.py searches: {', '.join(SEARCH_SPACES)}"
        )
    try:
        (chosen,) = select_tasks([task], suite)
    except ValueError as e:
        raise SweepError(str(e).replace("--tasks", "--task")) from None
    _count("--trials", trials)
    steps = chosen.budget(algo) if max_steps is None else _count("--max-steps", max_steps)
    _count("--grace-steps", grace_steps)
    _count("--eval-freq", eval_freq)
    _count("--eval-episodes", eval_episodes)
    _count("--seed", seed, minimum=0)
    if grace_steps > steps:
        raise SweepError(f"--grace-steps {grace_steps} exceeds --max-steps {steps}")
    return SearchSpec(
        task=chosen,
        algo=algo,
        trials=trials,
        max_steps=steps,
        grace_steps=grace_steps,
        eval_freq=eval_freq,
        eval_episodes=eval_episodes,
        seed=seed,
    )


def _match_folder(out: Path, spec: SearchSpec, resume: bool) -> tuple[SearchSpec, bool]:
    """``spec`` and whether it resumes the search in ``out``; refuses anything else there."""
    path = out / SEARCH_FILE
    if not path.is_file():
        if out.exists() and any(out.iterdir()):
            raise SweepError(
                f"--out {out} is not empty and holds no {SEARCH_FILE}: not a search folder; "
                "choose an empty or new folder"
            )
        if resume:
            raise SweepError(f"--resume: {out} holds no search to resume ({SEARCH_FILE} not found)")
        return spec, False
    stored = json.loads(path.read_text())
    wanted = spec.identity()
    diffs = [k for k in wanted if stored.get(k) != wanted[k]]
    if diffs:
        raise SweepError(
            f"--out {out} holds a different search (it differs in {', '.join(diffs)}); choose "
            "another --out, or give the options it was started with"
        )
    if not resume:
        raise SweepError(f"--out {out} holds this search already: pass --resume to continue it")
    spec.created = str(stored.get("created", ""))
    return spec, True


def make_trainable(spec: SearchSpec, out: Path) -> Any:
    """The Tune function trainable: one ``train.py`` run per sampled config."""
    out = Path(out).resolve()
    data = spec.to_json()

    def train_py_trial(config: dict[str, Any]) -> None:
        from ray import tune

        search = SearchSpec.from_json(data)
        trial_id = tune.get_context().get_trial_id()
        folder = out / TRIALS_DIR / trial_id
        command = search.command(config, folder, sys.executable)
        identity = {"trial_id": trial_id, "config": dict(config)}
        state, document = execute_train_py(command, folder, identity, tune.report)
        scores = run_scores(document, search.task)
        training = document.get("training", {})
        state.update(status="finished", error=None, result=_result(scores, training))
        (folder / TRIAL_FILE).write_text(json.dumps(state, indent=2))
        curve = document.get("learning_curve") or [{}]
        tune.report(
            {
                "final": True,
                "timesteps": training.get("total_timesteps_trained"),
                METRIC: curve[-1].get("optimality_ratio", math.nan),
                "optimality_ratio": scores["optimality_ratio"],
            }
        )

    return train_py_trial


def _result(scores: Mapping[str, Any], training: Mapping[str, Any]) -> dict[str, Any]:
    return {
        **score_summary(scores),
        "timesteps_trained": training.get("total_timesteps_trained"),
        "train_time_s": training.get("train_time_s"),
        "interrupted": bool(training.get("interrupted")),
    }


def run_search(
    out: str | Path,
    *,
    task: str,
    algo: str,
    trials: int,
    max_steps: int | None = None,
    grace_steps: int = DEFAULT_GRACE_STEPS,
    eval_freq: int = DEFAULT_EVAL_FREQ,
    eval_episodes: int = DEFAULT_EVAL_EPISODES,
    seed: int = DEFAULT_SEED,
    max_concurrent: int = 1,
    address: str | None = None,
    resume: bool = False,
    time_budget_s: float | None = None,
    verbose: int = 1,
    suite: Mapping[str, Task] = SUITE,
) -> dict[str, Any]:
    """Run (or resume) a search into ``out``; writes and returns the search record.

    Parameters
    ----------
    out, task, algo, trials, max_steps, grace_steps, eval_freq, eval_episodes, seed, resume, suite
        The search and its folder, as in :func:`plan_search`.
    max_concurrent : int
        Trials at once.
    address : str, optional
        Ray cluster to join; default a local instance.
    time_budget_s : float, optional
        Stop the search (running trials included) after this many seconds.
    verbose : int
        Tune's verbosity.

    Returns
    -------
    dict
        The document of ``search.json``.
    """
    start = time.perf_counter()
    out = Path(out).resolve()
    _count("--max-concurrent", max_concurrent)
    if time_budget_s is not None and not time_budget_s > 0:
        raise SweepError(f"--time-budget must be > 0 seconds, got {time_budget_s!r}")
    spec, resuming = plan_search(
        out, task=task, algo=algo, trials=trials, max_steps=max_steps, grace_steps=grace_steps,
        eval_freq=eval_freq, eval_episodes=eval_episodes, seed=seed, resume=resume, suite=suite,
    )  # fmt: skip
    tune_rows = _fit(spec, out, resuming, address, max_concurrent, time_budget_s, verbose)
    seconds = time.perf_counter() - start
    hit = time_budget_s is not None and seconds >= time_budget_s
    return write_record(out, spec, tune_rows, seconds=seconds, time_budget_hit=hit)


def _fit(
    spec: SearchSpec,
    out: Path,
    resuming: bool,
    address: str | None,
    max_concurrent: int,
    time_budget_s: float | None,
    verbose: int,
) -> dict[str, Any]:
    """Run the search's trials on Ray Tune (``search.json`` first); Tune's result per trial id."""
    require("ray.tune", "optuna")
    from ray import tune

    # A trial that ASHA stops ends its Ray worker; by default Ray then SIGKILLs the
    # worker's children, i.e. train.py before it could report what it trained. Without
    # that, train.py gets SIGTERM (it dies with its parent thread) and reports.
    os.environ.setdefault(KEEP_CHILDREN, "false")
    with ray_session(address, verbose=verbose > 0):
        out.mkdir(parents=True, exist_ok=True)
        if not resuming:
            (out / SEARCH_FILE).write_text(json.dumps(spec.to_json(), indent=2))
        trainable = tune.with_resources(make_trainable(spec, out), {"cpu": 1})
        experiment = out / TUNE_NAME
        if can_restore(experiment, resuming):
            tuner = tune.Tuner.restore(str(experiment), trainable, resume_unfinished=True)
        else:
            tuner = _new_tuner(trainable, spec, out, max_concurrent, time_budget_s, verbose)
        grid = tuner.fit()
        return {r.metrics.get("trial_id"): r for r in grid if r.metrics}


def _new_tuner(
    trainable: Any,
    spec: SearchSpec,
    out: Path,
    max_concurrent: int,
    time_budget_s: float | None,
    verbose: int,
) -> Any:
    """A new search: TPE proposals (the preset first), ASHA stopping on validation."""
    import optuna
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler
    from ray.tune.search import ConcurrencyLimiter
    from ray.tune.search.optuna import OptunaSearch

    sampler = optuna.samplers.TPESampler(
        seed=spec.seed, n_startup_trials=min(5, max(1, spec.trials // 2))
    )
    searcher = OptunaSearch(
        metric=METRIC,
        mode="min",
        sampler=sampler,
        points_to_evaluate=[preset_point(spec.algo)],
    )
    scheduler = ASHAScheduler(
        time_attr="timesteps",
        metric=METRIC,
        mode="min",
        # Above the last validation point (train.py validates the final policy
        # too, after SB3's rounding up of the budget): ASHA stops a trial that
        # reaches max_t, which would cut short the final comparison of a run.
        max_t=spec.max_steps + spec.eval_freq,
        grace_period=spec.grace_steps,
        reduction_factor=spec.reduction,
    )
    tuner = tune.Tuner(
        trainable,
        param_space=tune_space(spec.algo),
        tune_config=tune.TuneConfig(
            search_alg=ConcurrencyLimiter(searcher, max_concurrent=max_concurrent),
            scheduler=scheduler,
            num_samples=spec.trials,
            time_budget_s=time_budget_s,
        ),
        run_config=tune.RunConfig(
            name=TUNE_NAME,
            storage_path=str(out),
            failure_config=tune.FailureConfig(max_failures=0),
            verbose=verbose,
        ),
    )
    return tuner
