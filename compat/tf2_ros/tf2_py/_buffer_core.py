"""BufferCore: tf2's frame graph with its time caches, and the lookups over it.

Frames are numbered in the order they are first named (a transform's child before its parent;
0 is "NO_PARENT"). Each frame that has ever been a child owns a cache of its transforms to its
parent; a frame's parent may change over time (re-parenting), and a lookup walks the tree at the
requested time. The behaviour follows tf2's C++ BufferCore:

- time zero means the latest time at which every transform of the chain is known (their latest
  common time); static transforms count as known at every time;
- between two samples of a frame the transform is interpolated, beyond them a lookup is refused
  (``ExtrapolationException``) with tf2's message, and the walk's messages for unknown frames,
  unconnected trees and loops are tf2's;
- a frame's cache holds ``cache_time`` back from its newest sample; older data is refused;
- a transform set static replaces the frame's history by one sample valid at every time.
"""

from __future__ import annotations

import math
import threading
import warnings

# Imported when the module is, as the real bindings do (so ``rclpy.time`` is loaded after
# ``import tf2_py``, as code written against them may assume).
import rclpy
import rclpy.logging
import rclpy.time
from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import TransformStamped

from . import _rotation as rot
from ._cache import (
    BACKWARD_EXTRAPOLATION_ERROR,
    CONNECTIVITY_ERROR,
    EXTRAPOLATION_ERROR,
    FORWARD_EXTRAPOLATION_ERROR,
    LOOKUP_ERROR,
    NO_DATA_FOR_EXTRAPOLATION_ERROR,
    NO_ERROR,
    StaticCache,
    Storage,
    TimeCache,
)
from ._exceptions import (
    ConnectivityException,
    ExtrapolationException,
    InvalidArgumentException,
    LookupException,
    TransformException,
)
from ._time import (
    DEFAULT_CACHE_TIME_NS,
    NS_PER_S,
    display,
    duration_ns,
    time_point_ns,
    to_sec,
    to_sec_nanosec,
)

#: The deepest tree a walk follows before it declares a loop (tf2's MAX_GRAPH_DEPTH).
MAX_GRAPH_DEPTH = 1000
#: How far a quaternion's squared norm may be from 1 (tf2 checks the stored, renormalised one).
QUATERNION_NORMALIZATION_TOLERANCE = 10e-3
_NEVER = 2**63 - 1

_IDENTITY = 0
_TARGET_PARENT_OF_SOURCE = 1
_SOURCE_PARENT_OF_TARGET = 2
_FULL_PATH = 3


def _logger():
    return rclpy.logging.get_logger("tf2")


def _raise_for(code: int, message: str) -> None:
    if code == CONNECTIVITY_ERROR:
        raise ConnectivityException(message)
    if code in (EXTRAPOLATION_ERROR, BACKWARD_EXTRAPOLATION_ERROR, FORWARD_EXTRAPOLATION_ERROR,
                NO_DATA_FOR_EXTRAPOLATION_ERROR):
        raise ExtrapolationException(message)
    if code == LOOKUP_ERROR:
        raise LookupException(message)
    raise TransformException(message)


def _seconds_to_ns(t: float) -> int:
    """tf2's timeFromSec: whole seconds by floor, the rest rounded to nanoseconds."""
    sec = math.floor(t)
    nsec = round((t - sec) * 1e9)
    sec += nsec // NS_PER_S
    nsec %= NS_PER_S
    return int(sec) * NS_PER_S + int(nsec)


