"""Quaternion and rotation-matrix arithmetic on plain float tuples, in tf2's conventions.

Quaternions are ``(x, y, z, w)`` (scalar last, as in ``geometry_msgs/Quaternion``), products are
Hamilton products, and ``rotate(q, v)`` is the sandwich ``q v q*``. Two details decide tf2's exact
numbers and are kept here:

- tf2 stores a rotation as a 3x3 matrix built from the quaternion scaled by ``2 / |q|^2`` and reads
  it back with Shepperd's method, so what it keeps (and returns) is the unit quaternion of that
  matrix, whose sign is chosen by the matrix (``w >= 0`` whenever the trace is positive):
  ``canonical()``;
- its slerp takes the short way round (flips the second quaternion when the dot product is negative)
  and does not renormalise: ``slerp()``.
"""

from __future__ import annotations

import math

Quat = tuple[float, float, float, float]
Vec = tuple[float, float, float]
Mat = tuple[Vec, Vec, Vec]

IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)
ZERO: Vec = (0.0, 0.0, 0.0)
_NAN3: Mat = ((math.nan,) * 3,) * 3


def multiply(a: Quat, b: Quat) -> Quat:
    """Hamilton product ``a b`` of two (x, y, z, w) quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by + ay * bw + az * bx - ax * bz,
        aw * bz + az * bw + ax * by - ay * bx,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def inverse(q: Quat) -> Quat:
    """The conjugate, which is tf2's inverse (it assumes a unit quaternion)."""
    return (-q[0], -q[1], -q[2], q[3])


def rotate(q: Quat, v: Vec) -> Vec:
    """``q v q*``: the vector ``v`` rotated by the unit quaternion ``q``."""
    x, y, z, w = q
    vx, vy, vz = v
    # q * (v, 0)
    px = w * vx + y * vz - z * vy
    py = w * vy + z * vx - x * vz
    pz = w * vz + x * vy - y * vx
    pw = -x * vx - y * vy - z * vz
    # (q * v) * q^-1 with q^-1 = (-x, -y, -z, w)
    return (
        pw * -x + px * w + py * -z - pz * -y,
        pw * -y + py * w + pz * -x - px * -z,
        pw * -z + pz * w + px * -y - py * -x,
    )


def matrix(q: Quat) -> Mat:
    """The rotation matrix of ``q`` (rows), with ``q`` scaled to unit length on the way."""
    x, y, z, w = q
    d = x * x + y * y + z * z + w * w
    if d == 0.0 or not math.isfinite(d):
        return _NAN3
    s = 2.0 / d
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    return (
        (1.0 - (yy + zz), xy - wz, xz + wy),
        (xy + wz, 1.0 - (xx + zz), yz - wx),
        (xz - wy, yz + wx, 1.0 - (xx + yy)),
    )


def quaternion(m: Mat) -> Quat:
    """The unit quaternion of a rotation matrix, by Shepperd's method (largest pivot first)."""
    trace = m[0][0] + m[1][1] + m[2][2]
    if trace > 0.0:
        s = math.sqrt(trace + 1.0)
        w = 0.5 * s
        s = 0.5 / s
        return ((m[2][1] - m[1][2]) * s, (m[0][2] - m[2][0]) * s, (m[1][0] - m[0][1]) * s, w)
    if not trace <= 0.0:  # NaN
        return (math.nan,) * 4
    if m[0][0] < m[1][1]:
        i = 2 if m[1][1] < m[2][2] else 1
    else:
        i = 2 if m[0][0] < m[2][2] else 0
    j = (i + 1) % 3
    k = (i + 2) % 3
    out = [0.0, 0.0, 0.0, 0.0]
    s = math.sqrt(m[i][i] - m[j][j] - m[k][k] + 1.0)
    out[i] = 0.5 * s
    s = 0.5 / s if s != 0.0 else math.inf
    out[3] = (m[k][j] - m[j][k]) * s
    out[j] = (m[j][i] + m[i][j]) * s
    out[k] = (m[k][i] + m[i][k]) * s
    return (out[0], out[1], out[2], out[3])


def canonical(q: Quat) -> Quat:
    """What tf2 keeps of a quaternion: the unit quaternion of its rotation matrix."""
    return quaternion(matrix(q))


def matmul(a: Mat, b: Mat) -> Mat:
    """The product of two 3x3 matrices."""
    return tuple(
        tuple(a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c] for c in range(3)) for r in range(3)
    )  # type: ignore[return-value]


def matvec(a: Mat, v: Vec) -> Vec:
    """A 3x3 matrix times a vector."""
    return (
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    )


def _acos(x: float) -> float:
    return math.acos(min(1.0, max(-1.0, x)))


def slerp(a: Quat, b: Quat, t: float) -> Quat:
    """Spherical interpolation from ``a`` (t = 0) to ``b`` (t = 1) the short way round."""
    dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    norms = math.sqrt((a[0] ** 2 + a[1] ** 2 + a[2] ** 2 + a[3] ** 2) * (b[0] ** 2 + b[1] ** 2 + b[2] ** 2 + b[3] ** 2))
    theta = _acos(abs(dot) / norms)
    if theta == 0.0:
        return a
    d = 1.0 / math.sin(theta)
    s0 = math.sin((1.0 - t) * theta)
    s1 = math.sin(t * theta)
    if dot < 0.0:
        s1 = -s1
    return (
        (a[0] * s0 + b[0] * s1) * d,
        (a[1] * s0 + b[1] * s1) * d,
        (a[2] * s0 + b[2] * s1) * d,
        (a[3] * s0 + b[3] * s1) * d,
    )


def lerp(a: Vec, b: Vec, t: float) -> Vec:
    """Linear interpolation from ``a`` (t = 0) to ``b`` (t = 1)."""
    s = 1.0 - t
    return (s * a[0] + t * b[0], s * a[1] + t * b[1], s * a[2] + t * b[2])


def axis_angle(q: Quat) -> tuple[Vec, float]:
    """(unit axis, angle in [0, 2 pi]) of a unit quaternion; axis (1, 0, 0) for the identity."""
    x, y, z, w = q
    angle = 2.0 * _acos(w)
    s2 = 1.0 - w * w
    if s2 < 10.0 * 2.220446049250313e-16:
        return (1.0, 0.0, 0.0), angle
    s = 1.0 / math.sqrt(s2)
    return (x * s, y * s, z * s), angle


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def transpose(m: Mat) -> Mat:
    return ((m[0][0], m[1][0], m[2][0]), (m[0][1], m[1][1], m[2][1]), (m[0][2], m[1][2], m[2][2]))
