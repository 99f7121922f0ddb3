"""``xsarm-twist analyze RUN [RUN ...]``: re-evaluate recordings with every estimator and write the report.

Reads rosbag2 bag folders (what `ros2 bag record -s mcap` writes, and the demo's output folder)
or MCAP files holding /px100/joint_states and /tf (/tf_static), e.g. `ros2 bag record -s mcap
/px100/joint_states /tf /tf_static` on the real arm. Recomputes the twist from TF with every
estimator and the classroom_timer baseline (the handout's 10 Hz timer node), and the Jacobian
twist J_s(q) qdot at the same instants; splits the error by dance phase when the phase topic is
present; writes DIR/summary.json (the demo's contract plus an estimators block) and
DIR/report.html with its PNGs. Given several runs, it analyses each into DIR/<run>/ and prints
one row per run plus the aggregate over all of them (DIR/runs.json).

Examples::

    xsarm-twist analyze runs/demo --out runs/analysis
    xsarm-twist analyze rosbag2_2026_01_01 --json
    xsarm-twist analyze run.mcap --estimator central --qdot-source measured --animation
    xsarm-twist analyze runs/a runs/b runs/c.mcap --no-report
"""

from __future__ import annotations

import argparse
import sys

from xsarm_twist.commands.common import add_twist_options, doc_description, output_dir

