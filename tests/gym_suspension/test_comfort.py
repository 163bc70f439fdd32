"""Tests for gym_suspension.comfort (ISO 2631-1 comfort and tyre-load metrics)."""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gym_suspension import comfort
from gym_suspension.comfort import (
    acceleration_psd,
    crest_factor,
    dynamic_tire_load_ratio,
    rms,
    rms_tire_load_ratio,
    vdv,
    weighted_acceleration,
    weighted_rms,
    wk_weighting,
    wk_weighting_complex,
)

DT = 0.01
N = 1000  # 10 s record, bin spacing 0.1 Hz
T = np.arange(N) * DT

# ISO 2631-1:1997, Table 3 (principal frequency weightings in one-third
# octaves), column Wk, factor x 1000, at the nominal band centre frequencies.
ISO_WK_TABLE = [
    (0.5, 418),
    (0.63, 459),
    (0.8, 477),
    (1.0, 482),
    (1.25, 484),
    (1.6, 494),
    (2.0, 531),
    (2.5, 631),
    (3.15, 804),
    (4.0, 967),
    (5.0, 1039),
    (6.3, 1054),
    (8.0, 1036),
    (10.0, 988),
    (12.5, 902),
    (16.0, 768),
    (20.0, 636),
    (25.0, 513),
    (31.5, 405),
    (40.0, 314),
    (50.0, 246),
    (63.0, 186),
    (80.0, 132),
]


# ISO 2631-1:1997 Table 3 (Wd) and Table 4 (We), factor x 1000, at the nominal one-third
# octave centres from 0.1 Hz (band -10) to 80 Hz (band 19).
TABLE_FREQUENCIES = (
    0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5,
    3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0, 25.0, 31.5, 40.0, 50.0, 63.0, 80.0,
)  # fmt: skip
# Wd at 10 Hz is taken as 202: the 212 printed in reproductions of Table 3 is 0.43 dB off the
# standard's own Annex A formula, and off the table's We entry at 5 Hz (202), which that
# formula makes equal to Wd at 10 Hz up to the band limits (test_wd_at_10_hz_is_we_at_5_hz).
ISO_WD_FACTORS = (
    62.4, 97.3, 158, 243, 365, 530, 713, 853, 944, 992, 1011, 1008, 968, 890, 776,
    642, 512, 409, 323, 253, 202, 161, 125, 100, 80.0, 63.2, 49.4, 38.8, 29.5, 21.1,
)  # fmt: skip
ISO_WE_FACTORS = (
    62.5, 97.5, 159, 245, 368, 536, 723, 862, 939, 941, 880, 772, 632, 512, 409,
    323, 253, 202, 160, 125, 100, 80.1, 62.5, 50.0, 39.9, 31.6, 24.7, 19.4, 14.8, 10.5,
)  # fmt: skip
ISO_TABLES = {
    "Wd": list(zip(TABLE_FREQUENCIES, ISO_WD_FACTORS, strict=True)),
    "We": list(zip(TABLE_FREQUENCIES, ISO_WE_FACTORS, strict=True)),
}


def _bin_frequency(k: int) -> float:
    return k / (N * DT)


# --- Wk weighting ---------------------------------------------------------


@pytest.mark.parametrize(("freq", "factor"), ISO_WK_TABLE)
def test_wk_matches_iso_table_within_0p1_db(freq: float, factor: float) -> None:
    deviation_db = 20.0 * np.log10(float(wk_weighting(freq)) / (factor / 1000.0))
    assert abs(deviation_db) < 0.1


def test_wk_table_max_deviation_is_small_overall() -> None:
    freqs = np.array([f for f, _ in ISO_WK_TABLE])
    table = np.array([v for _, v in ISO_WK_TABLE]) / 1000.0
    deviation_db = 20.0 * np.log10(wk_weighting(freqs) / table)
    # Rounding the table to three figures alone accounts for ~0.03 dB.
    assert np.max(np.abs(deviation_db)) < 0.05


def test_wk_asymptotes_and_shape() -> None:
    assert wk_weighting(0.0) == 0.0
    # Below f1 the high-pass rolls off at 40 dB/decade on top of the (f5/f6)^2 floor.
    low = wk_weighting(0.01)
    expected_low = (0.01 / 0.4) ** 2 * (2.37 / 3.35) ** 2
    assert low == pytest.approx(expected_low, rel=1e-2)
    freqs = np.array([[0.5, 1.0], [4.0, 40.0]])
    assert wk_weighting(freqs).shape == (2, 2)
    assert wk_weighting(1.0).shape == ()
    np.testing.assert_array_equal(wk_weighting(freqs), np.abs(wk_weighting_complex(freqs)))


