"""The on-disk layout of a sweep folder: what every trial file holds, read and written here.

A sweep folder ``OUT`` holds:

- ``sweep.json``: what the sweep is (suite version, the full definition of each task,
  algorithms, seeds, budget override, torch threads); a folder holds one sweep only.
- ``tune/``: the Ray Tune experiment (its state is what :meth:`ray.tune.Tuner.restore`
  resumes from).
- ``trials/TASK__ALGO__seedN/``: one folder per trial: ``trial.json`` (status, attempts,
  the exact ``train.py`` command, the error of a failed attempt, the run's scores),
  ``train.log`` / ``train.err`` (the run's stdout / stderr, appended per attempt) and
  ``run/``, the ``train.py`` run folder (models, ``report.json``, checkpoints, figures).
- With ``backend`` ``jax`` a trial trains every seed in one ``train.py --backend jax
  --seeds 0-(N-1)`` call instead: ``trials/TASK__ALGO__all-seeds/`` holds one run folder
  per seed (``run__SEED``; ``run`` with a single seed) and ``trial.json`` the scores of
  each (``results``, by seed) where an SB3 trial has its run's (``result``).
- ``results.json``, ``leaderboard.json``, ``leaderboard.md``, ``figures/``: written by
  :func:`training.sweep.leaderboard.write_leaderboard`.

This module is a leaf of the training protocol: the sweep driver (:mod:`training.sweep.driver`),
the trial supervisor (:mod:`training.sweep.trial_process`), the searches and the leaderboard all
read the layout from here, and it imports none of them.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from training.protocol.tasks import SUITE_VERSION, Task

REPO = Path(__file__).resolve().parents[2]
TRAIN_SCRIPT = REPO / "train.py"
SPEC_FILE = "sweep.json"
TUNE_NAME = "tune"
TRIALS_DIR = "trials"
TRIAL_FILE = "trial.json"
RUN_NAME = "run"
ALL_SEEDS = "all-seeds"
"""The last part of the name of a trial that trains every seed in one call (``--backend jax``)."""
BACKENDS = ("sb3", "jax")
"""Sweep backends: one ``train.py`` run per seed (SB3), or every seed in one call (JAX)."""
LIBRARIES = {"sb3": "sb3", "jax": "rejax"}
"""The training library of each ``train.py --backend`` (the leaderboard's ``ALGO (LIBRARY)``)."""
INSTALL_HINT = (
    'sweeps need the "sweep" extra (ray[tune], optuna, rliable): '
    'pip install -e ".[train,sweep]" (add -c constraints-cpu.txt on a CPU-only machine)'
)


class SweepError(ValueError):
    """A sweep that cannot start as asked (bad input, foreign folder, no cluster)."""


def require(*modules: str) -> None:
    """Import-check the sweep's optional dependencies; raise with the install hint."""
    import importlib

    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError as e:
            raise ImportError(f"{INSTALL_HINT} (missing: {name}: {e})") from e


def trial_name(task: str, algo: str, seed: int | None) -> str:
    """The folder name of a trial: ``TASK__ALGO__seedN``; ``TASK__ALGO__all-seeds`` for the
    trial that trains every seed at once (seed None, ``--backend jax``)."""
    return f"{task}__{algo}__{ALL_SEEDS if seed is None else f'seed{seed}'}"


def run_library(report: Mapping[str, Any]) -> str:
    """The training library of a run from its ``report.json``: the ``backend`` its training
    section records (``jax``: rejax); a run that records none is an SB3 run."""
    return LIBRARIES[str(report.get("training", {}).get("backend", "sb3"))]


def seed_result(state: Mapping[str, Any], seed: int) -> dict[str, Any] | None:
    """The scores of ``seed``'s run in a finished trial's ``trial.json``: its ``result``, or
    the seed's entry of ``results`` in a trial of every seed."""
    if "results" in state:
        return state["results"].get(str(seed))
    return state.get("result")


@dataclass
class SweepSpec:
    """What a sweep runs: its identity, stored in ``sweep.json``.

    Parameters
    ----------
    tasks : dict of str to Task
        The tasks, in order, with their full definitions.
    algos : list of str
        ``train.py --algo`` values.
    seeds : list of int
        ``train.py --seed`` values (``0 .. n - 1``).
    total_timesteps : int or None
        Budget override for every task; None keeps each task's budget.
    torch_threads : int
        ``train.py --torch-threads`` of every trial.
    backend : str
        ``train.py --backend``: ``sb3`` (a trial per seed) or ``jax`` (a trial per task and
        algorithm that trains every seed in one call).
    suite_version : str
        :data:`training.protocol.tasks.SUITE_VERSION` when the sweep was created.
    """

    tasks: dict[str, Task]
    algos: list[str]
    seeds: list[int]
    total_timesteps: int | None = None
    torch_threads: int = 1
    backend: str = "sb3"
    suite_version: str = SUITE_VERSION
    created: str = field(default_factory=lambda: datetime.now(timezone.utc).isoformat())

    def identity(self) -> dict[str, Any]:
        """Everything that decides the trials and their results (not ``created``)."""
        return {
            "suite_version": self.suite_version,
            "tasks": {name: task.to_dict() for name, task in self.tasks.items()},
            "algos": list(self.algos),
            "seeds": list(self.seeds),
            "total_timesteps": self.total_timesteps,
            "torch_threads": self.torch_threads,
            "backend": self.backend,
        }

    def to_json(self) -> dict[str, Any]:
        return {**self.identity(), "created": self.created}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> SweepSpec:
        return cls(
            tasks={n: Task.from_dict(t) for n, t in data["tasks"].items()},
            algos=list(data["algos"]),
            seeds=[int(s) for s in data["seeds"]],
            total_timesteps=data.get("total_timesteps"),
            torch_threads=int(data.get("torch_threads", 1)),
            backend=str(data.get("backend", "sb3")),  # sweeps before --backend: SB3's
            suite_version=str(data["suite_version"]),
            created=str(data.get("created", "")),
        )

    def trials(self) -> list[tuple[str, str, int]]:
        """Every (task, algo, seed) of the sweep, tasks outermost."""
        return [(t, a, s) for t in self.tasks for a in self.algos for s in self.seeds]

    def trial_seed(self, seed: int) -> int | None:
        """The seed of the trial that trains ``seed``: itself, or None (all seeds, JAX)."""
        return None if self.backend == "jax" else seed

    def budget(self, task: str, algo: str) -> int:
        """Training steps of a trial of ``algo`` on ``task``."""
        return self.total_timesteps or self.tasks[task].budget(algo)

    def train_args(self, task: str, algo: str, seed: int | None) -> list[str]:
        """The ``train.py`` arguments of one trial (seed None: every seed in one call)."""
        return self.tasks[task].train_args(
            algo, self.seeds if seed is None else seed, total_timesteps=self.total_timesteps,
            torch_threads=self.torch_threads, backend=self.backend,
        )  # fmt: skip

    def command(self, task: str, algo: str, seed: int | None, out: Path, python: str) -> list[str]:
        """The ``train.py`` command line of one trial (seed None: every seed in one call)."""
        args = self.train_args(task, algo, seed)
        folder = Path(out) / TRIALS_DIR / trial_name(task, algo, seed)
        return [python, str(TRAIN_SCRIPT), *args, "--out", str(folder), "--run-name", RUN_NAME]


def read_spec(out: Path) -> SweepSpec:
    """The :class:`SweepSpec` stored in ``out/sweep.json``."""
    path = Path(out) / SPEC_FILE
    if not path.is_file():
        raise SweepError(f"{out} holds no {SPEC_FILE}: not a sweep folder")
    return SweepSpec.from_json(json.loads(path.read_text()))


def read_json(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``; empty when the file is missing or half-written."""
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    """Write ``data`` to ``path`` atomically (a reader never sees half a file)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def now() -> str:
    """The current UTC time, ISO 8601 (the time stamps of trial files)."""
    return datetime.now(timezone.utc).isoformat()
