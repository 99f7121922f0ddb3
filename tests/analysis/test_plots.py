"""Each plot is a PNG of the stated size; the animation is a small GIF of the arm."""

from __future__ import annotations

import re
from pathlib import Path
from types import SimpleNamespace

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


# ------------------------------------------------------------------------------ the figures' layout
# A label written with an ASCII subscript outside mathtext: a single letter (accents and digits allowed)
# followed by "_" and more ("J_s", "ω_x", "q3_singular"); names such as wrist_angle or log_midpoint start
# with a word, not a letter, and are not matched.
ASCII_SUBSCRIPT = re.compile(r"(?<![^\W_])[^\W\d_][\u0300-\u036f]*\d*_\w")
COMBINING = re.compile(r"[\u0300-\u036f]")  # an accent matplotlib would draw beside its letter


def _outside_mathtext(text: str) -> str:
    """The parts of a label matplotlib draws as text (not between unescaped $…$)."""
    parts = re.split(r"(?<!\\)\$", text)
    return "".join(parts[::2]) if len(parts) % 2 else text


def _segment(name: str = "circle", n: int = 300, height_pp_m: float = 0.745e-3):
    """A twist segment as the plots read it: a 40 mm circle whose recorded height varies by ``height_pp_m``."""
    a = np.linspace(0.0, 2.0 * np.pi, n)
    ticks = ORIGIN + (np.arange(n) * 20_000_000).astype(np.int64)
    desired = np.c_[0.2 + 0.04 * np.cos(a), 0.04 + 0.04 * np.sin(a), np.full(n, 0.1), np.zeros(n)]
    got = desired[:, :3] + np.c_[np.zeros((n, 2)), 0.5 * height_pp_m * np.sin(3 * a)]
    rng = np.random.default_rng(1)
    e_th = 2e-3 * rng.standard_normal(n)
    path = SimpleNamespace(p_world=got, stamps_ns=ticks, pitch=np.zeros(n))
    cmd = np.c_[-0.025 * np.sin(a), 0.025 * np.cos(a), np.zeros(n), np.zeros(n)]
    return SimpleNamespace(name=name, desired=desired, path=path, tick_stamps_ns=ticks,
                           path_error_world=desired[:, :3] - got, pitch_error=e_th, commanded=cmd, measured=cmd * 1.01)


@pytest.fixture(scope="module")
def drawn(series, tmp_path_factory):
    """Every figure of a report with its phases, as matplotlib laid it out: name → Figure."""
    out = tmp_path_factory.mktemp("layout")
    figs = {}
    real_save = plots._save

    def keep(fig, path):
        figs[Path(path).stem] = fig
        return real_save(fig, path)

    model = px100_model()
    phases = [(ORIGIN, "before"), (ORIGIN + 30_000_000, "stretch"), (ORIGIN + 1_000_000_000, "freeze"),
              (ORIGIN + 3_000_000_000, "dance"), (ORIGIN + 3_900_000_000, "after")]
    d = run_sweep((20, 40, 80), ("log_midpoint", "classroom"), duration_s=1.0).as_dict()
    plots._save = keep
    try:
        plots.plot_twist_components(series, out / "twist.png", phases, ORIGIN)
        plots.plot_errors({"log_midpoint": series, "classroom_timer": make_series(60, error=1e-2)},
                          out / "error.png", phases, ORIGIN)
        plots.plot_contributions(series, model, out / "contributions.png", phases, ORIGIN)
        plots.plot_manipulability(series, model, out / "manipulability.png", phases, ORIGIN,
                                  {"monitor warns": 0.15, "filter slows": 0.05, "filter stops": 0.03})
        plots.plot_sweep(d, out / "sweep.png")
        plots.plot_twist_paths([_segment()], out / "twist_path.png", ORIGIN)
        plots.plot_twist_velocity([_segment()], out / "twist_velocity.png", ORIGIN)
    finally:
        plots._save = real_save
    return figs


def _texts(fig):
    """The texts matplotlib draws when the figure is drawn (a tick label beyond the axis limits is not)."""
    from unittest import mock

    from matplotlib.text import Text

    seen, draw = [], Text.draw

    def record(self, renderer):
        if self.get_visible() and self.get_text().strip():
            seen.append(self)
        return draw(self, renderer)

    with mock.patch.object(Text, "draw", record):
        fig.draw(fig.canvas.get_renderer())
    return list({id(t): t for t in seen}.values())


