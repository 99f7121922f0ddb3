"""A robot_state_publisher-compatible node: URDF + joint states → /tf and /tf_static.

Contract kept from ``robot_state_publisher`` (Humble): fixed joints are published once on
``/tf_static`` (transient local, so late subscribers get them), moving joints on ``/tf`` stamped with
the JointState's own stamp; mimic joints follow their master; ``publish_frequency`` [Hz] is a cap: a
joint state is turned into TF only if its stamp is at least 1/f after the last one published
(0 = every joint state). Subscribes ``/<robot>/joint_states``: ``/<robot_name>`` in the root
namespace, else the node's own namespace (:func:`xsarm_twist.ros.node_utils.arm_prefix`), so a bare
``state_publisher_node`` and one started in ``/px100`` both read ``/px100/joint_states``. Without a
``robot_description`` parameter it publishes the shipped PX100 with its links named
``<robot_name>/...`` (``arm1/base_link`` for ``robot_name:=arm1``), fixed ``world`` → ``<robot_name>/base_link``.
Like robot_state_publisher, it publishes the URDF it uses on ``/<robot>/robot_description``
(``std_msgs/String``, transient local: RViz's RobotModel and Foxglove's 3D panel get it whenever
they connect).

Every stamp comes from the node clock: ``/tf`` carries the joint states' stamps (the driver's
clock), ``/tf_static`` the node clock at the moment it is published. On a simulated clock (sim time,
or the lock-stepped ``--fast`` runner, which takes over the clock after the node is built) the
static transforms are published again, once, when the node's clock has become the simulated one,
so that ``/tf_static`` and ``/tf`` share one time base.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import TransformStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from xsarm_twist.core import contract
from xsarm_twist.core.lie import quaternion_xyzw_from_rotation
from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import px100_description
from xsarm_twist.ros.conversions import stamp_to_ns, transform_stamped
from xsarm_twist.ros.node_utils import (
    STATE_QOS,
    TF_QOS,
    TF_STATIC_QOS,
    ParameterError,
    Throttle,
    arm_namespace,
    check_number,
    check_robot_name,
    declare,
    quiet_publisher,
    run_node,
)

#: robot_description is latched, as robot_state_publisher serves it.
DESCRIPTION_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    reliability=ReliabilityPolicy.RELIABLE,
)


def _quat_mul(a, b):
    """Hamilton product of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


class StateTree:
    """The URDF's joints split into fixed and moving, with transforms for given positions.

    Pure computation (no ROS). ``moving_poses(positions)`` returns ``(parent, child, translation,
    quaternion_xyzw)`` for every moving joint whose position (or mimic master's) is known; it works
    on plain floats from each joint's precomputed origin, since it runs for every joint state.
    ``moving_transforms`` gives the same as 4×4 matrices through the URDF model (the reference).
    """

    def __init__(self, urdf: Urdf):
        self.urdf = urdf
        self.fixed = list(urdf.fixed_joints())
        self.moving = list(urdf.moving_joints())
        self._origins = {}
        for j in self.moving:
            T = j.T_parent_joint
            self._origins[j.name] = (
                tuple(float(v) for v in T[:3, 3]),
                tuple(float(v) for v in quaternion_xyzw_from_rotation(T[:3, :3])),
                tuple(float(v) for v in j.axis),
                tuple(float(v) for v in T[:3, :3] @ j.axis),
            )

    def fixed_transforms(self) -> list[tuple[str, str, np.ndarray]]:
        return [(j.parent, j.child, self.urdf.joint_transform(j, 0.0)) for j in self.fixed]

    def _value(self, j, positions: dict[str, float]) -> float | None:
        if j.mimic_joint:
            if j.mimic_joint not in positions:
                return None
            return j.mimic_multiplier * positions[j.mimic_joint] + j.mimic_offset
        return positions.get(j.name)

    def moving_transforms(self, positions: dict[str, float]) -> list[tuple[str, str, np.ndarray]]:
        out = []
        for j in self.moving:
            value = self._value(j, positions)
            if value is not None:
                out.append((j.parent, j.child, self.urdf.joint_transform(j, value)))
        return out

    def moving_poses(self, positions: dict[str, float]) -> list[tuple[str, str, tuple, tuple]]:
        out = []
        for j in self.moving:
            value = self._value(j, positions)
            if value is None:
                continue
            p0, q0, axis, axis_parent = self._origins[j.name]
            if j.type == "prismatic":
                p = (p0[0] + axis_parent[0] * value, p0[1] + axis_parent[1] * value, p0[2] + axis_parent[2] * value)
                q = q0
            else:
                s, c = math.sin(0.5 * value), math.cos(0.5 * value)
                p = p0
                q = _quat_mul(q0, (axis[0] * s, axis[1] * s, axis[2] * s, c))
            out.append((j.parent, j.child, p, q))
        return out


def _transform_stamped(parent: str, child: str, stamp, p, q) -> TransformStamped:
    ts = TransformStamped()
    ts.header.frame_id = parent
    ts.header.stamp = stamp
    ts.child_frame_id = child
    t, r = ts.transform.translation, ts.transform.rotation
    t.x, t.y, t.z = p
    r.x, r.y, r.z, r.w = q
    return ts


