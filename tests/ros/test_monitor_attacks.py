"""The twist monitor under attack, over real DDS on loopback, on the lock-stepped sim clock.

Each attack of issue 9 (points 3-5) against the embedded arm, its state publisher and the monitor:
a finite 1.7e308 translation, a joint state an hour ahead, a TF sample at the largest ROS time, a
``/tf_static`` shortcut ``world -> ee``, a 10 000-frame static chain, a flood of new frame names.
After each, ``/vel_err`` must carry only finite, plausible values, be back at its rate within one
second of sim time, and the monitor's TF graph must stay within its bounds.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from tests.ros.helpers import Probe, fast_runner, ros_context, run_sim_until
from xsarm_twist.core.tf_graph import MAX_FRAMES
from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path
from xsarm_twist.ros.arm_node import ArmSimNode
from xsarm_twist.ros.conversions import (
    MessageError,
    joint_sample,
    ns_to_stamp,
    transform_stamped,
    twist_from_msg,
)
from xsarm_twist.ros.monitor_node import TwistMonitorNode, arm_chain_parents
from xsarm_twist.ros.node_utils import TF_QOS, TF_STATIC_QOS
from xsarm_twist.ros.state_publisher import StatePublisherNode

pytestmark = pytest.mark.timeout(120)
SEC = 1_000_000_000
EE = "px100/ee_gripper_link"
#: The state publisher's TF rate [Hz] in these runs: /vel_err comes at this rate.
TF_HZ = 20.0


def tf(parent, child, stamp_ns, p=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:3, 3] = p
    return transform_stamped(parent, child, stamp_ns, T)


class ArmWorld:
    """The embedded arm (at rest), its state publisher, the monitor and an attacker node."""

    def __init__(self, runner, attack_first=None):
        self.runner = runner
        kw = runner.node_kwargs
        self.attacker = runner.add(Probe("attacker", **kw()))
        self.attacker.watch(Twist, "/vel_err", qos=50)
        self.tf_pub = self.attacker.create_publisher(TFMessage, "/tf", TF_QOS)
        self.static_pub = self.attacker.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
        self.js_pub = self.attacker.create_publisher(JointState, "/px100/joint_states", 10)
        if attack_first is not None:
            attack_first(self)  # latched before the monitor exists
        runner.add(ArmSimNode(namespace="px100", **kw(profile="hardware")))
        runner.add(StatePublisherNode(namespace="px100", **kw(publish_frequency=TF_HZ)))
        self.monitor = runner.add(TwistMonitorNode(**kw()))
        assert runner.wait_for_matching()

    @property
    def vel_err(self):
        return self.attacker.received["/vel_err"]

    def run(self, sim_s):
        run_sim_until(self.runner, lambda: False, sim_s)

    def rate_over(self, sim_s) -> int:
        n = len(self.vel_err)
        self.run(sim_s)
        return len(self.vel_err) - n


def huge_translation_tf(w):
    w.tf_pub.publish(TFMessage(transforms=[tf("px100/base_link", "px100/shoulder_link", w.runner.now_ns + 1,
                                              (1.7e308, 0.0, 0.0))]))


def huge_translation_static(w):
    w.static_pub.publish(TFMessage(transforms=[tf("world", "px100/base_link", w.runner.now_ns, (1.7e308, 0.0, 0.0))]))


def future_joint_state(w):
    # the state publisher turns it into /tf an hour ahead too, as robot_state_publisher would
    m = JointState(name=["waist", "shoulder", "elbow", "wrist_angle"], position=[0.0] * 4)
    m.header.stamp = ns_to_stamp(w.runner.now_ns + 3600 * SEC)
    w.js_pub.publish(m)


def huge_tf_stamp(w):
    m = tf("px100/base_link", "px100/shoulder_link", 0, (0.0, 0.0, 0.04))
    m.header.stamp.sec, m.header.stamp.nanosec = 2**31 - 1, 999_999_999
    w.tf_pub.publish(TFMessage(transforms=[m]))


def static_shortcut(w):
    w.static_pub.publish(TFMessage(transforms=[tf("world", EE, w.runner.now_ns, (0.2, 0.0, 0.2))]))


def static_chain_10k(w):
    w.static_pub.publish(TFMessage(transforms=[tf(f"c{i}", f"c{i + 1}", w.runner.now_ns) for i in range(10_000)]))


def flood_of_names(w):
    for k in range(20):
        w.tf_pub.publish(TFMessage(transforms=[tf("flood", f"f{k}_{i}", w.runner.now_ns) for i in range(1000)]))
        w.runner.drain()


ATTACKS = [huge_translation_tf, huge_translation_static, future_joint_state, huge_tf_stamp, static_shortcut,
           static_chain_10k, flood_of_names]


@pytest.mark.parametrize("attack", ATTACKS, ids=[a.__name__ for a in ATTACKS])
def test_the_monitor_is_back_within_one_second_of_good_data_after(attack):
    with ros_context() as ctx, fast_runner(ctx) as runner:
        w = ArmWorld(runner)
        w.run(1.0)
        before = w.rate_over(1.0)
        assert before >= 0.8 * TF_HZ
        warned = dict(w.monitor._throttle.counts)
        attack(w)
        runner.drain()
        # within the first second of good data after the attack, at (nearly) the full rate ...
        assert w.rate_over(1.0) >= before - 2
        # ... and steadily so
        assert w.rate_over(1.0) >= before - 1
        values = np.array([twist_from_msg(m) for m in w.vel_err])
        assert np.all(np.isfinite(values))
        assert np.max(np.abs(values)) < 1e-6  # the arm is at rest: the error is rounding
        graph = w.monitor.tf
        assert len(graph) <= MAX_FRAMES
        # each attack was seen and said so (a refusal, or a sample held back)
        assert w.monitor._throttle.counts != warned or sum(graph.counts.values()) > 0


def test_a_latched_shortcut_that_reaches_the_monitor_first_is_still_refused():
    """/tf_static is transient-local: an attacker's world -> ee can arrive before the arm's own
    chain. The monitor knows the arm's chain from the URDF and refuses it whatever the order."""
    with ros_context() as ctx, fast_runner(ctx) as runner:
        w = ArmWorld(runner, attack_first=static_shortcut)
        w.run(0.5)
        assert w.rate_over(1.0) >= 0.8 * TF_HZ
        # the arm's own chain, as its URDF has it
        urdf = Urdf.from_file(data_path("urdf", "px100.urdf"))
        for joint in urdf.chain("px100/base_link", EE):
            assert w.monitor.tf.parent(joint.child) == joint.parent
        assert w.monitor.tf.counts["foreign"] >= 1


