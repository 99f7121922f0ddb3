"""The twist dances end to end: the demo plays them and the recorded gripper path has their shape.

One demo run per dance and profile (module-scoped), shared by the tests that measure it.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from tests.ros.helpers import cli
from xsarm_twist.analysis.paths import circle_metrics, ee_path, polygon_metrics, still_point_metrics
from xsarm_twist.analysis.recording import read_recording
from xsarm_twist.core.dance import load_dance
from xsarm_twist.core.model import px100_model

pytestmark = pytest.mark.timeout(150)
DANCES = Path(__file__).resolve().parents[2] / "dances"
# The issue's targets on the hardware profile: radius 40 ± 1 mm, RMS radial <= 0.5 mm, height
# peak-to-peak <= 1 mm, pitch peak-to-peak <= 0.01 rad.
HARDWARE = {"radius_tol_m": 1e-3, "rms_m": 0.5e-3, "height_m": 1e-3, "pitch_rad": 0.01}
# The square's, in the same spirit (measured on hardware, bench/dances_bench.py: sides 59.98-60.10
# mm, straightness RMS <= 0.10 mm and max <= 0.26 mm per edge, height 0.75 mm along the edges and
# 1.5 mm with the corners, where the point stops and turns, pitch 0.006 rad p-p).
SQUARE = {"side_tol_m": 1e-3, "rms_m": 0.5e-3, "max_m": 1e-3, "edge_height_m": 1e-3, "height_m": 2.5e-3,
          "pitch_rad": 0.01}
# The nod's (measured on hardware: the point strays at most 0.86 mm, height p-p 1.3 mm, the pitch
# goes +0.400 and -0.099 rad from where it started).
NOD = {"offset_m": 1.5e-3, "height_m": 2e-3, "pitch_tol_rad": 0.01}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """``run(dance, profile)``: the recording of ``xsarm-twist demo --fast`` of dances/<dance>.yaml, once."""
    cache = {}

    def get(dance: str, profile: str):
        if (dance, profile) not in cache:
            out = tmp_path_factory.mktemp(f"{dance}-{profile}")
            proc = subprocess.run(cli("demo", "--fast", "--json", "--no-report", "--profile", profile, "--dance",
                                      str(DANCES / f"{dance}.yaml"), "--out", str(out)),
                                  capture_output=True, text=True, timeout=120)
            assert proc.returncode == 0, proc.stderr[-2000:]
            cache[dance, profile] = read_recording(out / "run.mcap")
        return cache[dance, profile]

    return get


def assert_circle(rec, scale: float) -> None:
    fit = circle_metrics(rec, "circle")
    assert fit.radius_m == pytest.approx(0.04, abs=HARDWARE["radius_tol_m"] * scale)
    assert fit.rms_radial_m <= HARDWARE["rms_m"] * scale
    assert fit.height_pp_m <= HARDWARE["height_m"] * scale
    assert fit.pitch_pp_rad <= HARDWARE["pitch_rad"] * scale
    assert fit.turn_rad == pytest.approx(2 * np.pi, abs=0.01)  # one full turn, back at the start


def test_circle_on_the_ideal_profile_meets_ten_times_tighter_targets(run):
    rec = run("circle", "ideal")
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


def test_circle_on_the_hardware_profile_meets_the_issue_targets(run):
    assert_circle(run("circle", "hardware"), 1.0)


def square_path():
    d = load_dance(DANCES / "square.yaml", px100_model().joint_names)
    (seg,) = [s for s in d.segments if s.name == "square"]
    return seg.twist.build_path()


def assert_square(rec, scale: float) -> None:
    fit = polygon_metrics(rec, "square", square_path())
    np.testing.assert_allclose(fit.side_m, 0.06, atol=SQUARE["side_tol_m"] * scale)
    assert np.all(fit.straightness_rms_m <= SQUARE["rms_m"] * scale), fit.straightness_rms_m
    assert np.all(fit.straightness_max_m <= SQUARE["max_m"] * scale), fit.straightness_max_m
    assert np.all(fit.ideal_max_m <= SQUARE["max_m"] * scale), fit.ideal_max_m
    assert fit.edge_height_pp_m <= SQUARE["edge_height_m"] * scale
    assert fit.height_pp_m <= SQUARE["height_m"] * scale
    assert fit.pitch_pp_rad <= SQUARE["pitch_rad"] * scale
    assert np.all(fit.n_edge >= 20)  # every edge was seen, well away from its corners


def test_square_on_the_ideal_profile_meets_ten_times_tighter_targets(run):
    # The no-ramp prediction (the commander's law on servos that follow each command, which is what
    # `ideal` has) gives straightness <= 1.6 µm, deviation from the ideal edges <= 5 µm, sides within
    # 3 µm of 60 mm, height 0.5 µm, pitch 2e-6 rad; the 100 Hz simulator's command timing adds a few
    # µm (measured: straightness <= 8.5 µm, sides within 9 µm). A tenth of the hardware targets is
    # >= 6 times what the simulation leaves.
    rec = run("square", "ideal")
    assert_square(rec, 0.1)
    assert rec.topics.get("/px100/twist/path_error") == 50 * 15  # the square segment's ticks


def test_square_on_the_hardware_profile_meets_its_targets(run):
    assert_square(run("square", "hardware"), 1.0)


def assert_nod(rec, scale: float) -> None:
    fit = still_point_metrics(rec, "nod")
    start_pitch = ee_path(rec, "nod").pitch[0]
    assert fit.max_offset_m <= NOD["offset_m"] * scale
    assert fit.height_pp_m <= NOD["height_m"] * scale
    # the pitch goes 0.4 rad down and 0.1 rad up from where the segment found it
    assert fit.pitch_max_rad - start_pitch == pytest.approx(0.4, abs=NOD["pitch_tol_rad"] * scale)
    assert fit.pitch_min_rad - start_pitch == pytest.approx(-0.1, abs=NOD["pitch_tol_rad"] * scale)


def test_nod_on_the_ideal_profile_keeps_the_point_within_ten_times_tighter_targets(run):
    # The no-ramp prediction gives a largest offset of 0.038 mm, height p-p 0.018 mm and the pitch
    # extremes to 4e-5 rad; measured on ideal 0.077 mm, 0.031 mm and 7.5e-4 rad (the 100 Hz
    # simulator's command timing). A tenth of the hardware targets (0.15 mm, 0.2 mm, 1e-3 rad) holds
    # with margins of 2, 6 and 1.3 (the run is deterministic: the same numbers on every run here).
    rec = run("nod", "ideal")
    assert_nod(rec, 0.1)
    # while the point stays put, the joints do not: shoulder, elbow and wrist all turn, the waist not
    path = ee_path(rec, "nod")
    js = rec.joint_states.select(["waist", "shoulder", "elbow", "wrist_angle"])
    during = (js.stamps_ns >= path.stamps_ns[0]) & (js.stamps_ns <= path.stamps_ns[-1])
    swing = np.ptp(js.position[during], axis=0)
    assert swing[0] < 1e-6 and np.all(swing[1:] > 0.2), swing  # predicted 0 and 0.44, 0.24, 1.18 rad


def test_nod_on_the_hardware_profile_keeps_the_point_still(run):
    assert_nod(run("nod", "hardware"), 1.0)


def test_circle_prediction_is_what_the_simulated_arm_did(run):
    """The pre-flight prediction (the resolved-rate law integrated through the servo model from the
    arm's start, what the commander checked) against the recorded joint states of the hardware run:
    every joint within 0.01 rad at every state (measured 0.0043 rad: the commander closes its loop
    on the encoder-rounded positions read 5 ms late, the prediction on the model's own q), ten times
    tighter than the commander's end-pose tolerance (0.1 rad). The way back to the sleep pose (``back``,
    ``rest``) is held to 0.02 rad: the sleep pose is 0.007 rad outside the shoulder's margin, and
    the safety filter, which keeps every command safe to hold for the arm's 0.5 s command timeout,
    slows the shoulder's last approach there (measured 0.0165 rad; the prediction has no filter)."""
    from xsarm_twist.commands.demo import preflight

    rec = run("circle", "hardware")
    prediction = preflight(str(DANCES / "circle.yaml"), "hardware").verdict.prediction
    model = px100_model()
    t_start = next(ns for ns, name in rec.phases if name == "rise")  # the dance's first segment
    js = rec.joint_states
    idx = [list(js.names).index(n) for n in model.joint_names]
    t = (js.stamps_ns - t_start) * 1e-9
    during = (t >= 0.0) & (t <= prediction.t[-1])
    assert during.sum() > 2000  # 100 Hz over the 21 s dance
    predicted = np.stack([np.interp(t[during], prediction.t, prediction.q[:, j]) for j in range(model.n)], axis=1)
    error = np.abs(js.position[during][:, idx] - predicted)
    back = [seg.name for seg in prediction.dance.segments].index("back")
    t_last = prediction.t[np.flatnonzero(prediction.segment == back)[0]]
    before_return = t[during] < t_last
    deviation = error[before_return].max(axis=0)
    assert np.all(deviation < 0.01), dict(zip(model.joint_names, deviation))
    assert np.all(error.max(axis=0) < 0.02), dict(zip(model.joint_names, error.max(axis=0)))
