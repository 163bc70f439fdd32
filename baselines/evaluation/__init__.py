"""Scoring controllers on paired seeded roads: rollouts, metrics, reports, figures, the CLI.

common.py          the test roads, env ids, ControllerSpec, progress, Markdown cells
controllers.py     every baseline of each evaluation, by name
rollout.py         one episode of a policy on any vehicle: rollout(), Trajectory
metrics.py         per-episode metrics, their statistics and table columns
transients.py      the transient metrics of event roads: peaks, VDV, settling, travel
paired.py          the core every evaluation runs: J*, J*_c per road, paired rollouts
vehicles.py        the evaluation of every vehicle (semi-active, nonlinear too)
quarter.py         the QuarterCar-v0 table: its metrics, J*, J*_c, Theorem 1
paper.py           the paper's Section 4: setting, claims, paper.md
report.py          metrics.json and the Markdown tables of metrics.md
figure_style.py    the styles and helpers every figure shares
figures.py         every vehicle's exact frequency-domain figures
paper_figures.py   the QuarterCar-v0 table's figures: Figs 2-6, PSD, robustness sweep
transient_figures.py  the time response over a road's events (transient_response.png)
scenario_tasks.py  J*, J*_c and the transient metrics of three event-road scenarios
user_policy.py     your policy as a controller
scoring.py         score(): any policy against the baselines of any env id
options.py         the pieces of the command line: help, road and --env options, --policy
cli.py             ``python -m baselines.evaluate``: one command line for every env id
"""
