"""The analytic baselines of the half car, full car and tracked vehicle (one code for all).

References used here are independent of the code under test: brute-force least squares
for the clairvoyant optimum, the quarter car's own synthesis on plain matrices
(baselines.lq, baselines.riccati, the tests' lq_reference.py), coordinate invariance of
the optimal laws (the quarter car in absolute vs deflection coordinates), and a solve_ivp
simulation of a sinusoidal road.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import scipy.integrate

import gym_suspension  # noqa: F401  (registers the envs)
from baselines import control as vc
from baselines.evaluation.controllers import baseline_controllers
from baselines.evaluation.rollout import rollout
from baselines.policies import (
    ClairvoyantPolicy,
    FullInformationPolicy,
    LQRPolicy,
    PassivePolicy,
    PreviewPolicy,
    SkyhookPolicy,
)
from gym_suspension.envs.config import make_vehicle_config
from gym_suspension.envs.env import VehicleEnv
from gym_suspension.envs.quarter_config import quarter_model
from gym_suspension.physics.cost import CostWeights
from gym_suspension.physics.discrete import VehicleModel, vehicle_inputs
from gym_suspension.vehicles import quarter_car
from gym_suspension.vehicles.quarter_params import QuarterCarParams

ROOT = Path(__file__).resolve().parents[2]
IDS = ["gym_suspension/HalfCar-v0", "gym_suspension/FullCar-v0", "gym_suspension/TrackedVehicle-v0"]
SHORT = {"road_length": 40.0, "n_harmonics": 20}  # 200 steps, harmonics 0.5..10 Hz
SEEDS = (11, 12)
PAIRED = {"road_length": 120.0, "n_harmonics": 60}  # 600 steps: the start transient is short


def make(env_id: str, mode: str = "state", **kwargs: Any) -> gym.Env:
    return gym.make(env_id, obs_mode=mode, **{**SHORT, **kwargs})


# ----- the exosystem is the env's road ------------------------------------------------------
@pytest.mark.parametrize("env_id", IDS)
def test_exosystem_reproduces_the_episode_inputs_and_the_full_observation(env_id: str) -> None:
    env = make(env_id, "full")
    obs, _ = env.reset(options={"road_seed": 3})
    u = env.unwrapped
    c, inputs = u.config, u.episode_inputs
    exo = vc.vehicle_exosystem(u.model)
    w_prev = None
    for k in (0, 1, 57, 199):
        w = vc.exosystem_state(c.amplitudes, c.frequencies, u.road.phases, k * c.dt)
        for got, want in ((exo.Gamma @ w, inputs.disturbance[k]), (exo.heights @ w,
                          inputs.height[k]), (exo.velocities @ w, inputs.velocity[k])):  # fmt: skip
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max() + 1e-15)
        if k == 1:  # one exosystem step is the road one step later
            np.testing.assert_allclose(exo.Phi @ w_prev, w, rtol=0, atol=1e-13)
        w_prev = w
    n, T = u.vehicle.n_states, u.vehicle.n_tracks
    decoded = vc.decode_exosystem_features(obs[None, n:], c.amplitudes, c.frequencies, T)[0]
    w0 = vc.exosystem_state(c.amplitudes, c.frequencies, u.road.phases, 0.0)
    np.testing.assert_allclose(decoded, w0, rtol=0, atol=1e-6 * np.abs(w0).max())  # float32 obs


# ----- the clairvoyant optimum ----------------------------------------------------------------
def brute_force(model: VehicleModel, d: np.ndarray, r: np.ndarray, x0: np.ndarray):
    """Minimum of sum_k W y_k^2 + rho |u_k|^2 by least squares over the stacked forces."""
    v = model.vehicle
    T, n, m = d.shape[0], v.n_states, v.n_inputs
    X_u = np.zeros((T, n, T * m))  # x_k as a linear function of all forces
    x_free = np.zeros((T, n))
    x, Xu = x0.copy(), np.zeros((n, T * m))
    for k in range(T):
        x_free[k], X_u[k] = x, Xu
        x = model.Ad @ x + d[k]
        Xu = model.Ad @ Xu
        Xu[:, k * m : (k + 1) * m] += model.Bd
    rows, rhs = [], []
    sw, sr = np.sqrt(model.W)[:, None], np.sqrt(model.weights.force)
    for k in range(T):
        Uk = np.zeros((m, T * m))
        Uk[:, k * m : (k + 1) * m] = np.eye(m)
        rows += [sw * (v.C @ X_u[k] + v.Du @ Uk), sr * Uk]
        rhs += [-sw[:, 0] * (v.C @ x_free[k] + v.Dr @ r[k]), np.zeros(m)]
    A, b = np.vstack(rows), np.concatenate(rhs)
    U, *_ = np.linalg.lstsq(A, b, rcond=None)
    return U.reshape(T, m), float(np.sum((A @ U - b) ** 2))


def with_force_on_tyre_output(env_id: str) -> VehicleModel:
    """The vehicle with a force term in a tyre-deflection output, so that Sur != 0."""
    c = make(env_id).unwrapped.config
    v = c.description
    Du = v.Du.copy()
    Du[v.outputs_of_kind("tire_defl")[0], 0] = 3e-5
    variant = dataclasses.replace(v, Du=Du)
    return VehicleModel.build(variant, c.dt, c.cost_weights, c.frequencies, c.speed)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("sur", [False, True])
def test_clairvoyant_optimum_is_the_least_squares_minimum(env_id: str, sur: bool) -> None:
    env = make(env_id)
    env.reset(options={"road_seed": 5})
    u = env.unwrapped
    model = with_force_on_tyre_output(env_id) if sur else u.model
    assert bool(np.any(model.Sur)) == sur and np.any(model.Sxr)
    T = 14
    d = u.episode_inputs.disturbance[:T]
    r = u.episode_inputs.height[:T]
    x0 = np.random.default_rng(0).normal(size=u.vehicle.n_states) * 0.01
    solution = vc.clairvoyant_optimum(model, d, r, x0)
    forces, J = brute_force(model, d, r, x0)
    assert solution.total_cost == pytest.approx(J, rel=1e-9)
    np.testing.assert_allclose(solution.forces, forces, rtol=0, atol=1e-6 * np.abs(forces).max())
    # The reported states and stage costs are those of the forces.
    x = x0
    for k in range(T):
        x = model.Ad @ x + model.Bd @ solution.forces[k] + d[k]
    np.testing.assert_allclose(solution.states[-1], x, rtol=0, atol=1e-12)


@pytest.fixture(scope="module", params=IDS)
def paired(request: pytest.FixtureRequest) -> dict[str, Any]:
    """Every baseline on the same two short roads (no force limit): costs and J*."""
    env_id = request.param
    costs: dict[str, list[float]] = {}
    optimum: list[float] = []
    for name, spec in baseline_controllers().items():
        env = make(env_id, spec.obs_mode, max_force=1e6, **PAIRED)
        policy = spec.build(env)
        costs[name] = []
        for seed in SEEDS:
            traj = rollout(env, policy, seed)
            costs[name].append(float(np.sum(traj.cost)))
            if name == "passive":
                optimum.append(traj.optimal_mean_cost * traj.cost.size)
    return {"env_id": env_id, "costs": costs, "optimum": np.array(optimum)}


def test_every_policy_costs_at_least_J_star_and_the_replay_reaches_it(paired) -> None:
    J = paired["optimum"]
    for name, cost in paired["costs"].items():
        assert np.all(np.array(cost) >= J * (1 - 1e-7)), (paired["env_id"], name, cost, J)
    np.testing.assert_allclose(paired["costs"]["clairvoyant"], J, rtol=1e-6)


def test_full_information_beats_lqr_and_preview_beats_lqr(paired) -> None:
    c = {k: np.array(v) for k, v in paired["costs"].items()}
    assert np.all(c["full_information_discrete"] < c["lqr"]), paired["env_id"]
    assert np.all(c["full_information_discrete"] < c["optimal_alpha0"] * (1 + 1e-3))
    assert np.all(c["preview_lq"] < c["lqr"]), paired["env_id"]
    assert np.all(c["full_information_discrete"] < c["passive"])
    # Knowing the heights under the contacts: the LQR no longer holds the body at height 0.
    ratio = c["lqr"] / c["lqr_x"]
    assert np.all(ratio < (1.02 if "Tracked" in paired["env_id"] else 0.8)), ratio


# ----- designs ------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", IDS)
def test_lqr_solves_its_riccati_equation_and_every_design_is_stable(env_id: str) -> None:
    model = make(env_id).unwrapped.model
    lq = vc.vehicle_lqr(model)
    assert vc.riccati_residual(model, lq) < 1e-9
    assert np.max(np.abs(np.linalg.eigvals(model.Ad - model.Bd @ lq.K))) < 1.0
    fi = vc.discrete_full_information(model)
    np.testing.assert_array_equal(fi.K, lq.K)
    for alpha in (0.0, 1.0):
        for form in vc.THEOREM1_FORMS:
            th = vc.theorem1(model, alpha=alpha, form=form)
            assert th.residual < 1e-10
            assert np.all(th.poles.real < -alpha)
            assert np.max(np.abs(np.linalg.eigvals(model.Ad - model.Bd @ th.K))) < 1.0
    pv = vc.preview_design(model, make(env_id).unwrapped.config.preview_offsets)
    np.testing.assert_array_equal(pv.K, lq.K)
    # Discounting: the Riccati equation of the discounted problem too.
    assert vc.riccati_residual(model, vc.vehicle_lqr(model, gamma=0.99)) < 1e-9


class QuarterVehicleEnv(VehicleEnv):
    VEHICLE = "quarter"


def test_generic_laws_are_the_quarter_cars_own() -> None:
    from lq_reference import discrete_full_information

    from baselines.lq import exact_feedforward, published_feedforward, published_gain
    from baselines.riccati import matrix_clairvoyant_optimum
    from gym_suspension.road.random_phase import exosystem_matrices

    env = QuarterVehicleEnv(**SHORT)
    env.reset(options={"road_seed": 2})
    model, config = env.model, env.config
    q = quarter_model(make_vehicle_config(SHORT, "test", "quarter"))  # the v0 DiscreteModel
    fi = vc.discrete_full_information(model)
    ref = discrete_full_information(q.Ad, q.Bd, q.exosystem_input_matrix(),
                                    q.exosystem_transition(), q.Q, q.R, q.N)  # fmt: skip
    np.testing.assert_allclose(fi.Kw, ref.Kw, rtol=1e-12, atol=1e-12 * np.abs(ref.Kw).max())
    G, F = exosystem_matrices(config.frequencies)
    for alpha in (0.0, 1.0):
        exact = exact_feedforward(q.A, q.B, q.D, G, F, q.Q, q.R, q.N, alpha=alpha)
        th = vc.theorem1(model, alpha=alpha)
        np.testing.assert_allclose(th.Kw, exact.Kw, rtol=1e-10, atol=1e-10 * np.abs(exact.Kw).max())
        pub = published_feedforward(q.A, q.B, q.D, config.frequencies, q.Q, q.R, q.N, alpha=alpha)
        want = published_gain(pub, 0.0)
        got = vc.theorem1(model, alpha=alpha, form="published").Kw
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())
    T = env.n_episode_steps
    d, r = env.episode_inputs.disturbance[:T], env.episode_inputs.height[:T]
    mine = vc.clairvoyant_optimum(model, d, r)
    theirs = matrix_clairvoyant_optimum(q.Ad, q.Bd, q.Q, q.R, q.N, d, np.zeros(4))
    assert mine.total_cost == pytest.approx(theirs.total_cost, rel=1e-12)


def quarter_absolute(p: QuarterCarParams):
    """The quarter car with state [zs, zu, dzs, dzu]: the road enters as height too."""
    v = quarter_car(p)
    ms, mu, ks, kt, bs, bt = p.ms, p.mu, p.ks, p.kt, p.bs, p.bt
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-ks / ms, ks / ms, -bs / ms, bs / ms],
                  [ks / mu, -(ks + kt) / mu, bs / mu, -(bs + bt) / mu]])  # fmt: skip
    C = np.array([A[2], [1, -1, 0, 0], [0, 1, 0, 0]])
    return dataclasses.replace(
        v, name="quarter_absolute", A=A, E=np.array([[0], [0], [0], [bt / mu]]),
        Eh=np.array([[0], [0], [0], [kt / mu]]), C=C, Dr=np.array([[0], [0], [-1.0]]),
        states=("zs", "zu", "dzs", "dzu"), body_acc_at_actuators=(C[:1], v.Du[:1]),
    )  # fmt: skip


def test_optimal_laws_do_not_depend_on_the_coordinates() -> None:
    """The road-height terms: in absolute coordinates (Sxr != 0) the optimal forces equal
    those of the deflection coordinates (no road terms) for the same physical state."""
    c = make_vehicle_config(SHORT, "test", "quarter")
    p = QuarterCarParams()
    deflection, absolute = (VehicleModel.build(v, c.dt, c.cost_weights, c.frequencies, c.speed)
                            for v in (quarter_car(p), quarter_absolute(p)))  # fmt: skip
    assert not np.any(deflection.Sxr) and np.any(absolute.Sxr)
    S = np.array([[1.0, -1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])  # x_def = S x - e2 r
    H = vc.vehicle_exosystem(absolute).heights  # r = H w
    laws = [(vc.discrete_full_information(deflection), vc.discrete_full_information(absolute))]
    for alpha in (0.0, 1.0):
        laws.append((vc.theorem1(deflection, alpha=alpha), vc.theorem1(absolute, alpha=alpha)))
    for ld, la in laws:
        np.testing.assert_allclose(la.K, ld.K @ S, rtol=1e-9, atol=1e-9 * np.abs(la.K).max())
        Kw = ld.Kw - np.outer(ld.K[:, 1], H[0])
        np.testing.assert_allclose(la.Kw, Kw, rtol=1e-9, atol=1e-9 * np.abs(la.Kw).max())
    # The LQ on x and the heights under the contacts is the deflection-coordinate LQR.
    for kwargs in ({}, {"discrete": False, "alpha": 0.0}, {"discrete": False, "alpha": 1.0}):
        ld, la = vc.road_lqr(deflection, **kwargs), vc.road_lqr(absolute, **kwargs)
        assert not np.any(ld.Kr)
        np.testing.assert_allclose(la.K, ld.K @ S, rtol=1e-9, atol=1e-9 * np.abs(la.K).max())
        np.testing.assert_allclose(la.Kr, -ld.K[:, 1:2], rtol=1e-9)
    # The LQR on x alone has this K but no Kr: it takes the road as 0.
    road = vc.road_lqr(absolute)
    np.testing.assert_allclose(vc.vehicle_lqr(absolute).K, road.K, rtol=1e-12)
    assert np.all(np.abs(road.Kr) > 1e3)
    phases = np.random.default_rng(1).uniform(0, 2 * np.pi, (1, c.n_harmonics))
    T = c.n_episode_steps
    ia = vehicle_inputs(absolute, c.amplitudes, phases, T)
    idf = vehicle_inputs(deflection, c.amplitudes, phases, T)
    Ja = vc.clairvoyant_optimum(absolute, ia.disturbance, ia.height)
    Jd = vc.clairvoyant_optimum(deflection, idf.disturbance, idf.height,
                                np.array([0.0, -ia.height[0, 0], 0, 0]))  # fmt: skip
    assert Ja.total_cost == pytest.approx(Jd.total_cost, rel=1e-10)
    np.testing.assert_allclose(Ja.forces, Jd.forces, rtol=0, atol=1e-8 * np.abs(Ja.forces).max())


@pytest.mark.parametrize("env_id", IDS[:2])
def test_a_dense_preview_approaches_full_information(env_id: str) -> None:
    """With 1 s of road every 0.2 m the preview law is within 0.5 % of full information,
    also with heavy deflection weights (where the road-height cost terms matter)."""
    weights = CostWeights(tire_defl=1e5, susp_defl=1e3)
    env = make(env_id, "preview", preview_points=100, cost_weights=weights)
    model, c = env.unwrapped.model, env.unwrapped.config
    tracks = model.vehicle.n_tracks
    fi = vc.discrete_full_information(model)
    pv = vc.preview_design(model, c.preview_offsets)
    J_fi = vc.stationary_cost(
        model, fi.K, vc.exosystem_feedforward(vc.vehicle_exosystem(model), fi.Kw, tracks),
        c.amplitudes,
    )  # fmt: skip
    J_pv = vc.stationary_cost(model, pv.K, vc.preview_feedforward(pv, tracks), c.amplitudes)
    J_lq = vc.stationary_cost(model, fi.K, None, c.amplitudes)
    assert J_fi <= J_pv < 1.005 * J_fi < J_lq


@pytest.mark.parametrize("law", ["lqr", "full_information_discrete", "preview_lq"])
@pytest.mark.parametrize("env_id", IDS[:2])
def test_stationary_cost_is_the_mean_cost_of_a_steady_state_episode(env_id: str, law: str) -> None:
    """Started on its steady state, a linear law's mean cost over one road period (the
    episode) is the frequency-domain value exactly: harmonics are orthogonal over it (the
    full car on identical tracks, so that no cross-track term remains)."""
    spec = baseline_controllers()[law]
    coherent = {"track_coherence": 1.0} if env_id == IDS[1] else {}
    env = make(env_id, spec.obs_mode, max_force=1e6, **coherent)
    policy = spec.build(env)
    u = env.unwrapped
    c, model = u.config, u.model
    K, ff = policy.linear_law
    resp = vc.closed_loop_response(model, K, ff)
    road = u.road_from_seed(8)
    V = c.amplitudes * c.frequencies * np.exp(1j * road.phases)  # (tracks, h)
    x0 = np.real(np.einsum("hnt,th->n", resp.X, V))
    obs, _ = env.reset(options={"road_seed": 8, "x0": x0})
    costs = []
    for k in range(u.n_episode_steps):
        action, _ = policy.predict(obs, episode_start=np.array([k == 0]))
        obs, _, _, _, info = env.step(action)
        costs.append(info["cost"])
    J = vc.stationary_cost(model, K, ff, c.amplitudes, c.coherent_tracks)
    assert np.mean(costs) == pytest.approx(J, rel=2e-5)
    rms = vc.stationary_rms(model, K, ff, c.amplitudes, c.coherent_tracks)
    assert float(rms["cost"]) == pytest.approx(J, rel=1e-12)


def test_a_symmetric_hull_heaves_as_its_pitch_locked_twin() -> None:
    """Equal stations symmetric about the CG: heave and pitch decouple, so locking the
    pitch (without_pitch) leaves the heave response of every law unchanged."""
    model = make(IDS[2]).unwrapped.model
    v = model.vehicle
    twin_vehicle = vc.without_pitch(v)
    assert "pitch" not in twin_vehicle.states and "pitch_acc" not in twin_vehicle.outputs
    twin = VehicleModel.build(twin_vehicle, model.dt, model.weights, model.frequencies,
                              model.speed)  # fmt: skip
    f = [0.3, 0.88, 2.0, 5.6]
    keep = [v.states.index(name) for name in twin.vehicle.states]
    for K_twin in (None, 5000.0 * twin.vehicle.body_velocity, vc.vehicle_lqr(twin).K):
        K = None
        if K_twin is not None:  # the same law on the vehicle: no gain on the pitch
            K = np.zeros((v.n_inputs, v.n_states))
            K[:, keep] = K_twin
        full = vc.transmissibility(model, f, K)["heave_acc"]
        locked = vc.transmissibility(twin, f, K_twin)["heave_acc"]
        np.testing.assert_allclose(locked, full, rtol=1e-9)
    with pytest.raises(ValueError, match="must have the states 'pitch'"):
        vc.without_pitch(twin_vehicle)


def test_skyhook_damping_minimises_the_exact_stationary_cost() -> None:
    env = make(IDS[0])
    policy = SkyhookPolicy(env)
    c, model = env.unwrapped.config, env.unwrapped.model
    Bv = model.vehicle.body_velocity

    def cost(damping: float) -> float:
        return vc.stationary_cost(model, damping * Bv, None, c.amplitudes)

    best = cost(policy.damping)
    assert best < cost(0.8 * policy.damping) and best < cost(1.25 * policy.damping)
    assert best < cost(0.0)


# ----- frequency responses ----------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [IDS[0], IDS[2]])
def test_passive_transmissibility_tends_to_the_rigid_response(env_id: str) -> None:
    model = make(env_id).unwrapped.model
    low = vc.transmissibility(model, [0.002])
    assert low["heave_acc"][0] == pytest.approx(1.0, abs=1e-3)  # the body rides the road
    assert low["state:heave"][0] == pytest.approx(1.0, abs=1e-3)
    assert low["pitch_acc"][0] < 0.02  # rad/m: the road tilts only by the delay
    v = model.vehicle
    for i in np.concatenate([v.outputs_of_kind("susp_defl"), v.outputs_of_kind("tire_defl")]):
        assert low[v.outputs[i]][0] < 1e-3
    # At the harmonics, the response is the model's own (its gains, its passive RMS).
    resp = vc.closed_loop_response(model)
    again = vc.closed_loop_response(model, frequencies=model.frequencies)
    np.testing.assert_allclose(again.Y, resp.Y, rtol=1e-9, atol=1e-12)


def test_weighted_transmissibility_is_the_weighting_times_the_raw_one(tmp_path: Path) -> None:
    """Under cost_weighting="iso2631" each weighted acceleration's response is the raw
    one's times the ISO 2631-1 filter's magnitude (Wk vertical, We pitch), and the
    transmissibility figure draws them."""
    from gym_suspension import comfort

    model = make(IDS[0], cost_weighting="iso2631").unwrapped.model
    f = np.array([0.5, 1.0, 4.0, 10.0])
    curves = vc.transmissibility(model, f)
    np.testing.assert_allclose(
        curves["heave_acc_wk"], curves["heave_acc"] * comfort.wk_weighting(f), rtol=1e-8
    )
    np.testing.assert_allclose(
        curves["pitch_acc_we"], curves["pitch_acc"] * comfort.we_weighting(f), rtol=1e-8
    )
    with pytest.raises(ValueError, match="no ISO 2631 weighting filters"):
        vc.without_pitch(model.vehicle)
    pytest.importorskip("matplotlib")
    from baselines.evaluation.figures import transmissibility_figure

    lqr = vc.vehicle_lqr(model)
    path = transmissibility_figure(model, {"lqr": (lqr.K, None)}, tmp_path, n_points=20)
    assert path.stat().st_size > 0


def test_transmissibility_matches_a_simulated_sinusoid() -> None:
    env = make(IDS[0])
    model = env.unwrapped.model
    v, dt = model.vehicle, model.dt
    f = 1.3
    w = 2 * np.pi * f
    tau = model.delays
    lq = vc.vehicle_lqr(model)
    for K in (np.zeros((v.n_inputs, v.n_states)), lq.K):
        predicted = vc.closed_loop_response(model, K, None, [w]).Y[0, :, 0] * (1j * w)

        def rhs(t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
            r = np.cos(w * (t - tau))  # front road height cos(w t), delayed per contact
            p = -w * np.sin(w * (t - tau))
            return v.A @ x + v.B @ u + v.E @ p + v.Eh @ r

        # Passive: 15 s (its slowest mode decays as exp(-1.9 t)); LQR: |eig(Acl)| < 0.97.
        steps, fit = (1500, 200) if not np.any(K) else (700, 100)
        times = dt * np.arange(steps)
        if not np.any(K):  # one integration, sampled at the step starts
            sol = scipy.integrate.solve_ivp(
                rhs, (0.0, times[-1]), np.zeros(v.n_states), args=(np.zeros(v.n_inputs),),
                method="DOP853", t_eval=times[-fit:], rtol=1e-11, atol=1e-13,
            )  # fmt: skip
            xs = sol.y.T
        else:  # the force held over each step, as the env holds it
            x, xs = np.zeros(v.n_states), []
            for k, t in enumerate(times):
                if k >= steps - fit:
                    xs.append(x)
                sol = scipy.integrate.solve_ivp(
                    rhs, (t, t + dt), x, args=(-K @ x,), method="DOP853", rtol=1e-11, atol=1e-13
                )
                x = sol.y[:, -1]
            xs = np.array(xs)
        t = times[-fit:]
        ys = xs @ v.C.T - (xs @ K.T) @ v.Du.T + np.cos(w * (t[:, None] - tau)) @ v.Dr.T
        basis = np.stack([np.cos(w * t), -np.sin(w * t)], axis=1)  # Re(Y e^{iwt})
        coef, *_ = np.linalg.lstsq(basis, ys, rcond=None)
        simulated = coef[0] + 1j * coef[1]
        np.testing.assert_allclose(
            simulated, predicted, rtol=0, atol=2e-6 * np.abs(predicted).max()
        )


# ----- policies ---------------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", [IDS[0], IDS[1]])
def test_policies_accept_single_and_batched_observations(env_id: str) -> None:
    builders = {
        "state": [PassivePolicy, SkyhookPolicy, LQRPolicy,
                  lambda e: LQRPolicy(e, road=False),
                  lambda e: LQRPolicy(e, discrete=False, alpha=1.0)],
        "preview": [PreviewPolicy],
        "full": [lambda e, f=form, a=a: FullInformationPolicy(e, form=f, alpha=a)
                 for form, a in (("discrete", 0.0), ("exact", 1.0), ("published", 1.0))],
    }  # fmt: skip
    for mode, makers in builders.items():
        env = make(env_id, mode)
        m = env.unwrapped.vehicle.n_inputs
        obs = np.stack([env.reset(options={"road_seed": s})[0] for s in (1, 2, 3)])
        for build in makers:
            policy = build(env)
            batch, state = policy.predict(obs, episode_start=np.ones(3, dtype=bool))
            assert state is None and batch.shape == (3, m) and batch.dtype == np.float32
            assert np.all(np.abs(batch) <= 1.0)
            for i in range(3):
                single, _ = policy.predict(obs[i], episode_start=np.array([True]))
                assert single.shape == (m,)
                np.testing.assert_allclose(single, batch[i], rtol=1e-6, atol=1e-7)
            with pytest.raises(ValueError, match="expects observations of shape"):
                policy.predict(obs[:, :-1])
    with pytest.raises(ValueError, match="needs obs_mode in"):
        FullInformationPolicy(make(env_id, "state"))
    with pytest.raises(TypeError, match="needs an env of gym_suspension"):
        LQRPolicy(object())
    with pytest.raises(ValueError, match="road=True needs the road heights"):
        LQRPolicy(make(env_id, "full"), road=True)


def test_the_policies_drive_the_env_as_their_law_says() -> None:
    """One step of each policy: the env's force is the law's, clipped to max_force."""
    env = make(IDS[2], "full", max_force=300.0)
    obs, _ = env.reset(options={"road_seed": 4})
    policy = FullInformationPolicy(env, form="discrete")
    x, c = env.unwrapped.state, env.unwrapped.config
    w = vc.exosystem_state(c.amplitudes, c.frequencies, env.unwrapped.road.phases, 0.0)
    force = -policy.K @ x - policy.Kw @ w
    action, _ = policy.predict(obs, episode_start=np.array([True]))
    _, _, _, _, info = env.step(action)
    np.testing.assert_allclose(info["force"], np.clip(force, -300, 300), rtol=1e-5, atol=1e-3)
    clairvoyant = ClairvoyantPolicy(env)
    with pytest.raises(RuntimeError, match="episode_start"):
        clairvoyant.predict(obs)


def test_bad_arguments_are_named() -> None:
    model = make(IDS[0]).unwrapped.model
    with pytest.raises(TypeError, match="model must be a VehicleModel"):
        vc.vehicle_lqr("half")
    with pytest.raises(ValueError, match="form must be one of"):
        vc.theorem1(model, form="printed")
    with pytest.raises(ValueError, match=r"disturbances must have shape"):
        vc.clairvoyant_optimum(model, np.zeros((5, 3)), np.zeros((5, 2)))
    with pytest.raises(ValueError, match=r"heights must have shape \(5, 2\)"):
        vc.clairvoyant_optimum(model, np.zeros((5, 8)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="offsets must be"):
        vc.preview_design(model, [0.2, 0.1])
    with pytest.raises(ValueError, match="track must be"):
        vc.transmissibility(model, [1.0], track=1)


# ----- the command line ----------------------------------------------------------------------
def test_evaluate_env_id_writes_its_files(tmp_path: Path) -> None:
    from baselines.evaluation.cli import parse_args, uses_vehicle_evaluation

    def vehicles(*argv: str) -> bool:
        return uses_vehicle_evaluation(parse_args(list(argv)))

    assert not vehicles("--env-id", "gym_suspension/QuarterCar-v0")
    assert not vehicles("--episodes", "2")
    assert vehicles("--env-id", "gym_suspension/HalfCar-v0")
    # The quarter car with family options goes to the family's evaluation.
    assert vehicles("--env", "actuator=semi_active")
    assert vehicles("--start", "rest")
    out = tmp_path / "half"
    proc = subprocess.run(
        [sys.executable, "-m", "baselines.evaluate", "--env-id", "gym_suspension/HalfCar-v0",
         "--episodes", "1", "--road-length", "40", "--n-harmonics", "20", "--paper",
         "--out", str(out), "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    for name in ("metrics.json", "metrics.md", "paper.md", "transmissibility.png",
                 "psd_heave_acc.png"):  # fmt: skip
        assert (out / name).stat().st_size > 0, name
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["config"]["vehicle"] == "half" and doc["config"]["episode_steps"] == 200
    assert set(doc["controllers"]) == set(baseline_controllers())
    for name, metrics in doc["controllers"].items():
        assert metrics["optimality_ratio"]["mean"] >= 1.0 - 1e-7, name
    assert "claims_vs_alpha0" in doc["section4"]
    assert "Section 4" in (out / "metrics.md").read_text()


def test_evaluate_env_id_with_a_binding_max_force_reports_J_over_J_star_c(tmp_path: Path) -> None:
    """--max-force binds: J/J*_c for every controller, MPC per information, the J*_c replay."""
    out = tmp_path / "half_limited"
    proc = subprocess.run(
        [sys.executable, "-m", "baselines.evaluate", "--env-id", "gym_suspension/HalfCar-v0",
         "--episodes", "2", "--road-length", "40", "--n-harmonics", "20", "--max-force", "300",
         "150", "--no-figures", "--out", str(out), "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["config"]["max_force"] == [300.0, 150.0]
    limited = {"mpc_state", "mpc_preview", "mpc_full", "clairvoyant_constrained"}
    assert set(doc["controllers"]) == set(baseline_controllers()) | limited
    assert len(doc["constrained_optimum"]["mean_cost"]) == 2
    for name, metrics in doc["controllers"].items():
        ratio = metrics["constrained_ratio"]
        assert ratio["min"] >= 1.0 - 1e-9, name
        # J*_c >= J*: the two ratios are consistent
        assert ratio["mean"] <= metrics["optimality_ratio"]["mean"] + 1e-12, name
    c = doc["controllers"]
    assert abs(c["clairvoyant_constrained"]["constrained_ratio"]["mean"] - 1.0) < 1e-9
    assert c["mpc_full"]["mean_cost"]["mean"] < c["full_information_discrete"]["mean_cost"]["mean"]
    assert "J/J*_c" in (out / "metrics.md").read_text()


def test_evaluate_env_id_without_binding_has_no_constrained_column(tmp_path: Path) -> None:
    from baselines.evaluation.vehicles import run_evaluation

    doc = run_evaluation(
        "gym_suspension/TrackedVehicle-v0",
        {"passive": baseline_controllers()["passive"]},
        {"road_length": 40.0, "n_harmonics": 20},
        episodes=1,
    )
    assert "constrained_optimum" not in doc
    assert "constrained_ratio" not in doc["controllers"]["passive"]


def _rel(a: Any, b: Any) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float).reshape(np.shape(a))
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# ----- one implementation: the quarter car's laws are every vehicle's ------------------------
def test_quarter_policies_are_the_family_laws_on_the_quarter_vehicle() -> None:
    """The policies of a QuarterCar-v0 config build every vehicle's law; each gain equals the
    quarter car's own synthesis on v1's DiscreteModel (riccati / lq_reference / lq) to 1e-12."""
    from lq_reference import discrete_full_information as quarter_full_information

    from baselines.lq import exact_feedforward
    from baselines.policies import FullInformationPolicy, LQRPolicy, PreviewPolicy
    from baselines.riccati import continuous_lq, discrete_lqr
    from gym_suspension.road.random_phase import exosystem_matrices

    def config(mode: str) -> Any:
        return gym.make("gym_suspension/QuarterCar-v0", obs_mode=mode).unwrapped.config

    state, full = config("state"), config("full")
    m = quarter_model(state)  # v0's DiscreteModel
    lqr = LQRPolicy(state)
    assert isinstance(lqr, LQRPolicy) and not lqr.road
    assert _rel(lqr.K, discrete_lqr(m.Ad, m.Bd, m.Q, m.R, m.N).K) <= 1e-12
    alpha1 = LQRPolicy(state, discrete=False, alpha=1.0).K
    assert _rel(alpha1, continuous_lq(m.A, m.B, m.Q, m.R, m.N, alpha=1.0).K) <= 1e-12
    fi = FullInformationPolicy(full, form="discrete")
    Gamma, Phi = m.exosystem_input_matrix(), m.exosystem_transition()
    ref = quarter_full_information(m.Ad, m.Bd, Gamma, Phi, m.Q, m.R, m.N)
    assert _rel(fi.Kw, ref.Kw) <= 1e-12
    G, F = exosystem_matrices(full.frequencies)
    exact = exact_feedforward(m.A, m.B, m.D, G, F, m.Q, m.R, m.N, alpha=1.0)
    assert _rel(FullInformationPolicy(full, form="exact", alpha=1.0).Kw, exact.Kw) <= 1e-12
    assert isinstance(PreviewPolicy(config("preview")), PreviewPolicy)
