"""Write one MCAP storage file of a rosbag2 bag folder, accounting for every message (no ROS).

:class:`BagWriter` writes the file as ``ros2 bag record -s mcap`` does (MCAP ``ros2`` profile,
compressed chunks, message indexes after each chunk, a summary with schemas, channels,
statistics, chunk and metadata indexes), with three properties a long recording needs:

- **Every message is accounted for.** A chunk goes to the file in one piece, or not at all: when
  its write fails (full disk, ``RLIMIT_FSIZE``, an I/O error), the file is truncated back to the end
  of the last chunk that was written, and each message of the failed chunk is counted as lost, per
  channel (:attr:`BagWriter.lost_counts`). The statistics of the summary count only the messages
  in the file. If the summary itself does not fit, whole chunks are dropped from the end (their
  messages counted as lost) until it does (at most :data:`MAX_DROPPED_CHUNKS`); if it still does
  not, the file ends after its last complete chunk, without a summary, and
  :attr:`BagWriter.finished` is False (:mod:`xsarm_twist.analysis.recording` reads such a file).
- **A vanished file is noticed.** :meth:`BagWriter.check` compares the path with the open file
  (device and inode); a deleted file or folder makes every message written so far lost, and
  the writer stops (:attr:`BagWriter.vanished`).
- **Constant memory.** The chunk indexes that the summary repeats are serialized into an unlinked
  temporary file as each chunk is written (about 100 bytes per chunk), not kept as objects: the
  writer's memory does not grow with the length of the recording. If that temporary file cannot
  be written, the summary is written without chunk indexes (readers then scan the file, which the
  MCAP format allows) and :attr:`BagWriter.warnings` says so.

Schema and channel records go into the first chunk written after they are added (and into the next
one again if that chunk's write fails), so a file cut short still names every channel it uses.
"""

from __future__ import annotations

import collections
import os
import struct
import tempfile
import zlib
from pathlib import Path

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

