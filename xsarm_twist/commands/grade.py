"""``xsarm-twist grade``: run a student's node on the embedded arm and name each of its pitfalls.

Live: ``xsarm-twist grade [--duration S] [--out DIR] -- COMMAND [ARGS ...]`` starts the embedded
PX100 in velocity mode (the handout's mode file), in real time, on a ROS domain of its own, with
its state publisher and a recorder, then COMMAND in a process group of its own with the same
environment; the node dances the arm itself. The session ends when its commands have been zero
or absent for 2 s after it moved the arm, or after --duration; the node then gets SIGINT, the arm
is watched for 2 s more and everything is stopped. Offline: ``xsarm-twist grade RUN [RUN ...]``
grades bag folders recorded elsewhere (/tf, /tf_static, /px100/joint_states, the commands,
/end_eff_vel and /vel_err); several runs give one row each and a class table (class.csv,
class.json). Each graded run gets grade.json and grade.html; the report card is printed.
Exit 0 when the node ran and was graded (whatever it scored), 1 when it could not be graded, 2 for
a usage error.

Examples::

    xsarm-twist grade -- python3 px100_jac_ex.py
    xsarm-twist grade --duration 30 --out runs/grade -- ros2 run vel_tut px100_jac_ex
    xsarm-twist grade runs/alice runs/bob --out runs/class
    xsarm-twist grade runs/alice --gradescope results.json
"""

from __future__ import annotations

import argparse
import sys

from xsarm_twist.commands.common import bounded_float, output_dir, output_file

