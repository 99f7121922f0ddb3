"""Shared fixtures for the servo-model tests: joint specs read straight from the shipped URDF."""

from __future__ import annotations

import pytest

from tests.servo_specs import urdf_joint_specs
from xsarm_twist.core.servo.bank import JointSpec


@pytest.fixture(scope="session")
def specs() -> list[JointSpec]:
    return urdf_joint_specs()


@pytest.fixture(scope="session")
def limits(specs) -> dict[str, tuple[float, float]]:
    return {s.name: (s.lower, s.upper) for s in specs}
