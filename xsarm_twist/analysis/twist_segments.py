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
- the recorded gripper path, from /tf (:func:`~xsarm_twist.analysis.paths.ee_path`), and when
  the desired path is a horizontal circle the fit of both (:func:`~xsarm_twist.analysis.paths.fit_circle`);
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
from xsarm_twist.analysis.paths import CircleFit, EePath, ee_path, fit_circle
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.resolved_rate import task_pose

__all__ = ["TwistSegment", "twist_segments", "segment_summaries", "measured_task_velocity", "is_circle",
           "CIRCLE_TOLERANCE"]

CIRCLE_TOLERANCE = 0.01
"""A desired path is a horizontal circle when its RMS radial deviation and its height peak-to-peak
are at most this fraction of the fitted radius and it sweeps at least half a turn."""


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
        circle: Circle fit of the recorded path when the desired path is a circle, else None.
        desired_circle: Circle fit of the desired path when it is a circle, else None.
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
    circle: CircleFit | None = None
    desired_circle: CircleFit | None = None

    def __len__(self) -> int:
        return int(self.tick_stamps_ns.shape[0])

    def as_dict(self, origin_ns: int) -> dict:
        """The ``summary["twist_segments"]`` entry: plain numbers in SI units (circles in mm, rad)."""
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
        if self.circle is not None:
            out["circle"] = self.circle.as_dict()
        if self.desired_circle is not None:
            out["desired_circle"] = self.desired_circle.as_dict()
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
    """Whether a fit describes a horizontal circle (see :data:`CIRCLE_TOLERANCE`)."""
    r = fit.radius_m
    return (math.isfinite(r) and r > 0.0 and fit.rms_radial_m <= tolerance * r
            and fit.height_pp_m <= tolerance * r and abs(fit.turn_rad) >= math.pi)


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
        circle = desired_circle = None
        ok = np.all(np.isfinite(desired), axis=1)
        if ok.sum() >= 3:
            fit = _fit_or_none(desired[ok, :3], desired[ok, 3])
            if fit is not None and is_circle(fit):
                desired_circle = fit
                if path.stamps_ns.shape[0] >= 3:
                    circle = _fit_or_none(path.p_world, path.pitch)
        out.append(TwistSegment(name, int(lo), int(hi), stamps, cmd, e_p, e_th, desired, measured, path,
                                circle, desired_circle))
    return out


def segment_summaries(segments: list[TwistSegment], origin_ns: int) -> list[dict]:
    """``summary["twist_segments"]``: :meth:`TwistSegment.as_dict` of each."""
    return [s.as_dict(origin_ns) for s in segments]
