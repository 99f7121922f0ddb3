"""An animated GIF of the arm as a 3-D stick figure, with the twist drawn at the end effector.

The stick figure joins the origins of the links of the URDF chain world → base → ee at each
sample's joint positions (the same chain the state publisher turns into TF). At the end effector
two arrows show the twist: ω_s (the angular velocity, a free vector) and ṗ = v_s + ω_s × p, the
velocity of the end-effector point. v_s itself is the velocity of the body point at the base
origin, so it is drawn there, thin and dashed. Frames are written with Pillow (which matplotlib
depends on), a shared palette and no dithering, so a 120-frame clip stays well under 2 MB.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from xsarm_twist.analysis.metrics import TwistSeries
from xsarm_twist.core.lie import ANG, LIN
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.urdf import Urdf

__all__ = ["MAX_FRAMES", "link_origins", "animate_series", "gif_frame_count"]

MAX_FRAMES = 120
SIZE_PX = (800, 640)
_DPI = 100
ARROW_M = 0.2
"""Length [m] of the longest arrow of each kind; the scales are printed on the animation."""


def _chain(urdf: Urdf, model: RobotModel):
    chain = list(urdf.chain(model.base_frame, model.ee_frame))
    if model.world_frame != model.base_frame:
        chain = list(urdf.chain(model.world_frame, model.base_frame)) + chain
    return chain


def link_origins(urdf: Urdf, model: RobotModel, q: np.ndarray) -> np.ndarray:
    """World positions of the link origins along world → ee at joint positions q.

    Args:
        urdf: The robot's URDF.
        model: Its model (joint names, frames).
        q: Joint positions [rad], shape (N, n) in model order.

    Returns:
        Points [m], shape (N, k, 3): the world origin, then each link's origin, the ee last.
        Coincident consecutive origins are kept (a fixed joint with zero offset).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    N = q.shape[0]
    T = np.broadcast_to(np.eye(4), (N, 4, 4)).copy()
    points = [T[:, :3, 3].copy()]
    for joint in _chain(urdf, model):
        if joint.type == "fixed":
            Tj = np.broadcast_to(joint.transform(0.0), (N, 4, 4))
        else:
            Tj = joint.transform(q[:, model.index_of(joint.name)])
        T = T @ Tj
        points.append(T[:, :3, 3].copy())
    return np.stack(points, axis=1)


def _frame_indices(n: int, max_frames: int) -> np.ndarray:
    if n <= max_frames:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max_frames)).astype(int))


def _phase_at(phases: Sequence[tuple[int, str]], t_ns: int) -> str:
    name = ""
    for when, label in sorted(phases):
        if when <= t_ns:
            name = "after" if label == "done" else label
    return name


