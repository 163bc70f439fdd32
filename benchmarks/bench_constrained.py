"""Time of the constrained clairvoyant optimum ``J*_c`` (baselines/constrained.py).

Usage::

    python benchmarks/bench_constrained.py [--repeats 7] [--compare [SOLVER ...]] [--json out.json]

Times ``J*_c`` of a 2000-step episode of the default road (paper grade D, 20 m/s, 400 m,
dt 0.01 s) at ``max_force`` = 150 N, against the 300 ms target: the first solve of a
configuration (PIQP setup included) and a re-solve (the configuration's solver reused,
as for every further episode), each the best of ``--repeats`` runs over alternating
roads so every solve is a new episode; and, in the same run, the unconstrained
clairvoyant optimum as a reference. ``--compare`` also solves the same QP (the module's
own scaled data) with other solvers through qpsolvers and prints time, cost and
residuals per solver, the measurement behind the module's choice of PIQP (ProxQP takes
minutes here, so it runs only when named). Prints the BLAS configuration and the load
average, since a busy machine inflates the timings.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import scipy.sparse as sp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import gym_suspension  # noqa: E402,F401  (registers the env)
from baselines import constrained, riccati  # noqa: E402
from benchmarks.machine import blas_pools  # noqa: E402

ENV_ID = "gym_suspension/QuarterCar-v0"
MAX_FORCE = 150.0  # N; binds on about 60 % of the steps of the default road
TARGET_MS = 300.0  # per 2000-step episode (the design's J*_c target)
SEEDS = (0, 1)  # alternated, so a re-solve never repeats the previous episode
COMPARE = ("piqp", "osqp", "clarabel")
SETTINGS = {  # tolerances near 1e-9 for every solver, as in the module docstring's table
    "piqp": {"eps_abs": 1e-9, "eps_rel": 1e-10},
    "osqp": {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "max_iter": 200000},
    "clarabel": {"tol_gap_abs": 1e-9, "tol_gap_rel": 1e-9, "tol_feas": 1e-9},
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
}


def best_of(run: Callable[[int], float], repeats: int) -> float:
    """Smallest of ``repeats`` results of ``run(i)`` (each returns seconds)."""
    return min(run(i) for i in range(repeats))


def episodes(rattle_space: float | None) -> list[dict[str, Any]]:
    """The QP arguments of the default road's episodes ``SEEDS`` at MAX_FORCE."""
    env = gym.make(ENV_ID, max_force=MAX_FORCE)
    out = []
    for seed in SEEDS:
        env.reset(seed=seed, options={"road_seed": seed})
        u = env.unwrapped
        Q, N, R = u.cost_matrices()
        args = dict(Ad=u.model.Ad, Bd=u.model.Bd, Q=Q, R=R, N=N, x0=u.state)
        args["disturbances"] = u.episode_inputs.disturbance[: u.n_episode_steps]
        args["max_force"] = MAX_FORCE
        if rattle_space is not None:
            args.update(rattle_space=rattle_space, rattle_output=u.model.C[1])
        out.append(args)
    env.close()
    return out


def timings(repeats: int, rattle_space: float | None) -> dict[str, Any]:
    eps = episodes(rattle_space)
    last: dict[str, Any] = {}

    def solve(i: int, cold: bool) -> float:
        if cold:
            constrained._solver_cache.clear()  # time the PIQP setup too
        t0 = time.perf_counter()
        last["sol"] = constrained.constrained_clairvoyant_optimum(**eps[i % len(eps)])
        return time.perf_counter() - t0

    def unconstrained(i: int) -> float:
        a = eps[i % len(eps)]
        t0 = time.perf_counter()
        riccati.matrix_clairvoyant_optimum(
            a["Ad"], a["Bd"], a["Q"], a["R"], a["N"], a["disturbances"], a["x0"]
        )
        return time.perf_counter() - t0

    first = best_of(lambda i: solve(i, True), repeats)
    again = best_of(lambda i: solve(i, False), repeats)
    sol = last["sol"]
    return {
        "rattle_space_m": rattle_space,
        "first_ms": first * 1e3,
        "resolve_ms": again * 1e3,
        "unconstrained_ms": best_of(unconstrained, repeats) * 1e3,
        "iterations": sol.iterations,
        "mean_cost": sol.mean_cost,
        "n_force_active": sol.n_force_active,
        "n_rattle_active": sol.n_rattle_active,
        "kkt_residual": sol.kkt_residual,
        "steps": int(sol.stage_costs.size),
    }


