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

from tests.ros.helpers import TOLERANT_STALE_ARGS, cli, local_dds_env, process, ros_context, spinning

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


def _started(dancer, seen, timeout_s=20):
    """True once the dance's commands arrive; else the dancer is stopped and its output returned."""
    if _wait(lambda: any(c[1][0] != 0 for c in seen) or dancer.poll() is not None, timeout_s) and \
            any(c[1][0] != 0 for c in seen):
        return True
    os.killpg(dancer.pid, signal.SIGINT)
    dancer.wait(timeout=20)
    return dancer.stdout.read()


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
        with process(cli("dance", dance, "--switch-modes", *TOLERANT_STALE_ARGS), env) as dancer:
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
        travel = abs(states[-1][1][0] - states[0][1][0])
        assert travel > 0.2, f"the dance never moved the arm (waist moved {travel:.3f} rad)\n{out}"
        # after the last zero nothing more was sent (no position goals of 0 rad)
        assert not any(c for _, c in seen if any(c) and _ > t_exit - 0.0)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGTSTP],
                         ids=lambda s: signal.Signals(s).name)
def test_every_stop_signal_is_followed_by_zero_within_100_ms_and_the_arm_at_rest(sig, tmp_path):
    """Real processes in real time: the simulator and the commander, stopped mid-dance (pitfall 11)."""
    dance = _write(tmp_path, LONG)
    env = local_dds_env()
    seen, states, velocities = [], [], []
    with process(cli("sim", "--profile", "ideal"), env) as sim, ros_context() as ctx, \
            spinning(ctx, "observer") as node:
        _observe(node, seen, states)
        node.create_subscription(JointState, "/px100/joint_states",
                                 lambda m: velocities.append(np.array(m.velocity[:4])), 10)
        assert _wait(lambda: states, 20), "simulator did not come up"
        with process(cli("dance", dance, *TOLERANT_STALE_ARGS), env) as dancer:
            started = _started(dancer, seen)
            assert started is True, f"the dance did not start:\n{started}"
            time.sleep(0.5)
            t_sig = time.monotonic()
            os.killpg(dancer.pid, sig)
            dancer.wait(timeout=20)
            out = dancer.stdout.read()
        time.sleep(0.5)
        zeros = [t for t, c in seen if t >= t_sig and not any(c)]
        assert zeros, f"no zero command after {signal.Signals(sig).name}; last commands {seen[-3:]}\n{out}"
        assert zeros[0] - t_sig < 0.1
        assert not any(any(c) for t, c in seen if t > zeros[0]), "a nonzero command after the zeros"
        assert _held_after(states, time.monotonic() - 0.4, 0.4) <= 1e-9, "the arm is still moving"
        assert np.all(velocities[-1] == 0.0), f"the arm reports a velocity: {velocities[-1]}"
        assert dancer.returncode == 0
    assert sim.returncode is not None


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
    # stopped by whichever rule sees the fast clock first: the clock outrunning real time, or a
    # joint state stamped ahead of the commander's /clock (the two clocks disagree)
    assert any(w in out for w in ("clock advanced", "refused", "ahead of this node's clock")), out


# ----------------------------------------------------------------------------- lock-stepped (sim time)
from tests.ros.helpers import Probe, fast_runner, run_sim_until  # noqa: E402
from xsarm_twist.core.dance.session import Fault  # noqa: E402
from xsarm_twist.core.model import SLEEP_POSITIONS  # noqa: E402
from xsarm_twist.ros.arm_node import ArmSimNode  # noqa: E402
from xsarm_twist.ros.dance_node import DanceCommanderNode  # noqa: E402

ARM = ["waist", "shoulder", "elbow", "wrist_angle"]


class Feeder:
    """An exact arm without a ramp that publishes its joint states every 10 ms, with a
    test-controlled stamp offset, or nothing while ``on`` is False."""

    def __init__(self, probe, q=SLEEP_POSITIONS):
        self.q = np.array(q, dtype=float)
        self.qdot = np.zeros(len(self.q))
        self.on = True
        self.stamp_offset_ns = 0
        self.probe = probe
        self.pub = probe.create_publisher(JointState, "/px100/joint_states", 10)
        probe.create_subscription(JointGroupCommand, "/px100/commands/joint_group", self.command, 10)
        probe.create_timer(0.01, self.feed)

    def command(self, msg):
        self.qdot = np.array(msg.cmd, dtype=float)

    def feed(self):
        self.q = self.q + self.qdot * 0.01
        if self.on:
            m = JointState(name=ARM, position=self.q.tolist())
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(
                self.probe.get_clock().now().nanoseconds + self.stamp_offset_ns, 10**9)
            self.pub.publish(m)


