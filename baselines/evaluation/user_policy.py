"""Your own policy as a controller of the evaluations, beside the analytic baselines.

A policy is either an object with SB3's ``predict(obs, state=None, episode_start=None,
deterministic=True) -> (action, state)`` (an SB3 model, a baseline of this package, your
class) or a plain function from one observation to one action. A zero-argument factory (a
class, or a function taking no arguments) that returns one is accepted too; it is called
once per evaluated env. ``python -m baselines.evaluate --policy module:attr`` names any of
them (:func:`load_policy`; the command-line options are :mod:`baselines.evaluation.options`).
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.evaluation.common import ControllerSpec

POLICY_FORMS = (
    "an object with predict(obs, state=None, episode_start=None, deterministic=True), a "
    "function from an observation to an action, or a zero-argument factory (a class or a "
    "function taking no arguments) returning one"
)


def _takes_no_arguments(obj: Callable[..., Any]) -> bool:
    try:
        inspect.signature(obj).bind()
    except TypeError:
        return False
    except ValueError:  # no signature (some builtins): taken as a function of the observation
        return False
    return True


def _is_factory(obj: Any) -> bool:
    """A class, or a callable without ``predict`` that takes no arguments."""
    if isinstance(obj, type):
        return True
    return callable(obj) and not hasattr(obj, "predict") and _takes_no_arguments(obj)


def resolve_policy(obj: Any, label: str = "policy") -> Any:
    """``obj`` as a policy: a zero-argument factory's product, else ``obj`` itself when it
    has ``predict`` or is a function of the observation; a TypeError names anything else."""
    made = obj() if _is_factory(obj) else obj
    if isinstance(made, type) or not (hasattr(made, "predict") or callable(made)):
        source = f"the factory {obj!r} returned" if made is not obj else "got"
        raise TypeError(f"{label} must be {POLICY_FORMS}; {source} {type(made).__name__} {made!r}")
    return made


class BoundPolicy:
    """A user policy on one env: ``predict`` with actions checked against the action space.

    A function's action (a number for the quarter car, an array-like per actuator) is
    reshaped to the action space; a ValueError names a wrong size.
    """

    def __init__(self, policy: Any, env: Any, label: str = "policy") -> None:
        self.policy = policy
        self.label = label
        self.action_shape = tuple(env.action_space.shape)
        self._check_observations(env)

    def _check_observations(self, env: Any) -> None:
        space = getattr(self.policy, "observation_space", None)
        shape = getattr(space, "shape", None)
        if shape is not None and tuple(shape) != tuple(env.observation_space.shape):
            raise ValueError(
                f"{self.label}: its observation_space has shape {tuple(shape)}; the env "
                f"(obs_mode={env.unwrapped.config.obs_mode!r}) observes shape "
                f"{tuple(env.observation_space.shape)}: choose the obs mode it was made for"
            )

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: npt.ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[npt.NDArray[np.float32], Any]:
        if hasattr(self.policy, "predict"):
            action, state = self.policy.predict(
                observation, state=state, episode_start=episode_start, deterministic=deterministic
            )
        else:
            action = self.policy(observation)
        return self._shaped(action), state

    def _shaped(self, action: Any) -> npt.NDArray[np.float32]:
        array = np.asarray(action, dtype=np.float32)
        if array.size != int(np.prod(self.action_shape)):
            raise ValueError(
                f"{self.label} returned an action of shape {array.shape}; the env takes "
                f"{self.action_shape} (one value in [-1, 1] per actuator)"
            )
        return array.reshape(self.action_shape)


def policy_controller(
    policy: Any, obs_mode: str = "state", label: str = "policy"
) -> ControllerSpec:
    """``policy`` (see :func:`resolve_policy`) as a :class:`ControllerSpec` on ``obs_mode``.

    A factory is called for every env the evaluation builds; a policy is checked here and
    shared.
    """
    if _is_factory(policy):
        return ControllerSpec(
            obs_mode, lambda env: BoundPolicy(resolve_policy(policy, label), env, label), label
        )
    resolved = resolve_policy(policy, label)
    return ControllerSpec(obs_mode, lambda env: BoundPolicy(resolved, env, label), label)


def load_policy(reference: str) -> Any:
    """The object ``module:attr`` names (``attr`` may be dotted), e.g. ``my_pkg.ctl:policy``;
    a ValueError names a malformed reference, an ImportError/AttributeError a missing one."""
    module_name, sep, attr = str(reference).partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(
            f"--policy takes module:attr (e.g. my_policies:skyhook), got {reference!r}"
        )
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as e:
        raise ImportError(f"--policy {reference}: cannot import {module_name!r}: {e}") from e
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise AttributeError(f"--policy {reference}: {obj.__name__!r} has no {part!r}")
        obj = getattr(obj, part)
    return obj


__all__ = [
    "POLICY_FORMS",
    "BoundPolicy",
    "load_policy",
    "policy_controller",
    "resolve_policy",
]
