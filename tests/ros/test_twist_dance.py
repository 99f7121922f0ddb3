"""The circle dance end to end: the demo plays a twist segment and the recorded gripper path is a circle."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.ros.helpers import cli
from xsarm_twist.analysis.paths import circle_metrics, ee_path
from xsarm_twist.analysis.recording import read_recording

pytestmark = pytest.mark.timeout(150)
CIRCLE = str(Path(__file__).resolve().parents[2] / "dances" / "circle.yaml")
# The issue's targets on the hardware profile: radius 40 ± 1 mm, RMS radial <= 0.5 mm, height
# peak-to-peak <= 1 mm, pitch peak-to-peak <= 0.01 rad.
HARDWARE = {"radius_tol_m": 1e-3, "rms_m": 0.5e-3, "height_m": 1e-3, "pitch_rad": 0.01}


def demo(tmp_path, profile: str):
    out = tmp_path / profile
    proc = subprocess.run(cli("demo", "--fast", "--json", "--no-report", "--profile", profile, "--dance", CIRCLE,
                              "--out", str(out)), capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return read_recording(out / "run.mcap")


def assert_circle(rec, scale: float) -> None:
    fit = circle_metrics(rec, "circle")
    assert fit.radius_m == pytest.approx(0.04, abs=HARDWARE["radius_tol_m"] * scale)
    assert fit.rms_radial_m <= HARDWARE["rms_m"] * scale
    assert fit.height_pp_m <= HARDWARE["height_m"] * scale
    assert fit.pitch_pp_rad <= HARDWARE["pitch_rad"] * scale
    assert fit.turn_rad == pytest.approx(2 * np.pi, abs=0.01)  # one full turn, back at the start


def test_circle_on_the_ideal_profile_meets_ten_times_tighter_targets(tmp_path):
    rec = demo(tmp_path, "ideal")
    # the servos follow each held command exactly: what is left is the point's chord between ticks
    # (a T²/8 = 5 µm at 50 Hz) and the 4/s loop's answer to it
    assert_circle(rec, 0.1)
    ticks = 50 * 12  # the circle segment's ticks at 50 Hz
    for topic in ("/px100/twist/commanded", "/px100/twist/path_error", "/px100/twist/pitch_error"):
        assert rec.topics.get(topic) == ticks, (topic, rec.topics.get(topic))
    assert rec.types["/px100/twist/commanded"] == "geometry_msgs/msg/TwistStamped"
    # the recorded gripper path is what forward kinematics gives of the recorded joint states
    path = ee_path(rec, "circle")
    assert path.p_world.shape[0] > 1000


def test_circle_on_the_hardware_profile_meets_the_issue_targets(tmp_path):
    assert_circle(demo(tmp_path, "hardware"), 1.0)
