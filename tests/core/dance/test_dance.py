"""Tests of the dance package: the model, parsing, prediction, and the one pre-flight check."""

from __future__ import annotations

import doctest
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from xsarm_twist.core import dance as dance_package
from xsarm_twist.core.dance import (
    MAX_DURATION_S,
    DanceError,
    DanceRefused,
    check_dance_on_arm,
    checks,
    clearance_header,
    command_schedule,
    command_times,
    header,
    load_dance,
    model,
    parse_dance,
    parse_dance_text,
    parsing,
    predict_trajectory,
    prediction,
)
from xsarm_twist.core.model import px100_model
from xsarm_twist.core.safety import ServoRamp

DANCES = Path(__file__).resolve().parents[3] / "dances"
SHIPPED = sorted(DANCES.glob("*.yaml"))
TWIST_DANCES = [p for p in SHIPPED if re.search(r"^\s+twist:", p.read_text(), re.M)]  # circle, square, ...
OUR_OWN = [p for p in SHIPPED if p.stem != "handout" and p not in TWIST_DANCES]  # joint-space dances of ours

# PX100 (Interbotix URDF: its joints' velocity limit is pi rad/s).
NAMES = ("waist", "shoulder", "elbow", "wrist_angle")
LOWER = np.array([-3.141582653589793, -1.9373154697137058, -2.111848394913139, -1.7453292519943295])
UPPER = np.array([3.141582653589793, 1.8675022996339325, 1.6057029118347832, 2.1467549799530254])
VMAX = np.full(4, math.pi)
SLEEP = np.array([0.0, -1.88, 1.5, 0.8])  # also the Interbotix simulator's initial state
Q3_STRAIGHT = -math.atan2(0.1, 0.035)  # elbow angle of the straight-arm singularity [rad]
MODEL = px100_model()  # the one check needs the arm's geometry (the straight arm) too


def check(d, q0, **kwargs):
    """The violations of the one pre-flight check (margin 0.05 rad, threshold 0.15 rad)."""
    return list(check_dance_on_arm(d, MODEL, q0, **kwargs).violations)


def test_the_model_has_the_limits_these_tests_assume():
    assert tuple(MODEL.joint_names) == NAMES
    np.testing.assert_array_equal(MODEL.lower, LOWER)
    np.testing.assert_array_equal(MODEL.upper, UPPER)
    np.testing.assert_array_equal(MODEL.velocity_limits, VMAX)


def elbow_distance(q: np.ndarray) -> float:
    """Distance of the elbow from the straight-arm angle [rad]."""
    return abs(q[2] - Q3_STRAIGHT)


def dance_from(segments, joints=NAMES, **top):
    return parse_dance({"joints": list(joints), "segments": segments, **top}, "test.yaml")


# ----------------------------------------------------------------------------- the handout dance
def test_handout_file_reproduces_the_handout():
    d = load_dance(DANCES / "handout.yaml", NAMES)
    assert d.name == "handout" and d.joints == NAMES and d.rate_hz == 50.0
    assert [(s.name, s.t_start, s.t_end) for s in d.segments] == [
        ("stretch", 0.0, 1.0), ("freeze", 1.0, 3.0), ("dance", 3.0, 10.0), ("freeze_end", 10.0, 11.0)]
    assert d.duration == 11.0
    np.testing.assert_array_equal(d.velocity_at(0.5).qdot, [0.0, 1.0, -1.0, 0.0])
    np.testing.assert_array_equal(d.velocity_at(2.0).qdot, np.zeros(4))
    for t in (3.1, 4.37, 9.9):
        np.testing.assert_allclose(d.velocity_at(t).qdot, [0.3, 0.0, math.sin(2 * math.pi * t), 0.0],
                                   atol=1e-15)
    np.testing.assert_array_equal(d.velocity_at(10.5).qdot, np.zeros(4))


