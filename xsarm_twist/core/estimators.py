"""Twist estimators: the end-effector twist V_world from a stream of stamped poses T_world_ee(t_k).

Four named estimators (``ESTIMATORS``); each maps consecutive samples to a spatial twist
(ω [rad/s], v [m/s]) in world coordinates (v is the velocity of the body point at the world
origin, as in MR eq. 3.70 — not the ee point velocity):

==================  ==================================================  ==============  ========
name                formula                                             stamped at      order
==================  ==================================================  ==============  ========
``log_midpoint``    log(T_k T_{k−1}⁻¹) / dt                             (t_{k−1}+t_k)/2  2
``midpoint_inverse`` (T_k − T_{k−1})/dt · ((T_k + T_{k−1})/2)⁻¹          (t_{k−1}+t_k)/2  2
``central``         (T_{k+1} − T_{k−1})/(t_{k+1} − t_{k−1}) · T_k⁻¹     t_k             2
``classroom``       (T_k − T_{k−1})/dt · T_k⁻¹  (the course handout's)  t_k             1
==================  ==================================================  ==============  ========

``log_midpoint`` is the reference: T_k T_{k−1}⁻¹ = exp([V]dt) exactly for a constant twist, and
for a varying one the Magnus expansion gives log(T_k T_{k−1}⁻¹)/dt = V(t_mid) + dt²(V̈/24 −
[V, V̇]/12) + O(dt⁴), i.e. second order when stamped at the midpoint. The matrix estimators produce
a 4×4 ``X ≈ [V]`` whose rotation block is only approximately skew-symmetric:
``midpoint_inverse`` and ``central`` take ω from its skew part (X − Xᵀ)/2; ``classroom`` reads
ω from the entries X[2,1], X[0,2], X[1,0] and v from column 3, exactly as a student following the
handout would, so its rotation block's symmetric part (−dt/2·[ω]², first order) leaks into ω.
The classroom formula stamped at t_k is first order: error ≈ (dt/2)(V̇ + …).

Rules for the stream (the pitfalls of the course project):

* dt always comes from the stamps, never from a nominal period.
* The first sample yields nothing (no difference against an all-zero "previous" pose).
* A sample whose stamp is not later than the last accepted one is skipped and reported, never
  divided by. Poses are validated (finite, rigid): invalid input raises ``ValueError``.

Stamps are float seconds. Subtract a reference epoch before converting ROS stamps: float64 holds
an absolute Unix time (~1.7e9 s) only to ~0.24 µs, which at 100 Hz is a ~2e-5 relative dt error.

The batch function :func:`estimate_twists` and the streaming :class:`TwistEstimator` give the
same results sample by sample (``log_midpoint`` uses a plain-float path per sample with the same
operation order as the vectorised one; a test pins the agreement to 1e-15 relative).

Example:
    >>> import numpy as np
    >>> from xsarm_twist.core.lie import exp_se3
    >>> V = np.array([0.0, 0.0, 1.0, 0.1, 0.0, 0.0])        # constant spatial twist
    >>> t = np.array([0.0, 0.01, 0.02])
    >>> T = exp_se3(t[:, None] * V)                          # T(t) = exp([V] t)
    >>> res = estimate_twists(t, T)
    >>> res.stamps.tolist(), np.allclose(res.V_world, V, atol=1e-12)
    ([0.005, 0.015], True)
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .lie import _log_se3_components, _log_se3_scalar

__all__ = [
    "ESTIMATORS",
    "RIGID_TOL",
    "Estimate",
    "EstimateResult",
    "TwistEstimator",
    "estimate_twists",
    "log_pairs",
    "validate_pose",
]

ESTIMATORS = ("log_midpoint", "midpoint_inverse", "central", "classroom")
RIGID_TOL = 1e-6
"""Largest accepted |RᵀR − I| entry and bottom-row deviation of a pose (float32 data passes)."""

_CHUNK = 4096  # poses per chunk in the vectorised loops: a chunk (0.5 MB) stays in L2 while read


@dataclass(frozen=True)
class Estimate:
    """One twist estimate from the stream.

    Attributes:
        stamp: Time the estimate refers to [s] (the interval midpoint, or t_k).
        V_world: Spatial twist (ω [rad/s], v [m/s]) in world coordinates, shape (6,).
    """

    stamp: float
    V_world: np.ndarray


@dataclass(frozen=True)
class EstimateResult:
    """Twist estimates over a recorded pose stream.

    Attributes:
        stamps: Estimate times [s], shape (M,).
        V_world: Spatial twists (ω [rad/s], v [m/s]), shape (M, 6).
        skipped: Indices of input samples dropped for a non-increasing stamp, shape (K,).
    """

    stamps: np.ndarray
    V_world: np.ndarray
    skipped: np.ndarray


def _check_method(method: str) -> str:
    if method not in ESTIMATORS:
        raise ValueError(f"unknown estimator {method!r}; choose one of {ESTIMATORS}")
    return method


# --------------------------------------------------------------------------------------------
# validation


def validate_pose(T, name: str = "T", tol: float = RIGID_TOL) -> np.ndarray:
    """Check that T is a finite rigid transform (or a stack of them) and return it as float64.

    Args:
        T: Pose(s), shape (4, 4) or (..., 4, 4).
        name: Argument name for error messages.
        tol: Largest accepted deviation of RᵀR from I and of the bottom row from (0, 0, 0, 1).

    Returns:
        T as a float64 array.

    Raises:
        ValueError: wrong shape, non-finite entries, non-orthonormal rotation, det(R) < 0, or a
            bottom row other than (0, 0, 0, 1). The message names the first offending index.
    """
    T = np.asarray(T, dtype=np.float64)
    if T.ndim < 2 or T.shape[-2:] != (4, 4):
        raise ValueError(f"{name} must have shape (4, 4) or (..., 4, 4), got {T.shape}")
    flat = T.reshape(-1, 4, 4)

    def where(i: int) -> str:
        if T.ndim == 2:
            return name
        return f"{name}[{', '.join(str(int(k)) for k in np.unravel_index(i, T.shape[:-2]))}]"

    finite = np.isfinite(flat).all(axis=(1, 2))
    if not finite.all():
        i = int(np.argmin(finite))
        raise ValueError(f"{where(i)} has non-finite entries")
    ortho, bottom, det = _rigidity(flat)
    bad = (ortho > tol) | (bottom > tol) | (det < 0.0)
    if bad.any():
        i = int(np.argmax(bad))
        if det[i] < 0.0:
            why = f"det(R) = {det[i]:.3g} < 0 (a reflection)"
        elif ortho[i] > tol:
            why = f"max |RᵀR − I| = {ortho[i]:.3g} > {tol:g}"
        else:
            why = f"bottom row {flat[i, 3].tolist()} is not (0, 0, 0, 1)"
        raise ValueError(f"{where(i)} is not a rigid transform: {why}")
    return T


def _rigidity(flat: np.ndarray):
    """Per pose of a (N, 4, 4) stack: max |RᵀR − I|, max |bottom row − (0, 0, 0, 1)|, det R.

    Element-wise on contiguous component rows, in cache-sized chunks (3–4× faster than batched
    matmul and ``np.linalg.det`` on 3×3 stacks).
    """
    N = flat.shape[0]
    ortho, bottom, det = np.empty(N), np.empty(N), np.empty(N)
    for lo in range(0, N, _CHUNK):
        hi = min(lo + _CHUNK, N)
        a0, a1, a2, _, b0, b1, b2, _, c0, c1, c2, _, d0, d1, d2, d3 = flat[lo:hi].reshape(-1, 16).T.copy()
        e = np.abs(a0 * a0 + b0 * b0 + c0 * c0 - 1.0)  # columns of R: unit and orthogonal
        for x in (
            a1 * a1 + b1 * b1 + c1 * c1 - 1.0,
            a2 * a2 + b2 * b2 + c2 * c2 - 1.0,
            a0 * a1 + b0 * b1 + c0 * c1,
            a0 * a2 + b0 * b2 + c0 * c2,
            a1 * a2 + b1 * b2 + c1 * c2,
        ):
            np.maximum(e, np.abs(x), out=e)
        ortho[lo:hi] = e
        bottom[lo:hi] = np.maximum(np.maximum(np.abs(d0), np.abs(d1)), np.maximum(np.abs(d2), np.abs(d3 - 1.0)))
        det[lo:hi] = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
    return ortho, bottom, det


def _validate_pose_scalar(T) -> list:
    """Plain-float twin of :func:`validate_pose` for one 4×4 pose; returns T as nested lists."""
    if type(T) is np.ndarray and T.shape == (4, 4):
        rows = T.tolist()
    else:
        arr = np.asarray(T, dtype=np.float64)
        if arr.shape != (4, 4):
            raise ValueError(f"T must have shape (4, 4), got {arr.shape}")
        rows = arr.tolist()
    (a0, a1, a2, p0), (b0, b1, b2, p1), (c0, c1, c2, p2), (d0, d1, d2, d3) = rows
    # sum is non-finite iff some entry is (or the entries are absurdly large, also rejected)
    if not math.isfinite(a0 + a1 + a2 + p0 + b0 + b1 + b2 + p1 + c0 + c1 + c2 + p2 + d0 + d1 + d2 + d3):
        raise ValueError("T has non-finite entries")
    tol = RIGID_TOL
    ortho = max(
        abs(a0 * a0 + b0 * b0 + c0 * c0 - 1.0),
        abs(a1 * a1 + b1 * b1 + c1 * c1 - 1.0),
        abs(a2 * a2 + b2 * b2 + c2 * c2 - 1.0),
        abs(a0 * a1 + b0 * b1 + c0 * c1),
        abs(a0 * a2 + b0 * b2 + c0 * c2),
        abs(a1 * a2 + b1 * b2 + c1 * c2),
    )
    det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
    if ortho > tol or det < 0.0 or max(abs(d0), abs(d1), abs(d2), abs(d3 - 1.0)) > tol:
        validate_pose(np.array(rows))  # produces the detailed message
        raise ValueError("T is not a rigid transform")  # pragma: no cover - tolerance edge
    return rows


def _validate_stamps(stamps, n: int | None = None) -> np.ndarray:
    t = np.asarray(stamps, dtype=np.float64)
    if t.ndim != 1:
        raise ValueError(f"stamps must have shape (N,) [s], got {t.shape}")
    if n is not None and t.shape[0] != n:
        raise ValueError(f"stamps has {t.shape[0]} entries but there are {n} poses")
    if not np.all(np.isfinite(t)):
        i = int(np.argmin(np.isfinite(t)))
        raise ValueError(f"stamps[{i}] = {t[i]} is not finite")
    return t


# --------------------------------------------------------------------------------------------
# relative-pose log for many pairs


def _components(T: np.ndarray) -> list[np.ndarray]:
    """The 12 varying entries (R row-major, then p) of a (N, 4, 4) stack, as contiguous rows."""
    rows = T.reshape(-1, 16).T.copy()  # one transposing copy, cheap while the chunk is in cache
    return [rows[k] for k in range(12)]


def _log_pairs_chunked(Ta: np.ndarray, Tb: np.ndarray) -> np.ndarray:
    """log(T_b T_a⁻¹) for (N, 4, 4) stacks, in cache-sized chunks; returns (N, 6)."""
    N = Ta.shape[0]
    out = np.empty((N, 6))
    for lo in range(0, N, _CHUNK):
        hi = min(lo + _CHUNK, N)
        comps = _log_pairs_components(_components(Ta[lo:hi]), _components(Tb[lo:hi]))
        for k, c in enumerate(_log_se3_components(*comps)):
            out[lo:hi, k] = c
    return out


def _log_pairs_components(A: list, B: list):
    """Components of T_b T_a⁻¹ from the 12 varying entries of each (R row-major with p per row:
    a00, a01, a02, ap0, a10, ...): arrays for the batch, plain floats for one pair."""
    a00, a01, a02, ap0, a10, a11, a12, ap1, a20, a21, a22, ap2 = A
    b00, b01, b02, bp0, b10, b11, b12, bp1, b20, b21, b22, bp2 = B
    # R = R_b R_aᵀ
    r00 = b00 * a00 + b01 * a01 + b02 * a02
    r01 = b00 * a10 + b01 * a11 + b02 * a12
    r02 = b00 * a20 + b01 * a21 + b02 * a22
    r10 = b10 * a00 + b11 * a01 + b12 * a02
    r11 = b10 * a10 + b11 * a11 + b12 * a12
    r12 = b10 * a20 + b11 * a21 + b12 * a22
    r20 = b20 * a00 + b21 * a01 + b22 * a02
    r21 = b20 * a10 + b21 * a11 + b22 * a12
    r22 = b20 * a20 + b21 * a21 + b22 * a22
    # p = p_b − R p_a
    p0 = bp0 - (r00 * ap0 + r01 * ap1 + r02 * ap2)
    p1 = bp1 - (r10 * ap0 + r11 * ap1 + r12 * ap2)
    p2 = bp2 - (r20 * ap0 + r21 * ap1 + r22 * ap2)
    return r00, r01, r02, r10, r11, r12, r20, r21, r22, p0, p1, p2


def log_pairs(T_prev, T_next) -> np.ndarray:
    """Return log(T_next T_prev⁻¹) for many pairs: the spatial twist·dt that moves prev to next.

    Vectorised over the pairs with flat component arrays (no 4×4 matmul, no Python loop); about
    ~6 M pairs/s on one core.

    Args:
        T_prev: Poses T_world_ee at the interval starts, shape (N, 4, 4).
        T_next: Poses at the interval ends, shape (N, 4, 4).

    Returns:
        (ω [rad], v [m]) per pair, shape (N, 6); divide by dt for V_world.
    """
    T_prev = np.asarray(T_prev, dtype=np.float64)
    T_next = np.asarray(T_next, dtype=np.float64)
    if T_prev.ndim != 3 or T_prev.shape[1:] != (4, 4):
        raise ValueError(f"T_prev must have shape (N, 4, 4), got {T_prev.shape}")
    if T_next.shape != T_prev.shape:
        raise ValueError(f"T_next must have the shape of T_prev {T_prev.shape}, got {T_next.shape}")
    return _log_pairs_chunked(T_prev, T_next)


def _log_pair_scalar(A: list, B: list):
    """Plain-float log(T_b T_a⁻¹) for nested-list poses A, B (the batch's arithmetic, on floats)."""
    flat_a = A[0][:4] + A[1][:4] + A[2][:4]
    flat_b = B[0][:4] + B[1][:4] + B[2][:4]
    return _log_se3_scalar(*_log_pairs_components(flat_a, flat_b))


# --------------------------------------------------------------------------------------------
# the matrix (finite-difference) estimators, vectorised


def _skew_vee(W: np.ndarray) -> np.ndarray:
    """ω of the skew part (W − Wᵀ)/2 of (..., 3, 3)."""
    return 0.5 * np.stack(
        [W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]], axis=-1
    )


