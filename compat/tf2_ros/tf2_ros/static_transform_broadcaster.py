"""StaticTransformBroadcaster: latches transforms on ``/tf_static`` for late joiners.

The publisher is transient-local with depth 1, so only the last message is kept for a subscriber
that joins later: each ``sendTransform`` therefore publishes every static transform this
broadcaster has sent so far, one per child frame. As in tf2_ros's Python broadcaster (Jazzy and
newer), the first transform sent for a child frame is the one kept: a later one for the same child
is not published (the C++ broadcaster replaces it instead; docs/environment.md).
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile
from tf2_msgs.msg import TFMessage

from .transform_broadcaster import _as_list

__all__ = ["StaticTransformBroadcaster"]


class StaticTransformBroadcaster:
    """Sends static transforms on ``/tf_static``.

    Args:
        node: the rclpy node to publish with.
        qos: QoSProfile or history depth (default: depth 1, transient local).
    """

    def __init__(self, node, qos=None) -> None:
        if qos is None:
            qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
        self.pub_tf = node.create_publisher(TFMessage, "/tf_static", qos)
        self.net_message = TFMessage()
        self._child_frame_ids: set[str] = set()

    def sendTransform(self, transform) -> None:  # noqa: N802 - tf2_ros's name
        """Add one transform or a list of them (children not sent before) to the latched set and publish
        the whole set."""
        for t in _as_list(transform):
            if t.child_frame_id not in self._child_frame_ids:
                self._child_frame_ids.add(t.child_frame_id)
                self.net_message.transforms.append(t)
        self.pub_tf.publish(self.net_message)