#: Issue 19's foreign publishers at 100 Hz of sim time: (parent, child) of what they send.
FOREIGN_PUBLISHERS = {
    "mocap_world_to_ee": ("world", EE),
    "evil_to_fingers": ("evil", "px100/fingers_link"),
    "evil_to_base": ("evil", "px100/base_link"),
}


@pytest.mark.parametrize("case", list(FOREIGN_PUBLISHERS))
def test_a_foreign_tf_publisher_never_stops_the_monitor(case):
    """A valid pose at current stamps into one of the arm's frames, for 3 s at 100 Hz, then
    stopped: /vel_err runs at its rate throughout and in the first second after."""
    parent, child = FOREIGN_PUBLISHERS[case]
    with ros_context() as ctx, fast_runner(ctx) as runner:
        w = ArmWorld(runner)
        w.run(1.0)
        before = w.rate_over(1.0)
        assert before >= 0.8 * TF_HZ
        n0 = len(w.vel_err)
        for _ in range(300):
            w.tf_pub.publish(TFMessage(transforms=[tf(parent, child, runner.now_ns, (0.2, 0.0, 0.2))]))
            w.run(0.01)
        assert len(w.vel_err) - n0 >= 3 * before - 3  # never stopped while it published
        assert w.rate_over(1.0) >= before - 2  # and the first second after it stopped
        assert w.monitor.tf.parent(child) != parent
        assert w.monitor.tf.counts["foreign"] >= 250


def test_a_flood_of_new_names_is_bounded_and_expires():
    """Never-repeated frame names fill the graph up to its bound, then expire with time."""
    with ros_context() as ctx, fast_runner(ctx) as runner:
        w = ArmWorld(runner)
        w.run(0.5)
        for k in range(12):
            w.tf_pub.publish(TFMessage(transforms=[tf("flood", f"f{k}_{i}", runner.now_ns) for i in range(1000)]))
            runner.drain()
        assert len(w.monitor.tf) == MAX_FRAMES
        assert w.monitor.tf.counts["full"] > 0
        assert w.rate_over(1.0) >= 0.8 * TF_HZ
        w.run(10.5)  # the graph's expiry time (its cache time, 10 s) passes
        assert len(w.monitor.tf) < 50
        assert w.monitor.tf.counts["expired"] >= MAX_FRAMES - 50


def test_the_arm_chain_the_monitor_protects_comes_from_the_urdf_under_any_robot_name():
    urdf = Urdf.from_file(data_path("urdf", "px100.urdf"))
    expected = {j.child: j.parent for j in urdf.chain("px100/base_link", EE)}
    assert arm_chain_parents("px100", "px100/base_link", EE) == expected
    assert len(expected) >= 5 and expected[EE] != "world"
    renamed = arm_chain_parents("arm1", "arm1/base_link", "arm1/ee_gripper_link")
    assert renamed == {c.replace("px100/", "arm1/"): p.replace("px100/", "arm1/") for c, p in expected.items()}
    assert arm_chain_parents("px100", "px100/base_link", "elsewhere/tool") == {}


@pytest.mark.parametrize(
    "position, velocity, stamp_sec, match",
    [
        ([0.0, 0.0, 1.7e308, 0.0], [], 1, "MAX_ABS_JOINT_POSITION"),
        ([0.0] * 4, [0.0, 1e300, 0.0, 0.0], 1, "MAX_ABS_JOINT_VELOCITY"),
        ([0.0] * 4, [], -5, "negative"),
    ],
)
def test_joint_sample_refuses_implausible_values_and_stamps(position, velocity, stamp_sec, match):
    m = JointState(name=["waist", "shoulder", "elbow", "wrist_angle"], position=position, velocity=velocity)
    m.header.stamp.sec = stamp_sec
    with pytest.raises(MessageError, match=match):
        joint_sample(m, ["waist", "shoulder", "elbow", "wrist_angle"])
