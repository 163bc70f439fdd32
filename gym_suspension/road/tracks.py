"""The road of a vehicle's episode: one random-phase profile per track."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gym_suspension.road.random_phase import RoadProfile

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class TrackRoads:
    """Track t's road is ``x_r(t) = sum_j amplitudes[j] sin(frequencies[j] t + phases[t, j])``.

    ``frequencies`` (h,) rad/s, ``amplitudes`` (h,) m, ``phases`` (n_tracks, h) rad. Contact
    c of a vehicle sees its track's road delayed by ``offset_c / speed``.
    """

    frequencies: FloatArray
    amplitudes: FloatArray
    phases: FloatArray
    standard: str
    road_class: str
    speed: float
    road_length: float

    def __post_init__(self) -> None:
        phases = np.array(self.phases, dtype=float, ndmin=2)
        if phases.shape[1] != np.size(self.frequencies) or not np.all(np.isfinite(phases)):
            raise ValueError(
                f"phases must be finite with shape (n_tracks, {np.size(self.frequencies)}), "
                f"got {np.shape(self.phases)}"
            )
        phases.setflags(write=False)
        object.__setattr__(self, "phases", phases)

    @property
    def n_tracks(self) -> int:
        return int(self.phases.shape[0])

    def track(self, t: int) -> RoadProfile:
        """Track ``t``'s road as a :class:`RoadProfile` (at the front contact)."""
        return RoadProfile(
            self.frequencies,
            self.amplitudes,
            self.phases[t],
            self.standard,
            self.road_class,
            self.speed,
            self.road_length,
        )

    def height(self, t: npt.ArrayLike, track: int = 0) -> FloatArray:
        """Road height (m) of ``track`` at the front contact at time(s) ``t`` (s)."""
        return self.track(track).height(t)
