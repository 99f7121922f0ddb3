"""Property test (issue 9): no dance that the pre-flight check accepts, played by the commander's
own safety filter at its ticks, brings a joint within the margin of its limit on the simulator's
hardware-profile servos.

Oracle: :class:`xsarm_twist.core.servo.bank.ServoBank` (the simulator's servo model, independent of the
filter's own ramp maths), with its mechanical stops moved in to ``limit ∓ margin``: it locates the
first contact with a stop exactly (closed form per constant-acceleration piece), so "no
StopEvent" means the motion never entered the margin, between ticks included. Seeded random
dances (no hypothesis in the test requirements) plus the issue's attacks: an aliasing factor,
a short spike at 1 Hz, inward-then-outward reversals, Profile_Acceleration 1000.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from xsarm_twist.core.dance import (
    DanceError,
    check_dance_on_arm,
    command_schedule,
    command_times,
    parse_dance,
)
from xsarm_twist.core.model import px100_model
from xsarm_twist.core.safety import SafetyConfig, SafetyFilter, ServoRamp
from xsarm_twist.core.servo.bank import JointSpec, ServoBank, get_profile

MODEL = px100_model()
NAMES = list(MODEL.joint_names)
LOWER, UPPER, VMAX = np.asarray(MODEL.lower), np.asarray(MODEL.upper), np.asarray(MODEL.velocity_limits)
MARGIN = 0.05


def play(dance, q0, servo: ServoRamp, quantize: bool) -> list:
    """Play a dance through the commander's filter into servos whose stops sit at limit ∓ margin;
    return the stop contacts (none = the margin was never entered)."""
    specs = [JointSpec(n, lo + MARGIN, hi - MARGIN, 3.14) for n, lo, hi in zip(NAMES, LOWER, UPPER)]
    profile = get_profile("hardware", read_latency_s=0.0, stamp_jitter_s=0.0, quantize=quantize)
    bank = ServoBank(specs, profile, q0)
    bank.set_operating_mode(NAMES, "velocity", servo.profile_type, 0, servo.profile_acceleration)
    filt = SafetyFilter(SafetyConfig.from_model(MODEL, position_margin=MARGIN, servo=servo))
    period = 1.0 / dance.rate_hz
    events = []
    for u in command_schedule(dance):
        out = filt.filter(u, bank.true_positions(), 0.0, dt=period).qdot
        bank.command_many(NAMES, out)
        events += bank.step(period)
    bank.command_many(NAMES, filt.filter(np.zeros(4), bank.true_positions(), 0.0, dt=period).qdot)
    events += bank.step(servo.longest_ramp_s + 0.1)
    return events


def random_expression(rng) -> float | str:
    kind = rng.integers(6)
    a = float(rng.uniform(-math.pi, math.pi))
    if kind == 0:
        return a
    if kind == 1:
        return f"{a:.4f}*sin({rng.uniform(0.5, 30):.3f}*t)"
    if kind == 2:  # aliasing against a grid, evaluated only at the ticks
        return f"{a:.4f}*clip(1e6*abs(sin({rng.choice([50, 250, 500, 777])}*pi*t)), 0, 1)"
    if kind == 3:
        return f"{a:.4f}*clip(1 - s / {rng.uniform(0.005, 0.05):.4f}, 0, 1)"  # a spike at the segment start
    if kind == 4:
        return f"{a:.4f}*sign(sin({rng.uniform(1, 20):.3f}*s))"  # reversals
    return 0.0


def random_dance(rng):
    rate = float(rng.choice([1, 2, 10, 25, 50, 100]))
    segments = []
    for _ in range(int(rng.integers(1, 4))):
        segments.append({"duration": float(rng.uniform(0.01, 1.2)),
                         "velocity": [random_expression(rng) for _ in NAMES]})
    return parse_dance({"joints": NAMES, "rate_hz": rate, "segments": segments}, "random.yaml")


def random_servo(rng) -> ServoRamp:
    if rng.random() < 0.75:
        return ServoRamp.xs_sdk("time", int(rng.choice([0, 50, 300, 1000])))
    return ServoRamp.xs_sdk("velocity", int(rng.choice([5, 15, 60])))


def random_start(rng):
    # Often near a limit, where the attacks matter.
    q = rng.uniform(LOWER + MARGIN + 0.02, UPPER - MARGIN - 0.02)
    near = rng.random(4) < 0.5
    side = rng.random(4) < 0.5
    edge = np.where(side, UPPER - MARGIN - rng.uniform(0.01, 0.6, 4), LOWER + MARGIN + rng.uniform(0.01, 0.6, 4))
    return np.where(near, edge, q)


@pytest.mark.timeout(120)
def test_accepted_random_and_adversarial_dances_never_enter_the_margin():
    rng = np.random.default_rng(20261216)
    accepted = refused = 0
    for i in range(1500):
        try:
            dance = random_dance(rng)
        except DanceError:
            continue
        q0, servo = random_start(rng), random_servo(rng)
        try:
            # dt = one period: ticks are samples and turning points are added, so a coarser
            # sampling sees the same extremes
            violations = check_dance_on_arm(dance, MODEL, q0, margin=MARGIN, servo=servo,
                                            dt=1.0 / dance.rate_hz).violations
        except DanceError:
            continue  # an expression outside its domain: refused on load
        if violations:
            refused += 1
            continue
        accepted += 1
        for quantize in (True, False):
            events = play(dance, q0, servo, quantize)
            assert not events, (f"dance {i} accepted but entered the margin: {events[0]}, servo {servo}, "
                                f"q0 {q0.tolist()}, quantize {quantize}\n{dance.to_mapping()}")
    assert accepted >= 200 and refused >= 200, (accepted, refused)  # both sides exercised


@pytest.mark.timeout(60)
def test_the_filter_alone_keeps_random_commands_out_of_the_margin():
    """Whatever the commands (no pre-flight check), the filter's coast model stops the servo
    before the margin: here random full-speed reversals from near the limits."""
    rng = np.random.default_rng(7)
    for i in range(150):
        servo = random_servo(rng)
        n = int(rng.integers(20, 120))
        rate = float(rng.choice([10, 50, 100]))
        u = rng.choice([-1.0, 1.0], (n, 4)) * VMAX * rng.uniform(0.2, 1.0, (n, 4))
        u = np.repeat(u[:: max(1, int(rng.integers(1, 15)))], int(rng.integers(1, 15)), axis=0)[:n]
        dance = parse_dance({"joints": NAMES, "rate_hz": rate, "segments": [
            {"duration": 1.0 / rate, "velocity": row.tolist()} for row in u]}, "reversals.yaml")
        q0 = random_start(rng)
        for quantize in (True, False):
            events = play(dance, q0, servo, quantize)
            assert not events, f"case {i}: {events[0]}, servo {servo}, quantize {quantize}"


@pytest.mark.parametrize("text, q0", [
    # the issue's aliasing factor: ~0 on a 2 ms grid and at the ticks, 1 in between
    ("rate_hz: 50\nsegments:\n  - {duration: 4, velocity: ['3*clip(1e6*abs(sin(500*pi*t)), 0, 1)', 0, 0, 0]}",
     [2.0, 0, 0, 0]),
    # a 10 ms spike at 1 Hz: held for a whole second
    ("rate_hz: 1\nsegments:\n  - {duration: 1.0, velocity: [0, 0, 0, 0]}\n"
     "  - {duration: 0.01, velocity: [0, 0, 0, 3.0]}\n  - {duration: 2.0, velocity: [0, 0, 0, 0]}",
     [0, 0, 0, 0.5]),
    # 0.3 s inward, then outward at pi rad/s towards the stop
    ("segments:\n  - {duration: 0.3, velocity: [0, 0, 0, -3.14]}\n  - {duration: 0.8, velocity: [0, 0, 0, 3.14]}",
     [0, 0, 0, 0.5]),
])
@pytest.mark.parametrize("accel", [300, 1000])
def test_the_issue_attacks_are_refused_or_stay_out_of_the_margin(text, q0, accel):
    dance = parse_dance(__import__("yaml").safe_load("joints: [waist, shoulder, elbow, wrist_angle]\n" + text))
    servo = ServoRamp.xs_sdk("time", accel)
    q0 = np.asarray(q0, dtype=float)
    violations = check_dance_on_arm(dance, MODEL, q0, margin=MARGIN, servo=servo).violations
    if "rate_hz: 1\n" in text:  # the spike is held for 1 s: 3 rad, far past the wrist's limit
        assert [v.kind for v in violations] == ["upper"]
    # Accepted or not, played through the filter it never enters the margin (both servo kinds).
    for quantize in (True, False):
        assert play(dance, q0, servo, quantize) == []
    assert len(command_times(dance)) == len(command_schedule(dance))
