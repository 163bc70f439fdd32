"""A policy trained by the JAX backend, as numpy: SB3's ``predict`` without JAX or rejax.

The JAX backend (:mod:`training.run.jax_backend`) writes its networks' weights to
``model.npz``; :class:`NumpyPolicy` reads them and evaluates the deterministic action,
so the exact numpy evaluation and ``--eval-only`` score JAX runs like SB3 runs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

MODEL_FILE = "model.npz"
"""The file of a JAX run's policy (beside ``best_model.npz`` and ``final_model.npz``)."""


HEADS = ("clip", "tanh")
"""The last layer to the action: PPO's Gaussian mean clipped to [-1, 1] (SB3's deterministic
action), or SAC's squashed mean and TD3's output, ``tanh`` (the action range is [-1, 1])."""


class NumpyPolicy:
    """An exported JAX policy with SB3's ``predict``: the deterministic action in numpy.

    ``weights`` is :func:`flatten` of a snapshot: PPO's and SAC's ``params/params/features/
    Dense_i`` with the head ``params/params/action_mean``, or TD3's ``params/params/Dense_i``
    whose last layer is the head; optional ``obs_mean``/``obs_var``. The forward pass is
    rejax's, written out so that evaluating needs neither JAX nor rejax.
    """

    def __init__(
        self,
        weights: dict[str, npt.NDArray[Any]],
        activation: str = "tanh",
        observation_space: Any = None,
        head: str = "clip",
    ) -> None:
        if head not in HEADS:
            raise ValueError(f"head must be one of {HEADS}, got {head!r}")
        self.weights = {k: np.asarray(v) for k, v in weights.items()}
        self.activation, self.head_kind = activation, head
        dense = _dense_layers(self.weights)
        self.layers, self.head = dense[:-1], dense[-1]
        if observation_space is None:  # what AgentPolicy.bind checks: the input's shape
            import gymnasium

            n_obs = dense[0][0].shape[0]
            observation_space = gymnasium.spaces.Box(-np.inf, np.inf, (n_obs,), np.float32)
        self.observation_space = observation_space

    def mean_action(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        x = np.asarray(obs, dtype=np.float32).reshape(-1, self.observation_space.shape[0])
        if "obs_mean" in self.weights:  # rejax's observation normalisation (no clipping)
            x = (x - self.weights["obs_mean"]) / np.sqrt(self.weights["obs_var"] + 1e-8)
        act = np.tanh if self.activation == "tanh" else (lambda v: np.maximum(v, 0.0))
        for kernel, bias in self.layers:
            x = act(x @ kernel + bias)
        out = x @ self.head[0] + self.head[1]
        out = np.clip(out, -1.0, 1.0) if self.head_kind == "clip" else np.tanh(out)
        return out.astype(np.float32)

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
        np.savez(path, activation=np.array(self.activation), head=np.array(self.head_kind),
                 **self.weights)  # fmt: skip

    @classmethod
    def load(cls, path: Path) -> NumpyPolicy:
        with np.load(path) as data:
            weights = {k: data[k] for k in data.files if k not in ("activation", "head")}
            activation = str(data["activation"])
            head = str(data["head"]) if "head" in data.files else "clip"  # older PPO files
        return cls(weights, activation, head=head)


def _dense_layers(weights: dict[str, npt.NDArray[Any]]) -> list[tuple[Any, Any]]:
    """(kernel, bias) of every Dense layer in order, the head last."""
    features = "params/params/features/"
    if any(k.startswith(features) for k in weights):
        prefixes = [features, "params/params/action_mean"]
    else:  # TD3's DeterministicPolicy: Dense_0 ... Dense_L, the last the head
        prefixes = ["params/params/"]
    layers = []
    for prefix in prefixes:
        if prefix.endswith("/"):
            count = len({k[len(prefix):].split("/")[0] for k in weights
                         if k.startswith(prefix + "Dense_")})  # fmt: skip
            layers += [(weights[f"{prefix}Dense_{i}/kernel"], weights[f"{prefix}Dense_{i}/bias"])
                       for i in range(count)]  # fmt: skip
        else:
            layers.append((weights[f"{prefix}/kernel"], weights[f"{prefix}/bias"]))
    return layers
