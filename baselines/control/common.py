"""What the laws of :mod:`baselines.control` share: the array types, the feedforward type
and the checks of a vehicle model."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from gym_suspension.physics.discrete import VehicleModel

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]

Feedforward = Callable[[FloatArray], ComplexArray]
"""``L(frequencies (h,)) -> (h, m, n_tracks)`` complex: the force per unit road-velocity
coefficient of each track (``u = -K x - Re(L V e^{iwt})``)."""


def checked_model(model: object) -> VehicleModel:
    """``model`` if it is a :class:`VehicleModel`, else a TypeError naming what it is."""
    if not isinstance(model, VehicleModel):
        raise TypeError(
            "model must be a VehicleModel (env.unwrapped.vehicle_model), got "
            f"{type(model).__name__}"
        )
    return model


def freeze(*arrays: np.ndarray) -> None:
    """Make the arrays of a design read-only."""
    for a in arrays:
        a.setflags(write=False)


__all__ = ["ComplexArray", "Feedforward", "FloatArray", "checked_model", "freeze"]
