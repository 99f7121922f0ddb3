"""Interbotix motor/mode config readers, the shipped config files, and the gripper geometry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.bank import ServoBank, get_profile
from xsarm_twist.sim.configs import (
    GripperConfig,
    ModeSettings,
    finger_position,
    gripper_angle_from_finger,
    load_mode_config,
    load_motor_config,
)

CONFIG = Path(__file__).resolve().parents[2] / "config"
ARM = ("waist", "shoulder", "elbow", "wrist_angle")

# The handout's Step 1, verbatim (course-handout-project1.txt).
HANDOUT_MODES = """\
groups:
  arm:
    operating_mode: velocity
    profile_type: time
    profile_velocity: 2000
    profile_acceleration: 300
    torque_enable: true

singles:
  gripper:
    operating_mode: PWM
    torque_enable: true
"""


def write(tmp_path: Path, text: str, name: str = "cfg.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def motor_yaml(**replace: str) -> str:
    """A small valid motor config; ``replace`` swaps whole top-level sections."""
    sections = {
        "port": "port: /dev/ttyDXL",
        "joint_order": "joint_order: [waist, gripper]",
        "sleep_positions": "sleep_positions: [0, 0]",
        "groups": "groups:\n  arm: [waist]",
        "grippers": "grippers:\n  gripper: {horn_radius: 0.014, arm_length: 0.024}",
        "motors": "motors:\n  waist: {ID: 1}\n  gripper: {ID: 5}",
    }
    sections.update(replace)
    return "\n".join(v for v in sections.values() if v) + "\n"


# ------------------------------------------------------------------ shipped motor config
def test_shipped_px100_motor_config_matches_interbotix():
    m = load_motor_config(CONFIG / "px100.yaml")
    assert m.port == "/dev/ttyDXL"
    assert m.joint_order == ("waist", "shoulder", "elbow", "wrist_angle", "gripper")
    assert m.sleep_positions == (0.0, -1.88, 1.5, 0.8, 0.0)
    assert m.sleep_position("shoulder") == -1.88
    assert (m.update_rate, m.publish_states, m.topic_name) == (100.0, True, "joint_states")
    assert list(m.groups) == ["all", "arm"]
    assert m.groups["arm"] == ARM and m.groups["all"] == m.joint_order
    assert m.grippers == {"gripper": GripperConfig(0.014, 0.024, "left_finger", "right_finger")}
    g = m.grippers["gripper"]
    assert (g["horn_radius"], g["arm_length"], g["left_finger"], g["right_finger"]) == (
        0.014, 0.024, "left_finger", "right_finger",
    )
    assert g.finger_position(0.0) == finger_position(0.0, 0.014, 0.024)
    with pytest.raises(KeyError):
        g["ID"]
    assert m.shadows == {} and m.sisters == {}
    assert [m.motors[j]["ID"] for j in m.joint_order] == [1, 2, 3, 4, 5]
    assert [m.motors[j]["Drive_Mode"] for j in m.joint_order] == [0, 1, 1, 1, 0]
    for regs in m.motors.values():
        assert (regs["Baud_Rate"], regs["Return_Delay_Time"], regs["Velocity_Limit"], regs["Secondary_ID"]) == (
            3, 0, 131, 255,
        )


def test_shipped_position_limits_agree_with_the_urdf(limits):
    """Servo Min/Max_Position_Limit are the URDF limits to within the ~1 tick of rounding."""
    m = load_motor_config(CONFIG / "px100.yaml")
    for joint in ARM:
        lo, hi = limits[joint]
        assert dxl.position_from_raw(m.motors[joint]["Min_Position_Limit"]) == pytest.approx(lo, abs=1.5 * dxl.RAD_PER_TICK)
        assert dxl.position_from_raw(m.motors[joint]["Max_Position_Limit"]) == pytest.approx(hi, abs=1.5 * dxl.RAD_PER_TICK)


# ------------------------------------------------------------------ shipped and handout mode configs
def test_shipped_velocity_modes():
    c = load_mode_config(CONFIG / "modes_velocity.yaml")
    assert c.port is None
    assert c.groups == {"arm": ModeSettings("velocity", "time", 2000, 300, True)}
    assert c.singles == {"gripper": ModeSettings("pwm", "velocity", 0, 0, True)}


def test_shipped_position_modes_are_the_interbotix_defaults():
    c = load_mode_config(CONFIG / "modes_position.yaml")
    assert c.groups == {"arm": ModeSettings("position", "time", 2000, 300, True)}
    assert c.singles["gripper"].operating_mode == "pwm"


def test_handout_modes_parse_with_upper_case_pwm(tmp_path):
    c = load_mode_config(write(tmp_path, HANDOUT_MODES))
    assert c.groups["arm"] == ModeSettings("velocity", "time", 2000, 300, True)
    assert c.singles["gripper"] == ModeSettings("pwm", "velocity", 0, 0, True)  # missing keys: driver defaults
    shipped = load_mode_config(CONFIG / "modes_velocity.yaml")
    assert (c.groups, c.singles) == (shipped.groups, shipped.singles)  # our file says the same


def test_joint_settings_resolve_groups_then_singles():
    m = load_motor_config(CONFIG / "px100.yaml")
    settings = load_mode_config(CONFIG / "modes_velocity.yaml").joint_settings(m)
    assert list(settings) == list(m.joint_order)
    assert all(settings[j].operating_mode == "velocity" and settings[j].profile_acceleration == 300 for j in ARM)
    assert settings["gripper"].operating_mode == "pwm"


def test_shipped_configs_drive_a_servo_bank(specs):
    """Apply the handout's modes to a hardware-profile bank started at the sleep pose."""
    m = load_motor_config(CONFIG / "px100.yaml")
    bank = ServoBank(specs, get_profile("hardware"), m.sleep_positions)
    for joint, s in load_mode_config(CONFIG / "modes_velocity.yaml").joint_settings(m).items():
        bank.set_operating_mode([joint], s.operating_mode, s.profile_type, s.profile_velocity, s.profile_acceleration)
        bank.set_torque([joint], s.torque_enable)
    assert [bank.mode(j) for j in m.joint_order] == ["velocity"] * 4 + ["pwm"]
    bank.command("waist", 0.5)
    bank.step(0.3)  # the 300 ms time-profile ramp
    assert bank.true_velocities()[0] == pytest.approx(20 * dxl.VELOCITY_UNIT, abs=1e-12)


