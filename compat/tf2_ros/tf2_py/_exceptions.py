"""tf2's exception family as the Python bindings raise it.

All derive from ``TransformException``; the C++ extrapolation subclasses (into the past, into the
future, no data) all arrive in Python as ``ExtrapolationException``, as with the real bindings.
The classes print as ``tf2.<Name>``, the module name the real bindings give them.
"""

from __future__ import annotations


class TransformException(Exception):
    """Base class of every tf2 error."""


class ConnectivityException(TransformException):
    """The two frames are not part of the same tree."""


class LookupException(TransformException):
    """A frame that does not exist (or a tree that contains a loop)."""


class ExtrapolationException(TransformException):
    """The requested time is outside the data a frame of the chain holds."""


class InvalidArgumentException(TransformException):
    """An argument that can never be valid: an empty frame id, or one that starts with '/'."""


class TimeoutException(TransformException):
    """A wait for a transform ran out of time."""


for _cls in (TransformException, ConnectivityException, LookupException, ExtrapolationException,
             InvalidArgumentException, TimeoutException):
    _cls.__module__ = "tf2"
del _cls
