"""Tests of FK, Jacobians, twists, ṗ and manipulability: textbook examples, Pinocchio and
modern_robotics oracles, finite differences, the closed form vs the general PoE path, and the
pitfalls of the course project (2, 5, 9, 12, 13)."""

from __future__ import annotations

import math

import modern_robotics as mr
import numpy as np
import pytest
from kin_helpers import random_q

from xsarm_twist.core import kinematics as kin
from xsarm_twist.core.lie import ANG, LIN, adjoint, exp_se3, hat6, inverse_se3, vee6
from xsarm_twist.core.model import RobotModel
from xsarm_twist.core.px100_closed_form import planar_geometry_from_screws
from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path

EPS = np.finfo(float).eps
TEXTBOOK_ATOL = 5.1e-9  # published values carry 8 decimals


def array_model(S, M, name="mr"):
    n = S.shape[1]
    return RobotModel(
        name, tuple(f"j{i + 1}" for i in range(n)), S, M, -np.full(n, np.inf), np.full(n, np.inf), np.ones(n),
        base_frame="space", ee_frame="body", world_frame="space",
    )  # fmt: skip


# ----------------------------------------------------------------------------------- textbook examples


def test_fk_space_textbook_example():
    # MR code library, FKinSpace example (a 3-DOF RRP-like chain, MR Example 4.? in the library docs)
    M = np.array([[-1, 0, 0, 0], [0, 1, 0, 6], [0, 0, -1, 2], [0, 0, 0, 1.0]])
    S = np.array([[0, 0, 1, 4, 0, 0], [0, 0, 0, 0, 1, 0], [0, 0, -1, -6, 0, -0.1]]).T
    q = np.array([math.pi / 2, 3, math.pi])
    m = array_model(S, M)
    expected = [[0, 1, 0, -5], [1, 0, 0, 4], [0, 0, -1, 1.68584073], [0, 0, 0, 1]]
    assert m.planar_geometry is None  # the general PoE path is under test
    assert np.allclose(kin.fk_space(m, q), expected, atol=TEXTBOOK_ATOL)
    assert np.allclose(kin.fk_space(m, q), mr.FKinSpace(M, S, q), atol=1e-14)


JS_EXAMPLE_S = np.array([[0, 0, 1, 0, 0.2, 0.2], [1, 0, 0, 2, 0, 3], [0, 1, 0, 0, 2, 1], [1, 0, 0, 0.2, 0.3, 0.4]]).T
JS_EXAMPLE_Q = np.array([0.2, 1.1, 0.1, 1.2])


def test_jacobian_space_textbook_example():
    # MR code library, JacobianSpace example
    expected = [
        [0, 0.98006658, -0.09011564, 0.95749426],
        [0, 0.19866933, 0.4445544, 0.28487557],
        [1, 0, 0.89120736, -0.04528405],
        [0, 1.95218638, -2.21635216, -0.51161537],
        [0.2, 0.43654132, -2.43712573, 2.77535713],
        [0.2, 2.96026613, 3.23573065, 2.22512443],
    ]
    m = array_model(JS_EXAMPLE_S, np.eye(4))
    assert np.allclose(kin.jacobian_space(m, JS_EXAMPLE_Q), expected, atol=TEXTBOOK_ATOL)
    assert np.allclose(kin.jacobian_space(m, JS_EXAMPLE_Q), mr.JacobianSpace(JS_EXAMPLE_S, JS_EXAMPLE_Q), atol=1e-14)


def test_jacobian_body_textbook_example():
    # MR code library, JacobianBody example: the same numbers used as body screw axes B (M = I, so S = B)
    expected = [
        [-0.04528405, 0.99500417, 0, 1],
        [0.74359313, 0.09304865, 0.36235775, 0],
        [-0.66709716, 0.03617541, -0.93203909, 0],
        [2.32586047, 1.66809, 0.56410831, 0.2],
        [-1.44321167, 2.94561275, 1.43306521, 0.3],
        [-2.06639565, 1.82881722, -1.58868628, 0.4],
    ]
    m = array_model(JS_EXAMPLE_S, np.eye(4))
    assert np.allclose(kin.jacobian_body(m, JS_EXAMPLE_Q), expected, atol=TEXTBOOK_ATOL)


def test_px100_home_values(model):
    T = kin.fk_space(model, [0, 0, 0, 0])
    assert np.allclose(T, [[1, 0, 0, 0.248575], [0, 1, 0, 0], [0, 0, 1, 0.1931], [0, 0, 0, 1]], atol=1e-15)
    J = kin.jacobian_space(model, [0, 0, 0, 0])
    assert np.allclose(J, model.S_space, atol=1e-15)  # at q = 0 the columns are the screw axes


