"""Units and register semantics of the DYNAMIXEL XL430-W250 as the Interbotix driver uses them.

The PX100's five servos are XL430-W250s. The Interbotix driver (through dynamixel-workbench) maps
raw register values to SI units with the constants below; the servo model in
:mod:`xsarm_twist.core.servo.bank` uses the same mapping so that a simulated joint state carries the
same quantisation as one read from the bus.

Notation (raw = the integer in the control-table register):

=====================  ==========================================  =============================
register               unit of one raw count                       SI value
=====================  ==========================================  =============================
Present/Goal_Position  2π/4096 rad, raw 2048 = 0 rad               0.00153398 rad
Present/Goal_Velocity  0.229 rpm                                   0.0239808 rad/s (driver)
Velocity_Limit         0.229 rpm; the PX100 writes 131             3.1414848 rad/s
Profile_Acceleration   214.577 rev/min² (velocity-based profile)   0.374517 rad/s²
                       1 ms (time-based profile)
Profile_Velocity       0.229 rpm (velocity-based profile)
                       1 ms = total move time (time-based profile)
Goal_PWM               0.113 %; PWM_Limit 885                      no-load 57 rpm @ 11.1 V
=====================  ==========================================  =============================

:data:`CONTROL_TABLE` lists the XL430's registers by the names xs_sdk's register services pass
through (``Profile_Velocity``, ``Position_P_Gain``, ...), with address, size, access, area
(EEPROM registers are writable only with torque off) and initial value; the servo model stores
and acts on them.

Sources: the ROBOTIS e-Manual (XL430-W250 control table) and the Interbotix driver.

Example:
    >>> goal_velocity_raw(-0.05), velocity_from_raw(goal_velocity_raw(-0.05))
    (-2, -0.0479616)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TICKS_PER_REV = 4096
"""Encoder resolution [ticks/rev]."""

CENTER_TICK = 2048
"""Raw position that the driver maps to 0 rad."""

RAD_PER_TICK = math.pi / CENTER_TICK
"""One position tick [rad] (2π/4096)."""

VELOCITY_UNIT_RPM = 0.229
"""One Present/Goal_Velocity count [rev/min]."""

VELOCITY_UNIT = 0.0239808
"""One velocity count [rad/s] as the driver converts it (0.229 rpm · 0.10472).

The exact value of 0.229 rpm is 0.02398082 rad/s (:data:`VELOCITY_UNIT_EXACT`); the relative
difference, 3e-7, is far below anything measurable. The model uses the driver's constant both for
the servo's own speed and for the reported velocity, so a servo running at a constant goal reports
exactly the goal it was sent.
"""

VELOCITY_UNIT_EXACT = VELOCITY_UNIT_RPM * 2.0 * math.pi / 60.0
"""0.229 rpm in rad/s without the driver's rounding (0.0239808239...)."""

VELOCITY_LIMIT_RAW = 131
"""Velocity_Limit that the PX100 motor config writes to every servo [0.229 rpm counts]."""

VELOCITY_LIMIT = VELOCITY_LIMIT_RAW * VELOCITY_UNIT
"""Velocity_Limit in SI [rad/s] (3.1414848, just under π)."""

PROFILE_ACCEL_UNIT_REV_MIN2 = 214.577
"""One Profile_Acceleration count in a velocity-based profile [rev/min²]."""

PROFILE_ACCEL_UNIT = PROFILE_ACCEL_UNIT_REV_MIN2 * 2.0 * math.pi / 3600.0
"""One Profile_Acceleration count in a velocity-based profile [rad/s²] (0.374517)."""

RAMP_MS_PER_COUNT = 64.0
"""The e-Manual's ramp-time factor: t1 = 64 · ΔVelocity / Profile_Acceleration [ms].

64 is the firmware's rounding of 0.229 · 60000 / 214.577 = 64.033; the model uses 64 so that
ramp durations match the e-Manual formula, which makes the acceleration it applies
(:func:`profile_acceleration_rad_s2`) 0.05 % larger than ``count · PROFILE_ACCEL_UNIT``.
"""

