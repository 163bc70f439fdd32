"""Time per step of the MPC baseline (baselines/mpc.py) at horizon 50.

Usage::

    python benchmarks/bench_mpc.py [--horizon 50] [--steps 1000] [--repeats 5]
                                   [--table] [--seeds 5] [--json out.json]

Runs the MPC policy in closed loop on the quarter car at ``max_force`` = 150 N (default
road, road seed 0) in each information mode and reports the wall time of
``policy.predict`` per step (observation decoding, gradient, box QP, warm start), the
mean over ``--steps`` steps, best of ``--repeats`` runs, for the condensed QP solved by
the warm-started active-set method and by PIQP's dense solver (``update`` of the
gradient only). For reference it also times PIQP's *sparse* solver on the uncondensed
horizon-H QP (states kept, the structure of ``baselines/constrained.py``, without the
terminal cost: timing only) with ``update`` and re-solve per step. ``--table`` adds the
closed-loop mean cost of passive, clipped LQR / preview LQ / full information, the
three MPC modes and ``J*_c`` on ``--seeds`` roads (seeds 1 000 000 ...). Prints the BLAS
configuration (threadpoolctl) and the load average: a busy machine inflates the times.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baselines import constrained  # noqa: E402
from baselines.constrained import constrained_plan  # noqa: E402
from baselines.evaluation.rollout import rollout  # noqa: E402
from baselines.mpc import MPCPolicy  # noqa: E402
from baselines.policies import (  # noqa: E402
    FullInformationPolicy,
    LQRPolicy,
    PassivePolicy,
    PreviewPolicy,
)
from baselines.riccati import matrix_clairvoyant_optimum  # noqa: E402
from benchmarks.machine import blas_pools  # noqa: E402

ENV_ID = "gym_suspension/QuarterCar-v0"
MAX_FORCE = 150.0  # N
TARGET_MS = 1.0  # per step at horizon 50 (the design's MPC target)
MODES = ("state", "preview", "full")


def time_policy(mode: str, horizon: int, steps: int, repeats: int, solver: str) -> dict[str, Any]:
    """Best-of-repeats mean ms per ``predict`` in closed loop, and QP iteration counts."""
    env = gym.make(ENV_ID, max_force=MAX_FORCE, obs_mode=mode)
    policy = MPCPolicy(env, horizon=horizon, solver=solver)
    best, iterations, fallbacks = float("inf"), [], 0
    for _ in range(repeats):
        obs, _ = env.reset(seed=0, options={"road_seed": 0})
        policy.reset()
        spent, its = 0.0, []
        for _ in range(steps):
            started = time.perf_counter()
            action, _ = policy.predict(obs)
            spent += time.perf_counter() - started
            its.append(policy.mpc.qp.iterations)
            obs, *_ = env.step(action)
        best = min(best, 1e3 * spent / steps)
        iterations = its
    fallbacks = policy.mpc.qp.fallbacks
    its = np.asarray(iterations)
    return {
        "mode": mode,
        "solver": solver,
        "ms_per_step": best,
        "unconstrained_steps": int(np.count_nonzero(its == 0)),
        "mean_iterations": float(its[its > 0].mean()) if np.any(its > 0) else 0.0,
        "fallbacks": int(fallbacks),
    }


def time_sparse_piqp(horizon: int, steps: int, repeats: int) -> float:
    """Best-of-repeats ms per update + solve of PIQP's sparse solver on the horizon QP."""
    env = gym.make(ENV_ID, max_force=MAX_FORCE, obs_mode="state")
    env.reset(seed=0, options={"road_seed": 0})
    u = env.unwrapped
    m = u.model
    Q, N, R = u.cost_matrices()
    d = u.episode_inputs.disturbance
    limit = np.full(m.Bd.reshape(4, -1).shape[1], MAX_FORCE)
    qp = constrained._EpisodeQP(
        m.Ad, m.Bd.reshape(4, -1), Q, np.atleast_2d(R), N.reshape(4, -1), horizon, limit, None, None
    )
    T = u.n_episode_steps
    plan = matrix_clairvoyant_optimum(m.Ad, m.Bd, Q, R, N, d[:T], u.state)
    S = constrained._state_scale(plan.states)  # the states' RMS, as constrained.py scales
    rng = np.random.default_rng(0)
    best = float("inf")
    for _ in range(repeats):
        spent = 0.0
        for k in range(steps):
            x0 = rng.standard_normal(4) * S
            data = qp.data(d[k : k + horizon], x0, S)
            started = time.perf_counter()
            qp.solve(data)
            spent += time.perf_counter() - started
        best = min(best, 1e3 * spent / steps)
    return best


