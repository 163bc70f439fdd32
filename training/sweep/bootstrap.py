"""rliable's stratified bootstrap CIs, with every replication computed at once.

rliable (:func:`rliable.library.get_interval_estimates`, arch's percentile method) draws
the resampled runs of one replication, calls the statistic on them in Python, and does
so ``reps`` times: 10 000 replications of a probability of improvement (a Mann-Whitney U
per task and replication) take seconds, and rebuilding the leaderboard took minutes.

Here the same estimator is computed on a ``(reps, runs, tasks)`` array of resamples:

- The resampled run indices are rliable's own. With numpy's global generator seeded,
  its stratified bootstrap draws ``np.random.choice(runs, shape)`` for each input
  array in turn, once per replication. That is legacy ``RandomState.randint`` on the
  MT19937 stream, which consumes the stream element by element, so one
  ``RandomState(seed).randint`` call over all replications (or one per replication and
  array when the arrays' run counts differ) yields the very same indices.
- The statistics (:func:`iqm_and_mean`, :func:`probability_of_improvement`,
  :func:`run_profile`) are rliable's, evaluated along the replication axis.
- The interval is arch's percentile interval: the ``100 * alpha`` and
  ``100 * (1 - alpha)`` percentiles of the replications, per statistic.

``tests/training/test_bootstrap.py`` checks that the intervals equal rliable's on the same data
and seed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

SEED = 0
"""Random state of the bootstrap: a leaderboard rebuilt from the same trials is identical."""
CONFIDENCE = 0.95
CHUNK_CELLS = 1 << 22
"""Replications are evaluated in chunks of about this many resampled scores (memory bound)."""

Statistic = Callable[..., np.ndarray]
"""``(reps, runs, tasks)`` resamples, one per input array, to ``(reps, k)`` statistics."""


def _draw(rng: np.random.RandomState, shapes: Sequence[tuple[int, ...]], reps: int) -> list:
    """rliable's resampled run indices of ``reps`` replications: ``(reps, *shape)`` per shape.

    In a replication rliable draws one ``choice(shape[0], shape)`` per array, in order.
    """
    runs = {shape[0] for shape in shapes}
    if len(runs) == 1:  # one range: one call yields the stream of the interleaved calls
        sizes = [int(np.prod(shape)) for shape in shapes]
        flat = rng.randint(0, runs.pop(), size=(reps, sum(sizes)))
        parts = np.split(flat, np.cumsum(sizes)[:-1], axis=1)
        return [p.reshape(reps, *shape) for p, shape in zip(parts, shapes, strict=True)]
    # Different ranges take different numbers of draws (rejection sampling): in order.
    draws = [[rng.randint(0, shape[0], size=shape) for shape in shapes] for _ in range(reps)]
    return [np.stack([d[i] for d in draws]) for i in range(len(shapes))]


def _resample(score: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``score[index[r, i, j], j]`` for every replication r: runs resampled within each task."""
    tasks = np.arange(score.shape[1])
    return score[index, tasks]


def bootstrap_values(
    scores: Sequence[np.ndarray], statistic: Statistic, reps: int, seed: int = SEED
) -> np.ndarray:
    """The statistic of each of ``reps`` stratified bootstrap resamples: ``(reps, k)``.

    ``scores`` are ``(runs, tasks)`` arrays, resampled independently (rliable's
    ``StratifiedBootstrap`` for one, ``StratifiedIndependentBootstrap`` for several).
    """
    arrays = [np.asarray(s, dtype=float) for s in scores]
    shapes = [a.shape for a in arrays]
    rng = np.random.RandomState(seed)  # legacy MT19937: rliable's stream
    per_rep = sum(int(np.prod(s)) for s in shapes) * max(s[0] for s in shapes)
    chunk = max(1, CHUNK_CELLS // per_rep)
    values = []
    for start in range(0, reps, chunk):
        indices = _draw(rng, shapes, min(chunk, reps - start))
        resamples = [_resample(a, i) for a, i in zip(arrays, indices, strict=True)]
        values.append(np.asarray(statistic(*resamples), dtype=float).reshape(len(indices[0]), -1))
    return np.concatenate(values)


def percentile_interval(values: np.ndarray, confidence: float = CONFIDENCE) -> np.ndarray:
    """arch's two-sided percentile interval of ``(reps, k)`` values: ``(2, k)``, low then high."""
    alpha = (1.0 - confidence) / 2
    q = [100 * alpha, 100 * (1.0 - alpha)]  # as arch computes them (the same rounding)
    return np.percentile(values, q, axis=0)


def interval(
    scores: Sequence[np.ndarray], statistic: Statistic, reps: int, seed: int = SEED
) -> np.ndarray:
    """The stratified bootstrap percentile CI of ``statistic``: ``(2, k)``, as rliable's."""
    return percentile_interval(bootstrap_values(scores, statistic, reps, seed))


def iqm_and_mean(samples: np.ndarray) -> np.ndarray:
    """rliable's ``aggregate_iqm`` and ``aggregate_mean`` of each resample: ``(reps, 2)``.

    IQM: the 25 % trimmed mean over runs and tasks (scipy's, per row); mean: the mean
    over tasks of the per-task means over runs.
    """
    from scipy import stats

    reps = samples.shape[0]
    iqm = stats.trim_mean(samples.reshape(reps, -1), proportiontocut=0.25, axis=1)
    mean = np.mean(np.mean(samples, axis=1), axis=1)
    return np.stack([iqm, mean], axis=1)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """rliable's ``probability_of_improvement`` of each resample pair: ``(reps, 1)``.

    Per task the Mann-Whitney ``U`` of X over Y divided by ``runs_x * runs_y``, i.e.
    ``P(X > Y) + P(X = Y) / 2`` (exact: U counts half a win per tie, as the averaged
    ranks do), then the mean over tasks. rliable's shortcut for identical columns, 0.5,
    is what the count gives as well.
    """
    greater = (x[:, :, None, :] > y[:, None, :, :]).sum(axis=(1, 2))
    ties = (x[:, :, None, :] == y[:, None, :, :]).sum(axis=(1, 2))
    per_task = (greater + 0.5 * ties) / (x.shape[1] * y.shape[1])
    return np.mean(per_task, axis=1)[:, None]


def run_profile(taus: np.ndarray) -> Statistic:
    """The statistic of a performance profile: the fraction of runs with score <= tau."""

    def profile(samples: np.ndarray) -> np.ndarray:
        return np.mean(samples[..., None] <= taus, axis=(1, 2))

    return profile
