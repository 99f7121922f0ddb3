"""The hypotheses: what a node with a given set of pitfalls computes, from the inputs it had (no ROS).

Each function here is one explicit model, written as a node would compute it, vectorised over
samples (and over the candidate samples a node may have seen at a tick, see
:mod:`xsarm_twist.analysis.grading.diagnose`). The correct node and every pitfall of the table in
``docs/grading.md`` are switches of the same two pipelines:

ground truth (``/end_eff_vel``), from two TF poses ``T_o`` (previous) and ``T_n`` (newest):

1. R from the quaternion: ``(x, y, z, w)`` in ROS's order, or read scalar-first (``quaternion_order``);
2. the step: ``dt`` from the stamps, or 0.1 s (``fixed_dt``); the first one against the identity
   (``first_sample``, its ``dt`` fitted);
3. the twist: ``Ṫ T⁻¹`` (spatial, correct) or ``T⁻¹ Ṫ`` (``body_twist``), by one of the forms a
   student writes (the handout's difference times an inverse, or the matrix log);
4. ``v`` of the twist, or the gripper point's ``ṗ`` (``point_velocity``);
5. published as (ω, v), or swapped (``rows_swapped``).

Jacobian twist (``/end_eff_vel − /vel_err``), from the joint state ``(q, q̇)`` and the command ``u``:

1. q by joint name, by a fixed index tuple, or stuck at zero (``joint_state_mapping``);
2. q̇ the measured velocity (or the secant of the positions), or the command just sent
   (``commanded_qdot``);
3. J_s from the URDF's screw axes, with the course's 0.08945 m shoulder (``shoulder_height``), in
   millimetres (``units_mm``), or with column i from the previous joint's exponential only
   (``previous_joint_only``);
4. then the same output transforms (``body_twist``, ``point_velocity``, ``rows_swapped``).
"""

from __future__ import annotations

import numpy as np

from xsarm_twist.core.lie import (
    ANG,
    LIN,
    exp_se3,
    inverse_se3,
    log_se3,
    log_so3,
    quaternion_xyzw_from_rotation,
)
from xsarm_twist.core.model import RobotModel

__all__ = [
    "FIXED_DT_S", "COURSE_SHOULDER_M", "GT_FORMS", "rotation_scalar_first", "quaternion_order_poses",
    "gt_twists", "screw_axes", "jacobians", "fk_points", "output_transform", "swap_rows",
]

#: The handout's timer period, the divisor of ``fixed_dt`` [s].
FIXED_DT_S = 0.1
#: The shoulder-axis height the course's notes use [m] (the URDF's is 0.0931 m).
COURSE_SHOULDER_M = 0.08945
#: How a node may turn two poses into a twist (all correct to first order; the grader picks the one
#: that fits): the handout's difference times the newest pose's inverse, times the previous one's,
#: the same with ω from the skew-symmetric part instead of three entries, the matrix log, or the
#: midpoint form (ω the rotation step's angle-axis over Δt, v = ṗ − ω × p at the middle position).
GT_FORMS = ("diff_new", "diff_old", "diff_new_skew", "log", "midpoint")


# ------------------------------------------------------------------------------------ poses
def rotation_scalar_first(quat) -> np.ndarray:
    """R from a quaternion read as (w, x, y, z), the textbook's scalar-first formula, shape (..., 3, 3)."""
    q = np.asarray(quat, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quaternion_order_poses(T: np.ndarray) -> np.ndarray:
    """The poses a node builds when it passes ROS's (x, y, z, w) to a scalar-first formula.

    The translation is kept; R becomes the rotation of the quaternion (w'=x, x'=y, y'=z, z'=w).
    The formula is quadratic in the quaternion, so q and −q give the same matrix.
    """
    T = np.asarray(T, dtype=float)
    out = T.copy()
    out[..., :3, :3] = rotation_scalar_first(quaternion_xyzw_from_rotation(T[..., :3, :3]))
    return out


def _entries(W: np.ndarray) -> np.ndarray:
    """(ω, v) from a 4×4 twist matrix as the handout reads it: ω = (W21, W02, W10), v = W[:3, 3]."""
    return np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0], W[..., 0, 3], W[..., 1, 3], W[..., 2, 3]], axis=-1)


def _skew(W: np.ndarray) -> np.ndarray:
    A = 0.5 * (W[..., :3, :3] - np.swapaxes(W[..., :3, :3], -1, -2))
    return np.stack([A[..., 2, 1], A[..., 0, 2], A[..., 1, 0], W[..., 0, 3], W[..., 1, 3], W[..., 2, 3]], axis=-1)


