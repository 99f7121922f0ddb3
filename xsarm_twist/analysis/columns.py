"""Each Jacobian column read as a screw, and each joint's share of the end-effector twist.

Column i of J_s(q) is the spatial twist the tool gets when joint i alone turns at 1 rad/s
("tool motion caused by one joint moving at unit speed"). For a revolute joint it is a
zero-pitch screw (ω̂, v) with |ω̂| = 1 and v = −ω̂ × q for any point q on the joint axis
(MR §3.3.2.2); the point of the axis closest to the base origin is q = ω̂ × v, and the pitch
h = ω̂·v is 0. A prismatic column is (0, v̂): pure translation along v̂, infinite pitch.

For joint velocities q̇ the twist is V_s = Σ_i J_i q̇_i. Each joint's share is reported as the
signed component of its contribution along the total (ω_i·ω̂_s, ṗ_i·p̂̇ …), so the shares of one
part add up to 100 %; a negative share means the joint works against the others.

The inverse question — which joint velocities give a desired motion of the gripper point — is
:func:`resolve_twist`: the damped least-squares solution of the task rows (point velocity and
pitch rate, :mod:`xsarm_twist.core.resolved_rate`) and each joint's share of the achieved task
velocity.

Example:
    >>> from xsarm_twist.core.model import px100_model
    >>> cols = jacobian_columns(px100_model(), [0, 0, 0, 0])
    >>> cols[0].axis.tolist(), cols[0].pitch, round(cols[0].tool_speed, 6)
    ([0.0, 0.0, 1.0], 0.0, 0.248575)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from xsarm_twist.core.kinematics import fk_and_jacobian_space
from xsarm_twist.core.lie import ANG, LIN
from xsarm_twist.core.model import RobotModel
from xsarm_twist.core.resolved_rate import DampedLeastSquares, RateSolution, task_jacobian

__all__ = ["ScrewColumn", "JointShare", "TaskShare", "ResolvedTwist", "jacobian_columns", "joint_shares",
           "resolve_twist", "AXIS_TOL"]

AXIS_TOL = 1e-9
"""Below this |ω| a column counts as a pure translation (prismatic)."""


@dataclass(frozen=True)
class ScrewColumn:
    """Column i of J_s(q) as a screw, all in base coordinates.

    Attributes:
        joint: Joint name.
        index: Column index.
        column: J_s column (ω, v) per unit joint rate, shape (6,).
        axis: Unit direction ω̂ (revolute) or v̂ (prismatic), shape (3,).
        point: Point of the axis closest to the base origin, q = ω̂ × v [m], shape (3,); None for
            a prismatic column.
        pitch: h = ω̂·v [m/rad]; 0 for a revolute joint, inf for a prismatic one.
        revolute: Whether the column rotates the tool.
        tool_velocity: Velocity of the ee point per unit joint rate, ṗ_i = v + ω × p [m/s], (3,).
        tool_speed: |ṗ_i| [m/s per rad/s]: the tool point's distance from the axis for a revolute
            zero-pitch column.
        meaning: One sentence saying what the column does to the tool.
    """

    joint: str
    index: int
    column: np.ndarray
    axis: np.ndarray
    point: np.ndarray | None
    pitch: float
    revolute: bool
    tool_velocity: np.ndarray
    tool_speed: float
    meaning: str


@dataclass(frozen=True)
class JointShare:
    """Joint i's contribution J_i q̇_i to the twist, and its share of each part.

    Attributes:
        joint: Joint name.
        qdot: The joint rate [rad/s].
        twist: J_i q̇_i (ω [rad/s], v_s [m/s]), shape (6,).
        tool_velocity: Its part of the ee point velocity ṗ [m/s], shape (3,).
        share_angular: Signed share of |ω_s| in percent (component along ω_s); None when ω_s ≈ 0.
        share_linear: Likewise for v_s.
        share_tool: Likewise for ṗ.
    """

    joint: str
    qdot: float
    twist: np.ndarray
    tool_velocity: np.ndarray
    share_angular: float | None
    share_linear: float | None
    share_tool: float | None


def _direction_words(u: np.ndarray) -> str:
    ax = np.abs(u)
    names = ("x", "y", "z")
    k = int(np.argmax(ax))
    if ax[k] > 1.0 - 1e-9:
        sign = "+" if u[k] > 0 else "−"
        return "the vertical axis" if k == 2 else f"a horizontal axis along {sign}{names[k]}"
    if abs(u[2]) < 1e-9:
        return f"a horizontal axis along ({u[0]:.3f}, {u[1]:.3f}, 0)"
    return f"the axis along ({u[0]:.3f}, {u[1]:.3f}, {u[2]:.3f})"


def _meaning(name: str, revolute: bool, axis: np.ndarray, point: np.ndarray | None, tool: np.ndarray) -> str:
    speed = float(np.linalg.norm(tool))
    if revolute:
        where = ("through the base origin" if float(np.linalg.norm(point)) < 1e-9 else
                 f"through ({point[0]:.4f}, {point[1]:.4f}, {point[2]:.4f}) m")
        what = f"{name}: rotates the tool about {_direction_words(axis)} {where}"
        if speed < 1e-9:
            return what + "; the tool point lies on that axis, so it only turns and does not move"
        d = tool / speed
        return (what + f"; at unit speed (1 rad/s) the tool turns at 1 rad/s and the tool point moves "
                f"{speed:.4f} m/s along ({d[0]:.3f}, {d[1]:.3f}, {d[2]:.3f})")
    return f"{name}: translates the tool along ({axis[0]:.3f}, {axis[1]:.3f}, {axis[2]:.3f}) at 1 m/s per m/s"


def jacobian_columns(model: RobotModel, q) -> list[ScrewColumn]:
    """Read each column of J_s(q) as a screw.

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,).

    Returns:
        One :class:`ScrewColumn` per joint, in model order.

    Raises:
        ValueError: q has the wrong shape.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (model.n,):
        raise ValueError(f"q must have shape ({model.n},) [rad] ({' '.join(model.joint_names)}), got {q.shape}")
    T, J = fk_and_jacobian_space(model, q)
    p = T[:3, 3]
    out = []
    for i, name in enumerate(model.joint_names):
        col = J[:, i].copy()
        w, v = col[ANG], col[LIN]
        nw = float(np.linalg.norm(w))
        tool = v + np.cross(w, p)
        if nw > AXIS_TOL:
            axis = w / nw
            # q = ω̂ × v / |ω| is the foot of the perpendicular from the base origin (MR §3.3.2.2)
            point = np.cross(axis, v) / nw + 0.0  # + 0.0: no "-0.0000" in the sentences
            pitch = float(axis @ v) / nw
            if abs(pitch) < 1e-12:
                pitch = 0.0
            revolute = True
        else:
            axis = v / float(np.linalg.norm(v))
            point, pitch, revolute = None, math.inf, False
        out.append(ScrewColumn(name, i, col, axis + 0.0, None if point is None else point + 0.0, pitch, revolute,
                               tool + 0.0, float(np.linalg.norm(tool)), _meaning(name, revolute, axis, point, tool)))
    return out


