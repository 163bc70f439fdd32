"""Gymnasium's functional API: a ``FuncEnv`` of every vehicle and its registered wrappers.

:class:`SuspensionFuncEnv` is the ``gymnasium.experimental.functional.FuncEnv`` of the
pure JAX env (:mod:`gym_suspension.functional.core`); ``FunctionalJaxEnv`` and
``FunctionalJaxVectorEnv`` wrap it as Gymnasium does for ``phys2d/CartPole-v1``, under
the ids ``gym_suspension/<Vehicle>Jax-v0`` (:mod:`gym_suspension.functional.registration`).
Observations and rewards are jax arrays (``metadata["jax"]``).
"""

from __future__ import annotations

from typing import Any, ClassVar

import jax
import numpy as np
from gymnasium import spaces
from gymnasium.envs.functional_jax_env import FunctionalJaxEnv, FunctionalJaxVectorEnv
from gymnasium.experimental.functional import FuncEnv
from gymnasium.vector import AutoresetMode

from gym_suspension.envs.config import VehicleConfig, make_vehicle_config
from gym_suspension.envs.observations import observation_space
from gym_suspension.functional import core
from gym_suspension.functional.export import FunctionalParams, functional_params
from gym_suspension.functional.observations import observe
from gym_suspension.functional.pytrees import EnvState, to_device

# Compiled once per configuration (the params' static fields are part of the pytree).
_initial = jax.jit(core.initial_state)
_transition = jax.jit(core.transition)
_observe = jax.jit(observe)


class SuspensionFuncEnv(FuncEnv[EnvState, jax.Array, jax.Array, jax.Array, jax.Array,
                                None, FunctionalParams]):  # fmt: skip
    """One vehicle as Gymnasium's functional env; keyword arguments as the numpy env's.

    The state after a transition holds that step's cost and flags, so ``reward`` and
    ``terminal`` read them (no second evaluation); ``transition_info`` works on a batch
    too (``FunctionalJaxVectorEnv`` calls it without vmap).
    """

    def __init__(self, vehicle: str = "quarter", **kwargs: Any) -> None:
        self.config: VehicleConfig = make_vehicle_config(kwargs, type(self).__name__, vehicle)
        self._params = to_device(functional_params(self.config))
        m = self.config.description.n_inputs
        self.action_space = spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
        self.observation_space = observation_space(self.config)
        super().__init__()

    def get_default_params(self, **kwargs: Any) -> FunctionalParams:
        return self._params

    def _p(self, params: FunctionalParams | None) -> FunctionalParams:
        return self._params if params is None else params

    def initial(self, rng: Any, params: FunctionalParams | None = None) -> EnvState:
        return _initial(rng, self._p(params))

    def transition(self, state: EnvState, action: Any, rng: Any,
                   params: FunctionalParams | None = None) -> EnvState:  # fmt: skip
        return _transition(state, action, self._p(params))

    def observation(self, state: EnvState, rng: Any,
                    params: FunctionalParams | None = None) -> jax.Array:  # fmt: skip
        return _observe(state, rng, self._p(params))

    def reward(self, state: EnvState, action: Any, next_state: EnvState, rng: Any,
               params: FunctionalParams | None = None) -> jax.Array:  # fmt: skip
        return core.reward_of(next_state, self._p(params))

    def terminal(self, state: EnvState, rng: Any,
                 params: FunctionalParams | None = None) -> jax.Array:  # fmt: skip
        return state.terminated

    def transition_info(self, state: EnvState, action: Any, next_state: EnvState,
                        params: FunctionalParams | None = None) -> dict[str, Any]:  # fmt: skip
        return core.step_info(next_state, self._p(params))


def _no_render(render_mode: str | None) -> None:
    if render_mode is not None:
        raise ValueError(
            f"the JAX envs do not render (render_mode must be None, got {render_mode!r}); "
            "render the numpy env gym_suspension/<Vehicle>-v0"
        )


class VehicleJaxEnv(FunctionalJaxEnv):
    """``FunctionalJaxEnv`` of one vehicle; truncated at the road's end as the numpy env."""

    VEHICLE: ClassVar[str] = "quarter"

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        _no_render(render_mode)
        func_env = SuspensionFuncEnv(self.VEHICLE, **kwargs)
        super().__init__(func_env, metadata={"render_modes": [], "jax": True})

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, _, info = super().step(action)
        return obs, reward, terminated, bool(info["truncated"]), info


class VehicleJaxVectorEnv(FunctionalJaxVectorEnv):
    """``FunctionalJaxVectorEnv`` of one vehicle, truncated at the road's end (next-step
    autoreset, as Gymnasium's)."""

    VEHICLE: ClassVar[str] = "quarter"

    def __init__(self, num_envs: int, render_mode: str | None = None, **kwargs: Any) -> None:
        _no_render(render_mode)
        func_env = SuspensionFuncEnv(self.VEHICLE, **kwargs)
        metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "jax": True}
        super().__init__(func_env, num_envs, func_env.config.n_episode_steps, metadata)


def _vehicle_classes(vehicle: str, name: str) -> tuple[type, type]:
    single = type(f"{name}JaxEnv", (VehicleJaxEnv,), {"VEHICLE": vehicle, "__module__": __name__})
    vector = type(f"{name}JaxVectorEnv", (VehicleJaxVectorEnv,),
                  {"VEHICLE": vehicle, "__module__": __name__})  # fmt: skip
    return single, vector


QuarterCarJaxEnv, QuarterCarJaxVectorEnv = _vehicle_classes("quarter", "QuarterCar")
HalfCarJaxEnv, HalfCarJaxVectorEnv = _vehicle_classes("half", "HalfCar")
FullCarJaxEnv, FullCarJaxVectorEnv = _vehicle_classes("full", "FullCar")
TrackedVehicleJaxEnv, TrackedVehicleJaxVectorEnv = _vehicle_classes("tracked", "TrackedVehicle")
