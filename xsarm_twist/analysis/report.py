"""The HTML report of a run: one self-contained file that reads offline.

:func:`write_report` renders ``report.html`` and the PNGs it embeds into a folder. The HTML holds
everything: images as base64 ``data:`` URIs, equations as MathML (rendered natively by the
browser, no MathJax, no web fonts, a font stack with OpenType MATH tables so that fences stretch
and accents sit on their letters), styles inline, no scripts. It is rendered from one jinja2
template with autoescaping on: every value from a recording is escaped, and only the MathML and
the report's own fragments are marked safe. Sections:

1. Summary: per phase, our estimator beside classroom_timer (the handout's node), absolute and
   relative.
2. What the numbers mean: sentences generated from this run's numbers.
3. Plots: twist components, error over time, joint contributions, manipulability, error vs
   sampling rate (the servo-model sweep), and the animation when one was rendered; for a run
   with twist segments also the desired against the recorded gripper path and the commanded
   against the measured gripper-point velocity (the Summary then has a twist-segment table too).
4. Method: quaternion → R, [𝒱] = Ṫ T⁻¹ and the estimators' discrete forms, the screw axes and M
   (from the model), J_s by the product of exponentials and in closed form (sympy), the twist
   equations; with twist segments, resolved rate (task rows, damped least squares, feedback).
5. Engineering choices: topics, message types, entry points, operating mode, sampling period,
   differencing window, q̇ source — each justified with this run's measured numbers.
6. Recording: the file, its topics and any warnings.

Nothing is computed here: :class:`~xsarm_twist.analysis.analyze.Analysis` holds the numbers
(:func:`~xsarm_twist.analysis.analyze.complete_analysis`), and this module renders them: the
template, and the figures drawn from the analysis's series (:func:`start_figures`). The parts that
do not depend on the recording (the closed-form J_s, which needs sympy, and the sweep with its
plot) can be prepared in a helper process while a run is still going: :class:`ReportWorker` (the
demo starts one before its nodes).
"""

from __future__ import annotations

import base64
import datetime
import math
import struct
import time
from concurrent.futures import Future
from pathlib import Path

from jinja2 import DictLoader, Environment, FileSystemBytecodeCache, StrictUndefined
from markupsafe import Markup

from xsarm_twist.analysis.analyze import ESTIMATOR_DESCRIPTIONS, static_parts
from xsarm_twist.analysis.mathml import literal, plain, prose, tex
from xsarm_twist.analysis.metrics import format_percent
from xsarm_twist.core import contract
from xsarm_twist.core.model import RobotModel, px100_model

__all__ = ["write_report", "start_figures", "Figures", "interpret", "twist_findings", "SECTIONS", "ReportWorker",
           "ESTIMATOR_LABELS", "ReportError", "REPORT_FILES", "remove_stale_outputs"]

SECTIONS = ("Summary", "What the numbers mean", "Plots", "Method", "Engineering choices", "Recording")
"""Headings of the report's sections, in order."""

