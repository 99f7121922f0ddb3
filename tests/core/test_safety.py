"""Tests of the runtime safety filter for joint velocity commands."""

from __future__ import annotations

import doctest
import math
from types import SimpleNamespace

import numpy as np
import pytest

from xsarm_twist.core import safety
from xsarm_twist.core.safety import FilterResult, SafetyConfig, SafetyFilter, ServoRamp

# PX100 (Interbotix URDF; velocity limit = servo Velocity_Limit 131 x 0.0239808 rad/s).
NAMES = ("waist", "shoulder", "elbow", "wrist_angle")
LOWER = np.array([-3.141582653589793, -1.9373154697137058, -2.111848394913139, -1.7453292519943295])
UPPER = np.array([3.141582653589793, 1.8675022996339325, 1.6057029118347832, 2.1467549799530254])
VMAX = np.full(4, 131 * 0.0239808)
SLEEP = np.array([0.0, -1.88, 1.5, 0.8])
MID = (LOWER + UPPER) / 2
ELBOW = 2


def make(**kwargs) -> SafetyFilter:
    return SafetyFilter(SafetyConfig(LOWER, UPPER, VMAX, joint_names=NAMES, **kwargs))


def run(f: SafetyFilter, cmd, q=MID, age=0.01, **kwargs) -> FilterResult:
    return f.filter(np.asarray(cmd, dtype=float), np.asarray(q, dtype=float), age, **kwargs)


def test_a_safe_command_passes_unchanged():
    cmd = [0.3, -1.0, 0.5, 2.0]
    r = run(make(), cmd)
    np.testing.assert_array_equal(r.qdot, cmd)
    assert r.flags == frozenset() and r.reasons == () and not r.modified


@pytest.mark.parametrize("age", [None, 0.2001, 5.0, -0.5])
def test_stale_or_missing_state_gives_zeros(age):
    r = run(make(), [1.0, 1.0, 1.0, 1.0], age=age)
    np.testing.assert_array_equal(r.qdot, np.zeros(4))
    assert r.flags == {"stale"} and "all joints stopped" in r.reasons[0]


def test_state_exactly_at_the_timeout_is_accepted():
    assert run(make(), [0.1, 0, 0, 0], age=0.2).flags == frozenset()
    assert run(make(stale_timeout=0.5), [0.1, 0, 0, 0], age=0.4).flags == frozenset()


@pytest.mark.parametrize(("cmd", "q", "age", "kwargs", "text"), [
    ([0.0, math.nan, 0.0, 0.0], MID, 0.01, {}, "qdot_cmd[shoulder]=nan"),
    ([0.0, 0.0, math.inf, 0.0], MID, 0.01, {}, "qdot_cmd[elbow]=inf"),
    ([0.1, 0.0, 0.0, 0.0], [0.0, 0.0, math.nan, 0.0], 0.01, {}, "q[elbow]=nan"),
    ([0.1, 0.0, 0.0, 0.0], MID, math.nan, {}, "state_age=nan"),
    ([0.1, 0.0, 0.0, 0.0], MID, 0.01, {"singularity_measure": math.nan}, "singularity_measure"),
    ([0.1, 0.0, 0.0, 0.0], MID, 0.01, {"singularity_measure": 0.5,
                                       "singularity_gradient": [0, 0, math.nan, 0]},
     "singularity_gradient"),
    ([math.nan, 0.0, 0.0, 0.0], MID, None, {}, "qdot_cmd[waist]"),  # checked before staleness
])
def test_non_finite_input_gives_zeros(cmd, q, age, kwargs, text):
    r = run(make(), cmd, q=q, age=age, **kwargs)
    np.testing.assert_array_equal(r.qdot, np.zeros(4))
    assert r.flags == {"nonfinite"}
    assert text in r.reasons[0]


def test_speeds_are_clamped_per_joint():
    r = run(make(), [4.0, -10.0, 1.0, -3.0])
    np.testing.assert_array_equal(r.qdot, [VMAX[0], -VMAX[1], 1.0, -3.0])
    assert r.flags == {"clamped"}
    assert r.reasons == ("waist: +4.000 rad/s clamped to +3.141 rad/s",
                         "shoulder: -10.000 rad/s clamped to -3.141 rad/s")
    # Exactly the limit is allowed.
    assert run(make(), VMAX).flags == frozenset()


def at(joint: int, value: float) -> np.ndarray:
    q = MID.copy()
    q[joint] = value
    return q


