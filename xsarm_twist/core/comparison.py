"""Pair pose samples with joint states and compare the measured twist with J_s(q) q̇ at one instant.

This is the twist monitor's whole computation, free of ROS so the live node and the offline
analysis of a recording run the same code:

- the *measured* twist comes from the stream of end-effector poses ``T_world_ee(t_k)`` through a
  twist estimator (:mod:`xsarm_twist.core.estimators`); with the default ``log_midpoint`` it is
  ``log(T_k T_{k−1}⁻¹)/dt`` at the interval's midpoint ``t_{k−½}``, dt from the stamps;
- the *Jacobian* twist is ``V_world = Ad(T_world_base) J_base(q) q̇`` evaluated at the very same
  instant, with q interpolated from the joint states and q̇ either

  * ``positions`` (default): the secant of the joint positions over the estimator's own pose
    interval. The pose difference measures the motion over exactly that interval, so this q̇ is
    the one consistent with it to second order, whatever the servo's velocity resolution, and it
    needs no velocity field (the Interbotix simulator sends none, pitfall 10);
  * ``measured``: the joint velocities reported in the joint states, interpolated to the instant.
    This also tests the servo's velocity read-back: on the XL430 it is quantised to 0.229 rpm
    (0.024 rad/s), which floors the error at a few percent of a typical dance twist;
  * ``auto``: ``measured`` when the joint states carry velocities, else ``positions``;
- ``error = measured − jacobian``, both in ``world`` coordinates, (ω, v).

Stamps are integer nanoseconds; internally they are taken relative to the first stamp seen so
that float64 seconds keep sub-nanosecond resolution even for wall-clock epochs.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from xsarm_twist.core import contract
from xsarm_twist.core.estimators import ESTIMATORS, TwistEstimator
from xsarm_twist.core.kinematics import fk_and_jacobian_space, straight_arm_distance
from xsarm_twist.core.lie import ANG, LIN, adjoint, inverse_se3
from xsarm_twist.core.model import RobotModel
from xsarm_twist.core.stamps import HOLD, LATE, RESTART, classify_stamp, jump_threshold_ns

QDOT_SOURCES = ("positions", "measured", "auto")
#: The default everywhere (CLI, node, launch file): the secant of the joint positions over the pose
#: interval. It needs no velocity field (Interbotix's simulator publishes none) and is not limited by
#: the servos' 0.229 rpm velocity resolution (docs/method.md, pitfall 10).
DEFAULT_QDOT_SOURCE = "positions"
#: Below this straight-arm distance [rad] a comparison is flagged as near-singular.
NEAR_SINGULAR_RAD = contract.NEAR_SINGULAR_RAD
#: A joint position beyond this magnitude [rad] (16 turns) is no arm's: the state is refused.
MAX_ABS_JOINT_POSITION = 100.0
#: A joint velocity beyond this magnitude [rad/s] (955 rpm) is no arm's: the state is refused.
MAX_ABS_JOINT_VELOCITY = 100.0
#: A published twist component beyond this magnitude [rad/s or m/s] is no arm's motion: the
#: comparison is dropped with a reason instead of being published.
MAX_ABS_TWIST = 1e3


class Skip(enum.Enum):
    """Why an input gave no comparison (the kind of :class:`NoComparison`)."""

    JOINT_REFUSED = "joint state refused"
    """A joint state with implausible values or a negative stamp."""
    JOINT_HELD = "joint state held back"
    """A joint state stamped far from the stream (:mod:`xsarm_twist.core.stamps`)."""
    JOINT_LATE = "joint state late"
    """A joint state stamped not after the newest one."""
    POSE_INVALID = "pose invalid"
    """A pose that is not a finite 4×4 matrix."""
    POSE_LATE = "pose late"
    """A pose stamped not after the previous one."""
    POSE_HELD = "pose held back"
    """A pose stamped far from the pose stream."""
    FIRST_POSE = "first pose"
    """The first pose of a stream: no interval yet (normal at start-up)."""
    WAITING = "waiting for joint states"
    """The estimate waits for the joint state of its instant (normal when TF arrives first)."""
    NO_JOINT_STATES = "no joint states around the instant"
    """No joint states cover the estimate's instant and none will."""
    NO_VELOCITIES = "no velocities"
    """``qdot_source`` is ``measured`` but the joint states carry no velocities."""
    IMPLAUSIBLE = "implausible output"
    """An output twist would not be finite or plausible (:data:`MAX_ABS_TWIST`)."""
    STALE_JOINTS = "stale joint states"
    """The monitor's joint states are much older than the pose (:mod:`xsarm_twist.core.monitor`)."""
    NO_JOINT_STATE = "no joint state yet"
    """A classroom tick before any joint state."""
    NO_TRANSFORM = "no transform"
    """A classroom tick without a transform of the watched chain."""
    FIRST_TICK = "first tick"
    """The first classroom tick: no previous pose yet."""
    ERROR = "error"
    """The computation raised (a bug, or data no check foresaw); the detail names the exception."""


