"""SB3's SAC and TD3 loops on rejax's networks and buffers (imported only by the JAX backend).

rejax's SAC and TD3 collect one step of every env per iteration and sample their replay
buffer without replacement (a weighted draw over the whole buffer per gradient step, most
of their time at a 300 k buffer). :class:`SB3SAC` and :class:`SB3TD3` keep rejax's
networks (:mod:`rejax.networks`), replay buffer storage and observation and reward
normalisation, and run SB3's loop so that the presets (written for SB3) mean the same:

- ``train_freq`` steps of every env, then ``gradient_steps`` gradient steps once more than
  ``learning_starts`` transitions were collected; uniform random actions before that;
- minibatches drawn uniformly with replacement (SB3's ``ReplayBuffer.sample``), rewards
  normalised at sampling time with the current statistics (VecNormalize's rule there);
- SB3's losses: SAC's entropy coefficient learned in log space from ``ent_coef="auto_X"``
  (``X`` its start) against the target entropy ``-action_dim``, the twin critics' halved
  squared errors, Polyak targets every gradient step; TD3's clipped target noise, its
  actor from the first critic every ``policy_delay`` gradient steps, Gaussian exploration
  noise of ``action_noise_std``;
- Adam with SB3's defaults (no gradient clipping), ReLU MLPs of the preset's ``net_arch``.
"""

from __future__ import annotations

from typing import Any

import chex
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct
from flax.core.frozen_dict import FrozenDict
from flax.training.train_state import TrainState
from rejax.algos.algorithm import register_init
from rejax.algos.sac import SAC
from rejax.algos.td3 import TD3
from rejax.buffers import Minibatch
from rejax.networks import DeterministicPolicy, QNetwork, SquashedGaussianPolicy

from training.run.jax_agents import ACTIVATIONS

SB3_LOG_STD_RANGE = (-20.0, 2.0)
"""SB3 SAC's clip of the policy's log std (``LOG_STD_MIN``, ``LOG_STD_MAX``)."""


def _networks(kwargs: dict[str, Any]) -> tuple[tuple[int, ...], Any]:
    layers = tuple(kwargs.get("hidden_layer_sizes", (64, 64)))
    return layers, ACTIVATIONS[kwargs.get("activation", "relu")]


def _polyak(params: Any, target: Any, tau: chex.Scalar) -> Any:
    """SB3's ``polyak_update``: ``target <- (1 - tau) target + tau params``."""
    return jax.tree.map(lambda p, t: (1.0 - tau) * t + tau * p, params, target)


class SB3OffPolicyLoop(struct.PyTreeNode):
    """SB3's collection and update schedule over a rejax off-policy algorithm.

    rejax's fields mean: ``fill_buffer`` SB3's ``learning_starts``, ``num_epochs`` its
    ``gradient_steps``, ``polyak`` ``1 - tau``. Subclasses give ``explore`` (the
    exploration action) and ``gradient_step``.
    """

    train_freq: int = struct.field(pytree_node=False, default=1)

    @register_init
    def initialize_update_count(self, rng: jax.Array) -> dict[str, Any]:
        return {"n_updates": jnp.zeros((), jnp.int32)}

    def train_iteration(self, ts: Any) -> Any:
        ts = jax.lax.fori_loop(0, self.train_freq, lambda _, t: self.collect_step(t), ts)
        # No gradient step before learning_starts: a loop of 0 trips, not a cond, whose
        # operands (the whole buffer) XLA would copy at every iteration.
        steps = jnp.where(ts.global_step > self.fill_buffer, self.num_epochs, 0)
        return jax.lax.fori_loop(0, steps, lambda _, t: self.gradient_step(t), ts)

    def observe(self, ts: Any, obs: jax.Array) -> jax.Array:
        """``obs`` as the networks see it (normalised when the run normalises them)."""
        return self.normalize_obs(ts.obs_rms_state, obs) if self.normalize_observations else obs

    def collect_step(self, ts: Any) -> Any:
        """One step of every env into the buffer (SB3 stores the unnormalised values)."""
        rng, rng_random, rng_policy, rng_steps = jax.random.split(ts.rng, 4)
        space = self.env.action_space(self.env_params)
        shape = (self.num_envs, *space.shape)
        random = jax.random.uniform(rng_random, shape, minval=space.low, maxval=space.high)
        policy = self.explore(ts, self.observe(ts, ts.last_obs), rng_policy)
        actions = jnp.where(ts.global_step < self.fill_buffer, random, policy)
        keys = jax.random.split(rng_steps, self.num_envs)
        next_obs, env_state, rewards, dones, _ = self.vmap_step(
            keys, ts.env_state, actions, self.env_params
        )
        if self.normalize_observations:
            ts = ts.replace(obs_rms_state=self.update_obs_rms(ts.obs_rms_state, next_obs))
        if self.normalize_rewards:
            ts = ts.replace(rew_rms_state=self.update_rew_rms(ts.rew_rms_state, rewards, dones))
        batch = Minibatch(obs=ts.last_obs, action=actions, reward=rewards, next_obs=next_obs,
                          done=dones)  # fmt: skip
        return ts.replace(
            rng=rng, replay_buffer=ts.replay_buffer.extend(batch), last_obs=next_obs,
            env_state=env_state, global_step=ts.global_step + self.num_envs,
        )  # fmt: skip

    def sample(self, ts: Any, rng: jax.Array) -> Minibatch:
        """``batch_size`` stored transitions drawn uniformly with replacement, normalised."""
        buffer = ts.replay_buffer
        index = jax.random.randint(rng, (self.batch_size,), 0, buffer.num_entries)
        mb = jax.tree.map(lambda a: a[index], buffer.data)
        mb = mb._replace(obs=self.observe(ts, mb.obs), next_obs=self.observe(ts, mb.next_obs))
        if self.normalize_rewards:
            mb = mb._replace(reward=self.normalize_rew(ts.rew_rms_state, mb.reward))
        return mb

    def optimiser(self) -> optax.GradientTransformation:
        return optax.adam(learning_rate=self.learning_rate)

    def critic_params(self, rng: jax.Array) -> Any:
        """The twin critics' parameters (a leading axis of ``num_critics``)."""
        obs = jnp.empty((1, *self.env.observation_space(self.env_params).shape))
        act = jnp.empty((1, *self.env.action_space(self.env_params).shape))
        keys = jax.random.split(rng, self.num_critics)
        return jax.vmap(self.critic.init, in_axes=(0, None, None))(keys, obs, act)

    def twin_q(self, params: Any, obs: jax.Array, action: jax.Array) -> jax.Array:
        """(num_critics, batch) the critics' values."""
        return jax.vmap(self.critic.apply, in_axes=(0, None, None))(params, obs, action)


