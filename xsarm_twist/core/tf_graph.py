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

Bounded, and safe against anything a topic can carry:

- only finite, plausible transforms are stored: translations within ``max_translation_m``
  (:data:`MAX_TRANSLATION_M`), unit quaternions, stamps in ``[0, MAX_STAMP_NS]``, frame ids of at
  most :data:`MAX_FRAME_ID_CHARS` characters; each refusal is described in
  :attr:`TfGraph.rejected` and counted by kind in :attr:`TfGraph.counts`;
- a frame keeps its first parent, and a static edge never replaces a moving one nor the reverse:
  a transform that would re-parent a frame (a ``/tf_static`` ``world -> ee`` shortcut of the arm's
  chain, say) is refused;
- ``fixed_parents`` names the arm's own tree (every edge of its URDF): an edge that gives one of its
  frames another parent is refused, static or moving, whatever arrives first, so no other publisher
  (a motion-capture ``world -> ee``, an ``evil -> fingers_link`` before ``/tf_static``) ever holds
  an arm frame; and an edge of the arm's tree that would close a loop through other publishers'
  edges displaces the first of those (counted as ``displaced``): the URDF's edge wins as soon as it
  arrives;
- per moving edge, a stamp further than the cache time from the edge's newest sample is held back
  rather than stored, so one sample stamped years ahead poisons nothing; two in a row that agree
  restart the edge (:mod:`xsarm_twist.core.stamps`);
- moving edges not updated for ``expire_s`` of the caller's clock are dropped; at most
  ``max_frames`` frames, chains at most ``max_depth`` edges from their root, at most
  ``max_samples`` samples per edge. Look-ups, loop checks and inserts cost O(chain length), never
  O(number of frames).
