"""``xsarm-twist analyze RUN.mcap``: re-evaluate a recording with every estimator and write the report.

Reads a recording of ours or any MCAP file holding /px100/joint_states and /tf (/tf_static), e.g.
`ros2 bag record -s mcap /px100/joint_states /tf /tf_static` on the real arm. Recomputes the
twist from TF with every estimator and the classroom 10 Hz-timer baseline, and the Jacobian
twist J_s(q) qdot at the same instants; splits the error by dance phase when the phase topic is
present; writes DIR/summary.json (the demo's contract plus an estimators block) and
DIR/report.html with its PNGs.

Examples::

    xsarm-twist analyze runs/demo/run.mcap --out runs/analysis
    xsarm-twist analyze rosbag2_2026_01_01/rosbag2_2026_01_01_0.mcap --json
    xsarm-twist analyze run.mcap --estimator central --qdot-source measured --animation
"""

from __future__ import annotations

import argparse
import sys

from xsarm_twist.commands.common import add_twist_options, output_dir

PROG = "xsarm-twist analyze"


def _capitalized(text: str) -> str:
    return text[:1].upper() + text[1:]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``analyze`` subcommand."""
    p = subparsers.add_parser(
        "analyze",
        help="re-evaluate a recording (MCAP) with every estimator; summary.json and report.html",
        description=_capitalized(" ".join(" ".join(__doc__.split("\n\n")[:2]).split(": ", 1)[1].split())),
    )
    p.add_argument("recording", metavar="RUN.mcap", help="the MCAP file")
    p.add_argument("--out", metavar="DIR", type=output_dir, default=None,
                   help="output folder (default: <folder of RUN.mcap>/analysis)")
    add_twist_options(p, from_recording=True)
    p.add_argument("--profile", default=None, help="label for summary.json's profile (default: the recording's)")
    p.add_argument("--animation", action="store_true", help="also render the arm as an animated GIF (a few s)")
    p.add_argument("--animation-frames", type=int, default=120, metavar="N",
                   help="frames of the animation, 2..120 (default 120)")
    p.add_argument("--no-report", action="store_true", help="only summary.json, no report or plots")
    p.add_argument("--json", action="store_true", help="print summary.json instead of the table")
    p.set_defaults(run=run)
    return p


def _say(args, text: str) -> None:
    print(f"{PROG}: {text}", file=sys.stderr, flush=True)


def format_estimators(summary: dict) -> str:
    """One line per estimator: overall RMS and relative errors."""
    lines = ["", "every estimator on the same messages (overall):",
             f"  {'estimator':<17} {'n':>5} {'RMS err ω':>10} {'rel ω':>8} {'RMS err v':>10} {'rel v':>8}"]

    from xsarm_twist.analysis.metrics import format_percent as pct

    for name, o in summary.get("estimators", {}).items():
        lines.append(f"  {name:<17} {o['samples']:>5} {o['rms_error_angular']:>10.3g} "
                     f"{pct(o['relative_error_angular']):>8} {o['rms_error_linear']:>10.3g} "
                     f"{pct(o['relative_error_linear']):>8}")
    t = summary.get("timing") or {}
    js, tf, cw = t.get("joint_states"), t.get("tf"), t.get("classroom_window")
    if js and tf:
        lines.append(f"  joint states {js['rate_hz']:.1f} Hz, TF {tf['rate_hz']:.1f} Hz (median dt "
                     f"{1e3 * tf['median_dt']:.1f} ms)" + (f"; a 0.1 s timer would scale the twist by "
                                                          f"×{cw['min']:.2f}…×{cw['max']:.2f}" if cw else ""))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from xsarm_twist.analysis.analyze import analyze_recording
    from xsarm_twist.analysis.recording import RecordingError, read_recording
    from xsarm_twist.commands.demo import format_table

    if not 2 <= args.animation_frames <= 120:
        print(f"{PROG}: error: --animation-frames must be in 2..120, got {args.animation_frames}", file=sys.stderr)
        return 2
    path = Path(args.recording)
    if not path.is_file():  # a wrong argument (exit 2); an unreadable recording is exit 1
        print(f"{PROG}: error: argument RUN.mcap: {path}: {'is a directory' if path.is_dir() else 'no such file'}",
              file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else path.parent / "analysis"
    if not args.json:
        _say(args, f"reading {path}")
    try:
        rec = read_recording(path, require=("joint_states", "tf"))
    except RecordingError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"{PROG}: error: {path}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    for w in rec.warnings:
        print(f"{PROG}: warning: {w}", file=sys.stderr)
    if not args.json:
        _say(args, f"{len(rec.joint_states)} joint states, {len(rec.tf)} TF messages, {len(rec.phases)} phase events; "
                   "replaying every estimator")
    try:
        analysis = analyze_recording(rec, args.estimator, args.qdot_source, args.profile)
    except (RecordingError, ValueError, KeyError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    summary = analysis.summary
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # the default, next to the recording, may not be writable
        print(f"{PROG}: error: cannot create {out}: {exc.strerror or exc} (choose another with --out)",
              file=sys.stderr)
        return 2
    report = None
    animation = None
    if args.animation:
        from xsarm_twist.analysis.animation import animate_series

        if not args.json:
            _say(args, "rendering the animation")
        animation = animate_series(analysis.series[summary["estimator"]], out / "animation.gif",
                                   phases=rec.phases, origin_ns=rec.origin_ns, max_frames=args.animation_frames)
        summary["animation"] = str(animation)
    if not args.no_report:
        from xsarm_twist.analysis.report import write_report

        if not args.json:
            _say(args, "plots and report")
        report = write_report(rec, summary, analysis.series, out, animation=animation)
        summary["report"] = str(report)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    if args.json:
        print(json.dumps(summary, indent=2, default=float))
        return 0
    print(format_table(summary))
    print(format_estimators(summary))
    print(f"\nwrote {out / 'summary.json'}" + (f" and {report}" if report else ""))
    return 0
