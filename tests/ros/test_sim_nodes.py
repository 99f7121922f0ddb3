"""The embedded PX100 over real DDS: xs_sdk contract, state publisher, TF equal to FK."""

from __future__ import annotations

import math

import numpy as np
import pytest
from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand
from interbotix_xs_msgs.srv import OperatingModes, RobotInfo, TorqueEnable
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from tests.ros.helpers import Probe, call_service, fast_runner, ros_context, run_sim_until
from xsarm_twist.core.kinematics import fk_space
from xsarm_twist.core.model import px100_model
from xsarm_twist.core.tf_graph import TfGraph
from xsarm_twist.resources import data_path, px100_description
from xsarm_twist.ros.arm_node import ArmSimNode
from xsarm_twist.ros.conversions import joint_sample, stamp_to_ns, tf_message_items
from xsarm_twist.ros.node_utils import TF_STATIC_QOS
from xsarm_twist.ros.runner import SIM_START_NS
from xsarm_twist.ros.state_publisher import StatePublisherNode

pytestmark = pytest.mark.timeout(90)
ARM = ["waist", "shoulder", "elbow", "wrist_angle"]
SLEEP = [0.0, -1.88, 1.5, 0.8]


def _start(runner, profile="ideal", tf_rate=0.0):
    arm = runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile=profile)))
    rsp = runner.add(StatePublisherNode(namespace="px100", **runner.node_kwargs(publish_frequency=tf_rate)))
    probe = runner.add(Probe(**runner.node_kwargs()))
    probe.watch(JointState, "/px100/joint_states")
    probe.watch(TFMessage, "/tf")
    return arm, rsp, probe


def test_commanded_velocity_moves_the_joints_as_the_model_predicts():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm, _, probe = _start(runner, "ideal")
        pub = probe.create_publisher(JointGroupCommand, "/px100/commands/joint_group", 10)
        assert run_sim_until(runner, lambda: probe.received["/px100/joint_states"], 1.0)
        v = np.array([0.1, 0.2, -0.1, 0.05])
        pub.publish(JointGroupCommand(name="arm", cmd=v.tolist()))
        runner.step()
        t0 = runner.now_ns
        q_start = arm.bank.true_positions()[:4].copy()
        run_sim_until(runner, lambda: False, 1.0)
        last = probe.received["/px100/joint_states"][-1]
        s = joint_sample(last, ARM)
        dt = (s.stamp_ns - t0) * 1e-9
        # ideal profile: exact integration of a constant goal; float32 commands set the tolerance
        expected = q_start + np.float32(v).astype(float) * dt
        np.testing.assert_allclose(s.q, expected, atol=1e-6 * dt + 1e-12)
        np.testing.assert_allclose(s.qdot, np.float32(v), atol=1e-7)
        assert list(last.name) == ["waist", "shoulder", "elbow", "wrist_angle", "gripper", "left_finger",
                                   "right_finger"]
        # the goal persists: no watchdog stops the arm
        run_sim_until(runner, lambda: False, 1.0)
        assert joint_sample(probe.received["/px100/joint_states"][-1], ARM).qdot[1] == pytest.approx(0.2, abs=1e-6)


def test_tf_chain_equals_fk_of_the_joint_state_with_the_same_stamp():
    model = px100_model()
    with ros_context() as ctx, fast_runner(ctx) as runner:
        _, _, probe = _start(runner, "hardware")
        probe.watch(TFMessage, "/tf_static", TF_STATIC_QOS)
        pub = probe.create_publisher(JointGroupCommand, "/px100/commands/joint_group", 10)
        assert run_sim_until(runner, lambda: probe.received["/px100/joint_states"], 1.0)
        pub.publish(JointGroupCommand(name="arm", cmd=[0.4, 0.5, -0.6, 0.7]))
        run_sim_until(runner, lambda: False, 0.8)
        graph = TfGraph()
        for m in probe.received["/tf_static"]:
            graph.set_transforms(tf_message_items(m), static=True)
        for m in probe.received["/tf"]:
            graph.set_transforms(tf_message_items(m))
        states = {stamp_to_ns(m.header.stamp): m for m in probe.received["/px100/joint_states"]}
        checked = 0
        for m in probe.received["/tf"][-20:]:
            stamp = stamp_to_ns(m.transforms[0].header.stamp)
            assert all(stamp_to_ns(t.header.stamp) == stamp for t in m.transforms)
            q = joint_sample(states[stamp], ARM).q
            T = graph.lookup("world", "px100/ee_gripper_link", stamp)
            np.testing.assert_allclose(T, model.T_world_base @ fk_space(model, q), atol=1e-9)
            checked += 1
        assert checked == 20


