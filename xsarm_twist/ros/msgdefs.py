"""ROS 2 message definitions as MCAP's ``ros2msg`` schema encoding expects them.

The schema of a channel is the type's ``.msg`` text followed, for every nested type (depth-first,
each once), by a separator line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's ``.msg``
text: the concatenation ``ros2 bag record -s mcap`` writes, which Foxglove, PlotJuggler, rosbags
and ``mcap_ros2`` parse. ``builtin_interfaces/Time`` and ``Duration`` are ordinary nested types
here, as in ros2 bag. Texts are copied as they are, comments and constants included.

``.msg`` files are found under ``<prefix>/share/<pkg>/msg/<Type>.msg`` for every prefix of
``AMENT_PREFIX_PATH`` (the ament index of a sourced ROS 2 workspace), then ``<sys.prefix>/share``
(the project's virtual environment with ROS 2 from PyPI wheels). No rclpy import is needed.
"""

from __future__ import annotations

import functools
import os
import re
import sys
from pathlib import Path

#: Field types that are not messages (``string<=N`` and arrays are reduced to these first).
PRIMITIVE_TYPES = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string", "wstring",
    }
)
SEPARATOR = "=" * 80

# The base type of a field: everything before an array suffix "[" or a string bound "<=".
_BASE_TYPE = re.compile(r"^([A-Za-z][A-Za-z0-9_/]*)")
_NAME_PART = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class MessageDefinitionError(LookupError):
    """A message type whose definition cannot be found or whose name is malformed."""


def search_dirs() -> list[Path]:
    """The ``share`` directories searched for ``<pkg>/msg/<Type>.msg``, in order, without repeats."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    out: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share not in out:
            out.append(share)
    return out


def split_type_name(type_name: str, context_package: str | None = None) -> tuple[str, str]:
    """``"pkg/msg/Type"``, ``"pkg/Type"`` or (inside ``context_package``) ``"Type"`` → (pkg, Type).

    A bare ``Header`` means ``std_msgs/Header``, as in the ROS message IDL.

    Raises:
        MessageDefinitionError: The name has another form.
    """
    parts = type_name.strip().split("/")
    if len(parts) == 3 and parts[1] == "msg":
        parts = [parts[0], parts[2]]
    if len(parts) == 1 and context_package is not None:
        parts = ["std_msgs", "Header"] if parts[0] == "Header" else [context_package, parts[0]]
    if len(parts) != 2 or not all(_NAME_PART.match(p) for p in parts):
        raise MessageDefinitionError(
            f"message type {type_name!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'"
        )
    return parts[0], parts[1]


def type_name_of(msg_class) -> str:
    """The ROS 2 type name of a generated message class (or instance), e.g. ``"sensor_msgs/msg/JointState"``."""
    cls = msg_class if isinstance(msg_class, type) else type(msg_class)
    module = getattr(cls, "__module__", "")
    parts = module.split(".")
    # Generated classes live in "<pkg>.msg._<snake_name>"; the package and interface kind are what matter.
    if len(parts) < 2 or parts[1] != "msg":
        raise MessageDefinitionError(f"{cls!r} is not a generated ROS 2 message class (module {module!r})")
    return f"{parts[0]}/msg/{cls.__name__}"


@functools.cache
def msg_file_text(package: str, name: str) -> str:
    """The text of ``<package>/msg/<name>.msg`` from the first search directory that has it.

    Raises:
        MessageDefinitionError: No search directory has the file; the message names each place.
    """
    dirs = search_dirs()
    for share in dirs:
        path = share / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text(encoding="utf-8")
    places = ", ".join(str(d / package / "msg" / f"{name}.msg") for d in dirs)
    raise MessageDefinitionError(
        f"no definition of message type {package}/msg/{name}: searched {places} "
        "(AMENT_PREFIX_PATH, then <sys.prefix>/share)"
    )


def field_dependencies(text: str, package: str) -> list[tuple[str, str]]:
    """The message types used by the fields of a ``.msg`` text, in order of first use.

    Constants (``int32 X=1``) are always primitive; comments and blank lines are skipped.
    """
    deps: list[tuple[str, str]] = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        match = _BASE_TYPE.match(line.split()[0])
        if match is None:
            raise MessageDefinitionError(f"{package}: cannot read the field type in line {line!r}")
        base = match.group(1)
        if base in PRIMITIVE_TYPES:
            continue
        dep = split_type_name(base, context_package=package)
        if dep not in deps:
            deps.append(dep)
    return deps


def _section(text: str) -> str:
    return text if text.endswith("\n") else text + "\n"


@functools.cache
def message_definition(type_name: str) -> str:
    """The full ``ros2msg`` definition of ``type_name`` (e.g. ``"sensor_msgs/msg/JointState"``).

    Raises:
        MessageDefinitionError: The type or one of its nested types has no ``.msg`` file; the
            message names the missing type and the places searched.
    """
    root = split_type_name(type_name)
    parts = [_section(msg_file_text(*root))]
    seen = {root}

    def visit(package: str, name: str, text: str) -> None:
        for dep in field_dependencies(text, package):
            if dep in seen:
                continue
            seen.add(dep)
            try:
                dep_text = msg_file_text(*dep)
            except MessageDefinitionError as exc:
                raise MessageDefinitionError(f"{type_name} uses {dep[0]}/{dep[1]}, but {exc}") from None
            parts.append(f"{SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{_section(dep_text)}")
            visit(dep[0], dep[1], dep_text)

    visit(*root, parts[0])
    return "".join(parts)


def clear_cache() -> None:
    """Forget cached definitions (e.g. after ``AMENT_PREFIX_PATH`` changed)."""
    msg_file_text.cache_clear()
    message_definition.cache_clear()
