"""training.sweep.bootstrap: the leaderboard's CIs, computed for all replications at once, equal
rliable's (``get_interval_estimates``, percentile method) on the same data and seed.

The reference is rliable itself, called as the leaderboard called it before: numpy's global
generator seeded with the bootstrap's seed (rliable's stratified bootstrap draws from it).
The draws, the statistics and the percentiles being the same, the CIs are equal to the last
bit, and the tests ask for exactly that.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from training.sweep import bootstrap

pytest.importorskip("rliable")

REPS = 300  # enough to reach every code path, cheap for rliable's one-by-one loop

# A small fixed data set: J/J*-like ratios of 5 and 3 seeds on 2 tasks, and normalised
# scores rounded to 2 decimals so that runs tie within and across algorithms.
RATIOS = np.array([[1.09, 1.31], [1.10, 1.28], [1.08, 1.35], [1.12, 1.30], [1.095, 1.29]])
FEW = np.array([[1.15, 1.40], [1.11, 1.33], [1.13, 1.36]])
NORMALISED_X = np.array([[0.85, 0.97], [0.84, 0.98], [0.85, 0.97], [0.83, 0.96], [0.85, 0.97]])
NORMALISED_Y = np.array([[0.80, 0.95], [0.85, 0.97], [0.79, 0.96]])


def rliable_interval(scores: np.ndarray | list[np.ndarray], func: Callable, reps: int) -> Any:
    """rliable's CI of ``func``, its global generator seeded as the leaderboard did."""
    from rliable import library as rly

    state = np.random.get_state()  # noqa: NPY002 (rliable draws from the global generator)
    np.random.seed(bootstrap.SEED)  # noqa: NPY002
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", "random_state is deprecated", FutureWarning)
            _, intervals = rly.get_interval_estimates(
                {"x": scores},
                func,
                reps=reps,
                confidence_interval_size=bootstrap.CONFIDENCE,
                random_state=np.random.RandomState(bootstrap.SEED),  # noqa: NPY002
            )
    finally:
        np.random.set_state(state)  # noqa: NPY002
    return np.asarray(intervals["x"], dtype=float)


def rliable_iqm_and_mean(scores: np.ndarray) -> np.ndarray:
    from rliable import metrics

    return np.array([metrics.aggregate_iqm(scores), metrics.aggregate_mean(scores)])


@pytest.mark.parametrize(
    "scores",
    [RATIOS[:, :1], RATIOS[:4, :1], RATIOS[:2, :1], RATIOS, np.tile(RATIOS[:, :1], (3, 1))],
    ids=["5 runs", "4 runs", "2 runs", "5 runs 2 tasks", "15 runs"],
)
def test_iqm_and_mean_intervals_equal_rliables(scores: np.ndarray) -> None:
    ours = bootstrap.interval([scores], bootstrap.iqm_and_mean, REPS)
    np.testing.assert_array_equal(ours, rliable_interval(scores, rliable_iqm_and_mean, REPS))
    assert ours.shape == (2, 2)


@pytest.mark.parametrize(
    ("x", "y"),
    [(NORMALISED_X, NORMALISED_Y), (NORMALISED_Y, NORMALISED_X),
     (NORMALISED_X, NORMALISED_X[::-1]), (NORMALISED_X[:, :1], NORMALISED_X[:, :1] - 0.01)],
    ids=["5 over 3 runs", "3 over 5 runs", "the same runs", "one task"],
)  # fmt: skip
def test_probability_of_improvement_intervals_equal_rliables(x: np.ndarray, y: np.ndarray) -> None:
    from rliable import metrics

    ours = bootstrap.interval([x, y], bootstrap.probability_of_improvement, REPS)
    theirs = rliable_interval([x, y], metrics.probability_of_improvement, REPS)
    np.testing.assert_array_equal(ours, theirs)
    # The statistic itself, on the data as they are: rliable's (Mann-Whitney U per task).
    point = bootstrap.probability_of_improvement(x[None], y[None])[0, 0]
    assert point == metrics.probability_of_improvement(x, y)


def test_performance_profile_bands_equal_rliables() -> None:
    taus = np.linspace(1.0, 1.2, 41)
    scores = RATIOS[:, :1]

    def profile(s: np.ndarray) -> np.ndarray:  # the leaderboard's former profile statistic
        return np.mean(s[..., None] <= taus, axis=(0, 1))

    ours = bootstrap.interval([scores], bootstrap.run_profile(taus), REPS)
    np.testing.assert_array_equal(ours, rliable_interval(scores, profile, REPS))
    assert ours.shape == (2, taus.size)


def test_chunks_of_replications_draw_the_same_resamples(monkeypatch: pytest.MonkeyPatch) -> None:
    """A memory-bounded evaluation (many chunks) gives the same CIs as one chunk."""
    whole = bootstrap.interval([RATIOS], bootstrap.iqm_and_mean, REPS)
    pair = bootstrap.interval([FEW, RATIOS], bootstrap.probability_of_improvement, REPS)
    monkeypatch.setattr(bootstrap, "CHUNK_CELLS", 37)
    np.testing.assert_array_equal(bootstrap.interval([RATIOS], bootstrap.iqm_and_mean, REPS), whole)
    chunked = bootstrap.interval([FEW, RATIOS], bootstrap.probability_of_improvement, REPS)
    np.testing.assert_array_equal(chunked, pair)
