"""The half car, full car and tracked vehicle against references built without their code.

Every reference here starts from the params and the geometry written out in this file
(body point ``z + x theta + y phi``, deflection ``s = point - z_u``, tyre ``z_u - r``):
energy functions differentiated numerically, Newton's equations integrated by solve_ivp,
statics in closed form, and the quarter car as the rigid-body limit.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gym_suspension.vehicles import (
    FullCarParams,
    HalfCarParams,
    LinearVehicle,
    TrackedVehicleParams,
    full_car,
    half_car,
    quarter_car,
    tracked_vehicle,
)
from gym_suspension.vehicles.full import full_car_mechanics
from gym_suspension.vehicles.half import half_car_mechanics
from gym_suspension.vehicles.mechanics import GRAVITY, Station, assemble
from gym_suspension.vehicles.quarter_params import QuarterCarParams
from gym_suspension.vehicles.tracked import tracked_mechanics

# An asymmetric variant of each vehicle, so that a swapped index or sign cannot hide
# behind a symmetry of the defaults.
HALF_ODD = HalfCarParams(ms=640.0, iy=910.0, a=1.05, b=1.45, muf=38.0, mur=44.0, ksf=21000.0,
                         ksr=26000.0, bsf=1300.0, bsr=1150.0, ktf=190000.0, ktr=170000.0,
                         btf=40.0, btr=15.0)  # fmt: skip
FULL_ODD = FullCarParams(ms=1380.0, ix=460.0, iy=2100.0, a=1.2, b=1.5, tf=1.55, tr=1.45,
                         muf=42.0, mur=51.0, ksf=28000.0, ksr=24000.0, bsf=1700.0, bsr=1450.0,
                         ktf=195000.0, ktr=180000.0, btf=30.0, btr=12.0)  # fmt: skip
TRACKED_ODD = TrackedVehicleParams(
    ms=9000.0,
    iy=25000.0,
    stations=(2.0, 0.9, -0.2, -1.6),
    mu=(200.0, 230.0, 215.0, 240.0),
    ks=(80000.0, 90000.0, 85000.0, 70000.0),
    bs=2000.0,
    kt=(200000.0, 210000.0, 190000.0, 205000.0),
    bt=(30.0, 25.0, 28.0, 35.0),
)
CASES = [
    ("half", half_car, HalfCarParams()),
    ("half", half_car, HALF_ODD),
    ("full", full_car, FullCarParams()),
    ("full", full_car, FULL_ODD),
    ("tracked", tracked_vehicle, TrackedVehicleParams()),
    ("tracked", tracked_vehicle, TRACKED_ODD),
]
IDS = ["half", "half_odd", "full", "full_odd", "tracked", "tracked_odd"]


def layout(kind: str, p: Any) -> SimpleNamespace:
    """Inertias, attachment points and element values, written out per vehicle."""
    if kind == "half":
        return SimpleNamespace(
            inertia=np.array([p.ms, p.iy]),
            x=np.array([p.a, -p.b]),
            y=np.zeros(2),
            mu=np.array([p.muf, p.mur]),
            ks=np.array([p.ksf, p.ksr]),
            bs=np.array([p.bsf, p.bsr]),
            kt=np.array([p.ktf, p.ktr]),
            bt=np.array([p.btf, p.btr]),
            track=np.array([0, 0]),
            offset=np.array([0.0, p.a + p.b]),
        )
    if kind == "full":  # front_left, front_right, rear_left, rear_right
        return SimpleNamespace(
            inertia=np.array([p.ms, p.iy, p.ix]),
            x=np.array([p.a, p.a, -p.b, -p.b]),
            y=np.array([p.tf / 2, -p.tf / 2, p.tr / 2, -p.tr / 2]),
            mu=np.array([p.muf, p.muf, p.mur, p.mur]),
            ks=np.array([p.ksf, p.ksf, p.ksr, p.ksr]),
            bs=np.array([p.bsf, p.bsf, p.bsr, p.bsr]),
            kt=np.array([p.ktf, p.ktf, p.ktr, p.ktr]),
            bt=np.array([p.btf, p.btf, p.btr, p.btr]),
            track=np.array([0, 1, 0, 1]),
            offset=np.array([0.0, 0.0, p.a + p.b, p.a + p.b]),
        )
    n = len(p.stations)
    xs = np.array(p.stations)

    def each(v: Any) -> np.ndarray:
        return np.array(v, dtype=float) * np.ones(n)

    return SimpleNamespace(
        inertia=np.array([p.ms, p.iy]),
        x=xs,
        y=np.zeros(n),
        mu=each(p.mu),
        ks=each(p.ks),
        bs=each(p.bs),
        kt=each(p.kt),
        bt=each(p.bt),
        track=np.zeros(n, dtype=int),
        offset=xs[0] - xs,
    )


def body_point(L: SimpleNamespace, q: np.ndarray) -> np.ndarray:
    """Vertical displacement (or velocity, or acceleration) of the body above each station."""
    roll = q[2] if len(L.inertia) == 3 else 0.0
    return q[0] + L.x * q[1] + L.y * roll


def wheels(L: SimpleNamespace, q: np.ndarray) -> np.ndarray:
    return q[len(L.inertia) :]


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


# ----- 1. independent assembly --------------------------------------------------------------------
def hessian(f: Any, n: int, h: float = 1e-2) -> np.ndarray:
    """Central-difference Hessian of ``f`` at 0 (exact for a quadratic, up to rounding)."""
    e = np.eye(n) * h
    H = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            plus, minus = f(e[i] + e[j]) + f(-e[i] - e[j]), f(e[i] - e[j]) + f(-e[i] + e[j])
            H[i, j] = (plus - minus) / (4 * h * h)
    return H


def energy_matrices(L: SimpleNamespace) -> dict[str, np.ndarray]:
    """M, K, Cd, Gamma, Lk, Lb from V, the Rayleigh function D and the virtual work."""
    nq, m = len(L.inertia) + len(L.mu), len(L.mu)

    def potential(w: np.ndarray) -> float:  # w = [q, r]
        q, r = w[:nq], w[nq:]
        s = body_point(L, q) - wheels(L, q)
        return 0.5 * np.sum(L.ks * s**2) + 0.5 * np.sum(L.kt * (wheels(L, q) - r) ** 2)

    def rayleigh(w: np.ndarray) -> float:  # w = [dq/dt, p]
        qd, p = w[:nq], w[nq:]
        sd = body_point(L, qd) - wheels(L, qd)
        return 0.5 * np.sum(L.bs * sd**2) + 0.5 * np.sum(L.bt * (wheels(L, qd) - p) ** 2)

    HV, HD = hessian(potential, nq + m), hessian(rayleigh, nq + m)
    # Generalised actuator force: d/dq of the virtual work sum_i u_i s_i(q).
    h = 1e-3
    gamma = np.empty((nq, m))
    for k in range(nq):
        dq = np.zeros(nq)
        dq[k] = h
        s_plus = body_point(L, dq) - wheels(L, dq)
        s_minus = body_point(L, -dq) - wheels(L, -dq)
        gamma[k] = (s_plus - s_minus) / (2 * h)
    return {
        "M": np.diag(np.concatenate([L.inertia, L.mu])),
        "K": HV[:nq, :nq],
        "Lk": -HV[:nq, nq:],
        "Cd": HD[:nq, :nq],
        "Lb": -HD[:nq, nq:],
        "Gamma": gamma,
    }


@pytest.mark.parametrize(("kind", "build", "params"), CASES, ids=IDS)
def test_matrices_match_energy_functions(kind: str, build: Any, params: Any) -> None:
    vehicle: LinearVehicle = build(params)
    mats = energy_matrices(layout(kind, params))
    nq = mats["M"].shape[0]

    def minv(X: np.ndarray) -> np.ndarray:
        return np.linalg.solve(mats["M"], X)

    zeros = np.zeros((nq, vehicle.n_inputs))
    A = np.block([[np.zeros((nq, nq)), np.eye(nq)], [-minv(mats["K"]), -minv(mats["Cd"])]])
    expected = {
        "A": A,
        "B": np.vstack([zeros, minv(mats["Gamma"])]),
        "E": np.vstack([zeros, minv(mats["Lb"])]),
        "Eh": np.vstack([zeros, minv(mats["Lk"])]),
    }
    for name, X in expected.items():
        assert rel(getattr(vehicle, name), X) < 1e-9, name


@pytest.mark.parametrize(("kind", "build", "params"), CASES, ids=IDS)
def test_outputs_and_auxiliary_maps_from_geometry(kind: str, build: Any, params: Any) -> None:
    vehicle: LinearVehicle = build(params)
    L = layout(kind, params)
    rng = np.random.default_rng(3)
    nq = vehicle.n_states // 2
    nb = len(L.inertia)
    for _ in range(3):
        x, u = rng.normal(size=vehicle.n_states), 500.0 * rng.normal(size=vehicle.n_inputs)
        r, p = 0.01 * rng.normal(size=vehicle.n_contacts), 0.1 * rng.normal(size=vehicle.n_contacts)
        q, qd = x[:nq], x[nq:]
        qdd = newton_acceleration(L, q, qd, u, r, p)
        y = vehicle.C @ x + vehicle.Du @ u + vehicle.Dr @ r
        s = body_point(L, q) - wheels(L, q)
        y_hand = np.concatenate([qdd[:nb], s, wheels(L, q) - r])
        assert rel(y, y_hand) < 1e-12
        sd = body_point(L, qd) - wheels(L, qd)
        assert rel(vehicle.actuator_velocity @ x, sd) < 1e-12
        assert rel(vehicle.body_velocity @ x, body_point(L, qd)) < 1e-12
        Ca, Da = vehicle.body_acc_at_actuators
        assert rel(Ca @ x + Da @ u, body_point(L, qdd)) < 1e-12
        t = vehicle.tire
        force = L.kt * (wheels(L, q) - r) + L.bt * (wheels(L, qd) - p)
        assert rel(t.Tx @ x + t.Th @ r + t.Tv @ p, force) < 1e-12
    assert [c.track for c in vehicle.contacts] == list(L.track)
    np.testing.assert_allclose(vehicle.offsets, L.offset, rtol=0, atol=1e-15)


# ----- 2. solve_ivp of Newton's equations ---------------------------------------------------------
def newton_acceleration(
    L: SimpleNamespace, q: np.ndarray, qd: np.ndarray, u: np.ndarray, r: np.ndarray, p: np.ndarray
) -> np.ndarray:
    """q'' from the force and moment balance of the body and of every wheel."""
    s = body_point(L, q) - wheels(L, q)
    sd = body_point(L, qd) - wheels(L, qd)
    on_body = u - (L.ks * s + L.bs * sd)  # upward force on the body above each station
    tyre = -L.kt * (wheels(L, q) - r) - L.bt * (wheels(L, qd) - p)
    body = [np.sum(on_body) / L.inertia[0], np.sum(L.x * on_body) / L.inertia[1]]
    if len(L.inertia) == 3:
        body.append(np.sum(L.y * on_body) / L.inertia[2])
    return np.concatenate([body, (-on_body + tyre) / L.mu])


SPEED = 15.0  # m/s
ROAD = [(0.012, 2 * np.pi * 0.9), (0.006, 2 * np.pi * 2.7), (0.002, 2 * np.pi * 7.3)]  # (m, rad/s)
TRACK_PHASES = np.array([[0.3, 1.9, 4.0], [2.2, 0.4, 5.1]])  # per track, per harmonic


def road(L: SimpleNamespace, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Height and velocity under every contact: its track's road, offset / speed later."""
    tau = t - L.offset / SPEED
    r, p = np.zeros_like(tau), np.zeros_like(tau)
    for k, (amp, w) in enumerate(ROAD):
        phase = w * tau + TRACK_PHASES[L.track, k]
        r += amp * np.sin(phase)
        p += amp * w * np.cos(phase)
    return r, p


