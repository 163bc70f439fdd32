"""Clairvoyant optimum under force limits (and optionally a rattle space): ``J*_c``.

``J*_c`` of an episode is the minimum of ``J = sum_{k=0}^{T-1} c_k`` with the env's stage
cost ``c_k = x_k'Q x_k + 2 x_k'N u_k + u_k'R u_k`` over all force sequences subject to

    x_{k+1} = Ad x_k + Bd u_k + d_k,      |u_k,i| <= max_force_i      (k = 0 .. T-1)
    |(Cr x_k)_j| <= r_j                                              (k = 0 .. T-1, opt-in)

with ``d_0 .. d_{T-1}`` the episode's known disturbances, ``x_0`` its start state and
``Cr`` an output row matrix (the suspension deflection ``x1`` of the quarter car). The
rattle rows cover the states at the starts of the steps, the ones the env checks for
bump stops; ``x_T`` enters neither the cost nor a constraint. It is a convex QP; without
binding limits its solution is the unconstrained ``J*`` of
:func:`baselines.riccati.matrix_clairvoyant_optimum`, and ``J* <= J*_c <= J`` of every
policy whose forces (and deflections) respect the same limits. The vehicles' ``J*_c``
(:func:`vehicle_constrained_optimum`) is the same QP with the linear road-height terms of
their stage cost.

Formulation
-----------
Sparse and banded, never condensed: the variables are ``z = [v_0, xi_1, v_1, xi_2, ...,
xi_{T-1}, v_{T-1}]`` with the forces in units of their limit (``u = U v``, ``|v| <= 1``)
and the states in units of the RMS of the episode's unconstrained optimum
(``x = S xi``), so every variable is O(1) whatever the units. The dynamics are equality
rows, the force limits variable bounds and the rattle space two-sided rows, so the KKT
matrix has O(T) nonzeros in stages of ``n + m`` variables. The sparsity pattern depends
only on the configuration (matrices, horizon, which limits), so one solver per
configuration is kept (:data:`_CACHE_SIZE`) and each episode only updates its values:
the symbolic factorisation is reused.

Solver choice (measured on this problem)
----------------------------------------
Default quarter car and road (paper grade D, 20 m/s, 400 m, dt 0.01 s), road seed 0,
T = 2000 steps, ``max_force`` = 150 N (about 1220 of the 2000 forces at the limit), this
scaled QP (9996 variables), tolerances near 1e-9, 2 CPU cores; best of 3-6 runs.
"qpsolvers" is a fresh solve through qpsolvers 4.13; "own API" the solver's interface
with its setup reused for a second episode (first solve incl. setup / re-solve). ``J``
is the cost of the solver's forces clipped to the limit and simulated exactly (a
feasible sequence, so ``J >= J*_c``); residuals are qpsolvers' (primal, dual, gap):

=====================  =========  ===========  ==============  =========  =======  =======  =====
solver (version)       qpsolvers  own API      J               J/Jbest-1  primal   dual     gap
=====================  =========  ===========  ==============  =========  =======  =======  =====
PIQP 0.7.0 (chosen)    21 ms      28 / 20 ms   187.6089873166  2e-12      2e-15    2e-11    3e-10
OSQP 1.1.3, polished   73 ms      52 / 27 ms   187.6089873163  0          3e-14    7e-15    2e-10
Clarabel 0.11.1        84 ms      95 / 64 ms   187.6089873243  4e-11      1e-15    4e-15    1e-08
ProxQP 0.8.0, sparse   251 s      99-153 s     187.6089873163  4e-15      2e-12    2e-14    4e-09
DAQP 0.11.0            --         4.0 s        187.6089873163  0          --       --       --
=====================  =========  ===========  ==============  =========  =======  =======  =====

With the rattle space binding too (r = 20 mm, 4 deflections at the limit): PIQP 32 ms
(own API 40 / 28 ms, 15 iterations), Clarabel 140 ms (164 / 110 ms), OSQP 2.8 s
(1.2 s / 314 ms at eps 1e-5, 1050 ADMM iterations), all agreeing on J to 1e-10. ProxQP's
sparse backend spends about 5 s per iteration (its KKT factorisation fills in here).
DAQP is dense only, so it ran on the condensed 2000 x 2000 problem: 1.9 s to condense,
2.2 s setup and 1.8 s for 1222 active-set iterations, one per active limit.
``benchmarks/bench_constrained.py --compare`` re-measures the qpsolvers column.

PIQP is chosen: the fastest on both problems (an interior-point method, so its 10-15
iterations hardly depend on how many limits bind, unlike OSQP's ADMM on state
constraints or DAQP's active set), accurate to 1e-11 in ``J`` with small residuals,
native variable bounds (the force limits need no constraint rows), an ``update`` that
keeps the symbolic factorisation, and a clear primal-infeasibility status for an
impossible rattle space. Its ``sparse_ldlt_cond`` KKT variants were 10-20 % faster, but
with the default ``sparse_ldlt`` a re-solve reproduces a fresh solve to rounding
(1e-16 in ``J``), so an episode's ``J*_c`` does not depend on the episodes solved before.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp

from baselines.lq import as_matrix, frozen
from baselines.riccati import checked_episode_problem, matrix_clairvoyant_optimum

FloatArray = npt.NDArray[np.float64]

_EPS_ABS, _EPS_REL = 1e-9, 1e-10  # PIQP tolerances; J agrees across solvers to 1e-11 here
_KKT_LIMIT = 1e-6  # a "solved" point with a larger scaled KKT residual is a solver failure
_ACTIVE_RTOL = 1e-6  # |v| >= 1 - this counts as at the limit (interior point: ~1e-10 off)
_CACHE_SIZE = 4  # configurations whose solver (symbolic factorisation) is kept
_solver_cache: dict[tuple[Any, ...], _EpisodeQP] = {}

_INSTALL_HINT = (
    "the constrained clairvoyant optimum needs the QP solver PIQP: "
    "pip install piqp (see baselines/constrained.py for why PIQP)"
)


@dataclass(frozen=True, eq=False)
class ConstrainedSolution:
    """Exact minimum of an episode's cost within force limits (and a rattle space).

    Attributes
    ----------
    forces : ndarray, shape (T, m)
        Optimal forces ``u_0 .. u_{T-1}``, N, within ``[-max_force, max_force]`` exactly.
    states : ndarray, shape (T + 1, n)
        States ``x_0 .. x_T``, the exact simulation of ``forces``.
    stage_costs : ndarray, shape (T,)
        ``c_k`` for k = 0 .. T-1.
    total_cost, mean_cost : float
        ``J*_c = sum_k c_k`` and ``J*_c / T``.
    status : str
        Solver status (``"PIQP_SOLVED"``).
    iterations : int
        Interior-point iterations.
    solve_time : float
        Wall time after argument validation (state scale, QP values, solve, checks), s.
    limit_active : bool
        Whether any force (or rattle) limit is active at the optimum (within 1e-6 of it);
        False means ``J*_c`` equals the unconstrained ``J*``.
    n_force_active, n_rattle_active : int
        Number of (step, actuator) forces and (step, output) deflections at their limit.
    kkt_residual : float
        Largest of the relative stationarity residual, the primal violation and the
        complementarity of the scaled QP (forces per limit, states per RMS scale),
        computed from the QP data and the solver's primal-dual point.
    """

    forces: FloatArray
    states: FloatArray
    stage_costs: FloatArray
    total_cost: float
    mean_cost: float
    status: str
    iterations: int
    solve_time: float
    limit_active: bool
    n_force_active: int
    n_rattle_active: int
    kkt_residual: float


def _positive_limits(name: str, value: object, size: int, unit: str, per: str) -> FloatArray:
    """A finite positive scalar or one value per ``per``, broadcast to shape (size,)."""
    try:
        raw = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raw = None
    allowed = f"finite and > 0 {unit}, a scalar or one per {per} (shape ({size},))"
    if raw is None or isinstance(value, bool) or raw.ndim > 1 or raw.size not in (1, size):
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
    if not np.all(np.isfinite(raw)) or np.any(raw <= 0.0):
        raise ValueError(f"{name} must be {allowed}; got {value!r}")
    return np.broadcast_to(raw.reshape(-1), (size,)).astype(float)


class _Pattern:
    """A sparse matrix assembled from repeated dense blocks, in a fixed CSC pattern.

    Each block type is placed at ``count`` (row, column) offsets and contributes its
    structural nonzeros (the configuration's, so scaling by positive diagonals keeps
    them); :meth:`matrix` fills the pattern with new block values without re-sorting.
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self._rows: list[np.ndarray] = []
        self._cols: list[np.ndarray] = []
        self._parts: list[tuple[np.ndarray, np.ndarray, int]] = []

    def add(self, row0: np.ndarray, col0: np.ndarray, mask: np.ndarray) -> None:
        i, j = np.nonzero(mask)
        self._rows.append((row0[:, None] + i).ravel())
        self._cols.append((col0[:, None] + j).ravel())
        self._parts.append((i, j, row0.size))

    def finish(self) -> None:
        rows = np.concatenate(self._rows) if self._rows else np.zeros(0, dtype=int)
        cols = np.concatenate(self._cols) if self._cols else np.zeros(0, dtype=int)
        ids = sp.csc_matrix((np.arange(1, rows.size + 1, dtype=float), (rows, cols)), self.shape)
        if ids.nnz != rows.size:
            raise AssertionError("overlapping blocks in a sparse pattern")
        self._order = ids.data.astype(np.int64) - 1  # COO entry of each CSC slot
        self._indices, self._indptr = ids.indices, ids.indptr

    def matrix(self, blocks: list[np.ndarray]) -> sp.csc_matrix:
        parts = [np.tile(b[i, j], n) for b, (i, j, n) in zip(blocks, self._parts, strict=True)]
        values = np.concatenate(parts) if parts else np.zeros(0)
        return sp.csc_matrix((values[self._order], self._indices, self._indptr), self.shape)


