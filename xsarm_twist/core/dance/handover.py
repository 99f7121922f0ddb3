"""A pre-flight verdict together with the exact inputs it was computed from (no ROS).

``xsarm-twist demo`` checks its dance before any node starts, from the pose the simulated arm will
report; the commander node checks again at the arm's first joint state, from the pose it measures.
When both see the same inputs (the same parsed dance and model, the same start pose to the bit, the
same servo ramp, margin and compensation) the two checks are one computation: the node takes the
:class:`CheckedStart` it was handed instead of predicting the dance a second time. Any difference
(another start pose, a servo ramp read from other registers) and the node computes its own verdict,
as it always did.

Example:
    >>> from xsarm_twist.core.dance import default_servo, parse_dance
    >>> from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
    >>> d = parse_dance({"joints": ["elbow"], "segments": [{"duration": 1, "velocity": [-0.5]}]})
    >>> c = check_start(d, px100_model(), SLEEP_POSITIONS, servo=default_servo())
    >>> c.verdict.accepted, c.applies_to(d, px100_model(), SLEEP_POSITIONS, servo=default_servo())
    (True, True)
    >>> c.applies_to(d, px100_model(), [0.0, -1.88, 1.5, 0.8001], servo=default_servo())
    False
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from xsarm_twist.core.contract import LIMIT_MARGIN_RAD
from xsarm_twist.core.dance.checks import Verdict, check_dance_on_arm
from xsarm_twist.core.dance.model import Dance
from xsarm_twist.core.safety import ServoRamp


@dataclass(frozen=True)
class CheckedStart:
    """A :class:`~xsarm_twist.core.dance.checks.Verdict` and what it was computed from.

    Attributes:
        verdict: The verdict of :func:`~xsarm_twist.core.dance.checks.check_dance_on_arm`.
        dance: The dance object that was checked (compared by identity).
        model: The robot model (compared by identity; :func:`~xsarm_twist.core.model.px100_model`
            is cached, so every caller gets the same one).
        q0: The start pose [rad], in ``model.joint_names`` order.
        servo: The servo ramp, or None.
        margin: The limit margin [rad].
        compensate_servo: Whether twist segments compensate the servo ramp.
    """

    verdict: Verdict
    dance: Dance
    model: Any
    q0: tuple[float, ...]
    servo: ServoRamp | None
    margin: float
    compensate_servo: bool

    def applies_to(self, dance: Dance, model: Any, q0: Any, *, servo: ServoRamp | None,
                   margin: float = LIMIT_MARGIN_RAD, compensate_servo: bool = True) -> bool:
        """True if a check with these inputs would compute exactly :attr:`verdict`."""
        q = np.asarray(q0, dtype=float)
        return (dance is self.dance and model is self.model and q.shape == (len(self.q0),)
                and bool(np.array_equal(q, np.asarray(self.q0))) and servo == self.servo
                and float(margin) == self.margin and bool(compensate_servo) == self.compensate_servo)


def check_start(dance: Dance, model: Any, q0: Any, *, servo: ServoRamp | None,
                margin: float = LIMIT_MARGIN_RAD, compensate_servo: bool = True) -> CheckedStart:
    """:func:`~xsarm_twist.core.dance.checks.check_dance_on_arm` (default singularity threshold and
    step, as the commander uses them), kept with its inputs.

    Raises:
        ValueError, DanceError: as :func:`~xsarm_twist.core.dance.checks.check_dance_on_arm`.
    """
    q = tuple(float(v) for v in np.asarray(q0, dtype=float).reshape(-1))
    verdict = check_dance_on_arm(dance, model, q, margin=margin, servo=servo, compensate_servo=compensate_servo)
    return CheckedStart(verdict, dance, model, q, servo, float(margin), bool(compensate_servo))
