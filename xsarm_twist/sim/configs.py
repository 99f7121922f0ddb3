"""Readers for the Interbotix motor-config and mode-config YAML files, and the gripper geometry.

The Interbotix ``xs_sdk`` (and ``xs_sdk_sim.py``) take two files (Interbotix's config templates):

- the *motor config* (``px100.yaml``): serial port, joint order, sleep pose, joint-state rate,
  groups, grippers and the EEPROM registers of each motor;
- the *mode config* (``modes.yaml``, or the user's own file passed with
  ``xsarm_control.launch.py mode_configs:=/abs/path/file.yaml``): per group and per single joint the
  operating mode, Dynamixel profile and torque.

Our copies live in ``config/`` (``px100.yaml``, ``modes_velocity.yaml``, ``modes_position.yaml``).
Every error names the file and the key, e.g. ``modes.yaml: groups.arm.operating_mode: ...``.

Example:
    >>> round(finger_position(0.0, 0.014, 0.024), 6)
    0.019494
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from xsarm_twist.core.safe_yaml import MAX_YAML_BYTES, YamlError, load_yaml
from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.bank import MODES

ALL_GROUP = "all"
"""The implicit group of every joint in ``joint_order``."""

MODE_KEYS = ("operating_mode", "profile_type", "profile_velocity", "profile_acceleration", "torque_enable")
"""Keys of one group or single entry in a mode config."""


@dataclass(frozen=True)
class GripperConfig:
    """One ``grippers:`` entry of a motor config.

    Fields read as attributes (``g.horn_radius``) or, like the YAML mapping, by key
    (``g["horn_radius"]``).

    Attributes:
        horn_radius: Radius of the servo horn r [m] (0.014 on the PX100).
        arm_length: Length of the link from horn to finger L [m] (0.024).
        left_finger: Name of the left finger joint.
        right_finger: Name of the right finger joint (at minus the left one's position).
    """

    horn_radius: float
    arm_length: float
    left_finger: str = "left_finger"
    right_finger: str = "right_finger"

    def __getitem__(self, key: str):
        if key not in ("horn_radius", "arm_length", "left_finger", "right_finger"):
            raise KeyError(key)
        return getattr(self, key)

    def finger_position(self, gripper_angle):
        """Return the left finger position [m] for a gripper angle [rad] (see :func:`finger_position`)."""
        return finger_position(gripper_angle, self.horn_radius, self.arm_length)


@dataclass(frozen=True)
class MotorConfig:
    """A parsed motor config (``px100.yaml``).

    Attributes:
        path: The file it came from.
        port: Serial port of the U2D2 (e.g. ``/dev/ttyDXL``).
        joint_order: Joint names in the order of the joint-state message.
        sleep_positions: Sleep pose [rad], one per ``joint_order`` entry.
        update_rate: ``joint_state_publisher.update_rate`` [Hz].
        publish_states: ``joint_state_publisher.publish_states``.
        topic_name: ``joint_state_publisher.topic_name`` (relative, e.g. ``joint_states``).
        groups: Group name → joint names, with the implicit ``all`` (= joint_order) first.
        grippers: Gripper joint → :class:`GripperConfig` (horn_radius [m], arm_length [m],
            left_finger, right_finger).
        shadows: The ``shadows`` section as written (the PX100 has none).
        sisters: The ``sisters`` section as written (the PX100 has none).
        motors: Joint → EEPROM registers, e.g. ``{"ID": 1, "Velocity_Limit": 131, ...}``.
    """

    path: str
    port: str
    joint_order: tuple[str, ...]
    sleep_positions: tuple[float, ...]
    update_rate: float
    publish_states: bool
    topic_name: str
    groups: dict[str, tuple[str, ...]]
    grippers: dict[str, GripperConfig]
    shadows: dict = field(default_factory=dict)
    sisters: dict = field(default_factory=dict)
    motors: dict[str, dict[str, int]] = field(default_factory=dict)

    def sleep_position(self, joint: str) -> float:
        """Return the sleep position of one joint [rad].

        Raises:
            ValueError: unknown joint (the message lists the valid ones).
        """
        if joint not in self.joint_order:
            raise ValueError(f"{self.path}: unknown joint {joint!r}; joint_order: {list(self.joint_order)}")
        return self.sleep_positions[self.joint_order.index(joint)]


@dataclass(frozen=True)
class ModeSettings:
    """Operating mode of one group or joint, with the driver's defaults for missing keys.

    Attributes:
        operating_mode: One of :data:`xsarm_twist.core.servo.bank.MODES` (lower case).
        profile_type: 'velocity' or 'time'.
        profile_velocity: Profile_Velocity register (time: move time [ms]; velocity: [0.229 rpm]).
        profile_acceleration: Profile_Acceleration register (time: accel time [ms];
            velocity: [214.577 rev/min²]).
        torque_enable: Torque on after configuration.
    """

    operating_mode: str = "position"
    profile_type: str = "velocity"
    profile_velocity: int = 0
    profile_acceleration: int = 0
    torque_enable: bool = True


@dataclass(frozen=True)
class ModeConfig:
    """A parsed mode config (``modes.yaml`` or the handout's velocity file).

    Attributes:
        path: The file it came from.
        port: The optional ``port`` override, or None.
        groups: Group name → settings, in file order.
        singles: Joint name → settings, in file order.
    """

    path: str
    port: str | None
    groups: dict[str, ModeSettings]
    singles: dict[str, ModeSettings]

    def joint_settings(self, motor: MotorConfig) -> dict[str, ModeSettings]:
        """Resolve the settings of every joint of ``motor``: defaults, then groups, then singles.

        Joints that no entry mentions get the driver defaults (position, velocity profile, 0, 0,
        torque on). The real ``xs_sdk`` leaves such motors torqued off, and ``xs_sdk_sim.py``
        fails at startup if a motor-config group is missing from the mode file (from its code); this
        reader does neither.

        Raises:
            ValueError: a group or single names something ``motor`` does not have.
        """
        settings = {joint: ModeSettings() for joint in motor.joint_order}
        for group, value in self.groups.items():
            if group not in motor.groups:
                raise ValueError(
                    f"{self.path}: groups.{group}: no such group in {motor.path}; groups: {list(motor.groups)}"
                )
            for joint in motor.groups[group]:
                settings[joint] = value
        for joint, value in self.singles.items():
            if joint not in settings:
                raise ValueError(
                    f"{self.path}: singles.{joint}: no such joint in {motor.path}; joints: {list(motor.joint_order)}"
                )
            settings[joint] = value
        return settings


# ------------------------------------------------------------------------ gripper geometry
def _check_gripper_geometry(horn_radius: float, arm_length: float) -> None:
    if not (math.isfinite(horn_radius) and math.isfinite(arm_length) and 0.0 < horn_radius < arm_length):
        raise ValueError(
            f"need 0 < horn_radius < arm_length, got horn_radius={horn_radius!r}, arm_length={arm_length!r}"
        )


def finger_position(gripper_angle, horn_radius: float, arm_length: float):
    """Return the left finger's linear position from the gripper servo angle.

    d = r·sinθ + sqrt(L² − (r·cosθ)²): the horn (radius r) turns by θ and pushes the finger
    through a link of length L (as xs_sdk computes it). The right finger is at −d.

    Args:
        gripper_angle: Gripper joint angle θ [rad], scalar or array.
        horn_radius: r [m], 0.014 on the PX100.
        arm_length: L [m], 0.024 on the PX100; must exceed r.

    Returns:
        d [m] (float or array); 0.019494 at θ = 0, 0.010 at −π/2, 0.038 at +π/2.

    Raises:
        ValueError: not 0 < r < L.
    """
    _check_gripper_geometry(horn_radius, arm_length)
    theta = np.asarray(gripper_angle, dtype=float)
    r, L = horn_radius, arm_length
    d = r * np.sin(theta) + np.sqrt(L * L - (r * np.cos(theta)) ** 2)
    return d if np.ndim(gripper_angle) else float(d)


def gripper_angle_from_finger(finger, horn_radius: float, arm_length: float):
    """Return the gripper angle θ ∈ [−π/2, π/2] that puts the left finger at ``finger``.

    Inverse of :func:`finger_position` on the half-turn where it is monotonic:
    sinθ = (d² + r² − L²) / (2·d·r). Used for the ``linear_position`` pseudo-mode.

    Args:
        finger: Left finger position d [m], scalar or array, within [L − r, L + r].
        horn_radius: r [m].
        arm_length: L [m].

    Raises:
        ValueError: not 0 < r < L, or d outside [L − r, L + r].
    """
    _check_gripper_geometry(horn_radius, arm_length)
    d = np.asarray(finger, dtype=float)
    r, L = horn_radius, arm_length
    if not np.all((d >= L - r) & (d <= L + r)):
        raise ValueError(f"finger position must lie in [{L - r}, {L + r}] m, got {finger!r}")
    theta = np.arcsin(np.clip((d * d + r * r - L * L) / (2.0 * d * r), -1.0, 1.0))
    return theta if np.ndim(finger) else float(theta)


# ------------------------------------------------------------------------ YAML helpers
def _read_yaml(path) -> tuple[str, object]:
    """Read a config file within bounds: size, nesting and aliases (see ``core.safe_yaml``)."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file")
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_YAML_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"{p}: cannot read: {exc.strerror or exc}") from None
    try:
        return str(p), load_yaml(raw)
    except YamlError as exc:
        raise ValueError(f"{p}: not valid YAML: {exc}") from None