def _nonzero(block: np.ndarray) -> np.ndarray:
    """Structural nonzeros of a block (kept by any positive diagonal scaling)."""
    return block != 0.0


class _EpisodeQP:
    """The banded QP of one configuration, and its PIQP solver reused across episodes."""

    def __init__(
        self,
        Ad: FloatArray,
        Bd: FloatArray,
        Q: FloatArray,
        R: FloatArray,
        N: FloatArray,
        steps: int,
        max_force: FloatArray,
        Cr: FloatArray | None,
        rattle: FloatArray | None,
    ) -> None:
        n, m = Bd.shape
        self.Ad, self.Bd, self.Q, self.R, self.N = Ad, Bd, Q, R, N
        self.T, self.n, self.m = steps, n, m
        self.U, self.Cr, self.r = max_force, Cr, rattle
        stage = m + n
        nz = steps * m + (steps - 1) * n
        k = np.arange(steps)
        self.v_index = (k * stage)[:, None] + np.arange(m)  # (T, m) positions of v_k
        later = np.arange(1, steps)
        xi = (later - 1) * stage + m  # first position of xi_k, k = 1 .. T-1
        self.xi_index = xi[:, None] + np.arange(n)
        self.nz = nz
        # Upper triangle of P = 2 [[R, N'], [N, Q]] per stage (xi_k precedes v_k).
        self.P = _Pattern((nz, nz))
        self.P.add(k * stage, k * stage, np.triu(_nonzero(R)))
        self.P.add(xi, xi, np.triu(_nonzero(Q)))
        self.P.add(xi, later * stage, _nonzero(N))
        self.P.finish()
        # Dynamics xi_{k+1} - As xi_k - Bs v_k = S^-1 d_k for k = 0 .. T-2 (x_0 is data).
        self.n_eq = (steps - 1) * n
        eq = np.arange(steps - 1) * n
        self.A = _Pattern((self.n_eq, nz))
        self.A.add(eq, xi, np.eye(n, dtype=bool))
        self.A.add(eq, k[:-1] * stage, _nonzero(Bd))
        self.A.add(eq[1:], xi[:-1], _nonzero(Ad))
        self.A.finish()
        self.G = None
        if Cr is not None:
            p = Cr.shape[0]
            self.G = _Pattern(((steps - 1) * p, nz))
            self.G.add(np.arange(steps - 1) * p, xi, _nonzero(Cr))
            self.G.finish()
            self.h_bound = np.ones((steps - 1) * p)
        self.x_l, self.x_u = np.full(nz, -np.inf), np.full(nz, np.inf)
        self.x_l[self.v_index], self.x_u[self.v_index] = -1.0, 1.0
        self.solver: Any = None

    def data(
        self,
        d: FloatArray,
        x0: FloatArray,
        S: FloatArray,
        linear: tuple[FloatArray, FloatArray] | None = None,
    ) -> dict[str, Any]:
        """Scaled QP data of one episode in PIQP's form (P upper triangular).

        ``linear = (a, b)`` (T, n), (T, m) adds the stage cost's terms ``2 x_k'a_k +
        2 u_k'b_k`` (the vehicles' road-height terms); ``x_0``'s is a constant.
        """
        U, Si = self.U, 1.0 / S
        Rs = U[:, None] * self.R * U[None, :]
        Qs = S[:, None] * self.Q * S[None, :]
        Ns = S[:, None] * self.N * U[None, :]
        As = Si[:, None] * self.Ad * S[None, :]
        Bs = Si[:, None] * self.Bd * U[None, :]
        out: dict[str, Any] = {"P": self.P.matrix([2.0 * Rs, 2.0 * Qs, 2.0 * Ns])}
        c = np.zeros(self.nz)
        c[self.v_index[0]] = 2.0 * (x0 @ self.N) * U  # 2 x_0'N u_0: the only term in x_0
        if linear is not None:
            a, b = linear
            c[self.v_index] += 2.0 * b * U
            c[self.xi_index] += 2.0 * a[1:] * S
        out["c"] = c
        if self.n_eq:
            out["A"] = self.A.matrix([np.eye(self.n), -Bs, -As])
            b = d[:-1] * Si
            b[0] += Si * (self.Ad @ x0)
            out["b"] = b.ravel()
        if self.G is not None:
            out["G"] = self.G.matrix([(self.Cr * S[None, :]) / self.r[:, None]])
        return out

    def solve(self, data: dict[str, Any]) -> Any:
        """Set up PIQP once per configuration, then only update values; returns the solver."""
        if self.solver is None:
            try:
                import piqp
            except ImportError as err:
                raise ImportError(_INSTALL_HINT) from err
            solver = piqp.SparseSolver()
            solver.settings.eps_abs = solver.settings.eps_duality_gap_abs = _EPS_ABS
            solver.settings.eps_rel = solver.settings.eps_duality_gap_rel = _EPS_REL
            bounds = (-self.h_bound, self.h_bound) if self.G is not None else (None, None)
            solver.setup(
                data["P"],
                data["c"],
                data.get("A"),
                data.get("b"),
                data.get("G"),
                *bounds,
                self.x_l,
                self.x_u,
            )
            self.solver = solver
        else:
            self.solver.update(**data)
        self.solver.solve()
        return self.solver

    def kkt_residual(self, data: dict[str, Any], result: Any) -> float:
        """Scaled KKT residual of PIQP's point (``Pz + c + A'y + G'(z_u - z_l) + z_b = 0``)."""
        z, Pu = result.x, data["P"]
        Pz = Pu @ z + Pu.T @ z - Pu.diagonal() * z
        terms = [Pz, data["c"], result.z_bu - result.z_bl]
        primal = [np.maximum(np.abs(z[self.v_index]) - 1.0, 0.0).ravel()]
        comp = [
            result.z_bu[self.v_index] * (1.0 - z[self.v_index]),
            result.z_bl[self.v_index] * (1.0 + z[self.v_index]),
        ]
        if self.n_eq:
            terms.append(data["A"].T @ result.y)
            primal.append(data["A"] @ z - data["b"])
        if self.G is not None:
            Gz = data["G"] @ z
            terms.append(data["G"].T @ (result.z_u - result.z_l))
            primal.append(np.maximum(np.abs(Gz) - 1.0, 0.0))
            comp += [result.z_u * (1.0 - Gz), result.z_l * (1.0 + Gz)]
        # Relative to the gradient's size, or to the Hessian's when the optimum is z = 0.
        sizes = [float(np.abs(t).max(initial=0.0)) for t in terms]
        scale = max(*sizes, float(np.abs(Pu.data).max(initial=0.0)), 1e-300)
        stationarity = float(np.abs(np.sum(terms, axis=0)).max()) / scale
        violation = max(float(np.abs(p).max(initial=0.0)) for p in primal)
        complementarity = max(float(np.abs(c).max(initial=0.0)) for c in comp) / scale
        return max(stationarity, violation, complementarity)


