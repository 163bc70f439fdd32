"""``python -m baselines.evaluate``: the evaluation's command (:mod:`baselines.evaluation.cli`).

python -m baselines.evaluate --help
"""

from baselines.evaluation.cli import main

if __name__ == "__main__":
    main()