def force(L: SimpleNamespace, t: float) -> np.ndarray:
    j = np.arange(len(L.mu))
    return 400.0 * np.sin(2 * np.pi * 1.3 * t + j) + 150.0 * np.cos(2 * np.pi * 4.1 * t - 2 * j)


@pytest.mark.parametrize(("kind", "build", "params"), CASES, ids=IDS)
def test_linear_model_matches_solve_ivp_of_newton(kind: str, build: Any, params: Any) -> None:
    vehicle: LinearVehicle = build(params)
    L = layout(kind, params)
    nq = vehicle.n_states // 2
    x0 = np.random.default_rng(7).normal(scale=1e-3, size=vehicle.n_states)

    def newton(t: float, x: np.ndarray) -> np.ndarray:
        r, p = road(L, t)
        return np.concatenate([x[nq:], newton_acceleration(L, x[:nq], x[nq:], force(L, t), r, p)])

    def linear(t: float, x: np.ndarray) -> np.ndarray:
        r, p = road(L, t)
        return vehicle.A @ x + vehicle.B @ force(L, t) + vehicle.E @ p + vehicle.Eh @ r

    t_eval = np.linspace(0.0, 2.5, 126)
    opts = {"method": "DOP853", "rtol": 1e-11, "atol": 1e-14, "t_eval": t_eval}
    ref = solve_ivp(newton, (0.0, 2.5), x0, **opts)
    lin = solve_ivp(linear, (0.0, 2.5), x0, **opts)
    assert ref.success and lin.success
    scale = np.max(np.abs(ref.y), axis=1)
    assert np.max(np.abs(lin.y - ref.y).max(axis=1) / scale) < 1e-8


