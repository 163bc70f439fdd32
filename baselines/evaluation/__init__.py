"""Scoring controllers on paired seeded roads: rollouts, metrics, reports, figures, the CLI.

common.py        the test roads, env ids, ControllerSpec, progress, Markdown cells
controllers.py   every baseline of each evaluation, by name
rollout.py       one episode of a policy (the quarter car's and the family's)
metrics.py       per-episode metrics, their statistics and table columns
quarter.py       the quarter car's own evaluation (QuarterCar-v0): J*, J*_c, Theorem 1
vehicles.py      the family's evaluation (every vehicle; semi-active, nonlinear)
paper.py         the paper's Section 4: setting, claims, paper.md
report.py        metrics.json and the Markdown tables of metrics.md
figures.py       the quarter car's figures and the styles every figure shares
vehicle_figures.py   the family's exact frequency-domain figures
user_policy.py   your policy as a controller
scoring.py       score(): any policy against the baselines of any env id
options.py       the command-line options both command lines share
cli.py           ``python -m baselines.evaluate`` (the quarter car's command line)
vehicle_cli.py   its family's part (``--env-id`` of another vehicle, ``--env``)
"""