def _commands(probe):
    return probe.received["/px100/commands/joint_group"]


@pytest.mark.timeout(60)
def test_at_1_hz_the_zeros_follow_the_stale_timeout_plus_one_check_period(tmp_path):
    path = _write(tmp_path, "name: slow\njoints: [waist, shoulder, elbow, wrist_angle]\nrate_hz: 1\nsegments:\n"
                            "  - {name: turn, duration: 6.0, velocity: [0.2, 0, 0, 0]}\n")
    with ros_context() as ctx, fast_runner(ctx) as runner:
        probe = runner.add(Probe(**runner.node_kwargs()))
        stamps = []
        probe.create_subscription(JointGroupCommand, "/px100/commands/joint_group",
                                  lambda m: stamps.append((probe.get_clock().now().nanoseconds, list(m.cmd))), 10)
        probe.received["/px100/commands/joint_group"] = []
        feeder = Feeder(probe)
        cmd = runner.add(DanceCommanderNode(**runner.node_kwargs(dance_file=path)))
        assert run_sim_until(runner, lambda: cmd.state == "running", 5.0)
        run_sim_until(runner, lambda: False, 1.3)
        assert stamps and stamps[-1][1][0] == pytest.approx(0.2)
        # keep-alive: an unchanged command is repeated every 0.2 s, not only at the 1 Hz ticks
        gaps = np.diff([t for t, c in stamps if c[0] != 0]) * 1e-9
        assert gaps.max() <= 0.2 + 0.011
        feeder.on = False
        t_stop = probe.get_clock().now().nanoseconds
        run_sim_until(runner, lambda: any(not any(c) for t, c in stamps if t > t_stop), 1.0)
        t_zero = next(t for t, c in stamps if t > t_stop and not any(c))
        assert (t_zero - t_stop) * 1e-9 <= 0.2 + 0.02 + 0.011  # timeout + one check period (+ one feed period)
        n_after = len([c for t, c in stamps if t > t_zero and any(c)])
        feeder.on = True  # the joint states come back: the dance is not resumed on them
        run_sim_until(runner, lambda: cmd.finished, 10.0)
        assert cmd.outcome == "aborted" and cmd.exit_code == 1 and cmd.faults == [Fault.GAP]
        assert any("not resumed" in p for p in cmd.problems)
        assert len([c for t, c in stamps if t > t_zero and any(c)]) == n_after == 0


@pytest.mark.timeout(60)
def test_a_joint_state_from_the_future_stops_the_dance_and_is_reported(tmp_path):
    path = _write(tmp_path, SHORT)
    with ros_context() as ctx, fast_runner(ctx) as runner:
        probe = runner.add(Probe(**runner.node_kwargs()))
        probe.watch(JointGroupCommand, "/px100/commands/joint_group")
        feeder = Feeder(probe)
        cmd = runner.add(DanceCommanderNode(**runner.node_kwargs(dance_file=path)))
        assert run_sim_until(runner, lambda: cmd.state == "running", 5.0)
        n = len(_commands(probe))
        feeder.stamp_offset_ns = 3600 * 10**9
        run_sim_until(runner, lambda: cmd.finished, 10.0)
        assert cmd.outcome == "aborted" and cmd.exit_code == 1 and cmd.faults == [Fault.AHEAD]
        assert any("ahead of this node's clock" in p for p in cmd.problems)
        after = [list(m.cmd) for m in _commands(probe)[n:]]
        assert after and not any(any(c) for c in after[after.index([0.0] * 4):])


@pytest.mark.timeout(60)
def test_an_arm_that_restarts_mid_dance_stops_the_dance(tmp_path):
    path = _write(tmp_path, LONG)
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile="ideal")))
        probe = runner.add(Probe(**runner.node_kwargs()))
        probe.watch(JointGroupCommand, "/px100/commands/joint_group")
        cmd = runner.add(DanceCommanderNode(**runner.node_kwargs(dance_file=path)))
        assert run_sim_until(runner, lambda: cmd.state == "running", 5.0)
        run_sim_until(runner, lambda: False, 1.0)
        # the "restart": the arm is back at its start pose at once
        from xsarm_twist.core.servo.bank import ServoBank
        arm.bank = ServoBank([arm.bank._joints[n].spec for n in arm.bank.joint_names], arm.bank.profile,
                             [SLEEP_POSITIONS[i] if i < 4 else 0.0 for i in range(len(arm.bank.joint_names))])
        arm.bank.set_operating_mode(ARM, "velocity", "time", 0, 0)
        run_sim_until(runner, lambda: cmd.finished, 10.0)
        assert cmd.outcome == "aborted" and cmd.exit_code == 1
        assert any("restarted" in p for p in cmd.problems)
        assert not any(_commands(probe)[-1].cmd)


