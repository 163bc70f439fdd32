"""Tests for the LQ syntheses on plain matrices: baselines.lq (the paper's Theorem 1),
baselines.riccati (the discrete LQR and the clairvoyant optimum) and the tests' reference
discrete laws (lq_reference.py)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
import pytest
import scipy.linalg as sla
from lq_reference import average_cost, discrete_full_information, preview_lq

from baselines import riccati
from baselines.lq import (
    continuous_lq,
    exact_feedforward,
    published_feedforward,
    published_gain,
)
from baselines.riccati import discrete_lqr, matrix_clairvoyant_optimum

MS, MU, KS, KT, BS, BT = 972.2, 113.6, 42719.6, 101115.0, 1095.0, 14.6
DT = 0.01  # s, sampling step of the discrete tests
M_ROAD = 200  # harmonics of the road exosystem
ROAD_AMPLITUDE = 0.01  # m/s velocity amplitude per harmonic


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


def _harmonic_exosystem(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    omegas = np.arange(1, m + 1) * 2.0 * np.pi * 20.0 / 400.0
    G = np.block([[np.zeros((m, m)), np.eye(m)], [-np.diag(omegas**2), np.zeros((m, m))]])
    F = np.concatenate([np.zeros(m), np.ones(m)])[np.newaxis, :]
    return omegas, G, F


def _zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n, k = B.shape
    big = np.zeros((n + k, n + k))
    big[:n, :n], big[:n, n:] = A, B
    E = sla.expm(big * dt)
    return E[:n, :n], E[:n, n:]


def _exo_zoh(A, D, G, F, dt) -> tuple[np.ndarray, np.ndarray]:
    """Gamma (top-right block) and Phi of expm([[A, D F], [0, G]] dt)."""
    n, q = A.shape[0], G.shape[0]
    big = np.zeros((n + q, n + q))
    big[:n, :n], big[:n, n:], big[n:, n:] = A, D @ F, G
    E = sla.expm(big * dt)
    return E[:n, n:], E[n:, n:]


@dataclass
class Car:
    A: np.ndarray
    B: np.ndarray
    D: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    N: np.ndarray
    omegas: np.ndarray
    G: np.ndarray
    F: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    Bp: np.ndarray
    Gamma: np.ndarray
    Phi: np.ndarray


@pytest.fixture(scope="module")
def car() -> Car:
    A = np.array(
        [
            [0, 0, 1, -1],
            [0, 0, 0, 1],
            [-KS / MS, 0, -BS / MS, BS / MS],
            [KS / MU, -KT / MU, BS / MU, -(BT + BS) / MU],
        ]
    )
    B = np.array([[0], [0], [1 / MS], [-1 / MU]])
    D = np.array([[0], [-1], [0], [BT / MU]])
    C = np.array([[-KS / MS, 0, -BS / MS, BS / MS], [1, 0, 0, 0], [0, 1, 0, 0]])
    Du = np.array([[1 / MS], [0], [0]])
    W, r = np.eye(3), 1e-6
    omegas, G, F = _harmonic_exosystem(M_ROAD)
    Ad, Bd = _zoh(A, B, DT)
    _, Bp = _zoh(A, D, DT)
    Gamma, Phi = _exo_zoh(A, D, G, F, DT)
    return Car(
        A=A,
        B=B,
        D=D,
        Q=C.T @ W @ C,
        R=Du.T @ W @ Du + r,
        N=C.T @ W @ Du,
        omegas=omegas,
        G=G,
        F=F,
        Ad=Ad,
        Bd=Bd,
        Bp=Bp,
        Gamma=Gamma,
        Phi=Phi,
    )


def _road(omegas: np.ndarray, steps: int, seed: int) -> np.ndarray:
    """Exosystem states w_k = [xi, dxi] at t = k DT, shape (steps, 2m), random phases."""
    phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, omegas.size)
    arg = omegas * (np.arange(steps) * DT)[:, np.newaxis] + phase
    return np.hstack([ROAD_AMPLITUDE / omegas * np.sin(arg), ROAD_AMPLITUDE * np.cos(arg)])


def _rollout(car: Car, K, feedforward, d, x0) -> float:
    """Total cost of u_k = -K x_k - feedforward_k on x_{k+1} = Ad x + Bd u + d_k."""
    xs, us, x = np.empty_like(d), np.empty((d.shape[0], K.shape[0])), x0
    for k in range(d.shape[0]):
        xs[k] = x
        us[k] = u = -K @ x - feedforward[k]
        x = car.Ad @ x + car.Bd @ u + d[k]
    cost = np.einsum("ki,ij,kj->k", xs, car.Q, xs) + np.einsum("ki,ij,kj->k", us, car.R, us)
    return float((cost + 2.0 * np.einsum("ki,ij,kj->k", xs, car.N, us)).sum())


# ----------------------------------------------------------------------------- continuous


@pytest.mark.parametrize("alpha", [0.0, 0.5, 2.0])
def test_riccati_residual_gain_and_poles(car: Car, alpha: float) -> None:
    lq = continuous_lq(car.A, car.B, car.Q, car.R, car.N, alpha)
    Rinv_Nt = np.linalg.solve(car.R, car.N.T)
    At = car.A - car.B @ Rinv_Nt + alpha * np.eye(4)
    S = car.B @ np.linalg.solve(car.R, car.B.T)
    Qt = car.Q - car.N @ Rinv_Nt
    terms = [At.T @ lq.P, lq.P @ At, -lq.P @ S @ lq.P, Qt]
    assert np.linalg.norm(sum(terms)) <= 1e-9 * sum(np.linalg.norm(t) for t in terms)
    assert np.allclose(lq.K, np.linalg.solve(car.R, car.B.T @ lq.P + car.N.T), rtol=1e-12)
    assert np.all(lq.poles.real < -alpha)
    assert np.allclose(
        np.sort_complex(lq.poles), np.sort_complex(sla.eigvals(car.A - car.B @ lq.K))
    )
    assert np.linalg.eigvalsh(lq.P).min() > 0 and lq.alpha == alpha


def test_continuous_scalar_closed_form() -> None:
    a, b, q, r, alpha = 0.7, 2.0, 3.0, 0.5, 0.4
    lq = continuous_lq([[a]], [b], [[q]], r, alpha=alpha)
    p = r * (a + alpha + np.sqrt((a + alpha) ** 2 + b**2 * q / r)) / b**2
    assert lq.P[0, 0] == pytest.approx(p, rel=1e-12)
    assert lq.K[0, 0] == pytest.approx(b * p / r, rel=1e-12)
    assert lq.poles[0].real == pytest.approx(a - b**2 * p / r, rel=1e-12)


def test_continuous_cross_term_equals_transformed_problem(car: Car) -> None:
    Rinv_Nt = np.linalg.solve(car.R, car.N.T)
    with_n = continuous_lq(car.A, car.B, car.Q, car.R, car.N, 1.0)
    plain = continuous_lq(car.A - car.B @ Rinv_Nt, car.B, car.Q - car.N @ Rinv_Nt, car.R, None, 1.0)
    assert _rel(with_n.P, plain.P) <= 1e-9
    assert _rel(with_n.K, plain.K + Rinv_Nt) <= 1e-9


@pytest.mark.parametrize("alpha", [0.0, 1.0])
def test_exact_feedforward_solves_sylvester(car: Car, alpha: float) -> None:
    full = exact_feedforward(car.A, car.B, car.D, car.G, car.F, car.Q, car.R, car.N, alpha)
    Ac = (car.A - car.B @ full.K).T + alpha * np.eye(4)
    terms = [Ac @ full.P2, full.P2 @ (car.G + alpha * np.eye(2 * M_ROAD)), full.P1 @ car.D @ car.F]
    assert np.linalg.norm(sum(terms)) <= 1e-9 * sum(np.linalg.norm(t) for t in terms)
    dense = sla.solve_sylvester(Ac, car.G + alpha * np.eye(2 * M_ROAD), -terms[2])
    assert _rel(full.P2, dense) <= 1e-9
    assert _rel(full.Kw, np.linalg.solve(car.R, car.B.T @ full.P2)) <= 1e-12
    assert full.Kw.shape == (1, 2 * M_ROAD) and full.exists and full.finite_horizon_limit


def test_exact_feedforward_reuses_lq_and_handles_unstructured_exosystem(car: Car) -> None:
    m = 6
    _, G, F = _harmonic_exosystem(m)
    perm = np.arange(2 * m).reshape(2, m).T.ravel()  # interleaved (xi_j, dxi_j) ordering
    lq = continuous_lq(car.A, car.B, car.Q, car.R, car.N, 0.5)
    blocks = exact_feedforward(car.A, car.B, car.D, G, F, car.Q, car.R, car.N, 0.5, lq=lq)
    dense = exact_feedforward(
        car.A, car.B, car.D, G[np.ix_(perm, perm)], F[:, perm], car.Q, car.R, car.N, 0.5
    )
    assert blocks.K is lq.K
    assert _rel(dense.P2, blocks.P2[:, perm]) <= 1e-9
    # Odd-sized exosystem (decaying road velocity) against scipy directly.
    decay = exact_feedforward(car.A, car.B, car.D, [[-0.5]], [[1.0]], car.Q, car.R, car.N, lq=None)
    Ac = (car.A - car.B @ decay.K).T
    assert _rel(decay.P2, sla.solve_sylvester(Ac, [[-0.5]], -decay.P1 @ car.D)) <= 1e-12


def test_existence_flags(car: Car) -> None:
    args = (car.A, car.B, car.D, car.G, car.F, car.Q, car.R, car.N)
    fast = exact_feedforward(*args, alpha=4.0)
    assert fast.exists and not fast.finite_horizon_limit  # some Re(pole) > -2 alpha = -8
    assert np.all(fast.poles.real < -4.0)
    # Scalar plant whose pole + 2 alpha is 0 against a w = 0 harmonic: P2 does not exist.
    a, alpha = -1.0, 1.0
    lq = continuous_lq([[a]], [1.0], [[1.0]], 1.0, alpha=alpha)
    assert lq.poles[0].real == pytest.approx(-2.0 * alpha)
    with pytest.raises(ValueError, match="no P2"):
        exact_feedforward(
            [[a]],
            [1.0],
            [1.0],
            np.zeros((2, 2)) + [[0, 1], [0, 0]],
            [0, 1],
            [[1.0]],
            1.0,
            alpha=alpha,
        )


def test_published_form_matches_exact_only_at_zero_decay(car: Car) -> None:
    cost = (car.Q, car.R, car.N)
    for alpha in (0.0, 1.0):
        exact = exact_feedforward(car.A, car.B, car.D, car.G, car.F, *cost, alpha=alpha)
        pub = published_feedforward(car.A, car.B, car.D, car.omegas, *cost, alpha=alpha)
        assert pub.P2.shape == pub.P3.shape == (M_ROAD, 4)
        for t in (0.0, 3.7):
            diff = _rel(published_gain(pub, t), exact.Kw)
            assert diff <= 1e-9 if alpha == 0.0 else diff > 1e-2
    assert _rel(published_gain(pub, 2.0), np.exp(-2.0) * published_gain(pub, 0.0)) <= 1e-14


# ----------------------------------------------------------------------------- discrete


@pytest.mark.parametrize("gamma", [1.0, 0.9])
def test_discrete_scalar_closed_form(gamma: float) -> None:
    a, b, q, r = 1.2, 0.5, 2.0, 0.3
    lq = discrete_lqr([[a]], [b], [[q]], r, gamma=gamma)
    ga, gb = np.sqrt(gamma) * a, np.sqrt(gamma) * b
    lin = r * (1.0 - ga**2) - q * gb**2
    p = (-lin + np.sqrt(lin**2 + 4.0 * gb**2 * q * r)) / (2.0 * gb**2)
    assert lq.P[0, 0] == pytest.approx(p, rel=1e-12)
    assert lq.K[0, 0] == pytest.approx(gamma * a * b * p / (r + gamma * b**2 * p), rel=1e-12)
    assert lq.poles[0] == pytest.approx(a - b * lq.K[0, 0], rel=1e-12)


@pytest.mark.parametrize("gamma", [1.0, 0.95])
def test_discrete_riccati_residual_and_cross_term(car: Car, gamma: float) -> None:
    lq = discrete_lqr(car.Ad, car.Bd, car.Q, car.R, car.N, gamma)
    Ad, Bd, P = car.Ad, car.Bd, lq.P
    L = gamma * Ad.T @ P @ Bd + car.N
    gain = np.linalg.solve(car.R + gamma * Bd.T @ P @ Bd, L.T)
    terms = [car.Q, gamma * Ad.T @ P @ Ad, -L @ gain, -P]
    assert np.linalg.norm(sum(terms)) <= 1e-9 * sum(np.linalg.norm(t) for t in terms)
    assert _rel(lq.K, gain) <= 1e-12 and np.all(np.sqrt(gamma) * np.abs(lq.poles) < 1)
    Rinv_Nt = np.linalg.solve(car.R, car.N.T)
    plain = discrete_lqr(Ad - Bd @ Rinv_Nt, Bd, car.Q - car.N @ Rinv_Nt, car.R, gamma=gamma)
    assert _rel(lq.P, plain.P) <= 1e-9 and _rel(lq.K, plain.K + Rinv_Nt) <= 1e-9


def test_average_cost_scalar_closed_form() -> None:
    a, b, q, r, n, k, w = 0.9, 0.5, 2.0, 0.3, 0.1, 0.8, 0.7
    acl = a - b * k
    expected = (q - 2.0 * n * k + r * k**2) * w / (1.0 - acl**2)
    got = average_cost([[a]], [b], [[k]], [[q]], r, [n], noise_cov=[[w]])
    assert got == pytest.approx(expected, rel=1e-12)


def test_lqr_gain_minimises_average_cost(car: Car) -> None:
    rng = np.random.default_rng(7)
    noise = rng.normal(size=(4, 4)) * 1e-3
    W = noise @ noise.T + 1e-8 * np.eye(4)
    lq = discrete_lqr(car.Ad, car.Bd, car.Q, car.R, car.N)
    best = average_cost(car.Ad, car.Bd, lq.K, car.Q, car.R, car.N, noise_cov=W)
    assert best == pytest.approx(np.trace(lq.P @ W), rel=1e-9)
    scale = 1e-3 * np.abs(lq.K)
    directions = [sign * np.eye(4)[[j]] for j in range(4) for sign in (1.0, -1.0)]
    directions += [rng.normal(size=(1, 4)) for _ in range(20)]
    for direction in directions:
        worse = average_cost(
            car.Ad, car.Bd, lq.K + scale * direction, car.Q, car.R, car.N, noise_cov=W
        )
        assert worse > best * (1.0 + 1e-12)


def _brute_force(Ad, Bd, Q, R, N, d, x0) -> tuple[np.ndarray, float]:
    """Minimize sum_k c_k as one stacked quadratic in all inputs u_0..u_{T-1}, shape (T, nu)."""
    (steps, n), nu = d.shape, Bd.shape[1]
    Sx, Su = np.zeros((steps, n, n)), np.zeros((steps, n, steps * nu))
    Sd = np.zeros((steps, n, steps * n))
    Sx[0] = np.eye(n)
    for k in range(1, steps):  # x_k = Ad x_{k-1} + Bd u_{k-1} + d_{k-1}
        Sx[k], Su[k], Sd[k] = Ad @ Sx[k - 1], Ad @ Su[k - 1], Ad @ Sd[k - 1]
        Su[k][:, (k - 1) * nu : k * nu] += Bd
        Sd[k][:, (k - 1) * n : k * n] += np.eye(n)
    Su = Su.reshape(steps * n, steps * nu)
    c0 = (Sx @ x0).ravel() + Sd.reshape(steps * n, -1) @ d.ravel()
    Qb, Nb, Rb = (np.kron(np.eye(steps), M) for M in (Q, N, R))
    hess = Su.T @ Qb @ Su + Su.T @ Nb + Nb.T @ Su + Rb
    u = np.linalg.solve(hess, -(Su.T @ Qb + Nb.T) @ c0)
    x = c0 + Su @ u
    return u.reshape(steps, nu), float(x @ Qb @ x + 2.0 * x @ Nb @ u + u @ Rb @ u)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clairvoyant_matches_brute_force(car: Car, seed: int) -> None:
    rng = np.random.default_rng(seed)
    d, x0 = rng.normal(size=(30, 4)) * 1e-3, rng.normal(size=4) * 1e-2
    sol = matrix_clairvoyant_optimum(car.Ad, car.Bd, car.Q, car.R, car.N, d, x0)
    u, cost = _brute_force(car.Ad, car.Bd, car.Q, car.R, car.N, d, x0)
    assert sol.forces.shape == (30,) and _rel(sol.forces, u[:, 0]) <= 1e-7
    assert sol.total_cost == pytest.approx(cost, rel=1e-8)
    assert sol.total_cost == pytest.approx(sol.stage_costs.sum(), rel=1e-12)
    assert sol.mean_cost == pytest.approx(cost / 30, rel=1e-8)
    assert np.allclose(
        sol.states[1:], sol.states[:-1] @ car.Ad.T + np.outer(sol.forces, car.Bd) + d
    )


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_clairvoyant_is_a_lower_bound(car: Car, seed: int) -> None:
    rng = np.random.default_rng(seed)
    steps = 600
    w = _road(car.omegas, steps, seed)
    d, x0 = w @ car.Gamma.T, rng.normal(size=4) * 1e-2
    sol = matrix_clairvoyant_optimum(car.Ad, car.Bd, car.Q, car.R, car.N, d, x0)
    lq = discrete_lqr(car.Ad, car.Bd, car.Q, car.R, car.N)
    full = discrete_full_information(car.Ad, car.Bd, car.Gamma, car.Phi, car.Q, car.R, car.N)
    assert sol.total_cost <= _rollout(car, lq.K, np.zeros((steps, 1)), d, x0)
    assert sol.total_cost <= _rollout(car, full.K, w @ full.Kw.T, d, x0)
    open_loop = np.zeros((1, 4))
    for _ in range(5):
        forces = sol.forces + rng.normal(size=steps) * 1e-2 * np.abs(sol.forces).max()
        assert sol.total_cost < _rollout(car, open_loop, -forces[:, None], d, x0)


def test_full_information_beats_lqr_and_nears_clairvoyant(car: Car) -> None:
    full = discrete_full_information(car.Ad, car.Bd, car.Gamma, car.Phi, car.Q, car.R, car.N)
    Acl_t = (car.Ad - car.Bd @ full.K).T
    terms = [full.Pxw, -Acl_t @ full.P @ car.Gamma, -Acl_t @ full.Pxw @ car.Phi]
    assert np.linalg.norm(sum(terms)) <= 1e-9 * sum(np.linalg.norm(t) for t in terms)
    steps = 6000
    w = _road(car.omegas, steps, 11)
    d, x0 = w @ car.Gamma.T, np.zeros(4)
    lq = discrete_lqr(car.Ad, car.Bd, car.Q, car.R, car.N)
    lqr_mean = _rollout(car, lq.K, np.zeros((steps, 1)), d, x0) / steps
    full_mean = _rollout(car, full.K, w @ full.Kw.T, d, x0) / steps
    best = matrix_clairvoyant_optimum(car.Ad, car.Bd, car.Q, car.R, car.N, d, x0).mean_cost
    assert best <= full_mean < lqr_mean
    assert full_mean <= 1.01 * best


def test_discrete_full_information_dense_stein_path(car: Car) -> None:
    m = 5
    _, G, F = _harmonic_exosystem(m)
    Gamma, Phi = _exo_zoh(car.A, car.D, G, F, DT)
    perm = np.arange(2 * m).reshape(2, m).T.ravel()
    cost = (car.Q, car.R, car.N, 0.97)
    blocks = discrete_full_information(car.Ad, car.Bd, Gamma, Phi, *cost)
    dense = discrete_full_information(
        car.Ad, car.Bd, Gamma[:, perm], Phi[np.ix_(perm, perm)], *cost
    )
    assert (
        _rel(dense.Kw, blocks.Kw[:, perm]) <= 1e-9 and _rel(dense.Pxw, blocks.Pxw[:, perm]) <= 1e-9
    )


def test_discrete_full_information_converges_to_continuous(car: Car) -> None:
    m = 20
    _, G, F = _harmonic_exosystem(m)
    cont = exact_feedforward(car.A, car.B, car.D, G, F, car.Q, car.R, car.N)
    errors = []
    for dt in (1e-3, 1e-4):
        Ad, Bd = _zoh(car.A, car.B, dt)
        Gamma, Phi = _exo_zoh(car.A, car.D, G, F, dt)
        disc = discrete_full_information(Ad, Bd, Gamma, Phi, car.Q, car.R, car.N)
        errors.append(max(_rel(disc.K, cont.K), _rel(disc.Kw, cont.Kw)))
    assert errors[1] <= 1e-2 and errors[1] <= errors[0] / 5.0  # first-order in dt


def test_preview_lq(car: Car) -> None:
    cost = (car.Q, car.R, car.N)
    lq = discrete_lqr(car.Ad, car.Bd, *cost)
    none = preview_lq(car.Ad, car.Bd, car.Bp, *cost, horizon=0)
    assert none.Kp.shape == (0, 1) and np.array_equal(none.K, lq.K)
    # Consistent discrete road: d_k = Bp v_k with v_k = F w_k, i.e. Gamma = Bp F.
    full = discrete_full_information(car.Ad, car.Bd, car.Bp @ car.F, car.Phi, *cost)
    long = preview_lq(car.Ad, car.Bd, car.Bp, *cost, horizon=3000)
    powers = np.empty((3000, 2 * M_ROAD))
    powers[0] = car.F[0]
    for i in range(1, 3000):
        powers[i] = powers[i - 1] @ car.Phi
    assert _rel(long.Kp.T @ powers, full.Kw) <= 1e-9  # sum_i Kp_i F Phi^i = Kw
    steps, horizons = 3000, [0, 50, 400]
    w = _road(car.omegas, steps + max(horizons), 21)
    v = w @ car.F[0]
    d, x0 = np.outer(v[:steps], car.Bp[:, 0]), np.zeros(4)
    costs = []
    for horizon in horizons:
        law = preview_lq(car.Ad, car.Bd, car.Bp, *cost, horizon=horizon)
        windows = np.lib.stride_tricks.sliding_window_view(v, max(horizon, 1))[:steps]
        costs.append(_rollout(car, law.K, windows[:, :horizon] @ law.Kp, d, x0))
    assert costs[0] == _rollout(car, lq.K, np.zeros((steps, 1)), d, x0)
    # On one deterministic road monotonicity in H is not a theorem (H = 1 -> 2 can rise by
    # ~1e-4 here), so only widely separated horizons are compared; see the white-road test.
    full_cost = _rollout(car, full.K, w[:steps] @ full.Kw.T, d, x0)
    assert costs[0] > 1.2 * costs[1] and costs[1] > costs[2] and costs[2] <= 1.001 * full_cost


def test_preview_expected_cost_on_white_road_decreases_with_horizon(car: Car) -> None:
    """Exact average cost for i.i.d. unit-variance v, from a shift-register augmentation."""
    cost = (car.Q, car.R, car.N)
    lq = discrete_lqr(car.Ad, car.Bd, *cost)
    hess = (car.R + car.Bd.T @ lq.P @ car.Bd)[0, 0]
    previous = average_cost(car.Ad, car.Bd, lq.K, *cost, noise_cov=car.Bp @ car.Bp.T)
    for horizon in (1, 2, 3, 5, 10, 50, 200):
        law = preview_lq(car.Ad, car.Bd, car.Bp, *cost, horizon=horizon)
        size = 4 + horizon  # z_k = [x_k, v_k .. v_{k+H-1}]; v_{k+H} arrives as noise
        Az, Bz, Qz, Nz, Wz = (
            np.zeros(s) for s in ((size, size), (size, 1), (size, size), (size, 1), (size, size))
        )
        Az[:4, :4], Az[:4, 4], Az[4:-1, 5:] = car.Ad, car.Bp[:, 0], np.eye(horizon - 1)
        Bz[:4], Qz[:4, :4], Nz[:4], Wz[-1, -1] = car.Bd, car.Q, car.N, 1.0
        Kz = np.hstack([law.K, law.Kp.T])
        expected = average_cost(Az, Bz, Kz, Qz, car.R, Nz, noise_cov=Wz)
        closed_form = (car.Bp.T @ lq.P @ car.Bp)[0, 0] - hess * np.sum(law.Kp**2)
        assert expected == pytest.approx(closed_form, rel=1e-9)
        assert expected < previous
        previous = expected


def test_preview_cross_term_equals_transformed_problem(car: Car) -> None:
    Rinv_Nt = np.linalg.solve(car.R, car.N.T)
    args = (car.Q - car.N @ Rinv_Nt, car.R, None)
    with_n = preview_lq(car.Ad, car.Bd, car.Bp, car.Q, car.R, car.N, horizon=50, gamma=0.98)
    plain = preview_lq(car.Ad - car.Bd @ Rinv_Nt, car.Bd, car.Bp, *args, horizon=50, gamma=0.98)
    assert _rel(with_n.Kp, plain.Kp) <= 1e-9 and _rel(with_n.K, plain.K + Rinv_Nt) <= 1e-9


def test_multi_input_plant() -> None:
    """Two inputs exercise the non-scalar branches (batched solves, (T, nu) forces)."""
    rng = np.random.default_rng(42)
    A = rng.normal(size=(3, 3)) - 1.5 * np.eye(3)
    B, D = rng.normal(size=(3, 2)), rng.normal(size=(3, 1))
    C, Du = rng.normal(size=(2, 3)), rng.normal(size=(2, 2))
    Q, N, R = C.T @ C, C.T @ Du, Du.T @ Du + 0.1 * np.eye(2)
    _, G, F = _harmonic_exosystem(4)
    full = exact_feedforward(A, B, D, G, F, Q, R, N, alpha=0.3)
    Ac = (A - B @ full.K).T + 0.3 * np.eye(3)
    residual = Ac @ full.P2 + full.P2 @ (G + 0.3 * np.eye(8)) + full.P1 @ D @ F
    assert full.Kw.shape == (2, 8) and np.linalg.norm(residual) <= 1e-9 * np.linalg.norm(full.P2)
    Ad, Bd = _zoh(A, B, 0.05)
    Gamma, Phi = _exo_zoh(A, D, G, F, 0.05)
    assert discrete_full_information(Ad, Bd, Gamma, Phi, Q, R, N).Kw.shape == (2, 8)
    assert preview_lq(Ad, Bd, _zoh(A, D, 0.05)[1], Q, R, N, horizon=7).Kp.shape == (7, 2)
    d, x0 = rng.normal(size=(25, 3)), rng.normal(size=3)
    sol = matrix_clairvoyant_optimum(Ad, Bd, Q, R, N, d, x0)
    u, cost = _brute_force(Ad, Bd, Q, R, N, d, x0)
    assert sol.forces.shape == (25, 2) and _rel(sol.forces, u) <= 1e-8
    assert sol.total_cost == pytest.approx(cost, rel=1e-9)


def test_clairvoyant_gain_sequence_is_cached(car: Car) -> None:
    riccati.clear_gain_cache()
    d = np.random.default_rng(0).normal(size=(50, 4)) * 1e-3
    first = matrix_clairvoyant_optimum(car.Ad, car.Bd, car.Q, car.R, car.N, d, np.zeros(4))
    assert len(riccati._gain_cache) == 1
    second = matrix_clairvoyant_optimum(car.Ad, car.Bd, car.Q, car.R, car.N, 2 * d, np.zeros(4))
    assert len(riccati._gain_cache) == 1
    assert np.allclose(second.forces, 2 * first.forces, rtol=1e-12, atol=0)


# ----------------------------------------------------------------------------- validation

_A1, _B1, _Q1, _R1 = [[0.5]], [1.0], [[1.0]], 1.0
_G2, _F2 = [[0.0, 1.0], [-1.0, 0.0]], [0.0, 1.0]
_LQ0 = partial(continuous_lq, _A1, _B1, _Q1, _R1)
_FF = partial(exact_feedforward, _A1, _B1)
_PUB = partial(published_feedforward, _A1, _B1)
_AVG = partial(average_cost, _A1, _B1)
_CLAIR = partial(matrix_clairvoyant_optimum, _A1, _B1, _Q1, _R1, None)
_PREVIEW = partial(preview_lq, _A1, _B1)

_BAD_INPUTS = [
    (partial(continuous_lq, [[1, 2]], _B1, _Q1, _R1), ValueError, r"A must have shape \(2, any\)"),
    (partial(continuous_lq, [[1j]], _B1, _Q1, _R1), TypeError, "A must be a real numeric"),
    (partial(continuous_lq, _A1, [1, 2], _Q1, _R1), ValueError, r"B must have shape \(1, any\)"),
    (partial(continuous_lq, _A1, _B1, "q", _R1), TypeError, "Q must be a real numeric"),
    (partial(continuous_lq, _A1, _B1, np.ones((1, 1, 1)), _R1), ValueError, "Q must be at most"),
    (
        partial(continuous_lq, _A1, _B1, [[np.nan]], _R1),
        ValueError,
        "Q must be non-empty and finite",
    ),
    (partial(continuous_lq, _A1, _B1, np.eye(2), _R1), ValueError, r"Q must have shape \(1, 1\)"),
    (partial(continuous_lq, np.eye(2), [0, 1], [[1, 1], [0, 1]], 1), ValueError, "Q must be symm"),
    (partial(continuous_lq, _A1, _B1, _Q1, -1.0), ValueError, "R must be positive definite"),
    (partial(continuous_lq, _A1, _B1, _Q1, np.eye(2)), ValueError, r"R must have shape \(1, 1\)"),
    (partial(_LQ0, [1, 1]), ValueError, r"N must have shape \(1, 1\)"),
    (partial(_LQ0, [2.0]), ValueError, r"Q - N R\^-1 N' must be positive semidefinite"),
    (partial(continuous_lq, _A1, _B1, [[-1.0]], _R1), ValueError, "positive semidefinite"),
    (partial(_LQ0, alpha=-1), ValueError, r"alpha must be finite and lie in \[0.0, inf\]"),
    (partial(_LQ0, alpha=np.inf), ValueError, "alpha must be finite"),
    (partial(_LQ0, alpha=True), TypeError, "alpha must be a real number; got bool"),
    (partial(_LQ0, alpha="1"), TypeError, "alpha must be a real number; got str"),
    (partial(continuous_lq, [[1.0]], [0.0], _Q1, _R1), ValueError, "no stabilizing Riccati"),
    (partial(continuous_lq, [[0.0]], _B1, [[0.0]], _R1), ValueError, "does not give Re"),
    (partial(_FF, [1, 2], _G2, _F2, _Q1, _R1), ValueError, r"D must have shape \(1, any\)"),
    (partial(_FF, [1], [[0, 1]], _F2, _Q1, _R1), ValueError, r"G must have shape \(2, any\)"),
    (partial(_FF, [1], _G2, [0, 1, 0], _Q1, _R1), ValueError, r"F must have shape \(1, 2\)"),
    (partial(_FF, [1], _G2, _F2, _Q1, _R1, lq="x"), TypeError, "lq must be a ContinuousLQ"),
    (partial(_FF, [1], _G2, _F2, _Q1, _R1, alpha=1.0, lq=_LQ0()), ValueError, "does not match"),
    (partial(_PUB, [[1, 1]], [1.0], _Q1, _R1), ValueError, r"D must have shape \(1, 1\)"),
    (partial(_PUB, [1], [[1.0]], _Q1, _R1), ValueError, "omegas must be a non-empty 1-D"),
    (partial(_PUB, [1], [], _Q1, _R1), ValueError, "omegas must be a non-empty 1-D"),
    (partial(_PUB, [1], [-1.0], _Q1, _R1), ValueError, "omegas must be >= 0"),
    (partial(published_gain, "x", 0.0), TypeError, "result must be a PublishedFeedforward"),
    (partial(published_gain, _PUB([1], [1.0], _Q1, _R1), -1.0), ValueError, "t must be finite"),
    (partial(discrete_lqr, _A1, _B1, _Q1, _R1, gamma=0.0), ValueError, r"gamma .* in \(0.0, 1.0\]"),
    (partial(discrete_lqr, _A1, _B1, _Q1, _R1, gamma=1.5), ValueError, "gamma must be finite"),
    (partial(discrete_lqr, _A1, _B1, _Q1, _R1, gamma="1"), TypeError, "gamma must be a real"),
    (partial(discrete_lqr, [[2.0]], [0.0], _Q1, _R1), ValueError, "no stabilizing discrete"),
    (partial(discrete_lqr, [[1.0]], _B1, [[0.0]], _R1), ValueError, "not stabilizing"),
    (
        partial(discrete_full_information, _A1, _B1, [[1, 0]], [[1, 0]], _Q1, _R1),
        ValueError,
        r"Phi must have shape \(2, any\)",
    ),
    (
        partial(discrete_full_information, _A1, _B1, [[1, 0, 0]], np.eye(2), _Q1, _R1),
        ValueError,
        r"Gamma must have shape \(1, 2\)",
    ),
    (
        partial(_AVG, [[1, 1]], _Q1, _R1, noise_cov=[[1.0]]),
        ValueError,
        r"K must have shape \(1, 1\)",
    ),
    (partial(_AVG, [[0.0]], _Q1, _R1, noise_cov=[[-1.0]]), ValueError, "noise_cov must be PSD"),
    (
        partial(
            average_cost,
            np.eye(2),
            [0, 1],
            np.zeros((1, 2)),
            np.eye(2),
            1.0,
            noise_cov=[[1.0, 1.0], [0.0, 1.0]],
        ),
        ValueError,
        "noise_cov must be symmetric",
    ),
    (
        partial(_AVG, [[0.0]], _Q1, _R1, noise_cov=np.eye(2)),
        ValueError,
        "noise_cov must have shape",
    ),
    (
        partial(average_cost, [[1.5]], _B1, [[0.0]], _Q1, _R1, noise_cov=[[1.0]]),
        ValueError,
        "K must stabilize",
    ),
    (partial(_CLAIR, [[1.0, 2.0]], [0.0]), ValueError, r"disturbances must have shape \(any, 1\)"),
    (partial(_CLAIR, np.zeros((0, 1)), [0.0]), ValueError, "disturbances must be non-empty"),
    (partial(_CLAIR, [1.0], [0.0, 1.0]), ValueError, r"x0 must have shape \(1,\)"),
    (partial(_CLAIR, [1.0], [[0.0]]), ValueError, "x0 must be a non-empty 1-D"),
    (partial(_PREVIEW, [[1, 1]], _Q1, _R1, None, 3), ValueError, r"Bp must have shape \(1, 1\)"),
    (partial(_PREVIEW, [1], _Q1, _R1, None, -1), ValueError, "horizon must be >= 0"),
    (partial(_PREVIEW, [1], _Q1, _R1, None, 2.0), TypeError, "horizon must be an int; got float"),
    (partial(_PREVIEW, [1], _Q1, _R1, None, True), TypeError, "horizon must be an int; got bool"),
]


@pytest.mark.parametrize(
    ("call", "error", "match"),
    _BAD_INPUTS,
    ids=[f"{i}-{case[0].func.__name__}" for i, case in enumerate(_BAD_INPUTS)],
)
def test_validation(call, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        call()


def test_stein_resonance_is_rejected() -> None:
    pole = discrete_lqr(_A1, _B1, _Q1, _R1).poles[0].real
    with pytest.raises(ValueError, match="Stein equation is singular"):
        discrete_full_information(_A1, _B1, [[1.0]], [[1.0 / pole]], _Q1, _R1)
