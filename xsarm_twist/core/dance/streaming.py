"""Bounded-memory bookkeeping of a dance prediction: the servo motion and the twist ticks.

A prediction at 1 kHz over the longest legal dance (600 s) has 600 000 ticks. Two records used to
grow with every tick as Python objects: the servo bank's plans (one per goal change, every piece
as Python floats) and the twist ticks (a full tracker step with a dozen small arrays each), about
2–3 kB per tick, several GB for such a dance. This module keeps both at a fixed cost per tick:

- :class:`ChunkedStates` records the bank's motion with a fresh motion trace (the servo model's
  ``MotionTrace``) every :data:`CHUNK_TICKS` ticks and evaluates each chunk's step times as soon as
  the chunk is over, into one preallocated (N, n) array of positions and one of velocities. A
  trace started at tick k holds the plans active then and every later one, so the states of the
  chunk's times (all after its start) are the same floats as from one trace over the whole dance.
- :class:`TwistTickLog` keeps, of each twist tick, what the checks and the reports read (tick,
  time, segment, command, reference pose, path error) in arrays (15 numbers per tick)
  and gives them back as :class:`TickRecord` rows with the same attribute names as
  :class:`~xsarm_twist.core.dance.player.TickCommand` (``tick.twist.position_error_m`` etc.).

Units: s, rad, rad/s, m.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any, NamedTuple

import numpy as np

__all__ = ["CHUNK_TICKS", "ChunkedStates", "TickRecord", "TwistRecord", "TwistTickLog"]

CHUNK_TICKS = 4096
"""Ticks per motion-trace chunk: the trace's Python lists never hold more than this many ticks'
plans (about 1 MB), and a chunk is long enough that the per-chunk evaluation costs nothing."""


class ChunkedStates:
    """The true positions and velocities of a servo bank at every step time, chunk by chunk.

    Use: :meth:`tick` at the start of each tick k (before its command), :meth:`sync` after each
    ``command_many``, the bank's model times after the tick's steps written into row k of
    ``step_times``, and :meth:`finish` at the end with the times of any further steps.

    Args:
        trace_type: The motion-trace class (``MotionTrace(bank)``; ``.sync()``; ``.states(times)``).
        bank: The servo bank.
        step_times: (ticks, substeps) array the caller fills, one row per tick [s].
    """

    def __init__(self, trace_type: Any, bank: Any, step_times: np.ndarray) -> None:
        self._trace_type = trace_type
        self._bank = bank
        self._step_times = step_times
        self._q = np.empty((step_times.size, len(bank.joint_names)))
        self._v = np.empty_like(self._q)
        self._chunk_start = 0  # first tick of the present chunk
        self._trace = trace_type(bank)

    def tick(self, k: int) -> None:
        """Tick k starts (before its command): evaluate the chunk before it if that is full."""
        if k - self._chunk_start >= CHUNK_TICKS:
            self._flush(k)
            self._trace = self._trace_type(self._bank)
            self._chunk_start = k

    def sync(self) -> None:
        """Take in the plans the bank follows after a command."""
        self._trace.sync()

    def _flush(self, k: int) -> None:
        m = self._step_times.shape[1]
        a, b = self._chunk_start * m, k * m
        if b > a:
            self._q[a:b], self._v[a:b] = self._trace.states(self._step_times[self._chunk_start:k].ravel())

    def finish(self, tail_times) -> tuple[np.ndarray, np.ndarray]:
        """Return (q, v) at every step time, then at ``tail_times`` (steps after the last tick),
        shape (N, n) each."""
        self._flush(self._step_times.shape[0])
        self._chunk_start = self._step_times.shape[0]
        q_tail, v_tail = self._trace.states(np.asarray(tail_times, dtype=float).reshape(-1))
        return np.vstack([self._q, q_tail]), np.vstack([self._v, v_tail])


class TwistRecord(NamedTuple):
    """The tracker's step of one twist tick, as kept (see :class:`TwistTickLog`).

    Attributes:
        x_reference: Reference task pose (p [m] in world, θ [rad]), shape (4,).
        path_error: x_ref − x_meas (pitch wrapped), shape (4,) [m ×3, rad].
    """

    x_reference: np.ndarray
    path_error: np.ndarray

    @property
    def position_error_m(self) -> float:
        """|p_ref − p_meas| [m] (as ``TrackerStep.position_error_m``)."""
        return float(np.linalg.norm(self.path_error[:3]))

    @property
    def pitch_error_rad(self) -> float:
        """θ_ref − θ_meas [rad]."""
        return float(self.path_error[3])


class TickRecord(NamedTuple):
    """One twist tick as kept: the fields of a ``TickCommand`` the checks and reports read.

    Attributes:
        k: The tick.
        t: Its time [s since the dance started].
        segment_index: The active segment.
        qdot: The command sent [rad/s], shape (n,).
        twist: The tracker's reference pose and path error.
    """

    k: int
    t: float
    segment_index: int
    qdot: np.ndarray
    twist: TwistRecord


class TwistTickLog(Sequence):
    """The twist ticks of a prediction, 15 numbers per tick in arrays that double when full.

    Args:
        n: Number of joints.
        capacity: Rows to start with (> 0); doubled whenever full.

    Example:
        >>> log = TwistTickLog(4)
        >>> len(log), list(log)
        (0, [])
    """

    _FIELDS = ("_k", "_t", "_segment", "_qdot", "_x_reference", "_path_error")

    def __init__(self, n: int, capacity: int = 1024) -> None:
        capacity = max(1, int(capacity))
        self._k = np.empty(capacity, dtype=np.int64)
        self._t = np.empty(capacity)
        self._segment = np.empty(capacity, dtype=np.int64)
        self._qdot = np.empty((capacity, int(n)))
        self._x_reference = np.empty((capacity, 4))
        self._path_error = np.empty((capacity, 4))
        self._size = 0

    def append(self, tick: Any) -> None:
        """Keep a ``TickCommand`` of a twist segment (its ``twist`` is a ``TrackerStep``)."""
        if tick.twist is None:
            raise ValueError(f"tick {tick.k} is not a twist tick (segment {tick.segment_index})")
        i = self._size
        if i >= self._t.size:
            for name in self._FIELDS:
                a = getattr(self, name)
                grown = np.empty((2 * a.shape[0], *a.shape[1:]), dtype=a.dtype)
                grown[:i] = a
                setattr(self, name, grown)
        self._k[i], self._t[i], self._segment[i] = tick.k, tick.t, tick.segment_index
        self._qdot[i] = tick.qdot
        self._x_reference[i] = tick.twist.x_reference
        self._path_error[i] = tick.twist.path_error
        self._size = i + 1

    def trim(self) -> TwistTickLog:
        """Drop the rows not filled (after the last append); returns self."""
        for name in self._FIELDS:
            setattr(self, name, getattr(self, name)[:self._size].copy())
        return self

    def __len__(self) -> int:
        return self._size

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self._size))]
        i = int(i)
        if i < 0:
            i += self._size
        if not 0 <= i < self._size:
            raise IndexError(f"twist tick {i} out of range (0..{self._size - 1})")
        return TickRecord(int(self._k[i]), float(self._t[i]), int(self._segment[i]), self._qdot[i].copy(),
                          TwistRecord(self._x_reference[i].copy(), self._path_error[i].copy()))

    def __iter__(self) -> Iterator[TickRecord]:
        return (self[i] for i in range(self._size))
