"""The circle fit of analysis/paths.py against points whose circle is known."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest

from xsarm_twist.analysis import paths
from xsarm_twist.analysis.paths import fit_circle


def test_points_on_a_circle_fit_exactly():
    rng = np.random.default_rng(20261216)
    a = np.sort(rng.uniform(0.0, 1.5 * math.pi, 50))
    p = np.c_[0.21 + 0.037 * np.cos(a), -0.03 + 0.037 * np.sin(a), 0.1 + 1e-4 * np.sin(3 * a)]
    f = fit_circle(p, 0.2 + 0.002 * np.cos(a))
    assert f.radius_m == pytest.approx(0.037, abs=1e-12)
    assert f.center_world[:2] == pytest.approx([0.21, -0.03], abs=1e-12)
    assert f.rms_radial_m == pytest.approx(0.0, abs=1e-12)
    assert f.height_pp_m == pytest.approx(np.ptp(p[:, 2]))
    assert f.pitch_pp_rad == pytest.approx(np.ptp(0.002 * np.cos(a)))
    assert f.turn_rad == pytest.approx(a[-1] - a[0])
    assert math.isnan(fit_circle(p).pitch_pp_rad)


def test_a_radial_ripple_gives_its_rms_and_peak():
    # r(φ) = R + d cos(5φ) over whole turns: the best circle is R at the centre; RMS = d/√2
    a = np.linspace(0.0, 2 * math.pi, 2001)[:-1]
    r = 0.04 + 2e-4 * np.cos(5 * a)
    f = fit_circle(np.c_[r * np.cos(a), r * np.sin(a), np.zeros_like(a)])
    assert f.radius_m == pytest.approx(0.04, abs=1e-6)  # Kåsa's bias ~ d²/R = 1 µm
    assert f.rms_radial_m == pytest.approx(2e-4 / math.sqrt(2), rel=1e-2)
    assert f.max_radial_m == pytest.approx(2e-4, rel=1e-2)


@pytest.mark.parametrize("points, message", [
    (np.zeros((2, 3)), "shape"),
    (np.zeros((5, 2)), "shape"),
    (np.c_[np.arange(5.0), np.arange(5.0), np.zeros(5)], "collinear"),
    (np.full((4, 3), np.nan), "finite"),
])
def test_bad_points_are_clear_errors(points, message):
    with pytest.raises(ValueError, match=message):
        fit_circle(points)


def test_bad_pitch_is_a_clear_error():
    a = np.linspace(0, 3, 5)
    with pytest.raises(ValueError, match="pitch"):
        fit_circle(np.c_[np.cos(a), np.sin(a), np.zeros(5)], np.zeros(4))


def test_docstring_examples():
    assert doctest.testmod(paths).failed == 0