def test_wk_parameters_are_the_annex_a_values() -> None:
    p = comfort.WK_PARAMETERS
    assert (p["f1"], p["f2"], p["f3"], p["f4"], p["f5"], p["f6"]) == (
        0.4,
        100.0,
        12.5,
        12.5,
        2.37,
        3.35,
    )
    assert (p["Q4"], p["Q5"], p["Q6"], p["K"]) == (0.63, 0.91, 0.91, 1.0)
    assert p["Q1"] == pytest.approx(1.0 / np.sqrt(2.0))


# --- weighted acceleration / RMS -------------------------------------------


@pytest.mark.parametrize("k", [5, 10, 23, 50, 123, 300, 490])
def test_weighted_rms_of_bin_sinusoid(k: int) -> None:
    f = _bin_frequency(k)
    amplitude = 1.7
    acc = amplitude * np.sin(2 * np.pi * f * T + 0.3)
    expected = amplitude / np.sqrt(2.0) * float(wk_weighting(f))
    assert weighted_rms(acc, DT) == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("k", [7, 40, 250])
def test_weighted_sinusoid_has_analytic_gain_and_phase(k: int) -> None:
    f = _bin_frequency(k)
    h = complex(wk_weighting_complex(f))
    acc = np.cos(2 * np.pi * f * T)
    expected = abs(h) * np.cos(2 * np.pi * f * T + np.angle(h))
    np.testing.assert_allclose(weighted_acceleration(acc, DT), expected, atol=1e-12)


def test_weighting_is_linear_and_removes_mean() -> None:
    rng = np.random.default_rng(0)
    x, y = rng.standard_normal((2, N))
    lhs = weighted_acceleration(2.5 * x - 0.7 * y, DT)
    rhs = 2.5 * weighted_acceleration(x, DT) - 0.7 * weighted_acceleration(y, DT)
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)
    np.testing.assert_allclose(weighted_acceleration(np.full(N, 9.81), DT), 0.0, atol=1e-12)


def test_batch_matches_row_by_row() -> None:
    rng = np.random.default_rng(1)
    batch = rng.standard_normal((3, 257))  # odd length exercises the non-Nyquist path
    out = weighted_acceleration(batch, DT)
    for row_in, row_out in zip(batch, out, strict=True):
        np.testing.assert_allclose(weighted_acceleration(row_in, DT), row_out, atol=1e-13)
    values = weighted_rms(batch, DT)
    assert isinstance(values, np.ndarray)
    assert values.shape == (3,)


def test_rms_of_known_signals() -> None:
    assert rms([-3.0, -3.0, -3.0]) == pytest.approx(3.0)
    assert rms([2.0, -2.0, 2.0, -2.0]) == pytest.approx(2.0)
    assert rms(4.0 * np.sin(2 * np.pi * _bin_frequency(13) * T)) == pytest.approx(
        4.0 / np.sqrt(2.0), rel=1e-12
    )
    assert rms([3.0, 4.0]) == pytest.approx(np.sqrt(12.5))
    np.testing.assert_allclose(rms([[1.0, 1.0], [0.0, 2.0]]), [1.0, np.sqrt(2.0)])
    assert isinstance(rms([1.0, 2.0]), float)


# Magnitudes are kept far from underflow of the squares, which is outside any
# physical acceleration range and not what this property is about: a value and a scale
# each above 1e-50 keep (scale * value)^2 above 1e-200 (1e-100 each let it underflow to 0).
_physical = st.floats(-1e3, 1e3).filter(lambda v: v == 0.0 or abs(v) > 1e-50)


@settings(deadline=None, max_examples=50)
@given(st.lists(_physical, min_size=1, max_size=50), _physical)
def test_rms_is_absolutely_homogeneous(values: list[float], scale: float) -> None:
    x = np.array(values)
    assert rms(scale * x) == pytest.approx(abs(scale) * rms(x), rel=1e-12, abs=1e-300)


# --- VDV and crest factor ---------------------------------------------------


@pytest.mark.parametrize("weighted", [False, True])
def test_vdv_of_sinusoid_matches_closed_form(weighted: bool) -> None:
    f = _bin_frequency(10)  # 1 Hz, 10 whole periods
    amplitude = 2.0
    acc = amplitude * np.sin(2 * np.pi * f * T)
    gain = float(wk_weighting(f)) if weighted else 1.0
    expected = gain * amplitude * (3.0 * N * DT / 8.0) ** 0.25
    assert vdv(acc, DT, weighted=weighted) == pytest.approx(expected, rel=1e-10)


