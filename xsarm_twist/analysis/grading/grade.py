"""Grade one session: the errors against the exact twist, the pitfalls with their evidence, the rest.

:func:`grade_inputs` turns :class:`~xsarm_twist.analysis.grading.inputs.GradeInputs` into the
``grade.json`` record (a plain dict): per output (``ground_truth``, ``jacobian``) the relative RMS
error against the arm's exact twist at the aligned instants (fractions), the lag, the sampling
rate and the difference's window, per dance phase where the commands show phases; the list of
``pitfalls`` (``{id, output, evidence, fix}``); and what remains unexplained. :func:`grade_recording`
does the same for a recording, and raises :class:`~xsarm_twist.analysis.grading.inputs.GradeError`
with the reason when it cannot be graded.
"""

from __future__ import annotations

import math

import numpy as np

from xsarm_twist.analysis.grading import diagnose
from xsarm_twist.analysis.grading.inputs import GradeError, GradeInputs, inputs_from_recording
from xsarm_twist.analysis.grading.reference import JointTruth, TfTwistReference
from xsarm_twist.core import contract
from xsarm_twist.core.kinematics import straight_arm_distance
from xsarm_twist.core.lie import ANG, LIN
from xsarm_twist.core.model import RobotModel, px100_model

__all__ = ["PITFALL_IDS", "FIXES", "DESCRIPTIONS", "grade_inputs", "grade_recording", "MOVED_RAD_S", "STILL_RAD_S"]

#: Every id a finding can carry, in the order of the table in docs/grading.md.
PITFALL_IDS = ("quaternion_order", "fixed_dt", "first_sample", "body_twist", "point_velocity", "rows_swapped",
               "units_mm", "shoulder_height", "previous_joint_only", "joint_state_mapping", "commanded_qdot",
               "no_stop_on_exit", "joint_limit", "singular_pose")
#: What a node with the pitfall does (one line each, as on the report card).
DESCRIPTIONS = {
    "quaternion_order": "builds R from (x, y, z, w) with the scalar-first formula",
    "fixed_dt": "divides the pose step by 0.1 s instead of the TF stamps' difference",
    "first_sample": "differences its first pose against the identity (one huge twist)",
    "body_twist": "publishes T⁻¹Ṫ (the body twist) where ṪT⁻¹ belongs",
    "point_velocity": "publishes the gripper point's ṗ as v (not v_s)",
    "rows_swapped": "publishes (ω, v) as (v, ω)",
    "units_mm": "screw axes in millimetres (linear rows 1000×)",
    "shoulder_height": "the course's 0.08945 m shoulder instead of the URDF's 0.0931 m",
    "previous_joint_only": "Jacobian column i from the previous joint's exponential only",
    "joint_state_mapping": "joint states by index (wrong joints) or never received (q stuck)",
    "commanded_qdot": "J(q) times the command it just sent instead of the measured joint velocity",
    "no_stop_on_exit": "the arm still moves after the node was interrupted",
    "joint_limit": "its dance drove a joint into a stop",
    "singular_pose": "its dance passes within the straight-arm threshold",
}
#: The fix, one sentence each, with the place in docs/method.md that explains it.
FIXES = {
    "quaternion_order": "Read the quaternion as (x, y, z, w), scalar last, in the rotation formula "
                        "(docs/method.md, pitfall 1).",
    "fixed_dt": "Divide by the difference of the two transforms' header stamps, not by the timer period "
                "(docs/method.md, pitfall 6).",
    "first_sample": "Publish nothing until a second pose has arrived; never difference against an initial "
                    "zero or identity matrix (docs/method.md, pitfall 7).",
    "body_twist": "Form [V_s] = Ṫ T⁻¹ (derivative on the left of the inverse), which is the spatial twist J_s q̇ "
                  "predicts (docs/method.md, \"The comparison, per pose sample\").",
    "point_velocity": "Take v from the twist matrix, [V_s] = Ṫ T⁻¹; the translation's derivative is ṗ = v + ω × p, "
                      "another quantity (docs/method.md, pitfall 12).",
    "rows_swapped": "Angular rows are 0–2 and linear rows 3–5 of a (ω, v) twist and Jacobian; fill "
                    "Twist.angular from the first three (docs/method.md, pitfall 9).",
    "units_mm": "Give the screw axes' positions in metres, as TF is (docs/method.md, pitfall 3).",
    "shoulder_height": "Take the geometry from the URDF: the shoulder axis is 0.0931 m above the base "
                       "(docs/method.md, pitfall 5).",
    "previous_joint_only": "Move screw axis i by the product e^[S1]q1 ··· e^[S(i−1)]q(i−1) of all the joints "
                           "before it (docs/method.md, pitfall 2).",
    "joint_state_mapping": "Subscribe to /px100/joint_states and read each joint by its name in msg.name, never by "
                           "index (docs/method.md, pitfall 4).",
    "commanded_qdot": "Multiply J_s(q) by the joint velocities the joint states report at the pose interval, not "
                      "by the command just sent (docs/method.md, pitfall 8).",
    "no_stop_on_exit": "Catch SIGINT yourself and publish a zero command before rclpy shuts down "
                       "(docs/method.md, pitfall 11).",
    "joint_limit": "Check the dance's joint excursion against the URDF limits before sending it, e.g. with "
                   "xsarm-twist dance --check (docs/method.md, pitfall 13, and docs/dances.md).",
    "singular_pose": "Keep the elbow away from the straight arm, q3 ≈ −1.234 rad (docs/method.md, pitfall 13).",
}
#: The arm moved when some joint went faster than this [rad/s].
MOVED_RAD_S = 0.05
#: The arm is still below this [rad/s].
STILL_RAD_S = 0.02
#: A joint this close to a URDF limit [rad] is at its stop.
AT_STOP_RAD = 2e-3


