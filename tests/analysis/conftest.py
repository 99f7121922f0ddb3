"""Shared fixtures of the analysis tests: one real demo recording per test session.

The recording is made by the real pipeline (``xsarm-twist demo --fast --no-report``) in a
subprocess, so the ROS context of the demo never mixes with the test process; its
``summary.json`` is the reference the offline analysis must reproduce.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

# the shared browser checks live in a helper module: rewrite its asserts too, so a failure shows its values
pytest.register_assert_rewrite("tests.analysis.report_browser_checks")


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> Path:
    """Folder with ``run.mcap`` and ``summary.json`` of a fast demo (handout dance, hardware profile)."""
    out = tmp_path_factory.mktemp("demo")
    proc = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "demo", "--fast", "--no-report", "--json",
                           "--out", str(out)], capture_output=True, text=True, timeout=110)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "run.mcap").is_file() and (out / "summary.json").is_file()
    json.loads((out / "summary.json").read_text())
    return out


@pytest.fixture(scope="session")
def circle_run(tmp_path_factory) -> tuple[Path, str]:
    """(folder, demo's stdout) of a fast demo of dances/circle.yaml on the ideal profile, with its report:
    run.mcap, summary.json, report.html and the PNGs."""
    out = tmp_path_factory.mktemp("circle")
    circle = Path(__file__).resolve().parents[2] / "dances" / "circle.yaml"
    proc = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "demo", "--fast", "--profile", "ideal",
                           "--dance", str(circle), "--out", str(out)], capture_output=True, text=True, timeout=150)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "report.html").is_file()
    return out, proc.stdout


@pytest.fixture(scope="module", params=["handout", "circle"])
def browser_report(request, tmp_path_factory) -> tuple[str, Path]:
    """(name, report.html) for the real-browser tests: ``handout``, the handout demo's recording
    rendered here; ``circle``, the report the demo wrote for the circle dance (twist segments: two
    more figures and the resolved-rate method)."""
    if request.param == "circle":
        return "circle", request.getfixturevalue("circle_run")[0] / "report.html"
    from tests.analysis.report_browser_checks import report_for_browser

    return "handout", report_for_browser(request.getfixturevalue("demo_run"), tmp_path_factory.mktemp("browser-report"))


@pytest.fixture(scope="session", autouse=True)
def report_cache(tmp_path_factory):
    """The report's cache of J_s and the sweep goes to a folder of this session, not ~/.cache."""
    import os

    folder = tmp_path_factory.mktemp("report-cache")
    old = os.environ.get("XSARM_TWIST_CACHE")
    os.environ["XSARM_TWIST_CACHE"] = str(folder)
    yield folder
    if old is None:
        os.environ.pop("XSARM_TWIST_CACHE", None)
    else:
        os.environ["XSARM_TWIST_CACHE"] = old