def test_vdv_batch_and_scaling() -> None:
    rng = np.random.default_rng(2)
    batch = rng.standard_normal((2, N))
    values = vdv(batch, DT)
    assert isinstance(values, np.ndarray)
    np.testing.assert_allclose(vdv(3.0 * batch, DT), 3.0 * values, rtol=1e-12)


def test_crest_factor() -> None:
    acc = np.sin(2 * np.pi * _bin_frequency(10) * T)  # samples hit the peaks exactly
    assert crest_factor(acc, DT, weighted=False) == pytest.approx(np.sqrt(2.0), rel=1e-12)
    # The weighting shifts the phase, so sampled peaks may miss the true crest slightly.
    assert crest_factor(acc, DT) == pytest.approx(np.sqrt(2.0), rel=1e-3)
    assert crest_factor([1.0, -1.0, 1.0, 1.0], DT, weighted=False) == pytest.approx(1.0)
    out = crest_factor(np.zeros((2, 8)), DT, weighted=False)
    assert np.all(np.isnan(out))


# --- tyre load --------------------------------------------------------------


def test_dynamic_tire_load_ratio_known_case() -> None:
    kt, bt, load = 200_000.0, 100.0, 3_000.0
    ratio = dynamic_tire_load_ratio([0.001, -0.002, -0.015], [0.1, 0.0, 0.0], kt, bt, load)
    np.testing.assert_allclose(ratio, [210.0 / 3000.0, -400.0 / 3000.0, -1.0], rtol=1e-14)
    no_damping = dynamic_tire_load_ratio([0.001, 0.003], None, kt, 0.0, load)
    np.testing.assert_allclose(no_damping, [200.0 / 3000.0, 600.0 / 3000.0], rtol=1e-14)


def test_rms_tire_load_ratio_of_sinusoid() -> None:
    kt, load, x_amp = 250_000.0, 3_500.0, 0.004
    x2 = x_amp * np.sin(2 * np.pi * _bin_frequency(30) * T)
    expected = kt * x_amp / np.sqrt(2.0) / load
    assert rms_tire_load_ratio(x2, None, kt, 0.0, load) == pytest.approx(expected, rel=1e-12)
    # A quadrature rate term adds in power, not amplitude.
    rate = 0.01 * np.cos(2 * np.pi * _bin_frequency(30) * T)
    combined = rms_tire_load_ratio(x2, rate, kt, 500.0, load)
    assert combined == pytest.approx(np.hypot(expected, 5.0 / np.sqrt(2.0) / load), rel=1e-12)


# --- PSD --------------------------------------------------------------------


def test_psd_of_sinusoid_integrates_to_its_power() -> None:
    amplitude, f = 3.0, 2.0
    n = 8192
    t = np.arange(n) * DT
    freqs, psd = acceleration_psd(amplitude * np.sin(2 * np.pi * f * t), DT)
    assert freqs[0] == 0.0
    assert freqs[-1] == pytest.approx(0.5 / DT)
    df = freqs[1] - freqs[0]
    assert df == pytest.approx(1.0 / (1024 * DT))
    assert np.sum(psd) * df == pytest.approx(amplitude**2 / 2.0, rel=1e-2)
    assert freqs[np.argmax(psd)] == pytest.approx(f, abs=df)
    _, psd_w = acceleration_psd(amplitude * np.sin(2 * np.pi * f * t), DT, weighted=True)
    expected_w = (amplitude * float(wk_weighting(f))) ** 2 / 2.0
    assert np.sum(psd_w) * df == pytest.approx(expected_w, rel=1e-2)
    _, psd_e = acceleration_psd(amplitude * np.sin(2 * np.pi * f * t), DT, weighted=True,
                                weighting="We")  # fmt: skip
    expected_e = (amplitude * float(comfort.we_weighting(f))) ** 2 / 2.0
    assert np.sum(psd_e) * df == pytest.approx(expected_e, rel=1e-2)


def test_psd_batch_and_nperseg() -> None:
    rng = np.random.default_rng(3)
    batch = rng.standard_normal((2, 4096))
    freqs, psd = acceleration_psd(batch, DT, nperseg=256)
    assert freqs.shape == (129,)
    assert psd.shape == (2, 129)
    # White noise of unit variance integrates to ~1.
    np.testing.assert_allclose(np.sum(psd, axis=-1) * (freqs[1] - freqs[0]), 1.0, rtol=0.1)
    short_freqs, _ = acceleration_psd(batch[0, :100], DT)
    assert short_freqs.shape == (51,)


# --- validation -------------------------------------------------------------