# ----- 3. static equilibrium ----------------------------------------------------------------------
@pytest.mark.parametrize(("kind", "build", "params"), CASES, ids=IDS)
def test_static_loads_balance_weight_and_moments(kind: str, build: Any, params: Any) -> None:
    loads = build(params).tire.static_load
    L = layout(kind, params)
    weight = (L.inertia[0] + L.mu.sum()) * GRAVITY
    assert loads.sum() == pytest.approx(weight, rel=1e-12)
    # The suspension forces (tyre load less wheel weight) carry the body: no moment about
    # the CG in pitch or roll.
    spring = loads - L.mu * GRAVITY
    assert abs(np.sum(spring * L.x)) < 1e-9 * weight
    assert abs(np.sum(spring * L.y)) < 1e-9 * weight
    assert np.all(loads > 0)


@pytest.mark.parametrize("p", [HalfCarParams(), HALF_ODD])
def test_half_car_static_loads_closed_form(p: HalfCarParams) -> None:
    front = p.ms * GRAVITY * p.b / (p.a + p.b) + p.muf * GRAVITY
    rear = p.ms * GRAVITY * p.a / (p.a + p.b) + p.mur * GRAVITY
    np.testing.assert_allclose(half_car(p).tire.static_load, [front, rear], rtol=1e-12)


