"""Test-suite settings: property tests draw the same examples on every run, and the
slowest test files start first.

CI must pass or fail for a reason in the code, not for the luck of a random draw:
hypothesis runs derandomized (its examples derived from each test), so a failure found
once is found again on every machine. Set HYPOTHESIS_PROFILE=explore to draw fresh
random examples.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

try:
    from hypothesis import settings
except ImportError:  # pragma: no cover - the dev extra installs it
    settings = None

if settings is not None:
    settings.register_profile("ci", derandomize=True)
    settings.register_profile("explore", derandomize=False)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


# With `-n 2 --dist loadfile`, pytest-xdist hands whole files to whichever worker is free,
# in collection order. The training files take minutes each and are collected last; run
# first, they overlap with everything else instead of leaving one worker alone at the end.
SLOW_FILES_FIRST = (
    "tests/training/test_sweep.py",
    "tests/training/test_sweep_jax.py",
    "tests/test_readme_commands.py",
    "tests/training/test_train.py",
    "tests/training/test_train_jax.py",
    "tests/gym_suspension/test_functional.py",
    "tests/baselines/test_evaluate.py",
    "tests/training/test_task_references.py",
    "tests/baselines/test_scoring.py",
    "tests/training/test_tune.py",
    "tests/gym_suspension/test_rl_zoo.py",
    "tests/training/test_train_residual.py",
    "tests/training/test_train_vehicles.py",
    "tests/training/test_train_versions.py",
)


def pytest_collection_modifyitems(config: Any, items: list[Any]) -> None:
    """The files of :data:`SLOW_FILES_FIRST` first, in that order; each file's tests and
    the other files keep their order."""
    root = Path(__file__).resolve().parents[1]
    missing = [name for name in SLOW_FILES_FIRST if not (root / name).is_file()]
    if missing:
        raise pytest.UsageError(f"SLOW_FILES_FIRST names files that do not exist: {missing}")
    rank = {name: i for i, name in enumerate(SLOW_FILES_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))
