"""Tests of the robot model: S and M derived from the URDF, limits, frames, and its errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from kin_helpers import random_q

from xsarm_twist.core.kinematics import fk_space_poe
from xsarm_twist.core.model import (
    PX100_JOINT_NAMES,
    SLEEP_POSITIONS,
    LimitViolation,
    RobotModel,
    px100_model,
)
from xsarm_twist.core.urdf import Urdf, UrdfError
from xsarm_twist.resources import data_path

# Interbotix toolbox, mr_descriptions.px100 (as published): Slist columns (ω, v) and M.
INTERBOTIX_SLIST = np.array(
    [
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, -0.0931, 0.0, 0.0],
        [0.0, 1.0, 0.0, -0.1931, 0.0, 0.035],
        [0.0, 1.0, 0.0, -0.1931, 0.0, 0.135],
    ]
).T
INTERBOTIX_M = np.array([[1.0, 0, 0, 0.248575], [0, 1.0, 0, 0], [0, 0, 1.0, 0.1931], [0, 0, 0, 1.0]])


def test_derived_S_and_M_equal_interbotix(model):
    assert model.S_space.shape == (6, 4)
    assert np.allclose(model.S_space, INTERBOTIX_SLIST, rtol=0, atol=1e-12)
    assert np.allclose(model.M_base_ee, INTERBOTIX_M, rtol=0, atol=1e-12)


def test_px100_names_frames_and_limits(model):
    assert model.name == "px100"
    assert model.joint_names == PX100_JOINT_NAMES == ("waist", "shoulder", "elbow", "wrist_angle")
    assert model.n == 4
    assert (model.base_frame, model.ee_frame, model.world_frame) == ("px100/base_link", "px100/ee_gripper_link", "world")
    assert np.array_equal(model.T_world_base, np.eye(4))
    assert np.allclose(model.lower, [-(math.pi - 1e-5), math.radians(-111), math.radians(-121), math.radians(-100)], atol=1e-15)
    assert np.allclose(model.upper, [math.pi - 1e-5, math.radians(107), math.radians(92), math.radians(123)], atol=1e-15)
    assert np.allclose(model.velocity_limits, math.pi, atol=1e-15)
    assert model.index_of("elbow") == 2
    assert px100_model() is model  # cached


def test_pitfall3_screw_axes_are_in_metres(model):
    """Pitfall 3: S's linear parts are in metres (0.0931, not 93.1)."""
    assert np.linalg.norm(model.S_space[3:, 1]) == pytest.approx(0.0931, abs=1e-15)
    assert np.max(np.abs(model.S_space[3:])) < 0.2  # the PX100 is smaller than 0.3 m


def test_model_arrays_are_read_only(model):
    with pytest.raises(ValueError, match="read-only"):
        model.S_space[0, 0] = 1.0


def test_poe_fk_equals_the_urdf_chain_product(model, rng):
    """S and M are derived, so check them against composing the URDF joints directly."""
    urdf = Urdf.from_file(data_path("urdf", "px100.urdf"))
    chain = urdf.chain(model.base_frame, model.ee_frame)
    for q in random_q(model, rng, 50):
        T = np.eye(4)
        qmap = dict(zip(model.joint_names, q))
        for j in chain:
            T = T @ j.transform(qmap.get(j.name, 0.0))
        assert np.allclose(fk_space_poe(model, q), T, rtol=0, atol=1e-15)


def test_sleep_pose_position(model):
    # Interbotix's published value: ee_gripper_link ≈ (0.0907, 0, 0.0868) at the sleep pose (4 decimals)
    T = fk_space_poe(model, SLEEP_POSITIONS)
    assert np.allclose(T[:3, 3], [0.0907, 0.0, 0.0868], atol=5e-5)


# A chain with rotated origins, a prismatic joint and a non-identity world → base mount.
GENERAL_URDF = """<robot name="gen">
  <link name="world"/><link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="tool"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/>
    <origin xyz="0.5 -0.2 0.1" rpy="0 0 1.2"/></joint>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.2" rpy="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="1.5"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0" rpy="0 0.4 0.2"/><axis xyz="1 1 0"/><limit lower="0" upper="0.3" effort="1" velocity="0.2"/></joint>
  <joint name="j3" type="continuous"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.15 0.05" rpy="-0.5 0.1 0.7"/><axis xyz="0.2 -1 0.4"/></joint>
  <joint name="tip" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0.07 0.01 -0.02" rpy="0.1 0.2 0.3"/></joint>
</robot>"""


