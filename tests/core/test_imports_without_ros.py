"""The ROS-free layers (core, sim, analysis) import with rclpy and every ROS message package blocked."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import xsarm_twist

REPO = Path(xsarm_twist.__file__).resolve().parent.parent

# Run in a fresh interpreter: a meta-path finder refuses ROS packages before anything is imported.
PROBE = r"""
import importlib, json, pkgutil, sys

BLOCKED = {"rclpy", "rosidl_runtime_py", "rosidl_parser", "rcl_interfaces", "builtin_interfaces",
           "std_msgs", "geometry_msgs", "sensor_msgs", "tf2_msgs", "tf2_ros", "interbotix_xs_msgs",
           "ament_index_python"}

class BlockRos:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"{name} is blocked: this layer must not need ROS")
        return None

sys.meta_path.insert(0, BlockRos())
imported = []
for sub in ("core", "sim", "analysis"):
    try:
        pkg = importlib.import_module("xsarm_twist." + sub)
    except ModuleNotFoundError as err:
        if err.name == "xsarm_twist." + sub:
            continue  # that layer does not exist (yet)
        raise
    imported.append(pkg.__name__)
    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        importlib.import_module(info.name)
        imported.append(info.name)
from xsarm_twist.resources import data_path
from xsarm_twist.core.model import px100_model
px100_model()  # loads the shipped URDF without ament_index
leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
print(json.dumps({"imported": imported, "leaked": leaked}))
"""


def test_core_sim_analysis_import_without_ros():
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=REPO, env=env, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["leaked"] == []
    for name in ("core.lie", "core.urdf", "core.model", "core.kinematics", "core.estimators"):
        assert f"xsarm_twist.{name}" in result["imported"]
