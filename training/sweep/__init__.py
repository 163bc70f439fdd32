"""Many runs: the sweep driver, its trial processes, Optuna tuning and the leaderboard."""
