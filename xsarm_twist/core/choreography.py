"""Dances: timed joint-velocity programmes read from YAML, their predicted motion, and checks.

A dance is a list of segments that follow each other without gaps; each commands one velocity
per joint [rad/s], as a number or an expression in ``t`` (time since the dance started [s]) and
``s`` (time since the segment started [s]) -- see :mod:`xsarm_twist.core.expressions`.

File format (YAML; ``docs/dances.md`` has the full reference)::

    name: handout                 # optional; default: the file name without .yaml
    description: The course handout's dance.     # optional
    joints: [waist, shoulder, elbow, wrist_angle]  # required: the order of the velocity lists
    rate_hz: 50                   # optional command rate [Hz], default 50, 1..1000
    segments:                     # required, at least one
      - name: stretch             # optional; default "segment<index>"
        duration: 1.0             # [s] > 0 ...
        velocity: [0, 1, -1, 0]   # [rad/s] one entry per joint: numbers or expression strings
      - name: freeze
        until: 3.0                # ... or: absolute end time [s since the dance started]
        velocity: [0, 0, 0, 0]
      - name: dance
        until: 10.0
        velocity: [0.3, 0, "sin(2*pi*t)", 0]
      - name: wave
        duration: 2.0
        velocity: {elbow: "0.5*sin(pi*s)"}   # mapping form: joints not named command 0

Each segment has exactly one of ``duration`` and ``until``. Segment ``i`` covers the half-open
interval ``[t_start, t_end)``: at a boundary the *next* segment's velocity applies, and at and
after the end (``t >= duration``) the dance commands zero and reports itself done. Unknown keys
(a typo such as ``durration``) and duplicate keys are errors, so are non-increasing ``until``
values, non-positive durations, a total above :data:`MAX_DURATION_S`, wrong velocity lengths and
unknown joint names. Every error is a :class:`DanceError` whose message names the file, the segment
(0-based index and name) and the field, e.g.
``dances/x.yaml: segment 2 'dance': velocity[2]: unknown name 'time' at column 5; allowed: ...``.
Each expression is also evaluated once at the segment's command instants when the file is read,
so a domain error (``sqrt(s - 1)`` at ``s < 1``) is reported then rather than during the dance.

Before a dance moves the arm, :func:`predict_trajectory` integrates its commanded velocities from
the measured joint positions and :func:`check_dance` lists every way the predicted motion would
come within ``margin`` of a joint limit, command more than the velocity limit, or come closer to a
singularity than a threshold; :func:`validate_dance_or_raise` refuses such a dance with a
:class:`DanceRefused` that lists all of them. Arrays passed alongside a dance (``q0``, ``lower``,
``upper``, ``vmax``) are in the order of ``dance.joints``; :meth:`Dance.reordered` and the
``*_for_model`` helpers map a dance onto a robot model's joint order.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml

from xsarm_twist.core.expressions import Expression, ExpressionError, parse_expression
from xsarm_twist.core.safe_yaml import YamlError, describe, load_yaml
from xsarm_twist.core.safety import ServoRamp

__all__ = [
    "DEFAULT_MARGIN",
    "DEFAULT_RATE_HZ",
    "DEFAULT_SINGULARITY_THRESHOLD",
    "MAX_DURATION_S",
    "MAX_RATE_HZ",
    "MAX_SEGMENTS",
    "Approach",
    "Dance",
    "DanceCommand",
    "DanceError",
    "DanceRefused",
    "Prediction",
    "Segment",
    "Violation",
    "check_dance",
    "check_dance_for_model",
    "check_prediction",
    "command_schedule",
    "command_times",
    "load_dance",
    "parse_dance",
    "parse_dance_text",
    "predict_trajectory",
    "validate_dance_for_model",
    "validate_dance_on_arm",
    "validate_dance_or_raise",
]

DEFAULT_RATE_HZ = 50.0
"""Command rate of a dance that does not set ``rate_hz`` [Hz]."""
MIN_RATE_HZ = 1.0
MAX_RATE_HZ = 1000.0
MAX_DURATION_S = 600.0
"""Longest accepted dance [s]."""
MAX_SEGMENTS = 1000
MAX_FILE_BYTES = 1_000_000
"""Largest accepted dance file [bytes]; aliases and nesting are bounded too (:mod:`.safe_yaml`)."""
DEFAULT_MARGIN = 0.05
"""Default distance kept from every joint limit by an accepted dance [rad]."""
DEFAULT_SINGULARITY_THRESHOLD = 0.15
"""Default refusal threshold of the singularity measure (in the measure's units). It equals the
safety filter's default slowdown threshold: an accepted dance never enters the zone where the
filter would slow it down and so make it deviate from its prediction."""

_TOP_KEYS = ("name", "description", "joints", "rate_hz", "segments")
_SEGMENT_KEYS = ("name", "duration", "until", "velocity")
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
class Segment:
    """One segment of a dance: velocity expressions over ``[t_start, t_end)``.

    Attributes:
        name: Its name (not necessarily unique).
        t_start: Start [s since the dance started].
        t_end: End [s since the dance started], exclusive.
        expressions: One velocity expression per joint of the dance [rad/s].
    """

    name: str
    t_start: float
    t_end: float
    expressions: tuple[Expression, ...]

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
    """A validated dance; build it with :func:`load_dance` or :func:`parse_dance`.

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
            if len(seg.expressions) != len(self.joints):
                raise _error(self.source, f"{len(seg.expressions)} expressions for "
                             f"{len(self.joints)} joints", i, seg.name, "velocity")
            previous = seg.t_end
        object.__setattr__(self, "_ends", tuple(seg.t_end for seg in self.segments))

    @property
    def duration(self) -> float:
        """Total length [s]: the end of the last segment."""
        return self._ends[-1]

    @property
    def n_joints(self) -> int:
        return len(self.joints)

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
        try:
            return DanceCommand(seg.name, seg.velocity(float(t)))
        except ExpressionError as exc:
            raise self._runtime_error(i, exc) from None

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
            try:
                out[mask] = self.segments[i].velocities(t[mask])
            except ExpressionError as exc:
                raise self._runtime_error(int(i), exc) from None
        return out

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
                    tuple(seg.expressions[self.joints.index(n)] if n in self.joints else zero
                          for n in names))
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
                          "velocity": [value(e) for e in seg.expressions]}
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