PROFILE_MAX = 32767
"""Largest value of Profile_Velocity / Profile_Acceleration accepted by the model."""

PWM_LIMIT = 885
"""PWM_Limit of the XL430 [0.113 % counts] (885 ≈ 100 %)."""

NO_LOAD_SPEED = 57.0 * 2.0 * math.pi / 60.0
"""No-load speed at 11.1 V [rad/s] (57 rpm ≈ 5.969 rad/s)."""

PWM_SPEED_PER_COUNT = NO_LOAD_SPEED / PWM_LIMIT
"""Speed per Goal_PWM count in the model's proportional PWM model [rad/s]: PWM 885 → no-load speed."""

PROFILE_TYPES = ("velocity", "time")
"""Values of the Interbotix ``profile_type`` (Drive_Mode bit 2 clear / set)."""


def position_from_raw(raw):
    """Convert a raw Present/Goal_Position to an angle.

    Args:
        raw: Raw position [ticks], scalar or array (any integer, multi-turn values included).

    Returns:
        (raw − 2048) · π/2048 [rad], float or float64 array.
    """
    out = (np.asarray(raw, dtype=float) - CENTER_TICK) * RAD_PER_TICK
    return out if np.ndim(raw) else float(out)


def position_to_raw(position):
    """Convert an angle to the nearest raw position.

    The driver's own rounding of goal positions is not documented; the model rounds
    to the nearest tick (halves to even).

    Args:
        position: Angle [rad], scalar or array.

    Returns:
        Raw position [ticks], int or int64 array.
    """
    raw = np.rint(np.asarray(position, dtype=float) / RAD_PER_TICK) + CENTER_TICK
    return raw.astype(np.int64) if np.ndim(position) else int(raw)


def quantize_position(position):
    """Round an angle to what Present_Position can express.

    Args:
        position: Angle [rad], scalar or array.

    Returns:
        The angle of the nearest tick, (k − 2048) · π/2048 for an integer k [rad].

    Example:
        >>> quantize_position(0.001) == 0.0015339807878856412
        True
    """
    return position_from_raw(position_to_raw(position))


def velocity_from_raw(raw):
    """Convert a raw Present/Goal_Velocity to rad/s (raw · 0.0239808).

    Args:
        raw: Velocity [0.229 rpm counts], scalar or array; fractional values are accepted.

    Returns:
        Angular velocity [rad/s].
    """
    if type(raw) is int:  # the servo bank's per-goal path: the same product without numpy's overhead
        return float(raw) * VELOCITY_UNIT
    out = np.asarray(raw, dtype=float) * VELOCITY_UNIT
    return out if np.ndim(raw) else float(out)


def goal_velocity_raw(velocity):
    """Convert a velocity command to the raw Goal_Velocity the driver writes.

    The driver casts ``cmd / 0.0239808`` to an integer, which truncates toward zero, so any
    command with |cmd| < 0.0239808 rad/s becomes 0 and the servo does not move. No clamping here;
    see :func:`clamp_velocity_raw`.

    Args:
        velocity: Commanded velocity [rad/s], scalar or array, finite.

    Returns:
        Raw goal [0.229 rpm counts], int or int64 array.

    Example:
        >>> goal_velocity_raw(0.02), goal_velocity_raw(-0.05), goal_velocity_raw(1.0)
        (0, -2, 41)
    """
    if type(velocity) is float and math.isfinite(velocity):  # the same truncation, without numpy's overhead
        return math.trunc(velocity / VELOCITY_UNIT)
    raw = np.trunc(np.asarray(velocity, dtype=float) / VELOCITY_UNIT)
    return raw.astype(np.int64) if np.ndim(velocity) else int(raw)


def clamp_velocity_raw(raw, limit: int = VELOCITY_LIMIT_RAW):
    """Limit a raw velocity to ±Velocity_Limit.

    What the servo does with an out-of-range Goal_Velocity arriving by sync-write is not
    documented (probably a data-range error that keeps the old goal); the model clamps, which is
    what a careful client does itself.

    Args:
        raw: Raw velocity [0.229 rpm counts], scalar or array.
        limit: Velocity_Limit [counts], ≥ 0.

    Returns:
        The clamped raw velocity, same type as ``raw``.
    """
    if type(raw) is not int and np.ndim(raw):
        return np.clip(raw, -limit, limit)
    return max(-limit, min(limit, raw))


