"""Conversions between ROS 2 messages and the numpy core, with validation.

The only module besides the nodes that touches message types. Every reader validates what it is
given and raises :class:`MessageError` (a ``ValueError``) with a sentence saying what was wrong, so
that a node can log it and carry on with the next message.

Twists are (ω, v): ``geometry_msgs/Twist.angular`` is ω [rad/s], ``.linear`` is v [m/s].
Quaternions in ROS messages are (x, y, z, w).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Transform, TransformStamped, Twist, TwistStamped

from xsarm_twist.core.comparison import joint_values_problem
from xsarm_twist.core.lie import ANG, LIN, quaternion_xyzw_from_rotation
from xsarm_twist.core.monitor import JointSample
from xsarm_twist.core.tf_graph import stamp_to_ns, tf_message_items  # noqa: F401 - re-exported for the nodes


class MessageError(ValueError):
    """A message that cannot be used, with the reason."""


# ---------------------------------------------------------------------------------------- time
def ns_to_stamp(ns: int) -> TimeMsg:
    """Integer nanoseconds (≥ 0) → ``builtin_interfaces/Time``."""
    ns = int(ns)
    if ns < 0:
        raise MessageError(f"a ROS stamp cannot be negative, got {ns} ns")
    return TimeMsg(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


# ---------------------------------------------------------------------------------- joint states
def joint_sample(msg, joint_names: Sequence[str]) -> JointSample:
    """Map a ``sensor_msgs/JointState`` to ``joint_names`` by name, never by index (pitfall 4).

    Raises:
        MessageError: name/position lengths differ, a velocity array of the wrong length, duplicate
            names, a wanted joint missing, a non-finite or implausible value in a wanted entry
            (beyond ``MAX_ABS_JOINT_POSITION`` [rad] or ``MAX_ABS_JOINT_VELOCITY`` [rad/s] of
            :mod:`xsarm_twist.core.comparison`), or a negative stamp.
    """
    names = list(msg.name)
    positions = list(msg.position)
    velocities = list(msg.velocity)
    if len(names) != len(positions):
        raise MessageError(f"JointState has {len(names)} names but {len(positions)} positions")
    if velocities and len(velocities) != len(names):
        raise MessageError(f"JointState has {len(names)} names but {len(velocities)} velocities")
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise MessageError(f"JointState names repeat: {dup}")
    index = {n: i for i, n in enumerate(names)}
    missing = tuple(n for n in joint_names if n not in index)
    if missing:
        raise MessageError(f"JointState lacks joints {list(missing)} (has {names})")
    idx = [index[n] for n in joint_names]
    q = np.array([positions[i] for i in idx], dtype=float)
    qdot = np.array([velocities[i] for i in idx], dtype=float) if velocities else None
    if not np.all(np.isfinite(q)) or (qdot is not None and not np.all(np.isfinite(qdot))):
        raise MessageError(f"JointState has a non-finite value for one of {list(joint_names)}")
    problem = joint_values_problem(q, qdot, len(idx))
    if problem is not None:
        raise MessageError(f"JointState: {problem}")
    stamp_ns = stamp_to_ns(msg.header.stamp)
    if stamp_ns < 0:
        raise MessageError(f"JointState stamp is negative ({stamp_ns} ns)")
    return JointSample(stamp_ns, q, qdot, missing)


# ------------------------------------------------------------------------------------ transforms
def transform_msg(T_parent_child: np.ndarray) -> Transform:
    """4×4 rigid transform → ``geometry_msgs/Transform`` (quaternion x, y, z, w)."""
    T = np.asarray(T_parent_child, dtype=float)
    if T.shape != (4, 4):
        raise MessageError(f"T_parent_child must have shape (4, 4), got {T.shape}")
    q = quaternion_xyzw_from_rotation(T[:3, :3])
    out = Transform()
    out.translation.x, out.translation.y, out.translation.z = (float(v) for v in T[:3, 3])
    out.rotation.x, out.rotation.y, out.rotation.z, out.rotation.w = (float(v) for v in q)
    return out


def transform_stamped(parent: str, child: str, stamp_ns: int, T_parent_child: np.ndarray) -> TransformStamped:
    """Pose of ``child`` in ``parent`` at ``stamp_ns`` → ``geometry_msgs/TransformStamped``."""
    ts = TransformStamped()
    ts.header.frame_id = parent
    ts.header.stamp = ns_to_stamp(stamp_ns)
    ts.child_frame_id = child
    ts.transform = transform_msg(T_parent_child)
    return ts


# ---------------------------------------------------------------------------------------- twists
def _fill_twist(t: Twist, V) -> None:
    V = np.asarray(V, dtype=float)
    if V.shape != (6,):
        raise MessageError(f"V must have shape (6,) as (omega, v), got {V.shape}")
    t.angular.x, t.angular.y, t.angular.z = V[ANG].tolist()
    t.linear.x, t.linear.y, t.linear.z = V[LIN].tolist()


def twist_msg(V: np.ndarray) -> Twist:
    """Twist (ω, v), shape (6,) → ``geometry_msgs/Twist`` (angular = ω, linear = v)."""
    out = Twist()
    _fill_twist(out, V)
    return out


def twist_stamped(V: np.ndarray, frame_id: str, stamp_ns: int) -> TwistStamped:
    """Twist (ω, v) in ``frame_id`` at ``stamp_ns`` → ``geometry_msgs/TwistStamped``."""
    out = TwistStamped()
    out.header.frame_id = frame_id
    out.header.stamp = ns_to_stamp(stamp_ns)
    _fill_twist(out.twist, V)
    return out


def twist_from_msg(msg: Twist) -> np.ndarray:
    """``geometry_msgs/Twist`` → (ω, v), shape (6,)."""
    return np.array(
        [msg.angular.x, msg.angular.y, msg.angular.z, msg.linear.x, msg.linear.y, msg.linear.z], dtype=float
    )
