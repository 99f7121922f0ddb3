"""Reference paths in the gripper's task space: task velocity and integrated displacement over time.

The task coordinates of the PX100 gripper point are ``x = (p_x, p_y, p_z, θ)``: the position of the
``ee_gripper_link`` origin in ``world`` [m] and the gripper pitch θ [rad] (see
:mod:`.resolved_rate`). A :class:`TaskPath` gives, for t in [0, duration] [s] since its start,

- ``velocity(t)``: the reference task velocity ``ẋ(t) = (v_x, v_y, v_z, θ̇)`` [m/s, m/s, m/s, rad/s]
  in ``world``, shape (4,);
- ``displacement(t)``: its exact integral ``x(t) − x(0)``, shape (4,) [m, m, m, rad].

Both are closed forms, so a tracker that follows the path can compute the reference pose at any
tick without numerical integration, and a test can compare the arm's path with the exact one.
Outside [0, duration] the path holds still: the velocity is 0 and the displacement stays at its end
value. The paths are relative: they start wherever the gripper is when the path begins.

Speed profiles: every path moves along its curve with a *smooth trapezoid* (:class:`SmoothRamp`):
the rate rises from 0 to its cruise value over ``ramp_s`` with the smoothstep 3u² − 2u³ (so the
acceleration is continuous and zero at both ends of the ramp), cruises, and falls back to 0 the
same way. ``ramp_s = 0`` gives a plain constant-rate profile (a velocity step at both ends).

Example (a circle of radius 0.04 m, one turn in 10 s, centre 0.04 m towards −x from the start):
    >>> c = circle_path(radius_m=0.04, period_s=10.0, turns=1.0, ramp_s=0.0)
    >>> c.duration
    10.0
    >>> c.displacement(5.0).round(6).tolist()   # half a turn: the far side of the circle
    [-0.08, 0.0, 0.0, 0.0]
    >>> c.velocity(0.0).round(6).tolist()       # counter-clockwise seen from above, 2πr/T m/s
    [0.0, 0.025133, 0.0, 0.0]
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "TASK_SIZE",
    "TaskPath",
    "SmoothRamp",
    "LinePath",
    "CirclePath",
    "PathSequence",
    "line_path",
    "circle_path",
    "square_path",
    "as_task_vector",
]

TASK_SIZE = 4
"""Number of task coordinates: point position (3) and pitch (1)."""


def _positive(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return value


def _non_negative(name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return value


def _vector(name: str, value, n: int) -> np.ndarray:
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return a


def _time(t) -> float:
    if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)):
        raise ValueError(f"t must be a number [s], got {t!r}")
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"t must be finite [s], got {t!r}")
    return t


def as_task_vector(value, name: str = "task velocity") -> np.ndarray:
    """Return ``value`` as a finite float64 task vector of shape (4,).

    Raises:
        ValueError: wrong shape or non-finite entries (the message names ``name``).
    """
    a = np.asarray(value, dtype=np.float64)
    if a.shape != (TASK_SIZE,):
        raise ValueError(f"{name} must have shape (4,) (v_x, v_y, v_z [m/s], pitch rate [rad/s]), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return a


class TaskPath:
    """Base class of the reference paths: ``velocity(t)``, ``displacement(t)``, ``duration``.

    Subclasses implement :meth:`_velocity` and :meth:`_displacement` for t in [0, duration];
    this class validates t and holds the path still outside that interval.
    """

    duration: float

    def velocity(self, t) -> np.ndarray:
        """Return the reference task velocity ẋ(t) in world, shape (4,) [m/s ×3, rad/s].

        Args:
            t: Time since the start of the path [s]; 0 before 0 and after ``duration``.
        """
        t = _time(t)
        if t < 0.0 or t > self.duration:
            return np.zeros(TASK_SIZE)
        return self._velocity(t)

    def displacement(self, t) -> np.ndarray:
        """Return x(t) − x(0), the integral of :meth:`velocity` from 0 to t, shape (4,) [m ×3, rad].

        Args:
            t: Time since the start of the path [s]; clipped to [0, duration].
        """
        t = min(max(_time(t), 0.0), self.duration)
        return self._displacement(t)

    def _velocity(self, t: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _displacement(self, t: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class SmoothRamp:
    """A smooth trapezoid: progress s(t) from 0 to ``distance`` with cruise rate ``rate``.

    The rate ṡ rises from 0 to ``rate`` over ``ramp_s`` as rate·(3u² − 2u³), u = t/ramp_s, cruises,
    and falls back symmetrically; each ramp covers rate·ramp_s/2. Units are those of ``distance``
    (m for a line, rad for a circle's angle).

    Attributes:
        distance: Total progress, > 0.
        rate: Cruise rate [distance unit / s], > 0.
        ramp_s: Ramp time [s], >= 0; at most distance/rate (then there is no cruise).
        duration: Total time [s] = distance/rate + ramp_s.

    Raises:
        ValueError: non-positive distance or rate, negative ramp, or a ramp so long that the two
            ramps alone would overshoot the distance.
    """

    distance: float
    rate: float
    ramp_s: float = 0.0
    duration: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance", _positive("distance", self.distance))
        object.__setattr__(self, "rate", _positive("rate", self.rate))
        object.__setattr__(self, "ramp_s", _non_negative("ramp_s", self.ramp_s))
        if self.ramp_s > self.distance / self.rate * (1.0 + 1e-12):
            raise ValueError(
                f"ramp_s = {self.ramp_s:g} s is longer than distance/rate = {self.distance / self.rate:g} s: "
                "the two ramps alone would cover more than the distance; lower the rate or the ramp"
            )
        object.__setattr__(self, "duration", self.distance / self.rate + self.ramp_s)

    def _up(self, t: float) -> tuple[float, float]:
        # progress and rate t seconds into the rising ramp
        if self.ramp_s == 0.0:
            return self.rate * t, self.rate
        u = t / self.ramp_s
        return self.rate * self.ramp_s * (u ** 3 - 0.5 * u ** 4), self.rate * (3.0 * u * u - 2.0 * u ** 3)

    def progress(self, t: float) -> tuple[float, float]:
        """Return (s(t), ṡ(t)), clipped to the interval [0, duration]."""
        t = min(max(float(t), 0.0), self.duration)
        r = self.ramp_s
        if t <= r:
            return self._up(t)
        if t >= self.duration - r:
            s, v = self._up(self.duration - t)  # the falling ramp mirrors the rising one
            return self.distance - s, v
        return self.rate * (t - 0.5 * r), self.rate


class LinePath(TaskPath):
    """A straight move of the gripper point (and optionally the pitch) at constant speed.

    Use :func:`line_path` to build one.

    Attributes:
        delta: Total displacement (Δp_x, Δp_y, Δp_z [m] in world, Δθ [rad]), shape (4,).
        profile: The speed profile along the line (:class:`SmoothRamp` over the 4-vector's
            parameter s ∈ [0, 1] scaled by the line's length).
        duration: [s].
    """

    def __init__(self, delta, profile: SmoothRamp) -> None:
        self.delta = _vector("delta", delta, TASK_SIZE)
        self.profile = profile
        self.duration = profile.duration

    def _velocity(self, t: float) -> np.ndarray:
        _, rate = self.profile.progress(t)
        return self.delta * (rate / self.profile.distance)

    def _displacement(self, t: float) -> np.ndarray:
        s, _ = self.profile.progress(t)
        return self.delta * (s / self.profile.distance)


def line_path(delta_p_world, speed_m_s: float, delta_pitch: float = 0.0, ramp_s: float = 0.0) -> LinePath:
    """Return a straight move of the gripper point by ``delta_p_world`` at ``speed_m_s``.

    Args:
        delta_p_world: Displacement of the point in world [m], shape (3,), not zero.
        speed_m_s: Cruise speed of the point along the line [m/s], > 0.
        delta_pitch: Pitch change spread evenly along the move [rad].
        ramp_s: Smooth speed ramp at each end [s] (0: constant speed throughout).

    Raises:
        ValueError: bad shapes, a zero displacement, a non-positive speed, a too-long ramp.

    Example:
        >>> line = line_path([0.0, 0.04, 0.0], 0.02)   # 4 cm to the left at 2 cm/s
        >>> line.duration, line.velocity(1.0).tolist()
        (2.0, [0.0, 0.02, 0.0, 0.0])
    """
    dp = _vector("delta_p_world", delta_p_world, 3)
    length = float(np.linalg.norm(dp))
    if length == 0.0:
        raise ValueError("delta_p_world must not be zero (use a hold, not a line, for a pitch-only change)")
    speed = _positive("speed_m_s", speed_m_s)
    if isinstance(delta_pitch, bool) or not math.isfinite(float(delta_pitch)):
        raise ValueError(f"delta_pitch must be a finite number [rad], got {delta_pitch!r}")
    return LinePath(np.append(dp, float(delta_pitch)), SmoothRamp(length, speed, ramp_s))


class CirclePath(TaskPath):
    """The gripper point on a horizontal circle (constant height and pitch) in world.

    Use :func:`circle_path` to build one. With φ(t) the angle travelled (a :class:`SmoothRamp`),
    ê0 the unit vector from the centre to the start point and ê1 = ±ẑ × ê0 (+ counter-clockwise
    seen from above):

        p(t) − p(0) = r ((cos φ − 1) ê0 + sin φ ê1),   ṗ(t) = r φ̇ (−sin φ ê0 + cos φ ê1)

    Attributes:
        radius_m: r [m].
        e0: ê0 in world, shape (3,), horizontal.
        e1: ê1 in world, shape (3,), horizontal.
        profile: The angle's speed profile (distance = 2π·turns [rad]).
        duration: [s].
    """

    def __init__(self, radius_m: float, e0: np.ndarray, e1: np.ndarray, profile: SmoothRamp) -> None:
        self.radius_m = radius_m
        self.e0 = e0
        self.e1 = e1
        self.profile = profile
        self.duration = profile.duration

    @property
    def center_offset(self) -> np.ndarray:
        """Centre of the circle relative to the start point [m], world, shape (3,)."""
        return -self.radius_m * self.e0

    def _velocity(self, t: float) -> np.ndarray:
        phi, rate = self.profile.progress(t)
        v = self.radius_m * rate * (-math.sin(phi) * self.e0 + math.cos(phi) * self.e1)
        return np.append(v, 0.0)

    def _displacement(self, t: float) -> np.ndarray:
        phi, _ = self.profile.progress(t)
        d = self.radius_m * ((math.cos(phi) - 1.0) * self.e0 + math.sin(phi) * self.e1)
        return np.append(d, 0.0)


def _horizontal_unit(name: str, value) -> np.ndarray:
    u = _vector(name, value, 3)
    u = np.array([u[0], u[1], 0.0])
    n = float(np.linalg.norm(u))
    if n < 1e-9:
        raise ValueError(f"{name} must have a horizontal (x, y) part, got {np.asarray(value).tolist()}")
    return u / n


def circle_path(radius_m: float, period_s: float, turns: float = 1.0, center_direction=(-1.0, 0.0, 0.0),
                counterclockwise: bool = True, ramp_s: float = 0.0) -> CirclePath:
    """Return a horizontal circle through the present gripper point, at constant height and pitch.

    Args:
        radius_m: Circle radius [m], > 0.
        period_s: Time of one turn at cruise speed [s], > 0 (cruise speed 2π r / period_s).
        turns: Number of turns, > 0 (1.0 = back at the start).
        center_direction: Direction from the start point to the centre in world, shape (3,); only
            its horizontal part is used. Default −x: towards the base for an arm pointing along +x.
        counterclockwise: Direction of travel seen from above (+z).
        ramp_s: Smooth ramp of the angular rate at the start and the end [s].

    Raises:
        ValueError: non-positive radius, period or turns, a vertical or zero centre direction,
            a too-long ramp.
    """
    r = _positive("radius_m", radius_m)
    period = _positive("period_s", period_s)
    n_turns = _positive("turns", turns)
    c = _horizontal_unit("center_direction", center_direction)
    e0 = -c
    e1 = np.cross([0.0, 0.0, 1.0], e0) * (1.0 if counterclockwise else -1.0)
    return CirclePath(r, e0 + 0.0, e1 + 0.0, SmoothRamp(2.0 * math.pi * n_turns, 2.0 * math.pi / period, ramp_s))


class PathSequence(TaskPath):
    """Paths one after another; each starts where the previous one ended.

    Attributes:
        paths: The parts, in order.
        starts: Start time of each part [s], shape (k,).
        duration: Sum of the parts' durations [s].
    """

    def __init__(self, paths: Sequence[TaskPath]) -> None:
        paths = tuple(paths)
        if not paths or not all(isinstance(p, TaskPath) for p in paths):
            raise ValueError("paths must be a non-empty sequence of TaskPath")
        self.paths = paths
        durations = np.array([p.duration for p in paths])
        self.starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        self._offsets = np.cumsum([np.zeros(TASK_SIZE)] + [p.displacement(p.duration) for p in paths[:-1]], axis=0)
        self.duration = float(durations.sum())

    def _part(self, t: float) -> int:
        return int(np.searchsorted(self.starts, t, side="right") - 1)

    def _velocity(self, t: float) -> np.ndarray:
        i = self._part(t)
        return self.paths[i].velocity(t - self.starts[i])

    def _displacement(self, t: float) -> np.ndarray:
        i = self._part(t)
        return self._offsets[i] + self.paths[i].displacement(t - self.starts[i])


def square_path(side_m: float, speed_m_s: float, first_edge_direction=(0.0, 1.0, 0.0),
                counterclockwise: bool = True, ramp_s: float = 0.0) -> PathSequence:
    """Return a horizontal square through the present gripper point: four straight edges.

    Each edge is a :func:`line_path` at ``speed_m_s``. With ``ramp_s = 0`` the speed is constant
    along every edge and the direction turns by 90° at each corner in one step; with ``ramp_s > 0``
    the point comes smoothly to rest at each corner.

    Args:
        side_m: Edge length [m], > 0.
        speed_m_s: Cruise speed along an edge [m/s], > 0.
        first_edge_direction: Direction of the first edge in world, shape (3,); only its horizontal
            part is used. Default +y (to the arm's left when it points along +x).
        counterclockwise: Turn left (seen from above) at each corner.
        ramp_s: Smooth ramp at the start and the end of every edge [s].

    Raises:
        ValueError: as :func:`line_path`, or a vertical first edge.
    """
    side = _positive("side_m", side_m)
    d = _horizontal_unit("first_edge_direction", first_edge_direction)
    turn = 1.0 if counterclockwise else -1.0
    edges = []
    for _ in range(4):
        edges.append(line_path(side * d, speed_m_s, 0.0, ramp_s))
        d = turn * np.cross([0.0, 0.0, 1.0], d)
    return PathSequence(edges)
