"""Stable-Baselines3 adapter: the vector env as an SB3 ``VecEnv`` with same-step autoreset.

``QuarterCarVecEnv(num_envs, **kwargs)`` steps all cars with one call to
:class:`~gym_suspension.envs.quarter_vector.QuarterCarVectorEnv` instead of one Python env per car
(``DummyVecEnv``), and speaks SB3's API: ``step`` returns ``(obs, rewards float32,
dones, infos)`` with one info dict per car; a car that is done is reset in the same step,
its final observation in ``infos[i]["terminal_observation"]`` and
``infos[i]["TimeLimit.truncated"]`` set when the road ran out without a termination.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.error import DependencyNotInstalled
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env.base_vec_env import (
        VecEnv,
        VecEnvIndices,
        VecEnvObs,
        VecEnvStepReturn,
    )
except ImportError as e:  # pragma: no cover - depends on the installed extras
    raise DependencyNotInstalled(
        'stable-baselines3 is not installed, run `pip install "gym-suspension[train]"`'
    ) from e

from gym_suspension.envs.quarter_vector import QuarterCarVectorEnv

__all__ = ["QuarterCarVecEnv", "SuspensionVecEnv", "VehicleVecEnv"]


def _scalar_or_row(value: Any) -> Any:
    """A float for one actuator (as the quarter car's single env), else the (m,) row."""
    return float(value) if np.ndim(value) == 0 else np.array(value)


# Per-car values that the single env exposes as attributes; everything else is the same
# for every car and is read from the vector env once.
_PER_CAR = {
    "state": lambda venv, i: venv.state[i],
    "time": lambda venv, i: float(venv.time[i]),
    "step_index": lambda venv, i: int(venv.step_index[i]),
    "last_force": lambda venv, i: _scalar_or_row(venv.last_force[i]),
    "road": lambda venv, i: venv.road(i),
    "episode_params": lambda venv, i: venv.episode_params[i],
}


class SuspensionVecEnv(VecEnv):
    """SB3 ``VecEnv`` over one vector env of the package (same-step autoreset).

    Parameters
    ----------
    venv : QuarterCarVectorEnv or VehicleVectorEnv
        Created with ``autoreset_mode=AutoresetMode.SAME_STEP``.

    Notes
    -----
    Seeds from :meth:`seed` are used at the next :meth:`reset`: the vehicles draw their
    roads from one generator seeded with the first seed (the vector env's seeding), so a
    seeded run reproduces. Options from :meth:`set_options` may differ per vehicle for
    ``x0``, ``road`` and ``road_seed``. ``get_attr`` returns per-vehicle values for
    ``state``, ``time``, ``step_index``, ``last_force``, ``road`` and ``episode_params``,
    and the vector env's attribute (the configuration, ``passive_rms``, ...) for every
    vehicle otherwise; ``env_method`` calls the vector env's method once and repeats the
    result. Each info dict holds the single env's keys for its vehicle.
    """

    def __init__(self, venv: Any) -> None:
        if venv.autoreset_mode is not AutoresetMode.SAME_STEP:
            raise ValueError(
                "venv must be created with autoreset_mode=AutoresetMode.SAME_STEP, got "
                f"{venv.autoreset_mode}"
            )
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: npt.NDArray[Any] | None = None
        self._n_states = int(venv.state.shape[1]) if hasattr(venv, "vehicle") else 4

    # ----- stepping ---------------------------------------------------------------------------
    def reset(self) -> VecEnvObs:
        seed = self._seeds[0]
        obs, _ = self.venv.reset(seed=seed, options=self._merged_options())
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def _merged_options(self) -> dict[str, Any] | None:
        per_car = self._options
        if not any(per_car):
            return None
        if all(o == per_car[0] for o in per_car[1:]):
            return dict(per_car[0])
        keys = set().union(*per_car)
        merged: dict[str, Any] = {}
        for key in keys:
            values = [o.get(key) for o in per_car]
            if key == "x0":
                zero = np.zeros(self._n_states)
                merged[key] = np.array([zero if v is None else v for v in values])
            elif key in ("road", "road_seed"):
                merged[key] = values
            else:
                raise ValueError(f"option {key!r} must be the same for every car")
        return merged

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        actions = self._actions
        if actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        self._actions = None
        n = self.num_envs
        if isinstance(actions, np.ndarray) and actions.shape == (n,):
            actions = actions[:, None]
        obs, rewards, terminated, truncated, info = self.venv.step(actions)
        dones = terminated | truncated
        time_limit = truncated & ~terminated
        keys = [key for key in info if not key.startswith(("final_", "_"))]
        columns = [info[key].tolist() for key in keys]
        columns.append(time_limit.tolist())
        keys.append("TimeLimit.truncated")
        infos = [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]
        if "final_obs" in info:
            final = info["final_obs"]
            for i in np.flatnonzero(dones).tolist():
                infos[i]["terminal_observation"] = final[i]
                self.reset_infos[i] = {}
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    # ----- attributes ---------------------------------------------------------------------------
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        index = list(self._get_indices(indices))
        if attr_name in _PER_CAR:
            return [_PER_CAR[attr_name](self.venv, i) for i in index]
        value = getattr(self.venv, attr_name)
        return [value for _ in index]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        index = list(self._get_indices(indices))
        if sorted(index) != list(range(self.num_envs)):
            raise ValueError(
                f"set_attr({attr_name!r}) sets the attribute for every car at once "
                "(indices=None); the cars share one vector env"
            )
        setattr(self.venv, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        index = list(self._get_indices(indices))
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in index]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        # The cars are not gymnasium envs, so no gymnasium wrapper can sit around them.
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


class QuarterCarVecEnv(SuspensionVecEnv):
    """SB3 ``VecEnv`` of ``num_envs`` quarter cars (see :class:`SuspensionVecEnv`).

    ``venv``: an existing :class:`QuarterCarVectorEnv` created with
    ``autoreset_mode=AutoresetMode.SAME_STEP`` (then ``num_envs`` and ``kwargs`` are
    ignored); otherwise one is made from the single env's keyword arguments.
    """

    def __init__(
        self, num_envs: int = 1, *, venv: QuarterCarVectorEnv | None = None, **kwargs: Any
    ) -> None:
        if venv is None:
            venv = QuarterCarVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs)
        super().__init__(venv)


