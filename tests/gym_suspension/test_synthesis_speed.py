"""The faster road synthesis at reset keeps every bit of the old one.

``harmonic_series``, ``vehicle_inputs`` and the vector envs' road tables are compared
with ``np.array_equal`` against a frozen copy of the implementation they replaced (the
gather ``period[:, arange(n) % P]``, then copies into the tables), on every vehicle, both
precisions, the preview, the direct (off-grid) path and partial resets.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import scipy.fft

from gym_suspension.envs.config import make_vehicle_config
from gym_suspension.envs.quarter_vector import QuarterCarVectorEnv
from gym_suspension.envs.vector import (
    FullCarVectorEnv,
    HalfCarVectorEnv,
    TrackedVehicleVectorEnv,
)
from gym_suspension.envs.vector import QuarterCarVectorEnv as QuarterCarV1VectorEnv
from gym_suspension.physics.discrete import VehicleInputs, vehicle_inputs
from gym_suspension.road.random_phase import (
    direct_series,
    fft_period,
    harmonic_frequencies,
    harmonic_series,
)

SHORT = {"road_length": 40.0}  # 200 steps: a road period of 200 steps, 201 rows
VEHICLES = ("quarter", "half", "full", "tracked")
RANDOMISED = {"param_ranges": {"ms": (800.0, 1100.0), "kt": (9e4, 1.1e5)}}


# ----- the frozen reference: the implementation before the direct writes ---------------------
def _old_fft_period(w: np.ndarray, dt: float) -> tuple[int, np.ndarray] | None:
    if w.size == 0 or np.any(w <= 0):
        return None
    w0 = float(np.min(w))
    ratio = w / w0
    if not np.allclose(ratio, np.rint(ratio), rtol=0.0, atol=1e-9):
        return None
    period = 2.0 * math.pi / (w0 * dt)
    n_period = round(period)
    if n_period < 3 or abs(period - n_period) > 1e-9 * period:
        return None
    bins = np.rint(ratio).astype(np.int64)
    if np.any(bins >= n_period / 2):
        return None
    return n_period, bins


def _old_harmonic_series(
    coefficients,
    frequencies,
    dt,
    n_steps,
    *,
    start_time=0.0,
    out=None,
    method="auto",
    single_precision=False,
    workers=None,
    work=None,
):
    c = np.asarray(coefficients)
    w = np.asarray(frequencies, dtype=float)
    if start_time != 0.0:
        c = c * np.exp(1j * w * start_time).reshape((-1,) + (1,) * (c.ndim - 1))
    grid = _old_fft_period(w, dt) if method in ("auto", "fft") else None
    if grid is not None:
        n_period, bins = grid
        batch = c.shape[1:]
        flat = c.reshape(c.shape[0], -1).T
        shape = (flat.shape[0], n_period // 2 + 1)
        dtype = np.complex64 if single_precision else np.complex128
        unique = np.unique(bins).size == bins.size
        if work is not None and unique:
            spectrum = work.get((shape, dtype))
            if spectrum is None:
                spectrum = work[shape, dtype] = np.zeros(shape, dtype=dtype)
        else:
            spectrum = np.zeros(shape, dtype=dtype)
        if unique:
            spectrum[:, bins] = 0.5 * flat
        else:
            np.add.at(spectrum, (slice(None), bins), 0.5 * flat)
        period = scipy.fft.irfft(spectrum, n=n_period, axis=-1, norm="forward", workers=workers)
        index: Any = slice(n_steps) if n_steps <= n_period else np.arange(n_steps) % n_period
        series = period[:, index].T.reshape((n_steps,) + batch)
        if out is None:
            return series
        out[...] = series
        return out
    # Off the grid: the term-by-term direct sum (a BLAS product sums in an order that can
    # depend on the batch; tests/gym_suspension/test_road_determinism.py pins the order).
    series = direct_series(c.reshape(c.shape[0], -1), w, dt, n_steps)
    series = series.reshape((n_steps,) + c.shape[1:])
    if out is None:
        return series
    out[...] = series
    return out


def _old_velocity_coefficients(amplitudes, frequencies, phases):
    shape = (-1,) + (1,) * (np.ndim(phases) - 1)
    aw = (np.asarray(amplitudes, dtype=float) * np.asarray(frequencies, dtype=float)).reshape(shape)
    return aw * np.exp(1j * np.asarray(phases, dtype=float))


def _old_vehicle_inputs(model, amplitudes, phases, n_steps, preview_offsets=None, *,
                        workers=None, work=None, single_precision_road=False):  # fmt: skip
    v = model.vehicle
    phases = np.asarray(phases, dtype=float)
    batch = phases.shape[2:]
    h, q, n, n_tracks = model.frequencies.size, v.n_contacts, v.n_states, v.n_tracks
    flat = phases.reshape(n_tracks, h, -1)
    vel = np.stack([_old_velocity_coefficients(amplitudes, model.frequencies, flat[t])
                    for t in range(n_tracks)])  # fmt: skip
    inv_iw = (-1j / model.frequencies)[:, None, None]
    contact_vel = vel[v.tracks].transpose(1, 0, 2)
    if np.any(model.delays):
        contact_vel = contact_vel * model.contact_phase[:, :, None]
    common: dict[str, Any] = {"workers": workers, "work": work}
    road = _old_harmonic_series(np.concatenate([contact_vel * inv_iw, contact_vel], axis=1),
                                model.frequencies, model.dt, n_steps,
                                single_precision=single_precision_road, **common)  # fmt: skip
    parts = [sum(vel[t][:, None] * model.gains[:, :, t : t + 1] for t in range(n_tracks))]
    n_preview = 0
    if preview_offsets is not None:
        tau = np.asarray(preview_offsets, dtype=float)
        n_preview = tau.size
        shift = np.exp(1j * np.multiply.outer(model.frequencies, tau))
        ahead = (vel.transpose(1, 0, 2) * inv_iw)[:, None] * shift[:, :, None, None]
        parts.append(ahead.reshape(h, n_preview * n_tracks, -1))
    by_time = _old_harmonic_series(parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1),
                                   model.frequencies, model.dt, n_steps, **common)  # fmt: skip

    def part(a, *shape):
        return a.reshape((n_steps, *shape, *batch))

    return VehicleInputs(
        height=part(road[:, :q], q),
        velocity=part(road[:, q:], q),
        disturbance=part(by_time[:, :n], n),
        preview=part(by_time[:, n:], n_preview, n_tracks) if n_preview else None,
    )


def _old_quarter_tables(env: QuarterCarVectorEnv) -> dict[str, np.ndarray]:
    """RoadTables.fill's old copies, from the env's phases and per-car models."""
    config, n = env.config, env.num_envs
    T = config.n_episode_steps + 1
    offsets = config.preview_offsets if config.obs_mode == "preview" else None
    tables = {
        "disturbance": np.empty((T, config.description.n_states, n)),
        "height": np.empty((T, n), np.float32),
        "velocity": np.empty((T, n), np.float32),
    }
    if offsets is not None:
        tables["preview"] = np.empty((T, len(offsets), n), np.float32)
    per_car = env._models is not None and config.param_ranges is not None
    size = 1 if per_car else 64
    for b0 in range(0, n, size):
        b1 = min(n, b0 + size)
        model = env._models[b0] if per_car else config.vehicle_model
        inputs = _old_vehicle_inputs(
            model,
            config.amplitudes,
            env._phases[:, :, b0:b1],
            T,
            offsets,
            workers=1,
            work={},
            single_precision_road=True,
        )
        tables["disturbance"][:, :, b0:b1] = inputs.disturbance
        tables["height"][:, b0:b1] = inputs.height[:, 0]
        tables["velocity"][:, b0:b1] = inputs.velocity[:, 0]
        if offsets is not None:
            tables["preview"][:, :, b0:b1] = inputs.preview[:, :, 0] / config.road_rms
    return tables


def _old_family_tables(env, cars: np.ndarray, tables: dict[str, np.ndarray] | None = None):
    """VehicleVectorEnv._start's old synthesis of ``cars``, block by block, into ``tables``."""
    c, n = env.config, env.num_envs
    T = c.n_episode_steps + 1
    offsets = c.preview_offsets if c.obs_mode == "preview" else None
    if tables is None:
        v = env.vehicle
        tables = {"disturbance": np.empty((T, v.n_states, n)),
                  "height": np.empty((T, v.n_contacts, n)),
                  "velocity": np.empty((T, v.n_contacts, n))}  # fmt: skip
        if offsets is not None:
            tables["preview"] = np.empty((T, offsets.size * v.n_tracks, n), np.float32)
    for b0 in range(0, cars.size, 64):
        block = cars[b0 : b0 + 64]
        inputs = _old_vehicle_inputs(env.model, c.amplitudes, env._phases[:, :, block], T, offsets)
        for name in ("disturbance", "height", "velocity"):
            tables[name][:, :, block] = getattr(inputs, name)
        if offsets is not None:
            P = inputs.preview
            tables["preview"][:, :, block] = P.reshape(T, -1, P.shape[-1]) / c.road_rms
    return tables


