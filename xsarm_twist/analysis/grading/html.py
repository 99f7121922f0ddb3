"""``grade.html``: the report card as one self-contained page in the report's style.

It renders a grade record (with its ``series``) using the report's building blocks
(:mod:`xsarm_twist.analysis.report`: its stylesheet, embedded images and number formats;
:mod:`xsarm_twist.analysis.plots`: its fixed-size figures): per output, the node's twist against
the arm's exact twist and against the best hypothesis (the model of the pitfalls found), the table
of errors, the pitfalls with their evidence and fixes, and what remains.
"""

from __future__ import annotations

import datetime
from pathlib import Path

import numpy as np
from jinja2 import DictLoader, Environment, StrictUndefined

from xsarm_twist.analysis import plots, report
from xsarm_twist.analysis.grading.card import OUTPUT_LABELS, REFERENCE_LABELS, _evidence_text, _model_text
from xsarm_twist.analysis.grading.grade import DESCRIPTIONS

__all__ = ["plot_grade_series", "write_grade_html"]


def plot_grade_series(series: dict, title: str, path: str | Path, phases: list[dict] = ()) -> Path:
    """Six panels (ω_x … v_z): the node's values (dots), the exact twist at their instants (line) and
    the best hypothesis (dashed)."""
    t = np.asarray(series["t"], dtype=float)
    student = np.asarray(series["student"], dtype=float)
    exact = np.asarray(series["exact"], dtype=float)
    best = None if series.get("best") is None else np.asarray(series["best"], dtype=float)
    fig = plots._figure()
    fig.suptitle(plots.plain_text(title))
    axes = fig.subplots(2, 3, sharex=True)
    for i, ax in enumerate(axes.ravel()):
        for j, p in enumerate(phases):
            ax.axvspan(p["t_start"], p["t_end"], color=plots._PHASE_COLORS[j % 2], lw=0)
        ax.plot(t, exact[:, i], "-", color="#1f77b4", lw=1.2, label="exact twist of the arm")
        if best is not None:
            ax.plot(t, best[:, i], "--", color="#2ca02c", lw=1.0, label="best hypothesis")
        ax.plot(t, student[:, i], ".", color="#d62728", ms=3, label="the node's")
        ax.set_title(plots._COMPONENTS[i], fontsize=10)
        if i >= 3:
            ax.set_xlabel("t [s] (receive time)")
    axes[0, 0].legend(loc="best", fontsize=8)
    return plots._save(fig, path)