def _mapping(path: str, key: str, value, *, optional: bool = True) -> dict:
    if value is None and optional:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"{path}: {key}: expected a mapping, got {type(value).__name__} {value!r}")
    return dict(value)


def _string(path: str, key: str, value) -> str:
    if not isinstance(value, str) or not value:
        raise ValueError(f"{path}: {key}: expected a non-empty string, got {value!r}")
    return value


def _number(path: str, key: str, value, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{path}: {key}: expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{path}: {key}: must be > 0, got {value!r}")
    return float(value)


def _integer(path: str, key: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{path}: {key}: expected an integer in [{lo}, {hi}], got {value!r}")
    return value


def _boolean(path: str, key: str, value) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{path}: {key}: expected true or false, got {value!r}")
    return value


def _no_unknown(path: str, prefix: str, data: dict, allowed) -> None:
    unknown = [k for k in data if k not in allowed]
    if unknown:
        where = f"{prefix}.{unknown[0]}" if prefix else str(unknown[0])
        raise ValueError(f"{path}: {where}: unknown key; valid keys: {list(allowed)}")


# ------------------------------------------------------------------------ motor config
def load_motor_config(path) -> MotorConfig:
    """Read an Interbotix motor config (e.g. ``config/px100.yaml``).

    Required: ``port``, ``joint_order``, ``motors`` (an entry with an ``ID`` for every joint).
    Optional: ``sleep_positions`` (zeros), ``joint_state_publisher`` (update_rate 100,
    publish_states true, topic_name joint_states), ``groups``, ``grippers``, ``shadows``,
    ``sisters``. Other top-level keys are ignored, as by the driver.

    Args:
        path: File path.

    Returns:
        The parsed config; ``groups`` starts with the implicit ``all``.

    Raises:
        FileNotFoundError: no such file.
        ValueError: invalid YAML or content; the message names the file and the key.
    """
    where, data = _read_yaml(path)
    data = _mapping(where, "<top level>", data, optional=False)
    for key in ("port", "joint_order", "motors"):
        if key not in data:
            raise ValueError(f"{where}: {key}: required key is missing")
    port = _string(where, "port", data["port"])

    order = data["joint_order"]
    if not isinstance(order, list) or not order:
        raise ValueError(f"{where}: joint_order: expected a non-empty list of joint names, got {order!r}")
    joint_order = tuple(_string(where, f"joint_order[{i}]", n) for i, n in enumerate(order))
    if len(set(joint_order)) != len(joint_order):
        raise ValueError(f"{where}: joint_order: repeated joint names in {list(joint_order)}")

    sleep = data.get("sleep_positions", [0.0] * len(joint_order))
    if not isinstance(sleep, list) or len(sleep) != len(joint_order):
        raise ValueError(
            f"{where}: sleep_positions: expected a list of {len(joint_order)} numbers (one per joint_order entry), "
            f"got {sleep!r}"
        )
    sleep_positions = tuple(_number(where, f"sleep_positions[{i}]", v) for i, v in enumerate(sleep))

    jsp = _mapping(where, "joint_state_publisher", data.get("joint_state_publisher"))
    _no_unknown(where, "joint_state_publisher", jsp, ("update_rate", "publish_states", "topic_name"))
    update_rate = _number(where, "joint_state_publisher.update_rate", jsp.get("update_rate", 100), positive=True)
    publish_states = _boolean(where, "joint_state_publisher.publish_states", jsp.get("publish_states", True))
    topic_name = _string(where, "joint_state_publisher.topic_name", jsp.get("topic_name", "joint_states"))

    groups: dict[str, tuple[str, ...]] = {ALL_GROUP: joint_order}
    for name, members in _mapping(where, "groups", data.get("groups")).items():
        key = f"groups.{name}"
        if name == ALL_GROUP:
            raise ValueError(f"{where}: {key}: 'all' is implicit (= joint_order) and cannot be redefined")
        if not isinstance(members, list) or not members:
            raise ValueError(f"{where}: {key}: expected a non-empty list of joint names, got {members!r}")
        for i, joint in enumerate(members):
            if joint not in joint_order:
                raise ValueError(f"{where}: {key}[{i}]: {joint!r} is not in joint_order {list(joint_order)}")
            if joint in members[:i]:
                raise ValueError(f"{where}: {key}[{i}]: {joint!r} is listed twice (a group names each joint once)")
        groups[str(name)] = tuple(members)

    grippers: dict[str, GripperConfig] = {}
    for name, spec in _mapping(where, "grippers", data.get("grippers")).items():
        key = f"grippers.{name}"
        if name not in joint_order:
            raise ValueError(f"{where}: {key}: {name!r} is not in joint_order {list(joint_order)}")
        spec = _mapping(where, key, spec, optional=False)
        _no_unknown(where, key, spec, ("horn_radius", "arm_length", "left_finger", "right_finger"))
        for k in ("horn_radius", "arm_length"):
            if k not in spec:
                raise ValueError(f"{where}: {key}.{k}: required key is missing")
        entry = GripperConfig(
            horn_radius=_number(where, f"{key}.horn_radius", spec["horn_radius"], positive=True),
            arm_length=_number(where, f"{key}.arm_length", spec["arm_length"], positive=True),
            left_finger=_string(where, f"{key}.left_finger", spec.get("left_finger", "left_finger")),
            right_finger=_string(where, f"{key}.right_finger", spec.get("right_finger", "right_finger")),
        )
        if entry.horn_radius >= entry.arm_length:
            raise ValueError(f"{where}: {key}: horn_radius must be smaller than arm_length, got {entry}")
        grippers[str(name)] = entry

    shadows = _mapping(where, "shadows", data.get("shadows"))
    sisters = _mapping(where, "sisters", data.get("sisters"))

    motors: dict[str, dict[str, int]] = {}
    for name, regs in _mapping(where, "motors", data["motors"], optional=False).items():
        key = f"motors.{name}"
        regs = _mapping(where, key, regs, optional=False)
        if "ID" not in regs:
            raise ValueError(f"{where}: {key}.ID: required key is missing")
        motors[str(name)] = {
            str(reg): _integer(where, f"{key}.{reg}", value, -(2**31), 2**31 - 1) for reg, value in regs.items()
        }
        _integer(where, f"{key}.ID", regs["ID"], 0, 252)
    for joint in joint_order:
        if joint not in motors:
            raise ValueError(f"{where}: motors.{joint}: joint_order names {joint!r} but motors has no entry for it")
    ids = [m["ID"] for m in motors.values()]
    if len(set(ids)) != len(ids):
        raise ValueError(f"{where}: motors: repeated IDs {sorted(ids)}")

    return MotorConfig(
        path=where,
        port=port,
        joint_order=joint_order,
        sleep_positions=sleep_positions,
        update_rate=update_rate,
        publish_states=publish_states,
        topic_name=topic_name,
        groups=groups,
        grippers=grippers,
        shadows=shadows,
        sisters=sisters,
        motors=motors,
    )


# ------------------------------------------------------------------------ mode config
def _mode_settings(where: str, key: str, entry) -> ModeSettings:
    entry = _mapping(where, key, entry)
    _no_unknown(where, key, entry, MODE_KEYS)
    defaults = ModeSettings()
    mode = entry.get("operating_mode", defaults.operating_mode)
    if not isinstance(mode, str) or mode.lower() not in MODES:
        raise ValueError(f"{where}: {key}.operating_mode: expected one of {list(MODES)}, got {mode!r}")
    kind = entry.get("profile_type", defaults.profile_type)
    if not isinstance(kind, str) or kind.lower() not in dxl.PROFILE_TYPES:
        raise ValueError(f"{where}: {key}.profile_type: expected one of {list(dxl.PROFILE_TYPES)}, got {kind!r}")
    return ModeSettings(
        operating_mode=mode.lower(),
        profile_type=kind.lower(),
        profile_velocity=_integer(
            where, f"{key}.profile_velocity", entry.get("profile_velocity", 0), 0, dxl.PROFILE_MAX
        ),
        profile_acceleration=_integer(
            where, f"{key}.profile_acceleration", entry.get("profile_acceleration", 0), 0, dxl.PROFILE_MAX
        ),
        torque_enable=_boolean(where, f"{key}.torque_enable", entry.get("torque_enable", True)),
    )


def load_mode_config(path) -> ModeConfig:
    """Read an Interbotix mode config (``modes.yaml``, the handout's velocity file, ours).

    Top-level keys: optional ``port``, ``groups`` and ``singles``; each entry may set
    ``operating_mode`` (case-insensitive: the handout writes ``PWM``), ``profile_type``
    (``velocity``/``time``), ``profile_velocity``, ``profile_acceleration`` and ``torque_enable``,
    with the driver's defaults position, velocity, 0, 0, true. Unknown keys are errors, so that a
    misspelt ``profile_acceleration`` does not silently fall back to 0. An empty file is valid.

    Args:
        path: File path.

    Raises:
        FileNotFoundError: no such file.
        ValueError: invalid YAML or content; the message names the file and the key.
    """
    where, data = _read_yaml(path)
    data = _mapping(where, "<top level>", data)
    _no_unknown(where, "", data, ("port", "groups", "singles"))
    port = data.get("port")
    if port is not None:
        port = _string(where, "port", port)
    groups = {
        str(name): _mode_settings(where, f"groups.{name}", entry)
        for name, entry in _mapping(where, "groups", data.get("groups")).items()
    }
    singles = {
        str(name): _mode_settings(where, f"singles.{name}", entry)
        for name, entry in _mapping(where, "singles", data.get("singles")).items()
    }
    return ModeConfig(path=where, port=port, groups=groups, singles=singles)
