"""Closed-form FK and space Jacobian of a waist + planar 3R arm (the PX100 family).

The PX100's screw axes (MR §4.1.1, product of exponentials) have a special structure: joint 1
(waist) is the base z axis through the base origin, and joints 2–4 (shoulder, elbow, wrist_angle)
are parallel to the base y axis before the waist turns. Then everything after the waist moves in
one vertical plane, and (with the home rotation M = I)

    T_base_ee(q) = Rz(q1) · [[Ry(φ4), (r, 0, z)], [0, 1]],      φ_i = q2 + … + q_i,

where (r, z) is the end effector in the arm plane. In that plane, with home axis points
P2 (shoulder), P3 (elbow), P4 (wrist) and P_ee, and Rot(φ)(x, z) = (x cos φ + z sin φ,
−x sin φ + z cos φ) (a rotation by φ about +y):

    P3(q) = P2 + Rot(φ2)(P3⁰ − P2),  P4(q) = P3(q) + Rot(φ3)(P4⁰ − P3⁰),  P_ee(q) = P4(q) + Rot(φ4)(P_ee⁰ − P4⁰).

The spatial Jacobian's columns are the current screw axes (MR eq. 5.11): column 1 is (0, 0, 1, 0,
0, 0); column i ≥ 2 is ω = (−sin q1, cos q1, 0), v = −ω × p_i with p_i = (P_i,x cos q1,
P_i,x sin q1, P_i,z), i.e. v = (−P_i,z cos q1, −P_i,z sin q1, P_i,x).

The geometry is read from a model's S and M (:func:`planar_geometry_from_screws`), never typed
in, and a test proves these formulas equal the general PoE path and Pinocchio.

Frames: base = ``px100/base_link``, ee = ``px100/ee_gripper_link`` for the shipped model.
Units: q [rad], lengths [m].

This module only computes; :mod:`.kinematics` (``fk_space``, ``jacobian_space``,
``fk_and_jacobian_space``) calls it for every model whose ``planar_geometry`` is set, so the
public entry points are the model-based ones there. It imports nothing from the rest of the
package (:mod:`.model` imports it).

Example:
    >>> g = PlanarArmGeometry((0.0, 0.0931), (0.035, 0.1931), (0.135, 0.1931), (0.248575, 0.1931))
    >>> T, J = _fk_jac_single(g, 0.0, 0.0, 0.0, 0.0)
    >>> T[:3, 3].round(6).tolist(), (J[:, 1].round(4) + 0.0).tolist()
    ([0.248575, 0.0, 0.1931], [0.0, 1.0, 0.0, -0.0931, 0.0, 0.0])
    >>> round(g.elbow_singular_angle, 4)
    -1.2341
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from math import cos, sin

import numpy as np

__all__ = [
    "GEOMETRY_TOL",
    "PlanarArmGeometry",
    "planar_geometry_from_screws",
]

GEOMETRY_TOL = 1e-12
"""Tolerance [rad or m] on S and M entries when deciding that a model is a waist + planar 3R arm."""

# Bulk writers: packing 16/24 Python floats into a fresh array is ~3× faster than np.array(list).
_PACK16 = struct.Struct("16d").pack_into
_PACK24 = struct.Struct("24d").pack_into
_empty = np.empty


@dataclass(frozen=True)
class PlanarArmGeometry:
    """Home-configuration points of a waist + planar 3R arm, in the arm plane (x, z) [m].

    Attributes:
        shoulder: (x, z) of joint 2's axis.
        elbow: (x, z) of joint 3's axis.
        wrist: (x, z) of joint 4's axis.
        ee: (x, z) of the end-effector origin (M's translation).
    """

    shoulder: tuple[float, float]
    elbow: tuple[float, float]
    wrist: tuple[float, float]
    ee: tuple[float, float]
    # (P2x, P2z, d2x, d2z, d3x, d3z, d4x, d4z): shoulder point and link vectors, for the hot paths
    links: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        (ax, az), (bx, bz), (cx, cz), (ex, ez) = self.shoulder, self.elbow, self.wrist, self.ee
        object.__setattr__(self, "links", (ax, az, bx - ax, bz - az, cx - bx, cz - bz, ex - cx, ez - cz))

    @property
    def elbow_singular_angle(self) -> float:
        """Elbow angle q3 [rad] at which shoulder, elbow and wrist axes are collinear (straight arm).

        With d2 = elbow − shoulder and d3 = wrist − elbow at home, the three y-axes lie in one
        plane of the arm when Rot(q3) d3 ∥ d2, i.e. q3 = atan2(d3z, d3x) − atan2(d2z, d2x)
        (mod π). For the PX100, d2 = (0.035, 0.1), d3 = (0.1, 0): q3 = −atan2(0.1, 0.035)
        ≈ −1.2341 rad (the folded branch, +1.9075 rad, is outside the elbow's limits).
        """
        d2x, d2z = self.elbow[0] - self.shoulder[0], self.elbow[1] - self.shoulder[1]
        d3x, d3z = self.wrist[0] - self.elbow[0], self.wrist[1] - self.elbow[1]
        a = math.atan2(d3z, d3x) - math.atan2(d2z, d2x)
        return math.atan2(math.sin(a), math.cos(a))


def planar_geometry_from_screws(S, M, tol: float = GEOMETRY_TOL) -> PlanarArmGeometry | None:
    """Return the planar geometry if (S, M) is a waist + planar 3R arm, else None.

    Requires 4 joints with S1 = (0, 0, 1, 0, 0, 0), S2..S4 with ω = (0, 1, 0) and v_y = 0, M's
    rotation = I and M's y translation = 0, each to ``tol``.

    Args:
        S: Space-frame screw axes (ω, v), shape (6, n).
        M: Home pose T_base_ee, shape (4, 4).
        tol: Absolute tolerance on each entry.
    """
    S = np.asarray(S, dtype=np.float64)
    M = np.asarray(M, dtype=np.float64)
    if S.shape != (6, 4) or M.shape != (4, 4):
        return None
    if np.max(np.abs(S[:, 0] - [0, 0, 1, 0, 0, 0])) > tol:
        return None
    for i in range(1, 4):
        if np.max(np.abs(S[:3, i] - [0, 1, 0])) > tol or abs(S[4, i]) > tol:
            return None
    if np.max(np.abs(M[:3, :3] - np.eye(3))) > tol or abs(M[1, 3]) > tol:
        return None
    # v = −ω × p with ω = ŷ and p = (x, 0, z) gives v = (−z, 0, x)
    pts = [(float(S[5, i]), float(-S[3, i])) for i in range(1, 4)]
    return PlanarArmGeometry(pts[0], pts[1], pts[2], (float(M[0, 3]), float(M[2, 3])))


# --------------------------------------------------------------------------------------------
# single configuration: plain floats (numpy call overhead would dominate)


# The three functions below repeat the same few lines on purpose: a helper call costs ~0.1 µs,
# a noticeable share of a ~1.3 µs Jacobian.
def _fk_single(g: PlanarArmGeometry, q1: float, q2: float, q3: float, q4: float) -> np.ndarray:
    P2x, P2z, d2x, d2z, d3x, d3z, d4x, d4z = g.links
    p3 = q2 + q3
    p4 = p3 + q4
    c2, s2, c3, s3, c4, s4 = cos(q2), sin(q2), cos(p3), sin(p3), cos(p4), sin(p4)
    Pex = P2x + d2x * c2 + d2z * s2 + d3x * c3 + d3z * s3 + d4x * c4 + d4z * s4
    Pez = P2z - d2x * s2 + d2z * c2 - d3x * s3 + d3z * c3 - d4x * s4 + d4z * c4
    c1, s1 = cos(q1), sin(q1)
    T = _empty((4, 4))
    _PACK16(
        T, 0,
        c1 * c4, -s1, c1 * s4, c1 * Pex,
        s1 * c4, c1, s1 * s4, s1 * Pex,
        -s4, 0.0, c4, Pez,
        0.0, 0.0, 0.0, 1.0,
    )  # fmt: skip
    return T


def _jac_single(g: PlanarArmGeometry, q1: float, q2: float, q3: float, q4: float) -> np.ndarray:
    P2x, P2z, d2x, d2z, d3x, d3z, _, _ = g.links
    p3 = q2 + q3
    c2, s2, c3, s3 = cos(q2), sin(q2), cos(p3), sin(p3)
    P3x = P2x + d2x * c2 + d2z * s2
    P3z = P2z - d2x * s2 + d2z * c2
    P4x = P3x + d3x * c3 + d3z * s3
    P4z = P3z - d3x * s3 + d3z * c3
    c1, s1 = cos(q1), sin(q1)
    m1 = -s1
    J = _empty((6, 4))
    _PACK24(
        J, 0,
        0.0, m1, m1, m1,
        0.0, c1, c1, c1,
        1.0, 0.0, 0.0, 0.0,
        0.0, -P2z * c1, -P3z * c1, -P4z * c1,
        0.0, -P2z * s1, -P3z * s1, -P4z * s1,
        0.0, P2x, P3x, P4x,
    )  # fmt: skip
    return J


def _fk_jac_single(g: PlanarArmGeometry, q1: float, q2: float, q3: float, q4: float):
    P2x, P2z, d2x, d2z, d3x, d3z, d4x, d4z = g.links
    p3 = q2 + q3
    p4 = p3 + q4
    c2, s2, c3, s3, c4, s4 = cos(q2), sin(q2), cos(p3), sin(p3), cos(p4), sin(p4)
    P3x = P2x + d2x * c2 + d2z * s2
    P3z = P2z - d2x * s2 + d2z * c2
    P4x = P3x + d3x * c3 + d3z * s3
    P4z = P3z - d3x * s3 + d3z * c3
    Pex = P4x + d4x * c4 + d4z * s4
    Pez = P4z - d4x * s4 + d4z * c4
    c1, s1 = cos(q1), sin(q1)
    m1 = -s1
    T = _empty((4, 4))
    _PACK16(
        T, 0,
        c1 * c4, m1, c1 * s4, c1 * Pex,
        s1 * c4, c1, s1 * s4, s1 * Pex,
        -s4, 0.0, c4, Pez,
        0.0, 0.0, 0.0, 1.0,
    )  # fmt: skip
    J = _empty((6, 4))
    _PACK24(
        J, 0,
        0.0, m1, m1, m1,
        0.0, c1, c1, c1,
        1.0, 0.0, 0.0, 0.0,
        0.0, -P2z * c1, -P3z * c1, -P4z * c1,
        0.0, -P2z * s1, -P3z * s1, -P4z * s1,
        0.0, P2x, P3x, P4x,
    )  # fmt: skip
    return T, J


def _q_floats(q, name: str = "q"):
    """Return 4 floats from a (4,) array-like, or None if q is a batch (..., 4)."""
    if type(q) is np.ndarray:
        if q.shape == (4,):
            return q.tolist()
        if q.ndim >= 2 and q.shape[-1] == 4:
            return None
        raise ValueError(f"{name} must have shape (4,) or (..., 4), got {q.shape}")
    if type(q) in (list, tuple) and len(q) == 4 and not isinstance(q[0], (list, tuple, np.ndarray)):
        return [float(x) for x in q]
    return _q_floats(np.asarray(q, dtype=np.float64), name)


# --------------------------------------------------------------------------------------------
# batches: vectorised numpy, processed in cache-sized chunks

_CHUNK = 8192  # configurations per chunk: the chunk's arrays (~3 MB) stay in L2/L3 cache


def _fk_jac_batch(g: PlanarArmGeometry, q: np.ndarray, want_T: bool, want_J: bool):
    batch = q.shape[:-1]
    qf = q.reshape(-1, 4)
    N = qf.shape[0]
    T = np.zeros((N, 4, 4)) if want_T else None
    J = np.zeros((N, 6, 4)) if want_J else None
    (ax, az), (bx, bz), (cx, cz), (ex, ez) = g.shoulder, g.elbow, g.wrist, g.ee
    for lo in range(0, N, _CHUNK):
        hi = min(lo + _CHUNK, N)
        qc = qf[lo:hi]
        q1 = qc[:, 0]
        p2 = qc[:, 1]
        p3 = p2 + qc[:, 2]
        p4 = p3 + qc[:, 3]
        c1, s1 = np.cos(q1), np.sin(q1)
        c2, s2 = np.cos(p2), np.sin(p2)
        c3, s3 = np.cos(p3), np.sin(p3)
        dx, dz = bx - ax, bz - az
        P3x = ax + dx * c2 + dz * s2
        P3z = az - dx * s2 + dz * c2
        dx, dz = cx - bx, cz - bz
        P4x = P3x + dx * c3 + dz * s3
        P4z = P3z - dx * s3 + dz * c3
        if want_T:
            c4, s4 = np.cos(p4), np.sin(p4)
            dx, dz = ex - cx, ez - cz
            Pex = P4x + dx * c4 + dz * s4
            Pez = P4z - dx * s4 + dz * c4
            Tc = T[lo:hi]
            Tc[:, 0, 0] = c1 * c4
            Tc[:, 0, 1] = -s1
            Tc[:, 0, 2] = c1 * s4
            Tc[:, 0, 3] = c1 * Pex
            Tc[:, 1, 0] = s1 * c4
            Tc[:, 1, 1] = c1
            Tc[:, 1, 2] = s1 * s4
            Tc[:, 1, 3] = s1 * Pex
            Tc[:, 2, 0] = -s4
            Tc[:, 2, 2] = c4
            Tc[:, 2, 3] = Pez
            Tc[:, 3, 3] = 1.0
        if want_J:
            Jc = J[lo:hi]
            ms1 = -s1
            Jc[:, 0, 1] = ms1
            Jc[:, 0, 2] = ms1
            Jc[:, 0, 3] = ms1
            Jc[:, 1, 1] = c1
            Jc[:, 1, 2] = c1
            Jc[:, 1, 3] = c1
            Jc[:, 2, 0] = 1.0
            Jc[:, 3, 1] = -az * c1
            Jc[:, 3, 2] = -P3z * c1
            Jc[:, 3, 3] = -P4z * c1
            Jc[:, 4, 1] = az * ms1
            Jc[:, 4, 2] = P3z * ms1
            Jc[:, 4, 3] = P4z * ms1
            Jc[:, 5, 1] = ax
            Jc[:, 5, 2] = P3x
            Jc[:, 5, 3] = P4x
    if T is not None:
        T = T.reshape(batch + (4, 4))
    if J is not None:
        J = J.reshape(batch + (6, 4))
    return T, J
