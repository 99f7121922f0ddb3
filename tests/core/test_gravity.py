"""Static gravity torques against Pinocchio's generalized gravity (an independent RNEA on the same URDF)."""

from __future__ import annotations

import numpy as np
import pytest

from xsarm_twist.core.gravity import gravity_torques
from xsarm_twist.core.urdf import Urdf, UrdfError
from xsarm_twist.resources import data_path

URDF_PATH = data_path("urdf", "px100.urdf")
JOINTS = ["waist", "shoulder", "elbow", "wrist_angle", "gripper", "left_finger"]


def _pinocchio_gravity(q: np.ndarray) -> np.ndarray:
    pin = pytest.importorskip("pinocchio")  # a test oracle (not in the Python 3.10 venv)

    model = pin.buildModelFromUrdf(str(URDF_PATH))
    qp = pin.neutral(model)
    for name, value in zip(JOINTS, q):
        joint = model.joints[model.getJointId(name)]
        if joint.nq == 2:  # continuous joint: (cos, sin)
            qp[joint.idx_q], qp[joint.idx_q + 1] = np.cos(value), np.sin(value)
        else:
            qp[joint.idx_q] = value
    qp[model.joints[model.getJointId("right_finger")].idx_q] = -q[5]  # the URDF's mimic
    g = pin.computeGeneralizedGravity(model, model.createData(), qp)
    return np.array([g[model.joints[model.getJointId(n)].idx_v] for n in JOINTS])


def test_matches_pinocchio_at_random_poses():
    urdf = Urdf.from_file(URDF_PATH)
    rng = np.random.default_rng(20)
    for _ in range(50):
        q = np.concatenate([rng.uniform(-2.0, 2.0, 5), rng.uniform(0.015, 0.037, 1)])
        ours = gravity_torques(urdf, JOINTS, q)
        np.testing.assert_allclose(ours, _pinocchio_gravity(q), rtol=1e-12, atol=1e-12)


ONE_LINK = """<robot name="r">
  <link name="base"/>
  <link name="arm"><inertial><origin xyz="0.1 0 0"/><mass value="2"/></inertial></link>
  <link name="slider"><inertial><mass value="0.5"/></inertial></link>
  <joint name="pitch" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="lift" type="prismatic"><parent link="arm"/><child link="slider"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>"""


def test_by_hand_one_link_and_a_slider():
    urdf = Urdf.from_string(ONE_LINK)
    assert urdf.inertials["arm"].mass == 2.0 and urdf.inertials["arm"].p_link_com.tolist() == [0.1, 0.0, 0.0]
    g = 9.81
    # horizontal link, its weight 0.1 m out along +x: holding it takes −0.1·m·g about +y
    np.testing.assert_allclose(gravity_torques(urdf, ["pitch", "lift"], [0.0, 0.0]), [-0.1 * 2 * g, 0.5 * g],
                               rtol=1e-15)
    # turned down by +90° about y: the link's centre of mass hangs under the axis (no torque), the
    # slider's axis is horizontal (no force) and the slider, 0.3 m out along it, is the whole torque
    np.testing.assert_allclose(gravity_torques(urdf, ["pitch", "lift"], [np.pi / 2, 0.3]), [-0.3 * 0.5 * g, 0.0],
                               rtol=1e-15, atol=1e-15)


def test_bad_inputs():
    urdf = Urdf.from_file(URDF_PATH)
    with pytest.raises(ValueError, match=r"q must have shape \(4,\)"):
        gravity_torques(urdf, JOINTS[:4], [0.0] * 3)
    with pytest.raises(ValueError, match="q must be finite"):
        gravity_torques(urdf, JOINTS[:4], [0.0, np.nan, 0.0, 0.0])
    with pytest.raises(UrdfError, match="no joint 'knee'"):
        gravity_torques(urdf, ["knee"], [0.0])
    bad = URDF_PATH.read_text().replace('<mass value="0.395887"/>', '<mass value="-1"/>')
    with pytest.raises(UrdfError, match="mass -1.0 must be finite and >= 0"):
        Urdf.from_string(bad)
