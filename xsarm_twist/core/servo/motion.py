"""The motion planner of the exact servo engine: chains of constant-acceleration pieces.

A joint's motion is a list of :class:`Piece` s, each valid from its start time ``t0`` [s, model
time] until the next one starts; position [rad] and velocity [rad/s] follow in closed form
(:func:`evaluate`), so a piecewise-constant velocity or a linear ramp is exact to rounding. The
planners build such chains for a velocity change with a ramp (:func:`plan_velocity_change`), a
time-based trapezoid (:func:`plan_time_profile`) and a velocity/acceleration-bounded move
(:func:`plan_bounded`); :func:`first_contact` finds the exact instant a piece runs into a limit.
Pure functions of floats, no state.

Example:
    >>> plan = plan_velocity_change(0.0, 1.0, 0.0, 2.0, 0.5)  # 0 -> 2 rad/s over 0.5 s from q = 1 rad
    >>> evaluate(plan, 0.5), evaluate(plan, 1.5)
    ((1.5, 2.0), (3.5, 2.0))
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "STOP_TOLERANCE",
    "Piece",
    "hold",
    "evaluate",
    "evaluate_many",
    "evaluate_pieces",
    "plan_velocity_change",
    "plan_time_profile",
    "plan_bounded",
    "first_contact",
]

STOP_TOLERANCE = 1e-12
"""How far [rad] a planned motion may pass a limit by rounding before it counts as a contact."""


class Piece(NamedTuple):
    """Constant acceleration from absolute time t0 on: q(t) = q0 + v0·h + a·h²/2, h = t − t0."""

    t0: float
    q0: float
    v0: float
    a: float


def hold(t: float, q: float) -> list[Piece]:
    """Return a plan that rests at q [rad] from time t [s] on."""
    return [Piece(t, q, 0.0, 0.0)]


def evaluate(plan: list[Piece], t: float) -> tuple[float, float]:
    """Return (position [rad], velocity [rad/s]) of a plan at absolute time t."""
    piece = plan[0]
    for candidate in reversed(plan):
        if candidate.t0 <= t:
            piece = candidate
            break
    h = t - piece.t0
    return piece.q0 + h * (piece.v0 + 0.5 * piece.a * h), piece.v0 + piece.a * h


def evaluate_pieces(t0, q0, v0, a, t) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`evaluate` of one given piece per time.

    Position and velocity follow with :func:`evaluate`'s arithmetic, operation for operation, so
    the results are the same floats.

    Args:
        t0, q0, v0, a: Start time [s], position [rad], velocity [rad/s] and acceleration
            [rad/s²] of the piece that applies at each time, each shape (N,).
        t: Evaluation times [s], shape (N,).

    Returns:
        (positions [rad], velocities [rad/s]), each shape (N,).
    """
    h = t - t0
    return q0 + h * (v0 + 0.5 * a * h), v0 + a * h