GOOD = np.sin(np.arange(16.0))


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ([1.0, np.nan, 2.0], "acc must be finite, found nan"),
        ([1.0, np.inf], "acc must be finite, found inf"),
        (np.zeros((2, 2, 2)), "acc must be 1-D or 2-D (time last), got ndim=3"),
        (1.0, "acc must be 1-D or 2-D (time last), got ndim=0"),
        ([1.0], "acc needs >= 2 samples on the last axis, got 1"),
        ([[1.0, 2.0], [3.0]], "acc must be a rectangular array"),
    ],
)
def test_signal_value_errors(bad: object, message: str) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        weighted_acceleration(bad, DT)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "bad", [["a", "b"], np.array([1 + 1j, 2.0]), np.array([None, 1.0], dtype=object)]
)
def test_signal_type_errors(bad: object) -> None:
    with pytest.raises(TypeError, match="acc must be real numeric, got dtype"):
        weighted_acceleration(bad, DT)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="x must be real numeric"):
        rms(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad_dt", [0.0, -0.01, np.nan, np.inf])
@pytest.mark.parametrize(
    "func",
    [
        weighted_acceleration,
        weighted_rms,
        lambda a, dt: vdv(a, dt, weighted=False),
        lambda a, dt: crest_factor(a, dt, weighted=False),
        acceleration_psd,
    ],
)
def test_dt_value_errors(func: Callable[..., object], bad_dt: float) -> None:
    with pytest.raises(ValueError, match=re.escape(f"dt must be finite and > 0, got {bad_dt!r}")):
        func(GOOD, bad_dt)


@pytest.mark.parametrize("bad_dt", ["0.01", None, True, np.array([0.01])])
def test_dt_type_errors(bad_dt: object) -> None:
    with pytest.raises(TypeError, match="dt must be a real number, got"):
        weighted_acceleration(GOOD, bad_dt)  # type: ignore[arg-type]


def test_zero_dim_array_dt_is_accepted() -> None:
    np.testing.assert_array_equal(
        weighted_acceleration(GOOD, np.array(DT)), weighted_acceleration(GOOD, DT)
    )


def test_rms_needs_one_sample() -> None:
    with pytest.raises(ValueError, match=re.escape("x needs >= 1 samples")):
        rms(np.zeros((2, 0)))


@pytest.mark.parametrize(
    ("bad", "error", "message"),
    [
        (-1.0, ValueError, "frequency_hz must be >= 0, found -1.0"),
        ([1.0, np.nan], ValueError, "frequency_hz must be finite, found nan"),
        ([[1.0], [1.0, 2.0]], ValueError, "frequency_hz must be a rectangular array"),
        ("1 Hz", TypeError, "frequency_hz must be real numeric"),
    ],
)
def test_frequency_validation(bad: object, error: type[Exception], message: str) -> None:
    with pytest.raises(error, match=re.escape(message)):
        wk_weighting(bad)  # type: ignore[arg-type]
    with pytest.raises(error, match=re.escape(message)):
        wk_weighting_complex(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"kt": 0.0}, "kt must be finite and > 0, got 0.0"),
        ({"kt": np.inf}, "kt must be finite and > 0, got inf"),
        ({"bt": -1.0}, "bt must be finite and >= 0, got -1.0"),
        ({"static_load": -5.0}, "static_load must be finite and > 0, got -5.0"),
        ({"tire_defl_rate": None}, "tire_defl_rate may be None only when bt == 0, got bt=10.0"),
        ({"tire_defl_rate": [0.0, 0.0]}, "tire_defl_rate shape (2,) differs from tire_defl (3,)"),
        ({"tire_defl_rate": [0.0, np.nan, 0.0]}, "tire_defl_rate must be finite, found nan"),
        ({"tire_defl": [[[0.0]]]}, "tire_defl must be 1-D or 2-D"),
        ({"tire_defl": []}, "tire_defl needs >= 1 samples"),
    ],
)
def test_tire_load_value_errors(kwargs: dict[str, object], message: str) -> None:
    args: dict[str, object] = {
        "tire_defl": [0.0, 0.001, 0.002],
        "tire_defl_rate": [0.0, 0.1, 0.0],
        "kt": 2e5,
        "bt": 10.0,
        "static_load": 3e3,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=re.escape(message)):
        dynamic_tire_load_ratio(**args)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=re.escape(message)):
        rms_tire_load_ratio(**args)  # type: ignore[arg-type]


