"""The training side: SB3 agents and runs (train.py), and the benchmark protocol.

- :mod:`training.agents`, :mod:`training.presets`, :mod:`training.runs`,
  :mod:`training.run_report`, :mod:`training.figures`: what ``train.py`` runs (agents as
  policies, hyperparameter presets, planning and training, the final comparison and its
  report, plots);
  :mod:`training.evaluate`: ``python -m baselines.evaluate`` with trained agents.

- :mod:`training.tasks`: the named task suite (:data:`~training.tasks.SUITE`, versioned by
  :data:`~training.tasks.SUITE_VERSION`) and the per-run scores (J/J*, normalised score).
- :mod:`training.sweep`: ``python sweep.py``, tasks x algorithms x seeds as Ray Tune
  trials, each an ordinary ``train.py`` run; resumable, failed trials retried then kept.
- :mod:`training.leaderboard`: IQM / mean with stratified-bootstrap CIs, performance
  profiles and probability of improvement (rliable), as ``leaderboard.json`` /
  ``leaderboard.md`` and figures.

Nothing here is imported by :mod:`gym_suspension`; Ray, rliable and matplotlib are
imported only when a sweep runs or a leaderboard is built (``pip install -e ".[sweep]"``).
"""
