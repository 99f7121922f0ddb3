"""Tests of xsarm_twist.core.lie: textbook values, independent oracles (scipy, modern_robotics),
round-trip properties over random and edge-case samples, and input validation."""

from __future__ import annotations

import math

import modern_robotics as mr
import mpmath
import numpy as np
import pytest
from scipy.linalg import expm, logm
from scipy.spatial.transform import Rotation

from xsarm_twist.core import lie
from xsarm_twist.core.lie import (
    ANG,
    LIN,
    adjoint,
    exp_se3,
    exp_so3,
    hat3,
    hat6,
    inverse_se3,
    log_se3,
    log_so3,
    pose_from_translation_quaternion_xyzw,
    quaternion_xyzw_from_rotation,
    rotation_from_quaternion_xyzw,
    vee3,
    vee6,
)

EPS = np.finfo(float).eps
# Published values carry 8 decimals: half a unit in the last place.
TEXTBOOK_ATOL = 5.1e-9

# Angles [rad] that straddle every branch: exact zero, deep in the series, the series/closed-form
# switch (TAYLOR_ANGLE), the antisymmetric/symmetric axis switch (LARGE_ANGLE), and near π.
EDGE_ANGLES = [
    0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.05,
    lie.TAYLOR_ANGLE * (1 - 1e-9), lie.TAYLOR_ANGLE, lie.TAYLOR_ANGLE * (1 + 1e-9),
    1.0, lie.LARGE_ANGLE - 1e-9, lie.LARGE_ANGLE, lie.LARGE_ANGLE + 1e-9, 2.5,
    math.pi - 1e-3, math.pi - 1e-6, math.pi - 1e-9,
]  # fmt: skip


def unit_vectors(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def edge_rotation_vectors(rng):
    axes = unit_vectors(rng, len(EDGE_ANGLES))
    return axes * np.array(EDGE_ANGLES)[:, None]


def random_twists(rng, n, max_angle=math.pi - 1e-3):
    w = unit_vectors(rng, n) * rng.uniform(0, max_angle, size=(n, 1))
    return np.concatenate([w, rng.normal(size=(n, 3))], axis=1)


def random_poses(rng, n):
    return exp_se3(random_twists(rng, n))


# ----------------------------------------------------------------------------------- conventions


def test_twist_slices_are_angular_first():
    V = np.arange(6.0)
    assert V[ANG].tolist() == [0, 1, 2]
    assert V[LIN].tolist() == [3, 4, 5]


def test_hat3_is_the_cross_product_and_vee3_inverts_it(rng):
    w, x = rng.normal(size=(2, 5, 3))
    W = hat3(w)
    assert np.allclose(W @ x[..., None], np.cross(w, x)[..., None], atol=1e-15)
    assert np.allclose(W, -np.swapaxes(W, -1, -2), atol=0)
    assert np.array_equal(vee3(W), w)


def test_hat6_layout_and_vee6_inverse(rng):
    V = rng.normal(size=(3, 6))
    X = hat6(V)
    assert np.array_equal(X[:, :3, :3], hat3(V[:, ANG]))
    assert np.array_equal(X[:, :3, 3], V[:, LIN])
    assert np.all(X[:, 3, :] == 0)
    assert np.array_equal(vee6(X), V)


# ----------------------------------------------------------------------------------- textbook values


def test_exp_so3_textbook_example():
    # MR code library, MatrixExp3 example: so3mat = [[0,-3,2],[3,0,-1],[-2,1,0]]
    expected = [
        [-0.69492056, 0.71352099, 0.08929286],
        [-0.19200697, -0.30378504, 0.93319235],
        [0.69297817, 0.6313497, 0.34810748],
    ]
    assert np.allclose(exp_so3([1.0, 2.0, 3.0]), expected, atol=TEXTBOOK_ATOL)
    assert np.allclose(exp_so3([1.0, 2.0, 3.0]), mr.MatrixExp3(hat3([1.0, 2.0, 3.0])), atol=1e-14)


def test_log_so3_textbook_example():
    # MR code library, MatrixLog3 example: a 120° rotation about (1,1,1)/√3
    R = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0.0]])
    assert np.allclose(log_so3(R), [1.20919958] * 3, atol=TEXTBOOK_ATOL)
    assert np.allclose(log_so3(R), [2 * math.pi / 3 / math.sqrt(3)] * 3, atol=1e-15)


def test_exp_log_se3_textbook_example():
    # MR code library, MatrixExp6/MatrixLog6 example: T = [[1,0,0,0],[0,0,-1,0],[0,1,0,3],[0,0,0,1]]
    T = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 3], [0, 0, 0, 1.0]])
    V = np.array([1.57079633, 0, 0, 0, 2.35619449, 2.35619449])
    assert np.allclose(log_se3(T), V, atol=TEXTBOOK_ATOL)
    assert np.allclose(log_se3(T), vee6(mr.MatrixLog6(T)), atol=1e-14)
    assert np.allclose(exp_se3(log_se3(T)), T, atol=1e-15)


