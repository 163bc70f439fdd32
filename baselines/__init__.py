"""Analytic optimal-control baselines for the suspension benchmark, and how to score a policy.

``baselines.score(policy, env_id, env_kwargs, episodes=...)``
(:func:`baselines.evaluation.scoring.score`) evaluates any policy against every baseline and
the exact optima on the same test roads.
"""

from __future__ import annotations

from typing import Any

__all__ = ["score"]


def __getattr__(name: str) -> Any:
    # Imported on first use: ``import baselines.lq`` stays free of gymnasium and the
    # evaluation stack.
    if name == "score":
        from baselines.evaluation.scoring import score

        return score
    raise AttributeError(f"module 'baselines' has no attribute {name!r}")