# ----------------------------------------------------------------------------------- oracles


@pytest.fixture(scope="module")
def pinocchio_px100():
    pin = pytest.importorskip("pinocchio")
    pm = pin.buildModelFromUrdf(str(data_path("urdf", "px100.urdf")))
    return pin, pm, pm.createData(), pm.getFrameId("px100/ee_gripper_link")


def test_pinocchio_oracle_fk_and_jacobians(model, rng, pinocchio_px100):
    """1000 in-limit configurations: FK, J_s and J_b agree with Pinocchio to 1e-12.

    The URDF has more joints (gripper: continuous, nq = 2; fingers): mapped by name, others neutral.
    Pinocchio's WORLD Jacobian is J_s with rows (v, ω); LOCAL is J_b, also (v, ω).
    """
    pin, pm, data, fid = pinocchio_px100
    idx_q = [pm.joints[pm.getJointId(n)].idx_q for n in model.joint_names]
    idx_v = [pm.joints[pm.getJointId(n)].idx_v for n in model.joint_names]
    Q = random_q(model, rng, 1000)
    T, Js = kin.fk_and_jacobian_space(model, Q)
    Jb = kin.jacobian_body(model, Q)
    reorder = [3, 4, 5, 0, 1, 2]  # Pinocchio (v, ω) → ours (ω, v)
    worst = np.zeros(3)
    for k, q in enumerate(Q):
        qp = pin.neutral(pm)
        qp[idx_q] = q
        pin.framesForwardKinematics(pm, data, qp)
        T_pin = model.T_world_base @ data.oMf[fid].homogeneous  # Pinocchio's root is "world"
        Js_pin = pin.computeFrameJacobian(pm, data, qp, fid, pin.ReferenceFrame.WORLD)[reorder][:, idx_v]
        Jb_pin = pin.computeFrameJacobian(pm, data, qp, fid, pin.ReferenceFrame.LOCAL)[reorder][:, idx_v]
        worst = np.maximum(worst, [np.abs(T[k] - T_pin).max(), np.abs(Js[k] - Js_pin).max(), np.abs(Jb[k] - Jb_pin).max()])
    assert np.all(worst <= 1e-12), worst


def test_modern_robotics_oracle_px100(model, rng):
    B = adjoint(inverse_se3(model.M_base_ee)) @ model.S_space  # body screw axes (MR eq. 4.16)
    for q in random_q(model, rng, 40):
        assert np.allclose(kin.fk_space(model, q), mr.FKinSpace(model.M_base_ee, model.S_space, q), atol=1e-15)
        assert np.allclose(kin.jacobian_space(model, q), mr.JacobianSpace(model.S_space, q), atol=1e-15)
        assert np.allclose(kin.jacobian_body(model, q), mr.JacobianBody(B, q), atol=1e-15)


def test_closed_form_equals_general_poe(model, rng):
    """The PX100 closed form (single and batch) equals the general PoE path."""
    Q = random_q(model, rng, 1000)
    T_poe, J_poe = kin.fk_space_poe(model, Q), kin.jacobian_space_poe(model, Q)
    assert model.planar_geometry is not None  # so the calls below take the closed form
    T_cf, J_cf = kin.fk_and_jacobian_space(model, Q)
    assert np.abs(T_cf - T_poe).max() <= 1e-15 and np.abs(J_cf - J_poe).max() <= 1e-15
    assert np.array_equal(kin.fk_space(model, Q), T_cf) and np.array_equal(kin.jacobian_space(model, Q), J_cf)
    for k in range(0, 1000, 97):  # single-configuration path (plain floats)
        T1, J1 = kin.fk_and_jacobian_space(model, Q[k])
        assert np.abs(T1 - T_poe[k]).max() <= 1e-15 and np.abs(J1 - J_poe[k]).max() <= 1e-15
        assert np.array_equal(kin.fk_space(model, Q[k]), T1)
        assert np.array_equal(kin.jacobian_space(model, list(Q[k])), J1)


def test_closed_form_is_used_only_for_planar_models(model):
    assert model.planar_geometry is not None
    S = model.S_space.copy()
    S[4, 2] = 1e-9  # elbow axis no longer through the arm plane
    assert planar_geometry_from_screws(S, model.M_base_ee) is None
    M = model.M_base_ee.copy()
    M[:3, :3] = exp_se3([0, 0, 0.1, 0, 0, 0])[:3, :3]
    assert planar_geometry_from_screws(model.S_space, M) is None


