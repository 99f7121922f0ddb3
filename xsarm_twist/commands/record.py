"""``xsarm-twist record``: record a live system's topics to a rosbag2 bag folder until Ctrl-C or --duration.

Records the twist monitor's topics by default (joint states, every xs_sdk command topic —
joint_group, joint_single, joint_trajectory —, /tf, /tf_static, robot_description, the monitor's
outputs and the dance phase), from ``xsarm-twist sim`` or a real Interbotix stack. ``--out DIR`` is
the bag folder: it must be new (or an empty directory), and gets ``DIR/<DIR's name>_0.mcap`` and
``metadata.yaml``, as ``ros2 bag record -s mcap -o DIR`` writes them. The folder opens in
``ros2 bag`` (Humble needs ros-humble-rosbag2-storage-mcap), Foxglove and PlotJuggler, and
``xsarm-twist`` analyses it.

``--duration S`` counts S wall-clock seconds from the first message received, not from the start
(DDS discovery takes a while); with it, a recorder that receives nothing for ``--wait`` seconds
stops. The file is flushed at least every 0.2 s, so even ``kill -9`` loses no more than that (the
file then has no footer; ``xsarm-twist analyze`` reads it up to its last chunk), and SIGINT,
SIGTERM, SIGHUP (terminal closed) and SIGQUIT all end the recording with the summary and footer
written. Exit status 1, with a line that says why: no message at all, any message lost (a full
disk: the count per topic, the file holds the rest and its summary says so; or DDS's message-lost
event on the way), or the file deleted while recording.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
from pathlib import Path

from xsarm_twist.commands.common import add_ros_options, new_bag_dir, robot_name, run_seconds

#: How long ``--duration`` waits for the first message by default [s].
DEFAULT_WAIT_S = 10.0


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "record",
        help="record the monitor's topics from a live system to a rosbag2 bag folder (MCAP)",
        description=__doc__.splitlines()[0].split(": ", 1)[1],
    )
    p.add_argument("--out", metavar="DIR", type=new_bag_dir, default=None,
                   help="the bag folder to create; must not exist or be empty (default: runs/record-<date>-<time>)")
    p.add_argument("--topics", metavar="TOPIC", nargs="+", default=None,
                   help="topics to record (default: the monitor's topics); a topic outside the default set "
                        "needs a publisher running, to learn its type")
    p.add_argument("--duration", metavar="S", type=run_seconds, default=None,
                   help="stop this many wall-clock seconds after the first message (default: until Ctrl-C)")
    p.add_argument("--wait", metavar="S", type=run_seconds, default=None,
                   help=f"stop (exit 1) if no message arrives within S s (default: {DEFAULT_WAIT_S:g} s with "
                        "--duration, else wait until Ctrl-C)")
    p.add_argument("--robot", default="px100", type=robot_name,
                   help="robot name: frames ROBOT/..., the arm under /ROBOT unless --ros-args -r __ns:=... (default px100)")
    p.add_argument("--use-sim-time", action="store_true", help="stamp messages with /clock (xsarm-twist sim --fast)")
    p.add_argument("--meta", metavar="KEY=VALUE", action="append", default=[],
                   help="add a key/value pair to the file's metadata (repeatable), e.g. --meta profile=hardware")
    p.add_argument("--json", action="store_true", help="print the message counts (written, lost) as JSON")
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


def format_counts(counts: dict[str, int], lost: dict[str, int] | None = None) -> str:
    """The table of messages per topic; with ``lost``, a column of those not in the file."""
    lost = lost or {}
    width = max((len(t) for t in counts), default=5)
    show_lost = any(lost.values())
    lines = [f"{'topic':<{width}}  messages" + ("      lost" if show_lost else "")]
    lines += [f"{t:<{width}}  {n:8d}" + (f"  {lost.get(t, 0):8d}" if show_lost else "") for t, n in counts.items()]
    lines.append(f"{'total':<{width}}  {sum(counts.values()):8d}" + (f"  {sum(lost.values()):8d}" if show_lost else ""))
    return "\n".join(lines)


def bag_file(folder: str | Path) -> Path:
    """The storage file of a bag folder the recorder creates: ``DIR/<DIR's name>_0.mcap`` (as rosbag2)."""
    folder = Path(folder)
    return folder / f"{folder.resolve().name}_0.mcap"


