"""The servo model's control table: registers by name, in raw units, acting on the motion as on the XL430.

Oracles: the e-Manual's units (2048 ticks = 0 rad, 0.229 rpm counts, ms in a time profile) and the
closed-form trapezoid (a time-profile move lasts exactly Profile_Velocity ms).
"""

from __future__ import annotations

import pytest

from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.bank import JointSpec, ServoBank, get_profile

SPECS = [JointSpec("waist", -3.14, 3.14, 3.14), JointSpec("elbow", -2.1, 1.6, 3.14)]
EXACT = 1e-12


def bank(profile="hardware"):
    b = ServoBank(SPECS, get_profile(profile), [0.0, 0.5])
    b.set_operating_mode(["waist", "elbow"], "position", "time", 2000, 300)
    return b


@pytest.mark.parametrize("moving_ms", [1000, 3000])
def test_profile_velocity_register_is_the_move_time(moving_ms):
    b = bank("ideal")
    b.write_register(["waist"], "Profile_Velocity", moving_ms)
    assert b.read_register("waist", "Profile_Velocity") == moving_ms
    b.command("waist", 1.0)
    b.step(moving_ms / 1000.0 - 0.01)
    assert b.true_velocities()[0] > 0.0  # still moving just before the end
    b.step(0.01)
    assert b.true_positions()[0] == pytest.approx(1.0, abs=EXACT) and b.true_velocities()[0] == pytest.approx(0.0, abs=EXACT)


def test_goal_and_present_registers_in_raw_units():
    b = bank()
    b.write_register("waist", "Goal_Position", 2048 + 512)  # +pi/4, moves like a command
    assert b.goals["waist"] == pytest.approx(dxl.position_from_raw(2560), abs=EXACT)
    b.step(2.0)
    assert b.read_register("waist", "Present_Position") == 2560
    assert b.read_register("elbow", "Present_Position") == dxl.position_to_raw(0.5)
    assert b.read_register("waist", "Present_Velocity") == 0 and b.read_register("waist", "Moving") == 0
    b.set_operating_mode(["waist"], "velocity", "time", 0, 300)
    for raw in (15, -42, 131):  # raw goals that a float round trip through rad/s would truncate wrongly
        b.write_register("waist", "Goal_Velocity", raw)
        assert b.read_register("waist", "Goal_Velocity") == raw
    b.step(0.5)  # past the 0.3 s ramp, short of the stop
    assert b.read_register("waist", "Present_Velocity") == 131


def test_write_checks():
    b = bank()
    with pytest.raises(ValueError, match="valid registers: .*Profile_Velocity"):
        b.write_register("waist", "Profile_Speed", 1)
    with pytest.raises(ValueError, match="valid joints"):
        b.write_register("knee", "LED", 1)
    with pytest.raises(ValueError, match="read-only"):
        b.write_register("waist", "Present_Position", 0)
    with pytest.raises(ValueError, match="out of range"):
        b.write_register("waist", "Profile_Velocity", 40000)
    with pytest.raises(ValueError, match="torque must be off"):
        b.write_register("waist", "Velocity_Limit", 100)
    with pytest.raises(ValueError, match="integer"):
        b.write_register("waist", "LED", 0.5)
    with pytest.raises(ValueError, match="unknown register"):
        b.read_register("waist", "Nope")
    b.set_torque(["waist"], False)
    b.write_register("waist", "Velocity_Limit", 100)
    assert b.read_register("waist", "Velocity_Limit") == 100
    with pytest.raises(ValueError, match="not supported"):
        b.write_register("waist", "Operating_Mode", 0)  # current mode: the XL430 has no current sensor
    b.set_torque(["waist"], True)
    b.set_operating_mode(["waist"], "velocity", "time", 0, 300)
    with pytest.raises(ValueError, match=r"out of range \[-100, 100\]"):  # Goal_Velocity within Velocity_Limit
        b.write_register("waist", "Goal_Velocity", 131)


def test_mode_and_profile_type_through_eeprom_registers():
    b = bank()
    b.set_torque(["elbow"], False)
    b.write_register("elbow", "Operating_Mode", 1)
    assert b.mode("elbow") == "velocity" and b.read_register("elbow", "Operating_Mode") == 1
    b.write_register("elbow", "Drive_Mode", 1)  # reverse bit kept, time-profile bit cleared
    assert b.profile_type("elbow") == "velocity" and b.read_register("elbow", "Drive_Mode") == 1
    b.write_register("elbow", "Drive_Mode", 5)
    assert b.profile_type("elbow") == "time" and b.read_register("elbow", "Drive_Mode") == 5
    b.set_torque(["elbow"], True)
    b.step(1.0)
    assert b.true_velocities()[1] == 0.0  # the new mode starts at rest


def test_gains_reboot_and_eeprom_load():
    b = bank()
    assert b.load_eeprom("waist", {"ID": 1, "Drive_Mode": 1, "Velocity_Limit": 131, "Goal_PWM": 3}) == [
        "Goal_PWM is not a stored EEPROM register"]
    assert b.read_register("waist", "ID") == 1 and b.read_register("waist", "Drive_Mode") == 5
    b.set_gains(["waist"], {"Position_P_Gain": 900, "Velocity_I_Gain": 10})
    assert b.read_register("waist", "Position_P_Gain") == 900
    with pytest.raises(ValueError, match="unknown gain"):
        b.set_gains(["waist"], {"Position_Q_Gain": 1})
    with pytest.raises(ValueError, match=r"\[0, 16383\]"):
        b.set_gains(["waist"], {"Position_P_Gain": -1})
    b.write_register("waist", "LED", 1)
    b.command("waist", 1.0)
    b.step(0.5)
    q = b.true_positions()[0]
    b.reboot(["waist"], torque_after=False)
    assert not b.torque_enabled("waist")
    assert b.read_register("waist", "Profile_Velocity") == 0 and b.read_register("waist", "LED") == 0
    assert b.read_register("waist", "Position_P_Gain") == 640
    assert b.read_register("waist", "Velocity_Limit") == 131 and b.read_register("waist", "Drive_Mode") == 5
    b.step(1.0)
    assert b.true_positions()[0] == pytest.approx(q, abs=EXACT)  # stopped where it was
    b.reboot(["waist"], torque_after=True)
    assert b.torque_enabled("waist")
    b.step(1.0)
    assert b.true_positions()[0] == pytest.approx(dxl.quantize_position(q), abs=EXACT)
