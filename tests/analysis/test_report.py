"""The HTML report: every section, every image a PNG of its stated size, maths as MathML, nothing
fetched from a network, and the engineering choices quoting this run's own numbers."""

from __future__ import annotations

import base64
import copy
import json
import re
import subprocess
import sys
import xml.dom.minidom

import pytest

from tests.analysis.helpers import png_size
from xsarm_twist.analysis.analyze import complete_analysis, summarize_recording
from xsarm_twist.analysis.recording import read_recording
from xsarm_twist.analysis.report import SECTIONS, interpret, start_figures, write_report
from xsarm_twist.analysis.timing import stream_timing
from xsarm_twist.core.model import px100_model

pytestmark = pytest.mark.timeout(120)


@pytest.fixture(scope="module")
def report(demo_run, tmp_path_factory):
    """The report exactly as the demo makes it: its analysis, summarised then completed, rendered."""
    rec = read_recording(demo_run / "run.mcap")
    demo = json.loads((demo_run / "summary.json").read_text())
    analysis = summarize_recording(rec, estimator=demo["estimator"], qdot_source=demo["qdot_source"],
                                   profile=demo["profile"])
    summary = analysis.summary
    before = copy.deepcopy(summary)
    out = tmp_path_factory.mktemp("report")
    with pytest.raises(ValueError, match="complete"):
        write_report(analysis, out)  # the report renders; it computes nothing
    full = complete_analysis(analysis, out_dir=out)
    assert summary == before  # the caller's dict is left alone
    assert {"estimators", "qdot_sources", "timing"} <= set(full.summary) and full.static is not None
    path = write_report(full, out)
    return path, path.read_text(encoding="utf-8"), rec, summary


def test_written_where_asked(report):
    path, html, _, _ = report
    assert path.name == "report.html" and html.startswith("<!DOCTYPE html>")


def test_has_every_section(report):
    _, html, _, _ = report
    # in the order they are shown (each section's CSS order; the Plots come last in the page's source)
    shown = sorted(re.findall(r'<section style="order:(\d+)">\s*<h2[^>]*>(.*?)</h2>', html), key=lambda x: int(x[0]))
    assert [h for _, h in shown] == list(SECTIONS) and len(re.findall(r"<h2", html)) == len(SECTIONS)
    assert html.index("<img") > html.rindex("<math")  # every equation and caption before the first image
    for h3 in ("Quaternion (x, y, z, w) to rotation matrix", "Twist from the transform and its derivative",
               "Space Jacobian", "Twist and velocity equations", "Topic names and message types", "Entry points",
               "Operating mode", "Sampling period", "Numeric differencing window"):
        assert f"<h3>{h3}</h3>" in html


def test_every_image_is_an_embedded_png_of_its_stated_size(report):
    _, html, _, _ = report
    imgs = re.findall(r"<img ([^>]*)>", html)
    assert len(imgs) == 5
    for attrs in imgs:
        m = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', attrs)
        assert m, attrs[:80]
        w = int(re.search(r'width="(\d+)"', attrs).group(1))
        h = int(re.search(r'height="(\d+)"', attrs).group(1))
        assert png_size(base64.b64decode(m.group(1), validate=True)) == (w, h) == (1200, 800)


def test_self_contained(report):
    _, html, _, _ = report
    assert "<script" not in html.lower()
    assert not re.search(r'(src|href)="(?!data:|#)', html)  # only data URIs and in-page anchors
    assert "http://" not in html and "https://" not in html and "@import" not in html and "url(" not in html


def test_equations_are_mathml_with_the_models_numbers(report):
    _, html, _, _ = report
    blocks = re.findall(r'<math display="block">.*?</math>', html, re.S)
    assert len(blocks) >= 10
    for b in blocks:  # well-formed XML (entities of sympy's printer replaced by their characters)
        xml.dom.minidom.parseString(b.replace("&InvisibleTimes;", "\u2062").replace("&#xB7;", "\u00b7"))
    model = px100_model()
    # the screw axes table and M come from the model
    assert "<td>-0.0931</td>" in html and "<td>-0.1931</td>" in html and "<td>0.135</td>" in html
    assert f"<mn>{model.M_base_ee[0, 3]:.6g}</mn>" in html and "<mn>0.1931</mn>" in html
    # the closed-form J_s from sympy: sin(q2 + q3) appears in it
    assert "<mi>cos</mi>" in html and "<mn>0.0931</mn>" in html


