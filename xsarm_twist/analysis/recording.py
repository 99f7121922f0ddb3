"""Read an MCAP recording of a twist-monitor run back into numpy arrays (no ROS needed).

Works on the files of :class:`xsarm_twist.ros.recorder.RecorderNode` and on those of
``ros2 bag record -s mcap`` against the real Interbotix stack: the same topic names, CDR messages
with ``ros2msg`` schemas, decoded by ``mcap_ros2``. Joint states are mapped by name (the real
stack adds ``gripper``, ``left_finger`` and ``right_finger``), twists are (ω, v).

The file is read once, front to back, record by record, rather than through its summary index:
that one path reads a complete file, a file whose recorder was killed (no summary, no footer:
everything up to the last complete chunk is returned and :attr:`Recording.truncated` says so), and
a file with a damaged chunk (the chunk is skipped, the rest is read, a warning says so). The
summary, when the file has one, is used to check that nothing was lost.

Decompression is bounded, so that a damaged or hostile file costs no more than an honest one of
its size: a chunk is decompressed piecewise up to the uncompressed size it declares and never past
:data:`MAX_CHUNK_BYTES`, the chunks of a file together to :data:`MAX_UNCOMPRESSED_BYTES`, and a
chunk may hold only schema, channel and message records (see :func:`decompress_chunk` and
:func:`chunk_records`). A chunk beyond these is skipped with a warning naming the file and the chunk.
"""

from __future__ import annotations

import io
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema, Statistics
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory

from xsarm_twist.analysis.bag_sqlite import SqliteBagError, is_sqlite, sqlite_records
from xsarm_twist.analysis.schemas import schema_problem
from xsarm_twist.core import contract
from xsarm_twist.core.tf_graph import TransformItem, stamp_to_ns, tf_message_items

MCAP_MAGIC = b"\x89MCAP0\r\n"
#: The recorder's metadata record (see :mod:`xsarm_twist.ros.recorder`).
METADATA_NAME = contract.METADATA_NAME
#: Names accepted by ``read_recording(require=...)``.
REQUIRABLE = ("joint_states", "tf", "tf_static", "phases", "monitor")
#: Largest uncompressed chunk read [bytes]. Writers cut chunks at about 1 MB (ros2 bag: 768 KiB,
#: our recorder: 256 KiB); a chunk holds more only for a single larger message.
MAX_CHUNK_BYTES = 32 * 2**20
#: Most bytes decompressed from all the chunks of one file together [bytes].
MAX_UNCOMPRESSED_BYTES = 2 * 2**30
#: Largest message decoded [bytes]; a larger one is counted and skipped. A joint state of the PX100
#: is about 200 bytes, a TF message of its links 1.5 KB; a robot with 1000 links sends 150 KB.
MAX_MESSAGE_BYTES = 1 * 2**20
#: Joint names the joint-state arrays have columns for: the PX100's own (always), then this many
#: others in order of appearance; later names are ignored with a warning (issue 19: 40 new names per
#: message asked for arrays of 6 GiB).
MAX_OTHER_JOINT_NAMES = 16
#: Phase events kept; later ones are ignored with a warning (the last phase runs to the end).
MAX_PHASES = 1000
#: Longest phase name kept [characters]; a longer one is cut there and ends with an ellipsis.
MAX_PHASE_NAME_CHARS = 120


class RecordingError(ValueError):
    """A recording that cannot be read or lacks what was asked for; the message names the file."""


# ------------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class JointStates:
    """Joint states over time, one row per message, one column per joint name.

    Rows are in the order the messages were recorded (reception order), which is the order the
    live monitor saw them in. A joint absent from a message, or a message without velocities among
    ones with, gives NaN in that cell.

    Attributes:
        stamps_ns: Header stamps [ns], shape (N,).
        log_ns: Reception times written by the recorder [ns], shape (N,).
        names: Joint names, in order of first appearance.
        position: Positions [rad or m], shape (N, n).
        velocity: Velocities [rad/s or m/s], shape (N, n), or None when no message carried any
            (the Interbotix simulator leaves the field empty).
        effort: Efforts, shape (N, n), or None when no message carried any.
    """

    stamps_ns: np.ndarray
    log_ns: np.ndarray
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray | None
    effort: np.ndarray | None

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])

    def index(self, name: str) -> int:
        """Column of joint ``name``.

        Raises:
            KeyError: No such joint; the message lists the joints there are.
        """
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no joint {name!r} in the joint states; joints: {list(self.names)}") from None

    def select(self, names: Sequence[str]) -> JointStates:
        """The same samples with only the columns ``names``, in that order (e.g. a model's joints).

        Raises:
            KeyError: A name is missing; the message lists the missing and the available ones.
        """
        missing = [n for n in names if n not in self.names]
        if missing:
            raise KeyError(f"joint states lack joints {missing}; joints: {list(self.names)}")
        idx = [self.names.index(n) for n in names]
        return JointStates(
            stamps_ns=self.stamps_ns,
            log_ns=self.log_ns,
            names=tuple(names),
            position=self.position[:, idx],
            velocity=None if self.velocity is None else self.velocity[:, idx],
            effort=None if self.effort is None else self.effort[:, idx],
        )