def test_segments_are_half_open_and_the_end_is_done():
    d = load_dance(DANCES / "handout.yaml")
    assert d.velocity_at(0.0).segment == "stretch"
    assert d.velocity_at(np.nextafter(1.0, 0.0)).segment == "stretch"
    assert d.velocity_at(1.0).segment == "freeze"
    assert d.velocity_at(3.0).segment == "dance"
    assert d.velocity_at(np.nextafter(11.0, 0.0)).segment == "freeze_end"
    for t in (11.0, 11.5, 1e6):
        cmd = d.velocity_at(t)
        assert cmd.done and cmd.segment is None
        np.testing.assert_array_equal(cmd.qdot, np.zeros(4))
    name, qdot = d.velocity_at(0.2)  # unpacks as a pair
    assert name == "stretch" and qdot.shape == (4,)
    assert [d.segment_index(t) for t in (0.0, 1.0, 2.99, 3.0, 10.0, 11.0)] == [0, 1, 1, 2, 3, -1]
    for bad in (-0.001, math.nan, math.inf):
        with pytest.raises(ValueError, match="dance time must be finite and >= 0"):
            d.velocity_at(bad)


def test_vectorised_velocities_match_velocity_at():
    d = load_dance(DANCES / "handout.yaml")
    t = np.concatenate([np.linspace(0, 12, 601), [1.0, 3.0, 10.0, 11.0]])
    expected = np.array([d.velocity_at(x).qdot for x in t])
    np.testing.assert_allclose(d.velocities(t), expected, atol=1e-15)
    np.testing.assert_array_equal(d.segment_indices(t), [d.segment_index(x) for x in t])


def test_mapping_form_and_defaults():
    d = parse_dance_text(
        "joints: [waist, shoulder, elbow, wrist_angle]\n"
        "segments:\n"
        "  - duration: 2\n"
        "    velocity: {elbow: 'sin(2*pi*s)', waist: 0.1}\n", "dances/my_dance.yaml")
    assert d.name == "my_dance" and d.rate_hz == 50.0 and d.description == ""
    assert d.segments[0].name == "segment0"
    np.testing.assert_allclose(d.velocity_at(0.25).qdot, [0.1, 0.0, 1.0, 0.0], atol=1e-15)


def test_reordered_and_round_trip():
    d = load_dance(DANCES / "wave.yaml")
    r = d.reordered(["wrist_angle", "gripper", "elbow", "shoulder", "waist"])
    t = np.linspace(0, d.duration, 97)
    v, w = d.velocities(t), r.velocities(t)
    np.testing.assert_array_equal(w[:, [4, 3, 2, 0]], v)
    np.testing.assert_array_equal(w[:, 1], 0.0)
    with pytest.raises(DanceError, match=r"unknown joint\(s\) 'waist', 'shoulder', 'wrist_angle'; "
                       r"valid: elbow"):
        d.reordered(["elbow"])
    again = parse_dance(yaml.safe_load(yaml.safe_dump(d.to_mapping())), "copy.yaml")
    assert again == d
    np.testing.assert_array_equal(again.velocities(t), v)