def elbow_cmd(v: float) -> list[float]:
    return [0.0, 0.0, v, 0.0]


def test_outward_motion_inside_the_margin_is_stopped():
    r = run(make(), elbow_cmd(0.5), q=at(ELBOW, UPPER[ELBOW] - 0.03))
    assert r.qdot[ELBOW] == 0.0 and r.flags == {"limit"}
    assert r.reasons == ("elbow: 0.030 rad from upper limit moving outward: stopped",)
    r = run(make(), elbow_cmd(-0.5), q=at(ELBOW, LOWER[ELBOW] + 0.01))
    assert r.qdot[ELBOW] == 0.0
    assert r.reasons == ("elbow: 0.010 rad from lower limit moving outward: stopped",)


def test_inward_motion_is_allowed_at_and_beyond_a_limit():
    for q_elbow in (UPPER[ELBOW] - 0.03, UPPER[ELBOW], UPPER[ELBOW] + 0.2):
        r = run(make(), elbow_cmd(-0.5), q=at(ELBOW, q_elbow))
        assert r.qdot[ELBOW] == -0.5 and r.flags == frozenset()
    # Near the lower limit of the shoulder (the sleep pose is 0.057 rad from it), rising is fine.
    r = run(make(), [0.0, 1.0, -1.0, 0.0], q=SLEEP)
    np.testing.assert_array_equal(r.qdot, [0.0, 1.0, -1.0, 0.0])


def test_outward_motion_beyond_a_limit_is_stopped():
    r = run(make(), elbow_cmd(0.2), q=at(ELBOW, UPPER[ELBOW] + 0.02))
    assert r.qdot[ELBOW] == 0.0
    assert r.reasons == ("elbow: 0.020 rad beyond upper limit moving outward: stopped",)


def test_only_the_offending_joint_is_stopped():
    q = at(ELBOW, UPPER[ELBOW] - 0.01)
    r = run(make(), [0.3, -0.4, 0.5, 0.6], q=q)
    np.testing.assert_array_equal(r.qdot, [0.3, -0.4, 0.0, 0.6])


def test_ramp_down_zone_scales_linearly_between_one_and_two_margins():
    m = 0.05
    f = make(position_margin=m)
    distances = np.linspace(m, 2.5 * m, 31)
    speeds = [run(f, elbow_cmd(1.0), q=at(ELBOW, UPPER[ELBOW] - d)).qdot[ELBOW] for d in distances]
    expected = np.clip((distances - m) / m, 0.0, 1.0)
    np.testing.assert_allclose(speeds, expected, atol=1e-12)
    assert np.all(np.diff(speeds) >= 0)
    r = run(f, elbow_cmd(1.0), q=at(ELBOW, UPPER[ELBOW] - 1.5 * m))
    assert r.flags == {"limit"} and "slowed from 1.000 to 0.500 rad/s" in r.reasons[0]


def test_one_period_cap_keeps_the_joint_out_of_the_margin():
    dt = 0.1
    r = run(make(), elbow_cmd(3.0), q=at(ELBOW, UPPER[ELBOW] - 0.2), dt=dt)
    assert r.qdot[ELBOW] == pytest.approx((0.2 - 0.05) / dt)
    # Closed loop with perfect tracking: full speed outward never passes limit - margin.
    f = make()
    q = MID.copy()
    q[ELBOW] = 0.0
    for _ in range(400):
        q = q + run(f, elbow_cmd(VMAX[ELBOW]), q=q, dt=0.02).qdot * 0.02
        assert q[ELBOW] <= UPPER[ELBOW] - 0.05 + 1e-12
    assert q[ELBOW] > UPPER[ELBOW] - 0.06  # and it does get there


def test_braking_cap_from_max_accel():
    f = make(max_accel=2.0)
    r = run(f, elbow_cmd(3.0), q=at(ELBOW, UPPER[ELBOW] - 0.2))
    assert r.qdot[ELBOW] == pytest.approx(math.sqrt(2 * 2.0 * 0.15))


