"""The two integration engines of the servo model: exact (closed form) and nominal (``xs_sdk_sim.py``).

The servo bank (:class:`xsarm_twist.core.servo.bank.ServoBank`) keeps the registers and checks every
input; how a goal turns into motion, and how motion advances in time, is its engine's:

:class:`ExactEngine` (profiles ``hardware`` and ``ideal``)
    Every joint's motion is a plan of constant-acceleration pieces (:mod:`xsarm_twist.core.servo.motion`)
    integrated in closed form; goals follow the Dynamixel profile (ramps, trapezoids), are
    quantised and clamped as the profile says, mode switches and torque cycles start from rest,
    and stop contacts are located at their exact instant.
:class:`NominalEngine` (profile ``interbotix-sim``)
    Interbotix's ``xs_sdk_sim.py``: each step is one tick of ``1/rate_hz`` of motion whatever time
    passed, with its waypoint moves, torque requests without effect and a stored velocity that
    becomes a position target on a switch to a position mode.

:func:`make_engine` chooses one from ``SimProfile.nominal_integration``. Every engine method takes
the :class:`~xsarm_twist.core.servo.servo_state.ServoState` of one joint (or all of them) and the model
time [s]; engines hold no per-joint state of their own.

Example:
    >>> from xsarm_twist.core.servo.profiles import get_profile
    >>> type(make_engine(get_profile("interbotix-sim"))).__name__, type(make_engine(get_profile("ideal"))).__name__
    ('NominalEngine', 'ExactEngine')
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.motion import (
    STOP_TOLERANCE,
    Piece,
    evaluate,
    first_contact,
    hold,
    plan_bounded,
    plan_time_profile,
    plan_velocity_change,
)
from xsarm_twist.core.servo.profiles import SimProfile
from xsarm_twist.core.servo.servo_state import EFFORT_MODES, POSITION_MODES, ServoState, StopEvent

__all__ = [
    "INTERBOTIX_SIM_PWM_DIVISOR",
    "INTERBOTIX_SIM_TIMED_MOVE_MIN_MS",
    "ExactEngine",
    "NominalEngine",
    "make_engine",
]

INTERBOTIX_SIM_PWM_DIVISOR = 2000.0
"""``xs_sdk_sim.py`` adds cmd/2000 [rad] per tick in pwm and current modes."""

INTERBOTIX_SIM_TIMED_MOVE_MIN_MS = 300
"""``xs_sdk_sim.py`` treats Profile_Velocity > 300 as a move time [ms]; otherwise it jumps."""


class ExactEngine:
    """Closed-form motion for the ``hardware`` and ``ideal`` profiles.

    Args:
        profile: The profile; its ``quantize``, ``clamp_velocity``, ``ramp`` and
            ``enforce_limits`` switches shape the goals and the motion.
    """

    def __init__(self, profile: SimProfile) -> None:
        self.profile = profile

    # ------------------------------------------------------------------ state
    def state(self, j: ServoState, t: float) -> tuple[float, float]:
        """Return (position [rad], velocity [rad/s]) of a joint at model time t [s]."""
        return evaluate(j.plan, t)

    def position_goal_at_rest(self, q: float) -> float:
        """Return the Goal_Position [rad] a joint resting at q gets (rounded to a tick if quantised)."""
        return dxl.quantize_position(q) if self.profile.quantize else q

    # ------------------------------------------------------------------ configuration
    def switch_mode(self, j: ServoState, old_mode: str, t: float) -> None:
        """After ``set_operating_mode`` (a torque cycle): start from rest, no stored goal becomes motion."""
        j.vel_goal, j.pwm_goal = 0.0, 0.0
        j.torque = True
        self.enter_mode(j, t)

    def torque_changed(self, j: ServoState, t: float) -> None:
        """After torque flipped: on resumes the mode from rest, off holds the joint still."""
        if j.torque:
            self.enter_mode(j, t)
        else:
            q, _ = evaluate(j.plan, t)
            j.plan = hold(t, q)

    def set_torque(self, j: ServoState, enable: bool, t: float) -> None:
        """Switch torque of one joint; a change acts as :meth:`torque_changed`."""
        was = j.torque
        j.torque = bool(enable)
        if was != j.torque:
            self.torque_changed(j, t)

    def reboot(self, j: ServoState, torque_after: bool, t: float, ram_reset: Iterable[str]) -> None:
        """A Dynamixel reboot: torque off, RAM registers back to their defaults, optional torque on.

        Args:
            j: The servo.
            torque_after: Switch torque on afterwards.
            t: Model time [s].
            ram_reset: Names of the stored RAM registers to reset.
        """
        self.set_torque(j, False, t)
        q, _ = evaluate(j.plan, t)
        j.profile_velocity, j.profile_acceleration = 0, 0
        j.vel_goal, j.pwm_goal = 0.0, 0.0
        j.pos_goal = self.position_goal_at_rest(q)
        for key in ram_reset:
            j.regs[key] = dxl.CONTROL_TABLE[key].default
        if torque_after:
            self.set_torque(j, True, t)

    def set_mode_torque_off(self, j: ServoState, mode: str, profile_type: str, t: float) -> None:
        """An EEPROM mode / profile-type change (torque is off): goals cleared, joint at rest."""
        j.mode, j.profile_type = mode, profile_type
        j.vel_goal, j.pwm_goal = 0.0, 0.0
        q, _ = evaluate(j.plan, t)
        j.pos_goal = self.position_goal_at_rest(q)
        j.plan = hold(t, q)

    # ------------------------------------------------------------------ goals
    def command(self, j: ServoState, value: float, t: float, quantized: bool = False) -> None:
        """Write a goal in the joint's mode (ignored with torque off).

        Args:
            j: The servo.
            value: rad/s, rad, or Goal_PWM counts (mA), already checked finite.
            t: Model time [s].
            quantized: The velocity goal is already a whole number of counts (a raw register write).
        """
        if not j.torque:
            return
        if j.mode == "velocity":
            goal = value if quantized else self._velocity_goal(value)
            if goal == j.vel_goal:
                return
            j.vel_goal = goal
            q, v = evaluate(j.plan, t)
            j.plan = plan_velocity_change(t, q, v, goal, self._ramp_time(j, v, goal))
        elif j.mode in EFFORT_MODES:
            pwm = float(math.trunc(value)) if self.profile.quantize else value
            if self.profile.clamp_velocity and j.mode == "pwm":
                pwm = max(-dxl.PWM_LIMIT, min(dxl.PWM_LIMIT, pwm))
            if pwm == j.pwm_goal:
                return
            j.pwm_goal = pwm
            q, _ = evaluate(j.plan, t)
            j.plan = [Piece(t, q, self._effort_speed(j), 0.0)]
        else:
            goal = self.position_goal_at_rest(self._clamp_position_goal(j, value))
            if goal == j.pos_goal:
                return
            j.pos_goal = goal
            q, v = evaluate(j.plan, t)
            j.plan = self._plan_position(j, q, v, goal, t)

    def _clamp_position_goal(self, j: ServoState, value: float) -> float:
        """A Goal_Position [rad] kept within Min/Max_Position_Limit, as the XL430 keeps it in
        single-turn position mode (the motor config writes these registers; xs_sdk reads its joint
        limits from them), and within the register's ±256 turns in the multi-turn modes. Without
        ``enforce_limits`` (``xs_sdk_sim.py``) the goal is taken as it is."""
        if not self.profile.enforce_limits:
            return value
        if j.mode in ("position", "linear_position"):  # single-turn: the limit registers
            lo = float(dxl.position_from_raw(j.regs["Min_Position_Limit"]))
            hi = float(dxl.position_from_raw(j.regs["Max_Position_Limit"]))
        else:  # multi-turn: the Goal_Position register's range (±256 turns)
            reg = dxl.CONTROL_TABLE["Goal_Position"]
            lo, hi = float(dxl.position_from_raw(reg.low)), float(dxl.position_from_raw(reg.high))
        if lo > hi:  # registers written inconsistently: the servo then refuses to move; hold here
            lo = hi = min(max(value, lo), hi)
        return min(max(value, lo), hi)

    def velocity_limit(self, j: ServoState) -> float:
        """The fastest a position move may go [rad/s]: the Velocity_Limit register (131 = π rad/s),
        which bounds every profile on the servo (a Profile_Velocity of 0, "unlimited", included)."""
        return float(j.regs["Velocity_Limit"]) * dxl.VELOCITY_UNIT

    def enter_mode(self, j: ServoState, t: float) -> None:
        """Start the present mode from rest at the present position (after a torque cycle)."""
        q, _ = evaluate(j.plan, t)
        if j.mode == "velocity":
            j.plan = plan_velocity_change(t, q, 0.0, j.vel_goal, self._ramp_time(j, 0.0, j.vel_goal))
        elif j.mode in EFFORT_MODES:
            j.plan = [Piece(t, q, self._effort_speed(j), 0.0)]
        else:
            goal = self.position_goal_at_rest(q)
            j.pos_goal = goal
            j.plan = self._plan_position(j, q, 0.0, goal, t)

    # ------------------------------------------------------------------ time
    def advance(self, joints: dict[str, ServoState], t_a: float, t_b: float) -> list[StopEvent]:
        """Advance from t_a to t_b [s]: the plans are closed form, so only stop contacts need work.

        Returns:
            One StopEvent per new contact (unsorted).
        """
        events: list[StopEvent] = []
        if not self.profile.enforce_limits:
            return events
        for name, j in joints.items():
            spec = j.spec
            if not spec.has_stops:
                continue
            plan = j.plan
            hit: tuple[float, str, float] | None = None
            for i, piece in enumerate(plan):
                end = plan[i + 1].t0 if i + 1 < len(plan) else math.inf
                lo, hi = max(piece.t0, t_a), min(end, t_b)
                if hi < lo or (hi == lo and t_b > t_a):
                    continue
                for side_name, limit, side in (("lower", spec.lower, -1.0), ("upper", spec.upper, 1.0)):
                    h = first_contact(piece, lo - piece.t0, hi - piece.t0, limit, side)
                    if h is not None and (hit is None or piece.t0 + h < hit[0]):
                        hit = (piece.t0 + h, side_name, limit)
                if hit is not None:
                    break
            if hit is not None:
                t_c, side_name, limit = hit
                j.plan = hold(t_c, limit)
                if j.contact != side_name:
                    events.append(StopEvent(name, side_name, limit, t_c))
                j.contact = side_name
            elif j.contact is not None:
                q, _ = evaluate(j.plan, t_b)
                limit = spec.lower if j.contact == "lower" else spec.upper
                if abs(q - limit) > STOP_TOLERANCE:
                    j.contact = None
        return events

    # ------------------------------------------------------------------ internals
    def _velocity_goal(self, value: float) -> float:
        p = self.profile
        if p.quantize:
            raw = dxl.goal_velocity_raw(value)
            if p.clamp_velocity:
                raw = dxl.clamp_velocity_raw(raw)
            return dxl.velocity_from_raw(raw)
        if p.clamp_velocity:
            return max(-dxl.VELOCITY_LIMIT, min(dxl.VELOCITY_LIMIT, value))
        return value

    @staticmethod
    def _effort_speed(j: ServoState) -> float:
        return j.pwm_goal * dxl.PWM_SPEED_PER_COUNT

    def _ramp_time(self, j: ServoState, v_now: float, goal: float) -> float:
        if not self.profile.ramp:
            return 0.0
        return dxl.velocity_ramp_time(
            j.profile_type, j.profile_acceleration, goal / dxl.VELOCITY_UNIT, v_now / dxl.VELOCITY_UNIT
        )

    def _plan_position(self, j: ServoState, q: float, v: float, goal: float, t: float) -> list[Piece]:
        """The move to ``goal``: the Dynamixel profile, never faster than Velocity_Limit when the
        profile clamps velocities (``hardware``): a time profile too fast for it is stretched
        (same acceleration time, cruise at the limit), a velocity profile's Profile_Velocity is
        capped at it, and 0 ("unlimited") means the limit."""
        v_limit = self.velocity_limit(j) if self.profile.clamp_velocity else math.inf
        if j.profile_type == "time":
            t_acc, t_total = dxl.time_profile_durations(j.profile_velocity, j.profile_acceleration)
            distance = abs(goal - q - 0.5 * v * t_acc)  # what the cruise at v_peak must cover
            if distance > 0 and distance > v_limit * (t_total - t_acc):
                t_total = t_acc + distance / v_limit
            return plan_time_profile(t, q, v, goal, t_acc, t_total)
        pv = j.profile_velocity
        v_max = math.inf if pv == 0 else pv * dxl.VELOCITY_UNIT
        v_max = min(v_max, v_limit)
        a_max = dxl.profile_acceleration_rad_s2(j.profile_acceleration)
        if math.isinf(v_max) and math.isinf(a_max):
            return hold(t, goal)
        return plan_bounded(t, q, v, goal, v_max, a_max)


class NominalEngine:
    """Interbotix ``xs_sdk_sim.py``'s integrator and quirks, for the ``interbotix-sim`` profile.

    Args:
        profile: The profile; ``rate_hz`` is the nominal tick, ``enforce_limits`` adds stops.
    """

    def __init__(self, profile: SimProfile) -> None:
        self.profile = profile

    # ------------------------------------------------------------------ state
    def state(self, j: ServoState, t: float) -> tuple[float, float]:
        """Return (position [rad], velocity [rad/s] = last tick's motion × rate); t is unused."""
        return j.q, j.v

    # ------------------------------------------------------------------ configuration
    def switch_mode(self, j: ServoState, old_mode: str, t: float) -> None:
        """After ``set_operating_mode``: mirror what ``xs_sdk_sim.py`` does with the stored command."""
        new_mode = j.mode
        if old_mode == "velocity" and new_mode in POSITION_MODES and j.vel_goal != 0.0:
            # xs_sdk_sim.py keeps the stored velocity command, which the position branch then
            # reads as a position target: mirror it.
            target, j.vel_goal = j.vel_goal, 0.0
            j.pos_goal = target
            j.waypoints = self._waypoints(j, target)
            return
        same_kind = (
            (old_mode == "velocity" and new_mode == "velocity")
            or (old_mode in EFFORT_MODES and new_mode in EFFORT_MODES)
            or (old_mode in POSITION_MODES and new_mode in POSITION_MODES)
        )
        if not same_kind:  # other cross-kind switches are not documented: clear the stored command
            j.vel_goal, j.pwm_goal, j.waypoints = 0.0, 0.0, []
            j.pos_goal = j.q

    def set_torque(self, j: ServoState, enable: bool, t: float) -> None:
        """Only record the flag: ``xs_sdk_sim.py`` only logs a torque request."""
        j.torque = bool(enable)

    def reboot(self, j: ServoState, torque_after: bool, t: float, ram_reset: Iterable[str]) -> None:
        """Only record the torque flag: ``xs_sdk_sim.py`` only logs a reboot."""
        j.torque = bool(torque_after)

    def set_mode_torque_off(self, j: ServoState, mode: str, profile_type: str, t: float) -> None:
        """An EEPROM mode / profile-type change: goals cleared, the joint stays where it is."""
        j.mode, j.profile_type = mode, profile_type
        j.vel_goal, j.pwm_goal = 0.0, 0.0
        j.pos_goal, j.waypoints = j.q, []

    # ------------------------------------------------------------------ goals
    def command(self, j: ServoState, value: float, t: float, quantized: bool = False) -> None:
        """Store a goal as ``xs_sdk_sim.py`` does (torque does not matter; no quantisation)."""
        if j.mode == "velocity":
            j.vel_goal = value
        elif j.mode in EFFORT_MODES:
            j.pwm_goal = value
        else:
            j.pos_goal = value
            j.waypoints = self._waypoints(j, value)

    # ------------------------------------------------------------------ time
    def advance(self, joints: dict[str, ServoState], t_a: float, t_b: float) -> list[StopEvent]:
        """One nominal tick of ``1/rate_hz`` of motion, whatever t_b − t_a is.

        Returns:
            One StopEvent per new contact (only with ``enforce_limits``), stamped t_b.
        """
        events: list[StopEvent] = []
        p = self.profile
        for name, j in joints.items():
            q_old = j.q
            if j.mode == "velocity":
                j.q = j.q + j.vel_goal / p.rate_hz
            elif j.mode in EFFORT_MODES:
                j.q = j.q + j.pwm_goal / INTERBOTIX_SIM_PWM_DIVISOR
            elif j.waypoints:
                j.q = j.waypoints.pop(0)
            if p.enforce_limits and j.spec.has_stops:
                side = "lower" if j.q < j.spec.lower else "upper" if j.q > j.spec.upper else None
                if side is not None:
                    j.q = j.spec.lower if side == "lower" else j.spec.upper
                    if j.contact != side:
                        events.append(StopEvent(name, side, j.q, t_b))
                j.contact = side
            j.v = (j.q - q_old) * p.rate_hz
        return events

    # ------------------------------------------------------------------ internals
    def _waypoints(self, j: ServoState, goal: float) -> list[float]:
        pv = j.profile_velocity
        if pv > INTERBOTIX_SIM_TIMED_MOVE_MIN_MS:
            n = round(pv / 1000.0 * self.profile.rate_hz + 1)
            return [float(x) for x in np.linspace(j.q, goal, n)]
        return [goal]


def make_engine(profile: SimProfile) -> ExactEngine | NominalEngine:
    """Return the engine a profile asks for: :class:`NominalEngine` if ``nominal_integration``."""
    return NominalEngine(profile) if profile.nominal_integration else ExactEngine(profile)
