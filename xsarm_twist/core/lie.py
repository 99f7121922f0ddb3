"""Lie-group maths on SO(3) and SE(3): hat/vee, exp/log, adjoint, rigid inverse, quaternions.

Conventions (Modern Robotics, Lynch & Park 2017, "MR" below):

* A twist is a 6-vector ``V = (ω, v)``: angular part first. Index it only through the named
  slices :data:`ANG` and :data:`LIN`, never with bare numbers.
* ``T_a_b`` is the pose of frame b in frame a (4×4 homogeneous), ``p_a = T_a_b @ p_b``.
* ``exp_se3(V)`` takes the exponential coordinates ``S·θ`` (a twist already multiplied by the
  angle/time), like MR's ``MatrixExp6(VecTose3(V))``.
* Quaternions are ``(x, y, z, w)``, the ROS ``geometry_msgs/Quaternion`` order; the function names
  say so (``*_quaternion_xyzw``).

Every function accepts a leading batch axis (``(..., 3)``, ``(..., 4, 4)`` …) and is vectorised:
no Python loop runs over the batch. Inputs are converted once to float64 and their trailing shape is
checked; a wrong shape raises ``ValueError`` naming the argument, the expected and the actual shape.
NaN inputs propagate to NaN outputs (only the quaternion functions reject non-finite input).

Numerics: the closed forms (Rodrigues, MR eq. 3.51; the SE(3) exponential, MR eq. 3.88; its
logarithm, MR §3.3.3.2 / eq. 3.92) contain ratios such as ``(θ − sin θ)/θ³`` that lose precision
or divide by zero as θ → 0. Below :data:`SMALL_ANGLE` (ratios without cancellation) or
:data:`TAYLOR_ANGLE` (ratios with cancellation) they are replaced by their Taylor series. Above
:data:`LARGE_ANGLE` the log's rotation axis is read from the symmetric part of R, because the
antisymmetric part ``sin θ·[ŵ]`` vanishes at θ = π; this keeps ``log`` accurate up to and including
θ = π. The angle itself is ``atan2(|sin θ·ŵ|, cos θ)``, well conditioned everywhere (``arccos`` is
not, near 0 and π). Round trips ``log(exp(V))`` are exact to a few ulps over [0, π] (tested).

Example:
    >>> import numpy as np
    >>> T = exp_se3([0.0, 0.0, np.pi / 2, 1.0, 0.0, 0.0])
    >>> np.round(T[:3, 3], 6).tolist()          # G(θ)·v, MR eq. 3.88
    [0.63662, 0.63662, 0.0]
    >>> np.allclose(log_se3(T), [0, 0, np.pi / 2, 1, 0, 0])
    True
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "ANG",
    "LIN",
    "SMALL_ANGLE",
    "TAYLOR_ANGLE",
    "LARGE_ANGLE",
    "MIN_QUATERNION_NORM",
    "hat3",
    "vee3",
    "hat6",
    "vee6",
    "exp_so3",
    "log_so3",
    "exp_se3",
    "log_se3",
    "adjoint",
    "inverse_se3",
    "rotation_from_quaternion_xyzw",
    "quaternion_xyzw_from_rotation",
    "pose_from_translation_quaternion_xyzw",
]

ANG = slice(0, 3)
"""Angular part ω of a twist (ω, v) [rad/s] or of a Jacobian's rows."""
LIN = slice(3, 6)
"""Linear part v of a twist (ω, v) [m/s] or of a Jacobian's rows."""

SMALL_ANGLE = 1e-4
"""[rad] Below this angle sin θ/θ, (1 − cos θ)/θ² and θ/sin θ use their Taylor series (to θ⁸).

Their closed forms have no cancellation (1 − cos θ is evaluated as 2 sin²(θ/2)), so the series is
needed only to avoid 0/0; at 1e-4 rad its truncation error is below 1e-40.
"""

