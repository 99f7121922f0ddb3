"""Pre-flight checks of a dance: the one verdict that the commander node, ``xsarm-twist dance
--check``, ``xsarm-twist singularities`` and ``xsarm-twist demo`` all read.

:func:`check_dance_on_arm` is the only entry. It predicts the dance from the arm's joint positions
through the arm's servo ramp (:func:`~xsarm_twist.core.dance.prediction.predict_trajectory`; with
the xs_sdk goal truncation also without it, since a simulator may not truncate) and returns a
:class:`Verdict`: every :class:`Violation` (a joint within the margin of a limit, a command above
a velocity limit, the arm closer to the straight-arm singularity than the threshold), the closest
straight-arm approach, and the prediction. :meth:`Verdict.raise_if_refused` turns a refusal into a
:class:`DanceRefused` that lists every violation. The margin and the threshold default to the
contract's (:data:`xsarm_twist.core.contract.LIMIT_MARGIN_RAD`,
:data:`xsarm_twist.core.contract.SINGULARITY_THRESHOLD_RAD`); the servo ramp of a check made
without an arm to ask is :func:`default_servo` (xs_sdk's time profile, 300 ms, as in
``config/modes_velocity.yaml``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from xsarm_twist.core.contract import (
    LIMIT_MARGIN_RAD,
    PATH_ERROR_LIMIT_M,
    PITCH_ERROR_LIMIT_RAD,
    SINGULARITY_THRESHOLD_RAD,
    WORKSPACE_FLOOR_M,
)
from xsarm_twist.core.dance.model import Dance, DanceError
from xsarm_twist.core.dance.prediction import Approach, Prediction, _measure_all, predict_trajectory
from xsarm_twist.core.safety import ServoRamp

__all__ = ["DEFAULT_PROFILE_ACCELERATION_MS", "DanceRefused", "Verdict", "Violation", "check_dance_on_arm",
           "check_prediction", "default_servo"]

#: Profile_Acceleration [ms] of the time profile a check assumes when no arm reports one: the
#: xs_sdk default, which ``config/modes_velocity.yaml`` sets too.
DEFAULT_PROFILE_ACCELERATION_MS = 300


def default_servo(profile_acceleration_ms: int | None = None) -> ServoRamp:
    """The servo ramp of an xs_sdk arm in a time profile (goal truncation and velocity limit
    included) with the given Profile_Acceleration [ms] (None: :data:`DEFAULT_PROFILE_ACCELERATION_MS`).

    Raises:
        ValueError: a Profile_Acceleration outside the register's range.
    """
    pa = DEFAULT_PROFILE_ACCELERATION_MS if profile_acceleration_ms is None else int(profile_acceleration_ms)
    return ServoRamp.xs_sdk("time", pa)


@dataclass(frozen=True)
class Violation:
    """One episode in which a predicted dance breaks a rule.

    Attributes:
        kind: ``"lower"``, ``"upper"`` (position within ``margin`` of or beyond a limit),
            ``"velocity"`` (|command| above vmax), ``"singularity"`` (measure below threshold),
            and for twist segments ``"workspace"`` (the gripper point below the floor),
            ``"path"`` (point path error above its limit [m]) or ``"pitch"`` (pitch error [rad]).
        joint: The joint's name; None for the others.
        t: First sample in violation [s since the dance started].
        t_end: Last sample in violation [s].
        segment_index: Segment active at ``t`` (-1: after the end, while the servos ramp down).
        segment_name: Its name.
        t_worst: When the violation is worst [s].
        value: The worst value: position [rad], velocity [rad/s] or measure.
        bound: What it was compared with: limit ∓ margin [rad], vmax [rad/s], or the threshold.
        excess: How far beyond the bound at worst, > 0, in the unit of ``value``.
        message: One readable sentence.
    """

    kind: str
    joint: str | None
    t: float
    t_end: float
    segment_index: int
    segment_name: str
    t_worst: float
    value: float
    bound: float
    excess: float
    message: str


def _episodes(mask: np.ndarray) -> list[tuple[int, int]]:
    """Return (first, last) sample indices of each run of True in a boolean array."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def check_prediction(prediction: Prediction, margin: float = LIMIT_MARGIN_RAD,
                     singularity_measure: Callable[[np.ndarray], float] | None = None,
                     singularity_threshold: float = SINGULARITY_THRESHOLD_RAD,
                     height: Callable[[np.ndarray], float] | None = None,
                     ) -> list[Violation]:
    """List every rule a predicted motion breaks.

    Rules: each joint stays within ``[lower + margin, upper − margin]`` (a joint that starts
    inside a margin, e.g. an arm resting in its cradle, may stay there or move inward but not
    go further out than its start, which is what the safety filter allows); each commanded
    |velocity| stays <= vmax; the singularity measure (if given) stays >= the threshold. The
    motion is checked at the prediction's samples (step <= ``dt`` of the prediction); at
    dt = 2 ms and |q̇| <= π rad/s a joint moves <= 6.3 mrad between samples, so a threshold or
    margin larger than that cannot be crossed unseen. The prediction's ``variants`` are checked
    too when the main prediction breaks no rule.

    Args:
        prediction: A prediction made with ``lower``, ``upper`` and ``vmax``.
        margin: Distance to keep from each position limit [rad], finite and >= 0.
        singularity_measure: Maps joint positions (n,) [rad] to a distance-like measure that is
            0 at a singularity, or None to skip that rule.
        singularity_threshold: Smallest accepted measure (its units).
        height: Maps joint positions (n,) [rad] to the gripper point's height in world [m], or
            None: then the twist rules (floor :data:`WORKSPACE_FLOOR_M`, path error
            :data:`PATH_ERROR_LIMIT_M`, pitch error :data:`PITCH_ERROR_LIMIT_RAD`) are skipped.
            They apply during twist segments only.

        Either function may also have a method ``many`` that maps (N, n) to (N,) in one call
        (the same floats as row by row); it is then used instead of calling it per sample.

    Returns:
        The violations in time order; empty if the motion breaks no rule.

    Raises:
        ValueError: a prediction without limits, a bad margin, a non-finite measure.
    """
    p = prediction
    if p.lower is None or p.upper is None or p.vmax is None:
        raise ValueError("check_prediction needs a prediction made with lower, upper and vmax")
    margin = float(margin)
    if not (math.isfinite(margin) and margin >= 0.0):
        raise ValueError(f"margin must be >= 0 [rad], got {margin}")
    out: list[Violation] = []

    def add(kind: str, joint: str | None, values: np.ndarray, excess: np.ndarray, bound: float,
            what: str, unit: str, times: np.ndarray | None = None, segments: np.ndarray | None = None,
            place: Callable[[int], str] | None = None) -> None:
        times = p.t if times is None else times
        segments = p.segment if segments is None else segments
        for first, last in _episodes(excess > 0.0):
            k = first + int(np.argmax(excess[first:last + 1]))
            i = int(segments[first])
            name = p.segment_name(i)
            where = f"in segment {i} '{name}'" if i >= 0 else "after the end (servo ramp-down)"
            t0, t1, tw = float(times[first]), float(times[last]), float(times[k])
            value, worst = float(values[k]), float(excess[k])
            u = f" {unit}" if unit else ""
            at = "" if place is None else f", {place(k)}"
            message = (f"{what} from t={t0:.3f} s to t={t1:.3f} s, starting {where}; worst "
                       f"{value:.4f}{u} at t={tw:.3f} s{at} ({worst:.4f}{u} too far)")
            out.append(Violation(kind, joint, t0, t1, i, name, tw, value, bound, worst, message))

    for j, joint in enumerate(p.joints):
        q = p.q[:, j]
        q_start = float(q[0])
        # A joint that starts inside the margin may stay there but not go further out.
        lo = min(p.lower[j] + margin, q_start)
        hi = max(p.upper[j] - margin, q_start)
        bound = (f"its start {lo:.4f} rad (already within margin {margin:g} of its lower limit "
                 f"{p.lower[j]:.4f} rad)" if lo == q_start and q_start < p.lower[j] + margin
                 else f"its lower limit {p.lower[j]:.4f} rad + margin {margin:g} = {lo:.4f} rad")
        add("lower", joint, q, lo - q, lo, f"{joint} would go below {bound}", "rad")
        bound = (f"its start {hi:.4f} rad (already within margin {margin:g} of its upper limit "
                 f"{p.upper[j]:.4f} rad)" if hi == q_start and q_start > p.upper[j] - margin
                 else f"its upper limit {p.upper[j]:.4f} rad - margin {margin:g} = {hi:.4f} rad")
        add("upper", joint, q, q - hi, hi, f"{joint} would go above {bound}", "rad")
        u = p.qdot_cmd[:, j]
        vm = float(p.vmax[j])
        add("velocity", joint, u, np.abs(u) - vm, vm, f"{joint} would be commanded faster than "
            f"its velocity limit {vm:.4f} rad/s", "rad/s")
    if singularity_measure is not None:
        thr = float(singularity_threshold)
        m = _measure_all(singularity_measure, p.q)
        add("singularity", None, m, thr - m, thr, "the arm would come closer to the singularity "
            f"than the threshold {thr:g} of its measure", "")
    if height is not None and p.twist_ticks:
        twist_seg = np.array([s.is_twist for s in p.dance.segments])
        in_twist = (p.segment >= 0) & twist_seg[np.maximum(p.segment, 0)]
        z = np.full(len(p.q), np.inf)
        if np.any(in_twist):
            z[in_twist] = _measure_all(height, p.q[in_twist])

        def sample_place(k: int) -> str:
            return "q = (" + ", ".join(f"{v:.3f}" for v in p.q[k]) + ") rad"

        add("workspace", None, z, WORKSPACE_FLOOR_M - z, WORKSPACE_FLOOR_M, "the gripper point "
            f"would go below the workspace floor z = {WORKSPACE_FLOOR_M:g} m", "m", place=sample_place)
        ticks = p.twist_ticks
        tt = np.array([tk.t for tk in ticks])
        ts = np.array([tk.segment_index for tk in ticks])
        e_p = np.array([tk.twist.position_error_m for tk in ticks])
        e_th = np.array([abs(tk.twist.pitch_error_rad) for tk in ticks])

        def tick_place(k: int) -> str:
            x = ticks[k].twist.x_reference
            return f"reference point ({x[0]:.4f}, {x[1]:.4f}, {x[2]:.4f}) m in world"

        add("path", None, e_p, e_p - PATH_ERROR_LIMIT_M, PATH_ERROR_LIMIT_M, "the gripper point "
            f"would leave its path by more than {PATH_ERROR_LIMIT_M:g} m (outside what the arm can "
            "reach or follow)", "m", tt, ts, tick_place)
        add("pitch", None, e_th, e_th - PITCH_ERROR_LIMIT_RAD, PITCH_ERROR_LIMIT_RAD, "the gripper "
            f"pitch would leave its path by more than {PITCH_ERROR_LIMIT_RAD:g} rad", "rad", tt, ts,
            tick_place)
    if not out:
        for variant in p.variants:
            for v in check_prediction(variant, margin, singularity_measure, singularity_threshold,
                                      height):
                out.append(Violation(v.kind, v.joint, v.t, v.t_end, v.segment_index, v.segment_name,
                                     v.t_worst, v.value, v.bound, v.excess,
                                     v.message + " (servo without goal truncation)"))
    out.sort(key=lambda v: (v.t, v.kind))
    return out


