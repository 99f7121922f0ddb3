"""Every test node is graded exactly: its planted pitfalls, nothing more; the clean one none, both errors < 1 %.

The bags are the nodes' sessions on the embedded arm, recorded on the lock-stepped clock
(:mod:`tests.analysis.grading.conftest`); the grader reads them as it reads any bag folder.
"""

from __future__ import annotations

import json

import pytest

from tests.analysis.grading.conftest import NODES
from xsarm_twist.analysis.grading.grade import FIXES, PITFALL_IDS, grade_recording
from xsarm_twist.analysis.recording import read_recording


def test_every_pitfall_id_has_a_node():
    planted = {pid for _, found in NODES.values() for pid, _ in found}
    assert planted == set(PITFALL_IDS)


@pytest.fixture(scope="module")
def grades(node_bags):
    return {name: grade_recording(read_recording(node_bags[name])) for name in NODES}


@pytest.mark.parametrize("name", list(NODES))
def test_node_is_graded_exactly(grades, name):
    g = grades[name]
    found = {(p["id"], p["output"]) for p in g["pitfalls"]}
    assert found == NODES[name][1], json.dumps(g["pitfalls"], indent=1, default=str)
    for p in g["pitfalls"]:
        assert p["fix"] == FIXES[p["id"]] and "docs/method.md" in p["fix"]
        if p["output"] != "arm":  # the rule as stated: the residual falls ≥ 5× and ends below the floor
            ev = p["evidence"]
            assert ev["residual_with"] <= g["decision_rule"]["floor"]
            assert ev["residual_without"] >= g["decision_rule"]["factor"] * ev["residual_with"]
    assert g["truth_source"] == "simulator"
    assert g["remaining"] == [], g["remaining"]


def test_clean_node_errors_are_below_one_percent(grades):
    g = grades["clean"]
    for out in ("ground_truth", "jacobian"):
        assert g[out]["rel_error_angular"] < 0.01 and g[out]["rel_error_linear"] < 0.01, g[out]
        assert g[out]["explained"]
    assert 0.0 < g["ground_truth"]["lag_s"] < 0.2 and 9.0 < g["ground_truth"]["rate_hz"] < 11.0
    assert g["motion"]["moved"] and g["motion"]["speed_at_end_rad_s"] < 0.02


def test_fixed_dt_evidence_and_joint_mapping_columns(grades):
    ev = {p["id"]: p["evidence"] for p in grades["quaternion"]["pitfalls"]}
    assert ev["joint_state_mapping"]["columns_read"] == ["waist", "elbow", "wrist_angle", "gripper"]
    ev = {p["id"]: p["evidence"] for p in grades["handout_bugs"]["pitfalls"]}
    assert abs(ev["first_sample"]["fitted_first_dt_s"] - 0.1) < 1e-6  # the handout's 0.1 s, recovered
    ev = {p["id"]: p["evidence"] for p in grades["misspelled_joint_states"]["pitfalls"]}
    assert ev["joint_state_mapping"]["q_read_as"] == "stuck"


def test_arm_findings_name_their_numbers(grades):
    lim = next(p for p in grades["joint_limit"]["pitfalls"] if p["id"] == "joint_limit")
    assert lim["evidence"]["at_stop"] == ["shoulder"]
    sing = next(p for p in grades["singular"]["pitfalls"] if p["id"] == "singular_pose")
    assert sing["evidence"]["min_straight_arm_rad"] < 0.15
    stop = next(p for p in grades["no_stop"]["pitfalls"] if p["id"] == "no_stop_on_exit")
    assert stop["evidence"]["speed_at_end_rad_s"] > 0.1


def test_our_own_monitor_in_a_demo_bag_is_graded_clean(demo_run):
    """A bag recorded elsewhere (no simulator truth, quantised joint states): the demo's, whose
    /end_eff_vel and /vel_err come from our monitor; the reference is then the TF poses' log_midpoint."""
    g = grade_recording(read_recording(demo_run))
    assert g["truth_source"] == "joint_states"
    assert g["pitfalls"] == [] and g["remaining"] == [], (g["pitfalls"], g["remaining"])
    for out in ("ground_truth", "jacobian"):
        assert g[out]["explained"] and g[out]["rel_error_angular"] < 0.01 and g[out]["rel_error_linear"] < 0.01
