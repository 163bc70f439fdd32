"""The event-driven step at simultaneous events and grazes.

Before the fix, guards crossing at one instant (the left and right stations on identical
tracks, or the stations of a symmetric vehicle in pure heave) flipped each other back and
forth at that instant, and a guard leaving zero and returning within one guard sample (a
graze) was switched back at the instant it had switched: both ended in "more than 200
events ... a chattering contact" with time not advancing. Now every guard at an event takes
the side its trajectory leaves zero towards, together.

The reference is an independent integrator: scipy's solve_ivp (DOP853) on the nonlinear
vector field written from the physics (stop force ``-k (|s| - r) sign(s)`` beyond the
rattle space, tyre force ``max(0, L - f)``), which knows nothing of modes or events.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import gym_suspension.physics.piecewise as piecewise
from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.env import FullCarEnv, HalfCarEnv
from gym_suspension.physics.discrete import draw_track_phases, vehicle_inputs
from gym_suspension.physics.piecewise import EventLog
from gym_suspension.vehicles.elements import force_columns, wheel_force_columns

AGREEMENT = 1e-8
"""Largest difference from the reference, relative to each state's largest magnitude."""

ISSUE = {"track_coherence": 1.0, "bump_stops": True, "rattle_space": 0.01, "road_class": "E",
         "speed": 30.0, "road_length": 6.0, "n_harmonics": 60}  # fmt: skip