def _predict_all(dance: Dance, q0: Any, lower: Any, upper: Any, vmax: Any, dt: float,
                 accel_time_s: float, servo: ServoRamp | None, model: Any = None,
                 compensate_servo: bool = True) -> Prediction:
    """The prediction, with the untruncated servo as a variant when the servo truncates goals
    (the arm may be a simulator that does not; truncation can add distance on a reversal)."""
    main = predict_trajectory(dance, q0, lower, upper, vmax, dt, accel_time_s, servo, model=model,
                              compensate_servo=compensate_servo)
    if main.servo is None or main.servo.velocity_resolution is None:
        return main
    plain = predict_trajectory(dance, q0, lower, upper, vmax, dt, 0.0, main.servo, quantize=False,
                               model=model, compensate_servo=compensate_servo)
    return dataclasses.replace(main, variants=(plain,))


class _ConfigurationMeasure:
    """A measure of joint positions that takes one q (n,) -> float or many (N, n) -> (N,).

    ``f`` must accept both shapes and treat rows independently (numpy elementwise maths), so
    that the rows of a batch are the same floats as the rows one at a time.
    """

    def __init__(self, f: Callable[[np.ndarray], Any]) -> None:
        self._f = f

    def __call__(self, q: np.ndarray) -> float:
        return float(self._f(np.asarray(q, dtype=float)))

    def many(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self._f(np.asarray(q, dtype=float)), dtype=float).reshape(len(q))