def _f(x):
    return None if x is None or not np.isfinite(x) else float(x)


def _rel(err: np.ndarray, ref: np.ndarray) -> dict:
    """RMS error and relative RMS error (ω, v) over rows; relative = None when the reference is ~0."""
    if err.shape[0] == 0:
        return {"samples": 0, "rms_error_angular": None, "rms_error_linear": None,
                "rel_error_angular": None, "rel_error_linear": None}
    ew = float(np.sqrt(np.mean(np.sum(err[:, ANG] ** 2, axis=1))))
    ev = float(np.sqrt(np.mean(np.sum(err[:, LIN] ** 2, axis=1))))
    rw = float(np.sqrt(np.mean(np.sum(ref[:, ANG] ** 2, axis=1))))
    rv = float(np.sqrt(np.mean(np.sum(ref[:, LIN] ** 2, axis=1))))
    return {"samples": int(err.shape[0]), "rms_error_angular": ew, "rms_error_linear": ev,
            "rms_twist_angular": rw, "rms_twist_linear": rv,
            "rel_error_angular": ew / rw if rw > 1e-6 else None, "rel_error_linear": ev / rv if rv > 1e-6 else None}


#: A run of commands shorter than this is merged into the one before it [s] (a sinusoid's zero crossing
#: is not a phase).
MIN_PHASE_S = 0.5


def command_phases(inp: GradeInputs, names) -> list[dict]:
    """Phases the node's commands make visible: runs of zero commands (``still``), of one command held
    (``held``) and of changing commands (``varying``), runs shorter than :data:`MIN_PHASE_S` merged
    into the previous one. Each: name (with the joints that moved), t_start_ns, t_end_ns (log clock)."""
    cmd, logs = inp.commands.cmd, inp.commands.log_ns
    if cmd.shape[0] == 0:
        return []
    kinds = []
    for k in range(cmd.shape[0]):
        if not np.any(np.abs(cmd[k]) > 1e-9):
            kinds.append("still")
        elif k > 0 and np.allclose(cmd[k], cmd[k - 1]) or (k + 1 < cmd.shape[0] and np.allclose(cmd[k], cmd[k + 1])):
            kinds.append("held")
        else:
            kinds.append("varying")
    runs: list[dict] = []
    for k, kind in enumerate(kinds):
        if runs and runs[-1]["kind"] == kind:
            runs[-1]["end"] = k
        else:
            runs.append({"kind": kind, "start": k, "end": k})
    merged: list[dict] = []
    for r in runs:
        short = (int(logs[r["end"]]) - int(logs[r["start"]])) * 1e-9 < MIN_PHASE_S
        if merged and (short or merged[-1]["kind"] == r["kind"]):
            merged[-1]["end"] = r["end"]
            if merged[-1]["kind"] != r["kind"] and r["kind"] != "still":
                merged[-1]["kind"] = "varying" if "varying" in (r["kind"], merged[-1]["kind"]) else merged[-1]["kind"]
        else:
            merged.append(dict(r))
    if len(merged) > 1 and (int(logs[merged[0]["end"]]) - int(logs[merged[0]["start"]])) * 1e-9 < MIN_PHASE_S:
        merged[1]["start"] = merged[0]["start"]  # a short first run belongs to the phase it starts
        merged.pop(0)
    phases = []
    for i, r in enumerate(merged):
        block = cmd[r["start"]:r["end"] + 1]
        joints = [n for j, n in enumerate(names) if np.any(np.abs(block[:, j]) > 1e-9)]
        label = r["kind"] if not joints or r["kind"] == "still" else f"{r['kind']} ({'+'.join(joints)})"
        end = int(logs[merged[i + 1]["start"]]) if i + 1 < len(merged) else int(logs[r["end"]]) + 1
        phases.append({"name": f"{i + 1}: {label}", "t_start_ns": int(logs[r["start"]]), "t_end_ns": end})
    return phases