def _assert_same(new: np.ndarray, old: np.ndarray, what: str) -> None:
    assert new.dtype == old.dtype and new.shape == old.shape, what
    assert np.array_equal(new, old), f"{what}: the bits moved"


# ----- harmonic_series -------------------------------------------------------------------------
@pytest.mark.parametrize("n_steps", [1, 7, 1999, 2000, 2001, 4001, 4500])
@pytest.mark.parametrize("single_precision", [False, True])
def test_harmonic_series_bits(n_steps: int, single_precision: bool) -> None:
    rng = np.random.default_rng(n_steps)
    w = harmonic_frequencies(20.0, 400.0, 200)
    for shape in ((), (5,), (2, 3)):
        c = rng.normal(size=(200, *shape)) + 1j * rng.normal(size=(200, *shape))
        for start_time in (0.0, 0.37):
            kwargs = {"start_time": start_time, "single_precision": single_precision}
            old = _old_harmonic_series(c, w, 0.01, n_steps, **kwargs)
            _assert_same(harmonic_series(c, w, 0.01, n_steps, **kwargs), old, "series")
            work: dict[Any, Any] = {}
            for _ in range(2):  # a second call reuses the kept spectrum and output
                out = np.full((n_steps, *shape), np.nan, dtype=old.dtype)
                assert harmonic_series(c, w, 0.01, n_steps, out=out, work=work, **kwargs) is out
                _assert_same(out, old, "out")
            # a strided, time-first destination (as the vector env's tables)
            table = np.full((n_steps, *shape, 3), np.nan, dtype=old.dtype)
            harmonic_series(c, w, 0.01, n_steps, out=table[..., 1], work=work, **kwargs)
            _assert_same(table[..., 1], old, "strided out")
    # repeated bins (np.add.at) and the direct sum off the grid
    c = rng.normal(size=(20, 3)) + 1j * rng.normal(size=(20, 3))
    w2 = np.concatenate([w[:10], w[:10]])
    _assert_same(harmonic_series(c, w2, 0.01, n_steps, work={}),
                 _old_harmonic_series(c, w2, 0.01, n_steps, work={}), "repeated bins")  # fmt: skip
    if n_steps <= 2001 and not single_precision:
        _assert_same(harmonic_series(c, w[:20], 0.0137, n_steps),
                     _old_harmonic_series(c, w[:20], 0.0137, n_steps), "direct")  # fmt: skip