class DanceRefused(DanceError):
    """A dance would break a limit from the given start; ``violations`` lists how.

    Attributes:
        violations: The :class:`Violation` list.
        prediction: The :class:`Prediction` they were found in.
    """

    def __init__(self, message: str, violations: list[Violation], prediction: Prediction,
                 source: str | None = None) -> None:
        super().__init__(message, source)
        self.violations = violations
        self.prediction = prediction


@dataclass(frozen=True, eq=False)
class Verdict:
    """What the pre-flight check says about one dance from one start on one arm.

    Attributes:
        dance: The dance, in the model's joint order.
        prediction: The predicted motion (model joint order), with its variants.
        violations: Every rule the motion breaks, in time order; empty if accepted.
        closest_straight_arm: Where the prediction or one of its variants comes closest to the
            straight arm; ``distance`` [rad] (:func:`xsarm_twist.core.kinematics.straight_arm_distance`).
        margin: The limit margin used [rad].
        singularity_threshold: The straight-arm threshold used [rad].
    """

    dance: Dance
    prediction: Prediction
    violations: tuple[Violation, ...]
    closest_straight_arm: Approach
    margin: float
    singularity_threshold: float

    @property
    def accepted(self) -> bool:
        """True if the dance breaks no rule."""
        return not self.violations

    @property
    def message(self) -> str:
        """The refusal: a first line naming the file, the dance and the start, then one line per
        violation; empty if accepted."""
        if self.accepted:
            return ""
        q0_text = ", ".join(f"{n}={v:.4f}" for n, v in zip(self.dance.joints, self.prediction.q[0]))
        lines = [f"{self.dance.source}: dance '{self.dance.name}' refused from q0 = [{q0_text}] rad: "
                 f"{len(self.violations)} violation(s):"]
        lines += [f"  - {v.message}" for v in self.violations]
        return "\n".join(lines)

    def raise_if_refused(self) -> Prediction:
        """Return the prediction of an accepted dance.

        Raises:
            DanceRefused: the dance breaks a rule; the message lists every violation.
        """
        if self.violations:
            raise DanceRefused(self.message, list(self.violations), self.prediction, self.dance.source)
        return self.prediction


