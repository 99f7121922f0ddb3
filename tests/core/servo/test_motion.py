"""The motion planner (xsarm_twist.core.servo.motion) against closed forms written out here.

Oracles: areas under velocity ramps and trapezoids, and the kinematics of constant acceleration
(v² = 2·a·d); tolerances are float64 rounding of O(1) closed forms (1e-12).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from xsarm_twist.core.servo.motion import (
    STOP_TOLERANCE,
    Piece,
    evaluate,
    first_contact,
    hold,
    plan_bounded,
    plan_time_profile,
    plan_velocity_change,
)

EXACT = 1e-12


def velocity_is_continuous(plan):
    for a, b in zip(plan, plan[1:]):
        _, v_end = evaluate([a], b.t0)
        assert abs(v_end - b.v0) <= EXACT


def test_hold_and_evaluate_before_the_first_piece():
    plan = hold(2.0, 0.7)
    assert evaluate(plan, 5.0) == (0.7, 0.0)
    q, v = evaluate([Piece(1.0, 0.0, 2.0, 0.0)], 0.5)  # before t0: the first piece extended back
    assert (q, v) == (-1.0, 2.0)


def test_velocity_change_ramp_area():
    plan = plan_velocity_change(1.0, 0.5, -1.0, 3.0, 0.4)
    q, v = evaluate(plan, 1.4)
    assert v == pytest.approx(3.0, abs=EXACT)
    assert q == pytest.approx(0.5 + 0.5 * (-1.0 + 3.0) * 0.4, abs=EXACT)  # trapezoid area
    q2, _ = evaluate(plan, 3.4)
    assert q2 == pytest.approx(q + 3.0 * 2.0, abs=EXACT)
    velocity_is_continuous(plan)
    assert plan_velocity_change(0.0, 0.0, 1.0, 2.0, 0.0) == [Piece(0.0, 0.0, 2.0, 0.0)]  # no ramp


def test_time_profile_reaches_the_goal_at_rest_on_time():
    t_acc, t_total = 0.3, 2.0
    plan = plan_time_profile(0.5, -0.2, 0.0, 1.0, t_acc, t_total)
    q_end, v_end = evaluate(plan, 0.5 + t_total)
    assert (q_end, v_end) == (1.0, 0.0)
    v_peak = 1.2 / (t_total - t_acc)  # area of the trapezoid = distance
    assert evaluate(plan, 0.5 + t_total / 2)[1] == pytest.approx(v_peak, abs=EXACT)
    velocity_is_continuous(plan)
    assert plan_time_profile(0.0, 0.0, 0.0, 1.0, 0.0, 0.0) == hold(0.0, 1.0)


@pytest.mark.parametrize("v0", [0.0, 0.8, -0.8, 3.0])
def test_bounded_move_respects_its_bounds_and_ends_at_rest(v0):
    v_max, a_max = 1.0, 4.0
    plan = plan_bounded(0.0, 0.0, v0, 1.5, v_max, a_max)
    t_end = plan[-1].t0
    assert evaluate(plan, t_end) == (1.5, 0.0)
    for piece in plan[:-1]:
        assert abs(piece.a) <= a_max + EXACT
    ts = np.linspace(0.0, t_end, 2001)
    vs = np.array([evaluate(plan, t)[1] for t in ts])
    assert np.all(np.abs(vs[ts > abs(v0) / a_max + EXACT]) <= v_max + EXACT)  # after any braking
    velocity_is_continuous(plan)


def test_bounded_move_from_rest_is_the_textbook_trapezoid():
    plan = plan_bounded(0.0, 0.0, 0.0, 2.0, 1.0, 2.0)
    # accelerate 0.5 s (0.25 rad), cruise 1.5 s (1.5 rad), brake 0.5 s (0.25 rad)
    assert plan[-1].t0 == pytest.approx(2.5, abs=EXACT)
    assert evaluate(plan, 0.5) == pytest.approx((0.25, 1.0), abs=EXACT)
    assert evaluate(plan, 2.0) == pytest.approx((1.75, 1.0), abs=EXACT)


def test_bounded_move_without_an_acceleration_bound_is_rectangular():
    plan = plan_bounded(0.0, 0.0, 0.0, -1.0, 0.5, math.inf)
    assert plan == [Piece(0.0, 0.0, -0.5, 0.0), Piece(2.0, -1.0, 0.0, 0.0)]
    assert plan_bounded(0.0, 0.0, 0.0, 1.0, math.inf, math.inf) == hold(0.0, 1.0)


def test_first_contact_constant_velocity_and_acceleration():
    assert first_contact(Piece(0.0, 0.0, 2.0, 0.0), 0.0, 1.0, 1.0, 1.0) == pytest.approx(0.5, abs=EXACT)
    h = first_contact(Piece(0.0, 0.0, 0.0, 2.0), 0.0, 5.0, 1.0, 1.0)  # q = h² reaches 1 at h = 1
    assert h == pytest.approx(1.0, abs=EXACT)
    assert first_contact(Piece(0.0, 0.0, -1.0, 0.0), 0.0, 1.0, -0.25, -1.0) == pytest.approx(0.25, abs=EXACT)
    assert first_contact(Piece(0.0, 0.0, 2.0, 0.0), 0.0, 0.4, 1.0, 1.0) is None  # not reached in time


def intervals(plan):
    """Each piece with the interval [0, duration] it is in force (the last one: 1 s of rest)."""
    return [(p, 0.0, (plan[k + 1].t0 if k + 1 < len(plan) else p.t0 + 1.0) - p.t0) for k, p in enumerate(plan)]


def test_first_contact_ignores_a_move_that_ends_at_the_limit():
    plan = plan_bounded(0.0, 0.0, 0.0, 1.0, 1.0, 2.0)  # ends exactly at 1.0
    assert all(first_contact(p, lo, hi, 1.0, 1.0) is None for p, lo, hi in intervals(plan))
    # a planned overshoot within STOP_TOLERANCE is rounding; beyond it, a contact
    near = plan_bounded(0.0, 0.0, 0.0, 1.0 + 0.5 * STOP_TOLERANCE, 1.0, 2.0)
    assert all(first_contact(p, lo, hi, 1.0, 1.0) is None for p, lo, hi in intervals(near))
    far = plan_bounded(0.0, 0.0, 0.0, 1.0 + 1e-9, 1.0, 2.0)
    hits = [first_contact(p, lo, hi, 1.0, 1.0) for p, lo, hi in intervals(far)]
    assert any(h is not None for h in hits)
