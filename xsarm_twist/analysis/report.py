"""The HTML report of a run: one self-contained file that reads offline.

:func:`write_report` writes ``report.html`` and the PNGs it embeds into a folder. The HTML holds
everything: images as base64 ``data:`` URIs, equations as MathML (rendered natively by the
browser, no MathJax, no web fonts), styles inline, no scripts. Sections:

1. Summary: per phase, our estimator beside the classroom baseline, absolute and relative.
2. What the numbers mean: sentences generated from this run's numbers.
3. Plots: twist components, error over time, joint contributions, manipulability, error vs
   sampling rate (the servo-model sweep), and the animation when one was rendered.
4. Method: quaternion → R, [𝒱] = Ṫ T⁻¹ and its discrete forms, the screw axes and M (from the
   model), J_s by the product of exponentials and in closed form (sympy), the twist equations.
5. Engineering choices: topics, message types, entry points, operating mode, sampling period,
   differencing window, q̇ source — each justified with this run's measured numbers.
6. Recording: the file, its topics and any warnings.
"""

from __future__ import annotations

import base64
import datetime
import math
from html import escape
from pathlib import Path

from xsarm_twist.analysis import plots
from xsarm_twist.analysis.metrics import TwistSeries, format_percent
from xsarm_twist.core.model import RobotModel, px100_model

__all__ = ["write_report", "interpret", "SECTIONS"]

