"""Analyse a recording: the demo's ``summary.json`` contract plus every estimator and the timing.

:func:`analyze_recording` runs :func:`~xsarm_twist.analysis.evaluate.build_summary` (so its
``phases``, ``overall`` and ``baseline_classroom`` equal the demo's to the last bit for the same
estimator and q̇ source), then replays the same messages through every estimator of
:data:`~xsarm_twist.core.estimators.ESTIMATORS` (event-driven, dt from the stamps) and adds:

- ``estimators``: the overall metrics of each, plus ``classroom_timer`` (= ``baseline_classroom``,
  the handout's 10 Hz timer with a fixed 0.1 s);
- ``qdot_sources``: the main estimator's overall metrics with q̇ from the joint positions and,
  when the joint states carry them, from the reported velocities;
- ``timing``: the stream rates and the classroom window factors of
  :func:`~xsarm_twist.analysis.timing.stream_timing`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from xsarm_twist.analysis.evaluate import build_summary, events_from_recording, replay
from xsarm_twist.analysis.metrics import STILL_ANGULAR, STILL_LINEAR, TwistSeries, summarize
from xsarm_twist.analysis.recording import RecordingError
from xsarm_twist.analysis.timing import stream_timing
from xsarm_twist.core import contract
from xsarm_twist.core.comparison import DEFAULT_QDOT_SOURCE, QDOT_SOURCES
from xsarm_twist.core.estimators import ESTIMATORS
from xsarm_twist.core.model import RobotModel, px100_model

__all__ = ["DEFAULT_QDOT_SOURCE", "ESTIMATOR_DESCRIPTIONS", "Analysis", "analyze_recording", "summarize_recording",
           "complete_analysis", "static_parts", "CACHE_ENV", "estimator_overview",
           "qdot_source_overview", "known_qdot_overalls", "default_estimator", "default_qdot_source", "pooled_overall",
           "replay_many"]

ESTIMATOR_DESCRIPTIONS = {
    "log_midpoint": "matrix log of the pose step, stamped at the interval's midpoint; order 2",
    "midpoint_inverse": "pose step times the inverse of the mean pose, at the midpoint; order 2",
    "central": "symmetric difference over two intervals, at the middle sample; order 2",
    "classroom": "forward difference on every TF sample, Δt from the stamps, stamped at the end; order 1",
    "classroom_timer": "the handout's node: 10 Hz timer, latest transform, fixed Δt = 0.1 s; order 1",
}
"""One line per estimator variant, by the name the table, summary.json, the report and the CLI all use."""


@dataclass
class Analysis:
    """Everything a run's report shows, computed once: the demo and ``analyze`` build it, the
    report (:func:`xsarm_twist.analysis.report.write_report`) only renders it.

    Built in two steps so that the demo can print its table before the rest is computed:
    :func:`summarize_recording` (the ``summary.json`` contract and its series), then
    :func:`complete_analysis` (every estimator, the q̇ sources, the timing, and the parts that do
    not depend on the recording). :func:`analyze_recording` does the first and the estimator part
    of the second.

    Attributes:
        summary: The ``summary.json`` dict.
        series: ``{estimator: main series, "classroom_timer": timer baseline}`` as from build_summary.
        by_estimator: Event-driven replays per estimator name of ESTIMATORS (those computed).
        rec: The :class:`~xsarm_twist.analysis.recording.Recording` analysed.
        model: The robot.
        static: The recording-independent parts, from :func:`static_parts` (None until completed).
        twist_segments: The run's twist segments
            (:func:`~xsarm_twist.analysis.twist_segments.twist_segments`; empty for a joint-space dance).
    """

    summary: dict
    series: dict[str, TwistSeries]
    by_estimator: dict[str, TwistSeries] = field(default_factory=dict)
    rec: object = None
    model: RobotModel | None = None
    static: dict | None = None
    twist_segments: list = field(default_factory=list)

    @property
    def estimator(self) -> str:
        """The main estimator's name."""
        return self.summary["estimator"]

    @property
    def main(self) -> TwistSeries:
        """The main estimator's series."""
        return self.series[self.estimator]

    @property
    def timer(self) -> TwistSeries | None:
        """The handout's timer method on the same messages (None when not computed)."""
        return self.series.get("classroom_timer")

    @property
    def complete(self) -> bool:
        """Whether everything the report shows is here."""
        return self.static is not None and all(self.summary.get(k) for k in ("estimators", "qdot_sources", "timing"))

    @property
    def safety_thresholds(self) -> dict[str, float]:
        """The straight-arm distances [rad] the safety filter and the monitor act on, by what they do."""
        from xsarm_twist.core.safety import SafetyConfig

        fields = SafetyConfig.__dataclass_fields__
        return {"safety filter slows down": float(fields["singularity_slowdown"].default),
                "safety filter stops": float(fields["singularity_stop"].default),
                "monitor flags near-singular": contract.NEAR_SINGULAR_RAD}

    @property
    def min_straight_arm_distance(self) -> float | None:
        """The smallest straight-arm distance along the main series [rad] (None without comparisons)."""
        main = self.main
        return float(main.straight_arm_distance.min()) if len(main) else None