class SB3SAC(SB3OffPolicyLoop, SAC):
    """SAC with SB3's loop and losses (see the module); ``ent_coef_init`` the start of the
    entropy coefficient, learned when ``learn_ent_coef`` (SB3's ``"auto_X"``), else fixed."""

    ent_coef_init: float = struct.field(pytree_node=False, default=1.0)
    learn_ent_coef: bool = struct.field(pytree_node=False, default=True)

    @classmethod
    def create_agent(cls, config: dict[str, Any], env: Any, env_params: Any) -> dict[str, Any]:
        layers, activation = _networks(config.pop("agent_kwargs", {}))
        space = env.action_space(env_params)
        actor = SquashedGaussianPolicy(
            int(np.prod(space.shape)), (space.low, space.high), layers, activation,
            log_std_range=SB3_LOG_STD_RANGE,
        )  # fmt: skip
        return {"actor": actor, "critic": QNetwork(layers, activation)}

    @register_init
    def initialize_network_params(self, rng: jax.Array) -> dict[str, Any]:
        rng_actor, rng_critic = jax.random.split(rng)
        obs = jnp.empty((1, *self.env.observation_space(self.env_params).shape))
        tx = self.optimiser()
        critic = self.critic_params(rng_critic)
        log_alpha = FrozenDict({"log_alpha": jnp.log(jnp.float32(self.ent_coef_init))})
        return {
            "actor_ts": TrainState.create(
                apply_fn=(), params=self.actor.init(rng_actor, obs, rng_actor), tx=tx
            ),
            "critic_ts": TrainState.create(apply_fn=(), params=critic, tx=tx),
            "critic_target_params": critic,
            "alpha_ts": TrainState.create(apply_fn=(), params=log_alpha, tx=tx),
        }

    def explore(self, ts: Any, obs: jax.Array, rng: jax.Array) -> jax.Array:
        return self.actor.apply(ts.actor_ts.params, obs, rng, method="act")

    def gradient_step(self, ts: Any) -> Any:
        """SB3's order: the entropy coefficient, the critics, the actor, the targets."""
        rng, rng_mb, rng_pi, rng_next = jax.random.split(ts.rng, 4)
        mb = self.sample(ts, rng_mb)
        ts = ts.replace(rng=rng, n_updates=ts.n_updates + 1)
        _, log_prob = self.actor.apply(ts.actor_ts.params, mb.obs, rng_pi, method="action_log_prob")
        alpha = jnp.exp(ts.alpha_ts.params["log_alpha"])  # before its update, as SB3's
        if self.learn_ent_coef:
            gap = jax.lax.stop_gradient(log_prob + self.target_entropy)
            grads = jax.grad(lambda p: -(p["log_alpha"] * gap).mean())(ts.alpha_ts.params)
            ts = ts.replace(alpha_ts=ts.alpha_ts.apply_gradients(grads=grads))
        next_action, next_log_prob = self.actor.apply(
            ts.actor_ts.params, mb.next_obs, rng_next, method="action_log_prob"
        )
        next_q = self.twin_q(ts.critic_target_params, mb.next_obs, next_action).min(axis=0)
        target = mb.reward + (1.0 - mb.done) * self.gamma * (next_q - alpha * next_log_prob)

        def critic_loss(params: Any) -> jax.Array:
            q = self.twin_q(params, mb.obs, mb.action)
            return 0.5 * jnp.square(q - target).mean(axis=1).sum()

        ts = ts.replace(critic_ts=ts.critic_ts.apply_gradients(grads=jax.grad(critic_loss)(
            ts.critic_ts.params)))  # fmt: skip

        def actor_loss(params: Any) -> jax.Array:
            action, lp = self.actor.apply(params, mb.obs, rng_pi, method="action_log_prob")
            q = self.twin_q(ts.critic_ts.params, mb.obs, action).min(axis=0)
            return (alpha * lp - q).mean()

        grads = jax.grad(actor_loss)(ts.actor_ts.params)
        return ts.replace(
            actor_ts=ts.actor_ts.apply_gradients(grads=grads),
            critic_target_params=_polyak(
                ts.critic_ts.params, ts.critic_target_params, 1.0 - self.polyak
            ),
        )


