"""The dance commander: plays a choreography in velocity mode, safely, and always stops the arm.

Sequence: wait for joint states → load and validate the dance file → predict the joint trajectory
from the *current* state and refuse the dance, before any motion, if it would cross a joint limit
minus a margin or exceed a velocity limit → optionally switch the ``arm`` group to velocity mode
(``set_operating_modes``) → play at the dance's rate through the safety filter → zeros → optionally
back to position mode.

Safety filter at every tick (:mod:`xsarm_twist.core.safety`): clamp to velocity limits, stop a joint
that nears a limit moving outward, scale down near the straight-arm singularity, and command zeros
when the joint states are older than ``stale_timeout_s`` or not finite.

Zero velocity on every way out — end of the dance, Ctrl-C, SIGTERM, an exception, shutdown: the
Interbotix driver and its simulator keep a velocity goal forever (pitfall 11). rclpy's default
signal handler would shut the context down before that last publish, so the entry point installs
its own (:func:`xsarm_twist.ros.node_utils.run_node`).

Publishes ``/<robot>/commands/joint_group`` (``interbotix_xs_msgs/JointGroupCommand``, group
``arm``) and the current segment name on ``/<robot>/dance/phase`` (``std_msgs/String``), where
``/<robot>`` is ``/<robot_name>`` for a node in the root namespace and the node's namespace otherwise
(:func:`xsarm_twist.ros.node_utils.arm_prefix`).
"""

from __future__ import annotations

import numpy as np
from interbotix_xs_msgs.msg import JointGroupCommand
from interbotix_xs_msgs.srv import OperatingModes
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from xsarm_twist.core.choreography import DanceError, load_dance, validate_dance_or_raise
from xsarm_twist.core.kinematics import elbow_singular_angle, straight_arm_distance
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.safety import SafetyConfig, SafetyFilter
from xsarm_twist.resources import data_path
from xsarm_twist.ros.conversions import MessageError, joint_sample
from xsarm_twist.ros.node_utils import STATE_QOS, Throttle, arm_namespace, declare, run_node

PHASE_QOS = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
#: How many zero commands are sent on the way out (a lost message must not leave the arm moving).
ZERO_REPEATS = 3
#: How long the way out waits for the arm to acknowledge the zero command [s].
ACK_TIMEOUT_S = 1.0


