"""The commander against faults that need real processes and DDS (the session's rules are tested
without ROS in tests/core/dance/test_session.py): another publisher from another process, a mode
change by another client, a restarted simulator. The oracle is the simulated arm's TRUE positions
(the ``ideal`` profile publishes them exactly) and the commands that reached it; every process is
started in its own group and ended by its id (tests/ros/helpers.process)."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time

import numpy as np
import pytest
from interbotix_xs_msgs.msg import JointGroupCommand
from interbotix_xs_msgs.srv import OperatingModes
from sensor_msgs.msg import JointState

from tests.ros.helpers import TOLERANT_STALE_ARGS, cli, local_dds_env, process, ros_context, spinning

pytestmark = pytest.mark.timeout(120)

LONG = ("name: long\njoints: [waist, shoulder, elbow, wrist_angle]\nsegments:\n"
        "  - {name: turn, duration: 8.0, velocity: [0.3, 0, 0, 0]}\n")
OURS = 0.3  # the commander's waist velocity: its commands are the ones with this value
#: Another client: a node that waits for READERS readers, sends ``cmd`` a few times, then zeros
#: every 0.1 s until killed (arguments: READERS, then the command).
INTRUDER = """
import sys, time
import rclpy
from interbotix_xs_msgs.msg import JointGroupCommand
rclpy.init()
node = rclpy.create_node("intruder_teleop")
pub = node.create_publisher(JointGroupCommand, "/px100/commands/joint_group", 10)
cmd = [float(v) for v in sys.argv[2:]]
deadline = time.monotonic() + 20  # until the readers named on the command line matched
while pub.get_subscription_count() < int(sys.argv[1]) and time.monotonic() < deadline:
    time.sleep(0.01)
for k in range(10**6):
    pub.publish(JointGroupCommand(name="arm", cmd=cmd if k < 3 else [0.0] * len(cmd)))
    time.sleep(0.1)
