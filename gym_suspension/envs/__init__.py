"""The Gymnasium envs of every vehicle, their configuration, observations, checks and render.

- :mod:`~gym_suspension.envs.config`: the validated configuration of a vehicle env;
- :mod:`~gym_suspension.envs.env`: :class:`VehicleEnv`, the single env;
- :mod:`~gym_suspension.envs.vector`: :class:`VehicleVectorEnv`, many vehicles in one env
  (with :mod:`~gym_suspension.envs.vector_options`, :mod:`~gym_suspension.envs.vector_step`
  and :mod:`~gym_suspension.envs.road_tables`);
- :mod:`~gym_suspension.envs.observations`, :mod:`~gym_suspension.envs.checks`,
  :mod:`~gym_suspension.envs.render`, :mod:`~gym_suspension.envs.sb3` (SB3 ``VecEnv``);
- ``quarter_*``: ``QuarterCar-v0``'s env, vector env, configuration, observation layout and
  renderer, kept for v0's users on top of the family's.
"""
