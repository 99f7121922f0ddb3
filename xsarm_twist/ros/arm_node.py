"""An ``xs_sdk``-compatible PX100 arm node backed by the servo model in :mod:`xsarm_twist.core.servo`.

Node name ``xs_sdk``, the real driver's (``/px100/xs_sdk`` in Interbotix's launch file), or
``xs_sdk_sim`` with the ``interbotix-sim`` profile, the name of Interbotix's own simulator
``xs_sdk_sim.py``. It serves what Interbotix's ``xs_sdk`` serves, under ``/<robot_name>``
(parameter ``robot_name``, default ``px100``) when started in the root namespace, as Interbotix's
launch file places ``xs_sdk``, or under its own namespace when given one (``-r __ns:=/arm1``):

============================================  ===========================================
``joint_states`` (pub)                        ``sensor_msgs/JointState``: the 5 motors, then
                                              ``left_finger``, ``right_finger``; position,
                                              velocity and effort (hardware profile: the
                                              gravity load, below); stamped from the node clock
``commands/joint_group`` (sub)                ``interbotix_xs_msgs/JointGroupCommand``
``commands/joint_single`` (sub)               ``interbotix_xs_msgs/JointSingleCommand``
``commands/joint_trajectory`` (sub)           ``interbotix_xs_msgs/JointTrajectoryCommand``
``set_operating_modes`` (srv)                 ``interbotix_xs_msgs/OperatingModes``
``get_robot_info`` (srv)                      ``interbotix_xs_msgs/RobotInfo``
``torque_enable`` (srv)                       ``interbotix_xs_msgs/TorqueEnable``
``reboot_motors`` (srv)                       ``interbotix_xs_msgs/Reboot``
``set_motor_pid_gains`` (srv)                 ``interbotix_xs_msgs/MotorGains``
``set_motor_registers`` (srv)                 ``interbotix_xs_msgs/RegisterValues``
``get_motor_registers`` (srv)                 ``interbotix_xs_msgs/RegisterValues`` (one raw
                                              value per joint of the group)
============================================  ===========================================

Registers are the XL430 control table by name, in raw units, stored per motor and acting on the
motion as on the servo (see :mod:`xsarm_twist.core.servo.bank`): with a time profile, writing
Profile_Velocity = 3000 makes the next position move last 3 s. The motor config's ``motors:``
values are written to the EEPROM registers at start-up. ``reboot_motors`` follows xs_sdk: a group
reboot with ``smart_reboot`` only reboots motors whose Hardware_Error_Status is nonzero (the model
never has one), ``enable`` switches torque back on afterwards; a reboot resets RAM registers
(Profile_Velocity/Acceleration become 0, as on the servo).

Trajectories (``commands/joint_trajectory``) are executed as xs_sdk executes them: point 0 at once,
point k at ``time_from_start[k] − time_from_start[0]`` later (seconds and nanoseconds, unlike
xs_sdk, which reads only the nanoseconds), using ``positions`` in position modes, ``velocities`` in
velocity mode and ``effort`` in pwm/current mode; rejected (with a warning) if it has fewer than two
points, if one is running, or if a point lacks values for the group's mode, and, with the bound in the
message, if it has more than :data:`MAX_TRAJECTORY_POINTS` points, lasts more than
:data:`MAX_TRAJECTORY_DURATION_S` or is larger than :data:`MAX_TRAJECTORY_BYTES` serialised (refused
before it is deserialised, so the joint-state timer never waits for it). The points are
scheduled against the node clock and written from the timer, at their exact model time, so the
executor is never blocked. A mode switch of its joints cancels it.

Position goals act as on the XL430 (:mod:`xsarm_twist.core.servo.bank`): clamped to the motor config's
Min/Max_Position_Limit, reached no faster than its Velocity_Limit. The gripper's fingers stop at
their URDF limits in every mode (the gripper servo's angle is limited where the left finger meets
them), PWM included.

A mode switch (``set_operating_modes``) starts the joints from rest: into a position mode the goal
becomes the present position, into velocity mode the goal velocity is 0 (the real servo's
behaviour; the ``interbotix-sim`` profile keeps ``xs_sdk_sim.py``'s quirk). ``current`` or
``current_based_position`` on a profile whose servo has no current control (``hardware``: the
XL430-W250) goes as on the real arm: the driver torques the joints off, writes the profile bit of
Drive_Mode, asks for the mode — which the servo refuses, so it stays in its previous mode —,
records the mode it asked for (``get_robot_info`` reports ``current``), and torques the joints on;
their commands are then not executed (the servo has no Goal_Current register; the real driver's
write fails), and a warning says so, until a mode the servo has is set.

Effort (hardware profile), as xs_sdk reports it for an XL430: the servo's Present_Load register
(0.1 % of the stall torque, :mod:`xsarm_twist.sim.load`) times dynamixel-workbench's current unit
2.69 (the driver converts Present_Load as if it were Present_Current). The load is the static
gravity torque of the links each joint carries, from the URDF's inertials
(:func:`xsarm_twist.core.gravity.gravity_torques`) at the reported positions: inertia, friction and
the gear's losses are not modelled, so moving joints read what a still arm would. The fingers
report 0, as xs_sdk does. ``get_motor_registers`` returns the same Present_Load.

Unlike the real node, a bad command (unknown group or joint, wrong length, NaN or inf) is logged
(throttled) and ignored, and a bad service request (unknown group, joint or register, bad value) is
answered with an empty response and an error log listing the valid names: nothing a client sends
can kill this node. Like the real servos, the last velocity goal persists until another arrives:
stopping the arm is the client's job, unless ``command_timeout_s`` > 0: then a joint in velocity
mode whose last command (group, single or trajectory point) is older than that is commanded to 0
and a warning says so. 0 (the default) is off, as on the real servo, which has no such timeout
(the ``arm_supervisor`` node adds one beside a real driver).

Parameters, as the real driver declares them: ``motor_configs``, ``mode_configs`` (Interbotix YAML;
default the shipped ``config/px100.yaml`` and ``config/modes_velocity.yaml``; after start-up the
parameters hold the paths actually loaded), ``load_configs`` (default true: write the motor
config's ``motors:`` registers at start-up, as Interbotix's launch file asks), ``robot_description``
(URDF string; default, and afterwards the parameter's value, the shipped ``urdf/px100.urdf``),
``xs_driver_logging_level`` (``DEBUG``, ``INFO``, ``WARN``, ``ERROR`` or ``FATAL``: the node's log
level; default ``INFO``); and the simulator's own: ``profile`` (``hardware``, ``interbotix-sim``, ``ideal``),
``rate_hz`` (0 = the profile's), ``read_latency_s`` and ``stamp_jitter_s`` (< 0 = the profile's),
``initial_positions`` (empty = the motor config's sleep positions), ``command_timeout_s`` (0 = off),
``quantize`` (−1 = the profile's, 0 = unquantised joint states, 1 = quantised).
"""

