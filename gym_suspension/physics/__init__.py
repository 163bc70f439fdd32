"""The physics of every vehicle: the exact discrete model, the numpy step, the compiled step.

- :mod:`~gym_suspension.physics.discrete`: a
:class:`~gym_suspension.vehicles.description.LinearVehicle`
  discretised exactly on a harmonic road, and the per-step road inputs of an episode;
- :mod:`~gym_suspension.physics.step`: the numpy reference step, batched over vehicles;
- :mod:`~gym_suspension.physics.piecewise`: exact event-driven steps with bump stops and
  tyre lift-off;
- :mod:`~gym_suspension.physics.profile_inputs`: the exact per-step inputs of a road scenario;
- :mod:`~gym_suspension.physics.kernel`: the compiled step (``_kernel.c``) behind the same
  interface as the numpy one;
- :mod:`~gym_suspension.physics.quarter_dynamics` and
  :mod:`~gym_suspension.physics.quarter_model`: the quarter car's continuous model, cost
  weights and the discrete model its v0 baselines read.
"""