def run(args) -> int:
    from xsarm_twist.ros.launch import ros_parameter_names, run_record

    robot = ros_parameter_names(args.ros_args).get("robot_name") or args.robot  # -p robot_name:= as --robot
    try:
        metadata = {"robot": robot, "source": "xsarm-twist record", **_parse_meta(args.meta)}
    except ValueError as exc:
        print(f"xsarm-twist record: error: {exc}", file=sys.stderr)
        return 2
    for name in ("duration", "wait"):
        value = getattr(args, name, None)
        if value is not None and not value > 0:
            print(f"xsarm-twist record: error: --{name} must be > 0, got {value}", file=sys.stderr)
            return 2
    folder = Path(args.out or f"runs/record-{datetime.datetime.now().strftime('%Y%m%d-%H%M%S')}")
    try:
        new_bag_dir(str(folder))  # the default folder too; and again now, for a folder made since parsing
    except Exception as exc:
        print(f"xsarm-twist record: error: --out: {exc}", file=sys.stderr)
        return 2
    out = bag_file(folder)
    wait = args.wait if args.wait is not None else (DEFAULT_WAIT_S if args.duration else None)

    def progress(elapsed: float, n: int) -> None:
        if not args.json:
            print(f"  {elapsed:6.1f} s  {n:7d} messages", file=sys.stderr)

    if not args.json:
        print(f"xsarm-twist record: writing {folder}/"
              + (f" for {args.duration:g} s from the first message" if args.duration else " until Ctrl-C"),
              file=sys.stderr)
    # the default topics are those of a monitor in the namespace the ROS arguments give (-r __ns:=/arm1)
    result = run_record(args.ros_args, str(out), robot=robot, topics=args.topics, metadata=metadata,
                        use_sim_time=bool(args.use_sim_time), duration_s=args.duration, wait_s=wait,
                        progress=progress)
    code = result.code
    if not result.started:
        if result.error is not None and code:
            return 2
        return code or 1
    counts, lost = result.counts, result.lost_counts
    total_lost = sum(lost.values())
    if args.json:
        print(json.dumps({"folder": str(folder), "file": str(out), "counts": counts, "lost": lost,
                          "lost_total": total_lost, "lost_in_transport": result.transport_lost,
                          "incompatible_qos": result.incompatible, "errors": result.errors,
                          "duration_s": result.duration_s}, indent=2))
    else:
        print(format_counts(counts, lost))
        if result.finished:
            print(f"wrote {folder}/ ({out.name}, metadata.yaml)")
    for warning in result.warnings:
        print(f"xsarm-twist record: warning: {warning}", file=sys.stderr)
    if result.vanished:
        print(f"xsarm-twist record: error: {out} was deleted while recording; all {total_lost} messages "
              "received are lost", file=sys.stderr)
        return 1
    if total_lost:
        per_topic = ", ".join(f"{t} {n}" for t, n in lost.items() if n)
        cause = result.errors[0] if result.errors else "unknown"
        kept = (f"{out} holds the other {sum(counts.values())} and its summary counts those"
                if result.finished else f"{out} has no summary (read up to its last chunk)")
        print(f"xsarm-twist record: error: lost {total_lost} of {total_lost + sum(counts.values())} messages "
              f"({per_topic}): {cause}; {kept}", file=sys.stderr)
        return 1
    if result.transport_lost:
        per_topic = ", ".join(f"{t} {n}" for t, n in result.transport_lost.items())
        print(f"xsarm-twist record: error: DDS lost {sum(result.transport_lost.values())} messages before they "
              f"reached the recorder ({per_topic}); the bag has a hole there", file=sys.stderr)
        return 1
    if result.errors:
        print(f"xsarm-twist record: error: {'; '.join(result.errors)}", file=sys.stderr)
        return 1
    for topic, policy in result.incompatible.items():
        print(f"xsarm-twist record: warning: {topic}: a publisher's QoS is incompatible ({policy}); "
              "its messages are not in the bag", file=sys.stderr)
    if code == 0 and result.total_messages == 0:
        print(f"xsarm-twist record: error: no messages received on {', '.join(counts)} (is anything publishing "
              f"in ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}?); {folder} holds no data", file=sys.stderr)
        return 1
    return code
