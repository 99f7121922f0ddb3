"""rosbag2 bag folders: metadata.yaml checked with an independent reader (rosbags' rosbag2 Reader).

rosbags opens a rosbag2 folder the way ``ros2 bag info``/``play`` do: metadata.yaml first, then
the storage files it lists, read with its own MCAP parser. What it reports (topics, types, QoS,
counts, start and duration) and the messages it deserializes with its own CDR decoder are the
oracle; the MCAP summary our module reads is never compared with itself.
"""

from __future__ import annotations

import datetime
import json
import math

import pytest
import yaml
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from tests.analysis.test_recording import DT_NS, T0_NS, write_recording
from xsarm_twist.core.bag_metadata import (
    BAG_VERSION,
    METADATA_FILE,
    BagError,
    read_bag_metadata,
    resolve_recordings,
    write_bag_metadata,
)


def test_folder_of_a_written_mcap_opens_in_rosbags(tmp_path):
    n = 50
    mcap = tmp_path / "rec.mcap"
    write_recording(mcap, n=n, ours=False)
    meta = write_bag_metadata(mcap)
    assert meta == tmp_path / METADATA_FILE
    info = read_bag_metadata(tmp_path)
    assert info["version"] == BAG_VERSION and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["rec.mcap"] and info["files"][0]["path"] == "rec.mcap"
    with Reader(tmp_path) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        types = {c.topic: c.msgtype for c in r.connections}
        seen: dict[str, int] = {}
        for conn, _t, _raw in r.messages():
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
        # 1 static transform, n joint states, n TF messages, as written
        assert counts == {"/tf_static": 1, "/px100/joint_states": n, "/tf": n} == seen
        assert types["/px100/joint_states"] == "sensor_msgs/msg/JointState"
        assert r.message_count == 2 * n + 1
        assert r.start_time == T0_NS  # the static transform's log time
        last = T0_NS + (n - 1) * DT_NS + 1_000_000 + 1000  # last TF log time
        assert r.duration == last - T0_NS + 1  # rosbags counts the end inclusively


def test_rewriting_replaces_the_file_atomically(tmp_path):
    mcap = tmp_path / "rec.mcap"
    write_recording(mcap, n=5, ours=False)
    write_bag_metadata(mcap)
    write_recording(mcap, n=9, ours=False)
    write_bag_metadata(mcap)
    assert read_bag_metadata(tmp_path)["message_count"] == 19
    assert sorted(p.name for p in tmp_path.iterdir()) == [METADATA_FILE, "rec.mcap"]


def test_a_folder_shared_with_other_recordings_is_left_alone(tmp_path):
    write_recording(tmp_path / "a.mcap", n=5)
    write_recording(tmp_path / "b.mcap", n=5)
    assert write_bag_metadata(tmp_path / "b.mcap") is None
    assert not (tmp_path / METADATA_FILE).exists()


def test_unfinished_file_is_an_error(tmp_path):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\0" * 40)
    with pytest.raises(BagError, match="x.mcap"):
        write_bag_metadata(bad)


def test_read_bag_metadata_errors(tmp_path):
    with pytest.raises(BagError, match="not a rosbag2 bag folder"):
        read_bag_metadata(tmp_path)
    (tmp_path / METADATA_FILE).write_text("just: [text\n")
    with pytest.raises(BagError, match="not valid YAML"):
        read_bag_metadata(tmp_path)
    (tmp_path / METADATA_FILE).write_text("other: 1\n")
    with pytest.raises(BagError, match="rosbag2_bagfile_information"):
        read_bag_metadata(tmp_path)


def test_resolve_recordings(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    write_recording(bag / "bag_0.mcap", n=5, ours=False)
    write_bag_metadata(bag / "bag_0.mcap")
    loose = tmp_path / "loose.mcap"
    write_recording(loose, n=5)
    got = resolve_recordings([bag, loose, bag / "bag_0.mcap"])
    assert [(g.mcap, g.bag) for g in got] == [(bag / "bag_0.mcap", bag), (loose, None), (bag / "bag_0.mcap", bag)]
    assert [g.label for g in got] == ["bag", "loose.mcap", "bag"]
    with pytest.raises(BagError, match="no such file or folder"):
        resolve_recordings([tmp_path / "nope"])
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagError, match="neither a rosbag2 bag folder"):
        resolve_recordings([empty])
    info = yaml.safe_load((bag / METADATA_FILE).read_text())
    info["rosbag2_bagfile_information"]["storage_identifier"] = "rosbag_v1"
    (bag / METADATA_FILE).write_text(yaml.safe_dump(info))
    with pytest.raises(BagError, match="storage 'rosbag_v1'; only 'mcap' and 'sqlite3' bags can be analysed"):
        resolve_recordings([bag])
    info["rosbag2_bagfile_information"].update(storage_identifier="mcap", compression_format="zstd",
                                               compression_mode="FILE")
    (bag / METADATA_FILE).write_text(yaml.safe_dump(info))
    with pytest.raises(BagError, match=r"compressed with 'zstd' \(FILE mode\); decompress it first"):
        resolve_recordings([bag])


