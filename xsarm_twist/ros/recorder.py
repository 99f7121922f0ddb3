"""Record topics to an MCAP file that Foxglove, PlotJuggler and ``ros2 bag`` open.

The file follows MCAP's ``ros2`` profile, as ``ros2 bag record -s mcap`` writes it: one schema per
message type (encoding ``ros2msg``, named ``pkg/msg/Type``, the full definition from
:mod:`xsarm_twist.ros.msgdefs`), one channel per topic (message encoding ``cdr``, with the
publishers' ``offered_qos_profiles`` so that ``ros2 bag play`` republishes ``/tf_static`` latched),
and the serialized CDR bytes exactly as received (subscriptions with ``raw=True``: nothing is
deserialized). ``log_time`` and ``publish_time`` are the node clock at reception [ns], which is sim
time when the node runs with ``use_sim_time``.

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
from interbotix_xs_msgs.msg import JointGroupCommand
from mcap.writer import CompressionType, Writer
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String
from tf2_msgs.msg import TFMessage

from xsarm_twist import __version__
from xsarm_twist.core import contract
from xsarm_twist.core.bag_metadata import write_bag_metadata
from xsarm_twist.ros.msgdefs import message_definition, type_name_of
from xsarm_twist.ros.node_utils import (
    OUTPUT_QOS,
    TF_STATIC_QOS,
    Throttle,
    arm_prefix,
    quiet_subscription,
)

#: Name of the MCAP metadata record this recorder writes.
METADATA_NAME = contract.METADATA_NAME
COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
#: Every topic other than /tf_static: reliable, volatile, deep enough not to drop a burst.
RECORD_QOS = OUTPUT_QOS
_INFINITE_NS = 2**63 - 1
FLUSH_PERIOD_S = 0.2
"""Default longest wall time between two flushes of the file [s]: what a SIGKILL can lose."""


_MESSAGE_CLASSES = {
    "sensor_msgs/msg/JointState": JointState,
    "interbotix_xs_msgs/msg/JointGroupCommand": JointGroupCommand,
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
    topics = {**contract.run_topics(arm_ns, namespace), **contract.twist_dance_topics(arm_ns)}
    return {name: _MESSAGE_CLASSES[type_name] for name, type_name in topics.values()}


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
    """Subscribe to topics and write every message to an MCAP file.

    Args:
        path: Output file (its directory is created).
        topics: Topic → message class; default :data:`DEFAULT_TOPICS`.
        metadata: Extra key/value pairs for the file's ``xsarm_twist`` metadata record (e.g.
            ``{"profile": "handout", "estimator": "midpoint"}``).
        compression: ``"zstd"``, ``"lz4"`` or ``"none"`` (chunk compression).
        chunk_size: Bytes of messages per chunk before it is compressed and written.
        flush_period_s: Wall time after which a partly filled chunk is written (and the file
            flushed to the operating system) anyway [s], > 0.
        node_name: ROS node name.
        **node_kwargs: Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``).

    Raises:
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
        super().__init__(node_name, **node_kwargs)
        self.path = Path(path)
        self.topics: dict[str, type] = topics
        #: Messages written per topic.
        self.message_counts: dict[str, int] = {t: 0 for t in self.topics}
        #: Messages that could not be written (each is logged, throttled).
        self.write_errors = 0
        self._flush_period_s = flush_period_s
        self._throttle = Throttle(self)
        self._lock = threading.Lock()
        self._closed = False

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
        self._writer.start(profile="ros2", library=f"xsarm_twist {__version__} recorder")
        info = {
            "recorder": "xsarm_twist.ros.recorder",
            "version": __version__,
            "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "topics": " ".join(self.topics),
        }
        info.update({str(k): str(v) for k, v in (metadata or {}).items()})
        self._writer.add_metadata(METADATA_NAME, info)
        self._schema_ids = {
            name: self._writer.register_schema(name, "ros2msg", text.encode("utf-8"))
            for name, text in sorted(definitions.items())
        }
        self._type_names = type_names
        self._channel_ids: dict[str, int] = {}
        self._sequences: dict[str, int] = {}
        self._last_flush = time.monotonic()
        self._unflushed = False
        # Wall clock, also under use_sim_time: the flush bounds what a kill loses in real seconds.
        self._flush_timer = self.create_timer(flush_period_s, self._flush_if_due,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))

        for topic, cls in self.topics.items():
            qos = TF_STATIC_QOS if topic == contract.TF_STATIC else RECORD_QOS
            quiet_subscription(self, cls, topic, partial(self._on_message, topic), qos, raw=True)
        self.get_logger().info(f"recording {len(self.topics)} topics to {self.path}")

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
                offered = [TF_STATIC_QOS if topic == contract.TF_STATIC else RECORD_QOS]
            channel_id = self._writer.register_channel(
                topic,
                "cdr",
                self._schema_ids[self._type_names[topic]],
                {"offered_qos_profiles": qos_profiles_yaml(offered)},
            )
            self._channel_ids[topic] = channel_id
            self._sequences[topic] = 0
        return channel_id

    def _on_message(self, topic: str, data: bytes) -> None:
        now_ns = self.get_clock().now().nanoseconds
        with self._lock:
            if self._closed:
                return
            try:
                channel_id = self._channel_for(topic)
                sequence = self._sequences[topic]
                self._writer.add_message(channel_id, log_time=now_ns, data=bytes(data), publish_time=now_ns,
                                         sequence=sequence)
                self._sequences[topic] = (sequence + 1) % 2**32
                self.message_counts[topic] += 1
                self._unflushed = True
                if time.monotonic() - self._last_flush >= self._flush_period_s:
                    self._flush_locked()
            except Exception as exc:  # a full disk must not take the monitor's process down
                self.write_errors += 1
                self._throttle.warn("write", f"recorder: cannot write a {topic} message to {self.path}: {exc}")

    def _flush_locked(self) -> None:
        self._last_flush = time.monotonic()
        self._unflushed = False
        self._writer.flush()  # finishes the open chunk, writes it and flushes the file object

    def _flush_if_due(self) -> None:
        """Timer: write a partly filled chunk once messages have stopped coming for a while."""
        with self._lock:
            if self._closed or not self._unflushed:
                return
            if time.monotonic() - self._last_flush < 0.5 * self._flush_period_s:
                return
            try:
                self._flush_locked()
            except Exception as exc:
                self.write_errors += 1
                self._throttle.warn("flush", f"recorder: cannot flush {self.path}: {exc}")

    def flush(self) -> None:
        """Write every message received so far to the file now, as a complete chunk."""
        with self._lock:
            if not self._closed:
                self._flush_locked()

    # ------------------------------------------------------------------ finishing
    @property
    def closed(self) -> bool:
        return self._closed

    def total_messages(self) -> int:
        return sum(self.message_counts.values())

    def close(self) -> None:
        """Finish the file (summary, indexes, footer) and close it. Safe to call more than once."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()
            except Exception as exc:
                self.get_logger().error(f"recorder: cannot finish {self.path}: {exc}")
            finally:
                try:
                    self._file.close()
                except OSError as exc:
                    self.get_logger().error(f"recorder: cannot close {self.path}: {exc}")
                try:  # the folder becomes a rosbag2 bag: ros2 bag info/play open it
                    write_bag_metadata(self.path)
                except (OSError, ValueError) as exc:
                    self.get_logger().error(f"recorder: cannot write the bag metadata beside {self.path}: {exc}")
        self.get_logger().info(f"recorded {self.total_messages()} messages to {self.path}")

    def on_shutdown(self) -> None:
        """Runner hook: finish the file while ROS is still up."""
        self.close()

    def destroy_node(self):
        self.close()
        return super().destroy_node()
