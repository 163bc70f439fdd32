"""SB3's ``predict`` over a force law: the one piece every analytic policy shares.

A subclass sets ``config`` (with ``obs_mode``), ``_obs_dim`` (the observation length) and
``_max_forces`` (m,) (N at action 1), and implements :meth:`ForcePolicy.force`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class ForcePolicy:
    """Decodes single or batched observations, clips forces to actions, counts steps."""

    config: Any
    _obs_dim: int
    _max_forces: FloatArray
    _steps: npt.NDArray[np.int64]

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: npt.ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[npt.NDArray[np.float32], None]:
        """Actions (m,) for one observation (D,), or (B, m) for a batch (B, D).

        Time-varying laws count steps since ``episode_start``; pass it (as SB3's
        ``evaluate_policy`` does) or call :meth:`reset` at each episode start.
        """
        force, single = self._forces(observation, episode_start)
        action = np.clip(force / self._max_forces, -1.0, 1.0).astype(np.float32)
        return (action[0] if single else action), None

    def unclipped_action(
        self, observation: npt.ArrayLike, episode_start: npt.ArrayLike | None = None
    ) -> FloatArray:
        """The law's force over ``max_force`` (m,) or (B, m), not clipped to [-1, 1].

        One step of the law as :meth:`predict` takes it; for a residual agent, whose action
        is added to this one before the env clips the sum. A filter law then needs the
        force the env applied (:meth:`baselines.kalman.SensorFilterState.applied`).
        """
        force, single = self._forces(observation, episode_start)
        action = force / self._max_forces
        return action[0] if single else action

    def _forces(
        self, observation: npt.ArrayLike, episode_start: npt.ArrayLike | None
    ) -> tuple[FloatArray, bool]:
        """Forces (B, m) of one step for single or batched observations, and whether the
        observation was single; restarts the episodes of ``episode_start``."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if batch.ndim != 2 or batch.shape[1] != self._obs_dim:
            raise ValueError(
                f"{type(self).__name__} expects observations of shape ({self._obs_dim},) or "
                f"(B, {self._obs_dim}) for obs_mode={self.config.obs_mode!r}, got {obs.shape}"
            )
        n, m = batch.shape[0], self._max_forces.size
        if self._steps.shape[0] != n:
            self._steps = np.zeros(n, dtype=np.int64)
        if episode_start is not None:
            start = np.broadcast_to(np.asarray(episode_start, dtype=bool).reshape(-1), (n,))
            self._steps[start] = 0
            if start.any():
                self._on_episode_start(np.flatnonzero(start))
        force = np.asarray(self.force(batch, self._steps.copy()), dtype=float).reshape(n, m)
        self._steps += 1
        return force, single

    def reset(self) -> None:
        """Start a new episode (for callers that do not pass ``episode_start``)."""
        self._steps[:] = 0
        self._on_episode_start(np.arange(self._steps.shape[0]))

    def _on_episode_start(self, index: npt.NDArray[np.int64]) -> None:
        """Hook for policies that prepare something per episode."""

    def force(self, obs: FloatArray, steps: npt.NDArray[np.int64]) -> FloatArray:
        """Actuator forces (B, m) in N for observations (B, D)."""
        raise NotImplementedError
