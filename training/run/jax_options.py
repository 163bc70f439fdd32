"""What ``train.py --backend jax`` can train, checked before anything is imported or trained.

The options of the JAX backend (its algorithms, the SB3 hyperparameters it translates, the
env options the JAX env does not port) and their checks, apart from the training itself
(:mod:`training.run.jax_backend`), so that planning a run (:mod:`training.run.session`)
can refuse an impossible one without importing JAX.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from typing import Any

EIGEN_FLAG = "--xla_cpu_multi_thread_eigen=false"
"""XLA's CPU flag that runs its intra-op (Eigen) work on the calling thread."""


def avoid_cpu_pool_hang(environ: MutableMapping[str, str] = os.environ) -> None:
    """Add :data:`EIGEN_FLAG` to ``XLA_FLAGS`` unless they already set that option.

    XLA's multi-threaded Eigen pool on the CPU can wedge while executing a vmapped training
    loop: every thread parked, ``block_until_ready`` waiting forever with no CPU in use
    (seen with PPO, ten seeds in one call, jaxlib 0.10.2; others report the same and the
    same cure, e.g. PyAutoFit issues 1528 and 1530). Call it before JAX starts its CPU
    backend (the first computation): ``train.py --backend jax`` and the training benchmark
    do.
    """
    flags = environ.get("XLA_FLAGS", "")
    if "xla_cpu_multi_thread_eigen" not in flags:
        environ["XLA_FLAGS"] = f"{flags} {EIGEN_FLAG}".strip()


JAX_ALGORITHMS = ("ppo", "sac", "td3")
"""The algorithms ``--backend jax`` trains (rejax's, with SB3's networks or loops)."""


PPO_HYPERPARAMS = {
    "n_steps": 2048, "batch_size": 64, "n_epochs": 10, "learning_rate": 3e-4,
    "gamma": 0.99, "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.0,
    "vf_coef": 0.5, "max_grad_norm": 0.5, "normalize_advantage": True,
}  # fmt: skip
"""SB3 PPO's defaults for the names the JAX backend translates (the others are refused)."""


_OFF_POLICY = {
    "learning_rate": 3e-4, "buffer_size": 1_000_000, "learning_starts": 100,
    "batch_size": 256, "tau": 0.005, "gamma": 0.99, "train_freq": 1, "gradient_steps": 1,
}  # fmt: skip
SAC_HYPERPARAMS = {**_OFF_POLICY, "ent_coef": "auto"}
"""SB3 SAC's defaults for the names the JAX backend translates."""
TD3_HYPERPARAMS = {**_OFF_POLICY, "learning_rate": 1e-3, "policy_delay": 2,
                   "target_policy_noise": 0.2, "target_noise_clip": 0.5,
                   "action_noise_std": 0.0}  # fmt: skip
"""SB3 TD3's defaults (``action_noise_std``: train.py's name of its Gaussian noise)."""
HYPERPARAMS = {"ppo": PPO_HYPERPARAMS, "sac": SAC_HYPERPARAMS, "td3": TD3_HYPERPARAMS}

POLICY_KWARGS = {"net_arch": [64, 64], "log_std_init": 0.0, "ortho_init": True,
                 "activation_fn": "tanh"}  # fmt: skip
"""SB3 PPO ``policy_kwargs`` the JAX backend translates, with SB3's defaults."""
OFF_POLICY_KWARGS = {"net_arch": [256, 256], "activation_fn": "relu", "log_std_init": -3.0}
"""SAC/TD3 ``policy_kwargs`` (SB3's SAC defaults; ``log_std_init`` is only read by SB3's
gSDE, which the JAX backend does not run, so it is accepted and unused)."""


def policy_kwargs(algo: str, hyperparams: dict[str, Any]) -> dict[str, Any]:
    """The run's ``policy_kwargs`` over the algorithm's defaults."""
    defaults = POLICY_KWARGS if algo == "ppo" else OFF_POLICY_KWARGS
    return {**defaults, **hyperparams.get("policy_kwargs", {})}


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
    _check_hyperparams(algo, hyperparams)


def _check_hyperparams(algo: str, hyperparams: dict[str, Any]) -> None:
    """The hyperparameters rejax can take for ``algo`` (SB3's names), checked."""
    known = HYPERPARAMS[algo]
    defaults = POLICY_KWARGS if algo == "ppo" else OFF_POLICY_KWARGS
    unknown = sorted(set(hyperparams) - set(known) - {"policy_kwargs"})
    unknown += sorted(set(hyperparams.get("policy_kwargs", {})) - set(defaults))
    if unknown:
        raise ValueError(
            f"--backend jax: hyperparameter(s) {unknown} have no rejax equivalent; --algo "
            f"{algo} takes {sorted(known)} and policy_kwargs {sorted(defaults)}"
        )
    policy = policy_kwargs(algo, hyperparams)
    if not isinstance(policy["net_arch"], list) or policy["activation_fn"] not in ("tanh", "relu"):
        raise ValueError(
            "--backend jax: policy_kwargs net_arch must be a list of layer sizes (shared by "
            "the policy and value networks) and activation_fn 'tanh' or 'relu'"
        )
    if not isinstance(hyperparams.get("learning_rate", 0.0), int | float):
        raise ValueError("--backend jax: learning_rate must be a number (no schedules)")
    if algo == "ppo" and not hyperparams.get("normalize_advantage", True):
        raise ValueError("--backend jax: rejax always normalises advantages")
    if algo != "ppo" and not isinstance(hyperparams.get("train_freq", 1), int):
        raise ValueError("--backend jax: train_freq must be a whole number of steps")
    if algo == "sac":
        ent_coef_start(hyperparams.get("ent_coef", "auto"))


def ent_coef_start(value: Any) -> tuple[float, bool]:
    """SB3's ``ent_coef``: ``"auto"`` (learned from 1), ``"auto_X"`` (from X) or a fixed
    number, as ``(start, learned)``."""
    if isinstance(value, int | float) and not isinstance(value, bool) and value > 0:
        return float(value), False
    if isinstance(value, str) and value.startswith("auto"):
        try:
            start = float(value[5:]) if value.startswith("auto_") else 1.0
        except ValueError:
            start = -1.0
        if start > 0:
            return start, True
    raise ValueError(
        f"--backend jax: ent_coef must be 'auto', 'auto_X' (X > 0) or a positive number, "
        f"got {value!r}"
    )


def check_env(env_id: str, env_kwargs: dict[str, Any]) -> None:
    """Build the JAX env of ``env_id`` (a family id, its registered defaults under
    ``env_kwargs``) once: its own checks (e.g. the road's FFT grid) raise ValueError."""
    from gym_suspension.functional.gymnax_env import SuspensionGymnax

    try:
        SuspensionGymnax.from_env_id(env_id, **env_kwargs)
    except ValueError as e:
        raise ValueError(f"--backend jax: {e}") from e


def rollout_size(n_envs: int, hyperparams: dict[str, Any]) -> tuple[int, int]:
    """Transitions per rollout and minibatches per epoch; the batch must divide the rollout.

    For SAC and TD3 (hyperparameters with a ``train_freq``) the "rollout" is one collection
    round, ``n_envs x train_freq`` transitions, followed by ``gradient_steps`` minibatches.
    """
    if "train_freq" in hyperparams:
        return n_envs * int(hyperparams["train_freq"]), int(hyperparams.get("gradient_steps", 1))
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
