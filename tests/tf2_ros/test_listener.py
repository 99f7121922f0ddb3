"""TransformListener and the broadcasters over real DDS (loopback), between separate nodes."""

from __future__ import annotations

import time

import pytest
import rclpy
import tf2_ros
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
from rclpy.time import Time
from tf2_ros.buffer import Buffer
from tf2_ros.static_transform_broadcaster import StaticTransformBroadcaster
from tf2_ros.transform_broadcaster import TransformBroadcaster
from tf2_ros.transform_listener import TransformListener

from ..ros.helpers import ros_context
from .helpers import at, stamp, transform


def spin_until(ex, predicate, wall_s: float = 30.0) -> bool:
    deadline = time.monotonic() + wall_s
    while not predicate() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.02)
    return bool(predicate())


def test_listener_subscriptions_are_tf2_ros_qos():
    with ros_context() as ctx:
        node = rclpy.create_node("qos_listener", context=ctx)
        try:
            listener = TransformListener(Buffer(), node)
            tf, static = listener.tf_sub.qos_profile, listener.tf_static_sub.qos_profile
            assert (listener.tf_sub.topic_name, listener.tf_static_sub.topic_name) == ("/tf", "/tf_static")
            assert (tf.depth, tf.durability, tf.history, tf.reliability) == (
                100, DurabilityPolicy.VOLATILE, HistoryPolicy.KEEP_LAST, ReliabilityPolicy.RELIABLE)
            assert (static.depth, static.durability, static.history, static.reliability) == (
                100, DurabilityPolicy.TRANSIENT_LOCAL, HistoryPolicy.KEEP_LAST, ReliabilityPolicy.RELIABLE)
            # both in a reentrant group of their own: a callback waiting on the buffer does not block them
            assert isinstance(listener.group, ReentrantCallbackGroup)
            assert listener.tf_sub.callback_group is listener.group is listener.tf_static_sub.callback_group
            broadcaster = StaticTransformBroadcaster(node)
            pub = broadcaster.pub_tf.qos_profile
            assert (pub.depth, pub.durability) == (1, DurabilityPolicy.TRANSIENT_LOCAL)
            assert TransformBroadcaster(node).pub_tf.qos_profile.depth == 100
            listener.unregister()
        finally:
            node.destroy_node()


def test_listener_receives_a_broadcasters_transforms():
    with ros_context() as ctx:
        sender = rclpy.create_node("tf_sender", context=ctx)
        receiver = rclpy.create_node("tf_receiver", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        for n in (sender, receiver):
            ex.add_node(n)
        try:
            buffer = Buffer(node=receiver)
            TransformListener(buffer, receiver)
            broadcaster = TransformBroadcaster(sender)
            assert spin_until(ex, lambda: sender.count_subscribers("/tf") > 0)
            for i in range(10):
                broadcaster.sendTransform([transform("world", "arm", 1.0 + 0.1 * i, (0.1 * i, 0.0, 0.0)),
                                           transform("arm", "tool", 1.0 + 0.1 * i, (0.0, 0.0, 0.2))])
            assert spin_until(ex, lambda: buffer.can_transform("world", "tool", at(1.9)))
            out = buffer.lookup_transform("world", "tool", at(1.45))
            assert (out.transform.translation.x, out.transform.translation.z) == (pytest.approx(0.45), 0.2)
            assert buffer.lookup_transform("world", "tool", Time()).header.stamp == stamp(1.9)
            assert "broadcaster: 'default_authority'" in buffer.all_frames_as_yaml()
        finally:
            for n in (sender, receiver):
                ex.remove_node(n)
                n.destroy_node()


def test_static_broadcaster_latches_every_frame_for_a_late_listener():
    with ros_context() as ctx:
        sender = rclpy.create_node("static_sender", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(sender)
        late = None
        try:
            broadcaster = StaticTransformBroadcaster(sender)
            broadcaster.sendTransform(transform("world", "base", 0.0, (0.0, 0.0, 0.1)))
            broadcaster.sendTransform([transform("base", "camera", 0.0, (0.2, 0.0, 0.0))])
            # a child already sent keeps its first transform, as in tf2_ros's Python broadcaster
            broadcaster.sendTransform(transform("world", "base", 0.0, (0.0, 0.0, 0.3)))
            assert [t.child_frame_id for t in broadcaster.net_message.transforms] == ["base", "camera"]
            for _ in range(10):
                ex.spin_once(timeout_sec=0.02)
            # a listener that joins after all three sends
            late = rclpy.create_node("late_listener", context=ctx)
            ex.add_node(late)
            buffer = Buffer()
            TransformListener(buffer, late)
            assert spin_until(ex, lambda: buffer.can_transform("world", "camera", Time()))
            out = buffer.lookup_transform("world", "camera", at(1234.5))
            assert (out.transform.translation.x, out.transform.translation.z) == (0.2, pytest.approx(0.1))
            assert out.header.stamp == stamp(1234.5)
        finally:
            for n in (sender, late):
                if n is not None:
                    ex.remove_node(n)
                    n.destroy_node()


def test_spin_thread_lets_the_main_thread_wait_with_a_timeout():
    # rclpy's default context, as a student's node has it (tf2_ros's spin thread assumes it)
    owns_default_context = not rclpy.ok()
    if owns_default_context:
        rclpy.init(args=[])
    try:
        sender = rclpy.create_node("thread_sender")
        receiver = rclpy.create_node("thread_receiver")
        ex = SingleThreadedExecutor()
        ex.add_node(sender)
        try:
            buffer = Buffer()
            listener = TransformListener(buffer, receiver, spin_thread=True)
            broadcaster = StaticTransformBroadcaster(sender)
            broadcaster.sendTransform(transform("world", "base", 0.0, (1.0, 2.0, 3.0)))
            ex.spin_once(timeout_sec=0.02)
            # nothing spins the receiver here but the listener's own thread
            out = buffer.lookup_transform("world", "base", Time(), timeout=Duration(seconds=30))
            assert (out.transform.translation.x, out.transform.translation.y) == (1.0, 2.0)
            listener.executor.shutdown()
            listener.dedicated_listener_thread.join(timeout=10)
            assert not listener.dedicated_listener_thread.is_alive()
        finally:
            ex.remove_node(sender)
            sender.destroy_node()
            receiver.destroy_node()
    finally:
        if owns_default_context:
            rclpy.shutdown()


def test_an_unknown_frame_is_a_transform_exception_a_node_can_catch():
    with ros_context() as ctx:
        node = rclpy.create_node("catcher", context=ctx)
        try:
            buffer = Buffer()
            TransformListener(buffer, node)
            with pytest.raises(tf2_ros.TransformException):
                buffer.lookup_transform("world", "px100/ee_gripper_link", Time())
        finally:
            node.destroy_node()