TAYLOR_ANGLE = 0.2
"""[rad] Below this angle (θ − sin θ)/θ³ and (1 − (θ/2)cot(θ/2))/θ² use their Taylor series (to θ⁸).

Both closed forms cancel catastrophically as θ → 0 (relative error ~6ε/θ² and ~12ε/θ²), but they
multiply terms of size θ², so the absolute error stays ~10ε on either side of the switch; at 0.2 rad
the series' truncation error is below 2e-16 relative.
"""

LARGE_ANGLE = 0.5 * math.pi
"""[rad] Above this angle ``log_so3`` reads the axis from the symmetric part of R (MR §3.2.3.3)."""

MIN_QUATERNION_NORM = 1e-9
"""A quaternion shorter than this is rejected: it carries no rotation (e.g. an all-zero message)."""

# Taylor coefficients (ascending powers of θ²) of the ratios below; each series is exact to θ⁸.
_SINC = (1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0)  # sin θ / θ
_COSC = (0.5, -1.0 / 24.0, 1.0 / 720.0, -1.0 / 40320.0, 1.0 / 3628800.0)  # (1 − cos θ)/θ²
_SINC3 = (1.0 / 6.0, -1.0 / 120.0, 1.0 / 5040.0, -1.0 / 362880.0, 1.0 / 39916800.0)  # (θ − sin θ)/θ³
_INV_SINC = (1.0, 1.0 / 6.0, 7.0 / 360.0, 31.0 / 15120.0, 127.0 / 604800.0)  # θ / sin θ
# (1 − (θ/2)·cot(θ/2))/θ², the [ω]² coefficient of G⁻¹(θ) (MR eq. 3.92 in unnormalised form).
_GINV = (1.0 / 12.0, 1.0 / 720.0, 1.0 / 30240.0, 1.0 / 1209600.0, 1.0 / 47900160.0)


# --------------------------------------------------------------------------------------------
# input handling


def _as_float_array(x, name: str, tail: tuple[int, ...]) -> np.ndarray:
    """Convert ``x`` to float64 and check that its trailing shape is ``tail``."""
    a = np.asarray(x, dtype=np.float64)
    k = len(tail)
    if a.ndim < k or a.shape[a.ndim - k :] != tail:
        expected = "(..., " + ", ".join(str(t) for t in tail) + ")"
        raise ValueError(f"{name} must have shape {expected}, got {a.shape}")
    return a


def _series(coeffs: tuple[float, ...], x2):
    """Evaluate Σ c_k x2^k by Horner's rule (x2 = θ²); works on floats and arrays alike."""
    acc = coeffs[-1]
    for c in coeffs[-2::-1]:
        acc = acc * x2 + c
    return acc


def _ratio(theta: np.ndarray, closed, coeffs: tuple[float, ...], below: float) -> np.ndarray:
    """Evaluate a θ-ratio: its closed form where θ ≥ ``below``, else its series."""
    small = theta < below
    safe = np.where(small, 1.0, theta)  # the closed form never sees θ ≈ 0
    return np.where(small, _series(coeffs, theta * theta), closed(safe))


def _sinc(t):
    return np.sin(t) / t


def _cosc(t):
    h = np.sin(0.5 * t) / t  # 1 − cos θ = 2 sin²(θ/2): no cancellation
    return 2.0 * h * h


def _sinc3(t):
    return (t - np.sin(t)) / (t * t * t)


def _ginv(t):
    h = 0.5 * t
    return (1.0 - h / np.tan(h)) / (t * t)


# Scalar twins of the ratios, for the per-call paths (plain floats, same formulas).
def _ratio_scalar(theta: float, closed, coeffs: tuple[float, ...], below: float) -> float:
    if theta < below:
        return _series(coeffs, theta * theta)
    return closed(theta)


def _ginv_scalar(t: float) -> float:
    h = 0.5 * t
    return (1.0 - h / math.tan(h)) / (t * t)


def _inv_sinc_scalar(t: float) -> float:
    return t / math.sin(t)


# --------------------------------------------------------------------------------------------
# hat / vee