def gt_twists(T_old: np.ndarray, T_new: np.ndarray, dt: np.ndarray, form: str, body: bool = False,
              point: bool = False) -> np.ndarray:
    """The twist a node computes from two poses (steps 3–4 of the ground-truth pipeline).

    Args:
        T_old: Previous poses, shape (..., 4, 4).
        T_new: Newest poses, same shape.
        dt: The divisor [s], shape (...); non-positive entries give NaN.
        form: One of :data:`GT_FORMS`.
        body: ``T⁻¹ Ṫ`` (body twist, in ee coordinates) instead of ``Ṫ T⁻¹``.
        point: Replace v by the gripper point's velocity ``(p_n − p_o)/dt`` (spatial only).

    Returns:
        (ω [rad/s], v [m/s]), shape (..., 6).
    """
    dt = np.asarray(dt, dtype=float)
    safe = np.where(dt > 0, dt, np.nan)
    if form == "log":
        rel = (inverse_se3(T_old) @ T_new) if body else (T_new @ inverse_se3(T_old))
        V = log_se3(rel) / safe[..., None]
    elif form == "midpoint":
        R_rel = T_new[..., :3, :3] @ np.swapaxes(T_old[..., :3, :3], -1, -2)
        w = log_so3(R_rel) / safe[..., None]
        p_dot = (T_new[..., :3, 3] - T_old[..., :3, 3]) / safe[..., None]
        V = np.concatenate([w, p_dot - np.cross(w, 0.5 * (T_new[..., :3, 3] + T_old[..., :3, 3]))], axis=-1)
        if body:  # the same twist in the newest pose's coordinates
            R = T_new[..., :3, :3]
            Rt = np.swapaxes(R, -1, -2)
            V = np.concatenate([np.einsum("...ij,...j->...i", Rt, w),
                                np.einsum("...ij,...j->...i", Rt, V[..., LIN] + np.cross(w, T_new[..., :3, 3]))],
                               axis=-1)
    else:
        D = (T_new - T_old) / safe[..., None, None]
        ref = T_old if form == "diff_old" else T_new
        inv = inverse_se3(ref)
        W = (inv @ D) if body else (D @ inv)
        V = _skew(W) if form == "diff_new_skew" else _entries(W)
    if point and not body:
        V = V.copy()
        V[..., LIN] = (T_new[..., :3, 3] - T_old[..., :3, 3]) / safe[..., None]
    return V


def swap_rows(V: np.ndarray) -> np.ndarray:
    """(ω, v) → (v, ω): the components published in each other's fields."""
    return np.concatenate([V[..., LIN], V[..., ANG]], axis=-1)


# ------------------------------------------------------------------------------------ Jacobian
def screw_axes(model: RobotModel, shoulder_height: bool = False, units_mm: bool = False):
    """(S (6, n), M (4, 4)) of the model, or of the course's geometry, or in millimetres.

    ``shoulder_height`` lowers every axis above the waist, and M, by 0.0931 − 0.08945 m (the whole
    arm above the shoulder sits on the shorter base). ``units_mm`` gives the linear rows and M's
    translation in millimetres.
    """
    S = np.array(model.S_space, dtype=float)
    M = np.array(model.M_base_ee, dtype=float)
    if shoulder_height:
        shoulder = model.joint_names.index("shoulder") if "shoulder" in model.joint_names else 1
        drop = model_shoulder_height(model) - COURSE_SHOULDER_M
        for i in range(shoulder, model.n):
            w = S[ANG, i]
            # v = −ω × p; p lowered by `drop` along z: v' = v + ω × (0, 0, drop)
            S[LIN, i] = S[LIN, i] + np.cross(w, [0.0, 0.0, drop])
        M[2, 3] -= drop
    if units_mm:
        S[LIN, :] *= 1000.0
        M[:3, 3] *= 1000.0
    return S, M


def model_shoulder_height(model: RobotModel) -> float:
    """Height of the shoulder axis above the base [m], from its screw axis: v = −ω × p with ω = ŷ
    gives v_x = p_z."""
    i = model.joint_names.index("shoulder") if "shoulder" in model.joint_names else 1
    return float(-model.S_space[3, i])


def jacobians(S: np.ndarray, M: np.ndarray, q: np.ndarray, previous_only: bool = False):
    """(T_base_ee (..., 4, 4), J_s (..., 6, n)) by the product of exponentials, for any screw axes.

    Column i is ``Ad(e^[S1]q1 ··· e^[S(i−1)]q(i−1)) S_i`` (MR eq. 5.11), or with ``previous_only``
    ``Ad(e^[S(i−1)]q(i−1)) S_i``: the previous joint's exponential alone.
    """
    q = np.asarray(q, dtype=float)
    n = S.shape[1]
    E = exp_se3(q[..., :, None] * S.T)  # (..., n, 4, 4)
    P = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4))
    J = np.empty(q.shape[:-1] + (6, n))
    for i in range(n):
        A = P if not previous_only else (E[..., i - 1, :, :] if i > 0 else np.broadcast_to(np.eye(4), P.shape))
        R = A[..., :3, :3]
        w = R @ S[ANG, i]
        J[..., ANG, i] = w
        J[..., LIN, i] = np.cross(A[..., :3, 3], w) + R @ S[LIN, i]
        P = P @ E[..., i, :, :]
    return P @ M, J


def fk_points(T: np.ndarray) -> np.ndarray:
    """The gripper point of poses T, shape (..., 3)."""
    return T[..., :3, 3]


def output_transform(V: np.ndarray, T_world_ee: np.ndarray, body: bool, point: bool, swapped: bool) -> np.ndarray:
    """Turn a spatial twist (world) into what the node publishes.

    Args:
        V: Spatial twists (ω, v) in world, shape (..., 6).
        T_world_ee: The pose at the same instant (the node's own FK for the Jacobian side).
        body: Publish the body twist ``Ad(T⁻¹) V`` (ee coordinates).
        point: Publish ṗ = v + ω × p as the linear part.
        swapped: Publish (v, ω).
    """
    out = V
    if body:
        R = T_world_ee[..., :3, :3]
        p = T_world_ee[..., :3, 3]
        w, v = V[..., ANG], V[..., LIN]
        Rt = np.swapaxes(R, -1, -2)
        out = np.concatenate([np.einsum("...ij,...j->...i", Rt, w),
                              np.einsum("...ij,...j->...i", Rt, v + np.cross(w, p))], axis=-1)
    elif point:
        p = T_world_ee[..., :3, 3]
        out = np.concatenate([V[..., ANG], V[..., LIN] + np.cross(V[..., ANG], p)], axis=-1)
    if swapped:
        out = swap_rows(out)
    return out
