"""A robot_state_publisher-compatible node: URDF + joint states → /tf and /tf_static.

Contract kept from ``robot_state_publisher`` (Humble): fixed joints are published once on
``/tf_static`` (transient local, so late subscribers get them), moving joints on ``/tf`` stamped with
the JointState's own stamp; mimic joints follow their master; ``publish_frequency`` [Hz] is a cap: a
joint state is turned into TF only if its stamp is at least 1/f after the last one published
(0 = every joint state). Subscribes ``joint_states`` relative to its namespace (``/px100``).
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path
from xsarm_twist.ros.conversions import MessageError, stamp_to_ns, transform_stamped
from xsarm_twist.ros.node_utils import STATE_QOS, TF_QOS, TF_STATIC_QOS, Throttle, declare, run_node


class StateTree:
    """The URDF's joints split into fixed and moving, with transforms for given positions.

    Pure computation (no ROS): ``moving_transforms(positions)`` returns ``(parent, child,
    T_parent_child)`` for every moving joint whose position (or mimic master's) is known.
    """

    def __init__(self, urdf: Urdf):
        self.urdf = urdf
        self.fixed = list(urdf.fixed_joints())
        self.moving = list(urdf.moving_joints())

    def fixed_transforms(self) -> list[tuple[str, str, np.ndarray]]:
        return [(j.parent, j.child, self.urdf.joint_transform(j, 0.0)) for j in self.fixed]

    def moving_transforms(self, positions: dict[str, float]) -> list[tuple[str, str, np.ndarray]]:
        out = []
        for j in self.moving:
            if j.mimic_joint:
                if j.mimic_joint not in positions:
                    continue
                value = j.mimic_multiplier * positions[j.mimic_joint] + j.mimic_offset
            elif j.name in positions:
                value = positions[j.name]
            else:
                continue
            out.append((j.parent, j.child, self.urdf.joint_transform(j, value)))
        return out


class StatePublisherNode(Node):
    """URDF + ``joint_states`` → ``/tf`` (moving joints) and ``/tf_static`` (fixed joints)."""

    def __init__(self, **kwargs):
        super().__init__("robot_state_publisher", **kwargs)
        description = declare(self, "robot_description", "")
        self.publish_frequency = float(declare(self, "publish_frequency", 20.0))
        if description:
            urdf = Urdf.from_string(description)
        else:
            urdf = Urdf.from_file(data_path("urdf", "px100.urdf"))
        self.tree = StateTree(urdf)
        self._min_period_ns = int(1e9 / self.publish_frequency) if self.publish_frequency > 0 else 0
        self._last_ns: int | None = None
        self._throttle = Throttle(self)
        self.tf_pub = self.create_publisher(TFMessage, "/tf", TF_QOS)
        self.tf_static_pub = self.create_publisher(TFMessage, "/tf_static", TF_STATIC_QOS)
        self.create_subscription(JointState, "joint_states", self._on_joint_state, STATE_QOS)
        self._publish_static()
        self.get_logger().info(
            f"publishing {len(self.tree.moving)} moving joints on /tf (cap {self.publish_frequency:g} Hz) "
            f"and {len(self.tree.fixed)} fixed on /tf_static"
        )

    def _publish_static(self) -> None:
        stamp = self.get_clock().now().nanoseconds
        msg = TFMessage(
            transforms=[transform_stamped(p, c, stamp, T) for p, c, T in self.tree.fixed_transforms()]
        )
        self.tf_static_pub.publish(msg)

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            names, positions = list(msg.name), list(msg.position)
            if len(names) != len(positions):
                raise MessageError(f"JointState has {len(names)} names but {len(positions)} positions")
            values = {n: float(p) for n, p in zip(names, positions) if np.isfinite(p)}
            if len(values) != len(names):
                raise MessageError("JointState has non-finite positions; those joints are skipped")
        except MessageError as exc:
            self._throttle.warn("bad_state", f"joint_states: {exc}")
            if "non-finite" not in str(exc):
                return
        stamp = stamp_to_ns(msg.header.stamp)
        if self._last_ns is not None:
            if stamp < self._last_ns:
                # time went backwards (a restarted sim clock): start over rather than stall forever
                self._throttle.warn("backwards", "joint_states stamp went backwards; resetting the rate cap")
            elif stamp - self._last_ns < self._min_period_ns or stamp == self._last_ns:
                return
        transforms = self.tree.moving_transforms(values)
        if not transforms:
            return
        self._last_ns = stamp
        self.tf_pub.publish(TFMessage(transforms=[transform_stamped(p, c, stamp, T) for p, c, T in transforms]))


def main(args=None) -> int:
    """Entry point ``state_publisher_node`` (run it in namespace /px100)."""
    return run_node(StatePublisherNode, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
