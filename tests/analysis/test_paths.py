"""The circle, polygon and still-point fits of analysis/paths.py against points whose shape is known."""

from __future__ import annotations

import doctest
import math

import numpy as np
import pytest

from xsarm_twist.analysis import paths
from xsarm_twist.analysis.paths import fit_circle, fit_polygon, fit_still_point, path_corners
from xsarm_twist.core.task_paths import line_path, square_path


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


# ----------------------------------------------------------------------------- straight edges
def rotation_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def square_corners(side=0.06, angle=0.3, origin=(0.2, -0.01, 0.1)) -> np.ndarray:
    unit = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float) * side
    return np.asarray(origin) + unit @ rotation_z(angle).T


def trace(corners: np.ndarray, per_edge: int = 200, bow_m: float = 0.0, bowed_edge: int = 0):
    """Points along each edge (u in [0, 1)), edge ``bowed_edge`` pushed out by bow·sin(πu)."""
    k = len(corners)
    u = np.arange(per_edge) / per_edge
    parts = []
    for i in range(k):
        a, b = corners[i], corners[(i + 1) % k]
        pts = a + u[:, None] * (b - a)
        if i == bowed_edge and bow_m:
            d = (b - a)[:2] / np.linalg.norm((b - a)[:2])
            outward = np.array([d[1], -d[0], 0.0])  # right of a counter-clockwise edge: outside
            pts = pts + bow_m * np.sin(math.pi * u)[:, None] * outward
        parts.append(pts)
    return np.vstack(parts), u


def test_a_square_traced_exactly_gives_its_corners_and_sides():
    c = square_corners()
    p, _ = trace(c)
    f = fit_polygon(p, c, pitch=np.full(len(p), 0.1), corner_radius_m=0.0052)
    np.testing.assert_allclose(f.side_m, 0.06, atol=1e-12)
    np.testing.assert_allclose(f.corners_world, c, atol=1e-12)
    np.testing.assert_allclose(f.straightness_max_m, 0.0, atol=1e-12)
    np.testing.assert_allclose(f.ideal_max_m, 0.0, atol=1e-12)
    assert f.height_pp_m == pytest.approx(0.0, abs=1e-15) and f.pitch_pp_rad == pytest.approx(0.0, abs=1e-15)
    # each edge keeps its points at least 5.2 mm from both corners: 60 u in [5.2, 54.8], u = j/200
    assert f.n_edge.tolist() == [len(range(18, 182 + 1))] * 4


