"""Tests for gym_suspension.physics.quarter_dynamics: eq. (6) matrices, exact discretisation,
costs."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from gym_suspension.physics.cost import CostWeights
from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.physics.exact import (
    discretize,
    exosystem_input_matrix,
    exosystem_transition,
    harmonic_input_gains,
)
from gym_suspension.physics.quarter_dynamics import (
    continuous_matrices,
    cost_matrices,
    open_loop_poles,
    output_matrices,
    tire_force,
)
from gym_suspension.physics.step import controlled_outputs, stage_cost, vehicle_step
from gym_suspension.road.random_phase import RoadProfile
from gym_suspension.vehicles import quarter_car
from gym_suspension.vehicles.quarter_params import QuarterCarParams

P = QuarterCarParams()


def test_continuous_matrices_eq6_symbolic():
    p = QuarterCarParams(ms=2.0, mu=0.5, ks=30.0, kt=70.0, bs=3.0, bt=0.25)
    A, B, D = continuous_matrices(p)
    expected_A = np.array(
        [
            [0, 0, 1, -1],
            [0, 0, 0, 1],
            [-15.0, 0, -1.5, 1.5],
            [60.0, -140.0, 6.0, -6.5],
        ]
    )
    np.testing.assert_array_equal(A, expected_A)
    np.testing.assert_array_equal(B, [0, 0, 0.5, -2.0])
    np.testing.assert_array_equal(D, [0, -1.0, 0, 0.5])


def test_continuous_matrices_eq34_numbers():
    A, B, D = continuous_matrices(P)
    A_paper = np.array(
        [
            [0, 0, 1, -1],
            [0, 0, 0, 1],
            [-43.9412, 0, -1.1263, 1.1263],
            [376.0528, -890.0968, 9.6391, -9.7676],
        ]
    )
    np.testing.assert_allclose(A, A_paper, rtol=0, atol=5e-5)
    # B printed rounded as [0, 0, 0.001, -0.0088]
    np.testing.assert_allclose(B, [0, 0, 0.001, -0.0088], rtol=0, atol=5e-5)
    np.testing.assert_allclose(B[2:], [1 / 972.2, -1 / 113.6], rtol=1e-15)
    # D printed [0, 0, 0, 0.1285]; the corrected D has -1 in the tyre-deflection row.
    np.testing.assert_allclose(D, [0, -1.0, 0, 0.1285], rtol=0, atol=5e-5)
    assert D[1] == -1.0


def test_output_matrices_eq34():
    C, Du = output_matrices(P)
    C_paper = np.array(
        [
            [-43.9412, 0, -1.1263, 1.1263],
            [1, 0, 0, 0],
            [0, 1, 0, 0],
        ]
    )
    np.testing.assert_allclose(C, C_paper, rtol=0, atol=5e-5)
    np.testing.assert_allclose(Du, [0.001, 0, 0], rtol=0, atol=5e-5)
    A, B, _ = continuous_matrices(P)
    # body acceleration is the third row of dx/dt: C[0] = A[2], Du[0] = B[2]
    np.testing.assert_array_equal(C[0], A[2])
    assert Du[0] == B[2]


def test_open_loop_poles():
    poles = open_loop_poles(P)
    assert poles.shape == (4,)
    body = poles[:2]
    wheel = poles[2:]
    for pair, (re, im), atol in (
        (body, (-0.271, 5.534), 1e-3),
        (wheel, (-5.176, 35.31), 1e-2),
    ):
        np.testing.assert_allclose(sorted(pair.imag), [-im, im], atol=atol)
        np.testing.assert_allclose(pair.real, [re, re], atol=1e-3)
    # ~0.88 Hz body, ~5.6 Hz wheel hop
    assert abs(body[0]) / (2 * np.pi) == pytest.approx(0.88, abs=0.01)
    assert abs(wheel[0]) / (2 * np.pi) == pytest.approx(5.65, abs=0.05)
    np.testing.assert_allclose(
        np.sort_complex(poles), np.sort_complex(np.linalg.eigvals(continuous_matrices(P)[0]))
    )


@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.05, 0.1])
def test_discretize_equals_scipy_zoh(dt):
    A, B, _ = continuous_matrices(P)
    C, Du = output_matrices(P)
    Ad, Bd = discretize(A, B, dt)
    Ad_ref, Bd_ref, *_ = scipy.signal.cont2discrete((A, B[:, None], C, Du[:, None]), dt, "zoh")
    np.testing.assert_allclose(Ad, Ad_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Bd, Bd_ref[:, 0], rtol=1e-12, atol=1e-18)
    assert Ad.shape == (4, 4) and Bd.shape == (4,)


def _gain_by_quadrature(A, D, w, dt, n_nodes=40):
    """int_0^dt e^{A (dt - s)} D e^{i w s} ds by Gauss-Legendre quadrature.

    The integrand is smooth (at most a few radians of phase over the step), so 40 nodes
    integrate it to rounding.
    """
    nodes, weights = np.polynomial.legendre.leggauss(n_nodes)
    s = 0.5 * dt * (nodes + 1.0)
    # e^{A tau} D through the eigenvectors of A (distinct eigenvalues here)
    lam, V = np.linalg.eig(A)
    coef = np.linalg.solve(V, D)
    vals = (np.exp(np.outer(dt - s, lam)) * coef) @ V.T * np.exp(1j * w * s)[:, None]
    return 0.5 * dt * weights @ vals


@pytest.mark.parametrize("dt", [0.01, 0.037])
def test_harmonic_input_gains_quadrature(dt):
    A, _, D = continuous_matrices(P)
    w = np.array([0.3, 2 * np.pi * 0.88, 35.31, 62.8, 150.0])
    h = harmonic_input_gains(A, D, w, dt)
    assert h.shape == (w.size, 4) and h.dtype == complex
    for j, wj in enumerate(w):
        ref = _gain_by_quadrature(A, D, wj, dt)
        np.testing.assert_allclose(h[j], ref, rtol=1e-10, atol=1e-13 * np.abs(ref).max())


def test_harmonic_input_gains_resonant_fallback():
    p = QuarterCarParams(bs=0.0, bt=0.0)
    A, _, D = continuous_matrices(p)
    natural = np.sort(np.abs(np.linalg.eigvals(A).imag))[::2]  # the two undamped modes
    assert np.all(natural > 0)
    w = np.array([natural[0], 3.0, natural[1]])
    dt = 0.01
    h = harmonic_input_gains(A, D, w, dt)
    assert np.all(np.isfinite(h))
    for j, wj in enumerate(w):
        ref = _gain_by_quadrature(A, D, wj, dt)
        np.testing.assert_allclose(h[j], ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_harmonic_input_gains_near_resonance():
    # Just outside the fallback's threshold the resolvent is ill-conditioned: still accurate.
    p = QuarterCarParams(bs=0.0, bt=0.0)
    A, _, D = continuous_matrices(p)
    wn = np.sort(np.abs(np.linalg.eigvals(A).imag))[0]
    w = wn * (1 + np.array([-1e-5, 1e-6, 3e-7]))
    h = harmonic_input_gains(A, D, w, 0.01)
    for j, wj in enumerate(w):
        ref = _gain_by_quadrature(A, D, wj, 0.01)
        np.testing.assert_allclose(h[j], ref, rtol=1e-6, atol=1e-9 * np.abs(ref).max())


def test_exosystem_transition_is_expm_G():
    road = RoadProfile.random(np.random.default_rng(1), n_harmonics=5)
    G, _ = road.exosystem()
    Phi = exosystem_transition(road.frequencies, 0.013)
    np.testing.assert_allclose(Phi, scipy.linalg.expm(G * 0.013), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("dt", [0.01, 0.023])
def test_exosystem_input_matrix_against_augmented_expm(dt):
    A, _, D = continuous_matrices(P)
    rng = np.random.default_rng(7)
    road = RoadProfile.random(rng, n_harmonics=4, road_length=40.0)
    G, F = road.exosystem()
    m = road.n_harmonics
    h = harmonic_input_gains(A, D, road.frequencies, dt)
    Gamma = exosystem_input_matrix(h, road.frequencies)
    assert Gamma.shape == (4, 2 * m)
    M = np.zeros((4 + 2 * m, 4 + 2 * m))
    M[:4, :4] = A
    M[:4, 4:] = np.outer(D, F[0])
    M[4:, 4:] = G
    E = scipy.linalg.expm(M * dt)
    Gamma_ref = E[:4, 4:]
    np.testing.assert_allclose(Gamma, Gamma_ref, rtol=1e-9, atol=1e-12 * np.abs(Gamma_ref).max())
    for k in (0, 1, 17, 250):
        wk = road.state(k * dt)
        # d_k by the augmented system from x = 0: the response to the road over one step
        z = E @ np.concatenate([np.zeros(4), wk])
        np.testing.assert_allclose(Gamma @ wk, z[:4], rtol=1e-9, atol=1e-14)
        np.testing.assert_allclose(z[4:], road.state((k + 1) * dt), rtol=1e-9, atol=1e-12)


def test_reference_step_matches_expm_with_force():
    """The family's numpy step on the quarter car: ``Ad x + Bd u + d`` of the augmented expm."""
    A, B, D = continuous_matrices(P)
    dt = 0.01
    model = VehicleModel.build(quarter_car(P), dt, CostWeights(), np.array([1.0]), 20.0)
    rng = np.random.default_rng(3)
    x = rng.normal(size=4) * [0.01, 0.005, 0.1, 0.1]
    u = 750.0
    d = rng.normal(size=4) * 1e-3
    step = vehicle_step(model, x[:, None], np.array([[u]]), d[:, None], np.zeros((1, 1)),
                        np.zeros((1, 1)), 0.08)  # fmt: skip
    M = np.zeros((5, 5))
    M[:4, :4] = A
    M[:4, 4] = B
    E = scipy.linalg.expm(M * dt)
    np.testing.assert_allclose(step.x_next[:, 0], E[:4] @ np.append(x, u) + d, rtol=1e-12,
                               atol=1e-15)  # fmt: skip
    # batched
    X = rng.normal(size=(4, 6))
    U = rng.normal(size=(1, 6))
    Dd = rng.normal(size=(4, 6))
    zeros = np.zeros((1, 6))
    batch = vehicle_step(model, X, U, Dd, zeros, zeros, 0.08)
    np.testing.assert_allclose(batch.x_next, E[:4, :4] @ X + np.outer(E[:4, 4], U) + Dd,
                               rtol=1e-12, atol=1e-15)  # fmt: skip


