"""``arm_supervisor``: command zero velocity when a group's velocity commands stop (console script ``supervisor_node``).

Start it beside the arm driver (``xs_sdk``, ``xs_sdk_sim.py`` or ``xsarm-twist sim``), in the
driver's namespace, not with the commander: it bounds what a commander that dies without a word
(SIGKILL, a crash, a power cut of its computer) leaves behind. The XL430 keeps its last
Goal_Velocity forever and its Bus_Watchdog cannot help while xs_sdk keeps polling the bus.

It watches ``commands/joint_group``, ``commands/joint_single`` and ``commands/joint_trajectory``
(under the driver's namespace, see ``robot_name`` below). When the last command for the
group was nonzero and none has come for ``timeout_s``, it asks ``get_robot_info`` for the group's
mode, and only if that fresh answer is ``velocity`` it publishes one zero JointGroupCommand. In any
other mode it sends nothing (a zero would be a position goal of 0 rad); with no answer it sends
nothing and warns. The decisions are :class:`xsarm_twist.core.command_watchdog.CommandWatchdog`.

Parameters:
    robot_name: In the root namespace the topics and the service are looked up under
        ``/<robot_name>`` (default ``px100`` → ``/px100/commands/joint_group``); in any other
        namespace (``-r __ns:=/arm1``) under that namespace, the rule of every node here.
    group: The joint group to supervise (default ``arm``).
    timeout_s: Longest pause between commands [s] (default 0.5). It must exceed the client's
        keep-alive period: our commander resends an unchanged command every 0.2 s.
    check_rate_hz: How often the pause is checked [Hz] (default 50).
"""

from __future__ import annotations

import math

from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand, JointTrajectoryCommand
from interbotix_xs_msgs.srv import RobotInfo
from rclpy.node import Node

from xsarm_twist.core import contract
from xsarm_twist.core.command_watchdog import CommandWatchdog, Decision
from xsarm_twist.ros.node_utils import STATE_QOS, Throttle, arm_namespace, declare, run_node

QUERY_TIMEOUT_S = 1.0
"""How long a get_robot_info answer may take before the mode counts as unknown [s]."""


