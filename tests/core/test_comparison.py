"""TwistComparator and JointHistory against hostile input: implausible values, outlier stamps,
clock jumps; nothing non-finite or absurd comes out, and good data works again at once."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from xsarm_twist.core.comparison import (
    MAX_ABS_JOINT_POSITION,
    MAX_ABS_JOINT_VELOCITY,
    MAX_ABS_TWIST,
    JointHistory,
    TwistComparator,
    comparison_problem,
    joint_values_problem,
)
from xsarm_twist.core.kinematics import fk_space, twist_space

SEC = 1_000_000_000
DT = 10_000_000  # 100 Hz
T0 = 200 * SEC


def q_of(t):
    """A smooth motion well inside the limits [rad]."""
    q0 = np.array([0.2, -0.4, 0.5, 0.3])
    a = np.array([0.5, 0.3, 0.4, 0.6])
    w = 2 * np.pi * np.array([0.5, 0.7, 0.9, 0.6])
    return q0 + a * np.sin(w * t), a * w * np.cos(w * t)


def feed(comp, model, ks, offset_ns=0):
    """Joint state then pose at T0 + k·DT (+ offset); returns the comparisons made."""
    out = []
    for k in ks:
        t_ns = T0 + k * DT + offset_ns
        q, qd = q_of(k * DT * 1e-9)
        out.extend(comp.add_joint_state(t_ns, q, qd))
        c = comp.add_pose(t_ns, fk_space(model, q))
        if c is not None:
            out.append(c)
    return out


def assert_matches_the_analytic_twist(model, comparisons, offset_ns=0):
    # log at the midpoint against the exact twist at that instant: dt² accuracy at 100 Hz; the
    # ROS pipeline test derives the same 2e-3 bound for this motion
    for c in comparisons:
        t = (c.stamp_ns - offset_ns - T0) * 1e-9
        q, qd = q_of(t)
        np.testing.assert_allclose(c.V_measured_world, twist_space(model, q, qd), atol=2e-3)
        assert np.linalg.norm(c.error_world) < 1e-3


def test_one_joint_state_an_hour_ahead_is_held_back_and_costs_nothing(model):
    comp = TwistComparator(model)
    before = feed(comp, model, range(50))
    q, _ = q_of(0.5)
    assert comp.add_joint_state(T0 + 3600 * SEC, q, None) == []
    assert "held back" in comp.last_reason and "+3.6e+03 s" in comp.last_reason
    after = feed(comp, model, range(50, 150))
    assert len(before) == 49 and len(after) == 100  # not one comparison lost
    assert_matches_the_analytic_twist(model, after)


def test_one_pose_far_ahead_is_held_back_and_costs_nothing(model):
    comp = TwistComparator(model)
    feed(comp, model, range(20))
    assert comp.add_pose(T0 + 10**18, np.eye(4)) is None
    assert comp.last_reason.startswith("pose held back")
    after = feed(comp, model, range(20, 60))
    assert len(after) == 40
    assert_matches_the_analytic_twist(model, after)


@pytest.mark.parametrize("jump_ns", [-100 * SEC, 3600 * SEC])
def test_a_real_clock_jump_restarts_the_streams_within_a_few_samples(model, jump_ns):
    """A restarted simulator (clock back) or a source whose clock moved ahead: two samples that
    agree are the new stream; comparisons resume within 1 s of the first good sample."""
    comp = TwistComparator(model)
    feed(comp, model, range(50))
    after = feed(comp, model, range(50, 150), offset_ns=jump_ns)
    first = min(c.stamp_ns for c in after) - jump_ns
    assert first - (T0 + 50 * DT) < SEC
    assert len(after) >= 95  # a few samples at most are spent on the restart
    assert_matches_the_analytic_twist(model, after, offset_ns=jump_ns)


@pytest.mark.parametrize(
    "q, qdot, match",
    [
        ([0, 0, MAX_ABS_JOINT_POSITION * 1.01, 0], None, "MAX_ABS_JOINT_POSITION"),
        ([0, 0, 1.7e308, 0], None, "MAX_ABS_JOINT_POSITION"),
        ([0, 0, 0, 0], [0, 1e300, 0, 0], "MAX_ABS_JOINT_VELOCITY"),
        ([0, math.nan, 0, 0], None, "non-finite joint position"),
        ([0, 0, 0, 0], [0, 0, math.inf, 0], "non-finite joint velocity"),
        ([0, 0, 0], None, r"shape \(4,\)"),
        ([0, 0, 0, 0], [0, 0], r"shape \(4,\)"),
    ],
)
def test_implausible_joint_states_are_refused_by_name(model, q, qdot, match):
    assert joint_values_problem([0.1] * 4, [MAX_ABS_JOINT_VELOCITY] * 4, 4) is None  # the bound itself is fine
    comp = TwistComparator(model)
    feed(comp, model, range(10))
    assert comp.add_joint_state(T0 + 10 * DT, q, qdot) == []
    assert comp.last_reason.startswith("joint state refused")
    assert re.search(match, comp.last_reason)
    assert len(feed(comp, model, range(10, 20))) == 10  # the next good state is used at once


def test_negative_stamp_is_refused(model):
    comp = TwistComparator(model)
    assert comp.add_joint_state(-1, np.zeros(4), None) == []
    assert "negative stamp" in comp.last_reason


def test_outputs_are_checked_before_anyone_publishes_them(model):
    comp = TwistComparator(model)
    q, qd = q_of(0.0)
    ok = comp.evaluate(T0, q, qd, twist_space(model, q, qd), dt=0.01, qdot_source="measured")
    assert ok is not None and comparison_problem(ok) is None
    for V, match in (([1.7e308, 0, 0, 1.7e308, 0, 0], "beyond the plausible"),
                     ([0, 0, 0, math.inf, 0, 0], "not finite"),
                     ([0, 0, 0, MAX_ABS_TWIST * 2, 0, 0], "MAX_ABS_TWIST")):
        assert comp.evaluate(T0, q, qd, V, dt=0.01, qdot_source="measured") is None
        assert comp.last_reason.startswith("comparison not published") and match in comp.last_reason


def test_a_finite_but_absurd_pose_stream_gives_no_output(model):
    """Poses 1e300 m apart (finite, as a corrupted TF could give) overflow the twist: refused."""
    comp = TwistComparator(model)
    feed(comp, model, range(5))
    q, _ = q_of(0.05)
    comp.add_joint_state(T0 + 5 * DT, q, None)
    T = fk_space(model, q)
    T[0, 3] = 1e300
    with np.errstate(all="ignore"):
        c = comp.add_pose(T0 + 5 * DT, T)
    assert c is None and comp.last_reason.startswith("comparison not published")


def test_joint_history_is_bounded_in_samples():
    h = JointHistory(4, history_s=5.0, max_samples=100)
    for k in range(1000):  # 1 ns apart: all within the 5 s window
        assert h.add(T0 + k, np.zeros(4), None)
    assert len(h.stamps) == 100 and h.stamps[-1] == T0 + 999
    assert h.covers(T0 + 950) and not h.covers(T0 + 800)
