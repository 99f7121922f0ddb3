"""The gripper's recorded path: ee_gripper_link poses from /tf and a fitted horizontal circle.

:func:`ee_path` replays a recording's /tf_static and /tf into a
:class:`~xsarm_twist.core.tf_graph.TfGraph` and returns the pose of the gripper point
(``<robot>/ee_gripper_link`` origin in ``world``) at the stamp of each /tf message of a phase.
:func:`fit_circle` fits a horizontal circle to those points (algebraic least squares in x, y,
Kåsa 1976, "A circle fitting procedure and its error analysis", IEEE Trans. Instrum. Meas. 25:8)
and reports what the issue's targets are about: radius, RMS radial deviation, height and pitch
peak-to-peak. :func:`circle_metrics` does both for a phase (the ``circle`` segment of
``dances/circle.yaml``). Units: m, rad, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from xsarm_twist.analysis.metrics import phase_spans
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.monitor import WORLD_FRAME, ee_frame_of
from xsarm_twist.core.resolved_rate import pitch_from_rotation
from xsarm_twist.core.tf_graph import TfGraph

__all__ = ["CircleFit", "EePath", "circle_metrics", "ee_path", "fit_circle"]


@dataclass(frozen=True)
class EePath:
    """The gripper point's recorded path over a phase.

    Attributes:
        stamps_ns: Stamp of each pose [ns], shape (N,), increasing.
        p_world: ee_gripper_link origin in world [m], shape (N, 3).
        pitch: Gripper pitch θ = atan2(−R₂₀, R₂₂) [rad], shape (N,).
    """

    stamps_ns: np.ndarray
    p_world: np.ndarray
    pitch: np.ndarray


@dataclass(frozen=True)
class CircleFit:
    """A horizontal circle fitted to points, and how far the points are from it.

    Attributes:
        center_world: Centre (x, y) [m] and the mean height z [m], shape (3,).
        radius_m: Fitted radius [m].
        rms_radial_m: RMS of (distance from the centre in x, y − radius) [m].
        max_radial_m: Largest |distance − radius| [m].
        height_pp_m: Peak-to-peak of z [m].
        pitch_pp_rad: Peak-to-peak of the pitch [rad] (NaN if no pitch was given).
        turn_rad: Angle swept around the centre [rad] (unwrapped, last − first).
        n: Number of points.
    """

    center_world: np.ndarray
    radius_m: float
    rms_radial_m: float
    max_radial_m: float
    height_pp_m: float
    pitch_pp_rad: float
    turn_rad: float
    n: int

    def as_dict(self) -> dict:
        """Plain numbers for JSON (mm and rad)."""
        return {"center_m": self.center_world.tolist(), "radius_mm": 1e3 * self.radius_m,
                "rms_radial_mm": 1e3 * self.rms_radial_m, "max_radial_mm": 1e3 * self.max_radial_m,
                "height_pp_mm": 1e3 * self.height_pp_m, "pitch_pp_rad": self.pitch_pp_rad,
                "turn_rad": self.turn_rad, "n": self.n}


def fit_circle(p_world, pitch=None) -> CircleFit:
    """Fit a horizontal circle to points in world (Kåsa's algebraic least squares in x, y).

    Solves x² + y² + D x + E y + F = 0 in the least-squares sense; centre (−D/2, −E/2), radius
    √(D²/4 + E²/4 − F). Exact for points on a circle; for small noise close to the geometric fit.

    Args:
        p_world: Points [m], shape (N, 3), N >= 3, not all on a line.
        pitch: Optional pitch per point [rad], shape (N,).

    Raises:
        ValueError: wrong shapes, non-finite values, fewer than 3 points or collinear points.

    Example:
        >>> a = np.linspace(0.0, 2.0 * np.pi, 9)
        >>> f = fit_circle(np.c_[0.2 + 0.04 * np.cos(a), 0.04 * np.sin(a), np.full(9, 0.1)])
        >>> round(f.radius_m, 12), (f.center_world.round(12) + 0.0).tolist(), round(f.rms_radial_m, 12)
        (0.04, [0.2, 0.0, 0.1], 0.0)
    """
    p = np.asarray(p_world, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 3:
        raise ValueError(f"p_world must have shape (N, 3) with N >= 3 [m], got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("p_world must be finite")
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    A = np.c_[x, y, np.ones_like(x)]
    b = -(x * x + y * y)
    sol, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
    if rank < 3:
        raise ValueError("the points are collinear (or coincide): no circle fits them")
    D, E, F = sol
    cx, cy = -D / 2.0, -E / 2.0
    r2 = cx * cx + cy * cy - F
    if not r2 > 0.0:
        raise ValueError("no real circle fits the points")
    r = math.sqrt(r2)
    d = np.hypot(x - cx, y - cy) - r
    if pitch is None:
        pitch_pp = float("nan")
    else:
        th = np.asarray(pitch, dtype=float)
        if th.shape != (p.shape[0],) or not np.all(np.isfinite(th)):
            raise ValueError(f"pitch must be finite with shape ({p.shape[0]},) [rad], got {th.shape}")
        pitch_pp = float(np.ptp(np.unwrap(th)))
    angle = np.unwrap(np.arctan2(y - cy, x - cx))
    return CircleFit(np.array([cx, cy, float(z.mean())]), r, float(np.sqrt(np.mean(d * d))),
                     float(np.max(np.abs(d))), float(np.ptp(z)), pitch_pp, float(angle[-1] - angle[0]),
                     int(p.shape[0]))


def _ee_poses(rec, model: RobotModel, lo: int, hi: int):
    """(stamps [ns], reception times [ns], points [m], pitches [rad]) of the gripper from the /tf
    messages received in [lo, hi), stamps increasing."""
    ee = ee_frame_of(rec.robot)
    graph = TfGraph()
    for _, items in rec.tf_static:
        graph.set_transforms(items, static=True, now_ns=max((it.stamp_ns for it in items), default=0))
    stamps, logs, points, pitches = [], [], [], []
    for log, items in sorted(rec.tf, key=lambda e: e[0]):
        if not items:
            continue
        stamp = max(it.stamp_ns for it in items)
        graph.set_transforms(items, now_ns=stamp)  # expiry on the stamps' clock (sim time too)
        if not lo <= log < hi:
            continue
        try:
            T = graph.lookup(WORLD_FRAME, ee, stamp)
        except Exception:  # a message of other frames, or before the chain is complete
            continue
        if stamps and stamp <= stamps[-1]:
            continue
        stamps.append(stamp)
        logs.append(log)
        points.append(T[:3, 3])
        pitches.append(pitch_from_rotation(T[:3, :3]))
    return stamps, logs, points, pitches


def ee_path(rec, phase: str | None = None, model: RobotModel | None = None,
            span_ns: tuple[int, int] | None = None) -> EePath:
    """The gripper point's poses from a recording's /tf, over one phase or the whole run.

    Args:
        rec: A :class:`~xsarm_twist.analysis.recording.Recording`.
        phase: A dance segment name (from ``dance/phase``; its first span), or None for every /tf message.
        model: The robot model (default the PX100).
        span_ns: Instead of ``phase``: the /tf messages received in [start, end) [ns, reception time].

    Raises:
        ValueError: the phase is not in the recording, or it has no pose of the gripper.
    """
    model = px100_model() if model is None else model
    ee = ee_frame_of(rec.robot)
    lo, hi = -1, np.iinfo(np.int64).max
    if phase is not None:
        spans = [(a, b) for name, a, b in phase_spans(rec.phases, rec.start_ns, rec.end_ns) if name == phase]
        if not spans:
            names = sorted({n for _, n in rec.phases})
            raise ValueError(f"no phase {phase!r} in {rec.path}; phases: {', '.join(names)}")
        lo, hi = spans[0]
    elif span_ns is not None:
        lo, hi = int(span_ns[0]), int(span_ns[1])
    stamps, _, points, pitches = _ee_poses(rec, model, lo, hi)
    if not stamps:
        what = "phase " + repr(phase) if phase else ("the span" if span_ns is not None else "the recording")
        raise ValueError(f"no pose of {ee} in world in {what}")
    return EePath(np.asarray(stamps, dtype=np.int64), np.vstack(points), np.asarray(pitches))


def circle_metrics(rec, phase: str = "circle", model: RobotModel | None = None) -> CircleFit:
    """Fit the recorded gripper path of a phase to a horizontal circle (:func:`fit_circle`)."""
    path = ee_path(rec, phase, model)
    return fit_circle(path.p_world, path.pitch)
