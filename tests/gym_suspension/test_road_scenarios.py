"""Road scenarios: the events' shapes, their exact per-step inputs against solve_ivp, the
``road`` option of every env (spec strings, objects, CSV profiles), its errors, and J*."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import scipy.integrate

import gym_suspension
from gym_suspension.physics.cost import CostWeights
from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.physics.profile_inputs import scenario_inputs
from gym_suspension.road import scenarios as sc
from gym_suspension.road.spec import parse_road
from gym_suspension.vehicles import HalfCarParams, QuarterCarParams, half_car, quarter_car

PROFILE = Path(__file__).parents[1] / "data" / "road_profile.csv"
IDS = list(gym_suspension.VEHICLE_ENV_IDS.values())  # QuarterCar-v0 refuses road (below)


def reference_states(model: VehicleModel, tracks: tuple, T: int) -> np.ndarray:
    """(T + 1, n) states of the passive vehicle by solve_ivp (DOP853) between the profile's
    breakpoints, each jump of the road applied as the impulse ``E_c dz``."""
    v = model.vehicle
    speed = model.speed

    def road_under(t: float, pieces: list) -> tuple[np.ndarray, np.ndarray]:
        """Heights and road velocities under the contacts at ``t``, from ``pieces[c]``."""
        s = [speed * t - v.offsets[c] for c in range(v.n_contacts)]
        r = [sum(float(q.value(s[c])) for q in pieces[c]) for c in range(v.n_contacts)]
        p = [speed * sum(float(q.slope(s[c])) for q in pieces[c]) for c in range(v.n_contacts)]
        return np.array(r, dtype=float), np.array(p, dtype=float)

    def under(a: float, b: float) -> list:
        """Each contact's pieces between the breakpoints ``a`` and ``b`` (the others are 0)."""
        mid = [speed * 0.5 * (a + b) - v.offsets[c] for c in range(v.n_contacts)]
        return [[q for q in tracks[int(v.tracks[c])].pieces if q.start <= mid[c] < q.end]
                for c in range(v.n_contacts)]  # fmt: skip

    grid = np.arange(T + 1) * model.dt
    breaks, jumps = set(), []
    for c in range(v.n_contacts):
        road = tracks[int(v.tracks[c])]
        for piece in road.pieces:
            breaks |= {
                (e + v.offsets[c]) / speed for e in (piece.start, piece.end) if e != math.inf
            }
        jumps += [((s + v.offsets[c]) / speed, c, dz) for s, dz in road.jumps()]
    times = sorted(set(grid.tolist()) | {b for b in breaks if 0 < b < grid[-1]})
    x, out = np.zeros(v.n_states), [np.zeros(v.n_states)]
    for a, b in zip(times[:-1], times[1:], strict=True):
        for t_j, c, dz in jumps:
            if abs(t_j - a) < 1e-12:
                x = x + v.E[:, c] * dz
        pieces = under(a, b)

        def rhs(t: float, x: np.ndarray, pieces: list = pieces) -> np.ndarray:
            r, p = road_under(t, pieces)
            return v.A @ x + v.E @ p + v.Eh @ r

        x = scipy.integrate.solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12,
                                      atol=1e-15).y[:, -1]  # fmt: skip
        if np.any(np.isclose(b, grid, rtol=0, atol=1e-12)):
            out.append(x)
    return np.array(out)


SCENARIOS = {
    "bump": sc.bump(0.08, 0.5, 1.03),
    "pothole": sc.pothole(0.05, 0.6, 1.017),
    "step": sc.step(0.05, 1.0137),
    "ramp": sc.ramp(0.1, 1.5, 1.0),
    "sine": sc.sine(0.02, 0.7, 2, 1.011),
    "chirp": sc.chirp(0.02, 1.5, 0.75, 2.0, 1.0, points_per_wavelength=4),
    "bump+step": sc.bump(0.05, 0.4, 1.2) + sc.step(-0.03, 1.31),
}