@dataclass(frozen=True)
class RecordedTwists:
    """Twists (ω, v) over time as one monitor topic carried them, in reception order (the replay's
    comparisons are :class:`xsarm_twist.analysis.metrics.TwistSeries`).

    Attributes:
        topic: Where they came from.
        stamps_ns: Header stamps [ns], shape (M,); the reception times for an unstamped topic.
        log_ns: Reception times [ns], shape (M,).
        V: Twists (ω [rad/s], v [m/s]), shape (M, 6).
        frame_id: The header's frame of the last message ('' for an unstamped topic).
        stamped: Whether the topic carried headers (``TwistStamped``) or not (``Twist``).
    """

    topic: str
    stamps_ns: np.ndarray
    log_ns: np.ndarray
    V: np.ndarray
    frame_id: str
    stamped: bool

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])


@dataclass(frozen=True)
class TwistCommands:
    """What the dance commander published in twist segments, one row per tick, in reception order.

    The three topics are published together at each tick (``twist/commanded``, then
    ``twist/path_error``, then ``twist/pitch_error``, whose Float64 has no header: its stamp is the
    path error's). Rows are paired by order; a topic with fewer messages (a recorder killed between
    two of them) shortens all three to the common length.

    Attributes:
        stamps_ns: The ticks' stamps [ns] (the commander's clock), shape (M,).
        log_ns: Reception times of the commanded twists [ns], shape (M,).
        task_velocity: Commanded (v_x, v_y, v_z [m/s] of the ee_gripper_link origin in world, pitch
            rate [rad/s]), shape (M, 4).
        path_error_world: p_ref − p_measured [m] in world, shape (M, 3).
        pitch_error: θ_ref − θ_measured [rad], shape (M,).
    """

    stamps_ns: np.ndarray
    log_ns: np.ndarray
    task_velocity: np.ndarray
    path_error_world: np.ndarray
    pitch_error: np.ndarray

    def __len__(self) -> int:
        return int(self.stamps_ns.shape[0])


@dataclass
class Recording:
    """What :func:`read_recording` found in a file.

    Attributes:
        path: The file.
        robot: Namespace the topics were looked up under.
        joint_states: ``/<robot>/joint_states`` (empty, N = 0, when absent and not required).
        tf: ``/tf`` messages as (reception time [ns], transforms), in reception order.
        tf_static: ``/tf_static`` messages, likewise.
        phases: ``/<robot>/dance/phase`` as (reception time [ns], phase name).
        monitor: The twist monitor's outputs that are present: ``measured``, ``jacobian``,
            ``error`` (``/<robot>/twist/*``, stamped) and ``end_eff_vel``, ``vel_err`` (unstamped).
        twist_commands: The commander's twist-segment outputs (:class:`TwistCommands`), or None when
            the recording has none (a joint-space dance such as the handout's).
        joint_commands: ``/<robot>/commands/joint_group`` as (reception time [ns], group name,
            command values), in reception order.
        joint_truth: ``/<robot>/sim/joint_truth``, the embedded simulator's unquantised joint
            states that ``xsarm-twist grade`` records, or None when absent.
        metadata: The recorder's ``xsarm_twist`` metadata (profile, estimator, ...), else empty.
        metadata_records: Every metadata record by name.
        topics: Messages read per topic (every topic in the file, decoded or not).
        types: Message type per topic (``pkg/msg/Type``).
        profile: The MCAP profile (``ros2`` for ROS 2 recordings).
        library: The writing library.
        truncated: The file ends without a footer (recorder killed): what was readable is here.
        warnings: Sentences on anything skipped or lost.
        start_ns: First reception (log) time of any message in the file [ns] (0 when empty).
        end_ns: Last reception time of any message [ns].
    """

    path: Path
    robot: str
    joint_states: JointStates
    tf: list[tuple[int, list[TransformItem]]] = field(default_factory=list)
    tf_static: list[tuple[int, list[TransformItem]]] = field(default_factory=list)
    phases: list[tuple[int, str]] = field(default_factory=list)
    monitor: dict[str, RecordedTwists] = field(default_factory=dict)
    twist_commands: TwistCommands | None = None
    joint_commands: list[tuple[int, str, list[float]]] = field(default_factory=list)
    joint_truth: JointStates | None = None
    metadata: dict[str, str] = field(default_factory=dict)
    metadata_records: dict[str, dict[str, str]] = field(default_factory=dict)
    topics: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    profile: str = ""
    library: str = ""
    truncated: bool = False
    warnings: list[str] = field(default_factory=list)
    start_ns: int = 0
    end_ns: int = 0

    @property
    def origin_ns(self) -> int:
        """The time reported as t = 0: the first reception time in the file [ns] (0 when empty)."""
        return self.start_ns

    @property
    def duration_s(self) -> float:
        """From the first to the last reception time in the file [s]."""
        return (self.end_ns - self.start_ns) * 1e-9