def test_fft_period_is_cached_and_returns_a_fresh_array() -> None:
    w = harmonic_frequencies(20.0, 400.0, 200)
    first, again = fft_period(w, 0.01), fft_period(w.copy(), 0.01)
    assert first is not None and again is not None and first[0] == again[0] == 2000
    np.testing.assert_array_equal(first[1], _old_fft_period(w, 0.01)[1])
    first[1][0] = -5  # the caller's copy: the cached grid is untouched
    assert fft_period(w, 0.01)[1][0] == 1
    assert fft_period(w, np.float64(0.01))[0] == 2000
    assert fft_period(w, np.array(0.01))[0] == 2000  # unhashable dt: computed, not cached
    assert fft_period(w, 0.0137) is None


def test_out_shape_errors_name_the_argument() -> None:
    w = harmonic_frequencies(20.0, 400.0, 10)
    c = np.ones((10, 3), dtype=complex)
    with pytest.raises(ValueError, match=r"out must have shape \(50, 3\), got \(50, 4\)"):
        harmonic_series(c, w, 0.01, 50, out=np.empty((50, 4)))
    config = make_vehicle_config({}, "test", "quarter")
    phases = np.zeros((1, config.n_harmonics, 2))
    good = vehicle_inputs(config.vehicle_model, config.amplitudes, phases, 5)
    bad = VehicleInputs(good.height, good.velocity, np.empty((5, 4, 3)), None)
    with pytest.raises(ValueError, match=r"out.disturbance must be an array of shape \(5, 4, 2\)"):
        vehicle_inputs(config.vehicle_model, config.amplitudes, phases, 5, out=bad)
    offsets = config.preview_offsets
    with pytest.raises(ValueError, match="out.preview must be an array of shape"):
        vehicle_inputs(config.vehicle_model, config.amplitudes, phases, 5, offsets, out=good)


