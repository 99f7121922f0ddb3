"""The figures of the analysis: PNG files of a fixed size, drawn with matplotlib's Agg renderer.

Every function writes one PNG of :data:`WIDTH_PX` × :data:`HEIGHT_PX` pixels (``FIGSIZE`` at
``DPI``; no tight bounding box, so the size is exact) and returns its path. Figures are built with
:class:`matplotlib.figure.Figure` directly, not ``pyplot``: no global state, no GUI backend, safe
to call from any thread. Times are seconds since the recording's origin; twists are (ω, v) in
world coordinates; phases (``[(time_ns, name)]``, as in the recording) are shaded and labelled.

Names that come from data (phases, dances, joints, estimators, series labels) are drawn as plain
text: matplotlib would otherwise read ``$...$`` in them as mathtext, and a name such as
``$\\frac{$`` would make the figure fail to render (:func:`plain_text`). The figures' own labels
are mathtext, so that subscripts and accents are typeset (``$J_s(q)\\,\\dot{q}$``, never ``J_s``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import offset_copy

from xsarm_twist.analysis.metrics import TwistSeries, phase_spans
from xsarm_twist.core.kinematics import fk_space, manipulability
from xsarm_twist.core.lie import ANG, LIN
from xsarm_twist.core.model import RobotModel

__all__ = [
    "DPI",
    "FIGSIZE",
    "WIDTH_PX",
    "HEIGHT_PX",
    "plot_twist_components",
    "plot_errors",
    "plot_contributions",
    "plot_manipulability",
    "plot_sweep",
    "plot_singularity_map",
    "plot_twist_paths",
    "plot_twist_velocity",
    "plain_text",
    "ERROR_FLOOR",
]

DPI = 100
FIGSIZE = (12.0, 8.0)
WIDTH_PX = int(FIGSIZE[0] * DPI)
HEIGHT_PX = int(FIGSIZE[1] * DPI)
_PHASE_COLORS = ("#e8eef7", "#f7f0e4")
_JOINT_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
_COMPONENTS = (r"$\omega_x$ [rad/s]", r"$\omega_y$ [rad/s]", r"$\omega_z$ [rad/s]", r"$v_x$ [m/s]", r"$v_y$ [m/s]",
               r"$v_z$ [m/s]")
_JACOBIAN_TWIST = r"$J_s(q)\,\dot{q}$"  # our own labels are mathtext: true subscripts and accents
_YOSHIKAWA = r"$\sqrt{\det(J_b^{\mathsf{T}} J_b)}$"


def plain_text(name: object) -> str:
    """``name`` as a string matplotlib draws literally: every ``$`` escaped, so no mathtext.

    Example:
        >>> plain_text("cost $5") == r"cost \\$5"
        True
    """
    return str(name).replace("$", r"\$")


def _figure(left: float = 0.075, right: float = 0.985, bottom: float = 0.07, top: float = 0.9,
            wspace: float = 0.22, hspace: float = 0.18) -> Figure:
    # fixed margins rather than constrained layout: the figure size is fixed anyway, and the layout
    # solver costs more than drawing the figure
    fig = Figure(figsize=FIGSIZE, dpi=DPI)
    FigureCanvasAgg(fig)  # a canvas from the start: labels are measured before saving
    fig.subplots_adjust(left=left, right=right, bottom=bottom, top=top, wspace=wspace, hspace=hspace)
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, format="png")
    return path


def _times(series: TwistSeries, origin_ns: int) -> np.ndarray:
    return (series.stamps_ns - origin_ns) * 1e-9


def _shade_phases(axes, phases: Sequence[tuple[int, str]], origin_ns: int, t_first_ns: int, t_last_ns: int,
                  label_axes=()) -> None:
    """Shade each phase span on every axes; write its name at the top of ``label_axes``."""
    if not phases:
        return
    spans = phase_spans(phases, t_first_ns, t_last_ns)
    for k, (_name, a, b) in enumerate(spans):
        for ax in axes:
            ax.axvspan((a - origin_ns) * 1e-9, (b - origin_ns) * 1e-9, color=_PHASE_COLORS[k % 2], zorder=0, lw=0)
    if not label_axes:
        return
    # each label goes on the lowest of three lines where its drawn extent clears the labels already
    # there (measured with the renderer, so the font's real widths count, plus a gap of
    # PHASE_LABEL_GAP_PX: closer than a word space, two names read as one)
    renderer = label_axes[0].figure.canvas.get_renderer()
    for ax in label_axes:
        ax.get_xlim()  # settle the autoscaled limits first: the measured positions depend on them
        placed: list[list[tuple[float, float]]] = [[], [], []]
        for name, a, b in spans:
            centre = 0.5 * (a + b - 2 * origin_ns) * 1e-9
            txt = ax.text(centre, 1.0, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                          fontsize=8, color="#444444", clip_on=False,
                          parse_math=False)  # names are data, never mathtext
            box = txt.get_window_extent(renderer)
            lo, hi = box.x0 - 0.5 * PHASE_LABEL_GAP_PX, box.x1 + 0.5 * PHASE_LABEL_GAP_PX
            level = next((i for i, line in enumerate(placed) if all(hi <= x0 or lo >= x1 for x0, x1 in line)), 2)
            placed[level].append((lo, hi))
            if level:  # a line of its own, a text height above the one below, whatever the axes' height
                txt.set_transform(offset_copy(ax.get_xaxis_transform(), fig=ax.figure, y=PHASE_LINE_PX * level,
                                              units="dots"))


PHASE_LABEL_GAP_PX = 12.0
"""The least horizontal gap between two phase names on the same line [px]."""

PHASE_LINE_PX = 13.0
"""The height of a line of phase names (8 pt text at 100 dpi is 11 px) [px]."""


def _span_ns(series: TwistSeries, origin_ns: int) -> tuple[int, int]:
    if len(series):
        return int(series.stamps_ns[0]), int(series.stamps_ns[-1])
    return origin_ns, origin_ns


def plot_twist_components(series: TwistSeries, path: str | Path, phases: Sequence[tuple[int, str]] = (),
                          origin_ns: int = 0, measured_label: str | None = None) -> Path:
    """Measured (from TF) and Jacobian twist, one subplot per component (ω x,y,z | v x,y,z)."""
    fig = _figure(top=0.86)
    axes = fig.subplots(3, 2, sharex=True)
    t = _times(series, origin_ns)
    label = plain_text(measured_label or f"from TF ({series.estimator or 'measured'})")
    for c in range(6):
        ax = axes[c % 3, c // 3]
        ax.plot(t, series.V_measured[:, c], color="#1f77b4", lw=1.4, label=label)
        ax.plot(t, series.V_jacobian[:, c], ".", color="#d62728", ms=3, label=_JACOBIAN_TWIST)
        ax.set_ylabel(_COMPONENTS[c])
        ax.grid(True, lw=0.3)
    a, b = _span_ns(series, origin_ns)
    _shade_phases(axes.ravel(), phases, origin_ns, a, b, label_axes=(axes[0, 0], axes[0, 1]))
    axes[2, 0].set_xlabel("t [s]")
    axes[2, 1].set_xlabel("t [s]")
    handles, labels = axes[0, 1].get_legend_handles_labels()  # above the plots, never over the data
    fig.legend(handles, labels, loc="upper center", ncol=2, fontsize=9, frameon=False, bbox_to_anchor=(0.5, 0.96))
    fig.suptitle(r"End-effector twist $\mathcal{V}_{\mathrm{world}}$: measured from TF vs Jacobian ($\omega$ left, "
                 r"$v$ right)", y=0.995)
    return _save(fig, path)


ERROR_FLOOR = {"angular": 1e-10, "linear": 1e-10}
"""Errors below these [rad/s], [m/s] are rounding: the error plot draws them on its bottom edge."""


def _floored_norm(x: np.ndarray, floor: float) -> np.ndarray:
    return np.maximum(np.linalg.norm(x, axis=-1), floor)


def plot_errors(series: Mapping[str, TwistSeries], path: str | Path, phases: Sequence[tuple[int, str]] = (),
                origin_ns: int = 0) -> Path:
    """|error| of ω and of v over time (log scale), one line per labelled series."""
    fig = _figure(hspace=0.12, right=0.85)
    axes = fig.subplots(2, 1, sharex=True)
    styles = (("#1f77b4", "-", 1.3), ("#d62728", "-", 1.0), ("#2ca02c", "--", 1.0), ("#9467bd", ":", 1.0))
    first, last = None, None
    for k, (label, s) in enumerate(series.items()):
        if not len(s):
            continue
        color, ls, lw = styles[k % len(styles)]
        t = _times(s, origin_ns)
        label = plain_text(label)
        axes[0].plot(t, _floored_norm(s.error[:, ANG], ERROR_FLOOR["angular"]), ls, color=color, lw=lw, label=label)
        axes[1].plot(t, _floored_norm(s.error[:, LIN], ERROR_FLOOR["linear"]), ls, color=color, lw=lw, label=label)
        a, b = _span_ns(s, origin_ns)
        first = a if first is None else min(first, a)
        last = b if last is None else max(last, b)
    for ax, unit, part in zip(axes, (r"$|e_\omega|$ [rad/s]", r"$|e_v|$ [m/s]"), ("angular", "linear")):
        floor = ERROR_FLOOR[part]
        ax.set_yscale("log")
        ax.set_ylim(bottom=0.05 * floor)  # a band below the floor for its label, clear of the lines on it
        ax.set_ylabel(unit)
        ax.grid(True, which="major", lw=0.3)
        ax.axhline(floor, color="#999999", lw=0.6, ls=":")
        exponent = round(math.log10(floor))
        below = rf"$10^{{{exponent}}}$" if math.isclose(floor, 10.0 ** exponent) else f"{floor:g}"
        ax.text(0.005, 0.22 * floor, f"below {below} {unit.split('[')[1].rstrip(']')}: rounding, drawn on the "
                "dotted line", transform=ax.get_yaxis_transform(), fontsize=8, color="#555555", va="center")
    if first is not None:
        _shade_phases(axes, phases, origin_ns, first, last, label_axes=(axes[0],))
    if first is not None:  # beside the plots, never over the data
        axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=9, frameon=False)
    axes[1].set_xlabel("t [s]")
    fig.suptitle(r"Twist error $|\hat{\mathcal{V}} - J_s(q)\,\dot{q}|$ (measured − Jacobian) over time")
    return _save(fig, path)


def _positions_world(model: RobotModel, q: np.ndarray) -> np.ndarray:
    if q.shape[0] == 0:
        return np.zeros((0, 3))
    T = np.asarray(model.T_world_base) @ fk_space(model, q)
    return T[:, :3, 3]


def plot_contributions(series: TwistSeries, model: RobotModel, path: str | Path,
                       phases: Sequence[tuple[int, str]] = (), origin_ns: int = 0) -> Path:
    """Each joint's contribution J_i q̇_i to ω_s and to the tool point velocity ṗ over time.

    Left: the size of each contribution. Right: its signed component along the total, so the
    joints' lines add up to the total's magnitude (black).
    """
    fig = _figure(left=0.07, wspace=0.2, hspace=0.12, top=0.86)
    axes = fig.subplots(2, 2, sharex=True)
    t = _times(series, origin_ns)
    C = series.contributions  # (N, n, 6)
    p = _positions_world(model, series.q)
    w_parts = C[:, :, ANG]
    pdot_parts = C[:, :, LIN] + np.cross(w_parts, p[:, None, :])
    totals = (series.V_jacobian[:, ANG], series.p_dot)
    for row, (parts, total, name, unit) in enumerate(
            ((w_parts, totals[0], r"$\omega_s$", "rad/s"), (pdot_parts, totals[1], r"$\dot{p}$", "m/s"))):
        norm = np.linalg.norm(total, axis=1)
        # the direction of a near-zero total is noise: no components below 5 % of its peak
        floor = max(1e-9, 0.05 * float(norm.max())) if norm.size else 1e-9
        safe = np.where(norm > floor, norm, np.nan)
        for i, joint in enumerate(model.joint_names):
            color = _JOINT_COLORS[i % len(_JOINT_COLORS)]
            joint = plain_text(joint)
            axes[row, 0].plot(t, np.linalg.norm(parts[:, i], axis=1), color=color, lw=1.2, label=joint)
            axes[row, 1].plot(t, np.einsum("nk,nk->n", parts[:, i], total) / safe, color=color, lw=1.2, label=joint)
        axes[row, 1].plot(t, norm, color="black", lw=1.0, ls="--", label="|total|")
        axes[row, 0].set_ylabel(rf"$|J_i\,\dot{{q}}_i|$ part of {name} [{unit}]")
        axes[row, 1].set_ylabel(f"component along {name} [{unit}]")
        for ax in axes[row]:
            ax.grid(True, lw=0.3)
    a, b = _span_ns(series, origin_ns)
    _shade_phases(axes.ravel(), phases, origin_ns, a, b, label_axes=(axes[0, 0], axes[0, 1]))
    handles, labels = axes[0, 1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=9, frameon=False,
               bbox_to_anchor=(0.5, 0.955))
    axes[1, 0].set_xlabel("t [s]")
    axes[1, 1].set_xlabel("t [s]")
    fig.suptitle(r"Each joint's share of the twist: $J_i\,\dot{q}_i$ ($\omega_s$ top, tool point velocity $\dot{p}$ "
                 "bottom)", y=0.995)
    return _save(fig, path)


def plot_manipulability(series: TwistSeries, model: RobotModel, path: str | Path,
                        phases: Sequence[tuple[int, str]] = (), origin_ns: int = 0,
                        thresholds: Mapping[str, float] | None = None) -> Path:
    """Yoshikawa manipulability, condition number of J_b and straight-arm distance along the path.

    Args:
        thresholds: Straight-arm distances [rad] to mark, label → value.
    """
    fig = _figure(left=0.085, right=0.77, hspace=0.12)
    axes = fig.subplots(3, 1, sharex=True)
    t = _times(series, origin_ns)
    if len(series):
        m = manipulability(model, series.q)
        yosh, cond = np.atleast_1d(m.yoshikawa), np.atleast_1d(m.condition_number)
        dist = np.atleast_1d(m.straight_arm_distance) if m.straight_arm_distance is not None else series.straight_arm_distance
    else:
        yosh = cond = dist = np.zeros(0)
    axes[0].plot(t, yosh, color="#1f77b4")
    axes[0].set_ylabel("Yoshikawa " + _YOSHIKAWA + "\n" + r"[mixed: $\omega$ rows 1, $v$ rows m]")
    axes[1].plot(t, cond, color="#ff7f0e")
    finite = cond[np.isfinite(cond)]
    if finite.size and finite.max() > 10.0 * finite.min():  # log only where it spans a decade
        axes[1].set_yscale("log")
    axes[1].set_ylabel("condition number of $J_b$\n" + r"[1; $v$ rows in m]")
    axes[2].plot(t, dist, color="#2ca02c", label=r"$|q_3 - q_{3,\mathrm{singular}}|$")
    marks = [float(v) for v in (thresholds or {}).values() if float(v) > 0.0]
    for k, (label, value) in enumerate((thresholds or {}).items()):
        axes[2].axhline(value, color=("#d62728", "#9467bd", "#8c564b")[k % 3], ls="--", lw=1.0,
                        label=plain_text(f"{label} ({value:g} rad)"))
    # log scale: thresholds of a few hundredths of a radian stay readable beside distances of radians
    positive = dist[np.isfinite(dist) & (dist > 0.0)] if dist.size else dist
    lows = [*marks, *([float(positive.min())] if positive.size else [])]
    if lows:
        axes[2].set_yscale("log")
        top = max([*marks, *([float(positive.max())] if positive.size else [])])
        axes[2].set_ylim(0.5 * min(lows), 2.0 * top)
    else:
        axes[2].set_ylim(bottom=0.0)
    axes[2].set_ylabel("straight-arm distance [rad]")
    axes[2].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, which="both", lw=0.3)
    a, b = _span_ns(series, origin_ns)
    _shade_phases(axes, phases, origin_ns, a, b, label_axes=(axes[0],))
    fig.suptitle(r"How well the arm can move along the path ($J_b$ with $\omega$ in rad/s and $v$ in m/s per rad/s)")
    return _save(fig, path)


def plot_sweep(sweep: Mapping, path: str | Path) -> Path:
    """RMS error of each estimator against the exact twist vs sampling period, log–log.

    Args:
        sweep: :meth:`xsarm_twist.analysis.sweep.SweepResult.as_dict` (``table``, ``slopes_*``).
    """
    fig = _figure(left=0.07, bottom=0.08, top=0.86, wspace=0.2)
    axes = fig.subplots(1, 2)
    table = sweep["table"]
    names = list(dict.fromkeys(r["estimator"] for r in table))
    markers = ("o", "s", "^", "D", "v")
    for ax, part, unit in ((axes[0], "angular", "rad/s"), (axes[1], "linear", "m/s")):
        slopes = sweep.get(f"slopes_{part}", {})
        for k, name in enumerate(names):
            rows = sorted((r for r in table if r["estimator"] == name), key=lambda r: r["dt"])
            dt_ms = np.array([1e3 * r["dt"] for r in rows])
            err = np.array([r[f"rms_error_{part}"] for r in rows])
            slope = slopes.get(name, float("nan"))
            ax.loglog(dt_ms, err, marker=markers[k % len(markers)], color=_JOINT_COLORS[k % len(_JOINT_COLORS)],
                      label=plain_text(f"{name}: {slope:.2f}"))
        ax.set_xlabel("sampling period dt [ms]")
        symbol = r"$\omega$" if part == "angular" else "$v$"
        ax.set_ylabel(f"RMS error of {symbol} [{unit}]")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(loc="lower right", fontsize=9,
                  title=f"fitted order (slope of {symbol})")
        top = ax.secondary_xaxis("top", functions=(lambda x: 1e3 / np.maximum(x, 1e-12),
                                                   lambda x: 1e3 / np.maximum(x, 1e-12)))
        top.set_xlabel("rate [Hz]")
    fig.suptitle("Estimator error vs sampling rate (servo model, smooth motion, exact reference " + _JACOBIAN_TWIST + ")")
    return _save(fig, path)


def plot_singularity_map(shoulder: np.ndarray, elbow: np.ndarray, yoshikawa: np.ndarray, path: str | Path,
                         singular_elbow: Sequence[float] = (), wrist: float = 0.0,
                         paths: Sequence[Mapping] = (), limits: Mapping[str, tuple[float, float]] | None = None
                         ) -> Path:
    """Manipulability over the (shoulder, elbow) plane as a heat map, singular set and dance paths.

    Args:
        shoulder: Grid of shoulder angles [rad], shape (nx,).
        elbow: Grid of elbow angles [rad], shape (ny,).
        yoshikawa: Values, shape (ny, nx).
        singular_elbow: Elbow angles [rad] of the straight-arm singularity to draw.
        wrist: The wrist angle of the map [rad] (for the title).
        paths: Each ``{"name", "shoulder" (m,), "elbow" (m,), "closest": (shoulder, elbow) | None}``.
        limits: ``{"shoulder": (lo, hi), "elbow": (lo, hi)}``: the plot box [rad].
    """
    fig = _figure(left=0.07, right=0.95, bottom=0.08, top=0.92)
    ax = fig.subplots(1, 1)
    extent = (shoulder[0], shoulder[-1], elbow[0], elbow[-1])
    im = ax.imshow(yoshikawa, origin="lower", extent=extent, aspect="auto", cmap="viridis", interpolation="nearest")
    fig.colorbar(im, ax=ax, fraction=0.05, pad=0.02, label="Yoshikawa manipulability " + _YOSHIKAWA)
    for k, q3 in enumerate(singular_elbow):
        ax.axhline(q3, color="white", ls="--", lw=1.5,
                   label=f"straight arm, elbow = {q3:.4f} rad ({math.degrees(q3):.1f}°)" if k == 0 else None)
    for k, p in enumerate(paths):
        color = ("#ff7f0e", "#e377c2", "#d62728", "#17becf", "#bcbd22")[k % 5]
        ax.plot(p["shoulder"], p["elbow"], color=color, lw=1.5, label=plain_text(p["name"]))
        if p.get("closest") is not None:
            ax.plot(*p["closest"], marker="o", ms=7, mfc="none", mec=color, mew=2)
    if limits:
        ax.set_xlim(*limits["shoulder"])
        ax.set_ylim(*limits["elbow"])
    ax.set_xlabel("shoulder $q_2$ [rad]")
    ax.set_ylabel("elbow $q_3$ [rad]")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    fig.suptitle(f"PX100 manipulability over the joint limits, wrist $q_4$ = {wrist:.3g} rad "
                 "(dance paths at their own wrist angles; ○ closest approach)")
    return _save(fig, path)


# ------------------------------------------------------------------------------ twist segments
_SEGMENT_COLORS = ("#1f77b4", "#2ca02c", "#9467bd", "#8c564b")


def _segment_parts(segment):
    """(name, desired p [mm], recorded p [mm], tick times [ns], path error [mm], pitch error [rad])."""
    return (plain_text(segment.name), 1e3 * np.asarray(segment.desired)[:, :3], 1e3 * np.asarray(segment.path.p_world),
            np.asarray(segment.tick_stamps_ns), 1e3 * np.linalg.norm(segment.path_error_world, axis=1),
            np.asarray(segment.pitch_error))


def _moving_rms(t: np.ndarray, x: np.ndarray, window_s: float) -> np.ndarray:
    """RMS of ``x`` over the ``window_s`` seconds centred on each sample (uneven times allowed)."""
    if not x.size:
        return x
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    lo = np.searchsorted(t, t - 0.5 * window_s, side="left")
    hi = np.searchsorted(t, t + 0.5 * window_s, side="right")
    return np.sqrt((c[hi] - c[lo]) / np.maximum(hi - lo, 1))


PITCH_RMS_WINDOW_S = 0.5
"""The window of the pitch error's moving RMS in the path figure [s]."""