def _episode_qp(
    Ad: FloatArray,
    Bd: FloatArray,
    Q: FloatArray,
    R: FloatArray,
    N: FloatArray,
    steps: int,
    U: FloatArray,
    Cr: FloatArray | None,
    r: FloatArray | None,
) -> _EpisodeQP:
    """The cached QP of a configuration (same matrices, horizon and limits)."""
    arrays = (Ad, Bd, Q, R, N, U) + (() if Cr is None else (Cr, r))
    key = (steps, Bd.shape, None if Cr is None else Cr.shape, *(a.tobytes() for a in arrays))
    qp = _solver_cache.get(key)
    if qp is None:
        if len(_solver_cache) >= _CACHE_SIZE:
            _solver_cache.pop(next(iter(_solver_cache)))
        qp = _solver_cache[key] = _EpisodeQP(Ad, Bd, Q, R, N, steps, U, Cr, r)
    return qp


def _state_scale(states: FloatArray) -> FloatArray:
    """Per-state RMS, floored so an unexcited state does not get a zero scale."""
    rms = np.sqrt(np.mean(states**2, axis=0))
    top = float(rms.max())
    if not np.isfinite(top) or top == 0.0:
        return np.ones_like(rms)
    return np.maximum(rms, 1e-6 * top)


def _limits(
    max_force: object,
    rattle_space: object,
    rattle_output: object,
    default_output: FloatArray | None,
    x0: FloatArray,
    m: int,
) -> tuple[FloatArray, FloatArray | None, FloatArray | None]:
    """``(U, Cr, r)``: the force limits (m,) and the rattle rows and bounds (or None), checked.

    ``rattle_output`` defaults to ``default_output`` with ``rattle_space``; with neither a
    ValueError asks for it. ``x0`` must start inside the rattle space.
    """
    U = _positive_limits("max_force", max_force, m, "N", "actuator")
    if rattle_space is None:
        if rattle_output is not None:
            raise ValueError("rattle_output needs rattle_space (the bound on those outputs)")
        return U, None, None
    if rattle_output is None:
        if default_output is None:
            raise ValueError(
                "rattle_output is required with rattle_space: the (p, n) rows bounded by it "
                "(for the quarter car model.C[1], the suspension deflection)"
            )
        rattle_output = default_output
    Cr = as_matrix("rattle_output", rattle_output, cols=x0.shape[0])
    r = _positive_limits("rattle_space", rattle_space, Cr.shape[0], "output units", "rattle output")
    start = np.abs(Cr @ x0)
    if np.any(start > r):
        raise ValueError(
            f"rattle_space={rattle_space!r} is infeasible: x0 starts outside it "
            f"(|rattle_output @ x0| = {start.tolist()})"
        )
    return U, Cr, r