def test_batch_shapes_and_single_vs_batch(model, rng):
    Q = random_q(model, rng, 6).reshape(2, 3, 4)
    qd = rng.normal(size=(2, 3, 4))
    assert kin.fk_space(model, Q).shape == (2, 3, 4, 4)
    assert kin.jacobian_space(model, Q).shape == (2, 3, 6, 4)
    assert kin.jacobian_body(model, Q).shape == (2, 3, 6, 4)
    assert kin.twist_space(model, Q, qd).shape == (2, 3, 6)
    assert kin.ee_point_velocity(model, Q, qd).shape == (2, 3, 3)
    assert np.allclose(kin.twist_body(model, Q, qd)[1, 2], kin.twist_body(model, Q[1, 2], qd[1, 2]), atol=1e-16)


# ----------------------------------------------------------------------------------- properties


def test_space_jacobian_is_adjoint_of_body_jacobian(model, rng):
    Q = random_q(model, rng, 200)
    T, Js = kin.fk_and_jacobian_space(model, Q)
    assert np.allclose(Js, adjoint(T) @ kin.jacobian_body(model, Q), rtol=0, atol=1e-15)


def fd_step_and_tol(J_cols: np.ndarray, h: float) -> np.ndarray:
    """Tolerance of a central difference of T(q) along joint i, per column.

    (T(q + h e_i) − T(q − h e_i))/(2h) · T⁻¹ = [J_i] + (h²/6)[J_i]³ + …  (T = A e^{[S]q} B), so
    the truncation error is bounded by h²/6·‖[J_i]‖³; rounding adds ~4ε·‖T‖/h (‖T‖ ≤ 1.4 here).
    """
    norms = np.array([np.linalg.norm(hat6(c), 2) for c in J_cols.T])
    return h * h / 6 * norms**3 * 1.01 + 4 * EPS * 1.4 / h


def test_jacobians_match_central_finite_differences(model, rng):
    h = 1e-5
    for q in random_q(model, rng, 30):
        T, Js = kin.fk_and_jacobian_space(model, q)
        Jb = kin.jacobian_body(model, q)
        Tinv = inverse_se3(T)
        tol_s, tol_b = fd_step_and_tol(Js, h), fd_step_and_tol(Jb, h)
        for i in range(4):
            e = np.zeros(4)
            e[i] = h
            dT = (kin.fk_space(model, q + e) - kin.fk_space(model, q - e)) / (2 * h)
            fd_s = vee6(dT @ Tinv)  # [V_s] = Ṫ T⁻¹
            fd_b = vee6(Tinv @ dT)  # [V_b] = T⁻¹ Ṫ
            assert np.abs(fd_s - Js[:, i]).max() <= tol_s[i]
            assert np.abs(fd_b - Jb[:, i]).max() <= tol_b[i]


def test_ee_point_velocity_matches_finite_difference_of_position(model, rng):
    h = 1e-6
    for q in random_q(model, rng, 20):
        qd = rng.uniform(-1, 1, 4)
        pd = kin.ee_point_velocity(model, q, qd)
        fd = (kin.fk_space(model, q + h * qd)[:3, 3] - kin.fk_space(model, q - h * qd)[:3, 3]) / (2 * h)
        # truncation h²/6·|p'''| with |p'''| ≤ (Σ|q̇|)³·0.35 m; rounding 2ε·0.35/h
        tol = h * h / 6 * np.abs(qd).sum() ** 3 * 0.35 + 2 * EPS * 0.35 / h
        assert np.abs(pd - fd).max() <= tol


def test_twists_are_jacobian_times_qdot_and_frames_related_by_adjoint(model, rng):
    Q = random_q(model, rng, 50)
    Qd = rng.uniform(-1, 1, size=Q.shape)
    T, Js = kin.fk_and_jacobian_space(model, Q)
    Vs, Vb = kin.twist_space(model, Q, Qd), kin.twist_body(model, Q, Qd)
    assert np.allclose(Vs, np.einsum("nij,nj->ni", Js, Qd), atol=1e-16)
    assert np.allclose(Vs, np.einsum("nij,nj->ni", adjoint(T), Vb), rtol=0, atol=1e-15)


# ----------------------------------------------------------------------------------- pitfalls