_TEMPLATE = r"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{{ title }}</title><style>{{ css }}</style></head><body><main>
<h1>{{ title }}</h1>
<p class="meta">Reference: {{ reference }}. Generated {{ generated }} by xsarm_twist.</p>
<h2>Report card</h2>
<table class="num"><tr><th>output</th><th>rel error ω</th><th>rel error v</th><th>lag</th><th>rate</th><th>explained by</th></tr>
{% for r in rows %}<tr><td class="name">{{ r.label }}</td><td>{{ r.ra|pct }}</td><td>{{ r.rv|pct }}</td><td>{{ r.lag }}</td>
<td>{{ r.rate }}</td><td class="name">{{ r.why }}</td></tr>
{% endfor %}</table>
<p class="meta">Relative error = RMS |node − exact twist| / RMS |exact twist|, at the instant each value belongs to
(the middle of the two poses the node differenced; the joint state it used). Lag = receive time minus that instant.</p>
{% if phases %}<h3>Per phase (from the node's commands)</h3>
<table class="num"><tr><th>phase</th><th>t [s]</th><th>ground truth ω</th><th>v</th><th>Jacobian ω</th><th>v</th></tr>
{% for p in phases %}<tr><td class="name">{{ p.name }}</td><td>{{ "%.2f"|format(p.t_start) }}–{{ "%.2f"|format(p.t_end) }}</td>
<td>{{ p.gw|pct }}</td><td>{{ p.gv|pct }}</td><td>{{ p.jw|pct }}</td><td>{{ p.jv|pct }}</td></tr>
{% endfor %}</table>{% endif %}
<h2>Pitfalls found</h2>
<p>A pitfall is reported when the model of a node with it explains the series at least {{ factor }}× better than the same model
without it, and leaves at most {{ floor|pct }} of the RMS twist (docs/grading.md).</p>
{% if pitfalls %}<table><tr><th>id</th><th>output</th><th>what the node does</th><th>evidence</th><th>fix</th></tr>
{% for p in pitfalls %}<tr><td><code>{{ p.id }}</code></td><td>{{ p.output }}</td><td>{{ p.what }}</td><td>{{ p.evidence }}</td><td>{{ p.fix }}</td></tr>
{% endfor %}</table>{% else %}<p>None.</p>{% endif %}
<h3>What remains</h3>
{% if remaining %}<ul>{% for r in remaining %}<li>{{ r }}</li>{% endfor %}</ul>{% else %}<p>Nothing unexplained.</p>{% endif %}
<h2>The node's twist against the exact one</h2>
{% for f in figures %}<figure><img src="{{ f.src }}" width="{{ f.width }}" height="{{ f.height }}" alt="{{ f.caption }}">
<figcaption>{{ f.caption }}</figcaption></figure>
{% endfor %}
<h2>The arm</h2>
<p>Fastest joint {{ "%.3g"|format(motion.max_speed_rad_s) }} rad/s; closest straight-arm approach
{{ "%.3g"|format(motion.min_straight_arm_rad) }} rad; closest approach to a limit:
{% for n, m in motion.closest_limit.items() %}{{ n }} {{ "%.3g"|format(m.closest_rad) }} rad ({{ m.to }}){% if not loop.last %}, {% endif %}{% endfor %}.</p>
</main></body></html>
"""
_ENV = Environment(loader=DictLoader({"grade.html": _TEMPLATE}), autoescape=True, undefined=StrictUndefined)
_ENV.filters["pct"] = report._pct


def write_grade_html(grade: dict, out_dir: str | Path, title: str = "Grade") -> Path:
    """Write ``grade.html`` (and its two PNGs) into ``out_dir``; return the page's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    series = grade.get("series") or {}
    figures = []
    for name in ("ground_truth", "jacobian"):
        if name in series:
            png = plot_grade_series(series[name], OUTPUT_LABELS[name], out / f"grade_{name}.png", grade.get("phases", []))
            figures.append(report._image(png, f"{OUTPUT_LABELS[name]}: the node's values (dots), the arm's exact "
                                              "twist at their instants (line), the best hypothesis (dashed)"))
    rows = []
    for name in ("ground_truth", "jacobian"):
        b = grade.get(name) or {}
        found = [p["id"] for p in grade["pitfalls"] if p["output"] == name]
        why = ("unexplained" if not b.get("explained") else
               ("the correct model" if not found else ", ".join(found)) + f" — {_model_text(name, b)}")
        rows.append({"label": OUTPUT_LABELS[name], "ra": b.get("rel_error_angular"), "rv": b.get("rel_error_linear"),
                     "lag": "—" if b.get("lag_s") is None else f"{1e3 * b['lag_s']:.0f} ms",
                     "rate": f"{b['rate_hz']:.1f} Hz" if b.get("rate_hz") else "—", "why": why})
    jp = {p["name"]: p for p in (grade.get("jacobian") or {}).get("phases", [])}
    phases = [{"name": p["name"], "t_start": p["t_start"], "t_end": p["t_end"], "gw": p.get("rel_error_angular"),
               "gv": p.get("rel_error_linear"), "jw": jp.get(p["name"], {}).get("rel_error_angular"),
               "jv": jp.get(p["name"], {}).get("rel_error_linear")} for p in grade["ground_truth"].get("phases", [])]
    pits = [{"id": p["id"], "output": OUTPUT_LABELS[p["output"]], "what": DESCRIPTIONS[p["id"]],
             "evidence": _evidence_text(p), "fix": p["fix"]} for p in grade["pitfalls"]]
    rule = grade.get("decision_rule", {})
    html = _ENV.get_template("grade.html").render(
        title=title, css=report._CSS.replace("MATHFONTS", "serif"),
        reference=REFERENCE_LABELS.get(grade.get("truth_source"), "unknown"),
        generated=datetime.datetime.now().strftime("%Y-%m-%d %H:%M"), rows=rows, phases=phases, pitfalls=pits,
        remaining=grade.get("remaining", []), figures=figures, factor=f"{rule.get('factor', 5):g}",
        floor=rule.get("floor"), motion=grade["motion"])
    path = out / "grade.html"
    path.write_text(html, encoding="utf-8")
    return path