"""

from __future__ import annotations

import bisect
import itertools
import math
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from xsarm_twist.core.lie import (
    inverse_se3,
)
from xsarm_twist.core.stamps import HOLD, RESTART, TIME_JUMP_S, classify_stamp

#: A quaternion whose norm is further than this from 1 is rejected rather than normalised.
QUATERNION_NORM_TOLERANCE = 1e-3
#: Default bound on one edge's translation [m]: a robot's TF tree spans metres, not kilometres.
MAX_TRANSLATION_M = 1e3
#: The largest stamp a ``builtin_interfaces/Time`` with a non-negative int32 ``sec`` carries [ns].
MAX_STAMP_NS = (2**31 - 1) * 1_000_000_000 + 999_999_999
#: Default bounds on the graph: frames, edges from a root to a frame, samples per moving edge.
MAX_FRAMES = 10_000
MAX_DEPTH = 256
MAX_SAMPLES_PER_EDGE = 10_000
#: A frame id longer than this [characters] is refused.
MAX_FRAME_ID_CHARS = 256
#: At most this many frames are named in an unknown-frame error.
_LISTED_FRAMES = 20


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
    #: A sample held back because its stamp is far from the others': (stamp, p, q).
    held: tuple[int, np.ndarray, np.ndarray] | None = None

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


def _pose_matrix(p, q) -> np.ndarray:
    """4×4 pose of a stored translation (3,) [m] and quaternion (x, y, z, w) (already checked finite
    and of plausible norm by :meth:`TfGraph._insert`; normalised here).

    The same rotation as :func:`~xsarm_twist.core.lie.rotation_from_quaternion_xyzw` (to rounding),
    in scalar arithmetic: a look-up composes a few of these per message, where numpy's per-call
    overhead on 4-vectors cost more than the arithmetic.
    """
    x, y, z, w = float(q[0]), float(q[1]), float(q[2]), float(q[3])
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    return np.array([
        [1.0 - (yy + zz), xy - wz, xz + wy, float(p[0])],
        [xy + wz, 1.0 - (xx + zz), yz - wx, float(p[1])],
        [xz - wy, yz + wx, 1.0 - (xx + yy), float(p[2])],
        [0.0, 0.0, 0.0, 1.0],
    ])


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
        self.held: int | None = None

    def admit(self, stamp: int, jump_ns: int) -> bool:
        """Whether ``stamp`` is to be emitted once the chain covers it.

        After the last emitted stamp: yes. Before it: a late sample, never re-emitted; but a stamp
        more than ``jump_ns`` before it is held, and a second one that agrees with it (later, and
        nearer to it than to the last emitted) means the source's clock jumped back: the watch
        restarts from the two.
        """
        last = self.last_emitted
        if last is None or stamp > last:
            self.held = None
            return True
        if stamp >= last - jump_ns:
            return False
        held = self.held
        if held is not None and held < stamp and stamp - held < last - stamp:
            self.last_emitted = None
            self.pending = [held]
            self.held = None
            return True
        self.held = stamp
        return False


class TfGraph:
    """Time-sorted, bounded history of transforms with look-ups, interpolation and chain events.

    Args:
        cache_time_s: Samples older than the newest sample of their edge by more than this are
            dropped [s] (tf2's default is 10 s); a stamp further than this from an edge's newest
            sample is held back (see the module doc).
        max_pending: Bound on stamps waiting for a chain to be complete, per watch.
        expire_s: A moving edge not updated for this long, by the clock of :meth:`set_transforms`,
            is dropped [s]; default ``cache_time_s``.
        max_frames: Most frames the graph holds; transforms naming more are refused.
        max_depth: Most edges between a frame and the root of its tree.
        max_samples: Most samples kept per moving edge.
        max_translation_m: Largest accepted translation of one edge [m].
        fixed_parents: ``{child: parent}`` of the arm's own tree (its URDF's joints): a transform,
            static or moving, giving one of these children another parent is refused even if it
            arrives first; one of these edges displaces other publishers' edges that would make it
            a loop.
        clock: Returns the time [ns] used for expiry when :meth:`set_transforms` is given none;
            default ``time.monotonic_ns``.
    """

    def __init__(
        self,
        cache_time_s: float = 10.0,
        max_pending: int = 1000,
        *,
        expire_s: float | None = None,
        max_frames: int = MAX_FRAMES,
        max_depth: int = MAX_DEPTH,
        max_samples: int = MAX_SAMPLES_PER_EDGE,
        max_translation_m: float = MAX_TRANSLATION_M,
        fixed_parents: Mapping[str, str] | None = None,
        clock: Callable[[], int] | None = None,
    ):
        if not cache_time_s > 0 or not math.isfinite(cache_time_s):
            raise ValueError(f"cache_time_s must be finite and > 0, got {cache_time_s}")
        expire_s = cache_time_s if expire_s is None else expire_s
        if not expire_s > 0 or not math.isfinite(expire_s):
            raise ValueError(f"expire_s must be finite and > 0, got {expire_s}")
        for name, value in (("max_pending", max_pending), ("max_frames", max_frames),
                            ("max_depth", max_depth), ("max_samples", max_samples)):
            if int(value) < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        if not max_translation_m > 0:
            raise ValueError(f"max_translation_m must be > 0, got {max_translation_m}")
        self._cache_ns = int(cache_time_s * 1e9)
        self._expire_ns = int(expire_s * 1e9)
        self._jump_ns = int(TIME_JUMP_S * 1e9)
        self._max_pending = int(max_pending)
        self._max_frames = int(max_frames)
        self._max_depth = int(max_depth)
        self._max_samples = int(max_samples)
        self._max_translation = float(max_translation_m)
        self._fixed_parents = {c.lstrip("/"): p.lstrip("/") for c, p in (fixed_parents or {}).items()}
        self._clock = clock or time.monotonic_ns
        self._edges: dict[str, _Edge] = {}
        self._children: dict[str, set[str]] = {}
        #: Edges from the root of its tree to each known frame (roots: 0); its keys are the frames.
        self._depth: dict[str, int] = {}
        #: Moving edges by child, least recently updated first, with the clock at their update.
        self._updated: OrderedDict[str, int] = OrderedDict()
        self._last_now: int | None = None
        self._watches: list[_Watch] = []
        #: Human-readable reasons for transforms that were not stored, newest last (bounded).
        self.rejected: list[str] = []
        #: How many transforms were refused (or held back, or dropped), by kind.
        self.counts: dict[str, int] = {}
        #: Edge visits made by look-ups, loop checks and depth updates (a measure of their cost).
        self.visits = 0

    # ------------------------------------------------------------------ filling
    def set_transform(self, item: TransformItem, static: bool = False, now_ns: int | None = None) -> bool:
        """Store one transform; see :meth:`set_transforms`."""
        return self.set_transforms([item], static=static, now_ns=now_ns) == 1

    def set_transforms(self, items: Iterable[TransformItem], static: bool = False,
                       now_ns: int | None = None) -> int:
        """Store transforms (one message's worth), then notify watchers once.

        A transform with non-finite or implausible values (see the module doc), an empty or equal
        parent/child, a child that would get a second parent, a loop, a stamp equal to one already
        stored (a duplicate), or one that would exceed the graph's bounds is not stored; the reason
        is appended to :attr:`rejected`. Late samples (older than the newest of their edge, within
        the cache time) are inserted in order, like tf2.

        Args:
            items: The transforms.
            static: From ``/tf_static`` (hold at every time).
            now_ns: The receiver's clock [ns], for expiry; default the graph's clock.

        Returns:
            How many transforms were stored.
        """
        now = int(self._clock() if now_ns is None else now_ns)
        self._expire(now)
        stored = 0
        touched: list[tuple[str, int]] = []
        for item in items:
            reason = self._insert(item, static, now)
            if reason is None:
                stored += 1
                if not static:
                    touched.append((item.child.lstrip("/"), int(item.stamp_ns)))
            else:
                self._reject(reason)
        # a static edge can complete a chain whose moving samples are already waiting
        if self._watches and (touched or (static and stored)):
            self._notify(touched)
        return stored

    def _reject(self, reason: tuple[str, str] | str) -> None:
        kind, text = reason if isinstance(reason, tuple) else ("other", reason)
        self.counts[kind] = self.counts.get(kind, 0) + 1
        self.rejected.append(text)
        if len(self.rejected) > 100:
            del self.rejected[:-100]

    def _insert(self, item: TransformItem, static: bool, now: int) -> tuple[str, str] | None:
        parent, child = str(item.parent).lstrip("/"), str(item.child).lstrip("/")
        if not parent or not child:
            return "frame_id", f"empty frame id in {item.parent!r} -> {item.child!r}"
        if len(parent) > MAX_FRAME_ID_CHARS or len(child) > MAX_FRAME_ID_CHARS:
            return "frame_id", (f"frame id of {max(len(parent), len(child))} characters "
                                f"(MAX_FRAME_ID_CHARS is {MAX_FRAME_ID_CHARS}): {parent[:40]!r} -> {child[:40]!r}")
        if parent == child:
            return "frame_id", f"frame {child!r} cannot be its own parent"
        # structure first: the cheap refusals (a flood of names costs a few dict look-ups each)
        fixed = self._fixed_parents.get(child)
        if fixed is not None and fixed != parent:
            return "foreign", (f"{parent} -> {child}: {child!r} belongs to the arm's tree under {fixed!r} "
                               f"(its URDF); a transform from {parent!r} would replace it: refused")
        edge = self._edges.get(child)
        if edge is not None:
            if edge.parent != parent:
                return "parent", (f"{parent} -> {child}: frame {child!r} already has parent {edge.parent!r}; "
                                  f"refused (a frame keeps its parent)")
            if edge.static != static:
                kind = "static (/tf_static)" if edge.static else "moving (/tf)"
                return "parent", (f"{parent} -> {child}: this edge is {kind}; a "
                                  f"{'static' if static else 'moving'} transform cannot replace it")
        elif len(self._depth) >= self._max_frames and child not in self._depth:
            return "full", (f"{parent} -> {child}: the TF graph holds its maximum of {self._max_frames} "
                            f"frames (max_frames); moving frames not updated for "
                            f"{self._expire_ns * 1e-9:g} s are dropped")
        try:
            t = [float(v) for v in item.translation]
            r = [float(v) for v in item.quaternion_xyzw]
        except (TypeError, ValueError):
            t, r = [], []
        if len(t) != 3 or len(r) != 4:
            return "value", f"{parent} -> {child}: translation must have 3 values and quaternion 4"
        if not all(math.isfinite(v) for v in t + r):
            return "value", f"{parent} -> {child}: non-finite translation or rotation"
        if math.hypot(*t) > self._max_translation:
            return "value", (f"{parent} -> {child}: translation of {math.hypot(*t):.3g} m is beyond the "
                             f"plausible {self._max_translation:g} m (max_translation_m)")
        if abs(math.hypot(*r) - 1.0) > QUATERNION_NORM_TOLERANCE:
            return "value", f"{parent} -> {child}: quaternion norm {math.hypot(*r):.6g} is not 1"
        stamp = int(item.stamp_ns)
        if not static and not 0 <= stamp <= MAX_STAMP_NS:
            return "stamp", (f"{parent} -> {child}: stamp {stamp} ns is outside [0, {MAX_STAMP_NS}] ns "
                             f"(MAX_STAMP_NS, what a ROS Time carries)")
        p = np.array(t)
        q = np.array(r)
        q = q / float(np.linalg.norm(q))
        if edge is None:
            reason = self._add_edge(parent, child, static)
            if reason is not None:
                return reason
            edge = self._edges[child]
        if static:
            edge.stamps[:] = [stamp]
            edge.translations[:] = [p]
            edge.quaternions[:] = [q]
            return None
        reason = self._add_sample(edge, parent, child, stamp, p, q)
        if reason is None:
            self._updated[child] = now
            self._updated.move_to_end(child)
        if not edge.stamps:  # a new edge whose first sample was refused
            self._remove_edge(child)
        return reason

    def _add_sample(self, edge: _Edge, parent: str, child: str, stamp: int, p, q) -> tuple[str, str] | None:
        stamps = edge.stamps
        newest = stamps[-1] if stamps else None
        held = edge.held[0] if edge.held is not None else None
        status = classify_stamp(stamp, newest, held, self._cache_ns)
        if status == HOLD:
            edge.held = (stamp, p, q)
            return "jump", (f"{parent} -> {child}: stamp {stamp * 1e-9:.9f} s is "
                            f"{(stamp - newest) * 1e-9:+.6g} s from the edge's newest sample, more than the "
                            f"cache time: held back (a second sample near it restarts the edge)")
        if status == RESTART:
            h_stamp, h_p, h_q = edge.held
            stamps.clear()
            edge.translations.clear()
            edge.quaternions.clear()
            stamps.append(h_stamp)
            edge.translations.append(h_p)
            edge.quaternions.append(h_q)
            self.counts["restart"] = self.counts.get("restart", 0) + 1
        edge.held = None
        i = bisect.bisect_left(stamps, stamp)
        if i < len(stamps) and stamps[i] == stamp:
            return "duplicate", f"{parent} -> {child}: duplicate stamp {stamp * 1e-9:.9f} s ignored"
        stamps.insert(i, stamp)
        edge.translations.insert(i, p)
        edge.quaternions.insert(i, q)
        cutoff = stamps[-1] - self._cache_ns
        k = bisect.bisect_left(stamps, cutoff) if stamps[0] < cutoff else 0
        k = max(k, len(stamps) - self._max_samples)
        if k > 0:
            del stamps[:k], edge.translations[:k], edge.quaternions[:k]
        return None

    # ------------------------------------------------------------------ structure
    def _add_edge(self, parent: str, child: str, static: bool) -> tuple[str, str] | None:
        """Link a new edge parent -> child, if it makes no loop and stays within the bounds."""
        new_frames = (parent not in self._depth) + (child not in self._depth)
        if new_frames and len(self._depth) + new_frames > self._max_frames:
            return "full", (f"{parent} -> {child}: the TF graph holds its maximum of {self._max_frames} "
                            f"frames (max_frames); moving frames not updated for "
                            f"{self._expire_ns * 1e-9:g} s are dropped")
        depth_parent = self._depth.get(parent, 0)
        subtree = self._subtree(child) if child in self._children else [child]
        if isinstance(subtree, tuple):
            return subtree
        if child in self._children and self._is_ancestor(child, parent):
            if self._fixed_parents.get(child) != parent or not self._displace_foreign(child, parent):
                return "loop", f"{parent} -> {child}: would make a loop in the tree"
            # the loop went through another publisher's edge, now gone: the depths changed
            return self._add_edge(parent, child, static)
        height = max(self._depth[f] for f in subtree) - self._depth[child] if child in self._depth else 0
        if depth_parent + 1 + height > self._max_depth:
            return "depth", (f"{parent} -> {child}: the chain would be {depth_parent + 1 + height} edges deep, "
                             f"more than max_depth {self._max_depth}")
        self._depth.setdefault(parent, 0)
        shift = depth_parent + 1 - self._depth.get(child, 0)
        for f in subtree:
            self._depth[f] = self._depth.get(f, 0) + shift
        self._edges[child] = _Edge(parent=parent, static=static)
        self._children.setdefault(parent, set()).add(child)
        return None

    def _subtree(self, frame: str) -> list[str] | tuple[str, str]:
        """``frame`` and every frame below it (frame first); a reason if that exceeds the bounds."""
        out, stack = [frame], [frame]
        while stack:
            for c in self._children.get(stack.pop(), ()):
                out.append(c)
                stack.append(c)
                self.visits += 1
                if len(out) > self._max_frames:
                    return "full", f"subtree of {frame!r} exceeds max_frames"
        return out

    def _is_ancestor(self, frame: str, of: str) -> bool:
        """Is ``frame`` on the path from ``of`` to its root (``of`` included)? At most max_depth steps."""
        f = of
        for _ in range(self._max_depth + 1):
            self.visits += 1
            if f == frame:
                return True
            edge = self._edges.get(f)
            if edge is None:
                return False
            f = edge.parent
        return False

    def _displace_foreign(self, frame: str, below: str) -> bool:
        """Remove the first edge on the path from ``below`` up to ``frame`` that is not the arm's.

        Called when the arm's edge ``below -> frame`` would close a loop: ``frame`` is an ancestor
        of ``below``, and the arm's tree alone has no loop, so some edge on that path belongs to
        another publisher. Returns False when there is none (a loop in ``fixed_parents`` itself).
        At most max_depth steps.
        """
        f = below
        for _ in range(self._max_depth + 1):
            self.visits += 1
            edge = self._edges.get(f)
            if f == frame or edge is None:
                return False
            if self._fixed_parents.get(f) != edge.parent:
                self._remove_edge(f)
                self._reject(("displaced", f"{edge.parent} -> {f}: removed, it closed a loop with the arm's "
                                           f"edge {below} -> {frame} (its URDF)"))
                return True
            f = edge.parent
        return False

    def _remove_edge(self, child: str) -> None:
        edge = self._edges.pop(child, None)
        if edge is None:
            return
        self._updated.pop(child, None)
        kids = self._children.get(edge.parent)
        if kids is not None:
            kids.discard(child)
            if not kids:
                del self._children[edge.parent]
        # the child becomes the root of its subtree
        subtree = self._subtree(child)
        if isinstance(subtree, list):
            shift = self._depth.get(child, 0)
            for f in subtree:
                self._depth[f] -= shift
        for frame in (child, edge.parent):
            if frame not in self._edges and frame not in self._children:
                self._depth.pop(frame, None)

    def _expire(self, now: int) -> None:
        """Drop moving edges not updated for expire_s (a clock that went back restarts the count)."""
        if self._last_now is not None and now < self._last_now:
            for child in self._updated:
                self._updated[child] = now
        self._last_now = now
        limit = now - self._expire_ns
        while self._updated:
            child, t = next(iter(self._updated.items()))
            if t >= limit:
                break
            self._remove_edge(child)
            self.counts["expired"] = self.counts.get("expired", 0) + 1

    def clear(self) -> None:
        """Forget every transform (e.g. after a clock jump backwards)."""
        self._edges.clear()
        self._children.clear()
        self._depth.clear()
        self._updated.clear()
        for w in self._watches:
            w.last_emitted = None
            w.pending.clear()

    # ------------------------------------------------------------------ queries
    def frames(self) -> set[str]:
        """All frame ids that appear as parent or child."""
        return set(self._depth)

    def parent(self, frame: str) -> str | None:
        """The parent of ``frame``, or None for a root or an unknown frame."""
        edge = self._edges.get(frame.lstrip("/"))
        return None if edge is None else edge.parent

    def __len__(self) -> int:
        """The number of frames."""
        return len(self._depth)

    def _path_to_root(self, frame: str) -> list[str]:
        if frame not in self._depth:
            known = sorted(itertools.islice(self._depth, _LISTED_FRAMES))
            more = f" and {len(self._depth) - len(known)} more" if len(self._depth) > len(known) else ""
            raise UnknownFrameError(
                f"frame {frame!r} does not exist; known frames: {known or 'none yet'}{more}"
            )
        path = [frame]
        while path[-1] in self._edges:
            path.append(self._edges[path[-1]].parent)
        self.visits += len(path)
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

    def _compose(self, edges_child_first: list[str], stamp_ns: int | None) -> np.ndarray:
        """Pose of the first child in the common ancestor: product of edges from the top down."""
        T = np.eye(4)
        for child in reversed(edges_child_first):
            p, q = self._edges[child].sample(stamp_ns, child)
            T = T @ _pose_matrix(p, q)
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
                waiting = {stamp for _, stamp in touched if w.admit(stamp, self._jump_ns)}
                w.pending = sorted(set(w.pending) | waiting)[-self._max_pending:]
                continue
            members = set(t_edges) | set(s_edges)
            moving = [c for c in members if not self._edges[c].static]
            if not moving:
                continue
            new = sorted({stamp for child, stamp in touched if child in members})
            for stamp in new:
                if w.admit(stamp, self._jump_ns):
                    bisect.insort(w.pending, stamp)
            # keep the distinct, bounded set of waiting stamps
            w.pending = sorted(set(w.pending))[-self._max_pending:]
            latest = min(self._edges[c].stamps[-1] for c in moving)
            ready = [s for s in w.pending if s <= latest]
            # a stamp more than the cache time ahead of the chain can never be covered (an edge
            # that far ahead is held back): it would only take a place in the bounded list
            w.pending = [s for s in w.pending if latest < s <= latest + self._cache_ns]
            for stamp in ready:
                try:
                    T = self.lookup(w.target, w.source, stamp)
                except TfError:
                    continue  # older than some edge's first sample
                w.last_emitted = stamp
                w.callback(stamp, T)