def test_adjoint_textbook_example():
    # MR code library, Adjoint example
    T = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 3], [0, 0, 0, 1.0]])
    expected = [
        [1, 0, 0, 0, 0, 0],
        [0, 0, -1, 0, 0, 0],
        [0, 1, 0, 0, 0, 0],
        [0, 0, 3, 1, 0, 0],
        [3, 0, 0, 0, 0, -1],
        [0, 0, 0, 0, 1, 0],
    ]
    assert np.array_equal(adjoint(T), expected)


def test_exp_se3_pure_translation_and_quarter_turn():
    assert np.array_equal(exp_se3([0, 0, 0, 1.0, 2.0, 3.0]), [[1, 0, 0, 1], [0, 1, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]])
    # a quarter turn about z with v = (1, 0, 0): p = G(θ)v = (sin θ, 1 − cos θ, 0)/θ·... (MR eq. 3.88)
    T = exp_se3([0, 0, math.pi / 2, 1.0, 0, 0])
    assert np.allclose(T[:3, 3], [2 / math.pi, 2 / math.pi, 0], atol=1e-15)


# ----------------------------------------------------------------------------------- oracles


# scipy's expm (Padé scaling and squaring) loses up to ~60 ulps·θ on these matrices (measured
# against 40-digit mpmath); the closed forms are within ~1 ulp·θ. Hence two oracles: mpmath for
# accuracy on a few samples, scipy for breadth with its own error bound.
EXPM_ATOL_PER_RAD = 100 * EPS


def _mp_expm(X):
    with mpmath.workdps(30):
        return np.array(mpmath.expm(mpmath.matrix(X.tolist())).tolist(), dtype=float)


def test_exp_so3_and_se3_are_accurate_to_ulps_vs_mpmath(rng):
    w = np.concatenate([edge_rotation_vectors(rng), unit_vectors(rng, 8) * rng.uniform(0, 10, (8, 1))])
    V = np.concatenate([w, rng.normal(size=w.shape)], axis=1)
    for wi, Vi in zip(w, V):
        scale = max(1.0, np.linalg.norm(Vi))
        assert np.abs(exp_so3(wi) - _mp_expm(hat3(wi))).max() <= 4 * EPS * scale
        assert np.abs(exp_se3(Vi) - _mp_expm(hat6(Vi))).max() <= 8 * EPS * scale**2


def test_exp_so3_matches_scipy_expm_incl_edges(rng):
    w = np.concatenate([edge_rotation_vectors(rng), unit_vectors(rng, 50) * rng.uniform(0, 10, (50, 1))])
    R = exp_so3(w)
    for wi, Ri in zip(w, R):
        assert np.allclose(Ri, expm(hat3(wi)), rtol=0, atol=EXPM_ATOL_PER_RAD * max(1.0, np.linalg.norm(wi)))


def test_exp_se3_matches_scipy_expm_incl_edges(rng):
    w = np.concatenate([edge_rotation_vectors(rng), unit_vectors(rng, 30) * rng.uniform(0, 6, (30, 1))])
    V = np.concatenate([w, rng.normal(size=(w.shape[0], 3))], axis=1)
    T = exp_se3(V)
    for Vi, Ti in zip(V, T):
        scale = max(1.0, np.linalg.norm(Vi))
        assert np.allclose(Ti, expm(hat6(Vi)), rtol=0, atol=EXPM_ATOL_PER_RAD * scale**2)


def test_log_se3_matches_scipy_logm(rng):
    V = random_twists(rng, 40, max_angle=math.pi - 0.1)
    for Ti in exp_se3(V):
        L = logm(Ti)
        # scipy's logm (inverse scaling and squaring) is accurate to ~1e-13 here
        assert np.allclose(log_se3(Ti), vee6(np.real(L)), rtol=0, atol=1e-11)


def test_exp_and_log_match_modern_robotics(rng):
    V = random_twists(rng, 30)
    for Vi, Ti in zip(V, exp_se3(V)):
        assert np.allclose(Ti, mr.MatrixExp6(hat6(Vi)), atol=1e-13)
        assert np.allclose(log_se3(Ti), vee6(mr.MatrixLog6(Ti)), atol=1e-10)


# ----------------------------------------------------------------------------------- round trips


