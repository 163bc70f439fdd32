"""``python -m baselines.evaluate`` with trained agents: the training side hands them in.

    python -m training.evaluate --model runs/x/model.zip [--model runs/y/model.zip] [...]
    python -m training.evaluate --env-id gym_suspension/HalfCar-v0 --model agent.zip

Every option of ``python -m baselines.evaluate`` applies, for every env id; each
``--model`` joins the table as ``agent:<folder>``: a ``model.zip`` written by
``train.py`` (its algorithm, observation mode and normalisation read from the run
folder), or any SB3 zip (the algorithm read from the zip or given with ``--algo``, the
observation mode ``--obs-mode``, default ``state``). The analytic side
(:mod:`baselines`) never imports the training side: :func:`baselines.evaluation.cli.main`
takes :func:`load_agent` as its agent loader.
"""

from __future__ import annotations

import json
import pickle
import sys
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.evaluation.cli import main as evaluate_main
from baselines.evaluation.common import ControllerSpec
from training.run.agents import AgentPolicy, agent_controller, algorithm_class

PROG = "python -m training.evaluate"


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Run the evaluation with :func:`load_agent` as the agent loader."""
    argv = sys.argv[1:] if argv is None else list(argv)
    return evaluate_main(argv, agent_loader=load_agent, prog=PROG)


def load_agent(path: str, algo: str | None, obs_mode: str | None) -> ControllerSpec:
    """``--model PATH`` as a controller: a train.py run's model with its run's settings,
    else any SB3 zip with ``algo`` (default: read from the zip) on ``obs_mode``."""
    model_path = Path(path) / "model.zip" if Path(path).is_dir() else Path(path)
    if not model_path.is_file():
        raise FileNotFoundError(f"no SB3 model at {model_path}")
    recorded = _run_config(model_path.parent).get("algo")
    if recorded is not None:
        if algo is not None and algo != recorded:
            raise ValueError(
                f"--algo {algo} contradicts the run's algorithm {recorded!r} "
                f"({model_path.parent / 'run_config.json'}); leave --algo out"
            )
        return agent_controller(model_path)  # the run's own obs mode and normalisation
    algo = algo or zip_algorithm(model_path)
    model = algorithm_class(algo).load(model_path, device="cpu")
    agent = AgentPolicy(
        model,
        algo=algo,
        obs_mode=obs_mode or "state",
        obs_normalizer=_normalizer(model_path.parent),
    )
    return ControllerSpec(agent.obs_mode, agent.bind, f"agent ({algo})")


def _run_config(folder: Path) -> dict[str, Any]:
    path = folder / "run_config.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def _normalizer(folder: Path) -> Any:
    """The VecNormalize statistics saved beside the model (train.py's name), or None."""
    stats = folder / "vecnormalize.pkl"
    if not stats.is_file():
        return None
    with stats.open("rb") as f:
        return pickle.load(f)


def zip_algorithm(model_path: str | Path) -> str:
    """The SB3 algorithm that saved ``model_path``, read from the zip's ``data`` (JSON).

    SB3 records the policy class, not the algorithm: SAC's and TD3's policies are their
    own; DDPG is TD3 with ``policy_delay`` 1 and no target noise clip; PPO and A2C share
    the actor-critic policy, and only PPO has ``clip_range``. A ValueError asks for
    ``--algo`` when the zip is none of these.
    """
    try:
        with zipfile.ZipFile(model_path) as archive:
            data = json.loads(archive.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError) as e:
        raise ValueError(f"{model_path} is not an SB3 model zip ({e})") from e
    module = str(data.get("policy_class", {}).get("__module__", ""))
    if module == "stable_baselines3.sac.policies":
        return "sac"
    if module == "stable_baselines3.td3.policies":
        ddpg = data.get("policy_delay") == 1 and data.get("target_noise_clip") == 0.0
        return "ddpg" if ddpg else "td3"
    if module == "stable_baselines3.common.policies":
        return "ppo" if "clip_range" in data else "a2c"
    raise ValueError(
        f"cannot tell the SB3 algorithm of {model_path} (policy module {module!r}); "
        "give it with --algo"
    )


if __name__ == "__main__":
    main()
