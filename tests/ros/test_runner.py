"""ros/runner.py in fast mode: a chain of nodes completes within the clock step that started it.

The runner polls timers and subscriptions directly; after a step's first round it polls only the
subscriptions a publication of a runner node (or a message still queued) may have reached. These
tests pin what that must preserve: every hop of a chain runs at the step's sim time, several
messages published in one callback all arrive in that step, and a publisher whose ``publish``
cannot be watched still has its messages delivered in the step.
"""

from __future__ import annotations

import pytest
from rclpy.node import Node
from std_msgs.msg import Int32

from tests.ros.helpers import fast_runner, ros_context, run_sim_until

pytestmark = pytest.mark.timeout(60)


class Source(Node):
    """Publishes ``burst`` numbers on /a every 0.1 s (sim time)."""

    def __init__(self, burst: int = 1, **kw):
        super().__init__("source", **kw)
        self.pub = self.create_publisher(Int32, "/a", 10)
        self.k = 0
        self.burst = burst
        self.create_timer(0.1, self._tick)
        self.sent: list[tuple[int, int]] = []  # (value, sim time [ns])

    def _tick(self):
        for _ in range(self.burst):
            self.k += 1
            self.pub.publish(Int32(data=self.k))
            self.sent.append((self.k, self.get_clock().now().nanoseconds))


class Relay(Node):
    """Republishes /a on /b."""

    def __init__(self, **kw):
        super().__init__("relay", **kw)
        self.pub = self.create_publisher(Int32, "/b", 10)
        self.create_subscription(Int32, "/a", lambda m: self.pub.publish(m), 10)


class Sink(Node):
    """Records what arrives on /b with its sim time."""

    def __init__(self, **kw):
        super().__init__("sink", **kw)
        self.got: list[tuple[int, int]] = []
        self.create_subscription(Int32, "/b", lambda m: self.got.append((m.data, self.get_clock().now().nanoseconds)), 10)


def _run(burst: int, unwatchable_relay: bool = False):
    with ros_context() as ctx, fast_runner(ctx) as runner:
        # added sink first: each hop is then found only in a later round of the step
        sink = runner.add(Sink(**runner.node_kwargs()))
        relay = runner.add(Relay(**runner.node_kwargs()))
        source = runner.add(Source(burst=burst, **runner.node_kwargs()))
        if unwatchable_relay:  # as a Publisher class with __slots__ would be: never wrapped
            runner._unwatchable.add(id(relay.pub))
            runner._always_polled.add(relay.pub.topic_name)
        assert run_sim_until(runner, lambda: len(source.sent) >= 10 * burst, sim_s=5.0)
        runner.step()  # nothing new is due before the next tick: what was sent has arrived
        return source.sent, sink.got


def test_every_hop_runs_in_the_step_that_started_the_chain():
    sent, got = _run(burst=1)
    assert len(sent) >= 10
    assert got[:len(sent)] == sent  # same values, same sim time: source -> relay -> sink in one step


def test_several_messages_of_one_callback_all_arrive_in_that_step():
    sent, got = _run(burst=3)
    assert got[:len(sent)] == sent


def test_a_publisher_that_cannot_be_watched_is_still_delivered_in_the_step():
    sent, got = _run(burst=2, unwatchable_relay=True)
    assert got[:len(sent)] == sent