# ------------------------------------------------------------------------------------- reading
#: The roles the reader decodes (a subset of :data:`xsarm_twist.core.contract.RUN_TOPICS`).
_READ_ROLES = ("joint_states", "tf", "tf_static", "phases", "measured", "jacobian", "error", "end_eff_vel", "vel_err")
#: The commander's twist-segment roles decoded too (:data:`xsarm_twist.core.contract.TWIST_DANCE_TOPICS`).
_TWIST_DANCE_ROLES = tuple(contract.TWIST_DANCE_TOPICS)
#: Decoded for ``xsarm-twist grade``: the arm-group commands a node sent, and the simulator's joint truth.
_GRADE_ROLES = {"joint_group": contract.JOINT_GROUP_COMMAND, "joint_truth": contract.SIM_JOINT_TRUTH}


def _topic_names(robot: str) -> dict[str, str]:
    run = {**contract.run_topics(f"/{robot}"), **contract.twist_dance_topics(f"/{robot}")}
    names = {role: run[role][0] for role in _READ_ROLES + _TWIST_DANCE_ROLES}
    names.update({role: contract.resolve_topic(name, f"/{robot}") for role, name in _GRADE_ROLES.items()})
    return names


#: The message type each decoded role must have (short forms ``pkg/Type`` are accepted too).
_EXPECTED_TYPES = {**{role: contract.TOPIC_TYPES[contract.RUN_TOPICS[role]] for role in _READ_ROLES},
                   **{role: contract.TOPIC_TYPES[contract.TWIST_DANCE_TOPICS[role]] for role in _TWIST_DANCE_ROLES},
                   **{role: contract.TOPIC_TYPES[name] for role, name in _GRADE_ROLES.items()}}
_MONITOR_ROLES = ("measured", "jacobian", "error", "end_eff_vel", "vel_err")


def _normal_type(name: str) -> str:
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) in (2, 3) else name


def _twist_row(twist) -> list[float]:
    a, v = twist.angular, twist.linear
    return [a.x, a.y, a.z, v.x, v.y, v.z]