def hat3(w) -> np.ndarray:
    """Return the skew-symmetric matrix [ω] of a 3-vector (MR eq. 3.30).

    Args:
        w: Vector(s) ω, shape (..., 3).

    Returns:
        [ω] with ``[ω] @ x == ω × x``, shape (..., 3, 3).

    Example:
        >>> hat3([1.0, 2.0, 3.0]).tolist()
        [[0.0, -3.0, 2.0], [3.0, 0.0, -1.0], [-2.0, 1.0, 0.0]]
    """
    w = _as_float_array(w, "w", (3,))
    W = np.zeros(w.shape[:-1] + (3, 3))
    W[..., 0, 1] = -w[..., 2]
    W[..., 0, 2] = w[..., 1]
    W[..., 1, 0] = w[..., 2]
    W[..., 1, 2] = -w[..., 0]
    W[..., 2, 0] = -w[..., 1]
    W[..., 2, 1] = w[..., 0]
    return W


def vee3(W) -> np.ndarray:
    """Return the 3-vector of a skew-symmetric matrix: (W[2,1], W[0,2], W[1,0]).

    The entries are read as they are, without checking or enforcing skew symmetry (take
    ``(W - W.T)/2`` first if W is only approximately skew).

    Args:
        W: Matrix (matrices), shape (..., 3, 3).

    Returns:
        ω, shape (..., 3).
    """
    W = _as_float_array(W, "W", (3, 3))
    return np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)


def hat6(V) -> np.ndarray:
    """Return the 4×4 matrix form [V] of a twist V = (ω, v) (MR eq. 3.71).

    Args:
        V: Twist(s) (ω, v), shape (..., 6).

    Returns:
        [[ [ω], v ], [0, 0]], shape (..., 4, 4).
    """
    V = _as_float_array(V, "V", (6,))
    X = np.zeros(V.shape[:-1] + (4, 4))
    X[..., :3, :3] = hat3(V[..., ANG])
    X[..., :3, 3] = V[..., LIN]
    return X


def vee6(X) -> np.ndarray:
    """Return the twist (ω, v) of a 4×4 matrix [V]; ω via :func:`vee3` (entries as they are).

    Args:
        X: se(3) matrix (matrices), shape (..., 4, 4).

    Returns:
        V = (ω, v), shape (..., 6).
    """
    X = _as_float_array(X, "X", (4, 4))
    return np.concatenate([vee3(X[..., :3, :3]), X[..., :3, 3]], axis=-1)


# --------------------------------------------------------------------------------------------
# exponentials