def test_full_and_tracked_static_loads_closed_form() -> None:
    p = FullCarParams()  # left-right symmetric: each axle's load splits evenly
    front = p.ms * GRAVITY * p.b / (2 * (p.a + p.b)) + p.muf * GRAVITY
    rear = p.ms * GRAVITY * p.a / (2 * (p.a + p.b)) + p.mur * GRAVITY
    np.testing.assert_allclose(full_car(p).tire.static_load, [front, front, rear, rear], rtol=1e-12)
    t = TrackedVehicleParams()  # symmetric stations, equal stiffness: equal shares
    share = (t.ms / 6 + 2 * 113.6) * GRAVITY
    np.testing.assert_allclose(tracked_vehicle(t).tire.static_load, [share] * 6, rtol=1e-12)
    two = TrackedVehicleParams(stations=(1.5, -2.5))  # two stations: determinate
    x1, x2 = two.stations
    expected = two.ms * GRAVITY * np.array([-x2, x1]) / (x1 - x2) + 2 * 113.6 * GRAVITY
    np.testing.assert_allclose(tracked_vehicle(two).tire.static_load, expected, rtol=1e-12)


# ----- 4. rigid-body limits -----------------------------------------------------------------------
FREQS = 2 * np.pi * np.geomspace(0.5, 20.0, 40)  # rad/s


