"""Each plot is a PNG of the stated size; the animation is a small GIF of the arm."""

from __future__ import annotations

import numpy as np
import pytest

from tests.analysis.helpers import png_size
from xsarm_twist.analysis import plots
from xsarm_twist.analysis.animation import animate_series, gif_frame_count, link_origins
from xsarm_twist.analysis.metrics import TwistSeries
from xsarm_twist.analysis.sweep import default_motion, run_sweep
from xsarm_twist.core.kinematics import fk_space, jacobian_space, straight_arm_distance
from xsarm_twist.core.model import px100_model
from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path

ORIGIN = 5_000_000_000


def make_series(n: int = 120, duration: float = 4.0, error: float = 1e-4) -> TwistSeries:
    """Comparisons of a smooth motion: J_s q̇ exact, 'measured' = that plus a small known error."""
    model, motion = px100_model(), default_motion()
    t = np.linspace(0.0, duration, n)
    q, qdot = motion.q(t), motion.qdot(t)
    J = jacobian_space(model, q)
    V = np.einsum("njk,nk->nj", J, qdot)
    rng = np.random.default_rng(0)
    e = error * rng.standard_normal(V.shape)
    e[: n // 10] = 0.0  # exact zeros must not break the log axis
    p = fk_space(model, q)[:, :3, 3]
    return TwistSeries(
        stamps_ns=(ORIGIN + t * 1e9).astype(np.int64), V_measured=V + e, V_jacobian=V, error=e, q=q, qdot=qdot,
        contributions=np.einsum("njk,nk->nkj", J, qdot), p_dot=V[:, 3:] + np.cross(V[:, :3], p),
        straight_arm_distance=np.asarray(straight_arm_distance(q, model)), estimator="log_midpoint",
        qdot_source="positions")


PHASES = [(ORIGIN + 500_000_000, "rise"), (ORIGIN + 1_000_000_000, "hold"), (ORIGIN + 1_200_000_000, "x"),
          (ORIGIN + 1_300_000_000, "long_name_here"), (ORIGIN + 3_800_000_000, "done")]


@pytest.fixture(scope="module")
def series():
    return make_series()


def _check_png(path):
    assert path.is_file()
    assert png_size(path.read_bytes()) == (plots.WIDTH_PX, plots.HEIGHT_PX) == (1200, 800)


def test_contributions_of_the_synthetic_series_add_up(series):
    np.testing.assert_allclose(series.contributions.sum(axis=1), series.V_jacobian, atol=1e-14)


def test_time_series_plots(series, tmp_path):
    model = px100_model()
    _check_png(plots.plot_twist_components(series, tmp_path / "a" / "twist.png", PHASES, ORIGIN))
    _check_png(plots.plot_errors({"ours": series, "other": make_series(60, error=1e-2)}, tmp_path / "err.png",
                                 PHASES, ORIGIN))
    _check_png(plots.plot_contributions(series, model, tmp_path / "contrib.png", PHASES, ORIGIN))
    _check_png(plots.plot_manipulability(series, model, tmp_path / "manip.png", PHASES, ORIGIN,
                                         {"slows down": 0.15}))
    # without phases, and with an empty series, they still draw
    _check_png(plots.plot_twist_components(series, tmp_path / "nophase.png"))
    _check_png(plots.plot_errors({"empty": TwistSeries.empty()}, tmp_path / "empty.png"))


def test_sweep_and_map_plots(tmp_path):
    d = run_sweep((20, 40), ("log_midpoint", "classroom"), duration_s=1.0).as_dict()
    _check_png(plots.plot_sweep(d, tmp_path / "sweep.png"))
    sh, el = np.linspace(-1, 1, 5), np.linspace(-2, 1.5, 7)
    y = np.outer(np.abs(el + 1.2), np.ones_like(sh))
    _check_png(plots.plot_singularity_map(sh, el, y, tmp_path / "map.png", [-1.2341], 0.0,
                                          [{"name": "p", "shoulder": sh, "elbow": el[:5], "closest": (0.0, -1.0)}]))


def test_link_origins_end_at_the_fk_position():
    model = px100_model()
    urdf = Urdf.from_file(data_path("urdf", "px100.urdf"))
    q = default_motion().q(np.linspace(0, 2, 7))
    pts = link_origins(urdf, model, q)
    np.testing.assert_allclose(pts[:, -1], fk_space(model, q)[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(pts[:, 0], 0.0)


def test_animation_is_a_small_gif(series, tmp_path):
    from PIL import Image

    path = animate_series(series, tmp_path / "arm.gif", phases=PHASES, origin_ns=ORIGIN, max_frames=6)
    assert path.read_bytes()[:6] == b"GIF89a"
    assert gif_frame_count(path) == 6
    assert path.stat().st_size < 2_000_000
    with Image.open(path) as im:
        assert im.size == (800, 640)  # legible at its size: 11-13 pt text at 100 dpi
        assert 600 <= im.info["duration"] <= 1000  # real time: 4 s over 5 frame intervals
        # the first frame (all a still view shows) has its arrows: pixels of ω_s's red and ṗ's blue
        rgb = np.asarray(im.convert("RGB"), dtype=int)
    for colour in ((0xD6, 0x27, 0x28), (0x1F, 0x77, 0xB4)):
        near = np.abs(rgb - np.array(colour)).sum(axis=2) < 60
        assert near.sum() > 100, colour
    with pytest.raises(ValueError, match="empty"):
        animate_series(TwistSeries.empty(), tmp_path / "x.gif")


HOSTILE = [r"$\frac{$", "$x$", "$", r"a\$b", "<script>alert(1)</script>", "_hidden", "x" * 300]


def test_names_are_plain_text_not_mathtext():
    from matplotlib import cbook

    for name in HOSTILE:
        assert not cbook.is_math_text(plots.plain_text(name)), name


def test_every_plot_draws_hostile_names(series, tmp_path):
    # a phase, a series, a dance path and an estimator named like mathtext or HTML: each used to
    # make matplotlib's mathtext parser raise while saving the PNG
    model = px100_model()
    phases = [(ORIGIN + 400_000_000 * (k + 1), name) for k, name in enumerate(HOSTILE)]
    _check_png(plots.plot_twist_components(series, tmp_path / "twist.png", phases, ORIGIN, measured_label=HOSTILE[0]))
    _check_png(plots.plot_errors({name: series for name in HOSTILE[:3]}, tmp_path / "err.png", phases, ORIGIN))
    _check_png(plots.plot_contributions(series, model, tmp_path / "contrib.png", phases, ORIGIN))
    _check_png(plots.plot_manipulability(series, model, tmp_path / "manip.png", phases, ORIGIN, {HOSTILE[0]: 0.15}))
    sh, el = np.linspace(-1, 1, 5), np.linspace(-2, 1.5, 7)
    y = np.outer(np.abs(el + 1.2), np.ones_like(sh))
    paths = [{"name": name, "shoulder": sh, "elbow": el[:5], "closest": None} for name in HOSTILE[:4]]
    _check_png(plots.plot_singularity_map(sh, el, y, tmp_path / "map.png", [-1.2341], 0.0, paths))
    table = [{"estimator": HOSTILE[0], "dt": dt, "rms_error_angular": 1e-3 * dt, "rms_error_linear": 1e-4 * dt}
             for dt in (0.01, 0.02)]
    _check_png(plots.plot_sweep({"table": table, "slopes_angular": {HOSTILE[0]: 1.0}}, tmp_path / "sweep.png"))


def test_animation_draws_hostile_phase_names(series, tmp_path):
    phases = [(ORIGIN, HOSTILE[0]), (ORIGIN + 2_000_000_000, HOSTILE[1])]  # in the title of every frame
    path = animate_series(series, tmp_path / "arm.gif", phases=phases, origin_ns=ORIGIN, max_frames=4)
    assert path.read_bytes()[:6] == b"GIF89a" and gif_frame_count(path) == 4