class StatePublisherNode(Node):
    """URDF + ``joint_states`` → ``/tf`` (moving joints) and ``/tf_static`` (fixed joints)."""

    def __init__(self, **kwargs):
        super().__init__("robot_state_publisher", **kwargs)
        self.robot = check_robot_name(declare(self, "robot_name", "px100"))
        description = declare(self, "robot_description", "")
        # 0 = every joint state; else a cap [Hz], at most what any arm sends
        self.publish_frequency = check_number("publish_frequency", declare(self, "publish_frequency", 20.0),
                                              low=0.1, high=1000.0, allow=(0.0,))
        if not description:
            description = px100_description(self.robot)
        try:
            urdf = Urdf.from_string(description)
        except ValueError as exc:
            raise ParameterError(f"parameter 'robot_description': {' '.join(str(exc).split())[:300]}") from None
        self.tree = StateTree(urdf)
        self._min_period_ns = int(1e9 / self.publish_frequency) if self.publish_frequency > 0 else 0
        self._last_ns: int | None = None
        self._reuse: dict[str, TransformStamped] = {}
        self._tf_msg = TFMessage()
        self._throttle = Throttle(self)
        self.tf_pub = quiet_publisher(self, TFMessage, contract.TF, TF_QOS)
        self.tf_static_pub = quiet_publisher(self, TFMessage, contract.TF_STATIC, TF_STATIC_QOS)
        ns = arm_namespace(self, self.robot)
        self.description_pub = self.create_publisher(
            String, f"{ns}/{contract.ROBOT_DESCRIPTION}", DESCRIPTION_QOS
        )
        self.description_pub.publish(String(data=description))
        self.create_subscription(JointState, f"{ns}/{contract.JOINT_STATES}", self._on_joint_state, STATE_QOS)
        self._static_sim_time: bool | None = None  # the clock kind of the last /tf_static
        # Published from the first executor turn rather than here: whoever runs the node (the
        # lock-stepped runner, use_sim_time) has set its clock by then, so the first /tf_static
        # already carries the stamp of the clock /tf will use.
        self._static_timer = self.create_timer(0.0, self._first_static, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"publishing {len(self.tree.moving)} moving joints on /tf (cap {self.publish_frequency:g} Hz) "
            f"and {len(self.tree.fixed)} fixed on /tf_static"
        )

    def _first_static(self) -> None:
        self._static_timer.cancel()
        if self._static_sim_time is None:
            self._publish_static()

    def _publish_static(self) -> None:
        """Publish the fixed joints, stamped from the node clock (deferred while it reads 0)."""
        clock = self.get_clock()
        stamp = clock.now().nanoseconds
        if stamp == 0:  # sim time before the first /clock: wait for a real stamp
            return
        self._static_sim_time = clock.ros_time_is_active
        msg = TFMessage(
            transforms=[transform_stamped(p, c, stamp, T) for p, c, T in self.tree.fixed_transforms()]
        )
        self.tf_static_pub.publish(msg)

    def _on_joint_state(self, msg: JointState) -> None:
        if self._static_sim_time is not self.get_clock().ros_time_is_active:
            self._publish_static()  # first time, or the clock became the simulated one
        names, positions = msg.name, msg.position
        if len(names) != len(positions):
            self._throttle.warn("bad_state", f"joint_states ignored: {len(names)} names but {len(positions)} positions")
            return
        values = {n: p for n, p in zip(names, positions.tolist()) if math.isfinite(p)}
        if len(values) != len(names):
            self._throttle.warn("non_finite", "joint_states: non-finite positions; those joints are skipped")
        stamp = stamp_to_ns(msg.header.stamp)
        if self._last_ns is not None:
            if stamp < self._last_ns:
                # time went backwards (a restarted sim clock): start over rather than stall forever
                self._throttle.warn("backwards", "joint_states stamp went backwards; resetting the rate cap")
            elif stamp - self._last_ns < self._min_period_ns or stamp == self._last_ns:
                return
        poses = self.tree.moving_poses(values)
        if not poses:
            return
        self._last_ns = stamp
        # the messages are serialised by publish(): one reusable TransformStamped per joint
        transforms = []
        for parent, child, p, q in poses:
            ts = self._reuse.get(child)
            if ts is None:
                ts = self._reuse[child] = _transform_stamped(parent, child, msg.header.stamp, p, q)
            else:
                ts.header.stamp = msg.header.stamp
                t, r = ts.transform.translation, ts.transform.rotation
                t.x, t.y, t.z = p
                r.x, r.y, r.z, r.w = q
            transforms.append(ts)
        self._tf_msg.transforms = transforms
        self.tf_pub.publish(self._tf_msg)


def main(args=None) -> int:
    """Entry point ``state_publisher_node`` (serves ``/px100`` unless given a namespace or ``robot_name``)."""
    return run_node(StatePublisherNode, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
