"""The pure JAX env: ``reset(key, params)`` and ``step(key, state, action, params)``.

One vehicle, no batch axis: ``jax.vmap`` batches it, ``jax.jit`` compiles it (``params``
a pytree argument; its static fields fix the branches). The step is the numpy reference
step's (:func:`gym_suspension.physics.step.vehicle_step`): ``x' = Ad x + Bd u + d_k``,
outputs ``y = C x + Du u + Dr r``, stage cost ``W y^2 + r |u|^2``, reward
``-reward_scale * cost``, all at the start of the step; the actuators of
:mod:`gym_suspension.vehicles.actuators` (the lag is in ``Ad``, ``Bd``) and
:mod:`gym_suspension.vehicles.semi_active`.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from gym_suspension.functional.export import FunctionalParams
from gym_suspension.functional.observations import observe, table_row
from gym_suspension.functional.pytrees import EnvState
from gym_suspension.functional.road import draw_phases, road_tables


def initial_state(key: jax.Array, params: FunctionalParams) -> EnvState:
    """A new episode: phases drawn from ``key``, the road tables, the vehicle at rest on
    the road (``x0 = -A^-1 Eh r0``; 0 for vehicles in deflection coordinates)."""
    p = params
    phases = draw_phases(key, p)
    tables = road_tables(phases, p)
    n, q, m = p.n_states, p.n_contacts, p.n_inputs
    zero, no = jnp.zeros((), tables.dtype), jnp.zeros((), bool)
    return EnvState(
        x=p.rest_map @ tables[0, n : n + q], k=jnp.zeros((), jnp.int32),
        last_force=jnp.zeros(m, tables.dtype), cost=zero,
        outputs=jnp.zeros(p.C.shape[0], tables.dtype), damping=jnp.zeros(m, tables.dtype),
        bump_stop=no, tire_liftoff=no, terminated=no, phases=phases, tables=tables,
    )  # fmt: skip


def actuator_forces(
    state: EnvState, action: jax.Array, params: FunctionalParams
) -> tuple[jax.Array, jax.Array]:
    """``(u, c)``: the (m,) forces the step applies (N) and the dampers' coefficients.

    Ideal and lag: ``u = clip(a, -1, 1) max_force`` (with the lag ``u`` is the command).
    Semi-active: the damping ``c`` the action sets under ``damper_command``
    (:func:`damper_damping`), force ``clip(-c v, -max_force, max_force)`` from the
    relative velocity ``v`` at the start of the step, passed through the step's own
    ``clip(f / max_force) max_force`` as the numpy env does; ``c`` is 0 for the other
    actuators.
    """
    p = params
    a = jnp.clip(jnp.asarray(action, p.Ad.dtype).reshape(p.n_inputs), -1.0, 1.0)
    if p.actuator != "semi_active":
        return a * p.max_forces, jnp.zeros_like(a)
    v = p.damper_velocity @ state.x
    c = damper_damping(a, v, p)
    force = jnp.minimum(jnp.maximum(-c * v, -p.max_forces), p.max_forces)
    return jnp.clip(force / p.max_forces, -1.0, 1.0) * p.max_forces, c


def damper_damping(a: jax.Array, v: jax.Array, params: FunctionalParams) -> jax.Array:
    """The (m,) damping of clipped actions ``a`` at relative velocities ``v`` (N s/m), as
    :func:`gym_suspension.vehicles.semi_active.damping_of_command` sets it.

    ``"damping"``: ``c = c_min + (a + 1) / 2 (c_max - c_min)``. ``"force"``: the dissipative
    force closest to the demand ``-b v + a max_force``, ``c = clip(b - a max_force / v)``
    (``clip(b)`` where ``v = 0``), ``b`` the passive damping.
    """
    p = params
    c_min, c_max = p.damping_range[0], p.damping_range[1]
    if p.damper_command != "force":
        return c_min + 0.5 * (a + 1.0) * (c_max - c_min)
    moving = v != 0.0
    extra = -a * p.max_forces / jnp.where(moving, v, 1.0)
    return jnp.clip(jnp.where(moving, extra, 0.0) + p.passive_damping, c_min, c_max)


def transition(state: EnvState, action: jax.Array, params: FunctionalParams) -> EnvState:
    """The state after one step of ``dt`` with ``action`` in [-1, 1]^m (clipped).

    The new state carries the step's cost, outputs and flags (at the step's start, as the
    numpy env's info); past the road's end the step keeps going on the periodic road.
    """
    p = params
    u, damping = actuator_forces(state, action, p)
    n, q, n_out = p.n_states, p.n_contacts, p.C.shape[0]
    # One product of the block map (FunctionalParams.step_map) with [x, u, d, r, v].
    row = table_row(state, p)[: n + 2 * q]
    out = p.step_map @ jnp.concatenate([state.x, u, row])
    x_next, y, tire = out[:n], out[n : n + n_out], out[n + n_out :]
    cost = p.W @ jnp.square(y) + p.force_weight * jnp.sum(jnp.square(u))
    bump = jnp.any(jnp.abs(y[jnp.asarray(p.susp)]) > p.rattle_space)
    liftoff = jnp.any(tire > p.static_load)
    terminated = (bump & p.terminate_on_bump_stop) | (liftoff & p.terminate_on_liftoff)
    return state.replace(
        x=x_next, k=state.k + 1, last_force=u, cost=cost, outputs=y,
        damping=damping, bump_stop=bump, tire_liftoff=liftoff, terminated=terminated,
    )  # fmt: skip


def reward_of(state: EnvState, params: FunctionalParams) -> jax.Array:
    """() the reward of the step that led to ``state``: ``-reward_scale * cost``."""
    return -params.reward_scale * state.cost


def truncated(state: EnvState, params: FunctionalParams) -> jax.Array:
    """() bool: the road is over (``n_steps`` steps taken)."""
    return state.k >= params.n_steps


def step_info(state: EnvState, params: FunctionalParams) -> dict[str, Any]:
    """What the step that led to ``state`` reports: the numpy env's info keys that are
    arrays (``cost``, ``outputs`` (p,), ``force`` (m,), the flags; ``damping`` with
    semi-active dampers), and ``truncated`` for loops that bootstrap on it."""
    info = {"cost": state.cost, "outputs": state.outputs, "force": state.last_force,
            "bump_stop": state.bump_stop, "tire_liftoff": state.tire_liftoff,
            "truncated": truncated(state, params)}  # fmt: skip
    if params.actuator == "semi_active":
        info["damping"] = state.damping
    return info


def reset(key: jax.Array, params: FunctionalParams) -> tuple[jax.Array, EnvState]:
    """``(obs, state)`` of a new episode (gymnax's ``reset_env``)."""
    key_road, key_obs = jax.random.split(key)
    state = initial_state(key_road, params)
    return observe(state, key_obs, params), state


def step(
    key: jax.Array, state: EnvState, action: jax.Array, params: FunctionalParams
) -> tuple[jax.Array, EnvState, jax.Array, jax.Array, jax.Array, dict[str, Any]]:
    """``(obs, state', reward, terminated, truncated, info)`` of one step (no reset)."""
    nxt = transition(state, action, params)
    obs = observe(nxt, key, params)
    return obs, nxt, reward_of(nxt, params), nxt.terminated, truncated(nxt, params), \
        step_info(nxt, params)  # fmt: skip