def test_late_subscriber_receives_tf_static():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        _start(runner, "ideal")
        run_sim_until(runner, lambda: False, 0.2)
        late = runner.add(Probe("late", **runner.node_kwargs()))
        late.watch(TFMessage, "/tf_static", TF_STATIC_QOS)
        assert run_sim_until(runner, lambda: late.received["/tf_static"], 1.0, wall_s=10)
        children = {t.child_frame_id for m in late.received["/tf_static"] for t in m.transforms}
        assert {"px100/base_link", "px100/ee_arm_link", "px100/ee_gripper_link", "px100/fingers_link"} <= children
        parents = {t.child_frame_id: t.header.frame_id for m in late.received["/tf_static"] for t in m.transforms}
        assert parents["px100/base_link"] == "world"


def test_services_round_trip():
    model = px100_model()
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm, _, probe = _start(runner, "hardware")
        info = call_service(runner, probe.create_client(RobotInfo, "/px100/get_robot_info"),
                            RobotInfo.Request(cmd_type="group", name="arm"))
        assert list(info.joint_names) == ARM
        assert info.num_joints == 4
        assert info.mode == "velocity"  # from config/modes_velocity.yaml
        np.testing.assert_allclose(info.joint_lower_limits, model.lower, atol=1e-6)
        np.testing.assert_allclose(info.joint_upper_limits, model.upper, atol=1e-6)
        np.testing.assert_allclose(info.joint_sleep_positions, SLEEP, atol=1e-6)
        assert list(info.joint_ids) == [1, 2, 3, 4]
        assert list(info.joint_state_indices) == [0, 1, 2, 3]
        grip = call_service(runner, probe.create_client(RobotInfo, "/px100/get_robot_info"),
                            RobotInfo.Request(cmd_type="single", name="gripper"))
        assert list(grip.joint_names) == ["left_finger"]
        assert grip.joint_sleep_positions[0] == pytest.approx(0.019494, abs=1e-6)
        modes = probe.create_client(OperatingModes, "/px100/set_operating_modes")
        call_service(runner, modes, OperatingModes.Request(cmd_type="group", name="arm", mode="position",
                                                           profile_type="time", profile_velocity=2000,
                                                           profile_acceleration=300))
        assert arm.bank.mode("elbow") == "position"
        call_service(runner, modes, OperatingModes.Request(cmd_type="group", name="nope", mode="velocity"))
        assert arm.bank.mode("elbow") == "position"  # refused, nothing changed
        call_service(runner, probe.create_client(TorqueEnable, "/px100/torque_enable"),
                     TorqueEnable.Request(cmd_type="group", name="arm", enable=False))


def test_malformed_commands_leave_the_node_alive_and_serving():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm, _, probe = _start(runner, "ideal")
        group = probe.create_publisher(JointGroupCommand, "/px100/commands/joint_group", 10)
        single = probe.create_publisher(JointSingleCommand, "/px100/commands/joint_single", 10)
        assert run_sim_until(runner, lambda: probe.received["/px100/joint_states"], 1.0)
        for bad in (
            JointGroupCommand(name="armm", cmd=[0.1] * 4),
            JointGroupCommand(name="arm", cmd=[0.1] * 3),
            JointGroupCommand(name="arm", cmd=[0.1] * 5),
            JointGroupCommand(name="arm", cmd=[math.nan, 0, 0, 0]),
            JointGroupCommand(name="arm", cmd=[math.inf, 0, 0, 0]),
            JointGroupCommand(name="", cmd=[]),
        ):
            group.publish(bad)
            runner.step()
        single.publish(JointSingleCommand(name="elbowx", cmd=0.3))
        single.publish(JointSingleCommand(name="elbow", cmd=math.nan))
        run_sim_until(runner, lambda: False, 0.1)
        assert np.all(arm.bank.true_velocities() == 0.0)  # nothing bad got through
        assert arm._throttle.counts  # and each was reported
        group.publish(JointGroupCommand(name="arm", cmd=[0.0, 0.0, 0.3, 0.0]))
        n = len(probe.received["/px100/joint_states"])
        run_sim_until(runner, lambda: False, 0.2)
        assert len(probe.received["/px100/joint_states"]) > n  # still publishing
        assert joint_sample(probe.received["/px100/joint_states"][-1], ARM).qdot[2] == pytest.approx(0.3, abs=1e-6)
        info = call_service(runner, probe.create_client(RobotInfo, "/px100/get_robot_info"),
                            RobotInfo.Request(cmd_type="group", name="arm"))
        assert info.num_joints == 4


