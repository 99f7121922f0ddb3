"""``xsarm-twist record``: record a live system's topics to an MCAP file until Ctrl-C or --duration.

Records the twist monitor's topics by default (joint states, joint commands, /tf, /tf_static, the
monitor's outputs and the dance phase), from ``xsarm-twist sim`` or a real Interbotix stack. The
file opens in Foxglove, PlotJuggler and ``ros2 bag``, and ``xsarm-twist`` analyses it.

The file is flushed at least every 0.2 s, so even ``kill -9`` loses no more than that (the file
then has no footer; ``xsarm-twist analyze`` reads it up to its last chunk), and SIGINT, SIGTERM,
SIGHUP (terminal closed) and SIGQUIT all end the recording with the summary and footer written.
A recording that received no message at all ends with exit status 1 and says so.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys

from xsarm_twist.commands.common import add_ros_options, output_file, robot_name, run_seconds


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "record",
        help="record the monitor's topics from a live system to an MCAP file",
        description=__doc__.splitlines()[0].split(": ", 1)[1],
    )
    p.add_argument("--out", metavar="FILE", type=output_file, default=None,
                   help="output file (default: runs/record-<date>-<time>.mcap)")
    p.add_argument("--topics", metavar="TOPIC", nargs="+", default=None,
                   help="topics to record (default: the monitor's topics); a topic outside the default set "
                        "needs a publisher running, to learn its type")
    p.add_argument("--duration", metavar="S", type=run_seconds, default=None,
                   help="stop after this many seconds (default: until Ctrl-C)")
    p.add_argument("--robot", default="px100", type=robot_name,
                   help="robot name: frames ROBOT/..., the arm under /ROBOT unless --ros-args -r __ns:=... (default px100)")
    p.add_argument("--use-sim-time", action="store_true", help="stamp messages with /clock (xsarm-twist sim --fast)")
    p.add_argument("--meta", metavar="KEY=VALUE", action="append", default=[],
                   help="add a key/value pair to the file's metadata (repeatable), e.g. --meta profile=hardware")
    p.add_argument("--json", action="store_true", help="print the message counts as JSON")
    add_ros_options(p)
    p.set_defaults(run=run)
    return p


def _parse_meta(items: list[str]) -> dict[str, str]:
    meta = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--meta wants KEY=VALUE, got {item!r}")
        meta[key] = value
    return meta


def format_counts(counts: dict[str, int]) -> str:
    width = max((len(t) for t in counts), default=5)
    lines = [f"{'topic':<{width}}  messages"]
    lines += [f"{t:<{width}}  {n:8d}" for t, n in counts.items()]
    lines.append(f"{'total':<{width}}  {sum(counts.values()):8d}")
    return "\n".join(lines)


def run(args) -> int:
    from xsarm_twist.ros.launch import ros_parameter_names, run_record

    robot = ros_parameter_names(args.ros_args).get("robot_name") or args.robot  # -p robot_name:= as --robot
    try:
        metadata = {"robot": robot, "source": "xsarm-twist record", **_parse_meta(args.meta)}
    except ValueError as exc:
        print(f"xsarm-twist record: error: {exc}", file=sys.stderr)
        return 2
    if args.duration is not None and not args.duration > 0:
        print(f"xsarm-twist record: error: --duration must be > 0, got {args.duration}", file=sys.stderr)
        return 2
    out = args.out or f"runs/record-{datetime.datetime.now().strftime('%Y%m%d-%H%M%S')}.mcap"

    def progress(elapsed: float, n: int) -> None:
        if not args.json:
            print(f"  {elapsed:6.1f} s  {n:7d} messages", file=sys.stderr)

    if not args.json:
        print(f"xsarm-twist record: writing {out}"
              + (f" for {args.duration:g} s" if args.duration else " until Ctrl-C"), file=sys.stderr)
    # the default topics are those of a monitor in the namespace the ROS arguments give (-r __ns:=/arm1)
    result = run_record(args.ros_args, out, robot=robot, topics=args.topics, metadata=metadata,
                        use_sim_time=bool(args.use_sim_time), duration_s=args.duration, progress=progress)
    code = result.code
    if not result.started:
        if result.error is not None and code:
            return 2
        return code or 1
    counts = result.counts
    if args.json:
        print(json.dumps({"file": out, "counts": counts, "write_errors": result.write_errors}, indent=2))
    else:
        print(format_counts(counts))
        print(f"wrote {out}" + (f" ({result.write_errors} messages could not be written)"
                                if result.write_errors else ""))
    if code == 0 and result.total_messages == 0:
        print(f"xsarm-twist record: error: no messages received on {', '.join(counts)} (is anything publishing "
              f"in ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}?); {out} holds no data", file=sys.stderr)
        return 1
    return code
