"""The runtime safety filter between any velocity command and the arm.

In velocity mode nothing else stops a PX100 joint at its limit: neither the Interbotix driver,
nor its simulator, nor the servos (their position limits apply only in position mode), and a servo
keeps its last goal velocity when its client dies (docs/method.md, pitfall 11). Every velocity
command therefore passes :meth:`SafetyFilter.filter`, which applies these rules in order:

1. ``nonfinite``: a NaN or infinite command, joint position, state age, singularity measure or
   gradient → all zeros.
2. ``stale``: no joint state (``state_age`` None), or one older than ``stale_timeout`` (or dated
   more than ``stale_timeout`` in the future, i.e. disagreeing clocks) → all zeros.
3. ``clamped``: each ``|qdot_i|`` is clamped to ``vmax_i`` (per joint, as the servo's
   Velocity_Limit would; the direction of a multi-joint command may change).
4. ``limit``, per joint, for motion *outward* (towards the nearer limit in the direction of
   motion; motion inward is never restricted, even beyond a limit). With ``d`` the distance to
   that limit and ``m = position_margin``:

   - ``d <= m`` (inside the margin, or beyond the limit) → that joint is stopped;
   - ``m < d < 2m`` (the ramp-down zone) → its speed is scaled by ``(d − m)/m``, from 1 at
     ``2m`` down to 0 at ``m``;
   - with ``dt`` (the command period [s]) its speed is also capped at ``(d − m)/dt``, so that a
     servo that tracked the command would not pass ``limit − m`` within one period;
   - with ``max_accel`` its speed is also capped at ``sqrt(2 max_accel (d − m))``, the speed from
     which the joint can brake at ``max_accel`` before it reaches ``limit − m``;
   - with a servo ramp (``servo``, a :class:`ServoRamp`: the Dynamixel velocity-mode profile
     the arm reports, e.g. a time-based Profile_Acceleration of 300 ms): a servo told to stop
     keeps moving while it ramps down. The filter tracks the servo's velocity with the servo's own
     rule -- each *different* Goal_Velocity (after the driver's truncation) starts a linear ramp
     from the present velocity to it, over Profile_Acceleration ms (time profile) or at a fixed
     acceleration (velocity profile), an identical one changes nothing -- and caps the outward
     speed at the largest command after which "hold it for ``dt``, then command zero" still
     comes to rest before ``limit − m``. For a linear ramp over τ the coast after a stop from
     speed w is w·τ/2 (not the w·τ of a first-order lag). Zero is always allowed, so the
     invariant "a stop now ends outside the margin" carries from one period to the next. Without
     ``dt`` the cap is ``(d − m)/τ``. ``ramp_time`` τ is the shorthand for a time profile of
     τ·1000 ms without truncation. Without a ramp, on hardware with a 0.3 s ramp a joint stopped
     at the margin at π rad/s would coast on by about 0.47 rad.
   - with ``command_persist_s`` (how long the last command may persist when nothing more
     arrives: the timeout of the watchdog that zeroes it, the arm's ``command_timeout_s`` or a
     supervisor's) the hold above lasts ``max(dt, command_persist_s)`` instead of ``dt``: a
     commander that stalls right after a command (SIGSTOP, swap, a long pause) still leaves every
     joint outside the margin once the watchdog's zero has ramped the servo down; without a
     ramp model the one-period cap becomes ``(d − m)/max(dt, command_persist_s)``.
5. ``singular``: with a ``singularity_measure`` below ``singularity_slowdown`` the whole command
   is scaled by ``(measure − stop)/(slowdown − stop)``, clipped to [0, 1]: linearly down to zero at
   ``singularity_stop``. The measure is whatever distance-like quantity the caller uses, 0 at the
   singularity; its units are the thresholds' units. For the PX100 straight-arm singularity the
   project uses a measure that equals the elbow's distance from the straight-arm angle [rad] near
   it (e.g. ``|sin(q_elbow − q_elbow*)|``), so the defaults mean "slow down within 0.15 rad, stop
   at 0.03 rad". Scaling everything would trap an arm that is already inside the stop zone, so a
   caller may pass the measure's gradient ``d measure/d q`` (n,): a command that does not decrease
   the measure (``gradient · qdot >= 0``) then passes unscaled.
6. ``accel`` (only with ``max_accel`` and ``dt``): speeding up is rate-limited to
   ``max_accel·dt`` per call relative to the previous output; slowing down (towards zero) is never
   delayed, so every stop above takes effect at once.

Apart from the previous output (rule 6) and the modelled servo state (rule 4 with a ramp),
both cleared by :meth:`SafetyFilter.reset`, the filter is a pure function of its
inputs. Each rule that changes the command adds a flag and a readable reason to the
:class:`FilterResult`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xsarm_twist.core.contract import LIMIT_MARGIN_RAD, SINGULARITY_THRESHOLD_RAD
from xsarm_twist.core.servo import dynamixel as dxl

__all__ = [
    "ACCEL",
    "CLAMPED",
    "LIMIT",
    "NONFINITE",
    "SINGULAR",
    "STALE",
    "FilterResult",
    "SafetyConfig",
    "SafetyFilter",
    "ServoRamp",
]

NONFINITE = "nonfinite"
STALE = "stale"
CLAMPED = "clamped"
LIMIT = "limit"
SINGULAR = "singular"
ACCEL = "accel"

#: What each rule does to a command, in a few words (for reports of how often it did).
RULE_EFFECTS = {
    NONFINITE: "zeroed for non-finite input",
    STALE: "zeroed for a stale joint state",
    CLAMPED: "clamped to the velocity limit",
    LIMIT: "slowed or stopped near a joint limit",
    SINGULAR: "slowed near the straight-arm singularity",
    ACCEL: "rate-limited in acceleration",
}


def _array(value: Any, name: str, n: int | None = None) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.ndim != 1 or (n is not None and arr.shape != (n,)):
        expected = "(n,)" if n is None else f"({n},)"
        raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
    return arr


@dataclass(frozen=True)
class ServoRamp:
    """How the arm's servos change velocity in velocity mode (the Dynamixel profile).

    Attributes:
        profile_type: ``"time"`` (Profile_Acceleration is a ramp time in ms, whatever the
            change) or ``"velocity"`` (a fixed acceleration of Profile_Acceleration x
            214.577 rev/min²).
        profile_acceleration: The Profile_Acceleration register, integer in [0, 32767]; 0 = no
            ramp.
        velocity_resolution: The Goal_Velocity step [rad/s] to which the driver truncates a
            command toward zero (0.0239808 rad/s for xs_sdk), or None for no truncation.
        velocity_limit: The servos' Velocity_Limit [rad/s] (goals are clamped to it), or None.

    Example:
        >>> r = ServoRamp("time", 300)
        >>> r.ramp_duration(0.0, 1.0), r.rest_distance(1.0, 1.0, 0.0)  # coast = w tau / 2
        (0.3, 0.15)
        >>> r.reach(1.0, 1.0, 0.0, -1.0, 0.3)  # reverse: turns round 0.075 rad out, ends 0.15 in
        (-0.15, 0.075)
    """

    profile_type: str = "time"
    profile_acceleration: int = 300
    velocity_resolution: float | None = None
    velocity_limit: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "profile_type", dxl.check_profile_type(self.profile_type))
        object.__setattr__(self, "profile_acceleration",
                           dxl.check_profile_value("profile_acceleration", self.profile_acceleration))
        for name in ("velocity_resolution", "velocity_limit"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(float(value)) and float(value) > 0):
                raise ValueError(f"{name} must be > 0 [rad/s] or None, got {value}")

    @classmethod
    def xs_sdk(cls, profile_type: str = "time", profile_acceleration: int = 300) -> ServoRamp:
        """The ramp of an XL430 behind xs_sdk: truncation to 0.0239808 rad/s, limit 131 counts."""
        return cls(profile_type, profile_acceleration, dxl.VELOCITY_UNIT, dxl.VELOCITY_LIMIT)

    @property
    def ramps(self) -> bool:
        """True unless Profile_Acceleration is 0 (velocity changes at once)."""
        return self.profile_acceleration > 0

    @property
    def longest_ramp_s(self) -> float:
        """Upper bound of one ramp's duration [s] for speeds up to the velocity limit (or π)."""
        vmax = self.velocity_limit or math.pi
        return self.ramp_duration(-vmax, vmax)

    def goal(self, u: float) -> float:
        """Return the Goal_Velocity [rad/s] the servo gets for a command ``u`` [rad/s]."""
        if self.velocity_limit is not None:
            u = max(-self.velocity_limit, min(self.velocity_limit, u))
        if self.velocity_resolution is not None:
            u = math.trunc(u / self.velocity_resolution) * self.velocity_resolution
        return float(u) + 0.0

    def ramp_duration(self, v_from: float, v_to: float) -> float:
        """Return how long the servo takes from ``v_from`` to ``v_to`` [rad/s], in s."""
        unit = dxl.VELOCITY_UNIT
        return dxl.velocity_ramp_time(self.profile_type, self.profile_acceleration, v_to / unit,
                                      v_from / unit)

    def command(self, w: float, g: float, a: float, u: float) -> tuple[float, float]:
        """Return the new (goal, acceleration) after a command ``u`` to a servo at velocity ``w``
        with goal ``g`` and acceleration ``a``: a different goal restarts the ramp."""
        goal = self.goal(u)
        if goal == g:
            return g, a
        d = self.ramp_duration(w, goal)
        return goal, (goal - w) / d if d > 0.0 else math.inf * (goal - w)

    @staticmethod
    def advance(w: float, g: float, a: float, h: float) -> tuple[float, float, float]:
        """Advance a servo at velocity ``w`` ramping at ``a`` towards ``g`` by ``h`` seconds.

        Returns:
            (distance [rad], new velocity [rad/s], new acceleration [rad/s²]).
        """
        if a == 0.0 or w == g:
            return g * h if w == g else w * h, w, 0.0 if w == g else a
        if math.isinf(a):  # no ramp: the goal applies at once
            return g * h, g, 0.0
        t_reach = (g - w) / a
        if h >= t_reach:
            return w * t_reach + 0.5 * a * t_reach ** 2 + g * (h - t_reach), g, 0.0
        return w * h + 0.5 * a * h * h, w + a * h, a

    def rest_distance(self, w: float, g: float, a: float) -> float:
        """Return the distance [rad] a servo in state (w, g, a) covers after a zero command."""
        g0, a0 = self.command(w, g, a, 0.0)
        if w == 0.0 or g0 != 0.0:
            return 0.0 if w == 0.0 else math.inf
        if math.isinf(a0):
            return 0.0
        return 0.5 * w * (-w / a0)  # a linear ramp to rest: the mean speed w/2 for w/|a| s

    def reach(self, w: float, g: float, a: float, u: float, h: float) -> tuple[float, float]:
        """Return the (lowest, highest) displacement [rad] reached when ``u`` is commanded now,
        held for ``h`` seconds, and zero is commanded then, until the servo is at rest.

        A reversal turns round inside the period: its turning point counts, not only where the
        period ends."""
        g1, a1 = self.command(w, g, a, u)
        points = [0.0]
        if a1 != 0.0 and not math.isinf(a1) and w * g1 < 0.0:  # the velocity crosses zero
            t0 = -w / a1
            if t0 < h:
                points.append(w * t0 + 0.5 * a1 * t0 * t0)
        dist, w1, a2 = self.advance(w, g1, a1, h)
        points.append(dist)
        points.append(dist + self.rest_distance(w1, g1, a2))
        return min(points), max(points)