class _Collector:
    """Decodes the messages of the roles of interest as the records stream by."""

    def __init__(self, robot: str):
        self.roles_by_topic = {t: r for r, t in _topic_names(robot).items()}
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.decoders: dict[int, object] = {}
        self.skip_reasons: dict[str, str] = {}
        self.factory = DecoderFactory()
        self.counts: dict[str, int] = {}
        self.n_messages = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.n_undecodable = 0
        self.header: Header | None = None
        self.statistics: Statistics | None = None
        self.footer = False
        self.metadata: dict[str, dict[str, str]] = {}
        self.warnings: list[str] = []
        #: Decoded messages per topic (a topic may have channels that were not decoded).
        self.decoded: dict[str, int] = {}
        self.too_large: dict[str, int] = {}
        # joint-state columns: the arm's joints first, then at most MAX_OTHER_JOINT_NAMES others
        self.js_columns: dict[str, int] = {n: i for i, n in enumerate(contract.JOINT_NAMES)}
        self.truth_columns: dict[str, int] = {n: i for i, n in enumerate(contract.JOINT_NAMES)}
        self.js_ignored_names = 0
        self.phases_ignored = 0
        self.phase_names_cut = 0
        # raw rows per role (joint states: column indices instead of names)
        self.js: list[tuple[int, int, list[int], list[float], list[float], list[float]]] = []
        self.tf: list[tuple[int, list[TransformItem]]] = []
        self.tf_static: list[tuple[int, list[TransformItem]]] = []
        self.phases: list[tuple[int, str]] = []
        self.twists: dict[str, list[tuple[int, int, list[float], str]]] = {r: [] for r in _MONITOR_ROLES}
        self.commanded: list[tuple[int, int, list[float]]] = []
        self.path_errors: list[tuple[int, list[float]]] = []
        self.pitch_errors: list[float] = []
        self.joint_commands: list[tuple[int, str, list[float]]] = []
        self.truth: list[tuple[int, int, list[str], list[float], list[float], list[float]]] = []

    def handle(self, record) -> None:
        if isinstance(record, Message):
            self._message(record)
        elif isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Metadata):
            self.metadata.setdefault(record.name, {}).update(record.metadata)
        elif isinstance(record, Header):
            self.header = record
        elif isinstance(record, Statistics):
            self.statistics = record
        elif isinstance(record, Footer):
            self.footer = True

    def _decoder(self, channel: Channel, role: str):
        if channel.id in self.decoders:
            return self.decoders[channel.id]
        decoder = None
        schema = self.schemas.get(channel.schema_id)
        expected = _EXPECTED_TYPES[role]
        problem = None if schema is None else schema_problem(schema.name, schema.data)
        if schema is None:
            self.skip_reasons[channel.topic] = "it has no schema"
        elif _normal_type(schema.name) != expected:
            self.skip_reasons[channel.topic] = f"it has type {schema.name[:80]}, expected {expected}"
        elif problem is not None:
            self.skip_reasons[channel.topic] = problem
        else:
            try:
                decoder = self.factory.decoder_for(channel.message_encoding, schema)
            except Exception as exc:
                self.skip_reasons[channel.topic] = f"its schema {schema.name} cannot be parsed: {exc}"
            else:
                if decoder is None:
                    self.skip_reasons[channel.topic] = (
                        f"it is encoded as {channel.message_encoding!r} with a {schema.encoding!r} schema, "
                        "not 'cdr' with 'ros2msg'"
                    )
        self.decoders[channel.id] = decoder
        return decoder

    def _message(self, record: Message) -> None:
        self.n_messages += 1
        t = record.log_time
        self.start_ns = t if self.start_ns is None else min(self.start_ns, t)
        self.end_ns = t if self.end_ns is None else max(self.end_ns, t)
        channel = self.channels.get(record.channel_id)
        if channel is None:
            self.n_undecodable += 1
            return
        topic = channel.topic
        self.counts[topic] = self.counts.get(topic, 0) + 1
        role = self.roles_by_topic.get(topic)
        if role is None:
            return
        decoder = self._decoder(channel, role)
        if decoder is None:
            return
        if len(record.data) > MAX_MESSAGE_BYTES:
            self.too_large[topic] = self.too_large.get(topic, 0) + 1
            return
        try:
            msg = decoder(record.data)
            self._store(role, record.log_time, msg)
            self.decoded[topic] = self.decoded.get(topic, 0) + 1
        except Exception as exc:
            self.n_undecodable += 1
            if self.n_undecodable <= 3:
                self.warnings.append(f"{topic}: a message at log time {record.log_time} ns cannot be decoded: {exc}")

    def _store(self, role: str, log_time: int, msg) -> None:
        if role == "joint_group":
            self.joint_commands.append((log_time, str(msg.name), [float(x) for x in msg.cmd]))
            return
        if role in ("joint_states", "joint_truth"):
            names = [str(n) for n in msg.name]
            pos, vel, eff = list(msg.position), list(msg.velocity), list(msg.effort)
            if len(pos) != len(names) or (vel and len(vel) != len(names)) or (eff and len(eff) != len(names)):
                raise ValueError(
                    f"{len(names)} names but {len(pos)} positions, {len(vel)} velocities, {len(eff)} efforts"
                )
            if len(set(names)) != len(names):
                raise ValueError(f"joint names repeat: {[n[:40] for n in names[:10]]}")
            columns = self.js_columns if role == "joint_states" else self.truth_columns
            keep = []
            for i, n in enumerate(names):
                col = columns.get(n)
                if col is None and len(columns) < len(contract.JOINT_NAMES) + MAX_OTHER_JOINT_NAMES:
                    col = columns[n] = len(columns)
                if col is None:
                    self.js_ignored_names += 1
                else:
                    keep.append((i, col))
            if len(keep) != len(names):
                pos = [pos[i] for i, _ in keep]
                vel = [vel[i] for i, _ in keep] if vel else vel
                eff = [eff[i] for i, _ in keep] if eff else eff
            row = (stamp_to_ns(msg.header.stamp), log_time, [c for _, c in keep], pos, vel, eff)
            (self.js if role == "joint_states" else self.truth).append(row)
        elif role == "tf":
            self.tf.append((log_time, tf_message_items(msg)))
        elif role == "tf_static":
            self.tf_static.append((log_time, tf_message_items(msg)))
        elif role == "phases":
            if not isinstance(msg.data, str):
                raise ValueError(f"a phase is {type(msg.data).__name__}, not a string")
            if len(self.phases) >= MAX_PHASES:
                self.phases_ignored += 1
                return
            name = msg.data
            if len(name) > MAX_PHASE_NAME_CHARS:
                name = name[:MAX_PHASE_NAME_CHARS - 1] + "…"
                self.phase_names_cut += 1
            self.phases.append((log_time, name))
        elif role == "twist_commanded":
            v, w = msg.twist.linear, msg.twist.angular
            self.commanded.append((stamp_to_ns(msg.header.stamp), log_time, [v.x, v.y, v.z, w.y]))
        elif role == "path_error":
            e = msg.vector
            self.path_errors.append((stamp_to_ns(msg.header.stamp), [e.x, e.y, e.z]))
        elif role == "pitch_error":
            self.pitch_errors.append(float(msg.data))
        elif role in ("end_eff_vel", "vel_err"):
            self.twists[role].append((log_time, log_time, _twist_row(msg), ""))
        else:
            self.twists[role].append(
                (stamp_to_ns(msg.header.stamp), log_time, _twist_row(msg.twist), str(msg.header.frame_id))
            )


