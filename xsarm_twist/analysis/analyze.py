"""Analyse a recording: the demo's ``summary.json`` contract plus every estimator and the timing.

:func:`analyze_recording` runs :func:`~xsarm_twist.analysis.evaluate.build_summary` (so its
``phases``, ``overall`` and ``baseline_classroom`` equal the demo's to the last bit for the same
estimator and q̇ source), then replays the same messages through every estimator of
:data:`~xsarm_twist.core.estimators.ESTIMATORS` (event-driven, dt from the stamps) and adds:

- ``estimators``: the overall metrics of each, plus ``classroom_timer`` (= ``baseline_classroom``,
  the handout's 10 Hz timer with a fixed 0.1 s);
- ``qdot_sources``: the main estimator's overall metrics with q̇ from the joint positions and,
  when the joint states carry them, from the reported velocities;
- ``timing``: the stream rates and the classroom window factors of
  :func:`~xsarm_twist.analysis.timing.stream_timing`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from xsarm_twist.analysis.evaluate import build_summary, events_from_recording, replay
from xsarm_twist.analysis.metrics import STILL_ANGULAR, STILL_LINEAR, TwistSeries, summarize
from xsarm_twist.analysis.recording import RecordingError
from xsarm_twist.analysis.timing import stream_timing
from xsarm_twist.core.comparison import DEFAULT_QDOT_SOURCE, QDOT_SOURCES
from xsarm_twist.core.estimators import ESTIMATORS
from xsarm_twist.core.model import RobotModel, px100_model

__all__ = ["DEFAULT_QDOT_SOURCE", "ESTIMATOR_DESCRIPTIONS", "Analysis", "analyze_recording", "estimator_overview",
           "qdot_source_overview", "known_qdot_overalls", "default_estimator", "default_qdot_source", "pooled_overall",
           "replay_many"]

ESTIMATOR_DESCRIPTIONS = {
    "log_midpoint": "log(T_k T_{k-1}^-1)/dt stamped at the interval midpoint, dt from the stamps (order 2)",
    "midpoint_inverse": "(T_k - T_{k-1})/dt ((T_k + T_{k-1})/2)^-1 at the midpoint (order 2)",
    "central": "(T_{k+1} - T_{k-1})/(t_{k+1} - t_{k-1}) T_k^-1 stamped at t_k (order 2)",
    "classroom": "(T_k - T_{k-1})/dt T_k^-1 stamped at t_k, on every TF sample, dt from the stamps (order 1)",
    "classroom_timer": "the handout's node: 10 Hz timer, latest transform, fixed dt = 0.1 s (baseline_classroom)",
}


@dataclass
class Analysis:
    """The result of :func:`analyze_recording`.

    Attributes:
        summary: The ``summary.json`` dict.
        series: ``{estimator: main series, "classroom_timer": timer baseline}`` as from build_summary
            (what :func:`~xsarm_twist.analysis.report.write_report` takes).
        by_estimator: Event-driven replays per estimator name of ESTIMATORS.
    """

    summary: dict
    series: dict[str, TwistSeries]
    by_estimator: dict[str, TwistSeries] = field(default_factory=dict)


def default_estimator(rec) -> str:
    """The estimator the recording's monitor ran (metadata), else ``log_midpoint``."""
    e = rec.metadata.get("estimator", "")
    return e if e in ESTIMATORS else "log_midpoint"


def default_qdot_source(rec) -> str:
    """The q̇ source the recording's monitor used (metadata), else :data:`DEFAULT_QDOT_SOURCE`."""
    s = rec.metadata.get("qdot_source", "")
    return s if s in QDOT_SOURCES else DEFAULT_QDOT_SOURCE


def _frames(rec) -> str:
    pairs = sorted({f"{it.parent} -> {it.child}" for _, items in rec.tf_static + rec.tf for it in items})
    return "; ".join(pairs[:12]) + (" ..." if len(pairs) > 12 else "") if pairs else "none"


