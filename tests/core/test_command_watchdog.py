"""The supervisor's decision logic: zero only stale nonzero commands, only in a fresh velocity mode."""

from __future__ import annotations

import math

import pytest

from xsarm_twist.core.command_watchdog import CommandWatchdog, Decision

ARM = ["waist", "shoulder", "elbow", "wrist_angle"]


def stale_velocity_watchdog():
    w = CommandWatchdog(ARM, timeout_s=0.5)
    w.on_group_command(1.0, [0.3, 0.0, 0.0, 0.0])
    return w


def test_nothing_while_commands_keep_coming_or_are_zero():
    w = CommandWatchdog(ARM, timeout_s=0.5)
    assert w.poll(100.0).action == Decision.NONE  # never commanded
    for k in range(20):  # a 0.2 s keep-alive
        w.on_group_command(1.0 + 0.2 * k, [0.3, 0.0, 0.0, 0.0])
        assert w.poll(1.0 + 0.2 * k + 0.19).action == Decision.NONE
    w.on_group_command(10.0, [0.0] * 4)
    assert w.poll(20.0).action == Decision.NONE


def test_stale_nonzero_in_velocity_mode_asks_then_zeroes():
    w = stale_velocity_watchdog()
    assert w.poll(1.5).action == Decision.NONE  # exactly the timeout: not yet
    assert w.poll(1.51).action == Decision.QUERY
    w.on_query_sent(1.51)
    assert w.poll(1.52).action == Decision.NONE  # waiting for the answer
    w.on_mode(1.53, "velocity")
    d = w.poll(1.53)
    assert d.action == Decision.ZERO and "zero velocity" in d.message
    w.on_zero_sent(1.53)
    assert w.poll(2.5).action == Decision.NONE
    w.on_group_command(1.54, [0.0] * 4)  # its own zero coming back changes nothing
    assert w.poll(3.0).action == Decision.NONE


def test_an_answer_older_than_the_staleness_is_not_enough():
    w = stale_velocity_watchdog()
    w.on_mode(1.2, "velocity")  # answered before the commands went stale
    assert w.poll(1.6).action == Decision.QUERY


@pytest.mark.parametrize("mode", ["position", "ext_position", "pwm", "current_based_position"])
def test_never_zero_in_another_mode(mode):
    w = stale_velocity_watchdog()
    assert w.poll(1.6).action == Decision.QUERY
    w.on_query_sent(1.6)
    w.on_mode(1.61, mode)
    for t in (1.62, 2.0, 10.0):
        assert w.poll(t).action == Decision.NONE
    assert not w.moving


def test_unknown_mode_warns_once_sends_nothing_and_retries_slowly():
    w = stale_velocity_watchdog()
    assert w.poll(1.6).action == Decision.QUERY
    w.on_query_sent(1.6)
    assert w.poll(2.5).action == Decision.NONE
    d = w.poll(2.7)  # no answer within query_timeout_s = 1 s
    assert d.action == Decision.WARN and "unknown" in d.message
    actions = []
    t = 2.7
    while t < 6.0:
        t += 0.05
        a = w.poll(t).action
        actions.append(a)
        if a == Decision.QUERY:
            w.on_query_sent(t)
            w.on_mode(t + 0.01, None)  # an empty answer
    assert Decision.ZERO not in actions and Decision.WARN not in actions
    assert 2 <= actions.count(Decision.QUERY) <= 4  # about once per second, not at the poll rate


def test_single_commands_and_trajectories_count():
    w = CommandWatchdog(ARM, timeout_s=0.5)
    w.on_single_command(0.0, "gripper", 250.0)  # not in the group
    assert w.poll(5.0).action == Decision.NONE
    w.on_single_command(0.0, "elbow", -0.2)
    assert w.moving and w.poll(0.6).action == Decision.QUERY
    w = CommandWatchdog(ARM, timeout_s=0.5)
    w.on_trajectory(0.0, 3.0, [0.1, 0.0, 0.0, 0.0])  # runs 3 s, ends nonzero
    assert w.poll(2.9).action == Decision.NONE and w.poll(3.4).action == Decision.NONE
    assert w.poll(3.6).action == Decision.QUERY
    w = CommandWatchdog(ARM, timeout_s=0.5)
    w.on_trajectory(0.0, 3.0, [0.0] * 4)
    assert w.poll(10.0).action == Decision.NONE


def test_bad_inputs():
    with pytest.raises(ValueError, match="unique"):
        CommandWatchdog([], 0.5)
    with pytest.raises(ValueError, match="unique"):
        CommandWatchdog(["a", "a"], 0.5)
    for bad in (0.0, -1.0, math.nan, math.inf, True):
        with pytest.raises(ValueError, match="timeout_s"):
            CommandWatchdog(ARM, bad)
    w = CommandWatchdog(ARM, 0.5)
    with pytest.raises(ValueError, match="4 joints"):
        w.on_group_command(0.0, [1.0])
    with pytest.raises(ValueError, match="finite time"):
        w.poll(math.nan)
    with pytest.raises(ValueError, match="4 joints"):
        w.on_trajectory(0.0, 1.0, [0.0])


def test_module_example():
    import doctest

    from xsarm_twist.core import command_watchdog

    result = doctest.testmod(command_watchdog)
    assert result.attempted > 0 and result.failed == 0
