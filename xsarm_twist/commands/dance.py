"""``xsarm-twist dance [FILE]``: the dance commander node alone, against whatever arm is running.

Validates the dance from the arm's current joint state and refuses it before any motion if it
would cross a limit; plays it in velocity mode behind the safety filter; always ends with zero
velocity (end, Ctrl-C, Ctrl-Z, SIGTERM, error). On the real arm the ``arm`` group must be in velocity mode:
start ``xsarm_control`` with ``mode_configs:=`` our ``config/modes_velocity.yaml``, or pass
``--switch-modes``.
"""

from __future__ import annotations

import argparse

from xsarm_twist.commands.common import add_ros_options, bounded_float, robot_name
from xsarm_twist.core.contract import LIMIT_MARGIN_RAD


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("dance", help="run the safe dance commander node",
                              description=__doc__.splitlines()[0].split(": ", 1)[1])
    p.add_argument("file", nargs="?", default="", help="dance file (default: the handout's dance)")
    p.add_argument("--switch-modes", action="store_true",
                   help="switch the arm group to velocity mode first, and back to position at the end")
    p.add_argument("--margin", type=bounded_float(0.0, 1.0, "rad", lo_open=False), default=LIMIT_MARGIN_RAD,
                   metavar="RAD", help=f"joint-limit margin (default {LIMIT_MARGIN_RAD:g} rad)")
    p.add_argument("--robot", default="px100", type=robot_name,
                   help="robot name: frames ROBOT/..., the arm under /ROBOT unless --ros-args -r __ns:=... (default px100)")
    p.add_argument("--use-sim-time", action="store_true", help="follow /clock (with xsarm-twist sim --fast)")
    p.add_argument("--profile-acceleration", type=int, default=None, metavar="MS",
                   help="with --check: the arm's time-profile Profile_Acceleration [ms] (default: xs_sdk's, 300)")
    p.add_argument("--check", action="store_true",
                   help="only validate the file and predict from the sleep pose; no ROS, no motion")
    add_ros_options(p)
    p.set_defaults(run=run)
    return p


def run(args) -> int:
    import math
    import sys

    from xsarm_twist.core.dance import check_dance_on_arm, default_servo, load_dance
    from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
    from xsarm_twist.resources import data_path

    path = args.file or str(data_path("dances", "handout.yaml"))
    if not (math.isfinite(args.margin) and args.margin >= 0):
        print(f"xsarm-twist dance: --margin must be a finite number >= 0 [rad], got {args.margin}", file=sys.stderr)
        return 2
    try:
        m = px100_model()
        dance = load_dance(path, joint_names=m.joint_names)
        if args.check:
            # the node's own check (the one there is): same prediction and rules; the servo ramp
            # the node would read from the arm is xs_sdk's time profile, 300 ms by default
            servo = default_servo(args.profile_acceleration)
            check_dance_on_arm(dance, m, SLEEP_POSITIONS, margin=args.margin, servo=servo).raise_if_refused()
            print(f"{path}: '{dance.name}', {dance.duration:.2f} s, {len(dance.segments)} segments: "
                  f"safe from the sleep pose (time profile, Profile_Acceleration {servo.profile_acceleration} ms)")
            return 0
    except ValueError as exc:  # a DanceError (bad file, refused) or a bad --profile-acceleration
        print(f"xsarm-twist dance: {exc}", file=sys.stderr)
        return 2
    from xsarm_twist.ros.launch import run_dance

    # the parsed dance goes to the node; dance_file only names it in the node's log
    return run_dance(args.ros_args, model=m, dance=dance, dance_file=path, switch_modes=bool(args.switch_modes),
                     limit_margin=float(args.margin), robot_name=args.robot, use_sim_time=bool(args.use_sim_time))