def _output_block(name: str, fit: diagnose.SeriesFit, d: diagnose.Diagnosis, student: np.ndarray,
                  at_log: np.ndarray, phases: list[dict], origin_ns: int, inp: GradeInputs) -> tuple[dict, dict]:
    key = frozenset(d.found) if d.explained else frozenset()
    K = student.shape[0]
    pred = fit.pred.get(key)
    choice = fit.choice.get(key, np.zeros(K, dtype=np.int64))
    valid = np.all(np.isfinite(student), axis=1)
    if pred is not None:
        valid &= np.all(np.isfinite(pred), axis=1)
    exact = fit.exact_candidates[np.arange(K), np.minimum(choice, fit.exact_candidates.shape[1] - 1)]
    instant = fit.aligned_candidates[np.arange(K), np.minimum(choice, fit.aligned_candidates.shape[1] - 1)]
    ok = valid & np.all(np.isfinite(exact), axis=1)
    err = (student - exact)[ok]
    block = _rel(err, exact[ok])
    lag = (at_log - instant)[ok] * 1e-9
    rate = None
    if K > 1:
        d_log = np.diff(at_log) * 1e-9
        med = float(np.median(d_log[d_log > 0])) if np.any(d_log > 0) else None
        rate = 1.0 / med if med else None
    block.update({
        "messages": int(K),
        "non_finite": int(np.sum(~np.all(np.isfinite(student), axis=1))),
        "lag_s": _f(np.median(lag)) if lag.size else None,
        "lag_p90_s": _f(np.percentile(lag, 90)) if lag.size else None,
        "rate_hz": rate,
        "residual_correct_model": _f(d.residual_correct),
        "residual_found_model": _f(d.residual_found),
        "explained": bool(d.explained),
        "model": {k: v for k, v in d.detail.items() if k not in ("r_angular", "r_linear")},
    })
    if name == "ground_truth":
        c = fit.candidates
        cc = np.minimum(choice, c.new.shape[1] - 1)
        new, old = c.new[np.arange(K), cc], c.old[np.arange(K), cc]
        use = ok & (new >= 0) & (old >= 0) & (choice < c.new.shape[1])
        st = inp.poses.stamp_ns
        if use.any():
            window = (st[new[use]] - st[old[use]]) * 1e-9
            block["window_s"] = _f(np.median(window))
            block["tf_intervals"] = _f(np.median(new[use] - old[use]))
        tf_dt = np.diff(st) * 1e-9
        block["tf_rate_hz"] = _f(1.0 / np.median(tf_dt)) if tf_dt.size else None
    per_phase = []
    for p in phases:
        m = ok & (at_log >= p["t_start_ns"]) & (at_log < p["t_end_ns"])
        r = _rel((student - exact)[m], exact[m])
        per_phase.append({"name": p["name"], "t_start": (p["t_start_ns"] - origin_ns) * 1e-9,
                          "t_end": (p["t_end_ns"] - origin_ns) * 1e-9, **r})
    block["phases"] = per_phase
    series = {"t": ((at_log - origin_ns) * 1e-9).tolist(), "student": student.tolist(), "exact": exact.tolist(),
              "best": fit.pred[key].tolist() if key in fit.pred else None, "valid": ok.tolist()}
    return block, series


def _evidence(d: diagnose.Diagnosis, h: str) -> dict:
    ev = {"residual_correct_model": _f(d.residual_correct), "residual_without": _f(d.without.get(h)),
          "residual_with": _f(d.residual_found)}
    if ev["residual_without"] and ev["residual_with"] is not None:
        ev["ratio"] = ev["residual_without"] / ev["residual_with"] if ev["residual_with"] > 0 else None
    det = d.detail
    if h == "first_sample" and "first_dt_s" in det:
        ev["fitted_first_dt_s"] = _f(det["first_dt_s"])
    if h == "joint_state_mapping":
        ev["q_read_as"] = det.get("q")
        if "columns" in det:
            ev["columns_read"] = det["columns"]
    return ev


