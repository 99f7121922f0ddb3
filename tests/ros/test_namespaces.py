"""ROS naming conventions: one rule for the arm-side names, ``--ros-args``, discovery, several arms.

The rule (``xsarm_twist.ros.node_utils.arm_prefix``): a node in the root namespace finds the arm
under ``/<robot_name>``; a node pushed into a namespace (``-r __ns:=/arm1``) uses that namespace.
The handout's ``end_eff_vel`` and ``vel_err`` are relative to the node's namespace, so in the root
namespace they are ``/end_eff_vel`` and ``/vel_err`` exactly. TF stays on absolute ``/tf``, ``/tf_static``.
"""

from __future__ import annotations

import ast
import os
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from xsarm_twist import cli as cli_module
from xsarm_twist.commands.common import node_parameters, split_ros_args
from xsarm_twist.core.comparison import DEFAULT_QDOT_SOURCE
from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path, px100_description
from xsarm_twist.ros.launch import ros_parameter_names
from xsarm_twist.ros.node_utils import arm_prefix, check_robot_name, in_namespace

from .helpers import TOLERANT_STALE_ARGS, cli, local_dds_env, process, ros_context, spinning

pytestmark = pytest.mark.timeout(150)

ROOT = Path(__file__).resolve().parents[2]


# ----------------------------------------------------------------------------- the rule
@pytest.mark.parametrize(("ns", "robot", "expected"), [
    ("/", "px100", "/px100"), ("/", "arm1", "/arm1"), ("/arm1", "arm1", "/arm1"),
    ("/arm1", "px100", "/arm1"), ("/lab/arm2", "arm2", "/lab/arm2"), ("/lab/", "px100", "/lab"),
])
def test_arm_prefix_root_namespace_means_robot_name_else_the_node_namespace(ns, robot, expected):
    assert arm_prefix(ns, robot) == expected


def test_handout_names_are_relative_to_the_node_namespace():
    assert in_namespace("/", "end_eff_vel") == "/end_eff_vel"
    assert in_namespace("/arm1", "vel_err") == "/arm1/vel_err"


@pytest.mark.parametrize("bad", ["", "1arm", "px 100", "px100/", "/px100", "a__b", "arm-1", "ü"])
def test_a_robot_name_that_is_not_one_ros_token_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="robot_name must be one ROS name token"):
        check_robot_name(bad)
    with pytest.raises(ValueError, match="robot_name must be one ROS name token"):
        arm_prefix("/", bad)


def test_px100_description_renames_every_link_and_keeps_joints_and_world():
    ours = Urdf.from_string(px100_description("arm1"))
    ref = Urdf.from_file(data_path("urdf", "px100.urdf"))
    assert set(ours.joints) == set(ref.joints)
    ref_links = {ref.joints[j].child for j in ref.joints} | {ref.joints[j].parent for j in ref.joints}
    our_links = {ours.joints[j].child for j in ours.joints} | {ours.joints[j].parent for j in ours.joints}
    assert our_links == {n.replace("px100/", "arm1/") for n in ref_links}
    assert "world" in our_links and not any(n.startswith("px100/") for n in our_links)
    for j in ref.joints:  # same geometry
        np.testing.assert_array_equal(ours.joints[j].T_parent_joint, ref.joints[j].T_parent_joint)
    assert px100_description() == data_path("urdf", "px100.urdf").read_text(encoding="utf-8")


# ----------------------------------------------------------------------------- every node
def _names(node):
    return ({p.topic_name for p in node.publishers} | {s.topic_name for s in node.subscriptions}
            | {s.srv_name for s in node.services} | {c.srv_name for c in node.clients})


def _our_names(node):
    """The node's names less rclpy's own (parameter services and events, type description)."""
    return {n for n in _names(node) if not any(k in n for k in ("parameter", "type_description", "/rosout"))}


def _all_nodes(ctx, **kw):
    from xsarm_twist.ros.arm_node import ArmSimNode
    from xsarm_twist.ros.dance_node import DanceCommanderNode
    from xsarm_twist.ros.monitor_node import TwistMonitorNode
    from xsarm_twist.ros.state_publisher import StatePublisherNode

    return {"arm": ArmSimNode(context=ctx, **kw), "state_publisher": StatePublisherNode(context=ctx, **kw),
            "monitor": TwistMonitorNode(context=ctx, **kw), "dance": DanceCommanderNode(context=ctx, **kw)}


