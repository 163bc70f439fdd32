"""Checks of single values every module of the package shares, worded for error messages.

Each check returns the value in its canonical type or raises a TypeError (wrong kind of
value) or ValueError (right kind, outside what is allowed) that names the argument, shows
the value given and says what is allowed.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from typing import Any

import numpy as np

_SHORT = reprlib.Repr()
_SHORT.maxlist = _SHORT.maxtuple = 6
_SHORT.maxstring = _SHORT.maxother = 60


def short_repr(value: Any) -> str:
    """A repr of ``value`` for an error message: an array as its shape, others cut short."""
    if isinstance(value, np.ndarray) and value.size > 6:
        return f"array of shape {value.shape}"
    return _SHORT.repr(value)


def real_number(label: str, value: Any, *, low: float | None = None, strict: bool = True) -> float:
    """``value`` as a finite float (above ``low`` if given), or an error naming ``label``.

    Bools, strings and None are rejected with TypeError even though ``float()`` would
    take some of them; non-finite values and values at or below the bound (below it when
    ``strict=False``) with ValueError.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{label} must be a real number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{label} must be finite, got {value!r}")
    if low is not None and (v <= low if strict else v < low):
        raise ValueError(f"{label} must be {'>' if strict else '>='} {low:g}, got {value!r}")
    return v


def integer(name: str, value: Any, *, low: int, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]`` (bools refused), or an error naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name} must be <= {high}, got {value!r}")
    return int(value)


def flag(name: str, value: Any) -> bool:
    """``value`` as a bool (Python's or numpy's only), or a TypeError naming ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be a bool, got {type(value).__name__} {value!r}")
    return bool(value)
