"""``xsarm-twist demo``: the whole course pipeline on the embedded PX100, end to end.

Starts, in one process over real ROS 2: the arm simulator (xs_sdk contract), the state
publisher (robot_state_publisher contract), the twist monitor, the dance commander and the MCAP
recorder; plays the dance with a live progress line; then re-evaluates the recording with the
monitor's estimator and with classroom_timer (the handout's node: a 10 Hz timer, fixed 0.1 s)
and prints both, phase by phase, the table first (for a dance with twist segments also their path
error). DIR becomes a rosbag2 bag folder (run.mcap and metadata.yaml: ros2 bag info/play DIR opens
it) and gets summary.json and report.html with its PNGs (twist, error, contributions,
manipulability, sweep; with twist segments also twist_path and twist_velocity).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from xsarm_twist.commands.common import add_twist_options, doc_description, input_file, output_dir, rate_hz
from xsarm_twist.core import contract

PROFILES = contract.PROFILE_NAMES


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "demo",
        help="run the handout dance on the embedded PX100 and report the twist error",
        description=doc_description(__doc__),
    )
    p.add_argument("--profile", choices=PROFILES, default="hardware",
                   help="simulator profile: the real arm as far as known (default), the Interbotix simulator, "
                        "or ideal integration")
    p.add_argument("--dance", metavar="FILE", type=input_file, default=None, help="dance file (default: dances/handout.yaml)")
    p.add_argument("--fast", action="store_true", help="simulated clock, as fast as the CPU allows (deterministic)")
    p.add_argument("--out", metavar="DIR", type=output_dir, default="runs/demo", help="output folder (default: runs/demo)")
    add_twist_options(p)
    p.add_argument("--rate", type=rate_hz, default=0.0, metavar="HZ", help="joint-state rate (default: the profile's)")
    p.add_argument("--tf-rate", type=rate_hz, default=None, metavar="HZ",
                   help="state publisher cap (default: 20 Hz like robot_state_publisher; the joint-state rate "
                        "for the ideal profile)")
    p.add_argument("--no-report", action="store_true", help="skip the HTML report")
    p.add_argument("--json", action="store_true", help="print summary.json instead of the table")
    p.set_defaults(run=run)
    return p


def run_pipeline(args, progress=None, dance=None, checked=None) -> dict:
    """Run the nodes and record; return facts about the run (path, counts, commander state).

    ``dance`` is the parsed dance and ``checked`` its verdict (:func:`preflight`); None: the
    commander reads ``args.dance`` and checks it.
    """
    from xsarm_twist.core.servo.bank import get_profile
    from xsarm_twist.ros.launch import run_demo

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mcap_path = out / "run.mcap"
    for stale in (mcap_path, out / "metadata.yaml"):  # the recorder writes both anew
        if stale.exists():
            stale.unlink()
    profile = get_profile(args.profile)
    rate = args.rate or profile.rate_hz
    tf_rate = args.tf_rate if args.tf_rate is not None else (rate if args.profile == "ideal" else 20.0)
    metadata = {"profile": args.profile, "estimator": args.estimator, "qdot_source": args.qdot_source,
                "rate_hz": str(rate), "tf_rate_hz": str(tf_rate), "fast": str(args.fast)}
    return run_demo(str(mcap_path), profile=args.profile, rate_hz=float(rate), tf_rate_hz=float(tf_rate),
                    estimator=args.estimator, qdot_source=args.qdot_source, fast=args.fast,
                    dance_file=args.dance, dance=dance, checked=checked, metadata=metadata, progress=progress)


def _fmt(v, unit_scale=1.0, digits=3) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and v != v:
        return "—"
    return f"{v * unit_scale:.{digits}g}"


def format_phase_table(summary: dict) -> str:
    """The per-phase error table, ours beside the classroom baseline."""
    base = {p["name"]: p for p in summary["baseline_classroom"]["phases"]}
    head = (f"{'phase':<12} {'t [s]':>11} {'n':>5} | {'RMS err ω':>10} {'max ω':>9} {'rel ω':>7} "
            f"{'RMS err v':>10} {'max v':>9} {'rel v':>7} | {'classroom_timer rel ω':>21} {'rel v':>7}")
    lines = [head, "-" * len(head)]

    from xsarm_twist.analysis.metrics import format_percent as pct

    rows = [*summary["phases"], summary["overall"]]
    for p in rows:
        b = base.get(p["name"]) if p["name"] != "overall" else summary["baseline_classroom"]
        lines.append(
            f"{p['name']:<12} {p['t_start']:5.2f}–{p['t_end']:5.2f} {p['samples']:>5} | "
            f"{_fmt(p['rms_error_angular']):>10} {_fmt(p['max_error_angular']):>9} {pct(p['relative_error_angular']):>7} "
            f"{_fmt(p['rms_error_linear']):>10} {_fmt(p['max_error_linear']):>9} {pct(p['relative_error_linear']):>7} | "
            f"{pct(b['relative_error_angular']) if b else '—':>21} {pct(b['relative_error_linear']) if b else '—':>7}"
        )
    lines.append("errors in rad/s (ω) and m/s (v), world frame; rel = RMS error / RMS twist")
    lines.append("classroom_timer: the handout's node (10 Hz timer, fixed Δt = 0.1 s) on the same messages")
    rv = summary.get("with_reported_velocities")
    if rv and rv.get("relative_error_angular") is not None:
        lines.append(f"with the joint velocities the servos report instead of the position secant: rel ω "
                     f"{pct(rv['relative_error_angular'])}, rel v {pct(rv['relative_error_linear'])} "
                     f"(their 0.229 rpm resolution)" if summary.get("profile") == "hardware" else
                     f"with the reported joint velocities instead of the position secant: rel ω "
                     f"{pct(rv['relative_error_angular'])}, rel v {pct(rv['relative_error_linear'])}")
    imp = summary.get("improvement_over_classroom") or {}
    if imp.get("angular") and imp.get("linear"):
        lines.append(f"{summary['estimator']} is {imp['angular']:.0f}× (ω) and {imp['linear']:.0f}× (v) "
                     f"more accurate than classroom_timer on the same recording")
    return "\n".join(lines)


def format_twist_table(summary: dict) -> str:
    """The twist segments' block after the phase table: path error RMS and max [mm], pitch error max
    [rad], commanded vs measured gripper-point velocity, and the circle fit of a circular path;
    the empty string when the run had no twist segments."""
    segments = summary.get("twist_segments") or []
    if not segments:
        return ""

    def mm(v):
        return "—" if v is None else f"{1e3 * v:.3f}"

    head = (f"{'twist segment':<14} {'t [s]':>11} {'ticks':>5} | {'RMS path err':>12} {'max':>7} | "
            f"{'max pitch err':>13} | {'RMS v_cmd − v_meas':>18} {'RMS speed':>9}")
    lines = [head, "-" * len(head)]
    for g in segments:
        te = g.get("rms_twist_error") or {}
        lines.append(f"{g['name']:<14} {g['t_start']:5.2f}–{g['t_end']:5.2f} {g['ticks']:>5} | "
                     f"{mm(g['rms_path_error_m']):>12} {mm(g['max_path_error_m']):>7} | "
                     f"{_fmt(g['max_pitch_error_rad']):>13} | {mm(te.get('velocity_m_s')):>18} "
                     f"{mm(g.get('rms_commanded_speed_m_s')):>9}")
    lines.append("path error |p_ref − p| of the gripper point in mm, pitch error in rad (the commander's own, at each "
                 "tick); velocities in mm/s: commanded vs from TF")
    for g in segments:
        c, d, still = g.get("circle"), g.get("desired_circle"), g.get("still_point")
        rec = (g.get("path") or {}).get("recorded") or {}
        if still:
            lines.append(f"{g['name']}: the gripper point held still while the pitch changed: within "
                         f"{still['max_offset_mm']:.3f} mm of its start (RMS {still['rms_offset_mm']:.3f} mm), "
                         f"height p-p {still['height_pp_mm']:.3f} mm")
        elif not (c and d) and rec.get("length_mm") is not None:
            lines.append(f"{g['name']}: recorded path {rec['length_mm']:.1f} mm long, extent "
                         + " × ".join(f"{x:.1f}" for x in rec["extent_mm"])
                         + f" mm, height p-p {rec['height_pp_mm']:.3f} mm, pitch p-p {rec['pitch_pp_rad']:.4f} rad")
        if c and d:
            lines.append(f"{g['name']}: recorded path fits a circle of radius {c['radius_mm']:.2f} mm (desired "
                         f"{d['radius_mm']:.2f} mm), RMS radial {c['rms_radial_mm']:.3f} mm, "
                         f"height p-p {c['height_pp_mm']:.3f} mm, pitch p-p {c['pitch_pp_rad']:.4f} rad, "
                         f"turn {c['turn_rad'] / (2 * 3.141592653589793):.3f}")
    return "\n".join(lines)


def format_filter_flags(flags: dict[str, int]) -> str:
    """How often the safety filter changed a command, rule by rule, in words.

    Example:
        >>> format_filter_flags({"limit": 15})
        '15 commands slowed or stopped near a joint limit (limit)'
        >>> format_filter_flags({})
        'no interventions'
    """
    from xsarm_twist.core.safety import RULE_EFFECTS

    if not flags:
        return "no interventions"
    return "; ".join(f"{n} command{'s' if n != 1 else ''} {RULE_EFFECTS.get(rule, 'changed')} ({rule})"
                     for rule, n in flags.items())


def run(args) -> int:
    from xsarm_twist.ros.launch import local_dds_for_demo

    local_dds_for_demo()

    def progress(phase, elapsed, total, n):
        if not args.json and sys.stderr.isatty():
            print(f"\r  {phase:<12} {elapsed:5.1f}/{total:.1f} s  comparisons {n:5d}", end="", file=sys.stderr,
                  flush=True)

    from xsarm_twist.core.dance import DanceError, DanceRefused

    try:  # a wrong dance file is a wrong argument: one line before any node starts
        checked = preflight(args.dance, args.profile)
    except DanceRefused as exc:  # the verdict the commander would give from the arm's start
        print(f"xsarm-twist demo: the dance was refused: {exc}", file=sys.stderr)
        return 1
    except DanceError as exc:
        print(f"xsarm-twist demo: error: argument --dance: {exc}", file=sys.stderr)
        return 2
    if not args.json:
        print(f"xsarm-twist demo: profile {args.profile}, {'fast (sim clock)' if args.fast else 'real time'}, "
              f"output {args.out}", file=sys.stderr)
    from xsarm_twist.analysis.report import remove_stale_outputs

    remove_stale_outputs(args.out)  # an earlier run's summary, report and figures: the folder gets this run's only
    worker = _start_report_worker(args)
    try:
        return _run(args, progress, worker, checked)
    finally:
        if worker is not None:
            worker.close()


def _start_report_worker(args):
    """The report's helper process, started before the nodes so it works while they run (None: no report)."""
    if args.no_report:
        return None
    try:
        from xsarm_twist.analysis.report import ReportWorker

        return ReportWorker(args.out)
    except Exception:  # no jinja2/matplotlib, or no process to spare: the report is drawn in this process
        return None


