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
  In single-turn position mode the servo keeps Goal_Position inside Min/Max_Position_Limit (the
  motor config writes these registers; xs_sdk takes its joint limits from them): the model clamps
  a position goal to them (``hardware``, ``ideal``), so ``[3.4e38, ...]`` or ``[10, 10, 10, 10]``
  moves each joint to its limit, not through it.
- Position moves never exceed the Velocity_Limit register in the ``hardware`` profile (131 counts
  = π rad/s, as the servo): a Profile_Velocity above it, or 0 ("unlimited"), moves at the limit,
  and a time profile too short for its distance is stretched to cruise at the limit.
- ``linear_position`` (the driver's gripper pseudo-mode, finger position in m) is a position mode
  here with its goal in rad: convert with :func:`xsarm_twist.sim.configs.gripper_angle_from_finger`.
- Mode switches (:meth:`ServoBank.set_operating_mode`) are done with torque off and on again, as
  the driver does, and start from rest: switching a joint into a position mode makes its goal the
  present position (no jump, and no stored velocity turned into a position target); switching into
  velocity mode starts at Goal_Velocity 0, into pwm at Goal_PWM 0. A client that switches a group
  back to position mode can rely on the arm staying where it is until it sends a new position. (The
  ``interbotix-sim`` profile keeps ``xs_sdk_sim.py``'s quirk instead; see above.)
- Registers (:meth:`ServoBank.read_register`, :meth:`ServoBank.write_register`): the XL430
  control table by name (:data:`xsarm_twist.core.servo.dynamixel.CONTROL_TABLE`), in raw units. Profile
  values, goals, torque, mode and profile type (Drive_Mode bit 2) act on the motion; gains and the
  other registers are stored and read back; EEPROM registers need torque off, as on the servo.
  :meth:`ServoBank.reboot` resets RAM registers (so Profile_Velocity/Acceleration become 0) and
  keeps EEPROM.
- Torque off: on the real arm the joints go limp and the arm falls under gravity; the model has no
  gravity and holds the joint still instead. Goals sent while torque is off are ignored.
  Torque on restarts the present mode from rest at the present position; in velocity (pwm) mode
  it resumes the stored Goal_Velocity (Goal_PWM), ramped from rest.

The model is split by concept: :mod:`xsarm_twist.core.servo.profiles` (:class:`SimProfile`,
:func:`get_profile`), :mod:`xsarm_twist.core.servo.motion` (the closed-form motion planner),
:mod:`xsarm_twist.core.servo.servo_state` (one servo's registers and goals, and the value types),
:mod:`xsarm_twist.core.servo.engines` (one engine per integration mode: exact, and ``xs_sdk_sim.py``-like
nominal) and this module (the bank, which checks input and hands it to its engine). The public
names of those modules are importable from here too.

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

import math
from collections.abc import Sequence

import numpy as np

from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.engines import (
    INTERBOTIX_SIM_PWM_DIVISOR,
    INTERBOTIX_SIM_TIMED_MOVE_MIN_MS,
    ExactEngine,
    NominalEngine,
    make_engine,
)
from xsarm_twist.core.servo.motion import STOP_TOLERANCE, evaluate_pieces
from xsarm_twist.core.servo.profiles import PROFILES, SimProfile, get_profile
from xsarm_twist.core.servo.servo_state import (
    CURRENT_MODES,
    DERIVED_REGISTERS,
    EFFORT_MODES,
    MODES,
    POSITION_MODES,
    RAM_RESET,
    JointReading,
    JointSpec,
    ServoState,
    StopEvent,
    read_derived_register,
)

__all__ = [
    "MODES",
    "POSITION_MODES",
    "EFFORT_MODES",
    "CURRENT_MODES",
    "STOP_TOLERANCE",
    "INTERBOTIX_SIM_PWM_DIVISOR",
    "INTERBOTIX_SIM_TIMED_MOVE_MIN_MS",
    "JointSpec",
    "SimProfile",
    "PROFILES",
    "get_profile",
    "JointReading",
    "StopEvent",
    "ExactEngine",
    "NominalEngine",
    "ServoBank",
    "MotionTrace",
]



def _time_step(dt) -> float:
    """``dt`` as a float [s]; ValueError unless a finite number >= 0."""
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt must be a number, got {dt!r}") from None
    if not (math.isfinite(dt) and dt >= 0.0):
        raise ValueError(f"dt must be finite and >= 0, got {dt!r}")
    return dt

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
        self._engine: ExactEngine | NominalEngine = make_engine(profile)
        self._joints = {spec.name: ServoState(spec, float(q)) for spec, q in zip(joints, q0)}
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
            self._engine.switch_mode(j, old_mode, self._time)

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
            self._engine.set_torque(self._joints[name], enable, self._time)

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
        dxl.check_register(name)
        if name not in DERIVED_REGISTERS:
            if name == "Drive_Mode":
                base = j.regs[name] & ~dxl.DRIVE_MODE_TIME_PROFILE
                return base | (dxl.DRIVE_MODE_TIME_PROFILE if j.profile_type == "time" else 0)
            return int(j.regs[name])
        q, v = self._engine.state(j, self._time)
        return read_derived_register(j, name, q, v, self._time)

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
                    self._engine.set_mode_torque_off(j, mode, j.profile_type, self._time)
            elif name == "Drive_Mode":
                j.regs[name] = value & ~dxl.DRIVE_MODE_TIME_PROFILE
                kind = "time" if value & dxl.DRIVE_MODE_TIME_PROFILE else "velocity"
                if kind != j.profile_type:
                    self._engine.set_mode_torque_off(j, j.mode, kind, self._time)
            elif name == "Goal_Position":
                if j.mode in POSITION_MODES and j.torque:
                    self.command_many([n], [dxl.position_from_raw(value)])
                else:
                    j.pos_goal = dxl.position_from_raw(value)
            elif name == "Goal_Velocity":
                goal = dxl.velocity_from_raw(value)
                if j.mode == "velocity" and j.torque:
                    self._engine.command(j, goal, self._time, quantized=True)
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
                if not reg.eeprom or name in DERIVED_REGISTERS or not reg.writable:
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
            self._engine.reboot(self._joints[n], torque_after, self._time, RAM_RESET)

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
            self._engine.command(self._joints[name], value, self._time)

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
        dt = _time_step(dt)
        t_a = self._time
        y = dt - self._time_c
        t_b = t_a + y
        self._time_c = (t_b - t_a) - y
        events = self._engine.advance(self._joints, t_a, t_b)
        self._time = t_b
        return sorted(events, key=lambda e: e.time)

    def step_many(self, dt: float, count: int) -> tuple[np.ndarray, list[StopEvent]]:
        """Advance model time by ``count`` steps of ``dt``: exactly ``count`` calls of :meth:`step`.

        The same time sum (compensated, step by step) and the same stop checks per step, without
        the per-call overhead; for a caller that samples the motion afterwards
        (:class:`MotionTrace`).

        Args:
            dt: Time step [s], finite, >= 0.
            count: Number of steps, an int >= 0.

        Returns:
            (model time after each step [s], shape (count,); the StopEvents of all steps, in time
            order).

        Raises:
            ValueError: negative or non-finite dt, a count that is not an int >= 0.
        """
        if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 0:
            raise ValueError(f"count must be an int >= 0, got {count!r}")
        dt = _time_step(dt)
        times = np.empty(int(count))
        events: list[StopEvent] = []
        advance, joints = self._engine.advance, self._joints
        t_a, c = self._time, self._time_c
        for i in range(int(count)):  # the arithmetic of step(), verbatim
            y = dt - c
            t_b = t_a + y
            c = (t_b - t_a) - y
            events.extend(advance(joints, t_a, t_b))
            times[i] = t_a = t_b
            self._time, self._time_c = t_b, c
        return times, sorted(events, key=lambda e: e.time)

    # ---------------------------------------------------------------- internals
    def _joint(self, name: str) -> ServoState:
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

    def _goal_of(self, j: ServoState) -> float:
        if j.mode == "velocity":
            return j.vel_goal
        if j.mode in EFFORT_MODES:
            return j.pwm_goal
        return j.pos_goal

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        qv = [self._engine.state(j, self._time) for j in self._joints.values()]
        return np.array([x[0] for x in qv], dtype=float), np.array([x[1] for x in qv], dtype=float)


class MotionTrace:
    """The motion a bank's joints have followed, kept plan by plan to be evaluated at many
    instants at once.

    The exact engine (profiles ``hardware`` and ``ideal``) moves each joint along a plan of
    constant-acceleration pieces and replaces the plan whenever a goal changes (or a stop is hit).
    A trace keeps every plan each joint followed and the model time from which it held: call
    :meth:`sync` after each :meth:`ServoBank.command_many` (and after steps that may hit a stop);
    then :meth:`states` returns what :meth:`ServoBank.true_positions` /
    :meth:`ServoBank.true_velocities` returned, or would have returned, at any model times since
    the trace began, in one vectorised evaluation (:func:`xsarm_twist.core.servo.motion.evaluate_pieces`,
    the engine's own formula). The bank stays the only servo model: the trace reads the plans its
    engine made and adds no maths of its own.

    Args:
        bank: The servo bank; its profile must use the exact engine.

    Raises:
        ValueError: a bank with ``nominal_integration`` (its motion is stepped, not planned).

    Example:
        >>> bank = ServoBank([JointSpec("waist", -3.14, 3.14, 3.14)], get_profile("ideal"), [0.0])
        >>> bank.set_operating_mode(["waist"], "velocity")
        >>> trace = MotionTrace(bank)
        >>> _ = bank.step(1.0)
        >>> bank.command("waist", 0.5); trace.sync()
        >>> _ = bank.step(1.0)
        >>> q, v = trace.states([1.0, 2.0])  # at 1.0 s: read before the goal was written
        >>> q[:, 0].tolist(), v[:, 0].tolist()
        ([0.0, 0.5], [0.0, 0.5])
        >>> trace.states([1.0], side="after")[1][:, 0].tolist()
        [0.5]
    """

    def __init__(self, bank: ServoBank) -> None:
        if not isinstance(bank, ServoBank):
            raise ValueError(f"bank must be a ServoBank, got {type(bank).__name__}")
        if not isinstance(bank._engine, ExactEngine):
            raise ValueError("a MotionTrace needs the exact engine (profiles hardware, ideal), not "
                             f"the nominal one of profile {bank.profile.name!r}")
        self._states = list(bank._joints.values())
        self._plans: list[list] = [[] for _ in self._states]
        # per joint: the time each plan took over, where its pieces start, and the pieces' columns
        self._since: list[list[float]] = [[] for _ in self._states]
        self._first: list[list[int]] = [[] for _ in self._states]
        self._pieces: list[tuple[list[float], list[float], list[float], list[float]]] = [
            ([], [], [], []) for _ in self._states]
        self.sync()

    def sync(self) -> None:
        """Take in the plans the bank's joints follow now (nothing for unchanged plans)."""
        for i, j in enumerate(self._states):
            plan = j.plan
            if plan is self._plans[i]:
                continue
            t0s, q0s, v0s, accs = self._pieces[i]
            self._since[i].append(plan[0].t0)  # every plan starts when it is made
            self._first[i].append(len(t0s))
            for piece in plan:
                t0s.append(piece.t0)
                q0s.append(piece.q0)
                v0s.append(piece.v0)
                accs.append(piece.a)
            self._plans[i] = plan

    def states(self, times, side: str = "before") -> tuple[np.ndarray, np.ndarray]:
        """Return the true positions [rad] and velocities [rad/s] at model times ``times`` [s].

        Args:
            times: Model times since the trace began [s], shape (N,), any order.
            side: At an instant a goal was written: ``before`` gives the state read just before
                it (a joint state taken, then a command sent, at the same model time), ``after``
                the state read after it. They differ only where the velocity jumps (no ramp).

        Returns:
            (q, v), each of shape (N, n) in ``bank.joint_names`` order.

        Raises:
            ValueError: times not one-dimensional or not finite, an unknown side.
        """
        if side not in ("before", "after"):
            raise ValueError(f"side must be 'before' or 'after', got {side!r}")
        t = np.asarray(times, dtype=float)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise ValueError(f"times must be finite with shape (N,), got shape {t.shape}")
        q = np.empty((t.size, len(self._states)))
        v = np.empty_like(q)
        for i, (t0s, q0s, v0s, accs) in enumerate(self._pieces):
            t0, q0, v0, a = np.array(t0s), np.array(q0s), np.array(v0s), np.array(accs)
            first = np.array([*self._first[i], len(t0s)])
            plan = np.maximum(np.searchsorted(np.array(self._since[i]), t,
                                              side="left" if side == "before" else "right") - 1, 0)
            start, length = first[plan], np.diff(first)[plan]
            # in that plan, the last piece with t0 <= t (the first if none), as evaluate() picks it
            count = np.zeros(t.size, dtype=int)
            for m in range(int(length.max(initial=1))):
                k = np.minimum(start + m, len(t0s) - 1)
                count += (m < length) & (t0[k] <= t)
            k = start + np.maximum(count - 1, 0)
            q[:, i], v[:, i] = evaluate_pieces(t0[k], q0[k], v0[k], a[k], t)
        return q, v