ESTIMATOR_LABELS = ESTIMATOR_DESCRIPTIONS
"""The estimator table's descriptions: :data:`xsarm_twist.analysis.analyze.ESTIMATOR_DESCRIPTIONS`."""

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:0;color:#1d1d1f;
background:#fafafa;line-height:1.45}
main{max-width:1240px;margin:0 auto;padding:1.2em 1.5em 3em;background:#fff;display:flex;flex-direction:column}
main>*{min-width:0}
h1{font-size:1.6em;margin:.2em 0 .1em}h2{font-size:1.3em;border-bottom:2px solid #d0d7de;padding-bottom:.2em;
margin-top:1.8em}h3{font-size:1.05em;margin:1.2em 0 .3em}
.meta{color:#555;font-size:.9em}
table{border-collapse:collapse;margin:.6em 0;font-size:.88em}
th,td{border:1px solid #d0d7de;padding:.25em .55em;text-align:left;vertical-align:top}
th{background:#f3f5f7}
table.num td{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
table.num td.name{text-align:left;white-space:normal}
tr.overall td{font-weight:600;background:#f7faff}
.figs{display:grid;grid-template-columns:minmax(0,1fr)}.figs img{margin-top:1em}
.caption{color:#444;font-size:.9em;margin:.3em 0 0}
img{max-width:100%;height:auto;border:1px solid #e5e5e5}
.eq{overflow-x:auto;overflow-y:hidden;padding:.3em 0}
math{font-family:MATHFONTS;font-size:1.1em}
math[display="block"]{margin:.45em 0}
math.wide{font-size:.98em}
mtd{padding:.28em .55em}
math.wide mtd{padding:.5em .5em}
.warn{color:#8a4b00}
code{background:#f3f5f7;padding:0 .25em;border-radius:3px}
nav a{margin-right:1em}
"""

ROUNDING = 1e-10
"""Errors below this [rad/s], [m/s] are rounding: no ratio is formed with them."""


# ------------------------------------------------------------------------------ formatting
_SUPERSCRIPT_DIGITS = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


def _g(x, digits: int = 3) -> str:
    """A number to ``digits`` significant figures, trailing zeros kept, so that the numbers of a column
    read alike: 0.0466, 1.00, and below 0.001 or from 10⁴ on as 4.00×10⁻⁵ (never "4e-05")."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    x = float(x)
    if x == 0.0:
        return "0"
    if 10.0 ** digits <= abs(x) < 1e4:  # 1270: whole, as "g" would write 1.27e+03
        return f"{x:.0f}"
    if 1e-3 <= abs(x) < 1e4:
        out = f"{x:#.{digits}g}"
        return out[:-1] if out.endswith(".") else out
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return f"{mantissa}×10{str(int(exponent)).translate(_SUPERSCRIPT_DIGITS)}"


def _times(r: float) -> str:
    """A ratio as the console prints it: whole from 100 on (4372×), else 3 significant figures (26.9×)."""
    return f"{r:.0f}×" if r >= 100.0 else f"{r:#.3g}×"


def _pct(x, digits: int = 3) -> str:
    """A relative error in %, as :func:`_g` writes numbers (26.0 %, not 26 %, beside 24.2 %); a no-break
    space before "%", so that the sign never wraps onto a line of its own."""
    if x is not None and math.isfinite(x) and abs(x) >= 1e-5:
        return f"{_g(100.0 * x, digits)}\u00a0%"
    return format_percent(x, digits, sep="\u00a0")


def _ratio(a, b) -> str:
    ok = all(isinstance(x, (int, float)) and math.isfinite(x) and x > ROUNDING for x in (a, b))
    return _times(a / b) if ok else "—"


def _png_size(data: bytes) -> tuple[int, int]:
    if data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR":
        raise ValueError("not a PNG")
    return struct.unpack(">II", data[16:24])


def _gif_size(data: bytes) -> tuple[int, int]:
    if data[:6] not in (b"GIF87a", b"GIF89a"):
        raise ValueError("not a GIF")
    return struct.unpack("<HH", data[6:10])


def _image(path: str | Path, caption: str) -> dict:
    """An embedded image: data URI, its pixel size from the file's header, alt and caption text."""
    data = Path(path).read_bytes()
    gif = data[:3] == b"GIF"
    w, h = _gif_size(data) if gif else _png_size(data)
    mime = "image/gif" if gif else "image/png"
    return {"src": f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}", "width": w, "height": h,
            "caption": caption}


def interpret(summary: dict, timing: dict | None = None, sweep: dict | None = None,
              min_straight_arm: float | None = None) -> list[str]:
    """Plain-language reading of the numbers, one paragraph per finding: text with inline maths between
    ``$…$`` (:func:`~xsarm_twist.analysis.mathml.prose`; unescaped)."""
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
            f"twist $J_s(q) q̇$ agrees with the twist measured from TF ({est}) to {_pct(ra)} (angular) and {_pct(rl)} "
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
                       "order, the units of the screw axes, the timing (q and $q̇$ at the estimate's instant) and the "
                       "joint-name mapping (pitfalls 1–9).")
    if b.get("samples"):
        rb_a, rb_l = b.get("relative_error_angular"), b.get("relative_error_linear")
        imp = summary.get("improvement_over_classroom") or {}
        text = (f"The handout's node (classroom_timer: a 10 Hz timer with a fixed Δt = 0.1 s) on the same messages "
                f"is off by {_pct(rb_a)} (angular) and {_pct(rb_l)} (linear)")
        if imp.get("angular") and imp.get("linear"):
            text += f": {_times(imp['angular'])} and {_times(imp['linear'])} the error of {est}"
        text += "."
        cw = (timing or {}).get("classroom_window")
        tf = (timing or {}).get("tf")
        if cw and tf:
            text += (f" Two things make it worse: its fixed Δt = 0.1 s does not match the {1e3 * tf['median_dt']:.1f} ms "
                     f"between TF updates, so each tick's twist is scaled by ×{cw['min']:.2f}…×{cw['max']:.2f} "
                     f"({100 * cw['fraction_off']:.0f} % of the ticks more than 5 % off, pitfall 6); and its forward "
                     "difference is stamped at the end of the interval it covers, a first-order error of about "
                     "$(Δt/2)\\,|d𝒱/dt|$.")
        out.append(text)
    phases = [p for p in summary["phases"] if p["name"] not in ("before", "after") and p["samples"]]
    moving = [p for p in phases if p.get("relative_error_angular") is not None or p.get("relative_error_linear") is not None]
    if moving:
        def worst_rel(p):
            return max(p.get("relative_error_angular") or 0.0, p.get("relative_error_linear") or 0.0)

        w = max(moving, key=worst_rel)
        out.append(f"The largest relative error of a phase is in '{literal(w['name'])}' ({_pct(w.get('relative_error_angular'))} "
                   f"angular, {_pct(w.get('relative_error_linear'))} linear); its largest single error is "
                   f"{_g(w['max_error_angular'])} rad/s and {_g(w['max_error_linear'])} m/s.")
    still = [p["name"] for p in phases if p not in moving]
    if still:
        out.append("In " + ", ".join(f"'{literal(n)}'" for n in still) + " the arm is still; the errors there are absolute "
                   "(rounding, or the tail of the previous motion as the servos ramp down).")
    ests = summary.get("estimators") or {}
    ranked = sorted(((n, e.get("rms_error_angular")) for n, e in ests.items()
                     if isinstance(e.get("rms_error_angular"), float) and math.isfinite(e["rms_error_angular"])),
                    key=lambda x: x[1])
    if len(ranked) >= 2:
        out.append("Ranked by RMS angular error on this run: " + ", ".join(f"{literal(n)} {_g(v)} rad/s" for n, v in ranked) +
                   ". The estimators stamped at the midpoint of their interval are second order; classroom and "
                   "classroom_timer, stamped at its end, are first order.")
    if sweep and sweep.get("slopes"):
        s = sweep["slopes"]
        out.append("On the servo model with a smooth motion and an exact reference, the fitted orders are " +
                   ", ".join(f"{n} {v:.2f}" for n, v in s.items()) +
                   ": halving the sampling period halves the classroom error and quarters the others'.")
    if min_straight_arm is not None:
        if min_straight_arm < 0.15:
            out.append(f"The elbow came within {min_straight_arm:.3f} rad of the straight-arm singularity, where $J_s$ "
                       "loses rank and small joint-timing errors are amplified.")
        else:
            out.append(f"The elbow stayed at least {min_straight_arm:.3f} rad ({math.degrees(min_straight_arm):.0f}°) "
                       "from the straight-arm singularity: the Jacobian was well conditioned throughout.")
    return out


def twist_findings(summary: dict) -> list[str]:
    """Plain-language reading of the twist segments' numbers (none without twist segments), as
    :func:`interpret`'s."""
    out = []
    for g in summary.get("twist_segments") or []:
        te = g.get("rms_twist_error") or {}
        text = (f"In the twist segment '{literal(g['name'])}' the gripper point stayed within {_g(_kilo(g.get('max_path_error_m')))} mm "
                f"of the reference the commander tracked (RMS {_g(_kilo(g.get('rms_path_error_m')))} mm) and the pitch within "
                f"{_g(g.get('max_pitch_error_rad'))} rad over {g.get('ticks', 0)} ticks.")
        if te.get("velocity_m_s") is not None and g.get("rms_commanded_speed_m_s"):
            text += (f" The velocity measured from TF differs from the one commanded by {_g(_kilo(te['velocity_m_s']))} mm/s "
                     f"RMS, against an RMS commanded speed of {_g(_kilo(g['rms_commanded_speed_m_s']))} mm/s: what the "
                     "servos did not follow of each command (their ramp and velocity steps), which the path feedback "
                     "then corrects.")
        out.append(text)
    return out


def _kilo(x):
    """m → mm (and m/s → mm/s); None stays None."""
    return None if x is None else 1e3 * x


# ------------------------------------------------------------------------------ the template
# The figures' captions come before all their images in the page and the grid places each under its
# image, for the reason given at _PAGE_ORDER: no inline MathML between two images' data.
_PARTS = {
    "head": r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{{ title }}</title><style>{{ css }}</style></head><body><main>
<h1>{{ title }}</h1>
<p class="meta">Profile <b>{{ summary.profile }}</b>, estimator <b>{{ est }}</b>, {{ m("q̇") }} from <b>{{ summary.qdot_source }}</b>;
{{ o.samples }} comparisons over {{ "%.2f"|format(o.t_end - o.t_start) }} s. Generated {{ generated }} by xsarm_twist.</p>
<nav>{% for s in sections %}<a href="#s{{ loop.index0 }}">{{ s }}</a>{% endfor %}</nav>
""",
    "Summary": r"""
<h2 id="s0">{{ sections[0] }}</h2>
<table class="num">
<tr><th rowspan="2">phase</th><th rowspan="2">t [s]</th><th rowspan="2">n</th><th colspan="4">ours: {{ est }}</th>
<th colspan="5">classroom_timer (the handout's node: 10 Hz timer, Δt = 0.1 s)</th><th colspan="2">classroom_timer / ours</th></tr>
<tr><th>RMS {{ m("e_ω") }} [rad/s]</th><th>rel ω</th><th>RMS {{ m("e_v") }} [m/s]</th><th>rel v</th>
<th>n</th><th>RMS {{ m("e_ω") }} [rad/s]</th><th>rel ω</th><th>RMS {{ m("e_v") }} [m/s]</th><th>rel v</th><th>ω</th><th>v</th></tr>
{% for r in summary_rows %}<tr{% if r.p.name == "overall" %} class="overall"{% endif %}><td class="name">{{ r.p.name }}</td>
<td>{{ "%.2f"|format(r.p.t_start) }}–{{ "%.2f"|format(r.p.t_end) }}</td><td>{{ r.p.samples }}</td>
<td>{{ r.p.rms_error_angular|g }}</td><td>{{ r.p.relative_error_angular|pct }}</td><td>{{ r.p.rms_error_linear|g }}</td><td>{{ r.p.relative_error_linear|pct }}</td>
{% if r.b %}<td>{{ r.b.samples }}</td><td>{{ r.b.rms_error_angular|g }}</td><td>{{ r.b.relative_error_angular|pct }}</td><td>{{ r.b.rms_error_linear|g }}</td><td>{{ r.b.relative_error_linear|pct }}</td>
<td>{{ ratio(r.b.rms_error_angular, r.p.rms_error_angular) }}</td><td>{{ ratio(r.b.rms_error_linear, r.p.rms_error_linear) }}</td>
{% else %}{% for _ in range(7) %}<td>—</td>{% endfor %}{% endif %}</tr>
{% endfor %}</table>
<p class="meta">Errors are {{ m("|𝒱̂ − J_s(q) q̇|") }} (measured minus Jacobian) in world coordinates [rad/s], [m/s]; rel = RMS error / RMS twist of the span
(— when the arm is still there, where a relative error means nothing). The classroom_timer columns apply the handout's own node
to the same messages; the headline ratio below compares {{ est }} with it.</p>
{% if twist_rows %}<h3>Twist segments</h3>
<table class="num"><tr><th>segment</th><th>t [s]</th><th>ticks</th><th>RMS {{ m("|e_p|") }} [mm]</th><th>max {{ m("|e_p|") }} [mm]</th>
<th>max {{ m("|e_θ|") }} [rad]</th><th>RMS {{ m("|ṗ_{cmd} − ṗ|") }} [mm/s]</th><th>RMS {{ m("|θ̇_{cmd} − θ̇|") }} [rad/s]</th>
<th>RMS commanded speed [mm/s]</th></tr>
{% for g in twist_rows %}<tr><td class="name">{{ g.name }}</td><td>{{ "%.2f"|format(g.t_start) }}–{{ "%.2f"|format(g.t_end) }}</td><td>{{ g.ticks }}</td>
<td>{{ g.rms_path_error_m|mm }}</td><td>{{ g.max_path_error_m|mm }}</td><td>{{ g.max_pitch_error_rad|g }}</td>
<td>{{ g.rms_twist_error.velocity_m_s|mm }}</td><td>{{ g.rms_twist_error.pitch_rate_rad_s|g }}</td><td>{{ g.rms_commanded_speed_m_s|mm }}</td></tr>
{% endfor %}</table>
{% for para in shapes %}<p class="meta">{{ para|prose }}</p>
{% endfor %}
<p class="meta">{{ m("e_p = p_{ref} − p") }} and {{ m("e_θ = θ_{ref} − θ") }} as the commander published them at each tick;
{{ m("ṗ") }} is the velocity of the gripper point (ee_gripper_link origin) in world, measured by differencing the TF poses.</p>
{% endif %}""",
    "What the numbers mean": r"""
<h2 id="s1">{{ sections[1] }}</h2>
{% for para in findings %}<p>{{ para|prose }}</p>
{% endfor %}""",
    "Plots": r"""
<h2 id="s2">{{ sections[2] }}</h2>
<div class="figs">
{% for f in figures %}<p class="caption" id="fig{{ loop.index }}" style="grid-row:{{ 2 * loop.index }}">{{ f.caption|prose }}</p>
{% endfor %}{% for f in figures %}<img src="{{ f.src }}" width="{{ f.width }}" height="{{ f.height }}" alt="{{ f.caption|plain }}" aria-describedby="fig{{ loop.index }}" style="grid-row:{{ 2 * loop.index - 1 }}">
{% endfor %}</div>""",
    "Method": r"""
<h2 id="s3">{{ sections[3] }}</h2>
{% for heading, expl, eq in equations %}<h3>{{ heading }}</h3><p>{{ expl }}</p><div class="eq">{{ eq }}</div>
{% endfor %}""",
    "Engineering choices": r"""
<h2 id="s4">{{ sections[4] }}</h2>
<h3>Topic names and message types</h3>
<p>The arm-side names are the Interbotix stack's own (<code>/{{ robot }}/joint_states</code>, <code>/{{ robot }}/commands/joint_group</code>,
frames <code>world</code>, <code>{{ robot }}/base_link</code>, <code>{{ robot }}/ee_gripper_link</code>), so the same nodes run against the
real <code>xs_sdk</code> unchanged. The outputs keep the handout's names and types (<code>/end_eff_vel</code>, <code>/vel_err</code>,
<code>geometry_msgs/Twist</code>) for the assignment, and add <code>TwistStamped</code> twins: a bare <code>Twist</code> has no stamp
and no frame, so a plot or a bag of it cannot say which instant or which coordinates a number belongs to. This recording holds
{{ topics|length }} topics:</p>
<table class="num"><tr><th>topic</th><th>type</th><th>messages</th><th>rate [Hz]</th><th>why</th></tr>
{% for t in topics %}<tr><td class="name"><code>{{ t.topic }}</code></td><td class="name">{{ t.type }}</td><td>{{ t.n }}</td><td>{{ t.rate }}</td><td class="name">{{ t.why|prose }}</td></tr>
{% endfor %}</table>
<p class="meta">Rates: from the median interval between messages for the joint states and TF, messages ÷ the recording's duration for the others.
{%- if empty_topics %} Subscribed to but never published on this run (not in the table): {% for t in empty_topics %}<code>{{ t }}</code>{{ ", " if not loop.last }}{% endfor %}.{% endif %}</p>

<h3>Entry points</h3>
{% if entry_points %}<p>One console script per node, so <code>ros2 run xsarm_twist &lt;name&gt;</code> works in a workspace, and one
<code>xsarm-twist</code> command for everything else:</p>
<ul>{% for n, v in entry_points %}<li><code>{{ n }}</code> → <code>{{ v }}</code></li>{% endfor %}</ul>
{% else %}<p>(package metadata not found: the entry points could not be listed)</p>{% endif %}

<h3>Operating mode</h3>
<p>The arm group runs in <b>velocity</b> mode, because the dance is a programme of joint velocities and the Jacobian maps joint
velocities to the twist.
{%- if mode %} Profile <b>{{ mode.profile_type }}</b> with profile_acceleration <b>{{ mode.profile_acceleration }} ms</b> (the shipped
<code>config/{{ mode.file }}</code>, the handout's values): each change of goal velocity is ramped over that time, which spares the
gearboxes the handout's 1 rad/s steps but means that for that long the actual velocity is not the commanded one (pitfall 8).{% endif %}
{%- if ramp %} Measured on this run: the {{ ramp.joint }} reached its steady {{ ramp.steady_speed|g }} rad/s in '{{ ramp.phase }}'
after a {{ "%.0f"|format(1e3 * ramp.ramp_s) }} ms ramp.{% elif no_velocities %} (The joint states of this recording carry no velocities, so the
ramp cannot be measured here.){% endif %} Hence the monitor never multiplies the command into the Jacobian: it uses the measured
joint positions at the instant of each pose estimate.</p>

<h3>Sampling period</h3>
<p>The monitor has no timer: each new pose sample from TF produces one estimate, with Δt taken from the message stamps.
{%- if js %} Joint states arrived at {{ "%.1f"|format(js.rate_hz) }} Hz (median Δt {{ ms(js.median_dt, 2) }} ms, σ {{ ms(js.std_dt, 3) }} ms,
range {{ ms(js.min_dt, 2) }}–{{ ms(js.max_dt, 2) }} ms){% endif %}
{%- if tf %}; TF pose samples at {{ "%.1f"|format(tf.rate_hz) }} Hz (median Δt {{ ms(tf.median_dt, 1) }} ms, range
{{ ms(tf.min_dt, 1) }}–{{ ms(tf.max_dt, 1) }} ms).{% endif %}
{%- if cw %} A fixed 0.1 s timer on these messages (classroom_timer) would see its window hold a varying number of TF updates:
dividing by 0.1 s instead of the true interval scales the twist by ×{{ "%.2f"|format(cw.min) }} to ×{{ "%.2f"|format(cw.max) }}
(median ×{{ "%.2f"|format(cw.median) }}, σ {{ "%.2f"|format(cw.std) }}; {{ cw.zero }} of {{ cw.ticks }} ticks saw no new pose at all)
— pitfall 6, measured.{% endif %}
{%- if commands_per_s %} Commands went out at {{ "%.1f"|format(commands_per_s) }} Hz.{% endif %}</p>

<h3>Numeric differencing window</h3>
<p>One pose interval, the shortest there is, differenced on SE(3) and stamped at its midpoint, where a first difference is
second-order accurate; the Jacobian side is evaluated at that same midpoint.
{%- if tf %} Here that window is {{ ms(tf.median_dt, 1) }} ms (median).{% endif %}
{%- if ests %} On this run {{ est }} gives {{ lo.relative_error_angular|pct }} / {{ lo.relative_error_linear|pct }} (ω / v relative RMS error)
{%- if ests.classroom %}; the classroom estimator (forward difference on the very same windows, stamped at their end)
{{ ests.classroom.relative_error_angular|pct }} / {{ ests.classroom.relative_error_linear|pct }}{% endif %}; classroom_timer (the handout's
node) {{ b.relative_error_angular|pct }} / {{ b.relative_error_linear|pct }}, {{ ratio(b.rms_error_angular, o.rms_error_angular) }} the
angular error of ours.{% endif %}
{%- if near %} On the sweep's smooth test motion at the nearest rate, {{ "%g"|format(near.rate_hz) }} Hz, {{ est }} is off by
{{ near.ours|pct }} and the classroom formula by {{ near.classroom|pct }} (both grow with the
motion's speed and bandwidth; the ratio is what carries over): a longer window only adds truncation error, and the remedy for a slow
TF stream is a faster one, not a longer window.{% endif %}</p>
{% if ests %}<table class="num"><tr><th>estimator</th><th>n</th><th>RMS {{ m("e_ω") }} [rad/s]</th><th>rel ω</th><th>RMS {{ m("e_v") }} [m/s]</th>
<th>rel v</th><th>formula</th><th>what it is</th></tr>
{% for name, e in ests.items() %}<tr><td class="name">{{ name }}</td><td>{{ e.samples }}</td><td>{{ e.rms_error_angular|g }}</td>
<td>{{ e.relative_error_angular|pct }}</td><td>{{ e.rms_error_linear|g }}</td><td>{{ e.relative_error_linear|pct }}</td>
<td class="name">{{ formulas.get(name, "") }}</td><td class="name">{{ labels.get(name, e.get("description", ""))|prose }}</td></tr>
{% endfor %}</table>{% endif %}

<h3>Joint velocities for the Jacobian</h3>
<p>{{ m("q̇") }} = <b>{{ summary.qdot_source }}</b>. The secant of the joint positions over the pose interval is exactly the motion that
interval's pose difference saw, needs no velocity field (the Interbotix simulator sends none, pitfall 10), and is immune to the
servo's 0.024 rad/s velocity quantisation.
{%- if qsrc %} On this run: positions {{ qsrc.positions.relative_error_angular|pct }} / {{ qsrc.positions.relative_error_linear|pct }},
reported velocities {{ qsrc.measured.relative_error_angular|pct }} / {{ qsrc.measured.relative_error_linear|pct }} (ω / v).{% endif %}</p>""",
    "Recording": r"""
<h2 id="s5">{{ sections[5] }}</h2>
<p><code>{{ rec_path }}</code> (relative to this report's folder): {{ "%.2f"|format(size_mb) }} MB, {{ "%.2f"|format(duration_s) }} s,
{{ n_messages }} messages on {{ topics|length }} topics, MCAP profile '{{ mcap_profile }}', written by '{{ library }}'{% if truncated %}
— <b class="warn">truncated</b>{% endif %}.
{%- if bag %} Its folder is a rosbag2 bag: <code>{{ bag }}</code> beside it names the storage ({{ bag_storage }}) and the topics, and
this package's <code>analyze</code> and the <code>rosbags</code> library read such a folder (both tested). <code>ros2 bag info</code>
and <code>ros2 bag play</code> were not run on it here; on ROS 2 Humble, whose default storage is sqlite3, they open an MCAP bag
only with the storage plugin installed (<code>ros-humble-rosbag2-storage-mcap</code>).{% endif %}</p>
{% if warnings %}<ul>{% for w in warnings %}<li class="warn">{{ w }}</li>{% endfor %}</ul>{% else %}<p>No warnings.</p>{% endif %}
{% if metadata %}<table class="num"><tr><th>metadata</th><th>value</th></tr>
{% for k, v in metadata %}<tr><td class="name">{{ k }}</td><td class="name">{{ v }}</td></tr>{% endfor %}</table>{% endif %}""",
    "tail": "\n</main></body></html>\n",
}
"""The report's template in parts: a part that fails is named in the error."""

_PAGE_ORDER = ("head", "Summary", "What the numbers mean", "Method", "Engineering choices", "Recording", "Plots", "tail")
"""The parts in the page's source order. The Plots come last, shown in their place by the CSS ``order`` of
each section (``main`` is a flex column): every equation and caption is then parsed before the first
image's data. Firefox lays out what it has parsed whenever an input chunk ends, and once the images'
megabytes have put it past its first paint, a chunk that ended inside an equation showed it half
parsed ("Invalid markup: Incorrect number of children for <msub/>" on the console)."""

_ENV = Environment(loader=DictLoader(_PARTS), autoescape=True, undefined=StrictUndefined, keep_trailing_newline=True)
_ENV.filters["g"] = _g
_ENV.filters["pct"] = _pct
_ENV.filters["mm"] = lambda x: _g(None if x is None else 1e3 * x)
_ENV.filters["prose"] = lambda x: Markup(prose(str(x)))  # text with $…$ maths: escaped text, inline MathML
_ENV.filters["plain"] = lambda x: plain(str(x))  # the same as plain text (alt texts), escaped by autoescape
_ENV.globals["m"] = lambda x: Markup(tex(x))  # the template's own inline maths


def _ms(x: float, digits: int) -> str:
    return f"{1e3 * x:.{digits}f}"


#: What each topic of a run is for, by its role in :data:`xsarm_twist.core.contract.RUN_TOPICS` (text
#: with inline maths, :func:`~xsarm_twist.analysis.mathml.prose`).
_WHY = {
    "joint_states": "q of every joint by name (the driver's topic; velocities on the real arm only)",
    "tf": "moving transforms from the state publisher: the ground-truth pose samples",
    "tf_static": "fixed transforms (world → base, gripper frames), latched",
    "joint_group": "velocity commands to the arm group (the driver's interface)",
    "end_eff_vel": "measured twist, geometry_msgs/Twist as the handout names it",
    "vel_err": "measured − Jacobian twist, as the handout names it",
    "measured": "the same with a header: stamp = the estimate's instant, frame_id = world",
    "jacobian": "$J_s(q) q̇$ at that instant, stamped",
    "error": "their difference, stamped",
    "ee_point_velocity": "$ṗ$, the end-effector point's velocity [m/s] (not $v_s$, pitfall 12)",
    "manipulability": "Yoshikawa measure, condition number, straight-arm distance [rad]",
    "phases": "the dance segment now playing, for per-phase statistics",
    "twist_commanded": "twist segments: the gripper-point velocity and pitch rate the commander asked for",
    "path_error": "twist segments: $p_{ref} − p$ of the gripper point [m], world",
    "pitch_error": "twist segments: $θ_{ref} − θ$ [rad]",
}


def _why(robot: str) -> dict[str, str]:
    topics = {**contract.run_topics(f"/{robot}"), **contract.twist_dance_topics(f"/{robot}")}
    return {topic: _WHY[role] for role, (topic, _) in topics.items()}


def _topics(rec, timing: dict) -> list[dict]:
    """The topics the recording holds messages of (a topic with none is not one it holds), with their
    rate [Hz]: from the median interval for the joint states and TF, messages ÷ duration for the others."""
    why = _why(rec.robot)
    topics = contract.run_topics(f"/{rec.robot}")
    rates = {topics["joint_states"][0]: timing.get("joint_states"), topics["tf"][0]: timing.get("tf")}
    rows = []
    for topic, n in sorted(rec.topics.items()):
        if not n:
            continue
        r = rates.get(topic)
        rate = f"{r['rate_hz']:.1f}" if r else (f"{n / rec.duration_s:.1f}" if rec.duration_s > 0 and n > 1 else "—")
        rows.append({"topic": topic, "type": rec.types.get(topic, ""), "n": n, "rate": rate, "why": why.get(topic, "")})
    return rows


def _entry_points() -> list[tuple[str, str]]:
    try:
        from importlib.metadata import entry_points

        return sorted((e.name, e.value) for e in entry_points(group="console_scripts")
                      if e.value.startswith("xsarm_twist"))
    except Exception:  # pragma: no cover - metadata of a broken install
        return []


def _template(part: str):
    """One part of the report's template (:data:`_PARTS`), its compiled form kept in the report cache (a tenth of a second saved per
    report; jinja2 keys it by the template's source, so an edited template is compiled anew)."""
    if _ENV.bytecode_cache is None:
        from xsarm_twist.analysis.analyze import cache_dir

        folder = cache_dir()
        if folder is not None:
            try:
                (folder / "jinja").mkdir(parents=True, exist_ok=True)
                _ENV.bytecode_cache = FileSystemBytecodeCache(str(folder / "jinja"))
            except OSError:  # a read-only home: compile each time
                pass
    return _ENV.get_template(part)


def _mode_settings() -> dict | None:
    try:
        from xsarm_twist.resources import data_path
        from xsarm_twist.sim.configs import load_mode_config

        cfg = load_mode_config(data_path("config", "modes_velocity.yaml"))
        arm = cfg.groups.get("arm")
        return None if arm is None else {"path": cfg.path, "file": Path(cfg.path).name, **arm.__dict__}
    except (FileNotFoundError, ValueError, OSError):
        return None


def _nearest_sweep(sweep: dict | None, rate_hz: float | None, est: str) -> dict | None:
    if not sweep or not rate_hz:
        return None
    rates = sweep.get("rates_hz") or []
    if not rates:
        return None
    r = min(rates, key=lambda x: abs(math.log(x / rate_hz)))
    rows = {row["estimator"]: row for row in sweep["table"] if row["rate_hz"] == r}
    if est not in rows or "classroom" not in rows:
        return None
    return {"rate_hz": r, "ours": rows[est]["rms_error_relative"], "classroom": rows["classroom"]["rms_error_relative"]}


def _lower_priority() -> None:
    """Initializer of the helper processes: run at a lower CPU priority than the nodes and the table
    (POSIX nice 10)."""
    import os

    try:
        os.nice(10)
    except (AttributeError, OSError):  # no nice() on this platform: run at normal priority
        pass


def _warm() -> bool:
    """Import what a helper's jobs after the run need (run in a fresh helper process, during the
    run): the analysis, with the recording reader and the replay (for
    :func:`~xsarm_twist.analysis.analyze.estimator_overalls`), and the figures' matplotlib."""
    import xsarm_twist.analysis.analyze  # noqa: F401  (imports evaluate and recording)
    import xsarm_twist.analysis.plots  # noqa: F401

    return True


def _draw(kind: str, args: tuple, kwargs: dict) -> str:
    """Draw one figure by name (runs in this process or in a :class:`ReportWorker`)."""
    from xsarm_twist.analysis import plots

    return str(getattr(plots, kind)(*args, **kwargs))


class ReportWorker:
    """Two helper processes that prepare a report's recording-independent parts and draw figures.

    Start it before a run. Both processes run at a lower CPU priority than the run's nodes (the
    lock-stepped clock must not wait for a CPU they hold, and after the run the table comes first;
    then this process only waits, so they have the CPUs to themselves). One prepares the parts that
    do not depend on the recording (J_s in closed form, the sweep and its plot; cached after the
    first run) and then imports the reader and matplotlib; the other imports matplotlib and the
    analysis while the run goes. When the run ends, :meth:`start_overalls` replays the other
    estimators from the recording in the first while this process makes the table; then
    :func:`start_figures` has both draw, :meth:`static_parts` and :meth:`overalls` hand their
    results to :func:`~xsarm_twist.analysis.analyze.complete_analysis`, and :meth:`close` ends
    them. Uses the ``spawn`` start method: no state of a running ROS process is inherited. Work a
    helper has not started when it is needed, or that fails there, is done in the calling process.

    Args:
        out_dir: Folder of the report.
        model: The robot (default PX100).
    """

    def __init__(self, out_dir: str | Path, model: RobotModel | None = None):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("spawn")
        self._background = ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_lower_priority)
        self._drawing = ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_lower_priority)
        self._pools = (self._drawing, self._background)
        self.static: Future = self._background.submit(static_parts, str(out_dir), model)
        self._background.submit(_warm)  # then ready for start_overalls and draw when the run ends
        self._out_dir, self._model = out_dir, model
        self._warm = self._drawing.submit(_warm)  # starts the process and its imports now
        self._turn = 0

    def static_parts(self, sweep: dict | None = None) -> dict:
        """The prepared static parts (computed here instead when the helper has not started them, or
        for a ``sweep`` other than the default)."""
        return _result(self.static if sweep is None else None,
                       lambda: static_parts(self._out_dir, self._model, sweep))

    def start_overalls(self, path: str | Path, skip: str, qdot_source: str) -> Future:
        """Start :func:`~xsarm_twist.analysis.analyze.estimator_overalls` on a finished recording in
        the background helper (idle once the static parts are ready), while this process reads the
        recording for its table; pass the future to :meth:`overalls`."""
        from xsarm_twist.analysis.analyze import estimator_overalls

        return self._background.submit(estimator_overalls, str(path), skip, qdot_source)

    def overalls(self, fut: Future | None) -> dict | None:
        """The result of :meth:`start_overalls`; None when the helper has not started it or failed
        (then :func:`~xsarm_twist.analysis.analyze.complete_analysis` computes it)."""
        return _result(fut, lambda: None)

    def draw(self, kind: str, *args, **kwargs) -> Future:
        """Submit one figure (a :mod:`~xsarm_twist.analysis.plots` function name and its arguments),
        to the two processes in turn."""
        pool = self._pools[self._turn % 2]
        self._turn += 1
        return pool.submit(_draw, kind, args, kwargs)

    def close(self) -> None:
        """Stop the processes: queued work is cancelled, and work still running (a run that ended
        early, before the report) is ended by terminating the helper processes, ours by pid."""
        procs = [p for pool in self._pools
                 for p in (getattr(pool, "_processes", None) or {}).values()]  # shutdown forgets them
        for pool in self._pools:
            pool.shutdown(wait=False, cancel_futures=True)
        # Every result is in (or no longer wanted): end the helpers now rather than wait for their
        # interpreters' orderly exit (matplotlib's teardown alone took a tenth of a second). Work
        # still running (a run that ended early) ends the same way. Nothing of theirs is lost: the
        # cache is written to a temporary file and renamed into place.
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
        for proc in procs:
            proc.join(timeout=10)
            if proc.is_alive():  # did not take its exit signal in time: end it
                proc.terminate()
                proc.join(timeout=10)
            # The pool's own manager thread may reap the process first; join then returns while
            # is_alive() still reads True until that thread records the exit code, a moment later.
            settle = time.monotonic() + 5.0
            while proc.is_alive() and time.monotonic() < settle:
                time.sleep(0.01)

    def __enter__(self) -> ReportWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _result(fut: Future | None, fallback):
    """The helper's result; computed here instead when the helper has not started it yet (a busy
    machine starves the niced helpers) or failed."""
    if fut is not None and not fut.cancel():
        try:
            return fut.result(timeout=120)
        except Exception:  # a broken helper process: do it here instead
            pass
    return fallback()


# ------------------------------------------------------------------------------ entry points
def _figure_specs(analysis, out: Path) -> list[tuple[str, tuple, dict, str]]:
    """(plots function, arguments, keyword arguments, caption) of every figure drawn from the run."""
    est, main, timer, model = analysis.estimator, analysis.main, analysis.timer, analysis.model or px100_model()
    phases, origin = list(analysis.rec.phases), analysis.rec.origin_ns
    error_series = {est: main, **({"classroom_timer": timer} if timer is not None and len(timer) else {})}
    return [
        ("plot_twist_components", (main, str(out / "twist.png"), phases, origin), {},
         f"Each component of the twist measured from TF ({est}, line) and $J_s(q) q̇$ (dots), in world coordinates: "
         "ω in rad/s, v in m/s."),
        ("plot_errors", (error_series, str(out / "error.png"), phases, origin), {},
         f"Size of the error over time, log scale [rad/s], [m/s]: {est} and classroom_timer (the handout's node) on "
         "the same messages."),
        ("plot_contributions", (main, model, str(out / "contributions.png"), phases, origin), {},
         "Each joint's contribution $J_i q̇_i$ (column i of $J_s$ times $q̇_i$) to $ω_s$ [rad/s] and to the tool "
         "point velocity $ṗ$ [m/s]: its size (left) and its signed component along the total (right; the joints' lines add "
         "up to the dashed total)."),
        ("plot_manipulability", (main, model, str(out / "manipulability.png"), phases, origin,
                                 analysis.safety_thresholds), {},
         "Yoshikawa manipulability and condition number of $J_b$ along the path, and the elbow's distance from the "
         "straight-arm singularity [rad], on a log scale so that the thresholds the safety filter and the monitor "
         "use (dashed) are readable beside the large distances of most of the motion."),
        *_twist_figure_specs(analysis, out),
    ]


def _twist_figure_specs(analysis, out: Path) -> list[tuple[str, tuple, dict, str]]:
    """The twist segments' two figures (none for a run without twist segments)."""
    segments = list(getattr(analysis, "twist_segments", None) or [])
    if not segments:
        return []
    origin = analysis.rec.origin_ns
    return [
        ("plot_twist_paths", (segments, str(out / "twist_path.png"), origin), {},
         "Twist segments: the desired gripper path (the reference the commander tracked: its measured pose plus "
         "its path error at each tick, dashed) and the path recorded from TF (solid), top view (x–y, equal aspect) "
         "and the height over time (its deviation from the desired path's starting height, on its own mm scale, "
         "so that a sub-millimetre height error shows), in mm; below, the commander's path error $|p_{ref} − p|$ "
         "[mm, black] at each tick and its pitch error $θ_{ref} − θ$ [rad, orange: each tick's value as a dot, "
         "the line its RMS over 0.5 s]."),
        ("plot_twist_velocity", (segments, str(out / "twist_velocity.png"), origin), {},
         "Twist segments: the commanded velocity of the gripper point $ṗ$ (feed-forward + K × path error, held "
         "until the next tick) against the one measured from TF (central differences of the poses, at the middle "
         "of each tick's interval), x, y, z in mm/s in world, and the pitch rate in rad/s."),
    ]


class Figures:
    """The run's figures, being drawn (by :func:`start_figures`); :meth:`images` waits for them."""

    def __init__(self, specs, futures):
        self._specs, self._futures = specs, futures

    def images(self) -> list[dict]:
        """The drawn figures as embeddable images, in order (drawn here what a helper did not).

        Raises:
            ReportError: a figure failed (here, after its helper failed too); it names the file.
        """
        images = []
        for f, (kind, args, kw, caption) in zip(self._futures, self._specs):
            try:
                images.append(_image(_result(f, lambda k=kind, a=args, kw=kw: _draw(k, a, kw)), caption))
            except Exception as exc:
                raise ReportError(f"figure {Path(args[_path_arg(kind)]).name}", exc) from exc
        return images


def _path_arg(kind: str) -> int:
    """Where a plots function takes its PNG's path among its positional arguments."""
    return 2 if kind in ("plot_contributions", "plot_manipulability") else 1


def start_figures(analysis, out_dir: str | Path, worker: ReportWorker | None = None) -> Figures:
    """Start drawing the run's figures into ``out_dir`` from ``analysis``'s series (in the worker's
    processes when one is given, so that they draw while this process completes the analysis)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    specs = _figure_specs(analysis, out)
    drawn = {Path(args[_path_arg(kind)]).name for kind, args, _, _ in specs}
    # a figure of an earlier run that this one does not draw (twist_path.png after a twist dance) goes
    remove_stale_outputs(out, [n for n in _RUN_FIGURES if n not in drawn])
    return Figures(specs, [worker.draw(kind, *args, **kw) if worker is not None else None
                           for kind, args, kw, _ in specs])


def write_report(analysis, out_dir: str | Path, *, animation: str | Path | None = None,
                 figures: Figures | None = None) -> Path:
    """Render ``out_dir/report.html`` (self-contained) from a complete analysis; return the HTML's path.

    Nothing is computed here: the numbers, the overview, the timing, the sweep and the equations all
    come from ``analysis`` (:func:`~xsarm_twist.analysis.analyze.complete_analysis`); the figures
    are drawn from its series. A ``report.html`` already in the folder is removed first, and the new
    one is written whole or not at all: a report that fails leaves none behind.

    Args:
        analysis: A complete :class:`~xsarm_twist.analysis.analyze.Analysis`.
        out_dir: Folder for report.html and the PNGs.
        animation: A GIF to embed (from :func:`~xsarm_twist.analysis.animation.animate_series`).
        figures: The figures from :func:`start_figures` (drawn now when None).

    Raises:
        ValueError: The analysis is not complete.
        ReportError: A part of the report failed (a figure, the report's inputs, a section); it names the part.
    """
    import os

    from xsarm_twist.analysis.mathml import MATH_FONTS, estimator_formula

    if not analysis.complete:
        raise ValueError("write_report renders a complete analysis: call complete_analysis first")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.html"
    path.unlink(missing_ok=True)
    figures = (figures or start_figures(analysis, out)).images()
    try:
        context = _context(analysis, out, figures, animation, MATH_FONTS, estimator_formula)
    except Exception as exc:
        raise ReportError("the report's inputs (summary, timing, equations)", exc) from exc
    parts = []
    for name in _PAGE_ORDER:
        try:
            html = _template(name).render(**context)
        except Exception as exc:
            raise ReportError(f"section '{name}'" if name in SECTIONS else f"the page's {name}", exc) from exc
        parts.append(f'<section style="order:{SECTIONS.index(name) + 1}">{html}</section>' if name in SECTIONS else html)
    tmp = path.with_name(f".report-{os.getpid()}.html")
    tmp.write_text("".join(parts), encoding="utf-8")
    os.replace(tmp, path)
    return path


def _relative(target: str | Path, folder: Path) -> str:
    """``target`` as a path relative to ``folder`` (the report's), so that a handed-in report names no
    local absolute path."""
    import os

    try:
        return os.path.relpath(Path(target).resolve(), folder.resolve())
    except ValueError:  # another drive (Windows): the name alone
        return Path(target).name


def _context(analysis, out: Path, figures: list[dict], animation, math_fonts: str, estimator_formula) -> dict:
    """The template's variables."""
    rec, model, summary, static = analysis.rec, analysis.model or px100_model(), analysis.summary, analysis.static
    est = analysis.estimator
    timing = summary["timing"]
    sweep = static["sweep"]
    figures = list(figures)
    figures.append(_image(static["sweep_png"], "RMS error against the exact twist versus sampling period for each "
                                               "estimator (servo model, smooth motion; xsarm-twist sweep), log–log, "
                                               "[rad/s] and [m/s]; the legends give the fitted orders."))
    if animation is not None and Path(animation).exists():
        figures.append(_image(animation, "The arm as a stick figure (URDF chain) doing the dance; arrows: $ω_s$ and "
                                         "the end-effector point velocity $ṗ$ at the gripper, $v_s$ at the base "
                                         "origin."))
    min_dist = analysis.min_straight_arm_distance
    twist_equations = []
    if summary.get("twist_segments"):
        from xsarm_twist.analysis.mathml import resolved_rate_equations

        twist_equations = [(Markup(h), Markup(e), Markup(m)) for h, e, m in resolved_rate_equations()]

    o, b = summary["overall"], summary["baseline_classroom"]
    base = {p["name"]: p for p in b.get("phases", [])}
    ests = summary.get("estimators") or {}
    q = summary.get("qdot_sources") or {}
    tf = timing.get("tf")
    formulas = {}
    for name in ests:
        try:
            formulas[name] = Markup(estimator_formula(name))
        except KeyError:
            pass
    size = rec.path.stat().st_size if rec.path.exists() else 0
    bag = rec.path.parent / "metadata.yaml"
    here = {str(rec.path.resolve()): _relative(rec.path, out), str(rec.path.parent.resolve()): _relative(rec.path.parent, out),
            str(rec.path): _relative(rec.path, out)}
    topics = _topics(rec, timing)
    return {
        "title": f"{model.name.upper()} twist report — {rec.path.name}",
        "css": Markup(_CSS.replace("MATHFONTS", math_fonts)),
        "summary": summary, "est": est, "o": o, "b": b,
        "generated": datetime.datetime.now().isoformat(timespec="seconds"),
        "sections": SECTIONS,
        "summary_rows": [{"p": p, "b": b if p["name"] == "overall" else base.get(p["name"])}
                         for p in [*summary["phases"], o]],
        "ratio": _ratio, "ms": _ms,
        "findings": interpret(summary, timing, sweep, min_dist) + twist_findings(summary),
        "figures": figures,
        "equations": [(Markup(h), Markup(e), Markup(m)) for h, e, m in static["equations"]] + twist_equations,
        "twist_rows": summary.get("twist_segments") or [],
        "shapes": [_shape_text(g) for g in summary.get("twist_segments") or []],
        "robot": rec.robot,
        "topics": topics,
        "empty_topics": _empty_topics(rec),
        "entry_points": _entry_points(),
        "mode": _mode_settings(),
        "ramp": timing.get("velocity_ramp"),
        "no_velocities": rec.joint_states.velocity is None,
        "js": timing.get("joint_states"), "tf": tf, "cw": timing.get("classroom_window"),
        "commands_per_s": timing.get("commands_per_s"),
        "ests": ests, "lo": ests.get(est, o),
        "near": _nearest_sweep(sweep, tf["rate_hz"] if tf else None, est),
        "formulas": formulas, "labels": ESTIMATOR_LABELS,
        "qsrc": q if "positions" in q and "measured" in q else None,
        "rec_path": _relative(rec.path, out), "size_mb": size / 1e6, "duration_s": rec.duration_s,
        "n_messages": sum(rec.topics.values()), "mcap_profile": rec.profile, "library": rec.library,
        "truncated": rec.truncated, "warnings": [_replace_paths(w, here) for w in rec.warnings],
        "bag": _relative(bag, out) if bag.is_file() else None,
        "bag_storage": rec.path.suffix.lstrip(".") or "mcap",
        # the recorder's list of the topics it subscribed to is the topic table and its "never published" line
        "metadata": sorted((k, _replace_paths(str(v), here)) for k, v in rec.metadata.items() if k != "topics"),
    }


def _empty_topics(rec) -> list[str]:
    """Topics the recorder subscribed to (its metadata's ``topics``) or registered that hold no message."""
    held = {t for t, n in rec.topics.items() if n}
    subscribed = set(str(rec.metadata.get("topics", "")).split()) | set(rec.topics)
    return sorted(subscribed - held)


def _replace_paths(text: str, paths: dict[str, str]) -> str:
    """``text`` with each absolute path of ``paths`` replaced by its relative form (longest first)."""
    for absolute in sorted(paths, key=len, reverse=True):
        if absolute and absolute != ".":
            text = text.replace(absolute, paths[absolute])
    return text


def _shape_text(g: dict) -> str:
    """One sentence on what a twist segment's path is (its ``path`` block, circle or still-point fit), in
    :func:`~xsarm_twist.analysis.mathml.prose`'s text; every kind of path gets one."""
    shape = g.get("path") or {}
    kind = shape.get("kind", "path")
    rec, want = shape.get("recorded") or {}, shape.get("desired") or {}

    def mm(x, digits=3):
        return "—" if x is None else f"{x:.{digits}f} mm"

    def rad(x):
        return "—" if x is None else f"{x:.4f} rad"

    name = literal(g.get("name", "?"))
    c, d, sp = g.get("circle"), g.get("desired_circle"), g.get("still_point")
    if kind == "circle" and c and d:
        return (f"'{name}' is a circle: the recorded path fits one of radius {c['radius_mm']:.2f} mm (desired "
                f"{d['radius_mm']:.2f} mm), RMS radial deviation {mm(c['rms_radial_mm'])}, height peak-to-peak "
                f"{mm(c['height_pp_mm'])} (desired {mm(d['height_pp_mm'])}), pitch peak-to-peak {rad(c['pitch_pp_rad'])}, "
                f"{c['turn_rad'] / (2 * math.pi):.3f} turns.")
    if kind == "still point" and sp:
        return (f"'{name}' holds the gripper point still while the pitch changes (desired pitch peak-to-peak "
                f"{rad(want.get('pitch_pp_rad'))}, recorded {rad(rec.get('pitch_pp_rad'))}): the recorded point stayed "
                f"within {mm(sp['max_offset_mm'])} of where it started (RMS {mm(sp['rms_offset_mm'])}), height "
                f"peak-to-peak {mm(sp['height_pp_mm'])}.")
    ext = rec.get("extent_mm")
    extent = "—" if not ext else " × ".join(f"{x:.1f}" for x in ext) + " mm"
    return (f"'{name}' is a path ({'a circle, but' if kind == 'circle' else 'not a circle'}"
            f"{' without a recorded fit' if kind == 'circle' else ''}): recorded length {mm(rec.get('length_mm'), 1)} "
            f"(desired {mm(want.get('length_mm'), 1)}), extent x × y × z {extent}, height peak-to-peak "
            f"{mm(rec.get('height_pp_mm'))} (desired {mm(want.get('height_pp_mm'))}), pitch peak-to-peak "
            f"{rad(rec.get('pitch_pp_rad'))}, end {mm(rec.get('start_to_end_mm'), 2)} from its start.")


class ReportError(RuntimeError):
    """A part of the report failed.

    Attributes:
        part: What failed, in words: ``figure twist_path.png``, ``section 'Summary'``, ….
        cause: The exception it failed with.
    """

    def __init__(self, part: str, cause: BaseException):
        super().__init__(f"{part}: {type(cause).__name__}: {cause}")
        self.part, self.cause = part, cause


_RUN_FIGURES = ("twist.png", "error.png", "contributions.png", "manipulability.png", "twist_path.png",
                "twist_velocity.png")
"""The figures drawn from a run's series (:func:`start_figures`)."""

#: Every file a report's run writes beside ``summary.json``, its figures and the page.
REPORT_FILES = ("report.html", "twist.png", "error.png", "contributions.png", "manipulability.png", "sweep.png",
                "twist_path.png", "twist_velocity.png", "animation.gif")


def remove_stale_outputs(out_dir: str | Path, names=REPORT_FILES + ("summary.json",)) -> list[Path]:
    """Remove the files a run writes (``names``: the report, its figures, ``summary.json``) from a folder
    an earlier run used, so that it holds only this run's; return those removed."""
    gone = []
    for name in names:
        p = Path(out_dir) / name
        if p.is_file() or p.is_symlink():
            p.unlink()
            gone.append(p)
    return gone
