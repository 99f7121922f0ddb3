"""The dance model: segments of joint-velocity expressions, and the instants the commander sends them.

A :class:`Dance` is a list of :class:`Segment` s that follow each other without gaps from t = 0;
each commands one velocity per joint [rad/s] as an expression in ``t`` (time since the dance
started [s]) and ``s`` (time since the segment started [s]), see
:mod:`xsarm_twist.core.dance.expressions`. Segment ``i`` covers the half-open interval
``[t_start, t_end)``: at a boundary the *next* segment's velocity applies, and at and after the end
(``t >= duration``) the dance commands zero and reports itself done. Arrays that go with a dance
are in the order of ``dance.joints``; :meth:`Dance.reordered` maps it onto a robot's joint order.
Build a dance from a file with :func:`xsarm_twist.core.dance.load_dance`.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from xsarm_twist.core.dance.expressions import Expression, ExpressionError

__all__ = ["DEFAULT_RATE_HZ", "MAX_DURATION_S", "MAX_RATE_HZ", "MIN_RATE_HZ", "TWIST_KEYS", "Dance",
           "DanceCommand", "DanceError", "Segment", "TwistSpec", "command_schedule", "command_times"]

TWIST_KEYS = ("vx", "vy", "vz", "pitch")
"""The task velocity components of a twist segment, in order [m/s, m/s, m/s, rad/s]."""

DEFAULT_RATE_HZ = 50.0
"""Command rate of a dance that does not set ``rate_hz`` [Hz]."""
MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 1000.0
MAX_DURATION_S = 600.0
"""Longest accepted dance [s]."""
_TIME_TOL = 1e-9  # [s] below this two segment boundaries are the same instant


class DanceError(ValueError):
    """A dance file or mapping is invalid, or a dance cannot be evaluated.

    Attributes:
        source: The file (or ``"<string>"``) the dance came from.
        segment_index: 0-based index of the offending segment, or None.
        segment_name: Its name, or None.
        field: The offending field (``"velocity[2]"``, ``"until"``, ``"joints"``), or None.
    """

    def __init__(self, message: str, source: str | None = None, segment_index: int | None = None,
                 segment_name: str | None = None, field: str | None = None) -> None:
        super().__init__(message)
        self.source = source
        self.segment_index = segment_index
        self.segment_name = segment_name
        self.field = field


def _error(source: str, what: str, index: int | None = None, name: str | None = None,
           field_name: str | None = None) -> DanceError:
    parts = [source]
    if index is not None:
        parts.append(f"segment {index} '{name}'" if name is not None else f"segment {index}")
    if field_name:
        parts.append(field_name)
    return DanceError(": ".join(parts) + ": " + what, source, index, name, field_name)

# ----------------------------------------------------------------------------- the model
@dataclass(frozen=True)
class TwistSpec:
    """What a twist segment asks of the gripper point (``ee_gripper_link`` origin).

    Exactly one of ``expressions`` and ``path`` is set.

    Attributes:
        frame: Frame of the linear velocity, ``world`` or ``ee`` (the gripper's own axes).
        expressions: (v_x, v_y, v_z [m/s], pitch rate [rad/s]) as expressions in ``t`` and ``s``,
            or None for a named path.
        path_kind: ``circle``, ``square`` or ``line`` for a named path, or None.
        path_params: The path's parameters as given in the file (SI units), or None.
    """

    frame: str = "world"
    expressions: tuple[Expression, ...] | None = None
    path_kind: str | None = None
    path_params: tuple[tuple[str, Any], ...] | None = None

    def build_path(self):
        """Return the named path as a :class:`~xsarm_twist.core.task_paths.TaskPath` (world).

        Raises:
            ValueError: this spec has no named path, or its parameters are invalid.
        """
        from xsarm_twist.core import task_paths

        if self.path_kind is None or self.path_params is None:
            raise ValueError("this twist segment gives velocities, not a named path")
        p = dict(self.path_params)
        if self.path_kind == "circle":
            return task_paths.circle_path(p["radius"], p["period"], p.get("turns", 1.0),
                                          p.get("center_direction", (-1.0, 0.0, 0.0)),
                                          p.get("counterclockwise", True), p.get("ramp", 0.0))
        if self.path_kind == "square":
            return task_paths.square_path(p["side"], p["speed"], p.get("first_edge", (0.0, 1.0, 0.0)),
                                          p.get("counterclockwise", True), p.get("ramp", 0.0))
        if self.path_kind == "line":
            return task_paths.line_path(p["delta"], p["speed"], p.get("pitch", 0.0), p.get("ramp", 0.0))
        raise ValueError(f"unknown path {self.path_kind!r}")

    def to_mapping(self) -> dict[str, Any]:
        """The ``twist:`` mapping of a dance file that gives this spec."""
        if self.path_kind is not None:
            params = {k: (list(v) if isinstance(v, tuple) else v) for k, v in (self.path_params or ())}
            return {"path": {self.path_kind: params}}
        out: dict[str, Any] = {k: (e.constant_value if e.is_constant else e.text)
                               for k, e in zip(TWIST_KEYS, self.expressions or ())}
        out["frame"] = self.frame
        return out


@dataclass(frozen=True)
class Segment:
    """One segment of a dance: velocity expressions over ``[t_start, t_end)``.

    Attributes:
        name: Its name (not necessarily unique).
        t_start: Start [s since the dance started].
        t_end: End [s since the dance started], exclusive.
        expressions: One velocity expression per joint of the dance [rad/s]; empty for a twist
            segment.
        twist: For a twist segment, what the gripper point does (:class:`TwistSpec`); its joint
            velocities depend on the measured joint positions and are chosen at each tick by
            :class:`~xsarm_twist.core.dance.player.DancePlayer`. None for a joint segment.
    """

    name: str
    t_start: float
    t_end: float
    expressions: tuple[Expression, ...]
    twist: TwistSpec | None = None

    @property
    def is_twist(self) -> bool:
        """True for a twist segment."""
        return self.twist is not None

    @property
    def duration(self) -> float:
        """Length of the segment [s]."""
        return self.t_end - self.t_start

    def velocity(self, t: float) -> np.ndarray:
        """Return the commanded joint velocities at dance time ``t`` [s], shape (n,) [rad/s].

        Raises:
            ExpressionError: an expression cannot be evaluated at ``t``.
        """
        s = t - self.t_start
        return np.array([e.evaluate(t, s) for e in self.expressions], dtype=float)

    def velocities(self, t: np.ndarray) -> np.ndarray:
        """Return the commanded joint velocities at dance times ``t`` (N,), shape (N, n) [rad/s].

        Raises:
            ExpressionError: an expression cannot be evaluated at one of the times.
        """
        t = np.asarray(t, dtype=float)
        s = t - self.t_start
        out = np.empty((t.size, len(self.expressions)))
        for j, e in enumerate(self.expressions):
            out[:, j] = e.constant_value if e.is_constant else e.evaluate(t, s)
        return out


class DanceCommand(NamedTuple):
    """What a dance commands at one instant; unpacks as ``(segment, qdot)``.

    Attributes:
        segment: Name of the active segment, or None when the dance is done.
        qdot: Commanded joint velocities [rad/s], shape (n,); zeros when done.
    """

    segment: str | None
    qdot: np.ndarray

    @property
    def done(self) -> bool:
        """True at and after the end of the dance."""
        return self.segment is None


@dataclass(frozen=True)
class Dance:
    """A validated dance; build it with :func:`~xsarm_twist.core.dance.load_dance` or
    :func:`~xsarm_twist.core.dance.parse_dance`.

    Attributes:
        name: Its name.
        joints: Joint names, the order of every per-joint array that goes with this dance.
        segments: The segments, contiguous from t = 0.
        rate_hz: Command rate [Hz].
        description: Free text.
        source: The file (or ``"<string>"``) it was read from, used in messages.
    """

    name: str
    joints: tuple[str, ...]
    segments: tuple[Segment, ...]
    rate_hz: float = DEFAULT_RATE_HZ
    description: str = ""
    source: str = field(default="<string>", compare=False)
    _ends: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _ticks: list = field(init=False, repr=False, compare=False)  # [commands (K, n), computed (K,)]

    def __post_init__(self) -> None:
        if not self.segments:
            raise _error(self.source, "a dance needs at least one segment", field_name="segments")
        if len(set(self.joints)) != len(self.joints) or not self.joints:
            raise _error(self.source, f"joints must be unique and non-empty, got {self.joints}",
                         field_name="joints")
        previous = 0.0
        for i, seg in enumerate(self.segments):
            if abs(seg.t_start - previous) > _TIME_TOL or not seg.t_end > seg.t_start:
                raise _error(self.source, f"segments must be contiguous from t=0 (got "
                             f"[{seg.t_start}, {seg.t_end}) after {previous})", i, seg.name)
            if seg.is_twist:
                if seg.expressions:
                    raise _error(self.source, "a twist segment has no joint velocities", i, seg.name,
                                 "velocity")
            elif len(seg.expressions) != len(self.joints):
                raise _error(self.source, f"{len(seg.expressions)} expressions for "
                             f"{len(self.joints)} joints", i, seg.name, "velocity")
            previous = seg.t_end
        object.__setattr__(self, "_ends", tuple(seg.t_end for seg in self.segments))
        object.__setattr__(self, "_ticks", [])

    @property
    def duration(self) -> float:
        """Total length [s]: the end of the last segment."""
        return self._ends[-1]

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def has_twist(self) -> bool:
        """True if a segment is a twist segment (its commands need the measured q)."""
        return any(seg.is_twist for seg in self.segments)

    def segment_index(self, t: float) -> int:
        """Return the index of the segment active at dance time ``t`` [s], or -1 when done."""
        t = _check_time(t)
        i = bisect.bisect_right(self._ends, t)
        return i if i < len(self._ends) else -1

    def velocity_at(self, t: float) -> DanceCommand:
        """Return the active segment's name and the commanded velocities at dance time ``t``.

        Args:
            t: Time since the dance started [s], >= 0.

        Returns:
            ``(segment_name, qdot)`` with qdot [rad/s] of shape (n,) in ``joints`` order;
            ``(None, zeros)`` at and after the end (``.done`` is True).

        Raises:
            ValueError: ``t`` is negative or not finite.
            DanceError: an expression cannot be evaluated at ``t`` (names segment and joint).

        Example:
            >>> from xsarm_twist.core.dance import parse_dance
            >>> d = parse_dance({"joints": ["a"], "segments": [
            ...     {"name": "go", "duration": 1, "velocity": [0.5]}]})
            >>> d.velocity_at(0.5)
            DanceCommand(segment='go', qdot=array([0.5]))
            >>> d.velocity_at(1.0).done
            True
        """
        i = self.segment_index(t)
        if i < 0:
            return DanceCommand(None, np.zeros(self.n_joints))
        seg = self.segments[i]
        if seg.is_twist:
            raise self._twist_error(i)
        try:
            return DanceCommand(seg.name, seg.velocity(float(t)))
        except ExpressionError as exc:
            raise self._runtime_error(i, exc) from None

    def tick_velocity(self, k: int) -> np.ndarray:
        """Return the command of the commander's tick ``k`` (at ``k / rate_hz``) in a joint segment.

        The same floats as ``velocity_at(k / rate_hz).qdot``, each tick evaluated once per dance
        object and remembered: the prediction, its variants and a commander playing the same
        dance object share them. A tick whose expressions fail is not remembered (it raises
        each time).

        Args:
            k: Tick index, an int >= 0 with ``k / rate_hz < duration``.

        Returns:
            Joint velocities [rad/s], shape (n,), a fresh array.

        Raises:
            ValueError: a tick outside the dance.
            DanceError: the tick is in a twist segment, or an expression cannot be evaluated.
        """
        t = int(k) / float(self.rate_hz)  # as command_times and the player
        if not (0 <= k and t < self.duration):
            raise ValueError(f"tick {k} is outside the dance (0 <= k / rate_hz < {self.duration:g} s)")
        if not self._ticks:
            n_ticks = int(math.ceil(self.duration * float(self.rate_hz))) + 1
            self._ticks.extend([np.empty((n_ticks, self.n_joints)), np.zeros(n_ticks, dtype=bool)])
        rows, known = self._ticks
        if not known[k]:
            rows[k] = self.velocity_at(t).qdot
            known[k] = True
        return rows[k].copy()

    def segment_indices(self, t: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`segment_index`: an int array of t's shape, -1 where done."""
        t = _check_times(t)
        idx = np.searchsorted(np.asarray(self._ends), t, side="right")
        return np.where(idx < len(self._ends), idx, -1)

    def velocities(self, t: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`velocity_at`: velocities [rad/s] of shape (N, n), zeros when done.

        Args:
            t: Dance times [s], shape (N,), each >= 0 (any order).

        Raises:
            ValueError: a time is negative or not finite, or t is not one-dimensional.
            DanceError: an expression cannot be evaluated at one of the times.
        """
        t = _check_times(t)
        if t.ndim != 1:
            raise ValueError(f"t must have shape (N,), got {t.shape}")
        idx = self.segment_indices(t)
        out = np.zeros((t.size, self.n_joints))
        for i in np.unique(idx[idx >= 0]):
            mask = idx == i
            if self.segments[i].is_twist:
                raise self._twist_error(int(i))
            try:
                out[mask] = self.segments[i].velocities(t[mask])
            except ExpressionError as exc:
                raise self._runtime_error(int(i), exc) from None
        return out

    def _twist_error(self, i: int) -> DanceError:
        return _error(self.source, "a twist segment's joint velocities depend on the measured joint "
                      "positions; play the dance with xsarm_twist.core.dance.DancePlayer", i,
                      self.segments[i].name, "twist")

    def _runtime_error(self, i: int, exc: ExpressionError) -> DanceError:
        seg = self.segments[i]
        j = next((j for j, e in enumerate(seg.expressions) if e.text == exc.text), None)
        where = None if j is None else f"velocity[{j}] ({self.joints[j]})"
        return _error(self.source, str(exc), i, seg.name, where)

    def reordered(self, joint_names: Sequence[str]) -> Dance:
        """Return the same dance with its velocities in the order of ``joint_names``.

        Joints in ``joint_names`` that the dance does not mention command zero.

        Raises:
            DanceError: the dance names a joint that is not in ``joint_names`` (lists them).
        """
        names = tuple(joint_names)
        unknown = [j for j in self.joints if j not in names]
        if unknown:
            raise _error(self.source, f"unknown joint(s) {', '.join(map(repr, unknown))}; "
                         f"valid: {', '.join(names)}", field_name="joints")
        zero = Expression.from_number(0.0)
        segments = tuple(
            Segment(seg.name, seg.t_start, seg.t_end,
                    () if seg.is_twist else
                    tuple(seg.expressions[self.joints.index(n)] if n in self.joints else zero
                          for n in names), seg.twist)
            for seg in self.segments)
        return Dance(self.name, names, segments, self.rate_hz, self.description, self.source)

    def to_mapping(self) -> dict[str, Any]:
        """Return a plain mapping that :func:`parse_dance` turns back into this dance."""
        def value(e: Expression) -> float | str:
            return e.constant_value if e.is_constant else e.text

        return {
            "name": self.name,
            "description": self.description,
            "joints": list(self.joints),
            "rate_hz": self.rate_hz,
            "segments": [{"name": seg.name, "until": seg.t_end,
                          **({"twist": seg.twist.to_mapping()} if seg.twist is not None else
                             {"velocity": [value(e) for e in seg.expressions]})}
                         for seg in self.segments],
        }


def _check_time(t: float) -> float:
    t = float(t)
    if not (math.isfinite(t) and t >= 0.0):
        raise ValueError(f"dance time must be finite and >= 0, got {t}")
    return t


def _check_times(t: Any) -> np.ndarray:
    arr = np.asarray(t, dtype=float)
    if not (np.all(np.isfinite(arr)) and np.all(arr >= 0.0)):
        raise ValueError("dance times must be finite and >= 0")
    return arr


def command_times(dance: Dance) -> np.ndarray:
    """Return the instants the commander sends a dance's commands [s since the dance started].

    The commander's k-th tick is at exactly ``k / rate_hz`` (k = 0, 1, ...) for every
    ``k / rate_hz < duration``; the tick at or after the end sends zeros. Both the prediction and
    the commander evaluate the expressions at these instants and nowhere else, and each command
    is held until the next tick (zero-order hold): a spike between two ticks is never sent, and
    one that a tick hits is held for a whole period.

    Example:
        >>> from xsarm_twist.core.dance import parse_dance
        >>> d = parse_dance({"joints": ["a"], "rate_hz": 2, "segments": [{"duration": 1.2, "velocity": [1]}]})
        >>> command_times(d).tolist()
        [0.0, 0.5, 1.0]
    """
    rate = float(dance.rate_hz)
    k = np.arange(int(math.ceil(dance.duration * rate)) + 1)
    t = k / rate
    return t[t < dance.duration]


def command_schedule(dance: Dance) -> np.ndarray:
    """Return the commands [rad/s] sent at :func:`command_times`, shape (K, n), evaluated exactly
    as the commander does (:meth:`Dance.velocity_at` at each instant, remembered by :meth:`Dance.tick_velocity`).

    Raises:
        DanceError: an expression cannot be evaluated at one of the instants, or the dance has a
            twist segment (its commands depend on the measured q: use
            :class:`~xsarm_twist.core.dance.player.DancePlayer`).
    """
    times = command_times(dance)
    if not len(times):
        return np.zeros((0, dance.n_joints))
    return np.array([dance.tick_velocity(k) for k in range(len(times))])
