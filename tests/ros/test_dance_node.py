"""The dance commander over real DDS, as separate processes: every way out stops the arm, and a
mode switch back to position mode never moves it (issues 8 and 9)."""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest
from interbotix_xs_msgs.msg import JointGroupCommand
from sensor_msgs.msg import JointState

from tests.ros.helpers import cli, local_dds_env, process, ros_context, spinning

LONG = ("name: long\njoints: [waist, shoulder, elbow, wrist_angle]\nsegments:\n"
        "  - {name: turn, duration: 8.0, velocity: [0.3, 0, 0, 0]}\n")
SHORT = ("name: short\njoints: [waist, shoulder, elbow, wrist_angle]\nsegments:\n"
         "  - {name: turn, duration: 1.0, velocity: [0.3, 0, 0, 0]}\n")
#: Held still: within this of where it stopped [rad] (the issue's 0.01 rad).
HOLD_RAD = 0.01


def _write(tmp_path, text):
    p = tmp_path / "d.yaml"
    p.write_text(text)
    return str(p)


def _wait(predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.02)
    return predicate()


def _observe(node, seen, states):
    node.create_subscription(JointGroupCommand, "/px100/commands/joint_group",
                             lambda m: seen.append((time.monotonic(), list(m.cmd))), 10)
    node.create_subscription(JointState, "/px100/joint_states",
                             lambda m: states.append((time.monotonic(), np.array(m.position[:4]))), 10)


def _held_after(states, t0, span=3.0):
    after = [q for t, q in states if t0 <= t <= t0 + span]
    assert len(after) > 10, "no joint states after the commander exited"
    return float(np.max(np.abs(np.array(after) - after[0])))


@pytest.mark.timeout(90)
@pytest.mark.parametrize("interrupt", [False, True], ids=["normal_end", "sigint_mid_dance"])
def test_switch_modes_leaves_a_position_mode_arm_where_it_stopped(interrupt, tmp_path):
    dance = _write(tmp_path, LONG if interrupt else SHORT)
    env = local_dds_env()
    seen, states = [], []
    with process(cli("sim", "--profile", "hardware", "--mode-config", "config/modes_position.yaml"), env), \
            ros_context() as ctx, spinning(ctx, "observer") as node:
        _observe(node, seen, states)
        assert _wait(lambda: states, 20), "simulator did not come up"
        with process(cli("dance", dance, "--switch-modes"), env) as dancer:
            if interrupt:
                assert _wait(lambda: any(c[1][0] != 0 for c in seen), 20), "the dance did not start"
                time.sleep(1.0)
                os.killpg(dancer.pid, signal.SIGINT)
            dancer.wait(timeout=40)
            t_exit = time.monotonic()
            out = dancer.stdout.read()
        time.sleep(3.3)
        moved = _held_after(states, t_exit)
        assert moved <= HOLD_RAD, f"the arm moved {moved:.4f} rad after the commander exited\n{out}"
        assert dancer.returncode == 0, out
        assert any(c[1][0] != 0 for c in seen), "the dance never moved the arm"
        # after the last zero nothing more was sent (no position goals of 0 rad)
        assert not any(c for _, c in seen if any(c) and _ > t_exit - 0.0)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT],
                         ids=lambda s: signal.Signals(s).name)
def test_every_stop_signal_is_followed_by_zero_within_100_ms_and_the_arm_at_rest(sig, tmp_path):
    dance = _write(tmp_path, LONG)
    env = local_dds_env()
    seen, states = [], []
    with process(cli("sim", "--profile", "ideal"), env), ros_context() as ctx, \
            spinning(ctx, "observer") as node:
        _observe(node, seen, states)
        assert _wait(lambda: states, 20), "simulator did not come up"
        with process(cli("dance", dance), env) as dancer:
            assert _wait(lambda: any(c[1][0] != 0 for c in seen), 20), "the dance did not start"
            time.sleep(0.5)
            t_sig = time.monotonic()
            os.killpg(dancer.pid, sig)
            dancer.wait(timeout=20)
        time.sleep(0.5)
        zeros = [t for t, c in seen if t >= t_sig and not any(c)]
        assert zeros, f"no zero command after {signal.Signals(sig).name}; last commands {seen[-3:]}"
        assert zeros[0] - t_sig < 0.1
        assert not any(any(c) for t, c in seen if t > zeros[0]), "a nonzero command after the zeros"
        assert _held_after(states, time.monotonic() - 0.4, 0.4) <= 1e-9, "the arm is still moving"
        assert dancer.returncode == 0


@pytest.mark.timeout(60)
def test_use_sim_time_without_a_clock_refuses_instead_of_hanging(tmp_path):
    dance = _write(tmp_path, SHORT)
    with process(cli("dance", dance, "--use-sim-time"), local_dds_env()) as dancer:
        dancer.wait(timeout=40)
        out = dancer.stdout.read()
    assert dancer.returncode == 1
    assert "no /clock" in out


@pytest.mark.timeout(90)
def test_a_separate_commander_on_a_fast_clock_is_stopped_not_distorted(tmp_path):
    dance = _write(tmp_path, LONG)
    env = local_dds_env()
    with process(cli("sim", "--fast", "--profile", "ideal", "--duration", "120"), env):
        with process(cli("dance", dance, "--use-sim-time"), env) as dancer:
            dancer.wait(timeout=60)
            out = dancer.stdout.read()
    assert dancer.returncode == 1, out
    assert "clock advanced" in out or "refused" in out, out