def _remaining_steps(unwrapped: Any) -> tuple[int, int]:
    """``(k, T)``: an env's present step and its episode's length; raises once it has ended."""
    k, T = unwrapped.step_index, unwrapped.n_episode_steps
    if k >= T:
        raise ValueError(f"the episode has ended (step {k} of {T}); call reset() first")
    return k, T


def _quadratic_problem(
    Ad: object,
    Bd: object,
    Q: object,
    R: object,
    N: object,
    disturbances: object,
    x0: object,
    max_force: object,
    rattle_space: object,
    rattle_output: object,
    state_scale: object,
) -> tuple[_Problem, FloatArray, float]:
    """The checked QP of a purely quadratic stage cost, its state units and its start time.

    The start time is taken after the argument checks, before the state scale (the
    solution's ``solve_time`` counts from it).
    """
    Ad, Bd, Q, R, N, d, x0 = checked_episode_problem(Ad, Bd, Q, R, N, disturbances, x0)
    n, m = Bd.shape
    U, Cr, r = _limits(max_force, rattle_space, rattle_output, None, x0, m)
    started = time.perf_counter()
    if state_scale is None:
        S = _state_scale(matrix_clairvoyant_optimum(Ad, Bd, Q, R, N, d, x0).states)
    else:
        S = _positive_limits("state_scale", state_scale, n, "state units", "state")
    W = np.block([[Q, N], [N.T, R]])

    def stage_cost(states: FloatArray, forces: FloatArray) -> FloatArray:
        z = np.hstack([states, forces])
        return np.einsum("ki,ij,kj->k", z, W, z)

    return _Problem(Ad, Bd, Q, R, N, d, x0, U, Cr, r, None, stage_cost), S, started


