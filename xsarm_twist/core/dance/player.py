"""Playing a dance tick by tick: joint segments from their expressions, twist segments by resolved rate.

A joint segment's commands are known in advance (:func:`~xsarm_twist.core.dance.model.command_schedule`);
a twist segment's are not: at every tick the joint velocities come from a
:class:`~xsarm_twist.core.resolved_rate.TwistTracker` driven with the *measured* joint positions
(feed-forward along the reference path plus gain x path error, solved with damped least squares).
:class:`DancePlayer` is that control law, and both the pre-flight prediction (driving it with the
predicted q) and the commander node (driving it with the joint states) call it, so what is checked is
what is played.

Per twist segment the player starts a new tracker at the segment's first tick: the reference path
starts at the pose measured then. Over the segment the tracker's time is ``s`` (time since the
segment started [s]); a velocity expression is evaluated at ``(t, s)``. With a servo that truncates
Goal_Velocity to a quantum the twist commands are error-diffused to it
(:class:`~xsarm_twist.core.resolved_rate.VelocityDither`) so the truncation does not bias the path;
with a time-profile ramp of Profile_Acceleration ms the tracker gets the matching servo lead
(``servo_lag_s`` = Profile_Acceleration / 1000 s).

Frames and units: task velocities in ``world`` (point velocity [m/s], pitch rate [rad/s]); joint
arrays in ``dance.joints`` order, which must be the model's joint order
(:meth:`~xsarm_twist.core.dance.model.Dance.reordered`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from xsarm_twist.core.dance.expressions import ExpressionError
from xsarm_twist.core.dance.model import Dance, DanceError, _error
from xsarm_twist.core.resolved_rate import TrackerStep, TwistTracker, VelocityDither
from xsarm_twist.core.safety import ServoRamp

__all__ = ["DancePlayer", "TickCommand"]


@dataclass(frozen=True)
class TickCommand:
    """What the dance commands at one tick.

    Attributes:
        k: The tick (at ``k / rate_hz`` s since the dance started).
        t: Its time [s].
        segment_index: The active segment, -1 when the dance is done.
        qdot: Joint velocities to hold until the next tick [rad/s], shape (n,).
        twist: The tracker's step in a twist segment (reference, path error, commanded task
            velocity in world), or None in a joint segment or after the end.
    """

    k: int
    t: float
    segment_index: int
    qdot: np.ndarray
    twist: TrackerStep | None = None


class DancePlayer:
    """The commands of a dance, one tick at a time, from the measured joint positions.

    Args:
        dance: The dance, in the model's joint order.
        model: The robot model (:class:`~xsarm_twist.core.model.RobotModel`); needed only for twist
            segments (may be None for a dance of joint segments).
        servo: The servos' velocity ramp (sets the dither quantum and the servo lead), or None.
        compensate_servo: Compensate the servo details ``servo`` describes (the lead for its ramp,
            the dither for its goal truncation). False for servos known to follow every command
            at once and exactly whatever their registers say (the simulator's ``ideal`` profile).

    Raises:
        ValueError: a twist dance without a model, or whose joints are not the model's joints in
            its order.

    Example:
        >>> from xsarm_twist.core.dance import parse_dance
        >>> from xsarm_twist.core.model import px100_model, SLEEP_POSITIONS
        >>> m = px100_model()
        >>> d = parse_dance({"joints": list(m.joint_names), "segments": [
        ...     {"duration": 1, "twist": {"vz": 0.0}}]})
        >>> DancePlayer(d, m).command(0, SLEEP_POSITIONS).qdot.tolist()
        [0.0, 0.0, 0.0, 0.0]
    """

    def __init__(self, dance: Dance, model: Any = None, servo: ServoRamp | None = None,
                 compensate_servo: bool = True) -> None:
        self.dance = dance
        self.model = model
        self.period_s = 1.0 / float(dance.rate_hz)
        if dance.has_twist:
            if model is None:
                raise ValueError("a dance with twist segments needs the robot model to be played")
            if tuple(dance.joints) != tuple(model.joint_names):
                raise ValueError(f"a twist dance must be in the model's joint order {tuple(model.joint_names)} "
                                 f"(use dance.reordered), got {dance.joints}")
        self.servo_lag_s = 0.0
        self._dither: VelocityDither | None = None
        if servo is not None and compensate_servo:
            if servo.profile_type == "time" and servo.profile_acceleration > 0:
                self.servo_lag_s = servo.profile_acceleration / 1000.0
            if servo.velocity_resolution is not None:
                self._dither = VelocityDither(servo.velocity_resolution, dance.n_joints)
        self._tracker: TwistTracker | None = None
        self._tracker_segment = -1

    def _new_tracker(self, i: int) -> TwistTracker:
        seg = self.dance.segments[i]
        spec = seg.twist
        assert spec is not None
        if spec.path_kind is not None:
            reference: Any = spec.build_path()
        else:
            exprs = spec.expressions or ()
            t0 = seg.t_start

            def reference(s: float) -> np.ndarray:
                try:
                    return np.array([e.evaluate(t0 + s, s) for e in exprs], dtype=float)
                except ExpressionError as exc:
                    raise _error(self.dance.source, str(exc), i, seg.name, "twist") from None
        if self._dither is not None:
            self._dither.reset()
        # no qdot_limits: a twist too fast for the joints is not slowed here but refused by the
        # check (its velocity rule) and saturated by the safety filter at run time
        return TwistTracker(self.model, reference, frame=spec.frame, period_s=self.period_s,
                            servo_lag_s=self.servo_lag_s)

    def command(self, k: int, q_measured: Any) -> TickCommand:
        """Return the command of tick ``k`` given the joint positions measured then.

        Args:
            k: Tick index, >= 0, non-decreasing across calls.
            q_measured: Joint positions [rad], shape (n,), in ``dance.joints`` order (only used in
                twist segments).

        Raises:
            ValueError: a negative tick, bad q in a twist segment.
            DanceError: an expression cannot be evaluated.
        """
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
            raise ValueError(f"tick must be an int >= 0, got {k!r}")
        t = int(k) / float(self.dance.rate_hz)  # as command_times
        i = self.dance.segment_index(t) if t < self.dance.duration else -1
        n = self.dance.n_joints
        if i < 0:
            return TickCommand(int(k), t, -1, np.zeros(n))
        seg = self.dance.segments[i]
        if not seg.is_twist:
            return TickCommand(int(k), t, i, self.dance.tick_velocity(int(k)))
        if self._tracker_segment != i or self._tracker is None:
            self._tracker = self._new_tracker(i)
            self._tracker_segment = i
        try:
            step = self._tracker.step(t - seg.t_start, q_measured)
        except DanceError:
            raise
        except ValueError as exc:
            raise _error(self.dance.source, str(exc), i, seg.name, "twist") from None
        qdot = step.qdot if self._dither is None else self._dither(step.qdot)
        return TickCommand(int(k), t, i, qdot, step)