def default_estimator(rec) -> str:
    """The estimator the recording's monitor ran (metadata), else ``log_midpoint``."""
    e = rec.metadata.get("estimator", "")
    return e if e in ESTIMATORS else "log_midpoint"


def default_qdot_source(rec) -> str:
    """The q̇ source the recording's monitor used (metadata), else :data:`DEFAULT_QDOT_SOURCE`."""
    s = rec.metadata.get("qdot_source", "")
    return s if s in QDOT_SOURCES else DEFAULT_QDOT_SOURCE


def _frames(rec) -> str:
    pairs = sorted({f"{it.parent} -> {it.child}" for _, items in rec.tf_static + rec.tf for it in items})
    return "; ".join(pairs[:12]) + (" ..." if len(pairs) > 12 else "") if pairs else "none"


def replay_many(events, model: RobotModel, estimators, qdot_source: str = DEFAULT_QDOT_SOURCE
                ) -> dict[str, TwistSeries]:
    """:func:`~xsarm_twist.analysis.evaluate.replay` for several estimators on the same messages.

    Each estimator runs the one monitor (:class:`~xsarm_twist.core.monitor.TwistMonitor`) over
    the events, as the live node would: there is no second replay loop to keep equal to it.

    Args:
        events: Merged events from :func:`~xsarm_twist.analysis.evaluate.events_from_recording`.
        model: The robot.
        estimators: Names from :data:`~xsarm_twist.core.estimators.ESTIMATORS`.
        qdot_source: For the Jacobian side.

    Returns:
        ``{estimator: series}``.
    """
    events = list(events)
    return {n: replay(events, model, n, qdot_source) for n in dict.fromkeys(estimators)}


def estimator_overalls(path: str | Path, skip: str, qdot_source: str, robot: str = "px100",
                       model: RobotModel | None = None) -> dict[str, dict]:
    """Overall metrics of every estimator but ``skip`` on the recording at ``path``, read anew: what
    :func:`estimator_overview` needs beyond the main series, computed where the recording's file is
    all there is (a :class:`~xsarm_twist.analysis.report.ReportWorker` helper, while the demo's
    process prints its table).

    Returns:
        ``{estimator: overall metrics}`` (plain data: it crosses a process boundary).
    """
    from xsarm_twist.analysis.recording import read_recording

    model = model or px100_model()
    rec = read_recording(path, robot=robot)
    series = replay_many(events_from_recording(rec, model), model, [n for n in ESTIMATORS if n != skip], qdot_source)
    return {n: summarize(s, list(rec.phases), rec.origin_ns)["overall"] for n, s in series.items()}


