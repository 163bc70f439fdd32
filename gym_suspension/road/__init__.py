"""Roads: the random-phase series of the paper and ISO 8608, and one profile per track.

- :mod:`~gym_suspension.road.random_phase`: spectra, :class:`RoadProfile`, the harmonic
  series' synthesis (inverse FFT on the grid, term by term off it);
- :mod:`~gym_suspension.road.tracks`: :class:`TrackRoads`, a vehicle's road per track.
"""

from gym_suspension.road.random_phase import RoadProfile
from gym_suspension.road.tracks import TrackRoads

__all__ = ["RoadProfile", "TrackRoads"]
