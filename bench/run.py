"""``make bench``: every benchmark side by side in one run; writes runs/bench/results.json and a table.

Single-threaded BLAS (set before numpy is imported) so that per-call numbers compare like with
like. Speed targets are read from these numbers, never asserted in tests.

Measuring leaves the tracked files alone: the results go to ``runs/bench/`` (ignored by git).
Only with ``--publish`` (``make bench PUBLISH=1``) are ``docs/performance.md`` (the whole page,
generated) and the published ``bench/results.json`` rewritten from this run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(var, "1")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import dance_check  # noqa: E402
import dances_bench  # noqa: E402
import demo_bench  # noqa: E402
import grade_bench  # noqa: E402
import kinematics as kin_bench  # noqa: E402
import ros_bench  # noqa: E402


def machine() -> dict:
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numpy

    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "numpy": numpy.__version__,
            "platform": platform.platform()}


def table(results: dict) -> str:
    if "kinematics" not in results:  # --only dances / grade
        if "grade" in results and "dances" not in results:
            return "\n".join(grade_bench.table_lines(results["grade"]))
        return "\n".join(dances_bench.table_lines(results["dances"])) if "dances" in results else ""
    k = results["kinematics"]
    r = results["ros"]
    lines = ["| measurement | ours | Pinocchio | modern_robotics |", "|---|---|---|---|"]
    for name, row in k.get("per_call_us", {}).items():
        pin = row.get("pinocchio", row.get("pinocchio_log6"))
        mr = row.get("modern_robotics", row.get("modern_robotics_log6"))
        lines.append(f"| per call: {name} [µs] | {row['ours']:.2f} | {pin:.2f} | " + (f"{mr:.1f} |" if mr else "– |"))
    lines += ["", "| measurement | value |", "|---|---|"]
    for name, v in k.get("ratios", {}).items():
        lines.append(f"| {name} | {v:,.3g} |")
    mc = r["monitor_cost"]
    lines.append(f"| monitor: core comparison per pose sample | {mc['core_comparison_us']:.1f} µs |")
    lines.append(f"| monitor: TF graph + comparison per pose sample | {mc['tf_graph_and_comparison_us']:.1f} µs |")
    sim = r["simulator"]
    lines.append(f"| simulator (arm + state publisher, 100 Hz) real-time factor, --fast | {sim['real_time_factor']:.1f}× |")
    lines.append(f"| `xsarm-twist demo --fast` wall time incl. start-up (handout dance, 11 s) | "
                 f"{r['demo_fast']['wall_s_best']:.2f} s |")
    d = results.get("demo")
    if d:
        w, n = d["with_report"], d["without_report"]
        lines.append(f"| `make demo` (`demo --fast`, report included), median of {d['repeats']}: table on screen / "
                     f"done | {w['table_s_median']:.2f} / {w['total_s_median']:.2f} s |")
        lines.append(f"| `demo --fast --no-report`, median of {d['repeats']}; the report's share | "
                     f"{n['total_s_median']:.2f} s; {d['report_s_median']:.2f} s |")
    dc = results.get("dance_check")
    if dc:
        cells = ", ".join(f"{name} {row['after']['cpu_s_best'] * 1e3:.0f}" for name, row in dc["dances"].items())
        lines.append(f"| pre-flight check `check_dance_on_arm` from the sleep pose, xs_sdk servo, best CPU time "
                     f"[ms] | {cells} |")
    dl = results.get("dance_check_long")
    if dl:
        lines.append(f"| pre-flight check of a {dl['duration_s']:.0f} s twist dance at {dl['rate_hz']} Hz "
                     f"(circle, {dl['twist_ticks']} twist ticks), xs_sdk servo: CPU / wall time, peak RSS | "
                     f"{dl['cpu_s']:.0f} / {dl['wall_s']:.0f} s, {dl['max_rss_mb']:.0f} MB |")
    for key in ("latency_100hz", "latency_1000hz"):
        lat = r[key]
        if lat.get("p50_ms") is not None:
            lines.append(f"| monitor at {lat['rate_hz']:g} Hz (feeder process): TF arrival → /vel_err published, "
                         f"p50 / p99 | {lat['p50_ms']:.2f} / {lat['p99_ms']:.2f} ms ({lat['received']}/{lat['sent']}) |")
            lines.append(f"| monitor at {lat['rate_hz']:g} Hz: DDS transport feeder → monitor, p50 / p99 | "
                         f"{lat['transport_p50_ms']:.2f} / {lat['transport_p99_ms']:.2f} ms |")
    wake = r.get("monitor_wake")
    if wake:
        lines.append(f"| monitor, no DDS: TF → /vel_err back to back / after a 10 ms idle gap, p50 | "
                     f"{wake['back_to_back']['p50_us']:.0f} / {wake['after_10ms_idle']['p50_us']:.0f} µs "
                     f"({wake['idle_penalty_p50']:.1f}×) |")
    if results.get("grade"):
        lines += grade_bench.table_lines(results["grade"])
    if results.get("dances"):
        lines += ["", "The twist dances on the `hardware` profile: the gripper point's recorded path "
                  "(`bench/dances_bench.py`; lists are per edge, shown as their range):", ""]
        lines += dances_bench.table_lines(results["dances"])
    return "\n".join(lines)


PERFORMANCE = HERE.parent / "docs" / "performance.md"
PUBLISHED = HERE / "results.json"
OUT_DIR = HERE.parent / "runs" / "bench"


def performance_page(results: dict) -> str:
    """docs/performance.md for these results: what was measured, where, and the tables."""
    m = results["machine"]
    return (
        "# Performance\n\n"
        "<!-- generated by `make bench PUBLISH=1` (bench/run.py) from bench/results.json: do not edit -->\n\n"
        f"Measured by `make bench` on {results['date']} on this project's CI machine kind ({m['cpu']}, "
        f"{m['cores']} cores, Python {m['python']}, numpy {m['numpy']}), single-threaded BLAS, all in one run "
        "(`bench/results.json`). The machine is a shared VM: absolute times move by ±50 % between runs, "
        "the side-by-side ratios much less. What each row measures: `bench/kinematics.py` (ours against "
        "Pinocchio and modern_robotics), `bench/ros_bench.py` (the monitor's latency with a feeder process, "
        "the simulator's real-time factor), `bench/demo_bench.py` (`make demo` itself), "
        "`bench/dance_check.py` (the pre-flight check) and `bench/dances_bench.py` (the twist dances' paths)."
        "\n\n" + table(results) + "\n"
    )


def write_performance(results: dict) -> Path:
    """Write docs/performance.md from ``results``; return its path."""
    PERFORMANCE.write_text(performance_page(results))
    return PERFORMANCE


def _only_dances(results: dict, t0: float) -> int:
    """``--only dances``: measure the twist dances and merge them into the last results file."""
    print("bench: twist dances on the hardware profile (circle, square, nod) ...", file=sys.stderr, flush=True)
    dances = dances_bench.run()
    out = OUT_DIR / "results.json"
    previous = json.loads(out.read_text()) if out.exists() else {}
    previous.setdefault("machine", results["machine"])
    previous["dances"] = dances
    previous["dances_date"] = results["date"]
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(previous, indent=2) + "\n")
    print("\n".join(dances_bench.table_lines(dances)))
    print(f"\n(--only dances: {time.perf_counter() - t0:.0f} s; merged into {out}; docs/performance.md left alone)")
    return 0


def _only_grade(results: dict, t0: float) -> int:
    """``--only grade``: time ``xsarm-twist grade`` live and on ten bags; merge into the last results file."""
    print("bench: xsarm-twist grade, live and on ten bags ...", file=sys.stderr, flush=True)
    grade = grade_bench.run()
    out = OUT_DIR / "results.json"
    previous = json.loads(out.read_text()) if out.exists() else {}
    previous.setdefault("machine", results["machine"])
    previous["grade"] = grade
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(previous, indent=2) + "\n")
    print("\n".join(grade_bench.table_lines(grade)))
    print(f"\n(--only grade: {time.perf_counter() - t0:.0f} s; merged into {out}; nothing published)")
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="every benchmark in one run")
    p.add_argument("--publish", action="store_true",
                   help="also rewrite docs/performance.md and the published bench/results.json")
    p.add_argument("--demo-repeats", type=int, default=5, help="demo runs with and without the report (default 5)")
    p.add_argument("--only", choices=["dances", "grade"], default=None,
                   help="run only this entry and merge it into runs/bench/results.json (nothing published)")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    results = {"machine": machine(), "date": time.strftime("%Y-%m-%d")}
    if args.only == "dances":
        return _only_dances(results, t0)
    if args.only == "grade":
        return _only_grade(results, t0)
    print("bench: kinematics (ours vs Pinocchio vs modern_robotics) ...", file=sys.stderr, flush=True)
    results["kinematics"] = kin_bench.run()
    print("bench: the dance pre-flight check ...", file=sys.stderr, flush=True)
    results["dance_check"] = dance_check.run(repeats=5, rounds=1)
    print("bench: the pre-flight check of a 600 s twist dance at 1 kHz ...", file=sys.stderr, flush=True)
    results["dance_check_long"] = dance_check.run_long()
    print("bench: ROS pipeline ...", file=sys.stderr, flush=True)
    results["ros"] = ros_bench.run()
    print(f"bench: make demo, {args.demo_repeats} runs with the report and {args.demo_repeats} without ...",
          file=sys.stderr, flush=True)
    results["demo"] = demo_bench.run(args.demo_repeats)
    print("bench: twist dances on the hardware profile (circle, square, nod) ...", file=sys.stderr, flush=True)
    results["dances"] = dances_bench.run()
    print("bench: xsarm-twist grade, live and on ten bags ...", file=sys.stderr, flush=True)
    results["grade"] = grade_bench.run()
    ratios = dict(results["kinematics"].get("ratios", {}))
    ratios["simulator_real_time_factor"] = results["ros"]["simulator"]["real_time_factor"]
    results["ratios"] = ratios
    results["wall_s"] = time.perf_counter() - t0
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    out = OUT_DIR / "results.json"
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(table(results))
    if args.publish:
        PUBLISHED.write_text(json.dumps(results, indent=2) + "\n")
        print(f"wrote {write_performance(results)} and {PUBLISHED}")
    else:
        print("(docs/performance.md and bench/results.json left alone: make bench PUBLISH=1 rewrites them)")
    print(f"\nmachine: {results['machine']['cpu']} ({results['machine']['cores']} cores), "
          f"Python {results['machine']['python']}; wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