# ----------------------------------------------------------------------------- parsing
class _UniqueKeyLoader(yaml.SafeLoader):
    """A safe YAML loader that refuses duplicate mapping keys (the last one would win silently)."""


def _construct_unique_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode,
                              deep: bool = False) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in seen
            seen.add(key)
        except TypeError:  # unhashable key: let the base class report it
            continue
        if duplicate:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping", node.start_mark, f"duplicate key {describe(key)}",
                key_node.start_mark)
    return yaml.SafeLoader.construct_mapping(loader, node, deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_unique_mapping)


def load_dance(path: str | Path, joint_names: Sequence[str] | None = None) -> Dance:
    """Read and validate a dance file.

    Args:
        path: The YAML file; messages name it as given.
        joint_names: If given, the joints the dance may use (a robot's joints).

    Raises:
        DanceError: the file cannot be read or parsed, or is not a valid dance.
    """
    source = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise DanceError(f"{source}: cannot read: {exc.strerror or exc}", source) from None
    if len(raw) > MAX_FILE_BYTES:
        raise DanceError(f"{source}: file too large ({len(raw)} > {MAX_FILE_BYTES} bytes)", source)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DanceError(f"{source}: not UTF-8 text: {exc}", source) from None
    return parse_dance_text(text, source, joint_names)


def parse_dance_text(text: str, source: str = "<string>",
                     joint_names: Sequence[str] | None = None) -> Dance:
    """Parse and validate a dance from YAML text (see :func:`parse_dance`).

    The text is read within bounds before anything is built (size, nesting depth, aliases and the
    size with aliases expanded: see :func:`xsarm_twist.core.safe_yaml.load_yaml`), and messages
    describe a wrong value by its type and size, never by printing it whole.

    Raises:
        DanceError: the text is not valid YAML, exceeds those bounds, or is not a valid dance.
    """
    try:
        mapping = load_yaml(text, _UniqueKeyLoader, max_bytes=MAX_FILE_BYTES)
    except YamlError as exc:
        raise DanceError(f"{source}: invalid YAML: {exc}", source) from None
    return parse_dance(mapping, source, joint_names)


