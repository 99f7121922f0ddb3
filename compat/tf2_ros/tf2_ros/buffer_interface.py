"""BufferInterface: the abstract buffer API, and the registries that ``transform()`` uses.

``Buffer.transform(obj, target_frame)`` looks up the transform from ``obj.header.frame_id`` at
``obj.header.stamp`` and applies the function registered for ``type(obj)``; packages such as
tf2_geometry_msgs register those functions (``TransformRegistration().add(PointStamped, fn)``).
No conversions are registered here, as none are in the real tf2_ros.
"""

from __future__ import annotations

from collections.abc import Callable
from copy import deepcopy
from typing import Any

from rclpy.duration import Duration
from std_msgs.msg import Header

#: The default timeout: do not wait (``Duration()``, as in tf2_ros).
NO_WAIT = Duration()

__all__ = [
    "BufferInterface",
    "ConvertRegistration",
    "NotImplementedException",
    "Stamped",
    "TransformRegistration",
    "TypeException",
    "convert",
]


class TypeException(Exception):
    """A type with no registered transform or conversion function."""

    def __init__(self, errstr: str) -> None:
        super().__init__(errstr)
        self.errstr = errstr


class NotImplementedException(Exception):
    """A BufferInterface subclass that lacks lookup_transform or can_transform."""

    def __init__(self) -> None:
        self.errstr = "CanTransform or LookupTransform not implemented"
        super().__init__(self.errstr)


class TransformRegistration:
    """Functions ``(obj, TransformStamped) -> transformed obj`` by type, shared by every instance."""

    _functions: dict = {}

    def print_me(self) -> None:
        print(TransformRegistration._functions)

    def add(self, key, callback: Callable) -> None:
        TransformRegistration._functions[key] = callback

    def get(self, key) -> Callable:
        try:
            return TransformRegistration._functions[key]
        except KeyError:
            raise TypeException(f"Type {key} is not loaded or supported") from None


class ConvertRegistration:
    """Conversions between types: to a message, from a message, and direct pairs."""

    _to_msg: dict = {}
    _from_msg: dict = {}
    _convert: dict = {}

    def add_from_msg(self, key, callback: Callable) -> None:
        ConvertRegistration._from_msg[key] = callback

    def add_to_msg(self, key, callback: Callable) -> None:
        ConvertRegistration._to_msg[key] = callback

    def add_convert(self, key: tuple, callback: Callable) -> None:
        ConvertRegistration._convert[key] = callback

    @staticmethod
    def _get(table: dict, key) -> Callable:
        try:
            return table[key]
        except KeyError:
            raise TypeException(f"Type {key} is not loaded or supported") from None

    def get_from_msg(self, key) -> Callable:
        return self._get(ConvertRegistration._from_msg, key)

    def get_to_msg(self, key) -> Callable:
        return self._get(ConvertRegistration._to_msg, key)

    def get_convert(self, key: tuple) -> Callable:
        return self._get(ConvertRegistration._convert, key)


def convert(a: Any, b_type: type) -> Any:
    """``a`` as an object of ``b_type``: a direct conversion if one is registered, a copy if ``a`` is
    one already, else through its message form."""
    registry = ConvertRegistration()
    try:
        return registry.get_convert((type(a), b_type))(a)
    except TypeException:
        if type(a) is b_type:
            return deepcopy(a)
        return registry.get_from_msg(b_type)(registry.get_to_msg(type(a))(a))


def Stamped(obj: Any, stamp, frame_id: str) -> Any:  # noqa: N802 - the real module's name
    """Give ``obj`` a header with ``stamp`` and ``frame_id``, and return it."""
    obj.header = Header(frame_id=frame_id, stamp=stamp)
    return obj


class BufferInterface:
    """The buffer API; ``tf2_ros.Buffer`` implements it."""

    def __init__(self) -> None:
        self.registration = TransformRegistration()

    def transform(self, object_stamped, target_frame: str, timeout: Duration = NO_WAIT, new_type=None):
        """``object_stamped`` (a stamped message with a registered transform function) in ``target_frame``.

        Args:
            object_stamped: e.g. ``geometry_msgs/PointStamped``, once tf2_geometry_msgs is imported.
            target_frame: frame to express it in.
            timeout: how long to wait for the transform.
            new_type: convert the result to this type.
        """
        do_transform = self.registration.get(type(object_stamped))
        result = do_transform(object_stamped, self.lookup_transform(
            target_frame, object_stamped.header.frame_id, object_stamped.header.stamp, timeout))
        return result if new_type is None else convert(result, new_type)

    def transform_full(self, object_stamped, target_frame: str, target_time, fixed_frame: str,
                       timeout: Duration = NO_WAIT, new_type=None):
        """As ``transform``, into ``target_frame`` at ``target_time`` through ``fixed_frame``."""
        do_transform = self.registration.get(type(object_stamped))
        result = do_transform(object_stamped, self.lookup_transform_full(
            target_frame, target_time, object_stamped.header.frame_id, object_stamped.header.stamp,
            fixed_frame, timeout))
        return result if new_type is None else convert(result, new_type)

    def lookup_transform(self, target_frame, source_frame, time, timeout: Duration = NO_WAIT):
        raise NotImplementedException()

    def lookup_transform_full(self, target_frame, target_time, source_frame, source_time, fixed_frame,
                              timeout: Duration = NO_WAIT):
        raise NotImplementedException()

    def can_transform(self, target_frame, source_frame, time, timeout: Duration = NO_WAIT):
        raise NotImplementedException()

    def can_transform_full(self, target_frame, target_time, source_frame, source_time, fixed_frame,
                           timeout: Duration = NO_WAIT):
        raise NotImplementedException()
