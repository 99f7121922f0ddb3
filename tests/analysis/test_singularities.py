"""Manipulability map, the straight-arm singular set, and the dances' closest passes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tests.analysis.helpers import png_size, run_cli
from xsarm_twist.analysis.plots import HEIGHT_PX, WIDTH_PX
from xsarm_twist.analysis.singularities import dance_passes, manipulability_map, singular_elbow_angles
from xsarm_twist.core.kinematics import jacobian_space
from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
from xsarm_twist.resources import data_path

Q3_SINGULAR = -math.atan2(0.1, 0.035)  # the URDF: forearm offset 0.035 m up, 0.1 m along


@pytest.fixture(scope="module")
def model():
    return px100_model()


def test_singular_set_is_the_straight_elbow(model):
    assert singular_elbow_angles(model) == [pytest.approx(Q3_SINGULAR, abs=1e-12)]
    rng = np.random.default_rng(2)
    for _ in range(20):  # J_s loses rank there whatever the other joints do (numpy's rank as the oracle)
        q = rng.uniform(model.lower, model.upper)
        q[2] = Q3_SINGULAR
        assert np.linalg.matrix_rank(jacobian_space(model, q), tol=1e-9) == 3
        q[2] = Q3_SINGULAR + 0.2
        assert np.linalg.matrix_rank(jacobian_space(model, q), tol=1e-9) == 4


def test_map_spans_the_limits_and_vanishes_on_the_singular_row(model):
    m = manipulability_map(model, wrist=0.3, n=41)
    assert m.yoshikawa.shape == (41, 41)
    assert m.shoulder[0] == model.lower[1] and m.shoulder[-1] == model.upper[1]
    assert m.elbow[0] == model.lower[2] and m.elbow[-1] == model.upper[2]
    row = int(np.argmin(np.abs(m.elbow - Q3_SINGULAR)))
    assert int(m.yoshikawa.min(axis=1).argmin()) == row  # the smallest values sit on the grid row nearest it
    fine = manipulability_map(model, wrist=0.3, n=3)
    assert np.all(fine.yoshikawa > 0)
    with pytest.raises(ValueError, match="n must be >= 2"):
        manipulability_map(model, n=1)


def test_dance_passes_match_the_dance_files_own_predictions(model):
    files = [data_path("dances", f"{n}.yaml") for n in ("handout", "figure_eight", "wave")]
    p = {d.name: d for d in dance_passes(model, files, servo=None)}
    # the numbers the dance files quote (predicted from the sleep pose, dt = 2 ms, servos without a ramp)
    assert p["handout"].min_distance == pytest.approx(1.7341, abs=1e-4) and p["handout"].t == pytest.approx(1.0)
    assert p["figure_eight"].min_distance == pytest.approx(0.1941, abs=1e-4)
    # the prediction holds each 50 Hz command for its period: the flat minimum moves by < 1 period
    assert p["figure_eight"].t == pytest.approx(17.086, abs=0.02) and p["figure_eight"].segment == "exit"
    assert p["wave"].min_distance == pytest.approx(0.2341, abs=1e-4) and p["wave"].segment == "hello"
    for d in p.values():
        assert abs(abs(d.q[2] - Q3_SINGULAR) - d.min_distance) < 1e-12
        assert d.shoulder.shape == d.elbow.shape and d.min_yoshikawa > 0 and d.accepted


def test_dance_passes_are_the_pre_flight_checks_verdicts(model, tmp_path):
    from xsarm_twist.core.dance import check_dance_on_arm, default_servo, load_dance

    near = tmp_path / "near.yaml"  # 0.0001 rad short of the straight arm (no ramp): refused
    near.write_text("joints: [waist, shoulder, elbow, wrist_angle]\n"
                    "segments:\n  - {name: go, duration: 2.734, velocity: [0, 0, -1.0, 0]}\n")
    files = [data_path("dances", "figure_eight.yaml"), near]
    for d, f in zip(dance_passes(model, files), files):  # default: the commander's servo ramp
        v = check_dance_on_arm(load_dance(f), model, SLEEP_POSITIONS, servo=default_servo())
        assert d.accepted == v.accepted and d.violations == tuple(x.message for x in v.violations)
        assert d.min_distance == v.closest_straight_arm.distance and d.t == v.closest_straight_arm.t
    fig, close = dance_passes(model, files)
    assert fig.accepted and fig.min_distance > 0.15
    assert not close.accepted and close.min_distance < 0.15
    assert any("closer to the singularity than the threshold 0.15" in m for m in close.violations)


def test_singularities_command_json_and_png(capsys, tmp_path):
    code, out, err = run_cli(capsys, "singularities", "--out", tmp_path, "--grid", 41, "--json")
    assert code == 0 and err == ""
    r = json.loads(out)
    assert r["elbow_singular_angle"] == pytest.approx(Q3_SINGULAR, abs=1e-12)
    assert {d["name"] for d in r["dances"]} >= {"handout", "figure_eight", "wave"}
    assert png_size((tmp_path / "singularities.png").read_bytes()) == (WIDTH_PX, HEIGHT_PX)
    code, out, _ = run_cli(capsys, "singularities", "--no-plot", "--grid", 11)
    assert code == 0 and "figure_eight" in out and "-1.2341 rad" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("joints: [waist]\nsegments: []\n")
    code, _, err = run_cli(capsys, "singularities", "--no-plot", "--dance", bad)
    assert code == 2 and str(bad) in err and err.count("\n") == 1
