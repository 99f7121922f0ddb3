"""A small URDF reader: the kinematic tree (links, joints, origins, axes, limits, mimic).

Why our own parser rather than urdfpy / yourdfpy / urdf_parser_py: the kinematics needs only the
joints — type, parent, child, origin xyz/rpy, axis, limits and mimic — and the tree they form.
The available parsers pull in heavy dependencies (trimesh, networkx, lxml, meshes loaded eagerly)
or a ROS installation, while ``core`` must run with numpy alone. ``xml.etree`` from the standard
library reads everything we need in ~300 lines, and we can make every malformed file fail with a
message that names the element at fault. Of each link's ``<inertial>``, the mass and the centre of
mass (``<origin xyz>`` in the link frame) are read, for the gravity load
(:mod:`xsarm_twist.core.gravity`); the inertia tensor, visual, collision, transmission and gazebo
elements are ignored.

Conventions: ``T_parent_joint`` is the joint frame in the parent link's frame, built from
``<origin xyz rpy>`` as Rz(yaw)·Ry(pitch)·Rx(roll) (the URDF convention, fixed axes X-Y-Z). The
child link frame coincides with the joint frame at zero joint position, so
``T_parent_child(q) = T_parent_joint @ motion(axis, q)``. Lengths [m], angles [rad].

Example:
    >>> from xsarm_twist.resources import data_path
    >>> urdf = Urdf.from_file(data_path("urdf", "px100.urdf"))
    >>> [j.name for j in urdf.chain("px100/base_link", "px100/ee_gripper_link") if j.type != "fixed"]
    ['waist', 'shoulder', 'elbow', 'wrist_angle']
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .lie import exp_so3

__all__ = ["JOINT_TYPES", "MOVING_TYPES", "UrdfError", "UrdfJoint", "LinkInertial", "Urdf", "rpy_to_rotation"]

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
"""Joint types of the URDF specification."""
MOVING_TYPES = ("revolute", "continuous", "prismatic")
"""One-degree-of-freedom joint types this package can move (floating/planar are parsed only)."""


class UrdfError(ValueError):
    """A URDF file is malformed or a query names something it does not contain."""


def rpy_to_rotation(rpy) -> np.ndarray:
    """Return Rz(yaw)·Ry(pitch)·Rx(roll), the URDF ``<origin rpy>`` convention.

    Args:
        rpy: (roll, pitch, yaw) [rad].

    Returns:
        Rotation matrix, shape (3, 3).
    """
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True, eq=False)
class UrdfJoint:
    """One ``<joint>`` element.

    Attributes:
        name: Joint name.
        type: One of :data:`JOINT_TYPES`.
        parent: Parent link name.
        child: Child link name.
        T_parent_joint: Joint frame in the parent link frame (from ``<origin>``), shape (4, 4) [m].
        axis: Unit joint axis in the joint frame, shape (3,) (URDF default (1, 0, 0)).
        lower: Lower position limit [rad or m]; −inf for continuous, 0 for fixed.
        upper: Upper position limit [rad or m]; +inf for continuous, 0 for fixed.
        velocity: Velocity limit [rad/s or m/s]; inf when absent.
        effort: Effort limit [N·m or N]; inf when absent.
        mimic_joint: Name of the joint this one mimics, or None.
        mimic_multiplier: q = multiplier · q_mimicked + offset.
        mimic_offset: See ``mimic_multiplier`` [rad or m].
    """

    name: str
    type: str
    parent: str
    child: str
    T_parent_joint: np.ndarray = field(repr=False)
    axis: np.ndarray
    lower: float
    upper: float
    velocity: float
    effort: float
    mimic_joint: str | None = None
    mimic_multiplier: float = 1.0
    mimic_offset: float = 0.0

    def transform(self, position=0.0) -> np.ndarray:
        """Return T_parent_child at joint position(s) ``position`` [rad or m].

        Revolute/continuous: rotation about ``axis``; prismatic: translation along ``axis``;
        fixed: the origin alone (``position`` ignored).

        Args:
            position: Joint position(s), scalar or shape (...,).

        Returns:
            T_parent_child, shape (..., 4, 4).

        Raises:
            UrdfError: floating or planar joints (need more than one coordinate).
        """
        pos = np.asarray(position, dtype=np.float64)
        T = np.broadcast_to(self.T_parent_joint, pos.shape + (4, 4)).copy()
        if self.type == "fixed":
            return T
        if self.type in ("revolute", "continuous"):
            motion = np.zeros(pos.shape + (4, 4))
            motion[..., :3, :3] = exp_so3(pos[..., None] * self.axis)
            motion[..., 3, 3] = 1.0
            return T @ motion
        if self.type == "prismatic":
            motion = np.broadcast_to(np.eye(4), pos.shape + (4, 4)).copy()
            motion[..., :3, 3] = pos[..., None] * self.axis
            return T @ motion
        raise UrdfError(f"joint {self.name!r}: type {self.type!r} has no single-coordinate motion")


@dataclass(frozen=True)
class LinkInertial:
    """Mass and centre of mass of one link (its ``<inertial>``).

    Attributes:
        mass: [kg], >= 0.
        p_link_com: Centre of mass in the link frame, shape (3,) [m].
    """

    mass: float
    p_link_com: np.ndarray = field(repr=False)


@dataclass(frozen=True, eq=False)
class Urdf:
    """A parsed robot description: its links, joints and tree root.

    Attributes:
        name: ``<robot name>``.
        links: Link names in file order.
        joints: Joints by name, in file order.
        root: The one link that is no joint's child.
        inertials: Mass and centre of mass of every link that has an ``<inertial>``.
    """

    name: str
    links: tuple[str, ...]
    joints: dict[str, UrdfJoint]
    root: str
    _parent_joint: dict[str, str] = field(repr=False, default_factory=dict)
    inertials: dict[str, LinkInertial] = field(repr=False, default_factory=dict)

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_file(cls, path) -> Urdf:
        """Parse a URDF file.

        Args:
            path: File path (str or Path).

        Raises:
            UrdfError: the file is not well-formed XML or not a valid kinematic tree.
            FileNotFoundError: no such file.
        """
        path = Path(path)
        text = path.read_text(encoding="utf-8")
        try:
            return cls.from_string(text)
        except UrdfError as err:
            raise UrdfError(f"{path}: {err}") from None

    @classmethod
    def from_string(cls, xml: str) -> Urdf:
        """Parse URDF XML text.

        Raises:
            UrdfError: not well-formed XML, missing/invalid attributes, unknown links, a link with
                two parents, loops, or no unique root. The message names the element.
        """
        try:
            root_el = ET.fromstring(xml)
        except ET.ParseError as err:
            raise UrdfError(f"not well-formed XML: {err}") from None
        if root_el.tag != "robot":
            raise UrdfError(f"root element must be <robot>, got <{root_el.tag}>")
        name = _attr(root_el, "name", "<robot>")

        links: list[str] = []
        link_set: set[str] = set()  # a set, so that a URDF of n links is read in O(n)
        inertials: dict[str, LinkInertial] = {}
        for el in root_el.findall("link"):
            lname = _attr(el, "name", "<link>")
            if lname in link_set:
                raise UrdfError(f"link {lname!r} is defined twice")
            links.append(lname)
            link_set.add(lname)
            inertial = el.find("inertial")
            if inertial is not None:
                inertials[lname] = _parse_inertial(inertial, f"link {lname!r} <inertial>")
        if not links:
            raise UrdfError(f"robot {name!r} has no <link>")

        joints: dict[str, UrdfJoint] = {}
        parent_joint: dict[str, str] = {}
        for el in root_el.findall("joint"):
            joint = _parse_joint(el)
            if joint.name in joints:
                raise UrdfError(f"joint {joint.name!r} is defined twice")
            for role, lname in (("parent", joint.parent), ("child", joint.child)):
                if lname not in link_set:
                    raise UrdfError(f"joint {joint.name!r}: {role} link {lname!r} is not a <link>")
            if joint.child in parent_joint:
                raise UrdfError(
                    f"link {joint.child!r} is the child of two joints: "
                    f"{parent_joint[joint.child]!r} and {joint.name!r}"
                )
            joints[joint.name] = joint
            parent_joint[joint.child] = joint.name

        for joint in joints.values():
            if joint.mimic_joint is not None and joint.mimic_joint not in joints:
                raise UrdfError(f"joint {joint.name!r}: <mimic joint={joint.mimic_joint!r}> is not a joint")

        roots = [lname for lname in links if lname not in parent_joint]
        if len(roots) != 1:
            if not roots:
                raise UrdfError("no root link: every link has a parent joint (a loop)")
            raise UrdfError(f"more than one root link (disconnected tree): {roots}")
        # every link must be reachable from the root; the rest hang on a loop
        children: dict[str, list[str]] = {}
        for joint in joints.values():
            children.setdefault(joint.parent, []).append(joint.child)
        seen, stack = {roots[0]}, [roots[0]]
        while stack:
            for c in children.get(stack.pop(), []):
                if c not in seen:
                    seen.add(c)
                    stack.append(c)
        unreachable = [lname for lname in links if lname not in seen]
        if unreachable:
            raise UrdfError(f"links not reachable from root {roots[0]!r} (a loop): {unreachable}")
        return cls(name, tuple(links), joints, roots[0], parent_joint, inertials)

    # ---------------------------------------------------------------- queries
    def joint(self, name: str) -> UrdfJoint:
        """Return the joint ``name``.

        Raises:
            UrdfError: no such joint (the message lists the joints).
        """
        try:
            return self.joints[name]
        except KeyError:
            raise UrdfError(f"no joint {name!r}; joints are {list(self.joints)}") from None

    def parent_joint(self, link: str) -> UrdfJoint | None:
        """Return the joint whose child is ``link`` (None for the root)."""
        self._check_link(link, "link")
        jname = self._parent_joint.get(link)
        return None if jname is None else self.joints[jname]

    def chain(self, base_link: str, tip_link: str) -> list[UrdfJoint]:
        """Return the joints from ``base_link`` down to ``tip_link``, base first.

        Args:
            base_link: An ancestor link of ``tip_link`` (or ``tip_link`` itself: empty chain).
            tip_link: The link at the end of the chain.

        Raises:
            UrdfError: an unknown link, or ``base_link`` is not an ancestor of ``tip_link``.
        """
        self._check_link(base_link, "base_link")
        self._check_link(tip_link, "tip_link")
        out: list[UrdfJoint] = []
        link = tip_link
        while link != base_link:
            jname = self._parent_joint.get(link)
            if jname is None:
                path = [tip_link] + [j.parent for j in out]
                raise UrdfError(
                    f"{base_link!r} is not an ancestor of {tip_link!r} "
                    f"(path from the tip up to the root: {' <- '.join(path)})"
                )
            joint = self.joints[jname]
            out.append(joint)
            link = joint.parent
        out.reverse()
        return out

    def joint_transform(self, joint: UrdfJoint | str, position=0.0) -> np.ndarray:
        """Return T_parent_child of ``joint`` (a UrdfJoint or its name) at ``position``.

        See :meth:`UrdfJoint.transform`.
        """
        if isinstance(joint, str):
            joint = self.joint(joint)
        return joint.transform(position)

    def fixed_joints(self) -> list[UrdfJoint]:
        """Return the fixed joints in file order."""
        return [j for j in self.joints.values() if j.type == "fixed"]

    def moving_joints(self) -> list[UrdfJoint]:
        """Return the non-fixed joints in file order (mimic joints included)."""
        return [j for j in self.joints.values() if j.type != "fixed"]

    def _check_link(self, link: str, role: str) -> None:
        if link not in self.links:
            import difflib

            close = difflib.get_close_matches(link, self.links, n=3)
            hint = f"; did you mean {close}?" if close else f"; links are {list(self.links)}"
            raise UrdfError(f"{role} {link!r} is not a link of robot {self.name!r}{hint}")


# -------------------------------------------------------------------- element parsing


def _attr(el: ET.Element, key: str, where: str) -> str:
    value = el.get(key)
    if value is None:
        raise UrdfError(f"{where} has no {key!r} attribute")
    return value


def _floats(text: str, n: int, where: str) -> np.ndarray:
    try:
        vals = [float(t) for t in text.split()]
    except ValueError:
        raise UrdfError(f"{where}: {text!r} is not {n} numbers") from None
    if len(vals) != n:
        raise UrdfError(f"{where}: {text!r} needs {n} numbers, got {len(vals)}")
    arr = np.array(vals)
    if not np.all(np.isfinite(arr)):
        raise UrdfError(f"{where}: {text!r} has non-finite values")
    return arr


def _float(el: ET.Element, key: str, where: str, default: float | None) -> float:
    text = el.get(key)
    if text is None:
        if default is None:
            raise UrdfError(f"{where} has no {key!r} attribute")
        return default
    try:
        value = float(text)
    except ValueError:
        raise UrdfError(f"{where}: {key}={text!r} is not a number") from None
    if math.isnan(value):
        raise UrdfError(f"{where}: {key}={text!r} is not a number")
    return value


def _parse_inertial(el: ET.Element, where: str) -> LinkInertial:
    mass_el = el.find("mass")
    mass = _float(mass_el, "value", f"{where} <mass>", None) if mass_el is not None else 0.0
    if not (math.isfinite(mass) and mass >= 0.0):
        raise UrdfError(f"{where}: mass {mass!r} must be finite and >= 0 [kg]")
    origin = el.find("origin")
    xyz = _floats(origin.get("xyz", "0 0 0"), 3, f"{where} <origin xyz>") if origin is not None else np.zeros(3)
    return LinkInertial(mass=float(mass), p_link_com=xyz)


def _parse_joint(el: ET.Element) -> UrdfJoint:
    name = _attr(el, "name", "<joint>")
    where = f"joint {name!r}"
    jtype = _attr(el, "type", where)
    if jtype not in JOINT_TYPES:
        raise UrdfError(f"{where}: unknown type {jtype!r}; expected one of {JOINT_TYPES}")
    parent_el, child_el = el.find("parent"), el.find("child")
    if parent_el is None or child_el is None:
        missing = "<parent>" if parent_el is None else "<child>"
        raise UrdfError(f"{where} has no {missing} element")
    parent = _attr(parent_el, "link", f"{where} <parent>")
    child = _attr(child_el, "link", f"{where} <child>")

    T = np.eye(4)
    origin = el.find("origin")
    if origin is not None:
        T[:3, 3] = _floats(origin.get("xyz", "0 0 0"), 3, f"{where} <origin xyz>")
        T[:3, :3] = rpy_to_rotation(_floats(origin.get("rpy", "0 0 0"), 3, f"{where} <origin rpy>"))

    axis = np.array([1.0, 0.0, 0.0])
    axis_el = el.find("axis")
    if axis_el is not None:
        axis = _floats(_attr(axis_el, "xyz", f"{where} <axis>"), 3, f"{where} <axis xyz>")
    norm = float(np.linalg.norm(axis))
    if jtype != "fixed" and norm < 1e-12:
        raise UrdfError(f"{where}: <axis xyz> is the zero vector")
    if norm > 0.0:
        axis = axis / norm

    lower, upper = 0.0, 0.0
    velocity, effort = math.inf, math.inf
    limit = el.find("limit")
    if jtype in ("revolute", "prismatic"):
        if limit is None:
            raise UrdfError(f"{where}: a {jtype} joint needs a <limit> element")
        lower = _float(limit, "lower", f"{where} <limit>", 0.0)
        upper = _float(limit, "upper", f"{where} <limit>", 0.0)
        if lower > upper:
            raise UrdfError(f"{where} <limit>: lower {lower} > upper {upper}")
    elif jtype != "fixed":
        lower, upper = -math.inf, math.inf
    if limit is not None and jtype != "fixed":
        velocity = _float(limit, "velocity", f"{where} <limit>", math.inf)
        effort = _float(limit, "effort", f"{where} <limit>", math.inf)

    mimic_joint, mult, offset = None, 1.0, 0.0
    mimic = el.find("mimic")
    if mimic is not None:
        mimic_joint = _attr(mimic, "joint", f"{where} <mimic>")
        mult = _float(mimic, "multiplier", f"{where} <mimic>", 1.0)
        offset = _float(mimic, "offset", f"{where} <mimic>", 0.0)

    T.setflags(write=False)
    axis.setflags(write=False)
    return UrdfJoint(name, jtype, parent, child, T, axis, lower, upper, velocity, effort, mimic_joint, mult, offset)
