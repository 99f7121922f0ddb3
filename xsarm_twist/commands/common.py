"""Options shared by several subcommands, defined once so that their choices and help agree."""

from __future__ import annotations

import argparse
import math

#: The PX100 arm joints, in the order the command line takes their values.
JOINTS = ("waist", "shoulder", "elbow", "wrist_angle")


def add_twist_options(p: argparse.ArgumentParser, from_recording: bool = False) -> None:
    """Add ``--estimator`` and ``--qdot-source`` (choices from the core's own lists).

    Args:
        p: The subcommand's parser.
        from_recording: Default to None, meaning "what the recording was made with" (``analyze``).
    """
    from xsarm_twist.core.comparison import QDOT_SOURCES
    from xsarm_twist.core.estimators import ESTIMATORS

    if from_recording:
        est_default, qd_default = None, None
        est_note, qd_note = "the recording's, else log_midpoint", "the recording's, else positions"
    else:
        est_default, qd_default = "log_midpoint", "positions"
        est_note, qd_note = "log_midpoint", "positions"
    p.add_argument("--estimator", choices=ESTIMATORS, default=est_default,
                   help=f"how the measured twist is derived from TF; classroom = the handout's method "
                        f"(default: {est_note})")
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
