"""``make demo``'s own speed: wall time of ``xsarm-twist demo --fast`` with and without the report.

Each run is a fresh process, as ``make demo`` starts it, timed from launch: to the first line of
the error table on stdout ("table on screen") and to the exit (report written). The report's
share is the difference of the medians with and without ``--no-report``. Run alone:

    python bench/demo_bench.py [--repeats N] [--pythonpath DIR]

``--pythonpath`` times another checkout of the package (e.g. the main branch) the same way.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

TABLE_HEAD = "phase "  # the error table's header line starts with this


def _one(report: bool, env: dict) -> dict:
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "xsarm_twist.cli", "demo", "--fast", "--out", d]
        if not report:
            cmd.append("--no-report")
        t0 = time.perf_counter()
        # cwd elsewhere: `python -m` puts the working directory first on sys.path, which would
        # shadow the checkout chosen with PYTHONPATH
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env, cwd=d)
        t_table = None
        assert proc.stdout is not None
        for line in proc.stdout:
            if t_table is None and line.startswith(TABLE_HEAD):
                t_table = time.perf_counter() - t0
        code = proc.wait(timeout=300)
        total = time.perf_counter() - t0
        if code != 0:
            raise RuntimeError(f"{' '.join(cmd)} exited with {code}")
        return {"table_s": t_table, "total_s": total}


def run(repeats: int = 5, pythonpath: str | None = None) -> dict:
    """Median (and all) times of ``repeats`` demo runs with the report and as many without.

    Runs alternate (with, without, with, ...) so that a change in the machine's load hits both.
    """
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    with_report, without = [], []
    for _ in range(repeats):
        with_report.append(_one(True, env))
        without.append(_one(False, env))

    def med(rows, key):
        vals = [r[key] for r in rows if r[key] is not None]
        return statistics.median(vals) if vals else None

    out = {
        "repeats": repeats,
        "with_report": {"total_s_median": med(with_report, "total_s"), "table_s_median": med(with_report, "table_s"),
                        "runs": with_report},
        "without_report": {"total_s_median": med(without, "total_s"), "table_s_median": med(without, "table_s"),
                           "runs": without},
    }
    out["report_s_median"] = out["with_report"]["total_s_median"] - out["without_report"]["total_s_median"]
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5, help="runs with and without the report (default 5)")
    p.add_argument("--pythonpath", default=None, help="PYTHONPATH for the timed processes (another checkout)")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error("--repeats must be at least 1")
    print(json.dumps(run(args.repeats, args.pythonpath), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