def test_engineering_choices_quote_this_runs_numbers(report):
    _, html, rec, summary = report
    t = stream_timing(rec, px100_model())
    assert f"Joint states arrived at {t['joint_states']['rate_hz']:.1f} Hz" in html
    assert f"TF pose samples at {t['tf']['rate_hz']:.1f} Hz" in html
    cw = t["classroom_window"]
    assert f"×{cw['min']:.2f} to ×{cw['max']:.2f}" in html  # pitfall 6 measured on the actual TF intervals
    assert "profile_acceleration <b>300 ms</b>" in html and "after a 300 ms ramp" in html
    for topic in ("/px100/joint_states", "/tf", "/end_eff_vel", "/vel_err"):
        assert f"<code>{topic}</code>" in html
    assert "sensor_msgs/msg/JointState" in html and "geometry_msgs/msg/TwistStamped" in html
    assert "xsarm_twist.ros.monitor_node:main" in html  # entry points from the package metadata
    for name in ("log_midpoint", "midpoint_inverse", "central", "classroom", "classroom_timer"):
        assert f"<td class=\"name\">{name}</td>" in html
    ratio = summary["improvement_over_classroom"]["angular"]
    # as the console prints it (907×, never 9.07e+02×), and 3 significant figures below 100
    assert (f"{ratio:.0f}×" if ratio >= 100 else f"{ratio:#.3g}×") in html
    text = re.sub(r'src="data:[^"]*"', "", html.split('<h2 id="s3">')[0])  # up to the method, images left out
    assert not re.search(r"\de[+-]\d", text)  # no "4e-05" or "4.37e+03"


def test_numbers_keep_their_significant_figures():
    from xsarm_twist.analysis.report import _g, _ratio

    # "4e-05" beside "3.78e-05" read as numbers of different precision: both are three figures
    assert [_g(4e-05), _g(3.78e-05), _g(0.0466), _g(1.0), _g(0.000438), _g(0.0)] == \
        ["4.00×10⁻⁵", "3.78×10⁻⁵", "0.0466", "1.00", "4.38×10⁻⁴", "0"]
    assert _g(12345.0) == "1.23×10⁴" and _g(None) == "—" and _g(float("nan")) == "—"
    assert [_ratio(4.372, 1e-3), _ratio(0.269, 0.01), _ratio(1.0, 1.0)] == ["4372×", "26.9×", "1.00×"]


def test_interpretation_follows_the_numbers(report):
    _, _, rec, summary = report
    text = " ".join(interpret(summary))
    assert "agreement at the level of the numerical differencing" in text
    bad = copy.deepcopy(summary)
    bad["overall"]["relative_error_angular"] = 0.2
    assert "too large for numerical error alone" in " ".join(interpret(bad))
    assert "within 0.100 rad of the straight-arm" in " ".join(interpret(summary, min_straight_arm=0.1))