def test_root_namespace_nodes_use_the_handout_names_and_slash_px100():
    with ros_context() as ctx:
        nodes = _all_nodes(ctx)
        try:
            arm, sp, mon, dance = (_our_names(nodes[k]) for k in ("arm", "state_publisher", "monitor", "dance"))
            # a bare arm_sim_node serves under /px100 as xs_sdk does from Interbotix's launch file
            assert {"/px100/joint_states", "/px100/commands/joint_group", "/px100/commands/joint_single",
                    "/px100/set_operating_modes", "/px100/get_robot_info", "/px100/torque_enable"} <= arm
            assert all(n.startswith("/px100/") for n in arm)
            assert sp == {"/px100/joint_states", "/px100/robot_description", "/tf", "/tf_static"}
            assert {"/end_eff_vel", "/vel_err", "/px100/joint_states", "/tf", "/tf_static",
                    "/px100/twist/measured", "/px100/twist/jacobian", "/px100/twist/error"} <= mon
            assert all(n in ("/end_eff_vel", "/vel_err", "/tf", "/tf_static") or n.startswith("/px100/") for n in mon)
            assert dance == {"/px100/commands/joint_group", "/px100/dance/phase", "/px100/joint_states",
                             "/px100/set_operating_modes", "/px100/get_robot_info", "/px100/get_motor_registers",
                             "/px100/twist/commanded", "/px100/twist/path_error", "/px100/twist/pitch_error"}
        finally:
            for n in nodes.values():
                n.destroy_node()


@pytest.mark.parametrize("ns", ["/arm1", "/lab/arm1"])
def test_every_node_honours_a_namespace_remap_and_robot_name(ns):
    import rclpy

    from xsarm_twist.ros.recorder import default_topics

    ctx = rclpy.Context()
    rclpy.init(args=["--ros-args", "-r", f"__ns:={ns}", "-p", "robot_name:=arm1"], context=ctx)
    try:
        # the remap wins over a namespace given in code, as for any rclpy node
        nodes = _all_nodes(ctx, namespace="px100")
        try:
            for name, node in nodes.items():
                assert node.get_namespace() == ns
                outside = {n for n in _our_names(node) if not n.startswith(ns + "/") and n not in ("/tf", "/tf_static")}
                assert not outside, f"{name} has names outside {ns}: {outside}"
            assert f"{ns}/end_eff_vel" in _our_names(nodes["monitor"])
            assert f"{ns}/twist/measured" in _our_names(nodes["monitor"])
            assert nodes["monitor"].ee_frame == "arm1/ee_gripper_link"
            frames = {c for _, c, _ in nodes["state_publisher"].tree.fixed_transforms()}
            assert "arm1/base_link" in frames
            # a recorder in the same namespace records what the monitor there publishes
            recorded = set(default_topics("arm1", ns))
            assert {f"{ns}/joint_states", f"{ns}/end_eff_vel", f"{ns}/vel_err", "/tf", "/tf_static"} <= recorded
            assert _our_names(nodes["monitor"]) - {f"{ns}/twist/contribution/{j}" for j in
                                                   ("waist", "shoulder", "elbow", "wrist_angle")} - \
                {f"{ns}/ee_point_velocity", f"{ns}/manipulability"} <= recorded
            # and what the commander publishes in twist segments
            twist = {f"{ns}/twist/commanded", f"{ns}/twist/path_error", f"{ns}/twist/pitch_error"}
            assert twist <= _our_names(nodes["dance"]) and twist <= recorded
        finally:
            for n in nodes.values():
                n.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_recorder_default_topics_in_the_root_namespace_are_unchanged():
    from xsarm_twist.ros.recorder import DEFAULT_TOPICS, default_topics

    assert set(default_topics()) == set(DEFAULT_TOPICS)
    assert {"/end_eff_vel", "/vel_err", "/px100/joint_states", "/px100/twist/error"} <= set(DEFAULT_TOPICS)
    assert {"/end_eff_vel", "/arm1/joint_states"} <= set(default_topics("arm1"))


# ----------------------------------------------------------------------------- command line
def test_split_ros_args_keeps_sections_and_resumes_after_double_dash():
    own, ros = split_ros_args(["dance", "f.yaml", "--ros-args", "-p", "a:=1", "--", "--margin", "0.1",
                               "--ros-args", "-r", "__ns:=/arm1"])
    assert own == ["dance", "f.yaml", "--margin", "0.1"]
    assert ros == ["--ros-args", "-p", "a:=1", "--ros-args", "-r", "__ns:=/arm1"]
    assert split_ros_args(["monitor", "--estimator", "central"]) == (["monitor", "--estimator", "central"], [])


