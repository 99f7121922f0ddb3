"""``xsarm-twist monitor``: the twist monitor node alone, against whatever arm is running.

Works against ``xsarm-twist sim`` or a real Interbotix stack (``xsarm_control.launch.py``): it
subscribes ``/px100/joint_states``, ``/tf`` and ``/tf_static`` and publishes ``/end_eff_vel``,
``/vel_err`` and ``/px100/twist/*``.
"""

from __future__ import annotations

import argparse
import os

from xsarm_twist.commands.common import add_twist_options, robot_name


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("monitor", help="run the twist monitor node (measured vs Jacobian twist)",
                              description=__doc__.splitlines()[0].split(": ", 1)[1])
    add_twist_options(p)
    p.add_argument("--robot", type=robot_name, default="px100", help="robot name / namespace (default px100)")
    p.add_argument("--use-sim-time", action="store_true", help="follow /clock (with xsarm-twist sim --fast)")
    p.set_defaults(run=run)
    return p


def run(args) -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    from rclpy.parameter import Parameter

    from xsarm_twist.ros.monitor_node import TwistMonitorNode
    from xsarm_twist.ros.node_utils import run_node

    params = [Parameter("estimator", value=args.estimator), Parameter("qdot_source", value=args.qdot_source),
              Parameter("robot_name", value=args.robot), Parameter("use_sim_time", value=bool(args.use_sim_time))]
    return run_node(lambda: TwistMonitorNode(parameter_overrides=params), args=[])