# ----------------------------------------------------------------------------- validation errors
BASE = "joints: [waist, shoulder, elbow, wrist_angle]\n"
SEG_OK = "  - {name: ok, duration: 1, velocity: [0, 0, 0, 0]}\n"
ERRORS = [
    (BASE + "segments:\n" + SEG_OK + SEG_OK +
     "  - {name: dance, until: 5, velocity: [0, 0, 'sin(time)', 0]}\n",
     r"^x\.yaml: segment 2 'dance': velocity\[2\]: unknown name 'time' at column 5; allowed: t, s, pi"),
    (BASE + "segments:\n  - {name: a, duration: 1, velocity: {elbow: 'cos(', waist: 0}}\n",
     r"^x\.yaml: segment 0 'a': velocity\.elbow: syntax error"),
    (BASE + "segments:\n  - {name: a, velocity: [0, 0, 0, 0]}\n",
     r"segment 0 'a': duration/until: give exactly one of 'duration' \[s\] and 'until'.*neither"),
    (BASE + "segments:\n  - {name: a, duration: 1, until: 1, velocity: [0, 0, 0, 0]}\n",
     r"segment 0 'a': duration/until: .*both given"),
    (BASE + "segments:\n" + SEG_OK + "  - {name: b, until: 1.0, velocity: [0, 0, 0, 0]}\n",
     r"segment 1 'b': until: 1 s must be later than the segment's start, 1 s"),
    (BASE + "segments:\n  - {name: a, duration: -1, velocity: [0, 0, 0, 0]}\n",
     r"segment 0 'a': duration: must be > 0 s, got -1"),
    (BASE + "segments:\n  - {name: a, duration: 0, velocity: [0, 0, 0, 0]}\n",
     r"segment 0 'a': duration: must be > 0 s"),
    (BASE + "segments:\n  - {name: a, duration: .inf, velocity: [0, 0, 0, 0]}\n",
     r"segment 0 'a': duration: must be finite"),
    (BASE + "segments:\n  - {name: a, duration: '1', velocity: [0, 0, 0, 0]}\n",
     r"segment 0 'a': duration: must be a number, got '1'"),
    (BASE + "segments:\n  - {name: a, duration: 1, velocity: [0, 0, 0]}\n",
     r"segment 0 'a': velocity: 3 entries for 4 joints \(waist, shoulder, elbow, wrist_angle\)"),
    (BASE + "segments:\n  - {name: a, duration: 1, velocity: {elbw: 1}}\n",
     r"segment 0 'a': velocity: unknown joint\(s\) 'elbw'; valid: waist, shoulder, elbow, wrist_angle"),
    (BASE + "segments:\n  - {name: a, duration: 1}\n",
     r"segment 0 'a': velocity: missing: one velocity \[rad/s\] per joint"),
    (BASE + "segments:\n  - {name: a, duration: 1, velocity: [0, true, 0, 0]}\n",
     r"segment 0 'a': velocity\[1\]: must be a number or an expression string, got True"),
    (BASE + "segments:\n  - {name: a, durration: 1, velocity: [0, 0, 0, 0]}\n",
     r"segment 0 'a': unknown key\(s\) 'durration'; allowed: name, duration, until, velocity"),
    (BASE + "segments:\n  - {name: a, duration: 1, velocity: [0, 0, 'sqrt(s - 0.5)', 0]}\n",
     r"segment 0 'a': velocity\[2\]: expression 'sqrt\(s - 0.5\)': non-finite result nan"),
    (BASE + "segments:\n  - {name: a, duration: 1, velocity: [0, 0, '9**9**9', 0]}\n",
     r"velocity\[2\]: exponent .* too large"),
    (BASE + "segments: []\n", r"^x\.yaml: segments: a non-empty list of segments is required"),
    (BASE, r"^x\.yaml: segments: a non-empty list of segments is required"),
    ("segments:\n" + SEG_OK, r"^x\.yaml: joints: a non-empty list of joint names is required"),
    ("joints: [waist, waist]\nsegments:\n" + SEG_OK, r"joints: joint 'waist' listed twice"),
    (BASE + "rate_hz: 0\nsegments:\n" + SEG_OK, r"rate_hz: must be within \[1, 1000\] Hz, got 0"),
    (BASE + "speed: 2\nsegments:\n" + SEG_OK,
     r"^x\.yaml: unknown key\(s\) 'speed'; allowed: name, description, joints, rate_hz, segments"),
    (BASE + "segments:\n  - {name: a, duration: 400, velocity: [0, 0, 0, 0]}\n"
     "  - {name: b, duration: 300, velocity: [0, 0, 0, 0]}\n",
     rf"segment 1 'b': duration: the dance would last 700 s, longer than the {MAX_DURATION_S:g} s"),
    (BASE + "segments:\n  - {name: a, until: 601, velocity: [0, 0, 0, 0]}\n",
     r"segment 0 'a': until: the dance would last 601 s"),
    (BASE + "segments:\n  - name: a\n    duration: 1\n    duration: 2\n    velocity: [0, 0, 0, 0]\n",
     r"^x\.yaml: invalid YAML: line 5, column 5: .*duplicate key 'duration'"),
    (BASE + "segments: [\n", r"^x\.yaml: invalid YAML"),
    ("- 1\n- 2\n", r"^x\.yaml: a dance must be a mapping with keys name, description"),
    (BASE + "segments:\n  - [1, 2]\n", r"segment 0: must be a mapping with keys name, duration"),
    (BASE + "segments:\n  - {name: '', duration: 1, velocity: [0, 0, 0, 0]}\n",
     r"segment 0: name: must be a non-empty string"),
]


@pytest.mark.parametrize(("text", "match"), ERRORS, ids=[f"error{k}" for k in range(len(ERRORS))])
def test_invalid_dances_are_rejected_naming_file_segment_and_field(text, match):
    with pytest.raises(DanceError, match=match):
        parse_dance_text(text, "x.yaml")


def test_error_attributes():
    with pytest.raises(DanceError) as info:
        parse_dance_text(ERRORS[0][0], "x.yaml")
    e = info.value
    assert (e.source, e.segment_index, e.segment_name, e.field) == ("x.yaml", 2, "dance", "velocity[2]")


