"""What a grade looks like to a student and to a teacher: the report card, the class table, Gradescope.

All of it renders a ``grade.json`` record (:func:`xsarm_twist.analysis.grading.grade.grade_inputs`);
nothing is computed here.
"""

from __future__ import annotations

import csv
import io
import math

from xsarm_twist.analysis.grading.grade import DESCRIPTIONS, PITFALL_IDS
from xsarm_twist.analysis.metrics import format_percent

__all__ = ["format_card", "class_rows", "class_csv", "gradescope_results", "PASS_REL", "OUTPUT_LABELS",
           "REFERENCE_LABELS"]

#: An output passes its Gradescope test when both its relative errors are at most this.
PASS_REL = 0.05
#: What the errors are measured against, by ``truth_source``.
REFERENCE_LABELS = {"simulator": "the simulator's own joint truth",
                    "joint_states": "the recorded TF poses' log_midpoint twist (no simulator truth in the recording)"}
OUTPUT_LABELS = {"ground_truth": "ground truth (/end_eff_vel)", "jacobian": "Jacobian (/end_eff_vel − /vel_err)",
                 "arm": "the arm"}


def _pct(x) -> str:
    return format_percent(x) if x is not None else "—"


def _ms(x) -> str:
    return "—" if x is None else f"{1e3 * x:.0f} ms"


def _g(x) -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.3g}"


def _model_text(name: str, b: dict) -> str:
    m = b.get("model") or {}
    if name == "ground_truth":
        parts = []
        if b.get("window_s") is not None:
            n = b.get("tf_intervals")
            parts.append(f"difference over {_ms(b['window_s'])}" + (f" ({n:.0f} TF interval{'s' if n != 1 else ''})"
                                                                    if n else ""))
        if m.get("form"):
            parts.append({"diff_new": "(T_n − T_o)/Δt · T_n⁻¹", "diff_old": "(T_n − T_o)/Δt · T_o⁻¹",
                          "diff_new_skew": "(T_n − T_o)/Δt · T_n⁻¹, ω from its skew part",
                          "log": "log(T_n T_o⁻¹)/Δt", "midpoint": "ω from R_n R_oᵀ, v = ṗ − ω × p at the middle"}.get(m["form"], m["form"]))
        return ", ".join(parts)
    if m:
        q = {"name": "q by name", "stuck": "q stuck at 0"}.get(m.get("q"), f"q = {m.get('q')}")
        qd = {"measured": "q̇ measured", "secant": "q̇ from the positions", "commanded": "q̇ = the command"}.get(
            m.get("qdot"), str(m.get("qdot")))
        return f"{q}, {qd}"
    return ""


def _evidence_text(p: dict) -> str:
    e = p.get("evidence") or {}
    if p["output"] == "arm":
        if p["id"] == "joint_limit":
            return "at the stop: " + ", ".join(e.get("at_stop", []))
        if p["id"] == "singular_pose":
            return (f"{e['min_straight_arm_rad']:.3g} rad from the straight arm at t = {e['at_s']:.2f} s "
                    f"(threshold {e['threshold_rad']:.3g} rad)")
        if p["id"] == "no_stop_on_exit":
            after = e.get("seconds_after_interrupt", e.get("seconds_after_last_command"))
            return f"still {e['speed_at_end_rad_s']:.3g} rad/s {after:.1f} s after the node stopped"
        return ""
    text = f"residual {_pct(e.get('residual_without'))} without it, {_pct(e.get('residual_with'))} with it"
    if e.get("fitted_first_dt_s") is not None:
        text += f"; fitted first Δt {e['fitted_first_dt_s']:.3g} s"
    if e.get("columns_read"):
        text += f"; read {', '.join(e['columns_read'])}"
    elif e.get("q_read_as") == "stuck":
        text += "; q stuck at zero (no joint states received)"
    return text


def format_card(grade: dict, label: str = "") -> str:
    """The report card: one table of both outputs (error against the exact twist, lag, rate, the
    model that explains them), the phases, the pitfalls found with their evidence, and what remains."""
    lines = []
    if label:
        lines.append(f"{label} (reference: {REFERENCE_LABELS.get(grade.get('truth_source'), 'unknown')})")
    head = f"{'output':<36} {'rel err ω':>10} {'rel err v':>10} {'lag':>7} {'rate':>8}  explained by"
    lines += [head, "-" * max(len(head), 96)]
    for name in ("ground_truth", "jacobian"):
        b = grade.get(name) or {}
        rate = f"{b['rate_hz']:.1f} Hz" if b.get("rate_hz") else "—"
        found = [p["id"] for p in grade["pitfalls"] if p["output"] == name]
        if not b.get("messages"):
            why = "not graded (no messages)"
        elif b.get("explained"):
            why = ("the correct model" if not found else ", ".join(found)) + f" — {_model_text(name, b)}"
        else:
            why = "unexplained (see below)"
        lines.append(f"{OUTPUT_LABELS[name]:<36} {_pct(b.get('rel_error_angular')):>10} "
                     f"{_pct(b.get('rel_error_linear')):>10} {_ms(b.get('lag_s')):>7} {rate:>8}  {why}")
    gt, jac = grade.get("ground_truth") or {}, grade.get("jacobian") or {}
    phases = gt.get("phases") or []
    if phases:
        lines.append("")
        lines.append(f"{'phase':<36} {'t [s]':>13} | {'ground truth ω':>14} {'v':>8} | {'Jacobian ω':>10} {'v':>8}")
        jp = {p["name"]: p for p in jac.get("phases") or []}
        for p in phases:
            q = jp.get(p["name"], {})
            lines.append(f"{p['name'][:36]:<36} {p['t_start']:6.2f}–{p['t_end']:5.2f} | "
                         f"{_pct(p.get('rel_error_angular')):>14} {_pct(p.get('rel_error_linear')):>8} | "
                         f"{_pct(q.get('rel_error_angular')):>10} {_pct(q.get('rel_error_linear')):>8}")
    lines.append("errors: RMS |node − exact twist| / RMS |exact twist| at the instants the node's values belong to "
                 "(— where the arm is still)")
    lines.append("")
    rule = grade.get("decision_rule", {})
    pits = grade["pitfalls"]
    if pits:
        lines.append(f"pitfalls found (a model with it explains the series ≥ {rule.get('factor', 5):g}× better than "
                     f"without it, to ≤ {_pct(rule.get('floor'))} of the RMS twist):")
        for p in pits:
            lines.append(f"  {p['id']:<20} {p['output']:<12} {DESCRIPTIONS[p['id']]}")
            lines.append(f"  {'':<20} {'':<12} evidence: {_evidence_text(p)}")
            lines.append(f"  {'':<20} {'':<12} fix: {p['fix']}")
    else:
        lines.append("pitfalls found: none")
    rem = grade.get("remaining") or []
    lines.append("remaining: " + ("nothing unexplained" if not rem else rem[0]))
    lines += [f"           {r}" for r in rem[1:]]
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ class
CLASS_FIELDS = ("run", "status", "reason", "gt_rel_error_angular", "gt_rel_error_linear", "jac_rel_error_angular",
                "jac_rel_error_linear", "gt_lag_s", "pitfalls", "remaining")


