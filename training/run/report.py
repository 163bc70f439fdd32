"""The final comparison of a train.py run folder, and its report.

:func:`evaluate_run` scores the agent of a run folder against every analytic baseline and
the clairvoyant optimum on test roads it never saw: with the quarter car's own evaluation,
or the vehicle family's for the other vehicles and for the quarter car with a family-only
option (:func:`vehicle_of`). It writes ``report.json``, ``report.md`` (with a section on
the training) and the figures; :func:`final_evaluation_settings` reads which test roads a
run was scored on, so that ``train.py --eval-only`` can score it there again.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from baselines.evaluation.common import EVAL_SEED_BASE, ControllerSpec
from baselines.evaluation.controllers import (
    baseline_controllers,
    is_semi_active,
    limited_controllers,
    quarter_controllers,
    quarter_limited_controllers,
    semi_active_evaluation_controllers,
)
from baselines.evaluation.information import information_markdown
from baselines.evaluation.quarter import run_evaluation
from baselines.evaluation.report import (
    json_text,
    markdown_table,
    quarter_markdown_table,
    write_quarter_report,
)
from gym_suspension import ENV_ID, FAMILY_ENV_IDS, VEHICLE_ENV_IDS
from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.quarter_config import EnvConfig
from gym_suspension.vehicles.registry import vehicle_of_env_id
from training.run.agents import AgentPolicy

DEFAULT_FINAL_EPISODES = 10
REEVALUATION_DIR = "reevaluation"
"""Sub-folder of a run that receives the output of :func:`training.run.session.reevaluate_run`."""


FAMILY_ONLY_OPTIONS = frozenset(f.name for f in dataclasses.fields(VehicleConfig)) - frozenset(
    f.name for f in dataclasses.fields(EnvConfig)
)
"""Env options that only the family's code takes (actuator variants, nonlinear elements)."""