def _share(part: np.ndarray, total: np.ndarray, still: float) -> float | None:
    norm = float(np.linalg.norm(total))
    if norm <= still:
        return None
    return float(100.0 * (part @ total) / (norm * norm))


def joint_shares(model: RobotModel, q, qdot, still_angular: float = 1e-9, still_linear: float = 1e-9
                 ) -> tuple[np.ndarray, np.ndarray, list[JointShare]]:
    """Split V_s = J_s(q) q̇ into the joints' contributions.

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,).
        qdot: Joint velocities [rad/s], shape (n,).
        still_angular: |ω_s| [rad/s] at or below which no angular share is given.
        still_linear: |v_s|, |ṗ| [m/s] at or below which no linear share is given.

    Returns:
        (V_s (6,), ṗ (3,), shares) with ``sum(share.twist) == V_s``.
    """
    q = np.asarray(q, dtype=float)
    qdot = np.asarray(qdot, dtype=float)
    if q.shape != (model.n,) or qdot.shape != (model.n,):
        raise ValueError(f"q and qdot must have shape ({model.n},), got {q.shape} and {qdot.shape}")
    T, J = fk_and_jacobian_space(model, q)
    p = T[:3, 3]
    V = J @ qdot
    p_dot = V[LIN] + np.cross(V[ANG], p)
    shares = []
    for i, name in enumerate(model.joint_names):
        c = J[:, i] * qdot[i]
        tool = c[LIN] + np.cross(c[ANG], p)
        shares.append(JointShare(name, float(qdot[i]), c + 0.0, tool + 0.0,
                                 _share(c[ANG], V[ANG], still_angular), _share(c[LIN], V[LIN], still_linear),
                                 _share(tool, p_dot, still_linear)))
    return V, p_dot, shares


