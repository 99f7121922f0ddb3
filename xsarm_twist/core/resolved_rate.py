"""Resolved-rate control of the gripper point: task Jacobian, damped least squares, path tracking.

The task space
    A 4-joint PX100 can follow four task velocities independently: the linear velocity of the
    ``ee_gripper_link`` origin and the gripper's pitch rate. The task coordinates are

        x = (p_x, p_y, p_z, θ)       p: ee origin in ``world`` [m];  θ: pitch [rad]

    with the pitch read from R = R_world_ee as θ = atan2(−R₂₀, R₂₂): for the PX100,
    R = Rz(q1) Ry(q2 + q3 + q4), so θ = q2 + q3 + q4 (wrapped), positive when the gripper tips
    down. The task velocity is ẋ = (v_x, v_y, v_z, θ̇) [m/s, m/s, m/s, rad/s].

The task Jacobian (ẋ = J_task(q) q̇), from the space Jacobian J_s = [J_ω; J_v] (MR eq. 5.11)
    - Point rows: ṗ = v_s + ω_s × p = [−[p]  I] J_s (MR eq. 3.83 read for a point), so
      J_ṗ = J_v − [p] J_ω, in base coordinates; in world J_ṗ,world = R_world_base J_ṗ. In the
      gripper's own frame (``frame="ee"``) the point rows are R_world_eeᵀ J_ṗ,world = the linear rows
      of the body Jacobian J_b (MR eq. 5.18).
    - Pitch row: the pitch rate is the component of ω along the gripper's y axis ŷ_ee (the
      waist-rotated y axis, about which shoulder, elbow and wrist turn): J_θ = ŷ_eeᵀ J_ω,world.
      For the PX100 this row is (0, 1, 1, 1): θ̇ = q̇2 + q̇3 + q̇4 (a test checks it against
      finite differences of θ(q) for any model).

The solver: singularity-robust damped least squares
    A rotation of 1 rad is weighted like a motion of ``pitch_length_m`` metres (default 0.1 m, the
    size of the arm's links), so that the weighted Jacobian A = W J_task, W = diag(1, 1, 1, L),
    has singular values σ in m/rad and the damping has one unit. The joint velocities minimise

        ‖W (J_task q̇ − ẋ)‖² + λ² ‖q̇‖²   →   q̇ = Aᵀ (A Aᵀ + λ² I)⁻¹ W ẋ = Σ σᵢ/(σᵢ² + λ²) vᵢ uᵢᵀ W ẋ

    with the damping switched on only near a singularity, growing as the smallest singular
    value σ_min falls below ε (Nakamura & Hanafusa 1986, "Inverse kinematic solutions with
    singularity robustness for robot manipulator control", J. Dyn. Sys. Meas. Control 108:163;
    this form from Chiaverini, Siciliano & Egeland 1994, IEEE Trans. Control Syst. Technol.
    2(2):123, eq. 17):

        λ² = 0                              for σ_min ≥ ε
        λ² = (1 − (σ_min/ε)²) λ_max²        for σ_min < ε

    Away from singularities the solution is the exact inverse (J_task is 4×4 for the PX100); at
    one, ‖q̇‖ ≤ ‖W ẋ‖/(2 λ_max) stays bounded and the task motion along the lost direction is
    given up. MoveIt Servo makes the same trade by scaling its command down as the condition
    number grows.

The feedback on the integrated reference path
    Integrating a feed-forward ẋ_ff through the joints drifts (discrete commands, a servo ramp,
    quantised velocities, damping). :class:`TwistTracker` integrates the reference path x_ref(t)
    itself and commands

        ẋ_cmd = ẋ_ff + K (x_ref − x_meas)          K = diag(K_p, K_p, K_p, K_θ) [1/s]

    so that the path error e = x_ref − x_meas decays as e^(−K t) instead of accumulating.

Frames: ``world`` (the model's world frame; for the PX100 the identity above ``px100/base_link``)
and ``ee`` (``px100/ee_gripper_link``). Units: m, rad, s.

Example (at the PX100 home pose, 2 cm/s to the left with constant pitch):
    >>> from xsarm_twist.core.model import px100_model
    >>> m = px100_model()
    >>> sol = resolve_rate(m, [0.0, 0.0, 0.0, 0.0], [0.0, 0.02, 0.0, 0.0])
    >>> [round(v, 5) + 0.0 for v in sol.qdot.tolist()]     # only the waist turns: 0.02 / 0.248575 rad/s
    [0.08046, 0.0, 0.0, 0.0]
    >>> sol.damping, bool(abs(sol.residual).max() < 1e-15)
    (0.0, True)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .kinematics import fk_and_jacobian_space
from .lie import ANG, LIN
from .model import RobotModel
from .task_paths import TASK_SIZE, TaskPath, as_task_vector

__all__ = [
    "FRAMES",
    "TASK_NAMES",
    "DEFAULT_EPSILON",
    "DEFAULT_LAMBDA_MAX",
    "DEFAULT_PITCH_LENGTH_M",
    "DEFAULT_GAIN_POSITION",
    "DEFAULT_GAIN_PITCH",
    "pitch_from_rotation",
    "task_pose",
    "task_jacobian",
    "damping_factor",
    "DampedLeastSquares",
    "RateSolution",
    "resolve_rate",
    "TrackerStep",
    "TwistTracker",
    "VelocityDither",
]

FRAMES = ("world", "ee")
"""Frames a task velocity's linear part may be given in."""