from __future__ import annotations

import math

import numpy as np
from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand, JointTrajectoryCommand
from interbotix_xs_msgs.srv import MotorGains, OperatingModes, Reboot, RegisterValues, RobotInfo, TorqueEnable
from rclpy.logging import LoggingSeverity
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from xsarm_twist.core import contract
from xsarm_twist.core.gravity import gravity_torques
from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.bank import CURRENT_MODES, POSITION_MODES, JointSpec, ServoBank, get_profile
from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path
from xsarm_twist.ros.conversions import ns_to_stamp
from xsarm_twist.ros.node_utils import (
    STATE_QOS,
    ParameterError,
    Throttle,
    arm_namespace,
    check_choice,
    check_number,
    declare,
    quiet_publisher,
    run_node,
)
from xsarm_twist.sim.configs import (
    finger_position,
    gripper_angle_from_finger,
    load_mode_config,
    load_motor_config,
)
from xsarm_twist.sim.load import driver_effort, load_raw

#: The driver node's name, as Interbotix's launch file starts xs_sdk.
DRIVER_NODE_NAME = "xs_sdk"
#: The name of Interbotix's simulator node (``xs_sdk_sim.py``), taken with the ``interbotix-sim`` profile.
SIM_NODE_NAME = "xs_sdk_sim"
#: ``xs_driver_logging_level`` values → the node's log level.
LOGGING_LEVELS = {"DEBUG": LoggingSeverity.DEBUG, "INFO": LoggingSeverity.INFO, "WARN": LoggingSeverity.WARN,
                  "ERROR": LoggingSeverity.ERROR, "FATAL": LoggingSeverity.FATAL}


def node_name_for(profile: str) -> str:
    """The arm node's name for a servo profile: ``xs_sdk_sim`` for ``interbotix-sim``, else ``xs_sdk``."""
    return SIM_NODE_NAME if profile == "interbotix-sim" else DRIVER_NODE_NAME


def _profile_override(parameter_overrides) -> str:
    for p in parameter_overrides or ():
        if getattr(p, "name", None) == "profile":
            return str(p.value)
    return "hardware"

#: Joint-state rates accepted [Hz] (0: the profile's): at most what the bus gives at 1 Mbps for five
#: motors, at least one state every 10 s.
MIN_RATE_HZ, MAX_RATE_HZ = 0.1, 1000.0
#: Largest read latency and stamp jitter accepted [s] (the hardware profile's: 2 ms and 0.2 ms).
MAX_LATENCY_S, MAX_JITTER_S = 1.0, 0.1
#: Longest command timeout accepted [s] (0 = off).
MAX_COMMAND_TIMEOUT_S = 3600.0
#: Most points a trajectory may have; more are refused (xs_sdk's own clients send tens).
MAX_TRAJECTORY_POINTS = 2000
#: Longest trajectory accepted, from its first point to its last [s].
MAX_TRAJECTORY_DURATION_S = 600.0
#: Largest serialised JointTrajectoryCommand read [bytes]: MAX_TRAJECTORY_POINTS points of five
#: joints' positions, velocities and efforts fit in 400 kB; a larger message is refused before it is
#: deserialised, so no message blocks the joint-state timer for longer than its size allows.
MAX_TRAJECTORY_BYTES = 1 << 20