def servo_run(filt: SafetyFilter, ramp_ms: int, commands, dt: float = 0.02, q0: float = 0.0,
              quantize: bool = False) -> float:
    """Play elbow commands through ``filt`` into the simulator's servo model (time profile,
    ``ramp_ms``; an independent oracle of the ramp) and return the elbow's furthest position,
    sampled every 1 ms."""
    from xsarm_twist.core.servo.bank import JointSpec, ServoBank, get_profile

    bank = ServoBank([JointSpec(n, -10, 10, 3.14, has_stops=False) for n in NAMES],
                     get_profile("hardware", read_latency_s=0, stamp_jitter_s=0, enforce_limits=False,
                                 quantize=quantize), np.where(np.arange(4) == ELBOW, q0, MID))
    bank.set_operating_mode(list(NAMES), "velocity", "time", 0, ramp_ms)
    furthest = -math.inf
    for u in commands:
        out = run(filt, elbow_cmd(u), q=bank.true_positions(), dt=dt).qdot
        bank.command_many(list(NAMES), out)
        for _ in range(20):
            bank.step(dt / 20)
            furthest = max(furthest, bank.true_positions()[ELBOW])
    return furthest


def test_ramp_keeps_a_linearly_ramping_servo_out_of_the_margin():
    limit = UPPER[ELBOW] - 0.05
    full = [VMAX[ELBOW]] * 400
    assert servo_run(make(), 300, full) > UPPER[ELBOW] + 0.3  # without: it coasts far past the limit
    furthest = servo_run(make(ramp_time=0.3), 300, full)
    assert limit - 0.02 < furthest <= limit + 1e-9  # with: it comes to rest just inside
    # A servo faster than modelled is stopped earlier still (the model is conservative).
    assert servo_run(make(ramp_time=0.3), 50, full) <= limit + 1e-9


def servo_stall(filt: SafetyFilter, ramp_ms: int, commands, hold_s: float, dt: float = 0.02) -> float:
    """As :func:`servo_run`, but after the commands the last one is held for ``hold_s`` (a stalled
    commander) before a watchdog's zero; the elbow's furthest position until it is at rest."""
    from xsarm_twist.core.servo.bank import JointSpec, ServoBank, get_profile

    bank = ServoBank([JointSpec(n, -10, 10, 3.14, has_stops=False) for n in NAMES],
                     get_profile("hardware", read_latency_s=0, stamp_jitter_s=0, enforce_limits=False,
                                 quantize=False), np.where(np.arange(4) == ELBOW, 0.0, MID))
    bank.set_operating_mode(list(NAMES), "velocity", "time", 0, ramp_ms)
    furthest = -math.inf
    for k, u in enumerate(commands):
        out = run(filt, elbow_cmd(u), q=bank.true_positions(), dt=dt).qdot
        bank.command_many(list(NAMES), out)
        steps = 20 if k < len(commands) - 1 else int(round(hold_s / dt * 20))
        for _ in range(steps):
            bank.step(dt / 20)
            furthest = max(furthest, bank.true_positions()[ELBOW])
    bank.command_many(list(NAMES), [0.0] * 4)  # the watchdog's zero
    for _ in range(2000):
        bank.step(1e-3)
        furthest = max(furthest, bank.true_positions()[ELBOW])
    return furthest


@pytest.mark.parametrize("n_commands", [40, 60, 70, 75, 80])
def test_a_command_held_for_the_watchdog_timeout_still_stops_outside_the_margin(n_commands):
    """command_persist_s: whichever command is the last before a 0.5 s stall, the joint comes to
    rest outside the margin after the watchdog's zero (and without the rule it does not)."""
    limit = UPPER[ELBOW] - 0.05
    commands = [1.0] * n_commands
    kept = servo_stall(make(servo=ServoRamp("time", 300), command_persist_s=0.5), 300, commands, 0.5)
    assert kept <= limit + 1e-9


def test_without_command_persist_a_stall_near_the_limit_coasts_past_the_margin():
    """The oracle above is not vacuous: one period of hold is not enough near the limit."""
    limit = UPPER[ELBOW] - 0.05
    furthest = [servo_stall(make(servo=ServoRamp("time", 300)), 300, [1.0] * n, 0.5) for n in range(40, 81, 5)]
    assert max(furthest) > limit + 0.05


def test_command_persist_without_a_ramp_model_caps_at_room_over_the_hold():
    f = make(command_persist_s=0.5)
    room = UPPER[ELBOW] - 0.05 - 1.0
    out = run(f, elbow_cmd(3.0), q=np.where(np.arange(4) == ELBOW, 1.0, MID), dt=0.02).qdot
    assert out[ELBOW] == pytest.approx(min(3.0, VMAX[ELBOW], room / 0.5))


