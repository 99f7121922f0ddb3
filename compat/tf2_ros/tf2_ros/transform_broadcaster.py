"""TransformBroadcaster: publishes transforms on ``/tf`` (keep-last 100, reliable, volatile)."""

from __future__ import annotations

from tf2_msgs.msg import TFMessage

__all__ = ["TransformBroadcaster"]


class TransformBroadcaster:
    """Sends transforms on ``/tf``.

    Args:
        node: the rclpy node to publish with.
        qos: QoSProfile or history depth (default: depth 100).
    """

    def __init__(self, node, qos=None) -> None:
        from rclpy.qos import QoSProfile

        if qos is None:
            qos = QoSProfile(depth=100)
        self.pub_tf = node.create_publisher(TFMessage, "/tf", qos)

    def sendTransform(self, transform) -> None:  # noqa: N802 - tf2_ros's name
        """Publish one ``geometry_msgs/TransformStamped`` or a list (any iterable) of them."""
        self.pub_tf.publish(TFMessage(transforms=_as_list(transform)))


def _as_list(transform) -> list:
    if isinstance(transform, list):
        return transform
    if hasattr(transform, "__iter__"):
        return list(transform)
    return [transform]
