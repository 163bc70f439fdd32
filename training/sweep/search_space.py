"""The hyperparameter search spaces of ``tune.py``, one per algorithm, in one place.

A sampled configuration is flat and holds only numbers, booleans and strings (what
Optuna's distributions take); :func:`decode` turns it into the ``--hyperparams`` JSON of
``train.py`` (merged over the algorithm's preset) and the ``--norm-reward`` switch:

- ``net_arch`` ``"128x128"`` -> ``policy_kwargs.net_arch = [128, 128]``;
- ``update`` ``"8/4"`` -> ``train_freq = 8`` (steps per car between updates),
  ``gradient_steps = 4``; the choices keep at most one gradient step per four
  transitions of the preset's 4 cars, so that a run stays within the task's wall time;
- ``ent_coef`` (SAC) ``"auto"``, ``"auto_0.1"`` (learned, from 0.1) or a fixed number
  written as a string;
- ``log_std_init`` (SAC) -> ``policy_kwargs.log_std_init``;
- ``action_noise_std`` (TD3: Gaussian exploration noise) and ``target_policy_noise``
  (TD3's target smoothing) as they are;
- ``norm_reward`` -> ``train.py --norm-reward`` / ``--no-norm-reward``.

Each search's first trial is the algorithm's preset from before the searches recorded in
``results/tuning/`` (:func:`preset_point`).
"""

from __future__ import annotations

import copy
from typing import Any

_COMMON: dict[str, tuple[str, Any]] = {
    "learning_rate": ("loguniform", (1e-4, 3e-3)),
    "gamma": ("choice", [0.98, 0.99, 0.995]),
    "batch_size": ("choice", [128, 256, 512]),
    "tau": ("loguniform", (0.002, 0.05)),
    "update": ("choice", ["4/4", "8/8", "16/16", "8/4", "16/8"]),
    "net_arch": ("choice", ["64x64", "128x128", "256x256"]),
    "learning_starts": ("choice", [1_000, 5_000, 10_000]),
    "norm_reward": ("choice", [False, True]),
}

SEARCH_SPACES: dict[str, dict[str, tuple[str, Any]]] = {
    "sac": {
        **_COMMON,
        "log_std_init": ("uniform", (-3.0, -0.5)),
        "ent_coef": ("choice", ["auto", "auto_0.1", "0.01", "0.001"]),
    },
    "td3": {
        **_COMMON,
        "action_noise_std": ("uniform", (0.02, 0.3)),
        "target_policy_noise": ("uniform", (0.05, 0.3)),
    },
}
"""Per algorithm: name -> (kind, bounds or choices), kind one of uniform, loguniform,
choice."""

_PRESET_POINTS: dict[str, dict[str, Any]] = {
    # training/run/presets.py's sac-state / td3-state before the search; TD3's preset had no
    # exploration noise (SB3's default), the nearest point of the space is the smallest.
    "sac": {"log_std_init": -2.0, "ent_coef": "auto"},
    "td3": {"action_noise_std": 0.1, "target_policy_noise": 0.2},
}


def describe_space(algo: str) -> dict[str, Any]:
    """The space of ``algo`` as JSON-ready data (what ``search.json`` records)."""
    space = _space(algo)
    return {
        name: {"kind": kind, "choices" if kind == "choice" else "bounds": list(values)}
        for name, (kind, values) in space.items()
    }


def _space(algo: str) -> dict[str, tuple[str, Any]]:
    if algo not in SEARCH_SPACES:
        raise ValueError(f"no search space for {algo!r}; spaces: {', '.join(SEARCH_SPACES)}")
    return SEARCH_SPACES[algo]


def tune_space(algo: str) -> dict[str, Any]:
    """The space of ``algo`` as Ray Tune domains (Optuna's search converts them)."""
    from ray import tune

    make = {
        "uniform": lambda b: tune.uniform(*b),
        "loguniform": lambda b: tune.loguniform(*b),
        "choice": lambda c: tune.choice(list(c)),
    }
    return {name: make[kind](values) for name, (kind, values) in _space(algo).items()}


def preset_point(algo: str) -> dict[str, Any]:
    """The configuration of the algorithm's preset before the searches of ``results/tuning``."""
    _space(algo)
    point = {
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "batch_size": 256,
        "tau": 0.005,
        "update": "8/8",
        "net_arch": "64x64",
        "learning_starts": 5_000,
        "norm_reward": False,
    }
    return {**point, **_PRESET_POINTS[algo]}


def decode(algo: str, config: dict[str, Any]) -> tuple[dict[str, Any], bool]:
    """``--hyperparams`` overrides and ``norm_reward`` of a sampled configuration.

    Raises
    ------
    ValueError
        For a configuration that is not a point of ``algo``'s space.
    """
    space = _space(algo)
    missing = sorted(set(space) - set(config))
    extra = sorted(set(config) - set(space))
    if missing or extra:
        raise ValueError(
            f"config is not a point of the {algo} space: missing {missing}, unknown {extra}"
        )
    c = copy.deepcopy(dict(config))
    freq, steps = (int(v) for v in str(c.pop("update")).split("/"))
    width = [int(v) for v in str(c.pop("net_arch")).split("x")]
    norm_reward = bool(c.pop("norm_reward"))
    hyper: dict[str, Any] = {
        "learning_rate": float(c.pop("learning_rate")),
        "gamma": float(c.pop("gamma")),
        "batch_size": int(c.pop("batch_size")),
        "tau": float(c.pop("tau")),
        "learning_starts": int(c.pop("learning_starts")),
        "train_freq": freq,
        "gradient_steps": steps,
        "policy_kwargs": {"net_arch": width},
    }
    if algo == "sac":
        hyper["policy_kwargs"]["log_std_init"] = float(c.pop("log_std_init"))
        ent = str(c.pop("ent_coef"))
        hyper["ent_coef"] = ent if ent.startswith("auto") else float(ent)
    else:
        hyper["action_noise_std"] = float(c.pop("action_noise_std"))
        hyper["target_policy_noise"] = float(c.pop("target_policy_noise"))
    assert not c, c
    return hyper, norm_reward
