"""The vehicle family on one linear-vehicle description (see ``description``).

The names below are loaded on first use, so that importing one module of the package
(``gym_suspension.vehicles.quarter_params``, say) does not build every vehicle.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOMES = {
    "OUTPUT_KINDS": "description",
    "Contact": "description",
    "LinearVehicle": "description",
    "TireForce": "description",
    "FullCarParams": "full",
    "full_car": "full",
    "HalfCarParams": "half",
    "half_car": "half",
    "QuarterCarParams": "quarter_params",
    "quarter_car": "quarter",
    "TrackedVehicleParams": "tracked",
    "tracked_vehicle": "tracked",
}

__all__ = sorted(_HOMES)


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