class _Accum:
    """Accumulates the transforms of a walk: source -> top and target -> top."""

    __slots__ = ("st", "source_q", "source_v", "target_q", "target_v", "result_q", "result_v", "time")

    def __init__(self):
        self.st = None
        self.source_q = rot.IDENTITY
        self.source_v = rot.ZERO
        self.target_q = rot.IDENTITY
        self.target_v = rot.ZERO
        self.result_q = rot.IDENTITY
        self.result_v = rot.ZERO
        self.time = 0

    def gather(self, cache, t):
        st, err = cache.get_data(t)
        if st is None:
            return 0, err
        self.st = st
        return st.parent, None

    def accum(self, source: bool) -> None:
        q, v = self.st.rotation, self.st.translation
        if source:
            r = rot.rotate(q, self.source_v)
            self.source_v = (r[0] + v[0], r[1] + v[1], r[2] + v[2])
            self.source_q = rot.multiply(q, self.source_q)
        else:
            r = rot.rotate(q, self.target_v)
            self.target_v = (r[0] + v[0], r[1] + v[1], r[2] + v[2])
            self.target_q = rot.multiply(q, self.target_q)

    def finalize(self, end: int, t: int) -> None:
        if end == _TARGET_PARENT_OF_SOURCE:
            self.result_q, self.result_v = self.source_q, self.source_v
        elif end in (_SOURCE_PARENT_OF_TARGET, _FULL_PATH):
            inv_q = rot.inverse(self.target_q)
            tv = self.target_v
            inv_v = rot.rotate(inv_q, (-tv[0], -tv[1], -tv[2]))
            if end == _SOURCE_PARENT_OF_TARGET:
                self.result_q, self.result_v = inv_q, inv_v
            else:
                r = rot.rotate(inv_q, self.source_v)
                self.result_v = (r[0] + inv_v[0], r[1] + inv_v[1], r[2] + inv_v[2])
                self.result_q = rot.multiply(inv_q, self.source_q)
        self.time = t


class _CanAccum:
    """A walk that only checks that every frame of the chain has data at the time."""

    __slots__ = ()

    @staticmethod
    def gather(cache, t):
        return cache.get_parent(t)

    @staticmethod
    def accum(source: bool) -> None:
        pass

    @staticmethod
    def finalize(end: int, t: int) -> None:
        pass


class _Transform:
    """A rigid transform as tf2::Transform keeps it: a rotation matrix and an origin."""

    __slots__ = ("basis", "origin")

    def __init__(self, basis: rot.Mat, origin: rot.Vec):
        self.basis = basis
        self.origin = origin

    @classmethod
    def from_quaternion(cls, q: rot.Quat, v: rot.Vec) -> _Transform:
        return cls(rot.matrix(q), v)

    def __mul__(self, other: _Transform) -> _Transform:
        o = rot.matvec(self.basis, other.origin)
        return _Transform(rot.matmul(self.basis, other.basis),
                          (o[0] + self.origin[0], o[1] + self.origin[1], o[2] + self.origin[2]))

    def apply(self, p: rot.Vec) -> rot.Vec:
        o = rot.matvec(self.basis, p)
        return (o[0] + self.origin[0], o[1] + self.origin[1], o[2] + self.origin[2])


def _frame_string(value, name: str) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be str, not {type(value).__name__}")
    return value


