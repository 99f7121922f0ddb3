"""Record topics to a rosbag2 bag folder (MCAP storage) that Foxglove, PlotJuggler and ``ros2 bag`` open.

The file follows MCAP's ``ros2`` profile, as ``ros2 bag record -s mcap`` writes it: one schema per
message type (encoding ``ros2msg``, named ``pkg/msg/Type``, the full definition from
:mod:`xsarm_twist.ros.msgdefs`), one channel per topic (message encoding ``cdr``, with the
publishers' ``offered_qos_profiles`` so that ``ros2 bag play`` republishes ``/tf_static`` latched),
and the serialized CDR bytes exactly as received (subscriptions with ``raw=True``: nothing is
deserialized). ``log_time`` and ``publish_time`` are the node clock at reception [ns], which is sim
time when the node runs with ``use_sim_time``. Latched topics (``/tf_static``, the dance phase,
``robot_description``: :data:`LATCHED_TOPICS`) are subscribed transient local, so what was published
before the recorder started (the first phase, the static transforms) is recorded too; a topic whose
publishers all offer transient local durability at the start is subscribed so as well.

The file is written by :class:`xsarm_twist.core.bag_writer.BagWriter`: a chunk that cannot be
written (full disk) is cut off again and its messages counted as lost, per topic
(:attr:`RecorderNode.lost_counts`); the summary counts only what the file holds; a file deleted
while recording is noticed at the next flush check and ends the recording
(:attr:`RecorderNode.failed`). The folder belongs to the recording: it must not hold another bag
(``metadata.yaml``, ``.mcap`` or ``.db3`` files), and after the footer the recorder writes its
``metadata.yaml`` from the file's summary.

Chunks are flushed to the file (and the file to the operating system) at least every
``flush_period_s`` of wall time (:data:`FLUSH_PERIOD_S`, 0.2 s), by the message callback and by a
wall-clock timer when messages stop, so a recorder killed without :meth:`RecorderNode.close`
(SIGKILL, a crash) loses at most that much: :mod:`xsarm_twist.analysis.recording` reads such a
truncated file up to the last complete chunk. ``xsarm-twist record`` writes the summary and footer
on SIGINT, SIGTERM, SIGHUP and SIGQUIT.
"""

from __future__ import annotations

import datetime
import threading
import time
from functools import partial
from pathlib import Path

from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand, JointTrajectoryCommand
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String
from tf2_msgs.msg import TFMessage

from xsarm_twist import __version__
from xsarm_twist.core import contract
from xsarm_twist.core.bag_metadata import METADATA_FILE, write_bag_metadata
from xsarm_twist.core.bag_writer import COMPRESSIONS, BagWriter
from xsarm_twist.ros.msgdefs import message_definition, type_name_of
from xsarm_twist.ros.node_utils import (
    OUTPUT_QOS,
    TF_STATIC_QOS,
    SubscriptionEventCallbacks,
    Throttle,
    arm_prefix,
    quiet_subscription,
)

#: Name of the MCAP metadata record this recorder writes.
METADATA_NAME = contract.METADATA_NAME
#: Every topic that is not latched: reliable, volatile, deep enough not to drop a burst.
RECORD_QOS = OUTPUT_QOS
#: Latched topics: reliable, transient local (a late subscriber gets what was published before).
LATCHED_QOS = TF_STATIC_QOS
#: Topic names (relative to the arm's namespace, or absolute) that their publishers latch.
LATCHED_TOPICS = (contract.TF_STATIC, contract.DANCE_PHASE, contract.ROBOT_DESCRIPTION)
#: Storage files of a bag: a folder holding one of these already holds a recording.
STORAGE_SUFFIXES = (".mcap", ".db3")
_INFINITE_NS = 2**63 - 1
FLUSH_PERIOD_S = 0.2
"""Default longest wall time between two flushes of the file [s]: what a SIGKILL can lose."""


_MESSAGE_CLASSES = {
    "sensor_msgs/msg/JointState": JointState,
    "interbotix_xs_msgs/msg/JointGroupCommand": JointGroupCommand,
    "interbotix_xs_msgs/msg/JointSingleCommand": JointSingleCommand,
    "interbotix_xs_msgs/msg/JointTrajectoryCommand": JointTrajectoryCommand,
    "tf2_msgs/msg/TFMessage": TFMessage,
    "geometry_msgs/msg/Twist": Twist,
    "geometry_msgs/msg/TwistStamped": TwistStamped,
    "geometry_msgs/msg/Vector3Stamped": Vector3Stamped,
    "std_msgs/msg/Float64": Float64,
    "std_msgs/msg/Float64MultiArray": Float64MultiArray,
    "std_msgs/msg/String": String,
}