def test_command_persist_must_be_a_finite_non_negative_time():
    for bad in (-0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="command_persist_s"):
            make(command_persist_s=bad)


@pytest.mark.parametrize("ramp_ms", [300, 1000])
def test_inward_then_outward_at_full_speed_does_not_reach_the_stop(ramp_ms):
    """The issue's attack: 0.3 s inward, then outward at pi rad/s. A first-order-lag model
    credits the wrong coast here; the linear-ramp model does not."""
    commands = [-math.pi] * 15 + [math.pi] * 200
    for quantize in (False, True):
        servo = ServoRamp.xs_sdk("time", ramp_ms) if quantize else ServoRamp("time", ramp_ms)
        f = make(servo=servo)
        assert servo_run(f, ramp_ms, commands, q0=0.5, quantize=quantize) <= UPPER[ELBOW] - 0.05 + 1e-9


def test_linear_ramp_coast_is_half_of_speed_times_ramp_time():
    r = ServoRamp("time", 300)
    assert r.rest_distance(2.0, 2.0, 0.0) == pytest.approx(2.0 * 0.3 / 2)
    # mid-ramp towards zero (an earlier stop): the remaining ramp, not a new one
    assert r.rest_distance(1.0, 0.0, -2.0 / 0.3) == pytest.approx(1.0 ** 2 / (2 * 2.0 / 0.3))
    # velocity profile: constant acceleration, coast w^2 / 2a
    v = ServoRamp("velocity", 15)
    accel = 1.0 / v.ramp_duration(0.0, 1.0)
    assert v.rest_distance(1.0, 1.0, 0.0) == pytest.approx(1.0 / (2 * accel))
    assert ServoRamp("time", 0).rest_distance(1.0, 1.0, 0.0) == 0.0


def test_servo_ramp_truncates_and_clamps_like_xs_sdk():
    r = ServoRamp.xs_sdk()
    assert r.goal(1.0) == pytest.approx(41 * 0.0239808)
    assert r.goal(-1.0) == pytest.approx(-41 * 0.0239808)
    assert r.goal(10.0) == pytest.approx(131 * 0.0239808)
    with pytest.raises(ValueError, match="profile_acceleration"):
        ServoRamp("time", -1)
    with pytest.raises(ValueError, match="velocity_resolution must be > 0"):
        ServoRamp("time", 300, 0.0)


def test_ramp_time_without_dt_caps_at_room_over_tau():
    r = run(make(ramp_time=0.3), elbow_cmd(3.0), q=at(ELBOW, UPPER[ELBOW] - 0.5))
    assert r.qdot[ELBOW] == pytest.approx(0.45 / 0.3)


@pytest.mark.parametrize(("measure", "scale"), [
    (1.0, 1.0), (0.15, 1.0), (0.09, 0.5), (0.03, 0.0), (0.0, 0.0)])
def test_singularity_scaling_values(measure, scale):
    cmd = np.array([0.4, -0.2, 1.0, 0.6])
    r = run(make(), cmd, singularity_measure=measure)
    np.testing.assert_allclose(r.qdot, scale * cmd, atol=1e-15)
    assert ("singular" in r.flags) == (scale < 1.0)


def test_singularity_scaling_is_monotonic_in_the_measure():
    cmd = np.array([0.4, -0.2, 1.0, 0.6])
    measures = np.linspace(0.0, 0.3, 61)
    norms = [np.linalg.norm(run(make(), cmd, singularity_measure=m).qdot) for m in measures]
    assert np.all(np.diff(norms) >= 0) and norms[0] == 0.0
    assert norms[-1] == pytest.approx(np.linalg.norm(cmd))


def test_motion_that_increases_the_measure_is_not_scaled_when_a_gradient_is_given():
    grad = np.array([0.0, 0.0, 1.0, 0.0])  # measure grows with the elbow angle
    away, towards = elbow_cmd(0.5), elbow_cmd(-0.5)
    r = run(make(), away, singularity_measure=0.01, singularity_gradient=grad)
    assert r.qdot[ELBOW] == 0.5 and r.flags == frozenset()
    r = run(make(), towards, singularity_measure=0.01, singularity_gradient=grad)
    assert r.qdot[ELBOW] == 0.0 and r.flags == {"singular"}
    assert "near singularity (measure 0.0100 < 0.15): stopped" in r.reasons