def exp_so3(w) -> np.ndarray:
    """Return the rotation matrix exp([ω]) of a rotation vector ω = ŵ·θ (Rodrigues, MR eq. 3.51).

    Args:
        w: Rotation vector(s) [rad], shape (..., 3); its norm is the angle.

    Returns:
        R = cos θ·I + (sin θ/θ)[ω] + ((1 − cos θ)/θ²) ωωᵀ, shape (..., 3, 3).

    Example:
        >>> np.round(exp_so3([0.0, 0.0, np.pi / 2]), 12).tolist()
        [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    w = _as_float_array(w, "w", (3,))
    theta = np.sqrt(np.einsum("...i,...i->...", w, w))
    A = _ratio(theta, _sinc, _SINC, SMALL_ANGLE)[..., None, None]
    B = _ratio(theta, _cosc, _COSC, SMALL_ANGLE)[..., None, None]
    R = B * (w[..., :, None] * w[..., None, :]) + A * hat3(w)
    R += np.cos(theta)[..., None, None] * np.eye(3)
    return R


def exp_se3(V) -> np.ndarray:
    """Return the pose exp([V]) of exponential coordinates V = S·θ = (ω, v) (MR eq. 3.88).

    Args:
        V: Twist(s) times angle/time, (ω [rad], v [m]), shape (..., 6).

    Returns:
        T = [[exp([ω]), G(ω) v], [0, 1]], shape (..., 4, 4), where
        G(ω) v = (sin θ/θ) v + ((1 − cos θ)/θ²) ω×v + ((θ − sin θ)/θ³)(ω·v) ω.

    Example (a pure translation when ω = 0):
        >>> exp_se3([0, 0, 0, 1.0, 2.0, 3.0])[:3, 3].tolist()
        [1.0, 2.0, 3.0]
    """
    V = _as_float_array(V, "V", (6,))
    w = V[..., ANG]
    v = V[..., LIN]
    theta = np.sqrt(np.einsum("...i,...i->...", w, w))
    A = _ratio(theta, _sinc, _SINC, SMALL_ANGLE)
    B = _ratio(theta, _cosc, _COSC, SMALL_ANGLE)
    C = _ratio(theta, _sinc3, _SINC3, TAYLOR_ANGLE)
    T = np.zeros(V.shape[:-1] + (4, 4))
    W = hat3(w)
    T[..., :3, :3] = B[..., None, None] * (w[..., :, None] * w[..., None, :]) + A[..., None, None] * W
    T[..., :3, :3] += np.cos(theta)[..., None, None] * np.eye(3)
    wdotv = np.einsum("...i,...i->...", w, v)
    T[..., :3, 3] = A[..., None] * v + B[..., None] * np.cross(w, v) + (C * wdotv)[..., None] * w
    T[..., 3, 3] = 1.0
    return T


# --------------------------------------------------------------------------------------------
# logarithms (component form, shared by log_so3, log_se3 and the estimators' pair log)


def _log_so3_components(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """Vectorised SO(3) log on flat component arrays; returns (w0, w1, w2, θ).

    The arithmetic is ordered exactly as in :func:`_log_so3_scalar` so that the streaming
    (per-sample) and batch estimators agree to the last bits.
    """
    c = ((r00 + r11) + r22 - 1.0) * 0.5  # cos θ = (tr R − 1)/2 (MR §3.2.3.3)
    a0 = (r21 - r12) * 0.5  # sin θ · ŵ
    a1 = (r02 - r20) * 0.5
    a2 = (r10 - r01) * 0.5
    s = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    theta = np.arctan2(s, c)  # well conditioned near 0 and π, unlike arccos
    k = _ratio(theta, _inv_sinc_safe, _INV_SINC, SMALL_ANGLE)  # θ / sin θ, valid for θ < LARGE_ANGLE
    w0 = k * a0
    w1 = k * a1
    w2 = k * a2
    big = theta > LARGE_ANGLE
    if np.any(big):
        idx = np.nonzero(big)[0]
        w0b, w1b, w2b = _axis_from_symmetric(
            r00[idx], r01[idx], r02[idx], r10[idx], r11[idx], r12[idx], r20[idx], r21[idx], r22[idx],
            c[idx], a0[idx], a1[idx], a2[idx], theta[idx],
        )  # fmt: skip
        w0[idx] = w0b
        w1[idx] = w1b
        w2[idx] = w2b
    return w0, w1, w2, theta


def _inv_sinc_safe(t):
    # Only used for θ ≤ LARGE_ANGLE; larger angles are overwritten, but must not warn.
    return t / np.sin(np.minimum(t, LARGE_ANGLE))


def _axis_from_symmetric(r00, r01, r02, r10, r11, r12, r20, r21, r22, c, a0, a1, a2, theta):
    """Rotation vector for θ > LARGE_ANGLE from (R + Rᵀ)/2 − cos θ·I = (1 − cos θ) ŵŵᵀ."""
    omc = 1.0 - c
    d0 = r00 - c  # (1 − c) ŵ_i²
    d1 = r11 - c
    d2 = r22 - c
    s01 = (r01 + r10) * 0.5  # (1 − c) ŵ_i ŵ_j
    s02 = (r02 + r20) * 0.5
    s12 = (r12 + r21) * 0.5
    col = np.argmax(np.stack([d0, d1, d2]), axis=0)
    # the column of ŵŵᵀ with the largest diagonal, divided by (1 − c)|ŵ_k|, is ±ŵ
    u0 = np.choose(col, [d0, s01, s02])
    u1 = np.choose(col, [s01, d1, s12])
    u2 = np.choose(col, [s02, s12, d2])
    dk = np.choose(col, [d0, d1, d2])
    scale = 1.0 / np.sqrt(np.maximum(omc * dk, 1e-300))
    sign = np.where(u0 * a0 + u1 * a1 + u2 * a2 < 0.0, -1.0, 1.0)  # align with sin θ·ŵ
    f = sign * scale * theta
    return f * u0, f * u1, f * u2


def _log_so3_scalar(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """Scalar (plain float) twin of :func:`_log_so3_components`; returns (w0, w1, w2, θ)."""
    c = ((r00 + r11) + r22 - 1.0) * 0.5
    a0 = (r21 - r12) * 0.5
    a1 = (r02 - r20) * 0.5
    a2 = (r10 - r01) * 0.5
    s = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    theta = math.atan2(s, c)
    if theta <= LARGE_ANGLE:
        k = _ratio_scalar(theta, _inv_sinc_scalar, _INV_SINC, SMALL_ANGLE)
        return k * a0, k * a1, k * a2, theta
    omc = 1.0 - c
    d0 = r00 - c
    d1 = r11 - c
    d2 = r22 - c
    s01 = (r01 + r10) * 0.5
    s02 = (r02 + r20) * 0.5
    s12 = (r12 + r21) * 0.5
    if d0 >= d1 and d0 >= d2:
        u0, u1, u2, dk = d0, s01, s02, d0
    elif d1 >= d2:
        u0, u1, u2, dk = s01, d1, s12, d1
    else:
        u0, u1, u2, dk = s02, s12, d2, d2
    scale = 1.0 / math.sqrt(max(omc * dk, 1e-300))
    sign = -1.0 if u0 * a0 + u1 * a1 + u2 * a2 < 0.0 else 1.0
    f = sign * scale * theta
    return f * u0, f * u1, f * u2, theta


def _log_se3_components(r00, r01, r02, r10, r11, r12, r20, r21, r22, p0, p1, p2):
    """Vectorised SE(3) log on flat component arrays; returns (w0, w1, w2, v0, v1, v2).

    v = G⁻¹(ω) p = p − ½ ω×p + D(θ) ω×(ω×p), D = (1 − (θ/2)cot(θ/2))/θ² (MR eq. 3.92).
    """
    w0, w1, w2, theta = _log_so3_components(r00, r01, r02, r10, r11, r12, r20, r21, r22)
    D = _ratio(theta, _ginv, _GINV, TAYLOR_ANGLE)
    x0 = w1 * p2 - w2 * p1  # ω × p
    x1 = w2 * p0 - w0 * p2
    x2 = w0 * p1 - w1 * p0
    y0 = w1 * x2 - w2 * x1  # ω × (ω × p)
    y1 = w2 * x0 - w0 * x2
    y2 = w0 * x1 - w1 * x0
    v0 = p0 - 0.5 * x0 + D * y0
    v1 = p1 - 0.5 * x1 + D * y1
    v2 = p2 - 0.5 * x2 + D * y2
    return w0, w1, w2, v0, v1, v2


def _log_se3_scalar(r00, r01, r02, r10, r11, r12, r20, r21, r22, p0, p1, p2):
    """Scalar twin of :func:`_log_se3_components` (same operation order)."""
    w0, w1, w2, theta = _log_so3_scalar(r00, r01, r02, r10, r11, r12, r20, r21, r22)
    D = _ratio_scalar(theta, _ginv_scalar, _GINV, TAYLOR_ANGLE)
    x0 = w1 * p2 - w2 * p1
    x1 = w2 * p0 - w0 * p2
    x2 = w0 * p1 - w1 * p0
    y0 = w1 * x2 - w2 * x1
    y1 = w2 * x0 - w0 * x2
    y2 = w0 * x1 - w1 * x0
    return (
        w0, w1, w2,
        p0 - 0.5 * x0 + D * y0,
        p1 - 0.5 * x1 + D * y1,
        p2 - 0.5 * x2 + D * y2,
    )  # fmt: skip


def _rotation_components(R: np.ndarray) -> list[np.ndarray]:
    """Flat contiguous arrays r00 … r22 of a (N, 3, 3) (or (N, 4, 4)) stack."""
    return [np.ascontiguousarray(R[:, i, j]) for i in range(3) for j in range(3)]


def log_so3(R) -> np.ndarray:
    """Return the rotation vector ω = ŵ·θ, θ ∈ [0, π], with exp([ω]) = R (MR §3.2.3.3).

    Robust near θ = 0 (series, no NaN) and near θ = π (axis from the symmetric part). At exactly
    θ = π, ±ŵπ are both valid; the sign is chosen consistently with R's antisymmetric part.

    Args:
        R: Rotation matrix (matrices), shape (..., 3, 3).

    Returns:
        ω [rad], shape (..., 3).

    Example:
        >>> np.round(log_so3(exp_so3([0.1, -0.2, 0.3])), 12).tolist()
        [0.1, -0.2, 0.3]
    """
    R = _as_float_array(R, "R", (3, 3))
    batch = R.shape[:-2]
    w0, w1, w2, _ = _log_so3_components(*_rotation_components(R.reshape(-1, 3, 3)))
    return np.stack([w0, w1, w2], axis=-1).reshape(batch + (3,))


def log_se3(T) -> np.ndarray:
    """Return the exponential coordinates V = (ω, v) with exp([V]) = T (MR eq. 3.92).

    Args:
        T: Pose(s), shape (..., 4, 4); the bottom row is not read.

    Returns:
        (ω [rad], v [m]), shape (..., 6); θ = |ω| ∈ [0, π].

    Example (a quarter turn about the z axis through (1, 0, 0)):
        >>> T = np.array([[0, -1, 0, 1], [1, 0, 0, -1], [0, 0, 1, 0], [0, 0, 0, 1.0]])
        >>> np.round(log_se3(T), 6).tolist()
        [0.0, 0.0, 1.570796, 0.0, -1.570796, 0.0]
    """
    T = _as_float_array(T, "T", (4, 4))
    batch = T.shape[:-2]
    flat = T.reshape(-1, 4, 4)
    comps = _rotation_components(flat) + [np.ascontiguousarray(flat[:, i, 3]) for i in range(3)]
    out = _log_se3_components(*comps)
    return np.stack(out, axis=-1).reshape(batch + (6,))


# --------------------------------------------------------------------------------------------
# adjoint, inverse


def adjoint(T) -> np.ndarray:
    """Return the 6×6 adjoint Ad_T for (ω, v) twists: [[R, 0], [[p]R, R]] (MR eq. 3.83).

    ``V_a = adjoint(T_a_b) @ V_b`` changes a twist's coordinate frame from b to a.

    Args:
        T: Pose(s) T_a_b, shape (..., 4, 4).

    Returns:
        Ad_{T_a_b}, shape (..., 6, 6).
    """
    T = _as_float_array(T, "T", (4, 4))
    R = T[..., :3, :3]
    Ad = np.zeros(T.shape[:-2] + (6, 6))
    Ad[..., ANG, ANG] = R
    Ad[..., LIN, LIN] = R
    Ad[..., LIN, ANG] = hat3(T[..., :3, 3]) @ R
    return Ad


def inverse_se3(T) -> np.ndarray:
    """Return the rigid inverse [[Rᵀ, −Rᵀp], [0, 1]] (MR eq. 3.64); no general matrix inverse.

    Args:
        T: Pose(s) T_a_b, shape (..., 4, 4).

    Returns:
        T_b_a, shape (..., 4, 4).
    """
    T = _as_float_array(T, "T", (4, 4))
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros(T.shape)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


# --------------------------------------------------------------------------------------------
# quaternions (x, y, z, w)


def rotation_from_quaternion_xyzw(q) -> np.ndarray:
    """Return the rotation matrix of a quaternion given as (x, y, z, w), scalar LAST (ROS order).

    The quaternion is normalised first. Feeding a scalar-first (w, x, y, z) array here gives a
    different, wrong rotation — the classic bug this function's name guards against.

    Args:
        q: Quaternion(s) (x, y, z, w), shape (..., 4), any non-zero norm.

    Returns:
        R, shape (..., 3, 3).

    Raises:
        ValueError: bad shape, non-finite entries, or norm below :data:`MIN_QUATERNION_NORM`.

    Example (90° about z: x = y = 0, z = w = √½):
        >>> (np.round(rotation_from_quaternion_xyzw([0, 0, 0.7071068, 0.7071068]), 6) + 0.0).tolist()
        [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    q = _as_float_array(q, "q", (4,))
    if not np.all(np.isfinite(q)):
        raise ValueError("quaternion q (x, y, z, w) has non-finite entries")
    n = np.sqrt(np.einsum("...i,...i->...", q, q))
    if np.any(n < MIN_QUATERNION_NORM):
        raise ValueError(
            f"quaternion q (x, y, z, w) has norm < {MIN_QUATERNION_NORM:g} (an all-zero message?)"
        )
    q = q / n[..., None]
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[..., 0, 1] = 2.0 * (x * y - z * w)
    R[..., 0, 2] = 2.0 * (x * z + y * w)
    R[..., 1, 0] = 2.0 * (x * y + z * w)
    R[..., 1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[..., 1, 2] = 2.0 * (y * z - x * w)
    R[..., 2, 0] = 2.0 * (x * z - y * w)
    R[..., 2, 1] = 2.0 * (y * z + x * w)
    R[..., 2, 2] = 1.0 - 2.0 * (x * x + y * y)
    return R


def quaternion_xyzw_from_rotation(R) -> np.ndarray:
    """Return the unit quaternion (x, y, z, w), w ≥ 0, of a rotation matrix (Shepperd's method).

    Uses the largest of 4w², 4x², 4y², 4z² as the pivot, so no division by a small number.

    Args:
        R: Rotation matrix (matrices), shape (..., 3, 3).

    Returns:
        (x, y, z, w), unit norm, w ≥ 0, shape (..., 4).
    """
    R = _as_float_array(R, "R", (3, 3))
    r00, r11, r22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    d21 = R[..., 2, 1] - R[..., 1, 2]
    d02 = R[..., 0, 2] - R[..., 2, 0]
    d10 = R[..., 1, 0] - R[..., 0, 1]
    s01 = R[..., 0, 1] + R[..., 1, 0]
    s02 = R[..., 0, 2] + R[..., 2, 0]
    s12 = R[..., 1, 2] + R[..., 2, 1]
    # 4·(w², x², y², z²); the biggest becomes the pivot
    k = np.stack(
        [1.0 + r00 + r11 + r22, 1.0 + r00 - r11 - r22, 1.0 - r00 + r11 - r22, 1.0 - r00 - r11 + r22],
        axis=-1,
    )
    pivot = np.argmax(k, axis=-1)
    # each row: 4·m·(x, y, z, w) with m the pivot component
    cand = np.stack(
        [
            np.stack([d21, d02, d10, k[..., 0]], axis=-1),
            np.stack([k[..., 1], s01, s02, d21], axis=-1),
            np.stack([s01, k[..., 2], s12, d02], axis=-1),
            np.stack([s02, s12, k[..., 3], d10], axis=-1),
        ],
        axis=-2,
    )
    q = np.take_along_axis(cand, pivot[..., None, None], axis=-2)[..., 0, :]
    q = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    return np.where(q[..., 3:4] < 0.0, -q, q)


def pose_from_translation_quaternion_xyzw(p, q) -> np.ndarray:
    """Return the 4×4 pose of a translation and an (x, y, z, w) quaternion (a ROS Transform).

    Args:
        p: Translation(s) [m], shape (..., 3).
        q: Quaternion(s) (x, y, z, w), shape (..., 4); normalised here.

    Returns:
        T, shape broadcast(p, q batch) + (4, 4).

    Raises:
        ValueError: bad shapes, non-finite or zero quaternion.
    """
    p = _as_float_array(p, "p", (3,))
    R = rotation_from_quaternion_xyzw(q)
    batch = np.broadcast_shapes(p.shape[:-1], R.shape[:-2])
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T