def check_dance_on_arm(dance: Dance, model: Any, q0: Any, *, margin: float = LIMIT_MARGIN_RAD,
                       servo: ServoRamp | None = None,
                       singularity_threshold: float = SINGULARITY_THRESHOLD_RAD,
                       dt: float = 0.002, compensate_servo: bool = True) -> Verdict:
    """The pre-flight check of a dance on a PX100-like arm; the only one there is.

    Predicts the dance from ``q0`` as the commander plays it through ``servo`` (with a goal
    truncation also without it) and lists every way the motion would come within ``margin`` of a
    joint limit, command more than a velocity limit, or come closer to the straight-arm
    singularity than ``singularity_threshold`` (see :func:`check_prediction`).

    Args:
        dance: The dance; reordered to ``model.joint_names`` (joints it does not name command 0).
        model: The robot model (:class:`xsarm_twist.core.model.RobotModel`): joint names, limits,
            velocity limits and the geometry of the straight arm.
        q0: Joint positions at the start [rad], in ``model.joint_names`` order.
        margin: Distance kept from every limit [rad], finite and >= 0.
        servo: The arm's velocity-mode ramp (as the arm reports it, or :func:`default_servo`),
            or None for servos that follow each command at once.
        singularity_threshold: Smallest accepted straight-arm distance [rad].
        dt: Largest prediction step [s].
        compensate_servo: Whether the commander compensates ``servo`` in twist segments (see
            :class:`~xsarm_twist.core.dance.player.DancePlayer`).

    Returns:
        The :class:`Verdict`; call :meth:`Verdict.raise_if_refused` to refuse.

    Raises:
        ValueError: bad arguments (shapes, margin, dt).
        DanceError: the dance names a joint the model does not have, or an expression cannot be
            evaluated.
    """
    from xsarm_twist.core.kinematics import straight_arm_distance

    names = tuple(model.joint_names)
    ordered = dance.reordered(names)
    lower = np.asarray(model.lower, dtype=float)
    upper = np.asarray(model.upper, dtype=float)
    vmax = np.asarray(model.velocity_limits, dtype=float)
    prediction = _predict_all(ordered, q0, lower, upper, vmax, dt, 0.0, servo,
                              model if ordered.has_twist else None, compensate_servo)

    measure = _ConfigurationMeasure(lambda q: straight_arm_distance(q, model))

    threshold = float(singularity_threshold)
    if not (math.isfinite(threshold) and threshold >= 0.0):
        raise ValueError(f"singularity_threshold must be >= 0 [rad], got {threshold}")
    height = None
    if ordered.has_twist:
        from xsarm_twist.core.kinematics import fk_and_jacobian_space

        # the z of task_pose (ee_gripper_link origin in world), for one q or a batch
        height = _ConfigurationMeasure(
            lambda q: (model.T_world_base @ fk_and_jacobian_space(model, q)[0])[..., 2, 3])
    violations = check_prediction(prediction, margin, measure, threshold, height)
    # the closest over the variants too: the arm may follow any of them, and the check guards all
    closest = min((p.measure_approach(measure) for p in (prediction, *prediction.variants)),
                  key=lambda a: a.distance)
    return Verdict(ordered, prediction, tuple(violations), closest, float(margin), threshold)
