"""BagWriter: every message in the file or counted lost, a summary that matches the file, constant memory.

Read back with independent readers: the ``mcap`` package (indexed and linear), ``rosbags``, and a
plain scan of the records.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from xsarm_twist.core import bag_writer
from xsarm_twist.core.bag_writer import BagWriter

ROOT = Path(__file__).resolve().parents[2]


def cdr_string(text: str) -> bytes:
    """std_msgs/msg/String in little-endian CDR, written by hand (an independent encoder)."""
    data = text.encode() + b"\0"
    body = struct.pack("<I", len(data)) + data
    return b"\x00\x01\x00\x00" + body + b"\0" * (-len(body) % 4)


def _writer(path: Path, **kw) -> tuple[BagWriter, int]:
    w = BagWriter(path, metadata={"xsarm_twist": {"profile": "test"}}, **kw)
    sid = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data")
    return w, sid


def _scan(path: Path) -> tuple[list[Message], set[int]]:
    """Messages and the channel ids declared before them, record by record (no summary used)."""
    messages, declared = [], set()
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Channel):
                    declared.add(record.id)
                elif isinstance(record, Message):
                    assert record.channel_id in declared  # a channel record always comes first
                    messages.append(record)
        except EndOfFile:  # an unfinished file ends after its last chunk
            pass
    return messages, declared


def test_round_trip_read_by_mcap_and_rosbags(tmp_path):
    from rosbags.highlevel import AnyReader

    path = tmp_path / "run.mcap"
    w, sid = _writer(path, chunk_size=512)
    a = w.add_channel("/a", "cdr", sid, {"offered_qos_profiles": ""})
    texts = [f"message {k}" for k in range(300)]
    for k, text in enumerate(texts):
        if k == 150:  # a channel added while a chunk is open
            b = w.add_channel("/b", "cdr", sid)
        w.add_message(a if k < 150 else b, 1_000 + k, cdr_string(text), 1_000 + k, k)
    assert w.finish() and w.finish()  # idempotent
    assert (w.written, w.lost) == (300, 0)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 300 and summary.statistics.chunk_count == len(summary.chunk_indexes)
        assert summary.statistics.chunk_count > 10  # many chunks, each indexed
        assert (summary.statistics.message_start_time, summary.statistics.message_end_time) == (1_000, 1_299)
        assert [m.log_time for _, _, m in reader.iter_messages()] == list(range(1_000, 1_300))
        (meta,) = list(reader.iter_metadata())
        assert meta.metadata == {"profile": "test"}
    with AnyReader([path]) as reader:
        got = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()]
    assert got == texts
    messages, declared = _scan(path)
    assert len(messages) == 300 and declared == {a, b}


def test_a_failed_chunk_is_cut_off_counted_lost_and_its_channel_written_again(tmp_path, monkeypatch):
    path = tmp_path / "run.mcap"
    w, sid = _writer(path)
    a = w.add_channel("/a", "cdr", sid)
    real = bag_writer._write_all
    for k in range(5):
        w.add_message(a, k, cdr_string("x"), k)

    def partial_then_full(fd, data):  # half the chunk reaches the file, then the disk is full
        real(fd, data[: len(data) // 2])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(bag_writer, "_write_all", partial_then_full)
    size_before = os.path.getsize(path)
    assert not w.write_chunk()
    assert os.path.getsize(path) == size_before  # the half chunk is gone again
    assert (w.written, w.lost, w.lost_counts[a]) == (0, 5, 5)
    assert "No space left on device" in w.errors[0]
    monkeypatch.setattr(bag_writer, "_write_all", real)
    for k in range(5, 8):
        w.add_message(a, k, cdr_string("y"), k)
    assert w.write_chunk()
    messages, declared = _scan(path)  # no summary yet: the channel came with the chunk that was written
    assert [m.log_time for m in messages] == [5, 6, 7] and declared == {a}
    assert w.finish()
    with open(path, "rb") as f:
        stats = make_reader(f).get_summary().statistics
    assert (stats.message_count, stats.channel_message_counts, stats.chunk_count) == (3, {a: 3}, 1)


_LIMITED = textwrap.dedent("""
    import json, os, resource, sys
    sys.path.insert(0, sys.argv[1])
    from xsarm_twist.core.bag_writer import BagWriter
    limit = int(sys.argv[3])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))  # Python ignores SIGXFSZ: writes fail with EFBIG
    w = BagWriter(sys.argv[2], chunk_size=4096)
    sid = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data")
    ids = [w.add_channel(t, "cdr", sid) for t in ("/a", "/b")]
    n = 20000
    for k in range(n):
        w.add_message(ids[k % 2], 1000 + k, os.urandom(40), 1000 + k, k)
    finished = w.finish()
    print(json.dumps({"n": n, "finished": finished, "written": dict(w.written_counts), "lost": dict(w.lost_counts),
                      "errors": w.errors, "warnings": w.warnings}))
