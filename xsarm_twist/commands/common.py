"""Options shared by several subcommands, defined once so that their choices and help agree."""

from __future__ import annotations

import argparse
import math

#: The PX100 arm joints, in the order the command line takes their values.
JOINTS = ("waist", "shoulder", "elbow", "wrist_angle")


def doc_description(doc: str) -> str:
    """A subcommand's ``--help`` description from its module docstring: the summary after its
    ``"``xsarm-twist cmd``: "`` and the whole first paragraph, unwrapped, first letter capitalized."""
    summary, body = doc.split("\n\n", 2)[:2]
    text = " ".join((summary.split(": ", 1)[1] + " " + body).split())
    return text[:1].upper() + text[1:]


def add_twist_options(p: argparse.ArgumentParser, from_recording: bool = False, timer: bool = False) -> None:
    """Add ``--estimator`` and ``--qdot-source`` (choices from the core's own lists).

    Args:
        p: The subcommand's parser.
        from_recording: Default to None, meaning "what the recording was made with" (``analyze``).
        timer: Offer ``classroom_timer`` too, the handout's 10 Hz timer node (``monitor``).
    """
    from xsarm_twist.core.comparison import DEFAULT_QDOT_SOURCE, QDOT_SOURCES
    from xsarm_twist.core.estimators import ESTIMATORS
    from xsarm_twist.core.monitor import MONITOR_ESTIMATORS

    if from_recording:
        est_default, qd_default = None, None
        est_note, qd_note = "the recording's, else log_midpoint", f"the recording's, else {DEFAULT_QDOT_SOURCE}"
    else:
        est_default, qd_default = "log_midpoint", DEFAULT_QDOT_SOURCE
        est_note, qd_note = "log_midpoint", DEFAULT_QDOT_SOURCE
    timer_note = "; classroom_timer = the handout's whole node (10 Hz timer, fixed dt = 0.1 s)" if timer else ""
    p.add_argument("--estimator", choices=MONITOR_ESTIMATORS if timer else ESTIMATORS, default=est_default,
                   help=f"how the measured twist is derived from TF; classroom = the handout's forward "
                        f"difference on every TF sample{timer_note} (default: {est_note})")
    p.add_argument("--qdot-source", choices=QDOT_SOURCES, default=qd_default,
                   help="joint velocities for J_s q̇: positions = secant of the joint positions over the pose "
                        "interval, measured = the velocities the joint states report, auto = measured when "
                        f"present (default: {qd_note})")


