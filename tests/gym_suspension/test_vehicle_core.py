"""The linear-vehicle core: description, exact discrete model with delayed contacts, step, env.

The quarter car built from the description must give v1's numbers bit for bit; a
multi-contact vehicle's exact steps must match solve_ivp with each contact's road delayed;
a vehicle in absolute coordinates (road height input, tyre deflection z_u - r) must give
the same outputs as the same vehicle in deflection coordinates.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from scipy.integrate import solve_ivp
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from gym_suspension.envs.config import make_vehicle_config
from gym_suspension.envs.env import VehicleEnv
from gym_suspension.envs.quarter_config import make_quarter_config
from gym_suspension.envs.quarter_env import QuarterCarEnv
from gym_suspension.physics.cost import CostWeights
from gym_suspension.physics.discrete import VehicleModel, draw_track_phases, vehicle_inputs
from gym_suspension.physics.quarter_model import episode_inputs
from gym_suspension.physics.step import vehicle_step
from gym_suspension.road.random_phase import harmonic_amplitudes, harmonic_frequencies
from gym_suspension.vehicles import Contact, LinearVehicle, TireForce, quarter_car
from gym_suspension.vehicles.quarter_params import QuarterCarParams


class QuarterVehicleEnv(VehicleEnv):
    """The quarter car through the generic env (for comparison with QuarterCarEnv)."""

    VEHICLE = "quarter"


def quarter_model(**kwargs):
    config = make_quarter_config(kwargs)
    vm = VehicleModel.build(
        quarter_car(config.params), config.dt, config.cost_weights, config.frequencies, config.speed
    )
    return config, vm


# ----- the quarter car through the description: v1's bits ---------------------------------
def test_quarter_description_gives_v1_matrices_bit_for_bit() -> None:
    config, vm = quarter_model()
    m = config.model
    for name in ("Ad", "Q", "N", "R"):
        assert np.array_equal(getattr(vm, name), getattr(m, name)), name
    assert np.array_equal(vm.Bd[:, 0], m.Bd)
    assert np.array_equal(vm.gains[:, :, 0], m.gains)
    assert not vm.vehicle.senses_road_height


@pytest.mark.parametrize("batch", [None, 3])
@pytest.mark.parametrize("single_precision", [False, True])
def test_quarter_episode_inputs_bit_for_bit(batch, single_precision) -> None:
    config, vm = quarter_model()
    shape = (config.n_harmonics,) if batch is None else (config.n_harmonics, batch)
    phases = np.random.default_rng(1).uniform(0, 2 * np.pi, shape)
    old = episode_inputs(config.model, config.amplitudes, phases, 500, config.preview_offsets,
                         single_precision_road=single_precision)  # fmt: skip
    new = vehicle_inputs(vm, config.amplitudes, phases[None], 500, config.preview_offsets,
                         single_precision_road=single_precision)  # fmt: skip
    assert np.array_equal(old.disturbance, new.disturbance)
    assert np.array_equal(old.height, new.height[:, 0])
    assert np.array_equal(old.velocity, new.velocity[:, 0])
    assert np.array_equal(old.preview, new.preview[:, :, 0])


def test_quarter_passive_rms_matches_v1() -> None:
    config = make_vehicle_config({}, "test", "quarter")
    v1 = make_quarter_config({}).passive_rms
    rms = config.vehicle_rms
    np.testing.assert_allclose(rms["states"], v1[:4], rtol=1e-13)
    np.testing.assert_allclose(rms["outputs"][0], v1[4], rtol=1e-13)
    np.testing.assert_allclose(rms["sensor_acc"], v1[4:5], rtol=1e-13)


@pytest.mark.parametrize("mode", ["state", "preview", "full", "sensors"])
def test_generic_env_reproduces_the_quarter_car_env(mode: str) -> None:
    generic, v1 = QuarterVehicleEnv(obs_mode=mode), QuarterCarEnv(obs_mode=mode)
    a, _ = generic.reset(seed=7)
    b, _ = v1.reset(seed=7)
    assert np.array_equal(a, b)
    rng = np.random.default_rng(0)
    for _ in range(400):
        action = rng.uniform(-1.2, 1.2, 1).astype(np.float32)
        a, ra, ta, tra, ia = generic.step(action)
        b, rb, tb, trb, ib = v1.step(action)
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
        assert ra == pytest.approx(rb, rel=1e-12)
        for key in ("body_acc", "susp_defl", "tire_defl", "cost"):
            assert ia[key] == pytest.approx(ib[key], rel=1e-12, abs=1e-15), key
        assert ia["force"][0] == ib["force"] and ia["road_height"][0] == ib["road_height"]
        assert (ia["bump_stop"], ia["tire_liftoff"]) == (ib["bump_stop"], ib["tire_liftoff"])
    np.testing.assert_allclose(generic.state, v1.state, rtol=1e-11, atol=1e-15)


@pytest.mark.parametrize("mode", ["state", "preview", "full", "sensors"])
def test_generic_env_passes_both_checkers(mode: str) -> None:
    env = QuarterVehicleEnv(obs_mode=mode)
    check_env(env, skip_render_check=True)
    sb3_check_env(env)


# ----- a multi-contact vehicle: delays, heights, two tracks --------------------------------
def quarter_in_absolute_coordinates(p: QuarterCarParams) -> LinearVehicle:
    """The same quarter car with state [zs, zu, dzs, dzu]: the road enters as height too."""
    ms, mu, ks, kt, bs, bt = p.ms, p.mu, p.ks, p.kt, p.bs, p.bt
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-ks / ms, ks / ms, -bs / ms, bs / ms],
                  [ks / mu, -(ks + kt) / mu, bs / mu, -(bs + bt) / mu]])  # fmt: skip
    B = np.array([[0], [0], [1 / ms], [-1 / mu]])
    C = np.array([A[2], [1, -1, 0, 0], [0, 1, 0, 0]])
    return LinearVehicle(
        name="quarter_absolute",
        A=A,
        B=B,
        E=np.array([[0], [0], [0], [bt / mu]]),
        Eh=np.array([[0], [0], [0], [kt / mu]]),
        C=C,
        Du=np.array([[1 / ms], [0], [0]]),
        Dr=np.array([[0], [0], [-1.0]]),
        states=("zs", "zu", "dzs", "dzu"),
        inputs=("force",),
        outputs=("body_acc", "susp_defl", "tire_defl"),
        output_kinds=("body_acc", "susp_defl", "tire_defl"),
        contacts=(Contact("wheel", 0, 0.0),),
        actuator_velocity=np.array([[0, 0, 1, -1]]),
        body_velocity=np.array([[0, 0, 1, 0]]),
        body_acc_at_actuators=(C[:1], np.array([[1 / ms]])),
        tire=TireForce(
            np.array([[0, kt, 0, bt]]),
            np.array([[-kt]]),
            np.array([[-bt]]),
            np.array([p.static_tire_load]),
        ),  # fmt: skip
        params=p,
    )


def convoy(offsets: tuple[float, ...], tracks: tuple[int, ...], absolute: bool) -> LinearVehicle:
    """Independent quarter cars, one per contact (a test vehicle with delays and tracks)."""
    parts = [quarter_in_absolute_coordinates(QuarterCarParams(ms=900.0 + 50 * i))
             if absolute else quarter_car(QuarterCarParams(ms=900.0 + 50 * i))
             for i in range(len(offsets))]  # fmt: skip

    def block(name: str) -> np.ndarray:
        return block_rows([getattr(v, name) for v in parts])

    return LinearVehicle(
        name="convoy",
        A=block("A"), B=block("B"), E=block("E"), Eh=block("Eh"), C=block("C"),
        Du=block("Du"), Dr=block("Dr"),
        states=tuple(f"{s}_{i}" for i, v in enumerate(parts) for s in v.states),
        inputs=tuple(f"force_{i}" for i in range(len(parts))),
        outputs=tuple(f"{o}_{i}" for i, v in enumerate(parts) for o in v.outputs),
        output_kinds=tuple(k for v in parts for k in v.output_kinds),
        contacts=tuple(Contact(f"wheel_{i}", t, o)
                       for i, (o, t) in enumerate(zip(offsets, tracks, strict=True))),
        actuator_velocity=block("actuator_velocity"),
        body_velocity=block("body_velocity"),
        body_acc_at_actuators=(
            block_rows([v.body_acc_at_actuators[0] for v in parts]),
            np.diag([v.body_acc_at_actuators[1][0, 0] for v in parts]),
        ),
        tire=TireForce(
            block_rows([v.tire.Tx for v in parts]),
            np.diag([v.tire.Th[0, 0] for v in parts]),
            np.diag([v.tire.Tv[0, 0] for v in parts]),
            np.array([v.tire.static_load[0] for v in parts]),
        ),
        params=None,
    )  # fmt: skip


def block_rows(rows: list[np.ndarray]) -> np.ndarray:
    """One (1, 4) row per part, placed on that part's four states."""
    from scipy.linalg import block_diag

    return block_diag(*rows)