@pytest.mark.parametrize("name", sorted(SCENARIOS))
@pytest.mark.parametrize("vehicle", ["quarter", "half"])
def test_scenario_inputs_are_the_exact_step(name: str, vehicle: str) -> None:
    """``x_{k+1} = Ad x_k + d_k`` with the scenario's ``d_k`` is solve_ivp's state at every
    step (deflection coordinates for the quarter car, absolute ones for the half car)."""
    v = quarter_car(QuarterCarParams()) if vehicle == "quarter" else half_car(HalfCarParams())
    model = VehicleModel.build(v, 0.01, CostWeights(), np.array([1.0]), 10.0)
    tracks = (SCENARIOS[name],) * v.n_tracks
    T = 45  # 0.45 s: every event is over by then
    d = scenario_inputs(model, tracks, T).disturbance
    x, states = np.zeros(v.n_states), [np.zeros(v.n_states)]
    for k in range(T):
        x = model.Ad @ x + d[k]
        states.append(x)
    ref = reference_states(model, tracks, T)
    scale = np.abs(ref).max(axis=0)
    assert np.all(np.abs(np.array(states) - ref) <= 1e-8 * scale + 1e-15)


def test_event_shapes() -> None:
    bump = sc.bump(height=0.08, length=0.5, at=20.0)
    assert bump.height(20.25) == pytest.approx(0.08) and bump.height(20.0) == 0.0
    assert bump.height([19.0, 20.5, 21.0]).tolist() == [0.0, 0.0, 0.0] and not bump.jumps()
    kerb = sc.step(height=0.05, at=3.0)
    assert kerb.jumps() == [(3.0, 0.05)] and kerb.height(100.0) == 0.05
    assert kerb.height(3.0, left=True) == 0.0 and kerb.height(3.0) == 0.05
    hole = sc.pothole(depth=0.05, length=0.6, at=10.0, edge=0.05)
    assert hole.height(10.3) == pytest.approx(-0.05) and not hole.jumps()
    ramp = sc.ramp(height=0.1, length=2.0, at=0.0)
    assert ramp.height(1.0) == pytest.approx(0.05) and ramp.slope(1.0) == pytest.approx(0.05)
    sine = sc.sine(amplitude=0.02, wavelength=2.0, cycles=3, at=1.0)
    assert sine.height(1.5) == pytest.approx(0.02) and sine.height(7.5) == 0.0
    chirp = sc.chirp()
    assert (
        not chirp.jumps() and chirp.bound() >= np.abs(chirp.height(np.linspace(0, 80, 4001))).max()
    )
    hump = sc.speed_bump(at=0.0)
    assert hump.height(1.85) == pytest.approx(0.075)


def test_measured_profile_is_linear_between_its_samples() -> None:
    profile = sc.load_profile(PROFILE)
    data = np.loadtxt(PROFILE, delimiter=",", skiprows=1)
    np.testing.assert_allclose(profile.height(data[:-1, 0]), data[:-1, 1], atol=1e-15)
    mid = (data[:-1, 0] + data[1:, 0]) / 2
    np.testing.assert_allclose(profile.height(mid), (data[:-1, 1] + data[1:, 1]) / 2, atol=1e-15)
    assert profile.height(-1.0) == 0.0 and profile.height(1e3) == pytest.approx(data[-1, 1])


