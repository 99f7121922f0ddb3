"""tf2's Python bindings (``tf2_py``), written in Python: ``BufferCore`` and the tf2 exceptions.

This is the embedded stand-in that ``xsarm_twist`` installs into its virtual environment only when
no real ``tf2_py`` is importable (docs/environment.md). It keeps tf2's semantics: the latest common
time for time zero, interpolation by slerp, tf2's extrapolation and lookup messages, the cache
length, static transforms that never expire, re-parenting.
"""

from ._buffer_core import BufferCore
from ._exceptions import (
    ConnectivityException,
    ExtrapolationException,
    InvalidArgumentException,
    LookupException,
    TimeoutException,
    TransformException,
)

#: Marks this implementation (the real bindings have no such attribute).
__embedded_in__ = "xsarm_twist"

__all__ = [
    "BufferCore",
    "ConnectivityException",
    "ExtrapolationException",
    "InvalidArgumentException",
    "LookupException",
    "TimeoutException",
    "TransformException",
]
