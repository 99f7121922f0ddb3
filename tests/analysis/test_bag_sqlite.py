"""sqlite3 bags (``.db3``, Humble's default storage) analyse to the same numbers as the MCAP of the same messages.

Two sqlite3 copies of the demo's bag: one converted by ``rosbags`` (Iron+ layout, with message
definitions), one written here with the standard library in Humble's exact layout (its
``CREATE TABLE`` statements; no message definitions) with a format-5 ``metadata.yaml``.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from tests.analysis.helpers import run_cli
from tests.analysis.test_analyze_cli import assert_same_numbers
from xsarm_twist.analysis.recording import RecordingError, read_recording

pytestmark = pytest.mark.timeout(180)

#: What differs between the two analyses by construction: where the recording is.
PLACE_KEYS = {"bag", "recording", "mcap", "file", "label", "source", "run"}


def _rosbags_sqlite(bag: Path, dst: Path) -> Path:
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    with Reader(bag) as reader, Writer(dst, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {}
        for c in reader.connections:
            if c.msgtype not in store.fielddefs:  # interbotix_xs_msgs: from the bag's own definition
                store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
            conns[c.id] = writer.add_connection(c.topic, c.msgtype, typestore=store,
                                                offered_qos_profiles=c.ext.offered_qos_profiles)
        for c, stamp, raw in reader.messages():
            writer.write(conns[c.id], stamp, raw)
    return dst


_HUMBLE_TABLES = (
    "CREATE TABLE schema(schema_version INTEGER PRIMARY KEY,ros_distro TEXT NOT NULL);",
    "CREATE TABLE metadata(id INTEGER PRIMARY KEY,metadata_version INTEGER NOT NULL,metadata TEXT NOT NULL);",
    "CREATE TABLE topics(id INTEGER PRIMARY KEY,name TEXT NOT NULL,type TEXT NOT NULL,"
    "serialization_format TEXT NOT NULL,offered_qos_profiles TEXT NOT NULL);",
    "CREATE TABLE messages(id INTEGER PRIMARY KEY,topic_id INTEGER NOT NULL,timestamp INTEGER NOT NULL, "
    "data BLOB NOT NULL);",
    "CREATE INDEX timestamp_idx ON messages (timestamp ASC);",
)


def _humble_sqlite(mcap_path: Path, dst: Path) -> Path:
    """The messages of an MCAP file in a bag folder as Humble's ros2 bag record writes it."""
    dst.mkdir()
    db_path = dst / f"{dst.name}_0.db3"
    db = sqlite3.connect(db_path)
    for statement in _HUMBLE_TABLES:
        db.execute(statement)
    db.execute("INSERT INTO schema VALUES (3, 'humble')")
    topics, counts = {}, {}
    start = end = None
    with open(mcap_path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic not in topics:
                topics[channel.topic] = (len(topics) + 1, schema.name)
                db.execute("INSERT INTO topics VALUES (?, ?, ?, 'cdr', ?)",
                           (topics[channel.topic][0], channel.topic, schema.name,
                            channel.metadata.get("offered_qos_profiles", "")))
            db.execute("INSERT INTO messages (topic_id, timestamp, data) VALUES (?, ?, ?)",
                       (topics[channel.topic][0], message.log_time, message.data))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            start = message.log_time if start is None else min(start, message.log_time)
            end = message.log_time if end is None else max(end, message.log_time)
    db.commit()
    db.close()
    info = {"version": 5, "storage_identifier": "sqlite3", "relative_file_paths": [db_path.name],
            "duration": {"nanoseconds": end - start}, "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(counts.values()),
            "topics_with_message_count": [
                {"topic_metadata": {"name": t, "type": ty, "serialization_format": "cdr", "offered_qos_profiles": ""},
                 "message_count": counts[t]} for t, (_, ty) in topics.items()],
            "compression_format": "", "compression_mode": ""}
    (dst / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}))
    return dst


def _strip_places(summary):
    if isinstance(summary, dict):
        return {k: _strip_places(v) for k, v in summary.items() if k not in PLACE_KEYS}
    if isinstance(summary, list):
        return [_strip_places(v) for v in summary]
    return summary


def _analyze(capsys, path: Path, out: Path, *extra) -> dict:
    code, stdout, err = run_cli(capsys, "analyze", path, "--out", out, "--no-report", "--json", *extra)
    assert code == 0, err
    return json.loads(stdout)


@pytest.fixture(scope="module")
def from_mcap(demo_run, tmp_path_factory):
    import subprocess
    import sys

    out = tmp_path_factory.mktemp("mcap-analysis")
    proc = subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "analyze", str(demo_run), "--out", str(out),
                           "--no-report", "--json"], capture_output=True, text=True, timeout=150)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


@pytest.mark.parametrize("layout", ["humble", "rosbags"])
def test_sqlite3_bag_gives_the_numbers_of_its_mcap(layout, demo_run, from_mcap, tmp_path, capsys):
    bag = (_humble_sqlite(demo_run / "run.mcap", tmp_path / "humble") if layout == "humble"
           else _rosbags_sqlite(demo_run, tmp_path / "converted"))
    assert [p.suffix for p in bag.iterdir() if p.name != "metadata.yaml"] == [".db3"]
    # sqlite3 storage has no place for the recorder's metadata record (profile, estimator, ...):
    # the profile is given, as a user of a Humble bag would
    ours = _analyze(capsys, bag, tmp_path / "out", "--profile", from_mcap["profile"])
    a, b = _strip_places(ours), _strip_places(from_mcap)
    assert set(a) == set(b), sorted(set(a) ^ set(b))
    differ = []
    for key in a:
        try:
            assert_same_numbers(a[key], b[key], key)
        except AssertionError as exc:
            differ.append(str(exc).splitlines()[0])
    assert not differ, differ
    assert ours["overall"]["samples"] > 150
    # the reader: same arrays, same phases (the first one included), same topics
    db3, mcap = read_recording(bag), read_recording(demo_run)
    assert db3.joint_states.position.tolist() == mcap.joint_states.position.tolist()
    assert db3.phases == mcap.phases and db3.topics == mcap.topics and not db3.truncated
    assert not list(bag.glob("*-wal")) and not list(bag.glob("*-shm"))  # opened read-only, immutable


def test_a_bare_db3_file_names_its_folder(demo_run, tmp_path, capsys):
    bag = _humble_sqlite(demo_run / "run.mcap", tmp_path / "humble")
    code, out, err = run_cli(capsys, "analyze", bag / "humble_0.db3", "--no-report")
    assert code == 1 and out == ""
    assert err.strip() == (f"xsarm-twist analyze: error: {bag / 'humble_0.db3'}: a rosbag2 sqlite3 storage file; "
                           f"give its bag folder instead: {bag}")


def test_a_db3_that_is_not_rosbag2_storage(tmp_path):
    path = tmp_path / "other.db3"
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE things(id INTEGER)")
    db.commit()
    db.close()
    with pytest.raises(RecordingError, match=r"other.db3: not rosbag2 sqlite3 storage \(no messages, topics table\)"):
        read_recording(path)
