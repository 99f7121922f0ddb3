"""`read_recording` and bag folders against the hostile recordings of issue 19: names, phases,
schemas and metadata paths cost what their size allows, and no more.

Each file is crafted with the mcap writer (a good recording, plus the attack); the oracles are the
writer's own counts and the bounds' constants. Peak memory is Python's allocation peak
(tracemalloc) and time the process's CPU time (``resource``), both measured around the read.
"""

from __future__ import annotations

import resource
import struct
import tracemalloc

import pytest
import yaml
from mcap.writer import Writer as McapWriter
from mcap_ros2.writer import Writer

from tests.analysis.helpers import run_cli
from tests.analysis.test_recording import REAL_JOINTS, T0_NS, _stamp, _tf, write_recording
from xsarm_twist.analysis.recording import (
    MAX_OTHER_JOINT_NAMES,
    MAX_PHASE_NAME_CHARS,
    MAX_PHASES,
    read_recording,
)
from xsarm_twist.analysis.schemas import EXPECTED_FIELDS, MAX_SCHEMA_BYTES, definition_text, schema_problem
from xsarm_twist.core.bag_metadata import METADATA_FILE, BagError, resolve_recordings, write_bag_metadata
from xsarm_twist.ros.msgdefs import message_definition

pytestmark = pytest.mark.timeout(120)
MB = 2**20


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def read_measured(path, **kwargs):
    """(recording, peak Python allocation [bytes], CPU time [s]) of one read."""
    tracemalloc.start()
    cpu = _cpu_s()
    try:
        rec = read_recording(path, **kwargs)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return rec, peak, _cpu_s() - cpu


def _cdr(payload: bytes) -> bytes:
    return b"\x00\x01\x00\x00" + payload  # little-endian CDR encapsulation header


def test_never_seen_joint_names_cost_columns_only_up_to_the_cap(tmp_path):
    """Issue 19: 40 new names per joint state (a 455 KB file) asked for three arrays of 6.3 GiB."""
    path = tmp_path / "names.mcap"
    w = Writer(str(path))
    js = w.register_msgdef("sensor_msgs/msg/JointState", message_definition("sensor_msgs/msg/JointState"))
    tf = w.register_msgdef("tf2_msgs/msg/TFMessage", message_definition("tf2_msgs/msg/TFMessage"))
    n = 1000
    for k in range(n):
        names = REAL_JOINTS + [f"j{k}_{i}" for i in range(40)]
        w.write_message("/px100/joint_states", js, {
            "header": {"stamp": _stamp(T0_NS + k), "frame_id": ""}, "name": names,
            "position": [0.1] * len(names), "velocity": [0.0] * len(names), "effort": [0.0] * len(names)},
            log_time=T0_NS + k)
        w.write_message("/tf", tf, _tf(k), log_time=T0_NS + k)
    w.finish()
    assert path.stat().st_size < 2 * MB
    rec, peak, _ = read_measured(path)
    js = rec.joint_states
    assert len(js) == n and js.names[:7] == tuple(REAL_JOINTS)
    assert len(js.names) == 7 + MAX_OTHER_JOINT_NAMES
    assert js.position.shape == (n, 7 + MAX_OTHER_JOINT_NAMES)
    assert (js.position[:, :7] == 0.1).all()
    assert any("MAX_OTHER_JOINT_NAMES" in w for w in rec.warnings)
    assert peak < 64 * MB  # the arrays are 1000 × 23 floats; the rest is the decoded messages


def test_the_arm_keeps_its_columns_whatever_comes_first(tmp_path):
    path = tmp_path / "names_first.mcap"
    w = Writer(str(path))
    js = w.register_msgdef("sensor_msgs/msg/JointState", message_definition("sensor_msgs/msg/JointState"))
    tf = w.register_msgdef("tf2_msgs/msg/TFMessage", message_definition("tf2_msgs/msg/TFMessage"))
    junk = [f"junk{i}" for i in range(100)]
    w.write_message("/px100/joint_states", js, {"header": {"stamp": _stamp(T0_NS)}, "name": junk,
                                                "position": [0.0] * 100}, log_time=T0_NS)
    for k in range(1, 4):
        w.write_message("/px100/joint_states", js, {"header": {"stamp": _stamp(T0_NS + k)}, "name": REAL_JOINTS,
                                                    "position": [0.5] * 7}, log_time=T0_NS + k)
        w.write_message("/tf", tf, _tf(k), log_time=T0_NS + k)
    w.finish()
    rec = read_recording(path)
    assert (rec.joint_states.select(REAL_JOINTS).position[1:] == 0.5).all()


