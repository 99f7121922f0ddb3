"""Reading recordings back: files written here with mcap + mcap_ros2 (no ROS, no recorder).

The files imitate both sources the reader must handle: ours (metadata ``xsarm_twist``, the monitor's
topics) and ``ros2 bag record -s mcap`` of the real Interbotix stack (fingers and gripper among
the joint states, only /px100/joint_states, /tf and /tf_static, a ``rosbag2`` metadata record).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.writer import Writer

from xsarm_twist.analysis.recording import RecordingError, read_recording
from xsarm_twist.ros.msgdefs import message_definition

ARM = ["waist", "shoulder", "elbow", "wrist_angle"]
REAL_JOINTS = ARM + ["gripper", "left_finger", "right_finger"]
T0_NS = 1_700_000_000_000_000_000
DT_NS = 10_000_000  # 100 Hz


def _stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _q(k: int) -> list[float]:
    """Joint positions of sample k [rad]: distinct per joint and per sample."""
    return [0.1 * (j + 1) * math.sin(0.05 * k + j) for j in range(len(REAL_JOINTS))]


def _qdot(k: int) -> list[float]:
    return [0.005 * (j + 1) * math.cos(0.05 * k + j) for j in range(len(REAL_JOINTS))]


def _tf(k: int) -> dict:
    ns = T0_NS + k * DT_NS
    return {"transforms": [{
        "header": {"stamp": _stamp(ns), "frame_id": "px100/base_link"},
        "child_frame_id": "px100/shoulder_link",
        "transform": {"translation": {"x": 0.0, "y": 0.0, "z": 0.0931 + 1e-3 * k},
                      "rotation": {"x": 0.0, "y": 0.0, "z": math.sin(0.01 * k), "w": math.cos(0.01 * k)}},
    }]}


def _twist(k: int, sign: float = 1.0) -> dict:
    # angular and linear distinct, so a swapped (v, ω) order cannot pass
    return {"angular": {"x": sign * k, "y": 2.0 * k, "z": 3.0 * k},
            "linear": {"x": -0.1 * k, "y": -0.2 * k, "z": -0.3 * k}}


def write_recording(path: Path, n: int = 200, *, chunk_size: int = 1024 * 1024, ours: bool = True,
                    joint_states: bool = True) -> dict:
    """Write a recording with ``n`` joint states; return what was written, for comparison."""
    w = Writer(str(path), chunk_size=chunk_size)
    schemas = {}

    def schema(type_name: str):
        if type_name not in schemas:
            schemas[type_name] = w.register_msgdef(type_name, message_definition(type_name))
        return schemas[type_name]

    if ours:
        w.add_metadata("xsarm_twist", {"profile": "hardware", "estimator": "log_midpoint"})
    else:
        w.add_metadata("rosbag2", {"ros_distro": "humble"})
    w.write_message("/tf_static", schema("tf2_msgs/msg/TFMessage"), {"transforms": [{
        "header": {"stamp": _stamp(T0_NS), "frame_id": "world"}, "child_frame_id": "px100/base_link",
        "transform": {"translation": {"x": 0.0, "y": 0.0, "z": 0.0}, "rotation": {"w": 1.0}}}]},
        log_time=T0_NS)
    for k in range(n):
        ns = T0_NS + k * DT_NS
        log = ns + 1_000_000  # received 1 ms after the stamp
        if joint_states:
            w.write_message("/px100/joint_states", schema("sensor_msgs/msg/JointState"), {
                "header": {"stamp": _stamp(ns), "frame_id": ""}, "name": REAL_JOINTS,
                "position": _q(k), "velocity": _qdot(k), "effort": []}, log_time=log, sequence=k)
        w.write_message("/tf", schema("tf2_msgs/msg/TFMessage"), _tf(k), log_time=log + 1000)
        if ours:
            w.write_message("/px100/twist/measured", schema("geometry_msgs/msg/TwistStamped"),
                            {"header": {"stamp": _stamp(ns), "frame_id": "world"}, "twist": _twist(k)},
                            log_time=log + 2000)
            w.write_message("/end_eff_vel", schema("geometry_msgs/msg/Twist"), _twist(k, -1.0), log_time=log + 2000)
            if k in (0, n // 2):
                w.write_message("/px100/dance/phase", schema("std_msgs/msg/String"),
                                {"data": "wave" if k == 0 else "done"}, log_time=log)
    w.finish()
    return {"n": n}


@pytest.fixture
def ours(tmp_path) -> Path:
    path = tmp_path / "run.mcap"
    write_recording(path)
    return path


def test_reads_our_recording_into_arrays(ours):
    rec = read_recording(ours)
    assert rec.profile == "ros2" and not rec.truncated and rec.warnings == []
    js = rec.joint_states
    assert len(js) == 200 and js.names == tuple(REAL_JOINTS)
    k = np.arange(200)
    np.testing.assert_array_equal(js.stamps_ns, T0_NS + k * DT_NS)
    np.testing.assert_array_equal(js.log_ns, T0_NS + k * DT_NS + 1_000_000)
    np.testing.assert_allclose(js.position, np.array([_q(i) for i in k]), rtol=0, atol=0)
    np.testing.assert_allclose(js.velocity, np.array([_qdot(i) for i in k]), rtol=0, atol=0)
    assert js.effort is None
    arm = js.select(list(reversed(ARM)))
    np.testing.assert_array_equal(arm.position[:, 0], js.position[:, js.index("wrist_angle")])
    assert arm.names == tuple(reversed(ARM)) and arm.velocity.shape == (200, 4)

    assert len(rec.tf) == 200 and len(rec.tf_static) == 1
    log, items = rec.tf[7]
    assert log == T0_NS + 7 * DT_NS + 1_001_000
    (item,) = items
    assert (item.parent, item.child, item.stamp_ns) == ("px100/base_link", "px100/shoulder_link", T0_NS + 7 * DT_NS)
    assert item.translation == pytest.approx((0.0, 0.0, 0.0931 + 7e-3), abs=1e-15)
    assert item.quaternion_xyzw == pytest.approx((0.0, 0.0, math.sin(0.07), math.cos(0.07)), abs=1e-15)
    assert rec.tf_static[0][1][0].child == "px100/base_link"

    assert rec.phases == [(T0_NS + 1_000_000, "wave"), (T0_NS + 100 * DT_NS + 1_000_000, "done")]
    measured = rec.monitor["measured"]
    assert measured.stamped and measured.frame_id == "world" and measured.V.shape == (200, 6)
    np.testing.assert_array_equal(measured.V[5], [5.0, 10.0, 15.0, -0.5, -1.0, -1.5])  # (ω, v)
    np.testing.assert_array_equal(measured.stamps_ns, js.stamps_ns)
    unstamped = rec.monitor["end_eff_vel"]
    assert not unstamped.stamped and unstamped.V[5, 0] == -5.0
    np.testing.assert_array_equal(unstamped.stamps_ns, unstamped.log_ns)
    assert set(rec.monitor) == {"measured", "end_eff_vel"}

    assert rec.metadata == {"profile": "hardware", "estimator": "log_midpoint"}
    assert rec.topics == {"/tf_static": 1, "/px100/joint_states": 200, "/tf": 200, "/px100/twist/measured": 200,
                          "/end_eff_vel": 200, "/px100/dance/phase": 2}
    assert rec.types["/px100/joint_states"] == "sensor_msgs/msg/JointState"
    assert rec.origin_ns == T0_NS and rec.end_ns == T0_NS + 199 * DT_NS + 1_002_000


def test_reads_a_ros2_bag_style_recording_of_the_real_stack(tmp_path):
    path = tmp_path / "bag_0.mcap"
    write_recording(path, n=50, ours=False)
    rec = read_recording(path)
    assert set(rec.topics) == {"/px100/joint_states", "/tf", "/tf_static"}
    assert rec.joint_states.names == tuple(REAL_JOINTS) and len(rec.joint_states) == 50
    assert rec.metadata == {} and rec.metadata_records["rosbag2"] == {"ros_distro": "humble"}
    assert rec.phases == [] and rec.monitor == {}
    with pytest.raises(RecordingError, match=r"bag_0\.mcap: no /px100/dance/phase messages"):
        read_recording(path, require=("joint_states", "phases"))


def test_joints_missing_from_some_messages_are_nan_and_absent_velocities_none(tmp_path):
    path = tmp_path / "sparse.mcap"
    w = Writer(str(path))
    s = w.register_msgdef("sensor_msgs/msg/JointState", message_definition("sensor_msgs/msg/JointState"))
    w.write_message("/px100/joint_states", s, {"name": ["waist", "shoulder"], "position": [1.0, 2.0]}, log_time=1)
    w.write_message("/px100/joint_states", s, {"name": ["shoulder", "elbow"], "position": [3.0, 4.0]}, log_time=2)
    w.finish()
    js = read_recording(path, require=("joint_states",)).joint_states
    assert js.names == ("waist", "shoulder", "elbow") and js.velocity is None
    np.testing.assert_array_equal(js.position, [[1.0, 2.0, np.nan], [np.nan, 3.0, 4.0]])
    with pytest.raises(KeyError, match=r"wrist_angle.*joints: \['waist', 'shoulder', 'elbow'\]"):
        js.select(["waist", "wrist_angle"])


def test_truncated_file_returns_what_was_readable(tmp_path):
    full = tmp_path / "full.mcap"
    write_recording(full, n=400, chunk_size=4096)  # many small chunks, as the recorder's periodic flush makes
    cut = tmp_path / "run.mcap"
    data = full.read_bytes()
    cut.write_bytes(data[: int(0.6 * len(data))])

    rec = read_recording(cut)
    assert rec.truncated
    assert rec.warnings[0].startswith(f"{cut}: truncated after ")
    assert "no summary/footer" in rec.warnings[0] and "kill -9" in rec.warnings[0]
    n = len(rec.joint_states)
    assert 100 < n < 400  # most of the complete chunks before the cut, not all of the file
    np.testing.assert_array_equal(rec.joint_states.position, np.array([_q(k) for k in range(n)]))
    assert len(rec.tf) >= n - 1


def test_truncated_file_without_required_topics_says_both(tmp_path):
    full = tmp_path / "full.mcap"
    write_recording(full, n=50)  # one chunk: cutting inside it leaves no message
    with open(full, "rb") as f:
        (chunk,) = make_reader(f).get_summary().chunk_indexes
    cut = tmp_path / "run.mcap"
    cut.write_bytes(full.read_bytes()[: chunk.chunk_start_offset + int(0.6 * chunk.chunk_length)])
    with pytest.raises(RecordingError, match=r"run\.mcap: truncated after 0 messages .*no /px100/joint_states messages"):
        read_recording(cut)


def test_damaged_chunk_is_skipped_and_reported(tmp_path):
    path = tmp_path / "run.mcap"
    write_recording(path, n=400, chunk_size=4096)
    with open(path, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) > 4
    victim = chunks[2]
    data = bytearray(path.read_bytes())
    middle = victim.chunk_start_offset + victim.chunk_length // 2
    data[middle:middle + 8] = bytes(b ^ 0xFF for b in data[middle:middle + 8])
    path.write_bytes(bytes(data))

    rec = read_recording(path)
    assert not rec.truncated
    assert any("damaged and was skipped" in w for w in rec.warnings)
    assert any("of the" in w and "messages the summary lists" in w for w in rec.warnings)
    assert 0 < 400 - len(rec.joint_states) < 100  # one chunk's worth lost, the rest read


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all\n", b"\x89PNG\r\n\x1a\n" + bytes(100)])
def test_non_mcap_file_is_named_in_the_error(tmp_path, content):
    path = tmp_path / "notes.mcap"
    path.write_bytes(content)
    with pytest.raises(RecordingError, match=r"notes\.mcap: not an MCAP file"):
        read_recording(path)


def test_missing_file(tmp_path):
    with pytest.raises(RecordingError, match=r"nothing\.mcap: no such file"):
        read_recording(tmp_path / "nothing.mcap")


def test_file_without_joint_states_lists_the_topics_present(tmp_path):
    path = tmp_path / "tf_only.mcap"
    write_recording(path, n=20, ours=False, joint_states=False)
    with pytest.raises(RecordingError) as info:
        read_recording(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: no /px100/joint_states messages")
    assert "topics present: /tf (20), /tf_static (1)" in msg


def test_joint_states_of_the_wrong_type_are_explained(tmp_path):
    path = tmp_path / "wrong.mcap"
    w = Writer(str(path))
    s = w.register_msgdef("std_msgs/msg/String", message_definition("std_msgs/msg/String"))
    w.write_message("/px100/joint_states", s, {"data": "hello"}, log_time=1)
    w.finish()
    with pytest.raises(RecordingError, match=r"has type std_msgs/msg/String, expected sensor_msgs/msg/JointState"):
        read_recording(path, require=("joint_states",))


def test_unknown_requirement_is_rejected(ours):
    with pytest.raises(ValueError, match=r"unknown names \['jointstates'\]; choose from"):
        read_recording(ours, require=("jointstates",))


@pytest.mark.timeout(60)
def test_reader_works_without_rclpy(ours):
    code = (
        "import sys; sys.modules['rclpy'] = None\n"
        "from xsarm_twist.analysis.recording import read_recording\n"
        f"rec = read_recording({str(ours)!r})\n"
        "assert 'rclpy' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
        "print(len(rec.joint_states))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=50)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "200"
