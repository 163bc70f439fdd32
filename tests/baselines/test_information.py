"""J° per observation mode in the evaluations: which law, J/J° per controller, the tables."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.evaluation.common import EVAL_SEED_BASE, ControllerSpec
from baselines.evaluation.controllers import baseline_controllers
from baselines.evaluation.information import (
    J_OPTIMUM_LAWS,
    add_information_ratio,
    information_columns,
    information_laws,
    information_markdown,
)
from baselines.evaluation.report import markdown_table, write_report
from baselines.evaluation.rollout import rollout
from baselines.evaluation.vehicles import run_evaluation

HALF = "gym_suspension/HalfCar-v0"
SHORT = {"road_length": 20.0, "n_harmonics": 20}


def _episodes(*costs: float) -> list[dict[str, float]]:
    return [{"mean_cost": c} for c in costs]


def test_the_j_optimum_laws_are_the_best_of_each_mode() -> None:
    assert J_OPTIMUM_LAWS == {"state": "state_lqg", "preview": "preview_lq",
                              "full": "full_information_discrete",
                              "sensors": "sensor_lqg"}  # fmt: skip
    runs = {"state_lqg": _episodes(2.0, 2.0), "mpc_state": _episodes(1.0, 1.5),
            "preview_lq": _episodes(1.0, 1.0), "mpc_preview": _episodes(3.0, 3.0)}  # fmt: skip
    # Without a binding limit the mode's law; with one, the cheaper of it and its MPC.
    assert information_laws(runs, binds=False) == {"state": "state_lqg", "preview": "preview_lq"}
    assert information_laws(runs, binds=True) == {"state": "mpc_state", "preview": "preview_lq"}


def test_every_episode_is_scored_against_its_own_mode_on_the_same_road() -> None:
    runs = {"lqr": _episodes(3.0, 6.0), "state_lqg": _episodes(2.0, 4.0),
            "sensor_lqg": _episodes(5.0, 5.0), "skyhook_x": _episodes(1.0, 1.0)}  # fmt: skip
    specs = {"lqr": ControllerSpec("state", None), "state_lqg": ControllerSpec("state", None),
             "sensor_lqg": ControllerSpec("sensors", None),
             "skyhook_x": ControllerSpec("preview", None)}  # fmt: skip
    add_information_ratio(runs, specs, {"state": "state_lqg", "sensors": "sensor_lqg"})
    assert [e["information_ratio"] for e in runs["lqr"]] == [1.5, 1.5]
    assert [e["information_ratio"] for e in runs["state_lqg"]] == [1.0, 1.0]
    assert [e["information_ratio"] for e in runs["sensor_lqg"]] == [1.0, 1.0]
    assert all("information_ratio" not in e for e in runs["skyhook_x"])  # no preview J° law


def test_the_column_follows_the_ratios() -> None:
    names = ("mean_cost", "optimality_ratio", "constrained_ratio", "rms_force")
    assert information_columns(names) == (*names[:3], "information_ratio", "rms_force")
    assert information_columns(("mean_cost",)) == ("mean_cost", "information_ratio")
    assert information_markdown({}) == ""


@pytest.fixture(scope="module")
def half_document() -> dict:
    """A half-car evaluation of two controllers: neither is a J° law."""
    registry = baseline_controllers()
    controllers = {name: registry[name] for name in ("passive", "sensor_lqg")}
    return run_evaluation(HALF, controllers, SHORT, episodes=2)


def test_the_j_optimum_law_runs_even_when_not_among_the_controllers(half_document) -> None:
    """J° of the state (the oracle's mode and the passive car's) is the state LQG's cost on
    the same roads, rolled out separately and kept out of the table."""
    import gymnasium as gym

    from baselines.state_lqg import StateLQGPolicy

    info = half_document["information_optimum"]
    assert set(info) == {"state", "sensors"}
    assert info["state"]["controller"] == "state_lqg" and not info["state"]["in_table"]
    assert info["sensors"] == {**info["sensors"], "controller": "sensor_lqg", "in_table": True}
    assert "state_lqg" not in half_document["controllers"]
    env = gym.make(HALF, obs_mode="state", **SHORT)
    policy = StateLQGPolicy(env)
    costs = [np.mean(rollout(env, policy, s).cost) for s in (EVAL_SEED_BASE, EVAL_SEED_BASE + 1)]
    assert info["state"]["mean_cost"] == pytest.approx(np.mean(costs), rel=1e-12)
    passive = half_document["controllers"]["passive"]
    assert passive["information_ratio"]["mean"] > 3.0  # the passive car is far from J°
    sensors = half_document["controllers"]["sensor_lqg"]["information_ratio"]
    assert sensors["mean"] == pytest.approx(1.0, abs=1e-12)
    # Exact stationary costs: the filter's on its Gaussian road, the LQR's there beside it.
    state = info["state"]
    assert state["stationary_road"] == "gauss_markov" and state["road_time_constant"] == 1.0
    assert 0.0 < state["stationary_cost"] < state["lqr_cost_same_road"]


def test_the_tables_show_j_over_j_optimum(half_document, tmp_path) -> None:
    table = markdown_table(half_document)
    header = table.splitlines()[0]
    assert header.startswith("| controller | mean cost | J/J* | J/J° |")
    write_report(half_document, tmp_path)
    text = (tmp_path / "metrics.md").read_text()
    assert "- state: `state_lqg`, mean cost" in text and "J/J° is the episode's" in text
    stored = json.loads((tmp_path / "metrics.json").read_text())
    assert stored["information_optimum"]["state"]["controller"] == "state_lqg"