def constrained_clairvoyant_optimum(
    Ad: object,
    Bd: object,
    Q: object,
    R: object,
    N: object,
    disturbances: object,
    x0: object,
    max_force: object,
    *,
    rattle_space: object = None,
    rattle_output: object = None,
    state_scale: object = None,
) -> ConstrainedSolution:
    """Minimum of ``J = sum_{k=0}^{T-1} c_k`` over forces within ``max_force``: ``J*_c``.

    Subject to ``x_{k+1} = Ad x_k + Bd u_k + d_k``, ``|u_k,i| <= max_force_i`` and, with
    ``rattle_space``, ``|(rattle_output x_k)_j| <= rattle_space_j`` for k = 0 .. T-1; no
    terminal cost. Solved by PIQP (module docstring), its forces clipped exactly to the limits.

    Parameters
    ----------
    Ad, Bd, Q, R, N
        As in :func:`baselines.riccati.matrix_clairvoyant_optimum`: ``Ad`` (n, n), ``Bd``
        (n, m) state change per N, stage-cost weights with ``u`` in N.
    disturbances : array_like, shape (T, n)
        ``d_k`` in state units, T >= 1.
    x0 : array_like, shape (n,)
        Initial state.
    max_force : float or array_like, shape (m,)
        Force limit of every actuator, or one per actuator, N; finite and > 0.
    rattle_space : float or array_like, shape (p,), optional
        Bound on each rattle output, its units (m for a deflection); finite and > 0.
        None (default): no state constraint.
    rattle_output : array_like, shape (p, n) or (n,), optional
        Output rows ``Cr`` bounded by ``rattle_space``; required with it (for the quarter
        car ``model.C[1]``, the suspension deflection ``x1``).
    state_scale : array_like, shape (n,), optional
        Positive state units of the scaled QP (conditioning only, not the result).
        Default: the RMS of the episode's unconstrained optimum.

    Returns
    -------
    ConstrainedSolution
        Forces, states, costs, solver status and time, active limits, KKT residual.

    Raises
    ------
    ValueError
        For a non-positive or non-finite limit, mismatched shapes, or a rattle space the
        episode cannot satisfy (``x0`` outside it, or the solver's infeasibility status).
    RuntimeError
        When the solver fails otherwise (its status and residuals in the message).
    ImportError
        When PIQP is not installed (imported on first use only).
    """
    problem, S, started = _quadratic_problem(
        Ad, Bd, Q, R, N, disturbances, x0, max_force, rattle_space, rattle_output, state_scale
    )
    return _solve(problem, S, started, f"max_force={max_force!r}", f"{rattle_space!r}")


