"""The vehicles of the family by name: parameter class, builder, class name and env ids.

The one table of env ids: the registrations (numpy and JAX), the SB3 adapter and the
evaluations read them from here.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gym_suspension.vehicles.description import LinearVehicle


@dataclass(frozen=True)
class VehicleSpec:
    """How to build one vehicle: ``build(params) -> LinearVehicle``."""

    name: str
    env_id: str
    module: str
    params_name: str
    builder_name: str
    class_name: str
    """Prefix of the vehicle's env classes (``HalfCar``: ``HalfCarEnv``, ``HalfCarVectorEnv``)."""

    @property
    def jax_env_id(self) -> str:
        """The id of the vehicle's JAX env (``gym_suspension/HalfCarJax-v0``)."""
        return f"gym_suspension/{self.class_name}Jax-v0"

    @property
    def params(self) -> type:
        return getattr(importlib.import_module(self.module), self.params_name)

    @property
    def build(self) -> Callable[[Any], LinearVehicle]:
        return getattr(importlib.import_module(self.module), self.builder_name)


VEHICLES: dict[str, VehicleSpec] = {
    "quarter": VehicleSpec(
        "quarter", "gym_suspension/QuarterCar-v1", "gym_suspension.vehicles.quarter",
        "QuarterCarParams", "quarter_car", "QuarterCar",
    ),
    "half": VehicleSpec(
        "half", "gym_suspension/HalfCar-v0", "gym_suspension.vehicles.half", "HalfCarParams",
        "half_car", "HalfCar",
    ),
    "full": VehicleSpec(
        "full", "gym_suspension/FullCar-v0", "gym_suspension.vehicles.full", "FullCarParams",
        "full_car", "FullCar",
    ),
    "tracked": VehicleSpec(
        "tracked", "gym_suspension/TrackedVehicle-v0", "gym_suspension.vehicles.tracked",
        "TrackedVehicleParams", "tracked_vehicle", "TrackedVehicle",
    ),
}  # fmt: skip


def vehicle_spec(name: str) -> VehicleSpec:
    """The :class:`VehicleSpec` of ``name``, or a ValueError listing the vehicles."""
    if name not in VEHICLES:
        raise ValueError(f"vehicle must be one of {sorted(VEHICLES)}, got {name!r}")
    return VEHICLES[name]