def road_height_response(A: np.ndarray, E: np.ndarray, Eh: np.ndarray, C: np.ndarray,
                         Dr: np.ndarray) -> np.ndarray:  # fmt: skip
    """(w, p, q) outputs per unit road-height harmonic under each contact (velocity i w r)."""
    eye = np.eye(A.shape[0])
    return np.array([C @ np.linalg.solve(1j * w * eye - A, 1j * w * E + Eh) + Dr for w in FREQS])


def test_one_station_tracked_vehicle_is_the_quarter_car() -> None:
    qc = QuarterCarParams()
    quarter = quarter_car(qc)
    H_quarter = road_height_response(quarter.A, quarter.E, quarter.Eh, quarter.C, quarter.Dr)
    # One station at x = 1 m under a hull that cannot pitch (iy = 1e12): the hull point is
    # the quarter car's body, up to ms x^2 / iy ~ 1e-9.
    p = TrackedVehicleParams(ms=qc.ms, iy=1e12, stations=(1.0,), mu=qc.mu, ks=qc.ks,
                             bs=qc.bs, kt=qc.kt, bt=qc.bt)  # fmt: skip
    model = tracked_mechanics(p)
    A, _, E, Eh = model.state_space()
    C, _, Dr = model.output_matrices()
    H = road_height_response(A, E, Eh, C, Dr)[:, [0, 2, 3], 0]  # heave_acc, susp, tyre
    assert rel(H, H_quarter[:, :, 0]) < 1e-6
    assert np.max(np.abs(H - H_quarter[:, :, 0]) / np.abs(H_quarter[:, :, 0])) < 1e-6
    # The hull is free to rotate about a single station, so no LinearVehicle is built.
    with pytest.raises(ValueError, match="single station cannot hold the pitch"):
        tracked_vehicle(p)


def test_symmetric_half_car_in_heave_is_two_quarter_cars() -> None:
    qc = QuarterCarParams()
    quarter = quarter_car(qc)
    H_quarter = road_height_response(quarter.A, quarter.E, quarter.Eh, quarter.C, quarter.Dr)
    p = HalfCarParams(ms=2 * qc.ms, iy=1800.0, a=1.3, b=1.3, muf=qc.mu, mur=qc.mu, ksf=qc.ks,
                      ksr=qc.ks, bsf=qc.bs, bsr=qc.bs, ktf=qc.kt, ktr=qc.kt, btf=qc.bt,
                      btr=qc.bt)  # fmt: skip
    v = half_car(p)
    # The same road under both wheels at once (no wheelbase delay): pure heave.
    H = road_height_response(v.A, v.E, v.Eh, v.C, v.Dr).sum(axis=2)
    ref = H_quarter[:, :, 0]
    for rows in ([0, 2, 4], [0, 3, 5]):  # heave_acc with each end's deflections
        assert rel(H[:, rows], ref) < 1e-9
    assert np.max(np.abs(H[:, 1])) < 1e-9 * np.max(np.abs(H[:, 0]))  # no pitch


