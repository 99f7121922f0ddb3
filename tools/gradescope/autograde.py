"""The Gradescope autograder's work (called by ``run_autograder``; paths from its variables).

Finds the node in the submission (``px100_jac_ex.py`` as the handout names it, else the one Python
file that uses rclpy and has a ``main``), grades it live with ``xsarm-twist grade --gradescope``,
and makes sure ``results.json`` exists: when the node cannot be graded, or something fails before
``grade`` could write it, results.json says why, with a score of 0.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HANDOUT_NAME = "px100_jac_ex.py"


def find_node(submission: Path) -> Path | None:
    """The submitted node: the handout's file name first, else the one .py that imports rclpy and
    defines main (None when there is no such file, or several)."""
    files = sorted(p for p in submission.rglob("*.py") if "__pycache__" not in p.parts)
    named = [p for p in files if p.name == HANDOUT_NAME]
    if named:
        return named[0]
    nodes = []
    for p in files:
        try:
            text = p.read_text(errors="replace")
        except OSError:
            continue
        if "rclpy" in text and "def main" in text:
            nodes.append(p)
    return nodes[0] if len(nodes) == 1 else None


def write_failure(results: Path, text: str) -> None:
    results.write_text(json.dumps({"score": 0.0, "output": text, "tests": [], "stdout_visibility": "visible"},
                                  indent=2) + "\n")


def main() -> int:
    submission = Path(os.environ["SUBMISSION_DIR"])
    results_dir = Path(os.environ["RESULTS_DIR"])
    venv = Path(os.environ["XSARM_TWIST_VENV"])
    duration = os.environ.get("GRADE_DURATION_S", "60")
    results = results_dir / "results.json"
    results.unlink(missing_ok=True)
    node = find_node(submission) if submission.is_dir() else None
    if node is None:
        write_failure(results, f"No node found in the submission: upload {HANDOUT_NAME} (or one Python file "
                               "that imports rclpy and defines main()).")
        return 0
    cmd = [str(venv / "bin" / "xsarm-twist"), "grade", "--duration", duration, "--out", str(results_dir / "grade"),
           "--gradescope", str(results), "--", str(venv / "bin" / "python"), str(node)]
    print("running:", " ".join(cmd), flush=True)
    proc = subprocess.run(cmd, cwd=node.parent, timeout=float(duration) + 120)
    if not results.is_file():
        write_failure(results, f"The grader failed (exit status {proc.returncode}) before it could grade the node; "
                               "see the autograder's output.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