def test_the_demo_folder_is_a_rosbag2_bag(demo_run):
    """The recorder's close writes metadata.yaml; rosbags opens the folder and decodes the messages."""
    summary = json.loads((demo_run / "summary.json").read_text())
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    with Reader(demo_run) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        assert counts == summary["run"]["counts"]
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
        # /tf_static is offered transient-local (latched), so ros2 bag play republishes it that way
        assert qos["/tf_static"] and qos["/tf_static"][0].durability.name == "TRANSIENT_LOCAL"
        assert all(qos[t] for t in counts)
        stamps = []
        for conn, _t, raw in r.messages(connections=[c for c in r.connections if c.topic == "/px100/joint_states"]):
            msg = typestore.deserialize_cdr(raw, conn.msgtype)
            stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)
            assert "waist" in msg.name
        assert len(stamps) == counts["/px100/joint_states"]
        # a --fast run's sim clock starts at the wall time of the run: a date of this century, not 1970
        start = datetime.datetime.fromtimestamp(r.start_time * 1e-9, datetime.timezone.utc)
        assert start.year >= 2024
        assert math.isclose(stamps[0], r.start_time * 1e-9, abs_tol=1.0)


def _write_rosbags_bag(folder, n: int = 60) -> None:
    """A bag as rosbag2 itself lays it out, written by rosbags' Writer (format 9, storage mcap)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = get_typestore(Stores.ROS2_HUMBLE)
    Time = ts.types["builtin_interfaces/msg/Time"]
    Header = ts.types["std_msgs/msg/Header"]
    JointState = ts.types["sensor_msgs/msg/JointState"]
    TFMessage = ts.types["tf2_msgs/msg/TFMessage"]
    Stamped = ts.types["geometry_msgs/msg/TransformStamped"]
    Transform = ts.types["geometry_msgs/msg/Transform"]
    Vector3 = ts.types["geometry_msgs/msg/Vector3"]
    Quaternion = ts.types["geometry_msgs/msg/Quaternion"]
    import numpy as np

    def tf(ns, parent, child, z):
        stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        return Stamped(header=Header(stamp=stamp, frame_id=parent), child_frame_id=child,
                       transform=Transform(translation=Vector3(x=0.0, y=0.0, z=z),
                                           rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))

    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        js = w.add_connection("/px100/joint_states", JointState.__msgtype__, typestore=ts)
        tfc = w.add_connection("/tf", TFMessage.__msgtype__, typestore=ts)
        for k in range(n):
            ns = T0_NS + k * DT_NS
            stamp = Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
            msg = JointState(header=Header(stamp=stamp, frame_id=""), name=["waist", "shoulder", "elbow",
                                                                            "wrist_angle"],
                             position=np.array([0.01 * k, 0.0, 0.0, 0.0]), velocity=np.zeros(0),
                             effort=np.zeros(0))
            w.write(js, ns, ts.serialize_cdr(msg, JointState.__msgtype__))
            w.write(tfc, ns, ts.serialize_cdr(TFMessage(transforms=[tf(ns, "world", "px100/base_link", 0.0)]),
                                              TFMessage.__msgtype__))


def test_a_bag_that_rosbag2_lays_out_is_read_through_its_folder(tmp_path):
    """What ``ros2 bag record -s mcap`` writes: a folder, metadata.yaml naming <folder>_0.mcap."""
    from xsarm_twist.analysis.recording import read_recording

    bag = tmp_path / "rosbag2_2026_12_16-09_00_00"
    _write_rosbags_bag(bag)
    info = read_bag_metadata(bag)
    assert info["storage_identifier"] == "mcap" and info["version"] == 9
    [inp] = resolve_recordings([bag])
    assert inp.mcap.parent == bag and inp.mcap.suffix == ".mcap" and inp.label == bag.name
    rec = read_recording(bag)
    assert len(rec.joint_states) == 60 and len(rec.tf) == 60
    assert rec.joint_states.position[5, 0] == pytest.approx(0.05)
