"""Dances: timed joint-velocity programmes read from YAML, their predicted motion, and the one
pre-flight check (no ROS).

The package, by concept:

- :mod:`~xsarm_twist.core.dance.model`: :class:`Dance`, :class:`Segment`, :class:`DanceCommand`
  and the commander's instants (:func:`command_times`, :func:`command_schedule`);
- :mod:`~xsarm_twist.core.dance.expressions`: the safe expression language of the velocities;
- :mod:`~xsarm_twist.core.dance.parsing`: files and mappings into a validated dance
  (:func:`load_dance`, :func:`parse_dance_text`, :func:`parse_dance`);
- :mod:`~xsarm_twist.core.dance.player`: the commands tick by tick from the measured q, twist
  segments by resolved rate (:class:`DancePlayer`), shared by the prediction and the commander;
- :mod:`~xsarm_twist.core.dance.prediction`: the motion it produces through the servo ramp
  (:func:`predict_trajectory`, :class:`Prediction`, :class:`Approach`);
- :mod:`~xsarm_twist.core.dance.checks`: the verdict (:func:`check_dance_on_arm`, the only
  entry, used by the commander node, ``dance --check``, ``singularities`` and ``demo``);
- :mod:`~xsarm_twist.core.dance.handover`: a verdict kept with its exact inputs
  (:class:`~xsarm_twist.core.dance.handover.CheckedStart`), so the demo's pre-flight and the
  commander's own check are one computation when they meet the same start.

Example:
    >>> from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
    >>> d = parse_dance({"joints": ["elbow"], "segments": [{"duration": 1, "velocity": [-0.5]}]})
    >>> v = check_dance_on_arm(d, px100_model(), SLEEP_POSITIONS, servo=default_servo())
    >>> v.accepted, round(v.closest_straight_arm.distance, 2)  # elbow 1.5 - 0.5 rad, 2.23 from straight
    (True, 2.23)
"""

from xsarm_twist.core.dance.checks import (
    DEFAULT_PROFILE_ACCELERATION_MS,
    DanceRefused,
    Verdict,
    Violation,
    check_dance_on_arm,
    check_prediction,
    default_servo,
)
from xsarm_twist.core.dance.expressions import Expression, ExpressionError, parse_expression
from xsarm_twist.core.dance.header import clearance_header, twist_segment_errors
from xsarm_twist.core.dance.model import (
    DEFAULT_RATE_HZ,
    MAX_DURATION_S,
    MAX_RATE_HZ,
    MIN_RATE_HZ,
    Dance,
    DanceCommand,
    DanceError,
    Segment,
    TwistSpec,
    command_schedule,
    command_times,
)
from xsarm_twist.core.dance.parsing import (
    MAX_FILE_BYTES,
    MAX_SEGMENTS,
    load_dance,
    parse_dance,
    parse_dance_text,
)
from xsarm_twist.core.dance.player import DancePlayer, TickCommand
from xsarm_twist.core.dance.prediction import Approach, Prediction, predict_trajectory

__all__ = [
    "DEFAULT_PROFILE_ACCELERATION_MS",
    "DEFAULT_RATE_HZ",
    "MAX_DURATION_S",
    "MAX_FILE_BYTES",
    "MAX_RATE_HZ",
    "MAX_SEGMENTS",
    "MIN_RATE_HZ",
    "Approach",
    "Dance",
    "DanceCommand",
    "DanceError",
    "DancePlayer",
    "DanceRefused",
    "Expression",
    "ExpressionError",
    "Prediction",
    "Segment",
    "TickCommand",
    "TwistSpec",
    "Verdict",
    "Violation",
    "check_dance_on_arm",
    "check_prediction",
    "clearance_header",
    "command_schedule",
    "command_times",
    "default_servo",
    "load_dance",
    "parse_dance",
    "parse_dance_text",
    "parse_expression",
    "predict_trajectory",
    "twist_segment_errors",
]