def test_pitfall2_running_product_not_previous_joint_only(model, rng):
    """Pitfall 2: columns built with only the previous joint's exponential are wrong for q1 ≠ 0;
    ours (the running product) matches finite differences."""
    S = model.S_space
    h = 1e-5
    q = np.array([0.8, -0.4, 0.6, 0.3])
    wrong = S.copy()
    for i in range(1, 4):
        wrong[:, i] = adjoint(exp_se3(S[:, i - 1] * q[i - 1])) @ S[:, i]
    T = kin.fk_space(model, q)
    fd = np.empty((6, 4))
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        fd[:, i] = vee6((kin.fk_space(model, q + e) - kin.fk_space(model, q - e)) / (2 * h) @ inverse_se3(T))
    tol = fd_step_and_tol(fd, h).max()
    assert np.abs(kin.jacobian_space(model, q) - fd).max() <= tol
    assert np.abs(wrong - fd).max() > 0.1  # the bug is not subtle


def test_pitfall5_shoulder_height_0_08945_leaves_a_3_65_mm_error(model, rng):
    """Pitfall 5: the course's shoulder height 0.08945 m (URDF: 0.0931 m) shifts the arm plane down by
    δ = 3.65 mm, which changes v_s by δ(cos q1, sin q1, 0)(q̇2 + q̇3 + q̇4) and leaves ω unchanged."""
    xml = data_path("urdf", "px100.urdf").read_text().replace('xyz="0 0 0.04225"', 'xyz="0 0 0.0386"')
    course = RobotModel.from_urdf(Urdf.from_string(xml), "px100/base_link", "px100/ee_gripper_link")
    assert course.S_space[3, 1] == pytest.approx(-0.08945, abs=1e-15)
    delta = 0.0931 - 0.08945
    for q in random_q(model, rng, 20):
        qd = rng.uniform(-1, 1, 4)
        dV = kin.twist_space(course, q, qd) - kin.twist_space(model, q, qd)
        assert np.allclose(dV[ANG], 0, atol=1e-16)
        expected = delta * np.array([math.cos(q[0]), math.sin(q[0]), 0.0]) * qd[1:].sum()
        assert np.allclose(dV[LIN], expected, rtol=0, atol=1e-16)
        assert np.linalg.norm(dV[LIN]) == pytest.approx(0.00365 * abs(qd[1:].sum()), rel=1e-12)
    # ours reproduces the URDF (TF) pose; the course model is off by δ in z
    q = random_q(model, rng, 1)[0]
    assert kin.fk_space(model, q)[2, 3] - kin.fk_space(course, q)[2, 3] == pytest.approx(delta, abs=1e-15)


def test_pitfall9_rows_are_omega_then_v(model):
    """Pitfall 9: (ω, v) row order — the waist column is (0, 0, 1, 0, 0, 0)."""
    J = kin.jacobian_space(model, [0.0, -0.3, 0.4, 0.2])
    assert np.array_equal(J[:, 0], [0, 0, 1, 0, 0, 0])
    V = kin.twist_space(model, [0.0, 0.0, 0.0, 0.0], [0.5, 0, 0, 0])
    assert np.array_equal(V[ANG], [0, 0, 0.5]) and np.array_equal(V[LIN], [0, 0, 0])


def test_pitfall12_v_s_is_not_the_ee_point_velocity(model, rng):
    """Pitfall 12: ṗ = v_s + ω_s × p; they differ whenever ω_s ≠ 0."""
    q = np.array([0.3, -0.2, 0.5, 0.1])
    qd = np.array([0.5, 0.0, 0.0, 0.0])  # waist only: the ee circles the z axis
    V = kin.twist_space(model, q, qd)
    p = kin.fk_space(model, q)[:3, 3]
    pd = kin.ee_point_velocity(model, q, qd)
    assert np.allclose(V[LIN], 0, atol=1e-16)  # the base origin is on the waist axis
    assert np.allclose(pd, np.cross([0, 0, 0.5], p), atol=1e-16)
    assert np.linalg.norm(pd - V[LIN]) > 0.05
    # equal when ω_s = 0: joints 2–4 with q̇2 + q̇3 + q̇4 = 0 and no waist motion
    qd0 = np.array([0.0, 0.4, -0.1, -0.3])
    assert np.allclose(kin.ee_point_velocity(model, q, qd0), kin.twist_space(model, q, qd0)[LIN], atol=1e-16)