class SB3TD3(SB3OffPolicyLoop, TD3):
    """TD3 with SB3's loop and losses (see the module); ``exploration_noise`` is SB3's
    ``action_noise`` std, ``target_noise``/``target_noise_clip`` its target policy noise."""

    @classmethod
    def create_agent(cls, config: dict[str, Any], env: Any, env_params: Any) -> dict[str, Any]:
        layers, activation = _networks(config.pop("agent_kwargs", {}))
        space = env.action_space(env_params)
        actor = DeterministicPolicy(
            int(np.prod(space.shape)), (space.low, space.high), layers, activation
        )
        return {"actor": actor, "critic": QNetwork(layers, activation)}

    @register_init
    def initialize_network_params(self, rng: jax.Array) -> dict[str, Any]:
        rng_actor, rng_critic = jax.random.split(rng)
        obs = jnp.empty((1, *self.env.observation_space(self.env_params).shape))
        tx = self.optimiser()
        actor, critic = self.actor.init(rng_actor, obs), self.critic_params(rng_critic)
        return {
            "actor_ts": TrainState.create(apply_fn=(), params=actor, tx=tx),
            "actor_target_params": actor,
            "critic_ts": TrainState.create(apply_fn=(), params=critic, tx=tx),
            "critic_target_params": critic,
        }

    def explore(self, ts: Any, obs: jax.Array, rng: jax.Array) -> jax.Array:
        action = self.actor.apply(ts.actor_ts.params, obs)
        noise = self.exploration_noise * jax.random.normal(rng, action.shape)
        space = self.env.action_space(self.env_params)
        return jnp.clip(action + noise, space.low, space.high)

    def gradient_step(self, ts: Any) -> Any:
        """The critics every step; the actor and both targets every ``policy_delay``."""
        rng, rng_mb, rng_noise = jax.random.split(ts.rng, 3)
        mb = self.sample(ts, rng_mb)
        ts = ts.replace(rng=rng, n_updates=ts.n_updates + 1)
        space = self.env.action_space(self.env_params)
        next_action = self.actor.apply(ts.actor_target_params, mb.next_obs)
        noise = self.target_noise * jax.random.normal(rng_noise, next_action.shape)
        noise = jnp.clip(noise, -self.target_noise_clip, self.target_noise_clip)
        next_action = jnp.clip(next_action + noise, space.low, space.high)
        next_q = self.twin_q(ts.critic_target_params, mb.next_obs, next_action).min(axis=0)
        target = mb.reward + (1.0 - mb.done) * self.gamma * next_q

        def critic_loss(params: Any) -> jax.Array:
            return jnp.square(self.twin_q(params, mb.obs, mb.action) - target).mean(axis=1).sum()

        grads = jax.grad(critic_loss)(ts.critic_ts.params)
        ts = ts.replace(critic_ts=ts.critic_ts.apply_gradients(grads=grads))
        # The cond takes the networks only (not the state with its buffer, see above).
        nets = (ts.actor_ts, ts.actor_target_params, ts.critic_target_params)
        nets = jax.lax.cond(ts.n_updates % self.policy_delay == 0,
                            lambda n: self.update_policy(n, ts.critic_ts.params, mb),
                            lambda n: n, nets)  # fmt: skip
        return ts.replace(actor_ts=nets[0], actor_target_params=nets[1],
                          critic_target_params=nets[2])  # fmt: skip

    def update_policy(self, nets: tuple[Any, Any, Any], critic: Any, mb: Minibatch) -> Any:
        """The actor against the first critic (SB3's ``q1_forward``), then both targets:
        ``nets`` is (actor state, actor target, critic target), ``critic`` the critics."""
        actor_ts, actor_target, critic_target = nets

        def actor_loss(params: Any) -> jax.Array:
            action = self.actor.apply(params, mb.obs)
            return -self.twin_q(critic, mb.obs, action)[0].mean()

        actor_ts = actor_ts.apply_gradients(grads=jax.grad(actor_loss)(actor_ts.params))
        tau = 1.0 - self.polyak
        return (actor_ts, _polyak(actor_ts.params, actor_target, tau),
                _polyak(critic, critic_target, tau))  # fmt: skip


OFF_POLICY_CLASSES = {"sac": SB3SAC, "td3": SB3TD3}
