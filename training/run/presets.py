"""Named hyperparameter presets of train.py, per algorithm and observation mode.

The PPO presets follow a configuration that matched the discrete LQR in ``state`` mode
after about 1 M steps: 8 cars, 2048-step rollouts, batch 512, 10 epochs, learning rate
1e-4, gamma 0.995, GAE 0.95, a narrow initial action noise (log std -2) and a 64x64 MLP,
with rewards (not observations, already O(1)) normalised. Measured on this project's
2-core CPU: ``ppo-state`` reaches 1.004x the discrete LQR's cost in 1 M steps (158 s),
``ppo-preview`` J/J* = 1.094 in 1.5 M steps (251 s).

The SAC and TD3 presets are the best configurations of the Optuna/ASHA searches of
``tune.py`` on ``quarter-state`` (records: ``results/tuning/sac-quarter-state`` and
``results/tuning/td3-quarter-state``; rounded to 3 significant digits), with the task
suite's budget of 300 k steps; the preview presets take the same hyperparameters
(searched in state mode only). SAC (trial 5b95846a, 150 k steps): test J/J* 1.795,
1.108x the discrete LQR's cost (the earlier preset: 1.201x in the same search); its best
validation came at 45 k steps, later training did not improve it. TD3 (trial c015f357,
150 k steps, 124 s of training): test J/J* 1.876, 1.158x the LQR's cost (the earlier
preset, which had no exploration noise: 1.241x). Neither comes within 1.02x of the
LQR's cost in these one-seed searches.
"""

from __future__ import annotations

import copy
import json
from typing import Any

from gym_suspension import ENV_ID, FAMILY_ENV_IDS

TRAINABLE_ENV_IDS = (ENV_ID, *FAMILY_ENV_IDS)
"""The quarter car and every version of the vehicle family's ids (each has analytic
baselines and a J*); a run trains and is scored with its id's registered defaults."""

TRAINABLE_OBS_MODES = ("state", "preview", "full", "sensors")
"""Modes with an analytic causal baseline to compare against (every mode has one)."""

ACTION_NOISE_STD = "action_noise_std"
"""Hyperparameter name of TD3's (and SAC's) Gaussian exploration noise: the standard
deviation of ``NormalActionNoise`` on each action (actions are in [-1, 1]). SB3 takes a
noise object (``action_noise``), which JSON cannot hold; this name stands for it."""

_PPO = {
    "n_steps": 2048,
    "batch_size": 512,
    "n_epochs": 10,
    "learning_rate": 1e-4,
    "gamma": 0.995,
    "gae_lambda": 0.95,
    "ent_coef": 0.0,
    "policy_kwargs": {"log_std_init": -2.0, "net_arch": [64, 64]},
}
_OFF_POLICY = {
    "learning_rate": 3e-4,
    "buffer_size": 300_000,
    "batch_size": 256,
    "gamma": 0.99,
    "tau": 0.005,
    "learning_starts": 5_000,
    "train_freq": 8,
    "gradient_steps": 8,
}
# results/tuning/sac-quarter-state, trial 5b95846a (rounded): with reward normalisation.
_SAC = {
    **_OFF_POLICY,
    "learning_rate": 6.47e-4,
    "gamma": 0.98,
    "tau": 0.0353,
    "train_freq": 4,
    "gradient_steps": 4,
    "ent_coef": "auto_0.1",
    "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.0},
}
# results/tuning/td3-quarter-state, trial c015f357 (rounded): with reward normalisation.
_TD3 = {
    **_OFF_POLICY,
    "learning_rate": 1.04e-3,
    "gamma": 0.98,
    "tau": 0.0116,
    "train_freq": 16,
    "gradient_steps": 16,
    ACTION_NOISE_STD: 0.282,
    "target_policy_noise": 0.284,
    "policy_kwargs": {"net_arch": [64, 64]},
}


def _preset(
    algo: str,
    n_envs: int,
    steps: int,
    hyperparams: dict[str, Any],
    *,
    norm_obs: bool = False,
    norm_reward: bool = False,
) -> dict[str, Any]:
    return {
        "algo": algo,
        "n_envs": n_envs,
        "total_timesteps": steps,
        "norm_obs": norm_obs,
        "norm_reward": norm_reward,
        "hyperparams": hyperparams,
    }


_PPO_WIDE = {**_PPO, "policy_kwargs": {"log_std_init": -2.0, "net_arch": [256, 256]}}

PRESETS: dict[str, dict[str, Any]] = {
    "ppo-state": _preset("ppo", 8, 1_000_000, _PPO, norm_reward=True),
    "ppo-preview": _preset("ppo", 8, 1_500_000, _PPO, norm_reward=True),
    "ppo-full": _preset("ppo", 8, 1_500_000, _PPO_WIDE, norm_reward=True),
    "ppo-sensors": _preset("ppo", 8, 1_500_000, _PPO, norm_reward=True),
    "sac-state": _preset("sac", 4, 300_000, _SAC, norm_reward=True),
    "sac-preview": _preset("sac", 4, 300_000, _SAC, norm_reward=True),
    "td3-state": _preset("td3", 4, 300_000, _TD3, norm_reward=True),
    "td3-preview": _preset("td3", 4, 300_000, _TD3, norm_reward=True),
    # The vehicle family: the quarter car's PPO configuration, with a budget that trains in
    # about 12 minutes on this project's 2-core CPU (~6900 steps/s on the half car).
    "ppo-half-state": _preset("ppo", 8, 5_000_000, _PPO, norm_reward=True),
    "ppo-full-state": _preset("ppo", 8, 4_000_000, _PPO, norm_reward=True),
    "ppo-tracked-state": _preset("ppo", 8, 4_000_000, _PPO, norm_reward=True),
}


