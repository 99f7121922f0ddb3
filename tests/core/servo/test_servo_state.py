"""One servo's state (xsarm_twist.core.servo.servo_state): joint specs, defaults, derived registers.

Oracles: the register units written out here (2048 ticks = 0 rad, 0.229 rpm counts) and the
control table's documented defaults.
"""

from __future__ import annotations

import math

import pytest

from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.servo_state import (
    DERIVED_REGISTERS,
    RAM_RESET,
    JointSpec,
    ServoState,
    read_derived_register,
)


def test_joint_spec_validation():
    with pytest.raises(ValueError, match="lower < upper"):
        JointSpec("j", 1.0, -1.0, 3.0)
    with pytest.raises(ValueError, match="velocity_limit"):
        JointSpec("j", -1.0, 1.0, 0.0)
    JointSpec("g", -math.inf, math.inf, 3.0, has_stops=False)  # continuous: limits ignored


def test_new_servo_has_the_driver_defaults():
    s = ServoState(JointSpec("elbow", -2.1, 1.6, 3.14), 0.25)
    assert (s.mode, s.profile_type, s.profile_velocity, s.profile_acceleration, s.torque) == (
        "position", "velocity", 0, 0, True,
    )
    assert (s.vel_goal, s.pos_goal, s.pwm_goal) == (0.0, 0.25, 0.0)
    assert not DERIVED_REGISTERS & set(s.regs)  # derived registers are computed, never stored
    assert set(RAM_RESET) <= set(s.regs)
    assert all(not dxl.CONTROL_TABLE[name].eeprom for name in RAM_RESET)


def test_derived_registers_in_raw_units():
    s = ServoState(JointSpec("waist", -3.14, 3.14, 3.14), 0.0)
    s.mode, s.vel_goal, s.pos_goal, s.pwm_goal = "velocity", 41 * dxl.VELOCITY_UNIT, math.pi / 2, 0.0
    q, v = -math.pi / 2, 11 * dxl.VELOCITY_UNIT  # a quarter turn below centre, 11 counts
    reg = {name: read_derived_register(s, name, q, v, 2.5) for name in DERIVED_REGISTERS}
    assert reg["Present_Position"] == reg["Position_Trajectory"] == 2048 - 1024
    assert reg["Goal_Position"] == 2048 + 1024
    assert reg["Present_Velocity"] == reg["Velocity_Trajectory"] == 11
    assert reg["Goal_Velocity"] == 41
    assert reg["Operating_Mode"] == dxl.OPERATING_MODE_VALUES["velocity"]
    assert reg["Torque_Enable"] == 1
    # Moving: |velocity| above Moving_Threshold (default 10 counts)
    assert reg["Moving"] == 1 and reg["Moving_Status"] == 2
    slow = 10 * dxl.VELOCITY_UNIT
    assert read_derived_register(s, "Moving", q, slow, 0.0) == 0
    assert read_derived_register(s, "Moving_Status", q, slow, 0.0) == 1
    assert reg["Realtime_Tick"] == 2500  # ms, modulo 32768
    assert read_derived_register(s, "Realtime_Tick", q, v, 40.0) == 40000 - 32768
    assert reg["Present_Load"] == 0 and reg["Hardware_Error_Status"] == 0 and reg["Present_PWM"] == 0
