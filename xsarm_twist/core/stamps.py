"""Stamp streams that survive a bad stamp: one outlier is held back, a real jump restarts the stream.

A stream of stamped samples (joint states, the poses of a TF chain, one TF edge) should be
increasing. A single sample stamped an hour ahead, or years ahead, must not become the stream's
"newest" and make every later good sample look late for ever; a source whose clock really
jumped (a restarted simulator, a replayed bag) must not be refused for ever either. The rule,
with ``n`` the newest accepted stamp and ``J`` the jump threshold:

- ``n < s <= n + J``: the next sample (``"next"``);
- ``n - J <= s <= n``: a late or repeated sample (``"late"``); the caller refuses or inserts it;
- otherwise an outlier. It is held back (``"hold"``) unless a sample held before, ``c``, is
  confirmed by it: ``c < s`` and ``s`` is closer to ``c`` than to ``n``. Then the source's
  clock really jumped and the stream restarts from ``c`` and ``s`` (``"restart"``).

So a single bad stamp, in either direction, is refused without disturbing anything, and a jump
costs one sample. No clock is needed, and the live monitor and the offline replay follow the same
rule. With an adaptive threshold (:func:`jump_threshold_ns`) a slow but regular stream is not
mistaken for a jumping one.
"""

from __future__ import annotations

#: Smallest jump threshold [s]: a stamp further than this from a fast stream's newest is an outlier.
TIME_JUMP_S = 0.5
#: The adaptive threshold is this many times the stream's last interval ...
JUMP_INTERVALS = 4
#: ... but never more than this [s], so accepted outliers cannot grow it without bound.
MAX_TIME_JUMP_S = 5.0

NEXT, LATE, HOLD, RESTART = "next", "late", "hold", "restart"


def jump_threshold_ns(last_interval_ns: int | None) -> int:
    """Jump threshold [ns] for a stream whose last interval between samples was ``last_interval_ns``.

    ``max(TIME_JUMP_S, JUMP_INTERVALS × interval)``, capped at ``MAX_TIME_JUMP_S``.
    """
    base = int(TIME_JUMP_S * 1e9)
    if last_interval_ns is None or last_interval_ns <= 0:
        return base
    return min(max(base, JUMP_INTERVALS * int(last_interval_ns)), int(MAX_TIME_JUMP_S * 1e9))


def classify_stamp(stamp_ns: int, newest_ns: int | None, held_ns: int | None, jump_ns: int) -> str:
    """Classify ``stamp_ns`` against a stream's newest stamp and its held-back outlier, if any.

    Args:
        stamp_ns: The new sample's stamp [ns].
        newest_ns: The newest accepted stamp [ns]; None for an empty stream.
        held_ns: The stamp of the outlier held back last [ns], or None.
        jump_ns: Jump threshold [ns], > 0.

    Returns:
        ``"next"``, ``"late"``, ``"hold"`` or ``"restart"`` (see the module doc).
    """
    if newest_ns is None or newest_ns < stamp_ns <= newest_ns + jump_ns:
        return NEXT
    if newest_ns - jump_ns <= stamp_ns <= newest_ns:
        return LATE
    if held_ns is not None and held_ns < stamp_ns and (stamp_ns - held_ns) < abs(stamp_ns - newest_ns):
        return RESTART
    return HOLD
