"""Servo/motor model of the PX100's joints: Interbotix operating modes on XL430-W250 servos.

A :class:`ServoBank` holds one model servo per joint. It takes commands the way the Interbotix
``xs_sdk`` node writes them to the bus (Goal_Velocity, Goal_Position, Goal_PWM in the operating
mode and Dynamixel profile of each joint), advances model time with :meth:`ServoBank.step`, and
answers :meth:`ServoBank.read` with what the driver would publish in ``sensor_msgs/JointState``.
It has no notion of ROS or wall time; the arm node drives it.

Three named :data:`PROFILES` say how faithful to which original it is:

``hardware``
    The real arm behind the real ``xs_sdk``: 100 Hz joint states with quantised positions
    (4096 ticks/rev) and velocities (0.229 rpm counts), Goal_Velocity clamped to Velocity_Limit
    131 and truncated toward zero in 0.0239808 rad/s steps, velocity changes ramped per
    Profile_Acceleration, mechanical stops at the URDF limits, and a read latency plus stamp
    jitter. The XL430 has no current sensor, so the current modes are rejected.
``interbotix-sim``
    Interbotix's ``xs_sdk_sim.py``: 30 Hz, every tick ``position += cmd/30`` in velocity mode
    (the nominal period, whatever time really passed), ``position += cmd/2000`` in pwm/current
    mode, position moves as ``round(pv/1000·30 + 1)`` linearly spaced waypoints when
    Profile_Velocity > 300 (else a jump), no velocity in the joint state, no ramp, no limits,
    no quantisation, torque requests without effect, and a stored velocity that becomes a
    position target when the joint is switched to a position mode (as its code does).
``ideal``
    An exact servo: goals are followed at once (no ramp) and integrated in closed form, true
    velocities are reported, stops at the URDF limits; the publish rate is configurable.

Behaviour common to the non-nominal profiles (``hardware``, ``ideal``):

- Every joint's motion is a chain of constant-acceleration pieces integrated in closed form, so a
  piecewise-constant velocity or a linear ramp is exact to rounding (no Euler error), and a stop
  contact is located at the exact instant the joint reaches its limit.
- Velocity mode: the last goal persists forever. There is no watchdog: like the real servo (whose
  Bus_Watchdog Interbotix never sets), a joint keeps moving after its client dies.
- A new, different goal restarts the ramp from the present velocity. Re-sending an identical goal
  does not restart it (whether the firmware re-plans on an identical write is not documented).
- Position modes follow the Dynamixel profile: ``time`` (Profile_Velocity = move time [ms],
  Profile_Acceleration = accel time [ms], capped at half the move time, trapezoid) or ``velocity``
  (trapezoid with Profile_Velocity [0.229 rpm] and Profile_Acceleration counts; 0 = unlimited, and
  both 0 = a step). A new goal re-plans from the present position and velocity. Profiles apply in
  the ``ideal`` profile too (they are part of the commanded motion); ``ramp`` only concerns
  velocity mode.
- PWM mode: speed proportional to Goal_PWM, PWM 885 (100 %) = no-load speed 5.97 rad/s, no ramp,
  no load model. ``current`` (where allowed) behaves the same way.
- Mechanical stops (``enforce_limits``, joints with ``has_stops``): the joint stops at the limit,
  its velocity becomes 0, and one :class:`StopEvent` is reported per contact. It stays there
  until a new goal moves it away. On the real arm nothing in the servo stops a joint in velocity
  mode (Min/Max_Position_Limit only act in position mode), so the stop is the arm's structure.
  In single-turn position mode the real firmware keeps goals inside Min/Max_Position_Limit
  (equal to the URDF limits; whether it rejects or clamps a goal beyond them is not in the
  documentation); the model instead drives to the stop and reports it, so the mistake is visible.
- ``linear_position`` (the driver's gripper pseudo-mode, finger position in m) is a position mode
  here with its goal in rad: convert with :func:`xsarm_twist.sim.configs.gripper_angle_from_finger`.
- Mode switches (:meth:`ServoBank.set_operating_mode`) are done with torque off and on again, as
  the driver does, and start from rest: switching a joint into a position mode makes its goal the
  present position (no jump, and no stored velocity turned into a position target); switching into
  velocity mode starts at Goal_Velocity 0, into pwm at Goal_PWM 0. A client that switches a group
  back to position mode can rely on the arm staying where it is until it sends a new position. (The
  ``interbotix-sim`` profile keeps ``xs_sdk_sim.py``'s quirk instead; see above.)
- Registers (:meth:`ServoBank.read_register`, :meth:`ServoBank.write_register`): the XL430
  control table by name (:data:`xsarm_twist.sim.dynamixel.CONTROL_TABLE`), in raw units. Profile
  values, goals, torque, mode and profile type (Drive_Mode bit 2) act on the motion; gains and the
  other registers are stored and read back; EEPROM registers need torque off, as on the servo.
  :meth:`ServoBank.reboot` resets RAM registers (so Profile_Velocity/Acceleration become 0) and
  keeps EEPROM.
- Torque off: on the real arm the joints go limp and the arm falls under gravity; the model has no
  gravity and holds the joint still instead. Goals sent while torque is off are ignored.
  Torque on restarts the present mode from rest at the present position; in velocity (pwm) mode
  it resumes the stored Goal_Velocity (Goal_PWM), ramped from rest.

The model has no position-loop tracking error, no load, backlash or friction, and no bus timing
beyond the read latency; the gripper's fingers (prismatic, derived from the gripper angle) are not
servos and are computed by the caller (:func:`xsarm_twist.sim.configs.finger_position`).

Example:
    >>> bank = ServoBank([JointSpec("waist", -3.14, 3.14, 3.14)], get_profile("ideal"), [0.0])
    >>> bank.set_operating_mode(["waist"], "velocity")
    >>> bank.command("waist", 0.5)
    >>> _ = bank.step(2.0)
    >>> float(bank.read().positions[0])
    1.0
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from xsarm_twist.sim import dynamixel as dxl

MODES = (
    "position",
    "ext_position",
    "velocity",
    "pwm",
    "current",
    "current_based_position",
    "linear_position",
)
"""Operating modes of the Interbotix driver (``linear_position`` is its gripper pseudo-mode)."""

POSITION_MODES = frozenset({"position", "ext_position", "current_based_position", "linear_position"})
"""Modes whose command is a position [rad]."""

EFFORT_MODES = frozenset({"pwm", "current"})
"""Modes whose command is an effort (Goal_PWM counts, or mA)."""

CURRENT_MODES = frozenset({"current", "current_based_position"})
"""Modes that need a current sensor, which the XL430-W250 does not have."""

STOP_TOLERANCE = 1e-12
"""How far [rad] a planned motion may pass a limit by rounding before it counts as a contact."""

INTERBOTIX_SIM_PWM_DIVISOR = 2000.0
"""``xs_sdk_sim.py`` adds cmd/2000 [rad] per tick in pwm and current modes."""

INTERBOTIX_SIM_TIMED_MOVE_MIN_MS = 300
"""``xs_sdk_sim.py`` treats Profile_Velocity > 300 as a move time [ms]; otherwise it jumps."""


@dataclass(frozen=True)
class JointSpec:
    """One servo-driven joint.

    Attributes:
        name: Joint name as in the URDF and the motor config (e.g. ``waist``).
        lower: Lower position limit [rad]; where the mechanical stop is.
        upper: Upper position limit [rad].
        velocity_limit: URDF velocity limit [rad/s], > 0 (informational; the servo clamps at its
            Velocity_Limit register, :data:`dxl.VELOCITY_LIMIT`).
        has_stops: False for a continuous joint (the gripper), whose limits are then ignored.
    """

    name: str
    lower: float
    upper: float
    velocity_limit: float
    has_stops: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"JointSpec.name must be a non-empty string, got {self.name!r}")
        for field_name in ("lower", "upper", "velocity_limit"):
            value = getattr(self, field_name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise ValueError(f"joint {self.name!r}: {field_name} must be a number, got {value!r}")
        if not (math.isfinite(self.velocity_limit) and self.velocity_limit > 0):
            raise ValueError(f"joint {self.name!r}: velocity_limit must be finite and > 0, got {self.velocity_limit!r}")
        if self.has_stops and not (
            math.isfinite(self.lower) and math.isfinite(self.upper) and self.lower < self.upper
        ):
            raise ValueError(
                f"joint {self.name!r}: need finite lower < upper for a joint with stops, "
                f"got lower={self.lower!r}, upper={self.upper!r}"
            )


@dataclass(frozen=True)
class SimProfile:
    """How the model behaves; see the module docstring for the three named profiles.

    Attributes:
        name: ``hardware``, ``interbotix-sim``, ``ideal`` or a name of your own.
        rate_hz: Joint-state publish rate [Hz]; also the tick rate of ``nominal_integration``.
        report_velocity: Fill ``JointReading.velocities`` (else None, like ``xs_sdk_sim.py``).
        report_effort: Fill ``JointReading.efforts`` (zeros: there is no load model).
        ramp: Honour Profile_Acceleration in velocity mode.
        quantize: 4096-tick positions, 0.229 rpm velocities, Goal_Velocity truncated toward zero,
            integer Goal_PWM.
        enforce_limits: Mechanical stops at the URDF limits (clamp, zero velocity, StopEvent).
        clamp_velocity: Goal_Velocity limited to Velocity_Limit 131 counts, Goal_PWM to 885.
        nominal_integration: Emulate ``xs_sdk_sim.py``: every :meth:`ServoBank.step` is one tick
            of exactly ``1/rate_hz`` of motion whatever its ``dt``, plus that node's quirks
            (waypoint moves, torque without effect, stored velocity → position target).
        read_latency_s: Bus read latency [s] added to the stamp.
        stamp_jitter_s: Standard deviation [s] of Gaussian stamp jitter, clipped to ±3σ, seeded.
        substep_s: Largest internal integration step [s], > 0. Motion is integrated in closed form
            and stop contacts are located exactly, so no result depends on it.
        seed: Seed of the jitter generator.
        supports_current_modes: Accept ``current`` and ``current_based_position`` (False for the
            XL430-W250 in ``hardware``).
    """

    name: str
    rate_hz: float
    report_velocity: bool
    report_effort: bool
    ramp: bool
    quantize: bool
    enforce_limits: bool
    clamp_velocity: bool
    nominal_integration: bool
    read_latency_s: float
    stamp_jitter_s: float
    substep_s: float
    seed: int = 0
    supports_current_modes: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"SimProfile.name must be a non-empty string, got {self.name!r}")
        checks = (
            ("rate_hz", self.rate_hz, lambda x: x > 0),
            ("read_latency_s", self.read_latency_s, lambda x: x >= 0),
            ("stamp_jitter_s", self.stamp_jitter_s, lambda x: x >= 0),
            ("substep_s", self.substep_s, lambda x: x > 0),
        )
        for field_name, value, ok in checks:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
                raise ValueError(f"SimProfile.{field_name} out of range: {value!r}")


PROFILES: dict[str, SimProfile] = {
    "hardware": SimProfile(
        name="hardware",
        rate_hz=100.0,
        report_velocity=True,
        report_effort=True,
        ramp=True,
        quantize=True,
        enforce_limits=True,
        clamp_velocity=True,
        nominal_integration=False,
        read_latency_s=0.002,
        stamp_jitter_s=0.0002,
        substep_s=0.001,
        supports_current_modes=False,
    ),
    "interbotix-sim": SimProfile(
        name="interbotix-sim",
        rate_hz=30.0,
        report_velocity=False,
        report_effort=False,
        ramp=False,
        quantize=False,
        enforce_limits=False,
        clamp_velocity=False,
        nominal_integration=True,
        read_latency_s=0.0,
        stamp_jitter_s=0.0,
        substep_s=1.0 / 30.0,
    ),
    "ideal": SimProfile(
        name="ideal",
        rate_hz=100.0,
        report_velocity=True,
        report_effort=False,
        ramp=False,
        quantize=False,
        enforce_limits=True,
        clamp_velocity=False,
        nominal_integration=False,
        read_latency_s=0.0,
        stamp_jitter_s=0.0,
        substep_s=0.001,
    ),
}
"""The named profiles: ``hardware``, ``interbotix-sim``, ``ideal``."""


def get_profile(name: str, **overrides) -> SimProfile:
    """Return a named profile, optionally with some fields replaced.

    Args:
        name: ``hardware``, ``interbotix-sim`` or ``ideal``.
        **overrides: SimProfile fields to change, e.g. ``rate_hz=50.0, stamp_jitter_s=0.0``.

    Raises:
        ValueError: unknown profile name or field (the message lists the valid ones), or an
            out-of-range value.

    Example:
        >>> get_profile("hardware", read_latency_s=0.005).read_latency_s
        0.005
    """
    if name not in PROFILES:
        raise ValueError(f"unknown simulation profile {name!r}; valid profiles: {sorted(PROFILES)}")
    valid = [f.name for f in dataclasses.fields(SimProfile)]
    unknown = sorted(set(overrides) - set(valid))
    if unknown:
        raise ValueError(f"unknown SimProfile field(s) {unknown}; valid fields: {valid}")
    return dataclasses.replace(PROFILES[name], **overrides)


@dataclass
class JointReading:
    """One joint-state sample as the driver would report it.

    Attributes:
        positions: Joint positions [rad], shape (n,), in ``ServoBank.joint_names`` order
            (quantised in the ``hardware`` profile).
        velocities: Joint velocities [rad/s], shape (n,), or None when the profile reports none.
        efforts: Efforts, shape (n,) (zeros: no load model), or None.
        stamp_offset_s: Add to the true sample time to get the message stamp [s]
            (read latency + jitter).
    """

    positions: np.ndarray
    velocities: np.ndarray | None
    efforts: np.ndarray | None
    stamp_offset_s: float


@dataclass(frozen=True)
class StopEvent:
    """A joint reached a mechanical stop.

    Attributes:
        joint: Joint name.
        limit: ``'lower'`` or ``'upper'``.
        position: The limit it stopped at [rad].
        time: Model time of the contact [s].
    """

    joint: str
    limit: str
    position: float
    time: float


class _Piece(NamedTuple):
    """Constant acceleration from absolute time t0 on: q(t) = q0 + v0·h + a·h²/2, h = t − t0."""

    t0: float
    q0: float
    v0: float
    a: float


def _hold(t: float, q: float) -> list[_Piece]:
    return [_Piece(t, q, 0.0, 0.0)]


def _evaluate(plan: list[_Piece], t: float) -> tuple[float, float]:
    """Return (position [rad], velocity [rad/s]) of a plan at absolute time t."""
    piece = plan[0]
    for candidate in reversed(plan):
        if candidate.t0 <= t:
            piece = candidate
            break
    h = t - piece.t0
    return piece.q0 + h * (piece.v0 + 0.5 * piece.a * h), piece.v0 + piece.a * h


def _plan_velocity_change(t: float, q: float, v: float, goal: float, ramp_s: float) -> list[_Piece]:
    """Linear ramp from velocity v to goal over ramp_s, then constant velocity forever."""
    if ramp_s <= 0.0 or goal == v:
        return [_Piece(t, q, goal, 0.0)]
    return [
        _Piece(t, q, v, (goal - v) / ramp_s),
        _Piece(t + ramp_s, q + 0.5 * (v + goal) * ramp_s, goal, 0.0),
    ]


def _plan_time_profile(t: float, q: float, v: float, goal: float, t_acc: float, t_total: float) -> list[_Piece]:
    """Time-based trapezoid: reach goal at rest after t_total, accelerating over t_acc at each end.

    From a present velocity v the first ramp goes v → v_peak, so the area condition is
    v·t_acc/2 + v_peak·(t_total − t_acc) = goal − q.
    """
    if t_total <= 0.0:
        return _hold(t, goal)
    v_peak = (goal - q - 0.5 * v * t_acc) / (t_total - t_acc)
    plan: list[_Piece] = []
    q_now = q
    if t_acc > 0.0:
        plan.append(_Piece(t, q, v, (v_peak - v) / t_acc))
        q_now = q + 0.5 * (v + v_peak) * t_acc
    cruise = t_total - 2.0 * t_acc
    if cruise > 0.0:
        plan.append(_Piece(t + t_acc, q_now, v_peak, 0.0))
        q_now += v_peak * cruise
    if t_acc > 0.0:
        plan.append(_Piece(t + t_total - t_acc, q_now, v_peak, -v_peak / t_acc))
    plan.append(_Piece(t + t_total, goal, 0.0, 0.0))
    return plan


def _plan_bounded(t: float, q: float, v: float, goal: float, v_max: float, a_max: float) -> list[_Piece]:
    """Velocity-based profile: fastest move to goal at rest with |v| ≤ v_max, |a| ≤ a_max.

    Either bound may be ``inf`` (Dynamixel 0 = unlimited). From a present velocity v it first
    brakes if moving away or unable to stop before the goal, then runs a trapezoid (or triangle).
    """
    if math.isinf(a_max):
        if math.isinf(v_max) or goal == q:
            return _hold(t, goal)
        s = 1.0 if goal > q else -1.0
        return [_Piece(t, q, s * v_max, 0.0), _Piece(t + abs(goal - q) / v_max, goal, 0.0, 0.0)]
    plan: list[_Piece] = []
    for _ in range(3):  # at most: brake (moving away), brake (overshoot), final approach
        d = goal - q
        if d == 0.0 and v == 0.0:
            break
        s = (1.0 if d > 0.0 else -1.0) if d != 0.0 else math.copysign(1.0, v)
        dist, u = s * d, s * v
        if u < 0.0 or u * u / (2.0 * a_max) >= dist:
            # moving away, or cannot stop short of the goal: brake to rest first
            brake = abs(u) / a_max
            plan.append(_Piece(t, q, v, -math.copysign(a_max, v)))
            q, t, v = q + 0.5 * v * brake, t + brake, 0.0
            if abs(goal - q) <= STOP_TOLERANCE * max(1.0, abs(goal)):
                q = goal
            continue
        v_peak = min(v_max, math.sqrt(a_max * dist + 0.5 * u * u))
        t1 = abs(v_peak - u) / a_max
        d1 = abs(v_peak * v_peak - u * u) / (2.0 * a_max)
        t3 = v_peak / a_max
        d3 = v_peak * v_peak / (2.0 * a_max)
        d2 = max(0.0, dist - d1 - d3)
        t2 = d2 / v_peak
        if t1 > 0.0:
            plan.append(_Piece(t, q, v, s * math.copysign(a_max, v_peak - u)))
        if t2 > 0.0:
            plan.append(_Piece(t + t1, q + s * d1, s * v_peak, 0.0))
        plan.append(_Piece(t + t1 + t2, q + s * (d1 + d2), s * v_peak, -s * a_max))
        plan.append(_Piece(t + t1 + t2 + t3, goal, 0.0, 0.0))
        return plan
    plan.append(_Piece(t, goal, 0.0, 0.0))
    return plan


def _first_contact(piece: _Piece, h_lo: float, h_hi: float, limit: float, side: float) -> float | None:
    """Return the first h in [h_lo, h_hi] (from piece.t0) at which the piece runs into ``limit``.

    ``side`` is +1 for an upper, −1 for a lower limit. A contact needs the planned motion to pass
    the limit by more than :data:`STOP_TOLERANCE` within the interval, so that a move planned to
    end exactly at the limit is not a contact; the contact instant is where it reaches the limit.
    """
    q_lo = piece.q0 + h_lo * (piece.v0 + 0.5 * piece.a * h_lo)
    v_lo = piece.v0 + piece.a * h_lo
    # excursion beyond the limit: e(h) = c + b·h + A·h², h measured from h_lo
    c, b, A, H = side * (q_lo - limit), side * v_lo, 0.5 * side * piece.a, h_hi - h_lo
    e_max = max(c, c + b * H + A * H * H)
    if A < 0.0 and 0.0 < -b / (2.0 * A) < H:
        e_max = max(e_max, c - b * b / (4.0 * A))
    if e_max <= STOP_TOLERANCE:
        return None
    if c >= 0.0:
        return h_lo
    if A == 0.0:
        h = -c / b
    else:
        root = math.sqrt(max(0.0, b * b - 4.0 * A * c))
        qq = -0.5 * (b + math.copysign(root, b))
        roots = [qq / A] + ([c / qq] if qq != 0.0 else [])
        h = min((r for r in roots if r >= 0.0), default=H)
    return h_lo + min(max(h, 0.0), H)


class _Joint:
    """Mutable state of one model servo (registers and motion)."""

    __slots__ = (
        "spec", "mode", "profile_type", "profile_velocity", "profile_acceleration", "torque",
        "vel_goal", "pos_goal", "pwm_goal", "plan", "contact", "q", "v", "waypoints", "regs",
    )

    def __init__(self, spec: JointSpec, q0: float) -> None:
        self.spec = spec
        # the driver's defaults for a joint the mode config does not mention
        self.mode = "position"
        self.profile_type = "velocity"
        self.profile_velocity = 0
        self.profile_acceleration = 0
        self.torque = True
        self.vel_goal = 0.0  # Goal_Velocity [rad/s]
        self.pos_goal = q0  # Goal_Position [rad]
        self.pwm_goal = 0.0  # Goal_PWM [counts] (or mA in 'current')
        self.plan = _hold(0.0, q0)  # closed-form motion (non-nominal profiles)
        self.contact: str | None = None  # 'lower' / 'upper' while resting against a stop
        self.q = q0  # state of the nominal (interbotix-sim) integrator
        self.v = 0.0
        self.waypoints: list[float] = []
        # registers the model stores but does not derive from its state (gains, IDs, limits, ...)
        self.regs: dict[str, int] = {
            name: reg.default for name, reg in dxl.CONTROL_TABLE.items() if name not in _DERIVED_REGISTERS
        }


_DERIVED_REGISTERS = frozenset({
    "Torque_Enable", "Operating_Mode", "Profile_Velocity", "Profile_Acceleration", "Goal_Position",
    "Goal_Velocity", "Goal_PWM", "Present_Position", "Present_Velocity", "Present_PWM", "Present_Load",
    "Moving", "Moving_Status", "Realtime_Tick", "Velocity_Trajectory", "Position_Trajectory",
    "Hardware_Error_Status",
})
"""Registers whose value is the model's state rather than a stored number."""

