"""Reading dances: YAML files and mappings into validated :class:`~xsarm_twist.core.dance.model.Dance` s.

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

Each segment has exactly one of ``duration`` and ``until``. Unknown keys (a typo such as
``durration``) and duplicate keys are errors, so are non-increasing ``until`` values, non-positive
durations, a total above :data:`~xsarm_twist.core.dance.model.MAX_DURATION_S`, wrong velocity
lengths and unknown joint names. Every error is a :class:`~xsarm_twist.core.dance.model.DanceError`
whose message names the file, the segment (0-based index and name) and the field, e.g.
``dances/x.yaml: segment 2 'dance': velocity[2]: unknown name 'time' at column 5; allowed: ...``.
Each expression is also evaluated once at the segment's command instants when the file is read,
so a domain error (``sqrt(s - 1)`` at ``s < 1``) is reported then rather than during the dance.
The YAML itself is read within bounds by :mod:`xsarm_twist.core.safe_yaml`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from xsarm_twist.core.dance.expressions import Expression, ExpressionError, parse_expression
from xsarm_twist.core.dance.model import (
    _TIME_TOL,
    DEFAULT_RATE_HZ,
    MAX_DURATION_S,
    MAX_RATE_HZ,
    MIN_RATE_HZ,
    TWIST_KEYS,
    Dance,
    DanceError,
    Segment,
    TwistSpec,
    _error,
)
from xsarm_twist.core.safe_yaml import NumberLoader, YamlError, describe, load_yaml

__all__ = ["MAX_FILE_BYTES", "MAX_SEGMENTS", "load_dance", "parse_dance", "parse_dance_text"]

MAX_SEGMENTS = 1000
MAX_FILE_BYTES = 1_000_000
#: Longest dance or segment name [characters]: a name is a label in tables, logs and the phase topic
#: (issue 19: a 300 KB segment name made the demo print a 300 KB line and take 91 s).
MAX_NAME_CHARS = 120
"""Largest accepted dance file [bytes]; aliases and nesting are bounded too (:mod:`xsarm_twist.core.safe_yaml`)."""

_TOP_KEYS = ("name", "description", "joints", "rate_hz", "segments")
_SEGMENT_KEYS = ("name", "duration", "until", "velocity", "twist")
_TWIST_KEYS = (*TWIST_KEYS, "frame", "path")
_PATH_KEYS = {
    # name: (required, optional); all SI: m, s, m/s, rad
    "circle": (("radius", "period"), ("turns", "ramp", "center_direction", "counterclockwise")),
    "square": (("side", "speed"), ("ramp", "first_edge", "counterclockwise")),
    "line": (("delta", "speed"), ("pitch", "ramp")),
}
_VECTOR_PARAMS = {"center_direction": 3, "first_edge": 3, "delta": 3}
_BOOL_PARAMS = ("counterclockwise",)


class _UniqueKeyLoader(NumberLoader):
    """A safe YAML loader that refuses duplicate mapping keys (the last one would win silently) and
    reads ``1e-9`` as a number (:class:`~xsarm_twist.core.safe_yaml.NumberLoader`)."""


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
        xsarm_twist.core.dance.model.DanceError: x.yaml: segment 0 'segment0': velocity[0]: unknown name 'time' at column 5; allowed: t, s, pi, e, sin, cos, tan, exp, log, sqrt, tanh, abs, sign, min, max, clip, smoothstep
    """  # noqa: E501
    if not isinstance(mapping, Mapping):
        raise _error(source, f"a dance must be a mapping with keys {', '.join(_TOP_KEYS)}; got "
                     f"{type(mapping).__name__}")
    _check_keys(mapping, _TOP_KEYS, source, None, None)
    name = mapping.get("name", _default_name(source))
    if not isinstance(name, str) or not name.strip():
        raise _error(source, f"must be a non-empty string, got {describe(name)}", field_name="name")
    if len(name.strip()) > MAX_NAME_CHARS:
        raise _error(source, f"is {len(name.strip())} characters long, more than {MAX_NAME_CHARS} (MAX_NAME_CHARS): "
                     f"{name.strip()[:40]!r}...", field_name="name")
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
    if len(name) > MAX_NAME_CHARS:
        raise _error(source, f"is {len(name)} characters long, more than {MAX_NAME_CHARS} (MAX_NAME_CHARS): "
                     f"{name[:40]!r}...", i, None, "name")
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
    if "twist" in raw:
        if "velocity" in raw:
            raise _error(source, "give either 'velocity' (joint velocities) or 'twist' (the gripper's "
                         "motion), not both", i, name, "velocity/twist")
        seg = Segment(name, t_start, t_end, (), _parse_twist(raw["twist"], source, i, name))
        if seg.twist is not None and seg.twist.path_kind is not None:
            path_s = seg.twist.build_path().duration
            if path_s > seg.duration + _TIME_TOL:
                raise _error(source, f"the {seg.twist.path_kind} lasts {path_s:g} s, longer than the "
                             f"segment ({seg.duration:g} s)", i, name, "twist.path")
        if seg.twist is not None and seg.twist.expressions is not None:
            _probe(seg, [(f"twist.{k}", None) for k in TWIST_KEYS], rate, source, i,
                   seg.twist.expressions)
        return seg
    if "velocity" not in raw:
        raise _error(source, f"missing: one velocity [rad/s] per joint ({', '.join(joints)}), or "
                     "a 'twist'", i, name, "velocity")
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


