"""Text from outside, made safe to print: control characters written as escapes (pure, no ROS).

A dance name, a phase name or a TF frame id comes from a file or a topic; printed as it is, an ESC
(0x1b) in it moves the cursor, recolours or retitles the terminal (OSC), or hides what follows,
and a NUL truncates a log line. :func:`escape_control` writes each C0 control character (tab and
newline excepted), DEL and each C1 control character as ``\\xNN``. The command line passes all
its output through it (:mod:`xsarm_twist.cli`), the nodes their throttled warnings
(:class:`xsarm_twist.ros.node_utils.Throttle`).

Example:
    >>> escape_control("evil\\x1b]0;title\\x07 name\\n")
    'evil\\\\x1b]0;title\\\\x07 name\\n'
"""

from __future__ import annotations

#: Control characters never printed as they are: C0 but tab and newline, DEL, C1.
CONTROL_ESCAPES = {c: f"\\x{c:02x}" for c in (*range(0x00, 0x09), *range(0x0b, 0x20), *range(0x7f, 0xa0))}


def escape_control(text: str) -> str:
    """``text`` with every control character but tab and newline written as ``\\xNN``."""
    return text.translate(CONTROL_ESCAPES)
