#!/usr/bin/env python3
"""Generate the message packages that PyPI lacks into the running virtual environment.

Run with the venv's interpreter: ``.venv/bin/python tools/build_interfaces.py``.

For each package under ``interfaces/`` (``tf2_msgs``, ``interbotix_xs_msgs``) whose Python module
cannot be imported, configure, build and install it with CMake into ``sys.prefix`` using the
rosidl generators installed from the ``ros-*`` wheels. A package that already imports (for example
from a sourced ROS 2 installation) is left alone, so re-running takes well under a second.

Two repairs the PyPI wheels need (see ``docs/environment.md``):
- their CMake export files name the wheel build machine's Python include and numpy include
  directories; they are rewritten to this interpreter's;
- ``CMAKE_PREFIX_PATH`` / ``AMENT_PREFIX_PATH`` must name the venv prefix.
"""

from __future__ import annotations

import argparse
import importlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
INTERFACES = ROOT / "interfaces"
#: Build order matters only if one package depends on another; these two are independent.
PACKAGES = ("tf2_msgs", "interbotix_xs_msgs")
#: The module each package must provide, checked after installing.
PROBES = {
    "tf2_msgs": ("tf2_msgs.msg", "TFMessage"),
    "interbotix_xs_msgs": ("interbotix_xs_msgs.msg", "JointGroupCommand"),
}
#: Paths baked into the ros-* wheels' CMake files by the machine that built them.
WHEEL_BUILD_PREFIX = "/opt/python/cp311-cp311"


def say(msg: str) -> None:
    print(f"[interfaces] {msg}", flush=True)


def fail(msg: str) -> "NoReturn":  # noqa: F821 - string annotation, typing not needed at run time
    print(f"[interfaces] error: {msg}", file=sys.stderr, flush=True)
    raise SystemExit(1)


def importable(pkg: str) -> bool:
    module, attr = PROBES[pkg]
    try:
        return hasattr(importlib.import_module(module), attr)
    except Exception:  # an ImportError, or a half-installed package failing to load its .so
        return False


def require_tools() -> dict[str, str]:
    tools = {}
    hints = {
        "cmake": "apt-get install -y cmake",
        "make": "apt-get install -y make",
        "cc": "apt-get install -y gcc",
        "c++": "apt-get install -y g++",
    }
    for tool, hint in hints.items():
        path = shutil.which(tool)
        if path is None:
            fail(f"'{tool}' is needed to generate the message packages but was not found; install it with: {hint}")
        tools[tool] = path
    return tools


def repair_wheel_cmake_paths(prefix: Path) -> int:
    """Point the wheels' hard-coded include directories at this interpreter's. Returns files changed."""
    import numpy

    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    replacements = (
        (f"{WHEEL_BUILD_PREFIX}/include/python3.11", py_include),
        (f"{WHEEL_BUILD_PREFIX}/lib/python3.11/site-packages/numpy/_core/include", np_include),
    )
    changed = 0
    share = prefix / "share"
    if not share.is_dir():
        return 0
    for path in share.rglob("*.cmake"):
        try:
            text = path.read_text()
        except (UnicodeDecodeError, OSError):
            continue
        if WHEEL_BUILD_PREFIX not in text:
            continue
        new = text
        for old, repl in replacements:
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new)
            changed += 1
    return changed


def build(pkg: str, prefix: Path, jobs: int, keep: bool) -> None:
    src = INTERFACES / pkg
    env = dict(os.environ)
    for var in ("CMAKE_PREFIX_PATH", "AMENT_PREFIX_PATH"):
        parts = [str(prefix)] + [p for p in env.get(var, "").split(os.pathsep) if p]
        env[var] = os.pathsep.join(dict.fromkeys(parts))
    env["PATH"] = os.pathsep.join([str(prefix / "bin"), env.get("PATH", "")])
    build_dir = Path(tempfile.mkdtemp(prefix=f"xsarm_twist_{pkg}_"))
    log = build_dir / "build.log"
    steps = [
        [
            "cmake", "-S", str(src), "-B", str(build_dir / "b"),
            f"-DCMAKE_INSTALL_PREFIX={prefix}",
            f"-DPython3_EXECUTABLE={sys.executable}",
            "-DPYTHON_EXECUTABLE=" + sys.executable,
            "-DBUILD_TESTING=OFF",
            "-DCMAKE_BUILD_TYPE=Release",
        ],
        ["cmake", "--build", str(build_dir / "b"), "--parallel", str(jobs)],
        ["cmake", "--install", str(build_dir / "b")],
    ]
    with log.open("w") as out:
        for i, cmd in enumerate(steps, 1):
            say(f"{pkg}: step {i}/{len(steps)}: {' '.join(cmd[:2])} ...")
            proc = subprocess.run(cmd, env=env, stdout=out, stderr=subprocess.STDOUT)
            if proc.returncode != 0:
                out.flush()
                tail = log.read_text().splitlines()[-25:]
                fail(f"{pkg}: '{' '.join(cmd[:3])}' failed (exit {proc.returncode}); log {log}:\n  "
                     + "\n  ".join(tail))
    if not keep:
        shutil.rmtree(build_dir, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--force", action="store_true", help="rebuild even if the package imports")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--keep-build", action="store_true", help="keep the build folder for debugging")
    args = ap.parse_args(argv)

    if sys.prefix == sys.base_prefix:
        fail("run this with a virtual environment's python (e.g. .venv/bin/python); "
             "it installs into sys.prefix")
    prefix = Path(sys.prefix)
    todo = [p for p in PACKAGES if args.force or not importable(p)]
    if not todo:
        say("tf2_msgs and interbotix_xs_msgs already importable: nothing to build")
        return 0
    require_tools()
    changed = repair_wheel_cmake_paths(prefix)
    if changed:
        say(f"rewrote wheel build paths in {changed} CMake files under {prefix / 'share'}")
    for pkg in todo:
        build(pkg, prefix, args.jobs, args.keep_build)
    importlib.invalidate_caches()
    # A fresh interpreter is the honest check: the bootstrapper sets LD_LIBRARY_PATH at start-up.
    for pkg in todo:
        module, attr = PROBES[pkg]
        probe = subprocess.run([sys.executable, "-c", f"from {module} import {attr}"],
                               capture_output=True, text=True)
        if probe.returncode != 0:
            fail(f"{pkg} was installed but does not import: {probe.stderr.strip().splitlines()[-1:]}")
        say(f"{pkg}: built and importable")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
