"""Transient metrics of event roads, their table, figure and scenario yardsticks.

Closed forms (a step's peak, a decaying exponential's settling time, travel ratios), a
passive quarter car over one bump against ``solve_ivp`` of the same profile, and the
evaluation's document, table and figure on an event road.
"""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import gym_suspension  # noqa: F401
from baselines.evaluation import transients as tr
from baselines.evaluation.controllers import baseline_controllers
from baselines.evaluation.metrics import metric_names
from baselines.evaluation.report import (
    json_text,
    markdown_table,
    transient_markdown_table,
    write_report,
)
from baselines.evaluation.rollout import rollout
from baselines.evaluation.scenario_tasks import SCENARIOS, scenario_yardstick
from baselines.evaluation.transient_figures import (
    build_transient_figure,
    response_panels,
    transient_response_figure,
)
from baselines.evaluation.vehicles import run_evaluation
from gym_suspension.physics.quarter_dynamics import continuous_matrices, output_matrices
from gym_suspension.road import scenarios

QUARTER = "gym_suspension/QuarterCar-v1"
BUMP = {"road": "bump(height=0.08,length=0.5,at=5)", "speed": 10.0, "road_length": 10.0}


# ----- closed forms ------------------------------------------------------------------------
def test_peak_of_a_step_and_of_a_negative_pulse() -> None:
    assert tr.peak_abs([0.0, 0.0, 0.3, 0.3, 0.3]) == 0.3
    assert tr.peak_abs([0.1, -2.5, 1.0]) == 2.5


@pytest.mark.parametrize("tau, event_end", [(0.2, 0.0), (0.35, 0.3)])
def test_settling_time_of_a_decaying_exponential(tau: float, event_end: float) -> None:
    dt = 1e-3
    t = np.arange(0, 5.0, dt)
    acc = 3.0 * np.exp(-t / tau)  # band 5 % of 3: e^(-t/tau) <= 0.05 from tau ln 20 on
    settled = math.ceil(tau * math.log(20) / dt - 1e-9) * dt
    got = tr.settling_time(acc, dt, event_end)
    assert got == pytest.approx(settled - event_end, abs=1e-12)
    assert abs(got + event_end - tau * math.log(20)) <= dt


def test_settling_time_of_a_damped_oscillation_lies_under_its_envelope() -> None:
    dt, zeta, omega = 1e-3, 0.1, 2 * math.pi * 1.5
    t = np.arange(0, 20.0, dt)
    acc = np.exp(-zeta * omega * t) * np.cos(omega * np.sqrt(1 - zeta**2) * t)
    envelope = math.log(20) / (zeta * omega)  # e^(-zeta omega t) = 5 %
    got = tr.settling_time(acc, dt, 0.0)
    half_period = math.pi / (omega * math.sqrt(1 - zeta**2))
    assert envelope - half_period - dt <= got <= envelope + dt


def test_settling_time_floor_unsettled_and_hold() -> None:
    t = np.arange(0, 4.0, 0.01)
    assert tr.settling_time(0.01 * np.exp(-t), 0.01, 0.0) == 0.0  # all within 0.05 m/s²
    assert math.isnan(tr.settling_time(np.sin(2 * np.pi * t), 0.01, 1.0))
    crossing = np.where(t < 3.8, np.cos(2 * np.pi * 0.25 * t), 0.0)  # settles 0.2 s before end
    assert math.isnan(tr.settling_time(crossing, 0.01, 0.0))
    assert tr.settling_time(crossing, 0.01, 0.0, hold=0.1) == pytest.approx(3.8, abs=0.011)


def test_travel_ratios_and_airborne_time() -> None:
    defl = np.array([[0.01, -0.02], [-0.04, 0.005], [0.0, 0.03]])
    np.testing.assert_allclose(tr.travel_ratios(defl, 0.08), [0.5, 0.375])
    flags = np.array([False, True, True, False, True])
    assert tr.airborne_time(flags, 0.01, unilateral=True) == pytest.approx(0.03)
    assert tr.airborne_time(flags, 0.01, unilateral=False) == 0.0


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda: tr.settling_time([1.0, 0.0], 0.0, 0.0), ValueError, "dt"),
        (lambda: tr.settling_time([1.0, 0.0], "0.01", 0.0), TypeError, "dt"),
        (lambda: tr.settling_time([1.0, 0.0], 0.01, -1.0), ValueError, "event_end"),
        (lambda: tr.settling_time([[1.0, 0.0]], 0.01, 0.0), ValueError, "acc"),
        (lambda: tr.settling_time([1.0, np.nan], 0.01, 0.0), ValueError, "acc"),
        (lambda: tr.peak_abs(["a"]), TypeError, "values"),
        (lambda: tr.travel_ratios([0.01], -0.08), ValueError, "rattle_space"),
        (lambda: tr.airborne_time([0, 1], 0.01, True), TypeError, "liftoff"),
        (lambda: tr.event_extent(None), ValueError, "scenario"),
    ],
)
def test_bad_input_names_the_argument(call, error, words: str) -> None:
    with pytest.raises(error, match=words):
        call()