def test_tire_load_type_errors() -> None:
    with pytest.raises(TypeError, match="kt must be a real number, got str"):
        dynamic_tire_load_ratio([0.0], None, "stiff", 0.0, 1.0)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="tire_defl must be real numeric"):
        dynamic_tire_load_ratio(["x"], None, 1.0, 0.0, 1.0)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("nperseg", "error", "message"),
    [
        (1, ValueError, "nperseg must satisfy 2 <= nperseg <= 16, got 1"),
        (17, ValueError, "nperseg must satisfy 2 <= nperseg <= 16, got 17"),
        (8.0, TypeError, "nperseg must be an integer, got float"),
        (True, TypeError, "nperseg must be an integer, got bool"),
    ],
)
def test_nperseg_validation(nperseg: object, error: type[Exception], message: str) -> None:
    with pytest.raises(error, match=re.escape(message)):
        acceleration_psd(GOOD, DT, nperseg=nperseg)  # type: ignore[arg-type]


# --- Wk as linear states (cost_weighting="iso2631") ------------------------


def wk_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, f: float) -> complex:
    s = 2j * np.pi * f
    return complex((C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B) + D)[0, 0])


@pytest.mark.parametrize(("freq", "factor"), ISO_WK_TABLE)
def test_wk_state_space_matches_iso_table_within_0p1_db(freq: float, factor: float) -> None:
    from gym_suspension.comfort import wk_state_space

    H = wk_response(*wk_state_space(), freq)
    assert abs(20.0 * np.log10(abs(H) / (factor / 1000.0))) < 0.1
    assert pytest.approx(complex(wk_weighting_complex(freq)), rel=1e-12) == H


@pytest.mark.parametrize("vehicle", ["quarter", "half", "full", "tracked"])
def test_weighted_description_filters_the_vertical_acceleration(vehicle: str) -> None:
    """Road to ``<acc>_wk`` is Wk(j w) times road to ``<acc>``, for every contact; the cost
    weighs the weighted acceleration with ``body_acc`` and the raw one with 0."""
    import gymnasium as gym

    import gym_suspension

    env = gym.make(gym_suspension.VEHICLE_ENV_IDS[vehicle], cost_weighting="iso2631")
    u = env.unwrapped
    v = u.vehicle
    raw = int(v.outputs_of_kind("body_acc")[0])
    weighted = int(v.outputs_of_kind("weighted_body_acc")[0])
    assert v.outputs[weighted] == v.outputs[raw] + "_wk"
    for f in (0.7, 2.0, 5.0, 12.0):
        s = 2j * np.pi * f
        G = np.linalg.solve(s * np.eye(v.n_states) - v.A, v.E + v.Eh / s)
        H = v.C @ G + v.Dr / s
        assert H[weighted] == pytest.approx(wk_weighting_complex(f) * H[raw], rel=1e-9)
    W = u.vehicle_model.W
    assert W[raw] == 0.0 and W[weighted] == u.cost_weights.body_acc
    assert u.cost_weighting == "iso2631"


def test_clairvoyant_optimum_of_the_weighted_cost_bounds_the_lqr() -> None:
    import gymnasium as gym

    from baselines.control import clairvoyant_optimum, vehicle_lqr

    env = gym.make("gym_suspension/HalfCar-v0", cost_weighting="iso2631", road_length=40.0)
    u = env.unwrapped
    env.reset(seed=1)
    T, inputs = u.n_episode_steps, u.episode_inputs
    best = clairvoyant_optimum(u.vehicle_model, inputs.disturbance[:T], inputs.height[:T])
    K = vehicle_lqr(u.vehicle_model).K
    cost = 0.0
    for _ in range(T):
        action = np.clip(-K @ u.state / u.max_force, -1, 1).astype(np.float32)
        cost -= env.step(action)[1] / u.reward_scale
    assert 0.0 < best.total_cost <= cost


def test_unknown_cost_weighting_is_refused() -> None:
    import gymnasium as gym

    import gym_suspension  # noqa: F401

    with pytest.raises(ValueError, match=r"cost_weighting must be one of \('none', 'iso2631'\)"):
        gym.make("gym_suspension/HalfCar-v0", cost_weighting="wk")


# --- Wd and We --------------------------------------------------------------


def _table_deviation_db(weighting: str) -> np.ndarray:
    freqs, factors = np.array(ISO_TABLES[weighting]).T
    return 20.0 * np.log10(comfort.weighting_magnitude(freqs, weighting) / (factors / 1000.0))


@pytest.mark.parametrize("weighting", ["Wd", "We"])
def test_wd_we_match_iso_tables_within_0p1_db(weighting: str) -> None:
    deviation = _table_deviation_db(weighting)
    assert np.max(np.abs(deviation)) < 0.1
    # Rounding the table to three figures accounts for the rest (measured 0.03 dB).
    assert np.max(np.abs(deviation)) < 0.05


