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
import importlib
import json
import os
import sys
import time

from xsarm_twist.commands.common import (
    add_ros_options,
    node_parameters,
    output_file,
    robot_name,
    ros_parameter_names,
    run_seconds,
)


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


def _message_class(type_name: str) -> type:
    """``pkg/msg/Type`` → the generated Python class."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def resolve_topics(node, wanted: list[str], known: dict[str, type], timeout_s: float = 3.0) -> dict[str, type]:
    """Topic → message class for ``wanted``: from ``known``, else from the ROS graph.

    Raises:
        ValueError: A topic not in ``known`` has no publisher within ``timeout_s``, or several types.
    """
    out = {t: known[t] for t in wanted if t in known}
    pending = [t for t in wanted if t not in known]
    deadline = time.monotonic() + timeout_s
    while pending:
        graph = dict(node.get_topic_names_and_types())
        for topic in list(pending):
            types = graph.get(topic)
            if types:
                if len(types) > 1:
                    raise ValueError(f"{topic} is published with several types: {types}")
                out[topic] = _message_class(types[0])
                pending.remove(topic)
        if pending and time.monotonic() > deadline:
            raise ValueError(
                f"cannot learn the type of {pending}: no publisher seen within {timeout_s:.0f} s "
                f"(known without a publisher: {sorted(known)})"
            )
        if pending:
            time.sleep(0.1)
    return {t: out[t] for t in wanted}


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
    import rclpy
    from rclpy.clock import Clock, ClockType

    from xsarm_twist.ros.node_utils import run_node
    from xsarm_twist.ros.recorder import RecorderNode, default_topics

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
    state = {"recorder": None, "error": None}

    def make_node():
        # the probe learns the namespace the ROS arguments give (-r __ns:=/arm1): the default topics
        # are those of a monitor in that namespace
        probe = rclpy.create_node("xsarm_twist_record_probe")
        try:
            known = default_topics(robot, probe.get_namespace())
            topics = known
            if args.topics:
                topics = resolve_topics(probe, args.topics, known)
        except ValueError as exc:
            state["error"] = str(exc)
            raise
        finally:
            probe.destroy_node()
        params = node_parameters(args, use_sim_time=bool(args.use_sim_time))
        node = RecorderNode(out, topics, metadata=metadata, parameter_overrides=params)
        state["recorder"] = node
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        t0 = time.monotonic()

        def progress():
            if not args.json:
                print(f"  {time.monotonic() - t0:6.1f} s  {node.total_messages():7d} messages", file=sys.stderr)

        node.create_timer(5.0, progress, clock=wall)
        if args.duration is not None:
            # Wall clock: --duration means seconds of recording, also when stamps follow /clock.
            node.create_timer(args.duration, lambda: setattr(node, "finished", True), clock=wall)
        return node

    if not args.json:
        print(f"xsarm-twist record: writing {out}"
              + (f" for {args.duration:g} s" if args.duration else " until Ctrl-C"), file=sys.stderr)
    # every stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) ends the spin; close() writes the footer
    code = run_node(make_node, args=args.ros_args, on_exit=lambda node: node.close())
    recorder = state["recorder"]
    if recorder is None:
        if state["error"] is not None and code:
            return 2
        return code or 1
    counts = dict(recorder.message_counts)
    if args.json:
        print(json.dumps({"file": out, "counts": counts, "write_errors": recorder.write_errors}, indent=2))
    else:
        print(format_counts(counts))
        print(f"wrote {out}" + (f" ({recorder.write_errors} messages could not be written)"
                                if recorder.write_errors else ""))
    if code == 0 and recorder.total_messages() == 0:
        print(f"xsarm-twist record: error: no messages received on {', '.join(counts)} (is anything publishing "
              f"in ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}?); {out} holds no data", file=sys.stderr)
        return 1
    return code