__all__ = ["BagWriter", "COMPRESSIONS", "MAX_DROPPED_CHUNKS"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
#: Chunk compressions: the name written into each chunk record.
COMPRESSIONS = ("zstd", "lz4", "none")
#: Most chunks :meth:`BagWriter.finish` drops from the end of the file to make room for the summary.
MAX_DROPPED_CHUNKS = 64


def _compress(name: str, data: bytes) -> tuple[str, bytes]:
    if name == "zstd":
        import zstandard

        return "zstd", zstandard.ZstdCompressor().compress(data)
    if name == "lz4":
        import lz4.frame

        return "lz4", lz4.frame.compress(data)
    return "", data


def _write_all(fd: int, data: bytes | memoryview) -> None:
    view = memoryview(data)
    while view:
        n = os.write(fd, view)
        if n <= 0:  # pragma: no cover - os.write raises rather than returning 0 on a regular file
            raise OSError("write returned 0 bytes")
        view = view[n:]


class BagWriter:
    """One MCAP file, written chunk by chunk, with exact counts of what is in it and what was lost.

    Args:
        path: The ``.mcap`` file to create; it must not exist (its folder is created).
        profile: MCAP profile (``ros2``).
        library: The writer's name in the header.
        compression: ``"zstd"``, ``"lz4"`` or ``"none"``.
        chunk_size: Uncompressed bytes of records per chunk before it is written.
        metadata: MCAP metadata records ``{name: {key: value}}`` written after the header.

    Raises:
        ValueError: Unknown compression or a chunk size < 1.
        FileExistsError: ``path`` exists.
        OSError: The file cannot be created or its header written.
    """

    def __init__(self, path: str | Path, *, profile: str = "ros2", library: str = "xsarm_twist",
                 compression: str = "zstd", chunk_size: int = 256 * 1024,
                 metadata: dict[str, dict[str, str]] | None = None):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}, got {compression!r}")
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise ValueError(f"chunk_size must be an integer >= 1 [bytes], got {chunk_size!r}")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        st = os.fstat(self._fd)
        self._identity = (st.st_dev, st.st_ino)
        self._compression = compression
        self._chunk_size = chunk_size
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._pending: list[Schema | Channel] = []  # not yet in a written chunk
        self._chunk = RecordBuilder()
        self._chunk_messages: dict[int, list[tuple[int, int]]] = {}  # channel -> [(log_time, offset)]
        self._chunk_times: tuple[int, int] | None = None
        #: Messages in the file, per channel id (what the summary's statistics say).
        self.written_counts: dict[int, int] = collections.defaultdict(int)
        #: Messages that were given to the writer but are not in the file, per channel id.
        self.lost_counts: dict[int, int] = collections.defaultdict(int)
        #: The first error of each kind, as one line each (write, summary, index spill).
        self.errors: list[str] = []
        #: Conditions that cost no message but are worth saying.
        self.warnings: list[str] = []
        self.vanished = False
        self.finished = False
        self.closed = False
        self._time_range: tuple[int, int] | None = None
        self._chunk_count = 0
        # the last chunks' (start offset, {channel: messages}, time range before it) for finish()
        self._recent: collections.deque = collections.deque(maxlen=MAX_DROPPED_CHUNKS)
        self._metadata_indexes: list[MetadataIndex] = []
        self._spill = None
        self._spill_count = 0
        try:
            self._spill = tempfile.TemporaryFile(prefix="xsarm_twist-chunk-index-")
        except OSError as exc:
            self.warnings.append(f"no temporary file for the chunk indexes ({exc}); the summary will have none")
        try:
            head = RecordBuilder()
            head.write(MCAP_MAGIC)
            Header(profile=profile, library=library).write(head)
            _write_all(self._fd, head.end())
            for name, data in (metadata or {}).items():
                rb = RecordBuilder()
                Metadata(name=str(name), metadata={str(k): str(v) for k, v in data.items()}).write(rb)
                blob = rb.end()
                offset = os.lseek(self._fd, 0, os.SEEK_CUR)
                _write_all(self._fd, blob)
                self._metadata_indexes.append(MetadataIndex(offset=offset, length=len(blob), name=str(name)))
        except OSError:
            os.close(self._fd)
            self.closed = True
            raise
        self._good_end = os.lseek(self._fd, 0, os.SEEK_CUR)

    # ------------------------------------------------------------------ records
    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema; return its id (written with the next chunk)."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._add_pending(schema)
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: dict[str, str] | None = None) -> int:
        """Register a channel; return its id (written with the next chunk)."""
        if schema_id not in self._schemas:
            raise ValueError(f"unknown schema id {schema_id} for channel {topic!r}")
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=dict(metadata or {}))
        self._channels[channel.id] = channel
        self._add_pending(channel)
        return channel.id

    def _add_pending(self, record) -> None:
        self._pending.append(record)
        if self._chunk.count:  # a chunk is open: its later messages may use the record
            record.write(self._chunk)

    @property
    def channels(self) -> dict[int, Channel]:
        return dict(self._channels)

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """Add one message to the open chunk; a full chunk is written. After the file vanished or
        the writer finished, the message is counted as lost.

        Raises:
            KeyError: Unknown channel id.
        """
        if channel_id not in self._channels:
            raise KeyError(f"unknown channel id {channel_id}")
        if self.vanished or self.closed:
            self.lost_counts[channel_id] += 1
            return
        if not self._chunk.count:
            for record in self._pending:
                record.write(self._chunk)
        self._chunk_messages.setdefault(channel_id, []).append((log_time, self._chunk.count))
        Message(channel_id=channel_id, sequence=sequence, log_time=log_time, publish_time=publish_time,
                data=data).write(self._chunk)
        lo, hi = self._chunk_times or (log_time, log_time)
        self._chunk_times = (min(lo, log_time), max(hi, log_time))
        if self._chunk.count >= self._chunk_size:
            self.write_chunk()

    def write_chunk(self) -> bool:
        """Write the open chunk now (if it holds messages). Returns False if it could not be written:
        its messages are then counted as lost and the file ends after the last written chunk."""
        if not self._chunk_messages:
            return True
        data = self._chunk.end()
        messages, self._chunk_messages = self._chunk_messages, {}
        times, self._chunk_times = self._chunk_times, None
        if self.vanished or self.closed:
            for cid, rows in messages.items():
                self.lost_counts[cid] += len(rows)
            return False
        compression, compressed = _compress(self._compression, data)
        rb = RecordBuilder()
        Chunk(compression=compression, data=compressed, message_start_time=times[0], message_end_time=times[1],
              uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data)).write(rb)
        chunk_length = rb.count
        index_start = self._good_end + chunk_length
        offsets = {}
        for cid, rows in messages.items():
            offsets[cid] = index_start + (rb.count - chunk_length)
            MessageIndex(channel_id=cid, records=rows).write(rb)
        blob = rb.end()
        try:
            _write_all(self._fd, blob)
        except OSError as exc:
            self._rollback(f"cannot write to {self.path}: {exc}")
            for cid, rows in messages.items():
                self.lost_counts[cid] += len(rows)
            return False
        index = ChunkIndex(message_start_time=times[0], message_end_time=times[1], chunk_start_offset=self._good_end,
                           chunk_length=chunk_length, message_index_offsets=offsets,
                           message_index_length=len(blob) - chunk_length, compression=compression,
                           compressed_size=len(compressed), uncompressed_size=len(data))
        counts = {cid: len(rows) for cid, rows in messages.items()}
        self._recent.append((self._good_end, counts, self._time_range, list(self._pending)))
        self._good_end += len(blob)
        self._pending.clear()
        self._chunk_count += 1
        for cid, n in counts.items():
            self.written_counts[cid] += n
        lo, hi = self._time_range or times
        self._time_range = (min(lo, times[0]), max(hi, times[1]))
        self._spill_index(index)
        return True

    def _spill_index(self, index: ChunkIndex) -> None:
        if self._spill is None:
            return
        rb = RecordBuilder()
        index.write(rb)
        try:
            self._spill.write(rb.end())
            self._spill_count += 1
        except OSError as exc:
            self.warnings.append(f"cannot keep the chunk indexes ({exc}); the summary will have none")
            self._spill.close()
            self._spill = None

    def _rollback(self, error: str) -> None:
        """Cut the file back to the end of the last written chunk after a failed write."""
        if not any(e.split(":")[0] == error.split(":")[0] for e in self.errors):
            self.errors.append(error)
        try:
            os.ftruncate(self._fd, self._good_end)
            os.lseek(self._fd, self._good_end, os.SEEK_SET)
        except OSError as exc:  # pragma: no cover - truncating to a smaller size needs no space
            self.errors.append(f"cannot truncate {self.path} after a failed write: {exc}")

    # ------------------------------------------------------------------ checks
    def check(self) -> bool:
        """True while the file is still at its path; else mark it vanished: everything written to it
        so far is lost, and the writer stops."""
        if self.vanished or self.closed:
            return not self.vanished
        try:
            st = os.stat(self.path)
            alive = (st.st_dev, st.st_ino) == self._identity
        except OSError:
            alive = False
        if not alive:
            self.vanished = True
            self.errors.append(f"{self.path} was deleted (or replaced) while recording")
            for cid, n in self.written_counts.items():
                self.lost_counts[cid] += n
            self.written_counts.clear()
            for cid, rows in self._chunk_messages.items():
                self.lost_counts[cid] += len(rows)
            self._chunk_messages = {}
            self._chunk.end()
        return alive

    # ------------------------------------------------------------------ finishing
    @property
    def written(self) -> int:
        return sum(self.written_counts.values())

    @property
    def lost(self) -> int:
        return sum(self.lost_counts.values())

    def _summary_blob(self, data_end_at: int, with_chunk_indexes: bool) -> bytes:
        rb = RecordBuilder()
        DataEnd(data_section_crc=0).write(rb)
        summary_start = data_end_at + rb.count
        groups = []

        def group(opcode, records):
            start = rb.count
            for r in records:
                r.write(rb)
            groups.append(SummaryOffset(group_opcode=opcode, group_start=data_end_at + start,
                                        group_length=rb.count - start))

        written_ids = {cid for cid, n in self.written_counts.items() if n}
        channels = [c for cid, c in self._channels.items() if cid in written_ids]
        schema_ids = {c.schema_id for c in channels}
        group(Opcode.SCHEMA, [s for sid, s in self._schemas.items() if sid in schema_ids])
        group(Opcode.CHANNEL, channels)
        lo, hi = self._time_range or (0, 0)
        group(Opcode.STATISTICS, [Statistics(
            message_count=self.written, schema_count=len(schema_ids), channel_count=len(channels),
            attachment_count=0, metadata_count=len(self._metadata_indexes), chunk_count=self._chunk_count,
            message_start_time=lo, message_end_time=hi,
            channel_message_counts={cid: n for cid, n in sorted(self.written_counts.items()) if n})])
        if with_chunk_indexes and self._chunk_count:
            start = rb.count
            self._spill.seek(0)
            rb.write(self._spill.read())  # serialized ChunkIndex records, in file order
            groups.append(SummaryOffset(group_opcode=Opcode.CHUNK_INDEX, group_start=data_end_at + start,
                                        group_length=rb.count - start))
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offsets_start = data_end_at + rb.count
        for g in groups:
            g.write(rb)
        body = rb.end()
        summary = body[summary_start - data_end_at:]
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offsets_start), crc)
        tail = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=offsets_start, summary_crc=crc).write(tail)
        tail.write(MCAP_MAGIC)
        return body + tail.end()

    def _drop_last_chunk(self) -> bool:
        if not self._recent:
            return False
        start, counts, time_range, pending = self._recent.pop()
        for cid, n in counts.items():
            self.written_counts[cid] -= n
            self.lost_counts[cid] += n
        self._chunk_count -= 1
        self._time_range = time_range
        self._good_end = start
        self._pending[:0] = pending
        if self._spill is not None:  # the spill holds one ChunkIndex record per chunk: drop the last
            self._spill.seek(0)
            records = self._spill.read()
            cut = 0
            for _ in range(self._spill_count - 1):
                (length,) = struct.unpack_from("<Q", records, cut + 1)
                cut += 9 + length
            self._spill.truncate(cut)
            self._spill.seek(cut)
            self._spill_count -= 1
        try:
            os.ftruncate(self._fd, self._good_end)
            os.lseek(self._fd, self._good_end, os.SEEK_SET)
        except OSError:  # pragma: no cover
            return False
        return True

    def finish(self) -> bool:
        """Write the open chunk, the summary and the footer, and close the file. Safe to call twice.

        Returns:
            True if the file has its summary. False: it vanished, or the summary did not fit even
            after dropping :data:`MAX_DROPPED_CHUNKS` chunks (the file then ends after its last
            complete chunk, which readers of truncated files read).
        """
        if self.closed:
            return self.finished
        self.check()
        self.write_chunk()
        if not self.vanished:
            dropped = 0
            while True:
                blob = self._summary_blob(self._good_end, self._spill is not None)
                try:
                    _write_all(self._fd, blob)
                    self.finished = True
                    break
                except OSError as exc:
                    self._rollback(f"cannot write the summary of {self.path}: {exc}")
                    if dropped >= MAX_DROPPED_CHUNKS or not self._drop_last_chunk():
                        break
                    dropped += 1
            if dropped and self.finished:
                self.warnings.append(f"dropped the last {dropped} chunks to make room for the summary")
        self.closed = True
        if self._spill is not None:
            self._spill.close()
            self._spill = None
        try:
            os.close(self._fd)
        except OSError as exc:  # pragma: no cover - close of a regular file after a successful write
            self.errors.append(f"cannot close {self.path}: {exc}")
            self.finished = False
        return self.finished
