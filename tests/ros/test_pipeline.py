"""The course pipeline over real DDS: error targets, pitfalls 4/6/7/8/10/11, robustness, safety."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from geometry_msgs.msg import Twist, TwistStamped
from interbotix_xs_msgs.msg import JointGroupCommand
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from tests.ros.helpers import (
    Probe,
    cli,
    fast_runner,
    ros_context,
    run_sim_until,
)
from xsarm_twist.analysis.evaluate import events_from_recording, replay, replay_classroom
from xsarm_twist.analysis.recording import read_recording
from xsarm_twist.core.kinematics import fk_space, twist_space
from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
from xsarm_twist.ros.arm_node import ArmSimNode
from xsarm_twist.ros.conversions import ns_to_stamp, transform_stamped, twist_from_msg
from xsarm_twist.ros.dance_node import DanceCommanderNode
from xsarm_twist.ros.monitor_node import TwistMonitorNode

pytestmark = pytest.mark.timeout(120)
ARM = ["waist", "shoulder", "elbow", "wrist_angle"]


def run_demo(tmp_path, *extra) -> dict:
    import subprocess

    out = tmp_path / "demo"
    proc = subprocess.run(cli("demo", "--fast", "--json", "--no-report", "--out", str(out), *extra),
                          capture_output=True, text=True, timeout=100)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def hardware_demo(tmp_path_factory):
    return run_demo(tmp_path_factory.mktemp("hw"))


def test_handout_dance_on_the_hardware_profile_meets_the_targets(hardware_demo):
    s = hardware_demo
    o, b = s["overall"], s["baseline_classroom"]
    assert s["profile"] == "hardware" and s["estimator"] == "log_midpoint"
    assert o["samples"] > 150  # 10 s of TF at the 20 Hz robot_state_publisher cap
    assert o["relative_error_angular"] <= 0.02 and o["relative_error_linear"] <= 0.02
    assert b["rms_error_angular"] >= 10 * o["rms_error_angular"]
    assert b["rms_error_linear"] >= 10 * o["rms_error_linear"]
    dance_phases = [p["name"] for p in s["phases"] if p["name"] not in ("before", "after")]
    assert dance_phases == ["stretch", "freeze", "dance", "freeze_end"]
    assert s["run"]["commander_state"] == "done"
    for p in s["phases"]:
        for key in ("name", "t_start", "t_end", "samples", "rms_error_angular", "rms_error_linear",
                    "rms_twist_angular", "rms_twist_linear"):
            assert key in p


def test_ideal_profile_at_100_hz_is_at_the_numerical_limit(tmp_path):
    s = run_demo(tmp_path, "--profile", "ideal")
    o = s["overall"]
    assert o["samples"] > 900  # TF at the full 100 Hz
    assert o["relative_error_angular"] <= 5e-4 and o["relative_error_linear"] <= 5e-4


def test_recording_reads_back_with_an_independent_reader(hardware_demo):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = hardware_demo["run"]["mcap"]
    counts = {}
    first_js = None
    with AnyReader([__import__("pathlib").Path(path)], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        for conn, _, raw in r.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/px100/joint_states" and first_js is None:
                first_js = r.deserialize(raw, conn.msgtype)
    assert counts == hardware_demo["run"]["counts"]
    assert list(first_js.name)[:4] == ARM
    np.testing.assert_allclose(first_js.position[:4], SLEEP_POSITIONS, atol=2e-3)  # 4096-tick quantisation


# ---------------------------------------------------------------------------------- pitfalls
#: The pose source of these tests: a motion-capture body on the gripper, published as world -> it.
#: It is a frame of its own: an edge from world into the arm's URDF tree (world -> ee_gripper_link)
#: is another publisher's, which the monitor refuses (issue 19).
POSE_FRAME = "mocap/px100_ee"


def _monitor_world(runner, **params):
    params.setdefault("ee_frame", POSE_FRAME)
    monitor = runner.add(TwistMonitorNode(**runner.node_kwargs(**params)))
    probe = runner.add(Probe("feeder", **runner.node_kwargs()))
    probe.watch(TwistStamped, "/px100/twist/error")
    probe.watch(TwistStamped, "/px100/twist/measured")
    probe.watch(Twist, "/vel_err")
    js = probe.create_publisher(JointState, "/px100/joint_states", 10)
    tf = probe.create_publisher(TFMessage, "/tf", 100)
    assert runner.wait_for_matching()
    return monitor, probe, js, tf


def _analytic(t):
    """A smooth joint motion with a non-zero first sample velocity (a spike would show at once)."""
    q0 = np.array([0.2, -0.4, 0.5, 0.3])
    a = np.array([0.5, 0.3, 0.4, 0.6])
    w = 2 * np.pi * np.array([0.5, 0.7, 0.9, 0.6])
    return q0 + a * np.sin(w * t), a * w * np.cos(w * t)


def _publish_state(js, tf, model, t_ns, q, qdot, names=ARM, order=None):
    msg = JointState()
    msg.header.stamp = ns_to_stamp(t_ns)
    idx = order if order is not None else range(len(names))
    msg.name = [names[i] for i in idx]
    msg.position = [float(q[i]) for i in idx]
    msg.velocity = [] if qdot is None else [float(qdot[i]) for i in idx]
    js.publish(msg)
    T = fk_space(model, q[:4])
    tf.publish(TFMessage(transforms=[transform_stamped("world", POSE_FRAME, t_ns, T)]))


def test_pitfalls_4_7_10_reordered_names_no_velocity_no_first_spike():
    """Joint states mapped by name (pitfall 4) with an empty velocity field (10); no first spike (7)."""
    model = px100_model()
    with ros_context() as ctx, fast_runner(ctx) as runner:
        monitor, probe, js, tf = _monitor_world(runner)
        t0 = runner.now_ns
        order = [2, 0, 3, 1]  # not the model order; extra finger joints follow
        names = ARM + ["gripper", "left_finger", "right_finger"]
        for k in range(40):
            t_ns = t0 + k * 10_000_000
            q, _ = _analytic(k * 0.01)
            qq = np.concatenate([q, [0.0, 0.02, -0.02]])
            _publish_state(js, tf, model, t_ns, qq, None, names=names, order=order + [4, 5, 6])
            runner.drain()
        errors = [twist_from_msg(m.twist) for m in probe.received["/px100/twist/error"]]
        assert len(errors) == 39  # the first pose gives nothing, every later one a comparison
        # log at the midpoint vs the secant: second order in dt (twist-estimation.md); 1e-3 is ~10× the bound
        assert max(np.linalg.norm(e) for e in errors) < 1e-3
        assert monitor.comparator.qdot_source == "positions"


def test_pitfall_4_missing_joint_is_reported_not_fatal_and_the_next_good_data_works():
    model = px100_model()
    with ros_context() as ctx, fast_runner(ctx) as runner:
        monitor, probe, js, tf = _monitor_world(runner)
        t0 = runner.now_ns
        bad = JointState()
        bad.header.stamp = ns_to_stamp(t0)
        bad.name, bad.position = ["waist", "elbow", "wrist_angle"], [0.0, 0.0, 0.0]  # no shoulder
        js.publish(bad)
        runner.drain()
        assert "joint_state" in monitor._throttle.counts
        for k in range(1, 6):
            q, qd = _analytic(k * 0.01)
            _publish_state(js, tf, model, t0 + k * 10_000_000, q, qd)
            runner.drain()
        assert len(probe.received["/px100/twist/error"]) == 4


def test_malformed_joint_states_and_tf_leave_the_monitor_alive_and_correct():
    model = px100_model()
    with ros_context() as ctx, fast_runner(ctx) as runner:
        monitor, probe, js, tf = _monitor_world(runner)
        t0 = runner.now_ns
        dt = 10_000_000

        def good(k):
            q, qd = _analytic(k * 0.01)
            _publish_state(js, tf, model, t0 + k * dt, q, qd)
            runner.drain()

        for k in range(5):
            good(k)
        n_before = len(probe.received["/px100/twist/error"])
        garbage = []
        m = JointState(name=ARM, position=[0.0, math.nan, 0.0, 0.0])
        m.header.stamp = ns_to_stamp(t0 + 5 * dt)
        garbage.append(m)  # NaN
        m = JointState(name=ARM, position=[0.0, 0.0])
        m.header.stamp = ns_to_stamp(t0 + 5 * dt)
        garbage.append(m)  # wrong length
        m = JointState(name=ARM, position=[0.0] * 4, velocity=[1.0])
        m.header.stamp = ns_to_stamp(t0 + 5 * dt)
        garbage.append(m)  # wrong velocity length
        m = JointState(name=["waist", "waist", "elbow", "wrist_angle"], position=[0.0] * 4)
        m.header.stamp = ns_to_stamp(t0 + 5 * dt)
        garbage.append(m)  # duplicate names
        q, _ = _analytic(0.0)
        m = JointState(name=ARM, position=q.tolist())
        m.header.stamp = ns_to_stamp(t0 + 2 * dt)
        garbage.append(m)  # backwards stamp
        for g in garbage:
            js.publish(g)
            runner.drain()
        T_bad = np.eye(4)
        T_bad[0, 3] = math.nan
        bad_tf = [
            TFMessage(transforms=[transform_stamped("world", POSE_FRAME, t0 + 4 * dt,
                                                    fk_space(model, _analytic(0.04)[0]))]),  # duplicate stamp
            TFMessage(transforms=[transform_stamped("world", POSE_FRAME, t0 + dt, np.eye(4))]),  # backwards
        ]
        nan_tf = transform_stamped("world", POSE_FRAME, t0 + 9 * dt, np.eye(4))
        nan_tf.transform.translation.x = math.nan
        bad_tf.append(TFMessage(transforms=[nan_tf]))
        zero_q = transform_stamped("world", POSE_FRAME, t0 + 9 * dt, np.eye(4))
        zero_q.transform.rotation.w = 0.0
        bad_tf.append(TFMessage(transforms=[zero_q]))
        for b in bad_tf:
            tf.publish(b)
            runner.drain()
        assert len(probe.received["/px100/twist/error"]) == n_before  # nothing bad was turned into output
        for k in range(5, 12):
            good(k)
        errs = [twist_from_msg(x.twist) for x in probe.received["/px100/twist/error"][n_before:]]
        assert len(errs) == 7
        assert max(np.linalg.norm(e) for e in errs) < 1e-3
        # the truth it publishes is the analytic twist at the midpoint (dt² accuracy)
        meas = twist_from_msg(probe.received["/px100/twist/measured"][-1].twist)
        q, qd = _analytic(0.105)
        np.testing.assert_allclose(meas, twist_space(model, q, qd), atol=2e-3)


def test_pitfall_6_and_8_classroom_method_scales_and_lags_on_the_interbotix_simulator(tmp_path):
    """Fixed 0.1 s with ~15 Hz TF scales the twist by 0.7…1.3 (6); the command ≠ the motion (8)."""
    s = run_demo(tmp_path, "--profile", "interbotix-sim")
    rec = read_recording(s["run"]["mcap"])
    events = events_from_recording(rec, px100_model())
    ours = replay(events)
    classroom = replay_classroom(events)
    dance = (ours.stamps_ns > rec.origin_ns + int(3.2e9)) & (ours.stamps_ns < rec.origin_ns + int(9.8e9))
    assert np.sqrt(np.mean(np.sum(ours.error[dance] ** 2, 1))) < 1e-3
    # classroom: |V| over the dance is scaled tick by tick by (#TF updates in the 0.1 s window)/(1.5)
    c_mask = (classroom.stamps_ns > rec.origin_ns + int(3.5e9)) & (classroom.stamps_ns < rec.origin_ns + int(9.5e9))
    ratio = np.linalg.norm(classroom.V_measured[c_mask, 3:], axis=1) / np.linalg.norm(
        classroom.V_jacobian[c_mask, 3:], axis=1)
    assert ratio.min() < 0.8 and ratio.max() > 1.2
    assert s["baseline_classroom"]["rms_error_linear"] > 30 * s["overall"]["rms_error_linear"]


def test_pitfall_8_commanded_velocity_is_not_the_motion_on_the_hardware_profile(hardware_demo):
    """With the 300 ms acceleration ramp, J·(command) differs from the measured twist; J·(state) does not."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    model = px100_model()
    rec = read_recording(hardware_demo["run"]["mcap"])
    ours = replay(events_from_recording(rec, model))
    cmds = []
    with open(hardware_demo["run"]["mcap"], "rb") as f:
        for _, _, m, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/px100/commands/joint_group"]):
            cmds.append((m.log_time, np.array(msg.cmd, dtype=float)))
    cmd_t = np.array([c[0] for c in cmds])
    errs = []
    for k in range(len(ours)):
        i = np.searchsorted(cmd_t, ours.stamps_ns[k], side="right") - 1
        if i < 0:
            continue
        J_cmd = twist_space(model, ours.q[k], cmds[i][1])
        errs.append(np.linalg.norm(ours.V_measured[k, 3:] - J_cmd[3:]))
    rms_cmd = float(np.sqrt(np.mean(np.square(errs))))
    rms_ours = float(np.sqrt(np.mean(np.sum(ours.error[:, 3:] ** 2, axis=1))))
    assert rms_cmd > 20 * rms_ours