def test_speeding_up_is_rate_limited_and_slowing_down_is_not():
    f = make(max_accel=5.0)
    dt = 0.02
    outs = [run(f, elbow_cmd(1.0), dt=dt).qdot[ELBOW] for _ in range(12)]
    np.testing.assert_allclose(outs[:10], 0.1 * np.arange(1, 11))
    assert outs[10] == outs[11] == 1.0
    r = run(f, elbow_cmd(0.0), dt=dt)  # a stop takes effect at once
    assert r.qdot[ELBOW] == 0.0 and "accel" not in r.flags
    run(f, elbow_cmd(1.0), dt=dt)
    r = run(f, elbow_cmd(-1.0), dt=dt)  # reversing: through zero at once, then limited
    assert r.qdot[ELBOW] == pytest.approx(-0.1) and "accel" in r.flags
    f.reset()
    assert run(f, elbow_cmd(1.0), dt=dt).qdot[ELBOW] == pytest.approx(0.1)
    # Without dt there is no rate limit.
    assert run(f, elbow_cmd(1.0)).qdot[ELBOW] == 1.0


def test_filter_is_a_pure_function_without_max_accel():
    f = make()
    a = run(f, [0.3, 0.2, 0.1, 0.0], dt=0.02)
    run(f, [3.0, -3.0, 3.0, -3.0], q=SLEEP, dt=0.02)
    b = run(f, [0.3, 0.2, 0.1, 0.0], dt=0.02)
    np.testing.assert_array_equal(a.qdot, b.qdot)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"qdot_cmd": np.zeros(3)}, r"qdot_cmd must have shape \(4,\), got \(3,\)"),
    ({"q": np.zeros((4, 1))}, r"q must have shape \(4,\), got \(4, 1\)"),
    ({"singularity_gradient": np.zeros(2)}, r"singularity_gradient must have shape \(4,\)"),
    ({"dt": 0.0}, r"dt must be > 0"),
    ({"dt": -0.02}, r"dt must be > 0"),
])
def test_bad_filter_arguments_raise(kwargs, match):
    args = {"qdot_cmd": np.zeros(4), "q": MID, "state_age": 0.0} | kwargs
    with pytest.raises(ValueError, match=match):
        make().filter(**args)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"upper": UPPER[:3]}, r"upper must have shape \(4,\), got \(3,\)"),
    ({"vmax": np.zeros((2, 2))}, r"vmax must have shape \(4,\)"),
    ({"lower": np.zeros((4, 1))}, r"lower must have shape \(n,\), got \(4, 1\)"),
    ({"lower": UPPER, "upper": LOWER}, r"lower must be < upper"),
    ({"vmax": -VMAX}, r"vmax must be > 0"),
    ({"vmax": VMAX * math.nan}, r"vmax must be finite"),
    ({"position_margin": -0.1}, r"position_margin must be >= 0"),
    ({"position_margin": 1.0}, r"ramp zones"),
    ({"stale_timeout": 0.0}, r"stale_timeout must be > 0"),
    ({"singularity_stop": 0.2}, r"singularity_stop < singularity_slowdown"),
    ({"max_accel": [1.0, 2.0]}, r"max_accel must be a number or have shape \(4,\)"),
    ({"max_accel": 0.0}, r"max_accel must be > 0"),
    ({"joint_names": ("a", "b")}, r"joint_names must have 4 entries"),
    ({"ramp_time": 0.0}, r"ramp_time must be > 0"),
    ({"ramp_time": 0.3, "servo": ServoRamp()}, r"give ramp_time or servo, not both"),
    ({"servo": 0.3}, r"servo must be a ServoRamp"),
])
def test_bad_config_raises(kwargs, match):
    args = {"lower": LOWER, "upper": UPPER, "vmax": VMAX} | kwargs
    with pytest.raises(ValueError, match=match):
        SafetyConfig(**args)


def test_config_from_a_model_like_object_and_read_only_arrays():
    model = SimpleNamespace(joint_names=list(NAMES), lower=LOWER, upper=UPPER,
                            velocity_limits=VMAX)
    cfg = SafetyConfig.from_model(model, position_margin=0.1)
    assert cfg.joint_names == NAMES and cfg.position_margin == 0.1 and cfg.n_joints == 4
    with pytest.raises(ValueError):
        cfg.lower[0] = 0.0
    assert SafetyConfig(LOWER, UPPER, VMAX).joint_names == ("joint0", "joint1", "joint2", "joint3")


def test_docstring_examples():
    result = doctest.testmod(safety)
    assert result.attempted > 0 and result.failed == 0
