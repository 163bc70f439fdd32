"""Bump stops and unilateral tyre contact : the exact event-driven step.

The reference is scipy's solve_ivp (DOP853, rtol 1e-12) on the nonlinear vector field
written directly from the physics (stop force ``-k (|s| - r) sign(s)`` beyond the rattle
space, tyre force ``max(0, L - f)``), with the guards as terminal events.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.env import VehicleEnv
from gym_suspension.envs.vector import VehicleVectorEnv
from gym_suspension.physics.discrete import draw_track_phases, vehicle_inputs
from gym_suspension.physics.piecewise import PiecewiseVehicle
from gym_suspension.vehicles.elements import (
    BUMP_STOP_RATIO,
    force_columns,
    station_stiffness,
    wheel_force_columns,
)
from gym_suspension.vehicles.full import full_car_mechanics
from gym_suspension.vehicles.mechanics import GRAVITY
from gym_suspension.vehicles.tracked import tracked_mechanics

ROUGH = {"road_class": "E", "speed": 30.0, "rattle_space": 0.02}


class Q(VehicleEnv):
    VEHICLE = "quarter"


class QV(VehicleVectorEnv):
    VEHICLE = "quarter"


def physical_columns(config: VehicleConfig) -> tuple[np.ndarray, np.ndarray]:
    """``(F, G)`` written from the parameters (not from the description's matrices)."""
    v, p = config.description, config.params
    n = v.n_states
    if config.vehicle in ("full", "tracked"):  # from the mechanics: [0; M^-1 S'], [0; M^-1 W']
        build = {"full": full_car_mechanics, "tracked": tracked_mechanics}[config.vehicle]
        mech = build(p)
        inv_m = 1.0 / np.diag(mech.M)[:, None]
        zeros = np.zeros_like(mech.S.T)
        F, G = np.vstack([zeros, inv_m * mech.S.T]), np.vstack([zeros, inv_m * mech.W.T])
    elif config.vehicle == "quarter":  # x = [xs - xu, xu - xr, dxs, dxu]
        F = np.array([[0.0, 0.0, 1.0 / p.ms, -1.0 / p.mu]]).T
        G = np.array([[0.0, 0.0, 0.0, 1.0 / p.mu]]).T
    else:  # half car: q = [z, theta, z_uf, z_ur], x = [q; dq]
        F = np.zeros((8, 2))
        F[4], F[5] = 1.0 / p.ms, np.array([p.a, -p.b]) / p.iy
        F[6, 0], F[7, 1] = -1.0 / p.muf, -1.0 / p.mur
        G = np.zeros((8, 2))
        G[6, 0], G[7, 1] = 1.0 / p.muf, 1.0 / p.mur
    pad = n - F.shape[0]  # the lag's force states
    F = np.vstack([F, np.zeros((pad, F.shape[1]))])
    return F, np.vstack([G, np.zeros((pad, G.shape[1]))])


def reference_run(config: VehicleConfig, phases: np.ndarray, x0: np.ndarray, forces: np.ndarray,
                  lagged_B: np.ndarray | None = None) -> tuple[np.ndarray, int]:  # fmt: skip
    """States at the step ends by solve_ivp with terminal events at every element switch."""
    v = config.description
    F, G = physical_columns(config)
    if lagged_B is not None:
        F = lagged_B
    k = np.asarray(config.bump_stop_stiffness)
    rr, tire = config.rattle_space, v.tire
    L = tire.static_load
    S = v.C[v.outputs_of_kind("susp_defl")]
    w, a = config.frequencies, config.amplitudes
    tracks = np.array([c.track for c in v.contacts])
    tau = v.offsets / config.speed

    def road(t: float) -> tuple[np.ndarray, np.ndarray]:
        arg = w[None, :] * (t - tau[:, None]) + phases[tracks]
        return (a * np.sin(arg)).sum(1), (a * w * np.cos(arg)).sum(1)

    def rhs(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        r, p = road(t)
        s = S @ x
        stop = -k * (np.maximum(0.0, s - rr) - np.maximum(0.0, -s - rr))
        f = tire.Tx @ x + tire.Th @ r + tire.Tv @ p
        return v.A @ x + v.B @ u + v.E @ p + v.Eh @ r + F @ stop + G @ np.maximum(0.0, f - L)

    events = []
    for i in range(S.shape[0]):
        events.append(lambda t, x, u, i=i: S[i] @ x - rr)
        events.append(lambda t, x, u, i=i: -S[i] @ x - rr)
    for j in range(L.size):
        events.append(lambda t, x, u, j=j: tire.Tx[j] @ x + tire.Th[j] @ road(t)[0]
                      + tire.Tv[j] @ road(t)[1] - L[j])  # fmt: skip
    active = np.array([e(0.0, x0, None) > 0 for e in events])
    x, out, n_events = x0.copy(), [x0.copy()], 0
    for step, u in enumerate(forces):
        t, t_end = step * config.dt, (step + 1) * config.dt
        while True:
            for j, e in enumerate(events):
                e.terminal, e.direction = True, (-1.0 if active[j] else 1.0)
            sol = solve_ivp(rhs, (t, t_end), x, args=(u,), method="DOP853", rtol=1e-12,
                            atol=1e-14, events=events)  # fmt: skip
            if sol.status != 1:
                x = sol.y[:, -1]
                break
            j = next(i for i, te in enumerate(sol.t_events) if te.size)
            t, x = sol.t_events[j][0], sol.y_events[j][0]
            active[j] = not active[j]
            n_events += 1
        out.append(x.copy())
    return np.array(out), n_events


def piecewise_run(config: VehicleConfig, phases: np.ndarray, x0: np.ndarray,
                  forces: np.ndarray) -> tuple[np.ndarray, int]:  # fmt: skip
    pw, model = config.piecewise, config.vehicle_model
    road = pw.road(config.amplitudes, phases)
    inputs = vehicle_inputs(model, config.amplitudes, phases, forces.shape[0] + 1)
    x, out, n_events = x0.copy(), [x0.copy()], 0
    for k, u in enumerate(forces):
        linear = model.Ad @ x + model.Bd @ u + inputs.disturbance[k]
        x, events = pw.step(road, x, u, k, linear)
        out.append(x)
        n_events += events
    return np.array(out), n_events


def rough_case(vehicle: str, n_steps: int, force: float, seed: int = 0, **extra):
    config = VehicleConfig(vehicle=vehicle, bump_stops=True, tire_contact="unilateral",
                           **ROUGH, **extra)  # fmt: skip
    rng = np.random.default_rng(seed)
    phases = draw_track_phases(rng, config.description.n_tracks, config.n_harmonics, False)
    inputs = vehicle_inputs(config.vehicle_model, config.amplitudes, phases, 1)
    x0 = config.description.at_rest_on(inputs.height[0])
    forces = rng.uniform(-force, force, (n_steps, config.description.n_inputs))
    return config, phases, x0, forces


def engaged(config: VehicleConfig) -> set[str]:
    """Which kinds of element some visited mode engaged."""
    pw = config.piecewise
    kinds = set()
    for mode in pw.modes:
        for name, on in zip(pw.guard_names, mode, strict=True):
            if on:
                kinds.add(name.split("_")[0])
    return kinds


@pytest.mark.parametrize(("vehicle", "n_steps"), [("quarter", 160), ("half", 120)])
def test_matches_solve_ivp_with_events(vehicle: str, n_steps: int) -> None:
    config, phases, x0, forces = rough_case(vehicle, n_steps, 1500.0)
    if vehicle == "quarter":  # its 10 cm static tyre deflection: dropped from 20 cm instead
        x0[1] += 0.2
    ours, n_ours = piecewise_run(config, phases, x0, forces)
    ref, n_ref = reference_run(config, phases, x0, forces)
    assert engaged(config) == {"bump", "liftoff"}  # both elements switched on and off
    assert n_ours == n_ref > 4
    scale = np.abs(ref).max(axis=0)
    assert np.max(np.abs(ours - ref) / scale) < 1e-6


@pytest.mark.parametrize(("vehicle", "force"), [("full", 3e3), ("tracked", 3e4)])
def test_full_car_and_tracked_vehicle_match_solve_ivp(vehicle: str, force: float) -> None:
    config, phases, x0, forces = rough_case(vehicle, 40, force, seed=2)
    ours, n_ours = piecewise_run(config, phases, x0, forces)
    ref, n_ref = reference_run(config, phases, x0, forces)
    assert "bump" in engaged(config) and n_ours == n_ref > 2
    assert np.max(np.abs(ours - ref) / np.abs(ref).max(axis=0)) < 1e-6


def test_matches_solve_ivp_with_actuator_lag() -> None:
    config, phases, x0, forces = rough_case("quarter", 100, 1500.0, seed=1, actuator="lag")
    ours, _ = piecewise_run(config, phases, x0, forces)
    base = VehicleConfig(vehicle="quarter").description
    lagged_F = np.vstack([base.B, np.zeros((1, 1))])
    ref, n_ref = reference_run(config, phases, x0, forces, lagged_B=lagged_F)
    assert n_ref > 2
    assert np.max(np.abs(ours - ref) / np.abs(ref).max(axis=0)) < 1e-6


def test_columns_and_static_loads_from_the_physics() -> None:
    for vehicle in ("quarter", "half", "full", "tracked"):
        config = VehicleConfig(vehicle=vehicle)
        F, G = physical_columns(config)
        np.testing.assert_allclose(wheel_force_columns(config.description), G, rtol=1e-14)
        np.testing.assert_allclose(force_columns(config.description)[0], F, rtol=1e-14)
    q = VehicleConfig(vehicle="quarter").params
    quarter = VehicleConfig(vehicle="quarter").description
    assert quarter.tire.static_load[0] == pytest.approx((q.ms + q.mu) * GRAVITY, rel=1e-14)
    p = VehicleConfig(vehicle="half").params
    Lf, Lr = VehicleConfig(vehicle="half").description.tire.static_load
    # Vertical balance of the whole car and moment balance of the body about its CG.
    assert Lf + Lr == pytest.approx((p.ms + p.muf + p.mur) * GRAVITY, rel=1e-12)
    assert (Lf - p.muf * GRAVITY) * p.a == pytest.approx((Lr - p.mur * GRAVITY) * p.b, rel=1e-12)
    lag = VehicleConfig(vehicle="half", actuator="lag").description
    F_lag, DF_lag = force_columns(lag)
    half = VehicleConfig(vehicle="half").description
    np.testing.assert_array_equal(F_lag[:8], half.B)
    np.testing.assert_array_equal(F_lag[8:], 0.0)
    np.testing.assert_array_equal(DF_lag, half.Du)


def test_default_stiffness_is_ten_times_the_springs() -> None:
    assert BUMP_STOP_RATIO == 10.0
    for vehicle in ("quarter", "half", "full", "tracked"):
        config = VehicleConfig(vehicle=vehicle, bump_stops=True)
        ks = station_stiffness(config.description)
        assert ks.size == config.description.n_inputs
        np.testing.assert_allclose(config.bump_stop_stiffness, 10.0 * ks)
    assert VehicleConfig(vehicle="half", bump_stops=True).bump_stop_stiffness == (3e5, 3.25e5)


def test_base_mode_segment_equals_the_linear_step() -> None:
    """The closed form in the linear mode is the exact linear step (to rounding)."""
    for vehicle in ("quarter", "half", "full"):
        config = VehicleConfig(vehicle=vehicle, bump_stops=True, tire_contact="unilateral")
        pw, model, v = config.piecewise, config.vehicle_model, config.description
        rng = np.random.default_rng(2)
        phases = draw_track_phases(rng, v.n_tracks, config.n_harmonics, False)
        road = pw.road(config.amplitudes, phases)
        inputs = vehicle_inputs(model, config.amplitudes, phases, 40)
        mode = pw.mode((False,) * pw.n_guards)
        x = v.at_rest_on(inputs.height[0]) + 1e-3 * rng.standard_normal(v.n_states)
        for k in range(30):
            u = rng.uniform(-500.0, 500.0, v.n_inputs)
            linear = model.Ad @ x + model.Bd @ u + inputs.disturbance[k]
            closed = pw.trajectory(mode, road, k * config.dt, x, u, np.array([config.dt]))[0]
            assert np.max(np.abs(closed - linear)) <= 1e-12 * max(1.0, np.abs(linear).max())
            x = linear


@pytest.mark.parametrize("env_class", [Q, VehicleEnv])
def test_never_triggered_equals_the_linear_env(env_class: type) -> None:
    kwargs = {"road_length": 60.0, "max_force": 100.0}
    linear = env_class(**kwargs)
    nonlinear = env_class(bump_stops=True, tire_contact="unilateral", **kwargs)
    assert linear.config.piecewise is None and not linear.config.nonlinear
    linear.reset(seed=4)
    nonlinear.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(linear.n_episode_steps):
        a = rng.uniform(-1, 1, linear.action_space.shape)
        o1, r1, *_, i1 = linear.step(a)
        o2, r2, *_, i2 = nonlinear.step(a)
        assert not (i2["bump_stop"] or i2["tire_liftoff"])
        np.testing.assert_allclose(o2, o1, rtol=1e-12, atol=1e-12)
        assert r2 == pytest.approx(r1, rel=1e-12, abs=1e-15)
    np.testing.assert_allclose(nonlinear.state, linear.state, rtol=1e-12, atol=1e-15)
    pw = nonlinear.config.piecewise
    assert pw.modes == ((False,) * pw.n_guards,)  # the linear mode only


def test_resonance_fallback_agrees_with_the_resolvent() -> None:
    """Every harmonic through the exosystem (resonance path) gives the same trajectory."""
    config, phases, x0, forces = rough_case("quarter", 40, 1500.0, seed=3, n_harmonics=6)
    regular, _ = piecewise_run(config, phases, x0, forces)
    v = config.description
    fallback = PiecewiseVehicle(v, config.dt, config.frequencies, config.speed,
                                config.rattle_space, np.asarray(config.bump_stop_stiffness),
                                True, resonance_tol=1e9)  # fmt: skip
    road = fallback.road(config.amplitudes, phases)
    x = x0.copy()
    for k, u in enumerate(forces):
        x, _ = fallback.step(road, x, u, k)
        np.testing.assert_allclose(x, regular[k + 1], rtol=1e-8, atol=1e-10 * np.abs(regular).max())
    assert not fallback.mode((False,) * fallback.n_guards).regular.any()


def test_env_and_vector_env_agree_and_flags_work() -> None:
    kwargs = {**ROUGH, "bump_stops": True, "tire_contact": "unilateral", "max_force": 2000.0,
              "road_length": 45.0}  # fmt: skip
    env, vec = VehicleEnv(**kwargs), VehicleVectorEnv(num_envs=2, **kwargs)
    env.reset(seed=3)
    vec.reset(seed=3)
    rng = np.random.default_rng(0)
    bumps = liftoffs = 0
    for _ in range(env.n_episode_steps):
        a = rng.uniform(-1, 1, (2, 2))
        obs, reward, _, _, info = env.step(a[0])
        vobs, vreward, _, _, vinfo = vec.step(a)
        np.testing.assert_allclose(vobs[0], obs, rtol=1e-6, atol=1e-6)
        assert vreward[0] == pytest.approx(reward, rel=1e-9)
        bumps += info["bump_stop"]
        liftoffs += info["tire_liftoff"]
        # the stop force acts on the body: the heave acceleration output includes it
        assert np.isfinite(info["heave_acc"])
    assert bumps > 0 and liftoffs > 0
    done = Q(bump_stops=True, terminate_on_bump_stop=True, max_force=3000.0, **ROUGH)
    done.reset(seed=0)
    terminated = False
    for _ in range(done.n_episode_steps):
        *_, terminated, _, info = done.step(np.array([1.0]))
        if terminated:
            assert info["bump_stop"]
            break
    assert terminated


def test_bump_stop_force_enters_the_outputs() -> None:
    env = Q(bump_stops=True, rattle_space=0.01)
    env.reset(seed=0, options={"x0": np.array([0.015, 0.0, 0.0, 0.0])})
    _, _, _, _, info = env.step(np.array([0.0]))
    p = env.params
    k = env.config.bump_stop_stiffness[0]
    passive = (-p.ks * 0.015) / p.ms
    assert info["body_acc"] == pytest.approx(passive - k * 0.005 / p.ms, rel=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"bump_stops": True, "bump_stop_stiffness": -1.0}, ValueError, "bump_stop_stiffness"),
        ({"bump_stops": True, "bump_stop_stiffness": 0.0}, ValueError, "> 0"),
        ({"bump_stops": True, "bump_stop_stiffness": (1e5, 1e5, 1e5)}, ValueError, "2 of them"),
        ({"bump_stops": True, "bump_stop_stiffness": True}, ValueError, "bump_stop_stiffness"),
        ({"bump_stops": True, "bump_stop_stiffness": float("inf")}, ValueError, "finite"),
        ({"bump_stop_stiffness": 1e5}, ValueError, "option of bump_stops=True"),
        ({"bump_stops": "yes"}, TypeError, "bump_stops must be True or False"),
        ({"tire_contact": "sticky"}, ValueError, "tire_contact must be one of"),
        ({"bump_stops": True, "rattle_space": 0.0}, ValueError, "rattle_space"),
    ],
)
def test_bad_values(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        VehicleEnv(**kwargs)


def test_not_with_domain_randomisation() -> None:
    with pytest.raises(ValueError, match="param_ranges"):
        Q(tire_contact="unilateral", param_ranges={"ms": (200.0, 300.0)})


def test_pickled_env_continues_and_semi_active_combines() -> None:
    import pickle

    kwargs = {**ROUGH, "bump_stops": True, "tire_contact": "unilateral", "road_length": 30.0}
    env = VehicleEnv(max_force=2000.0, **kwargs)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (env.n_episode_steps, 2))
    for a in actions[:400]:
        env.step(a)
    clone = pickle.loads(pickle.dumps(env))
    for a in actions[400:]:
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = clone.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2
    semi = VehicleEnv(actuator="semi_active", **kwargs)
    semi.reset(seed=0)
    for _ in range(semi.n_episode_steps):
        *_, info = semi.step(np.ones(2))
        assert np.all(info["force"] * 0.0 == 0.0)  # finite
    assert len(semi.config.piecewise.modes) > 1  # the stops or a lift-off engaged


