"""Joint specs for the servo-model tests, read straight from the shipped URDF (not through the code under test)."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from xsarm_twist.core.servo.bank import JointSpec

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "urdf" / "px100.urdf"
CONFIG = ROOT / "config"
SERVO_JOINTS = ("waist", "shoulder", "elbow", "wrist_angle", "gripper")
SLEEP = (0.0, -1.88, 1.5, 0.8, 0.0)  # px100.yaml sleep_positions


def urdf_joint_specs() -> list[JointSpec]:
    """Build JointSpecs from the URDF's <limit> tags (independent of the code under test)."""
    joints = {j.get("name"): j for j in ET.parse(URDF).getroot().iter("joint")}
    specs = []
    for name in SERVO_JOINTS:
        j = joints[name]
        lim = j.find("limit")
        if j.get("type") == "continuous":
            specs.append(JointSpec(name, -math.inf, math.inf, float(lim.get("velocity")), has_stops=False))
        else:
            specs.append(JointSpec(name, float(lim.get("lower")), float(lim.get("upper")), float(lim.get("velocity"))))
    return specs