def test_no_label_has_an_ascii_subscript_or_a_loose_accent(drawn):
    for name, fig in drawn.items():
        for t in _texts(fig):
            text = _outside_mathtext(t.get_text())
            assert not ASCII_SUBSCRIPT.search(text), (name, t.get_text())
            assert not COMBINING.search(text), (name, t.get_text())


def _overlap(a, b, tol: float = 1.0) -> bool:
    return a.x0 < b.x1 - tol and b.x0 < a.x1 - tol and a.y0 < b.y1 - tol and b.y0 < a.y1 - tol


def _line_points(ax, line) -> np.ndarray:
    """A line's drawn points in display pixels, its segments filled in every 2 px, only inside its axes."""
    xy = np.asarray(line.get_xydata(), dtype=float)
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if not xy.size:
        return np.zeros((0, 2))
    px = line.get_transform().transform(xy)
    if line.get_linestyle() not in ("None", "", " ") and len(px) > 1:
        steps = np.maximum(1, np.ceil(np.linalg.norm(np.diff(px, axis=0), axis=1) / 2.0)).astype(int)
        px = np.vstack([np.linspace(a, b, k, endpoint=False) for a, b, k in zip(px[:-1], px[1:], steps)] + [px[-1:]])
    box = ax.get_window_extent()
    inside = (px[:, 0] >= box.x0) & (px[:, 0] <= box.x1) & (px[:, 1] >= box.y0) & (px[:, 1] <= box.y1)
    return px[inside]


def test_no_legend_covers_data_or_a_label(drawn):
    for name, fig in drawn.items():
        renderer = fig.canvas.get_renderer()
        fig.draw(renderer)  # the layout as saved
        legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
        assert legends, name
        for leg in legends:
            box = leg.get_window_extent(renderer)
            own = {id(t) for t in leg.get_texts()} | {id(leg.get_title())}
            for t in _texts(fig):
                if id(t) not in own:
                    assert not _overlap(box, t.get_window_extent(renderer)), (name, t.get_text())
            for ax in fig.axes:
                for line in ax.lines:
                    px = _line_points(ax, line)
                    hit = ((px[:, 0] > box.x0) & (px[:, 0] < box.x1) & (px[:, 1] > box.y0) & (px[:, 1] < box.y1))
                    assert not hit.any(), (name, line.get_label())


def test_phase_names_keep_a_gap_between_them(drawn):
    # "before" (a phase of no length) and "stretch" next to it used to read as one word
    for name in ("twist", "error", "contributions", "manipulability"):
        fig = drawn[name]
        renderer = fig.canvas.get_renderer()
        labels = [t for t in _texts(fig) if t.get_text() in ("before", "stretch", "freeze", "dance", "after")]
        assert len(labels) >= 5, name
        boxes = [t.get_window_extent(renderer) for t in labels]
        for i, a in enumerate(boxes):
            for b in boxes[i + 1:]:
                if a.y0 < b.y1 and b.y0 < a.y1:  # on one line
                    assert min(abs(a.x0 - b.x1), abs(b.x0 - a.x1)) >= plots.PHASE_LABEL_GAP_PX - 1, name


def test_the_path_figure_shows_a_sub_millimetre_height_error(drawn):
    fig = drawn["twist_path"]
    side = fig.axes[1]
    lo, hi = side.get_ylim()
    # the 0.745 mm peak-to-peak of the recorded height takes at least a third of the height axis
    assert 0.745 >= (hi - lo) / 3.0
    styles = {(line.get_color(), line.get_linestyle(), line.get_marker()) for ax in fig.axes for line in ax.lines}
    recorded = fig.axes[0].lines[0]
    error = fig.axes[2].lines[0]
    assert (recorded.get_color(), recorded.get_linestyle()) != (error.get_color(), error.get_linestyle())
    assert len(styles) >= 5


def test_the_straight_arm_thresholds_are_readable(drawn):
    ax = drawn["manipulability"].axes[2]
    assert ax.get_yscale() == "log"
    lo, hi = ax.get_ylim()
    for value in (0.03, 0.05, 0.15):
        # each threshold at least a twentieth of the axis away from the next: not squashed at the bottom
        assert lo < value < hi
    frac = [(np.log(v) - np.log(lo)) / (np.log(hi) - np.log(lo)) for v in (0.03, 0.05, 0.15)]
    assert min(np.diff(frac)) > 0.05