def test_evaluation_labels_the_linear_optimum_a_reference(tmp_path) -> None:
    from baselines.evaluation.controllers import baseline_controllers
    from baselines.evaluation.report import markdown_table as quarter_markdown_table
    from baselines.evaluation.report import write_report as write_quarter_report
    from baselines.evaluation.vehicles import run_evaluation

    kwargs = {**ROUGH, "bump_stops": True, "tire_contact": "unilateral", "road_length": 15.0}
    picked = {k: baseline_controllers()[k] for k in ("passive", "clairvoyant")}
    doc = run_evaluation("gym_suspension/HalfCar-v0", picked, kwargs, episodes=1, limited={})
    assert doc["nonlinear"]["tire_contact"] == "unilateral"
    table = quarter_markdown_table(doc)
    assert "J/J* (linear reference)" in table and "| J/J* |" not in table
    write_quarter_report(doc, tmp_path)
    assert "NOT a bound" in (tmp_path / "metrics.md").read_text()
    # the rollouts ran through the nonlinear step: the replayed linear optimum misses J*
    assert doc["controllers"]["clairvoyant"]["optimality_ratio"]["mean"] > 1.01
    linear = run_evaluation("gym_suspension/HalfCar-v0", picked, {**ROUGH, "road_length": 15.0},
                            episodes=1, limited={})  # fmt: skip
    assert "nonlinear" not in linear and "linear reference" not in quarter_markdown_table(linear)
    assert linear["controllers"]["clairvoyant"]["optimality_ratio"]["mean"] == pytest.approx(1.0)


@pytest.mark.parametrize(
    "kwargs", [{"bump_stops": True}, {"tire_contact": "unilateral"}, {"actuator": "semi_active"}]
)
def test_the_quarter_cars_own_vector_env_refuses_what_it_cannot_step(kwargs: dict) -> None:
    from gym_suspension.envs.quarter_vector import QuarterCarVectorEnv
    from gym_suspension.envs.vector import QuarterCarVectorEnv as QuarterCarV1VectorEnv

    wanted = r"QuarterCarVectorEnv does not take .*use gym.make_vec\('gym_suspension/QuarterCar-v1'"
    with pytest.raises(ValueError, match=wanted):
        QuarterCarVectorEnv(2, **kwargs)
    QuarterCarV1VectorEnv(2, **kwargs).reset(seed=0)  # the family's vector env takes it
