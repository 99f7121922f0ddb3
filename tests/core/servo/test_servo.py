"""The servo model: profiles, exact integration, ramps, quantisation, stops, quirks, bad input.

Oracles are closed forms written out here (q0 + v·t, areas of ramps and trapezoids, the e-Manual
ramp formulas); tolerances are float64 rounding of those closed forms (≈1e-12 for O(1) values)
unless a physical unit sets them (one tick, one velocity count).
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.bank import (
    CURRENT_MODES,
    MODES,
    PROFILES,
    JointReading,
    ServoBank,
    SimProfile,
    StopEvent,
    get_profile,
)

SLEEP = [0.0, -1.88, 1.5, 0.8, 0.0]
ARM = ["waist", "shoulder", "elbow", "wrist_angle"]
EXACT = 1e-12  # float64 rounding of an O(1) closed form


def make(specs, profile="ideal", q0=SLEEP, **overrides) -> ServoBank:
    return ServoBank(specs, get_profile(profile, **overrides), q0)


def velocity_bank(specs, profile="ideal", ptype="time", pv=2000, pa=300, q0=SLEEP, **overrides) -> ServoBank:
    bank = make(specs, profile, q0, **overrides)
    bank.set_operating_mode(ARM, "velocity", ptype, pv, pa)
    return bank


def index(bank: ServoBank, joint: str) -> int:
    return bank.joint_names.index(joint)


def snapshot(bank: ServoBank):
    return (
        bank.time,
        bank.goals,
        {j: bank.mode(j) for j in bank.joint_names},
        bank.true_positions().tolist(),
        bank.true_velocities().tolist(),
    )


def test_constructor_validation(specs):
    with pytest.raises(ValueError, match="shape"):
        ServoBank(specs, PROFILES["ideal"], SLEEP[:4])
    with pytest.raises(ValueError, match="finite"):
        ServoBank(specs, PROFILES["ideal"], [0.0, math.nan, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="duplicate"):
        ServoBank([specs[0], specs[0]], PROFILES["ideal"], [0.0, 0.0])
    with pytest.raises(ValueError, match="shoulder"):
        ServoBank(specs, PROFILES["ideal"], [0.0, -2.5, 1.5, 0.8, 0.0])
    # no limits in the Interbotix simulator: any start is accepted
    ServoBank(specs, PROFILES["interbotix-sim"], [0.0, -2.5, 1.5, 0.8, 0.0])


def test_initial_state(specs):
    bank = make(specs, "hardware")
    assert bank.joint_names == ("waist", "shoulder", "elbow", "wrist_angle", "gripper")
    assert bank.time == 0.0
    assert all(bank.mode(j) == "position" and bank.profile_type(j) == "velocity" for j in bank.joint_names)
    np.testing.assert_array_equal(bank.true_positions(), SLEEP)
    np.testing.assert_array_equal(bank.true_velocities(), np.zeros(5))
    assert bank.goals == dict(zip(bank.joint_names, SLEEP))
    bank.step(1.0)
    np.testing.assert_array_equal(bank.true_positions(), SLEEP)  # holds


# ------------------------------------------------------------------ exact integration
def test_ideal_constant_velocity_is_exact(specs):
    bank = velocity_bank(specs, "ideal")
    v = {"waist": 0.3, "shoulder": 0.05, "elbow": -0.07, "wrist_angle": 0.11}
    bank.command_many(list(v), list(v.values()))
    rng = np.random.default_rng(3)
    for dt in rng.uniform(0.0, 0.05, 200):
        bank.step(dt)
    t = bank.time
    q = bank.true_positions()
    for j, vj in v.items():
        i = index(bank, j)
        assert abs(q[i] - (SLEEP[i] + vj * t)) <= EXACT
        assert bank.read().velocities[i] == vj
    # the Kahan-summed model time equals the exact sum of the steps
    assert t == pytest.approx(math.fsum(np.random.default_rng(3).uniform(0.0, 0.05, 200)), abs=1e-14)


def test_ideal_piecewise_constant_velocity_is_exact(specs):
    bank = velocity_bank(specs, "ideal")
    rng = np.random.default_rng(4)
    expected, t_total = 0.0, 0.0
    for _ in range(50):
        v, dt = rng.uniform(-0.5, 0.5), rng.uniform(0.001, 0.04)
        bank.command("waist", v)
        bank.step(dt)
        expected += v * dt
        t_total += dt
    assert abs(bank.true_positions()[0] - expected) <= EXACT
    assert bank.time == pytest.approx(t_total, abs=1e-14)


def test_step_size_does_not_change_the_result(specs):
    a, b = velocity_bank(specs, "hardware"), velocity_bank(specs, "hardware")
    for bank in (a, b):
        bank.command("waist", 1.0)
    a.step(0.7)
    for _ in range(70):
        b.step(0.01)
    np.testing.assert_allclose(a.true_positions(), b.true_positions(), atol=EXACT)
    np.testing.assert_allclose(a.true_velocities(), b.true_velocities(), atol=EXACT)


def test_many_small_steps_keep_model_time_exact(specs):
    bank = make(specs, "ideal")
    for _ in range(10_000):
        bank.step(0.01)
    assert abs(bank.time - 100.0) <= 1e-12


# ------------------------------------------------------------------ ramps (hardware)
def test_time_profile_ramp_is_linear_over_profile_acceleration_ms(specs):
    bank = velocity_bank(specs, "hardware", "time", 2000, 300)
    bank.command("waist", 1.0)
    g = 41 * dxl.VELOCITY_UNIT  # trunc(1.0 / 0.0239808) = 41 counts
    assert bank.goals["waist"] == g
    bank.step(0.1)
    assert abs(bank.true_velocities()[0] - g * 0.1 / 0.3) <= EXACT
    assert abs(bank.true_positions()[0] - 0.5 * g / 0.3 * 0.1**2) <= EXACT
    bank.step(0.2)  # t = 0.3: the ramp is complete
    assert abs(bank.true_velocities()[0] - g) <= EXACT
    assert abs(bank.true_positions()[0] - 0.5 * g * 0.3) <= EXACT  # area of the ramp triangle
    bank.step(0.7)  # t = 1.0
    assert abs(bank.true_positions()[0] - (0.5 * g * 0.3 + g * 0.7)) <= EXACT
    assert bank.true_velocities()[0] == g


def test_velocity_profile_ramp_time_is_64_delta_over_p(specs):
    pa = 15
    bank = velocity_bank(specs, "hardware", "velocity", 0, pa)
    bank.command("waist", 1.0)
    g = 41 * dxl.VELOCITY_UNIT
    t1 = 64 * 41 / pa / 1000  # e-Manual: 64 * dGoal / ProfAcc [ms]
    bank.step(t1 / 2)
    assert abs(bank.true_velocities()[0] - g / 2) <= EXACT
    bank.step(t1 / 2)
    assert abs(bank.true_velocities()[0] - g) <= EXACT
    assert abs(bank.true_positions()[0] - 0.5 * g * t1) <= EXACT
    # the implied acceleration is ProfAcc x 214.577 rev/min^2 to the e-Manual's rounding (0.05 %)
    assert g / t1 == pytest.approx(pa * dxl.PROFILE_ACCEL_UNIT, rel=6e-4)


def test_new_goal_restarts_the_ramp_from_the_present_velocity(specs):
    bank = velocity_bank(specs, "hardware", "time", 2000, 300)
    g = 41 * dxl.VELOCITY_UNIT
    bank.command("waist", 1.0)
    bank.step(0.15)  # halfway: v = g/2
    q_mid = bank.true_positions()[0]
    bank.command("waist", -1.0)  # -> -g, ramped from g/2 over a fresh 300 ms
    bank.step(0.15)
    assert abs(bank.true_velocities()[0] - (0.5 * g + (-g)) / 2) <= EXACT
    bank.step(0.15)
    assert abs(bank.true_velocities()[0] + g) <= EXACT
    assert abs(bank.true_positions()[0] - (q_mid + 0.5 * (0.5 * g - g) * 0.3)) <= EXACT
    # re-sending the same goal does not restart the ramp
    bank.command("waist", 1.0)
    bank.step(0.1)
    v = bank.true_velocities()[0]
    bank.command("waist", 1.0)
    bank.step(0.1)
    assert abs(bank.true_velocities()[0] - (v + 2 * g / 0.3 * 0.1)) <= EXACT


def test_zero_profile_acceleration_and_ideal_have_no_ramp(specs):
    for bank in (velocity_bank(specs, "hardware", "time", 0, 0), velocity_bank(specs, "ideal", "time", 2000, 300)):
        bank.command("waist", 1.0)
        bank.step(1e-6)
        assert bank.true_velocities()[0] == bank.goals["waist"]


# ------------------------------------------------------------------ quantisation (hardware)
def test_hardware_readings_are_quantised(specs):
    bank = velocity_bank(specs, "hardware", "time", 2000, 300)
    bank.command_many(ARM, [0.37, -0.21, 0.13, 0.05])
    for _ in range(40):
        bank.step(0.01)
        r = bank.read()
        ticks = r.positions / dxl.RAD_PER_TICK + 2048
        np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-9)
        counts = r.velocities / dxl.VELOCITY_UNIT
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-9)
        assert np.max(np.abs(r.positions - bank.true_positions())) <= dxl.RAD_PER_TICK / 2 + 1e-15
        assert np.max(np.abs(r.velocities - bank.true_velocities())) <= dxl.VELOCITY_UNIT / 2 + 1e-15
        np.testing.assert_array_equal(r.efforts, np.zeros(5))


def test_hardware_goal_truncation_and_clamping(specs):
    bank = velocity_bank(specs, "hardware", "time", 2000, 0)
    bank.command("waist", 0.02)  # below one count: the servo does not move
    bank.command("elbow", -0.05)
    bank.command("wrist_angle", 10.0)  # beyond Velocity_Limit 131
    assert bank.goals["waist"] == 0.0
    assert bank.goals["elbow"] == pytest.approx(-0.0479616, abs=1e-15)
    assert bank.goals["wrist_angle"] == pytest.approx(131 * 0.0239808, abs=1e-15)
    bank.step(0.1)
    assert bank.true_positions()[0] == 0.0
    assert abs(bank.true_positions()[2] - (1.5 - 0.0479616 * 0.1)) <= EXACT


def test_ideal_goals_are_not_quantised(specs):
    bank = velocity_bank(specs, "ideal")
    bank.command("waist", 0.02)
    bank.command("shoulder", 10.0)
    assert bank.goals["waist"] == 0.02 and bank.goals["shoulder"] == 10.0


def test_hardware_position_goal_is_rounded_to_a_tick(specs):
    bank = make(specs, "hardware")
    bank.command("waist", 0.001)
    assert bank.goals["waist"] == pytest.approx(dxl.RAD_PER_TICK, abs=1e-15)
    bank.step(0.01)  # profile 0/0 = a step
    assert bank.true_positions()[0] == pytest.approx(dxl.RAD_PER_TICK, abs=1e-15)


# ------------------------------------------------------------------ stamps
def test_hardware_stamp_offset_latency_and_jitter(specs):
    bank = make(specs, "hardware")
    offsets = np.array([bank.read().stamp_offset_s for _ in range(4000)])
    sigma = 0.0002
    assert np.all(np.abs(offsets - 0.002) <= 3 * sigma + 1e-15)
    # mean within 5 standard errors, std within 5 %
    assert abs(offsets.mean() - 0.002) < 5 * sigma / math.sqrt(len(offsets))
    assert offsets.std() == pytest.approx(sigma, rel=0.05)
    again = make(specs, "hardware")
    assert [again.read().stamp_offset_s for _ in range(5)] == offsets[:5].tolist()  # seeded
    other = make(specs, "hardware", seed=7)
    assert [other.read().stamp_offset_s for _ in range(5)] != offsets[:5].tolist()
    assert make(specs, "hardware", stamp_jitter_s=0.0).read().stamp_offset_s == 0.002
    assert make(specs, "ideal").read().stamp_offset_s == 0.0


# ------------------------------------------------------------------ position modes
def test_time_profile_position_move_is_a_trapezoid(specs):
    bank = make(specs, "ideal")
    bank.set_operating_mode(["waist"], "position", "time", 2000, 300)
    bank.command("waist", 1.0)
    t1, t3 = 0.3, 2.0
    v_peak = 1.0 / (t3 - t1)  # area of the trapezoid = 1 rad
    bank.step(t1)
    assert abs(bank.true_positions()[0] - 0.5 * v_peak * t1) <= EXACT
    assert abs(bank.true_velocities()[0] - v_peak) <= EXACT
    bank.step(1.0)  # t = 1.3: cruise
    assert abs(bank.true_positions()[0] - (0.5 * v_peak * t1 + v_peak * 1.0)) <= EXACT
    bank.step(0.55)  # t = 1.85: halfway down the last ramp
    assert abs(bank.true_velocities()[0] - v_peak / 2) <= EXACT
    bank.step(0.15)  # t = 2.0: arrived, at rest
    assert abs(bank.true_positions()[0] - 1.0) <= EXACT
    assert bank.true_velocities()[0] == 0.0
    bank.step(5.0)
    assert bank.true_positions()[0] == 1.0


def test_time_profile_caps_acceleration_at_half_the_move_time(specs):
    bank = make(specs, "ideal")
    bank.set_operating_mode(["waist"], "position", "time", 400, 300)  # accel capped to 200 ms: a triangle
    bank.command("waist", 0.4)
    bank.step(0.2)
    assert abs(bank.true_velocities()[0] - 0.4 / 0.2) <= EXACT  # v_peak = d / (t3 - t1)
    assert abs(bank.true_positions()[0] - 0.2) <= EXACT


def test_velocity_profile_position_move_matches_the_e_manual(specs):
    pv, pa = 20, 10
    bank = make(specs, "hardware")
    bank.set_operating_mode(["waist"], "position", "velocity", pv, pa)
    goal = 1000 * dxl.RAD_PER_TICK  # on a tick, so quantisation does not move it
    bank.command("waist", goal)
    v_max = pv * dxl.VELOCITY_UNIT
    t1 = 64 * pv / pa / 1000  # e-Manual accel time [s]
    t_total = t1 + goal / v_max  # trapezoid: accel + cruise + decel = t1 + d / v_max
    bank.step(t1)
    assert abs(bank.true_velocities()[0] - v_max) <= EXACT
    assert abs(bank.true_positions()[0] - 0.5 * v_max * t1) <= EXACT
    bank.step(t_total - t1 - 1e-3)
    assert bank.true_positions()[0] < goal and bank.true_velocities()[0] > 0
    bank.step(1e-3)
    assert abs(bank.true_positions()[0] - goal) <= EXACT
    assert abs(bank.true_velocities()[0]) <= EXACT


def test_velocity_profile_zero_is_a_step_and_replan_keeps_velocity_continuous(specs):
    bank = make(specs, "ideal")
    bank.command("waist", 0.5)  # default profile: velocity, 0, 0 = a step
    bank.step(0.0)
    assert bank.true_positions()[0] == 0.5
    bank.set_operating_mode(["waist"], "position", "velocity", 40, 5)
    bank.command("waist", 2.0)
    bank.step(0.4)
    v_before = bank.true_velocities()[0]
    bank.command("waist", -1.0)  # re-plan mid-move: brake, then go back
    assert bank.true_velocities()[0] == pytest.approx(v_before, abs=EXACT)
    a_max = dxl.profile_acceleration_rad_s2(5)
    for _ in range(600):
        v0 = bank.true_velocities()[0]
        bank.step(0.01)
        assert abs(bank.true_velocities()[0] - v0) <= a_max * 0.01 + 1e-9  # bounded acceleration
        assert abs(bank.true_velocities()[0]) <= 40 * dxl.VELOCITY_UNIT + 1e-9
    assert abs(bank.true_positions()[0] + 1.0) <= EXACT


def test_velocity_profile_without_acceleration_is_rectangular(specs):
    bank = make(specs, "ideal")
    bank.set_operating_mode(["waist"], "ext_position", "velocity", 20, 0)
    v = 20 * dxl.VELOCITY_UNIT
    bank.command("waist", -0.6)
    bank.step(0.5)
    assert bank.true_velocities()[0] == -v
    assert abs(bank.true_positions()[0] + 0.5 * v) <= EXACT
    bank.step(0.6 / v - 0.5)
    assert abs(bank.true_positions()[0] + 0.6) <= EXACT and bank.true_velocities()[0] == 0.0


def test_position_goal_beyond_the_limit_drives_into_the_stop(specs, limits):
    lo, _ = limits["wrist_angle"]
    bank = make(specs, "hardware")
    bank.set_operating_mode(["wrist_angle"], "linear_position", "time", 1000, 200)
    bank.command("wrist_angle", -3.0)
    events = bank.step(2.0)
    assert [(e.joint, e.limit, e.position) for e in events] == [("wrist_angle", "lower", lo)]
    assert bank.true_positions()[3] == lo
    assert bank.goals["wrist_angle"] == dxl.quantize_position(-3.0)


def test_profile_registers_apply_from_the_next_goal(specs):
    bank = make(specs, "ideal")
    bank.set_operating_mode(["waist"], "position", "time", 2000, 300)
    bank.command("waist", 1.0)
    bank.set_profile_registers(["waist"], profile_velocity=1000, profile_acceleration=100)
    assert bank.profile_values("waist") == (1000, 100)
    assert bank.mode("waist") == "position"
    bank.step(1.0)
    assert abs(bank.true_positions()[0] - 0.5) <= EXACT  # the 2 s move under way is unchanged
    bank.step(1.0)
    bank.command("waist", 0.0)  # the next move takes 1 s with 0.1 s ramps
    bank.step(0.1)
    assert abs(bank.true_velocities()[0] + 1.0 / 0.9) <= EXACT
    bank.step(0.9)
    assert abs(bank.true_positions()[0]) <= EXACT
    with pytest.raises(ValueError, match="profile_velocity"):
        bank.set_profile_registers(["waist"], profile_velocity=-1, profile_acceleration=5)
    with pytest.raises(ValueError, match="valid joints"):
        bank.set_profile_registers(["hand"], profile_velocity=5)
    assert bank.profile_values("waist") == (1000, 100)


# ------------------------------------------------------------------ PWM
def test_pwm_speed_is_proportional(specs):
    bank = make(specs, "hardware")
    bank.set_operating_mode(["gripper"], "PWM")
    assert bank.mode("gripper") == "pwm"
    bank.command("gripper", 885)
    bank.step(0.1)
    assert abs(bank.true_velocities()[4] - dxl.NO_LOAD_SPEED) <= EXACT
    bank.command("gripper", 5000)  # clamped to PWM_Limit
    assert bank.goals["gripper"] == 885
    bank.command("gripper", -250.7)  # integer register
    assert bank.goals["gripper"] == -250
    q = bank.true_positions()[4]
    bank.step(0.2)
    assert abs(bank.true_positions()[4] - (q - 250 * dxl.PWM_SPEED_PER_COUNT * 0.2)) <= EXACT


def test_current_modes_rejected_on_hardware_only(specs):
    hw = make(specs, "hardware")
    for mode in ("current", "current_based_position"):
        with pytest.raises(ValueError, match="no current sensor"):
            hw.set_operating_mode(["gripper"], mode)
    assert hw.mode("gripper") == "position"
    ideal = make(specs, "ideal")
    ideal.set_operating_mode(["gripper"], "current")
    assert ideal.mode("gripper") == "current"


# ------------------------------------------------------------------ stops
def test_velocity_mode_stops_at_the_upper_limit(specs, limits):
    lo, hi = limits["shoulder"]
    bank = velocity_bank(specs, "ideal")
    bank.command("shoulder", 1.0)
    t_contact = hi - SLEEP[1]  # 1 rad/s from the sleep pose
    events = []
    for _ in range(500):
        events += bank.step(0.01)
    assert len(events) == 1
    ev = events[0]
    assert isinstance(ev, StopEvent)
    assert (ev.joint, ev.limit, ev.position) == ("shoulder", "upper", hi)
    assert abs(ev.time - t_contact) <= EXACT
    i = index(bank, "shoulder")
    assert bank.true_positions()[i] == hi
    assert bank.true_velocities()[i] == 0.0
    assert bank.read().velocities[i] == 0.0
    assert bank.goals["shoulder"] == 1.0  # the goal persists; the stop holds it
    bank.command("shoulder", 1.0)  # pushing again is the same contact
    assert bank.step(1.0) == []
    t_reverse = bank.time
    bank.command("shoulder", -0.5)
    bank.step(1.0)
    assert abs(bank.true_positions()[i] - (hi - 0.5)) <= EXACT
    # running into the lower stop is a new event
    events = []
    for _ in range(160):
        events += bank.step(0.05)
    assert [(e.joint, e.limit, e.position) for e in events] == [("shoulder", "lower", lo)]
    assert abs(events[0].time - (t_reverse + (hi - lo) / 0.5)) <= 1e-11


def test_stop_time_is_exact_inside_a_ramp(specs, limits):
    _, hi = limits["elbow"]
    bank = velocity_bank(specs, "hardware", "time", 2000, 300)
    g = 41 * dxl.VELOCITY_UNIT
    bank.command("elbow", 1.0)
    assert bank.goals["elbow"] == g
    # elbow: 1.5 -> 1.6057 = 0.106 rad; the 300 ms ramp alone covers g*0.15 = 0.147 rad, so the
    # contact is inside the ramp: d = (g/0.3)·t²/2
    d = hi - 1.5
    t_contact = math.sqrt(2.0 * d * 0.3 / g)
    assert t_contact < 0.3
    events = bank.step(1.0)
    assert len(events) == 1 and events[0].limit == "upper"
    assert abs(events[0].time - t_contact) <= EXACT
    assert bank.read().positions[2] == dxl.quantize_position(hi)


def test_stop_inside_the_acceleration_phase(specs, limits):
    _, hi = limits["elbow"]
    bank = velocity_bank(specs, "ideal")
    bank.set_operating_mode(["elbow"], "position", "velocity", 0, 2)  # triangle, a = 2*0.37 rad/s^2
    bank.command("elbow", 2.5)  # beyond the limit: drives into the stop
    a = dxl.profile_acceleration_rad_s2(2)
    events = bank.step(3.0)
    assert [(e.joint, e.limit) for e in events] == [("elbow", "upper")]
    assert abs(events[0].time - math.sqrt(2 * (hi - 1.5) / a)) <= EXACT
    assert bank.true_positions()[2] == hi and bank.true_velocities()[2] == 0.0


def test_goal_exactly_at_the_limit_is_not_a_contact(specs, limits):
    _, hi = limits["wrist_angle"]
    bank = make(specs, "ideal")
    bank.set_operating_mode(["wrist_angle"], "position", "time", 1000, 300)
    bank.command("wrist_angle", hi)
    events = []
    rng = np.random.default_rng(5)
    while bank.time < 0.9:
        events += bank.step(rng.uniform(0.0, 0.02))
    # end a step 1e-7 s before arrival, where the joint is 1e-14 rad short of the limit and moving
    events += bank.step(1.0 - 1e-7 - bank.time)
    events += bank.step(1e-7)
    events += bank.step(1.0)
    assert events == []
    assert abs(bank.true_positions()[3] - hi) <= EXACT


@pytest.mark.parametrize("profile", ["hardware", "ideal"])
def test_random_commands_never_pass_a_stop(specs, limits, profile):
    rng = np.random.default_rng(11)
    bank = velocity_bank(specs, profile, "velocity", 0, 20)
    events = []
    for k in range(300):
        if k % 10 == 0:
            bank.command_many(ARM, rng.uniform(-3.0, 3.0, 4))
        if k == 150:
            bank.set_operating_mode(ARM, "position", "time", 500, 100)
        if k > 150 and k % 10 == 5:
            bank.command_many(ARM, rng.uniform(-3.0, 3.0, 4))
        events += bank.step(rng.uniform(0.0, 0.05))
        q, v = bank.true_positions(), bank.true_velocities()
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(v))
        for i, joint in enumerate(ARM):
            lo, hi = limits[joint]
            assert lo - 1e-12 <= q[i] <= hi + 1e-12
            if q[i] in (lo, hi) and bank.mode(joint) == "velocity":
                assert v[i] == 0.0
    assert events, "the random walk should reach some stops"
    assert all(e.position == limits[e.joint][0 if e.limit == "lower" else 1] for e in events)
    times = [e.time for e in events]
    assert times == sorted(times)


def test_no_stops_in_interbotix_sim_and_for_the_gripper(specs, limits):
    _, hi = limits["shoulder"]
    sim = velocity_bank(specs, "interbotix-sim")
    sim.command("shoulder", 3.0)
    events = []
    for _ in range(60):
        events += sim.step(1 / 30)
    assert events == []
    assert sim.true_positions()[1] == pytest.approx(-1.88 + 6.0, abs=1e-12) and sim.true_positions()[1] > hi
    ideal = make(specs, "ideal")
    ideal.set_operating_mode(["gripper"], "pwm")
    ideal.command("gripper", 885)
    assert ideal.step(10.0) == []
    assert abs(ideal.true_positions()[4] - 10.0 * dxl.NO_LOAD_SPEED) <= 1e-11


# ------------------------------------------------------------------ persistence
@pytest.mark.parametrize("profile", ["hardware", "ideal", "interbotix-sim"])
def test_velocity_goal_persists_without_commands(specs, profile):
    bank = velocity_bank(specs, profile)
    bank.command("waist", 0.024)  # one count: 100 s stays inside +-pi
    v = bank.goals["waist"]
    dt = 1 / bank.profile.rate_hz
    n = round(100.0 * bank.profile.rate_hz)
    for _ in range(n):
        bank.step(dt)
    ramp_loss = 0.5 * v * 0.3 if bank.profile.ramp else 0.0
    assert bank.time == pytest.approx(100.0, abs=1e-9)
    assert bank.true_positions()[0] == pytest.approx(v * 100.0 - ramp_loss, abs=1e-9)
    assert bank.true_velocities()[0] == pytest.approx(v, abs=1e-12)


# ------------------------------------------------------------------ interbotix-sim quirks
def test_interbotix_sim_integrates_the_nominal_period(specs):
    bank = velocity_bank(specs, "interbotix-sim")
    bank.command("waist", 0.9)
    bank.step(0.05)  # a late tick still moves by cmd/30
    assert bank.true_positions()[0] == pytest.approx(0.9 / 30, abs=EXACT)
    assert bank.time == 0.05
    bank.step(0.0)  # as does a tick of no time at all
    assert bank.true_positions()[0] == pytest.approx(2 * 0.9 / 30, abs=EXACT)
    r = bank.read()
    assert isinstance(r, JointReading)
    assert r.velocities is None and r.efforts is None and r.stamp_offset_s == 0.0
    assert r.positions[0] != dxl.quantize_position(r.positions[0])  # not quantised
    bank.command("waist", 0.0)
    q = bank.true_positions()[0]
    bank.step(1 / 30)
    assert bank.true_positions()[0] == q


def test_interbotix_sim_pwm_and_position_waypoints(specs):
    bank = make(specs, "interbotix-sim")
    bank.set_operating_mode(["gripper"], "pwm")
    bank.command("gripper", 300)
    bank.step(1 / 30)
    assert bank.true_positions()[4] == pytest.approx(300 / 2000, abs=EXACT)
    bank.set_operating_mode(["waist"], "position", "time", 2000, 300)
    bank.command("waist", 0.6)
    path = []
    for _ in range(62):
        bank.step(1 / 30)
        path.append(bank.true_positions()[0])
    # round(2000/1000*30 + 1) = 61 linearly spaced waypoints, the first one the start
    np.testing.assert_allclose(path[:61], np.linspace(0.0, 0.6, 61), atol=EXACT)
    assert path[61] == pytest.approx(0.6, abs=EXACT)
    bank.set_operating_mode(["waist"], "position", "time", 300, 0)  # <= 300: a jump on the next tick
    bank.command("waist", -0.4)
    bank.step(1 / 30)
    assert bank.true_positions()[0] == -0.4


def test_interbotix_sim_stored_velocity_becomes_a_position_target(specs):
    bank = velocity_bank(specs, "interbotix-sim")
    bank.command("waist", 0.7)
    bank.step(1 / 30)
    bank.set_operating_mode(["waist"], "position", "velocity", 0, 0)
    assert bank.goals["waist"] == 0.7
    bank.step(1 / 30)
    assert bank.true_positions()[0] == 0.7  # jumped to "0.7 rad"


def test_other_profiles_hold_position_after_switching_from_velocity(specs):
    for profile in ("ideal", "hardware"):
        bank = velocity_bank(specs, profile, "time", 2000, 0)
        bank.command("waist", 0.7)
        bank.step(0.5)
        bank.set_operating_mode(["waist"], "position", "time", 2000, 300)
        q = bank.true_positions()[0]
        assert bank.true_velocities()[0] == 0.0
        bank.step(3.0)
        held = dxl.quantize_position(q) if profile == "hardware" else q
        assert bank.true_positions()[0] == pytest.approx(held, abs=EXACT)
        assert bank.goals["waist"] == pytest.approx(held, abs=EXACT)
        # back in velocity mode the joint starts at zero velocity, not at the old 0.7 rad/s
        bank.set_operating_mode(["waist"], "velocity", "time", 2000, 0)
        assert bank.goals["waist"] == 0.0
        bank.step(0.5)
        assert bank.true_velocities()[0] == 0.0
        assert bank.true_positions()[0] == pytest.approx(held, abs=EXACT)


# ------------------------------------------------------------------ torque
def test_torque_off_holds_and_ignores_goals(specs):
    bank = velocity_bank(specs, "ideal")
    bank.command("waist", 0.5)
    bank.step(1.0)
    bank.set_torque(["waist"], False)
    assert not bank.torque_enabled("waist")
    bank.step(1.0)
    assert abs(bank.true_positions()[0] - 0.5) <= EXACT and bank.true_velocities()[0] == 0.0
    bank.command("waist", -2.0)  # ignored
    assert bank.goals["waist"] == 0.5
    bank.step(1.0)
    assert abs(bank.true_positions()[0] - 0.5) <= EXACT
    bank.set_torque("waist", True)  # resumes the stored goal
    bank.step(1.0)
    assert abs(bank.true_positions()[0] - 1.0) <= EXACT


def test_torque_has_no_effect_in_interbotix_sim(specs):
    bank = velocity_bank(specs, "interbotix-sim")
    bank.command("waist", 0.3)
    bank.set_torque(["waist"], False)
    bank.step(1 / 30)
    assert bank.true_positions()[0] == pytest.approx(0.01, abs=EXACT)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("profile", ["hardware", "ideal", "interbotix-sim"])
def test_bad_input_raises_and_changes_nothing(specs, profile):
    bank = velocity_bank(specs, profile)
    bank.command_many(ARM, [0.1, 0.1, 0.1, 0.1])
    bank.step(0.1)
    before = snapshot(bank)
    valid_joints = r"valid joints: \['waist', 'shoulder', 'elbow', 'wrist_angle', 'gripper'\]"
    bad_calls = [
        (lambda: bank.command("wrist", 0.1), valid_joints),
        (lambda: bank.command("waist", math.nan), "non-finite"),
        (lambda: bank.command("waist", math.inf), "non-finite"),
        (lambda: bank.command("waist", "fast"), "numbers"),
        (lambda: bank.command_many(ARM, [0.2, 0.2, math.nan, 0.2]), "non-finite"),
        (lambda: bank.command_many(ARM, [0.2, 0.2, 0.2]), "3 values for 4 joints"),
        (lambda: bank.command_many(ARM + ["nope"], [0.2] * 5), valid_joints),
        (lambda: bank.command_many(["waist", "waist"], [0.2, 0.3]), "repeated"),
        (lambda: bank.set_operating_mode(ARM, "torque"), r"valid modes: \['position'"),
        (lambda: bank.set_operating_mode(ARM, "position", "trapezoid"), r"\['velocity', 'time'\]"),
        (lambda: bank.set_operating_mode(ARM, "position", "time", -1, 0), "profile_velocity"),
        (lambda: bank.set_operating_mode(ARM, "position", "time", 2000, 1.5), "profile_acceleration"),
        (lambda: bank.set_operating_mode(["waist", "hand"], "position"), valid_joints),
        (lambda: bank.set_torque(["hand"], False), valid_joints),
        (lambda: bank.mode("hand"), valid_joints),
        (lambda: bank.step(-0.01), "dt"),
        (lambda: bank.step(math.nan), "dt"),
    ]
    for call, match in bad_calls:
        with pytest.raises(ValueError, match=match):
            call()
        assert snapshot(bank) == before
    with pytest.raises(ValueError) as excinfo:
        bank.set_operating_mode(ARM, "bogus")
    for m in MODES:  # the message lists exactly the modes this profile accepts
        assert (f"'{m}'" in str(excinfo.value)) == (bank.profile.supports_current_modes or m not in CURRENT_MODES)


def test_nan_never_enters_the_interbotix_sim(specs):
    bank = velocity_bank(specs, "interbotix-sim")
    with pytest.raises(ValueError):
        bank.command("waist", math.nan)
    for _ in range(30):
        bank.step(1 / 30)
    assert np.all(np.isfinite(bank.true_positions()))


def test_sim_package_imports_without_ros():
    code = (
        "import sys; sys.modules['rclpy'] = None; sys.modules['rclpy.node'] = None\n"
        "import xsarm_twist.core.servo.bank, xsarm_twist.core.servo.dynamixel, xsarm_twist.sim.configs\n"
        "assert not any(m.startswith(('rclpy', 'sensor_msgs')) and sys.modules[m] for m in sys.modules)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=30)


def test_custom_profile_is_accepted(specs):
    p = SimProfile(
        name="custom", rate_hz=50.0, report_velocity=True, report_effort=True, ramp=True, quantize=False,
        enforce_limits=False, clamp_velocity=False, nominal_integration=False, read_latency_s=0.0,
        stamp_jitter_s=0.0, substep_s=0.01,
    )
    bank = ServoBank(specs, p, SLEEP)
    assert bank.read().efforts is not None
