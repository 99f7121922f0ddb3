"""Predicting the motion a dance produces: what the commander sends and what the servos do with it.

:func:`predict_trajectory` evaluates a dance at the commander's ticks, holds each command for a
period, saturates it at the velocity limits as the safety filter does, and integrates it through
the simulator's own servo model with the arm's velocity ramp. The :class:`Prediction` it returns
reports the closest approaches (:class:`Approach`) to the joint limits and to any measure of the
configuration; :mod:`xsarm_twist.core.dance.checks` turns it into a verdict.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from xsarm_twist.core.dance.model import Dance, command_times
from xsarm_twist.core.dance.player import DancePlayer
from xsarm_twist.core.dance.streaming import ChunkedStates, TickRecord, TwistTickLog
from xsarm_twist.core.safety import ServoRamp

__all__ = ["Approach", "Prediction", "predict_trajectory"]


class Approach(NamedTuple):
    """The closest a predicted motion comes to something.

    Attributes:
        distance: The smallest distance (or measure) reached; negative if beyond a limit.
        t: When [s since the dance started].
        segment_index: The segment active then, -1 after the end.
        q: Joint positions then [rad], shape (n,).
    """

    distance: float
    t: float
    segment_index: int
    q: np.ndarray


@dataclass(frozen=True, eq=False)
class Prediction:
    """The motion a dance is predicted to produce; arrays are (N, ...) with one row per sample.

    Attributes:
        dance: The dance.
        t: Sample times [s since the dance started], shape (N,), increasing; they include every
            segment boundary and the end.
        q: Predicted joint positions [rad], shape (N, n), in ``dance.joints`` order.
        qdot: Predicted actual joint velocities [rad/s], shape (N, n): the command limited to
            ``vmax`` and passed through the servo ramp model (right-continuous at boundaries).
        qdot_cmd: Commanded velocities [rad/s], shape (N, n), as the dance gives them.
        segment: Index of the active segment per sample, shape (N,); -1 at and after the end
            (with a ramp model the prediction continues while the servos come to rest).
        lower, upper: Joint position limits [rad], shape (n,), or None.
        vmax: Joint velocity limits [rad/s], shape (n,), or None.
        accel_time_s: The servo ramp's duration for a step from rest to 1 rad/s [s]; 0 for none.
        servo: The servo ramp the prediction was made with, or None (no ramp).
        variants: Further predictions of the same dance from the same start with other servo
            details (e.g. without the goal truncation), checked too; see
            :func:`xsarm_twist.core.dance.check_dance_on_arm`.
        twist_ticks: The ticks of twist segments (tick, time, segment, command, and the tracker's
            reference pose and path error), in time order, stored compactly
            (:class:`~xsarm_twist.core.dance.streaming.TwistTickLog`); empty for a dance of joint
            segments.
    """

    dance: Dance
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qdot_cmd: np.ndarray
    segment: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    vmax: np.ndarray | None = None
    accel_time_s: float = 0.0
    servo: ServoRamp | None = None
    variants: tuple[Prediction, ...] = ()
    twist_ticks: Sequence[TickRecord] = ()

    @property
    def joints(self) -> tuple[str, ...]:
        return self.dance.joints

    def segment_name(self, index: int) -> str:
        """Name of segment ``index``; ``"after the end"`` for -1."""
        return self.dance.segments[index].name if index >= 0 else "after the end"

    def q_at(self, t: float) -> np.ndarray:
        """Return the predicted joint positions [rad], shape (n,), at time ``t`` [s], linearly
        interpolated (held at the ends)."""
        return np.array([np.interp(t, self.t, self.q[:, j]) for j in range(self.q.shape[1])])

    @property
    def end_q(self) -> np.ndarray:
        """The predicted rest pose after the dance [rad], shape (n,)."""
        return self.q[-1].copy()

    def deviation(self, t: float, q: Any) -> np.ndarray:
        """Return |q − predicted q(t)| per joint [rad], the smallest over this prediction and its
        variants (the arm matches one of them)."""
        q = np.asarray(q, dtype=float)
        return np.min([np.abs(q - p.q_at(t)) for p in (self, *self.variants)], axis=0)

    def _approach(self, values: np.ndarray) -> Approach:
        k = int(np.argmin(values))
        return Approach(float(values[k]), float(self.t[k]), int(self.segment[k]),
                        self.q[k].copy())

    def limit_clearance(self) -> dict[str, tuple[Approach, Approach]]:
        """Return, per joint, the closest approach to its lower and to its upper limit [rad].

        Raises:
            ValueError: the prediction was made without ``lower`` and ``upper``.
        """
        if self.lower is None or self.upper is None:
            raise ValueError("limit_clearance needs a prediction made with lower and upper")
        return {name: (self._approach(self.q[:, j] - self.lower[j]),
                       self._approach(self.upper[j] - self.q[:, j]))
                for j, name in enumerate(self.joints)}

    def measure_approach(self, measure: Callable[[np.ndarray], float]) -> Approach:
        """Return where a measure of the configuration is smallest (e.g. a singularity measure).

        Args:
            measure: Maps joint positions (n,) [rad] in ``dance.joints`` order to a float. If it
                has a method ``many`` mapping (N, n) to (N,) (the same floats), that is used.
        """
        return self._approach(_measure_all(measure, self.q))

    def describe(self, singularity_measure: Callable[[np.ndarray], float] | None = None) -> str:
        """Return a readable table of the closest approaches to each limit (and singularity)."""
        lines = [f"dance '{self.dance.name}': {self.dance.duration:g} s, "
                 f"{len(self.t)} samples, accel_time_s={self.accel_time_s:g}"]
        if self.lower is not None and self.upper is not None:
            for name, (lo, hi) in self.limit_clearance().items():
                lines.append(f"  {name:<12} lower {lo.distance:+.4f} rad at t={lo.t:6.3f} s "
                             f"({self.segment_name(lo.segment_index)}), upper "
                             f"{hi.distance:+.4f} rad at t={hi.t:6.3f} s "
                             f"({self.segment_name(hi.segment_index)})")
        if self.vmax is not None:
            peak = np.max(np.abs(self.qdot_cmd), axis=0)
            lines.append("  peak |qdot_cmd| " + ", ".join(
                f"{n} {p:.3f}/{v:.3f} rad/s" for n, p, v in zip(self.joints, peak, self.vmax)))
        if singularity_measure is not None:
            a = self.measure_approach(singularity_measure)
            lines.append(f"  singularity measure min {a.distance:.4f} at t={a.t:.3f} s "
                         f"({self.segment_name(a.segment_index)})")
        return "\n".join(lines)


MEASURE_CHUNK_ROWS = 16384
"""Rows of q a measure's ``many`` is given at once (its temporaries, e.g. one 4×4 transform per
row and joint, stay a few MB however long the dance)."""


def _measure_all(measure: Callable[[np.ndarray], float], q: np.ndarray) -> np.ndarray:
    """The measure of every row of q (N, n): ``measure.many`` on chunks of
    :data:`MEASURE_CHUNK_ROWS` rows if the measure has that vectorised form (it must give the
    same floats as the rows one by one), else row by row."""
    many = getattr(measure, "many", None)
    if many is not None:
        values = np.empty(len(q))
        for a in range(0, len(q), MEASURE_CHUNK_ROWS):  # a chunk at a time: bounded temporaries
            rows = q[a:a + MEASURE_CHUNK_ROWS]
            part = np.asarray(many(rows), dtype=float)
            if part.shape != (len(rows),):
                raise ValueError(f"the measure's many() must return shape ({len(rows)},), got {part.shape}")
            values[a:a + len(rows)] = part
    else:
        values = np.array([float(measure(row)) for row in q])
    if not np.all(np.isfinite(values)):
        raise ValueError("the singularity measure returned a non-finite value")
    return values


def _with_turning_points(t: np.ndarray, q: np.ndarray, v: np.ndarray, u: np.ndarray,
                         segment: np.ndarray):
    """Add, between two consecutive samples, each point where a joint turns round.

    Where a joint's velocity changes sign between samples a and b, the turning point is located
    for constant acceleration from a to b (the other joints linear between a and b) and inserted
    before b, one row per turning joint in joint order, with b's command and segment.

    Args:
        t: Sample times [s], shape (N,); q, v, u: positions [rad], velocities and commands
            [rad/s], shape (N, n); segment: segment indices, shape (N,).

    Returns:
        (t, q, v, u, segment) with the turning points inserted.
    """
    turning = (v[:-1] * v[1:]) < 0.0
    pairs = np.flatnonzero(np.any(turning, axis=1))
    if not pairs.size:
        return t, q, v, u, segment
    n = q.shape[1]
    rows: list[tuple[float, np.ndarray, np.ndarray]] = []  # (t, q, v) per inserted row
    where: list[int] = []  # the row each is inserted before
    for a in pairs.tolist():
        b = a + 1
        t_a, t_b = float(t[a]), float(t[b])
        q_a, v_a, q_b = q[a], v[a], q[b]
        acc = (v[b] - v_a) / (t_b - t_a)
        for j in np.flatnonzero(turning[a]):
            t_star = -v_a[j] / acc[j]
            q_star = q_a.copy()
            q_star[j] = q_a[j] + v_a[j] * t_star + 0.5 * acc[j] * t_star ** 2
            for jj in range(n):  # the others: linear between the samples
                if jj != j:
                    q_star[jj] = q_a[jj] + (q_b[jj] - q_a[jj]) * t_star / (t_b - t_a)
            rows.append((t_a + t_star, q_star, np.where(np.arange(n) == j, 0.0, v_a)))
            where.append(b)
    at = np.array(where)
    return (np.insert(t, at, [r[0] for r in rows]),
            np.insert(q, at, np.array([r[1] for r in rows]), axis=0),
            np.insert(v, at, np.array([r[2] for r in rows]), axis=0),
            np.insert(u, at, u[at], axis=0),
            np.insert(segment, at, segment[at]))


def _vector(value: Any, n: int, name: str, unit: str) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) [{unit}] (one per dance joint), got "
                         f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def _servo_bank(dance: Dance, q0: np.ndarray, servo: ServoRamp | None, quantize: bool):
    from xsarm_twist.core.servo.bank import JointSpec, ServoBank, get_profile

    if servo is None:
        profile = get_profile("ideal", enforce_limits=False)
    else:
        profile = get_profile("hardware", read_latency_s=0.0, stamp_jitter_s=0.0, enforce_limits=False,
                              quantize=quantize, clamp_velocity=servo.velocity_limit is not None)
    names = list(dance.joints)
    bank = ServoBank([JointSpec(n, -1.0, 1.0, 1.0, has_stops=False) for n in names], profile, q0)
    kind, accel = (servo.profile_type, servo.profile_acceleration) if servo is not None else ("time", 0)
    bank.set_operating_mode(names, "velocity", kind, 0, accel)
    return bank, names


def predict_trajectory(dance: Dance, q0: Any, lower: Any = None, upper: Any = None,
                       vmax: Any = None, dt: float = 0.002, accel_time_s: float = 0.0,
                       servo: ServoRamp | None = None, quantize: bool | None = None,
                       model: Any = None, compensate_servo: bool = True) -> Prediction:
    """Predict the joint motion a dance produces from the current joint positions.

    This is what the commander will send and what the servos will do with it: the commands are
    evaluated at the commander's ticks (:func:`command_times`), limited to ``vmax`` as the
    safety filter does, held for one period each (zero-order hold), and passed through the
    simulator's own servo model (:class:`xsarm_twist.core.servo.bank.ServoBank`, ``hardware`` profile
    without noise, stops or read latency) with the velocity ramp ``servo`` the arm reports:
    each different Goal_Velocity ramps linearly from the present velocity, over
    Profile_Acceleration ms in a time profile. The goal truncation of xs_sdk
    (``servo.velocity_resolution``) applies unless ``quantize`` is False. Without a ramp
    (``servo`` None and ``accel_time_s`` 0) the servo follows each command at once. After the
    last tick the prediction continues, commanding zero, until every joint is at rest.

    A twist segment is played by :class:`~xsarm_twist.core.dance.player.DancePlayer`, the
    commander's own control law, driven at each tick with the predicted joint positions then
    (the measured q of the commander); the joint velocities it chooses go through the same
    saturation and servo model.

    Samples: every tick, every ``dt`` in between, and each point where a joint turns round
    (its velocity crosses zero), located for constant acceleration between two samples, which
    overestimates the excursion if a ramp ended in between (conservative). So the limit check
    sees every extreme of the motion, not only the samples.

    Args:
        dance: The dance.
        q0: Joint positions at the start [rad], shape (n,), in ``dance.joints`` order.
        lower: Lower joint limits [rad], shape (n,), or None; kept for the prediction's
            clearance reports.
        upper: Upper joint limits [rad], shape (n,), or None; likewise.
        vmax: Joint velocity limits [rad/s], shape (n,), or None. Given, the commands are
            saturated at ±vmax, as the safety filter does.
        dt: Largest sample step [s], > 0.
        accel_time_s: Shorthand for ``servo=ServoRamp("time", round(1000 * accel_time_s))``
            [s], >= 0.
        servo: The servos' velocity-mode ramp (:class:`xsarm_twist.core.safety.ServoRamp`).
        quantize: Apply the goal truncation of ``servo`` (default: if it has one).
        model: The robot model; required for a dance with twist segments (in its joint order).
        compensate_servo: Whether the commander compensates ``servo`` in twist segments (see
            :class:`~xsarm_twist.core.dance.player.DancePlayer`).

    Returns:
        The :class:`Prediction`.

    Raises:
        ValueError: bad shapes, a non-positive ``dt``, a negative ``accel_time_s``.
        DanceError: an expression cannot be evaluated at a command instant.

    Example:
        >>> from xsarm_twist.core.dance import parse_dance
        >>> d = parse_dance({"joints": ["a"], "segments": [{"duration": 2, "velocity": [0.5]}]})
        >>> round(float(predict_trajectory(d, [1.0]).q[-1, 0]), 12)
        2.0
    """
    n = dance.n_joints
    q0 = _vector(q0, n, "q0", "rad")
    lower = None if lower is None else _vector(lower, n, "lower", "rad")
    upper = None if upper is None else _vector(upper, n, "upper", "rad")
    if vmax is not None:
        vmax = _vector(vmax, n, "vmax", "rad/s")
        if np.any(vmax <= 0):
            raise ValueError(f"vmax must be > 0, got {vmax}")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be > 0 [s], got {dt}")
    tau = float(accel_time_s)
    if not (math.isfinite(tau) and tau >= 0.0):
        raise ValueError(f"accel_time_s must be >= 0 [s], got {tau}")
    if servo is not None and tau > 0.0:
        raise ValueError("give accel_time_s or servo, not both")
    if servo is None and tau > 0.0:
        servo = ServoRamp("time", max(1, round(1000.0 * tau)))
    if servo is not None and not isinstance(servo, ServoRamp):
        raise ValueError(f"servo must be a ServoRamp or None, got {type(servo).__name__}")
    if quantize is None:
        quantize = servo is not None and servo.velocity_resolution is not None

    times = command_times(dance)
    player = DancePlayer(dance, model, servo, compensate_servo)  # the commander's law, whatever the servo truncates
    twist_ticks = TwistTickLog(n)

    def command(k: int, q: np.ndarray) -> np.ndarray:
        tick = player.command(k, q)
        if tick.twist is not None:
            twist_ticks.append(tick)
        return tick.qdot

    def clip(u: np.ndarray) -> np.ndarray:
        return u if vmax is None else np.clip(u, -vmax, vmax)

    period = 1.0 / float(dance.rate_hz)
    substeps = max(1, math.ceil(period / dt - 1e-9))
    h = period / substeps
    bank, names = _servo_bank(dance, q0, servo, bool(quantize))
    from xsarm_twist.core.servo.bank import MotionTrace

    n_ticks = len(times)
    segment_of = dance.segment_indices(times) if n_ticks else np.zeros(0, int)
    twist_segment = [seg.is_twist for seg in dance.segments]
    # u[k]: the command of tick k as the dance gives it (u[n_ticks]: the zeros after the end)
    u = np.zeros((n_ticks + 1, n))
    if n_ticks:
        u[0] = command(0, q0)
    bank_times = np.empty((n_ticks, substeps))  # model time after every step
    # the bank's motion, recorded plan by plan and evaluated at its steps a chunk of ticks at a time
    states = ChunkedStates(MotionTrace, bank, bank_times)
    sent = None
    for k in range(n_ticks):
        states.tick(k)
        goal = clip(u[k])
        if sent is None or not np.array_equal(goal, sent):  # an identical goal changes nothing
            bank.command_many(names, goal)
            states.sync()
            sent = goal
        bank_times[k], _ = bank.step_many(h, substeps)
        if k + 1 < n_ticks:
            # a twist tick reads the arm's position (the commander's measured q); a joint tick does not
            q_now = bank.true_positions() if twist_segment[segment_of[k + 1]] else q0
            u[k + 1] = command(k + 1, q_now)
    # After the last tick: zeros until every joint is at rest.
    states.tick(n_ticks)
    bank.command_many(names, np.zeros(n))
    states.sync()
    grid = times[:, None] + (np.arange(1, substeps + 1) * h)[None, :]  # sample times t_k + i h
    t = float(grid[-1, -1]) if n_ticks else 0.0
    tail = 0.0 if servo is None else servo.longest_ramp_s
    limit = t + tail + 2 * period
    tail_t: list[float] = []
    tail_bank: list[float] = []
    while np.any(bank.true_velocities() != 0.0) and t < limit:
        bank.step(h)
        t += h
        tail_t.append(t)
        tail_bank.append(bank.time)
    # The samples: the start, every step of every tick (with the tick's command; at the tick's end
    # the next tick's command and segment), then the ramp-down.
    end_segment = dance.segment_indices(grid[:, -1]) if n_ticks else np.zeros(0, int)
    u_rows = np.repeat(u[:-1, None, :], substeps, axis=1)
    u_rows[:, -1] = u[1:]
    seg_rows = np.repeat(segment_of[:, None], substeps, axis=1)
    seg_rows[:, -1] = end_segment
    n_tail = len(tail_t)
    q_s, v_s = states.finish(tail_bank)
    t_out, q_out, v_out, u_out, seg_out = _with_turning_points(
        np.concatenate([[0.0], grid.ravel(), tail_t]),
        np.vstack([q0[None, :], q_s]),
        np.vstack([np.zeros((1, n)), v_s]),
        np.vstack([u[:1], u_rows.reshape(-1, n), np.zeros((n_tail, n))]),
        np.concatenate([[0], seg_rows.ravel(), np.full(n_tail, -1)]).astype(int))
    return Prediction(dance, t_out, q_out, v_out, u_out, seg_out, lower, upper, vmax,
                      0.0 if servo is None or not servo.ramps else servo.ramp_duration(0.0, 1.0), servo,
                      twist_ticks=twist_ticks.trim())