@dataclass(frozen=True)
class TaskShare:
    """Joint i's part of the achieved task velocity, J_task[:, i] q̇_i.

    Attributes:
        joint: Joint name.
        qdot: The joint rate the solver chose [rad/s].
        column: Task column J_task[:, i] (ṗ [m/s] ×3 in the request's frame, θ̇ [rad/s]) per
            unit rate, shape (4,).
        contribution: column · q̇_i, shape (4,).
        share_point: Signed share of the achieved point velocity |ṗ| in percent (component along
            it); None when the achieved ṗ ≈ 0.
        share_pitch: Share of the achieved pitch rate in percent; None when it is ≈ 0.
    """

    joint: str
    qdot: float
    column: np.ndarray
    contribution: np.ndarray
    share_point: float | None
    share_pitch: float | None


@dataclass(frozen=True)
class ResolvedTwist:
    """A desired task velocity at q, the joint velocities chosen for it, and the joints' shares.

    Attributes:
        solution: The solver's result (q̇, achieved, residual, singular values, damping).
        J_task: The task Jacobian used, shape (4, n), in the request's frame.
        shares: One :class:`TaskShare` per joint; their contributions add up to the achieved
            task velocity.
    """

    solution: RateSolution
    J_task: np.ndarray
    shares: list[TaskShare]


def resolve_twist(model: RobotModel, q, task_velocity, frame: str = "world", solver=None,
                  still_linear: float = 1e-9, still_angular: float = 1e-9) -> ResolvedTwist:
    """Solve for the joint velocities of a desired gripper-point motion and split the result.

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,).
        task_velocity: (v_x, v_y, v_z) [m/s] of the ee origin in ``frame`` and the pitch rate
            [rad/s], shape (4,).
        frame: ``world`` or ``ee``.
        solver: A :class:`~xsarm_twist.core.resolved_rate.DampedLeastSquares` (default one if None).
        still_linear: |ṗ| [m/s] at or below which no point share is given.
        still_angular: |θ̇| [rad/s] at or below which no pitch share is given.

    Raises:
        ValueError: bad shapes, non-finite values, unknown frame.

    Example (home pose, 2 cm/s to the left: the waist does it all):
        >>> from xsarm_twist.core.model import px100_model
        >>> r = resolve_twist(px100_model(), [0, 0, 0, 0], [0, 0.02, 0, 0])
        >>> [round(s.share_point, 6) + 0.0 for s in r.shares]
        [100.0, 0.0, 0.0, 0.0]
    """
    solver = DampedLeastSquares() if solver is None else solver
    J = task_jacobian(model, q, frame)
    sol = solver.solve(J, task_velocity, None, frame)
    achieved = sol.task_velocity_achieved
    shares = []
    for i, name in enumerate(model.joint_names):
        c = J[:, i] * sol.qdot[i]
        pitch = None if abs(achieved[3]) <= still_angular else float(100.0 * c[3] / achieved[3]) + 0.0
        shares.append(TaskShare(name, float(sol.qdot[i]), J[:, i].copy(), c + 0.0,
                                _share(c[:3], achieved[:3], still_linear), pitch))
    return ResolvedTwist(sol, J, shares)