def preflight(path=None, profile: str = "hardware"):
    """Parse the demo's dance (default: the handout's) and check it as the commander will: from the
    pose the simulated arm reports at rest in its sleep pose (rounded to encoder ticks where the
    profile's servos report ticks), through its servo ramp (time profile, 300 ms, the mode file's),
    compensated in twist segments unless the profile is ``ideal``.

    Returns:
        The :class:`~xsarm_twist.core.dance.handover.CheckedStart`: the parsed dance (``.dance``)
        and its verdict, which the commander takes instead of a second prediction when it meets
        the same start.

    Raises:
        DanceRefused: the commander would refuse it.
        DanceError: the file is not a valid dance.
    """
    import numpy as np

    from xsarm_twist.core.dance import default_servo, load_dance
    from xsarm_twist.core.dance.handover import check_start
    from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
    from xsarm_twist.core.servo.dynamixel import quantize_position
    from xsarm_twist.core.servo.profiles import get_profile
    from xsarm_twist.resources import data_path

    model = px100_model()
    dance = load_dance(path or data_path("dances", "handout.yaml"), joint_names=model.joint_names)
    q0 = quantize_position(np.asarray(SLEEP_POSITIONS)) if get_profile(profile).quantize else SLEEP_POSITIONS
    checked = check_start(dance, model, q0, servo=default_servo(), compensate_servo=profile != "ideal")
    checked.verdict.raise_if_refused()
    return checked