def _joint_states(rows, columns: dict[str, int]) -> JointStates:
    """The joint-state arrays, one column per name that appears (arm's joints first, as ``columns``
    numbered them); memory is rows × (7 + MAX_OTHER_JOINT_NAMES) floats at most."""
    used = sorted({c for r in rows for c in r[2]})
    by_column = {c: n for n, c in columns.items()}
    names = [by_column[c] for c in used]
    compact = {c: i for i, c in enumerate(used)}
    N, n = len(rows), len(names)
    stamps = np.array([r[0] for r in rows], dtype=np.int64)
    logs = np.array([r[1] for r in rows], dtype=np.int64)
    position = np.full((N, n), np.nan)
    velocity = np.full((N, n), np.nan) if any(r[4] for r in rows) else None
    effort = np.full((N, n), np.nan) if any(r[5] for r in rows) else None
    for i, (_, _, cols, pos, vel, eff) in enumerate(rows):
        idx = [compact[c] for c in cols]
        position[i, idx] = pos
        if velocity is not None and vel:
            velocity[i, idx] = vel
        if effort is not None and eff:
            effort[i, idx] = eff
    return JointStates(stamps, logs, tuple(names), position, velocity, effort)


def _twist_series(topic: str, rows, stamped: bool) -> RecordedTwists:
    stamps = np.array([r[0] for r in rows], dtype=np.int64)
    logs = np.array([r[1] for r in rows], dtype=np.int64)
    V = np.array([r[2] for r in rows], dtype=float).reshape(len(rows), 6)
    return RecordedTwists(topic, stamps, logs, V, rows[-1][3], stamped)


def _twist_commands(c: _Collector) -> TwistCommands | None:
    n = min(len(c.commanded), len(c.path_errors), len(c.pitch_errors))
    if n == 0:
        return None
    if max(len(c.commanded), len(c.path_errors), len(c.pitch_errors)) != n:
        c.warnings.append(f"twist segments: {len(c.commanded)} commanded twists, {len(c.path_errors)} path errors and "
                          f"{len(c.pitch_errors)} pitch errors; the first {n} of each are paired")
    cmd = c.commanded[:n]
    return TwistCommands(
        stamps_ns=np.array([r[0] for r in cmd], dtype=np.int64),
        log_ns=np.array([r[1] for r in cmd], dtype=np.int64),
        task_velocity=np.array([r[2] for r in cmd], dtype=float).reshape(n, 4),
        path_error_world=np.array([r[1] for r in c.path_errors[:n]], dtype=float).reshape(n, 3),
        pitch_error=np.array(c.pitch_errors[:n], dtype=float))


class ChunkError(ValueError):
    """A chunk that cannot be decompressed within its declared size and the limits."""


