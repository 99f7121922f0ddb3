"""A twist dance end to end through the demo: summary.json's twist segments, the table's block, the
report's figures and method; and the handout's run, which has none of them."""

from __future__ import annotations

import base64
import json
import math
import re

import numpy as np
import pytest

from tests.analysis.helpers import png_size
from xsarm_twist.analysis.paths import ee_path
from xsarm_twist.analysis.recording import read_recording
from xsarm_twist.analysis.twist_segments import twist_segments

pytestmark = pytest.mark.timeout(200)
# The targets for the circle on the hardware profile, ten times tighter on ideal (as
# tests/ros/test_twist_dance.py asserts them from the recording): radius 40 ± 0.1 mm, RMS radial
# <= 0.05 mm, height peak-to-peak <= 0.1 mm, pitch peak-to-peak <= 0.001 rad.
IDEAL = {"radius_tol_mm": 0.1, "rms_mm": 0.05, "height_mm": 0.1, "pitch_rad": 0.001}


def test_the_circle_demo_writes_twist_segments_with_circle_metrics(circle_run):
    out, _ = circle_run
    summary = json.loads((out / "summary.json").read_text())
    (seg,) = summary["twist_segments"]
    assert seg["name"] == "circle" and seg["ticks"] == 50 * 12  # the segment's 12 s at 50 Hz
    c = seg["circle"]
    assert c["radius_mm"] == pytest.approx(40.0, abs=IDEAL["radius_tol_mm"])
    assert c["rms_radial_mm"] <= IDEAL["rms_mm"]
    assert c["height_pp_mm"] <= IDEAL["height_mm"]
    assert c["pitch_pp_rad"] <= IDEAL["pitch_rad"]
    assert c["turn_rad"] == pytest.approx(2 * math.pi, abs=0.01)
    # the reference the commander tracked is the dance's circle: radius 0.04 m, flat, constant pitch
    d = seg["desired_circle"]
    assert d["radius_mm"] == pytest.approx(40.0, abs=1e-6)
    assert d["rms_radial_mm"] < 1e-6 and d["height_pp_mm"] < 1e-6 and d["pitch_pp_rad"] < 1e-9
    # the ideal servos follow each held command: the path error stays under a fifth of the hardware
    # target's 0.5 mm (what is left is the 4/s loop's answer to the point's chord between ticks)
    assert 0.0 < seg["rms_path_error_m"] <= seg["max_path_error_m"] <= 0.1e-3
    assert seg["rms_twist_error"]["velocity_m_s"] < 0.01 * seg["rms_commanded_speed_m_s"]


def test_the_demo_table_has_the_twist_block(circle_run):
    _, stdout = circle_run
    assert "twist segment" in stdout and "circle: recorded path fits a circle of radius 40.0" in stdout
    assert stdout.index("overall") < stdout.index("twist segment")  # after the phase table


def test_measured_point_velocity_matches_the_monitors_twist_carried_to_the_point(circle_run):
    """An independent estimate of ṗ: the monitor's spatial twist (ω, v_s) at its stamps, with
    ṗ = v_s + ω × p; v_s alone is not the point's velocity and differs from it by |ω × p|."""
    out, _ = circle_run
    rec = read_recording(out / "run.mcap")
    (seg,) = twist_segments(rec)
    mon = rec.monitor["measured"]
    path = ee_path(rec)
    t = mon.stamps_ns
    inside = (t > seg.tick_stamps_ns[0] + 2e8) & (t < seg.tick_stamps_ns[-1] - 2e8)
    p = np.column_stack([np.interp(t[inside], path.stamps_ns, path.p_world[:, c]) for c in range(3)])
    w, v_s = mon.V[inside, :3], mon.V[inside, 3:]
    pdot_monitor = v_s + np.cross(w, p)
    from xsarm_twist.analysis.twist_segments import measured_task_velocity

    pdot_tf = measured_task_velocity(path, t[inside])[:, :3]
    # two second-order differences of the same 100 Hz poses, at ~25 mm/s: within 1 % of the speed
    speed = np.linalg.norm(pdot_monitor, axis=1)
    assert np.sqrt(np.mean(np.sum((pdot_tf - pdot_monitor) ** 2, axis=1))) < 0.01 * np.sqrt(np.mean(speed ** 2))
    assert np.sqrt(np.mean(np.sum((pdot_tf - v_s) ** 2, axis=1))) > 0.5 * np.sqrt(np.mean(speed ** 2))


def test_the_report_has_the_twist_figures_table_and_method(circle_run):
    out, _ = circle_run
    html = (out / "report.html").read_text(encoding="utf-8")
    imgs = re.findall(r"<img ([^>]*)>", html)
    assert len(imgs) == 7  # the handout's five and the two twist figures
    alts = [re.search(r'alt="([^"]*)"', a).group(1) for a in imgs]
    assert sum(a.startswith("Twist segments:") for a in alts) == 2
    for attrs in imgs:
        data = base64.b64decode(re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', attrs).group(1),
                                validate=True)
        assert png_size(data) == (1200, 800)
    for name in ("twist_path.png", "twist_velocity.png"):
        assert png_size((out / name).read_bytes()) == (1200, 800)
    assert "<h3>Twist segments</h3>" in html
    for h3 in ("Task rows: the gripper point's velocity and the pitch rate",
               "Damped least squares (singularity robust)",
               "Feed-forward plus feedback on the integrated reference path"):
        assert f"<h3>{h3}</h3>" in html
    assert "/px100/twist/path_error" in html


def test_the_handout_run_has_no_twist_segments(demo_run):
    summary = json.loads((demo_run / "summary.json").read_text())
    assert "twist_segments" not in summary
    rec = read_recording(demo_run / "run.mcap")
    assert rec.twist_commands is None and twist_segments(rec) == []
