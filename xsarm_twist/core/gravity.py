"""Static gravity torques of a URDF tree: what each joint's motor must exert to hold a pose.

For a revolute joint i with unit axis ω_i through the point p_i (both in the root frame), every
link k carried by the joint adds the torque of its weight about that axis:

    τ_i = Σ_k m_k ω_i · ((c_k − p_i) × (−g)),    g = (0, 0, −9.81) m/s² in the root frame,

with c_k the link's centre of mass (``<inertial><origin xyz>`` in the link frame) and m_k its
mass. This is the gravity term G(q) of the equations of motion M(q) q̈ + C(q, q̇) q̇ + G(q) = τ:
the torque that holds the arm at rest (inertia, Coriolis and friction are not included). For a
prismatic joint it is the force along the axis, Σ_k m_k ω_i · (−g). The root frame's z axis
points up, as ``world`` and ``base_link`` do in the Interbotix descriptions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .urdf import MOVING_TYPES, Urdf, UrdfError

__all__ = ["STANDARD_GRAVITY", "gravity_torques"]

STANDARD_GRAVITY = 9.81
"""|g| [m/s²] (the value Pinocchio's models and Gazebo use)."""


def _link_poses(urdf: Urdf, positions: Mapping[str, float]) -> dict[str, np.ndarray]:
    """T_root_link of every link, joints at ``positions`` (mimic joints follow; others at 0)."""
    children: dict[str, list] = {}
    for j in urdf.joints.values():
        children.setdefault(j.parent, []).append(j)
    poses = {urdf.root: np.eye(4)}
    stack = [urdf.root]
    while stack:
        link = stack.pop()
        for j in children.get(link, []):
            if j.mimic_joint is not None:
                value = j.mimic_multiplier * float(positions.get(j.mimic_joint, 0.0)) + j.mimic_offset
            else:
                value = float(positions.get(j.name, 0.0))
            poses[j.child] = poses[link] @ j.transform(value)  # a fixed joint ignores the value
            stack.append(j.child)
    return poses


def gravity_torques(urdf: Urdf, joint_names: Sequence[str], q, g: float = STANDARD_GRAVITY) -> np.ndarray:
    """Holding torque of each joint in ``joint_names`` at the positions ``q``.

    Args:
        urdf: The robot (links with ``<inertial>``; links without one weigh nothing).
        joint_names: The joints, in the order of ``q`` and of the result.
        q: Their positions, shape (n,) [rad or m]; every other joint is at 0 (mimic joints follow).
        g: Gravitational acceleration [m/s²], along −z of the root frame.

    Returns:
        τ, shape (n,) [N·m for revolute joints, N for prismatic ones, 0 for fixed]: positive τ
        turns the joint in its positive direction.

    Raises:
        ValueError: ``q`` does not have one value per joint, or a value is not finite.
        UrdfError: An unknown joint name.
    """
    names = list(joint_names)
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (len(names),):
        raise ValueError(f"q must have shape ({len(names)},) for joints {names}, got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"q must be finite, got {q.tolist()}")
    for name in names:
        if name not in urdf.joints:
            raise UrdfError(f"no joint {name!r}; joints are {list(urdf.joints)}")
    poses = _link_poses(urdf, dict(zip(names, q.tolist())))
    weight = np.array([0.0, 0.0, g])  # −g: the force that holds a unit mass up, per kg
    # links carried by each joint: the child's subtree
    children: dict[str, list[str]] = {}
    for j in urdf.joints.values():
        children.setdefault(j.parent, []).append(j.child)
    out = np.zeros(len(names))
    for i, name in enumerate(names):
        joint = urdf.joints[name]
        if joint.type not in MOVING_TYPES:
            continue
        T_root_joint = poses[joint.child]  # the joint frame is the child frame at its position
        axis = T_root_joint[:3, :3] @ joint.axis
        p_joint = T_root_joint[:3, 3]
        subtree, stack = [], [joint.child]
        while stack:
            link = stack.pop()
            subtree.append(link)
            stack.extend(children.get(link, []))
        total = 0.0
        for link in subtree:
            inertial = urdf.inertials.get(link)
            if inertial is None or inertial.mass == 0.0:
                continue
            T = poses[link]
            c = T[:3, :3] @ inertial.p_link_com + T[:3, 3]
            force = inertial.mass * weight
            if joint.type == "prismatic":
                total += float(axis @ force)
            else:
                total += float(axis @ np.cross(c - p_joint, force))
        out[i] = total
    return out