def test_event_span_of_the_half_car_runs_front_on_to_rear_off() -> None:
    env = gym.make("gym_suspension/HalfCar-v0", road="speed_bump(at=10)", speed=10.0,
                   road_length=40.0)  # fmt: skip
    rear = max(c.offset for c in env.unwrapped.vehicle.contacts)
    start, end = tr.event_span(env.unwrapped.config, env.unwrapped.vehicle)
    assert (start, end) == pytest.approx((1.0, (13.7 + rear) / 10.0))
    assert tr.event_extent(scenarios.step(height=0.05, at=30)) == (30.0, 30.0)
    assert tr.scenario_label({"scenario": ["pothole", "pothole"]}) == "pothole"
    assert tr.scenario_label({"scenario": ["bump", "pothole"]}) == "bump / pothole"


# ----- an env run against solve_ivp -------------------------------------------------------
def _solve_ivp_body_acc(env: gym.Env, times: np.ndarray) -> np.ndarray:
    """The passive quarter car's body acceleration at ``times`` over the env's scenario,
    integrated by solve_ivp piece by piece (the road's kinks at the pieces' ends)."""
    u = env.unwrapped
    params, speed, (scenario,) = u.episode_params, u.config.speed, u.config.scenario
    A, _, D = continuous_matrices(params)
    C = output_matrices(params)[0][0]

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return A @ x + D * speed * float(scenario.slope(speed * t))

    edges = sorted({0.0, times[-1], *(p.start / speed for p in scenario.pieces),
                    *(p.end / speed for p in scenario.pieces)})  # fmt: skip
    x, acc = np.zeros(4), np.empty(times.size)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=1e-14,
                        dense_output=True)  # fmt: skip
        inside = (times >= a) & (times <= b)
        acc[inside] = C @ sol.sol(times[inside])
        x = sol.y[:, -1]
    return acc


def test_passive_peak_over_a_bump_matches_solve_ivp() -> None:
    env = gym.make(QUARTER, obs_mode="state", **BUMP)
    policy = baseline_controllers()["passive"].build(env)
    traj = rollout(env, policy, 0, optimum=(1.0, 0.0))
    reference = _solve_ivp_body_acc(env, traj.time)
    peak = np.max(np.abs(reference))
    np.testing.assert_allclose(traj.output("body_acc"), reference, rtol=0, atol=1e-9 * peak)
    metrics = tr.transient_metrics(traj, env)
    assert metrics["peak_heave_acc"] == pytest.approx(peak, rel=1e-8)  # 1e-6 asked
    assert metrics["peak_heave_acc"] > 1.0  # the bump really excites the car
    assert metrics["airborne_time"] == 0.0  # bilateral tyre


# ----- the evaluation on an event road ----------------------------------------------------
@pytest.fixture(scope="module")
def bump_document() -> dict:
    controllers = {n: baseline_controllers()[n] for n in ("passive", "lqr", "clairvoyant")}
    return run_evaluation(QUARTER, controllers, BUMP, episodes=1, limited={})


def test_event_road_adds_transients_to_the_document(bump_document: dict) -> None:
    doc = bump_document
    names = tr.transient_names(doc["_policies"]["passive"].model.vehicle)
    assert names == ("peak_heave_acc", *tr.TRANSIENT_TAIL)
    for metrics in doc["controllers"].values():
        assert set(names) <= set(metrics)
        assert metrics["optimality_ratio"]["mean"] >= 1 - 1e-9
    assert doc["transients"]["event_span_s"] == pytest.approx([0.5, 0.55])
    passive, best = doc["controllers"]["passive"], doc["controllers"]["clairvoyant"]
    assert best["peak_heave_acc"]["mean"] < passive["peak_heave_acc"]["mean"]
    stations = doc["transients"]["travel_ratio_per_station"]["passive"]
    assert stations["susp_defl"] == pytest.approx(passive["peak_travel_ratio"]["mean"])
    table = transient_markdown_table(doc)
    assert "| peak heave acc (m/s²) |" in table and "settling time (s)" in table
    assert "peak heave" not in markdown_table(doc)  # the main table keeps its columns


def refuse_constant(name: str) -> None:
    raise ValueError(f"{name} in the JSON")