@dataclass(frozen=True, eq=False)
class SafetyConfig:
    """Limits and thresholds of the :class:`SafetyFilter`.

    Attributes:
        lower: Lower joint position limits [rad], shape (n,).
        upper: Upper joint position limits [rad], shape (n,).
        vmax: Joint speed limits [rad/s], shape (n,), > 0.
        position_margin: Distance from a limit at which outward motion stops [rad]; the ramp-down
            zone extends to twice this.
        stale_timeout: Largest accepted age of the joint state [s].
        singularity_slowdown: Measure below which commands are scaled down (the measure's units;
            ≈ rad of elbow distance for the PX100, see the module docs).
        singularity_stop: Measure at and below which commands are scaled to zero.
        max_accel: Acceleration the arm can be relied on to achieve [rad/s²], a number or shape
            (n,), or None: rate-limits speeding up and sets the braking distance before a limit.
        ramp_time: The servos' velocity ramp time [s] (time-based profile acceleration), or None:
            shorthand for ``servo=ServoRamp("time", round(1000 * ramp_time))``.
        servo: The servos' velocity ramp (:class:`ServoRamp`), or None: caps outward speed near
            a limit so that the coast after a stop stays outside the margin (rule 4).
        joint_names: Names used in the reasons; default ``joint0``, ``joint1``, ...
        command_persist_s: How long the last command may persist if nothing more arrives [s]
            (a watchdog's timeout), or None: one command period (rule 4).
    """

    lower: np.ndarray
    upper: np.ndarray
    vmax: np.ndarray
    position_margin: float = LIMIT_MARGIN_RAD
    stale_timeout: float = 0.2
    singularity_slowdown: float = SINGULARITY_THRESHOLD_RAD
    singularity_stop: float = 0.03
    max_accel: float | np.ndarray | None = None
    ramp_time: float | None = None
    joint_names: tuple[str, ...] = field(default=())
    servo: ServoRamp | None = None
    command_persist_s: float | None = None

    def __post_init__(self) -> None:
        lower = _array(self.lower, "lower")
        n = lower.size
        if n == 0:
            raise ValueError("lower must have at least one joint, got shape (0,)")
        upper = _array(self.upper, "upper", n)
        vmax = _array(self.vmax, "vmax", n)
        for name, arr in (("lower", lower), ("upper", upper), ("vmax", vmax)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite, got {arr}")
            arr.setflags(write=False)
        if not np.all(lower < upper):
            raise ValueError(f"lower must be < upper for every joint, got {lower} and {upper}")
        if not np.all(vmax > 0):
            raise ValueError(f"vmax must be > 0 [rad/s], got {vmax}")
        margin = float(self.position_margin)
        if not (math.isfinite(margin) and margin >= 0):
            raise ValueError(f"position_margin must be >= 0 [rad], got {self.position_margin}")
        if not np.all(upper - lower > 4 * margin):
            raise ValueError(f"position_margin {margin} too large: the ramp zones (2 x margin) of "
                             "a joint's two limits would overlap")
        timeout = float(self.stale_timeout)
        if not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"stale_timeout must be > 0 [s], got {self.stale_timeout}")
        slow, stop = float(self.singularity_slowdown), float(self.singularity_stop)
        if not (math.isfinite(slow) and math.isfinite(stop) and 0 <= stop < slow):
            raise ValueError("need 0 <= singularity_stop < singularity_slowdown, got "
                             f"{self.singularity_stop} and {self.singularity_slowdown}")
        accel: float | np.ndarray | None = None
        if self.max_accel is not None:
            accel = np.array(self.max_accel, dtype=float)
            if accel.shape not in ((), (n,)):
                raise ValueError(f"max_accel must be a number or have shape ({n},), got "
                                 f"{accel.shape}")
            if not np.all(np.isfinite(accel) & (accel > 0)):
                raise ValueError(f"max_accel must be > 0 [rad/s^2], got {self.max_accel}")
            accel = np.broadcast_to(accel, (n,)).copy()
            accel.setflags(write=False)
        ramp = None if self.ramp_time is None else float(self.ramp_time)
        if ramp is not None and not (math.isfinite(ramp) and ramp > 0):
            raise ValueError(f"ramp_time must be > 0 [s] or None, got {self.ramp_time}")
        servo = self.servo
        if servo is not None and not isinstance(servo, ServoRamp):
            raise ValueError(f"servo must be a ServoRamp or None, got {type(servo).__name__}")
        if ramp is not None:
            if servo is not None:
                raise ValueError("give ramp_time or servo, not both")
            servo = ServoRamp("time", max(1, round(1000.0 * ramp)))
        if servo is not None and not servo.ramps:
            ramp = None
        elif servo is not None:
            ramp = servo.longest_ramp_s if servo.profile_type == "velocity" else \
                servo.profile_acceleration / 1000.0
        persist = None if self.command_persist_s is None else float(self.command_persist_s)
        if persist is not None and not (math.isfinite(persist) and persist >= 0):
            raise ValueError(f"command_persist_s must be >= 0 [s] or None, got {self.command_persist_s}")
        names = tuple(self.joint_names) or tuple(f"joint{j}" for j in range(n))
        if len(names) != n:
            raise ValueError(f"joint_names must have {n} entries, got {len(names)}")
        for attr, value in (("lower", lower), ("upper", upper), ("vmax", vmax),
                            ("position_margin", margin), ("stale_timeout", timeout),
                            ("singularity_slowdown", slow), ("singularity_stop", stop),
                            ("max_accel", accel), ("ramp_time", ramp), ("joint_names", names),
                            ("servo", servo), ("command_persist_s", persist)):
            object.__setattr__(self, attr, value)

    @property
    def n_joints(self) -> int:
        return self.lower.size

    @classmethod
    def from_model(cls, model: Any, **kwargs: Any) -> SafetyConfig:
        """Build a config from any object with ``joint_names``, ``lower``, ``upper`` and
        ``velocity_limits`` (a robot model); ``kwargs`` set the other fields."""
        return cls(lower=model.lower, upper=model.upper, vmax=model.velocity_limits,
                   joint_names=tuple(model.joint_names), **kwargs)