def _parse_twist(raw: Any, source: str, i: int, name: str) -> TwistSpec:
    """A segment's ``twist:`` mapping into a :class:`TwistSpec`."""
    if not isinstance(raw, Mapping):
        raise _error(source, f"must be a mapping with keys {', '.join(_TWIST_KEYS)}, got "
                     f"{describe(raw)}", i, name, "twist")
    unknown = [k for k in raw if k not in _TWIST_KEYS]
    if unknown:
        raise _error(source, f"unknown key(s) {_names(unknown)}; allowed: {', '.join(_TWIST_KEYS)}",
                     i, name, "twist")
    frame = raw.get("frame", "world")
    if frame not in ("world", "ee"):
        raise _error(source, f"must be 'world' or 'ee', got {describe(frame)}", i, name, "twist.frame")
    if "path" in raw:
        given = [k for k in TWIST_KEYS if k in raw]
        if given:
            raise _error(source, f"a named path sets the whole motion; remove {_names(given)}", i,
                         name, "twist.path")
        if frame != "world":
            raise _error(source, "a named path is given in world; frame: ee applies only to "
                         "velocities", i, name, "twist.frame")
        return _parse_path(raw["path"], source, i, name)
    if not any(k in raw for k in TWIST_KEYS):
        raise _error(source, f"give at least one of {', '.join(TWIST_KEYS)} ([m/s] and pitch "
                     "[rad/s]; the others are 0) or a 'path'", i, name, "twist")
    expressions = tuple(_expression(raw.get(k, 0), source, i, name, f"twist.{k}") for k in TWIST_KEYS)
    return TwistSpec(frame, expressions)


def _parse_path(raw: Any, source: str, i: int, name: str) -> TwistSpec:
    kinds = ", ".join(_PATH_KEYS)
    if not isinstance(raw, Mapping) or len(raw) != 1:
        raise _error(source, f"must be a mapping with exactly one of {kinds}, got {describe(raw)}",
                     i, name, "twist.path")
    kind, params = next(iter(raw.items()))
    if kind not in _PATH_KEYS:
        raise _error(source, f"unknown path {describe(kind)}; valid: {kinds}", i, name, "twist.path")
    label = f"twist.path.{kind}"
    required, optional = _PATH_KEYS[kind]
    if not isinstance(params, Mapping):
        raise _error(source, f"must be a mapping with keys {', '.join(required + optional)}, got "
                     f"{describe(params)}", i, name, label)
    unknown = [k for k in params if k not in required + optional]
    if unknown:
        raise _error(source, f"unknown key(s) {_names(unknown)}; allowed: "
                     f"{', '.join(required + optional)}", i, name, label)
    missing = [k for k in required if k not in params]
    if missing:
        raise _error(source, f"missing: {', '.join(missing)}", i, name, label)
    values: list[tuple[str, Any]] = []
    for key, value in params.items():
        where = f"{label}.{key}"
        if key in _BOOL_PARAMS:
            if not isinstance(value, bool):
                raise _error(source, f"must be true or false, got {describe(value)}", i, name, where)
        elif key in _VECTOR_PARAMS:
            if not isinstance(value, list) or len(value) != _VECTOR_PARAMS[key]:
                raise _error(source, f"must be a list of {_VECTOR_PARAMS[key]} numbers, got "
                             f"{describe(value)}", i, name, where)
            value = tuple(_number(v, source, i, name, where) for v in value)
        else:
            value = _number(value, source, i, name, where)
        values.append((key, value))
    spec = TwistSpec("world", None, kind, tuple(values))
    try:
        spec.build_path()
    except ValueError as exc:
        raise _error(source, str(exc), i, name, label) from None
    return spec


def _probe(seg: Segment, entries: list[tuple[str, Any]], rate: float, source: str,
           i: int, expressions: tuple[Expression, ...] | None = None) -> None:
    """Evaluate each expression at the commander's ticks in the segment (the instants
    :func:`command_times` gives), so domain errors surface on load."""
    k0 = math.ceil(seg.t_start * rate - 1e-9)
    k = np.arange(k0, math.ceil(seg.t_end * rate) + 1)
    t = k / rate
    t = t[(t >= seg.t_start) & (t < seg.t_end)]
    if t.size == 0:
        return
    for (label, _), e in zip(entries, seg.expressions if expressions is None else expressions):
        if not e.is_constant:
            try:
                e.evaluate(t, t - seg.t_start)
            except ExpressionError as exc:
                raise _error(source, str(exc), i, seg.name, label) from None