def test_spec_strings_parse_to_their_events() -> None:
    choice = parse_road("iso8608:C+bump(height=0.08,length=0.5,at=50)", 1)
    assert (choice.standard, choice.road_class) == ("iso8608", "C")
    assert choice.tracks[0].height(50.25) == pytest.approx(0.08)
    alone = parse_road("bump(height=0.08, length=0.5, at=20) + step(height=0.02, at=30)", 2)
    assert alone.standard is None and len(alone.tracks) == 2
    assert alone.tracks[1].height(40.0) == pytest.approx(0.02)
    per_track = parse_road(["bump(at=5)", sc.step(0.01, 2.0)], 2)
    assert per_track.tracks[0].height(5.25) == pytest.approx(0.08)
    assert per_track.tracks[1].height(3.0) == 0.01
    assert parse_road(str(PROFILE), 1).tracks[0].name == "road_profile"


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("hump(at=3)", "road must be a Scenario, a spec string"),
        ("bump(height=high)", "is not key=number"),
        ("bump(size=3)", "unexpected keyword argument 'size'"),
        ("iso8608:Z+bump()", "classes are"),
        ("asphalt:C", "standard is one of"),
        (np.zeros(150), "got array"),
        (["bump()", "bump()"], "needs 1 entries"),
        ("missing.csv", "does not exist"),
        ("bump(height=0.1, length=-1)", "length must be a positive number"),
    ],
)
def test_bad_road_options_name_the_argument_and_what_is_allowed(value: object, match: str) -> None:
    with pytest.raises(ValueError, match=match) as info:
        gym.make("gym_suspension/HalfCar-v0", road=value)
    assert len(str(info.value)) < 600  # no array dump


def test_quarter_car_v0_refuses_the_road_option_naming_v1() -> None:
    with pytest.raises(ValueError, match=r"QuarterCar-v0 does not take road=.*QuarterCar-v1"):
        gym.make(gym_suspension.ENV_ID, road="bump()")
    with pytest.raises(ValueError, match=r"does not take road=.*QuarterCar-v1"):
        gym.make_vec(gym_suspension.ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                     road="bump()")  # fmt: skip


def test_a_random_road_is_named_once() -> None:
    env = gym.make("gym_suspension/HalfCar-v0", road="iso8608:B+bump()")
    assert (env.unwrapped.road_standard, env.unwrapped.road_class) == ("iso8608", "B")
    with pytest.raises(ValueError, match="give it once"):
        gym.make("gym_suspension/HalfCar-v0", road="iso8608:B+bump()", road_class="A")


@pytest.mark.parametrize("env_id", IDS)
def test_every_env_drives_the_scenario_alone_and_its_vector_env_too(env_id: str) -> None:
    """Without a random road the road under the front contact is the scenario's height at
    the step starts; the vector env's first car steps the same as the single env."""
    kw = {"road": "bump(height=0.08,length=0.5,at=10)+step(height=0.02,at=15.13)",
          "road_length": 30.0, "obs_mode": "preview"}  # fmt: skip
    env = gym.make(env_id, **kw)
    u = env.unwrapped
    obs, _ = env.reset(seed=0)
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **kw)
    vobs, _ = venv.reset(seed=0)
    front = int(np.argmin(u.vehicle.offsets))
    scenario = u.config.scenario[0]
    for k in range(u.n_episode_steps):
        action = np.full(env.action_space.shape, 0.1, np.float32)
        obs, reward, *_, info = env.step(action)
        vobs, vreward, *_, vinfo = venv.step(np.stack([action, action]))
        expected = scenario.height(u.speed * k * u.dt, left=True)
        assert float(np.ravel(info["road_height"])[front]) == pytest.approx(expected, abs=1e-15)
        assert vreward[0] == pytest.approx(reward, rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(vobs[0], obs, rtol=1e-5, atol=2e-6)
        assert env.observation_space.contains(obs)
    venv.close()


def test_clairvoyant_optimum_bounds_the_lqr_on_a_speed_bump() -> None:
    """J* of a scenario episode from its exact inputs; LQR's cost on it is above J*."""
    from baselines.control import clairvoyant_optimum, vehicle_lqr

    env = gym.make("gym_suspension/HalfCar-v0", road="speed_bump(at=10)", road_length=30.0)
    u = env.unwrapped
    env.reset(seed=0)
    inputs = u.episode_inputs
    T = u.n_episode_steps
    best = clairvoyant_optimum(u.vehicle_model, inputs.disturbance[:T], inputs.height[:T])
    K = vehicle_lqr(u.vehicle_model).K
    cost = 0.0
    for _ in range(T):
        force = -K @ u.state
        _, reward, *_ = env.step(np.clip(force / u.max_force, -1, 1).astype(np.float32))
        cost += -reward / u.reward_scale
    assert best.total_cost > 0 and cost >= best.total_cost * (1 - 1e-9)