def plot_twist_paths(segments: Sequence, path: str | Path, origin_ns: int = 0) -> Path:
    """Desired against recorded gripper path of each twist segment, and the path error over time.

    Top left: the top view (x, y in world), equal aspect, in mm. Top right: the height, as its
    deviation from the desired path's first height [mm] over time, on its own scale (a
    sub-millimetre height error is visible; on an equal-aspect height axis it would be a hair's width). Bottom: the commander's
    path error |p_ref − p| [mm] (black, left axis) and pitch error θ_ref − θ [rad] at each tick
    (orange dots, right axis) with its RMS over :data:`PITCH_RMS_WINDOW_S` (orange line).

    Args:
        segments: :class:`~xsarm_twist.analysis.twist_segments.TwistSegment` objects (anything with
            ``name``, ``desired``, ``path.p_world``, ``tick_stamps_ns``, ``path_error_world``, ``pitch_error``).
        path: The PNG to write.
        origin_ns: The time drawn as t = 0 [ns].

    Raises:
        ValueError: no segments.
    """
    if not segments:
        raise ValueError("plot_twist_paths: no twist segments to draw")
    fig = _figure(left=0.07, right=0.925, bottom=0.07, top=0.86, wspace=0.22, hspace=0.3)
    grid = fig.add_gridspec(2, 2, height_ratios=(2.2, 1.0))
    top, side = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1])
    err = fig.add_subplot(grid[1, :])
    err2 = err.twinx()
    parts = [_segment_parts(s) for s in segments]
    finite = [p[1][np.all(np.isfinite(p[1]), axis=1)] for p in parts]
    z0 = next((float(w[0, 2]) for w in finite if w.shape[0]), 0.0)  # the desired path's first height [mm]
    for k, (name, want, got, ticks, e_mm, e_th) in enumerate(parts):
        color = _SEGMENT_COLORS[k % len(_SEGMENT_COLORS)]
        top.plot(got[:, 0], got[:, 1], "-", color=color, lw=1.6, label=f"{name}: recorded (TF)")
        top.plot(want[:, 0], want[:, 1], "--", color="#d62728", lw=1.0, label=f"{name}: desired")
        t = (ticks - origin_ns) * 1e-9
        t_rec = (np.asarray(segments[k].path.stamps_ns) - origin_ns) * 1e-9
        side.plot(t_rec, got[:, 2] - z0, "-", color=color, lw=1.6)
        side.plot(t, want[:, 2] - z0, "--", color="#d62728", lw=1.0)
        err.plot(t, e_mm, "-", color="black", lw=1.1, label=rf"{name}: $|p_{{\mathrm{{ref}}}} - p|$ [mm]")
        err2.plot(t, e_th, ".", color="#ff7f0e", ms=2.5, alpha=0.6,
                  label=rf"{name}: $\theta_{{\mathrm{{ref}}}} - \theta$ [rad] at each tick")
        err2.plot(t, _moving_rms(t, np.asarray(e_th, dtype=float), PITCH_RMS_WINDOW_S), "-", color="#ff7f0e", lw=1.4,
                  label=f"{name}: its RMS over {PITCH_RMS_WINDOW_S:g} s")
    top.set_aspect("equal", adjustable="datalim")
    for ax, (xl, yl, title) in ((top, ("x [mm]", "y [mm]", "top view (world x–y)")),
                                (side, ("t [s]", f"z − {z0:.1f} mm [mm]",
                                        "height: its deviation from the desired start, over time (own scale)"))):
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(title, fontsize=10)
        ax.grid(True, lw=0.3)
    lo, hi = side.get_ylim()
    if hi - lo < 0.2:  # a flat path: at least ±0.1 mm, so that rounding is not drawn as a height error
        mid = 0.5 * (lo + hi)
        side.set_ylim(mid - 0.1, mid + 0.1)
    err.set_xlabel("t [s]")
    err.set_ylabel(r"path error $|p_{\mathrm{ref}} - p|$ [mm]")
    err2.set_ylabel(r"pitch error $\theta_{\mathrm{ref}} - \theta$ [rad]", color="#b35900")
    err.set_ylim(bottom=0.0)
    err.grid(True, lw=0.3)
    handles, labels = top.get_legend_handles_labels()
    h2, l2 = err.get_legend_handles_labels()
    h3, l3 = err2.get_legend_handles_labels()
    fig.legend(handles + h2 + h3, labels + l2 + l3, loc="upper center", ncol=min(3, len(labels + l2 + l3)),
               fontsize=9, frameon=False, bbox_to_anchor=(0.5, 0.965))
    fig.suptitle("Twist segments: desired (reference the commander tracked) vs recorded gripper path", y=0.995)
    return _save(fig, path)


