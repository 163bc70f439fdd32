"""QuarterCarVectorEnv: ``QuarterCar-v0``'s vector env, v0's interface over the family's.

The cars are the family's quarter vector env,
:class:`gym_suspension.envs.vector.QuarterCarVectorEnv`, ``QuarterCar-v1``'s (its episodes, road
tables, three autoreset modes, partial resets, compiled step); this module keeps only what
v0 promises on top of it: the single quarter car env's keyword arguments (the ideal or lag
actuator, no nonlinear elements), roads as :class:`~gym_suspension.road.random_phase.RoadProfile`,
float info per car under the single env's keys, and road height and velocity tables in
float32 (4096 cars' peak of a reset and an episode: 399 MB).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from gymnasium.vector import AutoresetMode

from gym_suspension.envs import vector
from gym_suspension.envs.checks import (
    INFO_KEYS,
    check_actions,
    check_road_seed,
    parse_reset_options,
)
from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.quarter_config import quarter_model
from gym_suspension.envs.quarter_env import (
    check_road,
    random_road,
    refuse_scenario_road,
    v1_only_options,
)
from gym_suspension.envs.reset_road import is_scenario_road
from gym_suspension.envs.vector_options import ResetRequest
from gym_suspension.physics.kernel import compiled  # noqa: F401  (tests switch it off here too)
from gym_suspension.road.random_phase import RoadProfile
from gym_suspension.vehicles.quarter_params import QuarterCarParams

FloatArray = npt.NDArray[np.float64]


class QuarterCarVectorEnv(vector.QuarterCarVectorEnv):
    """``num_envs`` independent quarter cars, the batched twin of :class:`QuarterCarEnv`.

    Takes the single env's keyword arguments. Car i behaves exactly like a single env
    driven over car i's road (to rounding; ``road_height`` and ``road_velocity`` are stored
    as float32). Each car draws its road at reset from ``self.np_random``, car after car
    (parameters first when ``param_ranges`` is set, then the phases), so a one-car vector
    env reproduces the single env of the same seed.

    Parameters
    ----------
    num_envs : int
        Number of cars.
    render_mode : None
        The vector env does not render; use the single env.
    autoreset_mode : AutoresetMode or str
        ``NEXT_STEP`` (default: the step after a done returns the reset observation with
        reward 0), ``SAME_STEP`` (the done step returns the reset observation and puts the
        final one in ``info["final_obs"]``) or ``DISABLED`` (reset with ``reset_mask``).
    **kwargs
        The single env's keyword arguments (``actuator="semi_active"`` excepted).

    Notes
    -----
    Observations are (num_envs, dim) float32; in state mode they are the transpose of a
    (n, num_envs) array (Fortran ordered, as CartPoleVectorEnv's), which saves a copy.
    ``info`` is a dict of fresh (num_envs,) arrays with the single env's keys, describing
    the start of the step. On a next-step autoreset the reset cars' entries describe their
    new start state with no force (cost 0). ``reset(options=...)`` takes ``x0`` ((n,) or
    (num_envs, n)), ``road`` (a RoadProfile, or one or None per car), ``road_seed`` (an
    int, or one int or None per car) and ``reset_mask`` (bool (num_envs,): reset only
    those cars). The env pickles and deep-copies (the copy resumes bit for bit); the
    compiled step is rebuilt from the configuration.

    This is :class:`gym_suspension.envs.vector.QuarterCarVectorEnv` (``QuarterCar-v1``'s,
    which takes every option of the family) with v0's options, info and float32 road tables.
    """

    ROAD_TYPE = RoadProfile

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        if "road_dtype" in kwargs:  # v0's tables are float32, not a keyword argument
            raise TypeError(
                "QuarterCarVectorEnv.__init__() got an unexpected keyword argument "
                "'road_dtype'; its road tables are float32 (QuarterCar-v1's vector env takes it)"
            )
        super().__init__(num_envs, render_mode, autoreset_mode, road_dtype="float32", **kwargs)
        self.model = quarter_model(self._config)  # v1's DiscreteModel of the nominal parameters

    def _check_config(self, config: VehicleConfig) -> None:
        unsupported = []
        if config.actuator == "semi_active":
            unsupported.append("actuator='semi_active'")
        if config.bump_stops:
            unsupported.append("bump_stops=True")
        if config.tire_contact != "bilateral":
            unsupported.append(f"tire_contact={config.tire_contact!r}")
        unsupported += v1_only_options(config)
        if unsupported:
            raise ValueError(
                f"QuarterCarVectorEnv does not take {', '.join(unsupported)}; use "
                "gym.make_vec('gym_suspension/QuarterCar-v1', ...) "
                "(gym_suspension.envs.vector.QuarterCarVectorEnv), which does"
            )

    # ----- v0's read-only views ------------------------------------------------------------
    @property
    def passive_rms(self) -> FloatArray:
        """RMS of ``[x1, x2, x3, x4, body_acc]`` of the passive car: the observation units."""
        return self._config.passive_rms.copy()

    def cost_matrices(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(Q, N, R)`` of the stage cost of the nominal parameters (u in N)."""
        m = self.model
        return m.Q.copy(), m.N.copy(), m.R.copy()

    @property
    def last_force(self) -> FloatArray:
        """(num_envs,) force of each car's last step (N); 0 after a reset."""
        return self._U[0].copy()

    @property
    def phases(self) -> FloatArray:
        """(h, num_envs) road phases of the current episodes."""
        return self._phases[0].copy()

    @property
    def episode_params(self) -> list[QuarterCarParams]:
        return list(self._params)

    def road(self, car: int) -> RoadProfile:  # type: ignore[override]
        """Car ``car``'s current road as a :class:`RoadProfile`."""
        c = self._config
        return RoadProfile(c.frequencies, c.amplitudes, self._phases[0, :, car], c.road_standard,
                           c.road_class, c.speed, c.road_length)  # fmt: skip

    def road_from_seed(self, road_seed: int) -> RoadProfile:  # type: ignore[override]
        """The road that ``reset(options={"road_seed": road_seed})`` gives a car."""
        return random_road(self._config, np.random.default_rng(check_road_seed(road_seed)))

    # ----- v0's options and info -----------------------------------------------------------
    def _reset_request(self, options: Any) -> ResetRequest:
        """v0's checks and messages (checks.parse_reset_options), as the family's request."""
        n, states = self.num_envs, self.vehicle.n_states
        road = options.get("road") if isinstance(options, dict) else None
        per_car = road if isinstance(road, (list, tuple)) else []
        if any(is_scenario_road(r) for r in [road, *per_car]):
            raise refuse_scenario_road(road)
        x0, roads, mask = parse_reset_options(
            options, n, lambda road: check_road(self._config, road), self.road_from_seed, states
        )
        start = np.empty((states, n))
        start[:] = x0.T if x0.ndim == 2 else x0[:, None]  # v0's default: zeros, at rest
        return ResetRequest(start, [None if r is None else r[None] for r in roads], mask)

    def step(self, actions: npt.ArrayLike) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        a = check_actions(actions, self.num_envs)  # v0's checks first, as before
        obs, reward, terminated, truncated, info = super().step(a[:, None])
        return obs, reward, terminated, truncated, v0_info(info)


def v0_info(info: dict[str, Any]) -> dict[str, Any]:
    """The family's info of the quarter car as v0's: (num_envs,) arrays under the single
    env's keys (force, road height and velocity as one float per car, not (num_envs, 1)),
    ``force_command`` after them with the lag, and ``final_info`` of those keys."""
    out = {"time": info["time"], "body_acc": info["body_acc"], "susp_defl": info["susp_defl"],
           "tire_defl": info["tire_defl"], "force": info["force"][:, 0],
           "road_height": info["road_height"][:, 0],
           "road_velocity": info["road_velocity"][:, 0], "cost": info["cost"],
           "bump_stop": info["bump_stop"], "tire_liftoff": info["tire_liftoff"]}  # fmt: skip
    if "force_command" in info:
        out["force_command"] = info["force_command"][:, 0]
    if "final_obs" in info:  # SAME_STEP: the ended cars' final info, of v0's keys
        mask = info["_final_obs"]
        final: dict[str, Any] = {}
        for key in INFO_KEYS:
            final[key], final[f"_{key}"] = out[key].copy(), mask
        out.update(final_obs=info["final_obs"], _final_obs=mask, final_info=final,
                   _final_info=mask)  # fmt: skip
    return out


__all__ = ["INFO_KEYS", "QuarterCarVectorEnv"]
