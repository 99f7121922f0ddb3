"""The live monitor node and the offline replay give the same outputs for the same messages.

One real demo recording; its joint states and TF messages are deserialised from the MCAP and given
to a :class:`TwistMonitorNode`'s own callbacks in log order (classroom ticks at the same log-clock
times as the replay's timer, the node's clock reading the log time), with every publisher
replaced by a list. The offline replay (:mod:`xsarm_twist.analysis.evaluate`) runs over the same
recording. Every published field must equal the offline comparison's, bit for bit: both paths go
through one :class:`~xsarm_twist.core.monitor.TwistMonitor`, so nothing is allowed to differ.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from tests.ros.helpers import ros_context
from xsarm_twist.analysis.evaluate import (
    JOINT_STATE,
    TF,
    TF_STATIC,
    events_from_recording,
    run_monitor,
    timeline,
)
from xsarm_twist.analysis.recording import read_recording
from xsarm_twist.core.model import px100_model
from xsarm_twist.core.monitor import TwistMonitor
from xsarm_twist.ros.conversions import stamp_to_ns
from xsarm_twist.ros.monitor_node import TwistMonitorNode

TOPICS = {"/px100/joint_states": (JOINT_STATE, JointState), "/tf": (TF, TFMessage), "/tf_static": (TF_STATIC, TFMessage)}


class Sink:
    """Stands in for a publisher: keeps what is published."""

    def __init__(self):
        self.messages = []

    def publish(self, msg) -> None:
        self.messages.append(msg)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("live_offline")
    proc = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "demo", "--fast", "--no-report", "--json",
                           "--out", str(out)], capture_output=True, text=True, timeout=110)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out / "run.mcap"


def logged_messages(path):
    """(log_ns, kind, message) of the monitor's inputs, in the replay's order (see events_from_recording)."""
    rows = []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=list(TOPICS)):
            kind, cls = TOPICS[channel.topic]
            order = {JOINT_STATE: 0, TF_STATIC: 1, TF: 2}[kind]
            key = -1 if kind == TF_STATIC else message.log_time
            rows.append((key, order, message.log_time, kind, deserialize_message(message.data, cls)))
    rows.sort(key=lambda r: (r[0], r[1]))
    return [(log, kind, msg) for _, _, log, kind, msg in rows]


def run_node(path, estimator: str, events) -> dict[str, list]:
    """Feed the node's callbacks in log order; return what each of its publishers published."""
    messages = logged_messages(path)
    assert [(log, kind) for log, kind, _ in messages] == [(e.log_ns, e.kind) for e in events]
    by_log = iter(messages)
    with ros_context() as ctx:
        node = TwistMonitorNode(context=ctx, parameter_overrides=[Parameter("estimator", value=estimator)])
        try:
            clock = [0]
            node._now_ns = lambda: clock[0]  # the receiver's clock is the log clock, as offline
            names = ["pub_end_eff_vel", "pub_vel_err", "pub_measured", "pub_jacobian", "pub_error", "pub_pdot",
                     "pub_manip"]
            sinks = {n: Sink() for n in names}
            for n, sink in sinks.items():
                setattr(node, n, sink)
            node.pub_contrib = {j: Sink() for j in node.joint_names}
            period = int(round(node.classroom_period * 1e9)) if node.classroom else None
            for now_ns, ev in timeline(events, period):
                clock[0] = now_ns
                if ev is None:
                    node.classroom_tick(now_ns)
                    continue
                log, kind, msg = next(by_log)
                {JOINT_STATE: node._on_joint_state, TF: node._on_tf, TF_STATIC: node._on_tf_static}[kind](msg)
            out = {n: s.messages for n, s in sinks.items()}
            out.update({f"contrib_{j}": s.messages for j, s in node.pub_contrib.items()})
            out["count"] = node.comparisons
            out["timer"] = node.classroom
            return out
        finally:
            node.destroy_node()


def twist(msg) -> np.ndarray:
    return np.array([msg.angular.x, msg.angular.y, msg.angular.z, msg.linear.x, msg.linear.y, msg.linear.z])


@pytest.mark.parametrize("estimator", ["log_midpoint", "classroom", "classroom_timer"])
def test_live_node_equals_offline_replay(recording, estimator):
    model = px100_model()
    events = events_from_recording(read_recording(recording), model)
    offline = run_monitor(TwistMonitor(model, estimator), events)
    live = run_node(recording, estimator, events)
    assert len(offline) > 50  # the demo's 11 s give ~200 (10 Hz classroom: ~110)
    assert live["count"] == len(offline)
    assert live["timer"] is (estimator == "classroom_timer")  # the 10 Hz timer exactly for classroom_timer
    for name in live:
        if name not in ("count", "timer"):
            assert len(live[name]) == len(offline), name
    for k, c in enumerate(offline):
        assert np.array_equal(twist(live["pub_end_eff_vel"][k]), c.V_measured_world)
        assert np.array_equal(twist(live["pub_vel_err"][k]), c.error_world)
        for name, value in (("pub_measured", c.V_measured_world), ("pub_jacobian", c.V_jacobian_world),
                            ("pub_error", c.error_world)):
            msg = live[name][k]
            assert stamp_to_ns(msg.header.stamp) == c.stamp_ns and msg.header.frame_id == "world", name
            assert np.array_equal(twist(msg.twist), value), name
        p = live["pub_pdot"][k]
        assert stamp_to_ns(p.header.stamp) == c.stamp_ns
        assert np.array_equal([p.vector.x, p.vector.y, p.vector.z], c.p_dot_world)
        assert list(live["pub_manip"][k].data) == [*c.measures(), c.straight_arm_distance]
        for j, row in zip(model.joint_names, c.contributions_world):
            msg = live[f"contrib_{j}"][k]
            assert stamp_to_ns(msg.header.stamp) == c.stamp_ns
            assert np.array_equal(twist(msg.twist), row), j