def test_log_exp_so3_round_trip_incl_edges_no_nan(rng):
    w = edge_rotation_vectors(rng)
    w_back = log_so3(exp_so3(w))
    assert np.all(np.isfinite(w_back))
    # the log is well conditioned on [0, π): errors stay within a few ulps of θ
    assert np.allclose(w_back, w, rtol=0, atol=16 * EPS * math.pi)
    # relative accuracy near identity: no cancellation in the series branch
    small = np.linalg.norm(w, axis=1) < 1e-3
    assert np.allclose(w_back[small], w[small], rtol=4 * EPS, atol=0)


def test_log_exp_se3_round_trip_incl_edges_no_nan(rng):
    w = edge_rotation_vectors(rng)
    V = np.concatenate([w, rng.normal(size=w.shape)], axis=1)
    V_back = log_se3(exp_se3(V))
    assert np.all(np.isfinite(V_back))
    # G⁻¹ grows like 1/(π − θ)·… only at 2π; up to π the round trip keeps ~1e-13
    assert np.allclose(V_back[:, ANG], w, rtol=0, atol=32 * EPS * math.pi)
    assert np.allclose(V_back, V, rtol=0, atol=1e-12)


def test_exp_log_se3_round_trip_random_poses(rng):
    T = random_poses(rng, 500)
    assert np.allclose(exp_se3(log_se3(T)), T, rtol=0, atol=1e-13)


def test_log_at_exactly_pi_is_a_valid_logarithm(rng):
    for axis in np.concatenate([np.eye(3), unit_vectors(rng, 20)]):
        R = exp_so3(math.pi * axis)
        w = log_so3(R)
        assert abs(np.linalg.norm(w) - math.pi) < 1e-14
        assert np.allclose(np.abs(w), np.abs(math.pi * axis), atol=1e-7)  # ±ŵπ are both valid
        assert np.allclose(exp_so3(w), R, atol=1e-14)


def test_identity_and_zero_give_exact_zero_no_nan():
    assert np.array_equal(log_so3(np.eye(3)), np.zeros(3))
    assert np.array_equal(log_se3(np.eye(4)), np.zeros(6))
    assert np.array_equal(exp_so3(np.zeros(3)), np.eye(3))
    assert np.array_equal(exp_se3(np.zeros(6)), np.eye(4))


def test_batch_shapes_are_vectorised_and_equal_single_calls(rng):
    V = random_twists(rng, 6).reshape(2, 3, 6)
    T = exp_se3(V)
    assert T.shape == (2, 3, 4, 4)
    assert log_se3(T).shape == (2, 3, 6)
    assert adjoint(T).shape == (2, 3, 6, 6)
    assert inverse_se3(T).shape == (2, 3, 4, 4)
    assert quaternion_xyzw_from_rotation(T[..., :3, :3]).shape == (2, 3, 4)
    for i in range(2):
        for j in range(3):
            assert np.allclose(T[i, j], exp_se3(V[i, j]), atol=0)
            assert np.allclose(log_se3(T)[i, j], log_se3(T[i, j]), atol=0)


# ----------------------------------------------------------------------------------- adjoint, inverse


def test_adjoint_changes_twist_frames(rng):
    # [Ad_T V] = T [V] T⁻¹ (MR eq. 3.83)
    T = random_poses(rng, 50)
    V = rng.normal(size=(50, 6))
    lhs = np.einsum("nij,nj->ni", adjoint(T), V)
    rhs = vee6(T @ hat6(V) @ inverse_se3(T))
    assert np.allclose(lhs, rhs, rtol=0, atol=1e-13)
    assert np.allclose(adjoint(inverse_se3(T)) @ adjoint(T), np.eye(6), atol=1e-13)


def test_inverse_se3_matches_matrix_inverse(rng):
    T = random_poses(rng, 50)
    assert np.allclose(inverse_se3(T), np.linalg.inv(T), rtol=0, atol=1e-13)
    assert np.allclose(T @ inverse_se3(T), np.eye(4), rtol=0, atol=1e-14)


# ----------------------------------------------------------------------------------- quaternions


def test_quaternion_known_value_is_scalar_last():
    s = math.sqrt(0.5)
    R = rotation_from_quaternion_xyzw([0.0, 0.0, s, s])  # 90° about z
    assert np.allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


def test_pitfall1_scalar_first_formula_gives_a_wrong_rotation():
    """Pitfall 1: reading the ROS (x, y, z, w) array as (w, x, y, z) gives a different rotation."""
    s = math.sqrt(0.5)
    q_xyzw = np.array([0.0, 0.0, s, s])  # 90° about z, as tf2 delivers it

    def textbook_w_first(q):  # the formula most students typed: q[0] taken as the scalar part
        w, x, y, z = q
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )

    truth = Rotation.from_quat(q_xyzw).as_matrix()  # scipy's from_quat is scalar-last too
    wrong = textbook_w_first(q_xyzw)
    ours = rotation_from_quaternion_xyzw(q_xyzw)
    assert np.allclose(ours, truth, atol=1e-15)
    angle_between = np.linalg.norm(log_so3(wrong.T @ truth))
    assert angle_between > 1.0  # not a small error: a different rotation altogether
    assert np.allclose(textbook_w_first(np.roll(q_xyzw, 1)), truth, atol=1e-15)  # right with w first