ROAD = dict(speed=15.0, road_length=60.0, n_harmonics=12, dt=0.01)


def road_of(seed: int, n_tracks: int):
    w = harmonic_frequencies(ROAD["speed"], ROAD["road_length"], ROAD["n_harmonics"])
    a = harmonic_amplitudes("paper", "E", ROAD["road_length"], ROAD["n_harmonics"])
    phases = draw_track_phases(np.random.default_rng(seed), n_tracks, w.size, coherent=False)
    return w, a, phases


@pytest.mark.parametrize("absolute", [False, True])
def test_delayed_contacts_match_solve_ivp(absolute: bool) -> None:
    vehicle = convoy((0.0, 1.7, 4.3), (0, 1, 0), absolute)
    w, a, phases = road_of(3, vehicle.n_tracks)
    model = VehicleModel.build(vehicle, ROAD["dt"], CostWeights(), w, ROAD["speed"])
    T = 100  # 1 s: three times the rearmost contact's delay (4.3 m at 15 m/s)
    inputs = vehicle_inputs(model, a, phases, T)
    forces = np.random.default_rng(4).uniform(-400, 400, (T, vehicle.n_inputs))
    x = np.zeros(vehicle.n_states)
    xs = [x]
    for k in range(T):
        x = model.Ad @ x + model.Bd @ forces[k] + inputs.disturbance[k]
        xs.append(x)
    xs = np.array(xs)
    tau = model.delays

    def road(t: float) -> tuple[np.ndarray, np.ndarray]:
        angle = w[None, :] * (t - tau[:, None]) + phases[vehicle.tracks]
        return np.sin(angle) @ a, np.cos(angle) @ (a * w)

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        k = min(int(np.floor(t / ROAD["dt"] + 1e-9)), T - 1)
        r, p = road(t)
        return vehicle.A @ x + vehicle.B @ forces[k] + vehicle.E @ p + vehicle.Eh @ r

    ref = [np.zeros(vehicle.n_states)]
    for k in range(T):  # step by step: the force jumps at step boundaries
        sol = solve_ivp(rhs, (k * ROAD["dt"], (k + 1) * ROAD["dt"]), ref[-1], method="DOP853",
                        rtol=1e-12, atol=1e-14)  # fmt: skip
        ref.append(sol.y[:, -1])
    ref = np.array(ref)
    scale = np.max(np.abs(ref), axis=0)
    assert np.max(np.abs(xs - ref) / scale) < 1e-8
    # The contacts' road sequences are the delayed tracks.
    t = np.arange(T) * ROAD["dt"]
    r, p = np.array([road(ti)[0] for ti in t]), np.array([road(ti)[1] for ti in t])
    np.testing.assert_allclose(inputs.height, r, atol=1e-12 * np.max(np.abs(r)))
    np.testing.assert_allclose(inputs.velocity, p, atol=1e-12 * np.max(np.abs(p)))