def decompress_chunk(chunk: Chunk, max_bytes: int = MAX_CHUNK_BYTES) -> bytes:
    """The chunk's records as bytes, never more than its declared ``uncompressed_size``.

    Decompression is bounded before it starts: a chunk declaring more than ``max_bytes`` is refused
    unread, and output is produced piecewise, stopping at one byte past the declared size (a chunk
    that expands beyond what it declares is damaged or hostile). The CRC is checked when present.

    Args:
        chunk: An MCAP chunk record.
        max_bytes: Largest accepted uncompressed size [bytes].

    Raises:
        ChunkError: Over the limit, a compression other than zstd/lz4/none, undecodable data, more
            or fewer bytes than declared, or a CRC mismatch.
    """
    declared = int(chunk.uncompressed_size)
    if declared > max_bytes:
        raise ChunkError(f"it declares {declared} uncompressed bytes, more than the limit of {max_bytes}")
    want = declared + 1  # one byte past the declared size tells "more than declared"
    try:
        if chunk.compression == "zstd":
            import zstandard

            window = 1 << max(10, min(31, max(declared, 1).bit_length()))
            # the window a frame may ask for: its content size, at least 8 MiB (zstd level 19 and below)
            dctx = zstandard.ZstdDecompressor(max_window_size=max(window, 1 << 23))
            parts, n = [], 0
            with dctx.stream_reader(io.BytesIO(chunk.data)) as reader:
                while n < want:
                    piece = reader.read(min(1 << 20, want - n))
                    if not piece:
                        break
                    parts.append(piece)
                    n += len(piece)
            data = b"".join(parts)
        elif chunk.compression == "lz4":
            import lz4.frame

            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=want)
        elif chunk.compression == "":
            data = bytes(chunk.data[:want])
        else:
            raise ChunkError(f"unsupported compression {chunk.compression[:20]!r} (zstd, lz4 or none)")
    except ChunkError:
        raise
    except Exception as exc:  # zstandard.ZstdError, RuntimeError from lz4, ...
        raise ChunkError(f"cannot decompress its {chunk.compression} data ({type(exc).__name__}: {exc})") from None
    if len(data) > declared:
        raise ChunkError(f"it decompresses to more than the {declared} bytes it declares")
    if len(data) < declared:
        raise ChunkError(f"it decompresses to {len(data)} bytes, fewer than the {declared} it declares")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ChunkError(f"CRC mismatch (expected {chunk.uncompressed_crc:#010x}, got {zlib.crc32(data):#010x})")
    return data


_CHUNK_RECORDS = {Opcode.SCHEMA: Schema, Opcode.CHANNEL: Channel, Opcode.MESSAGE: Message}


def chunk_records(data: bytes) -> list:
    """Split a decompressed chunk into its Schema, Channel and Message records.

    MCAP allows only these three record types inside a chunk; any other opcode, or a record
    longer than what is left, is damage, and so is a record whose fields overrun its length (bytes
    after a record's known fields are skipped, as the format's forward compatibility asks).

    Raises:
        ChunkError: A record that does not fit or has another opcode.
    """
    records = []
    view = memoryview(data)
    pos, end = 0, len(data)
    while pos < end:
        if end - pos < 9:
            raise ChunkError(f"{end - pos} stray bytes at offset {pos}")
        opcode = view[pos]
        length = int.from_bytes(view[pos + 1:pos + 9], "little")
        pos += 9
        if length > end - pos:
            raise ChunkError(f"a record at offset {pos - 9} is {length} bytes long, only {end - pos} are left")
        cls = _CHUNK_RECORDS.get(opcode)
        if cls is None:
            raise ChunkError(f"a record with opcode {opcode:#04x} at offset {pos - 9} (a chunk holds only "
                             "schemas, channels and messages)")
        body = io.BytesIO(view[pos:pos + length])
        try:
            stream = ReadDataStream(body)
            record = cls.read(stream, length) if cls is Message else cls.read(stream)
        except Exception as exc:  # EndOfFile, struct.error, UnicodeDecodeError
            raise ChunkError(f"a damaged {cls.__name__} record at offset {pos - 9} ({type(exc).__name__})") from None
        records.append(record)
        pos += length
    return records