SECTIONS = ("Summary", "What the numbers mean", "Plots", "Method", "Engineering choices", "Recording")
"""Headings of the report's sections, in order."""

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:0;color:#1d1d1f;
background:#fafafa;line-height:1.45}
main{max-width:1240px;margin:0 auto;padding:1.2em 1.5em 3em;background:#fff}
h1{font-size:1.6em;margin:.2em 0 .1em}h2{font-size:1.3em;border-bottom:2px solid #d0d7de;padding-bottom:.2em;
margin-top:1.8em}h3{font-size:1.05em;margin:1.2em 0 .3em}
.meta{color:#555;font-size:.9em}
table{border-collapse:collapse;margin:.6em 0;font-size:.88em}
th,td{border:1px solid #d0d7de;padding:.25em .55em;text-align:left;vertical-align:top}
th{background:#f3f5f7}
table.num td{text-align:right;font-variant-numeric:tabular-nums}
table.num td:first-child,table.num td.name{text-align:left}
tr.overall td{font-weight:600;background:#f7faff}
figure{margin:1em 0}figcaption{color:#444;font-size:.9em;margin-top:.3em}
img{max-width:100%;height:auto;border:1px solid #e5e5e5}
.eq{overflow-x:auto;padding:.2em 0}
math{font-size:1.05em}
.warn{color:#8a4b00}
code{background:#f3f5f7;padding:0 .25em;border-radius:3px}
nav a{margin-right:1em}
"""


# ------------------------------------------------------------------------------ formatting
def _g(x, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{digits}g}"


def _pct(x, digits: int = 3) -> str:
    return format_percent(x, digits, sep=" ")


ROUNDING = 1e-10
"""Errors below this [rad/s], [m/s] are rounding: no ratio is formed with them."""


def _ratio(a, b) -> str:
    ok = all(isinstance(x, (int, float)) and math.isfinite(x) and x > ROUNDING for x in (a, b))
    return f"{a / b:.3g}×" if ok else "—"


def _img(path: Path, alt: str, mime: str = "image/png") -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    if mime == "image/png":
        size = f' width="{plots.WIDTH_PX}" height="{plots.HEIGHT_PX}"'
    else:
        from PIL import Image

        with Image.open(path) as im:
            size = f' width="{im.size[0]}" height="{im.size[1]}"'
    return f'<img src="data:{mime};base64,{data}"{size} alt="{escape(alt)}">'


def _figure(path: Path, caption: str, mime: str = "image/png") -> str:
    return f"<figure>{_img(path, caption, mime)}<figcaption>{caption}</figcaption></figure>"


# ------------------------------------------------------------------------------ sections
def _summary_table(summary: dict) -> str:
    base = {p["name"]: p for p in summary["baseline_classroom"].get("phases", [])}
    head = ("<tr><th rowspan=2>phase</th><th rowspan=2>t [s]</th><th rowspan=2>n</th>"
            f"<th colspan=4>ours: {escape(summary['estimator'])}</th><th colspan=5>classroom (10 Hz timer, Δt = 0.1 s)</th>"
            "<th colspan=2>classroom / ours</th></tr>"
            "<tr><th>RMS e<sub>ω</sub> [rad/s]</th><th>rel ω</th><th>RMS e<sub>v</sub> [m/s]</th><th>rel v</th>"
            "<th>n</th><th>RMS e<sub>ω</sub> [rad/s]</th><th>rel ω</th><th>RMS e<sub>v</sub> [m/s]</th><th>rel v</th>"
            "<th>ω</th><th>v</th></tr>")
    rows = []
    for p in [*summary["phases"], summary["overall"]]:
        b = summary["baseline_classroom"] if p["name"] == "overall" else base.get(p["name"])
        cls = ' class="overall"' if p["name"] == "overall" else ""
        bcells = ("<td>—</td>" * 5 + "<td>—</td><td>—</td>") if b is None else (
            f"<td>{b['samples']}</td><td>{_g(b['rms_error_angular'])}</td><td>{_pct(b['relative_error_angular'])}</td>"
            f"<td>{_g(b['rms_error_linear'])}</td><td>{_pct(b['relative_error_linear'])}</td>"
            f"<td>{_ratio(b['rms_error_angular'], p['rms_error_angular'])}</td>"
            f"<td>{_ratio(b['rms_error_linear'], p['rms_error_linear'])}</td>")
        rows.append(
            f"<tr{cls}><td class=name>{escape(p['name'])}</td><td>{p['t_start']:.2f}–{p['t_end']:.2f}</td>"
            f"<td>{p['samples']}</td><td>{_g(p['rms_error_angular'])}</td><td>{_pct(p['relative_error_angular'])}</td>"
            f"<td>{_g(p['rms_error_linear'])}</td><td>{_pct(p['relative_error_linear'])}</td>{bcells}</tr>")
    note = ("<p class=meta>Errors are |measured − J<sub>s</sub>(q) q̇| in world coordinates; rel = RMS error / RMS "
            "twist of the span (— when the arm is still there, where a relative error means nothing). The classroom "
            "columns apply the handout's own method to the same messages.</p>")
    return f'<table class="num">{head}{"".join(rows)}</table>{note}'


def _estimator_table(block: dict) -> str:
    head = ("<tr><th>estimator</th><th>n</th><th>RMS e<sub>ω</sub> [rad/s]</th><th>rel ω</th>"
            "<th>RMS e<sub>v</sub> [m/s]</th><th>rel v</th><th>what it is</th></tr>")
    rows = [f"<tr><td class=name>{escape(n)}</td><td>{o['samples']}</td><td>{_g(o['rms_error_angular'])}</td>"
            f"<td>{_pct(o['relative_error_angular'])}</td><td>{_g(o['rms_error_linear'])}</td>"
            f"<td>{_pct(o['relative_error_linear'])}</td><td class=name>{escape(o.get('description', ''))}</td></tr>"
            for n, o in block.items()]
    return f'<table class="num">{head}{"".join(rows)}</table>'


def interpret(summary: dict, timing: dict | None = None, sweep: dict | None = None,
              min_straight_arm: float | None = None) -> list[str]:
    """Plain-language reading of the numbers, one paragraph per finding (plain text, unescaped)."""
    o, b = summary["overall"], summary["baseline_classroom"]
    est = summary["estimator"]
    out = []
    ra, rl = o.get("relative_error_angular"), o.get("relative_error_linear")
    if ra is None and rl is None:
        out.append(f"Over the evaluated span ({o['samples']} comparisons) the arm hardly moved, so only absolute "
                   f"errors mean something: RMS {_g(o['rms_error_angular'])} rad/s and {_g(o['rms_error_linear'])} m/s.")
    else:
        out.append(
            f"Over the dance (t = {o['t_start']:.2f}–{o['t_end']:.2f} s, {o['samples']} comparisons) the Jacobian "
            f"twist J_s(q) q̇ agrees with the twist measured from TF ({est}) to {_pct(ra)} (angular) and {_pct(rl)} "
            f"(linear) of the motion's RMS twist: RMS differences {_g(o['rms_error_angular'])} rad/s and "
            f"{_g(o['rms_error_linear'])} m/s against an RMS twist of {_g(o['rms_twist_angular'])} rad/s and "
            f"{_g(o['rms_twist_linear'])} m/s.")
        worst = max((ra or 0.0), (rl or 0.0))
        if worst < 0.01:
            out.append("That is agreement at the level of the numerical differencing: the Jacobian, its frames, its "
                       "signs and its timing are right. What remains is the estimator's truncation error over one pose "
                       "interval and the sampling of the joint states, not a modelling error.")
        elif worst < 0.05:
            out.append("That is close but above the numerical limit; look at the phase with the largest relative "
                       "error below for the cause (a velocity step that the pose samples straddle, a late joint state, "
                       "or servo quantisation).")
        else:
            out.append("That is too large for numerical error alone: check the frames (world vs base), the quaternion "
                       "order, the units of the screw axes, the timing (q and q̇ at the estimate's instant) and the "
                       "joint-name mapping (pitfalls 1–9).")
    if b.get("samples"):
        rb_a, rb_l = b.get("relative_error_angular"), b.get("relative_error_linear")
        imp = summary.get("improvement_over_classroom") or {}
        text = (f"The handout's classroom method on the same messages is off by {_pct(rb_a)} (angular) and "
                f"{_pct(rb_l)} (linear)")
        if imp.get("angular") and imp.get("linear"):
            text += f": {imp['angular']:.3g}× and {imp['linear']:.3g}× the error of {est}"
        text += "."
        cw = (timing or {}).get("classroom_window")
        tf = (timing or {}).get("tf")
        if cw and tf:
            text += (f" Two things make it worse: its fixed Δt = 0.1 s does not match the {1e3 * tf['median_dt']:.1f} ms "
                     f"between TF updates, so each tick's twist is scaled by ×{cw['min']:.2f}…×{cw['max']:.2f} "
                     f"({100 * cw['fraction_off']:.0f} % of the ticks more than 5 % off, pitfall 6); and its forward "
                     "difference is stamped at the end of the interval it covers, a first-order error of about "
                     "(Δt/2)|d𝒱/dt|.")
        out.append(text)
    phases = [p for p in summary["phases"] if p["name"] not in ("before", "after") and p["samples"]]
    moving = [p for p in phases if p.get("relative_error_angular") is not None or p.get("relative_error_linear") is not None]
    if moving:
        def worst_rel(p):
            return max(p.get("relative_error_angular") or 0.0, p.get("relative_error_linear") or 0.0)

        w = max(moving, key=worst_rel)
        out.append(f"The largest relative error of a phase is in '{w['name']}' ({_pct(w.get('relative_error_angular'))} "
                   f"angular, {_pct(w.get('relative_error_linear'))} linear); its largest single error is "
                   f"{_g(w['max_error_angular'])} rad/s and {_g(w['max_error_linear'])} m/s.")
    still = [p["name"] for p in phases if p not in moving]
    if still:
        out.append("In " + ", ".join(f"'{n}'" for n in still) + " the arm is still; the errors there are absolute "
                   "(rounding, or the tail of the previous motion as the servos ramp down).")
    ests = summary.get("estimators") or {}
    ranked = sorted(((n, e.get("rms_error_angular")) for n, e in ests.items()
                     if isinstance(e.get("rms_error_angular"), float) and math.isfinite(e["rms_error_angular"])),
                    key=lambda x: x[1])
    if len(ranked) >= 2:
        out.append("Ranked by RMS angular error on this run: " + ", ".join(f"{n} {_g(v)} rad/s" for n, v in ranked) +
                   ". The estimators stamped at the midpoint of their interval are second order; the classroom forms "
                   "are first order.")
    if sweep and sweep.get("slopes"):
        s = sweep["slopes"]
        out.append("On the servo model with a smooth motion and an exact reference, the fitted orders are " +
                   ", ".join(f"{n} {v:.2f}" for n, v in s.items()) +
                   ": halving the sampling period halves the classroom error and quarters the others'.")
    if min_straight_arm is not None:
        if min_straight_arm < 0.15:
            out.append(f"The elbow came within {min_straight_arm:.3f} rad of the straight-arm singularity, where J_s "
                       "loses rank and small joint-timing errors are amplified.")
        else:
            out.append(f"The elbow stayed at least {min_straight_arm:.3f} rad ({math.degrees(min_straight_arm):.0f}°) "
                       "from the straight-arm singularity: the Jacobian was well conditioned throughout.")
    return out


def _topic_rows(rec, timing: dict) -> str:
    robot = rec.robot
    why = {
        f"/{robot}/joint_states": "q of every joint by name (the driver's topic; velocities on the real arm only)",
        "/tf": "moving transforms from the state publisher: the ground-truth pose samples",
        "/tf_static": "fixed transforms (world → base, gripper frames), latched",
        f"/{robot}/commands/joint_group": "velocity commands to the arm group (the driver's interface)",
        "/end_eff_vel": "measured twist, geometry_msgs/Twist as the handout names it",
        "/vel_err": "measured − Jacobian twist, as the handout names it",
        f"/{robot}/twist/measured": "the same with a header: stamp = the estimate's instant, frame_id = world",
        f"/{robot}/twist/jacobian": "J_s q̇ at that instant, stamped",
        f"/{robot}/twist/error": "their difference, stamped",
        f"/{robot}/ee_point_velocity": "ṗ, the end-effector point's velocity (not v_s, pitfall 12)",
        f"/{robot}/manipulability": "Yoshikawa measure, condition number, straight-arm distance",
        f"/{robot}/dance/phase": "the dance segment now playing, for per-phase statistics",
    }
    rates = {f"/{robot}/joint_states": timing.get("joint_states"), "/tf": timing.get("tf")}
    rows = []
    for topic, n in sorted(rec.topics.items()):
        r = rates.get(topic)
        rate = f"{r['rate_hz']:.1f} Hz" if r else (f"≈ {n / rec.duration_s:.1f}/s" if rec.duration_s > 0 and n > 1 else "")
        rows.append(f"<tr><td class=name><code>{escape(topic)}</code></td><td class=name>{escape(rec.types.get(topic, ''))}"
                    f"</td><td>{n}</td><td>{rate}</td><td class=name>{escape(why.get(topic, ''))}</td></tr>")
    return ('<table class="num"><tr><th>topic</th><th>type</th><th>messages</th><th>rate</th><th>why</th></tr>'
            + "".join(rows) + "</table>")


def _entry_points() -> list[tuple[str, str]]:
    try:
        from importlib.metadata import entry_points

        return sorted((e.name, e.value) for e in entry_points(group="console_scripts")
                      if e.value.startswith("xsarm_twist"))
    except Exception:  # pragma: no cover - metadata of a broken install
        return []


def _mode_settings() -> dict | None:
    try:
        from xsarm_twist.resources import data_path
        from xsarm_twist.sim.configs import load_mode_config

        cfg = load_mode_config(data_path("config", "modes_velocity.yaml"))
        arm = cfg.groups.get("arm")
        return None if arm is None else {"path": cfg.path, **arm.__dict__}
    except (FileNotFoundError, ValueError, OSError):
        return None


def _nearest_sweep(sweep: dict | None, rate_hz: float | None) -> dict[str, dict] | None:
    if not sweep or not rate_hz:
        return None
    rates = sweep.get("rates_hz") or []
    if not rates:
        return None
    r = min(rates, key=lambda x: abs(math.log(x / rate_hz)))
    return {row["estimator"]: row for row in sweep["table"] if row["rate_hz"] == r}


def _choices(rec, summary: dict, timing: dict, sweep: dict | None) -> str:
    js, tf, cw = timing.get("joint_states"), timing.get("tf"), timing.get("classroom_window")
    ramp = timing.get("velocity_ramp")
    mode = _mode_settings()
    ests = summary.get("estimators") or {}
    est = summary["estimator"]
    o, b = summary["overall"], summary["baseline_classroom"]
    parts = []

    parts.append("<h3>Topic names and message types</h3>")
    parts.append(
        "<p>The arm-side names are the Interbotix stack's own (<code>/px100/joint_states</code>, "
        "<code>/px100/commands/joint_group</code>, frames <code>world</code>, <code>px100/base_link</code>, "
        "<code>px100/ee_gripper_link</code>), so the same nodes run against the real <code>xs_sdk</code> unchanged. "
        "The outputs keep the handout's names and types (<code>/end_eff_vel</code>, <code>/vel_err</code>, "
        "<code>geometry_msgs/Twist</code>) for the assignment, and add <code>TwistStamped</code> twins: a bare "
        "<code>Twist</code> has no stamp and no frame, so a plot or a bag of it cannot say which instant or which "
        "coordinates a number belongs to. This recording holds:</p>")
    parts.append(_topic_rows(rec, timing))

    eps = _entry_points()
    parts.append("<h3>Entry points</h3>")
    if eps:
        parts.append("<p>One console script per node, so <code>ros2 run xsarm_twist &lt;name&gt;</code> works in a "
                     "workspace, and one <code>xsarm-twist</code> command for everything else:</p><ul>" +
                     "".join(f"<li><code>{escape(n)}</code> → <code>{escape(v)}</code></li>" for n, v in eps) + "</ul>")
    else:
        parts.append("<p>(package metadata not found: the entry points could not be listed)</p>")

    parts.append("<h3>Operating mode</h3>")
    txt = ("The arm group runs in <b>velocity</b> mode, because the dance is a programme of joint velocities and "
           "the Jacobian maps joint velocities to the twist.")
    if mode:
        txt += (f" Profile <b>{escape(mode['profile_type'])}</b> with profile_acceleration "
                f"<b>{mode['profile_acceleration']} ms</b> (the shipped <code>config/{escape(Path(mode['path']).name)}"
                "</code>, the handout's values): each "
                "change of goal velocity is ramped over that time, which spares the gearboxes the handout's 1 rad/s "
                "steps but means that for that long the actual velocity is not the commanded one (pitfall 8).")
    if ramp:
        txt += (f" Measured on this run: the {escape(ramp['joint'])} reached its steady {ramp['steady_speed']:.3g} "
                f"rad/s in '{escape(ramp['phase'])}' after a {1e3 * ramp['ramp_s']:.0f} ms ramp.")
    elif rec.joint_states.velocity is None:
        txt += " (The joint states of this recording carry no velocities, so the ramp cannot be measured here.)"
    txt += (" Hence the monitor never multiplies the command into the Jacobian: it uses the measured joint "
            "positions at the instant of each pose estimate.")
    parts.append(f"<p>{txt}</p>")

    parts.append("<h3>Sampling period</h3>")
    txt = ("The monitor has no timer: each new pose sample from TF produces one estimate, with Δt taken from the "
           "message stamps.")
    if js:
        txt += (f" Joint states arrived at {js['rate_hz']:.1f} Hz (median Δt {1e3 * js['median_dt']:.2f} ms, "
                f"σ {1e3 * js['std_dt']:.3f} ms, range {1e3 * js['min_dt']:.2f}–{1e3 * js['max_dt']:.2f} ms)")
    if tf:
        txt += (f"; TF pose samples at {tf['rate_hz']:.1f} Hz (median Δt {1e3 * tf['median_dt']:.1f} ms, "
                f"range {1e3 * tf['min_dt']:.1f}–{1e3 * tf['max_dt']:.1f} ms).")
    if cw:
        txt += (f" A fixed 0.1 s timer on these messages would see its window hold a varying number of TF updates: "
                f"dividing by 0.1 s instead of the true interval scales the twist by ×{cw['min']:.2f} to "
                f"×{cw['max']:.2f} (median ×{cw['median']:.2f}, σ {cw['std']:.2f}; {cw['zero']} of {cw['ticks']} "
                "ticks saw no new pose at all) — pitfall 6, measured.")
    if timing.get("commands_per_s"):
        txt += f" Commands went out at ≈ {timing['commands_per_s']:.0f}/s."
    parts.append(f"<p>{txt}</p>")

    parts.append("<h3>Numeric differencing window</h3>")
    txt = ("One pose interval, the shortest there is, differenced on SE(3) and stamped at its midpoint, where a "
           "first difference is second-order accurate; the Jacobian side is evaluated at that same midpoint.")
    if tf:
        txt += f" Here that window is {1e3 * tf['median_dt']:.1f} ms (median)."
    if ests:
        lo = ests.get(est, o)
        txt += (f" On this run {escape(est)} gives {_pct(lo.get('relative_error_angular'))} / "
                f"{_pct(lo.get('relative_error_linear'))} (ω / v relative RMS error)")
        if "classroom" in ests:
            c = ests["classroom"]
            txt += (f"; the classroom forward difference on the very same windows, stamped at their end, "
                    f"{_pct(c.get('relative_error_angular'))} / {_pct(c.get('relative_error_linear'))}")
        txt += (f"; the full classroom method (0.1 s timer) {_pct(b.get('relative_error_angular'))} / "
                f"{_pct(b.get('relative_error_linear'))}, {_ratio(b.get('rms_error_angular'), o.get('rms_error_angular'))}"
                " the angular error of ours.")
    near = _nearest_sweep(sweep, tf["rate_hz"] if tf else None)
    if near and est in near and "classroom" in near:
        r = near[est]
        txt += (f" On the sweep's smooth test motion at the nearest rate, {r['rate_hz']:g} Hz, {escape(est)} is off by "
                f"{100 * r['rms_error_relative']:.2g} % and the classroom formula by "
                f"{100 * near['classroom']['rms_error_relative']:.2g} % (both grow with the motion's speed and "
                "bandwidth; the ratio is what carries over): a longer window only adds truncation error, and the "
                "remedy for a slow TF stream is a faster one, not a longer window.")
    parts.append(f"<p>{txt}</p>")
    if ests:
        parts.append(_estimator_table(ests))

    q = summary.get("qdot_sources") or {}
    parts.append("<h3>Joint velocities for the Jacobian</h3>")
    txt = (f"q̇ = <b>{escape(summary.get('qdot_source', ''))}</b>. The secant of the joint positions over the pose "
           "interval is exactly the motion that interval's pose difference saw, needs no velocity field (the "
           "Interbotix simulator sends none, pitfall 10), and is immune to the servo's 0.024 rad/s velocity "
           "quantisation.")
    if "positions" in q and "measured" in q:
        p_, m_ = q["positions"], q["measured"]
        txt += (f" On this run: positions {_pct(p_.get('relative_error_angular'))} / "
                f"{_pct(p_.get('relative_error_linear'))}, reported velocities {_pct(m_.get('relative_error_angular'))}"
                f" / {_pct(m_.get('relative_error_linear'))} (ω / v).")
    parts.append(f"<p>{txt}</p>")
    return "\n".join(parts)


def _recording_section(rec, summary: dict) -> str:
    meta = "".join(f"<tr><td class=name>{escape(k)}</td><td class=name>{escape(str(v))}</td></tr>"
                   for k, v in sorted(rec.metadata.items()))
    size = rec.path.stat().st_size if rec.path.exists() else 0
    warn = "".join(f"<li class=warn>{escape(w)}</li>" for w in rec.warnings)
    return (f"<p><code>{escape(str(rec.path))}</code>: {size / 1e6:.2f} MB, {rec.duration_s:.2f} s, "
            f"{sum(rec.topics.values())} messages, MCAP profile '{escape(rec.profile)}', written by "
            f"'{escape(rec.library)}'{' — <b class=warn>truncated</b>' if rec.truncated else ''}.</p>"
            + (f"<ul>{warn}</ul>" if warn else "<p>No warnings.</p>")
            + (f'<table class="num"><tr><th>metadata</th><th>value</th></tr>{meta}</table>' if meta else ""))


# ------------------------------------------------------------------------------ entry point
def write_report(rec, summary: dict, series: dict[str, TwistSeries], out_dir: str | Path, *,
                 sweep: dict | None = None, animation: str | Path | None = None,
                 model: RobotModel | None = None) -> Path:
    """Write ``out_dir/report.html`` (self-contained) and its PNGs; return the HTML's path.

    Args:
        rec: The :class:`~xsarm_twist.analysis.recording.Recording`.
        summary: The ``summary.json`` dict (from the demo or :func:`~xsarm_twist.analysis.analyze.analyze_recording`);
            its ``estimators``, ``qdot_sources`` and ``timing`` blocks are computed when absent
            (the dict itself is not modified).
        series: ``{summary["estimator"]: main series, "classroom": timer baseline}``.
        out_dir: Folder for report.html and the PNGs.
        sweep: A sweep result dict (``SweepResult.as_dict()``); default ``summary["sweep"]``, else a
            quick sweep on the servo model (~0.3 s).
        animation: A GIF to embed (from :func:`~xsarm_twist.analysis.animation.animate_series`).
        model: The robot (default PX100).
    """
    from xsarm_twist.analysis import derive
    from xsarm_twist.analysis.mathml import method_equations

    model = model or px100_model()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = dict(summary)
    est = summary["estimator"]
    main = series[est]
    classroom = series.get("classroom")
    if "estimators" not in summary or "qdot_sources" not in summary:
        from xsarm_twist.analysis.analyze import estimator_overview, known_qdot_overalls, qdot_source_overview
        from xsarm_twist.analysis.evaluate import events_from_recording

        events = events_from_recording(rec, model)
        qsrc = summary.get("qdot_source", "positions")
        if "estimators" not in summary:
            summary["estimators"], _ = estimator_overview(rec, qsrc, model, events, known={est: main},
                                                          baseline=summary["baseline_classroom"])
        if "qdot_sources" not in summary:
            summary["qdot_sources"] = {"estimator": est, **qdot_source_overview(rec, est, model, events,
                                                                                known_qdot_overalls(summary))}
    if not summary.get("timing"):
        from xsarm_twist.analysis.timing import stream_timing

        summary["timing"] = stream_timing(rec, model)
    timing = summary["timing"]
    if sweep is None:
        sweep = summary.get("sweep")
    if sweep is None:
        from xsarm_twist.analysis.sweep import run_sweep

        sweep = run_sweep(model=model).as_dict()

    phases, origin = list(rec.phases), rec.origin_ns
    from xsarm_twist.core.comparison import NEAR_SINGULAR_RAD
    from xsarm_twist.core.safety import SafetyConfig

    fields = SafetyConfig.__dataclass_fields__
    thresholds = {"safety filter slows down": float(fields["singularity_slowdown"].default),
                  "safety filter stops": float(fields["singularity_stop"].default),
                  "monitor flags near-singular": NEAR_SINGULAR_RAD}
    figs = [
        (plots.plot_twist_components(main, out / "twist.png", phases, origin),
         f"Each component of the twist measured from TF ({est}, line) and J_s(q) q̇ (dots), in world coordinates."),
        (plots.plot_errors({est: main, **({"classroom (10 Hz timer, Δt 0.1 s)": classroom} if classroom is not None
                                          and len(classroom) else {})}, out / "error.png", phases, origin),
         "Size of the error over time, log scale: ours and the handout's classroom method on the same messages."),
        (plots.plot_contributions(main, model, out / "contributions.png", phases, origin),
         "Each joint's contribution J_i q̇_i (column i of J_s times q̇_i) to ω_s and to the tool point velocity ṗ: "
         "its size (left) and its signed component along the total (right; the joints' lines add up to the dashed "
         "total)."),
        (plots.plot_manipulability(main, model, out / "manipulability.png", phases, origin, thresholds),
         "Yoshikawa manipulability and condition number of J_b along the path, and the elbow's distance from the "
         "straight-arm singularity with the thresholds the safety filter and the monitor use."),
        (plots.plot_sweep(sweep, out / "sweep.png"),
         "RMS error against the exact twist versus sampling period for each estimator (servo model, smooth motion; "
         "<code>xsarm-twist sweep</code>), log–log; the legend gives the fitted slopes (orders)."),
    ]
    min_dist = float(main.straight_arm_distance.min()) if len(main) else None

    J = derive.symbolic_jacobian_space(model)
    equations = method_equations(model, derive.format_mathml(J))

    title = f"{model.name.upper()} twist report — {escape(rec.path.name)}"
    o = summary["overall"]
    html = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{title}</title><style>{_CSS}</style></head><body><main>",
        f"<h1>{title}</h1>",
        f"<p class=meta>Profile <b>{escape(str(summary.get('profile', '')))}</b>, estimator <b>{escape(est)}</b>, "
        f"q̇ from <b>{escape(str(summary.get('qdot_source', '')))}</b>; {o['samples']} comparisons over "
        f"{o['t_end'] - o['t_start']:.2f} s. Generated {datetime.datetime.now().isoformat(timespec='seconds')} by "
        "xsarm_twist.</p>",
        "<nav>" + "".join(f'<a href="#s{i}">{s}</a>' for i, s in enumerate(SECTIONS)) + "</nav>",
        f'<h2 id="s0">{SECTIONS[0]}</h2>', _summary_table(summary),
        f'<h2 id="s1">{SECTIONS[1]}</h2>',
        *(f"<p>{escape(p)}</p>" for p in interpret(summary, timing, sweep, min_dist)),
        f'<h2 id="s2">{SECTIONS[2]}</h2>',
        *(_figure(p, c) for p, c in figs),
    ]
    if animation is not None and Path(animation).exists():
        html.append(_figure(Path(animation), "The arm as a stick figure (URDF chain) doing the dance; arrows: ω_s and "
                                             "the end-effector point velocity ṗ at the gripper, v_s at the base "
                                             "origin.", mime="image/gif"))
    html.append(f'<h2 id="s3">{SECTIONS[3]}</h2>')
    for heading, expl, eq in equations:
        html.append(f"<h3>{escape(heading)}</h3><p>{escape(expl)}</p><div class=eq>{eq}</div>")
    html += [f'<h2 id="s4">{SECTIONS[4]}</h2>', _choices(rec, summary, timing, sweep),
             f'<h2 id="s5">{SECTIONS[5]}</h2>', _recording_section(rec, summary),
             "</main></body></html>"]
    path = out / "report.html"
    path.write_text("\n".join(html), encoding="utf-8")
    return path
