"""The ``ros2msg`` schemas of the topics the reader decodes, checked before any decoder sees them.

An MCAP file carries each message type's definition as text (the ``.msg`` file and those of the
types it uses, separated by ``====`` lines and ``MSG: pkg/Type``). A recording is an outside input:
a schema named ``std_msgs/msg/String`` may define two million structs instead of one string, or
100 000 fields, and the generic decoder would build whatever it says. So before a channel is
decoded, :func:`schema_problem` reads its schema in one pass (linear in its size, which is capped
at :data:`MAX_SCHEMA_BYTES`) and compares every section with the fields this package expects of
that type (:data:`EXPECTED_FIELDS`: type and name of each field, comments, defaults and constants
ignored, package prefixes optional). A schema that differs is not decoded; the reader says why.

No ROS here: the expected fields are the ROS 2 message definitions, written out.
"""

from __future__ import annotations

#: Largest schema read [bytes]. ``ros2 bag`` writes every definition with its comments:
#: ``tf2_msgs/msg/TFMessage`` with the types it uses is about 5 KB, ``sensor_msgs/msg/JointState`` 3 KB.
MAX_SCHEMA_BYTES = 64 * 1024

#: Fields of each message type the reader decodes and of the types they use: (type, name) in
#: order; types without their package (``Header``), arrays with ``[]``.
EXPECTED_FIELDS: dict[str, tuple[tuple[str, str], ...]] = {
    "builtin_interfaces/msg/Time": (("int32", "sec"), ("uint32", "nanosec")),
    "std_msgs/msg/Header": (("Time", "stamp"), ("string", "frame_id")),
    "std_msgs/msg/String": (("string", "data"),),
    "std_msgs/msg/Float64": (("float64", "data"),),
    "geometry_msgs/msg/Vector3": (("float64", "x"), ("float64", "y"), ("float64", "z")),
    "geometry_msgs/msg/Quaternion": (("float64", "x"), ("float64", "y"), ("float64", "z"), ("float64", "w")),
    "geometry_msgs/msg/Transform": (("Vector3", "translation"), ("Quaternion", "rotation")),
    "geometry_msgs/msg/TransformStamped": (("Header", "header"), ("string", "child_frame_id"),
                                           ("Transform", "transform")),
    "geometry_msgs/msg/Twist": (("Vector3", "linear"), ("Vector3", "angular")),
    "geometry_msgs/msg/TwistStamped": (("Header", "header"), ("Twist", "twist")),
    "geometry_msgs/msg/Vector3Stamped": (("Header", "header"), ("Vector3", "vector")),
    "sensor_msgs/msg/JointState": (("Header", "header"), ("string[]", "name"), ("float64[]", "position"),
                                   ("float64[]", "velocity"), ("float64[]", "effort")),
    "tf2_msgs/msg/TFMessage": (("TransformStamped[]", "transforms"),),
    # the arm-group commands a node sent (read for xsarm-twist grade)
    "interbotix_xs_msgs/msg/JointGroupCommand": (("string", "name"), ("float32[]", "cmd")),
}
_BY_SHORT_NAME = {name.split("/")[-1]: name for name in EXPECTED_FIELDS}


def _full_name(name: str) -> str:
    parts = name.strip().split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) in (2, 3) else name.strip()


def _short_type(token: str) -> str:
    """``std_msgs/msg/Header`` / ``std_msgs/Header`` / ``Header`` → ``Header``; arrays keep ``[]``."""
    base, bracket, _ = token.partition("[")
    return base.split("/")[-1] + ("[]" if bracket else "")


def _fields(lines: list[str]) -> list[tuple[str, str]]:
    out = []
    for line in lines:
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        tokens = text.split()
        if len(tokens) < 2:
            out.append((text[:40], ""))  # not a field: compared, and it differs
            continue
        if "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # a constant
        out.append((_short_type(tokens[0]), tokens[1]))
    return out


def schema_problem(type_name: str, data: bytes) -> str | None:
    """Why the schema ``data`` of ``type_name`` is not the definition this package decodes, or None.

    Args:
        type_name: The schema's name (``pkg/msg/Type`` or ``pkg/Type``), one of :data:`EXPECTED_FIELDS`.
        data: The schema's text (``ros2msg``), UTF-8.

    Returns:
        None when every section of the schema has the expected fields; else one sentence.
        Time and memory are linear in ``len(data)``, which is refused beyond :data:`MAX_SCHEMA_BYTES`.
    """
    name = _full_name(type_name)
    if name not in EXPECTED_FIELDS:
        return f"{type_name[:80]!r} is not a type this reader decodes"
    if len(data) > MAX_SCHEMA_BYTES:
        return f"its schema is {len(data)} bytes, more than the {MAX_SCHEMA_BYTES} of any {name} (MAX_SCHEMA_BYTES)"
    try:
        text = bytes(data).decode("utf-8")
    except UnicodeDecodeError:
        return "its schema is not UTF-8"
    sections: list[tuple[str, list[str]]] = [(name, [])]
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("==="):
            sections.append(("", []))
        elif stripped.startswith("MSG:") and not sections[-1][0] and not sections[-1][1]:
            sections[-1] = (_full_name(stripped[4:]), [])
        else:
            sections[-1][1].append(line)
    for section, lines in sections:
        full = section if section in EXPECTED_FIELDS else _BY_SHORT_NAME.get(section.split("/")[-1], section)
        want = EXPECTED_FIELDS.get(full)
        if want is None:
            return f"its schema defines {section[:80] or 'a section without MSG:'}, which {name} does not use"
        got = _fields(lines)
        if got != list(want):
            shown = ", ".join(f"{t} {n}" for t, n in got[:6]) + (" ..." if len(got) > 6 else "")
            return (f"its schema's {full} has fields ({shown or 'none'}), not the "
                    f"{', '.join(f'{t} {n}' for t, n in want)} of {full}")
    return None


def definition_text(type_name: str) -> str:
    """The ``ros2msg`` definition of a type of :data:`EXPECTED_FIELDS`, with the types it uses.

    For storage that keeps no definitions (a Humble sqlite3 bag) of a type no type store knows
    (``interbotix_xs_msgs``): the text ``ros2 bag`` would have written, less comments.

    Args:
        type_name: ``pkg/msg/Type`` or ``pkg/Type``.

    Returns:
        The definition, or ``""`` when the type is not one this package decodes.
    """
    full = _full_name(type_name)
    if full not in EXPECTED_FIELDS:
        return ""
    sections: list[str] = []
    done: set[str] = set()
    todo = [full]
    while todo:
        name = todo.pop(0)
        if name in done:
            continue
        done.add(name)
        lines = []
        for ftype, fname in EXPECTED_FIELDS[name]:
            base = ftype.removesuffix("[]")
            used = _BY_SHORT_NAME.get(base)
            if used is not None:
                todo.append(used)
                ftype = used.replace("/msg/", "/") + ftype[len(base):]
            lines.append(f"{ftype} {fname}")
        body = "\n".join(lines)
        sections.append(body if name == full else f"MSG: {name.replace('/msg/', '/')}\n{body}")
    return ("\n" + "=" * 80 + "\n").join(sections) + "\n"