def test_a_bowed_edge_is_measured_against_its_own_line():
    """An edge bowed out by d·sin(πu): by symmetry its best line is parallel to it and shifted out
    by the mean offset m over the points used, so straightness = the offsets' spread about m, the
    distance from the ideal edge is d at mid-edge, and the two neighbouring sides grow by m."""
    d, side, radius = 0.5e-3, 0.06, 0.0051  # no sample lies on the boundary of the corner discs
    c = square_corners(side)
    p, u = trace(c, per_edge=300, bow_m=d)
    f = fit_polygon(p, c, corner_radius_m=radius)
    used = u[(u * side >= radius) & (u * side <= side - radius)]
    offsets = d * np.sin(math.pi * used)
    m = offsets.mean()
    assert f.straightness_rms_m[0] == pytest.approx(offsets.std(), rel=1e-9)
    assert f.straightness_max_m[0] == pytest.approx(np.max(np.abs(offsets - m)), rel=1e-9)
    assert f.ideal_max_m[0] == pytest.approx(d, rel=1e-12)  # u = 0.5 is a sample
    np.testing.assert_allclose(f.straightness_max_m[1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(f.side_m, [side, side + m, side, side + m], rtol=0, atol=1e-12)


def test_height_and_pitch_peak_to_peak_over_all_points():
    c = square_corners()
    p, _ = trace(c)
    z = 2e-4 * np.sin(np.linspace(0.0, 7.0, len(p)))
    p[:, 2] += z
    pitch = 0.003 * np.cos(np.linspace(0.0, 5.0, len(p)))
    f = fit_polygon(p, c, pitch)
    assert f.height_pp_m == pytest.approx(np.ptp(z), rel=1e-9)
    away = np.min(np.linalg.norm(p[:, None, :2] - c[None, :, :2], axis=2), axis=1) >= 0.005
    assert f.edge_height_pp_m == pytest.approx(np.ptp(z[away]), rel=1e-9)
    p[np.argmin(np.linalg.norm(p[:, :2] - c[1, :2], axis=1)), 2] += 0.01  # a bump at a corner ...
    bumped = fit_polygon(p, c, pitch)
    assert bumped.height_pp_m > 0.01 and bumped.edge_height_pp_m == f.edge_height_pp_m  # ... only overall
    assert f.pitch_pp_rad == pytest.approx(np.ptp(pitch), rel=1e-12)
    np.testing.assert_allclose(f.side_m, 0.06, atol=1e-12)  # height does not enter the x, y fit


def test_path_corners_follow_the_square_path():
    path = square_path(0.06, 0.02, first_edge_direction=(1, 0, 0), ramp_s=0.5)
    corners = path_corners(path, [0.2, 0.0, 0.1])
    np.testing.assert_allclose(corners, [[0.2, 0, 0.1], [0.26, 0, 0.1], [0.26, 0.06, 0.1], [0.2, 0.06, 0.1]],
                               atol=1e-15)
    with pytest.raises(ValueError, match="PathSequence"):
        path_corners(line_path([0.01, 0, 0], 0.01), [0, 0, 0])
    with pytest.raises(ValueError, match="start_world"):
        path_corners(path, [0, 0])


@pytest.mark.parametrize("kwargs, message", [
    ({"p_world": np.zeros((2, 3))}, "p_world"),
    ({"corners_world": np.zeros((2, 3))}, "corners_world"),
    ({"corners_world": np.full((4, 3), np.nan)}, "finite"),
    ({"corner_radius_m": -1.0}, "corner_radius_m"),
    ({"corner_radius_m": 0.04}, "longer than 2 corner radii"),
    ({"pitch": np.zeros(3)}, "pitch"),
])
def test_bad_polygon_inputs_are_clear_errors(kwargs, message):
    c = square_corners()
    args = {"p_world": trace(c)[0], "corners_world": c, **kwargs}
    with pytest.raises(ValueError, match=message):
        fit_polygon(**args)


def test_an_edge_without_points_is_a_clear_error():
    c = square_corners()
    p, _ = trace(c)
    with pytest.raises(ValueError, match="edge 2 has 0 point"):
        fit_polygon(p[:400], c)  # only the first two edges traced


# ----------------------------------------------------------------------------- a still point
def test_a_still_point_reports_its_largest_and_rms_offset():
    # the point wanders on a small horizontal circle of radius r through its start: |p − p0| =
    # 2 r sin(φ/2), whose mean square over a whole turn is 2 r²
    r = 2e-4
    phi = np.linspace(0.0, 2 * math.pi, 4001)[:-1]
    p = np.c_[0.2 + r * (np.cos(phi) - 1), r * np.sin(phi), np.full_like(phi, 0.1)]
    pitch = 0.5 * np.sin(phi) ** 3
    f = fit_still_point(p, pitch)
    assert f.max_offset_m == pytest.approx(2 * r, rel=1e-6)
    assert f.rms_offset_m == pytest.approx(math.sqrt(2) * r, rel=1e-9)
    assert f.height_pp_m == 0.0
    assert (f.pitch_min_rad, f.pitch_max_rad) == pytest.approx((-0.5, 0.5), abs=1e-6)
    np.testing.assert_array_equal(f.start_world, p[0])
    assert math.isnan(fit_still_point(p).pitch_min_rad)
    with pytest.raises(ValueError, match="p_world"):
        fit_still_point(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="pitch"):
        fit_still_point(p, pitch[:-1])
