"""Roads: the random-phase series of the paper and ISO 8608, scenarios, one profile per track.

- :mod:`~gym_suspension.road.random_phase`: spectra, :class:`RoadProfile`, the harmonic
  series' synthesis (inverse FFT on the grid, term by term off it);
- :mod:`~gym_suspension.road.tracks`: :class:`TrackRoads`, a vehicle's road per track;
- :mod:`~gym_suspension.road.scenarios`: events (bumps, potholes, kerbs, ramps, sines,
  chirps, speed bumps) and measured profiles;
- :mod:`~gym_suspension.road.spec`: the envs' ``road`` option (objects, spec strings, files).
"""

from gym_suspension.road.random_phase import RoadProfile
from gym_suspension.road.tracks import TrackRoads

__all__ = ["RoadProfile", "TrackRoads"]