def vehicle_of(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> str | None:
    """The family vehicle a run trains and is evaluated on, None for the quarter car's own path.

    ``"half"``, ``"full"``, ``"tracked"`` for their env ids (every version);
    ``"quarter"`` for ``QuarterCar-v1`` and for ``QuarterCar-v0`` with an option of
    :data:`FAMILY_ONLY_OPTIONS` (e.g. ``actuator="semi_active"``), whose baselines and
    references come from the family's evaluation; None for ``QuarterCar-v0`` otherwise
    (its own evaluation and table).
    """
    if env_id in FAMILY_ENV_IDS:
        return vehicle_of_env_id(env_id)
    if env_id == ENV_ID and env_kwargs and FAMILY_ONLY_OPTIONS & set(env_kwargs):
        return "quarter"
    return None


def family_env_id(env_id: str) -> str:
    """The family id whose env a run on ``env_id`` trains on: ``env_id`` itself, and for
    ``QuarterCar-v0`` the family's quarter car (``QuarterCar-v1``, the same defaults), which
    its runs with a family-only option and the JAX backend train on.

    Build the training env with its registered defaults under the run's options
    (:func:`gym_suspension.vehicles.registry.resolve_env_id`), so that a later version's
    defaults (``HalfCar-v1``'s cost weights) follow the id. A ValueError lists the ids
    train.py takes for any other.
    """
    if env_id in FAMILY_ENV_IDS:
        return env_id
    if env_id == ENV_ID:
        return VEHICLE_ENV_IDS["quarter"]
    raise ValueError(f"env_id must be one of {[ENV_ID, *FAMILY_ENV_IDS]}, got {env_id!r}")


def read_run_file(path: Path) -> dict[str, Any]:
    """A JSON file of a run folder as a dict, empty when the file does not exist."""
    return json.loads(path.read_text()) if path.exists() else {}


def require_model(run_dir: Path) -> None:
    """Raise FileNotFoundError unless ``run_dir`` holds a trained model."""
    # model.npz: the exported policy of a --backend jax run.
    if not (run_dir / "model.zip").exists() and not (run_dir / "model.npz").exists():
        raise FileNotFoundError(f"{run_dir} holds no model.zip (not a train.py run folder?)")


def evaluate_run(
    run_dir: Path,
    *,
    episodes: int = DEFAULT_FINAL_EPISODES,
    seed_base: int = EVAL_SEED_BASE,
    out_dir: Path | None = None,
    progress: bool = True,
    training: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Agent of ``run_dir`` vs every baseline and the optimum on unseen roads; writes files.

    Parameters
    ----------
    run_dir
        A train.py run folder (``model.zip``, ``run_config.json``).
    episodes, seed_base
        The test roads: seeds ``seed_base`` .. ``seed_base + episodes - 1``.
    out_dir
        Receives ``report.json``, ``report.md``, ``learning_curve.png`` and
        ``time_history.png`` (replacing earlier ones there); default
        ``run_dir / "reevaluation"``, so the run's own report is only rewritten when
        asked for explicitly.
    progress
        Show a progress bar.
    training
        The report's ``training`` section; default the one of ``run_dir/report.json``.

    Returns
    -------
    dict
        The report document (as in ``report.json``).
    """
    run_dir = Path(run_dir)
    out = run_dir / REEVALUATION_DIR if out_dir is None else Path(out_dir)
    require_model(run_dir)
    agent = AgentPolicy.load(run_dir)
    agent_spec = ControllerSpec(
        agent.obs_mode, lambda env: agent.bind(env), f"agent ({agent.algo}, {agent.obs_mode})"
    )
    config = read_run_file(run_dir / "run_config.json")
    env_id = config.get("env_id", ENV_ID)
    if config.get("residual") is not None:  # train.py --residual: the agent plus its law
        from training.run.residual import check_residual, residual_spec

        law = check_residual(config["residual"], env_id, agent.env_kwargs, agent.obs_mode)
        agent_spec = residual_spec(agent_spec, law, config["residual"])
    if vehicle_of(env_id, agent.env_kwargs) is not None:
        return _evaluate_vehicle_run(
            run_dir, env_id, agent, agent_spec, episodes, seed_base, out, training
        )
    return _evaluate_quarter_run(
        run_dir, agent, agent_spec, episodes, seed_base, out, progress, training
    )


def _evaluate_quarter_run(
    run_dir: Path,
    agent: AgentPolicy,
    agent_spec: ControllerSpec,
    episodes: int,
    seed_base: int,
    out: Path,
    progress: bool,
    training: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """:func:`evaluate_run` for the quarter car: its baselines, the optimum and the agent."""
    controllers = dict(quarter_controllers())
    controllers["agent"] = agent_spec
    document = run_evaluation(
        controllers,
        agent.env_kwargs,
        episodes=episodes,
        seed_base=seed_base,
        progress=progress,
        keep_trajectories=True,
        limited=quarter_limited_controllers(),  # MPC and J/J*_c join when max_force binds
    )
    trajectories = document.pop("_trajectories")
    document["per_road"] = per_road_costs(trajectories, document["config"]["road_seeds"])
    _attach_training(document, run_dir, training)
    write_run_report(document, out)
    from training.run import figures as training_figures

    training_figures.learning_curve(document, out / "learning_curve.png")
    training_figures.time_history(document, trajectories, out / "time_history.png")
    print(quarter_markdown_table(document))
    _print_standing(document)
    return document


def _evaluate_vehicle_run(
    run_dir: Path,
    env_id: str,
    agent: AgentPolicy,
    agent_spec: ControllerSpec,
    episodes: int,
    seed_base: int,
    out: Path,
    training: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """:func:`evaluate_run` for the vehicle family: every vehicle baseline and the agent."""
    from baselines.evaluation import vehicles

    controllers = {**baseline_controllers(), "agent": agent_spec}
    limited = limited_controllers()  # MPC, J*_c replay: when max_force binds
    if is_semi_active(agent.env_kwargs):  # its laws and both references
        controllers = {**semi_active_evaluation_controllers(), "agent": agent_spec}
        limited = {}  # MPC commands forces, not dampings
    document = vehicles.run_evaluation(
        env_id, controllers, agent.env_kwargs, episodes=episodes, seed_base=seed_base,
        progress=False, limited=limited,
    )  # fmt: skip
    document.pop("_policies", None)
    _attach_training(document, run_dir, training)
    write_run_report(document, out)
    from training.run import figures as training_figures

    training_figures.learning_curve(document, out / "learning_curve.png")
    print(markdown_table(document))
    _print_standing(document)
    return document


def per_road_costs(trajectories: Mapping[str, Any], road_seeds: list[int]) -> dict[str, Any]:
    """Every controller's mean cost J and J/J* on each test road (the report's ``per_road``).

    ``trajectories[name]`` holds one rollout per seed of ``road_seeds``, in that order.
    """
    controllers = {}
    for name, runs in trajectories.items():
        costs = [float(np.mean(t.cost)) for t in runs]
        controllers[name] = {
            "mean_cost": costs,
            "optimality_ratio": [c / t.optimal_mean_cost for c, t in zip(costs, runs, strict=True)],
        }
    return {"road_seeds": [int(s) for s in road_seeds], "controllers": controllers}


def _attach_training(
    document: dict[str, Any], run_dir: Path, training: Mapping[str, Any] | None
) -> None:
    """The report's training section (default: the run's report.json) and learning curve."""
    if training is None:
        training = read_run_file(run_dir / "report.json").get("training", {})
    document["training"] = dict(training)
    curve_path = run_dir / "learning_curve.json"
    document["learning_curve"] = json.loads(curve_path.read_text()) if curve_path.exists() else []


def final_evaluation_settings(run_dir: Path) -> dict[str, Any]:
    """Test roads of a run's final comparison: ``{"episodes", "seed_base", "source"}``.

    From ``run_config.json``; runs from before it recorded them fall back to the road
    seeds of ``report.json``, then to the default 10 roads.
    """
    run_dir = Path(run_dir)
    recorded = read_run_file(run_dir / "run_config.json").get("final_evaluation")
    if recorded:
        seeds, source = recorded["road_seeds"], "run_config.json"
    else:
        seeds = read_run_file(run_dir / "report.json").get("config", {}).get("road_seeds")
        source = "report.json"
    if not seeds:
        seeds = list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + DEFAULT_FINAL_EPISODES))
        source = "the default (the run records none)"
    seeds = [int(s) for s in seeds]
    if seeds != list(range(seeds[0], seeds[0] + len(seeds))):
        raise ValueError(
            f"{run_dir / source} lists road seeds {seeds}; the evaluation takes consecutive seeds"
        )
    return {"episodes": len(seeds), "seed_base": seeds[0], "source": source}


def write_run_report(document: Mapping[str, Any], out_dir: Path) -> None:
    """report.json / report.md, the Markdown with a section on the training."""
    env_id = document.get("config", {}).get("env_id", ENV_ID)
    if "vehicle" not in document.get("config", {}):  # the quarter car's own evaluation
        write_quarter_report(document, out_dir, stem="report")
    else:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        public = {k: v for k, v in document.items() if not k.startswith("_")}
        (out / "report.json").write_text(json_text(public, default=str))
        title = f"# {env_id}: the agent against every analytic baseline\n\n"
        notes = information_markdown(document)
        (out / "report.md").write_text(
            title + markdown_table(document) + ("\n\n" + notes if notes else "")
        )
    with (Path(out_dir) / "report.md").open("a") as f:
        f.write(training_markdown(document.get("training", {})))


def training_markdown(training: Mapping[str, Any]) -> str:
    """The "Training" section of report.md: budget, updates, which model, warnings."""
    if not training:
        return ""
    lines = [
        "\n## Training\n",
        f"- {training.get('algo', '?')} on `{training.get('obs_mode', '?')}`, "
        f"{training.get('n_envs', '?')} cars, seed {training.get('seed', '?')}",
    ]
    trained = training.get("total_timesteps_trained", training.get("timesteps"))
    budget = f"- timesteps: {training.get('total_timesteps_requested', '?')} requested, "
    budget += f"{trained} trained"
    if "timesteps_note" in training:
        budget += f" ({training['timesteps_note']})"
    lines.append(budget)
    if training.get("residual") is not None:
        lines.append(
            f"- residual on `{training['residual']}`: the agent's action is added to the "
            "law's before the actuator limit; the `agent` row scores both together"
        )
    jax = training.get("backend") == "jax"
    if jax:
        lines.append(
            f"- backend: jax ({training.get('library')}), {training.get('seeds_in_call')} "
            f"seed(s) in one call: {training.get('train_time_s', 0):.1f} s of training, "
            f"{training.get('compile_time_s', 0):.1f} s of compiling"
        )
    if "n_updates" in training:
        kind = "PPO epochs" if jax else "SB3 updates (train/n_updates)"
        lines.append(f"- {kind}: {training['n_updates']}")
    if "model" in training:
        where = ""
        if "model_timesteps" in training:
            where = (
                f" (at {training['model_timesteps']} steps, {training['model_n_updates']} updates)"
            )
        lines.append(f"- {'model.npz' if jax else 'model.zip'}: {training['model']}{where}")
    lines += [f"- **warning:** {w}" for w in training.get("warnings", [])]
    return "\n".join(lines) + "\n"


def _print_standing(document: Mapping[str, Any]) -> None:
    c = document["controllers"]
    agent = c["agent"]["mean_cost"]["mean"]
    lines = [f"\nagent mean cost {agent:.4f}, J/J* {c['agent']['optimality_ratio']['mean']:.3f}"]
    if "information_ratio" in c["agent"]:  # over J°: the best law of the agent's observations
        lines[0] += f", J/J° {c['agent']['information_ratio']['mean']:.3f}"
    for name in ("lqr", "state_lqg", "preview_lq", "optimal_alpha0", "sensor_lqg", "passive"):
        if name in c:
            lines.append(f"  vs {name}: cost ratio {agent / c[name]['mean_cost']['mean']:.3f}")
    for name in ("clipped_lqr", "skyhook_continuous", "active_lqr", "semi_active_best"):
        if name in c:  # semi-active dampers: the laws and both references
            lines.append(f"  vs {name}: cost ratio {agent / c[name]['mean_cost']['mean']:.3f}")
    print("\n".join(lines))
