"""The embedded arm seen from outside as Interbotix's stack is: node names, parameters, QoS, modes.

References (read from Interbotix's xs_sdk and ROS's robot_state_publisher, Humble): the driver node
is ``xs_sdk`` (``/px100/xs_sdk``) with ``motor_configs``, ``mode_configs``, ``load_configs``,
``robot_description`` and ``xs_driver_logging_level``; Interbotix's simulator node is
``xs_sdk_sim``; robot_state_publisher declares ``robot_description``, ``publish_frequency``,
``frame_prefix`` and ``ignore_timestamp`` and subscribes ``joint_states`` with SensorDataQoS; after
``set_operating_modes('current')`` on XL430 servos the driver records ``current`` although the
servo keeps its mode.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from interbotix_xs_msgs.msg import JointGroupCommand
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, ReliabilityPolicy
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from tests.ros.helpers import Probe, cli, fast_runner, local_dds_env, process, ros_context, run_sim_until
from tests.ros.xs_api_client import XsApiClient
from xsarm_twist.resources import data_path, px100_description
from xsarm_twist.ros.arm_node import ArmSimNode
from xsarm_twist.ros.launch import remaps_for_one_node
from xsarm_twist.ros.state_publisher import JOINT_STATES_QOS, StatePublisherNode

pytestmark = pytest.mark.timeout(120)


def _values(node, names):
    return {n: node.get_parameter(n).value for n in names}


@pytest.mark.parametrize(("profile", "name"), [("hardware", "xs_sdk"), ("ideal", "xs_sdk"),
                                               ("interbotix-sim", "xs_sdk_sim")])
def test_driver_name_and_parameters_hold_what_was_loaded(profile, name):
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile=profile)))
        assert arm.get_fully_qualified_name() == f"/px100/{name}"
        got = _values(arm, ["motor_configs", "mode_configs", "load_configs", "robot_description",
                            "xs_driver_logging_level"])
        assert got["motor_configs"] == str(data_path("config", "px100.yaml"))
        assert got["mode_configs"] == str(data_path("config", "modes_velocity.yaml"))
        assert got["load_configs"] is True and got["xs_driver_logging_level"] == "INFO"
        assert got["robot_description"] == data_path("urdf", "px100.urdf").read_text(encoding="utf-8")


def test_load_configs_false_leaves_the_eeprom_registers_at_their_defaults():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        on = runner.add(ArmSimNode(namespace="a", **runner.node_kwargs(profile="hardware")))
        off = runner.add(ArmSimNode(namespace="b", **runner.node_kwargs(profile="hardware", load_configs=False)))
        # the motor config writes Drive_Mode 1 (reversed) to the shoulder; the servo's default is 0
        assert on.bank.read_register("shoulder", "Drive_Mode") & 1 == 1
        assert off.bank.read_register("shoulder", "Drive_Mode") & 1 == 0


def test_a_bad_logging_level_is_one_clear_error():
    with ros_context() as ctx, pytest.raises(ValueError, match=r"parameter 'xs_driver_logging_level' must be one of \['DEBUG'"):
        ArmSimNode(namespace="px100", context=ctx,
                   parameter_overrides=[Parameter("xs_driver_logging_level", value="LOUD")])


def test_state_publisher_parameters_and_sensor_data_qos():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        rsp = runner.add(StatePublisherNode(namespace="px100", **runner.node_kwargs()))
        probe = runner.add(Probe("qos_probe", **runner.node_kwargs()))
        got = _values(rsp, ["robot_description", "frame_prefix", "ignore_timestamp", "publish_frequency"])
        assert got == {"robot_description": px100_description("px100"), "frame_prefix": "", "ignore_timestamp": False,
                       "publish_frequency": 20.0}
        assert run_sim_until(runner, lambda: probe.get_subscriptions_info_by_topic("/px100/joint_states"), 2.0)
        (info,) = probe.get_subscriptions_info_by_topic("/px100/joint_states")
        assert info.node_name == "robot_state_publisher" and info.node_namespace == "/px100"
        assert info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT  # the graph does not carry the depth
        assert (JOINT_STATES_QOS.depth, JOINT_STATES_QOS.history) == (5, HistoryPolicy.KEEP_LAST)  # SensorDataQoS


def _joint_state(stamp_s: float) -> JointState:
    m = JointState(name=["waist", "shoulder", "elbow", "wrist_angle", "gripper"], position=[0.1, 0.2, 0.3, 0.4, 0.0])
    m.header.stamp.sec, m.header.stamp.nanosec = int(stamp_s), int(round((stamp_s % 1) * 1e9))
    return m


@pytest.mark.parametrize("ignore_timestamp", [False, True])
def test_frame_prefix_and_ignore_timestamp_as_robot_state_publisher(ignore_timestamp):
    with ros_context() as ctx, fast_runner(ctx) as runner:
        rsp = runner.add(StatePublisherNode(namespace="px100", **runner.node_kwargs(
            frame_prefix="lab/", ignore_timestamp=ignore_timestamp)))
        probe = runner.add(Probe("tf_probe", **runner.node_kwargs()))
        probe.watch(TFMessage, "/tf")
        pub = probe.create_publisher(JointState, "/px100/joint_states", 10)
        assert run_sim_until(runner, lambda: pub.get_subscription_count() > 0, 2.0)
        # the same stamp three times, then one 1 ms later: under the 20 Hz cap
        for stamp in (1000.0, 1000.0, 1000.0, 1000.001):
            pub.publish(_joint_state(stamp))
            run_sim_until(runner, lambda: False, 0.05)
        tf = list(probe.received["/tf"])
        assert len(tf) == (4 if ignore_timestamp else 1)
        frames = {(t.header.frame_id, t.child_frame_id) for m in tf for t in m.transforms}
        assert ("lab/px100/shoulder_link", "lab/px100/upper_arm_link") in frames
        assert all(p.startswith("lab/") and c.startswith("lab/") for p, c in frames)
        rsp.set_parameters([Parameter("frame_prefix", value="")])  # read again at the next message
        pub.publish(_joint_state(1001.0))
        assert run_sim_until(runner, lambda: len(probe.received["/tf"]) > len(tf), 1.0)
        last = probe.received["/tf"][-1].transforms[0]
        assert not last.header.frame_id.startswith("lab/")


def test_current_mode_is_recorded_while_the_xl430_refuses_it():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(
            profile="hardware", mode_configs=str(data_path("config", "modes_velocity.yaml")))))
        api = XsApiClient(runner)
        api.connect()
        assert api.arm.mode == "velocity"
        api.call("set_operating_modes", cmd_type="group", name="arm", mode="current", profile_type="velocity")
        assert api.call("get_robot_info", cmd_type="group", name="arm").mode == "current"  # as xs_sdk records it
        assert [arm.bank.mode(j) for j in api.arm.joint_names] == ["velocity"] * 4  # the servo refused
        before = api.positions(["waist"])
        api.pub_group.publish(JointGroupCommand(name="arm", cmd=[0.5, 0.0, 0.0, 0.0]))
        api.wait(0.5)
        assert api.positions(["waist"]) == pytest.approx(before, abs=1e-12)  # no Goal_Current: not executed
        api.call("set_operating_modes", cmd_type="group", name="arm", mode="velocity", profile_type="velocity")
        assert api.call("get_robot_info", cmd_type="group", name="arm").mode == "velocity"
        api.pub_group.publish(JointGroupCommand(name="arm", cmd=[0.5, 0.0, 0.0, 0.0]))
        api.wait(0.5)
        assert api.positions(["waist"])[0] > before[0] + 0.1


def test_current_mode_is_taken_where_the_profile_allows_it():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile="interbotix-sim")))
        api = XsApiClient(runner)
        api.connect()
        api.call("set_operating_modes", cmd_type="group", name="arm", mode="current", profile_type="velocity")
        assert api.call("get_robot_info", cmd_type="group", name="arm").mode == "current"
        assert arm.bank.mode("waist") == "current"


def test_unknown_group_lists_each_group_once():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile="ideal")))
        with pytest.raises(ValueError) as err:
            arm._resolve("group", "armm")
        assert str(err.value) == "unknown group 'armm'; groups: ['all', 'arm']"


def test_a_node_rename_applies_to_the_driver_only():
    args = ["--ros-args", "-r", "__node:=my_arm", "-r", "__ns:=/lab", "--remap", "__name:=other", "-p", "x:=1"]
    assert remaps_for_one_node(args, "xs_sdk") == [
        "--ros-args", "-r", "xs_sdk:__node:=my_arm", "-r", "__ns:=/lab", "--remap", "xs_sdk:__name:=other",
        "-p", "x:=1"]


def _graph_names(ctx, timeout_s: float, want: int) -> list[str]:
    node = Probe("graph_probe", context=ctx)
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            names = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()
                           if n != "graph_probe")
            if len(names) >= want:
                return names
            time.sleep(0.2)
        return names
    finally:
        node.destroy_node()


@pytest.mark.parametrize(("extra", "expected"), [
    ((), ["/px100/robot_state_publisher", "/px100/xs_sdk"]),
    (("--ros-args", "-r", "__node:=driver"), ["/px100/driver", "/px100/robot_state_publisher"]),
    (("--profile", "interbotix-sim"), ["/px100/robot_state_publisher", "/px100/xs_sdk_sim"]),
])
def test_sim_process_node_names(extra, expected):
    # the process holds both nodes: a -r __node:= renames the driver, never both into one name
    with ros_context() as ctx, process(cli("sim", *extra), local_dds_env()) as proc:
        names = _graph_names(ctx, 40.0, len(expected))
        assert proc.poll() is None, proc.stdout.read() if proc.stdout else ""
    assert names == expected


def test_effort_is_the_gravity_load_in_every_pose():
    # effort against Pinocchio's generalized gravity at a few poses on the way of a velocity command
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(data_path("urdf", "px100.urdf")))
    data = model.createData()
    with ros_context() as ctx, fast_runner(ctx) as runner:
        runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(
            profile="hardware", mode_configs=str(data_path("config", "modes_velocity.yaml")))))
        api = XsApiClient(runner)
        api.connect()
        api.pub_group.publish(JointGroupCommand(name="arm", cmd=[0.2, 0.3, -0.3, 0.2]))
        checked = 0
        for _ in range(5):
            api.wait(0.4)
            msg = api.states[-1]
            q = pin.neutral(model)
            for name, value in zip(msg.name[:4], msg.position[:4]):
                q[model.joints[model.getJointId(name)].idx_q] = value
            g = pin.computeGeneralizedGravity(model, data, q)
            oracle = np.array([2.69 * round(1000 * g[model.joints[model.getJointId(n)].idx_v] / 1.4)
                               for n in msg.name[:4]])
            np.testing.assert_allclose(msg.effort[:4], oracle, rtol=0, atol=2.69 + 1e-9)
            checked += 1
        assert checked == 5