@dataclass(frozen=True, eq=False)
class _Problem:
    """A validated episode QP: dynamics, cost, limits, and the exact stage cost."""

    Ad: FloatArray
    Bd: FloatArray
    Q: FloatArray
    R: FloatArray
    N: FloatArray
    d: FloatArray
    x0: FloatArray
    U: FloatArray
    Cr: FloatArray | None
    r: FloatArray | None
    linear: tuple[FloatArray, FloatArray] | None
    stage_cost: Any  # (states (T, n), forces (T, m)) -> (T,)


def _solved_point(
    qp: _EpisodeQP, data: dict[str, Any], p: _Problem, limit_text: str, rattle_text: str
) -> tuple[Any, float]:
    """PIQP's result on ``data`` and its scaled KKT residual; raises on any solver failure.

    A failed solver is dropped from the cache, so the next episode sets up a fresh one.
    """
    try:
        solver = qp.solve(data)
    except ImportError:
        raise
    except Exception:
        _forget(qp)
        raise
    result, info = solver.result, solver.result.info
    status = info.status.name
    if status == "PIQP_PRIMAL_INFEASIBLE" and p.Cr is not None:
        _forget(qp)
        raise ValueError(
            f"rattle_space={rattle_text} is infeasible for this episode with "
            f"{limit_text}: no forces within the limit keep the rattle outputs "
            f"inside it (PIQP status {status} after {info.iter} iterations)"
        )
    if status != "PIQP_SOLVED" or not np.all(np.isfinite(result.x)):
        _forget(qp)
        raise RuntimeError(
            f"PIQP failed on the constrained clairvoyant QP: status {status} after "
            f"{info.iter} iterations (primal residual {info.primal_res:.2e}, dual residual "
            f"{info.dual_res:.2e})"
        )
    kkt = qp.kkt_residual(data, result)
    if kkt > _KKT_LIMIT:
        _forget(qp)
        raise RuntimeError(
            f"PIQP reported {status} but the scaled KKT residual is {kkt:.2e} "
            f"(> {_KKT_LIMIT:.0e}); refusing an inaccurate optimum"
        )
    return result, kkt


def _simulated_states(p: _Problem, forces: FloatArray) -> FloatArray:
    """``x_0 .. x_T``: the exact simulation of ``forces`` on the episode."""
    Ad, Bd, d, x0 = p.Ad, p.Bd, p.d, p.x0
    n = Bd.shape[0]
    states = np.empty((d.shape[0] + 1, n))
    states[0] = x = x0
    drive = forces @ Bd.T + d
    AdT = Ad.T
    for k in range(d.shape[0]):
        states[k + 1] = x = x @ AdT + drive[k]
    return states