def test_a_settling_time_that_never_came_is_null_in_json_and_never_in_tables(
    bump_document: dict, tmp_path
) -> None:
    """0.45 s of the 1 s episode follow the bump: too short to hold the band 0.5 s."""
    passive = bump_document["controllers"]["passive"]["settling_time"]
    assert math.isnan(passive["mean"])
    write_report(bump_document, tmp_path)
    text = (tmp_path / "metrics.json").read_text()
    doc = json.loads(text, parse_constant=refuse_constant)
    assert doc["controllers"]["passive"]["settling_time"] == {
        "mean": None, "std": 0.0, "min": None, "max": None
    }  # fmt: skip
    assert doc["controllers"]["passive"]["peak_heave_acc"]["mean"] > 1.0  # the rest as it is
    rows = transient_markdown_table(bump_document).splitlines()
    column = rows[0].split(" | ").index("settling time (s)")
    passive_row = next(r for r in rows if r.startswith("| passive |"))
    assert passive_row.split(" | ")[column] == "never"
    markdown = (tmp_path / "metrics.md").read_text()
    assert "| never |" in markdown and "nan" not in markdown.lower()


def test_json_text_writes_no_nan_at_any_depth() -> None:
    document = {"a": float("nan"), "b": [np.float64("inf"), 1.5], "c": np.array([1.0, np.nan]),
                "d": {"e": (np.float32("nan"), 2)}, "f": np.int64(3)}  # fmt: skip
    back = json.loads(json_text(document), parse_constant=refuse_constant)
    assert back == {"a": None, "b": [None, 1.5], "c": [1.0, None], "d": {"e": [None, 2]}, "f": 3}


def test_random_road_has_no_transient_metrics() -> None:
    doc = run_evaluation(QUARTER, {"passive": baseline_controllers()["passive"]},
                         {"road_length": 5.0}, episodes=1, limited={})  # fmt: skip
    vehicle = doc["_policies"]["passive"].model.vehicle
    measured = tuple(k for k in doc["controllers"]["passive"] if k != "information_ratio")
    assert measured == metric_names(vehicle)  # J/J° beside them; no transient metric
    assert "transients" not in doc and transient_markdown_table(doc) == ""


def test_figure_lines_carry_their_data_and_the_png_is_written(bump_document, tmp_path) -> None:
    runs = {n: t[0] for n, t in bump_document["_trajectories"].items()}
    vehicle = bump_document["_policies"]["passive"].model.vehicle
    span = tuple(bump_document["transients"]["event_span_s"])
    fig = build_transient_figure(runs, vehicle, span)
    panels = response_panels(vehicle)
    assert [p[0] for p in panels] == ["body_acc", "susp_defl", "tire_defl", "force"]
    for ax, (_, index, _, _, scale) in zip(fig.axes, panels, strict=False):
        for line, traj in zip(ax.get_lines(), runs.values(), strict=True):
            column = traj.force[:, 0] if index is None else traj.outputs[:, index]
            np.testing.assert_array_equal(line.get_xdata(), traj.time)
            np.testing.assert_allclose(line.get_ydata(), column * scale)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == list(runs)
    shaded = fig.axes[0].patches[0]  # axvspan: a rectangle in data x, axes y
    assert (shaded.get_x(), shaded.get_x() + shaded.get_width()) == pytest.approx(span)
    assert fig.axes[-1].get_xlim() == pytest.approx((0.0, traj.time[-1]))  # 10 m: all shown
    path = transient_response_figure(runs, vehicle, span, tmp_path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_half_car_panels_add_pitch_and_name_the_front_station() -> None:
    env = gym.make("gym_suspension/HalfCar-v0", road_length=5.0)
    titles = [p[0] for p in response_panels(env.unwrapped.vehicle)]
    assert titles == ["heave_acc", "pitch_acc", "susp_defl_front", "tire_defl_front",
                      "force front"]  # fmt: skip


# ----- the scenario yardsticks ------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_scenario_yardstick_is_a_lower_bound_with_transients(name: str) -> None:
    result = scenario_yardstick(name, env_overrides={"road_length": 40.0})
    j_star, j_star_c = result["optimal_mean_cost"], result["constrained_mean_cost"]
    bound = j_star if j_star_c is None else j_star_c
    assert 0 < j_star <= bound
    for controller, metrics in result["controllers"].items():
        assert metrics["mean_cost"] >= bound * (1 - 1e-9), controller
        assert metrics["peak_heave_acc"] > 0 and metrics["vdv_heave"] > 0
    replay, ratio = ("clairvoyant", "optimality_ratio") if j_star_c is None else (
        "clairvoyant_constrained", "constrained_ratio")  # fmt: skip
    assert result["controllers"][replay][ratio] == pytest.approx(1, abs=1e-6)
    assert (j_star_c is not None) == (name == "full-pothole")  # 2000 N binds in the pothole


def test_scenario_yardstick_refuses_unknown_names() -> None:
    with pytest.raises(ValueError, match="name must be one of"):
        scenario_yardstick("moon-crater")
    with pytest.raises(ValueError, match="controllers must be baselines"):
        scenario_yardstick("quarter-speed-bump", controllers=("warp_drive",))