def evaluate_many(plan: list[Piece], t) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised :func:`evaluate`: a plan at many times at once, the same floats.

    Args:
        plan: The plan (pieces in time order).
        t: Absolute times [s], shape (N,).

    Returns:
        (positions [rad], velocities [rad/s]), each shape (N,).

    Example:
        >>> plan = plan_velocity_change(0.0, 1.0, 0.0, 2.0, 0.5)
        >>> q, v = evaluate_many(plan, np.array([0.5, 1.5]))
        >>> q.tolist(), v.tolist()
        ([1.5, 3.5], [2.0, 2.0])
    """
    t = np.asarray(t, dtype=float)
    t0, q0, v0, a = (np.array(c, dtype=float) for c in zip(*plan))
    k = np.maximum(np.searchsorted(t0, t, side="right") - 1, 0)  # the last piece with t0 <= t
    return evaluate_pieces(t0[k], q0[k], v0[k], a[k], t)


def plan_velocity_change(t: float, q: float, v: float, goal: float, ramp_s: float) -> list[Piece]:
    """Linear ramp from velocity v to goal over ramp_s, then constant velocity forever."""
    if ramp_s <= 0.0 or goal == v:
        return [Piece(t, q, goal, 0.0)]
    return [
        Piece(t, q, v, (goal - v) / ramp_s),
        Piece(t + ramp_s, q + 0.5 * (v + goal) * ramp_s, goal, 0.0),
    ]


def plan_time_profile(t: float, q: float, v: float, goal: float, t_acc: float, t_total: float) -> list[Piece]:
    """Time-based trapezoid: reach goal at rest after t_total, accelerating over t_acc at each end.

    From a present velocity v the first ramp goes v → v_peak, so the area condition is
    v·t_acc/2 + v_peak·(t_total − t_acc) = goal − q.
    """
    if t_total <= 0.0:
        return hold(t, goal)
    v_peak = (goal - q - 0.5 * v * t_acc) / (t_total - t_acc)
    plan: list[Piece] = []
    q_now = q
    if t_acc > 0.0:
        plan.append(Piece(t, q, v, (v_peak - v) / t_acc))
        q_now = q + 0.5 * (v + v_peak) * t_acc
    cruise = t_total - 2.0 * t_acc
    if cruise > 0.0:
        plan.append(Piece(t + t_acc, q_now, v_peak, 0.0))
        q_now += v_peak * cruise
    if t_acc > 0.0:
        plan.append(Piece(t + t_total - t_acc, q_now, v_peak, -v_peak / t_acc))
    plan.append(Piece(t + t_total, goal, 0.0, 0.0))
    return plan


def plan_bounded(t: float, q: float, v: float, goal: float, v_max: float, a_max: float) -> list[Piece]:
    """Velocity-based profile: fastest move to goal at rest with |v| ≤ v_max, |a| ≤ a_max.

    Either bound may be ``inf`` (Dynamixel 0 = unlimited). From a present velocity v it first
    brakes if moving away or unable to stop before the goal, then runs a trapezoid (or triangle).
    """
    if math.isinf(a_max):
        if math.isinf(v_max) or goal == q:
            return hold(t, goal)
        s = 1.0 if goal > q else -1.0
        return [Piece(t, q, s * v_max, 0.0), Piece(t + abs(goal - q) / v_max, goal, 0.0, 0.0)]
    plan: list[Piece] = []
    for _ in range(3):  # at most: brake (moving away), brake (overshoot), final approach
        d = goal - q
        if d == 0.0 and v == 0.0:
            break
        s = (1.0 if d > 0.0 else -1.0) if d != 0.0 else math.copysign(1.0, v)
        dist, u = s * d, s * v
        if u < 0.0 or u * u / (2.0 * a_max) >= dist:
            # moving away, or cannot stop short of the goal: brake to rest first
            brake = abs(u) / a_max
            plan.append(Piece(t, q, v, -math.copysign(a_max, v)))
            q, t, v = q + 0.5 * v * brake, t + brake, 0.0
            if abs(goal - q) <= STOP_TOLERANCE * max(1.0, abs(goal)):
                q = goal
            continue
        v_peak = min(v_max, math.sqrt(a_max * dist + 0.5 * u * u))
        t1 = abs(v_peak - u) / a_max
        d1 = abs(v_peak * v_peak - u * u) / (2.0 * a_max)
        t3 = v_peak / a_max
        d3 = v_peak * v_peak / (2.0 * a_max)
        d2 = max(0.0, dist - d1 - d3)
        t2 = d2 / v_peak
        if t1 > 0.0:
            plan.append(Piece(t, q, v, s * math.copysign(a_max, v_peak - u)))
        if t2 > 0.0:
            plan.append(Piece(t + t1, q + s * d1, s * v_peak, 0.0))
        plan.append(Piece(t + t1 + t2, q + s * (d1 + d2), s * v_peak, -s * a_max))
        plan.append(Piece(t + t1 + t2 + t3, goal, 0.0, 0.0))
        return plan
    plan.append(Piece(t, goal, 0.0, 0.0))
    return plan


def first_contact(piece: Piece, h_lo: float, h_hi: float, limit: float, side: float) -> float | None:
    """Return the first h in [h_lo, h_hi] (from piece.t0) at which the piece runs into ``limit``.

    ``side`` is +1 for an upper, −1 for a lower limit. A contact needs the planned motion to pass
    the limit by more than :data:`STOP_TOLERANCE` within the interval, so that a move planned to
    end exactly at the limit is not a contact; the contact instant is where it reaches the limit.
    """
    q_lo = piece.q0 + h_lo * (piece.v0 + 0.5 * piece.a * h_lo)
    v_lo = piece.v0 + piece.a * h_lo
    # excursion beyond the limit: e(h) = c + b·h + A·h², h measured from h_lo
    c, b, A, H = side * (q_lo - limit), side * v_lo, 0.5 * side * piece.a, h_hi - h_lo
    e_max = max(c, c + b * H + A * H * H)
    if A < 0.0 and 0.0 < -b / (2.0 * A) < H:
        e_max = max(e_max, c - b * b / (4.0 * A))
    if e_max <= STOP_TOLERANCE:
        return None
    if c >= 0.0:
        return h_lo
    if A == 0.0:
        h = -c / b
    else:
        root = math.sqrt(max(0.0, b * b - 4.0 * A * c))
        qq = -0.5 * (b + math.copysign(root, b))
        roots = [qq / A] + ([c / qq] if qq != 0.0 else [])
        h = min((r for r in roots if r >= 0.0), default=H)
    return h_lo + min(max(h, 0.0), H)
