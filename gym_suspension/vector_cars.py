"""The quarter-car vector env's road tables: every car's episode of road inputs, time first.

:class:`RoadTables` holds the per-step road inputs of every car's episode, laid out time
first so that step k reads one contiguous slice, synthesised by the vehicle family's
:func:`~gym_suspension.vehicles.discrete.vehicle_inputs` (the single env's, so a car's
inputs are the single env's on its road). The tables are filled for any subset of cars,
so an autoreset regenerates only the cars that reset.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.vehicle_config import VehicleConfig
from gym_suspension.vehicle_kernel import aligned_empty
from gym_suspension.vehicles.discrete import VehicleInputs, VehicleModel, vehicle_inputs

FloatArray = npt.NDArray[np.float64]
Cars = slice | npt.NDArray[np.intp]

ROAD_BLOCK = 64
"""Cars whose road inputs are synthesised together: large enough to amortise the FFT
calls, small enough that the temporaries of the blocks in flight (about 200 kB per car)
stay far below the tables themselves."""
MAX_THREADS = 4  # threads that synthesise road blocks concurrently (at most one per core)


class RoadTables:
    """Per-step road inputs of every car's episode, time first.

    ``disturbance`` (T + 1, n, num_envs) float64 is the exact per-step input ``d_k``;
    ``height`` and ``velocity`` (T + 1, num_envs) of the one contact are only reported in
    the info and used for the lift-off flag, so they are stored as float32 (1e-7 of their
    amplitude); ``preview`` (T + 1, P, num_envs) float32 scaled heights in preview mode.
    Row T serves the observation after the last step. The tables pickle without their
    thread pool and per-thread FFT scratch, which are made again when needed.
    """

    def __init__(self, config: VehicleConfig, num_envs: int) -> None:
        self.config = config
        T = config.n_episode_steps + 1
        n = num_envs
        states = config.description.n_states
        self.disturbance = aligned_empty((T, states, n))  # read by the compiled step
        self.height = np.empty((T, n), dtype=np.float32)
        self.velocity = np.empty((T, n), dtype=np.float32)
        self.preview: npt.NDArray[np.float32] | None = None
        self.offsets = config.preview_offsets if config.obs_mode == "preview" else None
        self._work = threading.local()  # each thread's zeroed FFT spectra, kept
        self._pool: ThreadPoolExecutor | None = None
        if self.offsets is not None:
            self.preview = np.empty((T, len(self.offsets), n), dtype=np.float32)

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_work"] = state["_pool"] = None  # threads and thread-locals do not pickle
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._work = threading.local()
        # Unpickled, the disturbance loses the cache-line alignment of the compiled step.
        self.disturbance = aligned_copy(self.disturbance)

    def fill(self, cars: Cars, phases: FloatArray, models: Sequence[VehicleModel] | None) -> None:
        """Synthesise the episodes of ``cars`` (phases (h, c)), block by block.

        ``models`` is one model per car (``param_ranges``: each car's own, one synthesis
        per car) or None (the nominal model, blocks of :data:`ROAD_BLOCK` cars). Blocks run
        on a small thread pool, one per core: the heavy steps (the complex exponentials,
        the FFT, the transposing copies) release the GIL, and each block writes its own
        cars only, so the result does not depend on it.
        """
        count = phases.shape[1]
        size = ROAD_BLOCK if models is None else 1
        blocks = []
        for b0 in range(0, count, size):
            b1 = min(count, b0 + size)
            if isinstance(cars, slice):
                blocks.append((slice(cars.start + b0, cars.start + b1), b0, b1))
            else:
                blocks.append((cars[b0:b1], b0, b1))
        threads = min(len(blocks), os.cpu_count() or 1, MAX_THREADS)
        if threads <= 1:
            for block in blocks:
                self._fill_block(*block, phases, models, workers=-1)
            return
        if self._pool is None:
            self._pool = ThreadPoolExecutor(MAX_THREADS, thread_name_prefix="road-tables")
        jobs = [
            self._pool.submit(self._fill_block, *block, phases, models, workers=1)
            for block in blocks
        ]
        for job in jobs:
            job.result()

    def _fill_block(
        self,
        block: Cars,
        b0: int,
        b1: int,
        phases: FloatArray,
        models: Sequence[VehicleModel] | None,
        workers: int,
    ) -> None:
        config = self.config
        work: dict[Any, Any] = self._work.__dict__.setdefault("buffers", {})  # per thread
        model = config.vehicle_model if models is None else models[b0]
        cars = _as_slice(block)
        if cars is None:  # scattered cars: into block-sized arrays, then gathered in
            dest = self._block_arrays(b1 - b0)
        else:  # straight into the tables (time-first views of these cars' columns)
            preview = None if self.preview is None else self.preview[:, :, None, cars]
            dest = VehicleInputs(
                height=self.height[:, None, cars],
                velocity=self.velocity[:, None, cars],
                disturbance=self.disturbance[:, :, cars],
                preview=preview,
            )
        vehicle_inputs(
            model,
            config.amplitudes,
            phases[None, :, b0:b1],
            config.n_episode_steps + 1,
            self.offsets,
            workers=workers,
            work=work,
            single_precision_road=True,  # stored as float32 anyway
            out=dest,
            preview_unit=config.road_rms,  # the tables hold preview heights / road RMS
        )
        if cars is None:
            self.disturbance[:, :, block] = dest.disturbance
            self.height[:, block] = dest.height[:, 0]
            self.velocity[:, block] = dest.velocity[:, 0]
            if self.preview is not None and dest.preview is not None:
                self.preview[:, :, block] = dest.preview[:, :, 0]

    def _block_arrays(self, count: int) -> VehicleInputs:
        """Destinations of ``count`` cars' inputs, of the tables' dtypes."""
        T = self.config.n_episode_steps + 1
        preview = None
        if self.preview is not None:
            preview = np.empty((T, self.preview.shape[1], 1, count), dtype=np.float32)
        return VehicleInputs(
            height=np.empty((T, 1, count), dtype=np.float32),
            velocity=np.empty((T, 1, count), dtype=np.float32),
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


def _as_slice(cars: Cars) -> slice | None:
    """``cars`` as a slice when they are consecutive columns (every block of a full reset),
    else None."""
    if isinstance(cars, slice):
        return cars
    if cars.size and cars[-1] - cars[0] == cars.size - 1 and np.all(np.diff(cars) == 1):
        return slice(int(cars[0]), int(cars[-1]) + 1)
    return None
