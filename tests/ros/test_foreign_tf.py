"""Another publisher's edges into the arm's TF tree, live (issue 19, point 1).

`xsarm-twist sim` and `xsarm-twist monitor` as processes, and a third process that publishes /tf at
100 Hz as a motion-capture node would (``world -> px100/ee_gripper_link``, valid poses at current
stamps), or an ``evil -> px100/base_link`` that starts before the arm and its /tf_static. Before
the fix the monitor's /vel_err stopped for good once the foreign publisher stopped; now the
foreign edges are refused and /vel_err keeps coming, during and within 1 s after.

The sim-time versions of the same publishers, on the lock-stepped runner, are in
``test_monitor_attacks.py``; the graph's own cases in ``tests/core/test_tf_graph.py``.
"""

from __future__ import annotations

import os
import signal
import sys
import time

import pytest
from geometry_msgs.msg import Twist

from tests.ros.helpers import cli, local_dds_env, process, ros_context, spinning

pytestmark = pytest.mark.timeout(150)

#: The foreign publisher: /tf at 100 Hz, stamped with the wall clock (what the arm uses live).
FOREIGN = """
import sys, time, rclpy
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage
from rclpy.qos import QoSProfile
parent, child = sys.argv[1], sys.argv[2]
rclpy.init()
node = rclpy.create_node("mocap")
pub = node.create_publisher(TFMessage, "/tf", QoSProfile(depth=100))
print("publishing", flush=True)
while rclpy.ok():
    t = TransformStamped()
    t.header.stamp = node.get_clock().now().to_msg()
    t.header.frame_id, t.child_frame_id = parent, child
    t.transform.translation.x, t.transform.translation.z, t.transform.rotation.w = 0.2, 0.2, 1.0
    pub.publish(TFMessage(transforms=[t]))
    time.sleep(0.01)
"""


def _wait(predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.02)
    return predicate()


def _stop(proc):
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=10)


@pytest.mark.parametrize("parent, child, first", [
    ("world", "px100/ee_gripper_link", False),
    ("evil", "px100/base_link", True),
], ids=["mocap_world_to_ee", "evil_to_base_before_the_arm"])
def test_vel_err_keeps_coming_during_and_within_a_second_after_a_foreign_tf_publisher(parent, child, first):
    env = local_dds_env()
    received: list[float] = []
    foreign_cmd = [sys.executable, "-c", FOREIGN, parent, child]
    with ros_context() as ctx, spinning(ctx, "vel_err_probe") as node:
        node.create_subscription(Twist, "/vel_err", lambda m: received.append(time.monotonic()), 100)
        foreign = process(foreign_cmd, env) if first else None
        foreign_proc = foreign.__enter__() if foreign is not None else None
        try:
            if foreign_proc is not None:
                assert "publishing" in foreign_proc.stdout.readline()
                time.sleep(1.0)  # its edges reach the monitor before the arm's
            with process(cli("sim", "--profile", "hardware"), env), process(cli("monitor"), env) as monitor:
                assert _wait(lambda: len(received) > 20, 60), "no /vel_err from the monitor"
                if foreign_proc is None:
                    foreign = process(foreign_cmd, env)
                    foreign_proc = foreign.__enter__()
                    assert "publishing" in foreign_proc.stdout.readline()
                t_during = time.monotonic()
                time.sleep(3.0)  # the foreign publisher at 100 Hz beside the arm
                during = [t for t in received if t >= t_during]
                assert len(during) > 10, "/vel_err stopped while the foreign publisher ran"
                _stop(foreign_proc)
                t_stop = time.monotonic()
                time.sleep(1.5)
                after = [t for t in received if t_stop <= t <= t_stop + 1.0]
                assert after, "/vel_err did not come back within 1 s of the foreign publisher stopping"
                assert monitor.poll() is None
            out = monitor.stdout.read()
        finally:
            if foreign is not None:
                foreign.__exit__(None, None, None)
    assert "belongs to the arm's tree" in out  # refused, and said so
    assert "already has parent" not in out
