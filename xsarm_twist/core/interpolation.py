"""Joint states at arbitrary instants: linear interpolation and secant velocities.

The twist monitor compares a pose-difference estimate stamped at an interval's midpoint
t_{k−½} with J_s(q(t_{k−½})) q̇(t_{k−½}); joint states arrive at their own stamps, so q and q̇ must
be interpolated to that instant (evaluating the Jacobian at the latest joint state instead puts
it half an interval out of line, a first-order error).

* :func:`interpolate_joint_states` — piecewise-linear q(t) (or q̇(t) from measured velocities).
* :func:`secant_velocity` — (q(t1) − q(t0))/(t1 − t0) with q interpolated at both ends: the
  average joint velocity over exactly the interval a pose difference covers. Use it when the
  driver publishes no velocities (the Interbotix simulator leaves them empty).

Queries outside the data raise :class:`ExtrapolationError` (a ``ValueError``), unless they are
within ``tolerance`` seconds of the ends (then the end segment is extended linearly).

Example:
    >>> import numpy as np
    >>> t = np.array([0.0, 1.0, 2.0]); q = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, 2.0]])
    >>> interpolate_joint_states(t, q, [0.5, 1.5]).tolist()
    [[0.5, 1.0], [2.0, 2.0]]
    >>> secant_velocity(t, q, 0.5, 1.5).tolist()
    [1.5, 1.0]
"""

from __future__ import annotations

import numpy as np

__all__ = ["ExtrapolationError", "interpolate_joint_states", "secant_velocity"]


class ExtrapolationError(ValueError):
    """A query time lies outside the span of the joint-state data.

    Attributes:
        t: The offending query time [s].
        t_first: First data stamp [s].
        t_last: Last data stamp [s].
    """

    def __init__(self, t: float, t_first: float, t_last: float) -> None:
        self.t, self.t_first, self.t_last = float(t), float(t_first), float(t_last)
        side = f"{self.t_first - self.t:.6g} s before the first" if t < t_first else (
            f"{self.t - self.t_last:.6g} s after the last"
        )
        super().__init__(
            f"query time {self.t:.9g} s is outside the joint-state data "
            f"[{self.t_first:.9g}, {self.t_last:.9g}] s ({side} sample)"
        )


def _check_data(stamps, values, name: str):
    t = np.asarray(stamps, dtype=np.float64)
    x = np.asarray(values, dtype=np.float64)
    if t.ndim != 1 or t.shape[0] == 0:
        raise ValueError(f"stamps must have shape (N,) with N ≥ 1 [s], got {t.shape}")
    if x.ndim != 2 or x.shape[0] != t.shape[0]:
        raise ValueError(f"{name} must have shape ({t.shape[0]}, n) to match stamps, got {x.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise ValueError(f"stamps and {name} must be finite")
    steps = np.diff(t)
    if np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0)) + 1
        raise ValueError(f"stamps must be strictly increasing: stamps[{i}] = {t[i]!r} ≤ stamps[{i - 1}] = {t[i - 1]!r}")
    return t, x


def interpolate_joint_states(stamps, q, t_query, tolerance: float = 0.0) -> np.ndarray:
    """Return the piecewise-linear interpolation of joint data at ``t_query``.

    Works for positions q [rad] and equally for measured velocities q̇ [rad/s].

    Args:
        stamps: Sample times [s], strictly increasing, shape (N,).
        q: Joint values, one row per sample, shape (N, n).
        t_query: Query time(s) [s], scalar or shape (M,).
        tolerance: Queries up to this far [s] outside [stamps[0], stamps[-1]] extend the end
            segments linearly (a single sample is held constant); further ones raise.

    Returns:
        Interpolated values, shape (n,) for a scalar query, else (M, n).

    Raises:
        ExtrapolationError: a query outside the data (beyond ``tolerance``).
        ValueError: shapes, non-finite values, or stamps not strictly increasing.
    """
    t, x = _check_data(stamps, q, "q")
    tq = np.asarray(t_query, dtype=np.float64)
    scalar = tq.ndim == 0
    tq = np.atleast_1d(tq)
    if tq.ndim != 1:
        raise ValueError(f"t_query must be a scalar or shape (M,) [s], got {tq.shape}")
    if not np.all(np.isfinite(tq)):
        raise ValueError("t_query must be finite")
    outside = (tq < t[0] - tolerance) | (tq > t[-1] + tolerance)
    if np.any(outside):
        raise ExtrapolationError(tq[np.argmax(outside)], t[0], t[-1])
    if t.shape[0] == 1:
        out = np.repeat(x, tq.shape[0], axis=0)
    else:
        # segment index i with t[i] ≤ tq ≤ t[i+1]; the end segments extend within tolerance
        i = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, t.shape[0] - 2)
        t0, t1 = t[i], t[i + 1]
        w = ((tq - t0) / (t1 - t0))[:, None]
        out = x[i] + w * (x[i + 1] - x[i])
        exact = tq == t1  # hit a stamp exactly: return the sample itself, bit for bit
        out[exact] = x[i[exact] + 1]
    return out[0] if scalar else out


def secant_velocity(stamps, q, t0: float, t1: float, tolerance: float = 0.0) -> np.ndarray:
    """Return the mean joint velocity (q(t1) − q(t0))/(t1 − t0) over [t0, t1].

    q is interpolated linearly at both ends (:func:`interpolate_joint_states`).

    Args:
        stamps: Sample times [s], strictly increasing, shape (N,).
        q: Joint positions [rad], shape (N, n).
        t0: Interval start [s].
        t1: Interval end [s], > t0.
        tolerance: See :func:`interpolate_joint_states`.

    Returns:
        q̇ [rad/s], shape (n,).

    Raises:
        ValueError: t1 ≤ t0; see also :func:`interpolate_joint_states`.
    """
    t0, t1 = float(t0), float(t1)
    if not t1 > t0:
        raise ValueError(f"secant interval needs t1 > t0, got t0 = {t0!r}, t1 = {t1!r}")
    qa, qb = interpolate_joint_states(stamps, q, np.array([t0, t1]), tolerance)
    return (qb - qa) / (t1 - t0)