PROG = "xsarm-twist analyze"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``analyze`` subcommand."""
    p = subparsers.add_parser(
        "analyze",
        help="re-evaluate recordings (bag folders or MCAP files) with every estimator; summary.json and report.html",
        description=doc_description(__doc__),
    )
    p.add_argument("recordings", nargs="+", metavar="RUN",
                   help="a rosbag2 bag folder (metadata.yaml beside .mcap storage), an .mcap file, or several of "
                        "either")
    p.add_argument("--out", metavar="DIR", type=output_dir, default=None,
                   help="output folder (default: RUN/analysis for a bag folder, <folder of RUN.mcap>/analysis for a "
                        "file; for several runs <their common folder>/analysis, one subfolder per run)")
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


class _Failed(Exception):
    """A run that cannot be analysed: the one-line message is already printed; ``code`` is the exit
    status (1: the recording could not be read or analysed; 2: a wrong argument or output place)."""

    def __init__(self, code: int = 1):
        super().__init__(code)
        self.code = code


def _analyze_one(args, inp, out, quiet: bool) -> tuple[dict, object]:
    """Read, analyse and write one run into ``out``; return (summary, report path or None)."""
    import json

    from xsarm_twist.analysis.analyze import analyze_recording
    from xsarm_twist.analysis.recording import RecordingError, read_recording

    path = inp.mcap
    if not quiet:
        _say(args, f"reading {path}")
    try:
        rec = read_recording(path, require=("joint_states", "tf"))
    except RecordingError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        raise _Failed from None
    except OSError as exc:
        print(f"{PROG}: error: {path}: {exc.strerror or exc}", file=sys.stderr)
        raise _Failed from None
    for w in rec.warnings:
        print(f"{PROG}: warning: {w}", file=sys.stderr)
    if not quiet:
        _say(args, f"{len(rec.joint_states)} joint states, {len(rec.tf)} TF messages, {len(rec.phases)} phase events; "
                   "replaying every estimator")
    try:
        analysis = analyze_recording(rec, args.estimator, args.qdot_source, args.profile)
    except (RecordingError, ValueError, KeyError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        raise _Failed from None
    summary = analysis.summary
    if inp.bag is not None:
        summary["bag"] = str(inp.bag)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # the default, next to the recording, may not be writable
        print(f"{PROG}: error: cannot create {out}: {exc.strerror or exc} (choose another with --out)",
              file=sys.stderr)
        raise _Failed(2) from None
    from xsarm_twist.analysis.report import remove_stale_outputs

    remove_stale_outputs(out)  # the folder holds this run's files only
    report = None
    animation = None
    # the summary first: an animation or a report that fails leaves it
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    if args.animation:
        from xsarm_twist.analysis.animation import animate_series

        if not quiet:
            _say(args, "rendering the animation")
        try:
            animation = animate_series(analysis.series[summary["estimator"]], out / "animation.gif",
                                       phases=rec.phases, origin_ns=rec.origin_ns, max_frames=args.animation_frames)
        except Exception as exc:
            print(f"{PROG}: error: the animation failed: {type(exc).__name__}: {exc} ({out / 'summary.json'} is "
                  "written)", file=sys.stderr)
            raise _Failed from None
        summary["animation"] = str(animation)
        (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    if not args.no_report:
        if not quiet:
            _say(args, "plots and report")
        report = _report(analysis, out, animation)
        summary["report"] = str(report)
        (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    return summary, report


def _report(analysis, out, animation):
    """Draw the figures and write ``out/report.html``; a part that fails is one line naming it (the
    summary is already written) and :class:`_Failed`."""
    from xsarm_twist.analysis.analyze import complete_analysis
    from xsarm_twist.analysis.report import ReportError, start_figures, write_report

    part = "the figures"
    try:
        figures = start_figures(analysis, out)
        part = "the analysis the report needs (estimator overview, q̇ sources, timing, equations, sweep)"
        full = complete_analysis(analysis, out_dir=out)
        part = "the report"
        return write_report(full, out, animation=animation, figures=figures)
    except ReportError as exc:
        part, cause = exc.part, exc.cause
    except Exception as exc:  # any other failure of a part: still one line, and the summary stays
        cause = exc
    print(f"{PROG}: error: the report failed in {part}: {type(cause).__name__}: {cause} "
          f"({out / 'summary.json'} is written)", file=sys.stderr)
    raise _Failed from None


def _default_out(inputs):
    import os
    from pathlib import Path

    if len(inputs) == 1:
        inp = inputs[0]
        return (inp.bag if inp.bag is not None else inp.mcap.parent) / "analysis"
    homes = [str((i.bag.parent if i.bag is not None else i.mcap.parent).resolve()) for i in inputs]
    return Path(os.path.commonpath(homes)) / "analysis"


def _run_folders(inputs) -> list[str]:
    names, seen = [], {}
    for inp in inputs:
        base = inp.label.replace("/", "_").removesuffix(".mcap") or "run"
        k = seen.get(base, 0) + 1
        seen[base] = k
        names.append(base if k == 1 else f"{base}-{k}")
    return names


def format_runs(rows: list[dict], aggregate: dict, aggregate_timer: dict) -> str:
    """One line per run and one for the aggregate: ours and classroom_timer, relative and absolute."""
    from xsarm_twist.analysis.metrics import format_percent as pct

    def g(x):
        return "—" if x is None else f"{x:.3g}"

    head = (f"{'run':<24} {'estimator':<16} {'n':>5} | {'RMS err ω':>10} {'rel ω':>8} {'RMS err v':>10} {'rel v':>8} "
            f"| {'classroom_timer rel ω':>21} {'rel v':>8}")
    lines = [head, "-" * len(head)]
    for r in [*rows, {"label": "all runs (pooled)", "estimator": rows[0]["estimator"] if len({x["estimator"] for x in rows}) == 1 else "mixed",
                      "overall": aggregate, "classroom_timer": aggregate_timer}]:
        o, b = r["overall"], r["classroom_timer"]
        lines.append(f"{r['label'][:24]:<24} {r['estimator'][:16]:<16} {o['samples']:>5} | "
                     f"{g(o['rms_error_angular']):>10} {pct(o['relative_error_angular']):>8} "
                     f"{g(o['rms_error_linear']):>10} {pct(o['relative_error_linear']):>8} | "
                     f"{pct(b.get('relative_error_angular')):>21} {pct(b.get('relative_error_linear')):>8}")
    lines.append("errors in rad/s (ω) and m/s (v), world frame; rel = RMS error / RMS twist; the pooled row treats "
                 "all comparisons as one series")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from xsarm_twist.analysis.analyze import pooled_overall
    from xsarm_twist.commands.demo import format_phase_table, format_twist_table
    from xsarm_twist.core.bag_metadata import BagError, resolve_recordings

    if not 2 <= args.animation_frames <= 120:
        print(f"{PROG}: error: --animation-frames must be in 2..120, got {args.animation_frames}", file=sys.stderr)
        return 2
    for given in args.recordings:  # a wrong argument (exit 2); an unreadable recording is exit 1
        if not Path(given).exists():
            print(f"{PROG}: error: argument RUN: {given}: no such file or folder", file=sys.stderr)
            return 2
    try:
        inputs = resolve_recordings(args.recordings)
    except BagError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    out = Path(args.out) if args.out else _default_out(inputs)
    if len(inputs) == 1:
        try:
            summary, report = _analyze_one(args, inputs[0], out, quiet=args.json)
        except _Failed as exc:
            return exc.code
        if args.json:
            print(json.dumps(summary, indent=2, default=float))
            return 0
        print(format_phase_table(summary))
        twist = format_twist_table(summary)
        if twist:
            print("\n" + twist)
        print(format_estimators(summary))
        print(f"\nwrote {out / 'summary.json'}" + (f" and {report}" if report else ""))
        return 0

    rows, failed = [], 0
    for inp, folder in zip(inputs, _run_folders(inputs)):
        try:
            summary, report = _analyze_one(args, inp, out / folder, quiet=True)
        except _Failed:
            failed += 1
            continue
        if not args.json:
            _say(args, f"{inp.label}: {summary['overall']['samples']} comparisons -> {out / folder}")
        timer = {k: v for k, v in summary["baseline_classroom"].items() if k != "phases"}
        rows.append({"label": inp.label, "source": str(inp.mcap), "estimator": summary["estimator"],
                     "out": str(out / folder), "overall": summary["overall"], "classroom_timer": timer})
    if not rows:
        print(f"{PROG}: error: none of the {len(inputs)} runs could be analysed", file=sys.stderr)
        return 1
    result = {"runs": rows,
              "aggregate": pooled_overall([r["overall"] for r in rows]),
              "aggregate_classroom_timer": pooled_overall([r["classroom_timer"] for r in rows], "classroom_timer"),
              "failed": failed}
    out.mkdir(parents=True, exist_ok=True)
    (out / "runs.json").write_text(json.dumps(result, indent=2, default=float) + "\n")
    if args.json:
        print(json.dumps(result, indent=2, default=float))
    else:
        print(format_runs(rows, result["aggregate"], result["aggregate_classroom_timer"]))
        print(f"\nwrote {out / 'runs.json'} and one folder per run under {out}")
    if failed:
        print(f"{PROG}: error: {failed} of the {len(inputs)} runs could not be analysed (see above)", file=sys.stderr)
        return 1
    return 0
