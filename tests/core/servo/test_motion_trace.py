"""The servo bank's vectorised paths against its scalar ones: MotionTrace.states against
true_positions / true_velocities read step by step, step_many against repeated step,
motion.evaluate_many / evaluate_pieces against motion.evaluate, and the scalar fast paths of the
velocity conversions against their array paths.

Oracle: the bank itself, driven and read one call at a time (its public scalar interface); the
fast paths must give the same floats, so every comparison is exact (``array_equal``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.bank import JointSpec, MotionTrace, ServoBank, get_profile
from xsarm_twist.core.servo.motion import (
    evaluate,
    evaluate_many,
    evaluate_pieces,
    plan_bounded,
    plan_time_profile,
    plan_velocity_change,
)

NAMES = ["waist", "shoulder", "elbow"]


def _bank(profile, stops: bool = False, q0=(0.0, 0.2, -0.3)) -> ServoBank:
    specs = [JointSpec(n, -1.0, 1.0, 3.14, has_stops=stops) for n in NAMES]
    return ServoBank(specs, profile, list(q0))


PROFILES = {
    "hardware-time-300": (lambda: get_profile("hardware", read_latency_s=0.0, stamp_jitter_s=0.0,
                                              enforce_limits=False), ("time", 300)),
    "hardware-velocity-20": (lambda: get_profile("hardware", read_latency_s=0.0, stamp_jitter_s=0.0,
                                                 enforce_limits=False, quantize=False), ("velocity", 20)),
    "ideal-no-ramp": (lambda: get_profile("ideal", enforce_limits=False), ("time", 0)),
}


def _drive(bank: ServoBank, trace: MotionTrace, rng, ticks: int, substeps: int, h: float, stops: bool,
           push: int = 0):
    """Command random goals (some repeated; the first ``push`` ticks towards +1 rad), step, and
    read the bank after every step and before each command; return (times, q, v) as read from
    the bank one call at a time."""
    times, q_read, v_read = [], [], []
    goal = np.zeros(len(NAMES))
    for k in range(ticks):
        if rng.random() < 0.7:  # otherwise the same goal again: the plans stay
            low = 1.0 if k < push else -2.0
            goal = np.where(rng.random(len(NAMES)) < 0.6, rng.uniform(low, 2.0, len(NAMES)), goal)
        bank.command_many(NAMES, goal)
        trace.sync()
        for _ in range(substeps):
            bank.step(h)
            if stops:
                trace.sync()
            times.append(bank.time)
            q_read.append(bank.true_positions())
            v_read.append(bank.true_velocities())
    return np.array(times), np.array(q_read), np.array(v_read)


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_trace_states_are_the_banks_readings(name):
    make, (kind, accel) = PROFILES[name]
    rng = np.random.default_rng(12)
    bank = _bank(make())
    bank.set_operating_mode(NAMES, "velocity", kind, 0, accel)
    trace = MotionTrace(bank)
    times, q_read, v_read = _drive(bank, trace, rng, ticks=120, substeps=7, h=0.02 / 7, stops=False)
    q, v = trace.states(times)  # "before": a sample at a command instant was read before it
    assert np.array_equal(q, q_read)
    assert np.array_equal(v, v_read)
    # any order, and the instants between samples as the bank would have read them
    perm = rng.permutation(len(times))
    q_p, v_p = trace.states(times[perm])
    assert np.array_equal(q_p, q_read[perm]) and np.array_equal(v_p, v_read[perm])


def test_trace_with_mechanical_stops():
    rng = np.random.default_rng(3)
    profile = get_profile("hardware", read_latency_s=0.0, stamp_jitter_s=0.0)
    bank = _bank(profile, stops=True)
    bank.set_operating_mode(NAMES, "velocity", "time", 0, 100)
    trace = MotionTrace(bank)
    times, q_read, v_read = _drive(bank, trace, rng, ticks=150, substeps=5, h=0.004, stops=True, push=60)
    q, v = trace.states(times)
    assert np.array_equal(q, q_read) and np.array_equal(v, v_read)
    assert np.max(np.abs(q_read)) == 1.0  # a stop was reached (the test covers a contact)


def test_trace_before_and_after_a_goal_at_the_same_instant():
    bank = _bank(get_profile("ideal", enforce_limits=False))
    bank.set_operating_mode(NAMES, "velocity")
    trace = MotionTrace(bank)
    bank.step(0.5)
    before = (bank.true_positions(), bank.true_velocities())
    bank.command_many(NAMES, [1.0, -1.0, 0.5])  # no ramp: the velocity jumps at t = 0.5 s
    trace.sync()
    after = (bank.true_positions(), bank.true_velocities())
    bank.step(0.5)
    q_b, v_b = trace.states([0.5])
    q_a, v_a = trace.states([0.5], side="after")
    assert np.array_equal(q_b[0], before[0]) and np.array_equal(v_b[0], before[1])
    assert np.array_equal(q_a[0], after[0]) and np.array_equal(v_a[0], after[1])
    assert v_b[0].tolist() == [0.0, 0.0, 0.0] and v_a[0].tolist() == [1.0, -1.0, 0.5]


def test_trace_input_errors():
    with pytest.raises(ValueError, match="exact engine"):
        MotionTrace(_bank(get_profile("interbotix-sim")))
    with pytest.raises(ValueError, match="ServoBank"):
        MotionTrace("bank")
    trace = MotionTrace(_bank(get_profile("ideal")))
    with pytest.raises(ValueError, match="shape"):
        trace.states([[0.0, 1.0]])
    with pytest.raises(ValueError, match="finite"):
        trace.states([math.nan])
    with pytest.raises(ValueError, match="side"):
        trace.states([0.0], side="during")


def test_step_many_is_repeated_step():
    rng = np.random.default_rng(5)
    profile = get_profile("hardware", read_latency_s=0.0, stamp_jitter_s=0.0)
    a, b = _bank(profile, stops=True), _bank(profile, stops=True)
    for bank in (a, b):
        bank.set_operating_mode(NAMES, "velocity", "time", 0, 300)
    for _ in range(40):
        goal = rng.uniform(-3.0, 3.0, len(NAMES))
        a.command_many(NAMES, goal)
        b.command_many(NAMES, goal)
        h, count = float(rng.uniform(1e-4, 0.01)), int(rng.integers(0, 12))
        events_a, times_a = [], []
        for _ in range(count):
            events_a += a.step(h)
            times_a.append(a.time)
        times_b, events_b = b.step_many(h, count)
        assert times_b.tolist() == times_a and a.time == b.time
        assert events_b == sorted(events_a, key=lambda e: e.time)
        assert np.array_equal(a.true_positions(), b.true_positions())
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="count"):
            a.step_many(0.01, bad)
    with pytest.raises(ValueError, match="dt"):
        a.step_many(-0.01, 3)


def test_evaluate_many_and_pieces_are_evaluate():
    rng = np.random.default_rng(8)
    plans = [plan_velocity_change(0.1, 0.3, -0.5, 1.2, 0.3), plan_velocity_change(0.0, 0.0, 0.0, 2.0, 0.0),
             plan_time_profile(0.2, 0.0, 0.4, 1.0, 0.3, 2.0), plan_bounded(0.0, 0.5, 1.0, -0.5, 2.0, 4.0)]
    for plan in plans:
        t = np.concatenate([rng.uniform(-0.5, 4.0, 200), [p.t0 for p in plan]])
        q, v = evaluate_many(plan, t)
        expected = np.array([evaluate(plan, float(x)) for x in t])
        assert np.array_equal(q, expected[:, 0]) and np.array_equal(v, expected[:, 1])
    piece = plans[0][0]
    q, v = evaluate_pieces(*(np.full(3, x) for x in piece), np.array([0.1, 0.2, 0.35]))
    assert [tuple(x) for x in zip(q, v)] == [evaluate([piece], x) for x in (0.1, 0.2, 0.35)]


def test_velocity_conversion_fast_paths_match_the_numpy_paths():
    """The scalar fast paths against the numpy formulas they replace (re-derived here)."""
    rng = np.random.default_rng(9)
    values = np.concatenate([rng.uniform(-4.0, 4.0, 2000), rng.uniform(-1e6, 1e6, 100),
                             np.arange(-200, 201) * dxl.VELOCITY_UNIT, [0.0, -0.0, 1e300, -1e300]])
    for x in values.tolist():
        raw = dxl.goal_velocity_raw(x)
        assert type(raw) is int and raw == int(np.trunc(np.asarray(x, dtype=float) / dxl.VELOCITY_UNIT))
    assert dxl.goal_velocity_raw(values[:2100]).tolist() == [dxl.goal_velocity_raw(x) for x in values[:2100].tolist()]
    for r in range(-300, 301):
        assert dxl.velocity_from_raw(r) == float(np.asarray(r, dtype=float) * dxl.VELOCITY_UNIT)
        assert dxl.clamp_velocity_raw(r) == max(-dxl.VELOCITY_LIMIT_RAW, min(dxl.VELOCITY_LIMIT_RAW, r))
    ints = np.arange(-300, 301)
    assert dxl.clamp_velocity_raw(ints).tolist() == [dxl.clamp_velocity_raw(int(r)) for r in ints]
    with pytest.raises((ValueError, OverflowError)):
        dxl.goal_velocity_raw(math.inf)  # non-finite input still goes the numpy way (and fails there)
