"""Tests for gym_suspension.vehicles.quarter_params (Table 2 of the paper, validation, static
load)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gym_suspension.vehicles.mechanics import GRAVITY
from gym_suspension.vehicles.quarter_params import QuarterCarParams

TABLE_2 = {
    "ms": 972.2,
    "mu": 113.6,
    "ks": 42719.6,
    "kt": 101115.0,
    "bs": 1095.0,
    "bt": 14.6,
}
FIELDS = tuple(TABLE_2)
POSITIVE = ("ms", "mu", "ks", "kt")
NON_NEGATIVE = ("bs", "bt")


def test_table_2_defaults():
    p = QuarterCarParams()
    for name, value in TABLE_2.items():
        assert getattr(p, name) == value
        assert type(getattr(p, name)) is float
    assert QuarterCarParams.field_names() == FIELDS


def test_frozen():
    p = QuarterCarParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.ms = 1.0  # type: ignore[misc]


def test_static_tire_load():
    p = QuarterCarParams()
    assert GRAVITY == 9.80665
    assert p.static_tire_load == pytest.approx((972.2 + 113.6) * 9.80665, rel=1e-15)
    q = QuarterCarParams(ms=500.0, mu=50.0)
    assert q.static_tire_load == pytest.approx(550.0 * 9.80665, rel=1e-15)


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(name, value):
    with pytest.raises(ValueError, match=rf"QuarterCarParams\.{name} must be finite"):
        QuarterCarParams(**{name: value})


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1.0, -1e-300])
def test_non_positive_mass_or_stiffness_rejected(name, value):
    with pytest.raises(ValueError, match=rf"QuarterCarParams\.{name} must be > 0"):
        QuarterCarParams(**{name: value})


@pytest.mark.parametrize("name", NON_NEGATIVE)
def test_negative_damping_rejected(name):
    with pytest.raises(ValueError, match=rf"QuarterCarParams\.{name} must be >= 0"):
        QuarterCarParams(**{name: -1e-9})


@pytest.mark.parametrize("name", NON_NEGATIVE)
def test_zero_damping_allowed(name):
    assert getattr(QuarterCarParams(**{name: 0.0}), name) == 0.0


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("value", [None, "heavy", [1.0], {"a": 1}, object(), 1j])
def test_non_numeric_rejected(name, value):
    with pytest.raises(TypeError, match=rf"QuarterCarParams\.{name} must be a real number"):
        QuarterCarParams(**{name: value})


@pytest.mark.parametrize("value", [True, "972.2"], ids=["bool", "numeric-string"])
def test_bool_and_numeric_string_rejected(value):
    # A bool or a string is not a real number (the environment's own keyword arguments
    # reject both, and the check in __post_init__ singles out bool); float() must not
    # silently turn them into masses.
    with pytest.raises(TypeError, match=r"QuarterCarParams\.ms must be a real number"):
        QuarterCarParams(ms=value)


@pytest.mark.parametrize(
    "value", [np.float64(2.5), np.float32(2.5), np.int64(3), 3, np.array(2.5)[()]]
)
def test_numeric_types_accepted_and_converted(value):
    p = QuarterCarParams(ms=value)
    assert type(p.ms) is float
    assert p.ms == float(value)


def test_replace_changes_and_validates():
    p = QuarterCarParams()
    q = p.replace(ms=500.0, bt=0.0)
    assert q.ms == 500.0 and q.bt == 0.0
    assert q.mu == p.mu and q.ks == p.ks
    assert p.ms == 972.2  # original unchanged
    with pytest.raises(ValueError, match=r"QuarterCarParams\.ks must be > 0"):
        p.replace(ks=-5.0)
    with pytest.raises(ValueError, match=r"QuarterCarParams\.bs must be finite"):
        p.replace(bs=math.nan)


def test_replace_unknown_field():
    with pytest.raises(ValueError, match=r"unknown QuarterCarParams field\(s\) \['mass'\]"):
        QuarterCarParams().replace(mass=1.0)
    with pytest.raises(ValueError, match=r"allowed: \['ms', 'mu', 'ks', 'kt', 'bs', 'bt'\]"):
        QuarterCarParams().replace(ms=1.0, zz=2.0)


def test_equality_and_hash():
    assert QuarterCarParams() == QuarterCarParams()
    assert hash(QuarterCarParams()) == hash(QuarterCarParams(ms=972.2))
    assert QuarterCarParams() != QuarterCarParams(ms=900.0)
