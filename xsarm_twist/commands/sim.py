"""``xsarm-twist sim``: the embedded PX100 (arm node + state publisher) until Ctrl-C.

Serves the ``xs_sdk`` contract in namespace ``/px100`` and ``/tf``, ``/tf_static`` like
``robot_state_publisher``, so any ROS 2 client on this machine (the monitor, the commander, your own
node, ``ros2 topic echo`` in a ROS installation) can use it in place of the Interbotix stack.
"""

from __future__ import annotations

import argparse
import os
import sys

from xsarm_twist.commands.common import rate_hz, run_seconds


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sim",
        help="run the embedded PX100 simulator (xs_sdk + robot_state_publisher contracts)",
        description=__doc__.splitlines()[0].split(": ", 1)[1] + " " + " ".join(__doc__.splitlines()[2:5]),
    )
    p.add_argument("--profile", choices=("hardware", "interbotix-sim", "ideal"), default="hardware",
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
    p.set_defaults(run=run)
    return p


def _one_line(exc: BaseException, limit: int = 400) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def run(args) -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from xsarm_twist.ros.arm_node import ArmSimNode
    from xsarm_twist.ros.runner import Runner
    from xsarm_twist.ros.state_publisher import StatePublisherNode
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
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    runner = Runner(fast=args.fast)
    try:
        arm = runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(
            profile=args.profile, rate_hz=float(args.rate),
            mode_configs=args.mode_config, motor_configs=args.motor_config)))
        runner.add(StatePublisherNode(namespace="px100", **runner.node_kwargs(publish_frequency=float(args.tf_rate))))
        print(
            f"PX100 simulator running (profile {arm.profile.name}, {arm.profile.rate_hz:g} Hz joint states, "
            f"TF cap {args.tf_rate:g} Hz, {'sim clock on /clock' if args.fast else 'real time'}, "
            f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}).\n"
            "  publishes  /px100/joint_states  /tf  /tf_static" + ("  /clock" if args.fast else "") + "\n"
            "  subscribes /px100/commands/joint_group  /px100/commands/joint_single\n"
            "  services   /px100/set_operating_modes  /px100/get_robot_info  /px100/torque_enable\n"
            "Ctrl-C to stop.",
            flush=True,
        )
        reason = runner.run(duration_s=args.duration)
        print(f"simulator stopped ({reason})")
    finally:
        runner.shutdown()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