def replay_many(events, model: RobotModel, estimators, qdot_source: str = DEFAULT_QDOT_SOURCE
                ) -> dict[str, TwistSeries]:
    """:func:`~xsarm_twist.analysis.evaluate.replay` for several estimators on the same messages.

    Each estimator runs the one monitor (:class:`~xsarm_twist.core.monitor.TwistMonitor`) over
    the events, as the live node would: there is no second replay loop to keep equal to it.

    Args:
        events: Merged events from :func:`~xsarm_twist.analysis.evaluate.events_from_recording`.
        model: The robot.
        estimators: Names from :data:`~xsarm_twist.core.estimators.ESTIMATORS`.
        qdot_source: For the Jacobian side.

    Returns:
        ``{estimator: series}``.
    """
    events = list(events)
    return {n: replay(events, model, n, qdot_source) for n in dict.fromkeys(estimators)}


def estimator_overview(rec, qdot_source: str, model: RobotModel | None = None, events=None,
                       known: dict[str, TwistSeries] | None = None, baseline: dict | None = None
                       ) -> tuple[dict, dict[str, TwistSeries]]:
    """Overall metrics of every estimator on the same messages.

    Args:
        rec: The recording.
        qdot_source: For the Jacobian side of every replay.
        model: The robot (default PX100).
        events: Pre-merged events (computed when None).
        known: Already replayed series by estimator name (reused, not recomputed).
        baseline: ``baseline_classroom`` of the summary, reported as ``classroom_timer``.

    Returns:
        (block, series by estimator).
    """
    model = model or px100_model()
    events = events if events is not None else events_from_recording(rec, model)
    out, series = {}, {}
    todo = [n for n in ESTIMATORS if (known or {}).get(n) is None]
    fresh = replay_many(events, model, todo, qdot_source) if todo else {}
    for name in ESTIMATORS:
        s = (known or {}).get(name)
        if s is None:
            s = fresh[name]
        series[name] = s
        overall = summarize(s, list(rec.phases), rec.origin_ns)["overall"]
        out[name] = {**overall, "description": ESTIMATOR_DESCRIPTIONS[name]}
    if baseline is not None:
        out["classroom_timer"] = {k: v for k, v in baseline.items() if k != "phases"}
        out["classroom_timer"]["description"] = ESTIMATOR_DESCRIPTIONS["classroom_timer"]
    return out, series


def qdot_source_overview(rec, estimator: str, model: RobotModel | None = None, events=None,
                         known: dict[str, dict] | None = None) -> dict:
    """Overall metrics of ``estimator`` with q̇ from positions and (if present) measured velocities.

    Args:
        known: Overall metrics already computed, by q̇ source (not recomputed).
    """
    model = model or px100_model()
    sources = ["positions"] + (["measured"] if rec.joint_states.velocity is not None else [])
    out = {}
    for src in sources:
        if known and src in known:
            out[src] = known[src]
            continue
        if events is None:
            events = events_from_recording(rec, model)
        out[src] = summarize(replay(events, model, estimator, src), list(rec.phases), rec.origin_ns)["overall"]
    return out


def known_qdot_overalls(summary: dict) -> dict[str, dict]:
    """The overall metrics per q̇ source that a build_summary dict already holds."""
    known = {}
    if summary.get("qdot_source") in ("positions", "measured"):
        known[summary["qdot_source"]] = summary["overall"]
    if "with_reported_velocities" in summary:
        known["measured"] = summary["with_reported_velocities"]
    return known


