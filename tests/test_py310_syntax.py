"""Our code must also run on Python 3.10 (ROS 2 Humble's): every source compiles with a 3.10."""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def find_python310() -> str | None:
    candidates = [shutil.which("python3.10")]
    candidates += sorted(glob.glob(os.path.expanduser("~/.pyenv/versions/3.10*/bin/python3.10")))
    candidates += ["/usr/bin/python3.10", "/usr/local/bin/python3.10"]
    for c in candidates:
        if not c or not os.access(c, os.X_OK):
            continue
        try:
            out = subprocess.run([c, "-c", "import sys; print(sys.version_info[:2])"], capture_output=True,
                                 text=True, timeout=20)
        except (OSError, subprocess.TimeoutExpired):
            continue
        if out.returncode == 0 and out.stdout.strip() == "(3, 10)":
            return c
    return None


@pytest.mark.timeout(120)
def test_every_source_file_compiles_with_python_3_10(tmp_path):
    py310 = find_python310()
    if py310 is None:
        pytest.skip("no Python 3.10 interpreter on this machine")
    files = [str(p) for d in ("xsarm_twist", "tests", "bench", "tools", "launch", "compat") for p in (ROOT / d).rglob("*.py")]
    files.append(str(ROOT / "setup.py"))
    code = (
        "import sys, py_compile\n"
        "bad = []\n"
        "for f in sys.argv[1:]:\n"
        "    try:\n"
        "        py_compile.compile(f, cfile=sys.argv[0] + '.pyc', doraise=True)\n"
        "    except py_compile.PyCompileError as e:\n"
        "        bad.append(str(e))\n"
        "print('\\n'.join(bad)); sys.exit(1 if bad else 0)\n"
    )
    script = tmp_path / "check.py"
    script.write_text(code)
    out = subprocess.run([py310, str(script), *files], capture_output=True, text=True, timeout=100)
    assert out.returncode == 0, out.stdout + out.stderr
    assert len(files) > 50
