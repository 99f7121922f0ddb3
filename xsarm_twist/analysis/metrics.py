"""Error metrics of a measured-vs-Jacobian twist series, overall and per dance phase.

All twists (ω, v) in world coordinates. For each span of samples:

- ``rms_error_angular`` = sqrt(mean |ω_meas − ω_jac|²) [rad/s], ``rms_error_linear`` likewise [m/s];
- ``max_error_angular`` / ``max_error_linear``: the largest norm [rad/s] / [m/s];
- ``rms_twist_angular`` / ``rms_twist_linear``: RMS norm of the Jacobian twist, the scale the
  error is judged against;
- ``relative_error_angular`` = rms_error / rms_twist (None when the arm is still: a relative
  error of a zero twist means nothing).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from xsarm_twist.core.lie import ANG, LIN

#: Below these RMS twist norms a span counts as "still" and gets no relative error.
STILL_ANGULAR = 1e-3  # [rad/s]
STILL_LINEAR = 1e-4  # [m/s]


@dataclass
class TwistSeries:
    """Time series of comparisons, one row per sample.

    Attributes:
        stamps_ns: Instants [ns], shape (N,).
        V_measured: (N, 6) [rad/s, m/s]. V_jacobian: (N, 6). error: (N, 6) = measured − jacobian.
        q, qdot: (N, n) joint positions [rad] and velocities [rad/s] used for the Jacobian.
        contributions: (N, n, 6) per-joint shares of the Jacobian twist.
        p_dot: (N, 3) end-effector point velocity [m/s]. straight_arm_distance: (N,) [rad].
    """

    stamps_ns: np.ndarray
    V_measured: np.ndarray
    V_jacobian: np.ndarray
    error: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    contributions: np.ndarray
    p_dot: np.ndarray
    straight_arm_distance: np.ndarray
    estimator: str = ""
    qdot_source: str = ""

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    @classmethod
    def from_comparisons(cls, comparisons: Sequence, estimator: str = "", qdot_source: str = "") -> TwistSeries:
        n = len(comparisons)
        if n == 0:
            return cls.empty(estimator=estimator)
        return cls(
            stamps_ns=np.array([c.stamp_ns for c in comparisons], dtype=np.int64),
            V_measured=np.array([c.V_measured_world for c in comparisons]),
            V_jacobian=np.array([c.V_jacobian_world for c in comparisons]),
            error=np.array([c.error_world for c in comparisons]),
            q=np.array([c.q for c in comparisons]),
            qdot=np.array([c.qdot for c in comparisons]),
            contributions=np.array([c.contributions_world for c in comparisons]),
            p_dot=np.array([c.p_dot_world for c in comparisons]),
            straight_arm_distance=np.array([c.straight_arm_distance for c in comparisons]),
            estimator=estimator,
            qdot_source=qdot_source or comparisons[0].qdot_source,
        )

    @classmethod
    def empty(cls, n_joints: int = 4, estimator: str = "") -> TwistSeries:
        z6 = np.zeros((0, 6))
        return cls(np.zeros(0, dtype=np.int64), z6, z6, z6, np.zeros((0, n_joints)), np.zeros((0, n_joints)),
                   np.zeros((0, n_joints, 6)), np.zeros((0, 3)), np.zeros(0), estimator)

    def select(self, mask: np.ndarray) -> TwistSeries:
        return TwistSeries(
            self.stamps_ns[mask], self.V_measured[mask], self.V_jacobian[mask], self.error[mask], self.q[mask],
            self.qdot[mask], self.contributions[mask], self.p_dot[mask], self.straight_arm_distance[mask],
            self.estimator, self.qdot_source,
        )


def format_percent(x, digits: int = 3, sep: str = "") -> str:
    """A relative error as a percentage for tables: ``—`` when undefined, ``<0.001%`` when below it."""
    if x is None or not np.isfinite(x):
        return "—"
    return f"<0.001{sep}%" if abs(x) < 1e-5 else f"{100 * x:.{digits}g}{sep}%"


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(x * x, axis=-1)))) if x.size else float("nan")


def _max(x: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(x, axis=-1))) if x.size else float("nan")


def span_metrics(series: TwistSeries, name: str, t_start: float, t_end: float) -> dict:
    """Metrics of one span of samples (times in seconds since the recording's origin)."""
    e, V = series.error, series.V_jacobian
    out = {
        "name": name,
        "t_start": float(t_start),
        "t_end": float(t_end),
        "samples": len(series),
        "rms_error_angular": _rms(e[:, ANG]),
        "rms_error_linear": _rms(e[:, LIN]),
        "max_error_angular": _max(e[:, ANG]),
        "max_error_linear": _max(e[:, LIN]),
        "rms_twist_angular": _rms(V[:, ANG]),
        "rms_twist_linear": _rms(V[:, LIN]),
    }
    for part, still in (("angular", STILL_ANGULAR), ("linear", STILL_LINEAR)):
        scale = out[f"rms_twist_{part}"]
        rel = out[f"rms_error_{part}"] / scale if len(series) and scale > still else None
        out[f"relative_error_{part}"] = rel
    return out


def phase_spans(phases: Sequence[tuple[int, str]], t_first_ns: int, t_last_ns: int) -> list[tuple[str, int, int]]:
    """Turn phase-change events ``(time_ns, name)`` into ``(name, start_ns, end_ns)`` spans.

    Time before the first event is ``before``; the ``done`` marker and anything after it is
    ``after``. Spans are half-open ``[start, end)``; the last one is closed at ``t_last_ns``.
    """
    spans = []
    events = sorted(phases)
    if not events:
        return [("all", t_first_ns, t_last_ns)]
    if t_first_ns < events[0][0]:
        spans.append(("before", t_first_ns, events[0][0]))
    for k, (t, name) in enumerate(events):
        end = events[k + 1][0] if k + 1 < len(events) else max(t_last_ns, t)
        spans.append(("after" if name == "done" else name, t, end))
    return spans


def summarize(series: TwistSeries, phases: Sequence[tuple[int, str]], origin_ns: int) -> dict:
    """Per-phase and overall metrics. ``origin_ns`` is the time reported as t = 0.

    Returns:
        ``{"phases": [span metrics...], "overall": span metrics}``; the overall span covers the
        dance itself (from the first phase event to the ``done`` marker) when phases are given.
    """
    stamps = series.stamps_ns
    t_first = int(stamps[0]) if len(series) else origin_ns
    t_last = int(stamps[-1]) + 1 if len(series) else origin_ns
    spans = phase_spans(phases, t_first, t_last)
    out_phases = []
    for name, a, b in spans:
        last = (name, a, b) == spans[-1]
        mask = (stamps >= a) & ((stamps <= b) if last else (stamps < b))
        if name in ("before",) and not mask.any():
            continue
        out_phases.append(span_metrics(series.select(mask), name, (a - origin_ns) * 1e-9, (b - origin_ns) * 1e-9))
    dance = [(n, a, b) for n, a, b in spans if n not in ("before", "after")]
    if dance:
        a, b = dance[0][1], dance[-1][2]
        mask = (stamps >= a) & (stamps < b)
        overall = span_metrics(series.select(mask), "overall", (a - origin_ns) * 1e-9, (b - origin_ns) * 1e-9)
    else:
        overall = span_metrics(series, "overall", (t_first - origin_ns) * 1e-9, (t_last - origin_ns) * 1e-9)
    return {"phases": out_phases, "overall": overall}
