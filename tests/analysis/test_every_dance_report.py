"""Every shipped dance gives its report: ``demo`` and ``analyze`` of its bag, on every profile.

One cell is a dance × a clock (``--fast``: the simulated, lock-stepped clock; ``real``: real time)
× a profile (hardware, interbotix-sim, ideal). Each cell runs the demo once, as a user would, in a
subprocess (its ROS context never mixes with this one's), then ``analyze`` of the bag it wrote; the
tests of a cell read those two runs (one module-scoped fixture per cell). Every fast cell is here;
real time costs a dance's own duration, so three cells sample it: the circle on the hardware and
the Interbotix simulator's profiles (the real-time circle whose rebuilt path varied 1.05 mm in
height once failed its report) and the square on the ideal one.

What each cell must give: exit status 0 from both commands; ``summary.json`` and ``report.html``
from both; for a dance with twist segments, a ``path`` block for every segment (its kind and its
desired and recorded paths described) and, in the report, one sentence per segment saying what its
path is — a circle with its fit, a still point with how far the point strayed, or any other path
with its length and extent — never a missing key.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from xsarm_twist.analysis.twist_segments import PATH_KINDS

DANCES = sorted(p.stem for p in (Path(__file__).resolve().parents[2] / "dances").glob("*.yaml"))
PROFILES = ("hardware", "interbotix-sim", "ideal")
CELLS = ([("fast", profile, dance) for profile in PROFILES for dance in DANCES]
         + [("real", "hardware", "circle"), ("real", "interbotix-sim", "circle"), ("real", "ideal", "square")])
# a real-time cell lasts its dance (≤ 25 s) plus the report; a fast one a few seconds; analyze a few more
pytestmark = pytest.mark.timeout(420)


def _run(argv: list[str], timeout_s: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "xsarm_twist.cli", *argv], capture_output=True, text=True,
                          timeout=timeout_s)


@pytest.fixture(scope="module", params=CELLS, ids=["-".join(c) for c in CELLS])
def cell(request, tmp_path_factory):
    """(cell, demo folder, demo's process, analyze folder, analyze's process) of one cell."""
    clock, profile, dance = request.param
    root = Path(__file__).resolve().parents[2]
    out = tmp_path_factory.mktemp(f"{clock}-{profile}-{dance}")
    demo = _run(["demo", *(["--fast"] if clock == "fast" else []), "--profile", profile,
                 "--dance", str(root / "dances" / f"{dance}.yaml"), "--out", str(out)], 200)
    analysis = out / "analysis"
    analyze = _run(["analyze", str(out), "--out", str(analysis)], 200) if demo.returncode == 0 else None
    return request.param, out, demo, analysis, analyze


def test_demo_exits_0_with_summary_and_report(cell):
    _, out, demo, _, _ = cell
    assert demo.returncode == 0, demo.stderr[-3000:]
    assert (out / "summary.json").is_file() and (out / "report.html").is_file()
    assert "Traceback" not in demo.stderr


def test_analyze_of_its_bag_exits_0_with_summary_and_report(cell):
    _, _, demo, analysis, analyze = cell
    assert demo.returncode == 0, "the demo failed (see its own test)"
    assert analyze.returncode == 0, analyze.stderr[-3000:]
    assert (analysis / "summary.json").is_file() and (analysis / "report.html").is_file()
    assert "Traceback" not in analyze.stderr


def _segments(folder: Path) -> list[dict]:
    return json.loads((folder / "summary.json").read_text()).get("twist_segments") or []


def test_every_twist_segment_says_what_its_path_is(cell):
    (_, _, dance), out, demo, analysis, analyze = cell
    assert demo.returncode == 0 and analyze is not None and analyze.returncode == 0
    for folder in (out, analysis):
        segments = _segments(folder)
        assert bool(segments) == (dance in ("circle", "square", "nod"))  # the three twist dances
        html = (folder / "report.html").read_text(encoding="utf-8")
        for g in segments:
            shape = g["path"]
            assert shape["kind"] in PATH_KINDS
            for which in ("desired", "recorded"):
                assert shape[which]["points"] > 0 and shape[which]["length_mm"] >= 0.0
            assert {"circle", "desired_circle", "still_point"} <= set(g)  # present for every kind
            kind = shape["kind"]
            assert (g["circle"] is not None) == (kind == "circle")
            assert (g["still_point"] is not None) == (kind == "still point")
            # the report's sentence on that segment names what it is
            said = {"circle": f"'{g['name']}' is a circle",
                    "still point": f"'{g['name']}' holds the gripper point still",
                    "path": f"'{g['name']}' is a path"}[kind]
            assert said in html
        # the shipped twist dances are what their files say they are
        want = {"circle": ["circle"], "nod": ["still point"], "square": ["path"]}.get(dance, [])
        assert [g["path"]["kind"] for g in segments] == want


def test_the_twist_figures_are_drawn_only_for_twist_dances(cell):
    (_, _, dance), out, demo, analysis, analyze = cell
    assert demo.returncode == 0 and analyze is not None and analyze.returncode == 0
    for folder in (out, analysis):
        html = (folder / "report.html").read_text(encoding="utf-8")
        twist = dance in ("circle", "square", "nod")
        for name in ("twist_path.png", "twist_velocity.png"):
            assert (folder / name).is_file() == twist
        assert len(re.findall(r"<img ", html)) == (7 if twist else 5)
