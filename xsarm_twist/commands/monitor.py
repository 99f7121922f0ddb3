"""``xsarm-twist monitor``: the twist monitor node alone, against whatever arm is running.

Works against ``xsarm-twist sim`` or a real Interbotix stack (``xsarm_control.launch.py``): it
subscribes ``/px100/joint_states``, ``/tf`` and ``/tf_static`` and publishes ``/end_eff_vel``,
``/vel_err`` and ``/px100/twist/*``; with ``--ros-args -r __ns:=/arm1 -p robot_name:=arm1`` the same
under ``/arm1`` (``/arm1/joint_states``, ``/arm1/end_eff_vel``, ...).
"""

from __future__ import annotations

import argparse

from xsarm_twist.commands.common import add_ros_options, add_twist_options, robot_name


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("monitor", help="run the twist monitor node (measured vs Jacobian twist)",
                              description=__doc__.splitlines()[0].split(": ", 1)[1])
    add_twist_options(p, timer=True)
    p.add_argument("--robot", default="px100", type=robot_name,
                   help="robot name: frames ROBOT/..., the arm under /ROBOT unless --ros-args -r __ns:=... (default px100)")
    p.add_argument("--use-sim-time", action="store_true", help="follow /clock (with xsarm-twist sim --fast)")
    add_ros_options(p)
    p.set_defaults(run=run)
    return p


def run(args) -> int:
    from xsarm_twist.ros.launch import run_monitor

    return run_monitor(args.ros_args, estimator=args.estimator, qdot_source=args.qdot_source, robot_name=args.robot,
                       use_sim_time=bool(args.use_sim_time))