def test_unknown_joint_names_are_listed_when_the_robot_is_known():
    with pytest.raises(DanceError, match=r"joints: unknown joint 'gripper'; valid: waist, shoulder"):
        parse_dance({"joints": ["gripper"], "segments": [{"duration": 1, "velocity": [0]}]},
                    "x.yaml", joint_names=NAMES)


def test_load_dance_names_the_file(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(BASE + "segments:\n  - {name: go, duration: 1, velocity: [0, 0, 'sin(time)', 0]}\n")
    with pytest.raises(DanceError, match=re.escape(f"{path}: segment 0 'go': velocity[2]: unknown name")):
        load_dance(path)
    with pytest.raises(DanceError, match=r"missing\.yaml: cannot read"):
        load_dance(tmp_path / "missing.yaml")


def test_runtime_evaluation_error_names_segment_and_joint():
    # Valid at every command instant (50 Hz), so it loads, but not in between.
    d = dance_from([{"name": "gap", "duration": 1, "velocity": [0, 0, "sqrt(sin(50*pi*s) + 0.5)", 0]}])
    with pytest.raises(DanceError, match=r"test\.yaml: segment 0 'gap': velocity\[2\] \(elbow\): "
                                         r"expression 'sqrt\(sin\(50\*pi\*s\) \+ 0\.5\)'"):
        d.velocity_at(0.03)


# ----------------------------------------------------------------------------- prediction
def test_prediction_of_constant_velocities_is_exact():
    v = np.array([0.3, -0.2, 0.5, 0.0])
    d = dance_from([{"duration": 1.3, "velocity": v.tolist()},
                    {"duration": 0.7, "velocity": [0, 0, 0, 0]}])
    p = predict_trajectory(d, SLEEP, dt=0.01)
    assert p.t[0] == 0.0 and p.t[-1] == 2.0 and 1.3 in p.t  # boundaries are samples
    assert np.all(np.diff(p.t) > 0) and np.all(np.diff(p.t) <= 0.01 + 1e-12)
    expected = SLEEP + np.outer(np.minimum(p.t, 1.3), v)
    np.testing.assert_allclose(p.q, expected, atol=1e-12)
    np.testing.assert_array_equal(p.segment[p.t < 1.3], 0)
    np.testing.assert_array_equal(p.segment[(p.t >= 1.3) & (p.t < 2.0)], 1)
    assert p.segment[-1] == -1
    np.testing.assert_array_equal(p.qdot_cmd[p.t < 1.3], np.tile(v, (np.sum(p.t < 1.3), 1)))


def test_prediction_of_a_sine_is_the_zero_order_hold_of_the_commander_ticks():
    d = dance_from([{"duration": 2.5, "velocity": [0, 0, "sin(2*pi*t)", "0.4*s"]}])
    p = predict_trajectory(d, SLEEP, dt=0.002)
    # Oracle: the command at t_k = k/50 held for 1/50 s, summed by hand (no servo ramp).
    tk = np.arange(125) / 50.0
    held = np.concatenate([[0.0], np.cumsum(np.sin(2 * np.pi * tk) / 50.0)])
    t_end = np.arange(126) / 50.0
    q_elbow = np.array([p.q_at(t)[2] for t in t_end])
    np.testing.assert_allclose(q_elbow, SLEEP[2] + held, atol=1e-12)
    np.testing.assert_allclose(command_times(d), tk, atol=0)


def test_an_aliasing_factor_is_predicted_as_the_commander_samples_it():
    # ~0 at every tick of a 50 Hz commander, 1 in between: what is sent is ~0, so is the motion.
    d = dance_from([{"duration": 2.0, "velocity": ["3*clip(1e6*abs(sin(500*pi*t)), 0, 1)", 0, 0, 0]}])
    p = predict_trajectory(d, SLEEP, dt=0.002)
    sent = command_schedule(d)[:, 0]
    assert np.max(np.abs(sent)) < 1e-3
    assert abs(p.end_q[0] - SLEEP[0]) == pytest.approx(float(np.sum(sent)) / 50.0, abs=1e-12)


def test_a_spike_hit_by_a_slow_tick_is_held_for_the_whole_period_and_refused():
    d = dance_from([{"duration": 1.0, "velocity": [0, 0, 0, 0]},
                    {"name": "spike", "duration": 0.01, "velocity": [3.0, 0, 0, 0]},
                    {"duration": 2.0, "velocity": [0, 0, 0, 0]}], rate_hz=1)
    p = predict_trajectory(d, np.zeros(4))
    assert p.end_q[0] == pytest.approx(3.0)  # held for 1 s, not 10 ms
    assert [v.kind for v in check(d, np.array([2.0, 0, 0, 0]))] == ["upper"]


def test_linear_servo_ramp_matches_its_closed_form():
    tau, u, T = 0.3, 0.8, 2.0
    d = dance_from([{"duration": T, "velocity": [u, 0, 0, 0]}])
    p = predict_trajectory(d, SLEEP, dt=0.005, accel_time_s=tau)
    t = p.t
    ramp, cruise = t <= tau, (t > tau) & (t <= T)
    np.testing.assert_allclose(p.qdot[ramp, 0], u * t[ramp] / tau, atol=1e-9)
    np.testing.assert_allclose(p.q[ramp, 0], SLEEP[0] + u * t[ramp] ** 2 / (2 * tau), atol=1e-9)
    np.testing.assert_allclose(p.q[cruise, 0], SLEEP[0] + u * (t[cruise] - tau / 2), atol=1e-9)
    # After the end the servo ramps down over tau: a linear ramp coasts u·tau/2, ending at u·T.
    assert p.end_q[0] == pytest.approx(SLEEP[0] + u * T, abs=1e-9)
    assert t[-1] == pytest.approx(T + tau, abs=0.006) and p.segment[-1] == -1


def test_goal_truncation_is_predicted_and_the_untruncated_servo_checked_too():
    d = dance_from([{"duration": 2.0, "velocity": [1.0, 0, 0, 0]}])
    servo = ServoRamp.xs_sdk("time", 300)
    p = check_dance_on_arm(d, MODEL, np.zeros(4), servo=servo).raise_if_refused()
    assert p.end_q[0] == pytest.approx(2.0 * 41 * 0.0239808, abs=1e-9)  # trunc(1/0.0239808) = 41
    assert p.variants[0].end_q[0] == pytest.approx(2.0, abs=1e-9)


def test_prediction_saturates_at_vmax_but_keeps_the_command():
    d = dance_from([{"duration": 1, "velocity": [5.0, 0, 0, 0]}])
    p = predict_trajectory(d, np.zeros(4), LOWER, UPPER, VMAX)
    assert p.q[-1, 0] == pytest.approx(VMAX[0])
    assert p.qdot_cmd[0, 0] == 5.0


def test_prediction_describe_lists_every_joint_and_the_singularity():
    p = predict_trajectory(load_dance(DANCES / "wave.yaml", NAMES), SLEEP, LOWER, UPPER, VMAX)
    text = p.describe(elbow_distance)
    assert text.startswith("dance 'wave': 15 s")
    for name in NAMES:
        assert f"  {name}" in text
    assert "singularity measure min 0.2342 at t=8.261 s (hello)" in text
    with pytest.raises(ValueError, match="needs a prediction made with lower and upper"):
        predict_trajectory(load_dance(DANCES / "wave.yaml"), SLEEP).limit_clearance()


def test_prediction_argument_checks():
    d = dance_from([{"duration": 1, "velocity": [0, 0, 0, 0]}])
    with pytest.raises(ValueError, match=r"q0 must have shape \(4,\) \[rad\].*got \(3,\)"):
        predict_trajectory(d, [0, 0, 0])
    with pytest.raises(ValueError, match=r"vmax must have shape \(4,\)"):
        predict_trajectory(d, SLEEP, vmax=[1.0])
    with pytest.raises(ValueError, match=r"dt must be > 0"):
        predict_trajectory(d, SLEEP, dt=0)
    with pytest.raises(ValueError, match=r"accel_time_s must be >= 0"):
        predict_trajectory(d, SLEEP, accel_time_s=-1)
    with pytest.raises(ValueError, match=r"q0 must be finite"):
        predict_trajectory(d, [0, math.nan, 0, 0])


# ----------------------------------------------------------------------------- refusal
def test_a_dance_that_crosses_a_limit_is_refused_naming_joint_and_time():
    d = dance_from([{"name": "slump", "duration": 0.5, "velocity": [0, -1.0, 0, 0]}])
    violations = check(d, SLEEP)
    assert [(v.kind, v.joint, v.segment_index, v.segment_name) for v in violations] == [
        ("lower", "shoulder", 0, "slump")]
    v = violations[0]
    t_cross = SLEEP[1] - (LOWER[1] + 0.05)  # moving at 1 rad/s
    assert t_cross <= v.t <= t_cross + 0.002
    assert v.t_end == 0.5 and v.t_worst == 0.5
    assert v.value == pytest.approx(SLEEP[1] - 0.5)
    assert v.excess == pytest.approx(LOWER[1] + 0.05 - (SLEEP[1] - 0.5))
    with pytest.raises(DanceRefused, match=r"dance 'test' refused from q0 = \[waist=0.0000, "
                       r"shoulder=-1.8800.*1 violation\(s\):\n  - shoulder would go below its lower "
                       r"limit -1.9373 rad \+ margin 0.05 = -1.8873 rad from t=0.008 s") as info:
        check_dance_on_arm(d, MODEL, SLEEP).raise_if_refused()
    assert isinstance(info.value, DanceError) and info.value.violations == violations


def test_too_fast_commands_are_refused():
    d = dance_from([{"name": "zoom", "duration": 1, "velocity": ["4*s", 0, 0, 0]}])
    (v,) = check(d, np.zeros(4))
    assert (v.kind, v.joint) == ("velocity", "waist")
    assert v.t == pytest.approx(0.8)  # the first 50 Hz tick past vmax/4 = 0.785 s
    assert "waist would be commanded faster than its velocity limit 3.1416 rad/s" in v.message
    # Exactly the limit is allowed.
    d = dance_from([{"duration": 0.1, "velocity": [VMAX[0], 0, 0, 0]}])
    assert check(d, np.zeros(4)) == []


def test_crossing_the_singularity_is_refused():
    d = dance_from([{"name": "straighten", "duration": 2, "velocity": [0, 0, -0.8, 0]}])
    q0 = np.array([0.0, 0.0, 0.0, 0.0])  # elbow 0 -> -1.6, through -1.2341
    violations = check(d, q0)
    (v,) = [v for v in violations if v.kind == "singularity"]
    assert v.joint is None and v.segment_name == "straighten"
    assert v.t == pytest.approx((-Q3_STRAIGHT - 0.15) / 0.8, abs=0.002)
    assert v.value == pytest.approx(0.0, abs=0.002)
    assert "closer to the singularity than the threshold 0.15" in v.message


def test_several_episodes_and_the_ramp_down_tail_are_reported():
    d = dance_from([{"name": "out", "duration": 1.0, "velocity": [0, 0, 0.3, 0]},
                    {"name": "back", "duration": 1.0, "velocity": [0, 0, -0.3, 0]},
                    {"name": "out_again", "duration": 1.0, "velocity": [0, 0, 0.3, 0]}])
    q0 = np.array([0.0, 0.0, UPPER[2] - 0.2, 0.0])
    episodes = [(v.kind, v.segment_name) for v in check(d, q0)]
    assert episodes == [("upper", "out"), ("upper", "out_again")]
    # With the servo ramp the elbow is still moving after the last command: the prediction runs
    # on while it comes to rest, and the crossing is found there.
    d = dance_from([{"name": "push", "duration": 1.0, "velocity": [0, 0, 1.0, 0]}])
    q0 = np.array([0.0, 0.0, UPPER[2] - 0.05 - 0.9, 0.0])
    (v,) = check(d, q0)
    assert (v.kind, v.segment_name) == ("upper", "push") and 0.9 - 1e-9 <= v.t <= 0.9 + 0.002 + 1e-9
    (v,) = check(d, q0, servo=ServoRamp("time", 300))
    assert v.kind == "upper" and v.segment_index == -1 and "after the end" in v.message
    # A linear ramp up over tau and down over tau after the end covers exactly u·T: at rest the
    # elbow is where the ideal prediction ends.
    assert v.value == pytest.approx(q0[2] + 1.0, abs=1e-9)


def test_a_start_inside_the_margin_may_stay_or_move_inward_but_not_further_out():
    cradle = SLEEP + np.array([0.0, -0.012, 0.0, 0.0])  # shoulder 0.045 rad from its limit
    d = load_dance(DANCES / "handout.yaml", NAMES)
    assert check(d, cradle) == []
    worse = dance_from([{"name": "sag", "duration": 0.01, "velocity": [0, -0.5, 0, 0]}])
    (v,) = check(worse, cradle)
    assert v.kind == "lower" and "already within margin 0.05" in v.message


def test_the_check_reorders_the_dance_to_the_model():
    d = dance_from([{"duration": 0.5, "velocity": [0, -1.0, 0]}], joints=("elbow", "shoulder", "waist"))
    model_q0 = SLEEP  # in the model's order
    (v,) = check(d, model_q0)
    assert v.joint == "shoulder"
    ok = dance_from([{"duration": 0.5, "velocity": [0.3]}], joints=("waist",))
    verdict = check_dance_on_arm(ok, MODEL, model_q0)
    p = verdict.raise_if_refused()
    assert verdict.accepted and verdict.message == "" and verdict.dance.joints == NAMES
    assert p.joints == NAMES and p.q[-1, 0] == pytest.approx(0.15)
    with pytest.raises(DanceError, match=r"unknown joint\(s\) 'gripper'"):
        check_dance_on_arm(dance_from([{"duration": 0.5, "velocity": [0.3]}], joints=("gripper",)),
                           MODEL, model_q0)


def test_the_verdict_reports_the_closest_straight_arm_over_every_variant():
    d = dance_from([{"name": "bend", "duration": 1.0, "velocity": [0, 0, -0.5, 0]}])
    for servo in (None, ServoRamp("time", 300), ServoRamp.xs_sdk("time", 300)):
        v = check_dance_on_arm(d, MODEL, SLEEP, servo=servo)
        expected = min(p.measure_approach(elbow_distance).distance
                       for p in (v.prediction, *v.prediction.variants))
        assert v.closest_straight_arm.distance == pytest.approx(expected, abs=1e-12)
    # without a truncation the elbow ends exactly 0.5 rad lower: 1.5 - 0.5 + 1.2341 from straight
    assert check_dance_on_arm(d, MODEL, SLEEP).closest_straight_arm.distance == pytest.approx(
        1.0 - Q3_STRAIGHT, abs=1e-9)


def test_the_one_check_refuses_what_comes_too_close_to_the_straight_arm_by_its_threshold():
    d = dance_from([{"name": "reach", "duration": 2.6, "velocity": [0, 0, -1.0, 0]}])
    closest = 1.5 - 2.6 - Q3_STRAIGHT  # 0.1341 rad from straight, no ramp
    v = check_dance_on_arm(d, MODEL, SLEEP)
    assert [x.kind for x in v.violations] == ["singularity"]
    assert v.closest_straight_arm.distance == pytest.approx(closest, abs=1e-9)
    assert check_dance_on_arm(d, MODEL, SLEEP, singularity_threshold=0.13).accepted
    with pytest.raises(ValueError, match="singularity_threshold must be >= 0"):
        check_dance_on_arm(d, MODEL, SLEEP, singularity_threshold=-1.0)


# ----------------------------------------------------------------------------- shipped dances
def documented_numbers(path: Path) -> tuple[dict[str, tuple[float, float]], float]:
    """Read the clearance table and the singularity approach from a dance file's header."""
    text = path.read_text()
    rows = re.findall(r"^#\s+(\w+)\s+(-?\d+\.\d+) at t = +[\d.]+ s\s+(-?\d+\.\d+) at t = ", text, re.M)
    (closest,) = re.findall(r"singularity \(elbow = -1\.2341 rad\): closest (\d+\.\d+) rad", text)
    return {name: (float(lo), float(hi)) for name, lo, hi in rows}, float(closest)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_dances_are_safe_from_the_sleep_pose(path):
    d = load_dance(path, NAMES)
    # no ramp, a plain 300 ms time profile, and xs_sdk's (with its goal truncation)
    for servo in (None, ServoRamp("time", 300), ServoRamp.xs_sdk("time", 300)):
        assert check(d, SLEEP, servo=servo) == []


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_documented_closest_approaches_are_what_the_predictor_computes(path):
    table, closest = documented_numbers(path)
    p = predict_trajectory(load_dance(path, NAMES), SLEEP, LOWER, UPPER, VMAX, model=MODEL)
    clearance = p.limit_clearance()
    assert set(table) == set(NAMES)
    for name, (lo, hi) in table.items():
        # The headers were computed from the continuous integral; the zero-order hold at 50 Hz
        # moves an extreme by up to max|u'|·T²/8 per period (~1e-4 rad here).
        assert clearance[name][0].distance == pytest.approx(lo, abs=3e-4)
        assert clearance[name][1].distance == pytest.approx(hi, abs=3e-4)
    assert p.measure_approach(elbow_distance).distance == pytest.approx(closest, abs=3e-4)


def test_the_twist_dances_are_found():
    assert {"circle", "square"} <= {p.stem for p in TWIST_DANCES}


NUMBER = re.compile(r"-?\d+\.\d+")


@pytest.mark.parametrize("path", TWIST_DANCES, ids=[p.stem for p in TWIST_DANCES])
def test_twist_dance_headers_are_the_generated_table(path):
    """Every line of clearance_header is in the file's header, to the last printed digit."""
    generated = clearance_header(load_dance(path, NAMES), MODEL, SLEEP).splitlines()
    header = [line for line in path.read_text().splitlines() if line.startswith("#   ")]
    assert len(generated) >= 12
    for line in generated:
        shape = NUMBER.sub("N", line)
        (found,) = [h for h in header if NUMBER.sub("N", h) == shape]  # the same line, numbers aside
        for ours, theirs in zip(NUMBER.findall(line), NUMBER.findall(found)):
            digits = len(ours.split(".")[1])
            # one unit of the last printed digit: a float's last bits may round the other way elsewhere
            assert float(theirs) == pytest.approx(float(ours), abs=1.01 * 10.0 ** -digits), (line, found)


@pytest.mark.parametrize("path", OUR_OWN, ids=[p.stem for p in OUR_OWN])
def test_our_dances_exercise_every_joint_near_but_not_through_the_singularity(path):
    d = load_dance(path, NAMES)
    p = predict_trajectory(d, SLEEP, LOWER, UPPER, VMAX)
    motion = p.q.max(axis=0) - p.q.min(axis=0)
    assert np.all(motion >= 0.5), dict(zip(NAMES, motion))
    assert np.all(np.abs(p.qdot_cmd).max(axis=0) >= 0.5)
    closest = p.measure_approach(elbow_distance).distance
    assert 0.15 <= closest <= 0.3
    assert np.all(p.q[:, 2] > Q3_STRAIGHT)  # always on the bent side: never crosses
    np.testing.assert_allclose(p.q[-1], SLEEP, atol=1e-4)  # ends where it started (to the hold's error)


@pytest.mark.parametrize("path", OUR_OWN, ids=[p.stem for p in OUR_OWN])
def test_our_dances_are_smooth(path):
    d = load_dance(path, NAMES)
    np.testing.assert_allclose(d.segments[0].velocity(0.0), 0.0, atol=1e-12)
    np.testing.assert_allclose(d.segments[-1].velocity(d.duration), 0.0, atol=1e-12)
    for a, b in zip(d.segments, d.segments[1:]):
        np.testing.assert_allclose(a.velocity(a.t_end), b.velocity(b.t_start), atol=1e-12,
                                   err_msg=f"velocity jumps between {a.name} and {b.name}")


def planar_heights(q: np.ndarray) -> np.ndarray:
    """Heights [m] of elbow, wrist and ee_gripper_link above base_link (URDF geometry, MR Ch. 4)."""
    pitch = np.cumsum(q[1:])
    # Link vectors in the arm plane (x forward, z up) at zero angle; rotation about +y lowers +x.
    links = [((0.035, 0.1), pitch[0]), ((0.1, 0.0), pitch[1]), ((0.113575, 0.0), pitch[2])]
    z, out = 0.0931, []
    for (x0, z0), a in links:
        z += -x0 * math.sin(a) + z0 * math.cos(a)
        out.append(z)
    return np.array(out)


def test_planar_height_oracle_matches_the_documented_sleep_pose():
    assert planar_heights(SLEEP)[2] == pytest.approx(0.0868, abs=1e-4)  # the sleep pose: gripper 0.087 m above base_link (dance headers)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_dances_keep_the_gripper_above_its_sleep_height(path):
    p = predict_trajectory(load_dance(path, NAMES), SLEEP, dt=0.01, model=MODEL)
    heights = np.array([planar_heights(q) for q in p.q])
    assert heights.min() >= planar_heights(SLEEP)[2] - 1e-6


@pytest.mark.parametrize("module", [dance_package, model, parsing, prediction, checks, header],
                         ids=lambda m: m.__name__)
def test_docstring_examples(module):
    result = doctest.testmod(module)
    assert result.failed == 0 and (result.attempted > 0 or module is checks)