class SupervisorNode(Node):
    """Zero a joint group's velocity when its commands stop while the last was nonzero."""

    def __init__(self, **kwargs):
        super().__init__("arm_supervisor", **kwargs)
        robot = str(declare(self, "robot_name", "px100"))
        self.group = str(declare(self, "group", contract.ARM_GROUP))
        timeout = float(declare(self, "timeout_s", contract.SUPERVISOR_TIMEOUT_S))
        rate = float(declare(self, "check_rate_hz", 50.0))
        if not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"timeout_s must be finite and > 0 [s], got {timeout!r}")
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"check_rate_hz must be finite and > 0 [Hz], got {rate!r}")
        prefix = f"{arm_namespace(self, robot)}/"  # the naming rule of every node (node_utils.arm_prefix)
        self.timeout_s = timeout
        self.watchdog: CommandWatchdog | None = None  # built from the group's joints (get_robot_info)
        self._throttle = Throttle(self)
        self.zeros_sent = 0
        self.info_client = self.create_client(RobotInfo, f"{prefix}{contract.GET_ROBOT_INFO}")
        self.pub = self.create_publisher(
            JointGroupCommand, f"{prefix}{contract.JOINT_GROUP_COMMAND}", STATE_QOS
        )
        self.create_subscription(
            JointGroupCommand, f"{prefix}{contract.JOINT_GROUP_COMMAND}", self._on_group, STATE_QOS
        )
        self.create_subscription(
            JointSingleCommand, f"{prefix}{contract.JOINT_SINGLE_COMMAND}", self._on_single, STATE_QOS
        )
        self.create_subscription(
            JointTrajectoryCommand, f"{prefix}{contract.JOINT_TRAJECTORY_COMMAND}", self._on_trajectory,
            STATE_QOS,
        )
        self._pending = None  # the get_robot_info future in flight
        self._pending_since = 0.0
        self._pending_for_joints = False
        self._early: dict = {}  # the latest commands seen before the group's joints are known
        self.create_timer(1.0 / rate, self._check)
        self.get_logger().info(
            f"supervising group '{self.group}' on {self.pub.topic_name}: zero velocity after {timeout:g} s "
            "without commands (velocity mode only)"
        )

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # ------------------------------------------------------------------ commands seen
    def _on_group(self, msg: JointGroupCommand) -> None:
        if msg.name != self.group:
            return
        if self.watchdog is None:
            self._early = {"group": (self._now(), list(msg.cmd))}  # a group command replaces all
            return
        try:
            self.watchdog.on_group_command(self._now(), list(msg.cmd))
        except ValueError as exc:
            self._throttle.warn("group_len", f"joint_group '{msg.name}' not tracked: {exc}")

    def _on_single(self, msg: JointSingleCommand) -> None:
        if self.watchdog is None:
            if msg.name in self._early or len(self._early) < 64:  # bounded, whatever names arrive
                self._early[msg.name] = (self._now(), float(msg.cmd))
            return
        self.watchdog.on_single_command(self._now(), msg.name, float(msg.cmd))

    def _on_trajectory(self, msg: JointTrajectoryCommand) -> None:
        points = list(msg.traj.points)
        if self.watchdog is None or len(points) < 2:
            return
        if msg.cmd_type == "group" and msg.name != self.group:
            return
        if msg.cmd_type == "single" and msg.name not in self.watchdog.joints:
            return
        last = points[-1]
        span = (last.time_from_start.sec + last.time_from_start.nanosec * 1e-9) - (
            points[0].time_from_start.sec + points[0].time_from_start.nanosec * 1e-9)
        # the values that stay in force afterwards: velocities in velocity mode (else no motion to stop)
        values = list(last.velocities)
        if msg.cmd_type == "single":
            full = list(self.watchdog.last_values)
            full[self.watchdog.joints.index(msg.name)] = values[0] if values else 0.0
            values = full
        if len(values) != len(self.watchdog.joints):
            values = [0.0] * len(self.watchdog.joints)
        self.watchdog.on_trajectory(self._now(), max(0.0, span), values)

    # ------------------------------------------------------------------ decisions
    def _check(self) -> None:
        if self._pending is not None:
            if self._now() - self._pending_since <= QUERY_TIMEOUT_S:
                return
            self._pending = None  # no answer: the watchdog counts the query as unanswered
        if self.watchdog is None:
            if self.info_client.service_is_ready():
                self._query(for_joints=True)
            return
        decision = self.watchdog.poll(self._now())
        self._act(decision)

    def _act(self, decision: Decision) -> None:
        if decision.action == Decision.QUERY:
            if self.info_client.service_is_ready():
                self._query(for_joints=False)
            else:
                self.watchdog.on_query_sent(self._now())  # counts as a query that gets no answer
        elif decision.action == Decision.ZERO:
            self.pub.publish(JointGroupCommand(name=self.group, cmd=[0.0] * len(self.watchdog.joints)))
            self.watchdog.on_zero_sent(self._now())
            self.zeros_sent += 1
            self.get_logger().warning(decision.message)
        elif decision.action == Decision.WARN:
            self.get_logger().warning(decision.message)

    def _query(self, for_joints: bool) -> None:
        if not for_joints:
            self.watchdog.on_query_sent(self._now())
        self._pending = self.info_client.call_async(RobotInfo.Request(cmd_type="group", name=self.group))
        self._pending_since = self._now()
        self._pending_for_joints = for_joints
        self._pending.add_done_callback(self._on_info)

    def _on_info(self, future) -> None:
        if future is not self._pending:
            return  # an answer that came after its query was given up
        self._pending = None
        try:
            resp = future.result()
        except Exception as exc:  # a failed call: the mode stays unknown
            self.get_logger().error(f"get_robot_info for group '{self.group}' failed: {exc}")
            resp = None
        if self.watchdog is None:
            joints = list(resp.joint_names) if resp is not None else []
            if not joints:
                self._throttle.warn("no_group", f"get_robot_info knows no group '{self.group}' (retrying)")
                return
            self.watchdog = CommandWatchdog(joints, self.timeout_s, QUERY_TIMEOUT_S)
            self.get_logger().info(f"group '{self.group}': joints {joints}, mode {resp.mode}")
            for key, (t, payload) in self._early.items():
                try:
                    if key == "group":
                        self.watchdog.on_group_command(t, payload)
                    else:
                        self.watchdog.on_single_command(t, key, payload)
                except ValueError as exc:
                    self._throttle.warn("early", f"command before start-up not tracked: {exc}")
            self._early.clear()
            return
        mode = resp.mode if resp is not None and resp.joint_names else None
        self.watchdog.on_mode(self._now(), mode)
        self._act(self.watchdog.poll(self._now()))  # zero at once if that answer says so


def main(args=None) -> int:
    """Entry point ``supervisor_node`` (run it in the driver's namespace, e.g. ``-r __ns:=/px100``)."""
    return run_node(SupervisorNode, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
