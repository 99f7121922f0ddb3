"""A TF graph: time-stamped rigid transforms between named frames, looked up and interpolated.

Pure Python + numpy (no rclpy) so it can be filled and tested by hand, and so the offline analysis
uses it too; the nodes and the recording reader feed it from ``/tf`` and ``/tf_static`` messages
through :func:`tf_message_items` (any object shaped like ``tf2_msgs/TFMessage``).

Conventions follow tf2_ros: ``lookup(target, source, t)`` returns ``T_target_source``, the pose of
``source`` in ``target`` (``p_target = T_target_source @ p_source``). Each frame has one parent.
Stamps are integer nanoseconds. Between two samples of an edge the translation is interpolated
linearly and the rotation by slerp; outside an edge's samples nothing is extrapolated
(:class:`ExtrapolationError`). Static edges hold at every time.

:meth:`TfGraph.watch` tells a listener each time a new sample of a chosen chain becomes available:
for every stamp carried by an edge of the chain, once every moving edge of the chain covers that
stamp, the callback receives ``(stamp_ns, T_target_source)``, in increasing stamp order. With
robot_state_publisher (all moving joints in one message, one stamp) that is exactly one sample per
joint state, stamped with the joint state's stamp: the twist monitor is driven by these events.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from xsarm_twist.core.lie import (
    inverse_se3,
    pose_from_translation_quaternion_xyzw,
)

#: A quaternion whose norm is further than this from 1 is rejected rather than normalised.
QUATERNION_NORM_TOLERANCE = 1e-3


class TfError(Exception):
    """Base of the TF graph's look-up errors."""


class UnknownFrameError(TfError, LookupError):
    """A frame that no transform has named."""


class ConnectivityError(TfError, LookupError):
    """Two frames that are not in the same tree."""


class ExtrapolationError(TfError, LookupError):
    """A time outside the samples of a moving edge."""


@dataclass(frozen=True)
class TransformItem:
    """One transform as received: pose of ``child`` in ``parent`` at ``stamp_ns``.

    Attributes:
        parent: Parent frame id.
        child: Child frame id.
        stamp_ns: Stamp [ns].
        translation: Translation of child in parent [m], shape (3,).
        quaternion_xyzw: Rotation of child in parent as (x, y, z, w).
    """

    parent: str
    child: str
    stamp_ns: int
    translation: tuple[float, float, float]
    quaternion_xyzw: tuple[float, float, float, float]


def stamp_to_ns(stamp) -> int:
    """A ``builtin_interfaces/Time`` (or any object with ``sec``, ``nanosec``) → integer ns."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def tf_message_items(msg) -> list[TransformItem]:
    """A ``tf2_msgs/TFMessage`` (or a decoded copy of one) → :class:`TransformItem` list.

    Nothing is validated here: :meth:`TfGraph.set_transforms` rejects what cannot be used.
    """
    items = []
    for ts in msg.transforms:
        t, r = ts.transform.translation, ts.transform.rotation
        items.append(
            TransformItem(
                parent=ts.header.frame_id,
                child=ts.child_frame_id,
                stamp_ns=stamp_to_ns(ts.header.stamp),
                translation=(float(t.x), float(t.y), float(t.z)),
                quaternion_xyzw=(float(r.x), float(r.y), float(r.z), float(r.w)),
            )
        )
    return items


@dataclass
class _Edge:
    parent: str
    static: bool
    stamps: list[int] = field(default_factory=list)
    translations: list[np.ndarray] = field(default_factory=list)
    quaternions: list[np.ndarray] = field(default_factory=list)

    def sample(self, stamp_ns: int | None, child: str) -> tuple[np.ndarray, np.ndarray]:
        if self.static or stamp_ns is None:
            return self.translations[-1], self.quaternions[-1]
        stamps = self.stamps
        if stamp_ns < stamps[0] or stamp_ns > stamps[-1]:
            raise ExtrapolationError(
                f"{self.parent} -> {child}: requested time {stamp_ns * 1e-9:.9f} s is outside the data "
                f"[{stamps[0] * 1e-9:.9f}, {stamps[-1] * 1e-9:.9f}] s"
            )
        i = bisect.bisect_left(stamps, stamp_ns)
        if stamps[i] == stamp_ns:
            return self.translations[i], self.quaternions[i]
        t0, t1 = stamps[i - 1], stamps[i]
        a = (stamp_ns - t0) / (t1 - t0)
        p = (1.0 - a) * self.translations[i - 1] + a * self.translations[i]
        return p, _slerp(self.quaternions[i - 1], self.quaternions[i], a)


def _slerp(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions (x, y, z, w), shortest arc."""
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:  # nearly parallel: normalised lerp is exact to ~1e-13 here and avoids 0/0
        q = q0 + a * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    s = math.sin(theta)
    return (math.sin((1.0 - a) * theta) / s) * q0 + (math.sin(a * theta) / s) * q1