def default_topics(robot: str = contract.DEFAULT_ROBOT, namespace: str = "/") -> dict[str, type]:
    """The topics of a twist-monitor run (topic → message class), as the nodes name them.

    Args:
        robot: The robot name (``robot_name`` of the nodes).
        namespace: The namespace the monitor runs in: ``/`` gives ``/<robot>/joint_states`` and the
            handout's ``/end_eff_vel``; ``/arm1`` gives ``/arm1/joint_states`` and ``/arm1/end_eff_vel``
            (:func:`xsarm_twist.ros.node_utils.arm_prefix`); the commander's twist-segment outputs
            (:func:`xsarm_twist.core.contract.twist_dance_topics`) are included.
    """
    arm_ns = arm_prefix(namespace, robot)
    topics = {**contract.run_topics(arm_ns, namespace), **contract.twist_dance_topics(arm_ns),
              **contract.driver_topics(arm_ns)}
    return {name: _MESSAGE_CLASSES[type_name] for name, type_name in topics.values()}


def latched_topic(topic: str) -> bool:
    """True for a topic its publishers latch (``/tf_static``, ``…/dance/phase``, ``…/robot_description``)."""
    return any(topic == name if name.startswith("/") else topic.endswith("/" + name) for name in LATCHED_TOPICS)


