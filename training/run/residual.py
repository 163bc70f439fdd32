"""Residual policies (``train.py --residual LAW``): the agent's action added to a law's.

The env applies ``clip(a_law + a_agent, -1, 1)`` in its normalised action units (force
over ``max_force``): the law's unclipped force and the agent's residual are summed, and the
sum is clipped once, at the env's action bound. The law sees the observation the agent
sees (before any observation normalisation), restarts with every episode (its filter, if
it has one) and is built from the run's env (same observation mode, same configuration).

Two places use it: :func:`residual_vec_env` wraps the training VecEnv, so the agent learns
the residual on top of the law; :class:`ResidualPolicy` is the combined policy that
validation and the final comparison score. Both go through :func:`combined_action`, so
a zero residual applies exactly the law's action.

Why here and not in ``gym_suspension.envs``: the law comes from the baselines' registry,
and the package's envs import no baseline.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from baselines.evaluation.common import ControllerSpec
from baselines.evaluation.controllers import default_controllers

FloatArray = npt.NDArray[np.float64]


NOT_LAWS = ("clairvoyant", "semi_active_best", "active_lqr")
"""Controllers of the evaluations that ``--residual`` refuses: the clairvoyant oracles (they
read the episode's whole road) and the semi-active task's active reference (an ideal
actuator, run on another env)."""


def residual_laws(env_id: str, env_kwargs: Mapping[str, Any] | None) -> dict[str, ControllerSpec]:
    """The laws ``--residual`` takes on ``env_id`` with ``env_kwargs``: the evaluation's
    baselines but :data:`NOT_LAWS`, each with its observation mode (on semi-active dampers
    their laws, whose actions are damper commands)."""
    baselines, _ = default_controllers(env_id, env_kwargs)
    return {name: spec for name, spec in baselines.items() if name not in NOT_LAWS}


def check_residual(
    name: str,
    env_id: str,
    env_kwargs: Mapping[str, Any] | None,
    obs_mode: str,
    option: str = "--residual",
) -> ControllerSpec:
    """The spec of the law ``--residual name`` (or ``option``: ``--bc-from``); a ValueError
    for an unknown name (listing the laws) or a law whose observation mode is not the run's
    (listing those that fit)."""
    laws = residual_laws(env_id, env_kwargs)
    if name not in laws:
        raise ValueError(f"{option} must be one of {sorted(laws)} on {env_id}, got {name!r}")
    spec = laws[name]
    if spec.obs_mode != obs_mode:
        fit = sorted(n for n, s in laws.items() if s.obs_mode == obs_mode)
        raise ValueError(
            f"{option} {name!r} observes obs_mode={spec.obs_mode!r} (obs modes "
            f"[{spec.obs_mode!r}]) but the run's --obs-mode is {obs_mode!r}; the laws for "
            f"{obs_mode!r} are {fit}"
        )
    return spec


def law_action(law: Any, obs: npt.ArrayLike, episode_start: npt.ArrayLike) -> FloatArray:
    """The law's action for ``obs``, unclipped when the law can say so (its force over
    ``max_force``), else its ``predict``'s."""
    if hasattr(law, "unclipped_action"):
        return np.asarray(law.unclipped_action(obs, episode_start), dtype=np.float64)
    action, _ = law.predict(obs, episode_start=episode_start, deterministic=True)
    return np.asarray(action, dtype=np.float64)


def combined_action(law: Any, law_part: FloatArray, agent_part: npt.ArrayLike) -> Any:
    """``clip(law_part + agent_part, -1, 1)`` as float32, the action the env applies; a
    filter law is told the force this applies (it assumed its own command)."""
    action = np.clip(law_part + np.asarray(agent_part, dtype=np.float64), -1.0, 1.0)
    action = action.astype(np.float32)
    if hasattr(law, "applied"):
        law.applied(action.astype(np.float64) * np.asarray(law.config.max_forces, dtype=float))
    return action


class ResidualPolicy:
    """The combined policy: the law's action plus the agent's, clipped once.

    ``predict`` has the baselines' signature; both parts see the same raw observation (the
    agent normalises its own).
    """

    def __init__(self, law: Any, agent: Any, name: str) -> None:
        self.law, self.agent, self.name = law, agent, name

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: npt.ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        law_part = law_action(self.law, observation, episode_start)
        agent_part, state = self.agent.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )
        return combined_action(self.law, law_part, agent_part), state


def residual_spec(
    agent_spec: ControllerSpec, law_spec: ControllerSpec, name: str
) -> ControllerSpec:
    """``agent_spec`` with the law ``name`` added: the same env builds both."""
    return ControllerSpec(
        agent_spec.obs_mode,
        lambda env: ResidualPolicy(law_spec.build(env), agent_spec.build(env), name),
        f"{agent_spec.label} + {name} (residual)",
    )


def residual_vec_env(venv: Any, law_spec: ControllerSpec, name: str) -> Any:
    """``venv`` (an SB3 VecEnv of raw observations) whose actions are residuals on the law
    ``name``, built from ``venv``'s env configuration."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class ResidualVecEnv(VecEnvWrapper):
        """Adds the law's action to each action before the env steps (one law, batched)."""

        def __init__(self) -> None:
            super().__init__(venv)
            self.law = law_spec.build(venv.get_attr("config")[0])
            self.residual = name
            self._obs: Any = None
            self._starts = np.ones(venv.num_envs, dtype=bool)

        def reset(self) -> Any:
            self._obs = self.venv.reset()
            self._starts = np.ones(self.num_envs, dtype=bool)
            return self._obs

        def step_async(self, actions: Any) -> None:
            law_part = law_action(self.law, self._obs, self._starts)
            self.venv.step_async(combined_action(self.law, law_part, actions))

        def step_wait(self) -> Any:
            obs, rewards, dones, infos = self.venv.step_wait()
            # SB3 VecEnvs reset finished envs: obs is then a new episode's first.
            self._obs, self._starts = obs, np.asarray(dones, dtype=bool)
            return obs, rewards, dones, infos

    return ResidualVecEnv()


__all__ = [
    "NOT_LAWS",
    "ResidualPolicy",
    "check_residual",
    "combined_action",
    "law_action",
    "residual_laws",
    "residual_spec",
    "residual_vec_env",
]
