"""Physical parameters of the quarter-car model (paper, Table 2)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from gym_suspension.validation import real_number
from gym_suspension.vehicles.mechanics import GRAVITY

_POSITIVE_FIELDS = ("ms", "mu", "ks", "kt")
_NON_NEGATIVE_FIELDS = ("bs", "bt")


@dataclass(frozen=True)
class QuarterCarParams:
    """Masses, stiffnesses and dampings of the two-degree-of-freedom quarter car.

    Defaults are Table 2 of the paper (a tracked-vehicle quarter car).

    Parameters
    ----------
    ms : float
        Sprung (body) mass, kg. Must be finite and > 0.
    mu : float
        Unsprung (wheel assembly) mass, kg. Must be finite and > 0.
    ks : float
        Suspension stiffness, N/m. Must be finite and > 0.
    kt : float
        Tyre (wheel) stiffness, N/m. Must be finite and > 0.
    bs : float
        Suspension damping, N s/m. Must be finite and >= 0.
    bt : float
        Tyre damping, N s/m. Must be finite and >= 0.
    """

    ms: float = 972.2
    mu: float = 113.6
    ks: float = 42719.6
    kt: float = 101115.0
    bs: float = 1095.0
    bt: float = 14.6

    def __post_init__(self) -> None:
        for name in _POSITIVE_FIELDS + _NON_NEGATIVE_FIELDS:
            value = real_number(
                f"QuarterCarParams.{name}",
                getattr(self, name),
                low=0.0,
                strict=name in _POSITIVE_FIELDS,
            )
            object.__setattr__(self, name, value)

    @property
    def static_tire_load(self) -> float:
        """Static tyre force (N): the weight of both masses, (ms + mu) g."""
        return (self.ms + self.mu) * GRAVITY

    def replace(self, **changes: Any) -> QuarterCarParams:
        """Return a copy with some fields changed (validated like the constructor)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(
                f"unknown QuarterCarParams field(s) {sorted(unknown)}; "
                f"allowed: {[f.name for f in dataclasses.fields(self)]}"
            )
        return dataclasses.replace(self, **changes)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the parameter fields, in order."""
        return tuple(f.name for f in dataclasses.fields(cls))