def test_general_chain_prismatic_rotated_origins_and_world_mount(rng):
    urdf = Urdf.from_string(GENERAL_URDF)
    m = RobotModel.from_urdf(urdf, "base", "tool", "world")
    assert m.joint_names == ("j1", "j2", "j3")
    assert m.planar_geometry is None
    assert np.array_equal(m.lower[:2], [-2, 0]) and m.lower[2] == -math.inf
    assert np.array_equal(m.velocity_limits[:2], [1.5, 0.2]) and m.velocity_limits[2] == math.inf
    assert np.allclose(m.S_space[:3, 1], 0, atol=0)  # prismatic: ω = 0
    assert np.allclose(m.T_world_base, urdf.joint("mount").T_parent_joint, atol=0)
    chain = urdf.chain("base", "tool")
    for q in rng.uniform(-1, 1, size=(20, 3)) * [1, 0.3, 3]:
        T = np.eye(4)
        qmap = dict(zip(m.joint_names, q))
        for j in chain:
            T = T @ j.transform(qmap.get(j.name, 0.0))
        assert np.allclose(fk_space_poe(m, q), T, rtol=0, atol=1e-15)


def test_world_frame_options():
    urdf = Urdf.from_string(GENERAL_URDF)
    m = RobotModel.from_urdf(urdf, "base", "tool", world_frame=None)
    assert m.world_frame == "base" and np.array_equal(m.T_world_base, np.eye(4))
    with pytest.raises(UrdfError, match=r"world_frame|base_link 'earth' is not a link"):
        RobotModel.from_urdf(urdf, "base", "tool", world_frame="earth")
    with pytest.raises(UrdfError, match=r"joint 'j1' between base and l1 is revolute, not fixed"):
        RobotModel.from_urdf(urdf, "l1", "tool", world_frame="base")


def test_from_urdf_errors(model):
    urdf = Urdf.from_file(data_path("urdf", "px100.urdf"))
    with pytest.raises(UrdfError, match="is not an ancestor"):
        RobotModel.from_urdf(urdf, "px100/ee_gripper_link", "px100/base_link")
    with pytest.raises(UrdfError, match="right_finger.*mimic"):
        RobotModel.from_urdf(urdf, "px100/fingers_link", "px100/right_finger_link")
    with pytest.raises(UrdfError, match="no moving joints"):
        RobotModel.from_urdf(urdf, "px100/fingers_link", "px100/ee_gripper_link")
    with pytest.raises(ValueError, match=r"no joint 'gripper' in model; joints are \['waist'"):
        model.index_of("gripper")


def test_constructor_checks_shapes():
    with pytest.raises(ValueError, match=r"RobotModel.S_space must have shape \(6, 2\), got \(6, 3\)"):
        RobotModel("x", ("a", "b"), np.zeros((6, 3)), np.eye(4), np.zeros(2), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="duplicates"):
        RobotModel("x", ("a", "a"), np.zeros((6, 2)), np.eye(4), np.zeros(2), np.zeros(2), np.zeros(2))


def test_check_q_reports_joints_outside_limits(model):
    assert model.check_q([0, 0, 0, 0]) == []
    bad = model.check_q([0, 0, -2.5, 3.0])
    assert [(v.joint, v.index) for v in bad] == [("elbow", 2), ("wrist_angle", 3)]
    assert isinstance(bad[0], LimitViolation)
    assert str(bad[0]) == "elbow = -2.5 is below its lower limit -2.11185"
    assert str(bad[1]) == "wrist_angle = 3 is above its upper limit 2.14675"
    with pytest.raises(ValueError, match=r"q must have shape \(4,\), got \(3,\)"):
        model.check_q([0, 0, 0])
    with pytest.raises(ValueError, match="non-finite"):
        model.check_q([0, 0, np.nan, 0])