def class_rows(results: list[tuple[str, dict | None, str | None]]) -> list[dict]:
    """One row per run from (label, grade or None, reason it could not be graded)."""
    rows = []
    for label, g, reason in results:
        if g is None:
            rows.append({"run": label, "status": "not graded", "reason": reason or "", **{k: None for k in
                        CLASS_FIELDS[3:8]}, "pitfalls": "", "remaining": ""})
            continue
        gt, jac = g.get("ground_truth") or {}, g.get("jacobian") or {}
        rows.append({"run": label, "status": "graded", "reason": "",
                     "gt_rel_error_angular": gt.get("rel_error_angular"), "gt_rel_error_linear": gt.get("rel_error_linear"),
                     "jac_rel_error_angular": jac.get("rel_error_angular"),
                     "jac_rel_error_linear": jac.get("rel_error_linear"), "gt_lag_s": gt.get("lag_s"),
                     "pitfalls": " ".join(sorted({p["id"] for p in g["pitfalls"]}, key=PITFALL_IDS.index)),
                     "remaining": "; ".join(g.get("remaining") or [])})
    return rows


def class_csv(rows: list[dict]) -> str:
    """The class table as CSV (one row per run, fractions for the errors)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CLASS_FIELDS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r[k]) for k in CLASS_FIELDS})
    return buf.getvalue()


def format_class(rows: list[dict]) -> str:
    """The class table for the terminal."""
    head = f"{'run':<28} {'GT ω':>8} {'GT v':>8} {'J ω':>8} {'J v':>8}  pitfalls"
    lines = [head, "-" * 96]
    for r in rows:
        if r["status"] != "graded":
            lines.append(f"{r['run'][:28]:<28} not graded: {r['reason']}")
            continue
        lines.append(f"{r['run'][:28]:<28} {_pct(r['gt_rel_error_angular']):>8} {_pct(r['gt_rel_error_linear']):>8} "
                     f"{_pct(r['jac_rel_error_angular']):>8} {_pct(r['jac_rel_error_linear']):>8}  "
                     f"{r['pitfalls'] or 'none'}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ Gradescope
def gradescope_results(grade: dict | None, reason: str | None = None) -> dict:
    """A Gradescope autograder ``results.json``: one test per output (passed when both its relative
    errors are ≤ :data:`PASS_REL`) and one per pitfall id (passed when it was not found)."""
    if grade is None:
        return {"score": 0.0, "output": f"Your node could not be graded: {reason}", "tests": [],
                "stdout_visibility": "visible"}
    tests = []
    for name in ("ground_truth", "jacobian"):
        b = grade.get(name) or {}
        ra, rl = b.get("rel_error_angular"), b.get("rel_error_linear")
        ok = ra is not None and rl is not None and ra <= PASS_REL and rl <= PASS_REL
        tests.append({"name": f"{OUTPUT_LABELS[name]}: error against the exact twist ≤ {_pct(PASS_REL)}",
                      "score": 1.0 if ok else 0.0, "max_score": 1.0, "status": "passed" if ok else "failed",
                      "output": f"relative RMS error: {_pct(ra)} angular, {_pct(rl)} linear; lag {_ms(b.get('lag_s'))}",
                      "visibility": "visible"})
    found = {p["id"]: p for p in grade["pitfalls"]}
    for pid in PITFALL_IDS:
        p = found.get(pid)
        tests.append({"name": f"no pitfall {pid}: {DESCRIPTIONS[pid]}", "score": 0.0 if p else 1.0, "max_score": 1.0,
                      "status": "failed" if p else "passed",
                      "output": (f"found on {OUTPUT_LABELS[p['output']]}: {_evidence_text(p)}. Fix: {p['fix']}"
                                 if p else "not found"), "visibility": "visible"})
    score = sum(t["score"] for t in tests)
    return {"score": score, "output": format_card(grade), "tests": tests, "stdout_visibility": "visible"}
