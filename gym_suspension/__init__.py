"""gym-suspension: active suspension, from a quarter car to a tracked vehicle, for Gymnasium.

Importing the package registers the vehicle family's ``gym_suspension/QuarterCar-v1``,
``gym_suspension/HalfCar-v1``, ``gym_suspension/FullCar-v1`` and
``gym_suspension/TrackedVehicle-v1`` (cost weights normalised by the passive RMS), their v0
(the quarter car's cost weights), ``QuarterCar-v0`` (the quarter car's previous surface,
kept for one release) and the JAX ids (``gym_suspension/QuarterCarJax-v0``,
``HalfCarJax-v1``, ...).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from gym_suspension.envs.config import VehicleConfig
from gym_suspension.envs.options import SuspensionConfig
from gym_suspension.envs.quarter_config import EnvConfig
from gym_suspension.envs.quarter_env import QuarterCarEnv
from gym_suspension.functional.registration import register_jax_envs
from gym_suspension.physics.cost import VEHICLE_COST_WEIGHTS, CostWeights
from gym_suspension.road.random_phase import RoadProfile
from gym_suspension.vehicles.full import FullCarParams
from gym_suspension.vehicles.half import HalfCarParams
from gym_suspension.vehicles.quarter_params import QuarterCarParams
from gym_suspension.vehicles.registry import VEHICLES
from gym_suspension.vehicles.tracked import TrackedVehicleParams

__version__ = "0.1.0"

ENV_ID = "gym_suspension/QuarterCar-v0"
"""``QuarterCar-v0``: the quarter car's own env (float info keys, ``RoadProfile`` roads), the
default of the quarter car's evaluation and of ``train.py``."""

VEHICLE_ENV_IDS = {name: spec.env_id for name, spec in VEHICLES.items()}
"""Every vehicle's first env id in the family (``QuarterCar-v1`` for the quarter car,
``HalfCar-v0``, ...), from the vehicles' table: the ids the committed results and the
training suite use."""

LATEST_ENV_IDS = {name: spec.latest_env_id for name, spec in VEHICLES.items()}
"""Every vehicle's newest env id (``QuarterCar-v1``, ``HalfCar-v1``, ...): the one to pick."""

FAMILY_ENV_IDS = tuple(env_id for spec in VEHICLES.values() for env_id in spec.env_ids)
"""Every registered numpy id of the family, each vehicle's versions oldest first."""

# Gymnasium's defaults (the passive env checker and order enforcing) stay on: tools that
# inspect the made env expect them (skrl's wrap_env picks its wrapper from the classes). No
# TimeLimit: the env truncates at the end of its road itself, and each made env's spec
# states its own max_episode_steps, which a registered limit would contradict for a longer
# road.
if ENV_ID not in registry:
    register(
        id=ENV_ID,
        entry_point="gym_suspension.envs.quarter_env:QuarterCarEnv",
        vector_entry_point="gym_suspension.envs.quarter_vector:QuarterCarVectorEnv",
        max_episode_steps=None,
    )

for _spec in VEHICLES.values():
    for _env_id in _spec.env_ids:
        if _env_id not in registry:
            register(  # as QuarterCar-v0: Gymnasium's default wrappers, no TimeLimit
                id=_env_id,
                entry_point=f"gym_suspension.envs.env:{_spec.class_name}Env",
                vector_entry_point=f"gym_suspension.envs.vector:{_spec.class_name}VectorEnv",
                max_episode_steps=None,
                kwargs=_spec.defaults_of(_env_id),
            )
register_jax_envs()  # the JAX ids (jax is imported when one is made)

__all__ = [
    "VEHICLE_COST_WEIGHTS",
    "VEHICLE_ENV_IDS",
    "ENV_ID",
    "FAMILY_ENV_IDS",
    "LATEST_ENV_IDS",
    "CostWeights",
    "EnvConfig",
    "FullCarParams",
    "HalfCarParams",
    "QuarterCarEnv",
    "QuarterCarParams",
    "RoadProfile",
    "SuspensionConfig",
    "TrackedVehicleParams",
    "VehicleConfig",
    "__version__",
]
