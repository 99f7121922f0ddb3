"""XL430-W250 unit conversions against the e-Manual / Interbotix driver numbers."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest

from xsarm_twist.core.servo import dynamixel as dxl


# ------------------------------------------------------------------ constants
def test_constants_match_the_data_sheet():
    assert dxl.TICKS_PER_REV == 4096
    assert dxl.RAD_PER_TICK == pytest.approx(2 * math.pi / 4096, rel=1e-15)
    assert dxl.RAD_PER_TICK == pytest.approx(0.001534, abs=5e-7)  # 0.088°/pulse
    # 0.229 rpm in rad/s: the driver's 0.0239808 agrees with the exact value to 1e-6 relative
    assert dxl.VELOCITY_UNIT == 0.0239808
    assert dxl.VELOCITY_UNIT_EXACT == pytest.approx(0.229 * 2 * math.pi / 60, rel=1e-15)
    assert dxl.VELOCITY_UNIT == pytest.approx(dxl.VELOCITY_UNIT_EXACT, rel=1e-6)
    # Velocity_Limit 131 = 30.0 rpm = 3.1415 rad/s, just below pi
    assert dxl.VELOCITY_LIMIT_RAW == 131
    assert dxl.VELOCITY_LIMIT == pytest.approx(3.1414848, abs=1e-12)
    assert dxl.VELOCITY_LIMIT < math.pi
    # 214.577 rev/min^2 = 0.3745 rad/s^2 (e-Manual unit)
    assert dxl.PROFILE_ACCEL_UNIT == pytest.approx(0.3745, abs=1e-4)
    # 57 rpm no-load at 11.1 V = 5.97 rad/s
    assert dxl.NO_LOAD_SPEED == pytest.approx(5.97, abs=5e-3)
    assert dxl.PWM_SPEED_PER_COUNT * dxl.PWM_LIMIT == pytest.approx(dxl.NO_LOAD_SPEED, rel=1e-15)


def test_profile_acceleration_follows_the_e_manual_timing():
    # 15 counts ~ 5.6 rad/s^2; the 64-ms rule and the data-sheet unit agree to 0.06 %
    assert dxl.profile_acceleration_rad_s2(15) == pytest.approx(5.6, abs=0.05)
    assert dxl.profile_acceleration_rad_s2(1) == pytest.approx(dxl.PROFILE_ACCEL_UNIT, rel=6e-4)
    assert dxl.profile_acceleration_rad_s2(1) == pytest.approx(0.0239808 / 0.064, rel=1e-15)
    assert math.isinf(dxl.profile_acceleration_rad_s2(0))


# ------------------------------------------------------------------ positions
def test_position_mapping_reference_points():
    assert dxl.position_from_raw(2048) == 0.0
    assert dxl.position_from_raw(0) == pytest.approx(-math.pi, abs=1e-15)
    assert dxl.position_from_raw(4096) == pytest.approx(math.pi, abs=1e-15)
    assert dxl.position_from_raw(1024) == pytest.approx(-math.pi / 2, abs=1e-15)
    # px100.yaml shoulder Min/Max_Position_Limit 784 / 3265 = -1.9390 / 1.8669 rad
    assert dxl.position_from_raw(784) == pytest.approx(-1.9390, abs=5e-5)
    assert dxl.position_from_raw(3265) == pytest.approx(1.8669, abs=5e-5)
    assert dxl.position_to_raw(0.0) == 2048
    assert dxl.position_to_raw(-math.pi) == 0
    assert isinstance(dxl.position_to_raw(0.3), int)


def test_quantize_position_lands_on_ticks_within_half_a_tick():
    rng = np.random.default_rng(0)
    q = rng.uniform(-4.0, 4.0, 1000)
    qq = dxl.quantize_position(q)
    ticks = qq / dxl.RAD_PER_TICK + 2048
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-9)
    assert np.max(np.abs(qq - q)) <= dxl.RAD_PER_TICK / 2 + 1e-15
    # idempotent, and a tick value maps to itself
    np.testing.assert_array_equal(dxl.quantize_position(qq), qq)
    assert dxl.quantize_position(0.001) == pytest.approx(dxl.RAD_PER_TICK, abs=1e-15)
    assert dxl.quantize_position(0.0007) == 0.0


# ------------------------------------------------------------------ velocities
@pytest.mark.parametrize(
    "cmd, raw",
    [(0.02, 0), (-0.02, 0), (0.0239808, 1), (0.024, 1), (-0.05, -2), (0.05, 2), (1.0, 41), (-1.0, -41), (0.0, 0)],
)
def test_goal_velocity_truncates_toward_zero(cmd, raw):
    assert dxl.goal_velocity_raw(cmd) == raw


def test_goal_velocity_handout_examples_in_si():
    assert dxl.velocity_from_raw(dxl.goal_velocity_raw(0.02)) == 0.0
    assert dxl.velocity_from_raw(dxl.goal_velocity_raw(-0.05)) == pytest.approx(-0.0479616, abs=1e-15)
    np.testing.assert_array_equal(dxl.goal_velocity_raw(np.array([0.02, -0.05, 1.0])), [0, -2, 41])


def test_clamp_velocity_raw():
    assert dxl.clamp_velocity_raw(500) == 131
    assert dxl.clamp_velocity_raw(-500) == -131
    assert dxl.clamp_velocity_raw(41) == 41
    np.testing.assert_array_equal(dxl.clamp_velocity_raw(np.array([-200, 0, 200])), [-131, 0, 131])


def test_quantize_velocity_rounds_to_nearest_count():
    rng = np.random.default_rng(1)
    v = rng.uniform(-3.5, 3.5, 1000)
    vq = dxl.quantize_velocity(v)
    counts = vq / dxl.VELOCITY_UNIT
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
    assert np.max(np.abs(vq - v)) <= dxl.VELOCITY_UNIT / 2 + 1e-15
    # rounds (0.7 count -> 1), unlike the goal conversion, which truncates (-> 0)
    assert dxl.quantize_velocity(0.7 * dxl.VELOCITY_UNIT) == dxl.VELOCITY_UNIT
    assert dxl.goal_velocity_raw(0.7 * dxl.VELOCITY_UNIT) == 0


# ------------------------------------------------------------------ profiles
def test_velocity_ramp_time_time_profile_is_the_register_in_ms():
    for goal, current in ((41, 0), (1, 0), (-131, 131), (10, 5.5)):
        assert dxl.velocity_ramp_time("time", 300, goal, current) == 0.3
    assert dxl.velocity_ramp_time("TIME", 1, 41, 0) == 0.001


def test_velocity_ramp_time_velocity_profile_is_64_delta_over_p_ms():
    assert dxl.velocity_ramp_time("velocity", 15, 41, 0) == pytest.approx(64 * 41 / 15 / 1000, rel=1e-15)
    assert dxl.velocity_ramp_time("velocity", 15, -41, 41) == pytest.approx(64 * 82 / 15 / 1000, rel=1e-15)
    assert dxl.velocity_ramp_time("velocity", 100, 20.5, 0.0) == pytest.approx(64 * 20.5 / 100 / 1000, rel=1e-15)


def test_velocity_ramp_time_zero_means_no_ramp():
    assert dxl.velocity_ramp_time("time", 0, 41, 0) == 0.0
    assert dxl.velocity_ramp_time("velocity", 0, 41, 0) == 0.0
    assert dxl.velocity_ramp_time("time", 300, 41, 41) == 0.0


def test_time_profile_durations_cap_acceleration_at_half_the_move():
    assert dxl.time_profile_durations(2000, 300) == (0.3, 2.0)
    assert dxl.time_profile_durations(400, 300) == (0.2, 0.4)
    assert dxl.time_profile_durations(0, 300) == (0.0, 0.0)


def test_profile_errors_list_valid_values():
    with pytest.raises(ValueError, match=r"\['velocity', 'time'\]"):
        dxl.velocity_ramp_time("trapezoid", 300, 41, 0)
    for bad in (-1, 32768, 2.5, float("nan"), True, "300"):
        with pytest.raises(ValueError, match="profile_acceleration"):
            dxl.velocity_ramp_time("time", bad, 41, 0)
    with pytest.raises(ValueError, match="profile_velocity"):
        dxl.time_profile_durations(-5, 0)


def test_docstring_examples_of_the_servo_model_and_the_config_readers():
    from xsarm_twist.core.servo import bank, engines, motion, profiles, servo_state
    from xsarm_twist.sim import configs

    for module in (dxl, profiles, motion, servo_state, engines, bank, configs):
        result = doctest.testmod(module)
        assert result.attempted > 0 and result.failed == 0, module.__name__
