"""Building transforms for the tf2_ros tests, and the independent oracle they are checked against."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import TransformStamped
from rclpy.time import Time
from scipy.spatial.transform import Rotation

NS = 1_000_000_000


def stamp(t_s: float):
    """``builtin_interfaces/Time`` of ``t_s`` seconds (rounded to the nanosecond)."""
    return Time(nanoseconds=round(t_s * NS)).to_msg()


def at(t_s: float) -> Time:
    return Time(nanoseconds=round(t_s * NS))


def transform(parent: str, child: str, t_s: float, xyz=(0.0, 0.0, 0.0), quat_xyzw=(0.0, 0.0, 0.0, 1.0)):
    """``geometry_msgs/TransformStamped``: the pose of ``child`` in ``parent`` at ``t_s``."""
    m = TransformStamped()
    m.header.frame_id = parent
    m.header.stamp = stamp(t_s)
    m.child_frame_id = child
    m.transform.translation.x, m.transform.translation.y, m.transform.translation.z = (float(v) for v in xyz)
    r = m.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in quat_xyzw)
    return m


def rotvec_quat(rotvec) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation vector, by scipy (scalar last, as geometry_msgs has it)."""
    return tuple(Rotation.from_rotvec(rotvec).as_quat())


def pose(xyz, quat_xyzw) -> np.ndarray:
    """4x4 pose from a translation and an (x, y, z, w) quaternion, by scipy."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    T[:3, 3] = xyz
    return T


def pose_of(msg) -> np.ndarray:
    """4x4 pose of a ``TransformStamped`` (parent <- child)."""
    t, r = msg.transform.translation, msg.transform.rotation
    return pose((t.x, t.y, t.z), (r.x, r.y, r.z, r.w))


def interpolated(t_s: float, t0: float, xyz0, q0, t1: float, xyz1, q1) -> np.ndarray:
    """The pose at ``t_s`` between two samples: translation linear, rotation by scipy's Slerp."""
    from scipy.spatial.transform import Slerp

    a = (t_s - t0) / (t1 - t0)
    rot = Slerp([t0, t1], Rotation.from_quat([q0, q1]))([t_s])[0]
    T = np.eye(4)
    T[:3, :3] = rot.as_matrix()
    T[:3, 3] = (1 - a) * np.asarray(xyz0, float) + a * np.asarray(xyz1, float)
    return T
