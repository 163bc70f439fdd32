"""The JAX ids, registered without importing jax (it is imported when an env is made)."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from gym_suspension.vehicles.registry import VEHICLES

JAX_ENV_IDS = {name: spec.jax_env_id for name, spec in VEHICLES.items()}
"""Every vehicle's first JAX id (``HalfCarJax-v0``); ``VEHICLES[name].jax_env_ids`` has all."""
_MODULE = "gym_suspension.functional.gymnasium_env"


def register_jax_envs() -> None:
    """Register every ``gym_suspension/<Vehicle>Jax-v<k>`` as Gymnasium registers phys2d's:
    no env checker (it would pull jax arrays to numpy every step), no TimeLimit (the env
    truncates at the road's end itself); a later version with its numpy twin's defaults."""
    for spec in VEHICLES.values():
        for env_id in spec.jax_env_ids:
            if env_id not in registry:
                register(
                    id=env_id,
                    entry_point=f"{_MODULE}:{spec.class_name}JaxEnv",
                    vector_entry_point=f"{_MODULE}:{spec.class_name}JaxVectorEnv",
                    max_episode_steps=None,
                    disable_env_checker=True,
                    kwargs=spec.defaults_of(env_id),
                )
