"""The test nodes' sessions, recorded once per test session on the lock-stepped clock (one subprocess)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

#: Each test node (tests/student_nodes/px100_jac_ex.py) by name: (planted pitfalls, the findings the
#: grader must report, as (id, output)). Every id of the grader's table has at least one node.
NODES = {
    "clean": ((), set()),
    "handout_bugs": (("fixed_dt", "first_sample", "commanded_qdot"),
                     {("fixed_dt", "ground_truth"), ("first_sample", "ground_truth"), ("commanded_qdot", "jacobian")}),
    "quaternion": (("quaternion_order", "joint_state_mapping"),
                   {("quaternion_order", "ground_truth"), ("joint_state_mapping", "jacobian")}),
    "body_mm": (("body_twist", "units_mm"), {("body_twist", "ground_truth"), ("units_mm", "jacobian")}),
    "point_shoulder": (("point_velocity", "shoulder_height"),
                       {("point_velocity", "ground_truth"), ("shoulder_height", "jacobian")}),
    "swapped_previous": (("rows_swapped", "previous_joint_only"),
                         {("rows_swapped", "ground_truth"), ("rows_swapped", "jacobian"),
                          ("previous_joint_only", "jacobian")}),
    "misspelled_joint_states": (("joint_state_topic",), {("joint_state_mapping", "jacobian")}),
    "joint_limit": (("joint_limit",), {("joint_limit", "arm")}),
    "singular": (("singular_pose",), {("singular_pose", "arm")}),
    "no_stop": (("no_stop_on_exit",), {("no_stop_on_exit", "arm")}),
}


#: Sessions that cannot be graded: name → lockstep spec (the clean node publishing its ground truth on
#: a misspelled topic; a node that never moves the arm).
UNGRADABLE = {"misspelled_twist": "@/end_eff_vl", "no_dance": "no_dance"}


@pytest.fixture(scope="session")
def node_bags(tmp_path_factory) -> dict[str, Path]:
    """name → bag folder of every node in :data:`NODES` and :data:`UNGRADABLE`."""
    out = tmp_path_factory.mktemp("grade_bags")
    specs = [f"{name}={','.join(planted)}" for name, (planted, _) in NODES.items()]
    specs += [f"{name}={spec}" for name, spec in UNGRADABLE.items()]
    root = Path(__file__).resolve().parents[3]
    proc = subprocess.run([sys.executable, "-m", "tests.student_nodes.lockstep", str(out), *specs], cwd=root,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {name: out / name for name in [*NODES, *UNGRADABLE]}
