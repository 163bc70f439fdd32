"""A car's road inputs have the same bits whatever other cars are synthesised with it.

A car's tables (disturbance, road height and velocity, preview) must not depend on the
batch it is computed in: alone in a one-car env, among all cars of a full reset, or among
a few scattered cars of a partial reset. Both synthesis paths are covered: the inverse FFT
(the default 400 m road) and the direct sum (a 40 m road, whose harmonics lie above the
grid's Nyquist bin). The direct sum used to be one BLAS product whose summation order
depended on the number of cars and on the CPU's kernels (AVX2 and AVX-512 differed).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from gym_suspension.envs.quarter_vector import QuarterCarVectorEnv
from gym_suspension.envs.vector import (
    FullCarVectorEnv,
    HalfCarVectorEnv,
    TrackedVehicleVectorEnv,
)
from gym_suspension.envs.vector import QuarterCarVectorEnv as QuarterCarV1VectorEnv
from gym_suspension.road.random_phase import direct_series, harmonic_frequencies

ROADS = {
    "fft": {"road_length": 60.0, "n_harmonics": 30},  # P = 300 steps, bins below P / 2
    "direct": {"road_length": 40.0},  # 200 harmonics up to 100 Hz: off the 50 Hz grid
}
N = 70  # two blocks of road synthesis (64 + 6 cars)
SEEDS = [1000 + i for i in range(N)]
SCATTERED = np.array([1, 2, 4, 63, 64, N - 1])


def _quarter_tables(env: QuarterCarVectorEnv, car: int) -> dict[str, np.ndarray]:
    t = env._tables
    names = ("disturbance", "height", "velocity", "preview")
    return {k: getattr(t, k)[..., car].copy() for k in names if getattr(t, k) is not None}


def _family_tables(env: Any, car: int) -> dict[str, np.ndarray]:
    names = ("disturbance", "height", "velocity", "preview")
    arrays = {k: getattr(env._tables, k) for k in names}
    return {k: a[..., car].copy() for k, a in arrays.items() if a is not None}


def _assert_same(got: dict[str, np.ndarray], want: dict[str, np.ndarray], what: str) -> None:
    assert got.keys() == want.keys(), what
    for name in want:
        assert np.array_equal(got[name], want[name]), f"{what}: {name} bits differ"


@pytest.mark.parametrize("road", sorted(ROADS))
@pytest.mark.parametrize("obs_mode", ["state", "preview"])
def test_quarter_car_tables_alone_partial_full(road: str, obs_mode: str) -> None:
    kwargs = {"obs_mode": obs_mode, **ROADS[road]}
    full = QuarterCarVectorEnv(N, **kwargs)
    full.reset(seed=0, options={"road_seed": SEEDS})
    partial = QuarterCarVectorEnv(N, **kwargs)
    partial.reset(seed=1)  # other roads everywhere, then the scattered cars re-drawn
    mask = np.zeros(N, dtype=bool)
    mask[SCATTERED] = True
    partial.reset(options={"reset_mask": mask, "road_seed": SEEDS})
    for car in SCATTERED:
        alone = QuarterCarVectorEnv(1, **kwargs)
        alone.reset(seed=0, options={"road_seed": SEEDS[car]})
        want = _quarter_tables(alone, 0)
        _assert_same(_quarter_tables(full, car), want, f"{road} {obs_mode} car {car} full")
        _assert_same(_quarter_tables(partial, car), want, f"{road} {obs_mode} car {car} partial")
        alone.close()
    full.close()
    partial.close()


@pytest.mark.parametrize(
    "cls", [QuarterCarV1VectorEnv, HalfCarVectorEnv, FullCarVectorEnv, TrackedVehicleVectorEnv]
)
@pytest.mark.parametrize("road", sorted(ROADS))
def test_family_tables_alone_partial_full(cls: Any, road: str) -> None:
    kwargs = {"obs_mode": "preview", **ROADS[road]}
    full = cls(N, **kwargs)
    full.reset(seed=0, options={"road_seed": SEEDS})
    partial = cls(N, **kwargs)
    partial.reset(seed=1)
    partial._start(SCATTERED, None, [SEEDS[i] for i in SCATTERED])  # the autoreset's path
    for car in SCATTERED:
        alone = cls(1, **kwargs)
        alone.reset(seed=0, options={"road_seed": SEEDS[car]})
        want = _family_tables(alone, 0)
        what = f"{cls.__name__} {road} car {car}"
        _assert_same(_family_tables(full, car), want, f"{what} full")
        _assert_same(_family_tables(partial, car), want, f"{what} partial")
        alone.close()
    full.close()
    partial.close()


def test_direct_series_column_independent_and_exact() -> None:
    w = harmonic_frequencies(20.0, 40.0, 50)
    rng = np.random.default_rng(3)
    c = rng.normal(size=(50, 9)) + 1j * rng.normal(size=(50, 9))
    every = direct_series(c, w, 0.01, 301)
    for j in range(9):  # one column alone, and inside another batch, gives the same bits
        assert np.array_equal(direct_series(c[:, j : j + 1], w, 0.01, 301)[:, 0], every[:, j])
    assert np.array_equal(direct_series(c[:, 2:7], w, 0.01, 301), every[:, 2:7])
    t = 0.01 * np.arange(301)
    exact = np.array([[np.sum(c[:, j] * np.exp(1j * w * tk)).real for j in range(9)] for tk in t])
    np.testing.assert_allclose(every, exact, rtol=0, atol=1e-12 * np.abs(exact).max())


def test_forced_vector_width_is_read_and_checked() -> None:
    from gym_suspension.physics.kernel import WIDTH_VARIABLE, forced_width

    assert forced_width({}) is None and forced_width({WIDTH_VARIABLE: " "}) is None
    assert forced_width({WIDTH_VARIABLE: "256"}) == 256
    with pytest.raises(ValueError, match="GYM_SUSPENSION_VECTOR_WIDTH must be 512, 256 or 128"):
        forced_width({WIDTH_VARIABLE: "64"})