def test_full_car_on_equal_tracks_is_the_default_half_car() -> None:
    """The default half car is one side of the default full car (same source)."""
    full, half = full_car(), half_car()
    H_full = road_height_response(full.A, full.E, full.Eh, full.C, full.Dr)
    H_half = road_height_response(half.A, half.E, half.Eh, half.C, half.Dr)
    both = H_full[:, :, [0, 2]] + H_full[:, :, [1, 3]]  # left and right contact of each axle
    # heave, pitch, front-left and rear-left deflections, front-left and rear-left tyres
    assert rel(both[:, [0, 1, 3, 5, 7, 9]], H_half) < 1e-9
    assert np.max(np.abs(both[:, 2])) < 1e-9 * np.max(np.abs(both[:, 1]))  # no roll


# ----- 5. poles, shapes, names --------------------------------------------------------------------
@pytest.mark.parametrize(("kind", "build", "params"), CASES, ids=IDS)
def test_open_loop_stable(kind: str, build: Any, params: Any) -> None:
    assert np.max(np.linalg.eigvals(build(params).A).real) < 0


def test_half_car_body_frequencies_near_textbook_estimate() -> None:
    """Bounce and pitch of a rigid body on the axles' ride rates (Gillespie, Fundamentals
    of Vehicle Dynamics, 1992, ch. 5: the two-DOF bounce/pitch formula)."""
    p = HalfCarParams()
    kf = p.ksf * p.ktf / (p.ksf + p.ktf)
    kr = p.ksr * p.ktr / (p.ksr + p.ktr)
    k2 = p.iy / p.ms
    alpha = (kf + kr) / p.ms
    beta = (kr * p.b - kf * p.a) / p.ms
    gamma = (kf * p.a**2 + kr * p.b**2) / p.iy
    root = np.sqrt((alpha - gamma) ** 2 / 4 + beta**2 / k2)
    estimate = np.sqrt([(alpha + gamma) / 2 - root, (alpha + gamma) / 2 + root])
    model = half_car_mechanics(p)
    undamped = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(model.M, model.K)).real))[:2]
    np.testing.assert_allclose(undamped, estimate, rtol=0.02)
    poles = np.linalg.eigvals(half_car(p).A)
    body = np.sort(np.abs(poles[poles.imag > 0]))[:2]
    np.testing.assert_allclose(body, estimate, rtol=0.05)


def test_shapes_and_names() -> None:
    half, full, tracked = half_car(), full_car(), tracked_vehicle()
    assert (half.n_states, half.n_inputs, half.n_contacts, half.n_outputs) == (8, 2, 2, 6)
    assert (full.n_states, full.n_inputs, full.n_contacts, full.n_outputs) == (14, 4, 4, 11)
    assert (tracked.n_states, tracked.n_inputs, tracked.n_contacts, tracked.n_outputs) == (
        16, 6, 6, 14)  # fmt: skip
    assert half.outputs == ("heave_acc", "pitch_acc", "susp_defl_front", "susp_defl_rear",
                            "tire_defl_front", "tire_defl_rear")  # fmt: skip
    assert half.output_kinds == ("body_acc", "pitch_acc", "susp_defl", "susp_defl",
                                 "tire_defl", "tire_defl")  # fmt: skip
    assert half.inputs == ("front", "rear")
    corners = ("front_left", "front_right", "rear_left", "rear_right")
    assert full.outputs == ("heave_acc", "pitch_acc", "roll_acc",
                            *(f"susp_defl_{c}" for c in corners),
                            *(f"tire_defl_{c}" for c in corners))  # fmt: skip
    assert full.output_kinds[:3] == ("body_acc", "pitch_acc", "roll_acc")
    assert full.inputs == corners and tuple(c.name for c in full.contacts) == corners
    assert full.n_tracks == 2 and half.n_tracks == 1 and tracked.n_tracks == 1
    assert tracked.outputs == ("heave_acc", "pitch_acc", *(f"susp_defl_{j}" for j in range(1, 7)),
                               *(f"tire_defl_{j}" for j in range(1, 7)))  # fmt: skip
    assert tracked.inputs == tuple(f"station_{j}" for j in range(1, 7))
    np.testing.assert_allclose(tracked.offsets, [0.0, 0.75, 1.5, 2.25, 3.0, 3.75], atol=1e-15)
    assert half.states[:4] == ("heave", "pitch", "wheel_front", "wheel_rear")
    assert full.states[7:10] == ("heave_vel", "pitch_rate", "roll_rate")
    for v in (half, full, tracked):
        assert v.senses_road_height
        assert v.name in ("half", "full", "tracked")
        assert v.Dr[v.outputs_of_kind("tire_defl")].tolist() == (-np.eye(v.n_contacts)).tolist()


