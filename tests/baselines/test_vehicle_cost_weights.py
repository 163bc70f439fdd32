"""The vehicles' v1 cost weights: the passive-RMS rule, and what the optimum and the LQR do.

On each vehicle's v1 the exact stationary RMS of every output (body accelerations, every
suspension and tyre deflection) under the LQR and under full information (the clairvoyant
optimum's stationary form) is below the passive vehicle's; on v0 (the quarter car's weights)
the half and full car's laws make the outputs listed in :data:`V0_WORSE` worse, and no other.
The constants are the rule's, recomputed from the passive RMS; v0 is unchanged.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import gym_suspension
from baselines import control as vc
from baselines.evaluation.common import SCORED_ENV_IDS, env_id_vehicle
from baselines.evaluation.scoring import score
from gym_suspension.envs.cost_rule import output_scales, passive_rms_weights, round_significant
from gym_suspension.envs.env import FullCarEnv, HalfCarEnv, TrackedVehicleEnv
from gym_suspension.physics.cost import VEHICLE_COST_WEIGHTS, CostWeights
from gym_suspension.vehicles.registry import VEHICLES, vehicle_of_env_id

VEHICLE_NAMES = ("half", "full", "tracked")
CLASSES = {"half": HalfCarEnv, "full": FullCarEnv, "tracked": TrackedVehicleEnv}

V0_WORSE: dict[str, dict[str, set[str]]] = {
    "half": {
        "lqr": {"susp_defl_front", "susp_defl_rear", "tire_defl_rear"},
        "optimum": {"tire_defl_rear"},
    },
    "full": {
        "lqr": {f"{kind}_{corner}" for kind in ("susp_defl", "tire_defl")
                for corner in ("front_left", "front_right", "rear_left", "rear_right")},
        "optimum": {f"tire_defl_{c}" for c in ("front_left", "front_right", "rear_left",
                                               "rear_right")},
    },
    "tracked": {"lqr": set(), "optimum": set()},  # v0 already improves every output here
}  # fmt: skip
"""The outputs whose stationary RMS the v0 laws raise over passive (measured, exact)."""


def env_id(vehicle: str, version: int) -> str:
    return VEHICLES[vehicle].env_ids[version]


def stationary_ratios(env_id: str) -> dict[str, dict[str, float]]:
    """Per law (``lqr``, ``optimum``): output name -> stationary RMS over the passive's."""
    env = gym.make(env_id)
    u = env.unwrapped
    model, c = u.model, u.config
    lq = vc.road_lqr(model)
    fi = vc.discrete_full_information(model)
    tracks = model.vehicle.n_tracks
    laws = {
        "lqr": (lq.K, vc.height_feedforward(model, lq.Kr)),
        "optimum": (fi.K, vc.exosystem_feedforward(vc.vehicle_exosystem(model), fi.Kw, tracks)),
    }
    passive = vc.stationary_rms(model, None, None, c.amplitudes, c.coherent_tracks)["outputs"]
    out = {}
    for law, (K, feedforward) in laws.items():
        rms = vc.stationary_rms(model, K, feedforward, c.amplitudes, c.coherent_tracks)
        out[law] = dict(zip(model.vehicle.outputs, rms["outputs"] / passive, strict=True))
    env.close()
    return out


@pytest.mark.parametrize("vehicle", VEHICLE_NAMES)
def test_v1_optimum_and_lqr_improve_every_output_over_passive(vehicle: str) -> None:
    ratios = stationary_ratios(env_id(vehicle, 1))
    for law, by_output in ratios.items():
        worse = {name: round(r, 3) for name, r in by_output.items() if not r < 0.97}
        assert not worse, f"{vehicle} v1 {law}: not 3 % better than passive on {worse}"


@pytest.mark.parametrize("vehicle", VEHICLE_NAMES)
def test_v0_makes_the_known_outputs_worse(vehicle: str) -> None:
    """v0's weights (W = I, r = 1e-6): exactly the outputs of V0_WORSE end above passive."""
    ratios = stationary_ratios(env_id(vehicle, 0))
    for law, by_output in ratios.items():
        worse = {name for name, r in by_output.items() if r > 1.0}
        assert worse == V0_WORSE[vehicle][law], (law, by_output)
        assert all(by_output[name] > 1.05 for name in worse), by_output  # no rounding edge


