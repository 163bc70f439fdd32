"""Every task's reference is the best analytic law with the task's observations.

For each task of the suite, every baseline of its observation mode (no oracle: the
clairvoyant optima and the semi-active best found plan with the road's future; no active
reference of a semi-active task, which runs another actuator) drives the first test roads
of the task, and the task's ``reference`` must cost the least on average. The controllers
that join a binding force limit (MPC) join here too.

Measured on 2 test roads (mean cost; the reference first, then the next best):
quarter-state state_lqg 0.1028, lqr 0.1035; half-state state_lqg 0.2307, lqr 0.2697;
full-state state_lqg 0.3386, lqr 0.4002; tracked-state state_lqg 0.2134, lqr 0.2155. About
25 s of CPU for the eight tasks.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from baselines.evaluation.common import EVAL_SEED_BASE
from baselines.evaluation.paired import paired_rollouts
from baselines.policies import episode_optimum
from baselines.semi_active import ACTIVE_REFERENCES
from training.protocol.tasks import SUITE, Task, reference_controllers

ROADS = 2
"""Test roads per task: the first of the task's own (seeds from ``EVAL_SEED_BASE``)."""

ORACLES = frozenset({"clairvoyant", "clairvoyant_constrained", "semi_active_best"})


def _force_binds(task: Task, seeds: list[int]) -> bool:
    """Whether the clairvoyant optimum exceeds the task's force limit on one of ``seeds``
    (the evaluation's rule for adding the limited controllers)."""
    if task.env_kwargs.get("actuator") == "semi_active":
        return False
    env = gym.make(task.env_id, obs_mode="state", **task.env_kwargs)
    limits = env.unwrapped.config.max_forces
    binds = False
    for seed in seeds:
        env.reset(options={"road_seed": seed})
        forces = np.reshape(episode_optimum(env).forces, (-1, limits.size))
        binds = binds or bool(np.any(np.abs(forces) > limits))
    env.close()
    return binds


def same_information_costs(task: Task, roads: int = ROADS) -> dict[str, float]:
    """Mean cost over the task's first ``roads`` test roads of every non-oracle baseline
    with the task's observation mode."""
    seeds = list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + roads))
    limited = {"mpc_state", "mpc_preview", "mpc_full"}
    binds = _force_binds(task, seeds)
    specs = {
        name: spec
        for name, spec in reference_controllers(task.env_id, task.env_kwargs).items()
        if spec.obs_mode == task.obs_mode
        and name not in ORACLES
        and name not in ACTIVE_REFERENCES
        and (binds or name not in limited)
    }
    runs = paired_rollouts(task.env_id, specs, task.env_kwargs, seeds)
    return {name: float(np.mean([e["mean_cost"] for e in eps]))
            for name, eps in runs.per_episode.items()}  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SUITE))
def test_the_reference_is_the_best_law_with_the_same_observations(name: str) -> None:
    task = SUITE[name]
    costs = same_information_costs(task)
    assert task.reference in costs, (task.reference, sorted(costs))
    best = min(costs, key=costs.get)
    assert best == task.reference, (
        f"task {name!r}: {best} ({costs[best]:.4f}) beats the reference {task.reference} "
        f"({costs[task.reference]:.4f}); all: {costs}"
    )