@pytest.mark.timeout(60)
def test_an_arm_in_position_mode_is_refused_without_switch_modes(tmp_path):
    path = _write(tmp_path, SHORT)
    with ros_context() as ctx, fast_runner(ctx) as runner:
        runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(
            profile="ideal", mode_configs="config/modes_position.yaml")))
        probe = runner.add(Probe(**runner.node_kwargs()))
        probe.watch(JointGroupCommand, "/px100/commands/joint_group")
        cmd = runner.add(DanceCommanderNode(**runner.node_kwargs(dance_file=path)))
        assert run_sim_until(runner, lambda: cmd.finished, 5.0)
        assert cmd.outcome == "refused" and "position mode" in cmd.refusal
        assert _commands(probe) == []  # not even a zero: it would be a position goal of 0 rad


# ----------------------------------------------------------------------------- in-process ways out
def _in_process_way_out(tmp_path, sabotage):
    """Run the commander through run_node in this process against a simulator process; after
    0.5 s of dance ``sabotage(node)`` breaks it. Returns (exit code, commands seen, states)."""
    import rclpy

    from xsarm_twist.ros.dance_node import DanceCommanderNode as Commander
    from xsarm_twist.ros.dance_node import run_commander

    dance = _write(tmp_path, LONG)
    env = local_dds_env()
    seen, states = [], []
    with process(cli("sim", "--profile", "ideal"), env), ros_context() as ctx, \
            spinning(ctx, "observer") as node:
        _observe(node, seen, states)
        assert _wait(lambda: states, 20), "simulator did not come up"
        holder = {}

        def make():
            from rclpy.parameter import Parameter

            # the stale rule is not the subject here (TOLERANT_STALE_ARGS)
            n = Commander(parameter_overrides=[Parameter("dance_file", value=dance), Parameter("stale_timeout_s", value=0.5)])
            holder["node"] = n
            original = n.session.tick

            def tick(now):
                if any(c[0] != 0 for _, c in seen):  # the observer (and the arm) see the dance
                    holder.setdefault("t", time.monotonic())
                if "t" in holder and time.monotonic() - holder["t"] > 0.5 and "broken" not in holder:
                    holder["broken"] = time.monotonic()
                    sabotage(n)
                return original(now)

            n.session.tick = tick
            return n

        code = run_commander(make, args=[])
        assert not rclpy.ok()  # run_node shut its context down
        time.sleep(1.0)
        moved = _held_after(states, time.monotonic() - 0.5, 0.5)
        return code, holder, seen, moved


@pytest.mark.timeout(60)
def test_an_uncaught_exception_stops_the_arm(tmp_path):
    def boom(node):
        raise RuntimeError("injected bug")

    code, holder, seen, moved = _in_process_way_out(tmp_path, boom)
    assert code == 1
    t_bug = holder["broken"]
    zeros = [t for t, c in seen if t >= t_bug and not any(c)]
    assert any(c[0] != 0 for t, c in seen if t < t_bug), "the dance did not start"
    assert zeros and zeros[0] - t_bug < 0.1
    assert moved <= 1e-9, f"the arm is still moving: {[(round(t - t_bug, 3), c) for t, c in seen][-8:]}"


@pytest.mark.timeout(60)
def test_the_context_shut_down_mid_dance_still_stops_the_arm(tmp_path):
    import rclpy

    def shut(node):
        rclpy.shutdown()

    code, holder, seen, moved = _in_process_way_out(tmp_path, shut)
    t_shut = holder["broken"]
    assert any(c[0] != 0 for t, c in seen if t < t_shut), f"the dance did not start: {[(round(t - t_shut, 3), c) for t, c in seen]}"
    zeros = [t for t, c in seen if t >= t_shut and not any(c)]
    assert zeros, "no zero command after the context was shut down"
    # a fresh context must discover the arm first: bounded, but slower than 100 ms
    assert zeros[0] - t_shut < 3.0
    assert moved <= 1e-9, f"the arm is still moving: {[(round(t - t_shut, 3), c) for t, c in seen][-8:]}"