@dataclass(frozen=True)
class FilterResult:
    """What the filter lets through.

    Attributes:
        qdot: The safe joint velocity command [rad/s], shape (n,).
        reasons: One readable sentence per change, e.g.
            ``"elbow: 0.030 rad from upper limit moving outward: stopped"``.
        flags: The rules that changed the command: a subset of ``{"nonfinite", "stale",
            "clamped", "limit", "singular", "accel"}``.
    """

    qdot: np.ndarray
    reasons: tuple[str, ...] = ()
    flags: frozenset[str] = frozenset()

    @property
    def modified(self) -> bool:
        """True if any rule changed the command."""
        return bool(self.flags)


class SafetyFilter:
    """Make joint velocity commands safe; see the module docstring for the rules.

    Example:
        >>> import numpy as np
        >>> f = SafetyFilter(SafetyConfig(lower=[-1.0], upper=[1.0], vmax=[2.0],
        ...                               joint_names=("elbow",)))
        >>> r = f.filter([0.5], q=[0.97], state_age=0.01)
        >>> r.qdot.tolist(), r.reasons
        ([0.0], ('elbow: 0.030 rad from upper limit moving outward: stopped',))
        >>> f.filter([-0.5], q=[0.97], state_age=0.01).qdot.tolist()  # inward is allowed
        [-0.5]
    """

    def __init__(self, config: SafetyConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """Forget the previous output and assume the arm at rest, e.g. before a new dance."""
        n = self.config.n_joints
        self._previous = np.zeros(n)
        # The modelled servos: one model per variant (with a goal truncation also one without,
        # since the arm may be a simulator that does not truncate; a command must be safe for
        # both). Per variant and joint: [velocity rad/s, goal rad/s, ramp acceleration rad/s²].
        servo = self.config.servo
        self._variants: list[ServoRamp] = []
        if servo is not None:
            self._variants.append(servo)
            if servo.velocity_resolution is not None:
                self._variants.append(ServoRamp(servo.profile_type, servo.profile_acceleration, None,
                                                servo.velocity_limit))
        self._states = [[[0.0, 0.0, 0.0] for _ in range(n)] for _ in self._variants]

    @property
    def servo_velocity(self) -> np.ndarray:
        """The modelled servo velocities [rad/s], shape (n,) (zeros without a ramp model)."""
        if not self._states:
            return np.zeros(self.config.n_joints)
        return np.array([st[0] for st in self._states[0]])

    def filter(self, qdot_cmd: Any, q: Any, state_age: float | None,
               singularity_measure: float | None = None, dt: float | None = None,
               singularity_gradient: Any = None) -> FilterResult:
        """Return the safe version of a joint velocity command.

        Args:
            qdot_cmd: Requested joint velocities [rad/s], shape (n,).
            q: Measured joint positions [rad], shape (n,).
            state_age: Age of the joint state ``q`` [s] (now − its stamp), or None if there is
                none.
            singularity_measure: The singularity measure at ``q`` (see the module docs), or None
                to skip rule 5.
            dt: The command period [s], > 0, or None; enables the one-period cap of rule 4 and
                the rate limit of rule 6.
            singularity_gradient: d measure / d q at ``q``, shape (n,), or None.

        Returns:
            The :class:`FilterResult`.

        Raises:
            ValueError: an argument has the wrong shape, or ``dt`` is not > 0.
        """
        cfg = self.config
        n = cfg.n_joints
        cmd = _array(qdot_cmd, "qdot_cmd", n)
        q = _array(q, "q", n)
        grad = None if singularity_gradient is None else _array(
            singularity_gradient, "singularity_gradient", n)
        if dt is not None:
            dt = float(dt)
            if not (math.isfinite(dt) and dt > 0):
                raise ValueError(f"dt must be > 0 [s], got {dt}")
        names = cfg.joint_names
        # how long this output may be held if nothing more arrives (rule 4)
        hold = dt if dt is None or cfg.command_persist_s is None else max(dt, cfg.command_persist_s)

        # 1. Non-finite input.
        bad = [f"qdot_cmd[{names[j]}]={cmd[j]}" for j in np.flatnonzero(~np.isfinite(cmd))]
        bad += [f"q[{names[j]}]={q[j]}" for j in np.flatnonzero(~np.isfinite(q))]
        for label, value in (("state_age", state_age), ("singularity_measure",
                                                         singularity_measure)):
            if value is not None and not math.isfinite(float(value)):
                bad.append(f"{label}={value}")
        if grad is not None and not np.all(np.isfinite(grad)):
            bad.append("singularity_gradient is not finite")
        if bad:
            return self._zeros(NONFINITE, "non-finite input (" + ", ".join(bad)
                               + "): all joints stopped", dt)

        # 2. Stale or missing joint state.
        if state_age is None:
            return self._zeros(STALE, "no joint state received: all joints stopped", dt)
        age = float(state_age)
        if age > cfg.stale_timeout:
            return self._zeros(STALE, f"joint state {age:.3f} s old (timeout "
                               f"{cfg.stale_timeout:g} s): all joints stopped", dt)
        if age < -cfg.stale_timeout:
            return self._zeros(STALE, f"joint state stamped {-age:.3f} s in the future (clocks "
                               "disagree): all joints stopped", dt)

        out = cmd.copy()
        flags: set[str] = set()
        reasons: list[str] = []

        # 3. Speed limits.
        over = np.abs(out) > cfg.vmax
        for j in np.flatnonzero(over):
            clamped = math.copysign(cfg.vmax[j], out[j])
            reasons.append(f"{names[j]}: {out[j]:+.3f} rad/s clamped to {clamped:+.3f} rad/s")
            out[j] = clamped
        if over.any():
            flags.add(CLAMPED)

        # 4. Position limits, for outward motion only.
        m = cfg.position_margin
        for j in range(n):
            v = out[j]
            if v == 0.0:
                continue
            side = "upper" if v > 0 else "lower"
            d = cfg.upper[j] - q[j] if v > 0 else q[j] - cfg.lower[j]
            if d <= m:
                where = (f"{-d:.3f} rad beyond {side} limit" if d < 0
                         else f"{d:.3f} rad from {side} limit")
                reasons.append(f"{names[j]}: {where} moving outward: stopped")
                out[j] = 0.0
                flags.add(LIMIT)
                continue
            speed = cap = abs(v)
            room = d - m  # > 0: distance left before the margin
            if m > 0 and d < 2 * m:
                cap = speed * room / m
            if hold is not None:
                cap = min(cap, room / hold)
            if cfg.max_accel is not None:
                cap = min(cap, math.sqrt(2.0 * float(cfg.max_accel[j]) * room))
            if cfg.servo is not None and cfg.servo.ramps and dt is None:
                cap = min(cap, room / cfg.ramp_time)
            if cap < speed:
                out[j] = math.copysign(cap, v)
                reasons.append(f"{names[j]}: {d:.3f} rad from {side} limit: slowed from "
                               f"{speed:.3f} to {cap:.3f} rad/s")
                flags.add(LIMIT)

        # 4b. The servo's coast: with a ramp model, hold-for-dt-then-stop must end outside the
        # margin on both sides (a reversal restarts the ramp and can lengthen a stop).
        if cfg.servo is not None and cfg.servo.ramps and hold is not None:
            for j in range(n):
                scale = self._coast_scale(j, float(out[j]), float(q[j]), hold)
                if scale < 1.0:
                    reasons.append(f"{names[j]}: coasting servo ({self.servo_velocity[j]:+.3f} rad/s) would "
                                   f"reach the margin: {out[j]:+.3f} -> {out[j] * scale:+.3f} rad/s")
                    out[j] *= scale
                    flags.add(LIMIT)

        # 5. Singularity.
        if singularity_measure is not None:
            measure = float(singularity_measure)
            slow, stop = cfg.singularity_slowdown, cfg.singularity_stop
            approaching = grad is None or float(grad @ out) < 0.0
            if measure < slow and approaching and np.any(out != 0.0):
                scale = min(1.0, max(0.0, (measure - stop) / (slow - stop)))
                out *= scale
                flags.add(SINGULAR)
                action = "stopped" if scale == 0.0 else f"command scaled by {scale:.3f}"
                reasons.append(f"near singularity (measure {measure:.4f} < {slow:g}): {action}")

        # 6. Rate limit on speeding up; slowing down passes at once.
        if cfg.max_accel is not None and dt is not None:
            step = cfg.max_accel * dt
            prev = self._previous
            limited = np.clip(out, np.minimum(prev, 0.0) - step, np.maximum(prev, 0.0) + step)
            for j in np.flatnonzero(limited != out):
                reasons.append(f"{names[j]}: speeding up limited to {cfg.max_accel[j]:g} rad/s^2:"
                               f" {out[j]:+.3f} -> {limited[j]:+.3f} rad/s")
                flags.add(ACCEL)
            out = limited

        out = out + 0.0  # no negative zeros in commands
        self._advance(out, dt)
        return FilterResult(out, tuple(reasons), frozenset(flags))

    def hold(self, seconds: float) -> None:
        """Advance the servo model by ``seconds`` more of the last output (a command that was
        held longer than its period, e.g. a late tick), so that it keeps matching the servo.

        Raises:
            ValueError: ``seconds`` is negative or not finite.
        """
        seconds = float(seconds)
        if not (math.isfinite(seconds) and seconds >= 0.0):
            raise ValueError(f"seconds must be finite and >= 0, got {seconds}")
        for servo, states in zip(self._variants, self._states):
            for j, (w, g, a) in enumerate(states):
                _, w, a = servo.advance(w, g, a, seconds)
                states[j] = [w, g, a]

    def _coast_scale(self, j: int, u: float, q: float, dt: float) -> float:
        """Largest x in [0, 1] such that commanding x·u for ``dt`` and then zero ends no nearer
        a limit than ``limit − margin`` (or, if the arm is already past that, than a zero
        command now would): zero always qualifies, so the rule never traps a stopping arm."""
        cfg = self.config
        m = cfg.position_margin
        checks = []
        for servo, states in zip(self._variants, self._states):
            w, g, a = states[j]
            lo0, hi0 = servo.reach(w, g, a, 0.0, dt)
            # reach may not go past these (down, up), or past what a zero now would do anyway
            checks.append((servo, w, g, a, min(cfg.lower[j] + m - q, lo0), max(cfg.upper[j] - m - q, hi0)))

        def ok(x: float) -> bool:
            for servo, w, g, a, lo_bound, hi_bound in checks:
                lo, hi = servo.reach(w, g, a, x * u, dt)
                if lo < lo_bound or hi > hi_bound:
                    return False
            return True

        if u == 0.0 or ok(1.0):
            return 1.0
        lo, hi = 0.0, 1.0  # reach is monotonic in the command away from x = 0: bisect
        while hi - lo > 1e-9:
            mid = 0.5 * (lo + hi)
            if ok(mid):
                lo = mid
            else:
                hi = mid
        return lo

    def _advance(self, out: np.ndarray, dt: float | None) -> None:
        """Remember this output and advance the servo model over the period it is held."""
        self._previous = out.copy()
        if not self._variants or dt is None:  # without a time base the model cannot advance
            return
        for servo, states in zip(self._variants, self._states):
            for j, u in enumerate(out.tolist()):
                w, g, a = states[j]
                g, a = servo.command(w, g, a, u)
                _, w, a = servo.advance(w, g, a, dt)
                states[j] = [w, g, a]

    def _zeros(self, flag: str, reason: str, dt: float | None) -> FilterResult:
        out = np.zeros(self.config.n_joints)
        self._advance(out, dt)
        return FilterResult(out, (reason,), frozenset({flag}))
