"""The MCAP recorder over real DDS on loopback, read back with independent readers (rosbags, mcap)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import TransformStamped, Twist
from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand, JointTrajectoryCommand
from mcap.reader import make_reader
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from tests.ros.helpers import fast_runner, ros_context
from xsarm_twist.analysis.recording import read_recording
from xsarm_twist.commands.record import bag_file
from xsarm_twist.ros.dance_node import PHASE_QOS
from xsarm_twist.ros.msgdefs import MessageDefinitionError
from xsarm_twist.ros.node_utils import STATE_QOS, TF_QOS, TF_STATIC_QOS
from xsarm_twist.ros.recorder import DEFAULT_TOPICS, RecorderNode
from xsarm_twist.ros.runner import SIM_START_NS

N_JS, N_TF, N_TWIST, N_CMD = 6, 4, 5, 3
PHASES = ["rise", "wave", "done"]  # the first one is published before the recorder starts


def _joint_state(k: int) -> JointState:
    m = JointState(name=["waist", "shoulder", "elbow", "wrist_angle", "gripper"],
                   position=[0.1 * k, -0.2 * k, 0.3, 0.4 * k, 0.01],
                   velocity=[1.0 * k, 2.0, 3.0, 4.0, 0.0])
    m.header.stamp.sec, m.header.stamp.nanosec = 100 + k, 5000 * k
    return m


def _transform(parent: str, child: str, z: float, sec: int) -> TransformStamped:
    ts = TransformStamped()
    ts.header.frame_id, ts.child_frame_id = parent, child
    ts.header.stamp.sec = sec
    ts.transform.translation.z = z
    ts.transform.rotation.z, ts.transform.rotation.w = 0.6, 0.8
    return ts


def _twist(k: int) -> Twist:
    t = Twist()
    t.angular.x, t.angular.y, t.angular.z = float(k), 0.5, -0.5
    t.linear.x, t.linear.y, t.linear.z = -0.01 * k, 0.02, 0.03
    return t


def _spin_until(executor, predicate, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        executor.spin_once(timeout_sec=0.02)
    return bool(predicate())


@pytest.fixture
def ctx():
    with ros_context() as context:
        yield context


@pytest.mark.timeout(60)
def test_records_over_dds_and_reads_back_independently(ctx, tmp_path):
    path = tmp_path / "run.mcap"
    pub = Node("recorder_test_publisher", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    recorder = None
    try:
        static_pub = pub.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
        # published before the recorder exists: only transient-local durability brings it in
        static_pub.publish(TFMessage(transforms=[_transform("world", "px100/base_link", 0.0, 1)]))
        # the commander's phase and the URDF are latched too: the first phase must not be missed
        phase_pub = pub.create_publisher(String, "/px100/dance/phase", PHASE_QOS)
        phase_pub.publish(String(data=PHASES[0]))
        description_pub = pub.create_publisher(String, "/px100/robot_description", TF_STATIC_QOS)
        description_pub.publish(String(data="<robot name='px100'/>"))
        pubs = {
            "/px100/joint_states": pub.create_publisher(JointState, "/px100/joint_states", STATE_QOS),
            "/tf": pub.create_publisher(TFMessage, "/tf", TF_QOS),
            "/end_eff_vel": pub.create_publisher(Twist, "/end_eff_vel", 10),
            "/px100/commands/joint_group": pub.create_publisher(JointGroupCommand, "/px100/commands/joint_group", 10),
            # what Interbotix's Python API sends besides joint_group
            "/px100/commands/joint_single": pub.create_publisher(JointSingleCommand, "/px100/commands/joint_single",
                                                                 10),
            "/px100/commands/joint_trajectory": pub.create_publisher(
                JointTrajectoryCommand, "/px100/commands/joint_trajectory", 10),
        }
        recorder = RecorderNode(path, metadata={"profile": "test", "estimator": "log_midpoint"}, context=ctx)
        executor.add_node(pub)
        executor.add_node(recorder)
        assert _spin_until(executor, lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 10.0)

        for k in range(N_JS):
            pubs["/px100/joint_states"].publish(_joint_state(k))
        for k in range(N_TF):
            pubs["/tf"].publish(TFMessage(transforms=[_transform("px100/base_link", "px100/shoulder_link", 0.1 * k, k),
                                                      _transform("px100/shoulder_link", "px100/upper_arm_link", 0.2, k)]))
        for k in range(N_TWIST):
            pubs["/end_eff_vel"].publish(_twist(k))
        assert _spin_until(executor, lambda: recorder.received_counts["/px100/dance/phase"] == 1, 10.0)
        for name in PHASES[1:]:
            phase_pub.publish(String(data=name))
        for k in range(N_CMD):
            pubs["/px100/commands/joint_group"].publish(JointGroupCommand(name="arm", cmd=[0.25 * k, 0.0, -0.5, 1.0]))
        pubs["/px100/commands/joint_single"].publish(JointSingleCommand(name="gripper", cmd=0.5))
        traj = JointTrajectoryCommand(cmd_type="group", name="arm")
        traj.traj.joint_names = ["waist", "shoulder", "elbow", "wrist_angle"]
        pubs["/px100/commands/joint_trajectory"].publish(traj)

        expected = {"/px100/joint_states": N_JS, "/tf": N_TF, "/tf_static": 1, "/end_eff_vel": N_TWIST,
                    "/px100/dance/phase": len(PHASES), "/px100/commands/joint_group": N_CMD,
                    "/px100/commands/joint_single": 1, "/px100/commands/joint_trajectory": 1,
                    "/px100/robot_description": 1}
        got = lambda: {t: recorder.message_counts[t] for t in expected}  # noqa: E731
        assert _spin_until(executor, lambda: got() == expected, 10.0), got()
        assert recorder.write_errors == 0 and recorder.received_counts == recorder.message_counts
        recorder.close()
        recorder.close()  # idempotent
        assert recorder.closed
    finally:
        executor.shutdown()
        for node in (recorder, pub):
            if node is not None:
                node.destroy_node()

    # --- rosbags: an independent ros2msg parser and CDR decoder
    decoded: dict[str, list] = {}
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        for conn, _, raw in reader.messages():
            decoded.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    assert types["/px100/joint_states"] == "sensor_msgs/msg/JointState"
    assert types["/px100/commands/joint_group"] == "interbotix_xs_msgs/msg/JointGroupCommand"
    for k, m in enumerate(decoded["/px100/joint_states"]):
        ref = _joint_state(k)
        assert list(m.name) == list(ref.name)
        np.testing.assert_array_equal(m.position, ref.position)
        np.testing.assert_array_equal(m.velocity, ref.velocity)
        assert (m.header.stamp.sec, m.header.stamp.nanosec) == (100 + k, 5000 * k)
    for k, m in enumerate(decoded["/tf"]):
        a, b = m.transforms
        assert (a.header.frame_id, a.child_frame_id, b.child_frame_id) == (
            "px100/base_link", "px100/shoulder_link", "px100/upper_arm_link")
        assert a.transform.translation.z == 0.1 * k and a.header.stamp.sec == k
        assert (a.transform.rotation.z, a.transform.rotation.w) == (0.6, 0.8)
    (static,) = decoded["/tf_static"]
    assert static.transforms[0].child_frame_id == "px100/base_link"
    for k, m in enumerate(decoded["/end_eff_vel"]):
        assert (m.angular.x, m.angular.y, m.linear.x, m.linear.z) == (float(k), 0.5, -0.01 * k, 0.03)
    assert [m.data for m in decoded["/px100/dance/phase"]] == PHASES
    assert [m.cmd for m in decoded["/px100/commands/joint_single"]] == [0.5]
    assert [m.traj.joint_names for m in decoded["/px100/commands/joint_trajectory"]] == [
        ["waist", "shoulder", "elbow", "wrist_angle"]]
    for k, m in enumerate(decoded["/px100/commands/joint_group"]):
        assert m.name == "arm"
        np.testing.assert_allclose(m.cmd, [0.25 * k, 0.0, -0.5, 1.0], rtol=0, atol=1e-7)  # float32

    # --- the plain mcap reader: the ros2 profile as ros2 bag writes it
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg" and schema.name.count("/msg/") == 1
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert "offered_qos_profiles" in channel.metadata
        for latched in ("/tf_static", "/px100/dance/phase", "/px100/robot_description"):
            channel = next(c for c in summary.channels.values() if c.topic == latched)
            assert "durability: 1" in channel.metadata["offered_qos_profiles"]  # transient local
        sequences: dict[str, list[int]] = {}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            assert message.publish_time == message.log_time > 0
            sequences.setdefault(channel.topic, []).append(message.sequence)
        assert {t: s for t, s in sequences.items()} == {t: list(range(n)) for t, n in expected.items()}
        (meta,) = [m for m in reader.iter_metadata() if m.name == "xsarm_twist"]
        assert meta.metadata["profile"] == "test" and meta.metadata["estimator"] == "log_midpoint"
        assert summary.statistics.message_count == sum(expected.values())

    # --- and our own reader
    rec = read_recording(path)
    assert rec.metadata["profile"] == "test" and not rec.truncated
    np.testing.assert_array_equal(rec.joint_states.position, [_joint_state(k).position for k in range(N_JS)])
    assert [name for _, name in rec.phases] == PHASES


@pytest.mark.timeout(60)
def test_a_chunk_that_cannot_be_written_is_counted_lost_and_left_out_of_the_summary(ctx, tmp_path, monkeypatch):
    from xsarm_twist.core import bag_writer

    path = tmp_path / "run.mcap"
    recorder = RecorderNode(path, {"/px100/joint_states": JointState}, context=ctx)
    try:
        real = bag_writer._write_all

        def disk_full(fd, data):
            raise OSError(28, "No space left on device")

        monkeypatch.setattr(bag_writer, "_write_all", disk_full)
        for k in range(3):
            recorder._on_message("/px100/joint_states", serialize_message(_joint_state(k)))
        recorder.flush()  # the chunk of three fails: all three lost, the file cut back
        assert recorder.lost_counts["/px100/joint_states"] == 3 and recorder.message_counts["/px100/joint_states"] == 0
        assert "No space left on device" in recorder.errors[0]
        monkeypatch.setattr(bag_writer, "_write_all", real)
        recorder._on_message("/px100/joint_states", serialize_message(_joint_state(7)))
        recorder.on_shutdown()  # the runner's hook finishes the file
        recorder._on_message("/px100/joint_states", serialize_message(_joint_state(8)))  # after close: ignored
        assert recorder.message_counts["/px100/joint_states"] == 1 and recorder.write_errors == 3
        assert recorder.received_counts["/px100/joint_states"] == 4
    finally:
        recorder.destroy_node()
    rec = read_recording(path, require=("joint_states",))
    assert not rec.truncated and rec.joint_states.position.tolist() == [list(_joint_state(7).position)]
    with open(path, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == 1  # the summary matches the file


@pytest.mark.timeout(60)
def test_a_folder_that_holds_a_recording_is_refused(ctx, tmp_path):
    first = RecorderNode(tmp_path / "a.mcap", {"/px100/joint_states": JointState}, context=ctx)
    first.destroy_node()
    assert (tmp_path / "metadata.yaml").is_file()
    with pytest.raises(FileExistsError, match=r"holds another recording already \(a.mcap, metadata.yaml\)"):
        RecorderNode(tmp_path / "b.mcap", {"/px100/joint_states": JointState}, context=ctx)
    assert not (tmp_path / "b.mcap").exists()


@pytest.mark.timeout(60)
def test_a_deleted_file_ends_the_recording_and_every_message_counts_as_lost(ctx, tmp_path):
    import shutil

    folder = tmp_path / "bag"
    recorder = RecorderNode(folder / "bag_0.mcap", {"/px100/joint_states": JointState}, context=ctx)
    try:
        for k in range(4):
            recorder._on_message("/px100/joint_states", serialize_message(_joint_state(k)))
        recorder.flush()
        assert recorder.message_counts["/px100/joint_states"] == 4
        shutil.rmtree(folder)
        recorder._on_message("/px100/joint_states", serialize_message(_joint_state(5)))
        recorder.flush()  # the check at each flush notices
        assert recorder.failed and "deleted" in recorder.failed and recorder.finished
        recorder.close()
        assert recorder.lost_counts["/px100/joint_states"] == 5 and recorder.message_counts["/px100/joint_states"] == 0
        assert recorder.metadata_path is None and not folder.exists()
    finally:
        recorder.destroy_node()


@pytest.mark.timeout(60)
def test_log_time_is_the_sim_clock_under_the_fast_runner(ctx, tmp_path):
    path = tmp_path / "run.mcap"
    with fast_runner(ctx) as runner:
        recorder = runner.add(RecorderNode(path, {"/px100/dance/phase": String}, **runner.node_kwargs()))
        recorder._on_message("/px100/dance/phase", serialize_message(String(data="wave")))
    assert recorder.closed  # runner.shutdown() called on_shutdown()
    with open(path, "rb") as f:
        (message,) = [m for _, _, m in make_reader(f).iter_messages()]
    assert message.log_time == SIM_START_NS


@pytest.mark.timeout(60)
def test_bad_arguments_fail_before_the_file_is_created(ctx, tmp_path):
    path = tmp_path / "sub" / "run.mcap"
    with pytest.raises(ValueError, match=r"compression must be one of \['lz4', 'none', 'zstd'\]"):
        RecorderNode(path, context=ctx, compression="gzip")
    with pytest.raises(MessageDefinitionError, match="not a generated ROS 2 message class"):
        RecorderNode(path, {"/x": dict}, context=ctx)
    assert not Path(path).exists()
    assert set(DEFAULT_TOPICS) >= {"/px100/joint_states", "/tf", "/tf_static", "/end_eff_vel", "/vel_err"}


@pytest.mark.timeout(60)
def test_record_command_writes_a_file_for_the_duration(tmp_path, capsys):
    import argparse

    from xsarm_twist.commands import record

    parser = argparse.ArgumentParser(prog="xsarm-twist")
    record.add_parser(parser.add_subparsers())
    folder = tmp_path / "rec"
    args = parser.parse_args(["record", "--out", str(folder), "--duration", "5", "--wait", "0.3",
                              "--topics", "/px100/joint_states", "--meta", "profile=hardware", "--json"])
    assert args.run(args) == 1  # nothing was publishing: the file is written, and the command says so
    output = capsys.readouterr()
    assert '"/px100/joint_states": 0' in output.out
    assert "error: no messages received on /px100/joint_states" in output.err
    out = folder / "rec_0.mcap"
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "rec_0.mcap"]
    with open(out, "rb") as f:
        reader = make_reader(f)
        (meta,) = list(reader.iter_metadata())
        assert reader.get_summary() is not None  # finished: summary and footer written
    assert meta.metadata["profile"] == "hardware" and meta.metadata["topics"] == "/px100/joint_states"
    bad = parser.parse_args(["record", "--out", str(tmp_path / "other"), "--meta", "no-equals-sign"])
    assert bad.run(bad) == 2
    with pytest.raises(SystemExit):  # a second recording into the same folder is refused
        parser.parse_args(["record", "--out", str(folder)])
    assert "rec exists and is not empty; a recording needs a new folder" in capsys.readouterr().err


def test_record_command_learns_unknown_topic_types_from_the_graph():
    from xsarm_twist.ros.launch import resolve_topics

    class Graph:
        def get_topic_names_and_types(self):
            return [("/chatter", ["std_msgs/msg/String"]), ("/twin", ["std_msgs/msg/String", "std_msgs/msg/Bool"])]

    assert resolve_topics(Graph(), ["/tf", "/chatter"], DEFAULT_TOPICS) == {"/tf": TFMessage, "/chatter": String}
    with pytest.raises(ValueError, match="several types"):
        resolve_topics(Graph(), ["/twin"], DEFAULT_TOPICS)
    with pytest.raises(ValueError, match=r"cannot learn the type of \['/nowhere'\]"):
        resolve_topics(Graph(), ["/nowhere"], DEFAULT_TOPICS, timeout_s=0.0)


# ----------------------------------------------------------------------------- flush and signals
def _messages_in(path: Path) -> int:
    """Joint states readable in the file right now (0 while no chunk is complete)."""
    try:
        return len(read_recording(path, require=()).joint_states)
    except Exception:  # not yet an MCAP file with a complete chunk
        return 0


@pytest.mark.timeout(60)
def test_the_timer_flushes_when_messages_stop(ctx, tmp_path):
    # messages written, then silence: the last partial chunk must reach the file without a new
    # message and without close() (what a SIGKILL would leave)
    path = tmp_path / "run.mcap"
    recorder = RecorderNode(path, {"/px100/joint_states": JointState}, context=ctx, flush_period_s=0.2,
                            chunk_size=10 * 2**20)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(recorder)
    try:
        for k in range(5):
            recorder._on_message("/px100/joint_states", serialize_message(_joint_state(k)))
        assert _spin_until(executor, lambda: _messages_in(path) == 5, 20.0), _messages_in(path)
        rec = read_recording(path, require=("joint_states",))
        assert rec.truncated  # no footer yet: read up to the last complete chunk
        np.testing.assert_array_equal(rec.joint_states.position, [_joint_state(k).position for k in range(5)])
    finally:
        executor.remove_node(recorder)
        recorder.destroy_node()
    assert not read_recording(path, require=("joint_states",)).truncated  # destroy_node() finished it


def test_flush_period_is_checked(ctx, tmp_path):
    for bad in (0.0, -1.0, float("nan"), float("inf"), True):
        with pytest.raises(ValueError, match="flush_period_s must be a finite number > 0"):
            RecorderNode(tmp_path / "x.mcap", {"/px100/joint_states": JointState}, context=ctx, flush_period_s=bad)
    assert not (tmp_path / "x.mcap").exists()


def _record_process(out: Path, *extra: str, file_limit_kib: int | None = None):
    """``xsarm-twist record`` in a process of its own; ``file_limit_kib``: with ``ulimit -f`` (RLIMIT_FSIZE,
    the file size a full disk would allow: writes past it fail with EFBIG, as they fail with ENOSPC)."""
    from tests.ros.helpers import cli, local_dds_env, process

    cmd = cli("record", "--out", str(out), "--topics", "/px100/joint_states", *extra)
    if file_limit_kib is not None:
        cmd = ["bash", "-c", f'ulimit -f {int(file_limit_kib)} && exec "$@"', "bash", *cmd]
    return process(cmd,
                   {**local_dds_env(), "PYTHONPATH": str(Path(__file__).resolve().parents[2])})


def _positions_in(path: Path) -> list:
    try:
        return read_recording(path, require=()).joint_states.position.tolist()
    except Exception:  # not yet an MCAP file with a complete chunk
        return []


def _publish_joint_states(ctx, n: int, recorder_proc, path: Path):
    """Publish ``n`` distinct joint states (k = 1..n) once the recorder provably receives.

    Warm-up messages (k = 0) go out until one is in the file: DDS may drop what is published
    before both sides have matched. Then the file must come to end with the ``n`` messages,
    although nothing is published any more: only the recorder's flush timer can write them.
    Returns the publisher node (the caller destroys it) and the expected tail of positions.
    """
    pub_node = Node("recorder_signal_test_publisher", context=ctx)
    pub = pub_node.create_publisher(JointState, "/px100/joint_states", STATE_QOS)
    deadline = time.monotonic() + 40.0
    while not _positions_in(path) and time.monotonic() < deadline and recorder_proc.poll() is None:
        pub.publish(_joint_state(0))
        time.sleep(0.1)
    assert _positions_in(path), "the recorder never received"
    for k in range(1, n + 1):
        pub.publish(_joint_state(k))
        time.sleep(0.01)
    tail = [list(_joint_state(k).position) for k in range(1, n + 1)]
    while _positions_in(path)[-n:] != tail and time.monotonic() < deadline and recorder_proc.poll() is None:
        time.sleep(0.1)
    return pub_node, tail


@pytest.mark.timeout(90)
def test_sigkill_leaves_a_file_readable_up_to_the_last_flush(ctx, tmp_path):
    import os
    import signal

    folder = tmp_path / "killed"
    out = bag_file(folder)
    with _record_process(folder) as proc:
        node, tail = _publish_joint_states(ctx, 20, proc, out)
        try:
            before = _positions_in(out)
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        finally:
            node.destroy_node()
    rec = read_recording(out, require=("joint_states",))
    assert rec.truncated and f"truncated after {len(before)} messages" in rec.warnings[0]
    assert rec.joint_states.position.tolist() == before and before[-20:] == tail


@pytest.mark.timeout(120)
@pytest.mark.parametrize("signame", ["SIGHUP", "SIGQUIT", "SIGTERM"])
def test_every_catchable_signal_writes_the_footer(ctx, tmp_path, signame):
    import os
    import signal

    folder = tmp_path / signame
    out = bag_file(folder)
    with _record_process(folder) as proc:
        node, tail = _publish_joint_states(ctx, 10, proc, out)
        try:
            os.kill(proc.pid, getattr(signal, signame))
            output, _ = proc.communicate(timeout=30)
        finally:
            node.destroy_node()
    assert proc.returncode == 0, output
    assert "Traceback" not in output and "wrote" in output
    with open(out, "rb") as f:
        assert make_reader(f).get_summary() is not None  # summary and footer written
    rec = read_recording(out, require=("joint_states",))
    assert not rec.truncated and rec.joint_states.position.tolist()[-10:] == tail


@pytest.mark.timeout(120)
def test_a_full_disk_is_every_lost_message_counted_and_exit_1(ctx, tmp_path):
    # the file may grow to 64 KiB; ~2000 joint states of ~150 bytes do not fit (zstd: about 2.5:1)
    import json
    import os
    import signal

    folder = tmp_path / "full"
    out = bag_file(folder)
    n = 2000
    with _record_process(folder, "--json", file_limit_kib=64) as proc:
        node, _ = _publish_joint_states(ctx, 1, proc, out)
        try:
            pub = node.create_publisher(JointState, "/px100/joint_states", STATE_QOS)
            for k in range(n):
                m = _joint_state(k)
                m.position = [float(x) for x in np.random.default_rng(k).uniform(-1, 1, 5)]  # barely compressible
                pub.publish(m)
                if k % 20 == 0:
                    time.sleep(0.01)
            time.sleep(1.0)
            os.killpg(proc.pid, signal.SIGINT)
            output, _ = proc.communicate(timeout=30)
        finally:
            node.destroy_node()
    assert proc.returncode == 1, output
    report = json.loads(output[output.index("{"):output.rindex("}") + 1])
    written, lost = report["counts"]["/px100/joint_states"], report["lost"]["/px100/joint_states"]
    assert lost > 0 and report["lost_total"] == lost and "File too large" in report["errors"][0]
    line = next(x for x in output.splitlines() if "error: lost" in x)
    assert f"lost {lost} of {lost + written} messages (/px100/joint_states {lost})" in line
    assert os.path.getsize(out) <= 64 * 1024
    # the file is whole: its summary counts exactly what it holds, and so does metadata.yaml
    with open(out, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary().statistics.message_count == written
        assert sum(1 for _ in reader.iter_messages()) == written
    rec = read_recording(out, require=("joint_states",))
    assert not rec.truncated and len(rec.joint_states) == written
    from xsarm_twist.core.bag_metadata import read_bag_metadata

    assert read_bag_metadata(folder)["message_count"] == written


@pytest.mark.timeout(90)
def test_a_deleted_folder_is_noticed_and_exit_1(ctx, tmp_path):
    import shutil

    folder = tmp_path / "gone"
    out = bag_file(folder)
    with _record_process(folder) as proc:
        node, _ = _publish_joint_states(ctx, 5, proc, out)
        try:
            shutil.rmtree(folder)
            output, _ = proc.communicate(timeout=30)  # the recorder stops by itself
        finally:
            node.destroy_node()
    assert proc.returncode == 1, output
    assert f"{out} was deleted while recording" in output and "wrote" not in output
    assert not folder.exists()


@pytest.mark.timeout(90)
def test_duration_counts_from_the_first_message(ctx, tmp_path):
    # nothing is published for longer than the duration: a duration counted from the start would
    # end the recording before the first message
    import json

    folder = tmp_path / "late"
    with _record_process(folder, "--duration", "1", "--wait", "60", "--json") as proc:
        pub_node = Node("recorder_late_publisher", context=ctx)
        pub = pub_node.create_publisher(JointState, "/px100/joint_states", STATE_QOS)
        try:
            deadline = time.monotonic() + 40.0
            while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
                time.sleep(0.05)
            time.sleep(2.0)
            k = 0
            while proc.poll() is None and time.monotonic() < deadline:
                pub.publish(_joint_state(k))
                k += 1
                time.sleep(0.02)
            output, _ = proc.communicate(timeout=30)
        finally:
            pub_node.destroy_node()
    assert proc.returncode == 0, output
    report = json.loads(output[output.index("{"):output.rindex("}") + 1])
    assert report["counts"]["/px100/joint_states"] > 0 and report["duration_s"] >= 1.0


@pytest.mark.timeout(240)
def test_the_demo_says_when_its_recording_lost_messages(tmp_path):
    import subprocess

    from tests.ros.helpers import cli, local_dds_env

    # the demo's bag is about 250 kB: with 128 KiB allowed per file, the recording loses its tail
    cmd = ["bash", "-c", 'ulimit -f 128 && exec "$@"', "bash",
           *cli("demo", "--fast", "--no-report", "--out", str(tmp_path / "demo"))]
    import os

    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=200,
                          env={**os.environ, **local_dds_env(), "XSARM_TWIST_CACHE": "off"})
    assert proc.returncode == 1, proc.stderr[-2000:]
    line = next(x for x in proc.stderr.splitlines() if "the recording lost" in x)
    assert "File too large" in line and "/px100/joint_states" in line
    with open(tmp_path / "demo" / "run.mcap", "rb") as f:  # whole all the same: its summary counts what it holds
        reader = make_reader(f)
        assert reader.get_summary().statistics.message_count == sum(1 for _ in reader.iter_messages())


@pytest.mark.timeout(120)
def test_the_recorders_memory_does_not_grow_with_the_recording(ctx, tmp_path):
    # one chunk per flush on every topic, as a long run writes every 0.2 s; the Python heap of the
    # recorder after 300 and after 2300 chunks (the mcap Writer kept 1.3 kB per chunk: 2.6 MB here)
    import tracemalloc

    recorder = RecorderNode(tmp_path / "run.mcap", context=ctx)
    data = {t: serialize_message(cls()) for t, cls in recorder.topics.items()}
    try:
        def chunks(n):
            for _ in range(n):
                for topic, raw in data.items():
                    recorder._on_message(topic, raw)
                recorder.flush()

        tracemalloc.start()
        try:
            chunks(300)
            before = tracemalloc.take_snapshot()
            chunks(2000)
            after = tracemalloc.take_snapshot()
        finally:
            tracemalloc.stop()
        growth = sum(s.size_diff for s in after.compare_to(before, "filename"))
        assert growth < 20_000, growth  # measured: about 2 kB, whatever the number of chunks
    finally:
        recorder.destroy_node()
    with open(tmp_path / "run.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == 2300 * len(data)
    # at least one chunk per flush (a message callback also flushes once 0.2 s have passed), each indexed
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count >= 2300


@pytest.mark.timeout(60)
def test_dds_losses_and_incompatible_publishers_are_heard(ctx, tmp_path):
    from types import SimpleNamespace

    from rclpy.qos import QoSProfile, ReliabilityPolicy

    recorder = RecorderNode(tmp_path / "run.mcap", context=ctx)
    pub = Node("recorder_qos_publisher", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    try:
        # DDS's message-lost event (what the RMW reports) is counted per topic
        recorder._on_transport_lost("/px100/joint_states", SimpleNamespace(total_count_change=3))
        assert recorder.transport_lost_counts["/px100/joint_states"] == 3 and recorder.transport_lost == 3
        # a volatile publisher of the latched phase topic cannot match the recorder's transient-local
        # subscription: said, not silently missed
        pub.create_publisher(String, "/px100/dance/phase", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        executor.add_node(recorder)
        executor.add_node(pub)
        assert _spin_until(executor, lambda: "/px100/dance/phase" in recorder.incompatible, 10.0)
        assert recorder.incompatible["/px100/dance/phase"] == "DURABILITY"
    finally:
        executor.shutdown()
        pub.destroy_node()
        recorder.destroy_node()