def test_wk_low_bands_match_iso_table() -> None:
    """Table 3's Wk below 0.5 Hz (0.1 to 0.4 Hz), beside the bands tested above."""
    low = [(0.1, 31.2), (0.125, 48.6), (0.16, 79.0), (0.2, 121), (0.25, 182), (0.315, 263),
           (0.4, 352)]  # fmt: skip
    freqs, factors = np.array(low).T
    assert np.max(np.abs(20.0 * np.log10(wk_weighting(freqs) / (factors / 1000.0)))) < 0.05


def test_wd_at_10_hz_is_we_at_5_hz() -> None:
    # Wd and We differ only by the a-v transition frequency (2 vs 1 Hz); at 10 and 5 Hz the
    # band limits (0.4, 100 Hz) are flat to 1e-4, so the two agree there.
    assert float(comfort.wd_weighting(10.0)) == pytest.approx(
        float(comfort.we_weighting(5.0)), rel=1e-3
    )
    assert 20.0 * np.log10(0.212 / float(comfort.wd_weighting(10.0))) > 0.4


@pytest.mark.parametrize("weighting", ["Wk", "Wd", "We"])
def test_state_space_is_the_complex_response(weighting: str) -> None:
    A, B, C, D = comfort.weighting_state_space(weighting)
    assert A.shape == ((8, 8) if weighting == "Wk" else (6, 6))
    assert np.all(np.linalg.eigvals(A).real < 0.0)
    freqs = np.concatenate([np.logspace(-2, 3, 60), [f for f, _ in ISO_TABLES["Wd"]]])
    for f in freqs:
        H = wk_response(A, B, C, D, f)
        expected = complex(comfort.weighting_complex(f, weighting))
        assert abs(H - expected) <= 1e-10 * abs(expected)


@pytest.mark.parametrize("weighting", ["Wd", "We"])
def test_wd_we_sections_and_named_functions(weighting: str) -> None:
    name = weighting.lower()
    sections = getattr(comfort, f"{name}_sections")()
    assert len(sections) == 3  # no upward step
    f = np.array([[0.3, 1.0], [7.0, 60.0]])
    product = np.ones(f.shape, dtype=complex)
    for num, den in sections:
        product *= np.polyval(num, 2j * np.pi * f) / np.polyval(den, 2j * np.pi * f)
    np.testing.assert_allclose(
        getattr(comfort, f"{name}_weighting_complex")(f), product, rtol=1e-14
    )
    np.testing.assert_allclose(
        getattr(comfort, f"{name}_weighting")(f), np.abs(product), rtol=1e-14
    )
    A, B, C, D = getattr(comfort, f"{name}_state_space")()
    np.testing.assert_array_equal(A, comfort.weighting_state_space(weighting)[0])
    assert getattr(comfort, f"{name}_weighting")(0.0) == 0.0


def test_wd_we_parameters_are_table_a1() -> None:
    for p, f3 in ((comfort.WD_PARAMETERS, 2.0), (comfort.WE_PARAMETERS, 1.0)):
        assert (p["f1"], p["f2"], p["f3"], p["f4"], p["Q4"], p["K"]) == (
            0.4,
            100.0,
            f3,
            f3,
            0.63,
            1.0,
        )
        assert p["f5"] == p["f6"] == np.inf
        assert p["Q1"] == pytest.approx(1.0 / np.sqrt(2.0))
    # High above f4 the transition falls as 1/f (velocity): Wd = f3/f there.
    assert float(comfort.wd_weighting(20.0)) == pytest.approx(2.0 / 20.0, rel=0.01)


@pytest.mark.parametrize("weighting", ["Wd", "We"])
@pytest.mark.parametrize("k", [3, 20, 123])
def test_wd_we_weighted_sinusoid(weighting: str, k: int) -> None:
    f = _bin_frequency(k)
    h = complex(comfort.weighting_complex(f, weighting))
    acc = 0.8 * np.cos(2 * np.pi * f * T)
    expected = 0.8 * abs(h) * np.cos(2 * np.pi * f * T + np.angle(h))
    named = getattr(comfort, f"{weighting.lower()}_weighted_acceleration")
    np.testing.assert_allclose(named(acc, DT), expected, atol=1e-12)
    np.testing.assert_allclose(weighted_acceleration(acc, DT, weighting), expected, atol=1e-12)
    assert weighted_rms(acc, DT, weighting) == pytest.approx(0.8 * abs(h) / np.sqrt(2), rel=1e-10)
    assert vdv(acc, DT, weighting=weighting) == pytest.approx(
        0.8 * abs(h) * (3.0 * N * DT / 8.0) ** 0.25, rel=1e-10
    )
    assert crest_factor(acc, DT, weighting=weighting) == pytest.approx(np.sqrt(2.0), rel=2e-3)