_RAM_RESET = tuple(
    name for name, reg in dxl.CONTROL_TABLE.items() if not reg.eeprom and name not in _DERIVED_REGISTERS
)
"""Stored RAM registers that a reboot puts back to their initial values."""


class ServoBank:
    """The servos of one arm, stepped in model time.

    Args:
        joints: One JointSpec per servo, unique names (e.g. waist, shoulder, elbow, wrist_angle,
            gripper).
        profile: The behaviour profile (:data:`PROFILES`, :func:`get_profile`).
        initial_positions: Start positions [rad], shape (n,), in ``joints`` order (e.g. the sleep
            pose); within the limits when the profile enforces them. Everything starts at rest,
            in the driver's default mode (position, velocity profile 0/0), torque on.

    Attributes:
        profile: The SimProfile in use.
        joint_names: Joint names in the order of every array this class returns.
        time: Model time [s] (read-only).
        goals: Present goal per joint (read-only property, a fresh dict).

    Raises:
        ValueError: duplicate or no joints, wrong length, non-finite or out-of-limit start.

    Example:
        >>> bank = ServoBank([JointSpec("elbow", -2.1, 1.6, 3.14)], get_profile("hardware"), [1.5])
        >>> bank.set_operating_mode(["elbow"], "velocity", "time", 2000, 300)
        >>> bank.command("elbow", 1.0)  # trunc(1.0 / 0.0239808) = 41 counts
        >>> round(bank.goals["elbow"], 7)
        0.9832128
        >>> [(e.joint, e.limit, round(e.time, 4)) for e in bank.step(1.0)]
        [('elbow', 'upper', 0.247)]
    """

    def __init__(self, joints: Sequence[JointSpec], profile: SimProfile, initial_positions: Sequence[float]) -> None:
        joints = tuple(joints)
        if not joints or not all(isinstance(j, JointSpec) for j in joints):
            raise ValueError("joints must be a non-empty sequence of JointSpec")
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate joint names in {names}")
        if not isinstance(profile, SimProfile):
            raise ValueError(f"profile must be a SimProfile, got {type(profile).__name__}")
        q0 = np.asarray(initial_positions, dtype=float)
        if q0.shape != (len(joints),):
            raise ValueError(f"initial_positions must have shape ({len(joints)},), got {q0.shape}")
        if not np.all(np.isfinite(q0)):
            raise ValueError(f"initial_positions must be finite, got {q0.tolist()}")
        if profile.enforce_limits:
            for spec, q in zip(joints, q0):
                if spec.has_stops and not spec.lower <= q <= spec.upper:
                    raise ValueError(
                        f"initial position of {spec.name!r} = {q} is outside its limits [{spec.lower}, {spec.upper}]"
                    )
        self.profile = profile
        self.joint_names: tuple[str, ...] = tuple(names)
        self._joints = {spec.name: _Joint(spec, float(q)) for spec, q in zip(joints, q0)}
        self._time = 0.0
        self._time_c = 0.0  # Kahan compensation, so that many small steps add up exactly
        self._rng = np.random.default_rng(profile.seed)

    # ---------------------------------------------------------------- inspection
    @property
    def time(self) -> float:
        """Model time [s] since construction."""
        return self._time

    @property
    def goals(self) -> dict[str, float]:
        """The present goal of each joint in its mode's unit.

        rad/s in velocity mode (after clamping and truncation on ``hardware``), rad in position
        modes, Goal_PWM counts (or mA) in pwm/current mode.
        """
        return {name: self._goal_of(j) for name, j in self._joints.items()}

    def mode(self, joint: str) -> str:
        """Return the operating mode of ``joint`` (one of :data:`MODES`)."""
        return self._joint(joint).mode

    def profile_type(self, joint: str) -> str:
        """Return the profile type of ``joint`` ('velocity' or 'time')."""
        return self._joint(joint).profile_type

    def profile_values(self, joint: str) -> tuple[int, int]:
        """Return (Profile_Velocity, Profile_Acceleration) register values of ``joint``."""
        j = self._joint(joint)
        return j.profile_velocity, j.profile_acceleration

    def torque_enabled(self, joint: str) -> bool:
        """Return whether torque is on for ``joint``."""
        return self._joint(joint).torque

    def true_positions(self) -> np.ndarray:
        """Return the unquantised positions at the present model time [rad], shape (n,)."""
        return self._state()[0]

    def true_velocities(self) -> np.ndarray:
        """Return the unquantised velocities at the present model time [rad/s], shape (n,).

        With ``nominal_integration`` this is the motion of the last tick times the rate.
        """
        return self._state()[1]

    def read(self) -> JointReading:
        """Return the joint state at the present model time, as the driver would report it."""
        q, v = self._state()
        p = self.profile
        if p.quantize:
            q = dxl.quantize_position(q)
            v = dxl.quantize_velocity(v)
        jitter = 0.0
        if p.stamp_jitter_s > 0.0:
            sigma = p.stamp_jitter_s
            jitter = float(np.clip(self._rng.normal(0.0, sigma), -3.0 * sigma, 3.0 * sigma))
        return JointReading(
            positions=q,
            velocities=v if p.report_velocity else None,
            efforts=np.zeros(len(self.joint_names)) if p.report_effort else None,
            stamp_offset_s=p.read_latency_s + jitter,
        )

    # ---------------------------------------------------------------- configuration
    def set_operating_mode(
        self,
        joint_names: Sequence[str],
        mode: str,
        profile_type: str = "velocity",
        profile_velocity: int = 0,
        profile_acceleration: int = 0,
    ) -> None:
        """Set the operating mode and Dynamixel profile of some joints (``set_operating_modes``).

        The driver does this with torque off and switches torque on afterwards; see the module
        docstring for what happens to the stored goals. All arguments are checked before anything
        changes.

        Args:
            joint_names: Joints to configure (a single name is accepted too).
            mode: One of :data:`MODES`, case-insensitive (the handout writes ``PWM``).
            profile_type: 'velocity' or 'time', case-insensitive.
            profile_velocity: Profile_Velocity register, integer in [0, 32767]
                (time profile: move time [ms]; velocity profile: [0.229 rpm]; 0 = unlimited).
            profile_acceleration: Profile_Acceleration register, integer in [0, 32767]
                (time profile: accel time [ms]; velocity profile: [214.577 rev/min²]).

        Raises:
            ValueError: unknown joint, mode or profile type (the message lists the valid ones), a
                current mode on a servo without current sensing, or an out-of-range value.
        """
        names = self._check_names(joint_names)
        mode_l = mode.lower() if isinstance(mode, str) else mode
        valid = [m for m in MODES if self.profile.supports_current_modes or m not in CURRENT_MODES]
        if mode_l not in valid:
            why = " (the XL430-W250 has no current sensor)" if mode_l in CURRENT_MODES else ""
            raise ValueError(f"unknown or unsupported operating mode {mode!r}{why}; valid modes: {valid}")
        kind = dxl.check_profile_type(profile_type)
        pv = dxl.check_profile_value("profile_velocity", profile_velocity)
        pa = dxl.check_profile_value("profile_acceleration", profile_acceleration)
        for name in names:
            j = self._joints[name]
            old_mode = j.mode
            j.mode, j.profile_type, j.profile_velocity, j.profile_acceleration = mode_l, kind, pv, pa
            if self.profile.nominal_integration:
                self._switch_nominal(j, old_mode)
            else:
                # as on the servo: a mode switch starts from rest, with no stored goal turned into motion
                j.vel_goal, j.pwm_goal = 0.0, 0.0
                j.torque = True
                self._enter_mode(j)

    def set_profile_registers(
        self,
        joint_names: Sequence[str],
        profile_velocity: int | None = None,
        profile_acceleration: int | None = None,
    ) -> None:
        """Write Profile_Velocity and/or Profile_Acceleration without a mode switch.

        This is ``set_motor_registers`` as the Interbotix arm API uses it before each move
        (move time and accel time in ms with a time profile). No torque cycle: the motion under
        way is not changed; the new values apply from the next goal on.

        Args:
            joint_names: Joints to write (a single name is accepted too).
            profile_velocity: New Profile_Velocity, integer in [0, 32767], or None to keep it.
            profile_acceleration: New Profile_Acceleration, integer in [0, 32767], or None.

        Raises:
            ValueError: unknown joint or out-of-range value; nothing changes.
        """
        names = self._check_names(joint_names)
        pv = None if profile_velocity is None else dxl.check_profile_value("profile_velocity", profile_velocity)
        pa = None if profile_acceleration is None else dxl.check_profile_value(
            "profile_acceleration", profile_acceleration
        )
        for name in names:
            j = self._joints[name]
            if pv is not None:
                j.profile_velocity = pv
            if pa is not None:
                j.profile_acceleration = pa

    def set_torque(self, joints: Sequence[str], enable: bool) -> None:
        """Switch torque on or off (``torque_enable``).

        Off: the joint stops and holds still (the real arm would fall; the model has no gravity)
        and ignores goals. On: the joint resumes as after a mode switch. With
        ``nominal_integration`` this only records the flag, as ``xs_sdk_sim.py`` only logs it.

        Raises:
            ValueError: unknown joint; nothing changes.
        """
        names = self._check_names(joints)
        for name in names:
            j = self._joints[name]
            was = j.torque
            j.torque = bool(enable)
            if self.profile.nominal_integration or was == j.torque:
                continue
            if j.torque:
                self._enter_mode(j)
            else:
                q, _ = _evaluate(j.plan, self._time)
                j.plan = _hold(self._time, q)

    # ---------------------------------------------------------------- registers
    def read_register(self, joint: str, name: str) -> int:
        """Return one control-table register of one servo, in its raw unit (what ``itemRead`` gives).

        Present_Position / Goal_Position in ticks (2048 = 0 rad), Present/Goal_Velocity in 0.229 rpm
        counts, Profile_* in ms (time profile) or their velocity-profile units, gains as stored.
        Present_Load is 0 (no load model), Hardware_Error_Status is 0 (the model has no fault).

        Args:
            joint: Joint name.
            name: Register name (:data:`dxl.CONTROL_TABLE`), e.g. ``Profile_Velocity``.

        Raises:
            ValueError: unknown joint or register (the message lists the valid names).
        """
        j = self._joint(joint)
        reg = dxl.check_register(name)
        if name not in _DERIVED_REGISTERS:
            if name == "Drive_Mode":
                base = j.regs[name] & ~dxl.DRIVE_MODE_TIME_PROFILE
                return base | (dxl.DRIVE_MODE_TIME_PROFILE if j.profile_type == "time" else 0)
            return int(j.regs[name])
        q, v = self._joint_state(j)
        if name == "Torque_Enable":
            return int(j.torque)
        if name == "Operating_Mode":
            return dxl.OPERATING_MODE_VALUES[j.mode]
        if name == "Profile_Velocity":
            return int(j.profile_velocity)
        if name == "Profile_Acceleration":
            return int(j.profile_acceleration)
        if name == "Goal_Position":
            return int(dxl.position_to_raw(j.pos_goal))
        if name == "Goal_Velocity":
            return int(round(j.vel_goal / dxl.VELOCITY_UNIT))
        if name == "Goal_PWM":
            return int(j.pwm_goal)
        if name in ("Present_Position", "Position_Trajectory"):
            return int(dxl.position_to_raw(q))
        if name in ("Present_Velocity", "Velocity_Trajectory"):
            return dxl.velocity_raw_nearest(v)
        if name == "Present_PWM":
            return int(j.pwm_goal) if j.mode == "pwm" and j.torque else 0
        if name == "Moving":
            return int(abs(dxl.velocity_raw_nearest(v)) > j.regs["Moving_Threshold"])
        if name == "Moving_Status":
            return 2 if abs(dxl.velocity_raw_nearest(v)) > j.regs["Moving_Threshold"] else 1
        if name == "Realtime_Tick":
            return int(self._time * 1000.0) % 32768
        return int(reg.default)  # Present_Load, Hardware_Error_Status

    def write_register(self, joint_names: Sequence[str] | str, name: str, value: int) -> None:
        """Write one register of some servos (``set_motor_registers``), with the servo's checks.

        The value acts as on the servo: Profile_Velocity / Profile_Acceleration shape the next move
        (in a time profile Profile_Velocity is its duration [ms]); Goal_Position / Goal_Velocity /
        Goal_PWM move a joint that is in the matching mode with torque on (otherwise they are only
        stored); Torque_Enable is :meth:`set_torque`; Operating_Mode and Drive_Mode (EEPROM) need
        torque off and switch mode / profile type with the same semantics as
        :meth:`set_operating_mode`; every other register is stored and read back.

        Args:
            joint_names: Joints to write (a single name is accepted too).
            name: Register name (:data:`dxl.CONTROL_TABLE`).
            value: Raw value, an integer in the register's range.

        Raises:
            ValueError: unknown joint or register, read-only register, value out of range, an
                EEPROM register with torque on, or an operating mode this servo does not have;
                nothing changes.
        """
        names = self._check_names(joint_names)
        reg = dxl.check_register(name)
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ValueError(f"{name} must be an integer, got {value!r}")
        value = int(value)
        if not reg.writable:
            raise ValueError(f"register {name} is read-only")
        high = reg.high
        if name == "Goal_Velocity":
            high = min(high, min(self._joints[n].regs["Velocity_Limit"] for n in names))
        elif name == "Goal_PWM":
            high = min(high, min(self._joints[n].regs["PWM_Limit"] for n in names))
        low = -high if name in ("Goal_Velocity", "Goal_PWM") else reg.low
        if not low <= value <= high:
            raise ValueError(f"{name} = {value} is out of range [{low}, {high}]")
        if reg.eeprom:
            on = [n for n in names if self._joints[n].torque]
            if on:
                raise ValueError(f"{name} is an EEPROM register: torque must be off to write it (on for {on})")
        mode = None
        if name == "Operating_Mode":
            valid = {
                v: m for m, v in dxl.OPERATING_MODE_VALUES.items()
                if m != "linear_position" and (self.profile.supports_current_modes or m not in CURRENT_MODES)
            }
            if value not in valid:
                raise ValueError(f"Operating_Mode {value} is not supported; valid values: {valid}")
            mode = valid[value]
        for n in names:
            j = self._joints[n]
            if name == "Torque_Enable":
                self.set_torque([n], bool(value))
            elif name == "Profile_Velocity":
                self.set_profile_registers([n], profile_velocity=value)
            elif name == "Profile_Acceleration":
                self.set_profile_registers([n], profile_acceleration=value)
            elif name == "Operating_Mode":
                if dxl.OPERATING_MODE_VALUES[j.mode] != value:
                    self._set_mode_torque_off(j, mode, j.profile_type)
            elif name == "Drive_Mode":
                j.regs[name] = value & ~dxl.DRIVE_MODE_TIME_PROFILE
                kind = "time" if value & dxl.DRIVE_MODE_TIME_PROFILE else "velocity"
                if kind != j.profile_type:
                    self._set_mode_torque_off(j, j.mode, kind)
            elif name == "Goal_Position":
                if j.mode in POSITION_MODES and j.torque:
                    self.command_many([n], [dxl.position_from_raw(value)])
                else:
                    j.pos_goal = dxl.position_from_raw(value)
            elif name == "Goal_Velocity":
                goal = dxl.velocity_from_raw(value)
                if j.mode == "velocity" and j.torque:
                    if self.profile.nominal_integration:
                        self._command_nominal(j, goal)
                    else:
                        self._command_exact(j, goal, quantized=True)
                else:
                    j.vel_goal = goal
            elif name == "Goal_PWM":
                if j.mode in EFFORT_MODES and j.torque:
                    self.command_many([n], [float(value)])
                else:
                    j.pwm_goal = float(value)
            else:
                j.regs[name] = value

    def load_eeprom(self, joint: str, values: dict[str, int]) -> list[str]:
        """Store a motor config's ``motors:`` entry in the EEPROM registers (start-up, no motion).

        xs_sdk writes these with the motors torqued off before it applies the mode config; the
        model stores them without touching torque or motion. Drive_Mode keeps only its direction
        bits (the profile type is the mode config's); Operating_Mode is the mode config's too.

        Args:
            joint: Joint name.
            values: Register name → raw value (``{"ID": 1, "Velocity_Limit": 131, ...}``).

        Returns:
            One message per entry that was not stored (unknown, derived or out-of-range register);
            the valid ones are stored regardless.

        Raises:
            ValueError: unknown joint.
        """
        j = self._joint(joint)
        problems = []
        for name, value in values.items():
            try:
                reg = dxl.check_register(name)
                if not reg.eeprom or name in _DERIVED_REGISTERS or not reg.writable:
                    raise ValueError(f"{name} is not a stored EEPROM register")
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not reg.low <= value <= reg.high:
                    raise ValueError(f"{name} must be an integer in [{reg.low}, {reg.high}], got {value!r}")
            except ValueError as exc:
                problems.append(str(exc))
                continue
            j.regs[name] = int(value) & ~dxl.DRIVE_MODE_TIME_PROFILE if name == "Drive_Mode" else int(value)
        return problems

    def set_gains(self, joint_names: Sequence[str] | str, gains: dict[str, int]) -> None:
        """Write PID / feedforward gain registers (``set_motor_pid_gains``); all are checked first.

        The model stores the gains and reads them back; its motion does not depend on them (it has
        no position-loop tracking error).

        Args:
            joint_names: Joints to write.
            gains: Register name → raw value, names among Position_P/I/D_Gain,
                Feedforward_1st/2nd_Gain, Velocity_P/I_Gain.

        Raises:
            ValueError: unknown joint or gain name, or a value out of range; nothing changes.
        """
        names = self._check_names(joint_names)
        valid = ("Position_P_Gain", "Position_I_Gain", "Position_D_Gain", "Feedforward_1st_Gain",
                 "Feedforward_2nd_Gain", "Velocity_P_Gain", "Velocity_I_Gain")
        for key, value in gains.items():
            if key not in valid:
                raise ValueError(f"unknown gain register {key!r}; valid: {list(valid)}")
            reg = dxl.CONTROL_TABLE[key]
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not reg.low <= value <= reg.high:
                raise ValueError(f"{key} must be an integer in [{reg.low}, {reg.high}], got {value!r}")
        for n in names:
            for key, value in gains.items():
                self._joints[n].regs[key] = int(value)

    def reboot(self, joint_names: Sequence[str] | str, torque_after: bool) -> None:
        """Reboot some servos (``reboot_motors``): as the DYNAMIXEL Reboot instruction does.

        The servo restarts torqued off, its RAM registers back at their initial values
        (Profile_Velocity = Profile_Acceleration = 0, gains, LED, Bus_Watchdog; goals 0, Goal_Position
        the present position) and its hardware error cleared; EEPROM (Operating_Mode, Drive_Mode
        and so the profile type, limits, IDs) is kept. ``torque_after`` then switches torque on, as
        xs_sdk does when the request's ``enable`` is true. The joint does not move.

        Raises:
            ValueError: unknown joint; nothing changes.
        """
        names = self._check_names(joint_names)
        for n in names:
            j = self._joints[n]
            if self.profile.nominal_integration:  # xs_sdk_sim.py only logs a reboot
                j.torque = bool(torque_after)
                continue
            self.set_torque([n], False)
            q, _ = _evaluate(j.plan, self._time)
            j.profile_velocity, j.profile_acceleration = 0, 0
            j.vel_goal, j.pwm_goal = 0.0, 0.0
            j.pos_goal = dxl.quantize_position(q) if self.profile.quantize else q
            for key in _RAM_RESET:
                j.regs[key] = dxl.CONTROL_TABLE[key].default
            if torque_after:
                self.set_torque([n], True)

    def _set_mode_torque_off(self, j: _Joint, mode: str, profile_type: str) -> None:
        """An EEPROM mode / profile-type change (torque is off): goals cleared, joint at rest."""
        j.mode, j.profile_type = mode, profile_type
        j.vel_goal, j.pwm_goal = 0.0, 0.0
        if self.profile.nominal_integration:
            j.pos_goal, j.waypoints = j.q, []
        else:
            q, _ = _evaluate(j.plan, self._time)
            j.pos_goal = dxl.quantize_position(q) if self.profile.quantize else q
            j.plan = _hold(self._time, q)

    def _joint_state(self, j: _Joint) -> tuple[float, float]:
        if self.profile.nominal_integration:
            return j.q, j.v
        return _evaluate(j.plan, self._time)

    # ---------------------------------------------------------------- commands
    def command(self, joint: str, value: float) -> None:
        """Write one goal (``commands/joint_single``) in the joint's present mode.

        Args:
            joint: Joint name.
            value: rad/s (velocity), rad (position modes), Goal_PWM counts (pwm) or mA (current).

        Raises:
            ValueError: unknown joint or non-finite value; nothing changes.
        """
        self.command_many([joint], [value])

    def command_many(self, joints: Sequence[str], values: Sequence[float]) -> None:
        """Write several goals at once (``commands/joint_group``); all are checked first.

        Args:
            joints: Joint names, unique.
            values: One finite value per joint, in the unit of that joint's mode.

        Raises:
            ValueError: unknown or repeated joint, length mismatch, non-numeric or non-finite
                value; nothing changes.
        """
        names = self._check_names(joints)
        if len(set(names)) != len(names):
            raise ValueError(f"repeated joint in {list(names)}")
        try:
            if isinstance(values, (str, bytes)) or any(isinstance(v, (str, bytes)) for v in values):
                raise TypeError
            vals = [float(v) for v in values]
        except (TypeError, ValueError):
            raise ValueError(f"values must be numbers, got {values!r}") from None
        if len(vals) != len(names):
            raise ValueError(f"got {len(vals)} values for {len(names)} joints {list(names)}")
        bad = [(n, v) for n, v in zip(names, vals) if not math.isfinite(v)]
        if bad:
            raise ValueError(f"non-finite command(s) {bad}; nothing was changed")
        for name, value in zip(names, vals):
            j = self._joints[name]
            if self.profile.nominal_integration:
                self._command_nominal(j, value)
            elif j.torque:
                self._command_exact(j, value)

    # ---------------------------------------------------------------- time
    def step(self, dt: float) -> list[StopEvent]:
        """Advance model time by ``dt`` and return the stops hit meanwhile.

        With ``nominal_integration`` the call is one tick of ``1/rate_hz`` of motion whatever
        ``dt`` is (``xs_sdk_sim.py`` integrates with its nominal period); model time still
        advances by ``dt``.

        Args:
            dt: Time step [s], finite, ≥ 0.

        Returns:
            The StopEvents, in time order (one per new contact).

        Raises:
            ValueError: negative or non-finite dt.
        """
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            raise ValueError(f"dt must be a number, got {dt!r}") from None
        if not (math.isfinite(dt) and dt >= 0.0):
            raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
        t_a = self._time
        y = dt - self._time_c
        t_b = t_a + y
        self._time_c = (t_b - t_a) - y
        events = self._tick_nominal(t_b) if self.profile.nominal_integration else self._advance_exact(t_a, t_b)
        self._time = t_b
        return sorted(events, key=lambda e: e.time)

    # ---------------------------------------------------------------- internals
    def _joint(self, name: str) -> _Joint:
        if name not in self._joints:
            raise ValueError(f"unknown joint {name!r}; valid joints: {list(self.joint_names)}")
        return self._joints[name]

    def _check_names(self, joints: Sequence[str] | str) -> tuple[str, ...]:
        if isinstance(joints, str):
            joints = (joints,)
        try:
            names = tuple(joints)
        except TypeError:
            raise ValueError(f"joints must be a sequence of names, got {joints!r}") from None
        unknown = [n for n in names if not isinstance(n, str) or n not in self._joints]
        if unknown:
            raise ValueError(f"unknown joint(s) {unknown}; valid joints: {list(self.joint_names)}")
        return names

    def _goal_of(self, j: _Joint) -> float:
        if j.mode == "velocity":
            return j.vel_goal
        if j.mode in EFFORT_MODES:
            return j.pwm_goal
        return j.pos_goal

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        if self.profile.nominal_integration:
            q = [j.q for j in self._joints.values()]
            v = [j.v for j in self._joints.values()]
        else:
            qv = [_evaluate(j.plan, self._time) for j in self._joints.values()]
            q, v = [x[0] for x in qv], [x[1] for x in qv]
        return np.array(q, dtype=float), np.array(v, dtype=float)

    # exact (hardware / ideal) -------------------------------------------------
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

    def _effort_speed(self, j: _Joint) -> float:
        return j.pwm_goal * dxl.PWM_SPEED_PER_COUNT

    def _ramp_time(self, j: _Joint, v_now: float, goal: float) -> float:
        if not self.profile.ramp:
            return 0.0
        return dxl.velocity_ramp_time(
            j.profile_type, j.profile_acceleration, goal / dxl.VELOCITY_UNIT, v_now / dxl.VELOCITY_UNIT
        )

    def _plan_position(self, j: _Joint, q: float, v: float, goal: float) -> list[_Piece]:
        t = self._time
        if j.profile_type == "time":
            t_acc, t_total = dxl.time_profile_durations(j.profile_velocity, j.profile_acceleration)
            return _plan_time_profile(t, q, v, goal, t_acc, t_total)
        pv = j.profile_velocity
        if pv == 0:
            v_max = math.inf
        else:
            raw = min(pv, dxl.VELOCITY_LIMIT_RAW) if self.profile.clamp_velocity else pv
            v_max = raw * dxl.VELOCITY_UNIT
        a_max = dxl.profile_acceleration_rad_s2(j.profile_acceleration)
        if math.isinf(v_max) and math.isinf(a_max):
            return _hold(t, goal)
        return _plan_bounded(t, q, v, goal, v_max, a_max)

    def _enter_mode(self, j: _Joint) -> None:
        """Start the present mode from rest at the present position (after a torque cycle)."""
        t = self._time
        q, _ = _evaluate(j.plan, t)
        if j.mode == "velocity":
            j.plan = _plan_velocity_change(t, q, 0.0, j.vel_goal, self._ramp_time(j, 0.0, j.vel_goal))
        elif j.mode in EFFORT_MODES:
            j.plan = [_Piece(t, q, self._effort_speed(j), 0.0)]
        else:
            goal = dxl.quantize_position(q) if self.profile.quantize else q
            j.pos_goal = goal
            j.plan = self._plan_position(j, q, 0.0, goal)

    def _command_exact(self, j: _Joint, value: float, quantized: bool = False) -> None:
        t = self._time
        if j.mode == "velocity":
            goal = value if quantized else self._velocity_goal(value)
            if goal == j.vel_goal:
                return
            j.vel_goal = goal
            q, v = _evaluate(j.plan, t)
            j.plan = _plan_velocity_change(t, q, v, goal, self._ramp_time(j, v, goal))
        elif j.mode in EFFORT_MODES:
            pwm = float(math.trunc(value)) if self.profile.quantize else value
            if self.profile.clamp_velocity and j.mode == "pwm":
                pwm = max(-dxl.PWM_LIMIT, min(dxl.PWM_LIMIT, pwm))
            if pwm == j.pwm_goal:
                return
            j.pwm_goal = pwm
            q, _ = _evaluate(j.plan, t)
            j.plan = [_Piece(t, q, self._effort_speed(j), 0.0)]
        else:
            goal = dxl.quantize_position(value) if self.profile.quantize else value
            if goal == j.pos_goal:
                return
            j.pos_goal = goal
            q, v = _evaluate(j.plan, t)
            j.plan = self._plan_position(j, q, v, goal)

    def _advance_exact(self, t_a: float, t_b: float) -> list[StopEvent]:
        events: list[StopEvent] = []
        if not self.profile.enforce_limits:
            return events
        for name, j in self._joints.items():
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
                    h = _first_contact(piece, lo - piece.t0, hi - piece.t0, limit, side)
                    if h is not None and (hit is None or piece.t0 + h < hit[0]):
                        hit = (piece.t0 + h, side_name, limit)
                if hit is not None:
                    break
            if hit is not None:
                t_c, side_name, limit = hit
                j.plan = _hold(t_c, limit)
                if j.contact != side_name:
                    events.append(StopEvent(name, side_name, limit, t_c))
                j.contact = side_name
            elif j.contact is not None:
                q, _ = _evaluate(j.plan, t_b)
                limit = spec.lower if j.contact == "lower" else spec.upper
                if abs(q - limit) > STOP_TOLERANCE:
                    j.contact = None
        return events

    # nominal (interbotix-sim) ---------------------------------------------------
    def _waypoints(self, j: _Joint, goal: float) -> list[float]:
        pv = j.profile_velocity
        if pv > INTERBOTIX_SIM_TIMED_MOVE_MIN_MS:
            n = round(pv / 1000.0 * self.profile.rate_hz + 1)
            return [float(x) for x in np.linspace(j.q, goal, n)]
        return [goal]

    def _command_nominal(self, j: _Joint, value: float) -> None:
        if j.mode == "velocity":
            j.vel_goal = value
        elif j.mode in EFFORT_MODES:
            j.pwm_goal = value
        else:
            j.pos_goal = value
            j.waypoints = self._waypoints(j, value)

    def _switch_nominal(self, j: _Joint, old_mode: str) -> None:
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

    def _tick_nominal(self, t_b: float) -> list[StopEvent]:
        events: list[StopEvent] = []
        p = self.profile
        for name, j in self._joints.items():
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