def estimator_overview(rec, qdot_source: str, model: RobotModel | None = None, events=None,
                       known: dict[str, TwistSeries] | None = None, baseline: dict | None = None,
                       known_overalls: dict[str, dict] | None = None) -> tuple[dict, dict[str, TwistSeries]]:
    """Overall metrics of every estimator on the same messages.

    Args:
        rec: The recording.
        qdot_source: For the Jacobian side of every replay.
        model: The robot (default PX100).
        events: Pre-merged events (computed when None).
        known: Already replayed series by estimator name (reused, not recomputed).
        baseline: ``baseline_classroom`` of the summary, reported as ``classroom_timer``.
        known_overalls: Overall metrics already computed by estimator name
            (:func:`estimator_overalls`); their series are not replayed (and not returned).

    Returns:
        (block, series by estimator).
    """
    model = model or px100_model()
    out, series = {}, {}
    known, known_overalls = known or {}, known_overalls or {}
    todo = [n for n in ESTIMATORS if known.get(n) is None and n not in known_overalls]
    if todo:
        events = events if events is not None else events_from_recording(rec, model)
    fresh = replay_many(events, model, todo, qdot_source) if todo else {}
    for name in ESTIMATORS:
        s = known.get(name)
        if s is None and name in known_overalls:
            out[name] = {**known_overalls[name], "description": ESTIMATOR_DESCRIPTIONS[name]}
            continue
        if s is None:
            s = fresh[name]
        series[name] = s
        overall = summarize(s, list(rec.phases), rec.origin_ns)["overall"]
        out[name] = {**overall, "description": ESTIMATOR_DESCRIPTIONS[name]}
    if baseline is not None:
        out["classroom_timer"] = {k: v for k, v in baseline.items() if k != "phases"}
        out["classroom_timer"]["description"] = ESTIMATOR_DESCRIPTIONS["classroom_timer"]
    return out, series


def qdot_source_overview(rec, estimator: str, model: RobotModel | None = None, events=None,
                         known: dict[str, dict] | None = None) -> dict:
    """Overall metrics of ``estimator`` with q̇ from positions and (if present) measured velocities.

    Args:
        known: Overall metrics already computed, by q̇ source (not recomputed).
    """
    model = model or px100_model()
    sources = ["positions"] + (["measured"] if rec.joint_states.velocity is not None else [])
    out = {}
    for src in sources:
        if known and src in known:
            out[src] = known[src]
            continue
        if events is None:
            events = events_from_recording(rec, model)
        out[src] = summarize(replay(events, model, estimator, src), list(rec.phases), rec.origin_ns)["overall"]
    return out


def known_qdot_overalls(summary: dict) -> dict[str, dict]:
    """The overall metrics per q̇ source that a build_summary dict already holds."""
    known = {}
    if summary.get("qdot_source") in ("positions", "measured"):
        known[summary["qdot_source"]] = summary["overall"]
    if "with_reported_velocities" in summary:
        known["measured"] = summary["with_reported_velocities"]
    return known


def summarize_recording(rec, estimator: str = "log_midpoint", qdot_source: str = DEFAULT_QDOT_SOURCE,
                        profile: str | None = None, model: RobotModel | None = None) -> Analysis:
    """The first step of an :class:`Analysis`: the ``summary.json`` contract and its series
    (:func:`~xsarm_twist.analysis.evaluate.build_summary`), what the demo's table shows.

    A run with twist segments also gets ``summary["twist_segments"]``
    (:func:`~xsarm_twist.analysis.twist_segments.segment_summaries`: path and pitch error, the
    commanded against the measured gripper-point velocity, circle fits); a run without has no such
    key, and costs nothing more."""
    from xsarm_twist.analysis.twist_segments import segment_summaries, twist_segments

    model = model or px100_model()
    summary, series = build_summary(rec, estimator=estimator, qdot_source=qdot_source, profile=profile, model=model)
    segments = twist_segments(rec, model)
    if segments:
        summary["twist_segments"] = segment_summaries(segments, rec.origin_ns)
    return Analysis(summary, series, rec=rec, model=model, twist_segments=segments)


