"""The robot model for velocity kinematics: screw axes S, home pose M and limits, from a URDF.

:class:`RobotModel` holds the product-of-exponentials description of a serial chain (MR §4.1):
the space-frame screw axes ``S_space`` (6×n, one column per joint, rows (ω, v)) and the home pose
``M_base_ee``. Both are derived from the URDF joint chain base → ee, not typed in: for a revolute
joint with unit axis ω (in base coordinates at q = 0) through the point p, S = (ω, −ω × p)
(MR eq. 3.70 / §4.1.2); for a prismatic joint S = (0, v̂).

For the PX100 the derived values equal Interbotix's published ``Slist`` and ``M``
(``mr_descriptions.px100``; a test pins this):

    ============  ===========  ======================
    joint         ω            v [m]
    ============  ===========  ======================
    waist         (0, 0, 1)    (0, 0, 0)
    shoulder      (0, 1, 0)    (−0.0931, 0, 0)
    elbow         (0, 1, 0)    (−0.1931, 0, 0.035)
    wrist_angle   (0, 1, 0)    (−0.1931, 0, 0.135)
    ============  ===========  ======================

    M_base_ee = [[I, (0.248575, 0, 0.1931)], [0, 1]]

Example:
    >>> m = px100_model()
    >>> m.joint_names, m.M_base_ee[:3, 3].tolist()
    (('waist', 'shoulder', 'elbow', 'wrist_angle'), [0.248575, 0.0, 0.1931])
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from . import contract
from .px100_closed_form import PlanarArmGeometry, planar_geometry_from_screws
from .urdf import Urdf, UrdfError

__all__ = [
    "PX100_BASE_FRAME",
    "PX100_EE_FRAME",
    "PX100_WORLD_FRAME",
    "PX100_JOINT_NAMES",
    "SLEEP_POSITIONS",
    "HOME_POSITIONS",
    "LimitViolation",
    "RobotModel",
    "px100_model",
]

PX100_BASE_FRAME = contract.base_frame("px100")
PX100_EE_FRAME = contract.ee_frame("px100")
PX100_WORLD_FRAME = contract.WORLD_FRAME
PX100_JOINT_NAMES = ("waist", "shoulder", "elbow", "wrist_angle")
SLEEP_POSITIONS = (0.0, -1.88, 1.5, 0.8)
"""PX100 arm sleep pose [rad] (Interbotix px100.yaml ``sleep_positions``, arm joints only)."""
HOME_POSITIONS = (0.0, 0.0, 0.0, 0.0)
"""PX100 arm home pose [rad]: the zero configuration, where T_base_ee = M_base_ee."""


@dataclass(frozen=True)
class LimitViolation:
    """A joint position outside its limits.

    Attributes:
        joint: Joint name.
        index: Index in the model's joint order.
        value: The position [rad or m].
        lower: Lower limit [rad or m].
        upper: Upper limit [rad or m].
    """

    joint: str
    index: int
    value: float
    lower: float
    upper: float

    def __str__(self) -> str:
        if self.value < self.lower:
            return f"{self.joint} = {self.value:.6g} is below its lower limit {self.lower:.6g}"
        return f"{self.joint} = {self.value:.6g} is above its upper limit {self.upper:.6g}"


def _readonly(a) -> np.ndarray:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class RobotModel:
    """Product-of-exponentials model of a serial arm.

    Attributes:
        name: Robot name (from the URDF).
        joint_names: Moving joints base → ee, in chain order.
        S_space: Screw axes in the base frame, shape (6, n), column i = (ω_i, v_i); ω unitless,
            v [m] (velocity of the base origin per unit joint rate).
        M_base_ee: Home pose T_base_ee at q = 0, shape (4, 4) [m].
        lower: Lower joint limits [rad] (prismatic: [m]), shape (n,).
        upper: Upper joint limits, shape (n,).
        velocity_limits: Joint velocity limits [rad/s], shape (n,).
        base_frame: Name of the base (space) frame, e.g. ``px100/base_link``.
        ee_frame: Name of the end-effector (body) frame, e.g. ``px100/ee_gripper_link``.
        world_frame: Name of the world frame (``world``), or ``base_frame`` if there is none.
        T_world_base: Fixed pose of the base in the world, shape (4, 4) [m].

    Arrays are read-only. Instances compare by identity.
    """

    name: str
    joint_names: tuple[str, ...]
    S_space: np.ndarray = field(repr=False)
    M_base_ee: np.ndarray = field(repr=False)
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    velocity_limits: np.ndarray = field(repr=False)
    base_frame: str = PX100_BASE_FRAME
    ee_frame: str = PX100_EE_FRAME
    world_frame: str = PX100_WORLD_FRAME
    T_world_base: np.ndarray = field(repr=False, default_factory=lambda: _readonly(np.eye(4)))

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for attr, shape in (
            ("S_space", (6, n)),
            ("M_base_ee", (4, 4)),
            ("lower", (n,)),
            ("upper", (n,)),
            ("velocity_limits", (n,)),
            ("T_world_base", (4, 4)),
        ):
            arr = _readonly(getattr(self, attr))
            if arr.shape != shape:
                raise ValueError(f"RobotModel.{attr} must have shape {shape}, got {arr.shape}")
            object.__setattr__(self, attr, arr)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        if len(set(self.joint_names)) != n:
            raise ValueError(f"RobotModel.joint_names has duplicates: {self.joint_names}")

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @cached_property
    def planar_geometry(self) -> PlanarArmGeometry | None:
        """The waist + planar 3R geometry if this model has that structure (PX100), else None."""
        return planar_geometry_from_screws(self.S_space, self.M_base_ee)

    def index_of(self, joint_name: str) -> int:
        """Return the index of ``joint_name`` in :attr:`joint_names`.

        Raises:
            ValueError: unknown joint (the message lists the model's joints).
        """
        try:
            return self.joint_names.index(joint_name)
        except ValueError:
            raise ValueError(f"no joint {joint_name!r} in model; joints are {list(self.joint_names)}") from None

    def check_q(self, q) -> list[LimitViolation]:
        """Return the joints of ``q`` outside [lower, upper] (empty list when all are inside).

        Args:
            q: Joint positions [rad], shape (n,), in :attr:`joint_names` order.

        Raises:
            ValueError: wrong shape or non-finite values.
        """
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (self.n,):
            raise ValueError(f"q must have shape ({self.n},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"q has non-finite values: {q.tolist()}")
        bad = np.nonzero((q < self.lower) | (q > self.upper))[0]
        return [
            LimitViolation(self.joint_names[i], int(i), float(q[i]), float(self.lower[i]), float(self.upper[i]))
            for i in bad
        ]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(
        cls,
        urdf: Urdf | str | Path,
        base_frame: str,
        ee_frame: str,
        world_frame: str | None = "world",
    ) -> RobotModel:
        """Derive S_space, M_base_ee and limits from the URDF chain base_frame → ee_frame.

        The chain's joint frames are composed at q = 0 to get each moving joint's pose in the base
        frame; its axis and origin there give the screw axis (MR §4.1.2). The composed chain is M.

        Args:
            urdf: A parsed :class:`Urdf` or a path to a URDF file.
            base_frame: Base (space) frame link name.
            ee_frame: End-effector link name.
            world_frame: Link name of the world; the chain world → base must be fixed joints only.
                None (or a name equal to ``base_frame``) means the base is the world.

        Raises:
            UrdfError: unknown links, base not an ancestor of ee, a moving joint between world and
                base, mimic or floating/planar joints in the chain.
        """
        if not isinstance(urdf, Urdf):
            urdf = Urdf.from_file(urdf)
        chain = urdf.chain(base_frame, ee_frame)
        T = np.eye(4)
        names, cols, lower, upper, vel = [], [], [], [], []
        for joint in chain:
            T = T @ joint.T_parent_joint
            if joint.type == "fixed":
                continue
            if joint.mimic_joint is not None:
                raise UrdfError(f"joint {joint.name!r} in chain {base_frame} -> {ee_frame} is a mimic joint")
            if joint.type not in ("revolute", "continuous", "prismatic"):
                raise UrdfError(f"joint {joint.name!r}: {joint.type} joints are not supported in a chain")
            axis = T[:3, :3] @ joint.axis
            if joint.type == "prismatic":
                cols.append(np.concatenate([np.zeros(3), axis]))
            else:
                cols.append(np.concatenate([axis, -np.cross(axis, T[:3, 3])]))
            names.append(joint.name)
            lower.append(joint.lower)
            upper.append(joint.upper)
            vel.append(joint.velocity)
        if not names:
            raise UrdfError(f"chain {base_frame} -> {ee_frame} has no moving joints")

        if world_frame is None or world_frame == base_frame:
            world_frame, T_wb = base_frame, np.eye(4)
        else:
            T_wb = np.eye(4)
            for joint in urdf.chain(world_frame, base_frame):
                if joint.type != "fixed":
                    raise UrdfError(
                        f"joint {joint.name!r} between {world_frame} and {base_frame} is {joint.type}, "
                        "not fixed: T_world_base would not be constant"
                    )
                T_wb = T_wb @ joint.T_parent_joint
        return cls(
            name=urdf.name,
            joint_names=tuple(names),
            S_space=np.array(cols).T + 0.0,  # + 0.0 turns −0.0 (from −ω×p) into 0.0
            M_base_ee=T + 0.0,
            lower=np.array(lower),
            upper=np.array(upper),
            velocity_limits=np.array(vel),
            base_frame=base_frame,
            ee_frame=ee_frame,
            world_frame=world_frame,
            T_world_base=T_wb,
        )


@functools.lru_cache(maxsize=1)
def px100_model() -> RobotModel:
    """Return the PX100 model from the shipped URDF (cached; arrays are read-only).

    Base ``px100/base_link``, ee ``px100/ee_gripper_link``, world ``world``; joints waist,
    shoulder, elbow, wrist_angle.
    """
    from ..resources import data_path

    model = RobotModel.from_urdf(data_path("urdf", "px100.urdf"), PX100_BASE_FRAME, PX100_EE_FRAME, PX100_WORLD_FRAME)
    assert model.joint_names == PX100_JOINT_NAMES, model.joint_names
    assert model.planar_geometry is not None
    return model
