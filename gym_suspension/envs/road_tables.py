"""The vector env's road tables: every vehicle's episode of road inputs, time first.

:class:`RoadTables` holds the per-step road inputs of every vehicle's episode, laid out
time first so that step k reads one contiguous slice, synthesised by the family's
:func:`~gym_suspension.physics.discrete.vehicle_inputs` (the single env's, so a vehicle's
inputs are the single env's on its road). The tables are filled for any subset of
vehicles, so a partial reset or an autoreset regenerates only the vehicles that reset.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.reset_road import EpisodeScenario, configured_scenario
from gym_suspension.physics.discrete import VehicleInputs, VehicleModel, vehicle_inputs
from gym_suspension.physics.kernel import aligned_empty
from gym_suspension.physics.profile_inputs import scenario_inputs
from gym_suspension.road.scenarios import Scenario

FloatArray = npt.NDArray[np.float64]
Cars = slice | npt.NDArray[np.intp]

ROAD_BLOCK = 64
"""Vehicles whose road inputs are synthesised together: large enough to amortise the FFT
calls, small enough that the temporaries of the blocks in flight (about 200 kB per quarter
car) stay far below the tables themselves."""
MAX_THREADS = 4  # threads that synthesise road blocks concurrently (at most one per core)
ROAD_DTYPES = ("float64", "float32")
"""The ``road_dtype`` choices of the road height and velocity tables."""


def check_road_dtype(value: Any) -> np.dtype[Any]:
    """``road_dtype`` as a numpy dtype (float64 or float32), or a clear error."""
    try:
        dtype = np.dtype(value)
    except TypeError:
        dtype = None
    if isinstance(value, bool) or dtype is None or dtype.name not in ROAD_DTYPES:
        raise ValueError(
            f"road_dtype must be one of {ROAD_DTYPES} (the dtype of the road height and "
            f"velocity tables), got {value!r}"
        )
    return dtype


class RoadTables:
    """Per-step road inputs of every vehicle's episode, time first.

    ``disturbance`` (T + 1, n, num_envs) float64 is the exact per-step input ``d_k``;
    ``height`` and ``velocity`` (T + 1, q, num_envs) of the q contacts are float64, or
    float32 with ``road_dtype=float32`` (synthesised in single precision, 1e-7 of their
    amplitude: they only enter the info, the lift-off flag and the height-sensing
    observations, and the float32 tables keep 4096 quarter cars under 400 MB);
    ``preview`` (T + 1, P * tracks, num_envs) float32 scaled heights in preview mode. Row T
    serves the observation after the last step. The tables pickle without their thread
    pool and per-thread FFT scratch, which are made again when needed.
    """

    def __init__(self, config: VehicleConfig, num_envs: int,
                 road_dtype: npt.DTypeLike = np.float64) -> None:  # fmt: skip
        self.config = config
        T, n, v = config.n_episode_steps + 1, num_envs, config.description
        self.single = np.dtype(road_dtype) == np.float32
        # Aligned to cache lines: the compiled step reads them row by row.
        self.disturbance = aligned_empty((T, v.n_states, n))
        self.height = aligned_empty((T, v.n_contacts, n), road_dtype)
        self.velocity = aligned_empty((T, v.n_contacts, n), road_dtype)
        self.preview: npt.NDArray[np.float32] | None = None
        self.offsets = config.preview_offsets if config.obs_mode == "preview" else None
        if self.offsets is not None:
            P = self.offsets.size * v.n_tracks
            self.preview = np.empty((T, P, n), dtype=np.float32)
        self._work = threading.local()  # each thread's zeroed FFT spectra, kept
        self._nominal_scenario: VehicleInputs | None = None
        self._reset_scenarios: dict[int, VehicleInputs] = {}  # the last fill's other scenarios
        self._pool: ThreadPoolExecutor | None = None

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_work"] = state["_pool"] = None  # threads and thread-locals do not pickle
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._work = threading.local()
        # Unpickled arrays lose the cache-line alignment the compiled step is fastest on.
        for name in ("disturbance", "height", "velocity"):
            setattr(self, name, aligned_copy(getattr(self, name)))

    def rows(self, k: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(d, r, p)`` of step k of every vehicle, float64 (a float32 table converted)."""
        p = self.velocity[k]
        return self.disturbance[k], self.heights(k), p.astype(np.float64) if self.single else p

    def heights(self, k: int) -> FloatArray:
        """The road heights ``r`` of step k of every vehicle, float64."""
        r = self.height[k]
        return r.astype(np.float64) if self.single else r

    def gather(
        self, steps: npt.NDArray[np.int64], cars: npt.NDArray[np.intp]
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(d, r, p)`` at each vehicle's own step (vehicles out of sync), C-ordered float64."""
        d = np.ascontiguousarray(self.disturbance[steps, :, cars].T)
        r = np.ascontiguousarray(self.height[steps, :, cars].T, dtype=np.float64)
        p = np.ascontiguousarray(self.velocity[steps, :, cars].T, dtype=np.float64)
        return d, r, p

    def fill(self, cars: npt.NDArray[np.intp], phases: FloatArray,
             models: Sequence[VehicleModel] | None,
             scenarios: Sequence[EpisodeScenario | None] | None = None) -> None:  # fmt: skip
        """Synthesise the episodes of ``cars`` (phases (tracks, h, c)), block by block.

        ``models`` is one model per car (``param_ranges``: each car's own, one synthesis
        per car) or None (the nominal model, blocks of :data:`ROAD_BLOCK` cars).
        ``scenarios`` is each car's scenario (the reset option ``road``; None: the
        configured one) or None (every car's the configured one); the cars of one scenario
        object are synthesised together. Blocks run on a small thread pool, one per core:
        the heavy steps (the complex exponentials, the FFT, the transposing copies) release
        the GIL, and each block writes its own cars only, so the result does not depend on it.
        """
        configured = configured_scenario(self.config)
        self._reset_scenarios = {}
        if scenarios is None or all(s is None for s in scenarios):
            self._fill_cars(cars, phases, models, configured)
            return
        groups: dict[int, tuple[EpisodeScenario, list[int]]] = {}
        for j, scenario in enumerate(scenarios):
            scenario = configured if scenario is None else scenario
            groups.setdefault(id(scenario), (scenario, []))[1].append(j)
        for scenario, index in groups.values():
            sel = np.asarray(index, dtype=np.intp)
            own = None if models is None else [models[j] for j in index]
            self._fill_cars(cars[sel], phases[:, :, sel], own, scenario)

    def _fill_cars(self, cars: npt.NDArray[np.intp], phases: FloatArray,
                   models: Sequence[VehicleModel] | None,
                   scenario: EpisodeScenario) -> None:  # fmt: skip
        """:meth:`fill` of cars that drive one scenario."""
        size = ROAD_BLOCK if models is None else 1
        blocks = [(cars[b0 : b0 + size], b0) for b0 in range(0, cars.size, size)]
        threads = min(len(blocks), os.cpu_count() or 1, MAX_THREADS)
        if threads <= 1:
            for block, b0 in blocks:
                self._fill_block(block, phases[:, :, b0 : b0 + block.size], models, b0, -1,
                                 scenario)  # fmt: skip
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(MAX_THREADS, thread_name_prefix="road-tables")
        jobs = [
            self._pool.submit(
                self._fill_block,
                block,
                phases[:, :, b0 : b0 + block.size],
                models,
                b0,
                1,
                scenario,
            )  # fmt: skip
            for block, b0 in blocks
        ]
        for job in jobs:
            job.result()

    def _fill_block(
        self,
        block: npt.NDArray[np.intp],
        phases: FloatArray,
        models: Sequence[VehicleModel] | None,
        b0: int,
        workers: int,
        scenario: EpisodeScenario,
    ) -> None:
        config = self.config
        work: dict[Any, Any] = self._work.__dict__.setdefault("buffers", {})  # per thread
        model = config.vehicle_model if models is None else models[b0]
        cars = _as_slice(block)
        # Consecutive cars (every block of a full reset): straight into the tables' columns;
        # scattered ones into block arrays, then gathered in.
        dest = self._block_arrays(block.size) if cars is None else self._columns(cars)
        amplitudes = config.amplitudes if scenario.random_road else np.zeros_like(config.amplitudes)
        vehicle_inputs(model, amplitudes, phases, config.n_episode_steps + 1,
                       self.offsets, workers=workers, work=work,
                       single_precision_road=self.single, out=dest,
                       preview_unit=config.road_rms)  # fmt: skip
        if cars is None:
            self.disturbance[:, :, block] = dest.disturbance
            self.height[:, :, block] = dest.height
            self.velocity[:, :, block] = dest.velocity
            if self.preview is not None and dest.preview is not None:
                self.preview[:, :, block] = dest.preview.reshape(self.preview.shape[:2] + (-1,))
        if scenario.tracks is not None:
            self._add_scenario(block if cars is None else cars, model, scenario.tracks)

    def _add_scenario(self, cars: Any, model: VehicleModel, tracks: Sequence[Scenario]) -> None:
        """Add the scenario's inputs (the same for every car of one model) to ``cars``."""
        config = self.config
        extra = self._scenario_of(model, tracks)
        self.disturbance[:, :, cars] += extra.disturbance[:, :, None]
        self.height[:, :, cars] += extra.height[:, :, None].astype(self.height.dtype)
        self.velocity[:, :, cars] += extra.velocity[:, :, None].astype(self.velocity.dtype)
        if self.preview is not None and extra.preview is not None:
            scaled = extra.preview.reshape(extra.preview.shape[0], -1) / config.road_rms
            self.preview[:, :, cars] += scaled[:, :, None].astype(np.float32)

    def _scenario_of(self, model: VehicleModel, tracks: Sequence[Scenario]) -> VehicleInputs:
        """The inputs of the scenario ``tracks`` on ``model``: the configured scenario's on
        the nominal model computed once (every block and every reset reuses them), any other
        afresh (a car's own drawn model, a reset option's scenario)."""
        config = self.config
        T = config.n_episode_steps + 1
        if model is not config.vehicle_model:
            return scenario_inputs(model, tracks, T, self.offsets)
        if tracks is config.scenario:
            if self._nominal_scenario is None:  # the same arrays if two threads race here
                self._nominal_scenario = scenario_inputs(model, tracks, T, self.offsets)
            return self._nominal_scenario
        extra = self._reset_scenarios.get(id(tracks))  # one fill's, kept for its blocks
        if extra is None:
            extra = scenario_inputs(model, tracks, T, self.offsets)
            self._reset_scenarios[id(tracks)] = extra
        return extra

    def _columns(self, cars: slice) -> VehicleInputs:
        """The tables' (time-first) views of the columns ``cars``."""
        preview = None
        if self.preview is not None:  # (T, P * tracks, B) as (T, P, tracks, B), a view
            T, tracks = self.preview.shape[0], self.config.description.n_tracks
            preview = np.reshape(self.preview[:, :, cars], (T, -1, tracks, cars.stop - cars.start),
                                 copy=False)  # fmt: skip
        return VehicleInputs(height=self.height[:, :, cars], velocity=self.velocity[:, :, cars],
                             disturbance=self.disturbance[:, :, cars], preview=preview)  # fmt: skip

    def _block_arrays(self, count: int) -> VehicleInputs:
        """Destinations of ``count`` cars' inputs, of the tables' dtypes."""
        T, q = self.height.shape[:2]
        preview = None
        if self.preview is not None:
            tracks = self.config.description.n_tracks
            preview = np.empty((T, self.preview.shape[1] // tracks, tracks, count), np.float32)
        return VehicleInputs(
            height=np.empty((T, q, count), dtype=self.height.dtype),
            velocity=np.empty((T, q, count), dtype=self.velocity.dtype),
            disturbance=np.empty((T, self.disturbance.shape[1], count)),
            preview=preview,
        )

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


def aligned_copy(a: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """A C-ordered copy of ``a`` starting at a cache line (see ``aligned_empty``)."""
    out = aligned_empty(a.shape, a.dtype)
    out[...] = a
    return out


def _as_slice(cars: npt.NDArray[np.intp]) -> slice | None:
    """``cars`` as a slice when they are consecutive columns (every block of a full reset),
    else None."""
    if cars.size and cars[-1] - cars[0] == cars.size - 1 and np.all(np.diff(cars) == 1):
        return slice(int(cars[0]), int(cars[-1]) + 1)
    return None
