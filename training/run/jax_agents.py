"""SB3's PPO networks and optimiser for rejax (imported only by the JAX backend).

rejax's PPO builds its networks in ``create_agent`` and its optimisers in a registered
init; :class:`SB3PPO` overrides just those two, so rejax's collection, GAE and updates run
unchanged with SB3's initialisation (which the presets need: with rejax's default
initialisation PPO did not learn on the quarter car) and SB3's Adam epsilon.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import linen as nn
from flax import struct
from flax.linen.initializers import constant, orthogonal, zeros_init
from flax.training.train_state import TrainState
from rejax.algos.algorithm import register_init
from rejax.algos.ppo import PPO
from rejax.networks import GaussianPolicy

from training.run.jax_shuffle import permutation

ACTIVATIONS = {"tanh": nn.tanh, "relu": nn.relu}


class OrthoMLP(nn.Module):
    """SB3's MlpExtractor branch: Dense layers, orthogonal gain ``hidden_gain``, zero bias."""

    hidden_layer_sizes: Sequence[int]
    activation: Callable[[jax.Array], jax.Array]
    hidden_gain: float = float(np.sqrt(2.0))

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        x = x.reshape((x.shape[0], -1))
        for size in self.hidden_layer_sizes:
            x = nn.Dense(size, kernel_init=orthogonal(self.hidden_gain), bias_init=zeros_init())(x)
            x = self.activation(x)
        return x


class SB3GaussianPolicy(GaussianPolicy):
    """rejax's Gaussian policy (its methods) with SB3's layers, head gain and log std."""

    log_std_init: float = 0.0
    ortho_init: bool = True

    def setup(self) -> None:
        hidden, head = (np.sqrt(2.0), 0.01) if self.ortho_init else (1.0, 1.0)
        self.features = OrthoMLP(self.hidden_layer_sizes, self.activation, float(hidden))
        self.action_mean = nn.Dense(
            self.action_dim, kernel_init=orthogonal(head), bias_init=zeros_init()
        )
        self.action_log_std = self.param(
            "action_log_std", constant(self.log_std_init), (self.action_dim,)
        )

    def mean(self, obs: jax.Array) -> jax.Array:
        """The deterministic action: the mean, clipped to the action range as SB3 does."""
        low, high = self.action_range
        return jnp.clip(self.action_mean(self.features(obs)), low, high)


class SB3Critic(nn.Module):
    """SB3's value network: its own MLP and a head of orthogonal gain 1."""

    hidden_layer_sizes: Sequence[int]
    activation: Callable[[jax.Array], jax.Array]
    ortho_init: bool = True

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        hidden = np.sqrt(2.0) if self.ortho_init else 1.0
        x = OrthoMLP(self.hidden_layer_sizes, self.activation, float(hidden))(obs)
        return nn.Dense(1, kernel_init=orthogonal(1.0), bias_init=zeros_init())(x).squeeze(1)


class SB3PPO(PPO):
    """rejax PPO with :class:`SB3GaussianPolicy`, :class:`SB3Critic` and Adam(eps=1e-5)."""

    adam_eps: float = struct.field(pytree_node=False, default=1e-5)
    clip_value: bool = struct.field(pytree_node=False, default=False)

    @classmethod
    def create_agent(cls, config: dict[str, Any], env: Any, env_params: Any) -> dict[str, Any]:
        kwargs = config.pop("agent_kwargs", {})
        layers = tuple(kwargs.get("hidden_layer_sizes", (64, 64)))
        activation = ACTIVATIONS[kwargs.get("activation", "tanh")]
        ortho = bool(kwargs.get("ortho_init", True))
        space = env.action_space(env_params)
        actor = SB3GaussianPolicy(
            int(np.prod(space.shape)), (space.low, space.high), layers, activation,
            log_std_init=float(kwargs.get("log_std_init", 0.0)), ortho_init=ortho,
        )  # fmt: skip
        return {"actor": actor, "critic": SB3Critic(layers, activation, ortho)}

    def update_critic(self, ts: Any, batch: Any) -> Any:
        """SB3's value loss (``clip_range_vf=None``): no clipping of the value update."""
        if self.clip_value:  # rejax's: the update clipped to clip_eps
            return super().update_critic(ts, batch)

        def loss(params: Any) -> jax.Array:
            value = self.critic.apply(params, batch.trajectories.obs)
            return self.vf_coef * jnp.square(value - batch.targets).mean()

        grads = jax.grad(loss)(ts.critic_ts.params)
        return ts.replace(critic_ts=ts.critic_ts.apply_gradients(grads=grads))

    def shuffle_and_split(self, data: Any, rng: jax.Array) -> Any:
        """rejax's minibatches (the same permutation of the rollout, cut into equal parts)
        with :func:`training.run.jax_shuffle.permutation`, a faster sort of the same numbers."""
        order = permutation(rng, self.iteration_size)

        def split(x: jax.Array) -> jax.Array:
            x = x.reshape((self.iteration_size, *x.shape[2:]))[order]
            return x.reshape(self.num_minibatches, -1, *x.shape[1:])

        return jax.tree.map(split, data)

    @register_init
    def initialize_network_params(self, rng: jax.Array) -> dict[str, Any]:
        rng, rng_actor, rng_critic = jax.random.split(rng, 3)
        obs = jnp.empty([1, *self.env.observation_space(self.env_params).shape])
        tx = optax.chain(
            optax.clip_by_global_norm(self.max_grad_norm),
            optax.adam(learning_rate=self.learning_rate, eps=self.adam_eps),
        )
        actor = self.actor.init(rng_actor, obs, rng_actor)
        critic = self.critic.init(rng_critic, obs)
        return {
            "actor_ts": TrainState.create(apply_fn=(), params=actor, tx=tx),
            "critic_ts": TrainState.create(apply_fn=(), params=critic, tx=tx),
        }


class BootstrapTruncation:
    """The env with ``done`` only on termination: the road's end is a time limit, and SB3
    bootstraps there (``gamma * V(last obs)``). rejax cannot (gymnax's auto-reset drops the
    last observation), so GAE runs on into the next road: its first value stands in for
    the last one's, close for a stationary road (a 2000-step road ends in every rollout)."""

    def __init__(self, env: Any) -> None:
        self.env = env

    def __getattr__(self, name: str) -> Any:
        if name == "env":  # not set yet (copy.deepcopy builds the object bare)
            raise AttributeError(name)
        return getattr(self.env, name)

    def step(self, key: jax.Array, state: Any, action: jax.Array, params: Any) -> tuple[Any, ...]:
        obs, state, reward, done, info = self.env.step(key, state, action, params)
        return obs, state, reward, done & ~info["truncated"], info

    def reset(self, key: jax.Array, params: Any) -> tuple[jax.Array, Any]:
        return self.env.reset(key, params)