def reference_run(config: VehicleConfig, amplitudes: np.ndarray, phases: np.ndarray,
                  x0: np.ndarray, forces: np.ndarray) -> np.ndarray:  # fmt: skip
    """States at the step ends by solve_ivp on the physical field (no modes, no events).

    The field is continuous with a kink at each switch; DOP853's error control shrinks the
    steps there, which at rtol 1e-12 leaves errors ~1e-10 of the state. The columns ``F``,
    ``G`` are checked against the parameters in tests/gym_suspension/test_nonlinear.py.
    """
    v = config.description
    F, G = force_columns(v)[0], wheel_force_columns(v)
    S = v.C[v.outputs_of_kind("susp_defl")]
    k = np.asarray(config.bump_stop_stiffness) if config.bump_stops else np.zeros(S.shape[0])
    unilateral = config.tire_contact == "unilateral"
    rr, tire, w = config.rattle_space, v.tire, config.frequencies
    tracks = np.array([c.track for c in v.contacts])
    tau = v.offsets / config.speed

    def rhs(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        arg = w[None, :] * (t - tau[:, None]) + phases[tracks]
        r, p = (amplitudes * np.sin(arg)).sum(1), (amplitudes * w * np.cos(arg)).sum(1)
        s = S @ x
        stop = -k * (np.maximum(0.0, s - rr) - np.maximum(0.0, -s - rr))
        dx = v.A @ x + v.B @ u + v.E @ p + v.Eh @ r + F @ stop
        if unilateral:
            f = tire.Tx @ x + tire.Th @ r + tire.Tv @ p
            dx += G @ np.maximum(0.0, f - tire.static_load)
        return dx

    x, out = x0.copy(), [x0.copy()]
    for step, u in enumerate(forces):
        t = step * config.dt
        sol = solve_ivp(rhs, (t, t + config.dt), x, args=(u,), method="DOP853", rtol=1e-12,
                        atol=1e-15)  # fmt: skip
        assert sol.success, sol.message
        x = sol.y[:, -1]
        out.append(x.copy())
    return np.array(out)


def piecewise_run(config: VehicleConfig, amplitudes: np.ndarray, phases: np.ndarray,
                  x0: np.ndarray, forces: np.ndarray) -> tuple[np.ndarray, int]:  # fmt: skip
    """States at the step ends by the event-driven step, and its number of switches."""
    pw = config.piecewise
    road = pw.road(amplitudes, phases)
    x, out, events = x0.copy(), [x0.copy()], 0
    for k, u in enumerate(forces):
        x, n = pw.step(road, x, u, k)
        out.append(x)
        events += n
    return np.array(out), events


def relative_error(ours: np.ndarray, ref: np.ndarray) -> float:
    """Largest difference relative to each state's largest magnitude, floored at 1e-6 of
    the largest state's (the roll states of a car on identical tracks are rounding)."""
    scale = np.abs(ref).max(axis=0)
    return float(np.max(np.abs(ours - ref) / np.maximum(scale, 1e-6 * scale.max())))


def visited(config: VehicleConfig) -> list[dict[str, bool]]:
    """Each visited mode as ``{guard name: engaged}``."""
    pw = config.piecewise
    return [dict(zip(pw.guard_names, mode, strict=True)) for mode in pw.modes]


def left_right_together(config: VehicleConfig) -> bool:
    """Whether every visited mode engages each element on both sides or neither."""
    return all(
        on == mode[name.replace("_left", "_right")]
        for mode in visited(config)
        for name, on in mode.items()
        if name.endswith("_left")
    )


def some_pair_engaged(config: VehicleConfig) -> bool:
    return any(
        on and mode[name.replace("_left", "_right")]
        for mode in visited(config)
        for name, on in mode.items()
        if name.endswith("_left")
    )


# ----- simultaneous events ------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_issues_full_car_on_identical_tracks_steps_on(seed: int) -> None:
    """A full car on identical tracks that once stalled (at step 8 with seed 1, step 11
    with seed 0 on another machine): the left and right stops switch together."""
    env = FullCarEnv(**ISSUE)
    env.reset(seed=seed)
    bumps = 0
    for _ in range(20):
        *_, info = env.step(np.zeros(4, np.float32))
        bumps += info["bump_stop"]
    config = env.unwrapped.config
    assert bumps > 0 and some_pair_engaged(config)
    assert left_right_together(config)  # never one side at a simultaneous crossing


def coherent_full_car(seed: int) -> tuple[VehicleConfig, np.ndarray, np.ndarray, np.ndarray]:
    """That full car on identical tracks, at the configuration's level."""
    config = VehicleConfig(vehicle="full", **ISSUE)
    rng = np.random.default_rng(seed)
    phases = draw_track_phases(rng, config.description.n_tracks, config.n_harmonics, True)
    inputs = vehicle_inputs(config.vehicle_model, config.amplitudes, phases, 1)
    return config, config.amplitudes, phases, config.description.at_rest_on(inputs.height[0])


def test_full_car_simultaneous_events_match_the_independent_integrator() -> None:
    """Over 20 steps with the left and right stops switching at the same instants."""
    config, amplitudes, phases, x0 = coherent_full_car(seed=0)  # stalled at step 11
    forces = np.zeros((20, 4))
    ours, events = piecewise_run(config, amplitudes, phases, x0, forces)
    assert events >= 8 and some_pair_engaged(config) and left_right_together(config)
    ref = reference_run(config, amplitudes, phases, x0, forces)
    assert relative_error(ours, ref) < AGREEMENT


@pytest.mark.parametrize(
    ("contact", "heave_rate"), [({}, 1.0), ({"tire_contact": "unilateral"}, 2.0)]
)
def test_tracked_stations_in_pure_heave_switch_together(contact: dict[str, Any],
                                                        heave_rate: float) -> None:  # fmt: skip
    """The tracked vehicle is symmetric fore and aft with equal stations: on a flat road a
    heave motion keeps the six stations identical, so their stops (and, at 2 m/s, their
    tyres lifting off) cross at the same instants. Stalled in step 1 before."""
    config = VehicleConfig(vehicle="tracked", bump_stops=True, rattle_space=0.01, **contact)
    v = config.description
    flat = np.zeros_like(config.amplitudes)
    phases = np.zeros((v.n_tracks, config.n_harmonics))
    x0 = v.at_rest_on(np.zeros(v.n_contacts))
    x0[v.n_states // 2] = heave_rate  # the hull's (m/s, up)
    forces = np.zeros((60, v.n_inputs))
    ours, events = piecewise_run(config, flat, phases, x0, forces)
    modes = config.piecewise.modes
    stations = v.n_inputs
    for mode in modes:  # all six stations' elements of a kind together, or none
        for kind in range(len(mode) // stations):
            assert len(set(mode[kind * stations : (kind + 1) * stations])) == 1, mode
    assert len(modes) >= 3 and events >= 3 * stations  # in and out of both stops at least
    if contact:
        assert any(all(mode[-stations:]) for mode in modes)  # all six in the air
    ref = reference_run(config, flat, phases, x0, forces)
    assert relative_error(ours, ref) < AGREEMENT


# ----- a graze: out of a stop and back within one guard sample --------------------------------
def test_a_graze_within_one_sample_is_located_not_flipped_back() -> None:
    """The suspension leaves its extension stop at 5.4 cm/s and the force pulls it back in
    after 0.98 of a guard sample: both modes' first samples have the guard on its wrong
    side, and the step stalled at t = 0 flipping between them."""
    config = VehicleConfig(vehicle="quarter", bump_stops=True, actuator="semi_active",
                           dt=0.05, rattle_space=0.01)  # fmt: skip
    pw, v = config.piecewise, config.description
    flat = np.zeros_like(config.amplitudes)
    phases = np.zeros((1, config.n_harmonics))
    road = pw.road(flat, phases)
    u = np.array([2000.0])  # pulls the suspension open against its spring
    x0 = np.array([0.01, 0.0, 0.0, 0.0])  # the deflection at the extension stop, at rest
    free = pw.mode((False, False))
    h = config.dt / math.ceil(config.dt * free.omega * pw.samples_per_radian)
    pull = float(pw.S[0] @ v.A @ (v.A @ x0 + v.B @ u))  # the deflection's acceleration
    x0[2] = -pull * 0.98 * h / 2  # leaving the stop: back after ~0.98 h
    x1, events = pw.step(road, x0, u, 0)
    ref = reference_run(config, flat, phases, x0, u[None])
    assert events == 1  # engaged again after the graze, not at t = 0
    assert relative_error(np.array([x0, x1]), ref) < AGREEMENT
    assert pw.S[0] @ x1 > config.rattle_space  # in the stop at the step end


def test_the_semi_active_half_car_found_by_fuzzing_steps_on() -> None:
    """A single-guard stall found by fuzzing (the rear compression stop, leaving and
    re-entering within one sample in step 12)."""
    env = HalfCarEnv(actuator="semi_active", bump_stops=True,
                     damping_range=(241.42814527328107, 1360.7744166189111),
                     max_force=32.468802486881046, rattle_space=0.026093594898388292,
                     road_class="E", speed=27.08465033755732, dt=0.05,
                     road_length=26.407534079118392, n_harmonics=6)  # fmt: skip
    env.reset(seed=320988552)
    rng = np.random.default_rng(320988552)
    for _ in range(env.unwrapped.n_episode_steps):
        a = rng.choice([rng.uniform(-1, 1), 1.0, -1.0, 0.0, 1e6], size=env.action_space.shape)
        obs, *_ = env.step(a)
        assert np.all(np.isfinite(obs))
    assert len(env.unwrapped.config.piecewise.modes) > 1


# ----- a chatter is told apart from a stall ------------------------------------------------
def test_many_switches_at_distinct_instants_are_a_chatter(monkeypatch) -> None:
    """A limit below a real step's events gives the chatter message, not the stall's."""
    monkeypatch.setattr(piecewise, "MAX_EVENTS", 1)
    config = VehicleConfig(vehicle="half", bump_stops=True, rattle_space=0.01)
    v, pw = config.description, config.piecewise
    road = pw.road(np.zeros_like(config.amplitudes), np.zeros((1, config.n_harmonics)))
    x = v.at_rest_on(np.zeros(v.n_contacts))
    x[v.n_states // 2] = 1.0  # heave: the front stop engages, then the rear one
    x, _ = pw.step(road, x, np.zeros(v.n_inputs), 0)
    wanted = r"in step 1 .* chattering contact.* 2 distinct instants, the closest 0.0011 s apart"
    with pytest.raises(RuntimeError, match=wanted):
        pw.step(road, x, np.zeros(v.n_inputs), 1)


def test_switches_without_time_advancing_are_a_stall() -> None:
    log = EventLog(7, 0.07, ("stop_a", "stop_b"), max_at_instant=4)
    log.switched(1e-3, [0])
    log.switched(1e-3 + 1e-13, [1])  # the same instant, to the root finder's tolerance
    for _ in range(2):
        log.switched(1e-3, [0, 1])
    with pytest.raises(RuntimeError, match=r"stalled in step 7 .*stop_a, stop_b.*internal"):
        log.switched(1e-3, [0])


def test_an_event_log_counts_switches_and_instants() -> None:
    log = EventLog(0, 0.0, ("a", "b", "c"), max_at_instant=10)
    log.switched(0.0, [0, 1])
    log.switched(2e-3, [2])
    log.switched(2e-3, [])  # an event that changed no mode
    assert (log.events, log.instants, log.shortest) == (3, 2, 2e-3)
