"""``xsarm-twist sim``: the embedded PX100 (arm node + state publisher) until Ctrl-C.

Serves the ``xs_sdk`` contract in namespace ``/px100`` and ``/tf``, ``/tf_static`` like
``robot_state_publisher``, so any ROS 2 client (the monitor, the commander, your own node,
``ros2 topic echo`` in a ROS installation) can use it in place of the Interbotix stack.
``--robot arm1`` serves ``/arm1/...`` with frames ``arm1/...``: several arms side by side.
"""

from __future__ import annotations

import argparse
import os
import sys

from xsarm_twist.commands.common import add_ros_options, bounded_float, rate_hz, robot_name, run_seconds
from xsarm_twist.core import contract


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sim",
        help="run the embedded PX100 simulator (xs_sdk + robot_state_publisher contracts)",
        description=__doc__.splitlines()[0].split(": ", 1)[1] + " " + " ".join(__doc__.splitlines()[2:5]),
    )
    p.add_argument("--profile", choices=contract.PROFILE_NAMES, default="hardware",
                   help="servo model profile (default: hardware)")
    p.add_argument("--fast", action="store_true",
                   help="drive /clock faster than real time (clients must use use_sim_time)")
    p.add_argument("--rate", type=rate_hz, default=0.0, metavar="HZ", help="joint-state rate (default: the profile's)")
    p.add_argument("--tf-rate", type=rate_hz, default=20.0, metavar="HZ",
                   help="state publisher cap, like robot_state_publisher's publish_frequency (default 20)")
    p.add_argument("--mode-config", metavar="FILE", default="",
                   help="Interbotix mode config (default: config/modes_velocity.yaml)")
    p.add_argument("--motor-config", metavar="FILE", default="", help="Interbotix motor config (default: config/px100.yaml)")
    p.add_argument("--duration", type=run_seconds, default=None, metavar="S", help="stop after S seconds (default: Ctrl-C)")
    p.add_argument("--robot", default="px100", type=robot_name,
                   help="robot name: namespace /ROBOT and frames ROBOT/... (default px100)")
    p.add_argument("--command-timeout", type=bounded_float(0.0, 60.0, "s", lo_open=False),
                   default=contract.ARM_COMMAND_TIMEOUT_S, metavar="S",
                   help="zero a velocity goal that no command renewed for S seconds; 0 = never, as the real "
                        f"servo (default {contract.ARM_COMMAND_TIMEOUT_S:g}: what bounds a stalled commander)")
    add_ros_options(p)
    p.set_defaults(run=run)
    return p


def _one_line(exc: BaseException, limit: int = 400) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def run(args) -> int:
    from xsarm_twist.ros.launch import ros_parameter_names, run_sim
    from xsarm_twist.ros.node_utils import check_robot_name
    from xsarm_twist.sim.configs import load_mode_config, load_motor_config

    # Read the config files before ROS starts: a wrong file is one line and exit status 2.
    for option, path, load in (("--mode-config", args.mode_config, load_mode_config),
                               ("--motor-config", args.motor_config, load_motor_config)):
        if not path:
            continue
        if not os.path.isfile(path):
            print(f"xsarm-twist sim: error: argument {option}: no such file: {path}", file=sys.stderr)
            return 2
        try:
            load(path)
        except (OSError, ValueError) as exc:
            print(f"xsarm-twist sim: error: argument {option}: {_one_line(exc)}", file=sys.stderr)
            return 2
    # -p robot_name:=NAME in the ROS arguments counts as --robot NAME (both nodes, and the namespace)
    robot = ros_parameter_names(args.ros_args).get("robot_name") or args.robot
    try:
        check_robot_name(robot)
    except ValueError as exc:
        print(f"xsarm-twist sim: error: {exc}", file=sys.stderr)
        return 2

    def banner(info) -> None:
        ns = info.arm_ns
        print(
            f"PX100 simulator running (profile {info.profile}, {info.rate_hz:g} Hz joint states, "
            f"TF cap {args.tf_rate:g} Hz, {'sim clock on /clock' if args.fast else 'real time'}, "
            f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, frames {robot}/...).\n"
            f"  publishes  {ns}/joint_states  /tf  /tf_static" + ("  /clock" if args.fast else "") + "\n"
            f"  publishes  {ns}/robot_description (latched)\n"
            f"  subscribes {ns}/commands/joint_group  {ns}/commands/joint_single  {ns}/commands/joint_trajectory\n"
            f"  services   {ns}/set_operating_modes  {ns}/get_robot_info  {ns}/torque_enable  {ns}/reboot_motors\n"
            f"             {ns}/set_motor_pid_gains  {ns}/set_motor_registers  {ns}/get_motor_registers\n"
            + (f"  zeroes a velocity goal not renewed for {args.command_timeout:g} s\n" if args.command_timeout else "")
            + "Ctrl-C to stop.",
            flush=True,
        )

    reason = run_sim(args.ros_args, robot=robot, profile=args.profile, rate_hz=float(args.rate),
                     tf_rate_hz=float(args.tf_rate), mode_config=args.mode_config, motor_config=args.motor_config,
                     command_timeout_s=float(args.command_timeout), fast=args.fast, duration_s=args.duration,
                     on_ready=banner)
    print(f"simulator stopped ({reason})")
    return 0