def test_empty_mode_config_is_valid(tmp_path):
    c = load_mode_config(write(tmp_path, ""))
    assert c.groups == {} and c.singles == {} and c.port is None


# ------------------------------------------------------------------ errors name the file and the key
@pytest.mark.parametrize(
    "text, key",
    [
        ("groups:\n  arm:\n    operating_mode: velocty\n", r"groups\.arm\.operating_mode.*'velocity'"),
        ("groups:\n  arm:\n    profile_type: trapezoid\n", r"groups\.arm\.profile_type.*\['velocity', 'time'\]"),
        ("groups:\n  arm:\n    profile_acceleraton: 300\n", r"groups\.arm\.profile_acceleraton: unknown key"),
        ("groups:\n  arm:\n    profile_velocity: -1\n", r"groups\.arm\.profile_velocity"),
        ("groups:\n  arm:\n    profile_acceleration: 2.5\n", r"groups\.arm\.profile_acceleration"),
        ("singles:\n  gripper:\n    torque_enable: 1\n", r"singles\.gripper\.torque_enable"),
        ("singles: [gripper]\n", r"singles: expected a mapping"),
        ("group:\n  arm: {}\n", r"group: unknown key"),
        ("groups:\n  arm: [velocity]\n", r"groups\.arm: expected a mapping"),
        ("groups: {arm: {operating_mode: velocity}\n", r"not valid YAML"),
    ],
)
def test_mode_config_errors(tmp_path, text, key):
    path = write(tmp_path, text, "my_modes.yaml")
    with pytest.raises(ValueError, match=rf"my_modes\.yaml: {key}"):
        load_mode_config(path)