# ----------------------------------------------------------------------------- commander safety
def _write(tmp_path, text, name="d.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_a_dance_that_would_cross_a_limit_is_refused_before_any_motion(tmp_path):
    path = _write(tmp_path, "name: over\njoints: [waist, shoulder, elbow, wrist_angle]\nsegments:\n"
                            "  - {name: up, duration: 3.0, velocity: [0, 0, 1.0, 0]}\n")
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile="ideal")))
        probe = runner.add(Probe(**runner.node_kwargs()))
        probe.watch(JointGroupCommand, "/px100/commands/joint_group")
        cmd = runner.add(DanceCommanderNode(**runner.node_kwargs(dance_file=path)))
        assert run_sim_until(runner, lambda: cmd.finished, 2.0)
        assert cmd.state == "refused"
        assert "elbow" in cmd.refusal and "upper" in cmd.refusal
        assert all(not any(m.cmd) for m in probe.received["/px100/commands/joint_group"])
        assert np.all(arm.bank.true_velocities() == 0)


def test_stale_joint_states_trigger_zero_commands(tmp_path):
    path = _write(tmp_path, "name: slow\njoints: [waist, shoulder, elbow, wrist_angle]\nsegments:\n"
                            "  - {name: turn, duration: 3.0, velocity: [0.2, 0, 0, 0]}\n")
    with ros_context() as ctx, fast_runner(ctx) as runner:
        probe = runner.add(Probe(**runner.node_kwargs()))
        probe.watch(JointGroupCommand, "/px100/commands/joint_group")
        js = probe.create_publisher(JointState, "/px100/joint_states", 10)
        feeding = {"on": True, "q": np.array(SLEEP_POSITIONS, dtype=float), "qdot": np.zeros(4)}
        # an exact arm without a ramp: it follows the commands (joint states that did not would be
        # frozen, a fault of their own)
        probe.create_subscription(JointGroupCommand, "/px100/commands/joint_group",
                                  lambda m: feeding.__setitem__("qdot", np.array(m.cmd, dtype=float)), 10)

        def feed():
            feeding["q"] = feeding["q"] + feeding["qdot"] * 0.01
            if feeding["on"]:
                m = JointState(name=ARM, position=list(feeding["q"]))
                m.header.stamp = probe.get_clock().now().to_msg()
                js.publish(m)

        probe.create_timer(0.01, feed)
        cmd = runner.add(DanceCommanderNode(**runner.node_kwargs(dance_file=path)))
        assert run_sim_until(runner, lambda: cmd.state == "running", 3.0)  # no arm: the probe times out (2 s)
        run_sim_until(runner, lambda: False, 0.5)
        assert probe.received["/px100/commands/joint_group"][-1].cmd[0] == pytest.approx(0.2)
        feeding["on"] = False
        t_stop = runner.now_ns
        run_sim_until(runner, lambda: False, 0.5)
        # commands go out on change (plus a 0.2 s keep-alive): after the stale zero only zeros
        msgs = probe.received["/px100/commands/joint_group"]
        first_zero = next(i for i, m in enumerate(msgs) if not any(m.cmd) and i > 0)
        assert all(not any(m.cmd) for m in msgs[first_zero:]) and len(msgs) - first_zero >= 2
        assert cmd.filter_flags.get("stale", 0) > 0
        assert runner.now_ns - t_stop >= 4e8