def compare(solvers: list[str], repeats: int, rattle_space: float | None) -> list[dict[str, Any]]:
    """The module's scaled QP of episode SEEDS[0] solved by each solver via qpsolvers."""
    import qpsolvers

    args = episodes(rattle_space)[0]
    Ad, Bd = np.asarray(args["Ad"]), np.reshape(args["Bd"], (4, -1))
    Q, R, N = args["Q"], np.atleast_2d(args["R"]), np.reshape(args["N"], (4, -1))
    d, x0 = args["disturbances"], args["x0"]
    S = constrained._state_scale(riccati.matrix_clairvoyant_optimum(Ad, Bd, Q, R, N, d, x0).states)
    U = np.full(Bd.shape[1], MAX_FORCE)
    Cr = None if rattle_space is None else np.atleast_2d(args["rattle_output"])
    r = None if rattle_space is None else np.full(1, rattle_space)
    qp = constrained._EpisodeQP(Ad, Bd, Q, R, N, d.shape[0], U, Cr, r)
    data = qp.data(d, x0, S)
    Pu = data["P"]
    P = (Pu + Pu.T - sp.diags(Pu.diagonal())).tocsc()
    G = h = None
    if qp.G is not None:
        G = sp.vstack([data["G"], -data["G"]], format="csc")
        h = np.ones(G.shape[0])
    problem = qpsolvers.Problem(P, data["c"], G, h, data["A"], data["b"], qp.x_l, qp.x_u)
    rows = []
    for name in solvers:
        if name not in qpsolvers.available_solvers:
            rows.append({"solver": name, "error": "not installed"})
            continue
        times, solution = [], None
        for _ in range(1 if name == "proxqp" else repeats):
            t0 = time.perf_counter()
            solution = qpsolvers.solve_problem(problem, solver=name, **SETTINGS.get(name, {}))
            times.append(time.perf_counter() - t0)
        if solution is None or not solution.found:
            rows.append({"solver": name, "error": "no solution found"})
            continue
        # The forces clipped to the limit and simulated exactly: a feasible sequence.
        forces = np.clip(solution.x[qp.v_index], -1.0, 1.0) * U
        x, cost = np.asarray(x0, float), 0.0
        for k in range(d.shape[0]):
            z = np.concatenate([x, forces[k]])
            cost += z @ np.block([[Q, N], [N.T, R]]) @ z
            x = Ad @ x + Bd @ forces[k] + d[k]
        rows.append(
            {
                "solver": name,
                "ms": min(times) * 1e3,
                "J": float(cost),
                "primal": solution.primal_residual(),
                "dual": solution.dual_residual(),
                "gap": solution.duality_gap(),
            }
        )
    best = min((row["J"] for row in rows if "J" in row), default=np.nan)
    for row in rows:
        if "J" in row:
            row["J_rel_to_best"] = row["J"] / best - 1.0
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--repeats", type=int, default=7, help="runs per timing (best kept)")
    parser.add_argument(
        "--rattle-space", type=float, default=0.02, help="also time with |x1| <= this (m)"
    )
    parser.add_argument(
        "--compare",
        nargs="*",
        default=None,
        metavar="SOLVER",
        help=f"also compare solvers via qpsolvers (no names: {' '.join(COMPARE)})",
    )
    parser.add_argument("--json", help="write the results to this file")
    args = parser.parse_args()
    results: dict[str, Any] = {
        "blas": blas_pools(),
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
    }
    print("BLAS:", json.dumps(results["blas"]))
    print(f"CPUs: {results['cpus']}, load average at start: {results['load_average']}")
    results["force_limit"] = timings(args.repeats, None)
    results["force_and_rattle"] = timings(args.repeats, args.rattle_space)
    for key, label in (("force_limit", "|u| <= 150 N"), ("force_and_rattle", "+ |x1| <= r")):
        t = results[key]
        r = "" if t["rattle_space_m"] is None else f" (r = {1e3 * t['rattle_space_m']:g} mm)"
        print(
            f"J*_c {label}{r}, {t['steps']} steps: first {t['first_ms']:.1f} ms, re-solve "
            f"{t['resolve_ms']:.1f} ms = {t['resolve_ms'] / TARGET_MS:.3f} of the "
            f"{TARGET_MS:.0f} ms target; {t['iterations']} iterations, J*_c/T = "
            f"{t['mean_cost']:.5f}, {t['n_force_active']} forces and {t['n_rattle_active']} "
            f"deflections at the limit, KKT residual {t['kkt_residual']:.1e}; "
            f"unconstrained clairvoyant {t['unconstrained_ms']:.1f} ms"
        )
    if args.compare is not None:
        solvers = args.compare or list(COMPARE)
        for key, rattle in (("compare", None), ("compare_rattle", args.rattle_space)):
            results[key] = rows = compare(solvers, args.repeats, rattle)
            head = "force limit only" if rattle is None else f"force limit and r = {rattle} m"
            print(f"\nsolvers via qpsolvers, {head}:")
            print(f"{'solver':10s} {'ms':>9s} {'J':>18s} {'J/Jbest-1':>10s} primal   dual     gap")
            for row in rows:
                if "error" in row:
                    print(f"{row['solver']:10s} {row['error']}")
                    continue
                print(
                    f"{row['solver']:10s} {row['ms']:9.1f} {row['J']:18.10f} "
                    f"{row['J_rel_to_best']:10.1e} {row['primal']:.1e}  {row['dual']:.1e}  "
                    f"{row['gap']:.1e}"
                )
    results["load_average_end"] = os.getloadavg()
    print(f"load average at end: {results['load_average_end']}")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2, default=float))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
