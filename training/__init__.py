"""The training side: one training run (train.py), the benchmark protocol, and sweeps.

- :mod:`training.run`: what ``train.py`` runs — agents as policies, hyperparameter
  presets, the SB3 and JAX backends, the final comparison with the baselines and its
  report and plots (:mod:`training.run.session` plans, trains and re-evaluates a run).
- :mod:`training.protocol`: the named task suite and the on-disk layout of a sweep's
  trials, the leaf that the sweep driver, the tuner and the leaderboard all read.
- :mod:`training.sweep`: ``python sweep.py`` (tasks x algorithms x seeds as Ray Tune
  trials, each an ordinary ``train.py`` run; resumable), ``python tune.py`` (Optuna
  searches) and the leaderboard (IQM and mean with stratified-bootstrap CIs, performance
  profiles, probability of improvement).
- :mod:`training.evaluate`: ``python -m training.evaluate``, the baselines' evaluation
  with trained agents; :mod:`training.cli`: the dataclass-driven argument parsers of the
  commands.

Nothing here is imported by :mod:`gym_suspension`; Ray, rliable and matplotlib are
imported only when a sweep runs or a leaderboard is built (``pip install -e ".[sweep]"``).
"""