def animate_series(series: TwistSeries, path: str | Path, model: RobotModel | None = None, urdf: Urdf | None = None,
                   phases: Sequence[tuple[int, str]] = (), origin_ns: int = 0, max_frames: int = MAX_FRAMES,
                   twist: str = "measured") -> Path:
    """Write an animated GIF of the arm doing what ``series`` recorded.

    Args:
        series: Comparisons over time (q, and the twists).
        path: The .gif to write.
        model: The robot (default PX100); urdf: its URDF (default the shipped one).
        phases: Phase events [(time_ns, name)] for the caption.
        origin_ns: The time shown as t = 0 [ns].
        max_frames: At most this many frames, evenly spread over the series from the first sample
            where the arm moves (≥ 2): the first frame, all a still image shows, has its arrows.
        twist: ``measured`` (from TF) or ``jacobian`` (J_s q̇) for the arrows.

    Returns:
        The path. The GIF plays at the recording's speed (frame duration ≥ 20 ms).

    Raises:
        ValueError: an empty series, or ``max_frames`` < 2.
    """
    from PIL import Image

    if not len(series):
        raise ValueError("animate_series: the series is empty")
    if max_frames < 2:
        raise ValueError(f"max_frames must be >= 2, got {max_frames}")
    model = model or px100_model()
    if urdf is None:
        from xsarm_twist.resources import data_path

        urdf = Urdf.from_file(data_path("urdf", f"{model.name}.urdf"))
    V_all = series.V_measured if twist == "measured" else series.V_jacobian
    # the clip starts where an arrow is at least a quarter of its longest (ω_s or the ee point's ṗ)
    w_all = np.linalg.norm(V_all[:, ANG], axis=1)
    p_all = np.linalg.norm(series.p_dot, axis=1)
    rel = np.maximum(w_all / max(float(w_all.max()), 1e-9), p_all / max(float(p_all.max()), 1e-9))
    moving = np.flatnonzero(rel >= 0.25) if float(max(w_all.max(), p_all.max())) > 1e-9 else np.zeros(1, int)
    start = int(moving[0]) if len(series) - int(moving[0]) >= 2 else 0
    idx = start + _frame_indices(len(series) - start, max_frames)
    q = series.q[idx]
    V = V_all[idx]
    pts = link_origins(urdf, model, q)
    p_ee = pts[:, -1]
    omega = V[:, ANG]
    v_s = V[:, LIN]
    p_dot = v_s + np.cross(omega, p_ee)
    t = (series.stamps_ns[idx] - origin_ns) * 1e-9

    # one scale per kind for the whole clip, so arrow lengths compare across frames
    w_max = float(np.max(np.linalg.norm(omega, axis=1)))
    p_max = float(max(np.max(np.linalg.norm(p_dot, axis=1)), np.max(np.linalg.norm(v_s, axis=1))))
    w_scale = ARROW_M / w_max if w_max > 1e-9 else 0.0
    p_scale = ARROW_M / p_max if p_max > 1e-9 else 0.0

    fig = Figure(figsize=(SIZE_PX[0] / _DPI, SIZE_PX[1] / _DPI), dpi=_DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 0.9), projection="3d")
    reach = float(np.max(np.linalg.norm(pts - pts[:, :1], axis=2))) * 1.05 + 0.05
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_zlim(0.0, reach * 1.2)
    ax.set_box_aspect((1, 1, 0.6))
    ax.view_init(elev=22, azim=-60)
    ax.set_xlabel("x [m]", fontsize=11)
    ax.set_ylabel("y [m]", fontsize=11)
    ax.set_zlabel("z [m]", fontsize=11)
    ax.tick_params(labelsize=9)
    (arm,) = ax.plot([], [], [], "-o", color="#333333", lw=4, ms=6)
    (trail,) = ax.plot([], [], [], "-", color="#999999", lw=0.8)
    title = fig.text(0.02, 0.955, "", fontsize=13, va="bottom", family="DejaVu Sans Mono",
                     parse_math=False)  # phase names are data
    fig.text(0.02, 0.915, f"arrow scale: ωₛ {w_scale:.3g} m per rad/s, ṗ and vₛ {p_scale:.3g} m per m/s",
             fontsize=11, va="bottom", color="#444444")
    from matplotlib.lines import Line2D

    ax.legend(handles=[Line2D([], [], color="#333333", lw=3, marker="o", ms=4),
                       Line2D([], [], color="#d62728", lw=3), Line2D([], [], color="#1f77b4", lw=3),
                       Line2D([], [], color="#1f77b4", lw=1.5, ls="--")],
              labels=["PX100 (URDF chain)", "ωₛ at the ee", "ṗ of the ee point", "vₛ (at the base origin)"],
              loc="upper left", bbox_to_anchor=(0.0, 0.97), fontsize=11, frameon=False)
    arrows: list = []
    frames = []
    for k in range(len(idx)):
        for a in arrows:
            a.remove()
        arrows = []
        P = pts[k]
        arm.set_data_3d(P[:, 0], P[:, 1], P[:, 2])
        trail.set_data_3d(p_ee[: k + 1, 0], p_ee[: k + 1, 1], p_ee[: k + 1, 2])
        e = p_ee[k]
        for vec, scale, color, label in ((omega[k], w_scale, "#d62728", "ωₛ"),
                                         (p_dot[k], p_scale, "#1f77b4", "ṗ")):
            d = vec * scale
            if float(np.linalg.norm(d)) > 1e-4:
                arrows.append(ax.quiver(e[0], e[1], e[2], d[0], d[1], d[2], color=color, lw=3,
                                        arrow_length_ratio=0.3, label=label))
        d = v_s[k] * p_scale
        if float(np.linalg.norm(d)) > 1e-4:
            arrows.append(ax.quiver(0.0, 0.0, 0.0, d[0], d[1], d[2], color="#1f77b4", lw=1.5, linestyle="--",
                                    arrow_length_ratio=0.2, label="vₛ (at base origin)"))
        phase = _phase_at(phases, int(series.stamps_ns[idx[k]]))
        title.set_text(f"t = {t[k]:5.2f} s  {phase:<10}  |ωₛ| {np.linalg.norm(omega[k]):.2f} rad/s  "
                       f"|ṗ| {np.linalg.norm(p_dot[k]):.3f} m/s")
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
        frames.append(Image.fromarray(rgba[..., :3].copy()))
    # one palette for all frames, from a strip of frames spread over the clip (so every arrow colour is in it)
    picks = frames[:: max(1, len(frames) // 8)]
    strip = Image.new("RGB", (SIZE_PX[0] * (len(picks) + 1), SIZE_PX[1]), "white")
    for i, f in enumerate(picks):
        strip.paste(f, (SIZE_PX[0] * i, 0))
    # swatches of the arrow and arm colours: thin lines alone would be merged into greys by the quantizer
    for k, colour in enumerate(("#d62728", "#1f77b4", "#333333", "#999999")):
        strip.paste(colour, (SIZE_PX[0] * len(picks), 150 * k, SIZE_PX[0] * (len(picks) + 1), 150 * (k + 1)))
    palette = strip.quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    gif = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    span = float(t[-1] - t[0])
    duration_ms = max(20, int(round(1000.0 * span / max(len(gif) - 1, 1)))) if span > 0 else 100
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    gif[0].save(path, save_all=True, append_images=gif[1:], duration=duration_ms, loop=0, optimize=False)
    return path


def gif_frame_count(path: str | Path) -> int:
    """Number of frames of a GIF (for tests and reports)."""
    from PIL import Image

    with Image.open(path) as im:
        return int(getattr(im, "n_frames", 1))