class BufferCore:
    """tf2's transform buffer without ROS communication.

    Args:
        cache_time: how long each frame's history is kept (``rclpy.duration.Duration`` or a
            ``builtin_interfaces/Duration``); 10 s if omitted.
    """

    def __init__(self, cache_time=None):
        self._cache_time = DEFAULT_CACHE_TIME_NS if cache_time is None else duration_ns(cache_time)
        self._lock = threading.RLock()
        self._ids: dict[str, int] = {"NO_PARENT": 0}
        self._names: list[str] = ["NO_PARENT"]
        self._frames: list[TimeCache | StaticCache | None] = [None]
        self._authority: dict[int, str] = {}

    # ------------------------------------------------------------------ frame numbers
    def _number(self, name: str) -> int:
        return self._ids.get(name, 0)

    def _number_or_insert(self, name: str) -> int:
        n = self._ids.get(name)
        if n is None:
            n = len(self._frames)
            self._frames.append(None)
            self._ids[name] = n
            self._names.append(name)
        return n

    def _name(self, n: int) -> str:
        if n >= len(self._names):
            raise LookupException(f"Reverse lookup of frame id {n} failed!")
        return self._names[n]

    def _cache(self, n: int):
        return self._frames[n] if n < len(self._frames) else None

    def _validate_for_message(self, function: str, frame_id: str) -> tuple[int, str]:
        reason = None
        if not frame_id:
            reason = "in tf2 frame_ids cannot be empty"
        elif frame_id.startswith("/"):
            reason = "in tf2 frame_ids cannot start with a '/'"
        else:
            n = self._number(frame_id)
            if n:
                return n, ""
            reason = "frame does not exist"
        return 0, f'Invalid frame ID "{frame_id}" passed to {function} - {reason}'

    def _validate_or_raise(self, function: str, frame_id: str) -> int:
        if not frame_id:
            raise InvalidArgumentException(
                f'Invalid argument "{frame_id}" passed to {function} - in tf2 frame_ids cannot be empty')
        if frame_id.startswith("/"):
            raise InvalidArgumentException(
                f"Invalid argument \"{frame_id}\" passed to {function} - in tf2 frame_ids cannot start with a '/'")
        n = self._number(frame_id)
        if n == 0:
            raise LookupException(f'"{frame_id}" passed to {function} does not exist. ')
        return n

    # ------------------------------------------------------------------ inserting
    def _set(self, transform, authority, is_static: bool) -> bool:
        header = transform.header
        stamp = header.stamp
        frame_id = header.frame_id
        child_frame_id = transform.child_frame_id
        body = transform.transform
        translation = body.translation
        rotation = body.rotation
        if not all(hasattr(translation, a) for a in "xyz"):
            raise TypeError("transform.translation must have members x, y, z")
        if not all(hasattr(rotation, a) for a in "wxyz"):
            raise TypeError("transform.rotation must have members w, x, y, z")
        if type(translation).__name__ != "Vector3":
            warnings.warn("translation should be of type Vector3", UserWarning, stacklevel=3)
        if type(rotation).__name__ != "Quaternion":
            warnings.warn("translation should be of type Quaternion", UserWarning, stacklevel=3)
        frame_id = _frame_string(frame_id, "transform.header.frame_id")
        child_frame_id = _frame_string(child_frame_id, "transform.child_frame_id")
        authority = _frame_string(authority, "authority")
        t_ns = time_point_ns(stamp)
        v = (float(translation.x), float(translation.y), float(translation.z))
        q = rot.canonical((float(rotation.x), float(rotation.y), float(rotation.z), float(rotation.w)))
        return self._set_impl(q, v, frame_id, child_frame_id, t_ns, authority, is_static)

    def _set_impl(self, q, v, frame_id: str, child_frame_id: str, stamp: int, authority: str,
                  is_static: bool) -> bool:
        parent = frame_id[1:] if frame_id.startswith("/") else frame_id
        child = child_frame_id[1:] if child_frame_id.startswith("/") else child_frame_id
        log = None
        ok = True
        if child == parent:
            log = log or _logger()
            log.error(f'TF_SELF_TRANSFORM: Ignoring transform from authority "{authority}" with frame_id and  '
                      f'child_frame_id "{child}" because they are the same')
            ok = False
        if not child:
            log = log or _logger()
            log.error(f'TF_NO_CHILD_FRAME_ID: Ignoring transform from authority "{authority}" because '
                      'child_frame_id not set ')
            ok = False
        if not parent:
            log = log or _logger()
            log.error(f'TF_NO_FRAME_ID: Ignoring transform with child_frame_id "{child}"  from authority '
                      f'"{authority}" because frame_id not set')
            ok = False
        if any(math.isnan(c) for c in v) or any(math.isnan(c) for c in q):
            log = log or _logger()
            log.error(f'TF_NAN_INPUT: Ignoring transform for child_frame_id "{child}" from authority '
                      f'"{authority}" because of a nan value in the transform '
                      f"({v[0]:f} {v[1]:f} {v[2]:f}) ({q[0]:f} {q[1]:f} {q[2]:f} {q[3]:f})")
            ok = False
        norm2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
        if not abs(norm2 - 1.0) < QUATERNION_NORMALIZATION_TOLERANCE:
            log = log or _logger()
            log.error(f'TF_DENORMALIZED_QUATERNION: Ignoring transform for child_frame_id "{child}" from '
                      f'authority "{authority}" because of an invalid quaternion in the transform '
                      f"({q[0]:f} {q[1]:f} {q[2]:f} {q[3]:f})")
            ok = False
        if not ok:
            return False
        with self._lock:
            n = self._number_or_insert(child)
            cache = self._frames[n]
            if cache is None or cache.is_static != is_static:
                cache = StaticCache() if is_static else TimeCache(self._cache_time)
                self._frames[n] = cache
            if cache.insert(Storage(stamp, q, v, self._number_or_insert(parent), n)):
                self._authority[n] = authority
                return True
        _logger().warning(
            f"TF_OLD_DATA ignoring data from the past for frame {child} at time {display(stamp)} according to "
            f"authority {authority}\nPossible reasons are listed at http://wiki.ros.org/tf/Errors%20explained")
        return False

    def set_transform(self, transform, authority) -> None:
        """Add a transform (``geometry_msgs/TransformStamped``) to the child frame's history.

        A transform tf2 would ignore (same frame twice, an empty frame id, NaN, a quaternion whose
        norm is off, data older than the cache) is logged and ignored, as tf2 does.
        """
        self._set(transform, authority, False)

    def set_transform_static(self, transform, authority) -> None:
        """Make a transform the child frame's one static sample, valid at every time."""
        self._set(transform, authority, True)

    def clear(self) -> None:
        """Forget every frame's history; static transforms stay, as in tf2."""
        with self._lock:
            for cache in self._frames[1:]:
                if cache is not None:
                    cache.clear()

    # ------------------------------------------------------------------ the walk
    def _latest_common_time(self, target: int, source: int) -> tuple[int, str, int]:
        """(error code, message, time): the latest time at which the whole chain is known."""
        if source == 0 or target == 0:
            return LOOKUP_ERROR, "", 0
        if source == target:
            cache = self._cache(source)
            return NO_ERROR, "", (cache.latest_stamp() if cache is not None else 0)
        seen: list[tuple[int, int]] = []
        frame = source
        depth = 0
        common = _NEVER
        while frame != 0:
            cache = self._cache(frame)
            if cache is None:
                break
            latest, parent = cache.latest_time_and_parent()
            if parent == 0:
                break
            if latest != 0:
                common = min(common, latest)
            seen.append((latest, parent))
            frame = parent
            if frame == target:
                return NO_ERROR, "", (0 if common == _NEVER else common)
            depth += 1
            if depth > MAX_GRAPH_DEPTH:
                return LOOKUP_ERROR, self._loop_message(), 0
        frame = target
        depth = 0
        common = _NEVER
        common_parent = 0
        while True:
            cache = self._cache(frame)
            if cache is None:
                break
            latest, parent = cache.latest_time_and_parent()
            if parent == 0:
                break
            if latest != 0:
                common = min(common, latest)
            if any(p == parent for _, p in seen):
                common_parent = parent
                break
            frame = parent
            if frame == source:
                return NO_ERROR, "", (0 if common == _NEVER else common)
            depth += 1
            if depth > MAX_GRAPH_DEPTH:
                return LOOKUP_ERROR, self._loop_message(), 0
        if common_parent == 0:
            return CONNECTIVITY_ERROR, self._connectivity_message(source, target), 0
        for latest, parent in seen:
            if latest != 0:
                common = min(common, latest)
            if parent == common_parent:
                break
        return NO_ERROR, "", (0 if common == _NEVER else common)

    def _loop_message(self) -> str:
        return "The tf tree is invalid because it contains a loop.\n" + self._frames_as_string() + "\n"

    def _connectivity_message(self, source: int, target: int) -> str:
        return (f"Could not find a connection between '{self._name(target)}' and '{self._name(source)}' "
                "because they are not part of the same tree.Tf has two or more unconnected trees.")

    def _walk(self, f, t: int, target: int, source: int, chain: list | None = None) -> tuple[int, str]:
        """Walk from source and from target to their common ancestor; (error code, message)."""
        if chain is not None:
            chain.clear()
        if source == target:
            f.finalize(_IDENTITY, t)
            return NO_ERROR, ""
        if t == 0:
            code, msg, t = self._latest_common_time(target, source)
            if code != NO_ERROR:
                return code, msg
        frame = source
        top_parent = frame
        depth = 0
        extrapolation = None
        while frame != 0:
            cache = self._cache(frame)
            if chain is not None:
                chain.append(frame)
            if cache is None:
                top_parent = frame
                break
            parent, err = f.gather(cache, t)
            if parent == 0:
                top_parent = frame
                extrapolation = err
                break
            if frame == target:
                f.finalize(_TARGET_PARENT_OF_SOURCE, t)
                return NO_ERROR, ""
            f.accum(True)
            top_parent = frame
            frame = parent
            depth += 1
            if depth > MAX_GRAPH_DEPTH:
                return LOOKUP_ERROR, self._loop_message()
        frame = target
        depth = 0
        reverse: list[int] = []
        while frame != top_parent:
            cache = self._cache(frame)
            if chain is not None:
                reverse.append(frame)
            if cache is None:
                break
            parent, err = f.gather(cache, t)
            if parent == 0:
                return err.code, (f"{err.message}, when looking up transform from frame [{self._name(source)}] "
                                  f"to frame [{self._name(target)}]")
            if frame == source:
                f.finalize(_SOURCE_PARENT_OF_TARGET, t)
                if chain is not None:
                    chain[:] = reverse
                return NO_ERROR, ""
            f.accum(False)
            frame = parent
            depth += 1
            if depth > MAX_GRAPH_DEPTH:
                return LOOKUP_ERROR, self._loop_message()
        if frame != top_parent:
            if extrapolation is not None:
                return extrapolation.code, (f"{extrapolation.message}, when looking up transform from frame "
                                            f"[{self._name(source)}] to frame [{self._name(target)}]")
            return CONNECTIVITY_ERROR, self._connectivity_message(source, target)
        f.finalize(_FULL_PATH, t)
        if chain is not None:
            _merge_chains(chain, reverse)
        return NO_ERROR, ""

    # ------------------------------------------------------------------ lookups
    def _lookup(self, target_frame: str, source_frame: str, t: int) -> tuple[rot.Quat, rot.Vec, int]:
        with self._lock:
            if target_frame == source_frame:
                if t == 0:
                    cache = self._cache(self._number(target_frame))
                    t = cache.latest_stamp() if cache is not None else 0
                return rot.IDENTITY, rot.ZERO, t
            target = self._validate_or_raise("lookupTransform argument target_frame", target_frame)
            source = self._validate_or_raise("lookupTransform argument source_frame", source_frame)
            acc = _Accum()
            code, msg = self._walk(acc, t, target, source)
            if code != NO_ERROR:
                _raise_for(code, msg)
            return acc.result_q, acc.result_v, acc.time

    def _lookup_full(self, target_frame, target_t, source_frame, source_t, fixed_frame) -> tuple[_Transform, int]:
        with self._lock:
            self._validate_or_raise("lookupTransform argument target_frame", target_frame)
            self._validate_or_raise("lookupTransform argument source_frame", source_frame)
            self._validate_or_raise("lookupTransform argument fixed_frame", fixed_frame)
            q1, v1, _ = self._lookup(fixed_frame, source_frame, source_t)
            q2, v2, t_out = self._lookup(target_frame, fixed_frame, target_t)
        return _Transform.from_quaternion(q2, v2) * _Transform.from_quaternion(q1, v1), t_out

    @staticmethod
    def _message(target_frame: str, source_frame: str, transform: _Transform, t: int):
        q = rot.quaternion(transform.basis)
        msg = TransformStamped()
        sec, nanosec = to_sec_nanosec(t)
        msg.header.stamp = TimeMsg(sec=sec, nanosec=nanosec)
        msg.header.frame_id = target_frame
        msg.child_frame_id = source_frame
        tr = msg.transform.translation
        tr.x, tr.y, tr.z = transform.origin
        r = msg.transform.rotation
        r.x, r.y, r.z, r.w = q
        return msg

    def lookup_transform_core(self, target_frame, source_frame, time):
        """The transform that takes data in ``source_frame`` into ``target_frame`` at ``time``.

        Args:
            target_frame: frame to transform into.
            source_frame: frame the data is in.
            time: ``rclpy.time.Time`` or ``builtin_interfaces/Time``; zero means the latest common time.

        Returns:
            ``geometry_msgs/TransformStamped`` with ``header.frame_id = target_frame``,
            ``child_frame_id = source_frame`` and the time the transform is valid at.

        Raises:
            LookupException, ConnectivityException, ExtrapolationException, InvalidArgumentException.
        """
        target_frame = _frame_string(target_frame, "target_frame")
        source_frame = _frame_string(source_frame, "source_frame")
        q, v, t = self._lookup(target_frame, source_frame, time_point_ns(time))
        return self._message(target_frame, source_frame, _Transform.from_quaternion(q, v), t)

    def lookup_transform_full_core(self, target_frame, target_time, source_frame, source_time, fixed_frame):
        """The transform from ``source_frame`` at ``source_time`` to ``target_frame`` at ``target_time``,
        through ``fixed_frame``, the frame assumed not to move between the two times."""
        target_frame = _frame_string(target_frame, "target_frame")
        source_frame = _frame_string(source_frame, "source_frame")
        fixed_frame = _frame_string(fixed_frame, "fixed_frame")
        transform, t = self._lookup_full(target_frame, time_point_ns(target_time), source_frame,
                                         time_point_ns(source_time), fixed_frame)
        return self._message(target_frame, source_frame, transform, t)

    def _can(self, target: int, source: int, t: int) -> tuple[int, str]:
        if target == 0 or source == 0:
            return 0, "Source or target frame is not yet defined"
        if target == source:
            return 1, ""
        code, msg = self._walk(_CanAccum, t, target, source)
        return (1, "") if code == NO_ERROR else (0, msg)

    def can_transform_core(self, target_frame, source_frame, time) -> tuple[int, str]:
        """(1 if possible else 0, tf2's reason if not): whether ``lookup_transform_core`` would succeed.
        Never raises for a frame or time problem. An int, not a bool, as the real bindings return."""
        target_frame = _frame_string(target_frame, "target_frame")
        source_frame = _frame_string(source_frame, "source_frame")
        t = time_point_ns(time)
        if target_frame == source_frame:
            return 1, ""
        with self._lock:
            target, msg = self._validate_for_message("canTransform argument target_frame", target_frame)
            if target == 0:
                return 0, msg
            source, msg = self._validate_for_message("canTransform argument source_frame", source_frame)
            if source == 0:
                return 0, msg
            return self._can(target, source, t)

    def can_transform_full_core(self, target_frame, target_time, source_frame, source_time,
                                fixed_frame) -> tuple[int, str]:
        """(1 or 0, reason): whether ``lookup_transform_full_core`` would succeed."""
        target_frame = _frame_string(target_frame, "target_frame")
        source_frame = _frame_string(source_frame, "source_frame")
        fixed_frame = _frame_string(fixed_frame, "fixed_frame")
        target_t = time_point_ns(target_time)
        source_t = time_point_ns(source_time)
        with self._lock:
            ids = []
            for what, name in (("target_frame", target_frame), ("source_frame", source_frame),
                               ("fixed_frame", fixed_frame)):
                n, msg = self._validate_for_message(f"canTransform argument {what}", name)
                if n == 0:
                    return 0, msg
                ids.append(n)
            target, source, fixed = ids
            ok, msg = self._can(target, fixed, target_t)
            if not ok:
                return 0, msg
            return self._can(fixed, source, source_t)

    def get_latest_common_time(self, target_frame, source_frame):
        """The latest time at which the chain between the two frames is known, as ``rclpy.time.Time``
        (time zero if every transform of the chain is static)."""
        target_frame = _frame_string(target_frame, "target_frame")
        source_frame = _frame_string(source_frame, "source_frame")
        with self._lock:
            target = self._validate_or_raise("get_latest_common_time", target_frame)
            source = self._validate_or_raise("get_latest_common_time", source_frame)
            code, msg, t = self._latest_common_time(target, source)
        if code != NO_ERROR:
            raise TransformException(msg)
        sec, nanosec = to_sec_nanosec(t)
        return rclpy.time.Time(seconds=sec, nanoseconds=nanosec)

    # ------------------------------------------------------------------ velocity
    def _transform_at(self, target_frame: str, source_frame: str, t_sec: float) -> _Transform:
        q, v, _ = self._lookup(target_frame, source_frame, _seconds_to_ns(t_sec))
        return _Transform.from_quaternion(q, v)

    def _velocity(self, tracking_frame, observation_frame, reference_frame, reference_point,
                  reference_point_frame, t: int, averaging_ns: int):
        with self._lock:
            _code, _msg, latest = self._latest_common_time(self._number(observation_frame),
                                                           self._number(tracking_frame))
            time_s = to_sec(t)
            interval_s = to_sec(averaging_ns)
            end_s = min(time_s + interval_s * 0.5, to_sec(latest))
            start_s = max(0.00001 + interval_s, end_s) - interval_s
            span = end_s - start_s
            start = self._transform_at(observation_frame, tracking_frame, start_s)
            end = self._transform_at(observation_frame, tracking_frame, end_s)
            step = rot.quaternion(rot.matmul(rot.transpose(start.basis), end.basis))
            axis, angle = rot.axis_angle(step)
            o = rot.matvec(start.basis, axis)
            lin = tuple((end.origin[i] - start.origin[i]) / span for i in range(3))
            ang = tuple(o[i] * (angle / span) for i in range(3))
            inverse = self._transform_at(reference_frame, tracking_frame, time_s)
            out_rot = rot.matvec(inverse.basis, ang)
            bv = rot.matvec(inverse.basis, lin)
            oc = rot.cross(inverse.origin, out_rot)
            out_vel = tuple(bv[i] + oc[i] for i in range(3))
            rp_orig = self._transform_at(reference_frame, tracking_frame, time_s).apply(rot.ZERO)
            rp_desired = self._transform_at(reference_frame, reference_point_frame, time_s).apply(reference_point)
            delta = tuple(rp_desired[i] - rp_orig[i] for i in range(3))
            shift = rot.cross(out_rot, delta)
            out_vel = tuple(out_vel[i] + shift[i] for i in range(3))
        return out_vel, out_rot

    def lookupVelocityCore(self, tracking_frame, observation_frame, time, averaging_interval):  # noqa: N802
        """((vx, vy, vz), (wx, wy, wz)) of ``tracking_frame`` seen from ``observation_frame``, by
        differencing its pose over ``averaging_interval`` around ``time``."""
        tracking_frame = _frame_string(tracking_frame, "tracking_frame")
        observation_frame = _frame_string(observation_frame, "observation_frame")
        return self._velocity(tracking_frame, observation_frame, observation_frame, rot.ZERO, tracking_frame,
                              time_point_ns(time), duration_ns(averaging_interval))

    def lookupVelocityFullCore(self, tracking_frame, observation_frame, reference_frame, reference_point,  # noqa: N802
                               reference_point_frame, time, averaging_interval):
        """As ``lookupVelocityCore``, expressed in ``reference_frame`` about ``reference_point`` (a 3-tuple
        in ``reference_point_frame``)."""
        point = tuple(float(c) for c in reference_point)
        if len(point) != 3:
            raise TypeError(f"reference_point must have 3 elements, got {len(point)}")
        for name, value in (("tracking_frame", tracking_frame), ("observation_frame", observation_frame),
                            ("reference_frame", reference_frame), ("reference_point_frame", reference_point_frame)):
            _frame_string(value, name)
        return self._velocity(tracking_frame, observation_frame, reference_frame, point, reference_point_frame,
                              time_point_ns(time), duration_ns(averaging_interval))

    # ------------------------------------------------------------------ introspection
    def _frames_as_string(self) -> str:
        lines = []
        for n in range(1, len(self._frames)):
            cache = self._frames[n]
            if cache is None:
                continue
            st, _ = cache.get_data(0)
            parent = st.parent if st is not None else 0
            lines.append(f"Frame {self._names[n]} exists with parent {self._names[parent]}.\n")
        return "".join(lines)

    def all_frames_as_string(self) -> str:
        """One line per frame with a parent: ``Frame <child> exists with parent <parent>.``"""
        with self._lock:
            return self._frames_as_string()

    def _rate(self, cache) -> float:
        span = cache.latest_stamp() - cache.oldest_stamp()
        return len(cache) * 1e9 / (span if span > 100_000 else 100_000)

    def all_frames_as_yaml(self) -> str:
        """Every frame with data, in tf2's YAML: parent, broadcaster, rate, newest and oldest stamp."""
        with self._lock:
            out = []
            if len(self._frames) == 1:
                out.append("[]")
            for n in range(1, len(self._frames)):
                cache = self._frames[n]
                if cache is None:
                    continue
                st, _ = cache.get_data(0)
                if st is None:
                    continue
                latest, oldest = cache.latest_stamp(), cache.oldest_stamp()
                out.append(
                    f"{self._names[n]}: \n"
                    f"  parent: '{self._names[st.parent]}'\n"
                    f"  broadcaster: '{self._authority.get(n, 'no recorded authority')}'\n"
                    f"  rate: {self._rate(cache):.3f}\n"
                    f"  most_recent_transform: {display(latest)}\n"
                    f"  oldest_transform: {display(oldest)}\n"
                    f"  buffer_length: {to_sec(latest - oldest):.3f}\n"
                )
            return "".join(out)

    def _allFramesAsDot(self, time=None) -> str:  # noqa: N802
        """The frame tree in Graphviz dot, as tf2's view_frames draws it."""
        now = 0 if time is None else time_point_ns(time)
        with self._lock:
            out = ["digraph G {\n"]
            if len(self._frames) == 1:
                out.append('"no tf data recieved"')
            for n in range(1, len(self._frames)):
                cache = self._frames[n]
                if cache is None:
                    continue
                st, _ = cache.get_data(0)
                if st is None:
                    continue
                latest, oldest = cache.latest_stamp(), cache.oldest_stamp()
                line = (f'"{self._names[st.parent]}" -> "{self._names[n]}"[label="'
                        f"Broadcaster: {self._authority.get(n, 'no recorded authority')}\\n"
                        f"Average rate: {self._rate(cache):.3f} Hz\\n"
                        f"Most recent transform: {display(latest)} ")
                if now != 0:
                    line += f"( {to_sec(now - latest):.3f} sec old)"
                line += f'\\nBuffer length: {to_sec(latest - oldest):.3f} sec\\n"];\n'
                out.append(line)
            for n in range(1, len(self._frames)):
                cache = self._frames[n]
                legend = ' subgraph cluster_legend { style=bold; color=black; label ="view_frames Result";\n'
                if cache is None:
                    if now != 0:
                        out.append("edge [style=invis];\n")
                        out.append(legend + f'"Recorded at time: {display(now)}"[ shape=plaintext ] ;\n '
                                   f'}}->"{self._names[n]}";\n')
                    continue
                st, _ = cache.get_data(0)
                parent = st.parent if st is not None else 0
                if self._names[parent] == "NO_PARENT":
                    out.append("edge [style=invis];\n")
                    text = legend
                    if now != 0:
                        text += f'"Recorded at time: {display(now)}"[ shape=plaintext ] ;\n '
                    out.append(text + f'}}->"{self._names[n]}";\n')
            out.append("}")
            return "".join(out)

    def _frameExists(self, frame_id) -> bool:  # noqa: N802
        """Whether the frame has ever been named by a transform."""
        with self._lock:
            return _frame_string(frame_id, "frame_id") in self._ids

    def _getFrameStrings(self) -> list[str]:  # noqa: N802
        """Every frame ever named, in the order they were first seen."""
        with self._lock:
            return list(self._names[1:])

    def _chain(self, target_frame, target_time, source_frame, source_time, fixed_frame) -> list[str]:
        """The frames a full lookup passes through, source side first."""
        target_t = time_point_ns(target_time)
        source_t = time_point_ns(source_time)
        with self._lock:
            source = self._number(_frame_string(source_frame, "source_frame"))
            fixed = self._number(_frame_string(fixed_frame, "fixed_frame"))
            target = self._number(_frame_string(target_frame, "target_frame"))
            source_chain: list[int] = []
            code, msg = self._walk(_Accum(), source_t, fixed, source, source_chain)
            if code != NO_ERROR:
                _raise_for(code, msg)
            if source_t != target_t:
                target_chain: list[int] = []
                code, msg = self._walk(_Accum(), target_t, target, fixed, target_chain)
                if code != NO_ERROR:
                    _raise_for(code, msg)
                m, n = len(target_chain), len(source_chain)
                while m > 0 and n > 0:
                    m -= 1
                    n -= 1
                    if source_chain[n] != target_chain[m]:
                        break
                if n > 0:
                    del source_chain[n - 1:]
                if m < len(target_chain):
                    source_chain.extend(target_chain[: m + 1])
            return [self._name(n) for n in source_chain]


def _merge_chains(chain: list[int], reverse: list[int]) -> None:
    """Join the source-side and target-side frame lists of a walk at their common part (tf2's pruning)."""
    m, n = len(reverse), len(chain)
    while m > 0 and n > 0:
        m -= 1
        n -= 1
        if chain[n] != reverse[m]:
            break
    if n > 0:
        del chain[n - 1:]
    if m < len(reverse):
        chain.extend(reversed(reverse[: m + 1]))
