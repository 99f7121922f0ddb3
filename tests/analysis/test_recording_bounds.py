"""Hostile chunks: decompression stays within the chunk's declared size and the global caps.

The attacks are the issue's: a few KB of zstd (or lz4) that expands to hundreds of MB. Files are
crafted here with the mcap writer and the zstandard / lz4 libraries: a good recording, with one
hostile chunk record spliced in before its second chunk. The oracles are independent of the code
under test: every good message is still read (the writer's count), and Python's allocation peak
(tracemalloc) stays far below the bomb's expanded size.
"""

from __future__ import annotations

import tracemalloc
import zlib

import lz4.frame
import pytest
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.reader import make_reader
from mcap.records import Chunk, Message

from tests.analysis.test_recording import write_recording
from xsarm_twist.analysis.recording import (
    MAX_CHUNK_BYTES,
    ChunkError,
    RecordingError,
    chunk_records,
    decompress_chunk,
    read_recording,
)

BOMB_BYTES = 256 * 2**20  # what a bomb expands to: 8x the per-chunk limit


def _chunk(compression: str, payload_size: int, declared: int | None = None, crc: bool = False) -> Chunk:
    zeros = bytes(payload_size)
    if compression == "zstd":
        # streamed compression: the frame does not carry its content size, as in the attack
        cctx = zstandard.ZstdCompressor(level=3, write_content_size=False)
        data = cctx.compress(zeros)
    elif compression == "lz4":
        data = lz4.frame.compress(zeros, store_size=False)
    else:
        data = zeros
    return Chunk(compression=compression, data=data, message_start_time=1, message_end_time=2,
                 uncompressed_crc=zlib.crc32(zeros) if crc else 0,
                 uncompressed_size=payload_size if declared is None else declared)


def _splice(tmp_path, hostile: Chunk, n: int = 300):
    """A good recording (several chunks) with ``hostile`` inserted before its second chunk."""
    good = tmp_path / "good.mcap"
    write_recording(good, n=n, chunk_size=4096)
    with open(good, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) > 3
    builder = RecordBuilder()
    hostile.write(builder)
    record = builder.end()
    data = good.read_bytes()
    at = chunks[1].chunk_start_offset
    path = tmp_path / "hostile.mcap"
    path.write_bytes(data[:at] + record + data[at:])
    return path, len(record)


def _read_with_peak(path, **kwargs):
    tracemalloc.start()
    try:
        rec = read_recording(path, **kwargs)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return rec, peak


@pytest.mark.timeout(120)
@pytest.mark.parametrize("compression", ["zstd", "lz4"])
@pytest.mark.parametrize("lie", [False, True], ids=["declared", "understated"])
def test_decompression_bomb_is_skipped_and_named(tmp_path, compression, lie):
    # declared honestly (256 MB > the cap: refused unread) or understated (declares 1000 bytes:
    # decompression stops one byte past it)
    hostile = _chunk(compression, BOMB_BYTES, declared=1000 if lie else None)
    path, size = _splice(tmp_path, hostile)
    assert size < 3 * 2**20  # kilobytes of zstd, ~1 MB of lz4: the attack is small on disk
    rec, peak = _read_with_peak(path)
    assert len(rec.joint_states) == 300  # every good message read
    (warning,) = [w for w in rec.warnings if "chunk 2" in w]
    assert warning.startswith(f"{path}: chunk 2 (1..2 ns, {compression}) is damaged and was skipped: ")
    if lie:
        assert "decompresses to more than the 1000 bytes it declares" in warning
    else:
        assert f"declares {BOMB_BYTES} uncompressed bytes, more than the limit of {MAX_CHUNK_BYTES}" in warning
    assert peak < 32 * 2**20  # far below the 256 MB the bomb expands to


def test_chunk_cap_is_a_parameter(tmp_path):
    path, _ = _splice(tmp_path, _chunk("zstd", 2**20, crc=True))
    rec = read_recording(path, max_chunk_bytes=2**19)
    assert any("more than the limit of 524288" in w for w in rec.warnings)


def test_zero_filled_chunk_within_the_cap_is_damage_not_a_million_records(tmp_path):
    # 4 MB of zeros with a correct CRC: opcode 0 is not a record a chunk may hold
    path, _ = _splice(tmp_path, _chunk("zstd", 4 * 2**20, crc=True))
    rec = read_recording(path)
    assert len(rec.joint_states) == 300
    assert any("opcode 0x00 at offset 0" in w for w in rec.warnings)


def test_total_decompressed_size_is_capped(tmp_path):
    path = tmp_path / "run.mcap"
    write_recording(path, n=400, chunk_size=4096)
    with pytest.raises(RecordingError, match=rf"^{path}: chunk \d+ .*more than 20000 bytes in all; reading stopped"):
        read_recording(path, max_total_bytes=20000)
    assert len(read_recording(path).joint_states) == 400


def _message_bytes(channel_id: int = 1, payload: bytes = b"abc") -> bytes:
    b = RecordBuilder()
    Message(channel_id=channel_id, sequence=0, log_time=1, publish_time=1, data=payload).write(b)
    return b.end()


def test_chunk_records_split_and_refuse_overruns():
    good = _message_bytes() + _message_bytes(payload=b"")
    (a, b) = chunk_records(good)
    assert a.data == b"abc" and b.data == b""
    with pytest.raises(ChunkError, match="at offset 34 is 22 bytes long, only 20 are left"):
        chunk_records(good[:-2])  # the last record claims more than there is
    with pytest.raises(ChunkError, match="stray bytes"):
        chunk_records(good + b"\x05\x00")
    short = bytearray(_message_bytes())
    short[1:9] = (5).to_bytes(8, "little")  # a message record of 5 bytes cannot hold its header
    with pytest.raises(ChunkError, match="damaged Message record at offset 0"):
        chunk_records(bytes(short[:14]))
    with pytest.raises(ChunkError, match="opcode 0x06"):  # an attachment is not allowed in a chunk
        chunk_records(b"\x06" + (0).to_bytes(8, "little"))


def test_decompress_chunk_checks_size_crc_and_compression():
    data = _message_bytes()
    ok = Chunk(compression="zstd", data=zstandard.compress(data), message_start_time=1, message_end_time=1,
               uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
    assert decompress_chunk(ok) == data
    lz = Chunk(compression="lz4", data=lz4.frame.compress(data), message_start_time=1, message_end_time=1,
               uncompressed_crc=0, uncompressed_size=len(data))
    assert decompress_chunk(lz) == data
    bad_crc = Chunk(**{**ok.__dict__, "uncompressed_crc": ok.uncompressed_crc ^ 1})
    with pytest.raises(ChunkError, match="CRC mismatch"):
        decompress_chunk(bad_crc)
    short = Chunk(**{**ok.__dict__, "uncompressed_size": len(data) + 10, "uncompressed_crc": 0})
    with pytest.raises(ChunkError, match="fewer than the"):
        decompress_chunk(short)
    with pytest.raises(ChunkError, match="unsupported compression 'brotli'"):
        decompress_chunk(Chunk(**{**ok.__dict__, "compression": "brotli"}))
    with pytest.raises(ChunkError, match="cannot decompress its zstd data"):
        decompress_chunk(Chunk(**{**ok.__dict__, "data": b"\x28\xb5\x2f\xfd garbage"}))
    huge = Chunk(**{**ok.__dict__, "uncompressed_size": 2**64 - 1})
    with pytest.raises(ChunkError, match="more than the limit"):
        decompress_chunk(huge)