def _motion(inp: GradeInputs, truth: JointTruth, model: RobotModel, interrupted_ns: int | None) -> tuple[dict, list]:
    q, qd, t = inp.truth_q, inp.truth_qdot, inp.truth_ns
    speed = np.max(np.abs(qd), axis=1)
    moved = bool(np.any(speed > MOVED_RAD_S))
    lo, hi = np.asarray(model.lower), np.asarray(model.upper)
    margins = {}
    findings = []
    for i, name in enumerate(model.joint_names):
        m_lo, m_hi = float(np.min(q[:, i] - lo[i])), float(np.min(hi[i] - q[:, i]))
        margins[name] = {"closest_rad": min(m_lo, m_hi), "to": "lower" if m_lo < m_hi else "upper"}
    at_stop = {n: v for n, v in margins.items() if v["closest_rad"] <= AT_STOP_RAD}
    if at_stop:
        findings.append({"id": "joint_limit", "output": "arm",
                         "evidence": {"closest_approach_rad": {n: v["closest_rad"] for n, v in margins.items()},
                                      "at_stop": sorted(at_stop)}})
    dist = np.asarray(straight_arm_distance(q, model))
    k = int(np.argmin(dist))
    min_dist = float(dist[k])
    if min_dist < contract.SINGULARITY_THRESHOLD_RAD:
        findings.append({"id": "singular_pose", "output": "arm",
                         "evidence": {"min_straight_arm_rad": min_dist, "threshold_rad": contract.SINGULARITY_THRESHOLD_RAD,
                                      "at_s": (int(t[k]) - int(t[0])) * 1e-9}})
    # moving at the end, after the node stopped commanding (or was interrupted)
    end = int(t[-1])
    tail = t >= end - int(0.5e9)
    end_speed = float(np.max(speed[tail]))
    last_cmd = inp.commands.cmd[-1] if len(inp.commands) else None
    last_cmd_log = int(inp.commands.log_ns[-1]) if len(inp.commands) else None
    stopped_at = interrupted_ns if interrupted_ns is not None else last_cmd_log
    since = (end + inp.clock_offset_ns - stopped_at) * 1e-9 if stopped_at is not None else None
    if (moved and end_speed > STILL_RAD_S and last_cmd is not None and np.any(np.abs(last_cmd) > 1e-9)
            and since is not None and since >= 1.0):
        findings.append({"id": "no_stop_on_exit", "output": "arm",
                         "evidence": {"speed_at_end_rad_s": end_speed, "last_command": [float(x) for x in last_cmd],
                                      "seconds_after_last_command" if interrupted_ns is None else
                                      "seconds_after_interrupt": since}})
    motion = {"moved": moved, "max_speed_rad_s": float(np.max(speed)), "speed_at_end_rad_s": end_speed,
              "closest_limit": margins, "min_straight_arm_rad": min_dist,
              "commands": int(len(inp.commands))}
    return motion, findings


