"""Buffer's waiting and asynchronous lookups, and its reaction to the node's clock.

As in tf2_ros: a ``timeout`` polls the buffer and is measured on the system clock (so a paused
simulated clock cannot make it hang); after a timeout ``lookup_transform`` raises tf2's own error,
``can_transform`` returns False; the async variants complete when ``set_transform`` brings the data;
a node clock that switches to sim time, or jumps back, clears the buffer.
"""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
import tf2_ros
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.time import Time
from tf2_ros.buffer import Buffer

from ..ros.helpers import ros_context
from .helpers import at, stamp, transform


def later(delay_s: float, fn) -> threading.Thread:
    th = threading.Thread(target=lambda: (time.sleep(delay_s), fn()), daemon=True)
    th.start()
    return th


def test_timeout_waits_for_data_that_arrives_meanwhile():
    b = Buffer()
    th = later(0.2, lambda: b.set_transform(transform("world", "a", 5.0, (1.0, 0.0, 0.0)), "test"))
    out = b.lookup_transform("world", "a", at(5.0), timeout=Duration(seconds=10))
    th.join()
    assert out.transform.translation.x == 1.0


def test_after_a_timeout_lookup_raises_tf2s_error_and_can_transform_returns_false():
    b = Buffer()
    b.set_transform(transform("world", "a", 5.0), "test")
    t0 = time.monotonic()
    assert b.can_transform("world", "a", at(6.0), timeout=Duration(seconds=0.2)) == 0
    assert time.monotonic() - t0 >= 0.2  # it did wait: a timeout is not a plain check
    with pytest.raises(tf2_ros.ExtrapolationException, match="extrapolation at time 6.000000"):
        b.lookup_transform("world", "a", at(6.0), timeout=Duration(seconds=0.1))
    with pytest.raises(tf2_ros.LookupException):
        b.lookup_transform("world", "nope", Time(), Duration(seconds=0.1))  # positional, as in Humble code
    assert b.can_transform_full("world", at(5.0), "a", at(6.0), "world", timeout=Duration(seconds=0.1)) == 0


def test_a_zero_timeout_does_not_wait():
    b = Buffer()
    assert b.can_transform("world", "a", Time(), timeout=Duration()) == 0
    assert b.can_transform("world", "a", Time(), Duration(seconds=0)) == 0


def test_the_timeout_runs_on_the_system_clock_even_when_the_node_clock_is_paused_sim_time():
    with ros_context() as ctx:
        node = rclpy.create_node("paused", context=ctx,
                                 parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        try:
            b = Buffer(node=node)
            assert b.clock is node.get_clock()
            # no /clock: the node's time stands at zero, yet the wait ends
            assert b.can_transform("world", "a", Time(), timeout=Duration(seconds=0.2)) == 0
        finally:
            node.destroy_node()


def test_async_lookup_completes_when_the_data_arrives():
    b = Buffer()
    fut = b.wait_for_transform_async("world", "a", at(2.0))
    assert not fut.done()
    b.set_transform(transform("world", "a", 1.0), "test")
    assert not fut.done()  # known only up to 1 s
    b.set_transform(transform("world", "a", 3.0, (2.0, 0.0, 0.0)), "test")
    assert fut.done()
    assert fut.result().transform.translation.x == pytest.approx(1.0)
    assert fut.result().header.stamp == stamp(2.0)
    assert b._new_data_callbacks == []  # removed after completion
    full = b.wait_for_transform_full_async("world", at(2.5), "a", at(1.5), "world")
    assert full.done() and full.result().transform.translation.x == pytest.approx(0.5)  # a at 1.5 s


def test_async_lookup_in_an_executor_task():
    with ros_context() as ctx:
        node = rclpy.create_node("async_user", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        try:
            b = Buffer(node=node)
            task = ex.create_task(b.lookup_transform_async("world", "a", Time()))
            ex.spin_once(timeout_sec=0.05)
            assert not task.done()
            b.set_transform(transform("world", "a", 4.0, (0.0, 3.0, 0.0)), "test")
            ex.spin_until_future_complete(task, timeout_sec=10)
            assert task.done() and task.result().transform.translation.y == 3.0
        finally:
            ex.remove_node(node)
            node.destroy_node()


def test_a_jump_back_of_the_node_clock_clears_the_buffer():
    from rosgraph_msgs.msg import Clock

    with ros_context() as ctx:
        node = rclpy.create_node("sim_user", context=ctx,
                                 parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        pub_node = rclpy.create_node("clock_pub", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(pub_node)
        pub = pub_node.create_publisher(Clock, "/clock", 10)

        def clock_to(t_s: float) -> None:
            deadline = time.monotonic() + 20
            while node.get_clock().now().nanoseconds != at(t_s).nanoseconds and time.monotonic() < deadline:
                pub.publish(Clock(clock=stamp(t_s)))
                ex.spin_once(timeout_sec=0.05)
            assert node.get_clock().now().nanoseconds == at(t_s).nanoseconds, "/clock did not arrive"

        try:
            b = Buffer(node=node)
            clock_to(100.0)
            b.set_transform(transform("world", "a", 99.0), "test")
            b.set_transform_static(transform("world", "base", 0.0), "test")
            clock_to(100.5)  # forward: nothing happens
            assert b.can_transform("world", "a", Time())
            clock_to(50.0)  # a bag loop, say: back by 50.5 s
            assert not b.can_transform("world", "a", Time())  # cleared
            assert b.can_transform("world", "base", Time())  # statics stay, as ever
        finally:
            for n in (node, pub_node):
                ex.remove_node(n)
                n.destroy_node()