def _phase_file(path, phases):
    w = Writer(str(path))
    js = w.register_msgdef("sensor_msgs/msg/JointState", message_definition("sensor_msgs/msg/JointState"))
    tf = w.register_msgdef("tf2_msgs/msg/TFMessage", message_definition("tf2_msgs/msg/TFMessage"))
    ph = w.register_msgdef("std_msgs/msg/String", message_definition("std_msgs/msg/String"))
    for k in range(3):
        w.write_message("/px100/joint_states", js, {"header": {"stamp": _stamp(T0_NS + k)}, "name": REAL_JOINTS,
                                                    "position": [0.0] * 7}, log_time=T0_NS + k)
        w.write_message("/tf", tf, _tf(k), log_time=T0_NS + k)
    for i, name in enumerate(phases):
        w.write_message("/px100/dance/phase", ph, {"data": name}, log_time=T0_NS + 10 + i)
    w.finish()


def test_a_megabyte_phase_name_is_cut_with_a_note(tmp_path):
    path = tmp_path / "long_phase.mcap"
    _phase_file(path, ["x" * 1_000_000, "end"])
    rec, peak, cpu = read_measured(path)
    assert [len(n) for _, n in rec.phases] == [MAX_PHASE_NAME_CHARS, 3]
    assert rec.phases[0][1].endswith("…")
    assert any("MAX_PHASE_NAME_CHARS" in w for w in rec.warnings)
    assert peak < 32 * MB and cpu < 10.0


def test_twenty_thousand_phases_keep_the_first_thousand(tmp_path):
    path = tmp_path / "many_phases.mcap"
    _phase_file(path, [f"p{i}" for i in range(20_000)])
    rec, peak, cpu = read_measured(path)
    assert len(rec.phases) == MAX_PHASES and rec.phases[-1][1] == f"p{MAX_PHASES - 1}"
    assert any("MAX_PHASES" in w for w in rec.warnings)
    assert peak < 64 * MB and cpu < 20.0