def _raw_vee(W: np.ndarray) -> np.ndarray:
    """ω read from W[2,1], W[0,2], W[1,0] as they are (the handout's reading)."""
    return np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], axis=-1)


# Explicit element-wise 3×3 products (not matmul/einsum, whose summation order may depend on the
# batch size): the streaming estimator then reproduces the batch one bit for bit.
def _mat3(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return (
        A[:, :, 0, None] * B[:, None, 0, :]
        + A[:, :, 1, None] * B[:, None, 1, :]
        + A[:, :, 2, None] * B[:, None, 2, :]
    )


def _matvec3(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    return A[:, :, 0] * b[:, 0, None] + A[:, :, 1] * b[:, 1, None] + A[:, :, 2] * b[:, 2, None]


def _inv3(A: np.ndarray) -> np.ndarray:
    """Inverse of (N, 3, 3) by the adjugate (A is near a rotation here, so well conditioned)."""
    a, b, c = A[:, 0, 0], A[:, 0, 1], A[:, 0, 2]
    d, e, f = A[:, 1, 0], A[:, 1, 1], A[:, 1, 2]
    g, h, i = A[:, 2, 0], A[:, 2, 1], A[:, 2, 2]
    co00, co01, co02 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co00 + b * co01 + c * co02
    adj = np.stack(
        [
            np.stack([co00, c * h - b * i, b * f - c * e], axis=-1),
            np.stack([co01, a * i - c * g, c * d - a * f], axis=-1),
            np.stack([co02, b * g - a * h, a * e - b * d], axis=-1),
        ],
        axis=-2,
    )
    return adj / det[:, None, None]


def _midpoint_inverse(Ta: np.ndarray, Tb: np.ndarray, dt: np.ndarray) -> np.ndarray:
    # X = Ṫ · A⁻¹ with Ṫ = (Tb − Ta)/dt and A = (Ta + Tb)/2 = [[Ā, b̄], [0, 1]]:
    # A⁻¹ = [[Ā⁻¹, −Ā⁻¹ b̄], [0, 1]], so X = [[Ṙ Ā⁻¹, ṗ − Ṙ Ā⁻¹ b̄], [0, 0]].
    Rdot = (Tb[:, :3, :3] - Ta[:, :3, :3]) / dt[:, None, None]
    pdot = (Tb[:, :3, 3] - Ta[:, :3, 3]) / dt[:, None]
    Abar = 0.5 * (Ta[:, :3, :3] + Tb[:, :3, :3])
    bbar = 0.5 * (Ta[:, :3, 3] + Tb[:, :3, 3])
    W = _mat3(Rdot, _inv3(Abar))
    return np.concatenate([_skew_vee(W), pdot - _matvec3(W, bbar)], axis=1)


def _difference_times_inverse(Ta, Tb, Tref, dt, raw: bool) -> np.ndarray:
    # X = (Tb − Ta)/dt · Tref⁻¹ = [[Ṙ Rrefᵀ, ṗ − Ṙ Rrefᵀ p_ref], [0, 0]]
    Rdot = (Tb[:, :3, :3] - Ta[:, :3, :3]) / dt[:, None, None]
    pdot = (Tb[:, :3, 3] - Ta[:, :3, 3]) / dt[:, None]
    W = _mat3(Rdot, np.swapaxes(Tref[:, :3, :3], 1, 2))
    w = _raw_vee(W) if raw else _skew_vee(W)
    return np.concatenate([w, pdot - _matvec3(W, Tref[:, :3, 3])], axis=1)


def _estimate_accepted(t: np.ndarray, T: np.ndarray, method: str):
    """Estimates from accepted (strictly increasing) samples t (M,), T (M, 4, 4)."""
    if method == "central":
        if t.shape[0] < 3:
            return np.empty(0), np.empty((0, 6))
        dt2 = t[2:] - t[:-2]
        return t[1:-1].copy(), _difference_times_inverse(T[:-2], T[2:], T[1:-1], dt2, raw=False)
    if t.shape[0] < 2:
        return np.empty(0), np.empty((0, 6))
    dt = t[1:] - t[:-1]
    if method == "log_midpoint":
        return t[:-1] + 0.5 * dt, _log_pairs_chunked(T[:-1], T[1:]) / dt[:, None]
    if method == "midpoint_inverse":
        return t[:-1] + 0.5 * dt, _midpoint_inverse(T[:-1], T[1:], dt)
    # classroom
    return t[1:].copy(), _difference_times_inverse(T[:-1], T[1:], T[1:], dt, raw=True)


def estimate_twists(stamps, T_world_ee, method: str = "log_midpoint") -> EstimateResult:
    """Estimate spatial twists from a recorded stream of stamped poses (vectorised).

    Args:
        stamps: Sample times [s], shape (N,); need not be increasing (see Returns.skipped).
        T_world_ee: Poses of the ee in the world frame, shape (N, 4, 4).
        method: One of :data:`ESTIMATORS`.

    Returns:
        :class:`EstimateResult` with M = (accepted − 1) estimates (accepted − 2 for ``central``).
        A sample whose stamp is ≤ the latest earlier stamp is skipped (index in ``skipped``).

    Raises:
        ValueError: unknown method, shapes, non-finite stamps, or a pose that is not rigid.

    Example:
        >>> import numpy as np
        >>> T = np.broadcast_to(np.eye(4), (3, 4, 4))
        >>> r = estimate_twists([0.0, 0.0, 0.1], T)      # sample 1 repeats stamp 0.0
        >>> r.skipped.tolist(), r.stamps.tolist(), r.V_world.tolist()
        ([1], [0.05], [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    """
    _check_method(method)
    T = validate_pose(T_world_ee, "T_world_ee")
    if T.ndim != 3:
        raise ValueError(f"T_world_ee must have shape (N, 4, 4), got {T.shape}")
    t = _validate_stamps(stamps, T.shape[0])
    if t.shape[0] == 0:
        return EstimateResult(np.empty(0), np.empty((0, 6)), np.empty(0, dtype=np.intp))
    accepted = np.ones(t.shape[0], dtype=bool)
    accepted[1:] = t[1:] > np.maximum.accumulate(t)[:-1]
    skipped = np.nonzero(~accepted)[0]
    if skipped.size:
        t, T = t[accepted], T[accepted]
    ts, Vs = _estimate_accepted(t, T, method)
    return EstimateResult(ts, Vs, skipped)


# --------------------------------------------------------------------------------------------
# streaming


class TwistEstimator:
    """Streaming twist estimator: push stamped poses one by one, get estimates as they arise.

    Results equal :func:`estimate_twists` on the same samples (test-pinned to 1e-15 relative).

    Args:
        method: One of :data:`ESTIMATORS`.

    Example:
        >>> import numpy as np
        >>> est = TwistEstimator("log_midpoint")
        >>> est.push(0.0, np.eye(4)) is None                # the first sample yields nothing
        True
        >>> T = np.eye(4); T[0, 3] = 0.001                  # 1 mm along x in 10 ms
        >>> e = est.push(0.01, T)
        >>> round(e.stamp, 6), e.V_world.round(9).tolist()
        (0.005, [0.0, 0.0, 0.0, 0.1, 0.0, 0.0])
        >>> est.push(0.01, T) is None, est.skipped          # repeated stamp: skipped, reported
        (True, [2])
    """

    def __init__(self, method: str = "log_midpoint") -> None:
        self.method = _check_method(method)
        self._need = 3 if method == "central" else 2
        self.reset()

    def reset(self) -> None:
        """Forget all samples and skipped indices (e.g. after a time jump backwards)."""
        self._t: deque[float] = deque(maxlen=self._need)
        self._T: deque = deque(maxlen=self._need)
        self._count = 0
        self._skipped: list[int] = []

    @property
    def skipped(self) -> list[int]:
        """Indices (0-based push count) of samples skipped for a non-increasing stamp."""
        return list(self._skipped)

    @property
    def n_pushed(self) -> int:
        """Number of samples pushed since the last reset (skipped ones included)."""
        return self._count

    def push(self, stamp: float, T_world_ee) -> Estimate | None:
        """Add one sample; return the estimate it completes, or None.

        Args:
            stamp: Sample time [s].
            T_world_ee: Pose of the ee in the world frame, shape (4, 4).

        Returns:
            An :class:`Estimate`, or None for the first sample(s) and for skipped samples.

        Raises:
            ValueError: non-finite stamp, or a pose that is not a finite rigid transform (the
                sample is then neither used nor counted as skipped).
        """
        stamp = float(stamp)
        if not math.isfinite(stamp):
            raise ValueError(f"stamp {stamp} is not finite")
        if self.method == "log_midpoint":
            rows = _validate_pose_scalar(T_world_ee)
        else:
            rows = validate_pose(T_world_ee, "T_world_ee")
            if rows.shape != (4, 4):
                raise ValueError(f"T_world_ee must have shape (4, 4), got {rows.shape}")
        index = self._count
        self._count += 1
        if self._t and stamp <= self._t[-1]:
            self._skipped.append(index)
            return None
        self._t.append(stamp)
        self._T.append(rows)
        if len(self._t) < self._need:
            return None
        if self.method == "log_midpoint":
            t0, t1 = self._t
            dt = t1 - t0
            w0, w1, w2, v0, v1, v2 = _log_pair_scalar(self._T[0], self._T[1])
            V = np.array([w0 / dt, w1 / dt, w2 / dt, v0 / dt, v1 / dt, v2 / dt])
            return Estimate(t0 + 0.5 * dt, V)
        ts, Vs = _estimate_accepted(np.array(self._t), np.array(self._T), self.method)
        return Estimate(float(ts[0]), Vs[0])