def test_pitfall13_straight_arm_singularity(model):
    """Pitfall 13: J_s loses rank at q3 = −atan2(0.1, 0.035), derived from the geometry."""
    q3s = kin.elbow_singular_angle(model)
    assert q3s == pytest.approx(-math.atan2(0.1, 0.035), abs=1e-15)
    assert model.lower[2] < q3s < model.upper[2]
    for q1, q2, q4 in ((0.0, 0.3, 0.2), (1.1, -0.7, -0.4)):
        q = np.array([q1, q2, q3s, q4])
        sv = np.linalg.svd(kin.jacobian_space(model, q), compute_uv=False)
        assert sv[-1] < 1e-15 * sv[0]  # rank 3 (exactly, up to rounding)
        man = kin.manipulability(model, q)
        assert man.yoshikawa < 1e-15 and man.straight_arm_distance == pytest.approx(0, abs=1e-15)
        q_off = q + [0, 0, 0.1, 0]
        assert np.linalg.matrix_rank(kin.jacobian_space(model, q_off), tol=1e-6) == 4
        assert kin.manipulability(model, q_off).yoshikawa > 1e-5


# ----------------------------------------------------------------------------------- manipulability


def test_manipulability_measures(model, rng):
    Q = random_q(model, rng, 30)
    man = kin.manipulability(model, Q)
    T, Js = kin.fk_and_jacobian_space(model, Q)
    Jb = kin.jacobian_body(model, Q)
    assert np.allclose(man.yoshikawa, np.sqrt(np.linalg.det(np.swapaxes(Jb, 1, 2) @ Jb)), rtol=1e-9, atol=1e-15)
    sv = np.linalg.svd(Jb, compute_uv=False)
    assert np.allclose(man.condition_number, sv[:, 0] / sv[:, -1], rtol=1e-12)
    # angular ellipsoid from J_ω (base axes); PX100 ω spans only 2 directions: one zero semi-axis
    Jw = Js[:, ANG, :]
    for k in range(30):
        lengths, dirs = man.angular_axes.lengths[k], man.angular_axes.directions[k]
        assert np.all(np.diff(lengths) <= 0) and lengths[2] < 1e-15
        assert np.allclose(dirs.T @ dirs, np.eye(3), atol=1e-14)
        A = Jw[k] @ Jw[k].T
        assert np.allclose(A @ dirs, dirs * lengths**2, atol=1e-14)
    # linear ellipsoid is that of ṗ: its semi-axes equal the singular values of J_b's v rows
    sv_v = np.linalg.svd(Jb[:, LIN, :], compute_uv=False)
    assert np.allclose(man.linear_axes.lengths, sv_v, rtol=0, atol=1e-15)


def test_manipulability_single_returns_floats(model):
    man = kin.manipulability(model, [0, 0, 0, 0])
    assert isinstance(man.yoshikawa, float) and isinstance(man.straight_arm_distance, float)
    assert man.straight_arm_distance == pytest.approx(math.atan2(0.1, 0.035), abs=1e-15)
    general = kin.manipulability(array_model(JS_EXAMPLE_S, np.eye(4)), JS_EXAMPLE_Q)
    assert general.straight_arm_distance is None


def test_straight_arm_distance_wraps(model):
    q3s = kin.elbow_singular_angle(model)
    assert kin.straight_arm_distance([0, 0, q3s + 2 * math.pi, 0]) == pytest.approx(0, abs=1e-14)
    assert kin.straight_arm_distance([0, 0, q3s - 0.3, 0], model) == pytest.approx(0.3, abs=1e-15)
    d = kin.straight_arm_distance(np.array([[0, 0, q3s + 0.2, 0], [0, 0, q3s + math.pi, 0]]))
    assert np.allclose(d, [0.2, math.pi], atol=1e-15)
    with pytest.raises(ValueError, match="not a waist"):
        kin.straight_arm_distance([0, 0, 0, 0], array_model(JS_EXAMPLE_S, np.eye(4)))


# ----------------------------------------------------------------------------------- validation


def test_bad_q_and_qdot_shapes(model):
    with pytest.raises(ValueError, match=r"q must have shape \(4,\) or \(\.\.\., 4\)"):
        kin.fk_space(model, [0, 0, 0])
    with pytest.raises(ValueError, match=r"q must have shape \(4,\) or \(\.\.\., 4\)"):
        kin.jacobian_space(model, np.zeros((2, 5)))
    with pytest.raises(ValueError, match=r"q must have shape \(4,\) or \(\.\.\., 4\)"):
        kin.manipulability(model, 0.0)
    with pytest.raises(ValueError, match=r"q must have shape \(4,\) or \(\.\.\., 4\)"):
        kin.fk_space_poe(model, np.zeros(5))
    with pytest.raises(ValueError, match=r"qdot must have the shape of q \(4,\) \[rad/s\], got \(3,\)"):
        kin.twist_space(model, np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError, match=r"qdot must have the shape of q"):
        kin.ee_point_velocity(model, np.zeros((2, 4)), np.zeros(4))