@pytest.mark.parametrize(
    "replace, key",
    [
        ({"joint_order": ""}, r"joint_order: required key is missing"),
        ({"port": ""}, r"port: required key is missing"),
        ({"joint_order": "joint_order: [waist, waist]"}, r"joint_order: repeated"),
        ({"sleep_positions": "sleep_positions: [0]"}, r"sleep_positions: expected a list of 2"),
        ({"sleep_positions": "sleep_positions: [0, .nan]"}, r"sleep_positions\[1\]"),
        ({"groups": "groups:\n  arm: [waist, elbow]"}, r"groups\.arm\[1\]: 'elbow' is not in joint_order"),
        ({"groups": "groups:\n  all: [waist]"}, r"groups\.all: 'all' is implicit"),
        ({"grippers": "grippers:\n  gripper: {horn_radius: 0.03, arm_length: 0.024}"}, r"grippers\.gripper: horn_radius"),
        ({"grippers": "grippers:\n  gripper: {arm_length: 0.024}"}, r"grippers\.gripper\.horn_radius: required"),
        ({"motors": "motors:\n  waist: {ID: 1}"}, r"motors\.gripper: joint_order names"),
        ({"motors": "motors:\n  waist: {ID: 1}\n  gripper: {Baud_Rate: 3}"}, r"motors\.gripper\.ID: required"),
        ({"motors": "motors:\n  waist: {ID: 1}\n  gripper: {ID: 1}"}, r"motors: repeated IDs"),
        ({"motors": "motors:\n  waist: {ID: 1, Drive_Mode: one}\n  gripper: {ID: 5}"}, r"motors\.waist\.Drive_Mode"),
        ({"port": "port: /dev/ttyDXL\njoint_state_publisher: {update_rate: 0}"}, r"joint_state_publisher\.update_rate"),
    ],
)
def test_motor_config_errors(tmp_path, replace, key):
    path = write(tmp_path, motor_yaml(**replace), "my_robot.yaml")
    with pytest.raises(ValueError, match=rf"my_robot\.yaml: {key}"):
        load_motor_config(path)


def test_small_motor_config_defaults(tmp_path):
    m = load_motor_config(write(tmp_path, motor_yaml(sleep_positions="")))
    assert m.sleep_positions == (0.0, 0.0)
    assert (m.update_rate, m.publish_states, m.topic_name) == (100.0, True, "joint_states")
    assert m.grippers["gripper"].left_finger == "left_finger"
    with pytest.raises(ValueError, match="unknown joint 'elbow'"):
        m.sleep_position("elbow")


def test_joint_settings_rejects_unknown_names(tmp_path):
    m = load_motor_config(CONFIG / "px100.yaml")
    with pytest.raises(ValueError, match=r"groups\.arms: no such group.*\['all', 'arm'\]"):
        load_mode_config(write(tmp_path, "groups:\n  arms: {operating_mode: velocity}\n")).joint_settings(m)
    with pytest.raises(ValueError, match=r"singles\.grip: no such joint"):
        load_mode_config(write(tmp_path, "singles:\n  grip: {operating_mode: pwm}\n")).joint_settings(m)


def test_missing_file_names_the_path(tmp_path):
    missing = tmp_path / "nope.yaml"
    for loader in (load_motor_config, load_mode_config):
        with pytest.raises(FileNotFoundError, match="nope.yaml"):
            loader(missing)


# ------------------------------------------------------------------ gripper geometry
R, L = 0.014, 0.024


def test_finger_position_reference_values():
    assert finger_position(0.0, R, L) == pytest.approx(0.019494, abs=5e-7)  # r·0 + sqrt(L² − r²)
    assert finger_position(0.0, R, L) == pytest.approx(math.sqrt(L**2 - R**2), abs=1e-15)
    assert finger_position(-math.pi / 2, R, L) == pytest.approx(L - R, abs=1e-15)  # 0.010
    assert finger_position(math.pi / 2, R, L) == pytest.approx(L + R, abs=1e-15)  # 0.038


def test_finger_position_is_monotonic_and_invertible_over_a_half_turn():
    theta = np.linspace(-math.pi / 2, math.pi / 2, 2001)
    d = finger_position(theta, R, L)
    assert np.all(np.diff(d) > 0)
    assert d.min() == pytest.approx(0.010, abs=1e-12) and d.max() == pytest.approx(0.038, abs=1e-12)
    # the inverse; near the ends dθ/dd grows like 1/sqrt(ε), so compare positions, not angles
    back = gripper_angle_from_finger(d, R, L)
    np.testing.assert_allclose(finger_position(back, R, L), d, atol=1e-15)
    inner = np.abs(theta) < 1.5
    np.testing.assert_allclose(back[inner], theta[inner], atol=1e-12)
    # derivative against a central difference
    h = 1e-6
    num = (finger_position(theta[1:-1] + h, R, L) - finger_position(theta[1:-1] - h, R, L)) / (2 * h)
    ana = R * np.cos(theta[1:-1]) * (1 + R * np.sin(theta[1:-1]) / np.sqrt(L**2 - (R * np.cos(theta[1:-1])) ** 2))
    np.testing.assert_allclose(num, ana, atol=1e-9)


def test_gripper_geometry_errors():
    with pytest.raises(ValueError, match="horn_radius < arm_length"):
        finger_position(0.0, 0.03, 0.024)
    with pytest.raises(ValueError, match=r"\[0\.01"):
        gripper_angle_from_finger(0.05, R, L)