def finite_float(text: str) -> float:
    """argparse type: a finite float, or a one-line usage error naming the text."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def joint_values(unit: str):
    """argparse action for ``--q``/``--qdot``: exactly one value per PX100 arm joint [unit]."""

    class JointValues(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            if len(values) != len(JOINTS):
                parser.error(
                    f"{option_string} needs {len(JOINTS)} values ({' '.join(JOINTS)}) [{unit}], got {len(values)}"
                )
            setattr(namespace, self.dest, list(values))

    return JointValues


# ---------------------------------------------------------------------------------------- ROS
#: The subcommands that start a ROS node against a running system, and so take ``--ros-args``.
ROS_COMMANDS = ("sim", "monitor", "dance", "record")


def robot_name(text: str) -> str:
    """argparse type for ``--robot``: one ROS name token (the nodes' own check), else a usage error."""
    from xsarm_twist.core.contract import check_robot_name

    try:
        return check_robot_name(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """Split a command line into the command's own arguments and ROS arguments.

    Every ``--ros-args`` starts a ROS section that runs to a ``--`` (dropped) or the end, as in
    ``ros2 run``. The ROS part keeps its ``--ros-args`` markers, ready for ``rclpy.init(args=...)``.

    >>> split_ros_args(["monitor", "--ros-args", "-r", "__ns:=/arm1", "--", "--estimator", "central"])
    (['monitor', '--estimator', 'central'], ['--ros-args', '-r', '__ns:=/arm1'])
    """
    own: list[str] = []
    ros: list[str] = []
    in_ros = False
    for token in argv:
        if token == "--ros-args":
            in_ros = True
            ros.append(token)
        elif in_ros and token == "--":
            in_ros = False
        elif in_ros:
            ros.append(token)
        else:
            own.append(token)
    return own, ros


def add_ros_options(p: argparse.ArgumentParser) -> None:
    """Mark a subcommand as one that starts a ROS node: it then takes ``--ros-args ...`` at the end,
    passed to ``rclpy.init`` (``-r __ns:=/arm1``, ``-p estimator:=classroom_timer``, ``--params-file F``)."""
    p.set_defaults(ros_args=[], takes_ros_args=True)
    p.epilog = ((p.epilog + " ") if p.epilog else "") + (
        "ROS arguments go last: --ros-args -r __ns:=/arm1 -p NAME:=VALUE (they win over this command's options).")


def node_parameters(args, **values) -> list:
    """Parameter overrides for a node from the command's options, leaving out those the command
    line's ``--ros-args`` set (:func:`xsarm_twist.ros.launch.node_parameters` with ``args.ros_args``)."""
    from xsarm_twist.ros.launch import node_parameters as for_ros_args

    return for_ros_args(getattr(args, "ros_args", []), **values)


# ----------------------------------------------------------------------------- value checks
# Each is an argparse ``type=``: a bad value becomes one line, ``xsarm-twist <cmd>: error:
# argument --x: <why>``, and exit status 2, before anything starts.

MAX_RATE_HZ = 1000.0
"""Highest accepted joint-state, TF or command rate [Hz] (xs_sdk's joint states: 10-100 Hz)."""
MAX_RUN_S = 1e7
"""Longest accepted run of a node (``sim``, ``record``) [s], about 116 days."""


def bounded_float(lo: float, hi: float, unit: str, *, lo_open: bool = True, hi_open: bool = False):
    """argparse type: a finite float in ``(lo, hi]`` (or ``[lo, hi]`` etc.) [unit].

    Example:
        >>> bounded_float(0.0, 10.0, "Hz")("2.5")
        2.5
    """
    left, right = "(" if lo_open else "[", ")" if hi_open else "]"

    def check(text: str) -> float:
        value = finite_float(text)
        if (value <= lo if lo_open else value < lo) or (value >= hi if hi_open else value > hi):
            raise argparse.ArgumentTypeError(f"must be in {left}{lo:g}, {hi:g}{right} {unit}, got {text}")
        return value

    check.__name__ = f"number in {left}{lo:g}, {hi:g}{right} {unit}"
    return check


def bounded_int(lo: int, hi: int, what: str = ""):
    """argparse type: an integer in ``[lo, hi]``."""

    def check(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}]{what}, got {text}")
        return value

    check.__name__ = f"integer in [{lo}, {hi}]"
    return check


#: A rate [Hz]: finite, > 0 and at most MAX_RATE_HZ.
rate_hz = bounded_float(0.0, MAX_RATE_HZ, "Hz")
#: A node's run time [s]: finite, > 0 and at most MAX_RUN_S.
run_seconds = bounded_float(0.0, MAX_RUN_S, "s")


def _nearest_existing(path):
    from pathlib import Path

    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_writable(directory) -> None:
    """Create and remove a temporary file in ``directory`` (raises OSError when that fails)."""
    import tempfile

    with tempfile.TemporaryFile(dir=directory, prefix=".xsarm-twist-"):
        pass


def output_dir(text: str):
    """argparse type: a directory the command can create (with parents) or write into.

    Nothing is created here: an existing directory must take a file, and for a missing one its
    nearest existing ancestor must be a directory that takes one. Refuses an existing
    non-directory and places such as ``/proc/x`` or a read-only file system, naming the reason.
    """
    from pathlib import Path

    if not text:
        raise argparse.ArgumentTypeError("empty path")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a directory")
    base = _nearest_existing(path)
    if not base.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create directory {text}: {base} is not a directory")
    try:
        _probe_writable(base)
    except OSError as exc:
        what = exc.strerror or type(exc).__name__
        verb = "write into" if base == path.absolute() else f"create directory {text} in"
        raise argparse.ArgumentTypeError(f"cannot {verb} {base}: {what}") from None
    return text


def output_file(text: str):
    """argparse type: a file to (over)write; its directory is created now if missing.

    Refuses a directory, and a file that cannot be created or opened for writing (``/proc/x``).
    An existing file is left as it is; a file created by the check is removed again.
    """
    from pathlib import Path

    if not text:
        raise argparse.ArgumentTypeError("empty path")
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory; give a file name")
    existed = path.exists()
    if existed and not path.is_file():
        raise argparse.ArgumentTypeError(f"{text} exists and is not a regular file")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
        if not existed:
            path.unlink()
    except OSError as exc:
        what = exc.strerror or type(exc).__name__
        raise argparse.ArgumentTypeError(f"cannot write {text}: {what}") from None
    return text


def new_bag_dir(text: str):
    """argparse type: a bag folder to create: a path that does not exist yet, or an empty directory.

    A recording owns its folder (``ros2 bag record -o`` refuses an existing one too): a folder that
    holds anything is refused, so that no stale ``metadata.yaml`` or storage file of an earlier run
    can sit beside the new one. ``X.mcap`` is refused as well: the bag is the folder, the file
    inside it is named by the recorder. Nothing is created here.
    """
    from pathlib import Path

    if not text:
        raise argparse.ArgumentTypeError("empty path")
    path = Path(text)
    if path.suffix in (".mcap", ".db3"):
        raise argparse.ArgumentTypeError(f"{text}: give the bag folder to create, not a storage file "
                                         f"(e.g. --out {path.with_suffix('')})")
    if path.exists():
        if not path.is_dir():
            raise argparse.ArgumentTypeError(f"{text} exists and is not a directory")
        if any(path.iterdir()):
            raise argparse.ArgumentTypeError(f"{text} exists and is not empty; a recording needs a new folder")
    output_dir(text)
    return text


def input_file(text: str):
    """argparse type: an existing regular file (read later by the command)."""
    import os

    if not os.path.isfile(text):
        why = "is a directory" if os.path.isdir(text) else "no such file"
        raise argparse.ArgumentTypeError(f"{text}: {why}")
    return text