@pytest.mark.parametrize("bad", ["wd", "Wf", None, 3])
def test_unknown_weighting_is_refused(bad: object) -> None:
    message = f"weighting must be one of ('Wk', 'Wd', 'We'), got {bad!r}"
    with pytest.raises(ValueError, match=re.escape(message)):
        comfort.weighting_complex(1.0, bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=re.escape(message)):
        comfort.weighting_state_space(bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=re.escape(message)):
        weighted_rms(GOOD, DT, bad)  # type: ignore[arg-type]


# --- Annex C comfort reactions and the vibration total value ---------------


@pytest.mark.parametrize(
    ("a_w", "names"),
    [
        (0.0, ("not uncomfortable",)),
        (0.3149, ("not uncomfortable",)),
        (0.315, ("a little uncomfortable",)),
        (0.4999, ("a little uncomfortable",)),
        (0.5, ("a little uncomfortable", "fairly uncomfortable")),
        (0.63, ("a little uncomfortable", "fairly uncomfortable")),
        (0.6301, ("fairly uncomfortable",)),
        (0.8, ("fairly uncomfortable", "uncomfortable")),
        (1.0, ("fairly uncomfortable", "uncomfortable")),
        (1.0001, ("uncomfortable",)),
        (1.25, ("uncomfortable", "very uncomfortable")),
        (1.6, ("uncomfortable", "very uncomfortable")),
        (1.6001, ("very uncomfortable",)),
        (2.0, ("very uncomfortable",)),
        (2.0001, ("very uncomfortable", "extremely uncomfortable")),
        (2.5, ("very uncomfortable", "extremely uncomfortable")),
        (2.5001, ("extremely uncomfortable",)),
        (40.0, ("extremely uncomfortable",)),
    ],
)
def test_comfort_reaction_at_the_band_edges(a_w: float, names: tuple[str, ...]) -> None:
    assert comfort.comfort_reaction(a_w) == names
    assert comfort.comfort_reaction(np.float32(a_w) if a_w == 0.0 else a_w) == names


@pytest.mark.parametrize(
    ("bad", "error", "message"),
    [
        (-0.1, ValueError, "a_w must be finite and >= 0, got -0.1"),
        (np.nan, ValueError, "a_w must be finite and >= 0, got nan"),
        ("0.3", TypeError, "a_w must be a real number, got str"),
        ([0.3], TypeError, "a_w must be a real number, got list"),
    ],
)
def test_comfort_reaction_refuses_bad_values(
    bad: object, error: type[Exception], message: str
) -> None:
    with pytest.raises(error, match=re.escape(message)):
        comfort.comfort_reaction(bad)  # type: ignore[arg-type]


def test_vibration_total_value() -> None:
    assert comfort.vibration_total_value({"z": 0.3, "x": 0.4}) == pytest.approx(0.5)
    # Rotational axes: k in m/rad turns rad/s^2 into m/s^2 (clause 8.2.2.1).
    value = comfort.vibration_total_value({"z": 0.3, "pitch": 1.0, "roll": 0.5})
    assert value == pytest.approx(np.sqrt(0.3**2 + 0.4**2 + (0.63 * 0.5) ** 2))
    health = {**comfort.SEAT_COMFORT_FACTORS, "x": 1.4, "y": 1.4}
    assert comfort.vibration_total_value({"x": 1.0}, health) == pytest.approx(1.4)
    batch = comfort.vibration_total_value({"z": [0.3, 0.6], "yaw": [0.0, 1.0]})
    np.testing.assert_allclose(batch, [0.3, np.hypot(0.6, 0.2)])


@pytest.mark.parametrize(
    ("values", "factors", "error", "message"),
    [
        ({}, None, TypeError, "values must be a non-empty mapping"),
        ([0.3], None, TypeError, "values must be a non-empty mapping"),
        ({"z": 0.3}, [1.0], TypeError, "factors must be a mapping"),
        ({"vertical": 0.3}, None, ValueError, "values has axis 'vertical'; the factors have"),
        ({"z": -0.3}, None, ValueError, "values['z'] must be >= 0, found -0.3"),
        ({"z": np.inf}, None, ValueError, "values['z'] must be finite, found inf"),
        ({"z": 0.3}, {"z": -1.0}, ValueError, "factors['z'] must be finite and >= 0, got -1.0"),
    ],
)
def test_vibration_total_value_refuses_bad_input(
    values: object, factors: object, error: type[Exception], message: str
) -> None:
    kwargs = {} if factors is None else {"factors": factors}
    with pytest.raises(error, match=re.escape(message)):
        comfort.vibration_total_value(values, **kwargs)  # type: ignore[arg-type]


