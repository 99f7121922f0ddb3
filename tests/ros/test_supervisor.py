"""arm_supervisor over real DDS in real time: a commander killed with SIGKILL leaves the arm stopped.

The commander is a separate process that publishes a nonzero command every 0.1 s until it is
killed (kill -9: no handler, no last message). The simulator and the supervisor run in this
process, spun in a thread. The bound on the zero, timeout + 0.2 s after the last command arrived,
is the supervisor's contract (a 50 Hz check plus one get_robot_info round trip on loopback); it is
measured on the receiving node's clock, from the commands as they arrive.
"""

from __future__ import annotations

import os
import signal
import sys
import time

import numpy as np
import pytest
from interbotix_xs_msgs.msg import JointGroupCommand
from rclpy.node import Node
from rclpy.parameter import Parameter

from tests.ros.helpers import local_dds_env, process, ros_context, spinning_nodes
from xsarm_twist.resources import data_path
from xsarm_twist.ros.arm_node import ArmSimNode
from xsarm_twist.ros.supervisor_node import SupervisorNode

pytestmark = pytest.mark.timeout(90)
TIMEOUT_S = 0.5

COMMANDER = """
import sys, time
import rclpy
from interbotix_xs_msgs.msg import JointGroupCommand
rclpy.init()
node = rclpy.create_node("doomed_commander")
pub = node.create_publisher(JointGroupCommand, "/px100/commands/joint_group", 10)
cmd = [float(v) for v in sys.argv[1:]]
while True:
    pub.publish(JointGroupCommand(name="arm", cmd=cmd))
    print("sent", flush=True)
    time.sleep(0.1)
"""


class Recorder(Node):
    """Every joint_group command with its arrival time on the node clock [s]."""

    def __init__(self, **kwargs):
        super().__init__("command_recorder", **kwargs)
        self.seen: list[tuple[float, list[float]]] = []
        self.create_subscription(JointGroupCommand, "/px100/commands/joint_group", self._on, 10)

    def _on(self, msg):
        self.seen.append((self.get_clock().now().nanoseconds * 1e-9, [float(v) for v in msg.cmd]))


def _wait(predicate, wall_s: float) -> bool:
    deadline = time.monotonic() + wall_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


def _run(modes: str, command: list[float], with_arm: bool = True):
    """Start arm (optional) + supervisor + recorder, a commander process, kill -9 it; return the nodes."""
    with ros_context() as ctx:
        nodes = []
        arm = None
        if with_arm:
            arm = ArmSimNode(namespace="px100", context=ctx, parameter_overrides=[
                Parameter("profile", value="hardware"),
                Parameter("mode_configs", value=str(data_path("config", modes)))])
            nodes.append(arm)
        sup = SupervisorNode(namespace="px100", context=ctx, parameter_overrides=[
            Parameter("timeout_s", value=TIMEOUT_S)])
        rec = Recorder(context=ctx)
        nodes += [sup, rec]
        with spinning_nodes(ctx, nodes):
            if with_arm:
                assert _wait(lambda: sup.watchdog is not None, 15.0), "supervisor never learned the group"
            script = [sys.executable, "-c", COMMANDER, *[str(v) for v in command]]
            with process(script, local_dds_env()) as proc:
                assert _wait(lambda: len(rec.seen) >= 3, 15.0), "commander not heard"
                if with_arm:
                    assert _wait(lambda: arm.bank.goals["waist"] != 0.0, 5.0), "the arm did not take the command"
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)
                t_kill = time.monotonic()
            _wait(lambda: time.monotonic() - t_kill > TIMEOUT_S + 1.5, 5.0)
            result = {"sup": sup, "rec": list(rec.seen), "arm": arm}
            if with_arm:
                q1 = arm.bank.true_positions().copy()
                time.sleep(0.3)
                result["still"] = np.max(np.abs(arm.bank.true_positions() - q1))
                result["velocities"] = arm.bank.true_velocities().copy()
            return result


def test_killed_velocity_commander_is_zeroed_and_the_arm_stops():
    r = _run("modes_velocity.yaml", [0.2, 0.0, 0.0, 0.0])
    seen = r["rec"]
    last_nonzero = max(i for i, (_, v) in enumerate(seen) if any(x != 0.0 for x in v))
    zeros = [(t, v) for t, v in seen[last_nonzero + 1:] if v == [0.0] * 4]
    assert r["sup"].zeros_sent == 1 and len(zeros) == 1, seen[last_nonzero:]
    gap = zeros[0][0] - seen[last_nonzero][0]
    assert TIMEOUT_S < gap <= TIMEOUT_S + 0.2
    assert r["arm"].bank.goals["waist"] == 0.0
    assert np.all(r["velocities"] == 0.0) and r["still"] == 0.0


def test_position_mode_commander_killed_gets_nothing_from_the_supervisor():
    goal = [0.3, -0.5, 0.4, 0.2]
    r = _run("modes_position.yaml", goal)
    assert r["sup"].zeros_sent == 0
    assert all(v == pytest.approx(goal) for _, v in r["rec"])  # only the commander's own goals
    assert r["arm"].bank.mode("waist") == "position"


def test_without_a_driver_the_mode_is_unknown_and_nothing_is_sent():
    r = _run("modes_velocity.yaml", [0.2, 0.0, 0.0, 0.0], with_arm=False)
    assert r["sup"].zeros_sent == 0 and r["sup"].watchdog is None
    assert all(v == pytest.approx([0.2, 0.0, 0.0, 0.0]) for _, v in r["rec"])