def parse_dance(mapping: Any, source: str = "<string>",
                joint_names: Sequence[str] | None = None) -> Dance:
    """Validate a dance given as a mapping (e.g. from ``yaml.safe_load``); see the module docs.

    Args:
        mapping: The dance: keys ``name``, ``description``, ``joints``, ``rate_hz``, ``segments``.
        source: Where it came from, used in messages.
        joint_names: If given, the joints the dance may use (a robot's joints).

    Returns:
        The :class:`Dance`.

    Raises:
        DanceError: anything invalid; the message names ``source``, the segment and the field.

    Example:
        >>> parse_dance({"joints": ["elbow"], "segments": [{"until": 1, "velocity": ["sin(time)"]}]},
        ...             "x.yaml")
        Traceback (most recent call last):
        ...
        xsarm_twist.core.choreography.DanceError: x.yaml: segment 0 'segment0': velocity[0]: unknown name 'time' at column 5; allowed: t, s, pi, e, sin, cos, tan, exp, log, sqrt, tanh, abs, sign, min, max, clip, smoothstep
    """  # noqa: E501
    if not isinstance(mapping, Mapping):
        raise _error(source, f"a dance must be a mapping with keys {', '.join(_TOP_KEYS)}; got "
                     f"{type(mapping).__name__}")
    _check_keys(mapping, _TOP_KEYS, source, None, None)
    name = mapping.get("name", _default_name(source))
    if not isinstance(name, str) or not name.strip():
        raise _error(source, f"must be a non-empty string, got {describe(name)}", field_name="name")
    description = mapping.get("description", "")
    if not isinstance(description, str):
        raise _error(source, f"must be a string, got {type(description).__name__}",
                     field_name="description")
    joints = _parse_joints(mapping.get("joints"), source, joint_names)
    rate = _number(mapping.get("rate_hz", DEFAULT_RATE_HZ), source, None, None, "rate_hz")
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise _error(source, f"must be within [{MIN_RATE_HZ:g}, {MAX_RATE_HZ:g}] Hz, got {rate:g}",
                     field_name="rate_hz")
    raw_segments = mapping.get("segments")
    if not isinstance(raw_segments, list) or not raw_segments:
        raise _error(source, "a non-empty list of segments is required", field_name="segments")
    if len(raw_segments) > MAX_SEGMENTS:
        raise _error(source, f"too many segments ({len(raw_segments)} > {MAX_SEGMENTS})",
                     field_name="segments")
    segments: list[Segment] = []
    t_start = 0.0
    for i, raw in enumerate(raw_segments):
        seg = _parse_segment(raw, i, t_start, joints, rate, source)
        segments.append(seg)
        t_start = seg.t_end
    return Dance(name.strip(), joints, tuple(segments), rate, description.strip(), source)


def _default_name(source: str) -> str:
    path = Path(source)
    return path.stem if path.suffix in (".yaml", ".yml") else "dance"


def _check_keys(mapping: Mapping[Any, Any], allowed: tuple[str, ...], source: str,
                index: int | None, name: str | None) -> None:
    unknown = [k for k in mapping if k not in allowed]
    if unknown:
        raise _error(source, f"unknown key(s) {_names(unknown)}; allowed: "
                     f"{', '.join(allowed)}", index, name)


def _names(keys: Sequence[Any], limit: int = 5) -> str:
    """Bounded list of offending keys for a message: each described, at most ``limit`` of them."""
    shown = ", ".join(describe(k, 40) for k in keys[:limit])
    return shown + (f" and {len(keys) - limit} more" if len(keys) > limit else "")


