"""Reference task paths: the displacement is the integral of the velocity (scipy.integrate.quad as
the oracle), the circle is a circle at constant height and pitch, the square closes with straight
edges at constant speed, and bad arguments raise clear errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from xsarm_twist.core.task_paths import (
    PathSequence,
    SmoothRamp,
    circle_path,
    line_path,
    square_path,
)

PATHS = {
    "circle": lambda: circle_path(0.04, period_s=10.0, turns=1.25, ramp_s=2.0),
    "circle_cw": lambda: circle_path(0.03, period_s=5.0, turns=1.0, center_direction=(1, 1, 0.3),
                                     counterclockwise=False),
    "line": lambda: line_path([0.01, -0.04, 0.02], 0.02, delta_pitch=0.3, ramp_s=0.4),
    "square": lambda: square_path(0.05, 0.025, ramp_s=0.5),
    "square_sharp": lambda: square_path(0.04, 0.02, first_edge_direction=(1, 0, 0), counterclockwise=False),
}


@pytest.mark.parametrize("name", sorted(PATHS))
def test_displacement_is_the_integral_of_the_velocity(name):
    path = PATHS[name]()
    breaks = [0.0, path.duration]
    if isinstance(path, PathSequence):
        breaks = sorted(set(path.starts.tolist() + [path.duration]))
    for t in np.linspace(0.0, path.duration, 23):
        for i in range(4):
            pieces = [(a, min(b, t)) for a, b in zip(breaks[:-1], breaks[1:]) if a < t]
            integral = sum(quad(lambda s, i=i: path.velocity(s)[i], a, b, epsabs=1e-14, epsrel=1e-12, limit=200)[0]
                           for a, b in pieces)
            assert path.displacement(t)[i] == pytest.approx(integral, abs=1e-11)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_still_outside_the_interval(name):
    path = PATHS[name]()
    np.testing.assert_array_equal(path.velocity(-0.1), np.zeros(4))
    np.testing.assert_array_equal(path.velocity(path.duration + 0.1), np.zeros(4))
    np.testing.assert_array_equal(path.displacement(-1.0), np.zeros(4))
    np.testing.assert_array_equal(path.displacement(path.duration + 5.0), path.displacement(path.duration))


def test_circle_geometry():
    c = circle_path(0.04, period_s=10.0, turns=1.0, ramp_s=2.0)
    ts = np.linspace(0.0, c.duration, 501)
    d = np.array([c.displacement(t) for t in ts])
    np.testing.assert_allclose(np.linalg.norm(d[:, :3] - c.center_offset, axis=1), 0.04, atol=1e-15)
    assert np.all(d[:, 2] == 0.0) and np.all(d[:, 3] == 0.0)  # constant height and pitch
    np.testing.assert_allclose(d[-1], 0.0, atol=1e-15)  # one full turn: back at the start
    np.testing.assert_allclose(c.center_offset, [-0.04, 0.0, 0.0], atol=1e-17)
    # cruise: speed 2πr/T, and a smooth start (zero velocity at both ends)
    assert np.linalg.norm(c.velocity(6.0)) == pytest.approx(2 * math.pi * 0.04 / 10.0, rel=1e-12)
    assert np.linalg.norm(c.velocity(0.0)) == 0.0 and np.linalg.norm(c.velocity(c.duration)) < 1e-15
    # counter-clockwise seen from above: (p − c) × ṗ points up
    r = d[100, :3] - c.center_offset
    assert np.cross(r, c.velocity(ts[100])[:3])[2] > 0
    assert c.duration == pytest.approx(12.0)


def test_square_closes_with_straight_edges_at_constant_speed():
    sq = square_path(0.05, 0.025)  # no ramp: constant speed, 90° turns
    assert sq.duration == pytest.approx(8.0)
    corners = np.array([sq.displacement(t) for t in (0.0, 2.0, 4.0, 6.0, 8.0)])
    np.testing.assert_allclose(corners[:, :3], [[0, 0, 0], [0, 0.05, 0], [-0.05, 0.05, 0], [-0.05, 0, 0], [0, 0, 0]],
                               atol=1e-15)
    for t in np.linspace(0.01, 7.99, 200):
        if min(abs(t - c) for c in (2.0, 4.0, 6.0)) > 1e-6:
            assert np.linalg.norm(sq.velocity(t)) == pytest.approx(0.025, rel=1e-12)
    # a point on an edge lies on the segment between its corners
    p = sq.displacement(3.0)[:3]
    np.testing.assert_allclose(p, [-0.025, 0.05, 0.0], atol=1e-15)


def test_smooth_ramp_is_continuous_and_reaches_the_distance():
    r = SmoothRamp(1.0, 0.5, 0.6)
    assert r.duration == pytest.approx(2.6)
    ts = np.linspace(0.0, r.duration, 2001)
    s, v = np.array([r.progress(t) for t in ts]).T
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0, abs=1e-15) and v[0] == 0.0 and abs(v[-1]) < 1e-15
    assert np.all(np.diff(s) >= 0.0) and v.max() == pytest.approx(0.5)
    dt = ts[1] - ts[0]
    assert np.abs(np.diff(v)).max() <= 1.5 * 0.5 / 0.6 * dt * 1.0001  # max accel of smoothstep: 1.5 rate/ramp


def test_bad_arguments():
    with pytest.raises(ValueError, match="radius_m must be finite and > 0"):
        circle_path(0.0, 10.0)
    with pytest.raises(ValueError, match="period_s must be finite and > 0"):
        circle_path(0.04, -1.0)
    with pytest.raises(ValueError, match="center_direction must have a horizontal"):
        circle_path(0.04, 10.0, center_direction=(0, 0, 1))
    with pytest.raises(ValueError, match=r"center_direction must have shape \(3,\)"):
        circle_path(0.04, 10.0, center_direction=(1, 0))
    with pytest.raises(ValueError, match="ramp_s = 20 s is longer than distance/rate"):
        circle_path(0.04, 10.0, turns=1.0, ramp_s=20.0)
    with pytest.raises(ValueError, match="delta_p_world must not be zero"):
        line_path([0, 0, 0], 0.02)
    with pytest.raises(ValueError, match="speed_m_s must be finite and > 0"):
        line_path([0, 0.01, 0], math.inf)
    with pytest.raises(ValueError, match="side_m must be finite and > 0"):
        square_path(-0.05, 0.02)
    with pytest.raises(ValueError, match="t must be finite"):
        circle_path(0.04, 10.0).velocity(math.nan)
    with pytest.raises(ValueError, match="paths must be a non-empty sequence of TaskPath"):
        PathSequence([])