@pytest.mark.parametrize("seed", range(5))
def test_cost_matrices_quadratic_form(seed):
    rng = np.random.default_rng(seed)
    p = QuarterCarParams(ms=rng.uniform(200, 1500), bs=rng.uniform(0, 3000))
    weights = CostWeights(*rng.uniform(0.01, 10.0, size=3), force=rng.uniform(1e-8, 1e-4))
    Q, N, R = cost_matrices(p, weights)
    assert Q.shape == (4, 4) and N.shape == (4, 1) and R.shape == (1, 1)
    np.testing.assert_allclose(Q, Q.T)
    assert np.all(np.linalg.eigvalsh(Q) >= -1e-9 * np.abs(Q).max())
    C, Du = output_matrices(p)
    W = np.diag(weights.output_weights)
    model = VehicleModel.build(quarter_car(p), 0.01, weights, np.array([1.0]), 20.0)
    for _ in range(10):
        x = rng.normal(size=4) * [0.02, 0.01, 0.2, 0.3]
        u = rng.normal() * 2000.0
        y = C @ x + Du * u
        ref = y @ W @ y + weights.force * u**2
        got = x @ Q @ x + 2 * x @ N[:, 0] * u + R[0, 0] * u**2
        assert got == pytest.approx(ref, rel=1e-12)
        y2 = controlled_outputs(model, x[:, None], np.array([[u]]), np.zeros((1, 1)))[:, 0]
        np.testing.assert_allclose(y2, y, rtol=1e-14)
        cost = stage_cost(model, y2[:, None], np.array([[u]]))[0]
        assert float(cost) == pytest.approx(ref, rel=1e-12)


def test_cost_weights_validation():
    assert CostWeights().output_weights.tolist() == [1.0, 1.0, 1.0]
    assert CostWeights().force == 1e-6
    with pytest.raises(ValueError, match="'force' must be > 0"):
        CostWeights(force=0.0)
    with pytest.raises(ValueError, match="'susp_defl' must be >= 0"):
        CostWeights(susp_defl=-1.0)
    with pytest.raises(ValueError, match="'body_acc' must be finite"):
        CostWeights(body_acc=np.inf)
    with pytest.raises(TypeError, match="'tire_defl' must be a real number"):
        CostWeights(tire_defl=None)


def test_tire_force():
    x = np.array([0.0, 0.01, 0.0, 0.2])
    assert tire_force(x, 0.05, P) == pytest.approx(101115.0 * 0.01 + 14.6 * 0.15)
