"""package.xml against the imports: every imported distribution has its rosdep key, every key is imported.

The imports are read with ``ast`` (nothing is imported) from the package (``xsarm_twist/``, the
launch file) for ``exec_depend``, and from ``tests/`` and ``bench/`` for ``test_depend``; optional
imports (inside ``try/except ImportError``) count, since the code uses them where they exist.
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STDLIB = set(sys.stdlib_module_names) | {"__future__"}
OWN = {"xsarm_twist", "tests", "bench", "tools"}

#: Import name → rosdep key, where they differ. ROS packages are their own keys.
ROSDEP_KEYS = {
    "numpy": "python3-numpy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "sympy": "python3-sympy",
    "mpmath": "python3-sympy",  # sympy's own dependency
    "jinja2": "python3-jinja2",
    "markupsafe": "python3-jinja2",  # jinja2's dependency; rosdep has no key of its own
    "PIL": "python3-pil",
    "mcap_ros2": "mcap-ros2-support",
    "mcap": "mcap-ros2-support",  # mcap-ros2-support requires mcap, which requires zstandard and lz4
    "zstandard": "mcap-ros2-support",
    "lz4": "mcap-ros2-support",
    "rosbags": "python3-rosbags-pip",
    "pytest": "python3-pytest",
    "scipy": "python3-scipy",
    "websocket": "python3-websocket",
    "pinocchio": "pinocchio",
}
#: Imports with no rosdep key at all: installed from requirements/*.txt only (checked to be there).
NO_KEY = {"modern_robotics": "modern-robotics", "pytest_timeout": "pytest-timeout"}
#: Keys the code needs without importing them, and the file that shows the need.
NOT_IMPORTED = {
    # JointTrajectoryCommand carries a trajectory_msgs/JointTrajectory: its .msg is read for the schema
    "trajectory_msgs": ("interfaces/interbotix_xs_msgs/msg/JointTrajectoryCommand.msg", "trajectory_msgs/JointTrajectory"),
}


def imports(paths) -> dict[str, set[str]]:
    """Top-level import name → the files importing it (standard library and our own left out)."""
    found: dict[str, set[str]] = {}
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                names = [node.module]
            else:
                continue
            siblings = {p.stem for p in path.parent.glob("*.py")}  # bench's scripts import each other
            for name in names:
                top = name.split(".")[0]
                if top not in STDLIB and top not in OWN and top not in siblings:
                    found.setdefault(top, set()).add(str(path.relative_to(ROOT)))
    return found


def key_of(name: str) -> str:
    return ROSDEP_KEYS.get(name, name)


def package_xml() -> dict[str, set[str]]:
    root = ET.parse(ROOT / "package.xml").getroot()
    out: dict[str, set[str]] = {}
    for el in root:
        if el.tag.endswith("depend"):
            out.setdefault(el.tag, set()).add(el.text.strip())
    return out


def _py(*folders: str) -> list[Path]:
    return [p for f in folders for p in sorted((ROOT / f).rglob("*.py"))]


def test_exec_depends_are_exactly_the_packages_imports():
    used = imports(_py("xsarm_twist", "launch"))
    deps = package_xml()
    declared = deps.get("exec_depend", set()) | deps.get("depend", set())
    needed = {key_of(n) for n in used}
    missing = {n: sorted(files)[:3] for n, files in used.items() if key_of(n) not in declared}
    assert not missing, f"imported but not in package.xml (rosdep key: import → files): " \
                        f"{ {key_of(n): (n, f) for n, f in missing.items()} }"
    unused = declared - needed - set(NOT_IMPORTED)
    assert not unused, f"in package.xml but imported nowhere in the package: {sorted(unused)}"
    for key, (path, text) in NOT_IMPORTED.items():
        assert key in declared and text in (ROOT / path).read_text(encoding="utf-8"), key


def test_test_depends_cover_what_only_the_tests_import():
    package = {key_of(n) for n in imports(_py("xsarm_twist", "launch"))}
    used = imports(_py("tests", "bench"))
    deps = package_xml()
    declared = deps.get("exec_depend", set()) | deps.get("depend", set()) | deps.get("test_depend", set())
    requirements = " ".join((ROOT / "requirements" / f).read_text() for f in ("test.txt", "runtime.txt"))
    for name, files in sorted(used.items()):
        if name in NO_KEY:  # no rosdep key exists: the pip requirement must be there instead
            assert f"{NO_KEY[name]}==" in requirements, (name, sorted(files)[:2])
            continue
        assert key_of(name) in declared, f"tests import {name} ({sorted(files)[:2]}): add <test_depend>{key_of(name)}"
    tests_only = deps.get("test_depend", set())
    unused = tests_only - {key_of(n) for n in used} - package
    assert not unused, f"test_depend imported by no test: {sorted(unused)}"
