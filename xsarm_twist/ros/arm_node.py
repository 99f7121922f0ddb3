"""An ``xs_sdk``-compatible PX100 arm node backed by the servo model in :mod:`xsarm_twist.core.servo`.

Node name ``xs_sdk_sim``; it serves what Interbotix's ``xs_sdk`` serves, under ``/<robot_name>``
(parameter ``robot_name``, default ``px100``) when started in the root namespace, as Interbotix's
launch file places ``xs_sdk``, or under its own namespace when given one (``-r __ns:=/arm1``):

============================================  ===========================================
``joint_states`` (pub)                        ``sensor_msgs/JointState``: the 5 motors, then
                                              ``left_finger``, ``right_finger``; position,
                                              velocity and effort (hardware profile); stamped
                                              from the node clock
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
points, if one is running, or if a point lacks values for the group's mode. The points are
scheduled against the node clock and written from the timer, at their exact model time, so the
executor is never blocked. A mode switch of its joints cancels it.

A mode switch (``set_operating_modes``) starts the joints from rest: into a position mode the goal
becomes the present position, into velocity mode the goal velocity is 0 (the real servo's
behaviour; the ``interbotix-sim`` profile keeps ``xs_sdk_sim.py``'s quirk).

Unlike the real node, a bad command (unknown group or joint, wrong length, NaN or inf) is logged
(throttled) and ignored, and a bad service request (unknown group, joint or register, bad value) is
answered with an empty response and an error log listing the valid names: nothing a client sends
can kill this node. Like the real servos, the last velocity goal persists until another arrives:
stopping the arm is the client's job, unless ``command_timeout_s`` > 0: then a joint in velocity
mode whose last command (group, single or trajectory point) is older than that is commanded to 0
and a warning says so. 0 (the default) is off, as on the real servo, which has no such timeout
(the ``arm_supervisor`` node adds one beside a real driver).

Parameters: ``motor_configs``, ``mode_configs`` (Interbotix YAML; default the shipped
``config/px100.yaml`` and ``config/modes_velocity.yaml``), ``robot_description`` (URDF string;
default the shipped ``urdf/px100.urdf``), ``profile`` (``hardware``, ``interbotix-sim``, ``ideal``),
``rate_hz`` (0 = the profile's), ``read_latency_s`` and ``stamp_jitter_s`` (< 0 = the profile's),
``initial_positions`` (empty = the motor config's sleep positions), ``command_timeout_s`` (0 = off).
"""

from __future__ import annotations

import math

import numpy as np
from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand, JointTrajectoryCommand
from interbotix_xs_msgs.srv import MotorGains, OperatingModes, Reboot, RegisterValues, RobotInfo, TorqueEnable
from rclpy.node import Node
from sensor_msgs.msg import JointState

from xsarm_twist.core import contract
from xsarm_twist.core.servo.bank import POSITION_MODES, JointSpec, ServoBank, get_profile
from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path
from xsarm_twist.ros.conversions import ns_to_stamp
from xsarm_twist.ros.node_utils import STATE_QOS, Throttle, arm_namespace, declare, quiet_publisher, run_node
from xsarm_twist.sim.configs import finger_position, load_mode_config, load_motor_config

_GAIN_FIELDS = (
    ("kp_pos", "Position_P_Gain"), ("ki_pos", "Position_I_Gain"), ("kd_pos", "Position_D_Gain"),
    ("k1", "Feedforward_1st_Gain"), ("k2", "Feedforward_2nd_Gain"),
    ("kp_vel", "Velocity_P_Gain"), ("ki_vel", "Velocity_I_Gain"),
)
"""MotorGains request field → XL430 register, as xs_sdk passes them through."""


