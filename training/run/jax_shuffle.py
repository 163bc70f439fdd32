"""``permutation(key, n)``: ``jax.random.permutation(key, n)``'s numbers, several times faster.

jax shuffles by rounds of ``lax.sort_key_val`` on random 32-bit keys (a stable sort, so
ties keep their order). XLA's CPU sort of a key with a payload is slow (~7 ms for the
16384 transitions of a PPO rollout, two rounds per epoch: a fifth of the PPO iteration);
a sort of one array of plain integers takes a tenth of that. Here each round sorts one
64-bit word per element, the random key above the element's position: the order of the
words is the stable order of the keys, so the same permutation comes out.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

ROUND_EXPONENT = 3
"""jax's ``_shuffle``: ``ceil(3 log(n) / log(2^32 - 1))`` rounds of sorting."""


def shuffle_rounds(n: int) -> int:
    """The number of sorting rounds jax's shuffle takes for ``n`` elements."""
    return int(np.ceil(ROUND_EXPONENT * np.log(max(1, n)) / np.log(np.iinfo(np.uint32).max)))


def permutation(key: jax.Array, n: int) -> jax.Array:
    """(n,) int32: equal to ``jax.random.permutation(key, n)`` for the same ``key``."""
    position_bits = max(1, math.ceil(math.log2(max(2, n))))
    order = jnp.arange(n, dtype=jnp.int32)
    for _ in range(shuffle_rounds(n)):
        key, subkey = jax.random.split(key)
        sort_keys = jax.random.bits(subkey, (n,), jnp.uint32)
        # 32 key bits above <= 32 position bits: the words need 64 bits, whatever the
        # default precision of the caller.
        with jax.enable_x64(True):
            words = (sort_keys.astype(jnp.uint64) << position_bits) | jnp.arange(
                n, dtype=jnp.uint64
            )
            moves = (jnp.sort(words) & ((1 << position_bits) - 1)).astype(jnp.int32)
        order = order[moves]
    return order
