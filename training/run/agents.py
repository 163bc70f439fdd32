"""Trained Stable-Baselines3 agents as policies for the evaluation loop.

A training run folder (written by ``train.py``) holds ``model.zip``, ``run_config.json``
(algorithm, obs mode, env options) and, when the run normalised observations or rewards,
the VecNormalize statistics ``vecnormalize.pkl``. :class:`AgentPolicy` loads them and
applies the same observation normalisation the agent was trained with, so ``predict``
takes raw env observations like every baseline.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.evaluation.common import ControllerSpec

ALGORITHMS = ("ppo", "sac", "td3", "a2c", "ddpg")
"""SB3 algorithms whose saved models load here. train.py trains only those with a preset
(:data:`training.run.presets.TRAINABLE_ALGORITHMS`)."""


def _sb3() -> Any:
    try:
        import stable_baselines3
    except ImportError as e:
        raise ImportError(
            'trained agents need stable-baselines3: pip install "gym-suspension[train]"'
        ) from e
    return stable_baselines3


def algorithm_class(name: str) -> Any:
    """The SB3 class of an algorithm name (case-insensitive)."""
    key = str(name).lower()
    if key not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {name!r}")
    return getattr(_sb3(), key.upper())


class AgentPolicy:
    """An SB3 model with its observation normalisation, behind the baselines' ``predict``."""

    def __init__(
        self,
        model: Any,
        *,
        algo: str,
        obs_mode: str,
        obs_normalizer: Any = None,
        env_kwargs: dict[str, Any] | None = None,
    ) -> None:
        self.model = model
        self.algo = algo
        self.obs_mode = obs_mode
        self.obs_normalizer = obs_normalizer
        self.env_kwargs = dict(env_kwargs or {})

    @classmethod
    def load(cls, path: str | Path, *, obs_mode: str | None = None) -> AgentPolicy:
        """Load ``model.zip`` (or a run folder containing it) and its run's statistics."""
        path = Path(path)
        run_dir = path if path.is_dir() else path.parent
        model_path = path / "model.zip" if path.is_dir() else path
        if not model_path.exists() and not (run_dir / "model.npz").exists():
            raise FileNotFoundError(f"no SB3 model at {model_path}")
        config_path = run_dir / "run_config.json"
        run_config: dict[str, Any] = {}
        if config_path.exists():
            run_config = json.loads(config_path.read_text())
        algo = run_config.get("algo")
        if algo is None:
            raise ValueError(
                f"{config_path} is missing (or has no 'algo'); cannot tell which SB3 "
                "algorithm saved this model"
            )
        mode = obs_mode or run_config.get("obs_mode", "state")
        if run_config.get("backend") == "jax":  # train.py --backend jax: an exported policy
            from training.run.numpy_policy import MODEL_FILE, NumpyPolicy

            path = run_dir / MODEL_FILE if path.is_dir() else path
            return cls(
                NumpyPolicy.load(path), algo=algo, obs_mode=mode,
                env_kwargs=run_config.get("env_kwargs"),
            )  # fmt: skip
        model = algorithm_class(algo).load(model_path, device="cpu")
        normalizer = None
        stats = run_dir / "vecnormalize.pkl"
        if stats.exists():
            with stats.open("rb") as f:
                normalizer = pickle.load(f)
        return cls(
            model,
            algo=algo,
            obs_mode=mode,
            obs_normalizer=normalizer,
            env_kwargs=run_config.get("env_kwargs"),
        )

    def bind(self, env: Any) -> AgentPolicy:
        """Check that ``env`` serves this agent (obs mode and shape); returns self."""
        space = env.observation_space
        expected = self.model.observation_space.shape
        if env.unwrapped.config.obs_mode != self.obs_mode or space.shape != expected:
            raise ValueError(
                f"the agent was trained on obs_mode={self.obs_mode!r} with observations of "
                f"shape {expected}; this env has obs_mode={env.unwrapped.config.obs_mode!r} "
                f"and shape {space.shape}"
            )
        return self

    def normalize(self, obs: npt.NDArray[Any]) -> npt.NDArray[np.float32]:
        norm = self.obs_normalizer
        if norm is None or not getattr(norm, "norm_obs", False):
            return np.asarray(obs, dtype=np.float32)
        rms = norm.obs_rms
        scaled = (np.asarray(obs, dtype=np.float64) - rms.mean) / np.sqrt(rms.var + norm.epsilon)
        return np.clip(scaled, -norm.clip_obs, norm.clip_obs).astype(np.float32)

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: npt.ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[npt.NDArray[np.float32], Any]:
        obs = self.normalize(np.asarray(observation))
        action, state = self.model.predict(
            obs, state=state, episode_start=episode_start, deterministic=deterministic
        )
        return np.asarray(action, dtype=np.float32), state


def agent_controller(model_path: str | Path, obs_mode: str | None = None) -> ControllerSpec:
    """A trained SB3 agent (``model.zip``, with its run's normalisation if saved), as the
    analytic evaluation's :class:`~baselines.evaluation.common.ControllerSpec`."""
    agent = AgentPolicy.load(model_path, obs_mode=obs_mode)
    return ControllerSpec(agent.obs_mode, lambda env: agent.bind(env), f"agent ({agent.algo})")
