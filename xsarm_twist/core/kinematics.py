"""Forward and velocity kinematics: FK, space/body Jacobians, twists, ṗ, manipulability.

Notation (Modern Robotics, "MR"):

==================  ==========================================================================
``T_base_ee``       pose of the end effector in the base frame (FK), MR eq. 4.14 (space PoE)
``J_base`` (J_s)    space Jacobian, 6×n, rows (ω, v) in base coordinates, MR eq. 5.11
``J_ee`` (J_b)      body Jacobian, 6×n, rows (ω, v) in ee coordinates, MR eq. 5.18;
                    ``J_base = Ad(T_base_ee) @ J_ee`` (MR eq. 5.22)
``V_base`` (V_s)    spatial twist (ω_s [rad/s], v_s [m/s]) = J_base q̇; v_s is the velocity of the
                    body-fixed point currently at the base origin
``V_ee`` (V_b)      body twist = J_ee q̇; its v is the ee origin's velocity in ee coordinates
``p_dot``           velocity of the ee origin in base coordinates: ṗ = v_s + ω_s × p
==================  ==========================================================================

Every function takes ``q`` [rad] of shape (n,) or a batch (..., n) (e.g. (N, n)) and returns the
matching leading shape, vectorised over the batch. For the PX100 (any waist + planar 3R model, see
:mod:`.px100_closed_form`) FK and J_base use the closed form; otherwise the general
product-of-exponentials path (:func:`fk_space_poe`, :func:`jacobian_space_poe`), which tests prove
equal to the closed form and to Pinocchio.

Example:
    >>> from xsarm_twist.core.model import px100_model
    >>> m = px100_model()
    >>> fk_space(m, [0, 0, 0, 0])[:3, 3].round(6).tolist()
    [0.248575, 0.0, 0.1931]
    >>> twist_space(m, [0, 0, 0, 0], [0, 1.0, 0, 0]).round(4).tolist()  # shoulder at 1 rad/s
    [0.0, 1.0, 0.0, -0.0931, 0.0, 0.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .lie import ANG, LIN, exp_se3
from .model import RobotModel
from .px100_closed_form import (
    _fk_jac_batch,
    _fk_jac_single,
    _fk_single,
    _jac_single,
    _q_floats,
)

__all__ = [
    "fk_space",
    "fk_space_poe",
    "jacobian_space",
    "jacobian_space_poe",
    "fk_and_jacobian_space",
    "jacobian_body",
    "twist_space",
    "twist_body",
    "ee_point_velocity",
    "EllipsoidAxes",
    "Manipulability",
    "manipulability",
    "elbow_singular_angle",
    "straight_arm_distance",
]


_SINGLE = (4,)


def _as_q(model: RobotModel, q, name: str = "q") -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim < 1 or q.shape[-1] != model.n:
        order = " ".join(model.joint_names)
        raise ValueError(f"{name} must have shape ({model.n},) or (..., {model.n}) ({order}), got {q.shape}")
    return q


def _as_qdot(model: RobotModel, q: np.ndarray, qdot) -> np.ndarray:
    qdot = np.asarray(qdot, dtype=np.float64)
    if qdot.shape != q.shape:
        raise ValueError(f"qdot must have the shape of q {q.shape} [rad/s], got {qdot.shape}")
    return qdot


# --------------------------------------------------------------------------------------------
# product of exponentials (general)


def _poe(model: RobotModel, q, want_J: bool):
    q = _as_q(model, q)
    S = model.S_space.T  # (n, 6): one screw axis per row
    E = exp_se3(q[..., :, None] * S)  # (..., n, 4, 4): exp([S_i] q_i)
    P = np.broadcast_to(np.eye(4), q.shape[:-1] + (4, 4))
    J = np.empty(q.shape[:-1] + (6, model.n)) if want_J else None
    for i in range(model.n):
        if want_J:
            # column i = Ad(e^[S1]q1 … e^[S_{i−1}]q_{i−1}) S_i — the running product (MR eq. 5.11)
            R = P[..., :3, :3]
            w = R @ S[i, ANG]
            J[..., ANG, i] = w
            J[..., LIN, i] = np.cross(P[..., :3, 3], w) + R @ S[i, LIN]
        P = P @ E[..., i, :, :]
    return P @ model.M_base_ee, J


def fk_space_poe(model: RobotModel, q) -> np.ndarray:
    """Return T_base_ee = e^[S1]q1 ··· e^[Sn]qn · M by the general PoE formula (MR eq. 4.14).

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,) or (..., n).

    Returns:
        T_base_ee, shape (4, 4) or (..., 4, 4) [m].
    """
    return _poe(model, q, False)[0]


def jacobian_space_poe(model: RobotModel, q) -> np.ndarray:
    """Return J_base by the general PoE formula J_si = Ad(e^[S1]q1 ··· e^[S_{i−1}]q_{i−1}) S_i (MR eq. 5.11).

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,) or (..., n).

    Returns:
        J_base, rows (ω, v) in base coordinates, shape (6, n) or (..., 6, n).
    """
    return _poe(model, q, True)[1]


# --------------------------------------------------------------------------------------------
# dispatching entry points


def fk_space(model: RobotModel, q) -> np.ndarray:
    """Return the end-effector pose T_base_ee(q) (MR eq. 4.14).

    Args:
        model: The robot model (e.g. :func:`~xsarm_twist.core.model.px100_model`).
        q: Joint positions [rad] in ``model.joint_names`` order, shape (n,) or (..., n).

    Returns:
        T_base_ee, shape (4, 4) or (..., 4, 4); translation [m].

    Raises:
        ValueError: q has the wrong shape.

    Example:
        >>> from xsarm_twist.core.model import px100_model, SLEEP_POSITIONS
        >>> fk_space(px100_model(), SLEEP_POSITIONS)[:3, 3].round(4).tolist()
        [0.0907, 0.0, 0.0868]
    """
    g = model.planar_geometry
    if g is not None:
        if type(q) is np.ndarray and q.shape == _SINGLE:  # the per-call fast path
            return _fk_single(g, *q.tolist())
        v = _q_floats(q)
        if v is not None:
            return _fk_single(g, *v)
        return _fk_jac_batch(g, _as_q(model, q), True, False)[0]
    return _poe(model, q, False)[0]


def jacobian_space(model: RobotModel, q) -> np.ndarray:
    """Return the space Jacobian J_base(q): V_base = J_base q̇ (MR eq. 5.11).

    Column i is joint i's screw axis in the base frame at the current configuration, (ω_i, v_i).

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,) or (..., n).

    Returns:
        J_base, shape (6, n) or (..., 6, n); rows 0–2 angular [rad/s per rad/s], rows 3–5
        linear [m/s per rad/s].

    Example (PX100 home: the waist column is (0, 0, 1, 0, 0, 0)):
        >>> from xsarm_twist.core.model import px100_model
        >>> jacobian_space(px100_model(), [0, 0, 0, 0])[:, 0].tolist()
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    """
    g = model.planar_geometry
    if g is not None:
        if type(q) is np.ndarray and q.shape == _SINGLE:  # the per-call fast path
            return _jac_single(g, *q.tolist())
        v = _q_floats(q)
        if v is not None:
            return _jac_single(g, *v)
        return _fk_jac_batch(g, _as_q(model, q), False, True)[1]
    return _poe(model, q, True)[1]


def fk_and_jacobian_space(model: RobotModel, q):
    """Return (T_base_ee, J_base) at once (closed form for the PX100 geometry, else PoE).

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,) or (..., n).

    Returns:
        (T_base_ee (..., 4, 4), J_base (..., 6, n)).
    """
    g = model.planar_geometry
    if g is not None:
        if type(q) is np.ndarray and q.shape == _SINGLE:  # the per-call fast path
            return _fk_jac_single(g, *q.tolist())
        v = _q_floats(q)
        if v is not None:
            return _fk_jac_single(g, *v)
        return _fk_jac_batch(g, _as_q(model, q), True, True)
    return _poe(model, q, True)


def _cross_cols(w: np.ndarray, p: np.ndarray) -> np.ndarray:
    """ω_j × p for every column j of w (..., 3, n), p (..., 3)."""
    p0, p1, p2 = p[..., 0, None], p[..., 1, None], p[..., 2, None]
    w0, w1, w2 = w[..., 0, :], w[..., 1, :], w[..., 2, :]
    return np.stack([w1 * p2 - w2 * p1, w2 * p0 - w0 * p2, w0 * p1 - w1 * p0], axis=-2)


def _body_from_space(T: np.ndarray, J: np.ndarray) -> np.ndarray:
    # J_ee = Ad(T_base_ee⁻¹) J_base: ω_b = Rᵀ ω_s, v_b = Rᵀ (v_s + ω_s × p) (MR eq. 3.83, 5.22)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    w = J[..., ANG, :]
    out = np.empty(J.shape)
    out[..., ANG, :] = Rt @ w
    out[..., LIN, :] = Rt @ (J[..., LIN, :] + _cross_cols(w, T[..., :3, 3]))
    return out


def jacobian_body(model: RobotModel, q) -> np.ndarray:
    """Return the body Jacobian J_ee(q) = Ad(T_ee_base) J_base: V_ee = J_ee q̇ (MR eq. 5.18, 5.22).

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,) or (..., n).

    Returns:
        J_ee, rows (ω, v) in ee coordinates, shape (6, n) or (..., 6, n).
    """
    T, J = fk_and_jacobian_space(model, q)
    return _body_from_space(T, J)


def twist_space(model: RobotModel, q, qdot) -> np.ndarray:
    """Return the spatial twist V_base = J_base(q) q̇ (MR eq. 5.11).

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,) or (..., n).
        qdot: Joint velocities [rad/s], same shape as q.

    Returns:
        V_base = (ω_s [rad/s], v_s [m/s]) in base coordinates, shape (6,) or (..., 6). v_s is the
        velocity of the body point at the base origin, NOT the ee point velocity (see
        :func:`ee_point_velocity`).
    """
    q = _as_q(model, q)
    qdot = _as_qdot(model, q, qdot)
    return np.einsum("...ij,...j->...i", jacobian_space(model, q), qdot)


def twist_body(model: RobotModel, q, qdot) -> np.ndarray:
    """Return the body twist V_ee = J_ee(q) q̇ (MR eq. 5.18).

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,) or (..., n).
        qdot: Joint velocities [rad/s], same shape as q.

    Returns:
        V_ee = (ω_b [rad/s], v_b [m/s]) in ee coordinates, shape (6,) or (..., 6).
    """
    q = _as_q(model, q)
    qdot = _as_qdot(model, q, qdot)
    return np.einsum("...ij,...j->...i", jacobian_body(model, q), qdot)


def ee_point_velocity(model: RobotModel, q, qdot) -> np.ndarray:
    """Return ṗ, the velocity of the end-effector origin in base coordinates: ṗ = v_s + ω_s × p.

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,) or (..., n).
        qdot: Joint velocities [rad/s], same shape as q.

    Returns:
        p_dot_base [m/s], shape (3,) or (..., 3). Equals v_s only when ω_s = 0 or p = 0.
    """
    q = _as_q(model, q)
    qdot = _as_qdot(model, q, qdot)
    T, J = fk_and_jacobian_space(model, q)
    V = np.einsum("...ij,...j->...i", J, qdot)
    return V[..., LIN] + np.cross(V[..., ANG], T[..., :3, 3])


# --------------------------------------------------------------------------------------------
# manipulability


@dataclass(frozen=True)
class EllipsoidAxes:
    """Principal semi-axes of a velocity manipulability ellipsoid (MR §5.4).

    Attributes:
        lengths: Semi-axis lengths, descending, shape (..., 3) [rad/s or m/s per unit ‖q̇‖].
        directions: Unit directions in base coordinates, column k for ``lengths[..., k]``,
            shape (..., 3, 3).
    """

    lengths: np.ndarray
    directions: np.ndarray


@dataclass(frozen=True)
class Manipulability:
    """Measures of how well the arm can move at q (MR §5.4).

    Attributes:
        yoshikawa: sqrt(det(J_eeᵀ J_ee)) = product of J_ee's singular values. J is 6×n with n = 4,
            so the 6×6 J Jᵀ is always singular; the n×n form is the one that vanishes exactly at
            the arm's singularities. Mixed units (rad and m); the body Jacobian is used so that
            the value does not depend on where the base origin is.
        condition_number: σ_max/σ_min of J_ee (inf when rank-deficient), mixed units.
        singular_values: Singular values of J_ee, descending, shape (..., n).
        angular_axes: Ellipsoid of ω from J_ω J_ωᵀ (J_ω = angular rows of J_base), base axes.
            The PX100's ω spans only two directions, so its third semi-axis is 0.
        linear_axes: Ellipsoid of the ee point velocity ṗ from J_ṗ J_ṗᵀ, base axes. (Using v_s's
            rows instead would describe the velocity of the point at the base origin.)
        straight_arm_distance: For a waist + planar 3R model, |q3 − q3_singular| wrapped to
            [0, π] [rad]; None for other models.
    """

    yoshikawa: np.ndarray | float
    condition_number: np.ndarray | float
    singular_values: np.ndarray
    angular_axes: EllipsoidAxes
    linear_axes: EllipsoidAxes
    straight_arm_distance: np.ndarray | float | None


def _ellipsoid(A: np.ndarray) -> EllipsoidAxes:
    # The axes of {A q̇ : ‖q̇‖ = 1} are the eigenvectors of A Aᵀ with semi-axes sqrt(λ). The SVD
    # A = U Σ Vᵀ gives the same (U, Σ) without squaring: a rank-deficient direction comes out
    # ~1e-16 long rather than sqrt(rounding) ~1e-8.
    U, sv, _ = np.linalg.svd(A, full_matrices=False)  # descending
    return EllipsoidAxes(sv, U)


def _scalar(x):
    return float(x) if np.ndim(x) == 0 else x


def manipulability(model: RobotModel, q) -> Manipulability:
    """Return manipulability measures at q (single or batch).

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,) or (..., n).

    Returns:
        :class:`Manipulability`; scalar fields are floats for a single q, arrays (...,) otherwise.

    Example (PX100: near zero at the straight-arm elbow angle, clearly positive at home):
        >>> from xsarm_twist.core.model import px100_model
        >>> m = px100_model()
        >>> manipulability(m, [0, 0.3, elbow_singular_angle(m), 0.2]).yoshikawa < 1e-12
        True
        >>> manipulability(m, [0, 0, 0, 0]).yoshikawa > 1e-4
        True
    """
    q = _as_q(model, q)
    T, J = fk_and_jacobian_space(model, q)
    Jb = _body_from_space(T, J)
    sv = np.linalg.svd(Jb, compute_uv=False)
    yoshikawa = np.prod(sv, axis=-1)
    smin = sv[..., -1]
    cond = np.divide(sv[..., 0], smin, out=np.full(smin.shape, np.inf), where=smin > 0.0)
    Jw = J[..., ANG, :]
    Jp = J[..., LIN, :] + _cross_cols(Jw, T[..., :3, 3])
    dist = straight_arm_distance(q, model) if model.planar_geometry is not None else None
    return Manipulability(
        yoshikawa=_scalar(yoshikawa),
        condition_number=_scalar(cond),
        singular_values=sv,
        angular_axes=_ellipsoid(Jw),
        linear_axes=_ellipsoid(Jp),
        straight_arm_distance=None if dist is None else _scalar(dist),
    )


def elbow_singular_angle(model: RobotModel | None = None) -> float:
    """Return the elbow angle q3 [rad] of the straight-arm singularity, derived from the geometry.

    For the PX100: −atan2(0.1, 0.035) ≈ −1.2341 rad (−70.7°), inside the elbow's limits.

    Raises:
        ValueError: the model is not a waist + planar 3R arm.
    """
    if model is None:
        from .model import px100_model

        model = px100_model()
    g = model.planar_geometry
    if g is None:
        raise ValueError(f"model {model.name!r} is not a waist + planar 3R arm: no straight-arm angle")
    return g.elbow_singular_angle


def straight_arm_distance(q, model: RobotModel | None = None):
    """Return |q3 − q3_singular| wrapped to [0, π] [rad]: how far the elbow is from straight.

    Args:
        q: Joint positions [rad], shape (4,) or (..., 4).
        model: A waist + planar 3R model; default the PX100.

    Returns:
        Distance [rad], float or shape (...,).

    Example:
        >>> round(straight_arm_distance([0, 0, 0, 0]), 4)      # home: 70.7° from straight
        1.2341
    """
    if model is None:
        from .model import px100_model

        model = px100_model()
    q3s = elbow_singular_angle(model)
    q = _as_q(model, q)
    d = np.abs(np.remainder(q[..., 2] - q3s + math.pi, 2.0 * math.pi) - math.pi)
    return _scalar(d)
