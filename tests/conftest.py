"""Test-wide settings: DDS stays on loopback and every run uses a domain of its own."""

from __future__ import annotations

import os
import random

# Must be set before any rclpy import/init in this process or in the processes tests start.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 200)))


# The servo model's joint specs, read straight from the shipped URDF (the servo-bank and config tests).
import pytest  # noqa: E402

from tests.servo_specs import urdf_joint_specs  # noqa: E402


@pytest.fixture(scope="session")
def specs():
    """JointSpecs of the PX100's five servos from the URDF's <limit> tags."""
    return urdf_joint_specs()


@pytest.fixture(scope="session")
def limits(specs) -> dict[str, tuple[float, float]]:
    """Each servo joint's (lower, upper) limit [rad] from the URDF."""
    return {s.name: (s.lower, s.upper) for s in specs}