def test_absolute_and_deflection_coordinates_give_the_same_outputs() -> None:
    """Road-height inputs (Eh, Dr) against the velocity-only form of the same vehicles."""
    rel, absl = convoy((0.0, 2.5), (0, 0), False), convoy((0.0, 2.5), (0, 0), True)
    w, a, phases = road_of(5, 1)
    models = [
        VehicleModel.build(v, ROAD["dt"], CostWeights(), w, ROAD["speed"]) for v in (rel, absl)
    ]
    T = 400
    ins = [vehicle_inputs(m, a, phases, T) for m in models]
    forces = np.random.default_rng(6).uniform(-300, 300, (T, 2))
    # The same physical start: at rest on the road, which is not at zero height at t = 0.
    r0 = ins[1].height[0]
    states = [np.zeros(8), np.array([r0[0], r0[0], 0, 0, r0[1], r0[1], 0, 0])]
    for k in range(T):
        results = [vehicle_step(m, x[:, None], forces[k][:, None], i.disturbance[k][:, None],
                                i.height[k][:, None], i.velocity[k][:, None], 0.08)
                   for m, x, i in zip(models, states, ins, strict=True)]  # fmt: skip
        np.testing.assert_allclose(results[1].outputs, results[0].outputs, rtol=1e-9, atol=1e-11)
        assert results[1].cost[0] == pytest.approx(results[0].cost[0], rel=1e-9)
        assert results[1].tire_liftoff[0] == results[0].tire_liftoff[0]
        states = [res.x_next[:, 0] for res in results]