def _stream(path: Path, collector: _Collector, size: int, max_chunk_bytes: int = MAX_CHUNK_BYTES,
            max_total_bytes: int = MAX_UNCOMPRESSED_BYTES) -> Exception | None:
    """Feed every readable record to ``collector``; return the error that ended reading, if any.

    Raises:
        RecordingError: The chunks together would decompress to more than ``max_total_bytes``.
    """
    total = 0
    n_chunk = 0
    with open(path, "rb") as f:
        reader = StreamReader(f, emit_chunks=True, record_size_limit=max(size, 1024))
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return None
            except Exception as exc:  # EndOfFile, struct.error, a bad record: stop at this point
                return exc
            if isinstance(record, Chunk):
                n_chunk += 1
                where = (f"{path}: chunk {n_chunk} ({record.message_start_time}..{record.message_end_time} ns, "
                         f"{record.compression or 'uncompressed'})")
                declared = max(int(record.uncompressed_size), 0)
                if total + min(declared, max_chunk_bytes) > max_total_bytes:
                    raise RecordingError(f"{where}: the chunks would decompress to more than {max_total_bytes} "
                                         "bytes in all; reading stopped")
                total += min(declared, max_chunk_bytes)
                try:
                    inner = chunk_records(decompress_chunk(record, max_chunk_bytes))
                except ChunkError as exc:
                    collector.warnings.append(f"{where} is damaged and was skipped: {exc}")
                    continue
                for r in inner:
                    collector.handle(r)
            else:
                collector.handle(record)


def _stream_sqlite(path: Path, collector: _Collector, max_message_bytes: int, max_total_bytes: int) -> None:
    """Feed the records of a rosbag2 sqlite3 storage file to ``collector``
    (:func:`xsarm_twist.analysis.bag_sqlite.sqlite_records`).

    Raises:
        RecordingError: Not rosbag2 sqlite3 storage, damaged, or larger than ``max_total_bytes``.
    """
    try:
        for record in sqlite_records(path, collector.warnings, max_message_bytes=max_message_bytes,
                                     max_total_bytes=max_total_bytes):
            collector.handle(record)
    except SqliteBagError as exc:
        raise RecordingError(str(exc)) from None


def _present(counts: dict[str, int]) -> str:
    return ", ".join(f"{t} ({n})" for t, n in sorted(counts.items())) or "none"


