"""Tests for gym_suspension.road.random_phase: eq. (10), ISO 8608, PSD/RMS statistics, FFT
sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gym_suspension.road.random_phase import (
    ISO8608_CLASSES,
    PAPER_GRADES,
    RoadProfile,
    displacement_psd,
    fft_period,
    harmonic_amplitudes,
    harmonic_frequencies,
    harmonic_series,
    height_coefficients,
    road_classes,
    roughness_constant,
    velocity_coefficients,
)

ALL_CLASSES = [("paper", c) for c in PAPER_GRADES] + [("iso8608", c) for c in ISO8608_CLASSES]


# ----- amplitudes and roughness constants ------------------------------------------------------
def test_paper_amplitudes_eq10():
    a = harmonic_amplitudes("paper", "D", 400.0, 200)
    assert a.shape == (200,)
    assert a[0] == pytest.approx(0.02854, abs=1e-5)
    j = np.arange(1, 201)
    for k, grade in enumerate(PAPER_GRADES):
        a = harmonic_amplitudes("paper", grade, 400.0, 200)
        ref = 2.0**k / (1e3 * j) * math.sqrt(400.0 / (10 * math.pi))
        np.testing.assert_allclose(a, ref, rtol=1e-13)
    a = harmonic_amplitudes("paper", "B", 123.0, 7)
    ref = 2.0 / (1e3 * np.arange(1, 8)) * math.sqrt(123.0 / (10 * math.pi))
    np.testing.assert_allclose(a, ref, rtol=1e-13)


def test_paper_roughness_table_1():
    for k, grade in enumerate(PAPER_GRADES):
        assert roughness_constant("paper", grade) == pytest.approx(4.0**k * 1e-7, rel=1e-14)
    assert roughness_constant("paper", "D") == pytest.approx(64e-7, rel=1e-14)


def test_iso8608_roughness():
    n0 = 0.1
    for c, cls in enumerate(ISO8608_CLASSES):
        gd = 16e-6 * 4.0**c
        cs = roughness_constant("iso8608", cls)
        assert cs == pytest.approx(2 * math.pi * n0**2 * gd, rel=1e-14)
        assert cs == pytest.approx(1.005e-6 * 4.0**c, rel=1e-3)


@pytest.mark.parametrize(("standard", "cls"), ALL_CLASSES)
def test_amplitudes_match_psd(standard, cls):
    length, m = 250.0, 50
    a = harmonic_amplitudes(standard, cls, length, m)
    dW = 2 * math.pi / length
    W = dW * np.arange(1, m + 1)
    # a_j^2 / 2 is the variance of harmonic j = S(W_j) dW
    np.testing.assert_allclose(a**2 / 2, displacement_psd(standard, cls, W) * dW, rtol=1e-13)
    if standard == "iso8608":
        # Gd(n) = Gd(n0) (n / n0)^-2 in cycles/m, dn = 1 / length
        c = ISO8608_CLASSES.index(cls)
        n = np.arange(1, m + 1) / length
        gd = 16e-6 * 4.0**c * (n / 0.1) ** -2
        np.testing.assert_allclose(a**2 / 2 / (1 / length), gd, rtol=1e-13)


def test_frequencies():
    w = harmonic_frequencies(20.0, 400.0, 200)
    np.testing.assert_allclose(w, 2 * np.pi * 0.05 * np.arange(1, 201), rtol=1e-14)
    assert w[0] / (2 * np.pi) == pytest.approx(0.05)
    assert w[-1] / (2 * np.pi) == pytest.approx(10.0)


def test_rms_grade_d():
    road = RoadProfile.random(np.random.default_rng(0))
    assert road.rms_height == pytest.approx(0.026, abs=5e-4)
    assert road.rms_height == pytest.approx(math.sqrt(np.sum(road.amplitudes**2) / 2), rel=1e-14)


# ----- statistics over many random roads -------------------------------------------------------
@pytest.mark.parametrize(("standard", "cls"), ALL_CLASSES)
def test_sample_psd_and_rms_over_random_roads(standard, cls):
    rng = np.random.default_rng(2024)
    length, v, m = 400.0, 20.0, 200
    n_roads = 200
    n = 512  # samples over one road period (20 s); harmonics on bins 1..m < n / 2
    roads = [
        RoadProfile.random(
            rng, standard=standard, road_class=cls, speed=v, road_length=length, n_harmonics=m
        )
        for _ in range(n_roads)
    ]
    t = (length / v / n) * np.arange(n)
    heights = np.stack([r.height(t) for r in roads])  # (roads, n)
    spectrum = np.fft.rfft(heights, axis=1) / n
    periodogram = 2 * np.abs(spectrum) ** 2  # power of each harmonic: a_j^2 / 2
    mean_power = periodogram.mean(axis=0)
    a = harmonic_amplitudes(standard, cls, length, m)
    np.testing.assert_allclose(mean_power[1 : m + 1], a**2 / 2, rtol=0.03)
    assert np.all(mean_power[m + 1 :] < 1e-20 * np.sum(a**2))
    # PSD in the spatial angular frequency: power / dW vs Cs W^-2
    dW = 2 * math.pi / length
    W = dW * np.arange(1, m + 1)
    np.testing.assert_allclose(
        mean_power[1 : m + 1] / dW, displacement_psd(standard, cls, W), rtol=0.03
    )
    expected_rms = math.sqrt(np.sum(a**2) / 2)
    rms = np.sqrt(np.mean(heights**2, axis=1))
    np.testing.assert_allclose(rms, expected_rms, rtol=0.01)
    # ensemble at fixed times: zero mean and variance sum a^2/2, within sampling error
    ens = heights[:, ::64]
    assert abs(ens.mean()) < 4 * expected_rms / math.sqrt(ens.size)
    assert np.var(ens) == pytest.approx(expected_rms**2, rel=0.15)
    if (standard, cls) == ("paper", "D"):
        assert expected_rms == pytest.approx(0.026, abs=5e-4)


def test_phases_uniform():
    road_phases = np.concatenate(
        [RoadProfile.random(np.random.default_rng(s)).phases for s in range(50)]
    )
    assert road_phases.min() >= 0.0 and road_phases.max() < 2 * math.pi
    hist, _ = np.histogram(road_phases, bins=10, range=(0, 2 * math.pi))
    expected = road_phases.size / 10
    chi2 = np.sum((hist - expected) ** 2 / expected)
    assert chi2 < 30.0  # 9 dof; p ~ 4e-4


def test_random_is_seeded():
    r1 = RoadProfile.random(np.random.default_rng(5), road_class="B")
    r2 = RoadProfile.random(np.random.default_rng(5), road_class="B")
    r3 = RoadProfile.random(np.random.default_rng(6), road_class="B")
    np.testing.assert_array_equal(r1.phases, r2.phases)
    assert not np.array_equal(r1.phases, r3.phases)
    assert r1.road_class == "B" and r1.standard == "paper"
    assert r1.n_harmonics == 200


# ----- height, velocity and exosystem state ----------------------------------------------------
@pytest.fixture
def road():
    return RoadProfile.random(np.random.default_rng(11), n_harmonics=30, road_length=60.0)


def test_height_is_direct_sum(road):
    t = np.linspace(0, 5, 101)
    ref = np.array(
        [np.sum(road.amplitudes * np.sin(road.frequencies * ti + road.phases)) for ti in t]
    )
    np.testing.assert_allclose(road.height(t), ref, rtol=1e-12, atol=1e-15)
    assert np.ndim(road.height(0.3)) == 0
    assert road.height(np.zeros((2, 3))).shape == (2, 3)


def test_velocity_is_derivative_of_height(road):
    t = np.linspace(0.1, 3.0, 37)
    h = 1e-6
    numeric = (road.height(t + h) - road.height(t - h)) / (2 * h)
    scale = np.max(np.abs(road.velocity(np.linspace(0, 3, 1000))))
    np.testing.assert_allclose(road.velocity(t), numeric, rtol=0, atol=1e-7 * scale)


def test_exosystem_state_consistency(road):
    G, F = road.exosystem()
    m = road.n_harmonics
    assert G.shape == (2 * m, 2 * m) and F.shape == (1, 2 * m)
    t = np.linspace(0.0, 4.0, 23)
    w = road.state(t)
    assert w.shape == (t.size, 2 * m)
    np.testing.assert_allclose((w @ F.T)[:, 0], road.velocity(t), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(w[:, :m].sum(axis=1), road.height(t), rtol=1e-12, atol=1e-15)
    h = 1e-6
    dw = (road.state(t + h) - road.state(t - h)) / (2 * h)
    scale = np.abs(w).max()
    np.testing.assert_allclose(dw, w @ G.T, rtol=0, atol=1e-6 * scale * road.frequencies.max())
    assert road.state(0.5).shape == (2 * m,)


def test_coefficients_reproduce_height_and_velocity(road):
    t = np.linspace(0, 2, 11)
    e = np.exp(1j * np.multiply.outer(t, road.frequencies))
    hc = height_coefficients(road.amplitudes, road.phases)
    vc = velocity_coefficients(road.amplitudes, road.frequencies, road.phases)
    np.testing.assert_allclose((e @ hc).real, road.height(t), atol=1e-15)
    np.testing.assert_allclose((e @ vc).real, road.velocity(t), atol=1e-14)
    # batched phases (m, n)
    phases = np.stack([road.phases, road.phases[::-1]], axis=1)
    hb = height_coefficients(road.amplitudes, phases)
    assert hb.shape == (road.n_harmonics, 2)
    np.testing.assert_allclose(hb[:, 0], hc)


# ----- harmonic_series: FFT path vs direct sum -------------------------------------------------
def _direct(c, w, dt, n, t0=0.0):
    t = t0 + dt * np.arange(n)
    return np.tensordot(np.exp(1j * np.multiply.outer(t, w)), c, axes=1).real


def test_fft_period():
    w = harmonic_frequencies(20.0, 400.0, 200)
    period, bins = fft_period(w, 0.01)
    assert period == 2000
    np.testing.assert_array_equal(bins, np.arange(1, 201))
    assert fft_period(w, 0.0137) is None  # not on an integer grid
    assert fft_period(harmonic_frequencies(20.0, 400.0, 1000), 0.01) is None  # Nyquist
    assert fft_period(np.array([1.0, 1.5 * np.pi]), 0.01) is None  # not harmonic
    assert fft_period(np.array([]), 0.01) is None


@pytest.mark.parametrize(
    ("n_steps", "start_time"),
    [(2000, 0.0), (700, 0.0), (5300, 0.0), (2000, 3.217), (4100, 123.456), (1, 0.5)],
)
def test_harmonic_series_fft_equals_direct(n_steps, start_time):
    rng = np.random.default_rng(n_steps)
    w = harmonic_frequencies(20.0, 400.0, 200)
    dt = 0.01
    c = rng.normal(size=(200, 3)) + 1j * rng.normal(size=(200, 3))
    ref = _direct(c, w, dt, n_steps, start_time)
    scale = np.abs(c).sum()
    fft = harmonic_series(c, w, dt, n_steps, start_time=start_time, method="fft")
    auto = harmonic_series(c, w, dt, n_steps, start_time=start_time)
    direct = harmonic_series(c, w, dt, n_steps, start_time=start_time, method="direct")
    assert fft.shape == (n_steps, 3)
    np.testing.assert_allclose(fft, ref, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(direct, ref, rtol=0, atol=1e-12 * scale)
    np.testing.assert_array_equal(auto, fft)
    out = np.empty((n_steps, 3))
    res = harmonic_series(c, w, dt, n_steps, start_time=start_time, out=out)
    assert res is out
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12 * scale)


def test_harmonic_series_batch_shape_and_direct_out():
    rng = np.random.default_rng(0)
    w = harmonic_frequencies(13.0, 91.0, 17)
    c = rng.normal(size=(17, 2, 3)) + 1j * rng.normal(size=(17, 2, 3))
    dt = 0.0071
    ref = _direct(c, w, dt, 333)
    got = harmonic_series(c, w, dt, 333)  # off-grid: direct path
    assert got.shape == (333, 2, 3)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(c).sum())
    out = np.zeros((333, 2, 3))
    assert harmonic_series(c, w, dt, 333, out=out) is out
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12 * np.abs(c).sum())
    # one-dimensional coefficients
    s = harmonic_series(c[:, 0, 0], w, dt, 50)
    assert s.shape == (50,)


def test_harmonic_series_road_height():
    road = RoadProfile.random(np.random.default_rng(3))
    c = height_coefficients(road.amplitudes, road.phases)
    t = 0.01 * np.arange(2500)
    np.testing.assert_allclose(
        harmonic_series(c, road.frequencies, 0.01, 2500), road.height(t), rtol=0, atol=1e-14
    )


def test_harmonic_series_errors():
    w = harmonic_frequencies(20.0, 400.0, 10)
    c = np.ones(10, dtype=complex)
    with pytest.raises(ValueError, match="method='fft' needs harmonics"):
        harmonic_series(c, w, 0.0137, 10, method="fft")
    with pytest.raises(ValueError, match="method must be 'auto', 'fft' or 'direct', got 'x'"):
        harmonic_series(c, w, 0.01, 10, method="x")


# ----- validation ------------------------------------------------------------------------------
def test_road_classes_and_errors():
    assert road_classes("paper") == ("A", "B", "C", "D", "E")
    assert road_classes("iso8608") == tuple("ABCDEFGH")
    with pytest.raises(ValueError, match="road_standard must be one of"):
        road_classes("iso2631")
    with pytest.raises(ValueError, match="road_class for road_standard='paper' must be one of"):
        roughness_constant("paper", "F")
    with pytest.raises(ValueError, match="road_class for road_standard='iso8608'"):
        harmonic_amplitudes("iso8608", "Z", 100.0, 3)
    with pytest.raises(ValueError, match="road_standard must be one of"):
        RoadProfile.random(np.random.default_rng(0), standard="nope")


def test_road_profile_validation():
    good = dict(frequencies=[1.0, 2.0], amplitudes=[0.1, 0.05], phases=[0.0, 1.0])
    r = RoadProfile(**good)
    assert r.frequencies.dtype == float
    with pytest.raises(ValueError):
        r.frequencies[0] = 3.0  # read-only arrays
    with pytest.raises(ValueError, match=r"RoadProfile\.amplitudes must be 1-D"):
        RoadProfile(**{**good, "amplitudes": [[0.1, 0.05]]})
    with pytest.raises(ValueError, match=r"RoadProfile\.phases must be finite"):
        RoadProfile(**{**good, "phases": [0.0, np.nan]})
    with pytest.raises(ValueError, match=r"RoadProfile\.frequencies must be finite"):
        RoadProfile(**{**good, "frequencies": [np.inf, 1.0]})
    with pytest.raises(ValueError, match="must have equal lengths"):
        RoadProfile(**{**good, "phases": [0.0]})