def test_fast_runs_are_deterministic(hardware_demo, tmp_path):
    """The lock-stepped clock: a second run gives the same numbers to the last bit."""
    again = run_demo(tmp_path)
    for key in ("phases", "overall", "baseline_classroom"):
        assert again[key] == hardware_demo[key]
    assert again["run"]["live_comparisons"] == hardware_demo["run"]["live_comparisons"]
    assert again["run"]["counts"] == hardware_demo["run"]["counts"]


def test_pitfall_10_measured_velocities_asked_for_but_absent_is_reported_not_a_crash():
    model = px100_model()
    with ros_context() as ctx, fast_runner(ctx) as runner:
        monitor, probe, js, tf = _monitor_world(runner, qdot_source="measured")
        t0 = runner.now_ns
        for k in range(5):
            q, _ = _analytic(k * 0.01)
            _publish_state(js, tf, model, t0 + k * 10_000_000, q, None)  # empty velocity field
            runner.drain()
        assert probe.received["/px100/twist/error"] == []
        assert any(key.startswith("pose_") for key in monitor._throttle.counts)
        assert "no velocities" in monitor.comparator.last_reason
        for k in range(5, 8):  # the next data with velocities is used at once
            q, qd = _analytic(k * 0.01)
            _publish_state(js, tf, model, t0 + k * 10_000_000, q, qd)
            runner.drain()
        assert len(probe.received["/px100/twist/error"]) >= 2