@pytest.mark.parametrize("vehicle", VEHICLE_NAMES)
def test_the_constants_are_the_rule_recomputed_from_the_passive_rms(vehicle: str) -> None:
    assert passive_rms_weights(vehicle) == VEHICLE_COST_WEIGHTS[vehicle]
    exact = passive_rms_weights(vehicle, significant=None)
    weights = VEHICLE_COST_WEIGHTS[vehicle]
    for field in dataclasses.fields(CostWeights):
        value = getattr(weights, field.name)
        assert value == round_significant(getattr(exact, field.name), 2), field.name
    assert weights.force == 1.0 / 2000.0**2


@pytest.mark.parametrize("vehicle", VEHICLE_NAMES)
def test_under_the_rule_each_passive_output_costs_one(vehicle: str) -> None:
    """Unrounded, the passive vehicle's stationary cost is the number of outputs (each kind
    contributes its count); on one road the mean cost per step of a passive v1 episode is
    that too, within the rounding and the road's finite length."""
    exact = passive_rms_weights(vehicle, significant=None)
    env = gym.make(env_id(vehicle, 0), cost_weights=exact)
    u = env.unwrapped
    p = u.vehicle.n_outputs
    cost = vc.stationary_cost(u.model, None, None, u.config.amplitudes, u.config.coherent_tracks)
    assert cost == pytest.approx(p, rel=1e-12)
    v1 = gym.make(env_id(vehicle, 1))
    v1.reset(seed=5)
    zero = np.zeros(v1.action_space.shape, np.float32)
    costs = [v1.step(zero)[4]["cost"] for _ in range(v1.unwrapped.n_episode_steps)]
    assert np.mean(costs) == pytest.approx(p, rel=0.15)


@pytest.mark.parametrize("vehicle", VEHICLE_NAMES)
def test_v1_is_v0_with_the_constants_and_v0_is_unchanged(vehicle: str) -> None:
    """Step for step: v1 is v0 given the weights (same bits), and v0 is the class's defaults
    (W = I, r = 1e-6) with an unchanged registration."""
    weights = VEHICLE_COST_WEIGHTS[vehicle]
    short: dict[str, Any] = {"road_length": 10.0}
    v1 = gym.make(env_id(vehicle, 1), **short)
    given = gym.make(env_id(vehicle, 0), cost_weights=weights, **short)
    v0 = gym.make(env_id(vehicle, 0), **short)
    direct = CLASSES[vehicle](**short)
    assert gym.spec(env_id(vehicle, 0)).kwargs == {}
    assert v0.unwrapped.config.cost_weights == CostWeights() == direct.config.cost_weights
    assert v1.unwrapped.config.cost_weights == weights
    rng = np.random.default_rng(0)
    outs = [env.reset(seed=2)[0] for env in (v1, given, v0, direct)]
    for _ in range(20):
        a = rng.uniform(-1, 1, v1.action_space.shape).astype(np.float32)
        steps = [env.step(a) for env in (v1, given, v0, direct)]
        np.testing.assert_array_equal(steps[0][0], steps[1][0])
        np.testing.assert_array_equal(steps[2][0], steps[3][0])
        np.testing.assert_array_equal(steps[0][0], steps[2][0])  # the weights move no state
        assert steps[0][1] == steps[1][1] and steps[2][1] == steps[3][1]
        assert steps[0][1] != steps[2][1]
    assert all(o.shape == outs[0].shape for o in outs)


@pytest.mark.parametrize("vehicle", VEHICLE_NAMES)
def test_the_registrations_of_every_version(vehicle: str) -> None:
    """One table: v1's numpy and JAX ids registered with the same JSON-able defaults, the
    vector env taking them too; gym.make of v0 tells that v1 exists."""
    spec = VEHICLES[vehicle]
    weights = dataclasses.asdict(VEHICLE_COST_WEIGHTS[vehicle])
    v1, jax_v1 = spec.env_ids[1], spec.jax_env_ids[1]
    assert gym.spec(v1).kwargs == gym.spec(jax_v1).kwargs == {"cost_weights": weights}
    assert gym.spec(jax_v1).kwargs is not gym.spec(v1).kwargs
    assert gym.spec(v1).entry_point == gym.spec(spec.env_id).entry_point
    assert gym.spec(jax_v1).entry_point == gym.spec(spec.jax_env_id).entry_point
    assert gym_suspension.LATEST_ENV_IDS[vehicle] == v1 != gym_suspension.VEHICLE_ENV_IDS[vehicle]
    assert vehicle_of_env_id(v1) == vehicle_of_env_id(jax_v1) == vehicle
    assert gym.spec(v1).to_json()  # the defaults are plain floats
    envs = gym.make_vec(v1, num_envs=2, vectorization_mode="vector_entry_point", road_length=10.0)
    assert envs.unwrapped.config.cost_weights == VEHICLE_COST_WEIGHTS[vehicle]
    envs.close()
    with pytest.warns(DeprecationWarning, match=f"{spec.env_id} is out of date.*v1"):
        gym.make(spec.env_id, road_length=10.0)