def complete_analysis(analysis: Analysis, static: dict | None = None, out_dir: str | Path | None = None,
                      events=None, overalls: dict[str, dict] | None = None) -> Analysis:
    """The rest of an :class:`Analysis`: what its summary lacks of the estimator overview, the q̇
    sources and the timing, and the recording-independent parts.

    Args:
        analysis: From :func:`summarize_recording` or :func:`analyze_recording`.
        static: :func:`static_parts` already prepared (by a helper process); computed when None.
        out_dir: Folder for ``sweep.png`` when the static parts are computed here.
        events: Pre-merged events of the recording (computed when needed and None).
        overalls: The other estimators' overall metrics, already computed (:func:`estimator_overalls`).

    Returns:
        A new Analysis with a new summary dict; the given one is left as it is.
    """
    rec, model = analysis.rec, analysis.model or px100_model()
    summary = dict(analysis.summary)
    est = summary["estimator"]
    qsrc = summary.get("qdot_source", "positions")
    if summary.get("estimators") is None:
        summary["estimators"], _ = estimator_overview(rec, qsrc, model, events, known={est: analysis.main},
                                                      baseline=summary["baseline_classroom"],
                                                      known_overalls=overalls)
    if summary.get("qdot_sources") is None:  # merges the events itself if it has to replay
        summary["qdot_sources"] = {"estimator": est,
                                   **qdot_source_overview(rec, est, model, events, known_qdot_overalls(summary))}
    if static is None:
        if out_dir is None:
            raise ValueError("complete_analysis: give out_dir (for sweep.png) or the prepared static parts")
        static = static_parts(out_dir, model, summary.get("sweep"))
    if not summary.get("timing"):
        summary["timing"] = stream_timing(rec, model)
    return dataclasses.replace(analysis, summary=summary, model=model, static=static)


def analyze_recording(rec, estimator: str | None = None, qdot_source: str | None = None,
                      profile: str | None = None, model: RobotModel | None = None) -> Analysis:
    """Analyse a recording (see the module docstring): :func:`summarize_recording` and the overview
    of every estimator and q̇ source; :func:`complete_analysis` adds the static parts for a report.

    Args:
        rec: A :class:`~xsarm_twist.analysis.recording.Recording`.
        estimator: Main estimator (default: the recording's, else ``log_midpoint``).
        qdot_source: ``positions``, ``measured`` or ``auto`` (default: the recording's, else positions).
        profile: Label for ``summary["profile"]`` (default: the recording's metadata).
        model: The robot (default PX100).

    Raises:
        ValueError: an unknown estimator or q̇ source, or joints missing from the joint states.
        RecordingError: the messages give no comparison at all (e.g. no TF path world → ee).
    """
    model = model or px100_model()
    estimator = estimator or default_estimator(rec)
    qdot_source = qdot_source or default_qdot_source(rec)
    if estimator not in ESTIMATORS:
        raise ValueError(f"unknown estimator {estimator!r}; choose from {list(ESTIMATORS)}")
    if qdot_source not in QDOT_SOURCES:
        raise ValueError(f"unknown qdot source {qdot_source!r}; choose from {list(QDOT_SOURCES)}")
    if qdot_source == "measured" and rec.joint_states.velocity is None:
        raise ValueError(f"{rec.path}: the joint states carry no velocities (the Interbotix simulator sends none); "
                         "use qdot source 'positions' or 'auto'")
    analysis = summarize_recording(rec, estimator, qdot_source, profile, model)
    summary, main = analysis.summary, analysis.main
    if not len(main):
        raise RecordingError(
            f"{rec.path}: no comparisons: the TF messages never give {model.world_frame} -> {model.ee_frame} "
            f"while joint states cover it (is /tf_static missing?); transforms present: {_frames(rec)}")
    events = events_from_recording(rec, model)
    block, by_estimator = estimator_overview(rec, qdot_source, model, events, known={estimator: main},
                                             baseline=summary["baseline_classroom"])
    summary["estimators"] = block
    summary["qdot_sources"] = {"estimator": estimator,
                               **qdot_source_overview(rec, estimator, model, events, known_qdot_overalls(summary))}
    summary["timing"] = stream_timing(rec, model)
    summary["warnings"] = list(rec.warnings)
    summary["truncated"] = bool(rec.truncated)
    analysis.by_estimator = by_estimator
    return analysis