# --- We on pitch and roll in the cost (cost_weighting="iso2631") -----------

ROTATING = ["half", "full", "tracked"]
DISTINCT_WEIGHTS = {"body_acc": 1.3, "pitch_acc": 0.7, "roll_acc": 2.1, "susp_defl": 40.0,
                    "tire_defl": 900.0, "force": 2e-6}  # fmt: skip


def _iso_env(vehicle: str, **kwargs: object):  # noqa: ANN202
    import gymnasium as gym

    import gym_suspension

    options = {"road_length": 40.0, "n_harmonics": 20, **kwargs}
    return gym.make(gym_suspension.VEHICLE_ENV_IDS[vehicle], cost_weighting="iso2631", **options)


@pytest.mark.parametrize("vehicle", ROTATING)
def test_pitch_and_roll_go_through_we(vehicle: str) -> None:
    """Road to ``<acc>_we`` is We(j w) times road to ``<acc>`` for pitch and roll; the cost
    weighs the weighted ones with ``pitch_acc``/``roll_acc`` and the raw ones with 0."""
    from gym_suspension.physics.cost import CostWeights

    u = _iso_env(vehicle, cost_weights=CostWeights(**DISTINCT_WEIGHTS)).unwrapped
    v, W = u.vehicle, u.vehicle_model.W
    kinds = ["pitch_acc", "roll_acc"] if vehicle == "full" else ["pitch_acc"]
    assert ("roll_acc" in v.output_kinds) == (vehicle == "full")
    for kind in kinds:
        raw = int(v.outputs_of_kind(kind)[0])
        weighted = int(v.outputs_of_kind(f"weighted_{kind}")[0])
        assert v.outputs[weighted] == v.outputs[raw] + "_we"
        assert W[raw] == 0.0 and W[weighted] == DISTINCT_WEIGHTS[kind]
        for f in (0.3, 1.0, 4.0, 15.0):
            s = 2j * np.pi * f
            G = np.linalg.solve(s * np.eye(v.n_states) - v.A, v.E + v.Eh / s)
            H = v.C @ G + v.Dr / s
            we = comfort.we_weighting_complex(f)
            assert H[weighted] == pytest.approx(we * H[raw], rel=1e-9)
    assert sum(name.endswith(("_wk8", "_we6")) for name in v.states) == 1 + len(kinds)


@pytest.mark.parametrize("vehicle", ROTATING)
def test_cost_is_the_sum_of_the_weighted_outputs_squares(vehicle: str) -> None:
    from baselines.evaluation.rollout import rollout
    from baselines.policies import LQRPolicy
    from gym_suspension.physics.cost import CostWeights

    env = _iso_env(vehicle, cost_weights=CostWeights(**DISTINCT_WEIGHTS), max_force=1e6)
    traj = rollout(env, LQRPolicy(env), 3)
    expected = DISTINCT_WEIGHTS["force"] * np.sum(traj.force**2, axis=1)
    kinds = env.unwrapped.vehicle.output_kinds
    for name, kind in zip(traj.output_names, kinds, strict=True):
        if kind in ("body_acc", "pitch_acc", "roll_acc"):
            continue  # the raw accelerations: their weighted outputs carry the cost
        weight = DISTINCT_WEIGHTS[kind.removeprefix("weighted_")]
        expected = expected + weight * traj.output(name) ** 2
    assert np.any(traj.outputs[:, list(kinds).index("weighted_pitch_acc")] != 0.0)
    np.testing.assert_allclose(traj.cost, expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("vehicle", ROTATING)
def test_weighted_clairvoyant_optimum_bounds_every_baseline(vehicle: str) -> None:
    from baselines.evaluation.controllers import baseline_controllers
    from baselines.evaluation.rollout import rollout

    costs, optimum = {}, None
    for name, spec in baseline_controllers().items():
        env = _iso_env(vehicle, obs_mode=spec.obs_mode, max_force=1e6)
        traj = rollout(env, spec.build(env), 11)
        costs[name] = float(np.sum(traj.cost))
        optimum = traj.optimal_mean_cost * traj.cost.size
    assert optimum is not None and optimum > 0.0
    for name, cost in costs.items():
        assert cost >= optimum * (1 - 1e-7), (vehicle, name, cost, optimum)
    assert costs["clairvoyant"] == pytest.approx(optimum, rel=1e-6)
