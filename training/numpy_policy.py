"""A policy trained by the JAX backend, as numpy: SB3's ``predict`` without JAX or rejax.

The JAX backend (:mod:`training.jax_backend`) writes its networks' weights to
``model.npz``; :class:`NumpyPolicy` reads them and evaluates the deterministic mean action,
so the exact numpy evaluation and ``--eval-only`` score JAX runs like SB3 runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

MODEL_FILE = "model.npz"
"""The file of a JAX run's policy (beside ``best_model.npz`` and ``final_model.npz``)."""


class NumpyPolicy:
    """An exported JAX policy with SB3's ``predict``: the deterministic mean action in numpy.

    ``weights`` is :func:`flatten` of a snapshot (``params/params/features/Dense_i``,
    ``params/params/action_mean``, optional ``obs_mean``/``obs_var``): the forward pass is
    rejax's, written out so that evaluating needs neither JAX nor rejax.
    """

    def __init__(
        self,
        weights: dict[str, npt.NDArray[Any]],
        activation: str = "tanh",
        observation_space: Any = None,
    ) -> None:
        self.weights = {k: np.asarray(v) for k, v in weights.items()}
        self.activation = activation
        base = "params/params/features/"
        if observation_space is None:  # what AgentPolicy.bind checks: the input's shape
            import gymnasium

            n_obs = self.weights[f"{base}Dense_0/kernel"].shape[0]
            observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        self.observation_space = observation_space
        n = len({k.split("/")[3] for k in self.weights if k.startswith(base)})
        self.layers = [
            (self.weights[f"{base}Dense_{i}/kernel"], self.weights[f"{base}Dense_{i}/bias"])
            for i in range(n)
        ]
        head = "params/params/action_mean/"
        self.head = (self.weights[f"{head}kernel"], self.weights[f"{head}bias"])

    def mean_action(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        x = np.asarray(obs, dtype=np.float32).reshape(-1, self.observation_space.shape[0])
        if "obs_mean" in self.weights:  # rejax's observation normalisation (no clipping)
            x = (x - self.weights["obs_mean"]) / np.sqrt(self.weights["obs_var"] + 1e-8)
        act = np.tanh if self.activation == "tanh" else (lambda v: np.maximum(v, 0.0))
        for kernel, bias in self.layers:
            x = act(x @ kernel + bias)
        return np.clip(x @ self.head[0] + self.head[1], -1.0, 1.0).astype(np.float32)

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: npt.ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[npt.NDArray[np.float32], Any]:
        """SB3's signature; always the mean action (the policy as it is evaluated)."""
        obs = np.asarray(observation, dtype=np.float32)
        action = self.mean_action(obs)
        return (action[0] if obs.ndim == 1 else action), state

    def save(self, path: Path) -> None:
        np.savez(path, activation=np.array(self.activation), **self.weights)

    @classmethod
    def load(cls, path: Path) -> NumpyPolicy:
        with np.load(path) as data:
            weights = {k: data[k] for k in data.files if k != "activation"}
            activation = str(data["activation"])
        return cls(weights, activation)
