"""The ``xsarm-twist`` command line: one entry point, one module per subcommand.

Each name in :data:`SUBCOMMANDS` is a module ``xsarm_twist.commands.<name>`` exposing
``add_parser(subparsers)`` and ``run(args) -> int``. Command modules import only argparse at module
level, so ``xsarm-twist --help`` stays fast and commands built on ``core`` never import rclpy.

Subcommands that start a ROS node (:data:`xsarm_twist.commands.common.ROS_COMMANDS`) take ROS
arguments at the end, as ``ros2 run`` does: ``xsarm-twist monitor --ros-args -r __ns:=/arm1 -p
robot_name:=arm1``; they go to ``rclpy.init`` and win over the command's own options.

Errors in the arguments print one line, ``xsarm-twist <cmd>: error: <message>``, and exit with
status 2 (argparse's convention): values are range-checked while parsing, by the small ``type=``
functions of :mod:`xsarm_twist.commands.common` (finite positive rates and durations with upper
bounds, writable output paths, existing input files, ROS names), so nothing starts with a bad
value. A command's own failure (a refused dance, an unreadable recording) is status 1.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from xsarm_twist.core.text import escape_control

SUBCOMMANDS = ["demo", "sim", "monitor", "dance", "record", "kinematics", "analyze", "sweep", "derive", "columns", "singularities",
               "grade"]
"""Subcommand module names under ``xsarm_twist.commands``, in ``--help`` order."""

_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class ArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are a single line on stderr (exit status 2).

    It also reads ``-1e-3``, ``-.5`` and ``-inf`` as (negative) values, not as unknown options
    (argparse itself only recognises ``-1`` and ``-1.5``).
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> ArgumentParser:
    """Return the top-level parser with every subcommand registered."""
    from . import __version__

    parser = ArgumentParser(
        prog="xsarm-twist",
        description="PX100 velocity kinematics: does the derived Jacobian predict the end-effector twist?",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=ArgumentParser)
    for name in SUBCOMMANDS:
        module = importlib.import_module(f"xsarm_twist.commands.{name}")
        module.add_parser(sub)
    return parser


class _EscapingStream:
    """A text stream that writes control characters as ``\\xNN``
    (:func:`xsarm_twist.core.text.escape_control`): a dance or phase name with ESC (colours, cursor
    moves, OSC titles) or NUL never reaches the terminal raw."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        return self._stream.write(escape_control(text) if isinstance(text, str) else text)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status. What it prints goes through
    :class:`_EscapingStream`: no control character from a file reaches the terminal raw.

    Args:
        argv: Arguments without the program name; default ``sys.argv[1:]``.
    """
    out, err = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _EscapingStream(out), _EscapingStream(err)
    try:
        return _main(argv)
    finally:
        sys.stdout, sys.stderr = out, err


def _main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status.

    Args:
        argv: Arguments without the program name; default ``sys.argv[1:]``.
    """
    from xsarm_twist.commands.common import ROS_COMMANDS, split_ros_args

    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    node_command = None
    if argv[:1] == ["grade"] and "--" in argv:  # `grade -- COMMAND ...`: the node's command line, verbatim
        cut = argv.index("--")
        argv, node_command = argv[:cut], argv[cut + 1:]
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)  # a usage error exits here with status 2 and one line
    if node_command is not None:
        args.node_command = node_command
    if getattr(args, "run", None) is None:
        parser.print_help(sys.stderr)
        return 2
    if ros_args:
        if not getattr(args, "takes_ros_args", False):
            parser.error(f"{args.command} starts no ROS node of its own: --ros-args is for {', '.join(ROS_COMMANDS)}")
        args.ros_args = ros_args
    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:  # Ctrl-C in a command without a node (analyze, sweep, ...): no traceback
        print(f"{parser.prog} {args.command}: interrupted", file=sys.stderr)
        return 130
    except ValueError as exc:  # a node parameter refused at the door (ros.node_utils.ParameterError)
        if getattr(exc, "exit_status", None) != 2:
            raise
        print(f"{parser.prog} {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
