"""``xsarm-twist grade RUN [RUN ...]`` on the test nodes' bags: the card, grade.json, grade.html, the
class table, Gradescope's results.json, and the exit codes (0 graded, 1 not gradable, 2 usage)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

from tests.analysis.grading.conftest import NODES
from xsarm_twist.analysis.grading.grade import PITFALL_IDS


def _grade(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "grade", *map(str, args)], capture_output=True,
                          text=True, timeout=timeout)


def test_one_run_card_json_html_and_gradescope(node_bags, tmp_path):
    out = tmp_path / "g"
    gs = tmp_path / "results.json"
    proc = _grade(node_bags["handout_bugs"], "--out", out, "--gradescope", gs)
    assert proc.returncode == 0, proc.stderr
    assert "fixed_dt" in proc.stdout and "fix: Divide by the difference" in proc.stdout
    g = json.loads((out / "grade.json").read_text())
    for name in ("ground_truth", "jacobian"):
        assert 0.0 <= g[name]["rel_error_angular"] and 0.0 <= g[name]["rel_error_linear"]
    assert {p["id"] for p in g["pitfalls"]} == {"fixed_dt", "first_sample", "commanded_qdot"}
    assert all(set(p) >= {"id", "output", "evidence", "fix"} for p in g["pitfalls"])
    html = (out / "grade.html").read_text()
    assert "Report card" in html and "data:image/png;base64," in html and "fixed_dt" in html
    res = json.loads(gs.read_text())
    names = [t["name"] for t in res["tests"]]
    assert len(names) == 2 + len(PITFALL_IDS)
    failed = {t["name"].split(":")[0].removeprefix("no pitfall ") for t in res["tests"] if t["status"] == "failed"}
    assert {"fixed_dt", "first_sample", "commanded_qdot"} <= failed
    assert res["score"] == sum(t["score"] for t in res["tests"])


def test_json_on_stdout(node_bags, tmp_path):
    proc = _grade(node_bags["clean"], "--out", tmp_path / "c", "--json", "--no-html")
    assert proc.returncode == 0, proc.stderr
    g = json.loads(proc.stdout)
    assert g["pitfalls"] == [] and g["ground_truth"]["rel_error_linear"] < 0.01
    assert not (tmp_path / "c" / "grade.html").exists()


def test_class_table_one_row_per_run(node_bags, tmp_path):
    names = ["clean", "quaternion", "misspelled_twist"]
    proc = _grade(*[node_bags[n] for n in names], "--out", tmp_path / "class", "--no-html")
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader((tmp_path / "class" / "class.csv").open()))
    assert [r["status"] for r in rows] == ["graded", "graded", "not graded"]
    assert rows[1]["pitfalls"] == "quaternion_order joint_state_mapping"
    # our recorder keeps the run's own topics: the bag shows the missing one and what did arrive
    assert "no /end_eff_vel" in rows[2]["reason"] and "/vel_err (" in rows[2]["reason"]
    table = json.loads((tmp_path / "class" / "class.json").read_text())
    assert table["graded"] == 2 and table["not_graded"] == 1
    assert (tmp_path / "class" / "clean" / "grade.json").is_file()
    assert set(NODES) >= {"clean", "quaternion"}


def test_a_bag_without_end_eff_vel_names_what_was_published(node_bags, tmp_path):
    proc = _grade(node_bags["misspelled_twist"], "--out", tmp_path / "m")
    assert proc.returncode == 1
    assert "no /end_eff_vel" in proc.stderr and "/vel_err (" in proc.stderr and "Traceback" not in proc.stderr


def test_usage_errors_exit_2(node_bags, tmp_path):
    assert _grade().returncode == 2
    proc = _grade(node_bags["clean"], "--", "python3", "x.py")
    assert proc.returncode == 2 and "not both" in proc.stderr
    assert _grade(tmp_path / "nothing-here").returncode == 2
    assert _grade("--duration", "-1", "--", "true").returncode == 2
    proc = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "grade", "--"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2 and "no COMMAND" in proc.stderr


def test_a_node_that_never_moved_the_arm_is_not_graded(node_bags, tmp_path):
    proc = _grade(node_bags["no_dance"], "--out", tmp_path / "n", "--gradescope", tmp_path / "r.json")
    assert proc.returncode == 1 and "the arm never moved" in proc.stderr
    res = json.loads((tmp_path / "r.json").read_text())
    assert res["score"] == 0.0 and "never moved" in res["output"]
