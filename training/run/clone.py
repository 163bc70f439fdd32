"""Behaviour-cloning warm starts (``train.py --bc-from LAW``): the policy imitates a law first.

Before reinforcement learning starts, the law drives the training cars for
:data:`BC_STEPS` steps; the policy's deterministic action (PPO's mean, SAC's and TD3's
squashed actor) is then fitted to the law's actions on those observations by least
squares (Adam, :data:`BC_EPOCHS` passes). The policy sees the observations as it will in
training (through VecNormalize, whose statistics the law's steps start); the law sees them
raw, as in :mod:`training.run.residual`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.evaluation.common import ControllerSpec

BC_STEPS = 16_384
"""Environment steps (over all cars) the law drives to make the cloning data."""
BC_EPOCHS = 20
"""Passes over the cloning data."""
BC_BATCH = 256
BC_LEARNING_RATE = 1e-3
SQUASH_LIMIT = 0.999
"""SAC's and TD3's actors end in tanh: their targets are kept inside +-this."""


def law_demonstrations(venv: Any, law_spec: ControllerSpec, steps: int) -> tuple[Any, Any]:
    """``(observations, actions)``: ``steps`` steps of the law on ``venv`` (observations as
    the agent sees them, actions clipped to [-1, 1])."""
    law = law_spec.build(venv.get_attr("config")[0])
    raw = getattr(venv, "get_original_obs", None)
    obs = venv.reset()
    starts = np.ones(venv.num_envs, dtype=bool)
    seen, actions = [], []
    for _ in range(max(1, steps // venv.num_envs)):
        action, _ = law.predict(raw() if raw else obs, episode_start=starts)
        seen.append(np.asarray(obs, dtype=np.float32))
        actions.append(np.asarray(action, dtype=np.float32))
        obs, _, dones, _ = venv.step(action)
        starts = np.asarray(dones, dtype=bool)
    return np.concatenate(seen), np.concatenate(actions)


def _policy_action(model: Any, algo: str) -> tuple[Any, Any]:
    """``(deterministic action of observations, parameters to fit)`` of an SB3 model."""
    if algo == "ppo":
        policy = model.policy
        return (lambda obs: policy.get_distribution(obs).distribution.mean), policy.parameters()
    if algo == "sac":
        return (lambda obs: model.actor(obs, deterministic=True)), model.actor.parameters()
    return model.actor, model.actor.parameters()


def behaviour_clone(model: Any, algo: str, venv: Any, law_spec: ControllerSpec) -> float:
    """Fit ``model``'s policy to the law's actions on ``venv``; returns the last epoch's mean
    squared error (action units)."""
    import torch

    obs, target = law_demonstrations(venv, law_spec, BC_STEPS)
    if algo != "ppo":
        target = np.clip(target, -SQUASH_LIMIT, SQUASH_LIMIT)
    act, params = _policy_action(model, algo)
    optimiser = torch.optim.Adam(params, lr=BC_LEARNING_RATE)
    obs_t = torch.as_tensor(obs, device=model.device)
    target_t = torch.as_tensor(target, device=model.device)
    generator = torch.Generator().manual_seed(0)
    loss_sum = 0.0
    for _ in range(BC_EPOCHS):
        order, loss_sum = torch.randperm(len(obs_t), generator=generator), 0.0
        for batch in order.split(BC_BATCH):
            loss = torch.mean((act(obs_t[batch]) - target_t[batch]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            loss_sum += float(loss.detach()) * len(batch)
    if algo == "td3":  # its target actor starts where the actor is
        model.actor_target.load_state_dict(model.actor.state_dict())
    return loss_sum / len(obs_t)


__all__ = ["BC_EPOCHS", "BC_STEPS", "behaviour_clone", "law_demonstrations"]