def _number(value: Any, source: str, index: int | None, name: str | None, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _error(source, f"must be a number, got {describe(value)}", index, name, what)
    number = float(value)
    if not math.isfinite(number):
        raise _error(source, f"must be finite, got {number}", index, name, what)
    return number


def _parse_joints(raw: Any, source: str, joint_names: Sequence[str] | None) -> tuple[str, ...]:
    valid = "" if joint_names is None else f"; valid: {', '.join(joint_names)}"
    if not isinstance(raw, list) or not raw:
        raise _error(source, "a non-empty list of joint names is required (the order of the "
                     f"velocity lists){valid}", field_name="joints")
    for k, joint in enumerate(raw):
        if not isinstance(joint, str) or not joint:
            raise _error(source, f"entry {k} must be a joint name, got {describe(joint)}{valid}",
                         field_name="joints")
        if raw.index(joint) != k:
            raise _error(source, f"joint {describe(joint)} listed twice", field_name="joints")
        if joint_names is not None and joint not in joint_names:
            raise _error(source, f"unknown joint {describe(joint)}{valid}", field_name="joints")
    return tuple(raw)


def _parse_segment(raw: Any, i: int, t_start: float, joints: tuple[str, ...], rate: float,
                   source: str) -> Segment:
    if not isinstance(raw, Mapping):
        raise _error(source, f"must be a mapping with keys {', '.join(_SEGMENT_KEYS)}, got "
                     f"{describe(raw)}", i)
    name = raw.get("name", f"segment{i}")
    if not isinstance(name, str) or not name.strip():
        raise _error(source, f"must be a non-empty string, got {describe(name)}", i, None, "name")
    name = name.strip()
    _check_keys(raw, _SEGMENT_KEYS, source, i, name)
    has_duration, has_until = "duration" in raw, "until" in raw
    if has_duration == has_until:
        what = "both given" if has_duration else "neither given"
        raise _error(source, f"give exactly one of 'duration' [s] and 'until' [s since the "
                     f"start] ({what})", i, name, "duration/until")
    if has_duration:
        duration = _number(raw["duration"], source, i, name, "duration")
        if not duration > 0.0:
            raise _error(source, f"must be > 0 s, got {duration:g}", i, name, "duration")
        t_end = t_start + duration
    else:
        t_end = _number(raw["until"], source, i, name, "until")
        if not t_end > t_start + _TIME_TOL:
            raise _error(source, f"{t_end:g} s must be later than the segment's start, "
                         f"{t_start:g} s (until is absolute time since the dance started)",
                         i, name, "until")
    if t_end > MAX_DURATION_S:
        raise _error(source, f"the dance would last {t_end:g} s, longer than the "
                     f"{MAX_DURATION_S:g} s limit", i, name, "duration" if has_duration else "until")
    if "velocity" not in raw:
        raise _error(source, f"missing: one velocity [rad/s] per joint ({', '.join(joints)})",
                     i, name, "velocity")
    entries = _velocity_entries(raw["velocity"], joints, source, i, name)
    expressions = []
    for label, value in entries:
        expressions.append(_expression(value, source, i, name, label))
    seg = Segment(name, t_start, t_end, tuple(expressions))
    _probe(seg, entries, rate, source, i)
    return seg


def _velocity_entries(raw: Any, joints: tuple[str, ...], source: str, i: int,
                      name: str) -> list[tuple[str, Any]]:
    """Return (field label, raw value) per joint, in ``joints`` order."""
    if isinstance(raw, list):
        if len(raw) != len(joints):
            raise _error(source, f"{len(raw)} entries for {len(joints)} joints "
                         f"({', '.join(joints)})", i, name, "velocity")
        return [(f"velocity[{j}]", v) for j, v in enumerate(raw)]
    if isinstance(raw, Mapping):
        unknown = [k for k in raw if k not in joints]
        if unknown:
            raise _error(source, f"unknown joint(s) {_names(unknown)}; valid: "
                         f"{', '.join(joints)}", i, name, "velocity")
        return [(f"velocity.{j}", raw.get(j, 0)) for j in joints]
    raise _error(source, "must be a list (one entry per joint) or a mapping joint: value, got "
                 f"{describe(raw)}", i, name, "velocity")


def _expression(value: Any, source: str, i: int, name: str, label: str) -> Expression:
    try:
        if isinstance(value, str):
            return parse_expression(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExpressionError(f"must be a number or an expression string, got {describe(value)}")
        return Expression.from_number(value)
    except ExpressionError as exc:
        raise _error(source, str(exc), i, name, label) from None


def _probe(seg: Segment, entries: list[tuple[str, Any]], rate: float, source: str,
           i: int) -> None:
    """Evaluate each expression at the commander's ticks in the segment (the instants
    :func:`command_times` gives), so domain errors surface on load."""
    k0 = math.ceil(seg.t_start * rate - 1e-9)
    k = np.arange(k0, math.ceil(seg.t_end * rate) + 1)
    t = k / rate
    t = t[(t >= seg.t_start) & (t < seg.t_end)]
    if t.size == 0:
        return
    for (label, _), e in zip(entries, seg.expressions):
        if not e.is_constant:
            try:
                e.evaluate(t, t - seg.t_start)
            except ExpressionError as exc:
                raise _error(source, str(exc), i, seg.name, label) from None


# ----------------------------------------------------------------------------- prediction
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
            :func:`validate_dance_on_arm`.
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
            measure: Maps joint positions (n,) [rad] in ``dance.joints`` order to a float.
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


def _measure_all(measure: Callable[[np.ndarray], float], q: np.ndarray) -> np.ndarray:
    values = np.array([float(measure(row)) for row in q])
    if not np.all(np.isfinite(values)):
        raise ValueError("the singularity measure returned a non-finite value")
    return values


def _vector(value: Any, n: int, name: str, unit: str) -> np.ndarray:
    arr = np.array(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) [{unit}] (one per dance joint), got "
                         f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def command_times(dance: Dance) -> np.ndarray:
    """Return the instants the commander sends a dance's commands [s since the dance started].

    The commander's k-th tick is at exactly ``k / rate_hz`` (k = 0, 1, ...) for every
    ``k / rate_hz < duration``; the tick at or after the end sends zeros. Both the prediction and
    the commander evaluate the expressions at these instants and nowhere else, and each command
    is held until the next tick (zero-order hold): a spike between two ticks is never sent, and
    one that a tick hits is held for a whole period.

    Example:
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
    as the commander does (:meth:`Dance.velocity_at` at each instant).

    Raises:
        DanceError: an expression cannot be evaluated at one of the instants.
    """
    times = command_times(dance)
    return np.array([dance.velocity_at(float(t)).qdot for t in times]).reshape(len(times), dance.n_joints)


def _servo_bank(dance: Dance, q0: np.ndarray, servo: ServoRamp | None, quantize: bool):
    from xsarm_twist.sim.servo import JointSpec, ServoBank, get_profile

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
                       servo: ServoRamp | None = None, quantize: bool | None = None) -> Prediction:
    """Predict the joint motion a dance produces from the current joint positions.

    This is what the commander will send and what the servos will do with it: the commands are
    evaluated at the commander's ticks (:func:`command_times`), limited to ``vmax`` as the
    safety filter does, held for one period each (zero-order hold), and passed through the
    simulator's own servo model (:class:`xsarm_twist.sim.servo.ServoBank`, ``hardware`` profile
    without noise, stops or read latency) with the velocity ramp ``servo`` the arm reports:
    each different Goal_Velocity ramps linearly from the present velocity, over
    Profile_Acceleration ms in a time profile. The goal truncation of xs_sdk
    (``servo.velocity_resolution``) applies unless ``quantize`` is False. Without a ramp
    (``servo`` None and ``accel_time_s`` 0) the servo follows each command at once. After the
    last tick the prediction continues, commanding zero, until every joint is at rest.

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

    Returns:
        The :class:`Prediction`.

    Raises:
        ValueError: bad shapes, a non-positive ``dt``, a negative ``accel_time_s``.
        DanceError: an expression cannot be evaluated at a command instant.

    Example:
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
    u_raw = command_schedule(dance)
    u_sent = u_raw if vmax is None else np.clip(u_raw, -vmax, vmax)
    period = 1.0 / float(dance.rate_hz)
    substeps = max(1, math.ceil(period / dt - 1e-9))
    h = period / substeps
    bank, names = _servo_bank(dance, q0, servo, bool(quantize))

    t_out, q_out, v_out, u_out, seg_out = [0.0], [q0.copy()], [np.zeros(n)], [u_raw[0]], [0]

    def sample(t: float, u: np.ndarray, index: int) -> None:
        q, v = bank.true_positions(), bank.true_velocities()
        q_a, v_a, t_a = q_out[-1], v_out[-1], t_out[-1]
        turning = (v_a * v) < 0.0
        if np.any(turning):  # add the turning point(s) between the two samples
            acc = (v - v_a) / (t - t_a)
            for j in np.flatnonzero(turning):
                t_star = -v_a[j] / acc[j]
                q_star = q_a.copy()
                q_star[j] = q_a[j] + v_a[j] * t_star + 0.5 * acc[j] * t_star ** 2
                for jj in range(n):  # the others: linear between the samples
                    if jj != j:
                        q_star[jj] = q_a[jj] + (q[jj] - q_a[jj]) * t_star / (t - t_a)
                t_out.append(t_a + t_star)
                q_out.append(q_star)
                v_out.append(np.where(np.arange(n) == j, 0.0, v_a))
                u_out.append(u)
                seg_out.append(index)
        t_out.append(t)
        q_out.append(q)
        v_out.append(v)
        u_out.append(u)
        seg_out.append(index)

    segment_of = dance.segment_indices(times) if len(times) else np.zeros(0, int)
    for k, t_k in enumerate(times):
        bank.command_many(names, u_sent[k])
        for i in range(1, substeps + 1):
            bank.step(h)
            t = float(t_k) + i * h
            idx = int(segment_of[k]) if i < substeps else int(dance.segment_index(t)) if t < dance.duration else -1
            sample(t, u_raw[k] if i < substeps else (u_raw[k + 1] if k + 1 < len(times) else np.zeros(n)), idx)
    # After the last tick: zeros until every joint is at rest.
    bank.command_many(names, np.zeros(n))
    t = t_out[-1]
    tail = 0.0 if servo is None else servo.longest_ramp_s
    limit = t + tail + 2 * period
    while np.any(bank.true_velocities() != 0.0) and t < limit:
        bank.step(h)
        t += h
        sample(t, np.zeros(n), -1)
    return Prediction(dance, np.array(t_out), np.vstack(q_out), np.vstack(v_out), np.vstack(u_out),
                      np.array(seg_out, dtype=int), lower, upper, vmax,
                      0.0 if servo is None or not servo.ramps else servo.ramp_duration(0.0, 1.0), servo)


# ----------------------------------------------------------------------------- checks
@dataclass(frozen=True)
class Violation:
    """One episode in which a predicted dance breaks a rule.

    Attributes:
        kind: ``"lower"``, ``"upper"`` (position within ``margin`` of or beyond a limit),
            ``"velocity"`` (|command| above vmax) or ``"singularity"`` (measure below threshold).
        joint: The joint's name; None for ``"singularity"``.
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


def check_prediction(prediction: Prediction, margin: float = DEFAULT_MARGIN,
                     singularity_measure: Callable[[np.ndarray], float] | None = None,
                     singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD
                     ) -> list[Violation]:
    """List every rule a predicted motion breaks (see :func:`check_dance`)."""
    p = prediction
    if p.lower is None or p.upper is None or p.vmax is None:
        raise ValueError("check_prediction needs a prediction made with lower, upper and vmax")
    margin = float(margin)
    if not (math.isfinite(margin) and margin >= 0.0):
        raise ValueError(f"margin must be >= 0 [rad], got {margin}")
    out: list[Violation] = []

    def add(kind: str, joint: str | None, values: np.ndarray, excess: np.ndarray, bound: float,
            what: str, unit: str) -> None:
        for first, last in _episodes(excess > 0.0):
            k = first + int(np.argmax(excess[first:last + 1]))
            i = int(p.segment[first])
            name = p.segment_name(i)
            where = f"in segment {i} '{name}'" if i >= 0 else "after the end (servo ramp-down)"
            t0, t1, tw = float(p.t[first]), float(p.t[last]), float(p.t[k])
            value, worst = float(values[k]), float(excess[k])
            u = f" {unit}" if unit else ""
            message = (f"{what} from t={t0:.3f} s to t={t1:.3f} s, starting {where}; worst "
                       f"{value:.4f}{u} at t={tw:.3f} s ({worst:.4f}{u} too far)")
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
    if not out:
        for variant in p.variants:
            for v in check_prediction(variant, margin, singularity_measure, singularity_threshold):
                out.append(Violation(v.kind, v.joint, v.t, v.t_end, v.segment_index, v.segment_name,
                                     v.t_worst, v.value, v.bound, v.excess,
                                     v.message + " (servo without goal truncation)"))
    out.sort(key=lambda v: (v.t, v.kind))
    return out


def check_dance(dance: Dance, q0: Any, lower: Any, upper: Any, vmax: Any,
                margin: float = DEFAULT_MARGIN,
                singularity_measure: Callable[[np.ndarray], float] | None = None,
                singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD,
                dt: float = 0.002, accel_time_s: float = 0.0,
                servo: ServoRamp | None = None) -> list[Violation]:
    """Predict a dance from ``q0`` and list every rule the motion would break.

    Rules: each joint stays within ``[lower + margin, upper − margin]`` (a joint that starts
    inside a margin, e.g. an arm resting in its cradle, may stay there or move inward but not
    go further out than its start, which is what the safety filter allows); each commanded
    |velocity| stays <= vmax; the singularity measure (if given) stays >= the threshold. The
    motion is checked at the prediction's samples (step <= ``dt``); at dt = 2 ms and
    |q̇| <= π rad/s a joint moves <= 6.3 mrad between samples, so a threshold or margin larger
    than that cannot be crossed unseen.

    Args:
        dance: The dance.
        q0: Joint positions at the start [rad], shape (n,), in ``dance.joints`` order.
        lower: Lower joint limits [rad], shape (n,).
        upper: Upper joint limits [rad], shape (n,).
        vmax: Joint velocity limits [rad/s], shape (n,).
        margin: Distance to keep from each position limit [rad].
        singularity_measure: Maps joint positions (n,) [rad] to a distance-like measure that is
            0 at a singularity (e.g. |sin(q_elbow − q_elbow*)| for the PX100's straight arm), or
            None to skip the check.
        singularity_threshold: Smallest accepted measure (its units).
        dt: Largest prediction step [s].
        accel_time_s: Servo ramp time [s] (see :func:`predict_trajectory`).
        servo: The servos' ramp (see :func:`predict_trajectory`); with a goal truncation the
            untruncated servo is checked too.

    Returns:
        The violations in time order; empty if the dance is safe.

    Raises:
        ValueError: bad shapes or parameters.
        DanceError: an expression cannot be evaluated.
    """
    prediction = _predict_all(dance, q0, lower, upper, vmax, dt, accel_time_s, servo)
    return check_prediction(prediction, margin, singularity_measure, singularity_threshold)


def _predict_all(dance: Dance, q0: Any, lower: Any, upper: Any, vmax: Any, dt: float,
                 accel_time_s: float, servo: ServoRamp | None) -> Prediction:
    """The prediction, with the untruncated servo as a variant when the servo truncates goals
    (the arm may be a simulator that does not; truncation can add distance on a reversal)."""
    main = predict_trajectory(dance, q0, lower, upper, vmax, dt, accel_time_s, servo)
    if main.servo is None or main.servo.velocity_resolution is None:
        return main
    plain = predict_trajectory(dance, q0, lower, upper, vmax, dt, 0.0, main.servo, quantize=False)
    return dataclasses.replace(main, variants=(plain,))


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


def validate_dance_or_raise(dance: Dance, q0: Any, lower: Any, upper: Any, vmax: Any,
                            margin: float = DEFAULT_MARGIN,
                            singularity_measure: Callable[[np.ndarray], float] | None = None,
                            singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD,
                            dt: float = 0.002, accel_time_s: float = 0.0,
                            servo: ServoRamp | None = None) -> Prediction:
    """Like :func:`check_dance`, but return the prediction of a safe dance and refuse others.

    Raises:
        DanceRefused: with every violation in its message and its ``violations`` attribute.
    """
    prediction = _predict_all(dance, q0, lower, upper, vmax, dt, accel_time_s, servo)
    violations = check_prediction(prediction, margin, singularity_measure, singularity_threshold)
    if violations:
        q0_text = ", ".join(f"{n}={v:.4f}" for n, v in zip(dance.joints, prediction.q[0]))
        lines = [f"{dance.source}: dance '{dance.name}' refused from q0 = [{q0_text}] rad: "
                 f"{len(violations)} violation(s):"]
        lines += [f"  - {v.message}" for v in violations]
        raise DanceRefused("\n".join(lines), violations, prediction, dance.source)
    return prediction


def _for_model(dance: Dance, model: Any) -> tuple[Dance, np.ndarray, np.ndarray, np.ndarray]:
    names = tuple(model.joint_names)
    return (dance.reordered(names), np.asarray(model.lower, dtype=float),
            np.asarray(model.upper, dtype=float), np.asarray(model.velocity_limits, dtype=float))


def check_dance_for_model(dance: Dance, model: Any, q0: Any, **kwargs: Any) -> list[Violation]:
    """:func:`check_dance` with the limits of ``model`` and ``q0`` in its joint order.

    Args:
        dance: The dance; reordered to ``model.joint_names`` (missing joints command 0).
        model: Any object with ``joint_names``, ``lower``, ``upper``, ``velocity_limits``.
        q0: Joint positions [rad] in ``model.joint_names`` order.
        **kwargs: ``margin``, ``singularity_measure``, ... as for :func:`check_dance`.
    """
    d, lower, upper, vmax = _for_model(dance, model)
    return check_dance(d, q0, lower, upper, vmax, **kwargs)


def validate_dance_for_model(dance: Dance, model: Any, q0: Any, **kwargs: Any) -> Prediction:
    """:func:`validate_dance_or_raise` with the limits of ``model`` (see
    :func:`check_dance_for_model`); the prediction is in the model's joint order."""
    d, lower, upper, vmax = _for_model(dance, model)
    return validate_dance_or_raise(d, q0, lower, upper, vmax, **kwargs)


def validate_dance_on_arm(dance: Dance, model: Any, q0: Any, margin: float = DEFAULT_MARGIN,
                          servo: ServoRamp | None = None,
                          singularity_threshold: float = DEFAULT_SINGULARITY_THRESHOLD,
                          dt: float = 0.002) -> Prediction:
    """The one pre-flight check of a dance on a PX100-like arm, used by the commander node and
    by ``xsarm-twist dance --check``.

    Predicts the dance from ``q0`` as the commander plays it through ``servo``
    (:func:`predict_trajectory`; with a goal truncation also without it) and refuses it if the
    motion comes within ``margin`` of a limit, commands more than a velocity limit, or comes
    closer to the straight-arm singularity than ``singularity_threshold``
    (:func:`xsarm_twist.core.kinematics.straight_arm_distance`, [rad]).

    Args:
        dance: The dance; reordered to ``model.joint_names`` (missing joints command 0).
        model: The robot model (:class:`xsarm_twist.core.model.RobotModel`).
        q0: Joint positions at the start [rad], in ``model.joint_names`` order.
        margin: Distance kept from every limit [rad], finite and >= 0.
        servo: The arm's velocity-mode ramp, or None for none.
        singularity_threshold: Smallest accepted straight-arm distance [rad].
        dt: Largest prediction step [s].

    Returns:
        The prediction (model joint order) of an accepted dance.

    Raises:
        DanceRefused: the dance would break a rule (every violation is listed).
        ValueError: bad arguments.
    """
    from xsarm_twist.core.kinematics import straight_arm_distance

    return validate_dance_for_model(
        dance, model, q0, margin=margin, servo=servo, dt=dt,
        singularity_measure=lambda q: float(straight_arm_distance(q, model)),
        singularity_threshold=singularity_threshold)
