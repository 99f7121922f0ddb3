"""Time points and durations as tf2 keeps them: integer nanoseconds since the clock's epoch.

tf2 accepts any object with integer ``sec`` and ``nanosec`` (``builtin_interfaces/Time`` or
``Duration`` messages) or with integer ``nanoseconds`` (``rclpy.time.Time``, ``rclpy.duration.Duration``);
the clock type of an rclpy time is ignored, as tf2 ignores it. Time zero means "the latest available".
"""

from __future__ import annotations

import operator

NS_PER_S = 1_000_000_000

#: The default length of a frame's history (tf2's BUFFER_CORE_DEFAULT_CACHE_TIME), in ns.
DEFAULT_CACHE_TIME_NS = 10 * NS_PER_S


def _integer(value, what: str) -> int:
    try:
        return operator.index(value)
    except TypeError:
        raise TypeError(f"{what} must be an integer, got {type(value).__name__}") from None


def time_point_ns(obj) -> int:
    """Nanoseconds of a ``builtin_interfaces/Time``-like or ``rclpy.time.Time``-like object.

    Raises:
        TypeError: ``obj`` has neither ``sec`` and ``nanosec`` nor ``nanoseconds``.
    """
    if hasattr(obj, "sec") and hasattr(obj, "nanosec"):
        return _integer(obj.sec, "time.sec") * NS_PER_S + _integer(obj.nanosec, "time.nanosec")
    if hasattr(obj, "nanoseconds"):
        return _integer(obj.nanoseconds, "time.nanoseconds")
    raise TypeError("time must have sec and nanosec, or nanoseconds.")


def duration_ns(obj) -> int:
    """Nanoseconds of a ``builtin_interfaces/Duration``-like or ``rclpy.duration.Duration``-like object.

    Raises:
        TypeError: ``obj`` has neither ``sec`` and ``nanosec`` nor ``nanoseconds``.
    """
    if hasattr(obj, "sec") and hasattr(obj, "nanosec"):
        return _integer(obj.sec, "duration.sec") * NS_PER_S + _integer(obj.nanosec, "duration.nanosec")
    if hasattr(obj, "nanoseconds"):
        return _integer(obj.nanoseconds, "duration.nanoseconds")
    raise TypeError("duration must have sec and nanosec, or nanoseconds.")


def _truncated_split(ns: int) -> tuple[int, int]:
    """(seconds, nanoseconds) with both parts truncated toward zero, as C++ integer division does."""
    sec = abs(ns) // NS_PER_S
    rem = abs(ns) - sec * NS_PER_S
    return (sec, rem) if ns >= 0 else (-sec, -rem)


def to_sec(ns: int) -> float:
    """Seconds as a float, the whole and fractional parts scaled separately (tf2's durationToSec)."""
    sec, rem = _truncated_split(ns)
    return float(sec) + 1e-9 * float(rem)


def display(ns: int) -> str:
    """A time point as tf2 prints it in its messages: seconds with six decimals."""
    return f"{to_sec(ns):.6f}"


def to_sec_nanosec(ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a ``builtin_interfaces/Time`` message, nanosec in [0, 1e9)."""
    nanosec = ns % NS_PER_S
    return (ns - nanosec) // NS_PER_S, nanosec
