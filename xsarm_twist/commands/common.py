"""Options shared by several subcommands, defined once so that their choices and help agree."""

from __future__ import annotations

import argparse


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