def pooled_overall(overalls: list[dict], name: str = "all runs") -> dict:
    """Pool the overall metrics of several runs as if their comparisons were one series.

    RMS values combine as sqrt(Σ nᵢ rmsᵢ² / Σ nᵢ) (errors and twists alike), maxima as the
    maximum; the relative errors are the pooled RMS error over the pooled RMS twist (None where
    the pooled motion is "still", as for one run). Runs with no comparisons add nothing.

    Args:
        overalls: ``summary["overall"]`` dicts (``samples``, ``rms_*``, ``max_*`` in [rad/s], [m/s]).
        name: The ``name`` of the result.

    Returns:
        A dict with the same keys as an overall block (without ``t_start``/``t_end``) and ``runs``.

    Raises:
        ValueError: ``overalls`` is empty.
    """
    if not overalls:
        raise ValueError("pooled_overall: no runs given")
    used = [o for o in overalls if o.get("samples")]
    n = sum(int(o["samples"]) for o in used)
    out: dict = {"name": name, "runs": len(overalls), "samples": n}

    def rms(key: str):
        vals = [(int(o["samples"]), o.get(key)) for o in used]
        if n == 0 or any(v is None or not math.isfinite(v) for _, v in vals):
            return None
        return math.sqrt(sum(k * v * v for k, v in vals) / n)

    for part, still in (("angular", STILL_ANGULAR), ("linear", STILL_LINEAR)):
        e, t = rms(f"rms_error_{part}"), rms(f"rms_twist_{part}")
        maxima = [o.get(f"max_error_{part}") for o in used if o.get(f"max_error_{part}") is not None]
        out[f"rms_error_{part}"] = e
        out[f"max_error_{part}"] = max(maxima) if maxima else None
        out[f"rms_twist_{part}"] = t
        out[f"relative_error_{part}"] = e / t if e is not None and t is not None and t > still else None
    return out


# ------------------------------------------------------------------------------ the static parts
def _equations(model: RobotModel) -> list[tuple[str, str, str]]:
    from xsarm_twist.analysis import derive
    from xsarm_twist.analysis.mathml import method_equations

    return method_equations(model, derive.format_mathml(derive.symbolic_jacobian_space(model)))


def static_parts(out_dir: str | Path, model: RobotModel | None = None, sweep: dict | None = None) -> dict:
    """The parts of a report that do not depend on the recording.

    Args:
        out_dir: Folder for ``sweep.png``.
        model: The robot (default PX100).
        sweep: A sweep result dict to plot; default a quick sweep on the servo model (~0.3 s).

    Returns:
        ``{"equations": [(heading, explanation, MathML)], "sweep": dict, "sweep_png": str}``
        (plain data: it crosses a process boundary).
    """
    import os

    model = model or px100_model()
    final = Path(out_dir) / "sweep.png"
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f".sweep-{os.getpid()}.png")  # a helper and this process may both draw it
    cached_png = None
    if sweep is None:
        sweep = _cached("sweep", model, lambda: _default_sweep(model))
        cached_png = _cache_path("sweep-png", model, ".png")
    if cached_png is not None and cached_png.is_file():
        tmp.write_bytes(cached_png.read_bytes())
    else:  # matplotlib is imported only to draw (half a second saved when the plot is cached)
        from xsarm_twist.analysis import plots

        plots.plot_sweep(sweep, tmp)
        if cached_png is not None:
            try:
                cached_png.parent.mkdir(parents=True, exist_ok=True)
                cpy = cached_png.with_name(f".{cached_png.name}.{os.getpid()}")
                cpy.write_bytes(tmp.read_bytes())
                os.replace(cpy, cached_png)
                _prune_cache(cached_png)
            except OSError:
                pass
    os.replace(tmp, final)
    equations = [tuple(e) for e in _cached("equations", model, lambda: _equations(model))]
    return {"equations": equations, "sweep": sweep, "sweep_png": str(final)}