# ----- vehicle_inputs --------------------------------------------------------------------------
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_vehicle_inputs_bits(vehicle: str) -> None:
    config = make_vehicle_config({}, "test", vehicle)
    model, a = config.vehicle_model, config.amplitudes
    rng = np.random.default_rng(len(vehicle))
    tracks = model.vehicle.n_tracks
    for n_steps in (1, 1000, 2001, 4500):
        for batch in ((), (9,), (2, 3)):
            phases = rng.uniform(0.0, 2.0 * math.pi, size=(tracks, config.n_harmonics, *batch))
            for single in (False, True):
                for offsets in (None, config.preview_offsets):
                    kw = {"single_precision_road": single}
                    old = _old_vehicle_inputs(model, a, phases, n_steps, offsets, **kw)
                    new = vehicle_inputs(model, a, phases, n_steps, offsets, **kw)
                    # into strided destinations, twice with one work dict (kept buffers)
                    work: dict[Any, Any] = {}
                    for rep in range(2):
                        dest = _strided_like(old)
                        got = vehicle_inputs(
                            model,
                            a,
                            phases,
                            n_steps,
                            offsets,
                            work=work,
                            workers=1 if rep else None,
                            out=dest,
                            **kw,
                        )
                        assert got is dest
                        for name in ("height", "velocity", "disturbance", "preview"):
                            x = getattr(old, name)
                            if x is None:
                                assert getattr(new, name) is None
                                continue
                            what = f"{vehicle} {n_steps} {batch} {single} {name}"
                            _assert_same(getattr(new, name), x, what)
                            _assert_same(getattr(dest, name), x, what + " (out)")
                    if offsets is not None:  # the tables' scaled preview
                        dest = _strided_like(old)
                        vehicle_inputs(model, a, phases, n_steps, offsets, out=dest,
                                       preview_unit=config.road_rms, **kw)  # fmt: skip
                        scaled = (old.preview / config.road_rms).astype(np.float32)
                        _assert_same(dest.preview.astype(np.float32), scaled, "preview_unit")


def _strided_like(inputs: VehicleInputs) -> VehicleInputs:
    """NaN-filled destinations of the inputs' shapes and dtypes, every other column."""

    def like(x: np.ndarray | None) -> np.ndarray | None:
        if x is None:
            return None
        return np.full((*x.shape, 2), np.nan, dtype=x.dtype)[..., 0]

    return VehicleInputs(*(like(getattr(inputs, k)) for k in
                           ("height", "velocity", "disturbance", "preview")))  # fmt: skip


# ----- the vector envs' tables -----------------------------------------------------------------
@pytest.mark.parametrize("obs_mode", ["state", "preview"])
@pytest.mark.parametrize("extra", [{}, RANDOMISED], ids=["nominal", "param_ranges"])
def test_quarter_vector_tables_bits(obs_mode: str, extra: dict[str, Any]) -> None:
    n = 7 if extra else 150  # blocks of 64, 64 and 22 cars
    env = QuarterCarVectorEnv(n, obs_mode=obs_mode, **SHORT, **extra)
    for seed in (0, 3):
        env.reset(seed=seed)
        _compare_quarter(env, f"{obs_mode} {extra} seed {seed}")
    # scattered cars (a partial reset) go through block arrays
    mask = np.zeros(n, dtype=bool)
    mask[[1, 2, 4, n - 1]] = True
    env.reset(options={"reset_mask": mask})
    _compare_quarter(env, f"{obs_mode} {extra} partial")
    # the autoreset after an episode
    action = np.zeros((n, 1), dtype=np.float32)
    for _ in range(env.n_episode_steps + 1):
        env.step(action)
    _compare_quarter(env, f"{obs_mode} {extra} autoreset")
    env.close()


def _compare_quarter(env: QuarterCarVectorEnv, what: str) -> None:
    tables = env._tables
    for name, old in _old_quarter_tables(env).items():
        new = getattr(tables, name)
        if name in ("height", "velocity"):  # the family's tables: (T, q, n), q = 1 contact
            new = new[:, 0]
        _assert_same(new, old, f"{what} {name}")


@pytest.mark.parametrize(
    "cls", [QuarterCarV1VectorEnv, HalfCarVectorEnv, FullCarVectorEnv, TrackedVehicleVectorEnv]
)
@pytest.mark.parametrize("obs_mode", ["state", "preview"])
def test_family_vector_tables_bits(cls, obs_mode: str) -> None:
    env = cls(70, obs_mode=obs_mode, **SHORT)
    for seed in (0, 5):
        env.reset(seed=seed)
        tables = _old_family_tables(env, np.arange(70))
        _compare_family(env, tables, f"{cls.__name__} {obs_mode} seed {seed}")
    cars = np.array([3, 5, 6, 7, 69])  # scattered cars: block arrays, then gathered in
    env._start(cars, None, None)
    _compare_family(env, _old_family_tables(env, cars, tables), f"{cls.__name__} scattered")
    env.close()


def _compare_family(env, tables: dict[str, np.ndarray], what: str) -> None:
    for name, old in tables.items():
        _assert_same(getattr(env._tables, name), old, f"{what} {name}")