def quantize_velocity(velocity):
    """Round a velocity to what Present_Velocity can express.

    Present_Velocity is a signed integer count of 0.229 rpm. How the firmware rounds its internal
    estimate is not documented; the model rounds to the nearest count (halves to even), so the
    reported value is within half a count (0.0119904 rad/s) of the true one.

    Args:
        velocity: True angular velocity [rad/s], scalar or array.

    Returns:
        k · 0.0239808 for the nearest integer k [rad/s].
    """
    out = np.rint(np.asarray(velocity, dtype=float) / VELOCITY_UNIT) * VELOCITY_UNIT
    return out if np.ndim(velocity) else float(out)


def check_profile_type(profile_type: str) -> str:
    """Return ``profile_type`` lower-cased, or raise if it is not 'velocity' or 'time'.

    Raises:
        ValueError: unknown profile type; the message lists the valid ones.
    """
    if not isinstance(profile_type, str) or profile_type.lower() not in PROFILE_TYPES:
        raise ValueError(f"profile_type must be one of {list(PROFILE_TYPES)}, got {profile_type!r}")
    return profile_type.lower()


def check_profile_value(name: str, value) -> int:
    """Return a Profile_Velocity / Profile_Acceleration value as an int in [0, 32767].

    Args:
        name: The register name, for the error message.
        value: An integer (or an integral float).

    Raises:
        ValueError: not an integer in range.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be an integer in [0, {PROFILE_MAX}], got {value!r}")
    if not math.isfinite(value) or value != int(value) or not 0 <= value <= PROFILE_MAX:
        raise ValueError(f"{name} must be an integer in [0, {PROFILE_MAX}], got {value!r}")
    return int(value)


def profile_acceleration_rad_s2(profile_acceleration: int) -> float:
    """Return the acceleration a velocity-based profile applies [rad/s²].

    Derived from the e-Manual's timing (a change of Δ velocity counts takes 64·Δ/P ms), i.e.
    P · 0.0239808 / 0.064 = P · 0.374700 rad/s²; the data-sheet unit 214.577 rev/min² gives
    0.374517 rad/s² per count (0.05 % less). 0 means unlimited and returns ``inf``.

    Args:
        profile_acceleration: Profile_Acceleration [214.577 rev/min² counts], ≥ 0.
    """
    p = check_profile_value("profile_acceleration", profile_acceleration)
    return math.inf if p == 0 else p * VELOCITY_UNIT * 1000.0 / RAMP_MS_PER_COUNT


def velocity_ramp_time(profile_type: str, profile_acceleration: int, goal_raw: float, current_raw: float) -> float:
    """Return how long a velocity-mode servo takes to reach a new Goal_Velocity.

    - ``time`` profile: Profile_Acceleration is the ramp time in ms, whatever the size of the
      change. (The firmware caps the accel time at 50 % of Profile_Velocity only in the position
      modes, where Profile_Velocity is the total move time; velocity mode ignores Profile_Velocity.)
    - ``velocity`` profile: constant acceleration, t1 = 64 · |goal − current| / Profile_Acceleration
      ms with both velocities in raw counts (e-Manual).
    - Profile_Acceleration 0 = unlimited acceleration: no ramp, returns 0.

    Args:
        profile_type: 'velocity' or 'time'.
        profile_acceleration: Profile_Acceleration register value, integer in [0, 32767].
        goal_raw: New Goal_Velocity [0.229 rpm counts].
        current_raw: Present velocity [0.229 rpm counts]; may be fractional (mid-ramp).

    Returns:
        Ramp duration [s] (not ms).

    Raises:
        ValueError: unknown profile type or out-of-range Profile_Acceleration.

    Example:
        >>> velocity_ramp_time("time", 300, 41, 0), velocity_ramp_time("velocity", 15, 41, 0)
        (0.3, 0.17493333333333333)
    """
    kind = check_profile_type(profile_type)
    p = check_profile_value("profile_acceleration", profile_acceleration)
    if p == 0 or goal_raw == current_raw:
        return 0.0
    if kind == "time":
        return p / 1000.0
    return RAMP_MS_PER_COUNT * abs(float(goal_raw) - float(current_raw)) / p / 1000.0


def time_profile_durations(profile_velocity: int, profile_acceleration: int) -> tuple[float, float]:
    """Return (accel time, total time) of a time-based position move [s].

    In a time-based profile Profile_Velocity is the total move time t3 and Profile_Acceleration
    the acceleration time t1, both in ms; the firmware limits t1 to 50 % of t3.

    Args:
        profile_velocity: Move time [ms], integer in [0, 32767]; 0 = unlimited (a step).
        profile_acceleration: Accel time [ms], integer in [0, 32767].

    Example:
        >>> time_profile_durations(2000, 300), time_profile_durations(400, 300)
        ((0.3, 2.0), (0.2, 0.4))
    """
    t3 = check_profile_value("profile_velocity", profile_velocity)
    t1 = check_profile_value("profile_acceleration", profile_acceleration)
    return min(t1, t3 / 2.0) / 1000.0, t3 / 1000.0


# ---------------------------------------------------------------------------- control table
@dataclass(frozen=True)
class Register:
    """One entry of the XL430-W250 control table (protocol 2.0), by the name xs_sdk passes through.

    Attributes:
        name: Control-table name as DYNAMIXEL Workbench spells it (``Profile_Velocity``).
        address: Byte address in the control table.
        size: Size [bytes] (1, 2 or 4); values are signed for the goal/present registers.
        writable: False for read-only registers (Present_*, Moving, Hardware_Error_Status, ...).
        eeprom: True for the EEPROM area, which the servo only lets you write with torque off.
        default: Value after power-up or reboot (the e-Manual's initial value) [raw].
        low: Smallest value accepted by a write [raw].
        high: Largest value accepted by a write [raw].
    """

    name: str
    address: int
    size: int
    writable: bool
    eeprom: bool
    default: int
    low: int
    high: int


def _reg(name, address, size, writable, eeprom, default, low=None, high=None) -> Register:
    if low is None:
        low, high = (0, 2 ** (8 * size) - 1) if size < 4 else (-(2 ** 31), 2 ** 31 - 1)
    return Register(name, address, size, writable, eeprom, default, low, high)


CONTROL_TABLE: dict[str, Register] = {
    r.name: r
    for r in (
        # EEPROM area (torque must be off to write)
        _reg("Model_Number", 0, 2, False, True, 1060),
        _reg("Model_Information", 2, 4, False, True, 0),
        _reg("Firmware_Version", 6, 1, False, True, 46),
        _reg("ID", 7, 1, True, True, 1, 0, 252),
        _reg("Baud_Rate", 8, 1, True, True, 1, 0, 7),
        _reg("Return_Delay_Time", 9, 1, True, True, 250, 0, 254),
        _reg("Drive_Mode", 10, 1, True, True, 0, 0, 13),
        _reg("Operating_Mode", 11, 1, True, True, 3, 0, 16),
        _reg("Secondary_ID", 12, 1, True, True, 255, 0, 255),
        _reg("Protocol_Type", 13, 1, True, True, 2, 1, 2),
        _reg("Homing_Offset", 20, 4, True, True, 0, -1044479, 1044479),
        _reg("Moving_Threshold", 24, 4, True, True, 10, 0, 1023),
        _reg("Temperature_Limit", 31, 1, True, True, 72, 0, 100),
        _reg("Max_Voltage_Limit", 32, 2, True, True, 140, 60, 140),
        _reg("Min_Voltage_Limit", 34, 2, True, True, 60, 60, 140),
        _reg("PWM_Limit", 36, 2, True, True, PWM_LIMIT, 0, PWM_LIMIT),
        _reg("Velocity_Limit", 44, 4, True, True, 265, 0, 1023),
        _reg("Max_Position_Limit", 48, 4, True, True, 4095, 0, 4095),
        _reg("Min_Position_Limit", 52, 4, True, True, 0, 0, 4095),
        _reg("Startup_Configuration", 60, 1, True, True, 0, 0, 3),
        _reg("Shutdown", 63, 1, True, True, 52, 0, 255),
        # RAM area
        _reg("Torque_Enable", 64, 1, True, False, 0, 0, 1),
        _reg("LED", 65, 1, True, False, 0, 0, 1),
        _reg("Status_Return_Level", 68, 1, True, False, 2, 0, 2),
        _reg("Registered_Instruction", 69, 1, False, False, 0),
        _reg("Hardware_Error_Status", 70, 1, False, False, 0),
        _reg("Velocity_I_Gain", 76, 2, True, False, 1920, 0, 16383),
        _reg("Velocity_P_Gain", 78, 2, True, False, 100, 0, 16383),
        _reg("Position_D_Gain", 80, 2, True, False, 0, 0, 16383),
        _reg("Position_I_Gain", 82, 2, True, False, 0, 0, 16383),
        _reg("Position_P_Gain", 84, 2, True, False, 640, 0, 16383),
        _reg("Feedforward_2nd_Gain", 88, 2, True, False, 0, 0, 16383),
        _reg("Feedforward_1st_Gain", 90, 2, True, False, 0, 0, 16383),
        _reg("Bus_Watchdog", 98, 1, True, False, 0, 0, 127),
        _reg("Goal_PWM", 100, 2, True, False, 0, -PWM_LIMIT, PWM_LIMIT),
        _reg("Goal_Velocity", 104, 4, True, False, 0, -1023, 1023),
        _reg("Profile_Acceleration", 108, 4, True, False, 0, 0, PROFILE_MAX),
        _reg("Profile_Velocity", 112, 4, True, False, 0, 0, PROFILE_MAX),
        _reg("Goal_Position", 116, 4, True, False, CENTER_TICK, -1048575, 1048575),
        _reg("Realtime_Tick", 120, 2, False, False, 0),
        _reg("Moving", 122, 1, False, False, 0),
        _reg("Moving_Status", 123, 1, False, False, 0),
        _reg("Present_PWM", 124, 2, False, False, 0),
        _reg("Present_Load", 126, 2, False, False, 0),
        _reg("Present_Velocity", 128, 4, False, False, 0),
        _reg("Present_Position", 132, 4, False, False, CENTER_TICK),
        _reg("Velocity_Trajectory", 136, 4, False, False, 0),
        _reg("Position_Trajectory", 140, 4, False, False, CENTER_TICK),
        _reg("Present_Input_Voltage", 144, 2, False, False, 111),
        _reg("Present_Temperature", 146, 1, False, False, 30),
    )
}
"""The XL430-W250 control table by name: address, size, access, area, initial value and write range.

Initial values and ranges are the e-Manual's; ``Present_Input_Voltage`` (111 = 11.1 V) and
``Present_Temperature`` (30 °C) are the model's constants, since it has no supply or thermal model.
"""

OPERATING_MODE_VALUES = {
    "current": 0,
    "velocity": 1,
    "position": 3,
    "ext_position": 4,
    "current_based_position": 5,
    "pwm": 16,
    "linear_position": 3,
}
"""Operating_Mode register value of each Interbotix mode (``linear_position`` is position mode)."""

DRIVE_MODE_TIME_PROFILE = 4
"""Drive_Mode bit 2: time-based profile (the driver sets it for ``profile_type: time``)."""


def check_register(name: str) -> Register:
    """Return the control-table entry called ``name``.

    Raises:
        ValueError: unknown register; the message lists the valid names.
    """
    if not isinstance(name, str) or name not in CONTROL_TABLE:
        raise ValueError(f"unknown register {name!r}; valid registers: {sorted(CONTROL_TABLE)}")
    return CONTROL_TABLE[name]


def velocity_raw_nearest(velocity):
    """Return the nearest velocity count (Present_Velocity as the servo rounds it, model choice).

    Args:
        velocity: Angular velocity [rad/s], scalar.

    Returns:
        round(velocity / 0.0239808) [0.229 rpm counts], int.
    """
    return int(np.rint(float(velocity) / VELOCITY_UNIT))
