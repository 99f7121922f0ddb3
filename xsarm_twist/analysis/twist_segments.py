"""How a run's twist segments went: path error, desired vs recorded gripper path, commanded vs measured velocity.

A twist segment (``twist:`` in a dance file) is played by resolved rate: at every tick the
commander publishes what it asked for and how far it was from its reference
(:data:`xsarm_twist.core.contract.TWIST_DANCE_TOPICS`, read into
:class:`~xsarm_twist.analysis.recording.TwistCommands`). A phase of the recording is a twist
segment when such ticks were received during it. For each one :func:`twist_segments` gives:

- the path error statistics, from the recorded ``twist/path_error`` e_p = p_ref − p [m] and
  ``twist/pitch_error`` e_θ = θ_ref − θ [rad] (the commander's own numbers, not recomputed);
- the desired path x_ref = x_meas + e at each tick, where x_meas = (p, θ) is the pose the
  commander measured: forward kinematics of the newest joint state received before the tick. That
  is the reference the control law tracked, to rounding: the commander's reference starts at its
  first measured pose and integrates the dance's velocity from there, so neither the dance file
  alone (which lacks that start) nor the TF poses (capped at 20 Hz by the state publisher, so they
  usually lack the joint state the commander held) give it;
- the recorded gripper path, from /tf (:func:`~xsarm_twist.analysis.paths.ee_path`), and what
  shape the desired path has (:func:`path_kind`): a ``circle`` (then the circle fit of both,
  :func:`~xsarm_twist.analysis.paths.fit_circle`), a ``still point`` (the point held while only
  the pitch changed; then how far the recorded point strayed,
  :func:`~xsarm_twist.analysis.paths.fit_still_point`) or any other ``path`` (a square, a line);
  every segment, whatever its kind, gets the same description of both paths (length, extent,
  height and pitch peak-to-peak, start-to-end distance: :func:`describe_path`);
- the commanded task velocity (v_x, v_y, v_z of the ``ee_gripper_link`` origin in world, θ̇)
  against the measured one, differentiated from the TF poses (central differences on the
  stamps). Each command is held from its tick to the next, so it is compared with the measured
  velocity at the middle of that interval. The quantity is the gripper point's velocity ṗ, not
  the spatial twist's v_s (the velocity of the body point at the world origin): ṗ = v_s + ω × p.

A recording without twist-segment ticks (the handout's joint-space dance) has no twist segments,
and nothing here is computed for it. Units: m, rad, s; times in ``as_dict`` are seconds since the
recording's origin, like the phases of ``summary.json``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from xsarm_twist.analysis.metrics import phase_spans
from xsarm_twist.analysis.paths import CircleFit, EePath, StillPointFit, ee_path, fit_circle, fit_still_point
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.resolved_rate import task_pose

__all__ = ["TwistSegment", "twist_segments", "segment_summaries", "measured_task_velocity", "is_circle",
           "path_kind", "describe_path", "CIRCLE_TOLERANCE", "STILL_POINT_TOLERANCE_M", "PATH_KINDS"]

CIRCLE_TOLERANCE = 0.01
"""A desired path is a circle when its RMS radial deviation from the fitted horizontal circle is at
most this fraction of the radius and it sweeps at least half a turn. Its height and pitch
peak-to-peak are not part of the test: they are figures the report gives (a circle rebuilt from a
real-time recording varies in height by about a millimetre, from the joint state the rebuild has to
guess the commander held)."""

STILL_POINT_TOLERANCE_M = 1e-3
"""A desired path is a still point when no point of it is farther than this from its first [m]."""

PATH_KINDS = ("circle", "still point", "path")
"""What :func:`path_kind` calls a desired path."""


@dataclass(frozen=True)
class TwistSegment:
    """One twist segment of a run (see the module docstring).

    Attributes:
        name: The phase name (the dance segment's).
        start_ns: Reception time at which the phase began [ns].
        end_ns: Reception time at which it ended [ns].
        tick_stamps_ns: The commander's ticks [ns], shape (M,).
        commanded: Commanded (v_x, v_y, v_z [m/s] in world, θ̇ [rad/s]) per tick, shape (M, 4).
        path_error_world: e_p = p_ref − p [m] per tick, world, shape (M, 3).
        pitch_error: e_θ = θ_ref − θ [rad] per tick, shape (M,).
        desired: x_ref = (p_ref [m] world, θ_ref [rad]) per tick, shape (M, 4).
        measured: Measured (ṗ [m/s] world, θ̇ [rad/s]) at the middle of each tick's interval, from
            TF, shape (M, 4); NaN where the TF poses do not cover that instant.
        path: The recorded gripper path from /tf over the phase.
        kind: What the desired path is (one of :data:`PATH_KINDS`, :func:`path_kind`).
        circle: Circle fit of the recorded path when the desired path is a circle, else None.
        desired_circle: Circle fit of the desired path when it is a circle, else None.
        still_point: How still the recorded point stayed when the desired path is a still point, else None.
    """

    name: str
    start_ns: int
    end_ns: int
    tick_stamps_ns: np.ndarray
    commanded: np.ndarray
    path_error_world: np.ndarray
    pitch_error: np.ndarray
    desired: np.ndarray
    measured: np.ndarray
    path: EePath
    kind: str = "path"
    circle: CircleFit | None = None
    desired_circle: CircleFit | None = None
    still_point: StillPointFit | None = None

    def __len__(self) -> int:
        return int(self.tick_stamps_ns.shape[0])

    def as_dict(self, origin_ns: int) -> dict:
        """The ``summary["twist_segments"]`` entry: plain numbers in SI units (paths and fits in mm, rad).

        Every key is there for every kind of path: ``circle``, ``desired_circle`` and ``still_point``
        are None where they do not apply."""
        e = np.linalg.norm(self.path_error_world, axis=1)
        eth = np.abs(self.pitch_error)
        ok = np.all(np.isfinite(self.measured), axis=1)
        dv = np.linalg.norm(self.commanded[ok, :3] - self.measured[ok, :3], axis=1)
        dth = np.abs(self.commanded[ok, 3] - self.measured[ok, 3])

        def rms(x):
            return float(np.sqrt(np.mean(x * x))) if x.size else None

        def mx(x):
            return float(np.max(x)) if x.size else None

        out = {
            "name": self.name,
            "t_start": (self.start_ns - origin_ns) * 1e-9,
            "t_end": (self.end_ns - origin_ns) * 1e-9,
            "ticks": len(self),
            "rms_path_error_m": rms(e), "max_path_error_m": mx(e),
            "rms_pitch_error_rad": rms(eth), "max_pitch_error_rad": mx(eth),
            "compared_ticks": int(ok.sum()),
            "rms_twist_error": {"velocity_m_s": rms(dv), "pitch_rate_rad_s": rms(dth)},
            "max_twist_error": {"velocity_m_s": mx(dv), "pitch_rate_rad_s": mx(dth)},
            "rms_commanded_speed_m_s": rms(np.linalg.norm(self.commanded[:, :3], axis=1)),
        }
        ok_desired = np.all(np.isfinite(self.desired), axis=1)
        out["path"] = {"kind": self.kind,
                       "desired": describe_path(self.desired[ok_desired, :3], self.desired[ok_desired, 3]),
                       "recorded": describe_path(self.path.p_world, self.path.pitch)}
        out["circle"] = None if self.circle is None else self.circle.as_dict()
        out["desired_circle"] = None if self.desired_circle is None else self.desired_circle.as_dict()
        out["still_point"] = None if self.still_point is None else self.still_point.as_dict()
        return out


def measured_task_velocity(path: EePath, at_ns) -> np.ndarray:
    """The gripper point's velocity ṗ [m/s] in world and pitch rate θ̇ [rad/s] from TF poses.

    Central differences on the (possibly uneven) stamps (second order inside, first order at the
    ends; ``numpy.gradient``), linearly interpolated to ``at_ns``; NaN outside the poses' span.

    Args:
        path: Poses with at least two stamps.
        at_ns: Instants [ns], shape (M,).

    Returns:
        (ṗ_x, ṗ_y, ṗ_z, θ̇), shape (M, 4).

    Raises:
        ValueError: fewer than two poses.
    """
    t = (path.stamps_ns - path.stamps_ns[0]) * 1e-9
    if t.shape[0] < 2:
        raise ValueError(f"need at least 2 poses to differentiate, got {t.shape[0]}")
    x = np.c_[path.p_world, np.unwrap(path.pitch)]
    xd = np.gradient(x, t, axis=0)
    at = (np.asarray(at_ns, dtype=np.int64) - path.stamps_ns[0]) * 1e-9
    out = np.column_stack([np.interp(at, t, xd[:, c], left=np.nan, right=np.nan) for c in range(4)])
    return out.reshape(at.shape[0], 4)


def is_circle(fit: CircleFit, tolerance: float = CIRCLE_TOLERANCE) -> bool:
    """Whether a fit describes a circle (see :data:`CIRCLE_TOLERANCE`)."""
    r = fit.radius_m
    return (math.isfinite(r) and r > 0.0 and fit.rms_radial_m <= tolerance * r and abs(fit.turn_rad) >= math.pi)


def describe_path(p_world, pitch) -> dict:
    """What any path is, whatever its shape: its length, extent, height and pitch peak-to-peak and how far
    it ends from where it started (mm, rad; None for an empty path).

    Args:
        p_world: Points [m], shape (N, 3), in order.
        pitch: Pitch per point [rad], shape (N,).

    Example:
        >>> d = describe_path([[0.2, 0, 0.1], [0.23, 0.04, 0.1], [0.2, 0, 0.1]], [0.0, 0.1, 0.0])
        >>> round(d["length_mm"], 9), [round(x, 9) for x in d["extent_mm"]], round(d["start_to_end_mm"], 9)
        (100.0, [30.0, 40.0, 0.0], 0.0)
    """
    p = np.asarray(p_world, dtype=float).reshape(-1, 3)
    th = np.asarray(pitch, dtype=float).reshape(-1)
    if not p.shape[0]:
        return {"points": 0, "length_mm": None, "extent_mm": None, "height_pp_mm": None, "pitch_pp_rad": None,
                "start_to_end_mm": None}
    return {"points": int(p.shape[0]), "length_mm": 1e3 * float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))),
            "extent_mm": (1e3 * np.ptp(p, axis=0)).tolist(), "height_pp_mm": 1e3 * float(np.ptp(p[:, 2])),
            "pitch_pp_rad": float(np.ptp(np.unwrap(th))) if th.size else None,
            "start_to_end_mm": 1e3 * float(np.linalg.norm(p[-1] - p[0]))}


def path_kind(desired: np.ndarray) -> tuple[str, CircleFit | None]:
    """What a desired path (x_ref per tick, shape (M, 4): p [m] in world, θ [rad]) is: ``"still point"``
    when the point stays within :data:`STILL_POINT_TOLERANCE_M` of its first position, ``"circle"`` when
    it fits one (:func:`is_circle`), else ``"path"``; with the circle fit when it is a circle.
    Rows that are not finite (before the first joint state) are left out."""
    x = np.asarray(desired, dtype=float)
    x = x[np.all(np.isfinite(x), axis=1)]
    if x.shape[0] and float(np.max(np.linalg.norm(x[:, :3] - x[0, :3], axis=1))) <= STILL_POINT_TOLERANCE_M:
        return "still point", None
    if x.shape[0] >= 3:
        fit = _fit_or_none(x[:, :3], x[:, 3])
        if fit is not None and is_circle(fit):
            return "circle", fit
    return "path", None


def _fit_or_none(p: np.ndarray, pitch: np.ndarray | None = None) -> CircleFit | None:
    try:
        return fit_circle(p, pitch)
    except ValueError:  # a straight line, a point: not a circle
        return None


def twist_segments(rec, model: RobotModel | None = None) -> list[TwistSegment]:
    """The twist segments of a recording (see the module docstring), in the order they ran.

    Args:
        rec: A :class:`~xsarm_twist.analysis.recording.Recording`.
        model: The robot (default the PX100).

    Returns:
        One :class:`TwistSegment` per phase span during which twist ticks were received; an empty
        list (at no cost) when the recording has none.

    Raises:
        KeyError: the joint states lack a joint of the model.
    """
    tc = rec.twist_commands
    if tc is None or not len(tc):
        return []
    model = model or px100_model()
    js = rec.joint_states.select(model.joint_names)
    order = np.argsort(js.log_ns, kind="stable")
    js_log, js_q = js.log_ns[order], js.position[order]
    period_ns = int(np.median(np.diff(tc.stamps_ns))) if len(tc) > 1 else 0
    out = []
    for name, lo, hi in phase_spans(rec.phases, rec.start_ns, rec.end_ns):
        sel = (tc.log_ns >= lo) & (tc.log_ns < hi)
        if not np.any(sel):
            continue
        stamps, log = tc.stamps_ns[sel], tc.log_ns[sel]
        e_p, e_th, cmd = tc.path_error_world[sel], tc.pitch_error[sel], tc.task_velocity[sel]
        # the commander's measurement: the newest joint state received before the tick
        idx = np.searchsorted(js_log, log, side="left") - 1
        have = idx >= 0
        x_meas = np.full((idx.shape[0], 4), np.nan)
        for k in np.flatnonzero(have):
            x_meas[k] = task_pose(model, js_q[idx[k]])
        desired = x_meas + np.c_[e_p, e_th]
        path = ee_path(rec, model=model, span_ns=(lo, hi))
        # the velocity around the phase's edges needs the poses just outside it
        wide = ee_path(rec, model=model, span_ns=(lo - 2 * max(period_ns, 1), hi + 2 * max(period_ns, 1))) \
            if path.stamps_ns.shape[0] >= 1 else path
        measured = (measured_task_velocity(wide, stamps + period_ns // 2) if wide.stamps_ns.shape[0] >= 2
                    else np.full((stamps.shape[0], 4), np.nan))
        kind, desired_circle = path_kind(desired)
        circle = still = None
        if kind == "circle" and path.stamps_ns.shape[0] >= 3:
            circle = _fit_or_none(path.p_world, path.pitch)
        if kind == "still point":
            still = fit_still_point(path.p_world, path.pitch)
        out.append(TwistSegment(name, int(lo), int(hi), stamps, cmd, e_p, e_th, desired, measured, path,
                                kind, circle, desired_circle, still))
    return out


def segment_summaries(segments: list[TwistSegment], origin_ns: int) -> list[dict]:
    """``summary["twist_segments"]``: :meth:`TwistSegment.as_dict` of each."""
    return [s.as_dict(origin_ns) for s in segments]
