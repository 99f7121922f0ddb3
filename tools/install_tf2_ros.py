#!/usr/bin/env python3
"""Install the embedded tf2_ros (``compat/tf2_ros``) into the running virtual environment, if needed.

Run with the venv's interpreter: ``.venv/bin/python tools/install_tf2_ros.py``.

A real ``tf2_ros`` that already imports (a sourced ROS 2 installation or workspace on
``PYTHONPATH``) is left alone and nothing is installed. Otherwise the distribution in
``compat/tf2_ros`` (modules ``tf2_ros`` and ``tf2_py``) is installed, or reinstalled when its
sources changed, with pip, and a fresh interpreter proves that it imports.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCE = ROOT / "compat" / "tf2_ros"
#: Prints where tf2_ros comes from and whether it is ours: "<file> <embedded|real>", or exits 1.
PROBE = (
    "import tf2_ros, tf2_ros.buffer, tf2_ros.transform_listener; "
    "print(tf2_ros.__file__, 'embedded' if getattr(tf2_ros, '__embedded_in__', None) == 'xsarm_twist' else 'real')"
)


def say(msg: str) -> None:
    print(f"[tf2_ros] {msg}", flush=True)


def fail(msg: str) -> "NoReturn":  # noqa: F821 - string annotation, typing not needed at run time
    print(f"[tf2_ros] error: {msg}", file=sys.stderr, flush=True)
    raise SystemExit(1)


def probe() -> tuple[str, str] | None:
    """(file, 'embedded' | 'real') of the tf2_ros a fresh interpreter imports, or None."""
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, cwd="/", timeout=120)
    if out.returncode != 0:
        return None
    where, kind = out.stdout.strip().splitlines()[-1].rsplit(" ", 1)
    return where, kind


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--force", action="store_true",
                    help="install the embedded tf2_ros even if one (ours or a real one) already imports")
    args = ap.parse_args(argv)
    if sys.prefix == sys.base_prefix:
        fail("run this with a virtual environment's python (e.g. .venv/bin/python); it installs into sys.prefix")
    if not (SOURCE / "pyproject.toml").is_file():
        fail(f"{SOURCE / 'pyproject.toml'} is missing")
    found = probe()
    if found is not None and found[1] == "real" and not args.force:
        say(f"a real tf2_ros is importable ({found[0]}): using it, nothing installed")
        return 0
    say("installing the embedded tf2_ros and tf2_py (compat/tf2_ros) into " + sys.prefix)
    # Built from a clean copy: setuptools' build/ folder would otherwise keep modules deleted since.
    with tempfile.TemporaryDirectory(prefix="xsarm_twist_tf2_ros_") as tmp:
        src = Path(tmp) / "tf2_ros"
        shutil.copytree(SOURCE, src, ignore=shutil.ignore_patterns("__pycache__", "build", "*.egg-info"))
        cmd = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
               "--force-reinstall", str(src)]
        out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        fail("pip install failed:\n  " + "\n  ".join((out.stdout + out.stderr).strip().splitlines()[-20:]))
    found = probe()
    if found is None:
        fail("the embedded tf2_ros was installed but does not import (run: "
             f"{sys.executable} -c 'import tf2_ros')")
    if found[1] != "embedded" and not args.force:
        fail(f"after installing, tf2_ros comes from {found[0]}, not from the embedded package")
    say(f"tf2_ros importable: {found[0]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
