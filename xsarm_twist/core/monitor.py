"""The twist monitor without ROS: one object that the live node and the offline replay both drive.

:class:`TwistMonitor` owns everything between the inputs and the comparisons:

- the TF graph (:class:`~xsarm_twist.core.tf_graph.TfGraph`) with the arm's own tree fixed from its
  URDF, so no other publisher's edge (static or moving, first or not) can re-parent one of its frames;
- ``world ← base`` read from the graph (static transforms, or the first pose that finds it) and
  handed to the comparator, rather than assumed to be identity;
- the event-driven comparator (:class:`~xsarm_twist.core.comparison.TwistComparator`), fed by the
  graph's watch of ``world ← ee``: one comparison per new sample of the chain;
- or, with ``estimator="classroom_timer"``, the handout's timer state: the latest two joint states (for
  the secant when they carry no velocities) and a
  :class:`~xsarm_twist.core.comparison.ClassroomComparator` that :meth:`TwistMonitor.tick` drives.

Inputs are joint states already mapped to the model's joint order, lists of
:class:`~xsarm_twist.core.tf_graph.TransformItem` and clock ticks; each call also takes the
receiver's clock ``now_ns`` (the node's clock live, the log time offline), which only times out TF
frames that are no longer updated and stamps the classroom ticks. Each call returns a
:class:`MonitorStep`: the comparisons it completed, and a typed
:class:`~xsarm_twist.core.comparison.NoComparison` for every input that gave none. The caller
publishes or collects the comparisons and decides what to say about the rest; nothing here logs.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from xsarm_twist.core import contract
from xsarm_twist.core.comparison import (
    DEFAULT_QDOT_SOURCE,
    ClassroomComparator,
    Comparison,
    NoComparison,
    Skip,
    TwistComparator,
)
from xsarm_twist.core.estimators import ESTIMATORS
from xsarm_twist.core.model import RobotModel
from xsarm_twist.core.tf_graph import TfError, TfGraph, TransformItem
from xsarm_twist.core.urdf import Urdf, UrdfError
from xsarm_twist.resources import data_path

#: The robot's default name; its frames are ``<robot>/...``.
DEFAULT_ROBOT = contract.DEFAULT_ROBOT
#: The fixed frame the twists are expressed in (the model's).
WORLD_FRAME = contract.WORLD_FRAME
#: The estimator the monitor uses unless told otherwise.
DEFAULT_ESTIMATOR = "log_midpoint"
#: The handout's whole node: the ``classroom`` formula on a timer, latest transform, fixed dt.
CLASSROOM_TIMER = "classroom_timer"
#: Every method the monitor runs: the event-driven estimators (one comparison per new TF sample,
#: ``classroom`` among them) and the handout's timer method.
MONITOR_ESTIMATORS = (*ESTIMATORS, CLASSROOM_TIMER)
#: The classroom method's timer period and fixed dt [s] (the handout's 10 Hz).
CLASSROOM_PERIOD_S = 0.1
#: A joint state older than this when a pose arrives means the data is stale [s].
STALE_S = 0.5
#: Without a joint state for this long the monitor says so, at most once per this period [s].
NO_JOINT_STATES_WARN_S = 5.0
#: The URDF frames are named with this prefix; a robot_name other than it renames them.
_URDF_PREFIX = "px100/"


def ee_frame_of(robot: str = DEFAULT_ROBOT) -> str:
    """The end-effector frame of robot ``robot`` (the handout's ``ee_gripper_link``)."""
    return contract.ee_frame(robot)


def base_frame_of(robot: str = DEFAULT_ROBOT) -> str:
    """The base frame of robot ``robot``."""
    return contract.base_frame(robot)


def arm_chain_parents(robot: str, base_frame: str, ee_frame: str) -> dict[str, str]:
    """``{child: parent}`` of every link on the arm's own chain base → ee, from the PX100 URDF.

    These edges come from the arm's URDF (fixed and moving joints alike); the monitor's TF graph
    refuses a static transform that would give one of these frames another parent (a latched
    ``/tf_static`` ``world -> ee`` shortcut), whichever arrives first. Frames named
    ``<robot>/...`` are looked up as ``px100/...``. Returns {} when the frames are not the URDF's.
    """
    prefix = f"{robot}/"

    def to_urdf(frame: str) -> str:
        return _URDF_PREFIX + frame[len(prefix):] if frame.startswith(prefix) else frame

    def from_urdf(frame: str) -> str:
        return prefix + frame[len(_URDF_PREFIX):] if frame.startswith(_URDF_PREFIX) else frame

    try:
        chain = Urdf.from_file(data_path("urdf", "px100.urdf")).chain(to_urdf(base_frame), to_urdf(ee_frame))
    except (UrdfError, OSError):
        return {}
    return {from_urdf(j.child): from_urdf(j.parent) for j in chain}


def arm_tree_parents(robot: str = DEFAULT_ROBOT) -> dict[str, str]:
    """``{child: parent}`` of every edge of the arm's URDF tree, ``world -> <robot>/base_link`` included.

    The monitor's TF graph keeps these frames under these parents whatever else is published
    (:class:`~xsarm_twist.core.tf_graph.TfGraph` ``fixed_parents``): a motion-capture
    ``world -> <robot>/ee_gripper_link`` or an ``evil -> <robot>/fingers_link`` is refused, static
    or moving, whichever arrives first. Frames named ``px100/...`` in the URDF are renamed
    ``<robot>/...``. Returns {} when the URDF cannot be read.
    """
    def from_urdf(frame: str) -> str:
        return f"{robot}/" + frame[len(_URDF_PREFIX):] if frame.startswith(_URDF_PREFIX) else frame

    try:
        urdf = Urdf.from_file(data_path("urdf", "px100.urdf"))
    except (UrdfError, OSError):
        return {}
    return {from_urdf(j.child): from_urdf(j.parent) for j in urdf.joints.values()}


@dataclass(frozen=True)
class JointSample:
    """A joint state mapped to a model's joint order by name.

    Attributes:
        stamp_ns: Header stamp [ns].
        q: Positions [rad], shape (n,), in the model's order.
        qdot: Velocities [rad/s], shape (n,), or None when the message carries none (the
            Interbotix simulator leaves the field empty).
        missing: Names asked for but absent from the message.
    """

    stamp_ns: int
    q: np.ndarray
    qdot: np.ndarray | None
    missing: tuple[str, ...] = ()


class JointStateSilence:
    """When to say that no joint states arrive: from the start, or since the last one.

    The monitor compares nothing without joint states, so silence on them is silence on
    ``/vel_err``; this tells the node when to say why, on the receiver's clock ``now_ns``: once the
    silence reaches ``warn_after_s``, and then at most once per ``warn_after_s``. A clock that is not
    running yet (0, sim time before ``/clock``) counts nothing, and a clock that jumps back (a sim
    clock taking over) starts the count again from there.

    Args:
        start_ns: The receiver's clock when listening began [ns]; None or 0: at the first check.
        warn_after_s: Silence worth a warning, and the shortest time between two [s]; 0 = never warn.

    Raises:
        ValueError: ``warn_after_s`` negative or not finite.

    Example:
        >>> w = JointStateSilence(1_000_000_000, 5.0)
        >>> w.due(5_000_000_000), w.due(6_000_000_000), w.due(7_000_000_000)
        (None, 5.0, None)
        >>> w.joint_state(8_000_000_000); w.due(12_000_000_000)
    """

    def __init__(self, start_ns: int | None, warn_after_s: float = NO_JOINT_STATES_WARN_S):
        warn_after_s = float(warn_after_s)
        if not (np.isfinite(warn_after_s) and warn_after_s >= 0):
            raise ValueError(f"warn_after_s must be finite and >= 0 [s], got {warn_after_s!r}")
        self._warn_ns = int(round(warn_after_s * 1e9))
        self._since_ns: int | None = int(start_ns) if start_ns else None
        self._last_warned_ns: int | None = None
        #: Whether any joint state has arrived.
        self.seen = False

    def joint_state(self, now_ns: int) -> None:
        """A joint state arrived at ``now_ns``."""
        self._since_ns = int(now_ns)
        self.seen = True
        self._last_warned_ns = None

    def due(self, now_ns: int) -> float | None:
        """The silence to report at ``now_ns`` [s], or None (not long enough, or said recently)."""
        now_ns = int(now_ns)
        if self._warn_ns == 0 or now_ns <= 0:
            return None
        if self._since_ns is None or now_ns < self._since_ns:
            self._since_ns, self._last_warned_ns = now_ns, None
            return None
        silent_ns = now_ns - self._since_ns
        if silent_ns < self._warn_ns:
            return None
        if self._last_warned_ns is not None and now_ns - self._last_warned_ns < self._warn_ns:
            return None
        self._last_warned_ns = now_ns
        return silent_ns * 1e-9


@dataclass
class MonitorStep:
    """What one input to :class:`TwistMonitor` produced.

    Attributes:
        comparisons: Comparisons completed by this input, in the order they were completed.
        skips: One entry per pose, joint state or tick of this input that gave no comparison.
        tf_rejected: Why transforms of this input were not stored (the graph's own sentences).
        world_base_found: True when this input made ``world ← base`` known for the first time.
    """

    comparisons: list[Comparison] = field(default_factory=list)
    skips: list[NoComparison] = field(default_factory=list)
    tf_rejected: list[str] = field(default_factory=list)
    world_base_found: bool = False


class TwistMonitor:
    """The monitor's whole computation: TF in, joint states in, clock ticks in, comparisons out.

    Args:
        model: The arm.
        estimator: One of :data:`MONITOR_ESTIMATORS`: an event-driven estimator of
            :data:`xsarm_twist.core.estimators.ESTIMATORS` (``classroom`` is the handout's formula on
            every TF sample), or ``classroom_timer``, the handout's timer method (drive it with
            :meth:`tick` every ``classroom_period_s``).
        qdot_source: ``positions``, ``measured`` or ``auto`` (see :mod:`xsarm_twist.core.comparison`).
        robot: The robot's name; it names the default frames and the fixed chain.
        world_frame: The frame twists are expressed in.
        ee_frame: The end effector; default ``<robot>/ee_gripper_link``.
        base_frame: The arm's base; default ``<robot>/base_link``.
        classroom_period_s: The classroom timer's period and fixed dt [s].
        stale_s: A pose whose newest joint state is older than this [s] is reported as stale.

    Raises:
        ValueError: An unknown estimator or qdot source, or a period that is not > 0.
    """

    def __init__(
        self,
        model: RobotModel,
        estimator: str = DEFAULT_ESTIMATOR,
        qdot_source: str = DEFAULT_QDOT_SOURCE,
        *,
        robot: str = DEFAULT_ROBOT,
        world_frame: str = WORLD_FRAME,
        ee_frame: str | None = None,
        base_frame: str | None = None,
        classroom_period_s: float = CLASSROOM_PERIOD_S,
        stale_s: float = STALE_S,
    ):
        if estimator not in MONITOR_ESTIMATORS:
            raise ValueError(f"estimator must be one of {MONITOR_ESTIMATORS}, got {estimator!r}")
        self.model = model
        self.estimator = estimator
        self.world_frame = world_frame
        self.ee_frame = ee_frame or ee_frame_of(robot)
        self.base_frame = base_frame or base_frame_of(robot)
        self.stale_ns = int(round(float(stale_s) * 1e9))
        self._now_ns = 0
        # the clock only times out frames that are no longer updated (TfGraph expire_s)
        self.tf = TfGraph(fixed_parents=self._arm_parents(robot),
                          clock=lambda: self._now_ns)
        #: ``T_world_base`` once read from TF (4×4), else None (the comparator then uses the model's).
        self.T_world_base: np.ndarray | None = None
        #: True in the handout's timer mode (drive it with :meth:`tick`).
        self.classroom = estimator == CLASSROOM_TIMER
        self.comparator: TwistComparator | ClassroomComparator
        self._step: MonitorStep | None = None
        if self.classroom:
            self.comparator = ClassroomComparator(model, classroom_period_s)
            self.latest_state: JointSample | None = None
            self.previous_state: JointSample | None = None
        else:
            self.comparator = TwistComparator(model, estimator, qdot_source)
            self.tf.watch(self.world_frame, self.ee_frame, self._on_pose)

    def _arm_parents(self, robot: str) -> dict[str, str]:
        """The arm's URDF tree when the monitor watches its frames, else the chain it watches.

        The URDF hangs the arm under ``world``; a monitor told another world frame (``map``, say)
        leaves the base's parent free, so that ``map -> <robot>/base_link`` can carry it."""
        tree = arm_tree_parents(robot)
        if self.world_frame != WORLD_FRAME:
            tree = {child: parent for child, parent in tree.items() if parent != WORLD_FRAME}
        if self.ee_frame in tree and self.base_frame in tree:
            return tree
        return arm_chain_parents(robot, self.base_frame, self.ee_frame)

    # ------------------------------------------------------------------ inputs
    def add_joint_state(self, state: JointSample, now_ns: int) -> MonitorStep:
        """Feed one joint state (model order); returns the comparisons it completed."""
        step = self._begin(now_ns)
        if self.classroom:
            if self.latest_state is None or state.stamp_ns > self.latest_state.stamp_ns:
                self.previous_state, self.latest_state = self.latest_state, state
            return step
        step.comparisons.extend(self.comparator.add_joint_state(state.stamp_ns, state.q, state.qdot))
        if self.comparator.last_skip is not None:
            step.skips.append(self.comparator.last_skip)
        return step

    def add_tf(self, items: Iterable[TransformItem], now_ns: int, static: bool = False) -> MonitorStep:
        """Feed one TF message's transforms (``static`` for ``/tf_static``).

        Each new sample of ``world ← ee`` that the message completes goes through the comparator.
        """
        step = self._begin(now_ns)
        try:
            self.tf.set_transforms(items, static=static)
        finally:
            step.tf_rejected.extend(self.tf.rejected)
            self.tf.rejected.clear()
        if static:
            self._update_world_base(step)
        return step

    def tick(self, now_ns: int) -> MonitorStep:
        """One classroom timer tick at ``now_ns``: the latest transform and the latest joint state.

        Raises:
            RuntimeError: The monitor is not in classroom mode.
        """
        if not self.classroom:
            raise RuntimeError("tick() drives the classroom_timer method only")
        step = self._begin(now_ns)
        s = self.latest_state
        if s is None:
            step.skips.append(NoComparison(Skip.NO_JOINT_STATE, "classroom: no joint state yet", int(now_ns)))
            return step
        try:
            T = self.tf.lookup(self.world_frame, self.ee_frame)  # the latest transform, as in the handout
        except TfError as exc:
            step.skips.append(NoComparison(Skip.NO_TRANSFORM, f"classroom: no transform yet: {exc}", int(now_ns)))
            return step
        qdot = s.qdot
        if qdot is None and self.previous_state is not None:
            p = self.previous_state
            qdot = (s.q - p.q) / ((s.stamp_ns - p.stamp_ns) * 1e-9)
        c = self.comparator.tick(T, s.q, qdot, int(now_ns))
        if c is not None:
            step.comparisons.append(c)
        elif self.comparator.last_skip is not None:
            step.skips.append(self.comparator.last_skip)
        return step

    # ------------------------------------------------------------------ inside
    def _begin(self, now_ns: int) -> MonitorStep:
        self._now_ns = int(now_ns)
        self._step = MonitorStep()
        return self._step

    def _update_world_base(self, step: MonitorStep) -> None:
        try:
            T = self.tf.lookup(self.world_frame, self.base_frame)
        except TfError:
            return
        self.comparator.set_world_base(T)
        if self.T_world_base is None:
            step.world_base_found = True
        self.T_world_base = T

    def _on_pose(self, stamp_ns: int, T_world_ee: np.ndarray) -> None:
        """The graph's watch: a new sample of ``world ← ee`` (called inside :meth:`add_tf`)."""
        step = self._step
        if self.T_world_base is None:
            self._update_world_base(step)
        try:
            c = self.comparator.add_pose(stamp_ns, T_world_ee)
        except Exception as exc:  # noqa: BLE001 - one bad sample must not stop the rest of the message
            step.skips.append(NoComparison(Skip.ERROR, f"{type(exc).__name__}: {exc}", int(stamp_ns)))
            return
        if c is not None:
            step.comparisons.append(c)
            return
        skip = self.comparator.last_skip
        joints = self.comparator.joints.stamps
        if joints and stamp_ns - joints[-1] > self.stale_ns:
            age = (stamp_ns - joints[-1]) * 1e-9
            skip = NoComparison(Skip.STALE_JOINTS, f"joint states are {age:.2f} s older than TF: stale data",
                                int(stamp_ns))
        if skip is not None:
            step.skips.append(skip)
