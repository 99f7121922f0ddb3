"""tools/gradescope/run_autograder, run locally against a temporary folder laid out like /autograder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUN = ROOT / "tools" / "gradescope" / "run_autograder"
NODE = ROOT / "tests" / "student_nodes" / "px100_jac_ex.py"


def _autograde(root: Path, timeout: float = 200, duration: str = "30"):
    env = {**os.environ, "AUTOGRADER_ROOT": str(root), "XSARM_TWIST_VENV": str(Path(sys.executable).parent.parent),
           "GRADE_DURATION_S": duration}
    proc = subprocess.Popen([str(RUN)], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    return proc.returncode, out, err


def test_autograder_grades_a_submitted_node(tmp_path):
    """The submission: the test node with no_stop_on_exit planted by default. It keeps the waist
    turning, so the session runs to GRADE_DURATION_S, the node gets a real SIGINT and leaves the arm
    moving: exactly that test fails, every other one passes."""
    (tmp_path / "submission" / "vel_tut").mkdir(parents=True)
    text = NODE.read_text().replace("self.declare_parameter('pitfalls', '')",
                                    "self.declare_parameter('pitfalls', 'no_stop_on_exit')")
    assert "'no_stop_on_exit')" in text
    (tmp_path / "submission" / "vel_tut" / "px100_jac_ex.py").write_text(text)
    code, out, err = _autograde(tmp_path, duration="14")
    assert code == 0, err[-3000:]
    res = json.loads((tmp_path / "results" / "results.json").read_text())
    failed = [t["name"] for t in res["tests"] if t["status"] != "passed"]
    assert len(res["tests"]) == 16
    assert len(failed) == 1 and failed[0].startswith("no pitfall no_stop_on_exit"), failed
    assert res["score"] == 15.0
    g = json.loads((tmp_path / "results" / "grade" / "grade.json").read_text())
    assert g["session"]["reason"] == "duration" and g["session"]["interrupted_ns"] is not None


def test_autograder_without_a_node_says_so(tmp_path):
    (tmp_path / "submission").mkdir()
    (tmp_path / "submission" / "report.pdf").write_bytes(b"%PDF-1.4")
    code, _, err = _autograde(tmp_path, timeout=60)
    assert code == 0, err
    res = json.loads((tmp_path / "results" / "results.json").read_text())
    assert res["score"] == 0.0 and "No node found" in res["output"]
