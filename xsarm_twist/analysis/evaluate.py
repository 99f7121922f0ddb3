"""Re-evaluate a recording: replay joint states and TF through the monitor's own computation.

The live twist monitor and this replay share :class:`~xsarm_twist.core.comparison.TwistComparator`
and :class:`~xsarm_twist.core.tf_graph.TfGraph` (pure Python), and the replay feeds messages in the
order they were logged, so the offline numbers equal the live ones. Any estimator can be applied to
the same data, including the handout's classroom method (10 Hz timer on the log clock, latest
transform, fixed 0.1 s).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from xsarm_twist.analysis.metrics import TwistSeries, summarize
from xsarm_twist.core.comparison import Comparison
from xsarm_twist.core.estimators import ESTIMATORS
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.monitor import (
    CLASSROOM_PERIOD_S,
    CLASSROOM_TIMER,
    DEFAULT_ESTIMATOR,
    WORLD_FRAME,
    JointSample,
    TwistMonitor,
    base_frame_of,
    ee_frame_of,
)

#: The event kinds, in the order they go at equal log times (a state publisher's TF is computed
#: from the joint state logged with it; /tf_static goes before everything, see below).
JOINT_STATE, TF_STATIC, TF = "js", "tf_static", "tf"


@dataclass(frozen=True)
class Event:
    """One logged message: ``kind`` is ``js`` (payload a :class:`~xsarm_twist.core.monitor.JointSample`
    in the model's joint order), ``tf`` or ``tf_static`` (payload: list of TransformItem)."""

    log_ns: int
    kind: str
    payload: object


def events_from_recording(rec, model: RobotModel) -> list[Event]:
    """Merge a :class:`~xsarm_twist.analysis.recording.Recording`'s joint states and TF by log time.

    Joint states are mapped to the model's joints by name; at equal log times joint states go first
    (a state publisher's TF is computed from the joint state logged with it). Static transforms go
    before everything: ``/tf_static`` is latched and holds at all times, but a recorder may log it
    late (transient-local history arrives only once discovery completes).
    """
    js = rec.joint_states
    names = list(js.names)
    missing = [n for n in model.joint_names if n not in names]
    if missing:
        raise ValueError(f"{rec.path}: joint states lack joints {missing} (have {names})")
    idx = [names.index(n) for n in model.joint_names]
    events: list[tuple[int, int, Event]] = []
    for k in range(len(js.stamps_ns)):
        q = js.position[k, idx]
        qdot = None if js.velocity is None else js.velocity[k, idx]
        if not np.all(np.isfinite(q)) or (qdot is not None and not np.all(np.isfinite(qdot))):
            continue
        log = int(js.log_ns[k])
        events.append((log, 0, Event(log, JOINT_STATE, JointSample(int(js.stamps_ns[k]), q, qdot))))
    for log, items in rec.tf_static:
        events.append((-1, 1, Event(int(log), TF_STATIC, list(items))))
    for log, items in rec.tf:
        events.append((int(log), 2, Event(int(log), TF, list(items))))
    events.sort(key=lambda e: (e[0], e[1]))
    return [e for _, _, e in events]


def feed(monitor: TwistMonitor, ev: Event) -> list[Comparison]:
    """Give one logged message to the monitor, with its log time as the receiver's clock."""
    if ev.kind == JOINT_STATE:
        step = monitor.add_joint_state(ev.payload, ev.log_ns)
    elif ev.kind in (TF, TF_STATIC):
        step = monitor.add_tf(ev.payload, ev.log_ns, static=ev.kind == TF_STATIC)
    else:
        raise ValueError(f"unknown event kind {ev.kind!r}")
    return step.comparisons


def timeline(events: Sequence[Event], period_ns: int | None = None) -> Iterator[tuple[int, Event | None]]:
    """The logged messages in order, with the ticks of a timer of ``period_ns`` on the log clock.

    Yields ``(log_ns, event)`` for each message and ``(tick_ns, None)`` for each tick. The timer
    first fires at the first ``/tf`` message's log time, fires before every message logged after
    its time, then at least once more after the last message and up to one period after the last
    ``/tf`` message. Without a period (or without ``/tf``) there are no ticks.
    """
    tf_logs = [e.log_ns for e in events if e.kind == TF]
    if period_ns is None or not tf_logs:
        for ev in events:
            yield ev.log_ns, ev
        return
    tick = tf_logs[0]
    for ev in events:
        while ev.log_ns > tick:
            yield tick, None
            tick += period_ns
        yield ev.log_ns, ev
    while True:
        yield tick, None
        tick += period_ns
        if tick > tf_logs[-1] + period_ns:
            return


def run_monitor(monitor: TwistMonitor, events: Sequence[Event]) -> list[Comparison]:
    """Every comparison of ``monitor`` over logged messages, in the order they were completed.

    In classroom mode the monitor's timer runs on the log clock (:func:`timeline`).
    """
    period_ns = int(round(monitor.comparator.period_s * 1e9)) if monitor.classroom else None
    out: list[Comparison] = []
    for now_ns, ev in timeline(events, period_ns):
        out.extend(monitor.tick(now_ns).comparisons if ev is None else feed(monitor, ev))
    return out


def replay(
    events: Iterable[Event],
    model: RobotModel | None = None,
    estimator: str = DEFAULT_ESTIMATOR,
    qdot_source: str = "positions",
    world_frame: str = WORLD_FRAME,
    ee_frame: str = ee_frame_of(),
    base_frame: str = base_frame_of(),
) -> TwistSeries:
    """Run the event-driven monitor over logged messages; return its comparisons by stamp.

    ``estimator="classroom"`` applies the classroom formula to every pose sample; the handout's
    timer method (``classroom_timer``) is :func:`replay_classroom`.
    """
    if estimator not in ESTIMATORS:
        raise ValueError(f"replay runs an event-driven estimator, one of {ESTIMATORS}, got {estimator!r} "
                         f"(the handout's timer method is replay_classroom)")
    model = model or px100_model()
    monitor = TwistMonitor(model, estimator, qdot_source, world_frame=world_frame, ee_frame=ee_frame,
                           base_frame=base_frame)
    out = run_monitor(monitor, list(events))
    out.sort(key=lambda c: c.stamp_ns)
    return TwistSeries.from_comparisons(out, estimator=estimator, qdot_source=qdot_source)


def replay_classroom(
    events: Sequence[Event],
    model: RobotModel | None = None,
    period_s: float = CLASSROOM_PERIOD_S,
    world_frame: str = WORLD_FRAME,
    ee_frame: str = ee_frame_of(),
    base_frame: str = base_frame_of(),
) -> TwistSeries:
    """The handout's method on the same messages: a timer every ``period_s`` of log time takes the
    latest transform and the latest joint state, differences against the previous tick with a fixed
    dt and multiplies by ``T_k⁻¹``; the Jacobian uses the latest joint state (its velocities, or the
    secant of its last two positions when it has none)."""
    model = model or px100_model()
    monitor = TwistMonitor(model, CLASSROOM_TIMER, world_frame=world_frame, ee_frame=ee_frame,
                           base_frame=base_frame, classroom_period_s=period_s)
    out = run_monitor(monitor, list(events))
    if not out:
        return TwistSeries.empty(model.n, CLASSROOM_TIMER)
    return TwistSeries.from_comparisons(out, estimator=CLASSROOM_TIMER, qdot_source="measured")


#: An RMS twist error below this [rad/s, m/s] is float64 rounding, not a measurement: the twist
#: chain (FK, log, Jacobian) is a few hundred operations on values of order 1, whose rounding is
#: about 1e-13; a ratio with such an error is a ratio of round-off (issue 19: "64014328678468×").
NUMERICAL_FLOOR = 1e-10


def improvement(baseline_rms, ours_rms) -> float | None:
    """``baseline_rms / ours_rms``, or None unless both are finite and above :data:`NUMERICAL_FLOOR`."""
    ok = all(isinstance(x, (int, float)) and math.isfinite(x) and x > NUMERICAL_FLOOR
             for x in (baseline_rms, ours_rms))
    return float(baseline_rms) / float(ours_rms) if ok else None


def build_summary(rec, estimator: str = DEFAULT_ESTIMATOR, qdot_source: str = "positions", profile: str | None = None,
                  model: RobotModel | None = None) -> tuple[dict, dict[str, TwistSeries]]:
    """The ``summary.json`` contract for a recording, and the series behind it.

    Returns:
        (summary, series) where series maps ``estimator`` and ``classroom_timer`` to their TwistSeries.
    """
    model = model or px100_model()
    events = events_from_recording(rec, model)
    main = replay(events, model, estimator, qdot_source)
    classroom = replay_classroom(events, model)
    origin = rec.origin_ns
    phases = list(rec.phases)
    s_main = summarize(main, phases, origin)
    s_class = summarize(classroom, phases, origin)
    summary = {
        "source": str(rec.path),
        "profile": profile or rec.metadata.get("profile", "unknown"),
        "estimator": estimator,
        "qdot_source": main.qdot_source if len(main) else qdot_source,
        "phases": s_main["phases"],
        "overall": s_main["overall"],
        "baseline_classroom": {**s_class["overall"], "phases": s_class["phases"]},
    }
    if rec.joint_states.velocity is not None and main.qdot_source != "measured":
        # the same comparison with the servos' reported velocities: what their resolution costs
        measured = replay(events, model, estimator, "measured")
        summary["with_reported_velocities"] = summarize(measured, phases, origin)["overall"]
    o, b = summary["overall"], summary["baseline_classroom"]
    summary["improvement_over_classroom"] = {
        part: improvement(b[f"rms_error_{part}"], o[f"rms_error_{part}"]) for part in ("angular", "linear")
    }
    return summary, {estimator: main, CLASSROOM_TIMER: classroom}

