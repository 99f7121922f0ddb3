"""One frame's history of transforms to its parent: tf2's TimeCache and StaticCache.

A ``TimeCache`` keeps the samples of the last ``cache_time`` (measured back from its newest sample,
pruned before each insertion), answers a time between two samples by interpolation (translation
linearly, rotation by slerp) when both samples name the same parent, and refuses anything outside
its span with tf2's extrapolation messages. Time zero means its newest sample. A ``StaticCache``
holds one sample that is valid at every time and never expires, not even on ``clear()``.
"""

from __future__ import annotations

import bisect

from . import _rotation as rot
from ._time import display

# Error codes as tf2's TF2Error has them (only the ones a cache produces, and the walk's own).
NO_ERROR = 0
LOOKUP_ERROR = 1
CONNECTIVITY_ERROR = 2
EXTRAPOLATION_ERROR = 3
BACKWARD_EXTRAPOLATION_ERROR = 7
FORWARD_EXTRAPOLATION_ERROR = 8
NO_DATA_FOR_EXTRAPOLATION_ERROR = 9


class Storage:
    """One transform sample: child frame -> parent frame at ``stamp`` (ns), by frame number."""

    __slots__ = ("stamp", "rotation", "translation", "parent", "child")

    def __init__(self, stamp: int, rotation: rot.Quat, translation: rot.Vec, parent: int, child: int):
        self.stamp = stamp
        self.rotation = rotation
        self.translation = translation
        self.parent = parent
        self.child = child

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, Storage)
            and self.rotation == other.rotation
            and self.translation == other.translation
            and self.stamp == other.stamp
            and self.parent == other.parent
            and self.child == other.child
        )

    __hash__ = None  # mutable, compared by value

    def at(self, stamp: int) -> Storage:
        return Storage(stamp, self.rotation, self.translation, self.parent, self.child)


class CacheError:
    """Why a cache could not answer: a tf2 error code and tf2's message."""

    __slots__ = ("code", "message")

    def __init__(self, code: int, message: str):
        self.code = code
        self.message = message


def _no_data(t: int, only: int) -> CacheError:
    return CacheError(
        NO_DATA_FOR_EXTRAPOLATION_ERROR,
        f"Lookup would require extrapolation at time {display(t)}, but only time {display(only)} is in the buffer",
    )


def _future(t: int, latest: int) -> CacheError:
    return CacheError(
        FORWARD_EXTRAPOLATION_ERROR,
        f"Lookup would require extrapolation into the future.  Requested time {display(t)} "
        f"but the latest data is at time {display(latest)}",
    )


def _past(t: int, earliest: int) -> CacheError:
    return CacheError(
        BACKWARD_EXTRAPOLATION_ERROR,
        f"Lookup would require extrapolation into the past.  Requested time {display(t)} "
        f"but the earliest data is at time {display(earliest)}",
    )


class TimeCache:
    """The samples of one non-static frame, oldest first."""

    is_static = False

    def __init__(self, max_storage_time_ns: int):
        self.max_storage_time = max_storage_time_ns
        self._stamps: list[int] = []
        self._items: list[Storage] = []

    def _closest(self, t: int) -> tuple[Storage | None, Storage | None, CacheError | None]:
        """(older, newer, error): one sample (newer None), two around ``t``, or an error."""
        items = self._items
        if not items:
            return None, None, _no_data(t, 0)
        if t == 0:
            return items[-1], None, None
        if len(items) == 1:
            if items[0].stamp == t:
                return items[0], None, None
            return None, None, _no_data(t, items[0].stamp)
        latest = items[-1].stamp
        earliest = items[0].stamp
        if t == latest:
            return items[-1], None, None
        if t == earliest:
            return items[0], None, None
        if t > latest:
            return None, None, _future(t, latest)
        if t < earliest:
            return None, None, _past(t, earliest)
        # the newest sample at or before t, and the one after it
        i = bisect.bisect_right(self._stamps, t) - 1
        return items[i], items[i + 1], None

    def get_data(self, t: int) -> tuple[Storage | None, CacheError | None]:
        """The transform at ``t`` (interpolated between two samples of the same parent)."""
        one, two, err = self._closest(t)
        if err is not None:
            return None, err
        if two is None:
            return one, None
        if one.parent != two.parent:
            return one, None
        if two.stamp == one.stamp:
            return two, None
        ratio = (t - one.stamp) / (two.stamp - one.stamp)
        return Storage(
            one.stamp,
            rot.slerp(one.rotation, two.rotation, ratio),
            rot.lerp(one.translation, two.translation, ratio),
            one.parent,
            one.child,
        ), None

    def get_parent(self, t: int) -> tuple[int, CacheError | None]:
        """The parent frame number at ``t`` (0 with an error if ``t`` is outside the cache)."""
        one, _two, err = self._closest(t)
        if err is not None:
            return 0, err
        return one.parent, None

    def insert(self, data: Storage) -> bool:
        """Add a sample; False (and nothing stored) if it is older than the cache's span."""
        latest = self.latest_stamp()
        self._prune()
        if self._items and data.stamp < latest - self.max_storage_time:
            return False
        pos = bisect.bisect_right(self._stamps, data.stamp)
        j = pos - 1
        while j >= 0 and self._stamps[j] == data.stamp:
            if self._items[j] == data:
                return True
            j -= 1
        self._stamps.insert(pos, data.stamp)
        self._items.insert(pos, data)
        return True

    def _prune(self) -> None:
        if not self._items:
            return
        cutoff = self._items[-1].stamp
        n = 0
        for stamp in self._stamps:
            if stamp + self.max_storage_time < cutoff:
                n += 1
            else:
                break
        if n:
            del self._stamps[:n]
            del self._items[:n]

    def clear(self) -> None:
        self._stamps.clear()
        self._items.clear()

    def __len__(self) -> int:
        return len(self._items)

    def latest_time_and_parent(self) -> tuple[int, int]:
        if not self._items:
            return 0, 0
        newest = self._items[-1]
        return newest.stamp, newest.parent

    def latest_stamp(self) -> int:
        return self._items[-1].stamp if self._items else 0

    def oldest_stamp(self) -> int:
        return self._items[0].stamp if self._items else 0


class StaticCache:
    """The one sample of a static frame: valid at every time, never pruned, kept by ``clear()``."""

    is_static = True

    def __init__(self):
        self._data = Storage(0, rot.IDENTITY, rot.ZERO, 0, 0)

    def get_data(self, t: int) -> tuple[Storage, None]:
        return self._data.at(t), None

    def get_parent(self, t: int) -> tuple[int, None]:
        return self._data.parent, None

    def insert(self, data: Storage) -> bool:
        self._data = data
        return True

    def clear(self) -> None:
        """A static transform survives ``clear()``, as in tf2."""

    def __len__(self) -> int:
        return 1

    def latest_time_and_parent(self) -> tuple[int, int]:
        return 0, self._data.parent

    def latest_stamp(self) -> int:
        return 0

    def oldest_stamp(self) -> int:
        return 0