def _rattle_active_count(p: _Problem, states: FloatArray, status: str, kkt: float) -> int:
    """How many (step, output) deflections are at the rattle limit; raises if any is beyond."""
    Cr, r = p.Cr, p.r
    n_rattle = 0
    if Cr is not None:
        ratio = np.abs(states[:-1] @ Cr.T) / r
        worst = float(ratio.max())
        if worst > 1.0 + 1e-6:
            raise RuntimeError(
                f"the solved forces leave the rattle space by {worst - 1.0:.2e} of it; "
                f"PIQP status {status}, KKT residual {kkt:.2e}"
            )
        n_rattle = int(np.count_nonzero(ratio >= 1.0 - _ACTIVE_RTOL))
    return n_rattle


def _solve(
    p: _Problem, S: FloatArray, started: float, limit_text: str, rattle_text: str
) -> ConstrainedSolution:
    """Solve ``p`` with PIQP (cached per configuration), check it, simulate its forces."""
    d, U = p.d, p.U
    qp = _episode_qp(p.Ad, p.Bd, p.Q, p.R, p.N, d.shape[0], U, p.Cr, p.r)
    data = qp.data(d, p.x0, S, p.linear)
    result, kkt = _solved_point(qp, data, p, limit_text, rattle_text)
    info = result.info
    status = info.status.name
    v = result.x[qp.v_index]
    # Interior points approach the bounds from inside; clipping makes the limit exact
    # and keeps the forces feasible however the solver rounded.
    forces = np.clip(v, -1.0, 1.0) * U
    states = _simulated_states(p, forces)
    n_rattle = _rattle_active_count(p, states, status, kkt)
    n_force = int(np.count_nonzero(np.abs(v) >= 1.0 - _ACTIVE_RTOL))
    stage = p.stage_cost(states[:-1], forces)
    total = float(stage.sum())
    elapsed = time.perf_counter() - started
    return ConstrainedSolution(
        forces=frozen(forces),
        states=frozen(states),
        stage_costs=frozen(stage),
        total_cost=total,
        mean_cost=total / d.shape[0],
        status=status,
        iterations=int(info.iter),
        solve_time=elapsed,
        limit_active=n_force + n_rattle > 0,
        n_force_active=n_force,
        n_rattle_active=n_rattle,
        kkt_residual=kkt,
    )


def _forget(qp: _EpisodeQP) -> None:
    """Drop a solver after a failure, so the next episode starts from a fresh setup."""
    for key, value in list(_solver_cache.items()):
        if value is qp:
            del _solver_cache[key]


def constrained_plan(
    env: Any, *, max_force: object = None, rattle_space: object = None
) -> ConstrainedSolution:
    """``J*_c`` of the quarter-car env's current episode from its present state and step.

    Uses the env's exact model, its stage cost (``env.unwrapped.cost_matrices()``) and
    the episode's remaining disturbances, as :func:`baselines.riccati.matrix_clairvoyant_optimum`
    does for the unconstrained ``J*``.

    Parameters
    ----------
    env : gymnasium.Env
        A reset ``QuarterCar-v0`` env (or a wrapper of one).
    max_force : float, optional
        Force limit, N; default the env's own ``config.max_force``.
    rattle_space : float, optional
        Bound on the suspension deflection ``|x1|`` (the model's output row ``C[1]``), m;
        None (default): none. ``env.unwrapped.config.rattle_space`` is the env's
        bump-stop clearance.

    Returns
    -------
    ConstrainedSolution
        As :func:`constrained_clairvoyant_optimum`; step 0 of it is the env's present step.
    """
    unwrapped = env.unwrapped
    model = unwrapped.model
    Q, N, R = unwrapped.cost_matrices()
    k, T = _remaining_steps(unwrapped)
    d = unwrapped.episode_inputs.disturbance[k:T]
    limit = unwrapped.config.max_force if max_force is None else max_force
    output = None if rattle_space is None else model.C[1:2]
    return constrained_clairvoyant_optimum(
        model.Ad,
        model.Bd,
        Q,
        R,
        N,
        d,
        unwrapped.state,
        limit,
        rattle_space=rattle_space,
        rattle_output=output,
    )