class ArmSimNode(Node):
    """The embedded PX100: servo model + the ``xs_sdk`` topic and service contract."""

    def __init__(self, **kwargs):
        super().__init__("xs_sdk_sim", **kwargs)
        #: The namespace of the xs_sdk names: /<robot_name> when started in the root namespace (where
        #: Interbotix's launch file puts xs_sdk), else the node's own (``-r __ns:=/arm1``).
        self.arm_ns = arm_namespace(self, declare(self, "robot_name", "px100"))
        motor_path = declare(self, "motor_configs", "") or str(data_path("config", "px100.yaml"))
        mode_path = declare(self, "mode_configs", "") or str(data_path("config", "modes_velocity.yaml"))
        description = declare(self, "robot_description", "")
        profile_name = declare(self, "profile", "hardware")
        rate_hz = float(declare(self, "rate_hz", 0.0))
        latency = float(declare(self, "read_latency_s", -1.0))
        jitter = float(declare(self, "stamp_jitter_s", -1.0))
        initial = [float(v) for v in declare(self, "initial_positions", [0.0]) if v is not None]
        seed = int(declare(self, "seed", 0))
        timeout = float(declare(self, "command_timeout_s", 0.0))
        if not (math.isfinite(timeout) and timeout >= 0.0):
            raise ValueError(f"command_timeout_s must be finite and >= 0 (0 = off), got {timeout!r}")
        self.command_timeout_ns = int(round(timeout * 1e9))

        self.motors = load_motor_config(motor_path)
        self.modes = load_mode_config(mode_path)
        urdf = Urdf.from_string(description) if description else Urdf.from_file(data_path("urdf", "px100.urdf"))
        overrides = {"seed": seed}
        if rate_hz > 0:
            overrides["rate_hz"] = rate_hz
        if latency >= 0:
            overrides["read_latency_s"] = latency
        if jitter >= 0:
            overrides["stamp_jitter_s"] = jitter
        self.profile = get_profile(profile_name, **overrides)

        self.joint_order = list(self.motors.joint_order)
        joints = urdf.joints
        specs = []
        for name in self.joint_order:
            if name not in joints:
                raise ValueError(f"motor config joint {name!r} is not in the URDF")
            j = joints[name]
            specs.append(
                JointSpec(
                    name=name,
                    lower=-np.inf if j.type == "continuous" or j.lower is None else j.lower,
                    upper=np.inf if j.type == "continuous" or j.upper is None else j.upper,
                    velocity_limit=j.velocity,
                    has_stops=j.type != "continuous",
                )
            )
        self.limits = {s.name: s for s in specs}
        if len(initial) == len(self.joint_order):
            q0 = initial
        elif len(initial) == len(self.joint_order) - 1:  # arm only; gripper at 0
            q0 = initial + [0.0]
        else:
            q0 = list(self.motors.sleep_positions)
        self.bank = ServoBank(specs, self.profile, q0)
        self.gripper = next(iter(self.motors.grippers.items()), None)  # (name, GripperConfig) or None
        self._gripper_index = self.joint_order.index(self.gripper[0]) if self.gripper is not None else -1
        self._js_msg: JointState | None = None
        self._load_eeprom()
        self._apply_mode_config()
        self._last_cmd_ns: dict[str, int] = {}
        self._traj: dict | None = None  # the running trajectory (see _on_trajectory)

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
            JointTrajectoryCommand, f"{ns}/{contract.JOINT_TRAJECTORY_COMMAND}", self._on_trajectory,
            STATE_QOS,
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

    # ------------------------------------------------------------------ configuration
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
            raise ValueError(f"unknown group {name!r}; groups: {['all', *self.motors.groups]}")
        if cmd_type == "single":
            if name in self.joint_order:
                return [name]
            raise ValueError(f"unknown joint {name!r}; joints: {self.joint_order}")
        raise ValueError(f"cmd_type must be 'group' or 'single', got {cmd_type!r}")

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
            msg.effort = reading.efforts.tolist() + [0.0] * extra
        return msg

    # ------------------------------------------------------------------ topics
    def _on_group(self, msg: JointGroupCommand) -> None:
        joints = self.motors.groups.get(msg.name) if msg.name != "all" else list(self.joint_order)
        if joints is None:
            self._throttle.warn(
                "group_name", f"joint_group: unknown group {msg.name!r} ignored; groups: {list(self.motors.groups)}"
            )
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
    def _on_trajectory(self, msg: JointTrajectoryCommand) -> None:
        """Check a JointTrajectoryCommand and schedule its points (executed from the timer)."""
        if self._traj is not None:
            self.get_logger().warning("trajectory rejected: another one is still running")
            return
        try:
            joints = self._resolve(msg.cmd_type, msg.name)
        except ValueError as exc:
            self.get_logger().error(f"trajectory rejected: {exc}")
            return
        points = list(msg.traj.points)
        if len(points) < 2:
            self.get_logger().warning(f"trajectory rejected: it has {len(points)} point(s), at least 2 are needed")
            return
        mode = self.bank.mode(joints[0])
        if any(self.bank.mode(j) != mode for j in joints):
            self.get_logger().error(f"trajectory rejected: the joints {joints} are not all in one mode")
            return
        field = "positions" if mode in POSITION_MODES else "velocities" if mode == "velocity" else "effort"
        times, values = [], []
        for k, p in enumerate(points):
            vals = [float(v) for v in getattr(p, field)]
            t = p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
            if len(vals) != len(joints) or not all(math.isfinite(v) for v in vals):
                self.get_logger().error(
                    f"trajectory rejected: point {k} needs {len(joints)} finite '{field}' for {joints} "
                    f"in {mode} mode, got {vals}"
                )
                return
            if times and t < times[-1]:
                self.get_logger().error(f"trajectory rejected: time_from_start goes backwards at point {k}")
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
            self._cancel_trajectory(joints)
            self.bank.set_operating_mode(
                joints, req.mode, req.profile_type or "velocity", int(req.profile_velocity),
                int(req.profile_acceleration),
            )
            self.get_logger().info(
                f"{req.cmd_type} '{req.name}': mode {req.mode}, profile {req.profile_type or 'velocity'} "
                f"({req.profile_velocity}, {req.profile_acceleration})"
            )
        except ValueError as exc:
            self.get_logger().error(f"set_operating_modes refused: {exc}")
        return resp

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
        resp.mode = self.bank.mode(first)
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
    ``-r __ns:=/lab/arm1``: ``/lab/arm1/...``)."""
    return run_node(ArmSimNode, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