class DanceCommanderNode(Node):
    """Play a dance file on the ``arm`` group in velocity mode behind the safety filter."""

    def __init__(self, model: RobotModel | None = None, **kwargs):
        super().__init__("dance_commander", **kwargs)
        self.robot = declare(self, "robot_name", "px100")
        self.group = declare(self, "group", "arm")
        self.dance_file = declare(self, "dance_file", "") or str(data_path("dances", "handout.yaml"))
        self.switch_modes = bool(declare(self, "switch_modes", False))
        self.profile_acceleration = int(declare(self, "profile_acceleration", 300))
        self.margin = float(declare(self, "limit_margin", 0.05))
        self.stale_timeout = float(declare(self, "stale_timeout_s", 0.2))
        self.start_delay = float(declare(self, "start_delay_s", 0.0))
        self.wait_timeout = float(declare(self, "wait_for_state_s", 10.0))
        self.model = model or px100_model()
        self.joint_names = list(self.model.joint_names)

        self.dance = load_dance(self.dance_file)  # DanceError (a ValueError) names the file and field
        if list(self.dance.joints) != self.joint_names:
            raise DanceError(f"{self.dance_file}: joints {list(self.dance.joints)} must be {self.joint_names}")
        # ramp_time: the servo's profile acceleration makes the arm coast after a stop command;
        # the filter caps outward speed so that even the coast ends before limit − margin.
        self.safety = SafetyFilter(
            SafetyConfig.from_model(
                self.model,
                position_margin=self.margin,
                stale_timeout=self.stale_timeout,
                ramp_time=self.profile_acceleration / 1000.0 if self.profile_acceleration > 0 else None,
            )
        )
        self._q3_singular = elbow_singular_angle(self.model)
        self._elbow = self.model.index_of("elbow")
        ns = self.arm_ns = arm_namespace(self, self.robot)  # /<robot> in the root namespace, else the node's
        self.cmd_pub = self.create_publisher(JointGroupCommand, f"{ns}/commands/joint_group", STATE_QOS)
        self.phase_pub = self.create_publisher(String, f"{ns}/dance/phase", PHASE_QOS)
        self.create_subscription(JointState, f"{ns}/joint_states", self._on_joint_state, STATE_QOS)
        self.modes_client = self.create_client(OperatingModes, f"{ns}/set_operating_modes")
        self._throttle = Throttle(self)

        self.state = "waiting"  # waiting → (switching) → running → done | refused | stopped
        self.finished = False
        self.refusal: str | None = None
        self.phase: str | None = None
        self.filter_flags: dict[str, int] = {}
        self.commands_sent = 0
        self._q: np.ndarray | None = None
        self._q_stamp_ns: int | None = None
        self._t_created_ns: int | None = None  # first tick: the clock may be switched to sim time after construction
        self._t_start_ns: int | None = None
        self._mode_future = None
        self._period = 1.0 / float(self.dance.rate_hz)
        self.timer = self.create_timer(self._period, self._on_tick)
        self.get_logger().info(
            f"dance '{self.dance.name}' ({self.dance.duration:.1f} s, {len(self.dance.segments)} segments) "
            f"from {self.dance_file}; commands at {self.dance.rate_hz:g} Hz"
        )

    # ------------------------------------------------------------------ inputs
    def _on_joint_state(self, msg: JointState) -> None:
        try:
            s = joint_sample(msg, self.joint_names)
        except MessageError as exc:
            self._throttle.warn("js", f"joint_states ignored: {exc}")
            return
        if self._q_stamp_ns is None or s.stamp_ns > self._q_stamp_ns:
            self._q, self._q_stamp_ns = s.q, s.stamp_ns

    # ------------------------------------------------------------------ state machine
    def _on_tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        if self._t_created_ns is None:
            self._t_created_ns = now
        if self.state == "waiting":
            self._wait(now)
        elif self.state == "switching":
            if self._mode_future is not None and self._mode_future.done():
                self._begin(now)
            elif (now - self._t_created_ns) * 1e-9 > self.wait_timeout + 5.0:
                self._refuse("set_operating_modes did not answer")
        elif self.state == "running":
            self._run(now)

    def _wait(self, now: int) -> None:
        if self._q is None:
            if (now - self._t_created_ns) * 1e-9 > self.wait_timeout:
                self._refuse(f"no joint states on {self.arm_ns}/joint_states within {self.wait_timeout:g} s")
            return
        if (now - self._t_created_ns) * 1e-9 < self.start_delay:
            return
        try:
            validate_dance_or_raise(
                self.dance, self._q, self.model.lower, self.model.upper, self.model.velocity_limits,
                margin=self.margin, singularity_measure=lambda q: straight_arm_distance(q, self.model),
            )
        except DanceError as exc:
            self._refuse(str(exc))
            return
        if self.switch_modes:
            if not self.modes_client.service_is_ready():
                self._throttle.warn("modes", f"waiting for {self.arm_ns}/set_operating_modes")
                if (now - self._t_created_ns) * 1e-9 > self.wait_timeout:
                    self._refuse("set_operating_modes service not available")
                return
            self._mode_future = self.modes_client.call_async(
                OperatingModes.Request(cmd_type="group", name=self.group, mode="velocity",
                                       profile_type="time", profile_velocity=0,
                                       profile_acceleration=self.profile_acceleration)
            )
            self.state = "switching"
            return
        self._begin(now)

    def _begin(self, now: int) -> None:
        self.state = "running"
        self._t_start_ns = now
        self.get_logger().info(f"dance '{self.dance.name}' starts")
        self._run(now)

    def _run(self, now: int) -> None:
        t = (now - self._t_start_ns) * 1e-9
        if t >= self.dance.duration:
            self._finish("done")
            return
        segment, qdot = self.dance.velocity_at(t)
        if segment != self.phase:
            self.phase = segment
            self.phase_pub.publish(String(data=segment))
        age = None if self._q_stamp_ns is None else (now - self._q_stamp_ns) * 1e-9
        # the measure's gradient lets motion away from the straight arm through unscaled
        gradient = np.zeros(len(self.joint_names))
        gradient[self._elbow] = 1.0 if self._q[self._elbow] >= self._q3_singular else -1.0
        result = self.safety.filter(
            qdot, self._q, age, singularity_measure=straight_arm_distance(self._q, self.model), dt=self._period,
            singularity_gradient=gradient,
        )
        for flag in result.flags:
            self.filter_flags[flag] = self.filter_flags.get(flag, 0) + 1
        for reason in result.reasons:
            self._throttle.warn(f"safety_{reason.split(':')[0]}", f"safety: {reason}")
        self._send(result.qdot)

    def _send(self, qdot) -> None:
        self.cmd_pub.publish(JointGroupCommand(name=self.group, cmd=[float(v) for v in qdot]))
        self.commands_sent += 1

    def _refuse(self, why: str) -> None:
        self.refusal = why
        self.get_logger().error(f"dance refused before any motion: {why}")
        self.state = "refused"
        self.stop_arm()
        self.finished = True

    def _finish(self, state: str) -> None:
        self.state = state
        self.stop_arm()
        if self.phase != "done":
            self.phase = "done"
            self.phase_pub.publish(String(data="done"))
        if self.switch_modes and state == "done" and self.modes_client.service_is_ready():
            self.modes_client.call_async(
                OperatingModes.Request(cmd_type="group", name=self.group, mode="position",
                                       profile_type="time", profile_velocity=2000, profile_acceleration=300)
            )
        self.timer.cancel()
        self.finished = True
        self.get_logger().info(f"dance '{self.dance.name}' {state}; arm commanded to zero")

    # ------------------------------------------------------------------ ways out
    def stop_arm(self) -> None:
        """Command zero velocity to the whole group (repeated; safe to call any number of times)."""
        for _ in range(ZERO_REPEATS):
            try:
                self._send(np.zeros(len(self.joint_names)))
            except Exception as exc:  # context already gone: nothing more can be sent
                self.get_logger().error(f"could not command zero velocity: {exc}")
                return

    def on_shutdown(self) -> None:
        """Called by the runner and the entry point before the node is destroyed.

        The zeros are reliable, but a process that exits right after publishing can take them with
        it before the arm's reader has them: wait until every matched reader acknowledged them.
        """
        if self.state == "running":
            self.state = "stopped"
        self.stop_arm()
        try:
            if not self.cmd_pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S)):
                self.get_logger().error(
                    f"zero velocity not acknowledged by every subscriber within {ACK_TIMEOUT_S} s: check the arm"
                )
        except Exception as exc:  # an rclpy without the call, or a context already gone
            self.get_logger().warning(f"could not wait for the zero command to be acknowledged: {exc}")


def _on_exit(node: DanceCommanderNode) -> None:
    node.on_shutdown()


def main(args=None) -> int:
    """Entry point ``dance_node``: ``ros2 run xsarm_twist dance_node --ros-args -p dance_file:=...``."""
    return run_node(DanceCommanderNode, args=args, on_exit=_on_exit)


if __name__ == "__main__":
    raise SystemExit(main())
