"""The JAX env's own step rate beside the compiled C step's vector env.

For 1, 256 and 4096 vehicles of each vehicle: a jit-compiled ``lax.scan`` of 1000 steps of
``core.step`` vmapped over the vehicles (compile time apart), and the numpy vector env
(``gym.make_vec(..., vectorization_mode="vector_entry_point")``, the compiled C step) for
the same steps. Road 400 m at 20 m/s (2000 steps: no reset inside the 1000), state
observations, float32 (JAX's default). Prints the CPU and the library versions.

    python benchmarks/bench_functional.py [--vehicles quarter full] [--sizes 1 256 4096]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import gym_suspension  # noqa: E402
from benchmarks.machine import cpu_model  # noqa: E402
from gym_suspension.functional import SuspensionGymnax, core  # noqa: E402

NUMPY_IDS = {"quarter": "QuarterCar-v0", "half": "HalfCar-v0", "full": "FullCar-v0",
             "tracked": "TrackedVehicle-v0"}  # fmt: skip
STEPS = 1000


def jax_rate(vehicle: str, n_envs: int) -> tuple[float, float]:
    """(compile s, vehicle-steps/s) of a jitted scan of STEPS vmapped steps."""
    env = SuspensionGymnax(vehicle)
    params = env.default_params
    m = env.num_actions

    def run(key: jax.Array) -> jax.Array:
        keys = jax.random.split(key, n_envs)
        _, states = jax.vmap(core.reset, in_axes=(0, None))(keys, params)
        step = jax.vmap(core.step, in_axes=(None, 0, 0, None))

        def body(states: Any, k: jax.Array) -> tuple[Any, jax.Array]:
            actions = jnp.full((n_envs, m), 0.1, jnp.float32)  # cheap: the env is measured
            _, states, reward, *_ = step(k, states, actions, params)
            return states, reward.sum()

        return jax.lax.scan(body, states, jax.random.split(key, STEPS))[1]

    t0 = time.perf_counter()
    compiled = jax.jit(run).lower(jax.random.PRNGKey(0)).compile()
    compile_s = time.perf_counter() - t0
    compiled(jax.random.PRNGKey(1)).block_until_ready()  # warm (first-run allocations)
    t0 = time.perf_counter()
    compiled(jax.random.PRNGKey(2)).block_until_ready()
    return compile_s, n_envs * STEPS / (time.perf_counter() - t0)


def numpy_rate(vehicle: str, n_envs: int) -> float:
    """vehicle-steps/s of the numpy vector env (compiled C step) over STEPS steps."""
    env = gym.make_vec(f"gym_suspension/{NUMPY_IDS[vehicle]}", num_envs=n_envs,
                       vectorization_mode="vector_entry_point")  # fmt: skip
    env.reset(seed=0)
    actions = np.full((n_envs, *env.single_action_space.shape), 0.1, np.float32)
    for _ in range(10):
        env.step(actions)
    t0 = time.perf_counter()
    for _ in range(STEPS):
        env.step(actions)
    rate = n_envs * STEPS / (time.perf_counter() - t0)
    env.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", nargs="+", default=list(NUMPY_IDS))
    parser.add_argument("--sizes", nargs="+", type=int, default=[1, 256, 4096])
    args = parser.parse_args()
    print(f"CPU: {cpu_model()}; jax {jax.__version__} ({jax.default_backend()}), numpy "
          f"{np.__version__}, gymnasium {gym.__version__}, gym-suspension "
          f"{gym_suspension.__version__}; {STEPS} steps, float32, state obs")  # fmt: skip
    print("| vehicle | envs | JAX compile (s) | JAX steps/s | C vector env steps/s | JAX / C |")
    print("|---|---|---|---|---|---|")
    for vehicle in args.vehicles:
        for n in args.sizes:
            compile_s, jax_sps = jax_rate(vehicle, n)
            c_sps = numpy_rate(vehicle, n)
            print(f"| {vehicle} | {n} | {compile_s:.2f} | {jax_sps:,.0f} | {c_sps:,.0f} | "
                  f"{jax_sps / c_sps:.2f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
