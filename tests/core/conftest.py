"""Shared fixtures for the core tests: the PX100 model, a seeded generator, analytic trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest
from kin_helpers import SineTrajectory

from xsarm_twist.core.model import px100_model


@pytest.fixture(scope="session")
def model():
    return px100_model()


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def nominal_trajectory(model):
    """A "nominal" PX100 motion: 0.5–1 Hz per joint, 0.3–1 rad/s amplitude rate.

    Seed 11 draws a motion of RMS |ω_s| 0.93 rad/s and |v_s| 0.115 m/s, the size for which the
    absolute RMS targets of the estimator tests were set; the estimator tests also
    check per-sample errors against bounds derived from this trajectory's own derivatives.
    """
    r = np.random.default_rng(11)
    freq = r.uniform(0.5, 1.0, 4)
    rate = r.uniform(0.3, 1.0, 4)  # amplitude of q̇_i [rad/s]
    phase = r.uniform(0.0, 2 * math.pi, 4)
    q0 = np.array([0.0, -0.4, 0.5, 0.3])  # well inside the limits, far from the straight arm
    return SineTrajectory(model, q0, rate / (2 * math.pi * freq), freq, phase)
