"""Tests of joint-state interpolation and secant velocities."""

from __future__ import annotations

import math

import numpy as np
import pytest

from xsarm_twist.core.interpolation import ExtrapolationError, interpolate_joint_states, secant_velocity

EPS = np.finfo(float).eps


@pytest.fixture
def linear_data(rng):
    t = np.cumsum(rng.uniform(0.005, 0.015, 50))  # irregular stamps
    a, b = rng.normal(size=4), rng.normal(size=4)
    return t, a + b * t[:, None], a, b


def test_linear_data_is_reproduced_exactly_up_to_rounding(linear_data, rng):
    t, q, a, b = linear_data
    tq = rng.uniform(t[0], t[-1], 200)
    out = interpolate_joint_states(t, q, tq)
    assert out.shape == (200, 4)
    assert np.allclose(out, a + b * tq[:, None], rtol=0, atol=8 * EPS * np.abs(q).max())


def test_queries_at_stamps_return_the_samples_bit_for_bit(linear_data):
    t, q, _, _ = linear_data
    assert np.array_equal(interpolate_joint_states(t, q, t), q)
    single = interpolate_joint_states(t, q, t[-1])
    assert single.shape == (4,) and np.array_equal(single, q[-1])


def test_sinusoid_error_is_second_order():
    # |error| ≤ h²/8 · max|q̈| for linear interpolation with spacing h
    t = np.arange(0.0, 2.0, 0.01)
    q = np.sin(2 * math.pi * t)[:, None]
    tq = np.linspace(0.0, t[-1], 777)
    err = np.abs(interpolate_joint_states(t, q, tq)[:, 0] - np.sin(2 * math.pi * tq))
    assert err.max() <= 0.01**2 / 8 * (2 * math.pi) ** 2 * 1.0001


def test_extrapolation_raises_a_typed_value_error(linear_data):
    t, q, _, _ = linear_data
    with pytest.raises(ExtrapolationError, match=r"outside the joint-state data .* s before the first sample") as info:
        interpolate_joint_states(t, q, [t[0] - 1e-3, t[1]])
    assert isinstance(info.value, ValueError)
    assert info.value.t == pytest.approx(t[0] - 1e-3) and info.value.t_last == t[-1]
    with pytest.raises(ExtrapolationError, match="after the last sample"):
        interpolate_joint_states(t, q, t[-1] + 1e-9)


def test_tolerance_extends_the_end_segments(linear_data):
    t, q, a, b = linear_data
    out = interpolate_joint_states(t, q, [t[0] - 1e-3, t[-1] + 1e-3], tolerance=2e-3)
    assert np.allclose(out, a + b * np.array([t[0] - 1e-3, t[-1] + 1e-3])[:, None], atol=1e-14)
    # one sample: held constant within the tolerance
    assert np.array_equal(interpolate_joint_states(t[:1], q[:1], t[0] + 1e-4, tolerance=1e-3), q[0])
    with pytest.raises(ExtrapolationError):
        interpolate_joint_states(t[:1], q[:1], t[0] + 1e-4)


def test_secant_velocity(linear_data):
    t, q, _, b = linear_data
    assert np.allclose(secant_velocity(t, q, t[3] + 0.001, t[20] - 0.002), b, rtol=0, atol=1e-12)
    # for q = t² between two stamps the secant is exact: (t1² − t0²)/(t1 − t0) = t0 + t1
    tt = np.array([0.0, 0.5, 1.0, 1.5])
    assert secant_velocity(tt, (tt**2)[:, None], 0.5, 1.5)[0] == pytest.approx(2.0, abs=1e-15)
    with pytest.raises(ValueError, match="needs t1 > t0"):
        secant_velocity(t, q, t[5], t[5])


def test_input_validation(linear_data):
    t, q, _, _ = linear_data
    with pytest.raises(ValueError, match=r"strictly increasing: stamps\[2\]"):
        interpolate_joint_states([0.0, 0.1, 0.1], np.zeros((3, 2)), 0.05)
    with pytest.raises(ValueError, match=r"q must have shape \(50, n\) to match stamps, got \(49, 4\)"):
        interpolate_joint_states(t, q[:-1], t[0])
    with pytest.raises(ValueError, match=r"stamps must have shape \(N,\)"):
        interpolate_joint_states(np.empty(0), np.empty((0, 4)), 0.0)
    with pytest.raises(ValueError, match="must be finite"):
        interpolate_joint_states(t, np.where(q > 0, np.nan, q), t[0])
    with pytest.raises(ValueError, match="t_query must be finite"):
        interpolate_joint_states(t, q, np.nan)
    with pytest.raises(ValueError, match=r"t_query must be a scalar or shape \(M,\)"):
        interpolate_joint_states(t, q, np.zeros((2, 2)))