"""


def _wait(predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.02)
    return predicate()


def _observe(node, seen, states):
    node.create_subscription(JointGroupCommand, "/px100/commands/joint_group",
                             lambda m: seen.append((time.monotonic(), [float(v) for v in m.cmd])), 100)
    node.create_subscription(JointState, "/px100/joint_states",
                             lambda m: states.append((time.monotonic(), np.array(m.position[:4]))), 100)


def _dance_file(tmp_path):
    p = tmp_path / "long.yaml"
    p.write_text(LONG)
    return str(p)


def _ours(seen, after=-1.0):
    return [t for t, c in seen if t > after and c[0] == pytest.approx(OURS)]


def test_another_publisher_on_the_command_topic_stops_the_commander_and_is_named(tmp_path):
    """Refused before the start when discovery shows the other publisher in time; else stopped the
    moment it shows (a participant that missed the commander's first announcements appears at its
    next periodic one, up to 3 s later)."""
    env = local_dds_env()
    seen, states = [], []
    with process(cli("sim", "--profile", "ideal"), env), ros_context() as ctx, spinning(ctx, "observer") as node:
        _observe(node, seen, states)
        assert _wait(lambda: states, 30), "simulator did not come up"
        with process([sys.executable, "-c", INTRUDER, "2", "0", "0", "0", "0"], env):
            assert _wait(lambda: seen, 30), "the intruder did not come up"
            with process(cli("dance", _dance_file(tmp_path), *TOLERANT_STALE_ARGS), env) as dancer:
                dancer.wait(timeout=60)
                out = dancer.stdout.read()
        assert dancer.returncode == 1, out
        # seen in the graph (another publisher), or by a command it did not send, whichever came first
        assert "another publisher" in out or "did not send" in out, out
        # named, unless it was stopped before DDS delivered the node's name (then it says so)
        assert any(w in out for w in ("intruder_teleop", "name is not discovered yet",
                                      "a publisher this node does not know")), out
        if "refused" not in out:  # stopped: within a few ticks, and the arm comes to rest
            t_first = _ours(seen)[0]
            assert len(_ours(seen)) <= 10 and not _ours(seen, after=t_first + 0.5), out
        else:
            assert not _ours(seen), "the commander sent its dance anyway"
        time.sleep(0.5)
        tail = np.array([q for t, q in states if t > time.monotonic() - 0.4])
        assert len(tail) > 5 and np.max(np.abs(tail - tail[0])) <= 1e-9, "the arm is still moving"


def test_an_intruder_mid_dance_stops_the_dance_and_is_named(tmp_path):
    env = local_dds_env()
    seen, states = [], []
    with process(cli("sim", "--profile", "ideal"), env), ros_context() as ctx, spinning(ctx, "observer") as node:
        _observe(node, seen, states)
        assert _wait(lambda: states, 30), "simulator did not come up"
        with process(cli("dance", _dance_file(tmp_path), *TOLERANT_STALE_ARGS), env) as dancer:
            assert _wait(lambda: _ours(seen), 30), "the dance did not start"
            time.sleep(0.5)
            t_intruder = time.monotonic()  # it shows in the graph, and then its commands arrive
            with process([sys.executable, "-c", INTRUDER, "3", "0", "0.2", "0", "0"], env):
                dancer.wait(timeout=60)
                out = dancer.stdout.read()
        assert dancer.returncode == 1, out
        assert "aborted" in out, out
        # named, or its command quoted, or said to be not named yet by DDS when the dance stopped
        assert any(w in out for w in ("intruder_teleop", "did not send", "name is not discovered yet")), out
        zeros = [t for t, c in seen if t > t_intruder and not any(c)]
        assert zeros, "no zero after the intruder came"
        assert not _ours(seen, after=zeros[0]), "the dance went on after its zeros"
        time.sleep(0.5)
        tail = np.array([q for t, q in states if t > time.monotonic() - 0.4])
        assert len(tail) > 5 and np.max(np.abs(tail - tail[0])) <= 1e-9, "the arm is still moving"


def test_a_mode_change_by_another_client_ends_the_dance_without_a_zero_goal(tmp_path):
    """After set_operating_modes(position) from another client, a zero would park every joint at
    0 rad: none is sent, and only the commands in flight before the change was seen arrive."""
    env = local_dds_env()
    seen, states = [], []
    with process(cli("sim", "--profile", "ideal"), env), ros_context() as ctx, spinning(ctx, "observer") as node:
        _observe(node, seen, states)
        client = node.create_client(OperatingModes, "/px100/set_operating_modes")
        assert _wait(lambda: states and client.service_is_ready(), 30), "simulator did not come up"
        with process(cli("dance", _dance_file(tmp_path), *TOLERANT_STALE_ARGS), env) as dancer:
            assert _wait(lambda: _ours(seen), 30), "the dance did not start"
            time.sleep(0.5)
            t_change = time.monotonic()
            future = client.call_async(OperatingModes.Request(cmd_type="group", name="arm", mode="position",
                                                              profile_type="time", profile_velocity=2000,
                                                              profile_acceleration=300))
            assert _wait(future.done, 10), "set_operating_modes did not answer"
            dancer.wait(timeout=60)
            out = dancer.stdout.read()
        assert dancer.returncode == 1, out
        assert "position mode" in out, out
        after = [c for t, c in seen if t > t_change]
        assert not any(not any(c) for c in after), f"a zero (a goal of 0 rad) after the mode change:\n{out}"
        assert len(after) <= 20, f"{len(after)} commands after the mode change"


def test_a_restarted_simulator_never_gets_the_old_dance(tmp_path):
    env = local_dds_env()
    seen, states = [], []
    with ros_context() as ctx, spinning(ctx, "observer") as node, contextlib.ExitStack() as stack:
        _observe(node, seen, states)
        first = stack.enter_context(process(cli("sim", "--profile", "ideal"), env))
        assert _wait(lambda: states, 30), "simulator did not come up"
        dancer = stack.enter_context(process(cli("dance", _dance_file(tmp_path)), env))
        assert _wait(lambda: _ours(seen), 30), "the dance did not start"
        time.sleep(1.0)
        os.killpg(first.pid, signal.SIGINT)  # the simulator goes away mid-dance ...
        first.wait(timeout=20)
        t_down = time.monotonic()
        n_before = len(states)
        stack.enter_context(process(cli("sim", "--profile", "ideal"), env))  # ... and comes back
        assert _wait(lambda: len(states) > n_before + 50, 30), "the second simulator did not come up"
        dancer.wait(timeout=60)
        out = dancer.stdout.read()
        time.sleep(0.5)
        second = np.array([q for t, q in states[n_before:]])
        assert dancer.returncode == 1, out
        assert "aborted" in out, out
        assert np.max(np.abs(second - second[0])) <= 1e-9, f"the restarted arm moved:\n{out}"
        assert not _ours(seen, after=t_down + 0.3), "the old dance reached the new simulator"