class _Watch:
    def __init__(self, target: str, source: str, callback: Callable[[int, np.ndarray], None]):
        self.target = target
        self.source = source
        self.callback = callback
        self.last_emitted: int | None = None
        self.pending: list[int] = []


class TfGraph:
    """Time-sorted, bounded history of transforms with look-ups, interpolation and chain events.

    Args:
        cache_time_s: Samples older than the newest sample of their edge by more than this are
            dropped [s] (tf2's default is 10 s).
        max_pending: Bound on stamps waiting for a chain to be complete, per watch.
    """

    def __init__(self, cache_time_s: float = 10.0, max_pending: int = 1000):
        if not cache_time_s > 0:
            raise ValueError(f"cache_time_s must be > 0, got {cache_time_s}")
        self._cache_ns = int(cache_time_s * 1e9)
        self._edges: dict[str, _Edge] = {}
        self._watches: list[_Watch] = []
        self._max_pending = max_pending
        #: Human-readable reasons for transforms that were not stored, newest last (bounded).
        self.rejected: list[str] = []

    # ------------------------------------------------------------------ filling
    def set_transform(self, item: TransformItem, static: bool = False) -> bool:
        """Store one transform; see :meth:`set_transforms`."""
        return self.set_transforms([item], static=static) == 1

    def set_transforms(self, items: Iterable[TransformItem], static: bool = False) -> int:
        """Store transforms (one message's worth), then notify watchers once.

        A transform with non-finite values, a quaternion far from unit norm, an empty or equal
        parent/child, a child that would get a second parent, or a stamp equal to one already stored
        (a duplicate) is not stored; the reason is appended to :attr:`rejected`. Late samples (older
        than the newest of their edge) are inserted in order, like tf2.

        Returns:
            How many transforms were stored.
        """
        stored = 0
        touched: list[tuple[str, int]] = []
        for item in items:
            reason = self._insert(item, static)
            if reason is None:
                stored += 1
                if not static:
                    touched.append((item.child, item.stamp_ns))
            else:
                self._reject(reason)
        # a static edge can complete a chain whose moving samples are already waiting
        if self._watches and (touched or (static and stored)):
            self._notify(touched)
        return stored

    def _reject(self, reason: str) -> None:
        self.rejected.append(reason)
        if len(self.rejected) > 100:
            del self.rejected[:-100]

    def _insert(self, item: TransformItem, static: bool) -> str | None:
        parent, child = item.parent.lstrip("/"), item.child.lstrip("/")
        if not parent or not child:
            return f"empty frame id in {item.parent!r} -> {item.child!r}"
        if parent == child:
            return f"frame {child!r} cannot be its own parent"
        p = np.asarray(item.translation, dtype=float)
        q = np.asarray(item.quaternion_xyzw, dtype=float)
        if p.shape != (3,) or q.shape != (4,):
            return f"{parent} -> {child}: translation must have 3 values and quaternion 4"
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
            return f"{parent} -> {child}: non-finite translation or rotation"
        norm = float(np.linalg.norm(q))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            return f"{parent} -> {child}: quaternion norm {norm:.6g} is not 1"
        q = q / norm
        if self._would_loop(parent, child):
            return f"{parent} -> {child}: would make a loop in the tree"
        edge = self._edges.get(child)
        if edge is None or edge.static != static or edge.parent != parent:
            if edge is not None and edge.parent != parent and not static and not edge.static:
                return f"frame {child!r} already has parent {edge.parent!r}; got {parent!r}"
            edge = _Edge(parent=parent, static=static)
            self._edges[child] = edge
        if static:
            edge.stamps[:] = [int(item.stamp_ns)]
            edge.translations[:] = [p]
            edge.quaternions[:] = [q]
            return None
        stamp = int(item.stamp_ns)
        i = bisect.bisect_left(edge.stamps, stamp)
        if i < len(edge.stamps) and edge.stamps[i] == stamp:
            return f"{parent} -> {child}: duplicate stamp {stamp * 1e-9:.9f} s ignored"
        if edge.stamps and stamp < edge.stamps[-1] - self._cache_ns:
            return f"{parent} -> {child}: stamp {stamp * 1e-9:.9f} s is older than the cache"
        edge.stamps.insert(i, stamp)
        edge.translations.insert(i, p)
        edge.quaternions.insert(i, q)
        cutoff = edge.stamps[-1] - self._cache_ns
        if edge.stamps[0] < cutoff:
            k = bisect.bisect_left(edge.stamps, cutoff)
            del edge.stamps[:k], edge.translations[:k], edge.quaternions[:k]
        return None

    def _would_loop(self, parent: str, child: str) -> bool:
        frame, seen = parent, 0
        while frame in self._edges and seen <= len(self._edges):
            frame = self._edges[frame].parent
            if frame == child:
                return True
            seen += 1
        return False

    def clear(self) -> None:
        """Forget every transform (e.g. after a clock jump backwards)."""
        self._edges.clear()
        for w in self._watches:
            w.last_emitted = None
            w.pending.clear()

    # ------------------------------------------------------------------ queries
    def frames(self) -> set[str]:
        """All frame ids that appear as parent or child."""
        return set(self._edges) | {e.parent for e in self._edges.values()}

    def _path_to_root(self, frame: str) -> list[str]:
        if frame not in self.frames():
            raise UnknownFrameError(
                f"frame {frame!r} does not exist; known frames: {sorted(self.frames()) or 'none yet'}"
            )
        path = [frame]
        while path[-1] in self._edges:
            path.append(self._edges[path[-1]].parent)
        return path

    def chain(self, target: str, source: str) -> tuple[list[str], list[str]]:
        """Children of the edges from the common ancestor down to target, and down to source."""
        up_t, up_s = self._path_to_root(target), self._path_to_root(source)
        if up_t[-1] != up_s[-1]:
            raise ConnectivityError(
                f"{target!r} and {source!r} are not connected (roots {up_t[-1]!r} and {up_s[-1]!r})"
            )
        common = set(up_t) & set(up_s)
        t_edges = [f for f in up_t if f not in common]
        s_edges = [f for f in up_s if f not in common]
        return t_edges, s_edges

    def _moving_edges(self, target: str, source: str) -> list[str]:
        t_edges, s_edges = self.chain(target, source)
        return [c for c in t_edges + s_edges if not self._edges[c].static]

    def latest_common_time(self, target: str, source: str) -> int | None:
        """Newest stamp [ns] at which the chain can be evaluated; None when all its edges are static."""
        moving = self._moving_edges(target, source)
        if not moving:
            return None
        latest = min(self._edges[c].stamps[-1] for c in moving)
        earliest = max(self._edges[c].stamps[0] for c in moving)
        if latest < earliest:
            raise ExtrapolationError(f"{target} <- {source}: the moving edges' data do not overlap in time")
        return latest

    def lookup(self, target: str, source: str, stamp_ns: int | None = None) -> np.ndarray:
        """Return ``T_target_source`` (4×4) at ``stamp_ns``, or at the latest common time if None.

        Raises:
            UnknownFrameError, ConnectivityError, ExtrapolationError.
        """
        if target == source:
            self._path_to_root(target)
            return np.eye(4)
        if stamp_ns is None:
            stamp_ns = self.latest_common_time(target, source)
        t_edges, s_edges = self.chain(target, source)
        T_anc_target = self._compose(t_edges, stamp_ns)
        T_anc_source = self._compose(s_edges, stamp_ns)
        return inverse_se3(T_anc_target) @ T_anc_source

    def can_transform(self, target: str, source: str, stamp_ns: int | None = None) -> bool:
        try:
            self.lookup(target, source, stamp_ns)
        except TfError:
            return False
        return True

    def _compose(self, edges_child_first: list[str], stamp_ns: int | None) -> np.ndarray:
        """Pose of the first child in the common ancestor: product of edges from the top down."""
        T = np.eye(4)
        for child in reversed(edges_child_first):
            p, q = self._edges[child].sample(stamp_ns, child)
            T = T @ pose_from_translation_quaternion_xyzw(p, q)
        return T

    # ------------------------------------------------------------------ events
    def watch(self, target: str, source: str, callback: Callable[[int, np.ndarray], None]) -> _Watch:
        """Call ``callback(stamp_ns, T_target_source)`` for each new sample of the chain.

        The frames need not exist yet. Returns a handle for :meth:`unwatch`.
        """
        w = _Watch(target, source, callback)
        self._watches.append(w)
        return w

    def unwatch(self, handle: _Watch) -> None:
        self._watches.remove(handle)

    def _notify(self, touched: list[tuple[str, int]]) -> None:
        for w in self._watches:
            try:
                t_edges, s_edges = self.chain(w.target, w.source)
            except TfError:
                # not connected yet (e.g. /tf_static not received): keep the samples for later
                w.pending = sorted(set(w.pending) | {stamp for _, stamp in touched})[-self._max_pending:]
                continue
            members = set(t_edges) | set(s_edges)
            moving = [c for c in members if not self._edges[c].static]
            if not moving:
                continue
            new = sorted({stamp for child, stamp in touched if child in members})
            for stamp in new:
                if w.last_emitted is None or stamp > w.last_emitted:
                    bisect.insort(w.pending, stamp)
            # keep the distinct, bounded set of waiting stamps
            w.pending = sorted(set(w.pending))[-self._max_pending:]
            latest = min(self._edges[c].stamps[-1] for c in moving)
            ready = [s for s in w.pending if s <= latest]
            w.pending = [s for s in w.pending if s > latest]
            for stamp in ready:
                try:
                    T = self.lookup(w.target, w.source, stamp)
                except TfError:
                    continue  # older than some edge's first sample
                w.last_emitted = stamp
                w.callback(stamp, T)
