"""TransformListener: fills a Buffer from ``/tf`` and ``/tf_static``.

Subscriptions as tf2_ros makes them: ``/tf`` reliable, volatile, keep-last 100; ``/tf_static``
reliable, transient-local (so a late joiner receives what static broadcasters latched), keep-last
100; both in a reentrant callback group of their own, so a callback waiting on the buffer does not
block them under a multi-threaded executor. ``spin_thread=True`` spins the node in a thread of its own
with a single-threaded executor in the node's context (stopped when the listener is deleted).
"""

from __future__ import annotations

from threading import Thread

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from tf2_msgs.msg import TFMessage

__all__ = ["DEFAULT_STATIC_TF_TOPIC", "DEFAULT_TF_TOPIC", "TransformListener"]

DEFAULT_TF_TOPIC = "/tf"
DEFAULT_STATIC_TF_TOPIC = "/tf_static"


class TransformListener:
    """Listens to dynamic and static transforms and hands them to ``buffer``.

    Args:
        buffer: the ``tf2_ros.Buffer`` (any object with ``set_transform``/``set_transform_static``).
        node: the rclpy node to subscribe with.
        spin_thread: spin ``node`` in a dedicated thread.
        qos: QoSProfile or history depth for ``/tf``.
        static_qos: QoSProfile or history depth for ``/tf_static``.
        tf_topic: topic of dynamic transforms.
        tf_static_topic: topic of static transforms.
    """

    def __init__(self, buffer, node, *, spin_thread: bool = False, qos=None, static_qos=None,
                 tf_topic: str = DEFAULT_TF_TOPIC, tf_static_topic: str = DEFAULT_STATIC_TF_TOPIC) -> None:
        if qos is None:
            qos = QoSProfile(depth=100, durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
        if static_qos is None:
            static_qos = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                                    history=HistoryPolicy.KEEP_LAST)
        self.buffer = buffer
        self.node = node
        self.group = ReentrantCallbackGroup()
        self.tf_sub = node.create_subscription(TFMessage, tf_topic, self.callback, qos, callback_group=self.group)
        self.tf_static_sub = node.create_subscription(
            TFMessage, tf_static_topic, self.static_callback, static_qos, callback_group=self.group)
        if spin_thread:
            self.executor = SingleThreadedExecutor(context=node.context)

            def run() -> None:
                self.executor.add_node(self.node)
                self.executor.spin()
                self.executor.remove_node(self.node)

            self.dedicated_listener_thread = Thread(target=run, daemon=True)
            self.dedicated_listener_thread.start()

    def __del__(self) -> None:
        if hasattr(self, "dedicated_listener_thread") and hasattr(self, "executor"):
            self.executor.shutdown()
            self.dedicated_listener_thread.join()
        if hasattr(self, "tf_static_sub"):
            self.unregister()

    def unregister(self) -> None:
        """Destroy both subscriptions."""
        self.node.destroy_subscription(self.tf_sub)
        self.node.destroy_subscription(self.tf_static_sub)

    def callback(self, data: TFMessage) -> None:
        for transform in data.transforms:
            self.buffer.set_transform(transform, "default_authority")

    def static_callback(self, data: TFMessage) -> None:
        for transform in data.transforms:
            self.buffer.set_transform_static(transform, "default_authority")