# ----- the vehicle family ----------------------------------------------------------------
def _vehicle_problem(
    model: Any,
    disturbances: object,
    heights: object,
    x0: object,
    max_force: object,
    rattle_space: object,
    rattle_output: object,
    state_scale: object,
) -> tuple[_Problem, FloatArray, float]:
    """The checked QP of a vehicle's episode (road-height terms linear), state units, start.

    The episode is checked by its unconstrained optimum, whose states also give the
    default state units; the start time is taken after the argument checks.
    """
    from baselines.control import clairvoyant_optimum as vehicle_optimum
    from baselines.control import stage_costs

    reference = vehicle_optimum(model, disturbances, heights, x0)  # validates the episode
    v = model.vehicle
    n, m = v.n_states, v.n_inputs
    d = np.asarray(disturbances, dtype=float)
    r_road = np.asarray(heights, dtype=float)
    start = reference.states[0]
    susp = v.C[list(v.outputs_of_kind("susp_defl"))]
    U, Cr, r = _limits(max_force, rattle_space, rattle_output, susp, start, m)
    started = time.perf_counter()
    if state_scale is None:
        S = _state_scale(reference.states)
    else:
        S = _positive_limits("state_scale", state_scale, n, "state units", "state")
    linear = (r_road @ model.Sxr.T, r_road @ model.Sur.T)

    def stage_cost(states: FloatArray, forces: FloatArray) -> FloatArray:
        return stage_costs(model, states, forces, r_road)

    problem = _Problem(model.Ad, model.Bd, model.Q, model.R, model.N, d, start, U, Cr, r,
                       linear, stage_cost)  # fmt: skip
    return problem, S, started


def vehicle_constrained_optimum(
    model: Any,
    disturbances: object,
    heights: object,
    x0: object,
    max_force: object,
    *,
    rattle_space: object = None,
    rattle_output: object = None,
    state_scale: object = None,
) -> ConstrainedSolution:
    """``J*_c`` of a vehicle's episode: the minimum of its cost within the force limits.

    The cost is the vehicle's stage cost with its road-height terms,
    ``c_k = x'Qx + 2x'Nu + u'Ru + 2x'Sxr r_k + 2u'Sur r_k + r_k'Srr r_k``
    (:mod:`baselines.control`), so the QP gains the linear terms ``a_k = Sxr r_k``
    on the states and ``b_k = Sur r_k`` on the forces; otherwise it is the QP of
    :func:`constrained_clairvoyant_optimum` (same solver, scaling and checks), one limit
    per actuator. Without binding limits it is the unconstrained ``J*`` of
    :func:`baselines.control.clairvoyant_optimum`.

    Parameters
    ----------
    model : VehicleModel
        ``env.unwrapped.vehicle_model``.
    disturbances : array_like, shape (T, n)
        ``d_k`` (``episode_inputs.disturbance[:T]``).
    heights : array_like, shape (T, q)
        Road heights under the contacts (``episode_inputs.height[:T]``), m.
    x0 : array_like, shape (n,)
        Initial state.
    max_force : float or array_like, shape (m,)
        Limit of every actuator or one per actuator (``config.max_forces``), N.
    rattle_space : float or array_like, optional
        Bound on each rattle output (m); None (default): none.
    rattle_output : array_like, shape (p, n), optional
        Rows bounded by ``rattle_space``; default the vehicle's suspension deflections.
    state_scale : array_like, shape (n,), optional
        As in :func:`constrained_clairvoyant_optimum`.

    Returns
    -------
    ConstrainedSolution
        ``stage_costs`` include the road-height terms.
    """
    problem, S, started = _vehicle_problem(
        model, disturbances, heights, x0, max_force, rattle_space, rattle_output, state_scale
    )
    return _solve(problem, S, started, f"max_force={max_force!r}", f"{rattle_space!r}")


def vehicle_constrained_plan(
    env: Any, *, max_force: object = None, rattle_space: object = None
) -> ConstrainedSolution:
    """``J*_c`` of a vehicle env's current episode from its present state and step.

    ``max_force`` defaults to the env's ``config.max_forces``; ``rattle_space`` bounds
    every suspension deflection (m; None: no state constraint).
    """
    unwrapped = env.unwrapped
    k, T = _remaining_steps(unwrapped)
    inputs = unwrapped.episode_inputs
    limit = unwrapped.config.max_forces if max_force is None else max_force
    return vehicle_constrained_optimum(
        unwrapped.vehicle_model,
        inputs.disturbance[k:T],
        inputs.height[k:T],
        unwrapped.state,
        limit,
        rattle_space=rattle_space,
    )