def read_recording(
    path: str | Path,
    robot: str = "px100",
    require: Iterable[str] = ("joint_states", "tf"),
    *,
    max_chunk_bytes: int = MAX_CHUNK_BYTES,
    max_total_bytes: int = MAX_UNCOMPRESSED_BYTES,
) -> Recording:
    """Read a recording of a twist-monitor run.

    Args:
        path: An ``.mcap`` file (ours, or from ``ros2 bag record -s mcap``), a rosbag2 sqlite3
            storage file (``.db3``, what Humble's ``ros2 bag record`` writes by default), or a rosbag2
            bag folder (``metadata.yaml`` listing one storage file) or a folder holding one ``.mcap``.
        robot: Robot namespace of the topics (``/px100/joint_states``, ...).
        require: What must be present, from :data:`REQUIRABLE` (``monitor``: any of its topics).
        max_chunk_bytes: Largest uncompressed chunk read [bytes]; a chunk that declares more, or
            expands beyond what it declares, is skipped with a warning naming the file and chunk.
        max_total_bytes: Most bytes decompressed from the whole file [bytes].

    Returns:
        The :class:`Recording`. A truncated file (no footer) is returned with what was readable,
        ``truncated=True`` and a warning, provided it holds everything in ``require``.

    Raises:
        RecordingError: The file does not exist, is not MCAP, is damaged before its first
            message, or lacks a required topic; the message names the file and the topics present.
            Also when its chunks would decompress to more than ``max_total_bytes``.
    """
    path = Path(path)
    require = tuple(require)
    unknown = [r for r in require if r not in REQUIRABLE]
    if unknown:
        raise ValueError(f"require: unknown names {unknown}; choose from {list(REQUIRABLE)}")
    if path.is_dir():  # a rosbag2 bag folder (metadata.yaml) or a folder holding one .mcap
        from xsarm_twist.core.bag_metadata import BagError, resolve_recordings

        try:
            files = [r.mcap for r in resolve_recordings([path])]
        except BagError as exc:
            raise RecordingError(str(exc)) from None
        if len(files) > 1:
            raise RecordingError(f"{path}: holds {len(files)} MCAP files ({', '.join(f.name for f in files)}); "
                                 "read them one at a time")
        path = files[0]
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
        f.seek(max(size - len(MCAP_MAGIC), 0), io.SEEK_SET)
        tail = f.read(len(MCAP_MAGIC))
    collector = _Collector(robot)
    if is_sqlite(path):  # rosbag2's sqlite3 storage (.db3): the same records, from its tables
        error = _stream_sqlite(path, collector, max_chunk_bytes, max_total_bytes)
    else:
        if head != MCAP_MAGIC:
            what = "is empty" if size == 0 else f"starts with {head!r}"
            raise RecordingError(f"{path}: not an MCAP file (it {what}; an MCAP file starts with {MCAP_MAGIC!r})")
        error = _stream(path, collector, size, max_chunk_bytes, max_total_bytes)
    warnings = collector.warnings
    truncated = False
    if error is not None or not collector.footer:
        if tail != MCAP_MAGIC or size < 2 * len(MCAP_MAGIC):
            truncated = True
            warnings.insert(
                0,
                f"{path}: truncated after {collector.n_messages} messages (no summary/footer) — "
                "was the recorder stopped with kill -9?",
            )
        else:
            detail = f"{type(error).__name__}: {error}" if error is not None else "no footer record"
            warnings.insert(0, f"{path}: damaged after {collector.n_messages} messages ({detail})")
            if collector.n_messages == 0:
                raise RecordingError(warnings[0])
    stats = collector.statistics
    if stats is not None and stats.message_count > collector.n_messages:
        warnings.append(
            f"{path}: read {collector.n_messages} of the {stats.message_count} messages the summary lists"
        )
    if collector.n_undecodable > 3:
        warnings.append(f"{collector.n_undecodable} messages in all could not be decoded")

    topics = _topic_names(robot)
    monitor = {}
    for role in _MONITOR_ROLES:
        rows = collector.twists[role]
        if rows:
            monitor[role] = _twist_series(topics[role], rows, stamped=role not in ("end_eff_vel", "vel_err"))
    joint_states = _joint_states(collector.js, collector.js_columns)
    if collector.js_ignored_names:
        warnings.append(f"joint states name more than {MAX_OTHER_JOINT_NAMES} joints besides the arm's: "
                        f"{collector.js_ignored_names} values of later names were ignored (MAX_OTHER_JOINT_NAMES)")
    if collector.phases_ignored:
        warnings.append(f"{collector.phases_ignored} phase events after the first {MAX_PHASES} were ignored "
                        f"(MAX_PHASES): the last phase kept runs to the end")
    if collector.phase_names_cut:
        warnings.append(f"{collector.phase_names_cut} phase names longer than {MAX_PHASE_NAME_CHARS} characters "
                        "were cut there (MAX_PHASE_NAME_CHARS; they end with …)")
    for topic, n in sorted(collector.too_large.items()):
        warnings.append(f"{topic}: {n} messages larger than {MAX_MESSAGE_BYTES} bytes were skipped (MAX_MESSAGE_BYTES)")
    twist_commands = _twist_commands(collector)

    have = {
        "joint_states": len(joint_states) > 0,
        "tf": bool(collector.tf),
        "tf_static": bool(collector.tf_static),
        "phases": bool(collector.phases),
        "monitor": bool(monitor),
    }
    missing = [r for r in require if not have[r]]
    if missing:
        parts = []
        for r in missing:
            wanted = [topics[m] for m in _MONITOR_ROLES] if r == "monitor" else [topics[r]]
            reasons = [f"{t}: {collector.skip_reasons[t]}" for t in wanted if t in collector.skip_reasons]
            text = f"no {' or '.join(wanted)} messages"
            parts.append(text + (f" ({'; '.join(reasons)})" if reasons else ""))
        prefix = f"{warnings[0]}; " if truncated else f"{path}: "
        raise RecordingError(f"{prefix}{'; '.join(parts)} (topics present: {_present(collector.counts)})")
    for topic, reason in collector.skip_reasons.items():
        if collector.decoded.get(topic):
            warnings.append(f"{topic}: another channel on it was not read ({reason}); "
                            f"{collector.decoded[topic]} messages of the expected type were")
        else:
            warnings.append(f"{topic} was not read: {reason}")

    types = {}
    for channel in collector.channels.values():
        schema = collector.schemas.get(channel.schema_id)
        types[channel.topic] = _normal_type(schema.name) if schema is not None else ""
    header = collector.header
    return Recording(
        path=path,
        robot=robot,
        joint_states=joint_states,
        tf=collector.tf,
        tf_static=collector.tf_static,
        phases=collector.phases,
        monitor=monitor,
        twist_commands=twist_commands,
        joint_commands=collector.joint_commands,
        joint_truth=_joint_states(collector.truth, collector.truth_columns) if collector.truth else None,
        metadata=dict(collector.metadata.get(METADATA_NAME, {})),
        metadata_records=collector.metadata,
        topics=collector.counts,
        types=types,
        profile=header.profile if header is not None else "",
        library=header.library if header is not None else "",
        truncated=truncated,
        warnings=warnings,
        start_ns=collector.start_ns or 0,
        end_ns=collector.end_ns or 0,
    )