def test_ros_parameters_win_over_the_command_options(tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    qdot_source: measured\n    nested:\n      x: 1\n")
    ros = ["--ros-args", "-p", "estimator:=classroom", "-p", "twist_monitor:robot_name:=arm1",
           "--params-file", str(params)]
    given = ros_parameter_names(ros)
    assert given == {"estimator": "classroom", "robot_name": "arm1", "qdot_source": "", "nested.x": ""}

    class Args:
        ros_args = ros

    out = node_parameters(Args, estimator="log_midpoint", qdot_source="positions", robot_name="px100",
                          use_sim_time=False)
    assert [p.name for p in out] == ["use_sim_time"]


def _captured_run(monkeypatch, argv):
    """Run ``xsarm-twist ARGV`` with run_node replaced: return (ROS args, node parameters, environment)."""
    import xsarm_twist.ros.node_utils as node_utils

    seen = {}

    def fake_run_node(make_node, args=None, on_exit=None, parameter_errors="print"):
        seen["args"] = args
        seen["env"] = dict(os.environ)
        return 0

    monkeypatch.setattr(node_utils, "run_node", fake_run_node)
    captured = {}
    import xsarm_twist.ros.monitor_node as monitor_node

    class FakeMonitor:
        def __init__(self, parameter_overrides=()):
            captured["params"] = {p.name: p.value for p in parameter_overrides}

    monkeypatch.setattr(monitor_node, "TwistMonitorNode", FakeMonitor)
    assert cli_module.main(argv) == 0
    return seen, captured


def test_monitor_takes_ros_args_and_they_reach_rclpy(monkeypatch):
    seen, _ = _captured_run(monkeypatch, ["monitor", "--ros-args", "-p", "estimator:=classroom", "-r",
                                          "__ns:=/arm1"])
    assert seen["args"] == ["--ros-args", "-p", "estimator:=classroom", "-r", "__ns:=/arm1"]


@pytest.mark.parametrize("command", ["kinematics --q 0 0 0 0", "derive", "demo --fast"])
def test_commands_without_a_node_of_their_own_refuse_ros_args_in_one_line(command, capsys):
    with pytest.raises(SystemExit) as exc:
        cli_module.main([*command.split(), "--ros-args", "-p", "x:=1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--ros-args is for sim, monitor, dance, record" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("command", ["monitor", "dance", "record", "sim"])
def test_commands_that_start_a_node_leave_the_discovery_settings_alone(command, monkeypatch):
    """Against an arm on another computer, nothing may force loopback discovery (only the demo does)."""
    import rclpy

    import xsarm_twist.ros.node_utils as node_utils

    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    seen = {}

    def stop_here(*args, **kwargs):
        seen["env"] = dict(os.environ)
        raise SystemExit(0)

    monkeypatch.setattr(node_utils, "run_node", stop_here)
    monkeypatch.setattr(rclpy, "init", stop_here)
    with pytest.raises(SystemExit):
        cli_module.main([command])
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE" not in seen["env"] and "ROS_LOCALHOST_ONLY" not in seen["env"]


def test_the_demo_forces_loopback_and_a_domain_of_its_own(monkeypatch):
    from xsarm_twist.ros import launch as common

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)
    monkeypatch.setattr(common, "knows_discovery_range", lambda: True)
    common.local_dds_for_demo()
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 100 <= int(os.environ["ROS_DOMAIN_ID"]) < 200
    assert "ROS_LOCALHOST_ONLY" not in os.environ  # Kilted warns that it is deprecated
    monkeypatch.setattr(common, "knows_discovery_range", lambda: False)  # Humble
    common.local_dds_for_demo()
    assert os.environ["ROS_LOCALHOST_ONLY"] == "1" and os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


@pytest.mark.parametrize(("distro", "expected"), [("humble", False), ("jazzy", True), ("kilted", True)])
def test_knows_discovery_range_from_ros_distro(distro, expected, monkeypatch):
    from xsarm_twist.ros.launch import knows_discovery_range

    monkeypatch.setenv("ROS_DISTRO", distro)
    assert knows_discovery_range() is expected


def test_one_qdot_source_default_for_cli_node_and_launch():
    from xsarm_twist.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["monitor"]).qdot_source == DEFAULT_QDOT_SOURCE
    assert parser.parse_args(["demo"]).qdot_source == DEFAULT_QDOT_SOURCE
    with ros_context() as ctx:
        from xsarm_twist.ros.monitor_node import TwistMonitorNode

        node = TwistMonitorNode(context=ctx)
        try:
            assert node.qdot_source == DEFAULT_QDOT_SOURCE
        finally:
            node.destroy_node()
    # the launch file (launch_ros is not installed here): its qdot_source default is the constant
    tree = ast.parse((ROOT / "launch" / "twist.launch.py").read_text())
    defaults = {}
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "DeclareLaunchArgument":
            kw = {k.arg: k.value for k in call.keywords}
            defaults[call.args[0].value] = kw.get("default_value")
    assert isinstance(defaults["qdot_source"], ast.Name) and defaults["qdot_source"].id == "DEFAULT_QDOT_SOURCE"
    assert any(isinstance(n, ast.ImportFrom) and n.module == "xsarm_twist.core.comparison"
               and "DEFAULT_QDOT_SOURCE" in [a.name for a in n.names] for n in ast.walk(tree))


def test_record_in_a_namespace_records_that_namespace(tmp_path, capsys):
    import json

    out = tmp_path / "r"
    code = cli_module.main(["record", "--out", str(out), "--wait", "0.3", "--json",
                            "--ros-args", "-r", "__ns:=/arm1", "-p", "robot_name:=arm1"])
    assert code == 1  # nothing publishes here: record says so and exits 1, after naming what it subscribed to
    counts = json.loads(capsys.readouterr().out)["counts"]
    assert {"/arm1/joint_states", "/arm1/end_eff_vel", "/arm1/vel_err", "/arm1/twist/measured", "/tf"} <= set(counts)
    assert not any(t.startswith("/px100") for t in counts) and "/end_eff_vel" not in counts


# ----------------------------------------------------------------------------- processes
def _wait(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(0.05)


def _lines_until(proc, needle: str, timeout_s: float) -> list[str]:
    """Read a started process's output until a line contains ``needle`` (bounded)."""
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    lines = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if not sel.select(timeout=0.2):
            if proc.poll() is not None:
                break
            continue
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        if needle in line:
            return lines
    raise AssertionError(f"no line with {needle!r} within {timeout_s:g} s; output: {''.join(lines)[-2000:]}")


def test_xsarm_twist_monitor_with_ros_args_runs_in_the_namespace_with_the_parameter():
    """The command line of the issue, as a process: ``monitor --ros-args -p estimator:=classroom -r __ns:=/arm1``."""
    with process(cli("monitor", "--ros-args", "-p", "estimator:=classroom", "-r", "__ns:=/arm1",
                     "-p", "robot_name:=arm1"), local_dds_env()) as proc:
        lines = _lines_until(proc, "twist monitor:", 30)
    assert "estimator classroom" in lines[-1]
    assert "publishing /arm1/end_eff_vel, /arm1/vel_err and /arm1/twist/*" in lines[-1]
    assert "joint states from /arm1/joint_states" in lines[-1]


SHORT_DANCE = """name: short
joints: [waist, shoulder, elbow, wrist_angle]
rate_hz: 50
segments:
  - {name: stretch, duration: 1.0, velocity: [0.0, 0.6, -0.6, 0.0]}
  - {name: turn, duration: 1.0, velocity: [0.4, 0.0, 0.0, 0.5]}
  - {name: freeze, duration: 0.3, velocity: [0.0, 0.0, 0.0, 0.0]}
"""


def _rel_rms(err: np.ndarray, meas: np.ndarray) -> tuple[float, float]:
    """RMS error over RMS twist, angular and linear (rows (ω, v))."""
    out = []
    for sl in (slice(0, 3), slice(3, 6)):
        out.append(float(np.sqrt(np.mean(np.sum(err[:, sl] ** 2, 1))) / np.sqrt(np.mean(np.sum(meas[:, sl] ** 2, 1)))))
    return out[0], out[1]


def _twist_row(m: Twist) -> list[float]:
    return [m.angular.x, m.angular.y, m.angular.z, m.linear.x, m.linear.y, m.linear.z]


def test_two_arms_side_by_side_a_dance_on_arm1_shows_only_under_arm1(tmp_path):
    """``sim --robot arm1`` and ``--robot arm2``, a monitor per arm pushed into the arm's namespace,
    ``dance --robot arm1``: arm1's twist on /arm1/end_eff_vel and /arm1/vel_err with the usual accuracy
    (relative RMS error ≤ 2 %, the hardware-profile target), arm2's zero, nothing on /end_eff_vel; TF
    has both arms' frames under arm1/... and arm2/..., each with world → armN/base_link."""
    dance = tmp_path / "short.yaml"
    dance.write_text(SHORT_DANCE)
    env = local_dds_env()
    got: dict[str, list] = {}
    latched = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)

    def monitor(n):
        return [*cli("monitor"), "--ros-args", "-r", f"__ns:=/arm{n}", "-p", f"robot_name:=arm{n}"]

    with process(cli("sim", "--robot", "arm1"), env), process(cli("sim", "--robot", "arm2"), env), \
            process(monitor(1), env), process(monitor(2), env), ros_context() as ctx, \
            spinning(ctx, "observer") as node:
        for topic in ("/arm1/end_eff_vel", "/arm1/vel_err", "/arm2/end_eff_vel", "/arm2/vel_err",
                      "/end_eff_vel", "/vel_err"):
            got[topic] = []
            node.create_subscription(Twist, topic, lambda m, t=topic: got[t].append(_twist_row(m)), 50)
        got["/arm1/joint_states"], got["/arm2/joint_states"], got["/tf"], got["/tf_static"] = [], [], [], []
        for n in (1, 2):
            node.create_subscription(JointState, f"/arm{n}/joint_states",
                                     lambda m, t=f"/arm{n}/joint_states": got[t].append(list(m.position)), 10)
        node.create_subscription(TFMessage, "/tf", lambda m: got["/tf"].extend(
            (t.header.frame_id, t.child_frame_id) for t in m.transforms), 100)
        node.create_subscription(TFMessage, "/tf_static", lambda m: got["/tf_static"].extend(
            (t.header.frame_id, t.child_frame_id) for t in m.transforms), latched)
        _wait(lambda: got["/arm1/joint_states"] and got["/arm2/joint_states"], 40, "both simulators")
        _wait(lambda: len(got["/arm2/end_eff_vel"]) > 3, 40, "arm2's monitor")
        _wait(lambda: node.count_publishers("/arm1/end_eff_vel") >= 1, 20, "arm1's monitor")
        q2_before = np.array(got["/arm2/joint_states"][-1][:4])
        n1 = min(len(got["/arm1/end_eff_vel"]), len(got["/arm1/vel_err"]))
        with process([*cli("dance", str(dance), "--robot", "arm1", *TOLERANT_STALE_ARGS)], env) as dancer:
            dancer.wait(timeout=60)
            output = dancer.stdout.read()
        assert dancer.returncode == 0, output[-2000:]
        assert "dance 'short' done" in output, output[-2000:]
        time.sleep(0.5)  # the last samples of the freeze
        q2_after = np.array(got["/arm2/joint_states"][-1][:4])

    n = min(len(got["/arm1/end_eff_vel"]), len(got["/arm1/vel_err"]))  # published in pairs
    meas = np.array(got["/arm1/end_eff_vel"][n1:n])
    err = np.array(got["/arm1/vel_err"][n1:n])
    moving = np.linalg.norm(meas, axis=1) > 1e-3
    assert moving.sum() >= 20, f"too few moving samples on /arm1/end_eff_vel: {moving.sum()}"
    rel_w, rel_v = _rel_rms(err[moving], meas[moving])
    print(f"arm1 relative RMS error: ω {rel_w:.4%}, v {rel_v:.4%} over {moving.sum()} samples")
    assert rel_w < 0.02 and rel_v < 0.02
    # arm2 never moved: its joints and its twist are exactly where they were
    np.testing.assert_array_equal(q2_after, q2_before)
    # a constant pose differenced over a 50 ms TF interval: rounding only, about eps·|p|/dt ≈ 1e-15
    assert np.max(np.abs(np.array(got["/arm2/end_eff_vel"]))) < 1e-12
    # nothing in the root namespace
    assert got["/end_eff_vel"] == [] and got["/vel_err"] == []
    # frames: both arms under their own names, each hanging from world
    static = set(got["/tf_static"])
    assert {("world", "arm1/base_link"), ("world", "arm2/base_link")} <= static
    children = {c for _, c in got["/tf"]} | {c for _, c in static}
    assert any(c.startswith("arm1/") for c in children) and any(c.startswith("arm2/") for c in children)
    assert all(c.startswith(("arm1/", "arm2/")) for c in children), children


def test_the_naming_docstring_examples_hold():
    import doctest

    import xsarm_twist.commands.common as common
    import xsarm_twist.ros.node_utils as node_utils

    for module in (node_utils, common):
        result = doctest.testmod(module, verbose=False)
        assert result.attempted >= 1 and result.failed == 0, module.__name__


@pytest.mark.parametrize("command", ["sim", "monitor", "dance", "record"])
def test_a_bad_robot_name_is_a_one_line_usage_error(command, capsys):
    with pytest.raises(SystemExit) as exc:
        cli_module.main([command, "--robot", "arm 1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "robot_name must be one ROS name token" in err and "'arm 1'" in err
