"""QuarterCarEnv: active suspension of a quarter car driven over a random road.

The quarter car is the family's ``quarter`` vehicle: this env is the family's
:class:`~gym_suspension.envs.env.VehicleEnv`, with the few things v1's users see that are
the quarter car's own (see the class docstring, "Implementation").
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from gym_suspension.envs.env import VehicleEnv
from gym_suspension.envs.quarter_config import EnvConfig, quarter_model
from gym_suspension.physics.cost import CostWeights
from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.physics.quarter_model import DiscreteModel
from gym_suspension.road.random_phase import RoadProfile
from gym_suspension.validation import short_repr
from gym_suspension.vehicles.quarter_params import QuarterCarParams

FloatArray = npt.NDArray[np.float64]


def random_road(config: EnvConfig, rng: np.random.Generator) -> RoadProfile:
    """A quarter car's road of ``config``, its phases drawn from ``rng``."""
    c = config
    return RoadProfile.random(rng, standard=c.road_standard, road_class=c.road_class,
                              speed=c.speed, road_length=c.road_length,
                              n_harmonics=c.n_harmonics)  # fmt: skip


def check_road(config: EnvConfig, road: Any) -> RoadProfile:
    """``road`` if it is a RoadProfile of ``config``'s spectrum (the reset option), else an error."""
    if not isinstance(road, RoadProfile):
        raise TypeError(f"reset option road must be a RoadProfile, got {short_repr(road)}")
    same = road.n_harmonics == config.n_harmonics and np.allclose(
        road.frequencies, config.frequencies, rtol=1e-12, atol=0.0
    )
    if not same or not np.allclose(road.amplitudes, config.amplitudes, rtol=1e-12, atol=0.0):
        raise ValueError(
            "reset option road must have this env's frequencies and amplitudes "
            "(same road_standard, road_class, speed, road_length, n_harmonics); "
            "use env.unwrapped.road_from_seed(seed) or RoadProfile.random(...)"
        )
    return road


def refuse_scenario_road(value: Any) -> TypeError:
    """v0's error for a reset option ``road`` of the ``road=`` kind (a scenario, a spec
    string, a profile path), which v0 does not take: ``QuarterCar-v1`` does."""
    return TypeError(
        "reset option road must be a RoadProfile on QuarterCar-v0 (its surface is fixed); "
        "road scenarios (a Scenario, a spec string, a profile path) are QuarterCar-v1's: "
        f"gym.make('gym_suspension/QuarterCar-v1', ...) takes them; got {short_repr(value)}"
    )


def v1_only_options(config: Any) -> list[str]:
    """The options given that ``QuarterCar-v1`` has and v0 does not (its surface is fixed)."""
    given = []
    if config.road is not None:
        given.append(f"road={config.road!r}")
    if config.cost_weighting != "none":
        given.append(f"cost_weighting={config.cost_weighting!r}")
    if config.damper_command == "force":
        given.append(f"damper_command={config.damper_command!r}")
    return given