def test_cost_matrices_include_the_road_terms() -> None:
    vehicle = convoy((0.0, 2.0), (0, 0), True)
    w, a, phases = road_of(8, 1)
    model = VehicleModel.build(vehicle, ROAD["dt"], CostWeights(tire_defl=3.0), w, ROAD["speed"])
    rng = np.random.default_rng(9)
    x, u, r = rng.normal(size=(8, 1)), rng.normal(size=(2, 1)) * 100, rng.normal(size=(2, 1)) * 0.01
    y = vehicle.C @ x + vehicle.Du @ u + vehicle.Dr @ r
    direct = model.W @ (y[:, 0] ** 2) + model.weights.force * np.sum(u**2)
    quadratic = (x.T @ model.Q @ x + 2 * x.T @ model.N @ u + u.T @ model.R @ u
                 + 2 * x.T @ model.Sxr @ r + 2 * u.T @ model.Sur @ r
                 + r.T @ model.Srr @ r)  # fmt: skip
    assert quadratic[0, 0] == pytest.approx(direct, rel=1e-12)


# ----- the description's checks -----------------------------------------------------------
def test_description_refuses_bad_vehicles() -> None:
    good = quarter_car()
    fields = {f: getattr(good, f) for f in good.__dataclass_fields__}
    with pytest.raises(ValueError, match="not stable open loop"):
        LinearVehicle(**{**fields, "A": -good.A})
    with pytest.raises(ValueError, match=r"B must have shape \(4, 1\)"):
        LinearVehicle(**{**fields, "B": np.zeros((4, 2))})
    with pytest.raises(ValueError, match="offset must be finite and >= 0"):
        Contact("rear", 0, -1.0)
    with pytest.raises(ValueError, match="track must be an int >= 0"):
        Contact("rear", -1, 1.0)
    with pytest.raises(ValueError, match="first contact is the front"):
        LinearVehicle(**{**fields, "contacts": (Contact("wheel", 0, 1.0),)})
    with pytest.raises(ValueError, match="output_kinds"):
        LinearVehicle(**{**fields, "output_kinds": ("body_acc", "susp_defl", "speed")})


def test_vehicle_config_refuses_options_of_other_vehicles() -> None:
    with pytest.raises(ValueError, match="track_coherence is an option of two-track vehicles"):
        make_vehicle_config({"track_coherence": 1.0}, "QuarterVehicleEnv.__init__", "quarter")
    with pytest.raises(TypeError, match=r"got an unexpected keyword argument 'vehicle'"):
        make_vehicle_config({"vehicle": "full"}, "X.__init__", "quarter")
    with pytest.raises(ValueError, match="vehicle must be one of"):
        make_vehicle_config({}, "X.__init__", "bicycle")
    with pytest.raises(TypeError, match="must be a QuarterCarParams"):
        make_vehicle_config({"params": object()}, "X.__init__", "quarter")
    with pytest.raises(ValueError, match=r"max_force must be one number or 1"):
        make_vehicle_config({"max_force": (1.0, 2.0)}, "X.__init__", "quarter")
    with pytest.raises(ValueError, match=r"max_force\[0\] must be > 0"):
        make_vehicle_config({"max_force": (0.0,)}, "X.__init__", "quarter")