def test_analysis_modules_import_without_rclpy():
    mods = ["analyze", "animation", "bag_metadata", "columns", "derive", "mathml", "plots", "recording", "report",
            "singularities", "sweep", "timing"]
    code = ("import sys; sys.modules['rclpy'] = None\n"
            + "".join(f"import xsarm_twist.analysis.{m}\n" for m in mods)
            + "import xsarm_twist.commands.analyze, xsarm_twist.commands.sweep, xsarm_twist.commands.derive\n"
            + "assert not [m for m in sys.modules if m.startswith('rclpy') and sys.modules[m] is not None]\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_hostile_phase_names_render_as_text_and_stay_escaped(demo_run, tmp_path):
    import dataclasses
    from html import escape

    rec = read_recording(demo_run / "run.mcap")
    assert rec.phases
    names = [r"$\frac{$", "<script>alert(1)</script>", "$x$ & <b>bold</b>"]
    rec = dataclasses.replace(rec, phases=[(t, names[k % len(names)]) for k, (t, _) in enumerate(rec.phases)])
    analysis = summarize_recording(rec, estimator="log_midpoint", qdot_source="positions", profile="hardware")
    html = write_report(complete_analysis(analysis, out_dir=tmp_path), tmp_path).read_text(encoding="utf-8")
    assert "<script" not in html.lower() and "<b>bold" not in html
    assert escape(names[1]) in html and escape(names[0]) in html
    assert len(re.findall(r"<img ", html)) == 5  # every figure drew


def test_the_helper_processes_give_the_same_report(report, tmp_path):
    """ReportWorker (what the demo starts before its nodes) changes where the work runs, not the result."""
    from xsarm_twist.analysis.report import ReportWorker

    _, html, rec, summary = report
    demo = json.loads((rec.path.parent / "summary.json").read_text())
    analysis = summarize_recording(rec, estimator=demo["estimator"], qdot_source=demo["qdot_source"],
                                   profile=demo["profile"])
    with ReportWorker(tmp_path) as worker:  # as the demo does it
        figures = start_figures(analysis, tmp_path, worker)
        full = complete_analysis(analysis, static=worker.static_parts(), out_dir=tmp_path)
        path = write_report(full, tmp_path, figures=figures)
    other = path.read_text(encoding="utf-8")

    def strip(text):  # the generation time differs, and so do the PNGs' bytes only if the drawing did
        return re.sub(r"Generated [0-9T:-]+ by", "", text)

    assert strip(other) == strip(html)


def test_a_helper_closed_before_the_report_leaves_no_process(tmp_path):
    """A run that ends early (a refused dance) closes the helpers while they still work: they are ended."""
    from xsarm_twist.analysis.report import ReportWorker

    worker = ReportWorker(tmp_path)
    procs = [p for pool in worker._pools for p in pool._processes.values()]
    assert len(procs) == 2, procs
    worker.close()
    assert [p for p in procs if p.is_alive()] == []


def test_the_cache_keeps_the_newest_entries_of_each_part(tmp_path, monkeypatch):
    """Each code version writes new entries; only the CACHE_KEEP newest of a part stay (the others
    parts' untouched, stray temporary files older than an hour removed)."""
    import os
    import time

    from xsarm_twist.analysis import analyze as R

    folder = tmp_path / "cache"
    folder.mkdir()
    monkeypatch.setenv("XSARM_TWIST_CACHE", str(folder))
    now = time.time()
    old = [folder / f"part-{k:032x}.json" for k in range(6)]
    for age, p in enumerate(reversed(old)):
        p.write_text("{}")
        os.utime(p, (now - 100 * (age + 1), now - 100 * (age + 1)))
    other = folder / f"part-png-{7:032x}.png"
    other.write_bytes(b"png")
    os.utime(other, (now - 10_000, now - 10_000))
    stray = folder / f".part-{1:032x}.json.123"
    stray.write_text("{}")
    os.utime(stray, (now - 7200, now - 7200))
    assert R._cached("part", px100_model(), lambda: {"x": 1}) == {"x": 1}  # a new entry, then pruning
    left = sorted(p.name for p in folder.glob("part-*.json"))
    newest = R._cache_path("part", px100_model(), ".json").name
    assert newest in left and len(left) == R.CACHE_KEEP
    assert set(left) - {newest} == {p.name for p in old[-(R.CACHE_KEEP - 1):]}  # the most recent of the old
    assert other.exists() and not stray.exists()


def test_cached_parts_are_keyed_by_the_model_and_can_be_switched_off(tmp_path, monkeypatch):
    """J_s and the sweep are cached per model and code version: another model is another entry."""
    import dataclasses

    import numpy as np

    from xsarm_twist.analysis import analyze as R

    monkeypatch.setenv("XSARM_TWIST_CACHE", str(tmp_path / "cache"))
    model = px100_model()
    calls = []
    assert R._cached("part", model, lambda: calls.append(1) or {"x": [1.5, 2]}) == {"x": [1.5, 2]}
    assert R._cached("part", model, lambda: calls.append(1) or {"x": "recomputed"}) == {"x": [1.5, 2]}
    assert len(calls) == 1 and len(list((tmp_path / "cache").iterdir())) == 1
    M = np.array(model.M_base_ee, dtype=float)
    M[0, 3] += 0.01
    other = dataclasses.replace(model, M_base_ee=M)
    assert R._cached("part", other, lambda: {"x": "other"}) == {"x": "other"}
    monkeypatch.setenv("XSARM_TWIST_CACHE", "off")
    assert R._cached("part", model, lambda: {"x": "fresh"}) == {"x": "fresh"}