def test_interbotix_sim_profile_publishes_no_velocity_at_30_hz():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        _, _, probe = _start(runner, "interbotix-sim", tf_rate=20.0)
        run_sim_until(runner, lambda: False, 1.0)
        states = probe.received["/px100/joint_states"]
        assert all(len(m.velocity) == 0 for m in states)
        stamps = np.array([stamp_to_ns(m.header.stamp) for m in states]) * 1e-9
        assert np.median(np.diff(stamps)) == pytest.approx(1 / 30, rel=1e-6)
        tf_stamps = np.array([stamp_to_ns(m.transforms[0].header.stamp) for m in probe.received["/tf"]]) * 1e-9
        # robot_state_publisher's cap: 30 Hz input at a 20 Hz cap gives every other state (15 Hz)
        assert np.median(np.diff(tf_stamps)) == pytest.approx(2 / 30, rel=1e-6)


def test_commander_switches_the_arm_to_velocity_mode_and_back(tmp_path):
    from xsarm_twist.ros.dance_node import DanceCommanderNode

    dance = tmp_path / "short.yaml"
    dance.write_text("name: short\njoints: [waist, shoulder, elbow, wrist_angle]\nsegments:\n"
                     "  - {name: turn, duration: 0.5, velocity: [0.2, 0, 0, 0]}\n")
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile="ideal", mode_configs=str(data_path("config", "modes_position.yaml")))))
        assert arm.bank.mode("waist") == "position"
        cmd = runner.add(DanceCommanderNode(**runner.node_kwargs(dance_file=str(dance), switch_modes=True)))
        modes = []
        assert run_sim_until(runner, lambda: modes.append(arm.bank.mode("waist")) or cmd.finished, 5.0)
        assert "velocity" in modes and cmd.state == "done"
        run_sim_until(runner, lambda: arm.bank.mode("waist") == "position", 1.0)
        assert arm.bank.mode("waist") == "position"
        q = arm.bank.true_positions()
        assert q[0] == pytest.approx(0.1, abs=0.03)  # 0.2 rad/s for 0.5 s, then held


def test_sim_process_serves_clients_in_other_processes():
    """`xsarm-twist sim` as its own process: joint states, TF and a service answered across processes."""
    import time

    from tests.ros.helpers import cli, local_dds_env, process, spinning

    states, tfs = [], []
    with process(cli("sim", "--profile", "interbotix-sim"), local_dds_env()), ros_context() as ctx, \
            spinning(ctx, "client") as node:
        node.create_subscription(JointState, "/px100/joint_states", states.append, 10)
        node.create_subscription(TFMessage, "/tf_static", tfs.append, TF_STATIC_QOS)
        client = node.create_client(RobotInfo, "/px100/get_robot_info")
        assert client.wait_for_service(timeout_sec=20.0)
        future = client.call_async(RobotInfo.Request(cmd_type="group", name="arm"))
        deadline = time.monotonic() + 10
        while not (future.done() and states and tfs) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert future.done() and list(future.result().joint_names) == ARM
        assert states and len(states[-1].velocity) == 0  # the Interbotix simulator's empty field
        assert any(t.child_frame_id == "px100/base_link" for m in tfs for t in m.transforms)


def test_robot_description_is_latched_and_static_tf_is_stamped_on_the_sim_clock():
    from std_msgs.msg import String

    from xsarm_twist.ros.state_publisher import DESCRIPTION_QOS

    # a robot name of its own: /tf and /tf_static are shared by every process on the domain, and
    # only this test's frames may count
    robot = "latched_rd"
    with ros_context() as ctx, fast_runner(ctx) as runner:
        runner.add(ArmSimNode(namespace=robot, **runner.node_kwargs(profile="ideal", robot_name=robot)))
        runner.add(StatePublisherNode(namespace=robot, **runner.node_kwargs(robot_name=robot)))
        run_sim_until(runner, lambda: False, 0.5)
        late = runner.add(Probe("late_viewer", **runner.node_kwargs()))
        late.watch(String, f"/{robot}/robot_description", DESCRIPTION_QOS)
        late.watch(TFMessage, "/tf_static", TF_STATIC_QOS)
        late.watch(TFMessage, "/tf")

        def ours(topic):
            return [m for m in late.received[topic] if m.transforms[0].child_frame_id.startswith(f"{robot}/")]

        assert run_sim_until(runner, lambda: late.received[f"/{robot}/robot_description"] and ours("/tf")
                             and ours("/tf_static"), 1.0, wall_s=10)
        text = late.received[f"/{robot}/robot_description"][-1].data
        assert text == px100_description(robot)  # the shipped URDF, its links named <robot>/...
        # every static message carries a stamp of the simulated clock, the time base of /tf (the
        # first is published once the runner has taken the clock over, not at construction)
        static_ns = [stamp_to_ns(m.transforms[0].header.stamp) for m in ours("/tf_static")]
        tf_ns = stamp_to_ns(ours("/tf")[-1].transforms[0].header.stamp)
        assert SIM_START_NS <= tf_ns < SIM_START_NS + int(10e9)
        assert static_ns and all(SIM_START_NS <= t <= tf_ns for t in static_ns), (static_ns, tf_ns)