class QuarterCarEnv(VehicleEnv):
    r"""
    ## Description

    A quarter car (body mass ``ms`` on a spring ``ks`` and damper ``bs``, wheel mass ``mu``
    on a tyre ``kt``, ``bt``) with an actuator force ``u`` between body and wheel drives
    at constant speed over one pass of a random road. The model is the paper's eq. (6)
    with its typos corrected (see the errata page of the docs)::

        dx/dt = A x + B u + D dxr/dt,   x = [xs - xu, xu - xr, dxs/dt, dxu/dt]

    It is linear, so each step is integrated exactly: the force is held over the step
    (zero-order hold) and the road velocity, a sum of sinusoids, is integrated in closed
    form. The road is the paper's random-phase series (grades A-E) or an ISO 8608 class
    (A-H), drawn at reset.

    ## Action Space

    | Num | Action                              | Min | Max | Unit          |
    |-----|-------------------------------------|-----|-----|---------------|
    | 0   | actuator force / ``max_force``      | -1  | 1   | dimensionless |

    Out-of-range actions are clipped; non-finite or wrongly shaped actions raise ValueError.
    A positive force pushes the body up and the wheel down.

    ## Observation Space

    float32, clipped to finite bounds. ``s_i`` is the passive car's RMS of state i on
    the configured road (``env.unwrapped.passive_rms``), so entries are O(1).

    | obs_mode  | Entries                                                    | Bound        |
    |-----------|------------------------------------------------------------|--------------|
    | state     | ``x_i / s_i``, i = 1..4                                    | +/- 50       |
    | preview   | state, then road height at distances 0, d, ..., ``preview_distance`` ahead of the wheel / road RMS | +/- 50, exact road bound |
    | full      | state, then ``sin(w_j t + theta_j)``, ``cos(w_j t + theta_j)`` for every harmonic (the exosystem state ``w`` per harmonic amplitude) | +/- 50, +/- 1 |
    | sensors   | body acceleration / RMS, suspension deflection / RMS, plus Gaussian noise ``sensor_noise`` (SI std) | +/- 50 |

    ## Rewards

    ``reward = -reward_scale * c_k`` with the stage cost of step k
    ``c_k = x_k'Q x_k + 2 x_k'N u_k + u_k'R u_k = w_a a_k^2 + w_s x1_k^2 + w_t x2_k^2 + r u_k^2``
    (``a_k`` the body acceleration at the start of the step, with the force ``u_k`` in
    newtons). ``env.unwrapped.cost_matrices()`` returns ``(Q, N, R)``.

    ## Starting State

    ``x0 = 0``: the car at rest in static equilibrium on the road (override with
    ``reset(options={"x0": ...})`` in SI units). The road is drawn from the env's generator,
    or fixed with ``options={"road_seed": int}`` or ``options={"road": RoadProfile}``.

    ## Episode End

    Truncation after one pass over the road, ``road_length / (speed dt)`` steps.
    Termination only when opted in: ``terminate_on_bump_stop`` (``|x1| > rattle_space``)
    or ``terminate_on_liftoff`` (dynamic tyre force above the static load).

    ## Arguments

    | Parameter               | Type             | Default            | Description |
    |-------------------------|------------------|--------------------|-------------|
    | params                  | QuarterCarParams | Table 2            | masses, stiffnesses, dampings |
    | road_standard           | str              | "paper"            | "paper" (Table 1) or "iso8608" |
    | road_class              | str              | "D"                | "A".."E" paper, "A".."H" ISO |
    | speed                   | float            | 20.0               | m/s, (0, 100] |
    | road_length             | float            | 400.0              | m, one episode |
    | n_harmonics             | int              | 200                | road harmonics (200 = 0.05-10 Hz at defaults) |
    | dt                      | float            | 0.01               | s, control period, (0, 0.1] |
    | max_force               | float            | 2000.0             | N, action 1.0 |
    | obs_mode                | str              | "state"            | "state", "preview", "full", "sensors" |
    | cost_weights            | CostWeights/dict | W = I, r = 1e-6    | body_acc, susp_defl, tire_defl, force |
    | reward_scale            | float            | 10.0               | reward = -reward_scale * cost |
    | preview_distance        | float            | 20.0               | m of road ahead (preview mode) |
    | preview_points          | int              | 20                 | intervals of the preview |
    | sensor_noise            | (float, float)   | (0, 0)             | std of acc (m/s^2), defl (m) |
    | param_ranges            | dict or None     | None               | field -> (low, high), drawn at reset |
    | rattle_space            | float            | 0.08               | m, bump-stop threshold |
    | terminate_on_bump_stop  | bool             | False              | end the episode at a bump stop |
    | terminate_on_liftoff    | bool             | False              | end the episode at tyre lift-off |
    | road                    | scenario or None | None               | road events or a measured profile, alone or on the random road |
    | cost_weighting          | str              | "none"             | "iso2631": weigh the accelerations by ISO 2631-1's Wk and We |
    | render_mode             | str or None      | None               | "rgb_array" or "human" |

    ```python
    import gymnasium as gym
    env = gym.make("gym_suspension:gym_suspension/QuarterCar-v0", obs_mode="preview")
    obs, info = env.reset(seed=0)
    ```

    ## Implementation

    The quarter car is one vehicle of the family (:mod:`gym_suspension.vehicles.quarter`):
    this env is :class:`~gym_suspension.envs.env.VehicleEnv` with ``VEHICLE =
    "quarter"``, stepped by the family's one compiled step (``physics/_kernel.c``, or the
    numpy reference step :func:`gym_suspension.physics.step.vehicle_step` without a
    compiler). What is the quarter car's own is small: v1's scalar info keys (``force``,
    ``road_height``, ``road_velocity`` as floats), the road as a :class:`RoadProfile`,
    ``last_force`` as a float, ``model`` as v1's :class:`DiscreteModel` (the family's
    model is ``vehicle_model``) and rendering (:mod:`gym_suspension.envs.quarter_render`). The family's options work here too
    (``actuator="lag"``, ``"semi_active"``).

    ## Vectorized environment

    ``gym.make_vec("gym_suspension/QuarterCar-v0", num_envs=n,
    vectorization_mode="vector_entry_point")`` returns the batched numpy twin with an
    independent road per car.

    ## Version History

    * v0: initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 50}
    VEHICLE = "quarter"
    SCALAR_INFO = True

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        super().__init__(None, **kwargs)  # the keyword arguments are checked first
        newer = v1_only_options(self._config)
        if newer:
            raise ValueError(
                f"QuarterCar-v0 does not take {', '.join(newer)}; "
                "gym.make('gym_suspension/QuarterCar-v1', ...) does"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self._nominal_discrete_model = quarter_model(self._config)
        self._discrete_model: DiscreteModel = self._nominal_discrete_model
        self._renderer: Any = None

    @property
    def road(self) -> RoadProfile | None:
        """This episode's road, None before the first reset."""
        return self._road  # type: ignore[no-any-return]

    @property
    def last_force(self) -> float:  # type: ignore[override]
        """Force command of the last step (N, clipped; the force applied with the ideal
        actuator); 0 after reset."""
        return float(super().last_force[0])

    @property
    def model(self) -> DiscreteModel:
        """This episode's exact discrete quarter car with v1's names (``params``, ``Ad``,
        ``Bd`` (4,), ``C``, ``Du`` (3,), ``gains`` (h, 4), ...), what the quarter car's
        baselines read; the step runs on the same matrices as ``vehicle_model``."""
        return self._discrete_model

    # ----- episode ------------------------------------------------------------------------
    def _episode_model(self) -> VehicleModel:
        model = super()._episode_model()
        c, params = self._config, self.episode_params
        self._discrete_model = (
            self._nominal_discrete_model
            if params is c.params
            else DiscreteModel.build(params, c.dt, c.cost_weights, c.frequencies)
        )
        return model

    def _draw_road(self, rng: np.random.Generator) -> RoadProfile:  # type: ignore[override]
        return random_road(self._config, rng)

    def road_from_seed(self, road_seed: int) -> RoadProfile:  # type: ignore[override]
        """The road that ``reset(options={"road_seed": road_seed})`` uses."""
        return super().road_from_seed(road_seed)  # type: ignore[return-value]

    def _check_road(self, road: Any) -> RoadProfile:  # type: ignore[override]
        return check_road(self._config, road)

    def _check_scenario(self, value: Any) -> Any:
        raise refuse_scenario_road(value)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[npt.NDArray[np.float32], dict[str, Any]]:
        result = super().reset(seed=seed, options=options)
        if self.render_mode == "human":
            self.render()
        return result

    def _build_kernel(self, x: FloatArray, k: int, u: FloatArray) -> None:
        super()._build_kernel(x, k, u)
        if self.render_mode == "human":  # the method below draws after each step
            self.__dict__.pop("step", None)

    def step(
        self, action: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for one step of ``dt``; see the class docstring."""
        result = super().step(action)
        if self.render_mode == "human":
            self.render()
        return result

    def __getstate__(self) -> dict[str, Any]:
        state = super().__getstate__()
        state.pop("_renderer", None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        state["_renderer"] = None
        super().__setstate__(state)

    # ----- rendering ------------------------------------------------------------------------
    def render(self) -> npt.NDArray[np.uint8] | None:  # type: ignore[override]
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode to make()")
            return None
        self._require_reset()
        from gym_suspension.envs.quarter_render import SuspensionRenderer

        if self._renderer is None:
            self._renderer = SuspensionRenderer(self._config, self.render_mode)
        return self._renderer.draw(self)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


__all__ = ["CostWeights", "QuarterCarEnv", "QuarterCarParams", "RoadProfile", "check_road",
           "random_road", "refuse_scenario_road", "v1_only_options"]  # fmt: skip