TRAINABLE_ALGORITHMS = tuple(dict.fromkeys(p["algo"] for p in PRESETS.values()))
"""The algorithms train.py offers: exactly those with at least one preset (ppo, sac, td3)."""


def resolve_preset(
    algo: str, obs_mode: str, preset: str | None = None, vehicle: str | None = None
) -> dict[str, Any]:
    """A deep copy of the named preset, or of the first of ``ALGO-VEHICLE-OBS_MODE`` (for a
    vehicle of the family), ``ALGO-OBS_MODE`` and ``ALGO-state`` that exists."""
    if preset is not None:
        if preset not in PRESETS:
            raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
        chosen = PRESETS[preset]
        if chosen["algo"] != algo:
            raise ValueError(f"preset {preset!r} is for algo {chosen['algo']!r}, not {algo!r}")
        return copy.deepcopy(chosen)
    names = [f"{algo}-{obs_mode}", f"{algo}-state"]
    if vehicle is not None:
        names.insert(0, f"{algo}-{vehicle}-{obs_mode}")
    for name in names:
        if name in PRESETS:
            return copy.deepcopy(PRESETS[name])
    raise ValueError(f"no preset for algo {algo!r}; presets: {sorted(PRESETS)}")


EXTRA_HYPERPARAMS = {
    "sac": (ACTION_NOISE_STD,),
    "td3": (ACTION_NOISE_STD,),
    "ppo": (),
}
"""Hyperparameter names beyond the SB3 constructor's that train.py translates."""

_NOT_HYPERPARAMS = {
    "self", "policy", "env", "tensorboard_log", "verbose", "seed", "device",
    "_init_setup_model", "action_noise", "replay_buffer_class", "rollout_buffer_class",
}  # fmt: skip
"""Constructor arguments that train.py sets itself, or that JSON cannot express."""


def allowed_hyperparams(algo: str) -> list[str]:
    """The hyperparameter names ``--hyperparams`` accepts for ``algo``, sorted.

    The keyword arguments of the SB3 class's constructor, less those train.py sets itself
    (policy, env, seed, device, logging) or that are objects (``action_noise``, buffer
    classes), plus :data:`EXTRA_HYPERPARAMS`.
    """
    import inspect

    from training.run.agents import algorithm_class

    if algo not in EXTRA_HYPERPARAMS:
        raise ValueError(f"algo must be one of {sorted(EXTRA_HYPERPARAMS)}, got {algo!r}")
    signature = inspect.signature(algorithm_class(algo).__init__)
    names = set(signature.parameters) - _NOT_HYPERPARAMS
    return sorted(names | set(EXTRA_HYPERPARAMS[algo]))


def merge_hyperparams(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``overrides`` over ``base``: nested dicts (``policy_kwargs``) merged key by key.

    Neither argument is modified; a non-dict value replaces the base value whole.
    """
    merged = copy.deepcopy(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge_hyperparams(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def parse_hyperparams(text: str | None, algo: str) -> dict[str, Any]:
    """The ``--hyperparams`` JSON object, checked against ``algo``'s allowed names.

    Raises
    ------
    ValueError
        For text that is not a JSON object, or an unknown name (listing the allowed ones).
    """
    if text is None:
        return {}
    try:
        overrides = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"--hyperparams must be a JSON object, got {text!r}: {e}") from e
    if not isinstance(overrides, dict):
        raise ValueError(f"--hyperparams must be a JSON object, got {text!r}")
    allowed = allowed_hyperparams(algo)
    unknown = sorted(k for k in overrides if k not in allowed)
    if unknown:
        raise ValueError(
            f"--hyperparams: unknown {algo.upper()} hyperparameter(s) {unknown}; allowed: "
            f"{', '.join(allowed)}"
        )
    std = overrides.get(ACTION_NOISE_STD)
    if std is not None and (isinstance(std, bool) or not isinstance(std, int | float) or std < 0):
        raise ValueError(f"--hyperparams: {ACTION_NOISE_STD} must be a number >= 0, got {std!r}")
    return overrides


def sb3_kwargs(hyperparams: dict[str, Any], action_dim: int) -> dict[str, Any]:
    """The SB3 constructor's keyword arguments of ``hyperparams`` (a deep copy).

    :data:`ACTION_NOISE_STD` becomes ``action_noise=NormalActionNoise(0, std)`` (none for 0
    or None).
    """
    kwargs = copy.deepcopy(hyperparams)
    std = kwargs.pop(ACTION_NOISE_STD, None)
    if std:
        import numpy as np
        from stable_baselines3.common.noise import NormalActionNoise

        kwargs["action_noise"] = NormalActionNoise(
            mean=np.zeros(action_dim), sigma=float(std) * np.ones(action_dim)
        )
    return kwargs
