"""The pure-JAX env of every vehicle (the ``jax`` extra): the one place jax is imported.

- :func:`functional_params` (numpy side, :mod:`~gym_suspension.functional.export`): the
  frozen parameter pytree of a configuration, exported from the exact discrete model.
- :mod:`~gym_suspension.functional.core`: ``reset(key, params)``, ``step(key, state,
  action, params)``, pure and jit/vmap-able.
- :class:`SuspensionGymnax` (gymnax ``Environment``) and :class:`SuspensionFuncEnv`
  (Gymnasium ``FuncEnv``; the ids ``gym_suspension/<Vehicle>Jax-v0``).

Importing this package does not import jax; its names load it when first used.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "FunctionalParams": "gym_suspension.functional.export",
    "functional_params": "gym_suspension.functional.export",
    "JAX_ENV_IDS": "gym_suspension.functional.registration",
    "register_jax_envs": "gym_suspension.functional.registration",
    "EnvState": "gym_suspension.functional.pytrees",
    "to_device": "gym_suspension.functional.pytrees",
    "reset": "gym_suspension.functional.core",
    "step": "gym_suspension.functional.core",
    "SuspensionGymnax": "gym_suspension.functional.gymnax_env",
    "SuspensionFuncEnv": "gym_suspension.functional.gymnasium_env",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_LAZY[name]), name)