def _default_sweep(model: RobotModel) -> dict:
    from xsarm_twist.analysis.sweep import run_sweep

    return run_sweep(model=model).as_dict()


CACHE_ENV = "XSARM_TWIST_CACHE"
"""Environment variable: the folder for cached report parts; ``off`` disables the cache."""


def cache_dir() -> Path | None:
    """The folder of cached report parts (:data:`CACHE_ENV`, else ``$XDG_CACHE_HOME/xsarm_twist`` or
    ``~/.cache/xsarm_twist``); None when the cache is off."""
    import os

    where = os.environ.get(CACHE_ENV, "")
    if where.lower() in ("off", "0", "no", "none"):
        return None
    if where:
        return Path(where)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "xsarm_twist"


def _cache_key(name: str, model: RobotModel) -> str:
    """A digest of everything a cached part depends on: the model's numbers, the package's source
    (every .py file of xsarm_twist: any code change is a new key) and the numeric libraries' versions."""
    import hashlib

    import numpy as np

    import xsarm_twist

    h = hashlib.sha256(name.encode())
    for arr in (model.S_space, model.M_base_ee):
        h.update(np.ascontiguousarray(np.asarray(arr, dtype=float)).tobytes())
    h.update(repr((model.name, tuple(model.joint_names))).encode())
    root = Path(xsarm_twist.__file__).parent
    for f in sorted(root.rglob("*.py")):
        h.update(str(f.relative_to(root)).encode())
        h.update(f.read_bytes())
    try:
        from importlib.metadata import version

        h.update(repr([version(p) for p in ("numpy", "sympy", "scipy", "matplotlib") if _has_dist(p)]).encode())
    except Exception:  # pragma: no cover - metadata of a broken install
        pass
    return h.hexdigest()[:32]


def _has_dist(name: str) -> bool:
    from importlib.metadata import PackageNotFoundError, version

    try:
        version(name)
        return True
    except PackageNotFoundError:
        return False


def _cache_path(name: str, model: RobotModel, suffix: str) -> Path | None:
    folder = cache_dir()
    return None if folder is None else folder / f"{name}-{_cache_key(name, model)}{suffix}"


def _cached(name: str, model: RobotModel, compute):
    """A JSON-able part of the report from the cache, else computed and stored (best effort).

    The closed-form J_s (sympy, ~1.5 s) and the servo-model sweep (~0.5 s) depend only on the model
    and the code, never on the recording: they are computed once per code version.
    """
    import json
    import os

    folder = cache_dir()
    path = _cache_path(name, model, ".json")
    if path is not None and path.is_file():
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            pass
    value = compute()
    if path is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(f".{path.name}.{os.getpid()}")
            tmp.write_text(json.dumps(value), encoding="utf-8")
            os.replace(tmp, path)
            _prune_cache(path)
        except OSError:
            pass
    return value


#: Entries kept per cached part: one per code version, so an old checkout's are still there.
CACHE_KEEP = 4


def _prune_cache(newest: Path, keep: int = CACHE_KEEP) -> None:
    """Remove all but the ``keep`` most recent entries of the part ``newest`` belongs to (its name up
    to the key), and stray temporary files of that part older than an hour: every code version
    writes new entries, and the folder would otherwise only grow."""
    import time

    stem = newest.name.rsplit("-", 1)[0]  # "sweep-png-<key>.png" -> "sweep-png"
    suffix = newest.suffix
    entries = sorted((p for p in newest.parent.glob(f"{stem}-*{suffix}")
                      if p.name.rsplit("-", 1)[0] == stem), key=lambda p: p.stat().st_mtime, reverse=True)
    stale = entries[keep:]
    stale += [p for p in newest.parent.glob(f".{stem}-*") if time.time() - p.stat().st_mtime > 3600]
    for p in stale:
        try:
            p.unlink()
        except OSError:
            pass
