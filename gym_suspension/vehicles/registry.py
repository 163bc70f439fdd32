"""The vehicles of the family by name: parameter class, builder, class name and env ids.

The one table of env ids: the registrations (numpy and JAX), the SB3 adapter and the
evaluations read them from here. A vehicle's first id (``env_id``) and its later versions
(``versions``: the same env classes with other defaults) are all registered.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from gym_suspension.physics.cost import VEHICLE_COST_WEIGHTS
from gym_suspension.vehicles.description import LinearVehicle


@dataclass(frozen=True)
class EnvVersion:
    """A later version of a vehicle's env: the same classes, other default keywords.

    ``defaults`` become the registration's ``kwargs`` (JSON-able values only, so that
    ``env.spec.to_json()`` works); a keyword given to ``gym.make`` replaces its default whole.
    """

    env_id: str
    jax_env_id: str
    defaults: Mapping[str, Any]


def weights_version(class_name: str, vehicle: str) -> EnvVersion:
    """The ``-v1`` ids of a vehicle whose default is ``VEHICLE_COST_WEIGHTS[vehicle]``."""
    return EnvVersion(
        f"gym_suspension/{class_name}-v1",
        f"gym_suspension/{class_name}Jax-v1",
        {"cost_weights": asdict(VEHICLE_COST_WEIGHTS[vehicle])},
    )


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
    versions: tuple[EnvVersion, ...] = field(default=())
    """The later versions, oldest first (``HalfCar-v1``: the passive-RMS cost weights)."""

    @property
    def jax_env_id(self) -> str:
        """The id of the vehicle's first JAX env (``gym_suspension/HalfCarJax-v0``)."""
        return f"gym_suspension/{self.class_name}Jax-v0"

    @property
    def env_ids(self) -> tuple[str, ...]:
        """Every registered numpy id of the vehicle, oldest first."""
        return (self.env_id, *(v.env_id for v in self.versions))

    @property
    def jax_env_ids(self) -> tuple[str, ...]:
        """Every registered JAX id of the vehicle, oldest first."""
        return (self.jax_env_id, *(v.jax_env_id for v in self.versions))

    @property
    def latest_env_id(self) -> str:
        """The newest numpy id: the one to pick for new work."""
        return self.env_ids[-1]

    def defaults_of(self, env_id: str) -> dict[str, Any]:
        """The registration kwargs of ``env_id``, numpy or JAX (``{}`` for the first)."""
        if env_id in (self.env_id, self.jax_env_id):
            return {}
        for version in self.versions:
            if env_id in (version.env_id, version.jax_env_id):
                return dict(version.defaults)
        ids = [*self.env_ids, *self.jax_env_ids]
        raise ValueError(f"env_id of the {self.name} vehicle must be one of {ids}, got {env_id!r}")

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
        "half_car", "HalfCar", (weights_version("HalfCar", "half"),),
    ),
    "full": VehicleSpec(
        "full", "gym_suspension/FullCar-v0", "gym_suspension.vehicles.full", "FullCarParams",
        "full_car", "FullCar", (weights_version("FullCar", "full"),),
    ),
    "tracked": VehicleSpec(
        "tracked", "gym_suspension/TrackedVehicle-v0", "gym_suspension.vehicles.tracked",
        "TrackedVehicleParams", "tracked_vehicle", "TrackedVehicle",
        (weights_version("TrackedVehicle", "tracked"),),
    ),
}  # fmt: skip


def vehicle_of_env_id(env_id: str) -> str | None:
    """The vehicle whose numpy or JAX id (any version) ``env_id`` is, else None."""
    for name, spec in VEHICLES.items():
        if env_id in spec.env_ids or env_id in spec.jax_env_ids:
            return name
    return None


def resolve_env_id(
    env_id: str, kwargs: Mapping[str, Any] | None = None, *, jax_ids: bool = False
) -> tuple[str, dict[str, Any]]:
    """The vehicle of a family id and the keywords its env is built with, as ``gym.make``.

    Parameters
    ----------
    env_id
        A registered numpy id of the family, any version (``gym_suspension/HalfCar-v1``);
        with ``jax_ids`` also a JAX id (``gym_suspension/HalfCarJax-v1``).
    kwargs
        Keywords over the id's registered defaults; each replaces its default whole, as
        a keyword of ``gym.make(env_id, **kwargs)`` does.
    jax_ids
        Accept the JAX ids too.

    Returns
    -------
    tuple
        ``(vehicle, keywords)``: ``("half", {"cost_weights": {...}, **kwargs})`` for
        ``HalfCar-v1``, ``("half", dict(kwargs))`` for ``HalfCar-v0``.

    Raises
    ------
    TypeError
        For an ``env_id`` that is not a str.
    ValueError
        For any other id, listing the ids allowed.
    """
    if not isinstance(env_id, str):
        raise TypeError(f"env_id must be a str, got {env_id!r}")
    spec = VEHICLES.get(vehicle_of_env_id(env_id) or "")
    if spec is None or not (env_id in spec.env_ids or jax_ids):
        ids = [i for s in VEHICLES.values() for i in s.env_ids]
        if jax_ids:
            ids += [i for s in VEHICLES.values() for i in s.jax_env_ids]
        raise ValueError(f"env_id must be one of {ids}, got {env_id!r}")
    return spec.name, {**spec.defaults_of(env_id), **dict(kwargs or {})}


def vehicle_spec(name: str) -> VehicleSpec:
    """The :class:`VehicleSpec` of ``name``, or a ValueError listing the vehicles."""
    if name not in VEHICLES:
        raise ValueError(f"vehicle must be one of {sorted(VEHICLES)}, got {name!r}")
    return VEHICLES[name]