def test_quaternion_round_trips_and_scipy_oracle(rng):
    R = np.concatenate([exp_so3(edge_rotation_vectors(rng)), Rotation.random(200, random_state=3).as_matrix()])
    q = quaternion_xyzw_from_rotation(R)
    assert np.all(q[:, 3] >= 0)
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    assert np.allclose(rotation_from_quaternion_xyzw(q), R, rtol=0, atol=1e-14)
    q_scipy = Rotation.from_matrix(R).as_quat()  # (x, y, z, w)
    q_scipy *= np.where(q_scipy[:, 3:] < 0, -1, 1)
    # at w = 0 exactly (θ = π) q and −q both have w ≥ 0; compare up to sign there
    same = np.minimum(np.abs(q - q_scipy).max(axis=1), np.abs(q + q_scipy).max(axis=1))
    assert same.max() < 1e-14


def test_quaternion_is_normalised_first(rng):
    q = rng.normal(size=(10, 4))
    assert np.allclose(rotation_from_quaternion_xyzw(3.7 * q), rotation_from_quaternion_xyzw(q), atol=1e-15)
    R = rotation_from_quaternion_xyzw(q)
    assert np.allclose(np.swapaxes(R, 1, 2) @ R, np.eye(3), atol=1e-15)


def test_pose_from_translation_quaternion_xyzw():
    s = math.sqrt(0.5)
    T = pose_from_translation_quaternion_xyzw([0.1, 0.2, 0.3], [0.0, 0.0, s, s])
    assert np.allclose(T, [[0, -1, 0, 0.1], [1, 0, 0, 0.2], [0, 0, 1, 0.3], [0, 0, 0, 1]], atol=1e-15)
    Tb = pose_from_translation_quaternion_xyzw(np.zeros((5, 3)), [0.0, 0.0, 0.0, 1.0])
    assert Tb.shape == (5, 4, 4) and np.array_equal(Tb[2], np.eye(4))


# ----------------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("func", "arg", "pattern"),
    [
        (hat3, np.zeros(4), r"w must have shape \(\.\.\., 3\), got \(4,\)"),
        (vee3, np.zeros((3, 4)), r"W must have shape \(\.\.\., 3, 3\), got \(3, 4\)"),
        (hat6, np.zeros(5), r"V must have shape \(\.\.\., 6\), got \(5,\)"),
        (vee6, np.zeros((3, 3)), r"X must have shape \(\.\.\., 4, 4\), got \(3, 3\)"),
        (exp_so3, np.zeros((2, 2)), r"w must have shape \(\.\.\., 3\), got \(2, 2\)"),
        (log_so3, np.zeros(9), r"R must have shape \(\.\.\., 3, 3\), got \(9,\)"),
        (exp_se3, np.zeros(3), r"V must have shape \(\.\.\., 6\), got \(3,\)"),
        (log_se3, np.zeros((3, 4)), r"T must have shape \(\.\.\., 4, 4\), got \(3, 4\)"),
        (adjoint, np.zeros((4,)), r"T must have shape \(\.\.\., 4, 4\), got \(4,\)"),
        (inverse_se3, np.zeros((3, 3)), r"T must have shape \(\.\.\., 4, 4\), got \(3, 3\)"),
        (rotation_from_quaternion_xyzw, np.zeros(3), r"q must have shape \(\.\.\., 4\), got \(3,\)"),
        (quaternion_xyzw_from_rotation, np.zeros((4, 4)), r"R must have shape \(\.\.\., 3, 3\), got \(4, 4\)"),
    ],
)
def test_bad_shapes_name_argument_expected_and_actual(func, arg, pattern):
    with pytest.raises(ValueError, match=pattern):
        func(arg)


def test_zero_and_non_finite_quaternions_are_rejected():
    with pytest.raises(ValueError, match="norm"):
        rotation_from_quaternion_xyzw([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="non-finite"):
        rotation_from_quaternion_xyzw([0.0, np.nan, 0.0, 1.0])
    with pytest.raises(ValueError, match="non-finite"):
        pose_from_translation_quaternion_xyzw([0, 0, 0], [np.inf, 0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match=r"p must have shape"):
        pose_from_translation_quaternion_xyzw([0, 0], [0, 0, 0, 1.0])
