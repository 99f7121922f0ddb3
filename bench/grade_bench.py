"""``xsarm-twist grade``'s speed: a node with a 10 s dance graded live, and ten bags graded offline.

Live: wall time of a fresh ``xsarm-twist grade -- python tests/student_nodes/px100_jac_ex.py``
process (its 9 s dance, the 2 s of quiet that end the session, the 2 s watch after SIGINT, the
grading, grade.html), best and median of ``repeats``. Offline: the test node's sessions with ten
different sets of planted pitfalls are recorded on the lock-stepped clock (not timed), then one
``xsarm-twist grade RUN × 10`` process is timed (class table, ten grade.json and grade.html).
Targets (docs/grading.md): ≤ 25 s live, ≤ 30 s for the ten bags. Run alone:

    python bench/grade_bench.py [--repeats N]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NODE = ROOT / "tests" / "student_nodes" / "px100_jac_ex.py"
#: Ten sessions for the offline measurement: name=planted pitfalls.
SPECS = ["clean=", "a=fixed_dt,first_sample,commanded_qdot", "b=quaternion_order,joint_state_mapping",
         "c=body_twist,units_mm", "d=point_velocity,shoulder_height", "e=rows_swapped,previous_joint_only",
         "f=joint_state_topic", "g=joint_limit", "h=singular_pose", "i=no_stop_on_exit"]


def _timed(cmd: list[str], cwd: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=600)
    return time.perf_counter() - t0, proc.returncode


def run(repeats: int = 3) -> dict:
    live = []
    with tempfile.TemporaryDirectory() as d:
        for k in range(repeats):
            wall, code = _timed([sys.executable, "-m", "xsarm_twist.cli", "grade", "--duration", "40", "--out",
                                 str(Path(d) / f"live{k}"), "--", sys.executable, str(NODE)], ROOT)
            if code != 0:
                raise RuntimeError(f"live grade exited {code}")
            live.append(wall)
        bags = Path(d) / "bags"
        subprocess.run([sys.executable, "-m", "tests.student_nodes.lockstep", str(bags), *SPECS], cwd=ROOT,
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=900)
        runs = [str(bags / s.split("=")[0]) for s in SPECS]
        offline = []
        for _ in range(repeats):
            wall, code = _timed([sys.executable, "-m", "xsarm_twist.cli", "grade", *runs, "--out",
                                 str(Path(d) / "class")], ROOT)
            if code != 0:
                raise RuntimeError(f"offline grade exited {code}")
            offline.append(wall)
    return {"live_10s_dance_wall_s": {"best": min(live), "median": statistics.median(live), "runs": live},
            "offline_10_bags_wall_s": {"best": min(offline), "median": statistics.median(offline), "runs": offline},
            "targets_s": {"live": 25.0, "offline_10_bags": 30.0}}


def table_lines(g: dict) -> list[str]:
    lv, off = g["live_10s_dance_wall_s"], g["offline_10_bags_wall_s"]
    return [f"| `xsarm-twist grade -- NODE`, a 10 s dance graded live, wall (best / median; target ≤ 25 s) | "
            f"{lv['best']:.1f} / {lv['median']:.1f} s |",
            f"| `xsarm-twist grade RUN × 10` (ten bags, class table, grade.html each), wall (best / median; target "
            f"≤ 30 s) | {off['best']:.1f} / {off['median']:.1f} s |"]


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args()
    r = run(a.repeats)
    print(json.dumps(r, indent=2))
    print("\n".join(table_lines(r)))
