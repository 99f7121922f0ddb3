"""The twist dances on the ``hardware`` profile: the recorded gripper path against the issue's targets.

For each shipped twist dance, one ``xsarm-twist demo --fast --profile hardware --dance FILE
--no-report`` run (a fresh process, as a user starts it); the gripper point's path during the
dance's twist segment is read back from the recording (``analysis/paths``) and measured:

- ``circle`` (segment ``circle``): fitted radius, RMS radial deviation, height and pitch p-p
  (:func:`~xsarm_twist.analysis.paths.circle_metrics`); the issue's targets;
- ``square`` (segment ``square``): side lengths, per-edge straightness (RMS and largest distance
  from the edge's fitted line), height p-p along the edges and overall, pitch p-p
  (:func:`~xsarm_twist.analysis.paths.polygon_metrics`); targets in the circle's spirit;
- ``nod`` (segment ``nod``): how far the point strays while the pitch swings +0.4 / −0.1 rad
  (:func:`~xsarm_twist.analysis.paths.still_point_metrics`).

These are measurements of the simulated hardware (noise, encoder resolution, servo ramp), not
speed; the targets beside them are the ones ``tests/ros/test_twist_dance.py`` asserts. Run alone:

    python bench/dances_bench.py [--dance circle] [--profile hardware]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DANCES = ROOT / "dances"
NAMES = ("circle", "square", "nod")

# mm and rad, as the metrics' as_dict(); (low, high) bounds, None = unbounded
TARGETS = {
    "circle": {"radius_mm": (39.0, 41.0), "rms_radial_mm": (None, 0.5), "height_pp_mm": (None, 1.0),
               "pitch_pp_rad": (None, 0.01)},
    "square": {"side_mm": (59.0, 61.0), "straightness_rms_mm": (None, 0.5), "straightness_max_mm": (None, 1.0),
               "edge_height_pp_mm": (None, 1.0), "height_pp_mm": (None, 2.5), "pitch_pp_rad": (None, 0.01)},
    "nod": {"max_offset_mm": (None, 1.5), "height_pp_mm": (None, 2.0), "pitch_down_rad": (0.39, 0.41),
            "pitch_up_rad": (-0.11, -0.09)},
}


def _within(value, bounds) -> bool:
    lo, hi = bounds
    values = value if isinstance(value, list) else [value]
    return all((lo is None or v >= lo) and (hi is None or v <= hi) for v in values)


def measure(dance: str, rec) -> dict:
    """The metrics of one dance's recording (plain numbers, mm and rad)."""
    from xsarm_twist.analysis.paths import circle_metrics, ee_path, polygon_metrics, still_point_metrics

    if dance == "circle":
        return circle_metrics(rec, "circle").as_dict()
    if dance == "square":
        from xsarm_twist.core.dance import load_dance
        from xsarm_twist.core.model import px100_model

        d = load_dance(DANCES / "square.yaml", px100_model().joint_names)
        (seg,) = [s for s in d.segments if s.name == "square"]
        return polygon_metrics(rec, "square", seg.twist.build_path()).as_dict()
    if dance == "nod":
        out = still_point_metrics(rec, "nod").as_dict()
        start = float(ee_path(rec, "nod").pitch[0])
        out["pitch_down_rad"] = out["pitch_max_rad"] - start  # the swing from where the segment began
        out["pitch_up_rad"] = out["pitch_min_rad"] - start
        return out
    raise ValueError(f"unknown dance {dance!r}; known: {', '.join(NAMES)}")


def run_one(dance: str, profile: str = "hardware") -> dict:
    """One demo run of dances/<dance>.yaml on ``profile`` and its measurements against the targets."""
    from xsarm_twist.analysis.recording import read_recording

    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    path = DANCES / f"{dance}.yaml"
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "xsarm_twist.cli", "demo", "--fast", "--profile", profile, "--dance", str(path),
               "--no-report", "--out", d]
        t0 = time.perf_counter()
        # cwd elsewhere: `python -m` puts the working directory first on sys.path (see demo_bench)
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=d, timeout=300)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} exited with {proc.returncode}: {proc.stderr[-1000:]}")
        metrics = measure(dance, read_recording(Path(d) / "run.mcap"))
    targets = TARGETS[dance]
    return {
        "command": f"xsarm-twist demo --fast --profile {profile} --dance dances/{dance}.yaml --no-report",
        "profile": profile, "wall_s": wall, "measured": metrics,
        "targets": {k: list(v) for k, v in targets.items()},
        "within_targets": {k: _within(metrics[k], v) for k, v in targets.items()},
    }


def run(dances=NAMES, profile: str = "hardware") -> dict:
    """:func:`run_one` for each dance, one after another."""
    return {name: run_one(name, profile) for name in dances}


def _fmt(v) -> str:
    if isinstance(v, list):  # per edge: the range
        return f"{min(v):.4g} … {max(v):.4g}"
    return f"{v:.4g}"


def _bounds(b) -> str:
    lo, hi = b
    if lo is None:
        return f"≤ {hi:g}"
    if hi is None:
        return f"≥ {lo:g}"
    return f"{lo:g} … {hi:g}"


def table_lines(results: dict) -> list[str]:
    """Markdown rows: dance, quantity, measured (range over edges for lists), target, ok."""
    lines = ["| dance (hardware profile) | quantity | measured | target |", "|---|---|---|---|"]
    for name, r in results.items():
        for key, bounds in r["targets"].items():
            mark = "" if r["within_targets"][key] else " **(missed)**"
            lines.append(f"| {name} | {key} | {_fmt(r['measured'][key])}{mark} | {_bounds(bounds)} |")
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dance", action="append", choices=NAMES, help="only this dance (repeatable; default all)")
    p.add_argument("--profile", default="hardware", help="simulator profile (default hardware)")
    args = p.parse_args(argv)
    results = run(tuple(args.dance or NAMES), args.profile)
    print(json.dumps(results, indent=2))
    print("\n".join(table_lines(results)), file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