TASK_NAMES = ("v_x", "v_y", "v_z", "pitch_rate")
"""The task velocity components, in order [m/s, m/s, m/s, rad/s]."""

DEFAULT_EPSILON = 0.01
"""σ_min [m/rad] of the weighted task Jacobian below which damping starts. The PX100's σ_min is
about 0.03 m/rad over its usual workspace and about 0.04 m/rad per rad of elbow distance from the
straight arm near it, so damping starts about 0.25 rad from the straight-arm angle."""

DEFAULT_LAMBDA_MAX = 0.01
"""λ_max [m/rad]: the damping at the singularity; bounds ‖q̇‖ by ‖W ẋ‖/(2 λ_max) there
(1 rad/s for 2 cm/s)."""

DEFAULT_PITCH_LENGTH_M = 0.1
"""L [m]: a pitch error of 1 rad weighs like a point error of L metres in the least-squares fit."""

DEFAULT_GAIN_POSITION = 4.0
"""K_p [1/s]: path-error gain on the point position (time constant 0.25 s)."""

DEFAULT_GAIN_PITCH = 4.0
"""K_θ [1/s]: path-error gain on the pitch."""


def _wrap(a: float) -> float:
    """Wrap an angle [rad] to [−π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _as_q(model: RobotModel, q, name: str = "q") -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (model.n,):
        raise ValueError(f"{name} must have shape ({model.n},) [rad] ({' '.join(model.joint_names)}), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{name} must be finite, got {q.tolist()}")
    return q


def _check_frame(frame: str) -> str:
    if frame not in FRAMES:
        raise ValueError(f"unknown frame {frame!r}; valid frames: {list(FRAMES)}")
    return frame


def _finite_task(v: np.ndarray, name: str = "task_velocity") -> np.ndarray:
    """A (4,) float64 task vector computed here, checked finite (the check solve() makes)."""
    if not np.isfinite(v).all():
        raise ValueError(f"{name} must be finite, got {v.tolist()}")
    return v


def pitch_from_rotation(R_world_ee) -> float:
    """Return the gripper pitch θ = atan2(−R₂₀, R₂₂) [rad] of a rotation R_world_ee.

    For R = Rz(ψ) Ry(θ) (the PX100's only orientations) this is θ itself, over the whole circle;
    positive pitch tips the gripper's x axis down.

    Args:
        R_world_ee: Rotation of the ee frame in world, shape (3, 3).

    Raises:
        ValueError: wrong shape.

    Example:
        >>> c, s = math.cos(0.3), math.sin(0.3)
        >>> round(pitch_from_rotation([[c, 0, s], [0, 1, 0], [-s, 0, c]]), 12)
        0.3
    """
    R = np.asarray(R_world_ee, dtype=np.float64)
    if R.shape != (3, 3):
        raise ValueError(f"R_world_ee must have shape (3, 3), got {R.shape}")
    return math.atan2(-R[2, 0], R[2, 2])


def _pose_and_jacobian(model: RobotModel, q: np.ndarray):
    """T_world_ee and the world task rows (ṗ rows (3, n), pitch row (n,))."""
    T_base_ee, J_base = fk_and_jacobian_space(model, q)
    T_world_ee = model.T_world_base @ T_base_ee
    R_wb = model.T_world_base[:3, :3]
    p_base = T_base_ee[:3, 3]
    J_w = J_base[ANG, :]
    # ṗ = v_s + ω_s × p = v_s − p × ω_s, column by column (np.cross's products, without its
    # per-call overhead: the same floats)
    p0, p1, p2 = p_base
    w0, w1, w2 = J_w
    J_pdot_base = J_base[LIN, :] - np.array([p1 * w2 - p2 * w1, p2 * w0 - p0 * w2, p0 * w1 - p1 * w0])
    J_pdot_world = R_wb @ J_pdot_base
    J_w_world = R_wb @ J_w
    y_ee_world = T_world_ee[:3, 1]
    return T_world_ee, J_pdot_world, y_ee_world @ J_w_world, J_w_world


def _planar_geometry_at_identity(model: RobotModel):
    """The model's waist + planar 3R geometry if it has one and its base is the world frame
    (T_world_base = I, as for the PX100), else None: then :func:`_task_rows` has a float path."""
    g = model.planar_geometry
    if g is None or not np.array_equal(model.T_world_base, np.eye(4)):
        return None
    return g


def _planar_task_floats(g, q1: float, q2: float, q3: float, q4: float):
    """The task rows of a waist + planar 3R arm with T_world_base = I, in Python floats.

    The closed form of :mod:`.px100_closed_form` (``_fk_jac_single``) followed by the task rows of
    :func:`_pose_and_jacobian`, term by term in the same order (R_world_base = I multiplies
    exactly), without the small arrays in between. Returns (c1, s1, c4, s4, p (3 floats), the
    point rows J_ṗ (3 rows of n floats), the pitch row (n floats)).
    """
    P2x, P2z, d2x, d2z, d3x, d3z, d4x, d4z = g.links
    p3 = q2 + q3
    p4 = p3 + q4
    c2, s2, c3, s3, c4, s4 = math.cos(q2), math.sin(q2), math.cos(p3), math.sin(p3), math.cos(p4), math.sin(p4)
    P3x = P2x + d2x * c2 + d2z * s2
    P3z = P2z - d2x * s2 + d2z * c2
    P4x = P3x + d3x * c3 + d3z * s3
    P4z = P3z - d3x * s3 + d3z * c3
    Pex = P4x + d4x * c4 + d4z * s4
    Pez = P4z - d4x * s4 + d4z * c4
    c1, s1 = math.cos(q1), math.sin(q1)
    m1 = -s1
    p0, p1, p2 = c1 * Pex, s1 * Pex, Pez
    # J_ω columns: (0, 0, 1), then (−s1, c1, 0) three times; J_v: 0, then (−P_iz c1, −P_iz s1, P_ix)
    # ṗ rows: J_v − p × J_ω per column, as (p1 w2 − p2 w1, p2 w0 − p0 w2, p0 w1 − p1 w0)
    rows0 = [0.0 - (p1 * 1.0 - p2 * 0.0)]
    rows1 = [0.0 - (p2 * 0.0 - p0 * 1.0)]
    rows2 = [0.0 - (p0 * 0.0 - p1 * 0.0)]
    for Pz, Px in ((P2z, P2x), (P3z, P3x), (P4z, P4x)):
        rows0.append(-Pz * c1 - (p1 * 0.0 - p2 * c1))
        rows1.append(-Pz * s1 - (p2 * m1 - p0 * 0.0))
        rows2.append(Px - (p0 * c1 - p1 * m1))
    # pitch row: ŷ_ee · J_ω column, ŷ_ee = (−s1, c1, 0)
    y_col = m1 * m1 + c1 * c1 + 0.0 * 0.0
    pitch = [m1 * 0.0 + c1 * 0.0 + 0.0 * 1.0, y_col, y_col, y_col]
    return c1, s1, c4, s4, (p0, p1, p2), (rows0, rows1, rows2), pitch


def _task_rows(model: RobotModel, g, q: np.ndarray):
    """(x_meas (4,), J_task (4, n), J_ω in world (3, n), R_world_ee (3, 3)) at a trusted q (n,).

    ``g`` is :func:`_planar_geometry_at_identity` of the model: the float path if not None, else
    the general :func:`_pose_and_jacobian`.
    """
    if g is None:
        T_world_ee, J_pdot, J_pitch, J_w = _pose_and_jacobian(model, q)
        x = np.append(T_world_ee[:3, 3], pitch_from_rotation(T_world_ee[:3, :3]))
        return x, np.vstack([J_pdot, J_pitch]), J_w, T_world_ee[:3, :3]
    q1, q2, q3, q4 = q.tolist()
    c1, s1, c4, s4, p, (r0, r1, r2), pitch = _planar_task_floats(g, q1, q2, q3, q4)
    m1 = -s1
    x = np.array([p[0], p[1], p[2], math.atan2(s4, c4)])  # atan2(−R₂₀, R₂₂), R₂₀ = −s4 (negation is exact)
    J = np.array([r0, r1, r2, pitch])
    J_w = np.array([[0.0, m1, m1, m1], [0.0, c1, c1, c1], [1.0, 0.0, 0.0, 0.0]])
    R = np.array([[c1 * c4, m1, c1 * s4], [s1 * c4, c1, s1 * s4], [-s4, 0.0, c4]])
    return x, J, J_w, R


def _task_jacobian_fast(model: RobotModel, g, q: np.ndarray) -> np.ndarray:
    """J_task (4, n) at a trusted q (n,) (the float path when ``g`` is not None)."""
    if g is None:
        return np.vstack(_pose_and_jacobian(model, q)[1:3])
    _, _, _, _, _, (r0, r1, r2), pitch = _planar_task_floats(g, *q.tolist())
    return np.array([r0, r1, r2, pitch])


def task_pose(model: RobotModel, q) -> np.ndarray:
    """Return the task coordinates x = (p_x, p_y, p_z, θ) of the gripper point at q.

    Args:
        model: The robot model (e.g. :func:`~xsarm_twist.core.model.px100_model`).
        q: Joint positions [rad], shape (n,).

    Returns:
        x, shape (4,): the ee origin in world [m] and the pitch [rad].

    Example:
        >>> from xsarm_twist.core.model import px100_model, SLEEP_POSITIONS
        >>> task_pose(px100_model(), SLEEP_POSITIONS).round(4).tolist()   # pitch = −1.88 + 1.5 + 0.8
        [0.0907, 0.0, 0.0868, 0.42]
    """
    q = _as_q(model, q)
    T_base_ee = fk_and_jacobian_space(model, q)[0]
    T = model.T_world_base @ T_base_ee
    return np.append(T[:3, 3], pitch_from_rotation(T[:3, :3]))


def task_jacobian(model: RobotModel, q, frame: str = "world") -> np.ndarray:
    """Return J_task(q), shape (4, n): ẋ = J_task q̇ (point velocity and pitch rate).

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,).
        frame: ``world``: rows 0–2 give the ee origin's velocity in world coordinates [m/s per
            rad/s]; ``ee``: the same velocity in the gripper's own coordinates (the linear rows
            of J_b). Row 3 is the pitch rate in both [rad/s per rad/s].

    Raises:
        ValueError: wrong q shape or non-finite q, unknown frame (the message lists the frames).

    Example (PX100 home: the pitch row is (0, 1, 1, 1)):
        >>> from xsarm_twist.core.model import px100_model
        >>> task_jacobian(px100_model(), [0, 0, 0, 0])[3].tolist()
        [0.0, 1.0, 1.0, 1.0]
    """
    q = _as_q(model, q)
    _check_frame(frame)
    T_world_ee, J_pdot_world, J_pitch, _ = _pose_and_jacobian(model, q)
    if frame == "ee":
        J_pdot_world = T_world_ee[:3, :3].T @ J_pdot_world
    return np.vstack([J_pdot_world, J_pitch]) + 0.0


def damping_factor(sigma_min: float, epsilon: float = DEFAULT_EPSILON, lambda_max: float = DEFAULT_LAMBDA_MAX) -> float:
    """Return the damping λ [m/rad] for a smallest singular value σ_min (Chiaverini et al. 1994).

    λ² = (1 − (σ_min/ε)²) λ_max² below ε, 0 at and above it: continuous, and growing monotonically
    from 0 at σ_min = ε to λ_max at σ_min = 0.

    Args:
        sigma_min: Smallest singular value of the weighted task Jacobian [m/rad], >= 0.
        epsilon: Threshold ε [m/rad], > 0.
        lambda_max: Damping at the singularity λ_max [m/rad], >= 0.

    Raises:
        ValueError: negative or non-finite σ_min, ε <= 0, λ_max < 0.

    Example:
        >>> damping_factor(0.02), damping_factor(0.0), round(damping_factor(0.005), 6)
        (0.0, 0.01, 0.00866)
    """
    for name, value in (("sigma_min", sigma_min), ("epsilon", epsilon), ("lambda_max", lambda_max)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
    if sigma_min < 0.0:
        raise ValueError(f"sigma_min must be >= 0, got {sigma_min!r}")
    if epsilon <= 0.0:
        raise ValueError(f"epsilon must be > 0 [m/rad], got {epsilon!r}")
    if lambda_max < 0.0:
        raise ValueError(f"lambda_max must be >= 0 [m/rad], got {lambda_max!r}")
    if sigma_min >= epsilon:
        return 0.0
    return lambda_max * math.sqrt(1.0 - (sigma_min / epsilon) ** 2)


@dataclass(frozen=True)
class RateSolution:
    """The joint velocities the solver chose for a desired task velocity, and how well they do.

    Attributes:
        qdot: Joint velocities [rad/s], shape (n,).
        task_velocity_desired: ẋ asked for (v [m/s] in ``frame``, θ̇ [rad/s]), shape (4,).
        task_velocity_achieved: J_task q̇, same frame and units, shape (4,).
        residual: desired − achieved, shape (4,); 0 away from singularities.
        singular_values: Of the weighted task Jacobian W J_task, descending [m/rad], shape (4,)
            (for n < 4 padded with zeros).
        damping: λ [m/rad] used (0 away from singularities).
        scale: Factor in (0, 1] applied to q̇ to respect the joint velocity limits (1 if none
            were given or none was exceeded); ``achieved`` includes it.
        frame: Frame of the linear parts, ``world`` or ``ee``.
    """

    qdot: np.ndarray
    task_velocity_desired: np.ndarray
    task_velocity_achieved: np.ndarray
    residual: np.ndarray
    singular_values: np.ndarray
    damping: float
    scale: float
    frame: str

    @property
    def sigma_min(self) -> float:
        """The smallest singular value of W J_task [m/rad]."""
        return float(self.singular_values[-1])


@dataclass(frozen=True)
class DampedLeastSquares:
    """Singularity-robust damped least-squares solver for the task rows (see the module docstring).

    Attributes:
        epsilon: σ_min threshold ε [m/rad] below which damping starts, > 0.
        lambda_max: Damping λ_max at the singularity [m/rad], >= 0.
        pitch_length_m: L [m]: weight of the pitch row relative to the point rows, > 0.

    Raises:
        ValueError: a parameter out of range.
    """

    epsilon: float = DEFAULT_EPSILON
    lambda_max: float = DEFAULT_LAMBDA_MAX
    pitch_length_m: float = DEFAULT_PITCH_LENGTH_M

    def __post_init__(self) -> None:
        damping_factor(0.0, self.epsilon, self.lambda_max)  # validates ε and λ_max
        if not (math.isfinite(self.pitch_length_m) and self.pitch_length_m > 0.0):
            raise ValueError(f"pitch_length_m must be finite and > 0 [m], got {self.pitch_length_m!r}")

    @property
    def weights(self) -> np.ndarray:
        """The task weights diag(W) = (1, 1, 1, L), shape (4,)."""
        return np.array([1.0, 1.0, 1.0, self.pitch_length_m])

    def solve(self, J_task, task_velocity, qdot_limits=None, frame: str = "world") -> RateSolution:
        """Return the damped least-squares q̇ for ẋ = J_task q̇.

        Args:
            J_task: Task Jacobian, shape (4, n) (rows: point velocity [m/s per rad/s] ×3, pitch
                rate [rad/s per rad/s]), e.g. from :func:`task_jacobian`.
            task_velocity: Desired ẋ (v [m/s] ×3 in the Jacobian's frame, θ̇ [rad/s]), shape (4,).
            qdot_limits: Optional joint speed limits [rad/s], shape (n,), > 0. If the solution
                exceeds one, the whole q̇ is scaled down (its direction, and so the direction of
                the task motion, is kept).
            frame: Label of the Jacobian's frame, copied into the result.

        Raises:
            ValueError: wrong shapes, non-finite values, non-positive limits, unknown frame.
        """
        J = np.asarray(J_task, dtype=np.float64)
        if J.ndim != 2 or J.shape[0] != TASK_SIZE or J.shape[1] < 1:
            raise ValueError(f"J_task must have shape (4, n), got {J.shape}")
        if not np.all(np.isfinite(J)):
            raise ValueError("J_task must be finite")
        xdot = as_task_vector(task_velocity, "task_velocity")
        _check_frame(frame)
        n = J.shape[1]
        w = self.weights
        A = w[:, None] * J
        U, s, Vt = np.linalg.svd(A, full_matrices=False)  # s: min(4, n) values, descending
        sigma_min = float(s[-1]) if n >= TASK_SIZE else 0.0
        lam = damping_factor(sigma_min, self.epsilon, self.lambda_max)
        # Σ σ/(σ² + λ²) vᵢ uᵢᵀ: the exact pseudo-inverse when λ = 0, except exactly rank-deficient
        # directions (σ = 0), which contribute nothing either way.
        denom = s * s + lam * lam
        gain = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
        qdot = Vt.T @ (gain * (U.T @ (w * xdot)))
        scale = 1.0
        if qdot_limits is not None:
            lim = np.asarray(qdot_limits, dtype=np.float64)
            if lim.shape != (n,):
                raise ValueError(f"qdot_limits must have shape ({n},) [rad/s], got {lim.shape}")
            if not np.all(np.isfinite(lim) & (lim > 0.0)):
                raise ValueError(f"qdot_limits must be finite and > 0 [rad/s], got {lim.tolist()}")
            worst = float(np.max(np.abs(qdot) / lim))
            if worst > 1.0:
                scale = 1.0 / worst
                qdot = qdot * scale
        achieved = J @ qdot
        sv = np.zeros(TASK_SIZE)
        sv[: s.size] = s
        return RateSolution(qdot + 0.0, xdot, achieved + 0.0, xdot - achieved, sv, lam, scale, frame)


    def _factor(self, J: np.ndarray):
        """The SVD of W J and the damped gains, for a trusted J (4, n): what :meth:`solve` computes
        before it applies them (the same calls, so the same floats)."""
        n = J.shape[1]
        w = self.weights
        A = w[:, None] * J
        U, s, Vt = np.linalg.svd(A, full_matrices=False)
        sigma_min = float(s[-1]) if n >= TASK_SIZE else 0.0
        lam = damping_factor(sigma_min, self.epsilon, self.lambda_max)
        denom = s * s + lam * lam
        gain = np.divide(s, denom, out=np.zeros_like(s), where=denom > 0.0)
        return w, U, s, Vt, lam, gain

    def _solve_factored(self, J: np.ndarray, factors, xdot: np.ndarray, frame: str) -> RateSolution:
        """:meth:`solve` without limits for a trusted J (4, n) and ẋ (4,) (finite, checked
        shapes) with ``factors`` = ``self._factor(J)``: the same floats, without the checks."""
        w, U, s, Vt, lam, gain = factors
        qdot = Vt.T @ (gain * (U.T @ (w * xdot)))
        achieved = J @ qdot
        sv = np.zeros(TASK_SIZE)
        sv[: s.size] = s
        return RateSolution(qdot + 0.0, xdot, achieved + 0.0, xdot - achieved, sv, lam, 1.0, frame)


def resolve_rate(model: RobotModel, q, task_velocity, frame: str = "world",
                 solver: DampedLeastSquares | None = None, qdot_limits=None) -> RateSolution:
    """Return the joint velocities that give the gripper point the task velocity ẋ at q.

    Args:
        model: The robot model.
        q: Joint positions [rad], shape (n,).
        task_velocity: (v_x, v_y, v_z) [m/s] of the ee origin in ``frame`` and the pitch rate
            [rad/s], shape (4,).
        frame: ``world`` or ``ee`` (the gripper's own axes).
        solver: The damped least-squares solver (default parameters if None).
        qdot_limits: Optional joint speed limits [rad/s], shape (n,) (see
            :meth:`DampedLeastSquares.solve`).

    Raises:
        ValueError: bad shapes or values, unknown frame.
    """
    solver = DampedLeastSquares() if solver is None else solver
    return solver.solve(task_jacobian(model, q, frame), task_velocity, qdot_limits, frame)


@dataclass(frozen=True)
class TrackerStep:
    """One tick of :class:`TwistTracker`.

    Attributes:
        t: Time since the tracker started [s].
        qdot: Joint velocities to command until the next tick [rad/s], shape (n,).
        x_reference: Reference task pose x_ref(t) (p [m] in world, θ [rad]), shape (4,).
        x_measured: Task pose of the measured q, shape (4,).
        path_error: x_ref − x_meas (pitch wrapped to [−π, π)), shape (4,) [m ×3, rad].
        task_velocity_feedforward: ẋ_ff in world, shape (4,) [m/s ×3, rad/s].
        task_velocity_commanded: ẋ_cmd = ẋ_ff + K e in world, shape (4,).
        angular_velocity_world: ω of the ee for the chosen q̇ in world [rad/s], shape (3,) (the
            pitch rate about ŷ_ee plus the yaw rate the waist brings), for a full commanded twist.
        solution: The solver's result for ẋ_cmd (world frame).
    """

    t: float
    qdot: np.ndarray
    x_reference: np.ndarray
    x_measured: np.ndarray
    path_error: np.ndarray
    task_velocity_feedforward: np.ndarray
    task_velocity_commanded: np.ndarray
    angular_velocity_world: np.ndarray
    solution: RateSolution

    @property
    def position_error_m(self) -> float:
        """|p_ref − p_meas| [m]."""
        return float(np.linalg.norm(self.path_error[:3]))

    @property
    def pitch_error_rad(self) -> float:
        """θ_ref − θ_meas [rad]."""
        return float(self.path_error[3])


_LEAD_DIFF_S = 1e-3
"""Time step [s] of the central difference for J̇ q̇ in the servo-lag lead (error ~ (h·|q̇|)²)."""

ReferenceVelocity = Callable[[float], "np.ndarray"]


class TwistTracker:
    """Follow a reference task path with resolved-rate control and feedback on the path error.

    Call :meth:`step` once per command tick with the time and the measured joint positions; it
    returns the joint velocities to hold until the next tick (zero-order hold).

    The reference pose starts at the measured pose of the first tick (or at ``x0``) and moves by
    the reference's displacement:

    - a :class:`~xsarm_twist.core.task_paths.TaskPath` gives the exact displacement (world);
    - a plain function ``velocity(t) -> (4,)`` is integrated with composite Simpson steps of at most
      ``max_substep_s``. With ``frame="ee"`` its linear part is in the gripper's own axes: over each
      hold interval it is rotated into world with the orientation measured at the tick that
      started the interval (as a teleoperation servo does), then integrated.

    Feed-forward: with ``period_s`` (the command period) it is the mean reference velocity over
    the coming hold interval, (x_ref(t + period) − x_ref(t))/period — under zero-order hold that is
    the velocity that lands on the reference at the next tick; without it, ẋ_ref(t). With
    ``servo_lag_s`` it also carries a lead term for the servos' velocity ramp.

    Args:
        model: The robot model.
        reference: A TaskPath or a function of t [s since start] returning (v [m/s] ×3, θ̇ [rad/s]).
        frame: Frame of a function reference's linear part, ``world`` or ``ee``; a TaskPath is
            always world.
        gain_position: K_p [1/s], >= 0.
        gain_pitch: K_θ [1/s], >= 0.
        period_s: Command period [s] (> 0) for the hold-interval feed-forward, or None.
        solver: The damped least-squares solver (default parameters if None).
        qdot_limits: Optional joint speed limits [rad/s], shape (n,): uniform scaling (see
            :meth:`DampedLeastSquares.solve`).
        x0: Optional start of the reference path (p [m] world, θ [rad]), shape (4,); default the
            measured pose at the first tick.
        max_substep_s: Largest Simpson step for a function reference [s], > 0.
        servo_lag_s: τ [s], >= 0: the servos follow a new velocity goal as a first-order lag of
            time constant τ (a Dynamixel time-based Profile_Acceleration of 300 ms, re-started by
            every command, acts as a lag of about 0.3 s). The feed-forward then gets the lead term
            τ·ẍ_ref (second difference of the reference over one period), so that the lagged
            servos move at ẋ_ref; without it a circle on such servos comes out larger by the
            closed loop's resonance (|K + jω| / |K − τω² + jω|). 0 (default): no lead.

    Raises:
        ValueError: bad parameter values or shapes; :meth:`step` with bad q or time going back.

    Example (hold the sleep pose's point still: nothing to do, nothing commanded):
        >>> from xsarm_twist.core.model import px100_model, SLEEP_POSITIONS
        >>> tr = TwistTracker(px100_model(), lambda t: [0.0, 0.0, 0.0, 0.0], period_s=0.02)
        >>> st = tr.step(0.0, SLEEP_POSITIONS)
        >>> st.qdot.tolist(), st.path_error.tolist()
        ([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0])
    """

    def __init__(
        self,
        model: RobotModel,
        reference: TaskPath | ReferenceVelocity,
        frame: str = "world",
        gain_position: float = DEFAULT_GAIN_POSITION,
        gain_pitch: float = DEFAULT_GAIN_PITCH,
        period_s: float | None = None,
        solver: DampedLeastSquares | None = None,
        qdot_limits=None,
        x0=None,
        max_substep_s: float = 0.005,
        servo_lag_s: float = 0.0,
    ) -> None:
        if not isinstance(model, RobotModel):
            raise ValueError(f"model must be a RobotModel, got {type(model).__name__}")
        if not (isinstance(reference, TaskPath) or callable(reference)):
            raise ValueError("reference must be a TaskPath or a function of t returning a (4,) task velocity")
        _check_frame(frame)
        if isinstance(reference, TaskPath) and frame != "world":
            raise ValueError("a TaskPath is given in world; frame='ee' applies only to a velocity function")
        for name, value in (("gain_position", gain_position), ("gain_pitch", gain_pitch)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0 [1/s], got {value!r}")
        if period_s is not None and not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s must be finite and > 0 [s] or None, got {period_s!r}")
        if not (math.isfinite(max_substep_s) and max_substep_s > 0.0):
            raise ValueError(f"max_substep_s must be finite and > 0 [s], got {max_substep_s!r}")
        if not (math.isfinite(servo_lag_s) and servo_lag_s >= 0.0):
            raise ValueError(f"servo_lag_s must be finite and >= 0 [s], got {servo_lag_s!r}")
        if qdot_limits is not None:
            lim = np.asarray(qdot_limits, dtype=np.float64)
            if lim.shape != (model.n,) or not np.all(np.isfinite(lim) & (lim > 0.0)):
                raise ValueError(f"qdot_limits must have shape ({model.n},), finite and > 0 [rad/s], got {lim.tolist()}")
            qdot_limits = lim
        self.model = model
        self.reference = reference
        self.frame = frame
        self.gains = np.array([gain_position] * 3 + [gain_pitch], dtype=np.float64)
        self.period_s = period_s
        self.solver = DampedLeastSquares() if solver is None else solver
        self.qdot_limits = qdot_limits
        self.max_substep_s = float(max_substep_s)
        self.servo_lag_s = float(servo_lag_s)
        self._x0 = None if x0 is None else as_task_vector(x0, "x0")
        self._x_ref: np.ndarray | None = None  # reference pose at self._t
        self._t: float | None = None
        self._t_start = 0.0
        self._R_hold = np.eye(3)  # rotation applied to an ee-frame reference over the present interval
        self._displacements: dict[float, np.ndarray] = {}  # t -> reference.displacement(t)
        self._planar = _planar_geometry_at_identity(model)  # the task rows' float path, or None

    # ------------------------------------------------------------------ reference
    def _velocity_world(self, t: float, R: np.ndarray) -> np.ndarray:
        v = as_task_vector(self.reference(t), "reference velocity")
        if self.frame == "ee":
            v = np.append(R @ v[:3], v[3])
        return v

    def _advance(self, t_a: float, t_b: float, R: np.ndarray) -> np.ndarray:
        """Reference displacement from t_a to t_b (world) with the ee rotation R held."""
        if t_b <= t_a:
            return np.zeros(TASK_SIZE)
        if isinstance(self.reference, TaskPath):
            return self._displacement(t_b) - self._displacement(t_a)
        k = max(1, math.ceil((t_b - t_a) / (2.0 * self.max_substep_s)))  # k Simpson panels
        ts = np.linspace(t_a, t_b, 2 * k + 1)
        vs = np.array([self._velocity_world(float(t), R) for t in ts])
        h = (t_b - t_a) / (2 * k)
        return h / 3.0 * (vs[0] + vs[-1] + 4.0 * vs[1:-1:2].sum(axis=0) + 2.0 * vs[2:-1:2].sum(axis=0))

    def _displacement(self, t: float) -> np.ndarray:
        """``reference.displacement(t)`` of a TaskPath (a pure function of t), remembered for the
        few instants one tick asks for several times (the tick, its lead's differences)."""
        cache = self._displacements
        d = cache.get(t)
        if d is None:
            d = self.reference.displacement(t)
            if len(cache) >= 8:
                del cache[next(iter(cache))]  # the oldest
            cache[t] = d
        return d

    def reset(self) -> None:
        """Forget the reference path: the next :meth:`step` starts it again at the measured pose."""
        self._x_ref, self._t = None, None

    def _lead(self, t: float, q: np.ndarray, J: np.ndarray, ff: np.ndarray, factors=None) -> np.ndarray:
        """Return ẍ_ref − J̇ q̇_ff: τ times it, added to ẋ_ff, undoes a joint-space lag 1/(1 + τs).

        The servos' velocity w lags the command u (w = u/(1 + τs)); for w = q̇_ff = J⁻¹ ẋ_ff the
        command must be u = q̇_ff + τ q̈_ff, and J q̈_ff = ẍ_ff − J̇ q̇_ff. ẍ_ref is the second
        difference of the reference over one period; J̇ q̇_ff a central difference of J_task
        along q̇_ff.
        """
        h = self.period_s if self.period_s is not None else self.max_substep_s
        # before the first tick the reference was at rest: no displacement from before t_start
        back = self._advance(max(t - h, self._t_start), t, self._R_hold)
        a = (self._advance(t, t + h, self._R_hold) - back) / (h * h)
        if factors is None:
            qd = self.solver.solve(J, ff).qdot
        else:  # the same floats as solve(J, ff), with the tick's SVD of J
            qd = self.solver._solve_factored(J, factors, _finite_task(ff), "world").qdot
        eps = _LEAD_DIFF_S
        J_plus = _task_jacobian_fast(self.model, self._planar, q + eps * qd)
        J_minus = _task_jacobian_fast(self.model, self._planar, q - eps * qd)
        return a - (J_plus - J_minus) @ qd / (2.0 * eps)

    # ------------------------------------------------------------------ control
    def step(self, t, q_measured) -> TrackerStep:
        """Return the joint velocities to hold from time t until the next tick.

        Args:
            t: Time since the start of the reference [s], non-decreasing across calls.
            q_measured: Measured joint positions [rad], shape (n,).

        Raises:
            ValueError: bad q, non-finite t or t earlier than the previous tick, a reference
                function returning a wrong shape or non-finite values.
        """
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not math.isfinite(t):
            raise ValueError(f"t must be a finite number [s], got {t!r}")
        t = float(t)
        q = _as_q(self.model, q_measured, "q_measured")
        x_meas, J, J_w, R_world_ee = _task_rows(self.model, self._planar, q)
        if self._x_ref is None:
            self._x_ref = (x_meas if self._x0 is None else self._x0).copy()
            self._t_start = t
        else:
            if t < self._t:
                raise ValueError(f"t = {t!r} s is earlier than the previous tick {self._t!r} s")
            self._x_ref = self._x_ref + self._advance(self._t, t, self._R_hold)
        self._t = t
        self._R_hold = R_world_ee.copy()
        if self.period_s is not None:
            ff = self._advance(t, t + self.period_s, self._R_hold) / self.period_s
        elif isinstance(self.reference, TaskPath):
            ff = self.reference.velocity(t)
        else:
            ff = self._velocity_world(t, self._R_hold)
        # one SVD of W J per tick serves the lead's solve and the command's (solve() would make
        # the same one twice)
        factors = self.solver._factor(J)
        if self.servo_lag_s > 0.0:
            ff = ff + self.servo_lag_s * self._lead(t, q, J, ff, factors)
        error = self._x_ref - x_meas
        error[3] = _wrap(error[3])
        cmd = ff + self.gains * error
        if self.qdot_limits is None:
            sol = self.solver._solve_factored(J, factors, _finite_task(cmd), "world")
        else:
            sol = self.solver.solve(J, cmd, self.qdot_limits, "world")
        return TrackerStep(t, sol.qdot, self._x_ref.copy(), x_meas, error + 0.0, ff + 0.0, cmd + 0.0,
                           J_w @ sol.qdot + 0.0, sol)


class VelocityDither:
    """Error-diffusion rounding of joint velocities to a driver's velocity quantum.

    The Interbotix driver writes Goal_Velocity = trunc(q̇ / 0.0239808) (facts: the XL430 velocity
    unit 0.229 rpm), so every joint runs up to one quantum (0.024 rad/s) slower than asked; for
    slow task motions that is a large, systematic error that the path feedback only reduces to
    quantum·lever/K. This class keeps, per joint, the velocity the servos have been denied so far
    (q̇ asked − q̇ sent, accumulated) and adds it to the next command before rounding it to a
    whole number of quanta (a first-order sigma-delta modulator). The joint position then lags the
    asked one by at most quantum·period/2 per joint, whatever the command.

    The value returned for k quanta is (k ± ½)·quantum (away from zero), so that the driver's
    truncation, even after a float32 round trip, yields exactly k.

    Args:
        quantum: The velocity step [rad/s], > 0 (0.0239808 for the PX100's servos).
        n: Number of joints, >= 1.

    Raises:
        ValueError: quantum <= 0 or non-finite, n < 1; :meth:`__call__` with a wrong shape.

    Example:
        >>> d = VelocityDither(0.1, 1)
        >>> [round(float(d([0.25])[0]), 3) for _ in range(4)]   # 2, 3, 2, 3 quanta: 0.25 on average
        [0.25, 0.35, 0.25, 0.35]
    """

    def __init__(self, quantum: float, n: int) -> None:
        if not (isinstance(quantum, (int, float)) and math.isfinite(quantum) and quantum > 0.0):
            raise ValueError(f"quantum must be finite and > 0 [rad/s], got {quantum!r}")
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"n must be an int >= 1, got {n!r}")
        self.quantum = float(quantum)
        self.n = n
        self._owed = np.zeros(n)

    @property
    def owed(self) -> np.ndarray:
        """Velocity owed to each joint [rad/s] (asked − delivered, accumulated), shape (n,)."""
        return self._owed.copy()

    def reset(self) -> None:
        """Forget the owed velocity (after a stop, or when the commands are interrupted)."""
        self._owed[:] = 0.0

    def __call__(self, qdot) -> np.ndarray:
        """Return the command to send for the asked q̇ [rad/s], shape (n,).

        Raises:
            ValueError: wrong shape or non-finite values.
        """
        qdot = np.asarray(qdot, dtype=np.float64)
        if qdot.shape != (self.n,):
            raise ValueError(f"qdot must have shape ({self.n},) [rad/s], got {qdot.shape}")
        if not np.all(np.isfinite(qdot)):
            raise ValueError(f"qdot must be finite, got {qdot.tolist()}")
        want = qdot + self._owed
        k = np.round(want / self.quantum)
        delivered = k * self.quantum
        self._owed = want - delivered
        return (k + 0.5 * np.sign(k)) * self.quantum + 0.0