def test_the_rule_refuses_what_it_cannot_weigh() -> None:
    with pytest.raises(TypeError, match="cost_weights.*the rule sets it"):
        passive_rms_weights("half", cost_weights={"force": 1.0})
    with pytest.raises(ValueError, match="significant must be >= 1"):
        passive_rms_weights("half", significant=0)
    with pytest.raises(TypeError, match="significant must be an integer"):
        passive_rms_weights("half", significant=2.0)
    with pytest.raises(ValueError, match="roll_acc is .*hardly excites it"):
        passive_rms_weights("full", track_coherence=1.0)
    with pytest.raises(ValueError, match="vehicle must be one of"):
        output_scales("bus")
    assert round_significant(25733.45, 2) == 26000.0 and round_significant(0.0123, 1) == 0.01


def test_the_rule_on_another_road_and_with_iso_weighting() -> None:
    """The rule follows the road (a rougher road, larger RMS, smaller weights); under
    ``cost_weighting="iso2631"`` a kind's scale is its weighted acceleration's RMS."""
    default, rough = output_scales("half"), output_scales("half", road_class="E")
    for kind in default:
        assert rough[kind] == pytest.approx(2.0 * default[kind], rel=1e-12)  # 4x the PSD
    iso = output_scales("half", cost_weighting="iso2631")
    assert iso["susp_defl"] == pytest.approx(default["susp_defl"], rel=1e-12)
    assert 0.2 * default["body_acc"] < iso["body_acc"] < default["body_acc"]
    env = gym.make("gym_suspension/HalfCar-v0", cost_weighting="iso2631")
    model, c = env.unwrapped.model, env.unwrapped.config
    rms = model.passive_rms(c.amplitudes)["outputs"]
    assert iso["body_acc"] == rms[model.vehicle.outputs.index("heave_acc_wk")]


@pytest.mark.parametrize("vehicle", VEHICLE_NAMES)
def test_q_is_symmetric_and_v0s_the_unsymmetrised_product(vehicle: str) -> None:
    """``Q`` is symmetrised as ``(Q + Q')/2``: with the unit weights of v0 the product
    ``(C'W) C`` already is symmetric, so v0's Q keeps its bits."""
    for version in (0, 1):
        model = gym.make(env_id(vehicle, version)).unwrapped.model
        v = model.vehicle
        product = (v.C.T * model.W) @ v.C
        np.testing.assert_array_equal(model.Q, model.Q.T)
        if version == 0:
            np.testing.assert_array_equal(model.Q, product)
        else:
            np.testing.assert_allclose(model.Q, product, rtol=0, atol=1e-14 * np.abs(product).max())


def test_the_evaluation_scores_v1_with_its_weights() -> None:
    """``score`` (and the evaluation CLI) take every version: HalfCar-v1's document records
    v1's weights, and its LQR beats passive on its cost."""
    assert env_id_vehicle("gym_suspension/HalfCar-v1") == "half"
    assert {*VEHICLES["full"].env_ids} <= set(SCORED_ENV_IDS)
    with pytest.raises(ValueError, match="env_id must be one of .*HalfCar-v1.*got 'HalfCarJax-v1'"):
        env_id_vehicle("HalfCarJax-v1")
    result = score(lambda obs: np.zeros(2), "gym_suspension/HalfCar-v1", {"road_length": 20.0},
                   episodes=1, baselines=("passive", "lqr"))  # fmt: skip
    weights = result.document["config"]["cost_weights"]
    assert weights == dataclasses.asdict(VEHICLE_COST_WEIGHTS["half"])
    rows = result.controllers
    assert rows["lqr"]["mean_cost"]["mean"] < rows["passive"]["mean_cost"]["mean"]
    assert rows["policy"]["mean_cost"]["mean"] == rows["passive"]["mean_cost"]["mean"]