PROG = "xsarm-twist grade"
#: Default and largest session length of a live grade [s].
DEFAULT_DURATION_S = 60.0
MAX_DURATION_S = 3600.0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``grade`` subcommand."""
    from xsarm_twist.commands.common import doc_description

    p = subparsers.add_parser(
        "grade",
        help="run a student's node on the embedded arm (-- COMMAND) or grade bag folders, and name its pitfalls",
        description=doc_description(__doc__),
        usage="xsarm-twist grade [-h] [--duration S] [--out DIR] [--json] [--gradescope FILE] "
              "(RUN [RUN ...] | -- COMMAND [ARGS ...])",
    )
    p.add_argument("recordings", nargs="*", metavar="RUN", help="bag folders (or .mcap files) to grade offline")
    p.add_argument("--duration", type=bounded_float(0.0, MAX_DURATION_S, "s"), default=DEFAULT_DURATION_S,
                   metavar="S", help=f"live: longest session [s] (default {DEFAULT_DURATION_S:g})")
    p.add_argument("--out", type=output_dir, default=None, metavar="DIR",
                   help="where grade.json, grade.html (and, live, the session's bag) go (default: live runs/grade, "
                        "offline RUN/grade, for several runs <their common folder>/grade)")
    p.add_argument("--json", action="store_true", help="print grade.json (or, for several runs, class.json)")
    p.add_argument("--gradescope", type=output_file, default=None, metavar="FILE",
                   help="also write a Gradescope autograder results.json (one test per output and per pitfall)")
    p.add_argument("--no-html", action="store_true", help="no grade.html")
    p.set_defaults(run=run, node_command=None)
    return p


def _err(text: str) -> None:
    print(f"{PROG}: error: {text}", file=sys.stderr, flush=True)


def _say(text: str) -> None:
    print(f"{PROG}: {text}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    command = args.node_command
    if command is not None and args.recordings:
        _err("give either bag folders (RUN ...) or a node to run (-- COMMAND ...), not both")
        return 2
    if command is None and not args.recordings:
        _err("nothing to grade: give bag folders (RUN ...) or a node to run after -- (-- COMMAND ...)")
        return 2
    if command is not None and not command:
        _err("no COMMAND after --")
        return 2
    if command is not None:
        return _live(args, command)
    return _offline(args)


# ------------------------------------------------------------------------------------ offline
def _write(args, out, grade: dict, label: str) -> None:
    import json

    from xsarm_twist.analysis.grading.html import write_grade_html

    out.mkdir(parents=True, exist_ok=True)
    record = {k: v for k, v in grade.items() if k != "series"}
    if not args.no_html:
        record["html"] = str(write_grade_html(grade, out, title=f"Grade: {label}"))
    (out / "grade.json").write_text(json.dumps(record, indent=2, default=float, ensure_ascii=False) + "\n")
    grade.clear()
    grade.update(record)


def _grade_one(path, interrupted_ns=None) -> dict:
    from xsarm_twist.analysis.grading.grade import grade_recording
    from xsarm_twist.analysis.recording import read_recording

    rec = read_recording(path, require=("joint_states", "tf"))
    return grade_recording(rec, interrupted_ns=interrupted_ns, with_series=True)


def _gradescope(args, grade, reason=None) -> None:
    if args.gradescope:
        import json
        from pathlib import Path

        from xsarm_twist.analysis.grading.card import gradescope_results

        Path(args.gradescope).write_text(json.dumps(gradescope_results(grade, reason), indent=2,
                                                    ensure_ascii=False) + "\n")


def _offline(args) -> int:
    import json
    import os
    from pathlib import Path

    from xsarm_twist.analysis.grading.card import class_csv, class_rows, format_card, format_class
    from xsarm_twist.analysis.grading.inputs import GradeError
    from xsarm_twist.analysis.recording import RecordingError
    from xsarm_twist.core.bag_metadata import BagError, resolve_recordings

    for given in args.recordings:
        if not Path(given).exists():
            _err(f"argument RUN: {given}: no such file or folder")
            return 2
    try:
        inputs = resolve_recordings(args.recordings)
    except BagError as exc:
        _err(str(exc))
        return 1
    if args.out:
        out = Path(args.out)
    elif len(inputs) == 1:
        inp = inputs[0]
        out = (inp.bag if inp.bag is not None else inp.mcap.parent) / "grade"
    else:
        homes = [str((i.bag.parent if i.bag is not None else i.mcap.parent).resolve()) for i in inputs]
        out = Path(os.path.commonpath(homes)) / "grade"
    results = []
    seen: dict[str, int] = {}
    for inp in inputs:
        label = inp.label
        folder_name = label.replace("/", "_").removesuffix(".mcap") or "run"
        seen[folder_name] = seen.get(folder_name, 0) + 1
        if seen[folder_name] > 1:
            folder_name += f"-{seen[folder_name]}"
        folder = out if len(inputs) == 1 else out / folder_name
        try:
            grade = _grade_one(inp.mcap)
        except (RecordingError, GradeError) as exc:
            _err(f"{label}: cannot be graded: {exc}")
            results.append((label, None, str(exc)))
            continue
        except OSError as exc:
            _err(f"{label}: {exc.strerror or exc}")
            results.append((label, None, str(exc.strerror or exc)))
            continue
        try:
            _write(args, folder, grade, label)
        except OSError as exc:
            _err(f"cannot write {folder}: {exc.strerror or exc}")
            return 1
        results.append((label, grade, None))
    if len(inputs) == 1:
        label, grade, reason = results[0]
        _gradescope(args, grade, reason)
        if grade is None:
            return 1
        if args.json:
            print(json.dumps(grade, indent=2, default=float, ensure_ascii=False))
        else:
            print(format_card(grade, label))
            print(f"\nwrote {out / 'grade.json'}" + (f" and {grade['html']}" if grade.get("html") else ""))
        return 0
    rows = class_rows(results)
    out.mkdir(parents=True, exist_ok=True)
    (out / "class.csv").write_text(class_csv(rows))
    table = {"runs": rows, "graded": sum(r["status"] == "graded" for r in rows), "not_graded":
             sum(r["status"] != "graded" for r in rows)}
    (out / "class.json").write_text(json.dumps(table, indent=2, default=float, ensure_ascii=False) + "\n")
    if args.gradescope:
        _err("--gradescope grades one submission: give one RUN")
        return 2
    if args.json:
        print(json.dumps(table, indent=2, default=float, ensure_ascii=False))
    else:
        print(format_class(rows))
        print(f"\nwrote {out / 'class.csv'}, {out / 'class.json'} and one folder per run under {out}")
    return 0 if table["graded"] else 1


# ------------------------------------------------------------------------------------ live
def _live(args, command: list[str]) -> int:
    import json
    from pathlib import Path

    from xsarm_twist.analysis.grading.card import format_card
    from xsarm_twist.analysis.grading.inputs import GradeError
    from xsarm_twist.analysis.recording import RecordingError
    from xsarm_twist.ros.launch import run_grade_session

    out = Path(args.out or "runs/grade")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _err(f"cannot create {out}: {exc.strerror or exc}")
        return 2
    if not args.json:
        _say(f"embedded PX100 (velocity mode, real time), then: {' '.join(command)}; session at most "
             f"{args.duration:g} s, bag in {out}")
    session = run_grade_session(command, out, duration_s=args.duration,
                                progress=None if args.json else _say)
    (out / "session.json").write_text(json.dumps(session.as_dict(), indent=2, default=float) + "\n")
    if session.verdict is not None:  # could not be graded: say why
        _err(session.verdict)
        for line in session.stderr_tail:
            print(f"  | {line}", file=sys.stderr)
        _gradescope(args, None, session.verdict)
        return 1
    try:
        grade = _grade_one(out, interrupted_ns=session.interrupted_ns)
    except (RecordingError, GradeError) as exc:
        _err(f"cannot be graded: {exc}")
        _gradescope(args, None, str(exc))
        return 1
    grade["session"] = session.as_dict()
    _write(args, out, grade, " ".join(command))
    _gradescope(args, grade)
    if args.json:
        print(json.dumps(grade, indent=2, default=float, ensure_ascii=False))
    else:
        print(format_card(grade, " ".join(command)))
        print(f"\nwrote {out / 'grade.json'}" + (f", {grade['html']}" if grade.get("html") else "") +
              f" and the session's bag in {out}")
    return 0