_GAIN_FIELDS = (
    ("kp_pos", "Position_P_Gain"), ("ki_pos", "Position_I_Gain"), ("kd_pos", "Position_D_Gain"),
    ("k1", "Feedforward_1st_Gain"), ("k2", "Feedforward_2nd_Gain"),
    ("kp_vel", "Velocity_P_Gain"), ("ki_vel", "Velocity_I_Gain"),
)
"""MotorGains request field → XL430 register, as xs_sdk passes them through."""


class ArmSimNode(Node):
    """The embedded PX100: servo model + the ``xs_sdk`` topic and service contract."""

    def __init__(self, node_name: str | None = None, **kwargs):
        # the name follows the profile given in code (the commands); started alone, see main()
        super().__init__(node_name or node_name_for(_profile_override(kwargs.get("parameter_overrides"))), **kwargs)
        #: The namespace of the xs_sdk names: /<robot_name> when started in the root namespace (where
        #: Interbotix's launch file puts xs_sdk), else the node's own (``-r __ns:=/arm1``).
        # every parameter checked here, at the door: a bad one is a ParameterError (one line, exit 2)
        self.arm_ns = arm_namespace(self, declare(self, "robot_name", "px100"))
        motor_path = declare(self, "motor_configs", "") or str(data_path("config", "px100.yaml"))
        mode_path = declare(self, "mode_configs", "") or str(data_path("config", "modes_velocity.yaml"))
        load_configs = bool(declare(self, "load_configs", True))
        description = declare(self, "robot_description", "")
        level = str(declare(self, "xs_driver_logging_level", "INFO"))
        if level.upper() not in LOGGING_LEVELS:
            raise ParameterError(f"parameter 'xs_driver_logging_level' must be one of {list(LOGGING_LEVELS)}, "
                                 f"got {level[:40]!r}")
        self.get_logger().set_level(LOGGING_LEVELS[level.upper()])
        profile_name = check_choice("profile", declare(self, "profile", "hardware"), contract.PROFILE_NAMES)
        rate_hz = check_number("rate_hz", declare(self, "rate_hz", 0.0), low=MIN_RATE_HZ, high=MAX_RATE_HZ,
                               allow=(0.0,))
        latency = declare(self, "read_latency_s", -1.0)
        latency = latency if latency < 0 else check_number("read_latency_s", latency, low=0.0, high=MAX_LATENCY_S)
        jitter = declare(self, "stamp_jitter_s", -1.0)
        jitter = jitter if jitter < 0 else check_number("stamp_jitter_s", jitter, low=0.0, high=MAX_JITTER_S)
        initial = declare(self, "initial_positions", [0.0])
        for i, v in enumerate(initial):
            check_number(f"initial_positions[{i}]", v, low=-2 * math.pi, high=2 * math.pi)
        seed = declare(self, "seed", 0)
        timeout = check_number("command_timeout_s", declare(self, "command_timeout_s", 0.0), low=0.0,
                               high=MAX_COMMAND_TIMEOUT_S)
        quantize = check_choice("quantize", declare(self, "quantize", -1), (-1, 0, 1))  # the profile's; off; on
        self.command_timeout_ns = int(round(timeout * 1e9))

        try:
            self.motors = load_motor_config(motor_path)
        except (OSError, ValueError) as exc:
            raise ParameterError(f"parameter 'motor_configs': {' '.join(str(exc).split())[:300]}") from None
        try:
            self.modes = load_mode_config(mode_path)
            self.modes.joint_settings(self.motors)  # its groups and singles are the motor config's
        except (OSError, ValueError) as exc:
            raise ParameterError(f"parameter 'mode_configs': {' '.join(str(exc).split())[:300]}") from None
        try:
            if not description:
                description = data_path("urdf", "px100.urdf").read_text(encoding="utf-8")
            urdf = Urdf.from_string(description)
        except (OSError, ValueError) as exc:
            raise ParameterError(f"parameter 'robot_description': {' '.join(str(exc).split())[:300]}") from None
        n_joints = len(self.motors.joint_order)
        if initial != [0.0] and len(initial) not in (0, n_joints, n_joints - 1):
            raise ParameterError(f"parameter 'initial_positions' must have {n_joints} values (or {n_joints - 1}: "
                                 f"the arm's, gripper at 0), got {len(initial)}")
        self.urdf = urdf
        # what was loaded, in the parameters, as the real driver's hold its launch file's values
        self.set_parameters([Parameter("motor_configs", value=str(motor_path)),
                             Parameter("mode_configs", value=str(mode_path)),
                             Parameter("robot_description", value=description)])
        overrides = {"seed": seed}
        if rate_hz > 0:
            overrides["rate_hz"] = rate_hz
        if latency >= 0:
            overrides["read_latency_s"] = latency
        if jitter >= 0:
            overrides["stamp_jitter_s"] = jitter
        if quantize in (0, 1):
            overrides["quantize"] = bool(quantize)
        self.profile = get_profile(profile_name, **overrides)

        self.joint_order = list(self.motors.joint_order)
        joints = urdf.joints
        specs = []
        for name in self.joint_order:
            if name not in joints:
                raise ParameterError(f"parameter 'robot_description': it has no joint {name!r} of the motor config")
            j = joints[name]
            stops = self._gripper_stops(name, joints)
            if stops is not None:
                lower, upper, has_stops = *stops, True
            else:
                has_stops = j.type != "continuous"
                lower = -np.inf if not has_stops or j.lower is None else j.lower
                upper = np.inf if not has_stops or j.upper is None else j.upper
            specs.append(JointSpec(name=name, lower=lower, upper=upper, velocity_limit=j.velocity,
                                   has_stops=has_stops))
        self.limits = {s.name: s for s in specs}
        if len(initial) == len(self.joint_order):
            q0 = initial
        elif len(initial) == len(self.joint_order) - 1:  # arm only; gripper at 0
            q0 = initial + [0.0]
        else:
            q0 = list(self.motors.sleep_positions)
        try:
            self.bank = ServoBank(specs, self.profile, q0)
        except ValueError as exc:
            raise ParameterError(f"parameter 'initial_positions': {' '.join(str(exc).split())[:300]}") from None
        self.gripper = next(iter(self.motors.grippers.items()), None)  # (name, GripperConfig) or None
        self._gripper_index = self.joint_order.index(self.gripper[0]) if self.gripper is not None else -1
        self._js_msg: JointState | None = None
        if load_configs:
            self._load_eeprom()
        self._apply_mode_config()
        #: The mode the driver recorded per joint (differs from the servo's after a refused switch).
        self.driver_modes: dict[str, str] = {j: self.bank.mode(j) for j in self.joint_order}
        self._last_cmd_ns: dict[str, int] = {}
        self._traj: dict | None = None  # the running trajectory (see _on_trajectory)
        #: Why trajectories were refused, newest last (at most 100).
        self.trajectory_refusals: list[str] = []

        self._throttle = Throttle(self)
        self.stop_events: list = []
        ns = self.arm_ns  # every name of the xs_sdk contract is under it
        self.pub = quiet_publisher(self, JointState, f"{ns}/{contract.JOINT_STATES}", STATE_QOS)
        self.create_subscription(
            JointGroupCommand, f"{ns}/{contract.JOINT_GROUP_COMMAND}", self._on_group, STATE_QOS
        )
        self.create_subscription(
            JointSingleCommand, f"{ns}/{contract.JOINT_SINGLE_COMMAND}", self._on_single, STATE_QOS
        )
        self.create_subscription(
            JointTrajectoryCommand, f"{ns}/{contract.JOINT_TRAJECTORY_COMMAND}", self._on_trajectory_bytes,
            STATE_QOS, raw=True,
        )
        self.create_service(OperatingModes, f"{ns}/{contract.SET_OPERATING_MODES}", self._srv_modes)
        self.create_service(RobotInfo, f"{ns}/{contract.GET_ROBOT_INFO}", self._srv_info)
        self.create_service(TorqueEnable, f"{ns}/{contract.TORQUE_ENABLE}", self._srv_torque)
        self.create_service(Reboot, f"{ns}/{contract.REBOOT_MOTORS}", self._srv_reboot)
        self.create_service(MotorGains, f"{ns}/{contract.SET_MOTOR_PID_GAINS}", self._srv_gains)
        self.create_service(RegisterValues, f"{ns}/{contract.SET_MOTOR_REGISTERS}", self._srv_set_registers)
        self.create_service(RegisterValues, f"{ns}/{contract.GET_MOTOR_REGISTERS}", self._srv_get_registers)
        self._last_step_ns: int | None = None
        self.create_timer(1.0 / self.profile.rate_hz, self._tick)
        self.get_logger().info(
            f"PX100 simulator, profile '{self.profile.name}' at {self.profile.rate_hz:g} Hz; "
            f"motor config {motor_path}; modes {mode_path}"
        )

    def true_state(self) -> tuple[int, np.ndarray, np.ndarray] | None:
        """(instant [ns], unquantised positions [rad], velocities [rad/s]) of every joint after the last
        step, or None before the first one. The instant is on the joint states' stamp clock: the
        model time plus the read latency, as a joint state read at that model time is stamped (less
        its jitter)."""
        if self._last_step_ns is None:
            return None
        stamp = self._last_step_ns + int(round(self.profile.read_latency_s * 1e9))
        return stamp, self.bank.true_positions(), self.bank.true_velocities()

    # ------------------------------------------------------------------ configuration
    def _gripper_stops(self, name: str, joints) -> tuple[float, float] | None:
        """The gripper servo's angle limits [rad] where its left finger meets the URDF's limits.

        The gripper joint is continuous in the URDF (the servo turns a horn); its fingers are
        prismatic with mechanical limits. The servo stops where a finger does, in every mode (PWM
        included: Interbotix's API closes the gripper in PWM mode and stops it by a timer). None
        for a joint that is not a gripper, or a URDF without finger limits.
        """
        g = self.motors.grippers.get(name)
        finger = joints.get(g.left_finger) if g is not None else None
        if finger is None or not (math.isfinite(finger.lower) and math.isfinite(finger.upper)):
            return None
        try:
            lo, hi = (float(gripper_angle_from_finger(d, g.horn_radius, g.arm_length))
                      for d in (finger.lower, finger.upper))
        except ValueError:  # limits the horn cannot reach: no stops from them
            return None
        # on the encoder tick at or just beyond each limit: the reading then shows the finger at its
        # limit (the API's "passed the limit" check sees it), less than one tick (15 µm) past it
        tick = dxl.RAD_PER_TICK
        lo, hi = math.floor(lo / tick) * tick, math.ceil(hi / tick) * tick
        return (lo, hi) if lo < hi else None

    def _apply_mode_config(self) -> None:
        for group, joints in self.motors.groups.items():
            m = self.modes.groups.get(group)
            if m is not None:
                self.bank.set_operating_mode(
                    joints, m.operating_mode, m.profile_type, m.profile_velocity, m.profile_acceleration
                )
                self.bank.set_torque(joints, m.torque_enable)
        for joint, m in self.modes.singles.items():
            if joint in self.bank.joint_names:
                self.bank.set_operating_mode(
                    [joint], m.operating_mode, m.profile_type, m.profile_velocity, m.profile_acceleration
                )
                self.bank.set_torque([joint], m.torque_enable)

    def _load_eeprom(self) -> None:
        """Store the motor config's ``motors:`` registers, as xs_sdk writes them at start-up."""
        for joint in self.joint_order:
            for problem in self.bank.load_eeprom(joint, dict(self.motors.motors.get(joint, {}))):
                self.get_logger().error(f"motor config, {joint}: {problem}")

    def _resolve(self, cmd_type: str, name: str) -> list[str]:
        """Joints named by a service request, or ValueError listing the valid names."""
        if cmd_type == "group":
            if name == "all":
                return list(self.joint_order)
            if name in self.motors.groups:
                return list(self.motors.groups[name])
            raise ValueError(f"unknown group {name!r}; groups: {self._group_names()}")
        if cmd_type == "single":
            if name in self.joint_order:
                return [name]
            raise ValueError(f"unknown joint {name!r}; joints: {self.joint_order}")
        raise ValueError(f"cmd_type must be 'group' or 'single', got {cmd_type!r}")

    def _group_names(self) -> list[str]:
        """'all' and the motor config's groups, each once."""
        return list(dict.fromkeys(["all", *self.motors.groups]))

    def _refused(self, joints, what: str) -> bool:
        """True (and a throttled warning) if a joint's recorded mode is one its servo refused."""
        stuck = [j for j in joints if j in self.driver_modes and self.driver_modes[j] != self.bank.mode(j)]
        if stuck:
            self._throttle.warn(
                f"refused_{what}", f"{what} for {stuck} not executed: the driver has them in "
                f"{self.driver_modes[stuck[0]]!r} mode, which the XL430-W250 does not have (no Goal_Current); "
                f"the servos stay in {self.bank.mode(stuck[0])!r} mode")
        return bool(stuck)

    # ------------------------------------------------------------------ time
    def _tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        # the model runs `read_latency` behind the clock: the stamp is taken after the bus read
        target = now - int(self.profile.read_latency_s * 1e9)
        if self._last_step_ns is None:
            self._last_step_ns = target
        if target < self._last_step_ns:  # sim clock restarted
            self._last_step_ns = target
            if self._traj is not None:
                self.get_logger().warning("trajectory cancelled: the clock went backwards")
                self._traj = None
        events = []
        if self._traj is not None:
            events += self._run_trajectory(target)
        if self.command_timeout_ns > 0:
            self._check_command_timeout(now)
        dt = (target - self._last_step_ns) * 1e-9
        if dt > 0:
            events += self.bank.step(dt)
            self._last_step_ns = target
        if events:
            for ev in events:
                self.stop_events.append(ev)
                self._throttle.warn(
                    f"stop_{ev.joint}", f"{ev.joint} hit its {ev.limit} limit at {ev.position:.4f} rad"
                )
        reading = self.bank.read()
        stamp = max(0, now + int(round((reading.stamp_offset_s - self.profile.read_latency_s) * 1e9)))
        self.pub.publish(self._joint_state(reading, stamp))

    def _joint_state(self, reading, stamp_ns: int) -> JointState:
        # one reusable message (publish() serialises it); the names never change
        msg = self._js_msg
        if msg is None:
            msg = self._js_msg = JointState()
            names = list(self.joint_order)
            if self.gripper is not None:
                names += [self.gripper[1].left_finger, self.gripper[1].right_finger]
            msg.name = names
        msg.header.stamp = ns_to_stamp(stamp_ns)
        positions = reading.positions.tolist()
        extra = 0
        if self.gripper is not None:
            g = self.gripper[1]
            left = float(finger_position(positions[self._gripper_index], g.horn_radius, g.arm_length))
            positions += [left, -left]
            extra = 2
        msg.position = positions
        if reading.velocities is not None:
            msg.velocity = reading.velocities.tolist() + [0.0] * extra
        if reading.efforts is not None:
            msg.effort = self._efforts(reading.positions).tolist() + [0.0] * extra
        return msg

    def _efforts(self, positions) -> np.ndarray:
        """The driver's effort of each motor: Present_Load (gravity) × 2.69, as xs_sdk converts it."""
        return driver_effort(self._load_registers(positions))

    def _load_registers(self, positions) -> np.ndarray:
        """Present_Load [0.1 % of the stall torque] of each motor at ``positions`` [rad]."""
        return load_raw(gravity_torques(self.urdf, self.joint_order, positions))

    # ------------------------------------------------------------------ topics
    def _on_group(self, msg: JointGroupCommand) -> None:
        joints = self.motors.groups.get(msg.name) if msg.name != "all" else list(self.joint_order)
        if joints is None:
            self._throttle.warn(
                "group_name", f"joint_group: unknown group {msg.name!r} ignored; groups: {self._group_names()}"
            )
            return
        if self._refused(joints, "joint_group"):
            return
        cmd = list(msg.cmd)
        if len(cmd) != len(joints):
            self._throttle.warn(
                "group_len", f"joint_group '{msg.name}': {len(cmd)} values for {len(joints)} joints ignored"
            )
            return
        try:
            self.bank.command_many(joints, cmd)
        except ValueError as exc:
            self._throttle.warn("group_value", f"joint_group '{msg.name}' ignored: {exc}")
            return
        self._commanded(joints)

    def _on_single(self, msg: JointSingleCommand) -> None:
        if self._refused([msg.name], "joint_single"):
            return
        try:
            self.bank.command(msg.name, float(msg.cmd))
        except ValueError as exc:
            self._throttle.warn("single", f"joint_single ignored: {exc}")
            return
        self._commanded([msg.name])

    def _commanded(self, joints) -> None:
        now = self.get_clock().now().nanoseconds
        for j in joints:
            self._last_cmd_ns[j] = now

    def _check_command_timeout(self, now_ns: int) -> None:
        """Zero the joints in velocity mode whose last command is older than ``command_timeout_s``."""
        running = set(self._traj["joints"]) if self._traj is not None else set()
        goals = self.bank.goals
        stale = [
            j for j in self.joint_order
            if j not in running and self.bank.mode(j) == "velocity" and goals[j] != 0.0
            and now_ns - self._last_cmd_ns.get(j, now_ns) > self.command_timeout_ns
        ]
        if stale:
            self.bank.command_many(stale, [0.0] * len(stale))
            self.get_logger().warning(
                f"no command for {self.command_timeout_ns * 1e-9:g} s (command_timeout_s): "
                f"velocity set to 0 for {stale}"
            )

    # ------------------------------------------------------------------ trajectories
    def _refuse_trajectory(self, why: str) -> None:
        self.trajectory_refusals = [*self.trajectory_refusals[-99:], why]
        self.get_logger().error(f"trajectory rejected: {why}")

    def _on_trajectory_bytes(self, data: bytes) -> None:
        """A serialised JointTrajectoryCommand: refused unread beyond MAX_TRAJECTORY_BYTES."""
        if len(data) > MAX_TRAJECTORY_BYTES:
            self._refuse_trajectory(
                f"the message is {len(data)} bytes, more than {MAX_TRAJECTORY_BYTES} "
                f"(MAX_TRAJECTORY_BYTES; at most {MAX_TRAJECTORY_POINTS} points)")
            return
        from rclpy.serialization import deserialize_message

        try:
            msg = deserialize_message(data, JointTrajectoryCommand)
        except Exception as exc:  # a message that does not deserialise
            self._refuse_trajectory(f"cannot deserialise it ({type(exc).__name__})")
            return
        self._on_trajectory(msg)

    def _on_trajectory(self, msg: JointTrajectoryCommand) -> None:
        """Check a JointTrajectoryCommand and schedule its points (executed from the timer)."""
        if self._traj is not None:
            self._refuse_trajectory("another one is still running")
            return
        n_points = len(msg.traj.points)
        if n_points > MAX_TRAJECTORY_POINTS:
            self._refuse_trajectory(f"{n_points} points, more than {MAX_TRAJECTORY_POINTS} "
                                    "(MAX_TRAJECTORY_POINTS)")
            return
        try:
            joints = self._resolve(msg.cmd_type, msg.name)
        except ValueError as exc:
            self._refuse_trajectory(f"{exc}")
            return
        if self._refused(joints, "joint_trajectory"):
            return
        points = list(msg.traj.points)
        if len(points) < 2:
            self._refuse_trajectory(f"it has {len(points)} point(s), at least 2 are needed")
            return
        mode = self.bank.mode(joints[0])
        if any(self.bank.mode(j) != mode for j in joints):
            self._refuse_trajectory(f"the joints {joints} are not all in one mode")
            return
        field = "positions" if mode in POSITION_MODES else "velocities" if mode == "velocity" else "effort"
        times, values = [], []
        for k, p in enumerate(points):
            raw = getattr(p, field)
            vals = [float(v) for v in raw] if len(raw) == len(joints) else []
            t = p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
            if len(raw) != len(joints) or not all(math.isfinite(v) for v in vals):
                self._refuse_trajectory(
                    f"point {k} needs {len(joints)} finite '{field}' for {joints} "
                    f"in {mode} mode, got {len(raw)} values {[float(v) for v in raw[:8]]}"
                )
                return
            if times and t < times[-1]:
                self._refuse_trajectory(f"time_from_start goes backwards at point {k}")
                return
            if times and t - times[0] > MAX_TRAJECTORY_DURATION_S:
                self._refuse_trajectory(
                    f"point {k} is {t - times[0]:.6g} s after the first, more than "
                    f"{MAX_TRAJECTORY_DURATION_S:g} s (MAX_TRAJECTORY_DURATION_S)")
                return
            times.append(t)
            values.append(vals)
        if field == "positions":
            present = dict(zip(self.bank.joint_names, self.bank.true_positions().tolist()))
            off = {j: round(values[0][i] - present[j], 4) for i, j in enumerate(joints)
                   if abs(values[0][i] - present[j]) >= 0.01}
            if off:
                self.get_logger().warning(f"trajectory: joints not at the first point (goal − present [rad]: {off})")
        if self._last_step_ns is None:
            self._last_step_ns = self.get_clock().now().nanoseconds - int(self.profile.read_latency_s * 1e9)
        start = self._last_step_ns
        due = [start + int(round((t - times[0]) * 1e9)) for t in times]
        self._traj = {"joints": joints, "due": due, "values": values, "next": 0}
        self.get_logger().info(f"trajectory: {len(points)} points over {times[-1] - times[0]:.3f} s for {joints}")
        self._run_trajectory(start)

    def _run_trajectory(self, target_ns: int) -> list:
        """Write every trajectory point due by ``target_ns`` at its own model time."""
        traj, events = self._traj, []
        while traj["next"] < len(traj["due"]) and traj["due"][traj["next"]] <= target_ns:
            k = traj["next"]
            due = max(traj["due"][k], self._last_step_ns)
            if due > self._last_step_ns:
                events += self.bank.step((due - self._last_step_ns) * 1e-9)
                self._last_step_ns = due
            try:
                self.bank.command_many(traj["joints"], traj["values"][k])
            except ValueError as exc:
                self.get_logger().error(f"trajectory aborted at point {k}: {exc}")
                self._traj = None
                return events
            self._commanded(traj["joints"])
            traj["next"] = k + 1
        if traj["next"] >= len(traj["due"]):
            self._traj = None
        return events

    def _cancel_trajectory(self, joints) -> None:
        if self._traj is not None and set(joints) & set(self._traj["joints"]):
            self.get_logger().warning("trajectory cancelled by a mode switch of its joints")
            self._traj = None

    # ------------------------------------------------------------------ services
    def _srv_modes(self, req, resp):
        try:
            joints = self._resolve(req.cmd_type, req.name)
            mode = req.mode.lower() if isinstance(req.mode, str) else req.mode
            if mode in CURRENT_MODES and not self.profile.supports_current_modes:
                self._cancel_trajectory(joints)
                self._refused_current(joints, mode, req.profile_type)
                return resp
            self._cancel_trajectory(joints)
            self.bank.set_operating_mode(
                joints, req.mode, req.profile_type or "velocity", int(req.profile_velocity),
                int(req.profile_acceleration),
            )
            for j in joints:
                self.driver_modes[j] = self.bank.mode(j)
            self.get_logger().info(
                f"{req.cmd_type} '{req.name}': mode {req.mode}, profile {req.profile_type or 'velocity'} "
                f"({req.profile_velocity}, {req.profile_acceleration})"
            )
        except ValueError as exc:
            self.get_logger().error(f"set_operating_modes refused: {exc}")
        return resp

    def _refused_current(self, joints, mode: str, profile_type: str) -> None:
        """A current mode on servos without current control, as xs_sdk and the XL430 go through it."""
        self.bank.set_torque(joints, False)
        kind = (profile_type or "").lower()
        if kind in ("time", "velocity"):  # the driver writes Drive_Mode's profile bit before the mode
            for j in joints:
                old = self.bank.read_register(j, "Drive_Mode")
                new = (old | 4) if kind == "time" else (old & ~4)
                if new != old:
                    self.bank.write_register([j], "Drive_Mode", new)
        for j in joints:
            self.driver_modes[j] = mode  # recorded although the servo refused it
        self.bank.set_torque(joints, True)
        self.get_logger().warning(
            f"set_operating_modes: the XL430-W250 has no {mode!r} mode; the servos of {joints} refused it and stay "
            f"in {self.bank.mode(joints[0])!r} mode, the driver records {mode!r} (as xs_sdk does): their commands "
            "are not executed until another mode is set")

    def _srv_torque(self, req, resp):
        try:
            self.bank.set_torque(self._resolve(req.cmd_type, req.name), bool(req.enable))
            self.get_logger().info(f"torque {'on' if req.enable else 'off'} for {req.cmd_type} '{req.name}'")
        except ValueError as exc:
            self.get_logger().error(f"torque_enable refused: {exc}")
        return resp

    def _srv_reboot(self, req, resp):
        try:
            joints = self._resolve(req.cmd_type, req.name)
        except ValueError as exc:
            self.get_logger().error(f"reboot_motors refused: {exc}")
            return resp
        if req.cmd_type == "group" and req.smart_reboot:
            joints = [j for j in joints if self.bank.read_register(j, "Hardware_Error_Status") != 0]
        self._cancel_trajectory(joints)
        self.bank.reboot(joints, bool(req.enable))
        self.get_logger().info(
            f"rebooted {joints} (torque {'on' if req.enable else 'off'} afterwards)" if joints
            else f"smart reboot of group '{req.name}': no motor in an error state"
        )
        return resp

    def _srv_gains(self, req, resp):
        try:
            joints = self._resolve(req.cmd_type, req.name)
            self.bank.set_gains(joints, {reg: int(getattr(req, field)) for field, reg in _GAIN_FIELDS})
            self.get_logger().info(
                f"PID gains of {req.cmd_type} '{req.name}': "
                + ", ".join(f"{field}={getattr(req, field)}" for field, _ in _GAIN_FIELDS)
            )
        except ValueError as exc:
            self.get_logger().error(f"set_motor_pid_gains refused: {exc}")
        return resp

    def _srv_set_registers(self, req, resp):
        try:
            joints = self._resolve(req.cmd_type, req.name)
            if req.reg in ("Operating_Mode", "Drive_Mode", "Torque_Enable"):
                self._cancel_trajectory(joints)
            self.bank.write_register(joints, req.reg, int(req.value))
            if req.reg in ("Goal_Position", "Goal_Velocity", "Goal_PWM"):
                self._commanded(joints)
        except ValueError as exc:
            self.get_logger().error(f"set_motor_registers refused: {exc}")
        return resp

    def _srv_get_registers(self, req, resp):
        try:
            joints = self._resolve(req.cmd_type, req.name)
            if req.reg == "Present_Load" and self.profile.report_effort:
                loads = self._load_registers(self.bank.true_positions())
                index = {j: k for k, j in enumerate(self.joint_order)}
                resp.values = [int(loads[index[j]]) for j in joints]
            else:
                resp.values = [self.bank.read_register(j, req.reg) for j in joints]
        except ValueError as exc:
            self.get_logger().error(f"get_motor_registers refused: {exc}")
            resp.values = []
        return resp

    def _srv_info(self, req, resp):
        try:
            joints = self._resolve(req.cmd_type, req.name)
        except ValueError as exc:
            self.get_logger().error(f"get_robot_info refused: {exc}")
            return resp
        first = joints[0]
        resp.mode = self.driver_modes.get(first, self.bank.mode(first))
        resp.profile_type = self.bank.profile_type(first) if hasattr(self.bank, "profile_type") else "velocity"
        names, lower, upper, vel, sleep = [], [], [], [], []
        state_names = list(self.joint_order)
        if self.gripper is not None:
            state_names += [self.gripper[1].left_finger, self.gripper[1].right_finger]
        indices = []
        sleep_by_joint = dict(zip(self.joint_order, self.motors.sleep_positions))
        for j in joints:
            spec = self.limits[j]
            if self.gripper is not None and j == self.gripper[0]:
                # a gripper is reported as its left finger, with limits and sleep value in metres
                g = self.gripper[1]
                names.append(g.left_finger)
                lower.append(0.015)
                upper.append(0.037)
                vel.append(1.0)
                sleep.append(finger_position(0.0, g.horn_radius, g.arm_length))
                indices.append(state_names.index(g.left_finger))
                continue
            names.append(j)
            lower.append(float(spec.lower))
            upper.append(float(spec.upper))
            vel.append(float(spec.velocity_limit))
            sleep.append(float(sleep_by_joint.get(j, 0.0)))
            indices.append(state_names.index(j))
        resp.joint_names = names
        resp.joint_ids = [int(self.motors.motors[j].get("ID", 0)) if j in self.motors.motors else 0 for j in joints]
        resp.joint_lower_limits = lower
        resp.joint_upper_limits = upper
        resp.joint_velocity_limits = vel
        resp.joint_sleep_positions = sleep
        resp.joint_state_indices = indices
        resp.num_joints = len(joints)
        resp.name = list(self.motors.groups) if req.name == "all" else [req.name]
        return resp


def main(args=None) -> int:
    """Entry point ``arm_sim_node``: serves ``/px100/...`` (``-p robot_name:=arm1``: ``/arm1/...``;
    ``-r __ns:=/lab/arm1``: ``/lab/arm1/...``); node ``xs_sdk``, or ``xs_sdk_sim`` with
    ``-p profile:=interbotix-sim``."""
    import sys

    argv = list(sys.argv if args is None else args)
    profile = "hardware"
    for flag, value in zip(argv, argv[1:]):
        if flag in ("-p", "--param") and value.split(":=", 1)[0].rsplit(":", 1)[-1] == "profile":
            profile = value.split(":=", 1)[1]
    return run_node(lambda: ArmSimNode(node_name=node_name_for(profile)), args=args)


if __name__ == "__main__":
    raise SystemExit(main())