def cost_table(seeds: list[int], horizon: int) -> list[dict[str, Any]]:
    """Closed-loop mean cost of every controller per seed, and ``J*_c``."""
    controllers = {
        "passive": ("state", lambda env: PassivePolicy(env.unwrapped.config)),
        "lqr (clipped)": ("state", lambda env: LQRPolicy(env.unwrapped.config)),
        "preview_lq (clipped)": ("preview", lambda env: PreviewPolicy(env.unwrapped.config)),
        "full_information_discrete (clipped)": (
            "full",
            lambda env: FullInformationPolicy(env.unwrapped.config, form="discrete"),
        ),
        "mpc_state": ("state", lambda env: MPCPolicy(env, horizon=horizon)),
        "mpc_preview": ("preview", lambda env: MPCPolicy(env, horizon=horizon)),
        "mpc_full": ("full", lambda env: MPCPolicy(env, horizon=horizon)),
    }
    rows: dict[str, list[float]] = {name: [] for name in controllers}
    rows["J*_c"] = []
    for name, (mode, build) in controllers.items():
        env = gym.make(ENV_ID, max_force=MAX_FORCE, obs_mode=mode)
        policy = build(env)
        for seed in seeds:
            rows[name].append(float(rollout(env, policy, seed).cost.mean()))
    env = gym.make(ENV_ID, max_force=MAX_FORCE, obs_mode="state")
    for seed in seeds:
        env.reset(seed=seed, options={"road_seed": seed})
        rows["J*_c"].append(constrained_plan(env).mean_cost)
    optimum = np.asarray(rows["J*_c"])
    return [
        {
            "controller": name,
            "mean_cost": float(np.mean(costs)),
            "J/J*_c": float(np.mean(np.asarray(costs) / optimum)),
        }
        for name, costs in rows.items()
    ]


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--horizon", type=int, default=50)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--table", action="store_true", help="closed-loop cost table too")
    parser.add_argument("--seeds", type=int, default=5, help="roads of the cost table")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    results: dict[str, Any] = {"blas": blas_pools(), "loadavg": os.getloadavg()}
    print("BLAS:", json.dumps(results["blas"]))
    print(f"load average {results['loadavg']}, cpus {os.cpu_count()}")
    print(f"max_force {MAX_FORCE} N, horizon {args.horizon}, target {TARGET_MS} ms/step")
    timings = []
    for solver in ("active_set", "piqp"):
        for mode in MODES:
            row = time_policy(mode, args.horizon, args.steps, args.repeats, solver)
            timings.append(row)
            verdict = "meets" if row["ms_per_step"] <= TARGET_MS else "MISSES"
            if solver == "piqp":
                detail = f"mean PIQP iterations {row['mean_iterations']:.2f}"
            else:
                detail = (
                    f"unconstrained steps {row['unconstrained_steps']}/{args.steps}, "
                    f"mean active-set iterations otherwise {row['mean_iterations']:.2f}, "
                    f"PIQP fallbacks {row['fallbacks']}"
                )
            print(
                f"  {solver:10s} {mode:8s} {row['ms_per_step']:.3f} ms/step ({verdict} target)"
                f"  {detail}"
            )
    sparse = time_sparse_piqp(args.horizon, min(args.steps, 300), args.repeats)
    print(f"  sparse PIQP, uncondensed horizon QP (QP solve only): {sparse:.3f} ms/step")
    results.update(timings=timings, sparse_piqp_ms=sparse)
    if args.table:
        seeds = [1_000_000 + i for i in range(args.seeds)]
        table = cost_table(seeds, args.horizon)
        results["table"] = table
        print(f"\nmean cost on seeds {seeds[0]}..{seeds[-1]} (max_force {MAX_FORCE} N)")
        print("| controller | mean cost | J/J*_c |\n|---|---|---|")
        for row in table:
            print(f"| {row['controller']} | {row['mean_cost']:.6f} | {row['J/J*_c']:.4f} |")
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main()
