"""The JAX env's pytrees: the exported parameters on the device, and the env state.

:class:`~gym_suspension.functional.export.FunctionalParams` (built on the numpy side) is
registered here as a pytree: its arrays are leaves, its sizes and switches metadata.
:func:`to_device` casts the leaves to JAX's default precision (float64 under
``jax_enable_x64``, else float32), once, before any jit.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from gym_suspension.functional.export import ARRAY_FIELDS, STATIC_FIELDS, FunctionalParams

jax.tree_util.register_dataclass(
    FunctionalParams, data_fields=list(ARRAY_FIELDS), meta_fields=list(STATIC_FIELDS)
)


def float_dtype() -> Any:
    """JAX's default float: float64 with ``jax_enable_x64``, else float32."""
    return jnp.zeros(()).dtype


def to_device(params: FunctionalParams) -> FunctionalParams:
    """``params`` with every leaf a jax array of the default precision.

    Floats become float32 or float64, complex the matching complex dtype, integers (the
    FFT bins) the default int. Leaves already on the device are cast likewise.
    """
    real = np.dtype(float_dtype())
    cplx, integer = np.result_type(real, np.complex64), np.dtype(jnp.zeros((), int).dtype)

    def cast(leaf: Any) -> jax.Array:
        kind = np.dtype(leaf.dtype if hasattr(leaf, "dtype") else np.asarray(leaf).dtype).kind
        dtype = cplx if kind == "c" else integer if kind in "iub" else real
        if isinstance(leaf, jax.Array):
            return leaf if leaf.dtype == dtype else leaf.astype(dtype)
        # Cast by numpy, then one transfer: an eager astype per leaf would compile a
        # conversion per shape (tenths of a second per env).
        return jax.device_put(np.asarray(leaf, dtype=dtype))

    return jax.tree_util.tree_map(cast, params)


class _Indexed:
    """``state.at[i]``: ``.set(other)`` writes ``other``'s rows ``i`` into every leaf."""

    def __init__(self, tree: Any, index: Any) -> None:
        self.tree, self.index = tree, index

    def set(self, values: Any) -> Any:
        return jax.tree_util.tree_map(lambda a, b: a.at[self.index].set(b), self.tree, values)


class _At:
    def __init__(self, tree: Any) -> None:
        self.tree = tree

    def __getitem__(self, index: Any) -> _Indexed:
        return _Indexed(self.tree, index)


@dataclass(frozen=True)
class EnvState:
    """One episode of one vehicle (or a batch: every leaf gains leading axes).

    Attributes
    ----------
    x : (n,) state at step ``k`` (SI).
    k : () int, index of the next step.
    last_force : (m,) force of the last step (N, clipped; 0 after reset).
    cost, outputs : () and (p,): the stage cost and controlled outputs of the last step.
    damping : (m,) N s/m, the semi-active dampers' coefficients of the last step (0 else).
    bump_stop, tire_liftoff : () bool, the last step's flags (at its start, as numpy's info).
    terminated : () bool, a flag above ended the episode (when opted in).
    phases : (n_tracks, h) rad, the episode's road.
    tables : (n_period, cols) the episode's road tables (see FunctionalParams).
    """

    x: jax.Array
    k: jax.Array
    last_force: jax.Array
    cost: jax.Array
    outputs: jax.Array
    damping: jax.Array
    bump_stop: jax.Array
    tire_liftoff: jax.Array
    terminated: jax.Array
    phases: jax.Array
    tables: jax.Array

    @property
    def at(self) -> _At:
        """Row updates of every leaf at once, ``state.at[i].set(other)``, as for an array:
        Gymnasium's ``FunctionalJaxVectorEnv`` resets its done sub-envs so."""
        return _At(self)

    def replace(self, **changes: Any) -> EnvState:
        return dataclasses.replace(self, **changes)


jax.tree_util.register_dataclass(
    EnvState, data_fields=[f.name for f in dataclasses.fields(EnvState)], meta_fields=[]
)
