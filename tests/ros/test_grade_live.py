"""``xsarm-twist grade -- COMMAND``, end to end in real time: the embedded arm, the node as a process of
its own, the verdicts for nodes that cannot be graded.

Each test is bounded (``--duration`` and a subprocess timeout); the grade command stops the node's
whole process group itself, and the fixture kills what may remain of a group by its id.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

NODE = Path(__file__).resolve().parents[1] / "student_nodes" / "px100_jac_ex.py"


@pytest.fixture
def grade(tmp_path):
    started = []

    def run(*args, timeout=150):
        proc = subprocess.Popen([sys.executable, "-m", "xsarm_twist.cli", "grade", *map(str, args)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        started.append(proc)
        out, err = proc.communicate(timeout=timeout)
        return proc.returncode, out, err

    yield run
    for proc in started:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def test_clean_node_live(grade, tmp_path):
    out = tmp_path / "clean"
    code, stdout, stderr = grade("--duration", "30", "--out", out, "--json", "--", sys.executable, NODE)
    assert code == 0, stderr[-3000:]
    g = json.loads(stdout)
    assert g["pitfalls"] == [], g["pitfalls"]
    for name in ("ground_truth", "jacobian"):
        assert g[name]["rel_error_angular"] < 0.01 and g[name]["rel_error_linear"] < 0.01, g[name]
    s = g["session"]
    assert s["reason"] == "quiet" and s["moved"] and s["verdict"] is None
    assert s["interrupted_ns"] is not None and s["exit_code"] == 0  # it took SIGINT and stopped the arm
    assert (out / "run.mcap").is_file() and (out / "metadata.yaml").is_file() and (out / "grade.html").is_file()
    # nothing of ours published the student's topics: the bag's /end_eff_vel came from the node alone
    assert g["recording"]["topics"]["/end_eff_vel"] == g["ground_truth"]["messages"]


def test_misspelled_topic_and_no_stop_live(grade, tmp_path):
    code, _, stderr = grade("--duration", "6", "--out", tmp_path / "m", "--", sys.executable, NODE,
                            "--ros-args", "-p", "twist_topic:=/px100/end_eff_vel")
    assert code == 1
    assert "no /end_eff_vel" in stderr and "/px100/end_eff_vel (geometry_msgs/msg/Twist)" in stderr
    assert "Traceback" not in stderr


def test_crash_at_start_shows_its_stderr(grade, tmp_path):
    script = tmp_path / "crash.py"
    script.write_text("import sys\nprint('loading my node', file=sys.stderr)\n"
                      "raise ImportError('No module named vel_tut')\n")
    code, _, stderr = grade("--duration", "10", "--out", tmp_path / "c", "--", sys.executable, script)
    assert code == 1
    assert "crashed at start (exit status 1)" in stderr and "No module named vel_tut" in stderr


def test_silent_node_is_named(grade, tmp_path):
    code, _, stderr = grade("--duration", "3", "--out", tmp_path / "s", "--", sys.executable, "-c",
                            "import time; time.sleep(60)")
    assert code == 1 and "never published anything" in stderr