class _ReportFailed(Exception):
    """The report failed: the message names the part and the error, in one line."""


def _report(analysis, out: Path, worker, overalls):
    """Draw the figures (in the helpers while this process completes the analysis) and write the report.

    Raises:
        _ReportFailed: a part failed; its message names the part.
    """
    from xsarm_twist.analysis.analyze import complete_analysis
    from xsarm_twist.analysis.report import ReportError, start_figures, write_report

    part = "the figures"
    try:
        figures = start_figures(analysis, out, worker)
        part = "the parts that do not depend on the recording (J_s in closed form, the sweep)"
        static = worker.static_parts() if worker is not None else None
        part = "the analysis the report needs (estimator overview, q̇ sources, timing)"
        full = complete_analysis(analysis, static=static, out_dir=out,
                                 overalls=worker.overalls(overalls) if worker is not None else None)
        part = "the report"
        return write_report(full, out, figures=figures)
    except ReportError as exc:
        raise _ReportFailed(f"{exc.part}: {type(exc.cause).__name__}: {exc.cause}") from exc
    except Exception as exc:  # any other failure of a part: one line, and the summary stays
        raise _ReportFailed(f"{part}: {type(exc).__name__}: {exc}") from exc


def _run(args, progress, worker, checked=None) -> int:
    from xsarm_twist.analysis.analyze import summarize_recording
    from xsarm_twist.analysis.recording import RecordingError, read_recording
    from xsarm_twist.core.dance import DanceError

    try:
        facts = run_pipeline(args, progress, checked.dance if checked is not None else None, checked)
    except (DanceError, FileNotFoundError, FileExistsError, ValueError) as exc:
        print(f"\nxsarm-twist demo: error: {exc}", file=sys.stderr)
        return 2
    if sys.stderr.isatty() and not args.json:
        print(file=sys.stderr)
    if facts["commander_state"] == "refused":
        print(f"xsarm-twist demo: the dance was refused: {facts['refusal']}", file=sys.stderr)
        return 1
    if facts.get("lost") or facts.get("transport_lost"):  # a recording with holes gives a table that hides them
        lost = {**facts.get("transport_lost", {}), **facts.get("lost", {})}
        cause = (facts["recording_errors"][0] if facts.get("recording_errors")
                 else "DDS reported them lost on the way to the recorder")
        print(f"xsarm-twist demo: error: the recording lost {sum(lost.values())} messages "
              f"({', '.join(f'{t} {n}' for t, n in lost.items())}): {cause}", file=sys.stderr)
        return 1
    # the other estimators' overview for the report, in a helper while this process makes the table
    overalls = (worker.start_overalls(facts["mcap"], args.estimator, args.qdot_source)
                if worker is not None and args.qdot_source in ("positions", "measured") else None)
    try:
        rec = read_recording(facts["mcap"])
        analysis = summarize_recording(rec, estimator=args.estimator, qdot_source=args.qdot_source,
                                       profile=args.profile)
    except (RecordingError, ValueError) as exc:
        print(f"xsarm-twist demo: error: {exc}", file=sys.stderr)
        return 1
    summary = analysis.summary
    summary["run"] = facts
    out = Path(args.out)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    if not args.json:  # the table first: the report takes a moment more
        print(format_phase_table(summary))
        twist = format_twist_table(summary)
        if twist:
            print("\n" + twist)
        print(f"\nrun: {facts['wall_s']:.2f} s wall, commander {facts['commander_state']}, "
              f"{facts['live_comparisons']} live comparisons; safety filter: {format_filter_flags(facts['filter_flags'])}")
        if facts["stop_events"]:
            print(f"mechanical stops hit: {facts['stop_events']}")
        sys.stdout.flush()
    report_path = None
    if not args.no_report:
        try:
            report_path = _report(analysis, out, worker, overalls)
        except _ReportFailed as exc:
            print(f"xsarm-twist demo: error: the report failed in {exc}; {out / 'summary.json'} is written",
                  file=sys.stderr)
            return 1
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
        return 0
    print(f"wrote {out / 'run.mcap'} and {out / 'summary.json'}" + (f" and {report_path}" if report_path else ""))
    return 0