def analyze_recording(rec, estimator: str | None = None, qdot_source: str | None = None,
                      profile: str | None = None, model: RobotModel | None = None) -> Analysis:
    """Analyse a recording (see the module docstring).

    Args:
        rec: A :class:`~xsarm_twist.analysis.recording.Recording`.
        estimator: Main estimator (default: the recording's, else ``log_midpoint``).
        qdot_source: ``positions``, ``measured`` or ``auto`` (default: the recording's, else positions).
        profile: Label for ``summary["profile"]`` (default: the recording's metadata).
        model: The robot (default PX100).

    Raises:
        ValueError: an unknown estimator or q̇ source, or joints missing from the joint states.
        RecordingError: the messages give no comparison at all (e.g. no TF path world → ee).
    """
    model = model or px100_model()
    estimator = estimator or default_estimator(rec)
    qdot_source = qdot_source or default_qdot_source(rec)
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}; choose from {list(ESTIMATORS)}")
    if qdot_source not in QDOT_SOURCES:
        raise ValueError(f"unknown qdot source {qdot_source!r}; choose from {list(QDOT_SOURCES)}")
    if qdot_source == "measured" and rec.joint_states.velocity is None:
        raise ValueError(f"{rec.path}: the joint states carry no velocities (the Interbotix simulator sends none); "
                         "use qdot source 'positions' or 'auto'")
    summary, series = build_summary(rec, estimator=estimator, qdot_source=qdot_source, profile=profile, model=model)
    main = series[estimator]
    if not len(main):
        raise RecordingError(
            f"{rec.path}: no comparisons: the TF messages never give {model.world_frame} -> {model.ee_frame} "
            f"while joint states cover it (is /tf_static missing?); transforms present: {_frames(rec)}")
    events = events_from_recording(rec, model)
    block, by_estimator = estimator_overview(rec, qdot_source, model, events, known={estimator: main},
                                             baseline=summary["baseline_classroom"])
    summary["estimators"] = block
    summary["qdot_sources"] = {"estimator": estimator,
                               **qdot_source_overview(rec, estimator, model, events, known_qdot_overalls(summary))}
    summary["timing"] = stream_timing(rec, model)
    summary["warnings"] = list(rec.warnings)
    summary["truncated"] = bool(rec.truncated)
    return Analysis(summary, series, by_estimator)


def pooled_overall(overalls: list[dict], name: str = "all runs") -> dict:
    """Pool the overall metrics of several runs as if their comparisons were one series.

    RMS values combine as sqrt(Σ nᵢ rmsᵢ² / Σ nᵢ) (errors and twists alike), maxima as the
    maximum; the relative errors are the pooled RMS error over the pooled RMS twist (None where
    the pooled motion is "still", as for one run). Runs with no comparisons add nothing.

    Args:
        overalls: ``summary["overall"]`` dicts (``samples``, ``rms_*``, ``max_*`` in [rad/s], [m/s]).
        name: The ``name`` of the result.

    Returns:
        A dict with the same keys as an overall block (without ``t_start``/``t_end``) and ``runs``.

    Raises:
        ValueError: ``overalls`` is empty.
    """
    if not overalls:
        raise ValueError("pooled_overall: no runs given")
    used = [o for o in overalls if o.get("samples")]
    n = sum(int(o["samples"]) for o in used)
    out: dict = {"name": name, "runs": len(overalls), "samples": n}

    def rms(key: str):
        vals = [(int(o["samples"]), o.get(key)) for o in used]
        if n == 0 or any(v is None or not math.isfinite(v) for _, v in vals):
            return None
        return math.sqrt(sum(k * v * v for k, v in vals) / n)

    for part, still in (("angular", STILL_ANGULAR), ("linear", STILL_LINEAR)):
        e, t = rms(f"rms_error_{part}"), rms(f"rms_twist_{part}")
        maxima = [o.get(f"max_error_{part}") for o in used if o.get(f"max_error_{part}") is not None]
        out[f"rms_error_{part}"] = e
        out[f"max_error_{part}"] = max(maxima) if maxima else None
        out[f"rms_twist_{part}"] = t
        out[f"relative_error_{part}"] = e / t if e is not None and t is not None and t > still else None
    return out
