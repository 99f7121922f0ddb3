"""Stamp streams: one outlier held back, a real jump restarting the stream, and the clock-step rule.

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

A receiver that acts on the samples (the dance commander) needs a stricter rule, the clock-step
rule (:func:`classify_clock_step`, :func:`sample_time_ns`): a sample stamped ahead of the
receiver's clock, or a stamp that steps back, is a fault of the source, and freshness is measured
from the earlier of a sample's stamp and its arrival.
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


# ---------------------------------------------------------------------------------- clock steps
#: A sample stamped further than this ahead of the receiver's clock is implausible [s]: no
#: driver on the same clock stamps what it has not measured yet, and a clock this far ahead
#: would make every freshness check trust it for that long.
AHEAD_TOLERANCE_S = 0.1
#: A stamp that goes back by more than this from the newest is a step of the source's clock
#: (a restarted driver or simulator, a stepped system clock), not a late sample [s].
BACK_TOLERANCE_S = 0.1

FRESH, DUPLICATE, STEP_BACK, AHEAD = "fresh", "duplicate", "step_back", "ahead"


def sample_time_ns(stamp_ns: int, received_ns: int) -> int:
    """When a sample can at the latest have been true [ns, the receiver's clock].

    Its stamp, unless the stamp is later than its arrival: a sample cannot describe the future,
    so a stamp ahead of the receiver's clock (a driver whose clock stepped forward) is aged from
    the arrival instead. Every freshness test measures from here, so the zeros that follow the
    last fresh sample by a timeout come after that timeout whatever the stamps did.

    >>> sample_time_ns(1_000, 1_500), sample_time_ns(9_000, 1_500)
    (1000, 1500)
    """
    return min(int(stamp_ns), int(received_ns))


def classify_clock_step(stamp_ns: int, received_ns: int, newest_ns: int | None,
                        ahead_tolerance_ns: int = int(AHEAD_TOLERANCE_S * 1e9),
                        back_tolerance_ns: int = int(BACK_TOLERANCE_S * 1e9)) -> str:
    """Classify one sample of a stream whose newest accepted stamp is ``newest_ns``.

    Args:
        stamp_ns: The sample's stamp [ns].
        received_ns: When it arrived [ns, the receiver's clock].
        newest_ns: The newest stamp accepted before, or None.
        ahead_tolerance_ns: How far a stamp may lead the receiver's clock [ns].
        back_tolerance_ns: How far a stamp may fall behind the newest and still be a late sample [ns].

    Returns:
        ``"ahead"`` (stamped more than the tolerance ahead of the receiver's clock),
        ``"step_back"`` (more than the tolerance behind the newest: the source's clock stepped
        back), ``"duplicate"`` (not newer than the newest: a repeated or late sample, no news), or
        ``"fresh"``.

    >>> classify_clock_step(10**9, 10**9, None), classify_clock_step(2 * 10**9, 10**9, None)
    ('fresh', 'ahead')
    >>> classify_clock_step(5 * 10**8, 10**9, 10**9), classify_clock_step(10**9 - 10**6, 10**9, 10**9)
    ('step_back', 'duplicate')
    """
    if stamp_ns - received_ns > ahead_tolerance_ns:
        return AHEAD
    if newest_ns is not None:
        if stamp_ns < newest_ns - back_tolerance_ns:
            return STEP_BACK
        if stamp_ns <= newest_ns:
            return DUPLICATE
    return FRESH