def bag_in(folder: str | Path) -> list[str]:
    """The files in ``folder`` that make it a bag already (``metadata.yaml``, storage files)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir()
                  if p.name == METADATA_FILE or (p.suffix in STORAGE_SUFFIXES and p.is_file()))


DEFAULT_TOPICS: dict[str, type] = default_topics()


def _duration_yaml(ns: int, indent: str) -> str:
    # rosbag2 (Humble) writes "infinite" as the largest rmw_time_t.
    if ns >= _INFINITE_NS or ns < 0:
        sec, nsec = 2147483647, 4294967295
    else:
        sec, nsec = divmod(int(ns), 1_000_000_000)
    return f"{indent}sec: {sec}\n{indent}nsec: {nsec}\n"


def qos_profiles_yaml(profiles: list[QoSProfile]) -> str:
    """QoS profiles in the YAML of rosbag2's ``offered_qos_profiles`` (Humble's numeric enums)."""
    out = []
    for p in profiles:
        out.append(
            f"- history: {int(p.history)}\n"
            f"  depth: {int(p.depth)}\n"
            f"  reliability: {int(p.reliability)}\n"
            f"  durability: {int(p.durability)}\n"
            f"  deadline:\n{_duration_yaml(p.deadline.nanoseconds, '    ')}"
            f"  lifespan:\n{_duration_yaml(p.lifespan.nanoseconds, '    ')}"
            f"  liveliness: {int(p.liveliness)}\n"
            f"  liveliness_lease_duration:\n{_duration_yaml(p.liveliness_lease_duration.nanoseconds, '    ')}"
            f"  avoid_ros_namespace_conventions: {'true' if p.avoid_ros_namespace_conventions else 'false'}\n"
        )
    return "".join(out)


class RecorderNode(Node):
    """Subscribe to topics and write every message to one MCAP file of a bag folder.

    Args:
        path: Output file; its folder is created, and must not hold another bag already (see
            :func:`bag_in`).
        topics: Topic → message class; default :data:`DEFAULT_TOPICS`.
        metadata: Extra key/value pairs for the file's ``xsarm_twist`` metadata record (e.g.
            ``{"profile": "handout", "estimator": "midpoint"}``).
        compression: ``"zstd"``, ``"lz4"`` or ``"none"`` (chunk compression).
        chunk_size: Bytes of messages per chunk before it is compressed and written.
        flush_period_s: Wall time after which a partly filled chunk is written (and the file's
            presence checked) anyway [s], > 0.
        node_name: ROS node name.
        **node_kwargs: Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``).

    Raises:
        FileExistsError: The file exists, or its folder holds another bag.
        OSError: The file cannot be created.
        xsarm_twist.ros.msgdefs.MessageDefinitionError: A topic's type has no definition.
    """

    def __init__(
        self,
        path: str | Path,
        topics: dict[str, type] | None = None,
        *,
        metadata: dict[str, str] | None = None,
        compression: str = "zstd",
        chunk_size: int = 256 * 1024,
        flush_period_s: float = FLUSH_PERIOD_S,
        node_name: str = "xsarm_twist_recorder",
        **node_kwargs,
    ):
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}, got {compression!r}")
        if isinstance(flush_period_s, bool) or not (isinstance(flush_period_s, (int, float))
                                                    and 0.0 < flush_period_s < float("inf")):
            raise ValueError(f"flush_period_s must be a finite number > 0 [s], got {flush_period_s!r}")
        topics = dict(DEFAULT_TOPICS if topics is None else topics)
        # Definitions first: a type without one fails here, before the node and the file exist.
        type_names = {t: type_name_of(cls) for t, cls in topics.items()}
        definitions = {name: message_definition(name) for name in set(type_names.values())}
        self.path = Path(path)
        existing = bag_in(self.path.parent)
        if existing:
            raise FileExistsError(f"{self.path.parent} holds another recording already ({', '.join(existing)}); "
                                  "record into a new folder")
        super().__init__(node_name, **node_kwargs)
        self.topics: dict[str, type] = topics
        #: Messages received per topic (written + lost).
        self.received_counts: dict[str, int] = {t: 0 for t in self.topics}
        #: Messages DDS reports lost on the way to the recorder (the message_lost event), per topic.
        self.transport_lost_counts: dict[str, int] = {t: 0 for t in self.topics}
        #: Publishers that could not be matched (incompatible QoS): topic -> the policy DDS names.
        self.incompatible: dict[str, str] = {}
        #: Monotonic time of the first message received [s] (None before it).
        self.first_message_monotonic: float | None = None
        #: Why the recording stopped early (the file vanished), or None.
        self.failed: str | None = None
        self._flush_period_s = flush_period_s
        self._throttle = Throttle(self)
        self._lock = threading.Lock()
        self._closed = False
        self._errors: list[str] = []
        self.metadata_path: Path | None = None
        #: Monotonic time of :meth:`close` [s] (None before).
        self.closed_monotonic: float | None = None

        info = {
            "recorder": "xsarm_twist.ros.recorder",
            "version": __version__,
            "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "topics": " ".join(self.topics),
        }
        info.update({str(k): str(v) for k, v in (metadata or {}).items()})
        self._writer = BagWriter(self.path, profile="ros2", library=f"xsarm_twist {__version__} recorder",
                                 compression=compression, chunk_size=chunk_size, metadata={METADATA_NAME: info})
        self._schema_ids = {
            name: self._writer.add_schema(name, "ros2msg", text.encode("utf-8"))
            for name, text in sorted(definitions.items())
        }
        self._type_names = type_names
        self._channel_ids: dict[str, int] = {}
        self._topic_of: dict[int, str] = {}
        self._sequences: dict[str, int] = {}
        self._last_flush = time.monotonic()
        self._unflushed = False
        # Wall clock, also under use_sim_time: the flush bounds what a kill loses in real seconds.
        self._flush_timer = self.create_timer(flush_period_s, self._flush_if_due,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))

        for topic, cls in self.topics.items():
            self._subscribe(topic, cls)
        self.get_logger().info(f"recording {len(self.topics)} topics to {self.path}")

    def _subscribe(self, topic: str, cls) -> None:
        """A raw subscription that also hears DDS's message-lost and incompatible-QoS events."""
        qos = self._subscription_qos(topic)
        try:
            events = SubscriptionEventCallbacks(message_lost=partial(self._on_transport_lost, topic),
                                                incompatible_qos=partial(self._on_incompatible, topic),
                                                use_default_callbacks=False)
            self.create_subscription(cls, topic, partial(self._on_message, topic), qos, event_callbacks=events,
                                     raw=True)
        except (TypeError, NotImplementedError):  # an rclpy or RMW without these events
            quiet_subscription(self, cls, topic, partial(self._on_message, topic), qos, raw=True)

    def _on_transport_lost(self, topic: str, info) -> None:
        n = int(getattr(info, "total_count_change", 0))
        if n > 0:
            with self._lock:
                self.transport_lost_counts[topic] += n
            self._throttle.warn(f"lost_{topic}", f"recorder: DDS lost {n} {topic} messages before they arrived")

    def _on_incompatible(self, topic: str, info) -> None:
        kind = getattr(info, "last_policy_kind", "")
        policy = str(getattr(kind, "name", kind)).removeprefix("RMW_QOS_POLICY_")
        self.incompatible[topic] = policy
        self._throttle.warn(f"qos_{topic}", f"recorder: a publisher of {topic} has an incompatible QoS ({policy}); "
                                            "its messages are not recorded")

    def _subscription_qos(self, topic: str) -> QoSProfile:
        """Transient local for a latched topic, or for one whose publishers all latch it right now."""
        if latched_topic(topic):
            return LATCHED_QOS
        try:
            offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        except Exception:  # graph query unavailable
            offered = []
        if offered and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered):
            return LATCHED_QOS
        return RECORD_QOS

    # ------------------------------------------------------------------ writing
    def _channel_for(self, topic: str) -> int:
        """Register the topic's channel at its first message, when its publishers are known."""
        channel_id = self._channel_ids.get(topic)
        if channel_id is None:
            try:
                offered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
            except Exception:  # graph query unavailable: the subscription's own profile is the best guess
                offered = []
            if not offered:
                offered = [self._subscription_qos(topic)]
            channel_id = self._writer.add_channel(
                topic,
                "cdr",
                self._schema_ids[self._type_names[topic]],
                {"offered_qos_profiles": qos_profiles_yaml(offered)},
            )
            self._channel_ids[topic] = channel_id
            self._topic_of[channel_id] = topic
            self._sequences[topic] = 0
        return channel_id

    def _on_message(self, topic: str, data: bytes) -> None:
        now_ns = self.get_clock().now().nanoseconds
        with self._lock:
            if self._closed:
                return
            if self.first_message_monotonic is None:
                self.first_message_monotonic = time.monotonic()
            self.received_counts[topic] += 1
            channel_id = self._channel_for(topic)
            sequence = self._sequences[topic]
            self._writer.add_message(channel_id, log_time=now_ns, data=bytes(data), publish_time=now_ns,
                                     sequence=sequence)
            self._sequences[topic] = (sequence + 1) % 2**32
            self._unflushed = True
            if time.monotonic() - self._last_flush >= self._flush_period_s:
                self._flush_locked()

    def _flush_locked(self) -> None:
        self._last_flush = time.monotonic()
        self._unflushed = False
        lost_before = self._writer.lost
        if not self._writer.check():
            if self.failed is None:
                self.failed = self._writer.errors[-1]
                self.get_logger().error(f"recorder: {self.failed}; stopping")
                self.finished = True  # run_node ends the spin
            return
        if not self._writer.write_chunk():
            lost = self._writer.lost - lost_before
            self._throttle.warn("write", f"recorder: lost {lost} messages: {self._writer.errors[-1]}")

    def _flush_if_due(self) -> None:
        """Timer: write a partly filled chunk once messages have stopped coming for a while, and
        check that the file is still there."""
        with self._lock:
            if self._closed:
                return
            if self._unflushed and time.monotonic() - self._last_flush < 0.5 * self._flush_period_s:
                return
            self._flush_locked()

    def flush(self) -> None:
        """Write every message received so far to the file now, as a complete chunk."""
        with self._lock:
            if not self._closed:
                self._flush_locked()

    # ------------------------------------------------------------------ counts
    @property
    def closed(self) -> bool:
        return self._closed

    def _per_topic(self, counts: dict[int, int]) -> dict[str, int]:
        out = {t: 0 for t in self.topics}
        for cid, n in counts.items():
            out[self._topic_of[cid]] += n
        return out

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages recorded per topic: received and not lost. After :meth:`close` these are the
        file's counts (what its summary and ``metadata.yaml`` say); before, the open chunk's
        messages count too (they reach the file, or :attr:`lost_counts`, at the next write)."""
        lost = self.lost_counts
        return {t: n - lost[t] for t, n in self.received_counts.items()}

    @property
    def lost_counts(self) -> dict[str, int]:
        """Messages received but not in the file, per topic (full disk, the file deleted)."""
        return self._per_topic(self._writer.lost_counts)

    @property
    def transport_lost(self) -> int:
        """Messages DDS reported lost before they reached the recorder (all topics)."""
        return sum(self.transport_lost_counts.values())

    @property
    def write_errors(self) -> int:
        """Messages received but not in the file (the sum of :attr:`lost_counts`)."""
        return self._writer.lost

    @property
    def errors(self) -> list[str]:
        """One line per kind of failure (write, summary, deleted file, metadata)."""
        return list(self._writer.errors) + self._errors

    @property
    def warnings(self) -> list[str]:
        return list(self._writer.warnings)

    def total_messages(self) -> int:
        return sum(self.message_counts.values())

    # ------------------------------------------------------------------ finishing
    def close(self) -> None:
        """Finish the file (summary, indexes, footer), close it and write ``metadata.yaml`` beside it.
        Safe to call more than once."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self.closed_monotonic = time.monotonic()
            self._errors = []
            finished = self._writer.finish()
            if self._writer.vanished and self.failed is None:
                self.failed = self._writer.errors[-1]
            if finished:
                try:  # the folder becomes a rosbag2 bag: ros2 bag info/play open it
                    self.metadata_path = write_bag_metadata(self.path)
                except (OSError, ValueError) as exc:
                    self._errors.append(f"cannot write {METADATA_FILE} beside {self.path}: {exc}")
        for line in self.errors:
            self.get_logger().error(f"recorder: {line}")
        lost = self._writer.lost
        self.get_logger().info(f"recorded {self.total_messages()} messages to {self.path}"
                               + (f"; lost {lost}" if lost else ""))

    def on_shutdown(self) -> None:
        """Runner hook: finish the file while ROS is still up."""
        self.close()

    def destroy_node(self):
        self.close()
        return super().destroy_node()
