"""``lazy_where(pred, true_fn, false_value, *operands)``: a cond that stays lazy under vmap.

``jax.lax.cond`` with a batched predicate becomes a ``select``: both branches run for
every element. The gymnax auto-reset would then synthesise a whole road (an inverse FFT
of every table column) at every step of every vehicle. Here the batching rule
(``jax.custom_batching.custom_vmap``) runs ``true_fn`` for the whole batch only when some
element asks for it (``any(pred)``), and selects per element; the episodes of one batch
end together (fixed road length), so a reset costs once per episode, not per step. The
rule calls the same construction again, so nested vmaps (seeds x envs) stay lazy too.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

Tree = Any


def _broadcast(tree: Tree, batched: Tree, size: int) -> Tree:
    """Every leaf of ``tree`` with the batch axis first (unbatched leaves broadcast)."""

    def one(leaf: jax.Array, is_batched: bool) -> jax.Array:
        return leaf if is_batched else jnp.broadcast_to(leaf, (size, *jnp.shape(leaf)))

    return jax.tree_util.tree_map(one, tree, batched)


def _select(pred: jax.Array, new: Tree, old: Tree) -> Tree:
    """``new`` where ``pred`` (B,), else ``old``, leaf by leaf (batch axis first)."""

    def one(a: jax.Array, b: jax.Array) -> jax.Array:
        return jnp.where(pred.reshape(pred.shape + (1,) * (a.ndim - 1)), a, b)

    return jax.tree_util.tree_map(one, new, old)


def lazy_where(pred: jax.Array, true_fn: Callable[..., Tree], false_value: Tree,
               *operands: Tree) -> Tree:  # fmt: skip
    """``true_fn(*operands)`` if ``pred`` else ``false_value`` (same structure and shapes).

    Unbatched it is ``jax.lax.cond``; under ``jax.vmap`` ``true_fn`` runs (batched) only
    when some element's ``pred`` holds. ``true_fn`` must be a pure function of its
    operands (no closed-over tracers).
    """
    return _lazy(true_fn)(pred, false_value, *operands)


def _lazy(true_fn: Callable[..., Tree]) -> Callable[..., Tree]:
    @jax.custom_batching.custom_vmap
    def where(pred: jax.Array, false_value: Tree, *operands: Tree) -> Tree:
        return jax.lax.cond(pred, lambda: true_fn(*operands), lambda: false_value)

    @where.def_vmap
    def rule(size: int, in_batched: list[Any], pred: jax.Array, false_value: Tree,
             *operands: Tree) -> tuple[Tree, Tree]:  # fmt: skip
        pred_b, false_b, *ops_b = in_batched
        pred = _broadcast(pred, pred_b, size)
        false_value = _broadcast(false_value, false_b, size)
        axes = [jax.tree_util.tree_map(lambda b: 0 if b else None, tree) for tree in ops_b]
        batched_fn = jax.vmap(true_fn, in_axes=tuple(axes))

        def fresh(pred: jax.Array, keep: Tree, *ops: Tree) -> Tree:
            return _select(pred, batched_fn(*ops), keep)

        # pred and false_value go in as operands: the function may close over no tracer.
        out = lazy_where(jnp.any(pred), fresh, false_value, pred, false_value, *operands)
        return out, jax.tree_util.tree_map(lambda _: True, out)

    return where
