"""The twist monitor node says when no joint states arrive (issue 12), on the lock-stepped sim clock."""

from __future__ import annotations

import pytest
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from tests.ros.helpers import fast_runner, ros_context, run_sim_until
from xsarm_twist.ros.conversions import ns_to_stamp
from xsarm_twist.ros.monitor_node import TwistMonitorNode

pytestmark = pytest.mark.timeout(120)


class Warnings:
    """Stands in for the node's logger: keeps the warnings, passes the rest on."""

    def __init__(self, logger):
        self.logger = logger
        self.lines: list[str] = []

    def warning(self, message: str) -> None:
        self.lines.append(message)

    def __getattr__(self, name):
        return getattr(self.logger, name)


def joint_state(stamp_ns: int) -> JointState:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = ["waist", "shoulder", "elbow", "wrist_angle"]
    msg.position = [0.0, -1.88, 1.5, 0.8]
    return msg


def silence_lines(log: Warnings) -> list[str]:
    return [w for w in log.lines if w.startswith("no joint states")]


def test_the_monitor_warns_while_no_joint_states_arrive_throttled_and_stops_when_they_come():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        node = runner.add(TwistMonitorNode(**runner.node_kwargs(joint_state_warn_s=1.0)))
        log = Warnings(node.get_logger())
        node.get_logger = lambda: log
        t0 = runner.now_ns
        # start-up: nothing at all for 2.5 s -> one warning per second (the first check, 0.25 s in,
        # starts the count on the sim clock), none before the first second
        run_sim_until(runner, lambda: runner.now_ns - t0 >= 500_000_000, 1.0)
        assert silence_lines(log) == []
        run_sim_until(runner, lambda: runner.now_ns - t0 >= 2_500_000_000, 3.0)
        lines = silence_lines(log)
        assert len(lines) == 2, lines
        assert all("/px100/joint_states" in w and "since start-up" in w and "no TF either" in w for w in lines)
        assert "for 1 s" in lines[0] and "for 2 s" in lines[1]
        # TF arrives, joint states do not: said on the TF message once the period has passed
        node._on_tf(TFMessage())
        assert len(silence_lines(log)) == 2  # 0.5 s after the last warning: throttled
        run_sim_until(runner, lambda: runner.now_ns - t0 >= 3_300_000_000, 1.0)
        assert len(silence_lines(log)) == 3 and "TF arrives" in silence_lines(log)[-1]
        # a joint state ends the silence: quiet for the next second, then "since the last one"
        node._on_joint_state(joint_state(runner.now_ns))
        t_js = runner.now_ns
        run_sim_until(runner, lambda: runner.now_ns - t_js >= 900_000_000, 1.0)
        assert len(silence_lines(log)) == 3
        run_sim_until(runner, lambda: len(silence_lines(log)) == 4, 2.0)
        assert "since the last one" in silence_lines(log)[-1]


def test_a_zero_period_turns_the_warning_off_and_a_negative_one_is_refused():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        node = runner.add(TwistMonitorNode(**runner.node_kwargs(joint_state_warn_s=0.0)))
        log = Warnings(node.get_logger())
        node.get_logger = lambda: log
        run_sim_until(runner, lambda: False, 3.0)
        node._on_tf(TFMessage())
        assert silence_lines(log) == []
        with pytest.raises(ValueError, match="warn_after_s"):
            TwistMonitorNode(**runner.node_kwargs(joint_state_warn_s=-1.0))
