"""Position mode as the XL430 behaves (issue 19): goals clamped to the motor config's position-limit
registers, moves never faster than Velocity_Limit, whatever the goal or the profile.

The limits are read from the shipped motor config with PyYAML here (ticks → rad by the e-Manual's
(raw − 2048)·π/2048), not through the code under test; velocities are checked on a dense grid of
the closed-form motion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from tests.servo_specs import CONFIG, SLEEP
from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.bank import ServoBank, get_profile

ARM = ["waist", "shoulder", "elbow", "wrist_angle"]
MOTORS = yaml.safe_load((CONFIG / "px100.yaml").read_text())["motors"]
#: The registers' limits [rad] and Velocity_Limit [rad/s] (131 counts of 0.229 rpm).
REG_LIMITS = {j: ((MOTORS[j]["Min_Position_Limit"] - 2048) * math.pi / 2048,
                  (MOTORS[j]["Max_Position_Limit"] - 2048) * math.pi / 2048) for j in ARM}
#: (xs_sdk's 0.0239808 rad/s per count is the e-Manual's 0.229 rpm to 2e-6: the model uses the driver's)
V_LIMIT = 131 * 0.229 * 2 * math.pi / 60 * (1 + 2e-6)


def configured_bank(specs, profile="hardware", ptype="velocity", pv=0, pa=0) -> ServoBank:
    bank = ServoBank(specs, get_profile(profile, stamp_jitter_s=0.0), list(SLEEP))
    for j in bank.joint_names:
        assert bank.load_eeprom(j, dict(MOTORS[j])) == []
    bank.set_operating_mode(ARM, "position", ptype, pv, pa)
    return bank


def trace(bank, seconds, dt=0.001):
    q, v = [], []
    for _ in range(int(round(seconds / dt))):
        bank.step(dt)
        q.append(bank.true_positions()[:4].copy())
        v.append(bank.true_velocities()[:4].copy())
    return np.array(q), np.array(v)


@pytest.mark.parametrize("ptype, pv, pa", [("velocity", 0, 0), ("velocity", 500, 0), ("time", 2000, 300),
                                           ("time", 100, 0)])
def test_a_huge_goal_is_clamped_and_reached_at_the_velocity_limit(specs, limits, ptype, pv, pa):
    """Issue 19: [3.4e38, -1.88, 1.5, 0.8] moved the waist 3.14 rad in 10 ms with velocity 0."""
    bank = configured_bank(specs, ptype=ptype, pv=pv, pa=pa)
    bank.command_many(ARM, [3.4e38, -1.88, 1.5, 0.8])
    lo, hi = REG_LIMITS["waist"]
    assert bank.goals["waist"] == pytest.approx(dxl.quantize_position(hi), abs=1e-12)
    q, v = trace(bank, 2.5)
    assert np.max(np.abs(v)) <= V_LIMIT * (1 + 1e-9)
    assert np.max(np.abs(np.diff(q[:, 0]))) <= V_LIMIT * 0.001 * (1 + 1e-9)  # per millisecond
    assert q[-1, 0] <= hi + 1e-12 and q[-1, 0] == pytest.approx(min(hi, limits["waist"][1]), abs=1e-3)


def test_ten_radians_everywhere_stops_each_joint_at_its_limit_within_pi_per_second(specs, limits):
    """Issue 19: [10, 10, 10, 10] drove all four joints into their stops at 5.3–5.9 rad/s."""
    bank = configured_bank(specs)
    bank.command_many(ARM, [10.0] * 4)
    q, v = trace(bank, 4.0)
    assert np.max(np.abs(v)) <= V_LIMIT * (1 + 1e-9)
    for i, j in enumerate(ARM):
        stop = min(REG_LIMITS[j][1], limits[j][1])
        assert q[-1, i] == pytest.approx(stop, abs=dxl.RAD_PER_TICK) and np.all(q[:, i] <= limits[j][1] + 1e-12)


def test_a_time_profile_too_short_for_its_distance_is_stretched_to_the_limit(specs):
    bank = configured_bank(specs, ptype="time", pv=500, pa=100)  # 0.5 s for the move below: 6 rad/s
    goal = dxl.quantize_position(REG_LIMITS["waist"][0] + 0.05)
    bank.command("waist", goal)
    q, v = trace(bank, 3.0)
    assert np.max(np.abs(v[:, 0])) == pytest.approx(V_LIMIT, rel=4e-6)
    assert q[-1, 0] == pytest.approx(goal, abs=1e-12) and v[-1, 0] == 0.0


def test_the_ideal_profile_clamps_goals_but_keeps_its_step(specs):
    bank = configured_bank(specs, "ideal")
    bank.command("elbow", 1e9)
    bank.step(0.0)
    assert bank.true_positions()[2] == pytest.approx(REG_LIMITS["elbow"][1], abs=1e-12)


def test_interbotix_sim_takes_the_goal_as_xs_sdk_sim_does(specs):
    bank = ServoBank(specs, get_profile("interbotix-sim"), list(SLEEP))
    bank.set_operating_mode(ARM, "position", "velocity", 0, 0)
    bank.command("waist", 5.0)
    assert bank.goals["waist"] == 5.0


def test_a_non_finite_goal_changes_nothing(specs):
    bank = configured_bank(specs)
    before = bank.goals
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="non-finite"):
            bank.command_many(ARM, [0.0, bad, 0.0, 0.0])
    assert bank.goals == before
