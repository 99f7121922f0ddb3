"""The gripper's recorded path: ee_gripper_link poses from /tf and a fitted horizontal circle.

:func:`ee_path` replays a recording's /tf_static and /tf into a
:class:`~xsarm_twist.core.tf_graph.TfGraph` and returns the pose of the gripper point
(``<robot>/ee_gripper_link`` origin in ``world``) at the stamp of each /tf message of a phase.
:func:`fit_circle` fits a horizontal circle to those points (algebraic least squares in x, y,
Kåsa 1976, "A circle fitting procedure and its error analysis", IEEE Trans. Instrum. Meas. 25:8)
and reports what the issue's targets are about: radius, RMS radial deviation, height and pitch
peak-to-peak. :func:`circle_metrics` does both for a phase (the ``circle`` segment of
``dances/circle.yaml``).

For straight edges, :func:`fit_polygon` splits the points among the edges of the polygon they
were meant to trace (the nearest edge, leaving out the points near a corner), fits a straight line
to each edge's points (total least squares in x, y) and reports how straight each edge is (RMS and
largest distance from its fitted line), how far the points are from the ideal edge, the measured
corners (where the fitted lines of two neighbouring edges cross) and side lengths, and the height
and pitch peak-to-peak; :func:`polygon_metrics` does it for a phase (``square`` of
``dances/square.yaml``, corners from the dance's own path). :func:`fit_still_point` measures a
point that should not move while the pitch changes (``nod`` of ``dances/nod.yaml``).
Units: m, rad, s.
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

__all__ = ["CircleFit", "EePath", "PolygonFit", "StillPointFit", "circle_metrics", "ee_path", "fit_circle",
           "fit_polygon", "fit_still_point", "path_corners", "polygon_metrics", "still_point_metrics"]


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


@dataclass(frozen=True)
class PolygonFit:
    """Straight edges fitted to points that were meant to trace a horizontal polygon.

    Attributes:
        corners_world: Measured corners (x, y) where neighbouring fitted edges cross, with the mean
            height as z [m], shape (k, 3); corner i is where edge i − 1 meets edge i (edge i runs
            from ideal corner i to ideal corner i + 1).
        side_m: Measured side lengths [m], |corner i+1 − corner i| in x, y, shape (k,).
        straightness_rms_m: Per edge, RMS horizontal distance of its points from its fitted
            line [m], shape (k,).
        straightness_max_m: Per edge, the largest such distance [m], shape (k,).
        ideal_max_m: Per edge, the largest horizontal distance of its points from the ideal edge's
            line [m], shape (k,) (how far the arm strayed from where it was asked to go).
        height_pp_m: Peak-to-peak of z over all points [m].
        edge_height_pp_m: Peak-to-peak of z over the points away from the corners (those of the
            line fits) [m]: the height along the edges, without what a stop and turn at a corner
            does.
        pitch_pp_rad: Peak-to-peak of the pitch [rad] (NaN if no pitch was given).
        n_edge: Points used per edge, shape (k,).
        n: Number of points given.
    """

    corners_world: np.ndarray
    side_m: np.ndarray
    straightness_rms_m: np.ndarray
    straightness_max_m: np.ndarray
    ideal_max_m: np.ndarray
    height_pp_m: float
    edge_height_pp_m: float
    pitch_pp_rad: float
    n_edge: np.ndarray
    n: int

    def as_dict(self) -> dict:
        """Plain numbers for JSON (mm and rad)."""
        return {"corners_m": self.corners_world.tolist(), "side_mm": (1e3 * self.side_m).tolist(),
                "straightness_rms_mm": (1e3 * self.straightness_rms_m).tolist(),
                "straightness_max_mm": (1e3 * self.straightness_max_m).tolist(),
                "ideal_max_mm": (1e3 * self.ideal_max_m).tolist(), "height_pp_mm": 1e3 * self.height_pp_m,
                "edge_height_pp_mm": 1e3 * self.edge_height_pp_m, "pitch_pp_rad": self.pitch_pp_rad, "n_edge": self.n_edge.tolist(), "n": self.n}


def _pitch_pp(pitch, n: int) -> float:
    if pitch is None:
        return float("nan")
    th = np.asarray(pitch, dtype=float)
    if th.shape != (n,) or not np.all(np.isfinite(th)):
        raise ValueError(f"pitch must be finite with shape ({n},) [rad], got {th.shape}")
    return float(np.ptp(np.unwrap(th)))


def _points(p_world, minimum: int) -> np.ndarray:
    p = np.asarray(p_world, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < minimum:
        raise ValueError(f"p_world must have shape (N, 3) with N >= {minimum} [m], got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("p_world must be finite")
    return p


def fit_polygon(p_world, corners_world, pitch=None, corner_radius_m: float = 0.005) -> PolygonFit:
    """Fit a straight line to each edge of a closed horizontal polygon traced by points.

    Each point goes to the ideal edge nearest to it in x, y (distance to the segment); points
    within ``corner_radius_m`` of an ideal corner are left out of the line fits (at a corner the
    two edges' points cannot be told apart). Each edge's line is the total-least-squares fit (the
    principal axis of its points in x, y); straightness is the horizontal distance of the edge's
    points from that line. Neighbouring fitted lines cross at the measured corners.

    Args:
        p_world: Points [m], shape (N, 3).
        corners_world: The ideal polygon's corners in order [m], shape (k, 3), k >= 3 (closed:
            the last edge runs from the last corner back to the first); only x, y are used.
        pitch: Optional pitch per point [rad], shape (N,).
        corner_radius_m: Radius around each ideal corner left out of the fits [m], >= 0.

    Raises:
        ValueError: wrong shapes, non-finite values, a degenerate polygon (an edge shorter than
            2 corner radii), an edge with fewer than 2 points, or neighbouring fitted edges
            parallel.

    Example (a 60 mm square traced exactly, 25 points per edge):
        >>> c = np.array([[0.2, 0, 0.1], [0.26, 0, 0.1], [0.26, 0.06, 0.1], [0.2, 0.06, 0.1]])
        >>> u = np.linspace(0.0, 1.0, 25)[:-1, None]
        >>> pts = np.vstack([c[i] + u * (c[(i + 1) % 4] - c[i]) for i in range(4)])
        >>> f = fit_polygon(pts, c)
        >>> (1e3 * f.side_m).round(9).tolist(), float(f.straightness_max_m.max().round(12))
        ([60.0, 60.0, 60.0, 60.0], 0.0)
    """
    p = _points(p_world, 3)
    c = np.asarray(corners_world, dtype=float)
    if c.ndim != 2 or c.shape[1] != 3 or c.shape[0] < 3:
        raise ValueError(f"corners_world must have shape (k, 3) with k >= 3 [m], got {c.shape}")
    if not np.all(np.isfinite(c)):
        raise ValueError("corners_world must be finite")
    radius = float(corner_radius_m)
    if not (math.isfinite(radius) and radius >= 0.0):
        raise ValueError(f"corner_radius_m must be finite and >= 0 [m], got {corner_radius_m!r}")
    k = c.shape[0]
    a = c[:, :2]
    b = np.roll(a, -1, axis=0)
    edge = b - a
    length = np.linalg.norm(edge, axis=1)
    if np.any(length <= 2.0 * radius) or np.any(length == 0.0):
        raise ValueError(f"every edge must be longer than 2 corner radii ({2 * radius:g} m), "
                         f"got edges of {length.round(6).tolist()} m")
    xy = p[:, :2]
    # distance of every point to every ideal edge segment (N, k)
    u = np.clip(np.einsum("nkd,kd->nk", xy[:, None, :] - a[None], edge) / length ** 2, 0.0, 1.0)
    nearest = a[None] + u[..., None] * edge[None]
    dist = np.linalg.norm(xy[:, None, :] - nearest, axis=2)
    owner = np.argmin(dist, axis=1)
    near_corner = np.min(np.linalg.norm(xy[:, None, :] - a[None], axis=2), axis=1) < radius
    normal_ideal = np.c_[-edge[:, 1], edge[:, 0]] / length[:, None]
    centres, directions = [], []
    rms, worst, ideal_worst, counts = np.zeros(k), np.zeros(k), np.zeros(k), np.zeros(k, dtype=int)
    for i in range(k):
        pts = xy[(owner == i) & ~near_corner]
        counts[i] = len(pts)
        if len(pts) < 2:
            raise ValueError(f"edge {i} has {len(pts)} point(s) away from its corners; at least 2 are needed")
        m = pts.mean(axis=0)
        _, _, vt = np.linalg.svd(pts - m, full_matrices=False)
        d = vt[0]
        normal = np.array([-d[1], d[0]])
        off = (pts - m) @ normal
        rms[i] = float(np.sqrt(np.mean(off * off)))
        worst[i] = float(np.max(np.abs(off)))
        ideal_worst[i] = float(np.max(np.abs((pts - a[i]) @ normal_ideal[i])))
        centres.append(m)
        directions.append(d)
    corners = np.zeros((k, 2))
    for i in range(k):  # corner i: the fitted lines of edge i-1 and edge i cross
        m0, d0, m1, d1 = centres[i - 1], directions[i - 1], centres[i], directions[i]
        A = np.c_[d0, -d1]
        if abs(np.linalg.det(A)) < 1e-9:
            raise ValueError(f"the fitted edges {(i - 1) % k} and {i} are parallel: no corner between them")
        s0, _ = np.linalg.solve(A, m1 - m0)
        corners[i] = m0 + s0 * d0
    side = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
    z = p[:, 2]
    return PolygonFit(np.c_[corners, np.full(k, float(z.mean()))], side, rms, worst, ideal_worst,
                      float(np.ptp(z)), float(np.ptp(z[~near_corner])), _pitch_pp(pitch, p.shape[0]), counts, int(p.shape[0]))


def path_corners(path, start_world) -> np.ndarray:
    """The corners of a path of straight parts (a :class:`~xsarm_twist.core.task_paths.PathSequence`
    of lines, e.g. ``square_path``) that starts at ``start_world``.

    Args:
        path: The sequence; corner i is where part i starts.
        start_world: Where the path starts [m], shape (3,).

    Returns:
        Corners [m] in world, shape (k, 3), k = number of parts.
    """
    from xsarm_twist.core.task_paths import PathSequence

    if not isinstance(path, PathSequence):
        raise ValueError(f"path must be a PathSequence of lines, got {type(path).__name__}")
    p0 = np.asarray(start_world, dtype=float)
    if p0.shape != (3,) or not np.all(np.isfinite(p0)):
        raise ValueError(f"start_world must be finite with shape (3,) [m], got {p0.shape}")
    return np.vstack([p0 + path.displacement(float(t0))[:3] for t0 in path.starts])


def polygon_metrics(rec, phase: str, path, model: RobotModel | None = None,
                    corner_radius_m: float = 0.005) -> PolygonFit:
    """Fit the recorded gripper path of a phase to the straight edges of ``path``.

    The ideal corners are ``path``'s (:func:`path_corners`) from the first recorded point of
    the phase (where the arm was when the segment began).

    Args:
        rec: A :class:`~xsarm_twist.analysis.recording.Recording`.
        phase: The segment name (``square``).
        path: Its task path, e.g. ``dance.segments[i].twist.build_path()``.
        model: The robot model (default the PX100).
        corner_radius_m: As :func:`fit_polygon`.
    """
    ee = ee_path(rec, phase, model)
    return fit_polygon(ee.p_world, path_corners(path, ee.p_world[0]), ee.pitch, corner_radius_m)


@dataclass(frozen=True)
class StillPointFit:
    """How still a point stayed (while the pitch changed).

    Attributes:
        start_world: The first point [m], shape (3,).
        max_offset_m: Largest |p − p_first| [m].
        rms_offset_m: RMS of |p − p_first| [m].
        height_pp_m: Peak-to-peak of z [m].
        pitch_min_rad: Smallest pitch [rad] (NaN without pitch).
        pitch_max_rad: Largest pitch [rad] (NaN without pitch).
        n: Number of points.
    """

    start_world: np.ndarray
    max_offset_m: float
    rms_offset_m: float
    height_pp_m: float
    pitch_min_rad: float
    pitch_max_rad: float
    n: int

    def as_dict(self) -> dict:
        """Plain numbers for JSON (mm and rad)."""
        return {"start_m": self.start_world.tolist(), "max_offset_mm": 1e3 * self.max_offset_m,
                "rms_offset_mm": 1e3 * self.rms_offset_m, "height_pp_mm": 1e3 * self.height_pp_m,
                "pitch_min_rad": self.pitch_min_rad, "pitch_max_rad": self.pitch_max_rad, "n": self.n}


def fit_still_point(p_world, pitch=None) -> StillPointFit:
    """Measure how far points stray from the first one (a gripper point that should stay put).

    Args:
        p_world: Points [m], shape (N, 3), N >= 1.
        pitch: Optional pitch per point [rad], shape (N,).

    Raises:
        ValueError: wrong shapes or non-finite values.

    Example:
        >>> f = fit_still_point([[0.2, 0, 0.1], [0.2, 0.003, 0.1], [0.2, 0, 0.104]], [0.0, 0.3, -0.1])
        >>> round(1e3 * f.max_offset_m, 9), round(1e3 * f.height_pp_m, 9), f.pitch_max_rad
        (4.0, 4.0, 0.3)
    """
    p = _points(p_world, 1)
    r = np.linalg.norm(p - p[0], axis=1)
    if pitch is None:
        lo = hi = float("nan")
    else:
        th = np.asarray(pitch, dtype=float)
        if th.shape != (p.shape[0],) or not np.all(np.isfinite(th)):
            raise ValueError(f"pitch must be finite with shape ({p.shape[0]},) [rad], got {th.shape}")
        lo, hi = float(th.min()), float(th.max())
    return StillPointFit(p[0].copy(), float(r.max()), float(np.sqrt(np.mean(r * r))), float(np.ptp(p[:, 2])),
                         lo, hi, int(p.shape[0]))


def still_point_metrics(rec, phase: str = "nod", model: RobotModel | None = None) -> StillPointFit:
    """:func:`fit_still_point` of the recorded gripper path of a phase."""
    ee = ee_path(rec, phase, model)
    return fit_still_point(ee.p_world, ee.pitch)
