"""Re-evaluate a recording: replay joint states and TF through the monitor's own computation.

The live twist monitor and this replay share :class:`~xsarm_twist.core.comparison.TwistComparator`
and :class:`~xsarm_twist.core.tf_graph.TfGraph` (pure Python), and the replay feeds messages in the
order they were logged, so the offline numbers equal the live ones. Any estimator can be applied to
the same data, including the handout's classroom method (10 Hz timer on the log clock, latest
transform, fixed 0.1 s).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from xsarm_twist.analysis.metrics import TwistSeries, summarize
from xsarm_twist.core.comparison import ClassroomComparator, TwistComparator
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.tf_graph import TfError, TfGraph


@dataclass(frozen=True)
class Event:
    """One logged message: ``kind`` is ``js`` (payload (stamp_ns, q, qdot)), ``tf`` or ``tf_static``
    (payload: list of TransformItem)."""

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
        events.append((log, 0, Event(log, "js", (int(js.stamps_ns[k]), q, qdot))))
    for log, items in rec.tf_static:
        events.append((-1, 1, Event(int(log), "tf_static", list(items))))
    for log, items in rec.tf:
        events.append((int(log), 2, Event(int(log), "tf", list(items))))
    events.sort(key=lambda e: (e[0], e[1]))
    return [e for _, _, e in events]


def _add_static(tf: TfGraph, items, comp, world_frame: str, base_frame: str) -> None:
    """Store static transforms and give the comparator the world → base pose once it is known."""
    tf.set_transforms(items, static=True)
    try:
        comp.set_world_base(tf.lookup(world_frame, base_frame))
    except TfError:
        pass


def replay(
    events: Iterable[Event],
    model: RobotModel | None = None,
    estimator: str = "log_midpoint",
    qdot_source: str = "positions",
    world_frame: str = "world",
    ee_frame: str = "px100/ee_gripper_link",
    base_frame: str = "px100/base_link",
) -> TwistSeries:
    """Run the event-driven monitor over logged messages; return its comparisons."""
    model = model or px100_model()
    tf = TfGraph(cache_time_s=3600.0)
    comp = TwistComparator(model, estimator, qdot_source, history_s=3600.0)
    out = []

    def on_pose(stamp_ns: int, T: np.ndarray) -> None:
        c = comp.add_pose(stamp_ns, T)
        if c is not None:
            out.append(c)

    tf.watch(world_frame, ee_frame, on_pose)
    for ev in events:
        if ev.kind == "js":
            stamp, q, qdot = ev.payload
            out.extend(comp.add_joint_state(stamp, q, qdot))
        elif ev.kind == "tf_static":
            _add_static(tf, ev.payload, comp, world_frame, base_frame)
        else:
            tf.set_transforms(ev.payload)
    out.sort(key=lambda c: c.stamp_ns)
    return TwistSeries.from_comparisons(out, estimator=estimator, qdot_source=qdot_source)


def replay_classroom(
    events: Sequence[Event],
    model: RobotModel | None = None,
    period_s: float = 0.1,
    world_frame: str = "world",
    ee_frame: str = "px100/ee_gripper_link",
    base_frame: str = "px100/base_link",
) -> TwistSeries:
    """The handout's method on the same messages: a timer every ``period_s`` of log time takes the
    latest transform and the latest joint state, differences against the previous tick with a fixed
    dt and multiplies by ``T_k⁻¹``; the Jacobian uses the latest joint state (its velocities, or the
    secant of its last two positions when it has none)."""
    model = model or px100_model()
    events = list(events)
    tf = TfGraph(cache_time_s=3600.0)
    comp = ClassroomComparator(model, period_s)
    period_ns = int(round(period_s * 1e9))
    tf_logs = [e.log_ns for e in events if e.kind == "tf"]
    if not tf_logs:
        return TwistSeries.empty(model.n, "classroom")
    tick = tf_logs[0]
    latest = previous = None
    out = []
    for ev in events + [Event(2**62, "end", None)]:
        while ev.log_ns > tick:
            if latest is not None:
                try:
                    T = tf.lookup(world_frame, ee_frame)
                except TfError:
                    T = None
                if T is not None:
                    stamp, q, qdot = latest
                    if qdot is None and previous is not None:
                        qdot = (q - previous[1]) / ((stamp - previous[0]) * 1e-9)
                    c = comp.tick(T, q, qdot, tick)
                    if c is not None:
                        out.append(c)
            tick += period_ns
            if ev.kind == "end" and tick > tf_logs[-1] + period_ns:
                break
        if ev.kind == "js":
            if latest is None or ev.payload[0] > latest[0]:
                previous, latest = latest, ev.payload
        elif ev.kind == "tf_static":
            _add_static(tf, ev.payload, comp, world_frame, base_frame)
        elif ev.kind == "tf":
            tf.set_transforms(ev.payload)
    return TwistSeries.from_comparisons(out, estimator="classroom", qdot_source="measured")


def build_summary(rec, estimator: str = "log_midpoint", qdot_source: str = "positions", profile: str | None = None,
                  model: RobotModel | None = None) -> tuple[dict, dict[str, TwistSeries]]:
    """The ``summary.json`` contract for a recording, and the series behind it.

    Returns:
        (summary, series) where series maps ``estimator`` and ``classroom`` to their TwistSeries.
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
        part: (b[f"rms_error_{part}"] / o[f"rms_error_{part}"]) if o[f"rms_error_{part}"] > 0 else None
        for part in ("angular", "linear")
    }
    return summary, {estimator: main, "classroom": classroom}

