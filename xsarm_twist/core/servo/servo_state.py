"""The state of one model servo: operating modes, goals and the XL430 control-table registers.

:class:`ServoState` is what one Dynamixel holds: its mode and Dynamixel profile, torque, the three
goals (velocity, position, PWM) and the registers the model stores but does not derive from its
motion (gains, IDs, limits, ...; :data:`xsarm_twist.core.servo.dynamixel.CONTROL_TABLE`). Its motion
fields belong to the integration engine in use (:mod:`xsarm_twist.core.servo.engines`). The module also
holds the value types the servo bank takes and returns: :class:`JointSpec` (one joint),
:class:`JointReading` (one joint-state sample) and :class:`StopEvent` (a stop contact), and
:func:`read_derived_register` (a register whose value is the servo's state).

Example:
    >>> s = ServoState(JointSpec("waist", -3.14, 3.14, 3.14), 0.5)
    >>> s.mode, s.pos_goal, s.regs["Moving_Threshold"]
    ('position', 0.5, 10)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.motion import Piece, hold

__all__ = [
    "MODES",
    "POSITION_MODES",
    "EFFORT_MODES",
    "CURRENT_MODES",
    "JointSpec",
    "JointReading",
    "StopEvent",
    "ServoState",
    "DERIVED_REGISTERS",
    "RAM_RESET",
    "read_derived_register",
]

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


class ServoState:
    """Mutable state of one model servo: registers, goals, and the engine's motion fields.

    The exact engine keeps ``plan`` (a list of :class:`~xsarm_twist.core.servo.motion.Piece`) and
    ``contact``; the nominal engine keeps ``q``, ``v``, ``waypoints`` and ``contact``.
    """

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
        self.plan: list[Piece] = hold(0.0, q0)  # closed-form motion (non-nominal profiles)
        self.contact: str | None = None  # 'lower' / 'upper' while resting against a stop
        self.q = q0  # state of the nominal (interbotix-sim) integrator
        self.v = 0.0
        self.waypoints: list[float] = []
        # registers the model stores but does not derive from its state (gains, IDs, limits, ...)
        self.regs: dict[str, int] = {
            name: reg.default for name, reg in dxl.CONTROL_TABLE.items() if name not in DERIVED_REGISTERS
        }


DERIVED_REGISTERS = frozenset({
    "Torque_Enable", "Operating_Mode", "Profile_Velocity", "Profile_Acceleration", "Goal_Position",
    "Goal_Velocity", "Goal_PWM", "Present_Position", "Present_Velocity", "Present_PWM", "Present_Load",
    "Moving", "Moving_Status", "Realtime_Tick", "Velocity_Trajectory", "Position_Trajectory",
    "Hardware_Error_Status",
})
"""Registers whose value is the model's state rather than a stored number."""

RAM_RESET = tuple(
    name for name, reg in dxl.CONTROL_TABLE.items() if not reg.eeprom and name not in DERIVED_REGISTERS
)
"""Stored RAM registers that a reboot puts back to their initial values."""


def read_derived_register(s: ServoState, name: str, q: float, v: float, time: float) -> int:
    """Return a register whose value is the servo's state (:data:`DERIVED_REGISTERS`), raw units.

    Args:
        s: The servo.
        name: A name in :data:`DERIVED_REGISTERS`.
        q: Its present position [rad] (from the engine).
        v: Its present velocity [rad/s].
        time: Model time [s] (Realtime_Tick).

    Returns:
        Ticks (positions), 0.229 rpm counts (velocities), ms or profile units (Profile_*), the
        mode's register value, 0/1 flags; Present_Load and Hardware_Error_Status are their defaults
        (no load model, no fault).
    """
    if name == "Torque_Enable":
        return int(s.torque)
    if name == "Operating_Mode":
        return dxl.OPERATING_MODE_VALUES[s.mode]
    if name == "Profile_Velocity":
        return int(s.profile_velocity)
    if name == "Profile_Acceleration":
        return int(s.profile_acceleration)
    if name == "Goal_Position":
        return int(dxl.position_to_raw(s.pos_goal))
    if name == "Goal_Velocity":
        return int(round(s.vel_goal / dxl.VELOCITY_UNIT))
    if name == "Goal_PWM":
        return int(s.pwm_goal)
    if name in ("Present_Position", "Position_Trajectory"):
        return int(dxl.position_to_raw(q))
    if name in ("Present_Velocity", "Velocity_Trajectory"):
        return dxl.velocity_raw_nearest(v)
    if name == "Present_PWM":
        return int(s.pwm_goal) if s.mode == "pwm" and s.torque else 0
    if name == "Moving":
        return int(abs(dxl.velocity_raw_nearest(v)) > s.regs["Moving_Threshold"])
    if name == "Moving_Status":
        return 2 if abs(dxl.velocity_raw_nearest(v)) > s.regs["Moving_Threshold"] else 1
    if name == "Realtime_Tick":
        return int(time * 1000.0) % 32768
    return int(dxl.CONTROL_TABLE[name].default)  # Present_Load, Hardware_Error_Status
