"""Tests of the URDF reader: the shipped PX100 file, joint motion, and malformed inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from xsarm_twist.core.lie import exp_so3
from xsarm_twist.core.urdf import Urdf, UrdfError, rpy_to_rotation
from xsarm_twist.resources import data_path


@pytest.fixture(scope="module")
def px100_urdf():
    return Urdf.from_file(data_path("urdf", "px100.urdf"))


def robot(body: str) -> str:
    return f'<?xml version="1.0"?><robot name="r">{body}</robot>'


LINKS = '<link name="a"/><link name="b"/><link name="c"/>'
GOOD = robot(
    LINKS
    + '<joint name="j1" type="revolute"><parent link="a"/><child link="b"/>'
    + '<origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 2"/>'
    + '<limit lower="-1" upper="1" effort="1" velocity="2"/></joint>'
    + '<joint name="j2" type="prismatic"><parent link="b"/><child link="c"/>'
    + '<axis xyz="1 0 0"/><limit lower="0" upper="0.5" effort="1" velocity="0.1"/></joint>'
)


# ----------------------------------------------------------------------------------- the PX100 file


def test_px100_tree(px100_urdf):
    u = px100_urdf
    assert u.name == "px100"
    assert u.root == "world"
    assert "px100/ee_gripper_link" in u.links
    assert [j.name for j in u.moving_joints()] == [
        "waist", "shoulder", "elbow", "wrist_angle", "gripper", "left_finger", "right_finger",
    ]  # fmt: skip
    assert {j.name for j in u.fixed_joints()} == {"fixed", "ee_arm", "gripper_bar", "ee_bar", "ee_gripper"}


def test_px100_chain_base_to_ee(px100_urdf):
    chain = px100_urdf.chain("px100/base_link", "px100/ee_gripper_link")
    assert [(j.name, j.type) for j in chain] == [
        ("waist", "revolute"), ("shoulder", "revolute"), ("elbow", "revolute"), ("wrist_angle", "revolute"),
        ("ee_arm", "fixed"), ("gripper_bar", "fixed"), ("ee_bar", "fixed"), ("ee_gripper", "fixed"),
    ]  # fmt: skip
    assert px100_urdf.chain("px100/base_link", "px100/base_link") == []


def test_px100_joint_values_match_the_published_table(px100_urdf):
    """The published px100 xacro: origins, axes and the limits defined there in degrees."""
    j = px100_urdf.joints
    assert np.array_equal(j["waist"].T_parent_joint[:3, 3], [0, 0, 0.05085])
    assert np.array_equal(j["shoulder"].T_parent_joint[:3, 3], [0, 0, 0.04225])
    assert np.array_equal(j["elbow"].T_parent_joint[:3, 3], [0.035, 0, 0.1])
    assert np.array_equal(j["wrist_angle"].T_parent_joint[:3, 3], [0.1, 0, 0])
    assert np.array_equal(j["waist"].axis, [0, 0, 1])
    for name in ("shoulder", "elbow", "wrist_angle"):
        assert np.array_equal(j[name].axis, [0, 1, 0])
        assert np.array_equal(j[name].T_parent_joint[:3, :3], np.eye(3))
    for name, lo, hi in (("shoulder", -111, 107), ("elbow", -121, 92), ("wrist_angle", -100, 123)):
        assert j[name].lower == pytest.approx(math.radians(lo), abs=1e-15)
        assert j[name].upper == pytest.approx(math.radians(hi), abs=1e-15)
    assert j["waist"].upper == pytest.approx(math.pi - 1e-5, abs=1e-15)
    assert all(j[n].velocity == pytest.approx(math.pi, abs=1e-15) for n in ("waist", "shoulder", "elbow", "wrist_angle"))
    assert (j["gripper"].type, j["gripper"].lower, j["gripper"].upper) == ("continuous", -math.inf, math.inf)
    rf = j["right_finger"]
    assert (rf.mimic_joint, rf.mimic_multiplier, rf.mimic_offset) == ("left_finger", -1.0, 0.0)
    assert j["left_finger"].mimic_joint is None


def test_parent_joint_lookup(px100_urdf):
    assert px100_urdf.parent_joint("px100/forearm_link").name == "elbow"
    assert px100_urdf.parent_joint("world") is None


# ----------------------------------------------------------------------------------- motion


def test_rpy_is_fixed_axis_xyz():
    rpy = (0.3, -0.7, 1.9)
    assert np.allclose(rpy_to_rotation(rpy), Rotation.from_euler("xyz", rpy).as_matrix(), atol=1e-15)


def test_joint_transform_revolute_prismatic_fixed():
    u = Urdf.from_string(GOOD)
    T = u.joint_transform("j1", 0.4)
    assert np.allclose(T[:3, :3], exp_so3([0, 0, 0.4]), atol=1e-15)  # axis normalised from (0, 0, 2)
    assert np.allclose(T[:3, 3], [0, 0, 0.1], atol=0)
    T2 = u.joint_transform(u.joint("j2"), 0.25)
    assert np.allclose(T2, [[1, 0, 0, 0.25], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], atol=0)
    # vectorised over positions
    Tb = u.joint_transform("j1", np.array([0.0, 0.4]))
    assert Tb.shape == (2, 4, 4) and np.allclose(Tb[1], T, atol=0)


def test_fixed_joint_ignores_position(px100_urdf):
    j = px100_urdf.joint("ee_gripper")
    assert np.array_equal(j.transform(1.23), j.T_parent_joint)
    assert np.array_equal(j.T_parent_joint[:3, 3], [0.027575, 0, 0])


def test_axis_defaults_to_x_and_continuous_has_infinite_limits():
    u = Urdf.from_string(robot('<link name="a"/><link name="b"/><joint name="j" type="continuous"><parent link="a"/><child link="b"/></joint>'))
    j = u.joint("j")
    assert np.array_equal(j.axis, [1, 0, 0])
    assert (j.lower, j.upper, j.velocity) == (-math.inf, math.inf, math.inf)


# ----------------------------------------------------------------------------------- malformed files


@pytest.mark.parametrize(
    ("xml", "pattern"),
    [
        ("<robot name='r'><link name='a'>", "not well-formed XML"),
        ("<robo name='r'/>", r"root element must be <robot>"),
        ("<robot><link name='a'/></robot>", r"<robot> has no 'name' attribute"),
        (robot("<link/>"), r"<link> has no 'name' attribute"),
        (robot("<link name='a'/><link name='a'/>"), r"link 'a' is defined twice"),
        (robot(LINKS + "<joint name='j'><parent link='a'/><child link='b'/></joint>"), r"joint 'j' has no 'type'"),
        (robot(LINKS + "<joint name='j' type='hinge'><parent link='a'/><child link='b'/></joint>"), r"joint 'j': unknown type 'hinge'"),
        (robot(LINKS + "<joint name='j' type='fixed'><child link='b'/></joint>"), r"joint 'j' has no <parent>"),
        (robot(LINKS + "<joint name='j' type='fixed'><parent link='a'/><child link='zz'/></joint>"), r"joint 'j': child link 'zz' is not a <link>"),
        (robot(LINKS + "<joint name='j' type='fixed'><parent link='a'/><child link='b'/><origin xyz='0 0'/></joint>"), r"joint 'j' <origin xyz>: '0 0' needs 3 numbers"),
        (robot(LINKS + "<joint name='j' type='fixed'><parent link='a'/><child link='b'/><origin rpy='0 x 0'/></joint>"), r"joint 'j' <origin rpy>: '0 x 0' is not 3 numbers"),
        (robot(LINKS + "<joint name='j' type='revolute'><parent link='a'/><child link='b'/></joint>"), r"joint 'j': a revolute joint needs a <limit>"),
        (robot(LINKS + "<joint name='j' type='revolute'><parent link='a'/><child link='b'/><limit lower='1' upper='0'/></joint>"), r"lower 1.0 > upper 0.0"),
        (robot(LINKS + "<joint name='j' type='revolute'><parent link='a'/><child link='b'/><limit lower='a' upper='0'/></joint>"), r"lower='a' is not a number"),
        (robot(LINKS + "<joint name='j' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 0'/><limit/></joint>"), r"<axis xyz> is the zero vector"),
        (robot(LINKS + "<joint name='j' type='fixed'><parent link='a'/><child link='b'/></joint>" * 2), r"joint 'j' is defined twice"),
        (
            robot(LINKS + "<joint name='j1' type='fixed'><parent link='a'/><child link='c'/></joint>"
                  "<joint name='j2' type='fixed'><parent link='b'/><child link='c'/></joint>"),
            r"link 'c' is the child of two joints: 'j1' and 'j2'",
        ),
        (
            robot(LINKS + "<joint name='j1' type='fixed'><parent link='b'/><child link='c'/></joint>"
                  "<joint name='j2' type='fixed'><parent link='c'/><child link='b'/></joint>"),
            r"links not reachable from root 'a' \(a loop\): \['b', 'c'\]",
        ),
        (
            robot("<link name='a'/><link name='b'/><joint name='j1' type='fixed'><parent link='a'/><child link='b'/></joint>"
                  "<joint name='j2' type='fixed'><parent link='b'/><child link='a'/></joint>"),
            r"no root link",
        ),
        (robot(LINKS + "<joint name='j' type='fixed'><parent link='a'/><child link='b'/></joint>"), r"more than one root link"),
        (
            robot(LINKS + "<joint name='j' type='fixed'><parent link='a'/><child link='b'/><mimic joint='nope'/></joint>"
                  "<joint name='k' type='fixed'><parent link='b'/><child link='c'/></joint>"),
            r"joint 'j': <mimic joint='nope'> is not a joint",
        ),
    ],
)
def test_malformed_urdf_names_the_element(xml, pattern):
    with pytest.raises(UrdfError, match=pattern):
        Urdf.from_string(xml)


def test_urdf_error_is_a_value_error_and_from_file_names_the_file(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text("<robot name='r'><link name='a'>")
    with pytest.raises(ValueError, match=r"bad\.urdf: not well-formed XML"):
        Urdf.from_file(path)


def test_chain_errors_name_links(px100_urdf):
    with pytest.raises(UrdfError, match=r"tip_link 'px100/ee_gripper' is not a link.*did you mean"):
        px100_urdf.chain("px100/base_link", "px100/ee_gripper")
    with pytest.raises(UrdfError, match=r"base_link 'nowhere' is not a link"):
        px100_urdf.chain("nowhere", "px100/ee_gripper_link")
    with pytest.raises(UrdfError, match=r"'px100/ee_gripper_link' is not an ancestor of 'px100/base_link'"):
        px100_urdf.chain("px100/ee_gripper_link", "px100/base_link")
    with pytest.raises(UrdfError, match=r"no joint 'wrist'; joints are"):
        px100_urdf.joint("wrist")
