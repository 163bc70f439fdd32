"""The gymnax ``Environment`` of every vehicle (gymnax 0.0.9: what rejax runs).

``env = SuspensionGymnax("quarter", obs_mode="preview")``; ``env.reset(key, params)``,
``env.step(key, state, action, params)`` with gymnax's auto-reset, ``params =
env.default_params`` (a :class:`~gym_suspension.functional.export.FunctionalParams`
pytree, with gymnax's ``max_steps_in_episode``). ``done`` is termination (opted-in bump
stop or lift-off) or the road's end; ``info["truncated"]`` tells the latter apart.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import jax
import numpy as np
from gymnax.environments import environment, spaces

from gym_suspension.envs.config import VehicleConfig, make_vehicle_config
from gym_suspension.envs.observations import observation_space
from gym_suspension.functional import core
from gym_suspension.functional.export import FunctionalParams, functional_params
from gym_suspension.functional.lazy_cond import lazy_where
from gym_suspension.functional.observations import observe
from gym_suspension.functional.pytrees import EnvState, to_device
from gym_suspension.vehicles.registry import VEHICLES, resolve_env_id

ENV_NAMES = {name: spec.jax_env_id.split("/")[-1] for name, spec in VEHICLES.items()}


def _reset_from_split(key: jax.Array, params: FunctionalParams) -> tuple[jax.Array, EnvState]:
    """``core.reset`` with the second key of ``split(key)`` (gymnax's auto-reset key)."""
    return core.reset(jax.random.split(key)[1], params)


class SuspensionGymnax(environment.Environment[EnvState, FunctionalParams]):
    """One vehicle's JAX env with gymnax's interface; keyword arguments as ``gym.make``'s
    for the numpy env (bump stops, unilateral tyres and ``param_ranges`` excepted)."""

    def __init__(self, vehicle: str = "quarter", **kwargs: Any) -> None:
        super().__init__()
        self.config: VehicleConfig = make_vehicle_config(kwargs, type(self).__name__, vehicle)
        self._params = to_device(functional_params(self.config))
        self._obs_space = observation_space(self.config)

    @classmethod
    def from_env_id(cls, env_id: str, **kwargs: Any) -> SuspensionGymnax:
        """The env of a registered id of the family, numpy or JAX, any version: the id's
        registered defaults (``HalfCar-v1``'s cost weights) with ``kwargs`` over them, as
        ``gym.make(env_id, **kwargs)``; a ValueError lists the ids for any other."""
        vehicle, made = resolve_env_id(env_id, kwargs, jax_ids=True)
        return cls(vehicle, **made)

    @property
    def default_params(self) -> FunctionalParams:
        return self._params

    @partial(jax.jit, static_argnames=("self",))
    def step(self, key: jax.Array, state: EnvState, action: jax.Array,
             params: FunctionalParams | None = None) -> tuple[Any, ...]:  # fmt: skip
        """gymnax's step with its auto-reset, the reset computed only when some episode
        of the batch ends (see :mod:`gym_suspension.functional.lazy_cond`)."""
        params = self.default_params if params is None else params
        # The keys of split(key): the step's (only the sensors' noise reads it) and, inside
        # the lazy reset, the reset's; so no split runs at a step that needs neither.
        key_step = jax.random.split(key)[0] if params.obs_mode == "sensors" else key
        obs, state, reward, done, info = self.step_env(key_step, state, action, params)
        obs, state = lazy_where(done, _reset_from_split, (obs, state), key, params)
        return obs, state, reward, done, info

    def step_env(self, key: jax.Array, state: EnvState, action: jax.Array,
                 params: FunctionalParams) -> tuple[Any, ...]:  # fmt: skip
        obs, state, reward, terminated, truncated, info = core.step(key, state, action, params)
        return obs, state, reward, terminated | truncated, info

    def reset_env(self, key: jax.Array, params: FunctionalParams) -> tuple[jax.Array, EnvState]:
        return core.reset(key, params)

    def get_obs(self, state: EnvState, params: FunctionalParams | None = None,
                key: jax.Array | None = None) -> jax.Array:  # fmt: skip
        """The observation of ``state`` (``key``: the sensors' noise; none without it)."""
        params = self.default_params if params is None else params
        return observe(state, jax.random.PRNGKey(0) if key is None else key, params)

    def is_terminal(self, state: EnvState, params: FunctionalParams) -> jax.Array:
        return state.terminated | core.truncated(state, params)

    @property
    def name(self) -> str:
        return ENV_NAMES[self.config.vehicle]

    @property
    def num_actions(self) -> int:
        return self.config.description.n_inputs

    def action_space(self, params: FunctionalParams | None = None) -> spaces.Box:
        return spaces.Box(-1.0, 1.0, (self.num_actions,), np.float32)

    def observation_space(self, params: FunctionalParams | None = None) -> spaces.Box:
        box = self._obs_space
        return spaces.Box(box.low, box.high, box.shape, np.float32)