def grade_inputs(inp: GradeInputs, model: RobotModel | None = None, *, interrupted_ns: int | None = None,
                 with_series: bool = False) -> dict:
    """The grade of one session (the ``grade.json`` record; see the module docstring).

    Args:
        inp: The session's inputs.
        model: The arm's model (default the PX100).
        interrupted_ns: When the node was sent SIGINT (log clock) [ns], for a live session.
        with_series: Also return the aligned series (for the HTML page) under ``series``.

    Raises:
        GradeError: The arm never moved, or the node published too little to grade.
    """
    model = model or px100_model()
    truth = JointTruth(inp.truth_ns, inp.truth_q, inp.truth_qdot, model, inp.T_world_base)
    if inp.truth_source != "simulator" and len(inp.poses) >= 2:  # no truth: the TF poses' log_midpoint
        truth = TfTwistReference(inp.poses.stamp_ns, inp.poses.T_world_ee)
    motion, arm_findings = _motion(inp, truth, model, interrupted_ns)
    if not motion["moved"]:
        raise GradeError(f"the arm never moved (fastest joint {motion['max_speed_rad_s']:.3g} rad/s; the node sent "
                         f"{motion['commands']} arm commands): there is no twist to grade")
    out = inp.outputs
    if len(out) < 5:
        raise GradeError(f"only {len(out)} /end_eff_vel messages: too few to grade")
    fg = diagnose.fit_ground_truth(inp, truth, model)
    dg = diagnose.decide(fg)
    fj = diagnose.fit_jacobian(inp, truth, model, pose_interval_ns=diagnose.pose_intervals(fg, dg, inp))
    dj = diagnose.decide(fj)
    origin = int(out.gt_log_ns[0])
    phases = command_phases(inp, model.joint_names)
    gt_block, gt_series = _output_block("ground_truth", fg, dg, out.gt, out.gt_log_ns, phases, origin, inp)
    has_err = bool(np.any(np.isfinite(out.err).all(axis=1)))
    pitfalls = []
    for d in (dg, dj) if has_err else (dg,):
        for h in d.found:
            pitfalls.append({"id": h, "output": d.output, "evidence": _evidence(d, h), "fix": FIXES[h]})
    for f in arm_findings:
        pitfalls.append({**f, "fix": FIXES[f["id"]]})
    pitfalls.sort(key=lambda p: (PITFALL_IDS.index(p["id"]), p["output"]))
    remaining = []
    result = {
        "truth_source": inp.truth_source,
        "ground_truth": gt_block,
        "pitfalls": pitfalls,
        "motion": motion,
        "phases": [{"name": p["name"], "t_start": (p["t_start_ns"] - origin) * 1e-9,
                    "t_end": (p["t_end_ns"] - origin) * 1e-9} for p in phases],
        "decision_rule": {"factor": diagnose.FACTOR, "floor": diagnose.FLOOR},
    }
    series = {"ground_truth": gt_series}
    if has_err:
        j_block, j_series = _output_block("jacobian", fj, dj, out.jacobian, out.err_log_ns, phases, origin, inp)
        result["jacobian"] = j_block
        series["jacobian"] = j_series
    else:
        result["jacobian"] = {"messages": 0, "rel_error_angular": None, "rel_error_linear": None,
                              "explained": False, "phases": []}
        remaining.append("no /vel_err messages: the Jacobian twist (/end_eff_vel − /vel_err) cannot be graded")
    for d, label in ((dg, "ground_truth"), (dj, "jacobian")):
        if label == "jacobian" and not has_err:
            continue
        if not d.explained:
            closest = ", ".join(d.best_set) or "the correct model"
            remaining.append(f"{label}: no set of pitfalls explains it (best: {closest}, residual "
                             f"{_pct(d.best_residual)} of the RMS twist; the rule needs ≤ {_pct(diagnose.FLOOR)})")
        elif d.residual_found > 0.01:
            remaining.append(f"{label}: {_pct(d.residual_found)} of the RMS twist left after the pitfalls found "
                             "(sampling and timing the models do not reproduce)")
    result["remaining"] = remaining
    if with_series:
        result["series"] = series
    return result


def _pct(x) -> str:
    if x is None or not math.isfinite(x):
        return "—"
    return f"{100 * x:.3g} %"


def grade_recording(rec, model: RobotModel | None = None, *, interrupted_ns: int | None = None,
                    with_series: bool = False) -> dict:
    """:func:`grade_inputs` of a :class:`~xsarm_twist.analysis.recording.Recording`, with the facts
    of the recording (path, topics) and a clear :class:`GradeError` when it cannot be graded."""
    model = model or px100_model()
    if "/end_eff_vel" not in rec.topics:
        twists = sorted(t for t, ty in rec.types.items() if ty in ("geometry_msgs/msg/Twist",
                                                                     "geometry_msgs/msg/TwistStamped"))
        ours = {f"/{rec.robot}/twist/measured", f"/{rec.robot}/twist/jacobian", f"/{rec.robot}/twist/error",
                f"/{rec.robot}/twist/commanded"}
        theirs = [t for t in twists if t not in ours]
        if theirs:
            raise GradeError("the node published no /end_eff_vel; it published " +
                             ", ".join(f"{t} ({rec.topics.get(t, 0)} messages)" for t in theirs) +
                             " (check the topic name and namespace: the handout's are /end_eff_vel and /vel_err)")
        raise GradeError("the node published no /end_eff_vel (and no other Twist topic)")
    inp = inputs_from_recording(rec, model)
    result = grade_inputs(inp, model, interrupted_ns=interrupted_ns, with_series=with_series)
    result["recording"] = {"path": str(rec.path), "duration_s": rec.duration_s,
                           "topics": dict(sorted(rec.topics.items())), "warnings": list(rec.warnings)}
    return result