class VehicleVecEnv(SuspensionVecEnv):
    """SB3 ``VecEnv`` of ``num_envs`` vehicles of ``vehicle`` ("quarter" (``QuarterCar-v1``),
    "half", "full", "tracked"), with the env classes' defaults: those of each vehicle's
    first id (``HalfCar-v0``). :meth:`from_env_id` builds the adapter of any version."""

    def __init__(self, vehicle: str, num_envs: int = 1, **kwargs: Any) -> None:
        from gym_suspension.envs import vector as vehicle_vector
        from gym_suspension.vehicles.registry import vehicle_spec

        cls = getattr(vehicle_vector, f"{vehicle_spec(vehicle).class_name}VectorEnv")
        super().__init__(cls(num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **kwargs))

    @classmethod
    def from_env_id(cls, env_id: str, num_envs: int = 1, **kwargs: Any) -> VehicleVecEnv:
        """The adapter of a registered id of the family, any version: the id's registered
        defaults (``HalfCar-v1``'s cost weights) with ``kwargs`` over them, as
        ``gym.make(env_id, **kwargs)`` builds each of its vehicles.

        A ValueError lists the ids for any other (``QuarterCar-v0`` has
        :class:`QuarterCarVecEnv`).
        """
        from gym_suspension.vehicles.registry import resolve_env_id

        vehicle, made = resolve_env_id(env_id, kwargs)
        return cls(vehicle, num_envs, **made)
