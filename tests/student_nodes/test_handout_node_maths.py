"""The handout node's own maths, against independent oracles: J_s against the URDF model's
(xsarm_twist.core.kinematics), the quaternion conversion against scipy (scalar last)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from xsarm_twist.core.kinematics import jacobian_space
from xsarm_twist.core.model import px100_model


@pytest.fixture(scope="module")
def node_module():
    spec = importlib.util.spec_from_file_location("handout_node", Path(__file__).with_name("handout_node.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_space_jacobian_is_the_urdf_models(node_module):
    rng = np.random.default_rng(7)
    model = px100_model()
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 4)
        J = node_module.FrameListener.space_jacobian(None, q)
        np.testing.assert_allclose(J, jacobian_space(model, q), atol=1e-12, rtol=0)


def test_quaternion_to_rotation_is_scalar_last(node_module):
    for q in Rotation.random(20, random_state=3).as_quat():  # scipy: (x, y, z, w)
        T = node_module.FrameListener.quaternion_to_homogeneous(None, *q)
        np.testing.assert_allclose(T[:3, :3], Rotation.from_quat(q).as_matrix(), atol=1e-14, rtol=0)
        np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