#: Kinds that are part of normal operation (start-up, TF before joint states): nothing to report.
ROUTINE_SKIPS = frozenset({Skip.FIRST_POSE, Skip.WAITING, Skip.FIRST_TICK, Skip.NO_JOINT_STATE})


@dataclass(frozen=True)
class NoComparison:
    """An input that gave no comparison, and why.

    Attributes:
        kind: The cause, to act on.
        detail: A sentence for a person (stamps in s, values).
        stamp_ns: The stamp of the input concerned [ns], when it has one.
    """

    kind: Skip
    detail: str
    stamp_ns: int | None = None

    def __str__(self) -> str:
        return self.detail


@dataclass(frozen=True)
class Comparison:
    """One measured-vs-Jacobian comparison, all twists (ω, v) in world coordinates.

    Attributes:
        stamp_ns: The instant both twists refer to [ns].
        dt: Length of the pose interval the estimate used [s].
        V_measured_world: Twist from the pose stream [rad/s, m/s], shape (6,).
        V_jacobian_world: ``Ad(T_world_base) J_base(q) q̇`` [rad/s, m/s], shape (6,).
        error_world: ``V_measured_world − V_jacobian_world``, shape (6,).
        q: Joint positions at ``stamp_ns`` [rad], (n,).
        qdot: Joint velocities used [rad/s], (n,).
        straight_arm_distance: Distance of the elbow from the straight-arm singularity [rad].
        qdot_source: ``measured`` or ``positions``.
        J_world: ``Ad(T_world_base) J_base(q)``, (6, n).
        T_world_ee: Pose of the end effector at q from the model [m], (4, 4).

    The derived quantities (:attr:`p_dot_world`, :attr:`contributions_world`, :meth:`measures`)
    are computed on demand, so the monitor can publish the twists first.
    """

    stamp_ns: int
    dt: float
    V_measured_world: np.ndarray
    V_jacobian_world: np.ndarray
    error_world: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    straight_arm_distance: float
    qdot_source: str
    J_world: np.ndarray
    T_world_ee: np.ndarray

    @property
    def near_singular(self) -> bool:
        return self.straight_arm_distance < NEAR_SINGULAR_RAD

    @property
    def p_dot_world(self) -> np.ndarray:
        """Velocity of the end-effector point, ṗ = v + ω × p (not v, pitfall 12) [m/s], (3,)."""
        w, v, p = self.V_jacobian_world[ANG], self.V_jacobian_world[LIN], self.T_world_ee[:3, 3]
        return np.array([v[0] + w[1] * p[2] - w[2] * p[1],
                         v[1] + w[2] * p[0] - w[0] * p[2],
                         v[2] + w[0] * p[1] - w[1] * p[0]])

    @property
    def contributions_world(self) -> np.ndarray:
        """Row i: joint i's share ``J_world[:, i] q̇_i`` of the Jacobian twist, (n, 6)."""
        return (self.J_world * self.qdot).T

    def measures(self) -> tuple[float, float]:
        """(Yoshikawa measure sqrt(det(J_eeᵀ J_ee)), condition number of J_ee) at q.

        The definitions of :func:`~xsarm_twist.core.kinematics.manipulability` (body Jacobian, so
        the values do not depend on where the base origin is), from the J already computed.
        """
        J_ee = adjoint(inverse_se3(self.T_world_ee)) @ self.J_world
        sv = np.linalg.svd(J_ee, compute_uv=False)
        return float(np.prod(sv)), (float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"))

def joint_values_problem(q, qdot, n: int) -> str | None:
    """Why joint positions ``q`` [rad] and velocities ``qdot`` [rad/s] (or None) cannot be used, or None.

    Both must have shape (n,), be finite and lie within ``MAX_ABS_JOINT_POSITION`` and
    ``MAX_ABS_JOINT_VELOCITY``.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (n,):
        return f"joint positions must have shape ({n},), got {q.shape}"
    if qdot is not None:
        qdot = np.asarray(qdot, dtype=float)
    # the common case in one comparison each (NaN fails it too); the reason is looked for below
    if n == 0 or (np.abs(q).max() <= MAX_ABS_JOINT_POSITION and (
            qdot is None or (qdot.shape == (n,) and np.abs(qdot).max() <= MAX_ABS_JOINT_VELOCITY))):
        return None
    if not np.all(np.isfinite(q)):
        return "non-finite joint position"
    if np.max(np.abs(q), initial=0.0) > MAX_ABS_JOINT_POSITION:
        return (f"joint position {float(np.max(np.abs(q))):.3g} rad is beyond the plausible "
                f"|q| <= {MAX_ABS_JOINT_POSITION:g} rad (MAX_ABS_JOINT_POSITION)")
    if qdot is not None:
        if qdot.shape != (n,):
            return f"joint velocities must have shape ({n},), got {qdot.shape}"
        if not np.all(np.isfinite(qdot)):
            return "non-finite joint velocity"
        if np.max(np.abs(qdot), initial=0.0) > MAX_ABS_JOINT_VELOCITY:
            return (f"joint velocity {float(np.max(np.abs(qdot))):.3g} rad/s is beyond the plausible "
                    f"|qdot| <= {MAX_ABS_JOINT_VELOCITY:g} rad/s (MAX_ABS_JOINT_VELOCITY)")
    return None


def comparison_problem(c: Comparison) -> str | None:
    """Why a comparison must not be published, or None: every twist, ṗ and per-joint contribution
    must be finite and within ``MAX_ABS_TWIST`` [rad/s, m/s]."""
    for name, value in (("measured twist", c.V_measured_world), ("Jacobian twist", c.V_jacobian_world),
                        ("error twist", c.error_world), ("ee point velocity", c.p_dot_world),
                        ("joint contributions", c.contributions_world), ("pose", c.T_world_ee)):
        a = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(a)):
            return f"{name} is not finite"
        if name != "pose" and np.max(np.abs(a), initial=0.0) > MAX_ABS_TWIST:
            return (f"{name} component {float(np.max(np.abs(a))):.3g} is beyond the plausible "
                    f"{MAX_ABS_TWIST:g} rad/s or m/s (MAX_ABS_TWIST)")
    return None


class JointHistory:
    """A bounded, time-sorted buffer of joint states with interpolation at any covered instant.

    Stamps follow :func:`xsarm_twist.core.stamps.classify_stamp`: a state not after the newest is
    refused, a single state stamped far from the stream (an hour ahead, say) is held back rather
    than stored, and two consecutive states that agree with each other far from the stream (a
    restarted clock) restart the history. The buffer holds at most ``max_samples`` states and
    ``history_s`` of stamps.
    """

    def __init__(self, n: int, history_s: float = 5.0, max_samples: int = 10_000):
        self.n = n
        self._keep_ns = int(history_s * 1e9)
        self.stamps: deque[int] = deque(maxlen=max_samples)
        self.q: deque[np.ndarray] = deque(maxlen=max_samples)
        self.qdot: deque[np.ndarray | None] = deque(maxlen=max_samples)
        self._held: tuple[int, np.ndarray, np.ndarray | None] | None = None
        #: How the last :meth:`add` classified its state: next, late, hold or restart.
        self.last_status: str | None = None

    def add(self, stamp_ns: int, q: np.ndarray, qdot: np.ndarray | None) -> bool:
        """Append a state; returns False when it was refused (late) or held back (see the class doc)."""
        stamp_ns = int(stamp_ns)
        q = np.asarray(q, dtype=float)
        qdot = None if qdot is None else np.asarray(qdot, dtype=float)
        newest = self.stamps[-1] if self.stamps else None
        interval = self.stamps[-1] - self.stamps[-2] if len(self.stamps) > 1 else None
        held = self._held[0] if self._held is not None else None
        status = classify_stamp(stamp_ns, newest, held, jump_threshold_ns(interval))
        self.last_status = status
        if status == LATE:
            return False
        if status == HOLD:
            self._held = (stamp_ns, q, qdot)
            return False
        if status == RESTART:
            h = self._held
            self.clear()
            self._append(*h)
        self._held = None
        self._append(stamp_ns, q, qdot)
        while self.stamps and self.stamps[0] < stamp_ns - self._keep_ns:
            self.stamps.popleft()
            self.q.popleft()
            self.qdot.popleft()
        return True

    def _append(self, stamp_ns: int, q: np.ndarray, qdot: np.ndarray | None) -> None:
        self.stamps.append(stamp_ns)
        self.q.append(q)
        self.qdot.append(qdot)

    def covers(self, stamp_ns: int) -> bool:
        return bool(self.stamps) and self.stamps[0] <= stamp_ns <= self.stamps[-1]

    def _bracket(self, stamp_ns: int) -> tuple[int, int, float]:
        stamps = self.stamps
        if not self.covers(stamp_ns):
            raise LookupError("no joint states around this instant")
        # search from the newest end: queries are almost always recent
        j = len(stamps) - 1
        while j > 0 and stamps[j - 1] >= stamp_ns:
            j -= 1
        if stamps[j] == stamp_ns or j == 0:
            return j, j, 0.0
        i = j - 1
        return i, j, (stamp_ns - stamps[i]) / (stamps[j] - stamps[i])

    def position(self, stamp_ns: int) -> np.ndarray:
        i, j, a = self._bracket(stamp_ns)
        return self.q[i] if a == 0.0 else (1.0 - a) * self.q[i] + a * self.q[j]

    def velocity(self, stamp_ns: int) -> np.ndarray | None:
        i, j, a = self._bracket(stamp_ns)
        vi, vj = self.qdot[i], self.qdot[j]
        if vi is None or vj is None:
            return None
        return vi if a == 0.0 else (1.0 - a) * vi + a * vj

    def latest(self) -> tuple[int, np.ndarray, np.ndarray | None]:
        return self.stamps[-1], self.q[-1], self.qdot[-1]

    def clear(self) -> None:
        self.stamps.clear()
        self.q.clear()
        self.qdot.clear()
        self._held = None


class TwistComparator:
    """Event-driven comparison of the pose-derived twist with the Jacobian twist.

    Args:
        model: The arm (joint names, screw axes, home pose, ``T_world_base``).
        estimator: One of :data:`xsarm_twist.core.estimators.ESTIMATORS`.
        qdot_source: ``positions`` (secant over the pose interval), ``measured`` (reported joint
            velocities) or ``auto`` (measured when present, else positions); see the module doc.
        T_world_base: Pose of the base in the world frame; defaults to the model's. The monitor
            passes the one it read from ``/tf_static`` rather than assuming identity.
    """

    def __init__(
        self,
        model: RobotModel,
        estimator: str = "log_midpoint",
        qdot_source: str = "positions",
        T_world_base: np.ndarray | None = None,
        history_s: float = 5.0,
    ):
        if estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {ESTIMATORS}, got {estimator!r}")
        if qdot_source not in QDOT_SOURCES:
            raise ValueError(f"qdot_source must be one of {QDOT_SOURCES}, got {qdot_source!r}")
        self.model = model
        self.estimator_name = estimator
        self.qdot_source = qdot_source
        self.set_world_base(model.T_world_base if T_world_base is None else T_world_base)
        self.joints = JointHistory(model.n, history_s)
        self._estimator = TwistEstimator(estimator)
        self._origin_ns: int | None = None
        self._pose_stamps: deque[int] = deque(maxlen=3)
        self._held_pose: tuple[int, np.ndarray] | None = None
        # estimates waiting for joint states that cover their instant (TF may arrive first)
        self._pending: deque[tuple[int, np.ndarray, tuple[int, int]]] = deque(maxlen=64)
        #: Why the last input gave no comparison (None when it gave one or was accepted).
        self.last_skip: NoComparison | None = None

    @property
    def last_reason(self) -> str | None:
        """:attr:`last_skip` as a sentence (None when there is none)."""
        return None if self.last_skip is None else self.last_skip.detail

    def _skip(self, kind: Skip, detail: str, stamp_ns: int | None = None) -> None:
        self.last_skip = NoComparison(kind, detail, None if stamp_ns is None else int(stamp_ns))

    def set_world_base(self, T_world_base: np.ndarray) -> None:
        T = np.asarray(T_world_base, dtype=float)
        if T.shape != (4, 4):
            raise ValueError(f"T_world_base must have shape (4, 4), got {T.shape}")
        self.T_world_base = T
        self._Ad_world_base = adjoint(T)

    def reset(self) -> None:
        """Forget poses and joint states (after a clock jump or a gap)."""
        self._estimator.reset()
        self._pose_stamps.clear()
        self._pending.clear()
        self.joints.clear()
        self._origin_ns = None
        self._held_pose = None

    def _restart_poses(self) -> None:
        """The pose stream jumped: forget poses and the estimates waiting for joint states."""
        self._estimator.reset()
        self._pose_stamps.clear()
        self._pending.clear()
        self._origin_ns = None

    def add_joint_state(self, stamp_ns: int, q: np.ndarray, qdot: np.ndarray | None) -> list[Comparison]:
        """Buffer a joint state already mapped to the model's joint order.

        Returns the comparisons of earlier pose samples that were waiting for joint states around
        their instant (poses can arrive before the joint state they were computed from).
        A joint state whose stamp is not after the newest is refused, one stamped far from the
        stream is held back (:class:`JointHistory`), and implausible values
        (:func:`joint_values_problem`) or a negative stamp are refused; ``last_skip`` says so.
        """
        problem = joint_values_problem(q, qdot, self.model.n)
        if problem is None and int(stamp_ns) < 0:
            problem = f"negative stamp {int(stamp_ns)} ns"
        if problem is not None:
            self._skip(Skip.JOINT_REFUSED, f"joint state refused: {problem}", stamp_ns)
            return []
        if not self.joints.add(stamp_ns, q, qdot):
            if self.joints.last_status == HOLD:
                newest = self.joints.stamps[-1]
                self._skip(Skip.JOINT_HELD, f"joint state held back: stamp {int(stamp_ns) * 1e-9:.9f} s is "
                           f"{(int(stamp_ns) - newest) * 1e-9:+.3g} s from the stream "
                           f"(a second state near it would restart the stream)", stamp_ns)
            else:
                self._skip(Skip.JOINT_LATE, "joint state stamp not after the previous one: skipped", stamp_ns)
            return []
        if self.joints.last_status == RESTART:
            # poses waiting for the old stream's joint states will never be covered
            self._pending.clear()
        self.last_skip = None
        done = []
        while self._pending:
            t_ns, V, interval = self._pending[0]
            if t_ns > self.joints.stamps[-1] or interval[1] > self.joints.stamps[-1]:
                break
            self._pending.popleft()
            c = self._compare(t_ns, V, interval, queue=False)
            if c is not None:
                done.append(c)
        return done

    def _seconds(self, stamp_ns: int) -> float:
        if self._origin_ns is None:
            self._origin_ns = int(stamp_ns)
        return (int(stamp_ns) - self._origin_ns) * 1e-9

    def _nanoseconds(self, t: float) -> int:
        return self._origin_ns + int(round(t * 1e9))

    def add_pose(self, stamp_ns: int, T_world_ee: np.ndarray) -> Comparison | None:
        """Feed one pose sample; return the comparison it completes, or None (see ``last_skip``).

        Pose stamps follow the same rule as joint states (:mod:`xsarm_twist.core.stamps`): a late
        pose is skipped, a single pose far from the stream is held back, and two that agree far
        from it restart the pose stream (the estimator starts over).
        """
        stamp_ns = int(stamp_ns)
        T_world_ee = np.asarray(T_world_ee, dtype=float)
        if T_world_ee.shape != (4, 4) or not np.abs(T_world_ee).max() < math.inf:  # NaN fails too
            self._skip(Skip.POSE_INVALID, "pose is not a finite 4x4 matrix: skipped", stamp_ns)
            return None
        s = self._pose_stamps
        newest = s[-1] if s else None
        interval = s[-1] - s[-2] if len(s) > 1 else None
        held = self._held_pose[0] if self._held_pose is not None else None
        status = classify_stamp(stamp_ns, newest, held, jump_threshold_ns(interval))
        if status == LATE:
            self._skip(Skip.POSE_LATE, "pose stamp not after the previous one: skipped", stamp_ns)
            return None
        if status == HOLD:
            self._held_pose = (stamp_ns, T_world_ee)
            self._skip(Skip.POSE_HELD, f"pose held back: stamp {stamp_ns * 1e-9:.9f} s is "
                       f"{(stamp_ns - newest) * 1e-9:+.3g} s from the pose stream "
                       f"(a second pose near it would restart the stream)", stamp_ns)
            return None
        if status == RESTART:
            held_stamp, held_T = self._held_pose
            self._restart_poses()
            self._estimator.push(self._seconds(held_stamp), held_T)
            self._pose_stamps.append(held_stamp)
        self._held_pose = None
        est = self._estimator.push(self._seconds(stamp_ns), T_world_ee)
        self._pose_stamps.append(int(stamp_ns))
        if est is None:
            self._skip(Skip.FIRST_POSE, "first pose sample: no interval yet", stamp_ns)
            return None
        t_ns = self._nanoseconds(est.stamp)
        interval = self._interval(t_ns)
        return self._compare(t_ns, est.V_world, interval)

    def _interval(self, t_ns: int) -> tuple[int, int]:
        """The pose interval an estimate stamped ``t_ns`` used (for the positions secant)."""
        s = list(self._pose_stamps)
        if self.estimator_name == "central":
            return s[-3], s[-1]
        return s[-2], s[-1]

    def _compare(self, t_ns: int, V_measured: np.ndarray, interval: tuple[int, int],
                 queue: bool = True) -> Comparison | None:
        a, b = interval
        if not (self.joints.covers(t_ns) and self.joints.covers(a) and self.joints.covers(b)):
            newest = self.joints.stamps[-1] if self.joints.stamps else None
            if queue and (newest is None or b > newest):
                self._pending.append((t_ns, V_measured, interval))
                self._skip(Skip.WAITING, "waiting for the joint state of this pose", t_ns)
            else:
                self._skip(Skip.NO_JOINT_STATES, "no joint states around the estimate's instant", t_ns)
            return None
        q = self.joints.position(t_ns)
        source = self.qdot_source
        qdot = None
        if source in ("auto", "measured"):
            qdot = self.joints.velocity(t_ns)
            if qdot is None and source == "measured":
                self._skip(Skip.NO_VELOCITIES, "joint states carry no velocities (use qdot_source positions or auto)", t_ns)
                return None
            source = "measured" if qdot is not None else "positions"
        if qdot is None:
            qdot = (self.joints.position(b) - self.joints.position(a)) / ((b - a) * 1e-9)
        return self.evaluate(t_ns, q, qdot, V_measured, dt=(b - a) * 1e-9, qdot_source=source)

    def evaluate(self, t_ns: int, q, qdot, V_measured, dt: float, qdot_source: str) -> Comparison | None:
        """Build the comparison for one instant from q, q̇ and the measured twist.

        Returns None (``last_skip`` says why) when an output would not be finite or plausible
        (:func:`comparison_problem`): nothing non-finite or absurd is ever published.
        """
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        V_measured = np.asarray(V_measured, dtype=float)
        # outputs checked before anyone can publish them: the three twists here (NaN fails the
        # comparison too); ṗ and the per-joint shares follow from them and from the bounded q, q̇
        if not np.abs(V_measured).max() <= MAX_ABS_TWIST:
            return self._refuse(V_measured, None, None)
        T_base_ee, J_base = fk_and_jacobian_space(self.model, q)
        J_world = self._Ad_world_base @ J_base
        V_jac = J_world @ qdot
        error = V_measured - V_jac
        if not max(np.abs(V_jac).max(), np.abs(error).max()) <= MAX_ABS_TWIST:
            return self._refuse(V_measured, V_jac, error)
        self.last_skip = None
        return Comparison(
            stamp_ns=int(t_ns),
            dt=float(dt),
            V_measured_world=V_measured,
            V_jacobian_world=V_jac,
            error_world=error,
            q=q,
            qdot=qdot,
            straight_arm_distance=float(straight_arm_distance(q, self.model)),
            qdot_source=qdot_source,
            J_world=J_world,
            T_world_ee=self.T_world_base @ T_base_ee,
        )

    def _refuse(self, V_measured, V_jac, error) -> None:
        for name, value in (("measured twist", V_measured), ("Jacobian twist", V_jac), ("error twist", error)):
            if value is None:
                continue
            m = float(np.max(np.abs(value)))
            if not math.isfinite(m):
                problem = f"{name} is not finite"
                break
            if m > MAX_ABS_TWIST:
                problem = (f"{name} component {m:.3g} is beyond the plausible {MAX_ABS_TWIST:g} rad/s or m/s "
                           f"(MAX_ABS_TWIST)")
                break
        else:  # pragma: no cover - only called for a failed check
            problem = "implausible output"
        self._skip(Skip.IMPLAUSIBLE, f"comparison not published: {problem}")
        return None


class ClassroomComparator:
    """The handout's method, kept as a baseline: a fixed-period timer, the latest transform, a fixed
    dt, a forward difference times ``T_k⁻¹`` stamped at the tick, and the Jacobian at the latest
    joint state. Call :meth:`tick` from a timer of ``period_s``.
    """

    def __init__(self, model: RobotModel, period_s: float = 0.1, T_world_base: np.ndarray | None = None):
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        self.period_s = period_s
        self._inner = TwistComparator(model, "classroom", "auto", T_world_base)
        self._ticks = 0

    def set_world_base(self, T_world_base: np.ndarray) -> None:
        self._inner.set_world_base(T_world_base)

    @property
    def last_skip(self) -> NoComparison | None:
        """Why the last tick gave no comparison (None when it gave one)."""
        return self._inner.last_skip

    def tick(self, T_world_ee_latest: np.ndarray, q: np.ndarray, qdot: np.ndarray | None,
             stamp_ns: int) -> Comparison | None:
        """One timer tick with the latest pose and joint state; None on the first tick.

        The estimator is fed the *nominal* tick times (k · period), exactly as dividing by a fixed
        0.1 s does, whatever the real spacing of the poses was (pitfall 6).
        """
        self._inner.last_skip = None
        est = self._inner._estimator.push(self._ticks * self.period_s, T_world_ee_latest)
        self._ticks += 1
        if est is None:
            self._inner._skip(Skip.FIRST_TICK, "first classroom tick: no previous pose yet", stamp_ns)
            return None
        if qdot is None:
            qdot = np.zeros_like(np.asarray(q, dtype=float))
            source = "none"
        else:
            source = "measured"
        return self._inner.evaluate(stamp_ns, q, qdot, est.V_world, dt=self.period_s, qdot_source=source)