def plot_twist_velocity(segments: Sequence, path: str | Path, origin_ns: int = 0) -> Path:
    """Commanded against measured gripper-point velocity ṗ (x, y, z, in mm/s, world) and pitch rate θ̇
    [rad/s] over time, one panel per component; each command is drawn as held until the next tick.

    Args:
        segments: :class:`~xsarm_twist.analysis.twist_segments.TwistSegment` objects (``name``,
            ``tick_stamps_ns``, ``commanded``, ``measured``).
        path: The PNG to write.
        origin_ns: The time drawn as t = 0 [ns].

    Raises:
        ValueError: no segments.
    """
    if not segments:
        raise ValueError("plot_twist_velocity: no twist segments to draw")
    fig = _figure(left=0.08, top=0.88, hspace=0.12)
    axes = fig.subplots(4, 1, sharex=True)
    units = (r"$\dot{p}_x$ [mm/s]", r"$\dot{p}_y$ [mm/s]", r"$\dot{p}_z$ [mm/s]", r"$\dot{\theta}$ [rad/s]")
    for k, s in enumerate(segments):
        color = _SEGMENT_COLORS[k % len(_SEGMENT_COLORS)]
        ticks = np.asarray(s.tick_stamps_ns)
        t = (ticks - origin_ns) * 1e-9
        period = float(np.median(np.diff(t))) if t.shape[0] > 1 else 0.0
        cmd, meas = np.asarray(s.commanded, dtype=float), np.asarray(s.measured, dtype=float)
        name = plain_text(s.name)
        for c, ax in enumerate(axes):
            scale = 1e3 if c < 3 else 1.0
            ax.plot(t, scale * cmd[:, c], drawstyle="steps-post", color="#d62728", lw=1.0,
                    label=f"{name}: commanded (feed-forward + K × path error)")
            ax.plot(t + 0.5 * period, scale * meas[:, c], "-", color=color, lw=1.4,
                    label=f"{name}: measured from TF")
    for ax, unit in zip(axes, units):
        ax.set_ylabel(unit)
        ax.grid(True, lw=0.3)
    axes[-1].set_xlabel("t [s]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(4, len(labels)), fontsize=9, frameon=False,
               bbox_to_anchor=(0.5, 0.955))
    fig.suptitle(r"Twist segments: commanded vs measured velocity of the gripper point ($\dot{p} = v_s + \omega \times p$,"
                 " world) and pitch rate", y=0.995)
    return _save(fig, path)
