"""What ``train.py --backend jax`` can train, checked before anything is imported or trained.

The options of the JAX backend (its algorithms, the SB3 hyperparameters it translates, the
env options the JAX env does not port) and their checks, apart from the training itself
(:mod:`training.jax_backend`), so that planning a run (:mod:`training.runs`) can refuse an
impossible one without importing JAX.
"""

from __future__ import annotations

from typing import Any

JAX_ALGORITHMS = ("ppo",)
"""The algorithms ``--backend jax`` trains: PPO (rejax's SAC and TD3 are not offered)."""


PPO_HYPERPARAMS = {
    "n_steps": 2048, "batch_size": 64, "n_epochs": 10, "learning_rate": 3e-4,
    "gamma": 0.99, "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0,
    "vf_coef": 0.5, "max_grad_norm": 0.5, "normalize_advantage": True,
}  # fmt: skip
"""SB3 PPO's defaults for the names the JAX backend translates (the others are refused)."""


POLICY_KWARGS = {"net_arch": [64, 64], "log_std_init": 0.0, "ortho_init": True,
                 "activation_fn": "tanh"}  # fmt: skip
"""SB3 ``policy_kwargs`` the JAX backend translates, with SB3's defaults."""


UNSUPPORTED_ENV_OPTIONS = ("bump_stops", "tire_contact", "param_ranges")
"""Env options the JAX env does not port (event-driven or per-episode parameters)."""


def check_supported(algo: str, hyperparams: dict[str, Any], env_kwargs: dict[str, Any]) -> None:
    """Raise ValueError for what ``--backend jax`` cannot train, before any JAX import."""
    if algo not in JAX_ALGORITHMS:
        raise ValueError(
            f"--backend jax trains {', '.join(JAX_ALGORITHMS)} only (rejax), got --algo "
            f"{algo}; use --backend sb3 for it"
        )
    for name in UNSUPPORTED_ENV_OPTIONS:
        if name in env_kwargs and env_kwargs[name] not in (False, None, "bilateral"):
            raise ValueError(
                f"--backend jax: the JAX env does not support {name}={env_kwargs[name]!r} "
                "(bump stops, tyre lift-off and param_ranges are numpy-only); use --backend sb3"
            )
    unknown = sorted(set(hyperparams) - set(PPO_HYPERPARAMS) - {"policy_kwargs"})
    unknown += sorted(set(hyperparams.get("policy_kwargs", {})) - set(POLICY_KWARGS))
    if unknown:
        raise ValueError(
            f"--backend jax: hyperparameter(s) {unknown} have no rejax equivalent; it takes "
            f"{sorted(PPO_HYPERPARAMS)} and policy_kwargs {sorted(POLICY_KWARGS)}"
        )
    policy = {**POLICY_KWARGS, **hyperparams.get("policy_kwargs", {})}
    if not isinstance(policy["net_arch"], list) or policy["activation_fn"] not in ("tanh", "relu"):
        raise ValueError(
            "--backend jax: policy_kwargs net_arch must be a list of layer sizes (shared by "
            "the policy and value networks) and activation_fn 'tanh' or 'relu'"
        )
    if not isinstance(hyperparams.get("learning_rate", 0.0), int | float):
        raise ValueError("--backend jax: learning_rate must be a number (no schedules)")
    if not hyperparams.get("normalize_advantage", True):
        raise ValueError("--backend jax: rejax always normalises advantages")


def check_env(vehicle: str, env_kwargs: dict[str, Any]) -> None:
    """Build the JAX env once: its own checks (e.g. the road's FFT grid) raise ValueError."""
    from gym_suspension.functional.gymnax_env import SuspensionGymnax

    try:
        SuspensionGymnax(vehicle, **env_kwargs)
    except ValueError as e:
        raise ValueError(f"--backend jax: {e}") from e


def rollout_size(n_envs: int, hyperparams: dict[str, Any]) -> tuple[int, int]:
    """Transitions per rollout and minibatches per epoch; the batch must divide the rollout."""
    size = n_envs * int(hyperparams.get("n_steps", PPO_HYPERPARAMS["n_steps"]))
    batch = int(hyperparams.get("batch_size", PPO_HYPERPARAMS["batch_size"]))
    if size % batch:
        raise ValueError(
            f"--backend jax: batch_size {batch} must divide the rollout's {size} transitions "
            "(n_envs x n_steps): rejax splits a rollout into equal minibatches"
        )
    return size, size // batch


def library_versions() -> dict[str, Any]:
    """Versions of what a JAX run's numbers depend on, beside train.py's own list."""
    from importlib import metadata

    versions: dict[str, Any] = {}
    for dist in ("jax", "jaxlib", "rejax", "flax", "optax", "gymnax"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = None
    return versions
