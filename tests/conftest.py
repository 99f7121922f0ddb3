"""Test-wide settings: DDS stays on loopback and every run uses a domain of its own."""

from __future__ import annotations

import os
import random

# Must be set before any rclpy import/init in this process or in the processes tests start.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 200)))
