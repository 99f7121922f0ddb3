"""An ``xs_sdk``-compatible PX100 arm node backed by the servo model in :mod:`xsarm_twist.sim`.

Node name ``xs_sdk_sim``; it serves what Interbotix's ``xs_sdk`` serves, under ``/<robot_name>``
(parameter ``robot_name``, default ``px100``) when started in the root namespace, as Interbotix's
launch file places ``xs_sdk``, or under its own namespace when given one (``-r __ns:=/arm1``):

==========================================  ===========================================
``joint_states`` (pub)                      ``sensor_msgs/JointState``: the 5 motors, then
                                            ``left_finger``, ``right_finger``; stamped from the
                                            node clock
``commands/joint_group`` (sub)              ``interbotix_xs_msgs/JointGroupCommand``
``commands/joint_single`` (sub)             ``interbotix_xs_msgs/JointSingleCommand``
``set_operating_modes`` (srv)               ``interbotix_xs_msgs/OperatingModes``
``get_robot_info`` (srv)                    ``interbotix_xs_msgs/RobotInfo``
``torque_enable`` (srv)                     ``interbotix_xs_msgs/TorqueEnable``
==========================================  ===========================================

Unlike the real node, a bad command (unknown group or joint, wrong length, NaN or inf) is logged
(throttled) and ignored: nothing a client sends can kill this node. Like the real servos, the last
velocity goal persists until another arrives: stopping the arm is the client's job.

Parameters: ``motor_configs``, ``mode_configs`` (Interbotix YAML; default the shipped
``config/px100.yaml`` and ``config/modes_velocity.yaml``), ``robot_description`` (URDF string;
default the shipped ``urdf/px100.urdf``), ``profile`` (``hardware``, ``interbotix-sim``, ``ideal``),
``rate_hz`` (0 = the profile's), ``read_latency_s`` and ``stamp_jitter_s`` (< 0 = the profile's),
``initial_positions`` (empty = the motor config's sleep positions).
"""

from __future__ import annotations

import numpy as np
from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand
from interbotix_xs_msgs.srv import OperatingModes, RobotInfo, TorqueEnable
from rclpy.node import Node
from sensor_msgs.msg import JointState

from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path
from xsarm_twist.ros.conversions import ns_to_stamp
from xsarm_twist.ros.node_utils import STATE_QOS, Throttle, arm_namespace, declare, quiet_publisher, run_node
from xsarm_twist.sim.configs import finger_position, load_mode_config, load_motor_config
from xsarm_twist.sim.servo import JointSpec, ServoBank, get_profile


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
        self._apply_mode_config()

        self._throttle = Throttle(self)
        self.stop_events: list = []
        ns = self.arm_ns  # every name of the xs_sdk contract is under it
        self.pub = quiet_publisher(self, JointState, f"{ns}/joint_states", STATE_QOS)
        self.create_subscription(JointGroupCommand, f"{ns}/commands/joint_group", self._on_group, STATE_QOS)
        self.create_subscription(JointSingleCommand, f"{ns}/commands/joint_single", self._on_single, STATE_QOS)
        self.create_service(OperatingModes, f"{ns}/set_operating_modes", self._srv_modes)
        self.create_service(RobotInfo, f"{ns}/get_robot_info", self._srv_info)
        self.create_service(TorqueEnable, f"{ns}/torque_enable", self._srv_torque)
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
        dt = (target - self._last_step_ns) * 1e-9
        if dt < 0:  # sim clock restarted
            self._last_step_ns = target
            dt = 0.0
        if dt > 0:
            events = self.bank.step(dt)
            self._last_step_ns = target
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

    def _on_single(self, msg: JointSingleCommand) -> None:
        try:
            self.bank.command(msg.name, float(msg.cmd))
        except ValueError as exc:
            self._throttle.warn("single", f"joint_single ignored: {exc}")

    # ------------------------------------------------------------------ services
    def _srv_modes(self, req, resp):
        try:
            joints = self._resolve(req.cmd_type, req.name)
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