""")


@pytest.mark.timeout(60)
def test_a_file_size_limit_loses_whole_chunks_and_the_summary_still_matches(tmp_path):
    # RLIMIT_FSIZE stands in for a full disk: the same failed write, no root, no mount
    path = tmp_path / "run.mcap"
    limit = 200_000
    proc = subprocess.run([sys.executable, "-c", _LIMITED, str(ROOT), str(path), str(limit)], capture_output=True,
                          text=True, timeout=50)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    written = {int(k): v for k, v in r["written"].items()}
    lost = {int(k): v for k, v in r["lost"].items()}
    assert r["finished"] and sum(lost.values()) > 0
    assert sum(written.values()) + sum(lost.values()) == r["n"]  # every message accounted for
    assert {c: written.get(c, 0) + lost.get(c, 0) for c in (1, 2)} == {1: r["n"] // 2, 2: r["n"] // 2}
    assert "File too large" in r["errors"][0]
    assert os.path.getsize(path) <= limit
    with open(path, "rb") as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        indexed = sum(1 for _ in reader.iter_messages())
    messages, _ = _scan(path)
    assert stats.message_count == indexed == len(messages) == sum(written.values())
    assert dict(stats.channel_message_counts) == {c: n for c, n in written.items() if n}


def test_a_deleted_file_is_noticed_and_everything_counts_as_lost(tmp_path):
    path = tmp_path / "bag" / "run.mcap"
    w, sid = _writer(path)
    a = w.add_channel("/a", "cdr", sid)
    for k in range(4):
        w.add_message(a, k, cdr_string("x"), k)
    assert w.write_chunk() and w.check()
    w.add_message(a, 9, cdr_string("x"), 9)
    path.unlink()
    assert not w.check() and w.vanished and "deleted" in w.errors[0]
    w.add_message(a, 10, cdr_string("x"), 10)
    assert not w.finish()
    assert (w.written, w.lost) == (0, 6) and not path.exists()


def test_memory_does_not_grow_with_the_number_of_chunks(tmp_path):
    # one chunk per flush, as the recorder writes every 0.2 s: the chunk indexes go to a temporary
    # file, so the writer's own memory is the same after 500 and after 2500 chunks
    w, sid = _writer(tmp_path / "run.mcap")
    ids = [w.add_channel(f"/topic{k}", "cdr", sid) for k in range(12)]
    payload = cdr_string("x" * 100)

    def chunks(n, start):
        for k in range(start, start + n):
            for cid in ids:
                w.add_message(cid, k, payload, k)
            w.write_chunk()

    tracemalloc.start()
    try:
        chunks(500, 0)  # the bounded state (the last chunks kept for finish()) is full after these
        before = tracemalloc.take_snapshot().filter_traces([tracemalloc.Filter(True, bag_writer.__file__)])
        chunks(2000, 500)
        after = tracemalloc.take_snapshot().filter_traces([tracemalloc.Filter(True, bag_writer.__file__)])
    finally:
        tracemalloc.stop()
    growth = sum(s.size_diff for s in after.compare_to(before, "filename"))
    # mcap.Writer keeps a ChunkIndex object per chunk: 1.3 kB each with 12 channels, 2.6 MB here
    assert growth < 2000 * 8, growth
    assert w.finish()
    with open(tmp_path / "run.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) == 2500 and summary.statistics.message_count == 2500 * 12


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="compression must be one of"):
        BagWriter(tmp_path / "a.mcap", compression="gzip")
    with pytest.raises(ValueError, match="chunk_size must be an integer >= 1"):
        BagWriter(tmp_path / "a.mcap", chunk_size=0)
    assert not (tmp_path / "a.mcap").exists()
    (tmp_path / "b.mcap").write_bytes(b"old")
    with pytest.raises(FileExistsError):
        BagWriter(tmp_path / "b.mcap")
    assert (tmp_path / "b.mcap").read_bytes() == b"old"
    w, sid = _writer(tmp_path / "c.mcap")
    with pytest.raises(ValueError, match="unknown schema id 7"):
        w.add_channel("/x", "cdr", 7)
    with pytest.raises(KeyError, match="unknown channel id 3"):
        w.add_message(3, 0, b"", 0)
    assert w.finish()