def _with_hostile_channel(path, topic, schema_name, schema_text: bytes, payload: bytes, count: int = 1):
    """A good recording, then a second channel on ``topic`` with its own schema and messages."""
    good = path.with_name("good_" + path.name)
    write_recording(good, n=50)
    from mcap.reader import make_reader

    w = McapWriter(open(path, "wb"))
    w.start(profile="ros2", library="test")
    ids = {}
    with open(good, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for sid, s in summary.schemas.items():
            ids[sid] = w.register_schema(s.name, s.encoding, s.data)
        chans = {cid: w.register_channel(c.topic, c.message_encoding, ids[c.schema_id], c.metadata)
                 for cid, c in summary.channels.items()}
        for _, channel, message in reader.iter_messages():
            w.add_message(chans[channel.id], message.log_time, message.data, message.publish_time)
    sid = w.register_schema(schema_name, "ros2msg", schema_text)
    cid = w.register_channel(topic, "cdr", sid)
    for i in range(count):
        w.add_message(cid, T0_NS + 5 + i, payload, T0_NS + 5 + i)
    w.finish()
    return path


def test_a_phase_channel_whose_schema_defines_two_million_structs_is_not_decoded(tmp_path):
    """Issue 19: a 2 MB message on a second phase channel, its schema named std_msgs/msg/String
    but defining an array of 1-byte structs, was decoded as 2 million objects."""
    text = b"Foo[] data\n" + b"=" * 80 + b"\nMSG: pkg/Foo\nuint8 x\n"
    payload = _cdr(struct.pack("<I", 2_000_000) + bytes(2_000_000))
    path = _with_hostile_channel(tmp_path / "structs.mcap", "/px100/dance/phase", "std_msgs/msg/String", text,
                                 payload, count=3)
    rec, peak, cpu = read_measured(path)
    assert [n for _, n in rec.phases] == ["wave", "done"]  # the honest channel
    assert any("another channel on it was not read" in w and "String" in w for w in rec.warnings)
    assert peak < 64 * MB and cpu < 10.0


def test_a_schema_of_100000_fields_is_refused_by_its_size(tmp_path):
    text = "".join(f"float64 f{i}\n" for i in range(100_000)).encode()
    path = _with_hostile_channel(tmp_path / "fields.mcap", "/px100/joint_states", "sensor_msgs/msg/JointState",
                                 text, _cdr(bytes(8)))
    rec, peak, cpu = read_measured(path)
    assert len(rec.joint_states) == 50
    assert any(f"{MAX_SCHEMA_BYTES}" in w for w in rec.warnings)
    assert cpu < 10.0
    # the check itself is linear: a schema at the cap costs about what its bytes do
    cpu0 = _cpu_s()
    for _ in range(20):
        schema_problem("sensor_msgs/msg/JointState", text[:MAX_SCHEMA_BYTES])
    assert _cpu_s() - cpu0 < 5.0


def test_a_second_channel_of_another_type_on_joint_states_is_named_as_such(tmp_path):
    """Issue 19: analyze said /px100/joint_states 'was not read' although 1 152 joint states were."""
    path = _with_hostile_channel(tmp_path / "second.mcap", "/px100/joint_states", "std_msgs/msg/String",
                                 b"string data\n", _cdr(struct.pack("<I", 3) + b"hi\x00"))
    rec = read_recording(path)
    assert len(rec.joint_states) == 50
    [note] = [w for w in rec.warnings if "/px100/joint_states" in w]
    assert "another channel on it was not read" in note and "50 messages of the expected type were" in note
    assert "was not read:" not in note


def test_every_shipped_definition_passes_the_schema_check():
    for name in ("sensor_msgs/msg/JointState", "tf2_msgs/msg/TFMessage", "std_msgs/msg/String",
                 "std_msgs/msg/Float64", "geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped",
                 "geometry_msgs/msg/Vector3Stamped"):
        assert schema_problem(name, message_definition(name).encode()) is None, name
    assert "fields" in schema_problem("std_msgs/msg/String", b"int32 data\n")


def test_written_definitions_decode_what_rclpy_serialises():
    """A Humble sqlite3 bag keeps no definitions, and no type store knows interbotix_xs_msgs: the
    reader writes the definition from its field table, and it must decode rclpy's own bytes."""
    from interbotix_xs_msgs.msg import JointGroupCommand
    from mcap.records import Schema
    from mcap_ros2.decoder import DecoderFactory
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    for name in EXPECTED_FIELDS:
        text = definition_text(name)
        assert text and schema_problem(name, text.encode()) is None, name
    assert definition_text("std_msgs/msg/Int8") == ""
    cases = [(JointGroupCommand(name="arm", cmd=[0.5, -1.0, 0.25, 0.0]), "interbotix_xs_msgs/msg/JointGroupCommand"),
             (JointState(name=["waist"], position=[0.125]), "sensor_msgs/msg/JointState")]
    for i, (msg, name) in enumerate(cases, start=1):
        schema = Schema(id=i, name=name, encoding="ros2msg", data=definition_text(name).encode())
        decoded = DecoderFactory().decoder_for("cdr", schema)(serialize_message(msg))
        if name.endswith("JointGroupCommand"):
            assert decoded.name == "arm" and list(decoded.cmd) == [0.5, -1.0, 0.25, 0.0]
        else:
            assert list(decoded.name) == ["waist"] and list(decoded.position) == [0.125]


# ------------------------------------------------------------------------------ bag metadata
def _bag(tmp_path, rels):
    bag = tmp_path / "bag"
    bag.mkdir()
    write_recording(bag / "run.mcap", n=20)
    write_bag_metadata(bag / "run.mcap")
    meta = bag / METADATA_FILE
    info = yaml.safe_load(meta.read_text())
    info["rosbag2_bagfile_information"]["relative_file_paths"] = rels
    meta.write_text(yaml.safe_dump(info))
    return bag


@pytest.mark.parametrize("rels, match", [
    (["/etc/shadow"], "leaves the bag folder"),
    (["../other/run.mcap"], "leaves the bag folder"),
    (["run.mcap"] * 200, "listed twice"),
    (5, "must be a list"),
    ([None], "must be a non-empty file name"),
    ([123], "must be a non-empty file name"),
    ([["x"]], "must be a non-empty file name"),
    (["run.mcap"] * 1001, "MAX_BAG_FILES"),
])
def test_bag_metadata_paths_stay_in_the_folder_and_bad_types_are_one_line(tmp_path, capsys, rels, match):
    other = tmp_path / "other"
    other.mkdir()
    write_recording(other / "run.mcap", n=20)
    bag = _bag(tmp_path, rels)
    with pytest.raises(BagError, match=match):
        resolve_recordings([bag])
    code, out, err = run_cli(capsys, "analyze", bag, "--no-report")
    assert code == 1 and out == "" and len(err.strip().splitlines()) == 1 and match in err
    assert not (other / "analysis").exists() and not (bag / "analysis").exists()


def test_a_symlink_out_of_the_bag_is_refused(tmp_path):
    bag = _bag(tmp_path, ["link.mcap"])
    outside = tmp_path / "outside.mcap"
    write_recording(outside, n=20)
    (bag / "link.mcap").symlink_to(outside)
    with pytest.raises(BagError, match="resolves outside the bag folder"):
        resolve_recordings([bag])


def test_the_default_output_is_beside_the_bag_it_analyses(tmp_path):
    from xsarm_twist.commands.analyze import _default_out

    bag = _bag(tmp_path, ["sub/run.mcap"])
    (bag / "sub").mkdir()
    (bag / "run.mcap").rename(bag / "sub" / "run.mcap")
    inputs = resolve_recordings([bag])
    assert [i.mcap for i in inputs] == [bag / "sub" / "run.mcap"]
    assert _default_out(inputs) == bag / "analysis"
