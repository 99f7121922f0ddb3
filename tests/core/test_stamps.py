"""The stamp-stream rule: one outlier is held back, two that agree restart the stream."""

from __future__ import annotations

import pytest

from xsarm_twist.core.stamps import (
    HOLD,
    JUMP_INTERVALS,
    LATE,
    MAX_TIME_JUMP_S,
    NEXT,
    RESTART,
    TIME_JUMP_S,
    classify_stamp,
    jump_threshold_ns,
)

MS = 1_000_000
SEC = 1_000_000_000
J = int(TIME_JUMP_S * SEC)


@pytest.mark.parametrize(
    "stamp, newest, held, expected",
    [
        (5 * SEC, None, None, NEXT),  # an empty stream takes anything
        (SEC + 10 * MS, SEC, None, NEXT),
        (SEC + J, SEC, None, NEXT),  # the threshold itself is still the next sample
        (SEC, SEC, None, LATE),  # a repeat
        (SEC - J, SEC, None, LATE),
        (SEC + J + 1, SEC, None, HOLD),  # just beyond: an outlier
        (SEC + 3600 * SEC, SEC, None, HOLD),  # an hour ahead
        (SEC - J - 1, SEC, None, HOLD),
        # a sample that follows the held one closely: the source's clock jumped
        (3600 * SEC + 10 * MS, SEC, 3600 * SEC, RESTART),
        (2 * MS, 100 * SEC, MS, RESTART),  # a restarted clock
        # a sample that follows the old stream after an outlier: the outlier stays alone
        (SEC + 10 * MS, SEC, 3600 * SEC, NEXT),
        # before the held stamp, or nearer the stream than the held one: no restart
        (3600 * SEC - 10 * MS, SEC, 3600 * SEC, HOLD),
        (30 * SEC, SEC, 100 * SEC, HOLD),
    ],
)
def test_classify_stamp(stamp, newest, held, expected):
    assert classify_stamp(stamp, newest, held, J) == expected


def test_jump_threshold_adapts_to_slow_streams_within_bounds():
    assert jump_threshold_ns(None) == J
    assert jump_threshold_ns(10 * MS) == J  # 100 Hz: the floor
    assert jump_threshold_ns(SEC) == JUMP_INTERVALS * SEC  # 1 Hz: four intervals
    assert jump_threshold_ns(3600 * SEC) == int(MAX_TIME_JUMP_S * SEC)  # never more than the cap
    assert jump_threshold_ns(0) == J and jump_threshold_ns(-5) == J


def test_a_slow_regular_stream_is_never_held():
    """At 1 Hz every interval exceeds the floor, but the adaptive threshold follows the stream."""
    newest, held, interval = None, None, None
    statuses = []
    for k in range(10):
        s = k * SEC
        st = classify_stamp(s, newest, held, jump_threshold_ns(interval))
        statuses.append(st)
        if st == HOLD:
            held = s
        elif st in (NEXT, RESTART):
            if st == RESTART:
                newest = held
            interval = None if newest is None else s - newest
            newest, held = s, None
    # the second sample (no interval known yet) is held once and the third restarts from it
    assert statuses[:3] == [NEXT, HOLD, RESTART]
    assert set(statuses[3:]) == {NEXT}


# ----------------------------------------------------------------------------- the clock-step rule
from xsarm_twist.core.stamps import (  # noqa: E402
    AHEAD,
    AHEAD_TOLERANCE_S,
    BACK_TOLERANCE_S,
    DUPLICATE,
    FRESH,
    STEP_BACK,
    classify_clock_step,
    sample_time_ns,
)

S = 10**9


@pytest.mark.parametrize("stamp, received, newest, expected", [
    (5 * S, 5 * S, None, FRESH),
    (5 * S + int(AHEAD_TOLERANCE_S * S), 5 * S, None, FRESH),  # at the tolerance: accepted
    (5 * S + int(AHEAD_TOLERANCE_S * S) + 1, 5 * S, None, AHEAD),
    (5 * S, 5 * S, 5 * S, DUPLICATE),
    (5 * S - int(BACK_TOLERANCE_S * S), 5 * S, 5 * S, DUPLICATE),  # a late sample
    (5 * S - int(BACK_TOLERANCE_S * S) - 1, 5 * S, 5 * S, STEP_BACK),
    (5 * S + 1, 5 * S + 1, 5 * S, FRESH),
    (9 * S, 5 * S, 4 * S, AHEAD),  # ahead wins over fresh
])
def test_classify_clock_step(stamp, received, newest, expected):
    assert classify_clock_step(stamp, received, newest) == expected


def test_sample_time_is_the_earlier_of_stamp_and_arrival():
    assert sample_time_ns(3 * S, 4 * S) == 3 * S  # latency: the stamp
    assert sample_time_ns(7 * S, 4 * S) == 4 * S  # a stamp from the future: the arrival