def test_defaults_and_field_names() -> None:
    assert HalfCarParams.field_names() == ("ms", "iy", "a", "b", "muf", "mur", "ksf", "ksr",
                                           "bsf", "bsr", "ktf", "ktr", "btf", "btr")  # fmt: skip
    assert FullCarParams.field_names() == ("ms", "ix", "iy", "a", "b", "tf", "tr", "muf", "mur",
                                           "ksf", "ksr", "bsf", "bsr", "ktf", "ktr", "btf",
                                           "btr")  # fmt: skip
    assert TrackedVehicleParams.field_names() == ("ms", "iy", "stations", "mu", "ks", "bs",
                                                  "kt", "bt")  # fmt: skip
    t = TrackedVehicleParams()
    assert t.ms == pytest.approx(12 * 972.2)
    assert t.iy == pytest.approx(12 * 972.2 * (5.5**2 + 2.0**2) / 12)
    assert (t.mu, t.ks, t.kt, t.bs, t.bt) == pytest.approx((227.2, 85439.2, 202230, 2190, 29.2))
    full, half = FullCarParams(), HalfCarParams()
    assert (full.ms, full.ix, full.iy, full.tf) == (1150.0, 330.5, 861.8, 1.242)
    assert (half.ms, half.iy) == (full.ms / 2, full.iy / 2)
    assert HalfCarParams().replace(ms=600).ms == 600.0
    per = TrackedVehicleParams(mu=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    assert per.mu == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    np.testing.assert_array_equal(per.per_station("mu"), [1, 2, 3, 4, 5, 6])
    np.testing.assert_array_equal(tracked_mechanics(per).M.diagonal()[2:], [1, 2, 3, 4, 5, 6])


# ----- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda: HalfCarParams(ms=0.0), ValueError, r"HalfCarParams\.ms must be > 0, got 0\.0"),
        (lambda: HalfCarParams(a=-1.0), ValueError, r"HalfCarParams\.a must be > 0"),
        (lambda: HalfCarParams(bsf=-1.0), ValueError, r"HalfCarParams\.bsf must be >= 0"),
        (lambda: HalfCarParams(ktr=float("nan")), ValueError, r"HalfCarParams\.ktr must be fin"),
        (lambda: HalfCarParams(iy="1"), TypeError, r"HalfCarParams\.iy must be a real number"),
        (lambda: HalfCarParams(muf=True), TypeError, r"HalfCarParams\.muf must be a real"),
        (lambda: FullCarParams(tf=0.0), ValueError, r"FullCarParams\.tf must be > 0"),
        (lambda: FullCarParams(ix=-5.0), ValueError, r"FullCarParams\.ix must be > 0"),
        (lambda: FullCarParams(btr=-1.0), ValueError, r"FullCarParams\.btr must be >= 0"),
        (lambda: FullCarParams().replace(kt=1.0), ValueError, r"unknown FullCarParams field"),
        (lambda: HalfCarParams().replace(ms=-1.0), ValueError, r"HalfCarParams\.ms must be > 0"),
        (lambda: TrackedVehicleParams(stations=()), ValueError, r"at least 1 station"),
        (lambda: TrackedVehicleParams(stations=(1.0, 1.0)), ValueError, r"strictly decreasing"),
        (lambda: TrackedVehicleParams(stations=(-1.0, 1.0)), ValueError, r"strictly decreasing"),
        (lambda: TrackedVehicleParams(stations=1.0), TypeError, r"stations must be a sequence"),
        (lambda: TrackedVehicleParams(stations="ab"), TypeError, r"stations must be a sequence"),
        (lambda: TrackedVehicleParams(stations=(1.0, None)), TypeError, r"stations\[1\] must be"),
        (lambda: TrackedVehicleParams(mu=(1.0, 2.0)), ValueError,
         r"TrackedVehicleParams\.mu must be a number or one value per station \(6 stations\), "
         r"got 2 values"),
        (lambda: TrackedVehicleParams(ks=0.0), ValueError, r"TrackedVehicleParams\.ks must be > 0"),
        (lambda: TrackedVehicleParams(kt=(1.0, 1.0, -1.0, 1.0, 1.0, 1.0)), ValueError,
         r"TrackedVehicleParams\.kt\[2\] must be > 0, got -1\.0"),
        (lambda: TrackedVehicleParams(bs=-1.0), ValueError,
         r"TrackedVehicleParams\.bs must be >= 0"),
        (lambda: TrackedVehicleParams(bt="x"), TypeError, r"bt must be a number or a sequence"),
        (lambda: TrackedVehicleParams(ms=0.0), ValueError, r"TrackedVehicleParams\.ms must be > 0"),
        (lambda: TrackedVehicleParams().per_station("ms"), ValueError, r"must be one of"),
        (lambda: half_car(FullCarParams()), TypeError, r"params must be a HalfCarParams"),
        (lambda: full_car("x"), TypeError, r"params must be a FullCarParams"),
        (lambda: tracked_vehicle(HalfCarParams()), TypeError, r"must be a TrackedVehicleParams"),
        (lambda: tracked_vehicle(TrackedVehicleParams(stations=(0.0,))), ValueError,
         r"single station cannot hold the pitch"),
        (lambda: tracked_vehicle(TrackedVehicleParams(stations=(3.0, 2.0))), ValueError,
         r"static tyre load is <= 0 at \['station_1'\]"),
        (lambda: Station("s", "s", 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0), ValueError,
         r"Station\.mu must be > 0"),
        (lambda: assemble(1.0, 1.0, [Station("s", "s", 0.0, 0.5, 1.0, 1.0, 1.0, 1.0, 1.0)]),
         ValueError, r"pitch-plane model \(ix=None\) needs every station at y = 0"),
        (lambda: assemble(1.0, 1.0, []), ValueError, r"non-empty sequence of Station"),
    ],
)  # fmt: skip
def test_bad_input(make: Any, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        make()


UNDAMPED = {"bsf": 0.0, "bsr": 0.0, "btf": 0.0, "btr": 0.0}


@pytest.mark.parametrize(
    ("build", "params"),
    [
        (half_car, HalfCarParams(**UNDAMPED)),
        # Rounding leaves this one's computed pole real parts all below 0 (-1.7e-15 on the
        # machine this was written on): a check against exactly 0 would take it as stable.
        (half_car, HalfCarParams(ms=640.0, iy=400.0, **UNDAMPED)),
        (full_car, FullCarParams(**UNDAMPED)),
        (tracked_vehicle, TrackedVehicleParams(bs=0.0, bt=0.0)),
    ],
    ids=["half", "half_rounding_below_0", "full", "tracked"],
)
def test_undamped_vehicle_refused_by_linear_vehicle(build: Any, params: Any) -> None:
    """No damping anywhere leaves modes on the imaginary axis: not stable open loop."""
    with pytest.raises(ValueError, match=r"vehicle is not stable open loop"):
        build(params)


def test_models_exposed_for_every_vehicle() -> None:
    for model in (half_car_mechanics(), full_car_mechanics(), tracked_mechanics()):
        nq = model.n_q
        assert model.M.shape == model.K.shape == model.Cd.shape == (nq, nq)
        np.testing.assert_allclose(model.K, model.K.T, rtol=0, atol=0)
        assert np.all(np.linalg.eigvalsh(model.K) > 0)
