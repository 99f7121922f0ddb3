"""Twist segments: parsing, the player (the commander's control law), prediction and refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from xsarm_twist.core.dance import (
    DanceError,
    DancePlayer,
    check_dance_on_arm,
    command_schedule,
    default_servo,
    parse_dance,
    player,
    predict_trajectory,
)
from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
from xsarm_twist.core.task_paths import circle_path

MODEL = px100_model()
NAMES = list(MODEL.joint_names)
# The gripper point at (0.20, 0, 0.10) m in world with pitch 0 (the circle dance's start).
Q_FRONT = np.array([0.0, 0.07960, 1.04020, -1.11980])


def dance(*segments, rate_hz=50):
    return parse_dance({"joints": NAMES, "rate_hz": rate_hz, "segments": list(segments)}, "t.yaml")


def fd_task_pose(q):
    """Independent task pose: FK position and pitch = q2 + q3 + q4 (PX100: R = Rz(q1) Ry(q2+q3+q4))."""
    from xsarm_twist.core.kinematics import fk_space

    T = MODEL.T_world_base @ fk_space(MODEL, q)
    return np.append(T[:3, 3], q[1] + q[2] + q[3])


def fd_jacobian(q, h=1e-6):
    """Task Jacobian by central differences of :func:`fd_task_pose`."""
    return np.column_stack([(fd_task_pose(q + h * e) - fd_task_pose(q - h * e)) / (2 * h) for e in np.eye(4)])


# ----------------------------------------------------------------------------- parsing
def test_a_twist_segment_parses_with_numbers_and_expressions_and_frame():
    d = dance({"name": "left", "duration": 2, "twist": {"vy": 0.02, "pitch": "0.1*sin(pi*s)", "frame": "ee"}})
    seg = d.segments[0]
    assert seg.is_twist and d.has_twist and seg.expressions == ()
    assert seg.twist.frame == "ee"
    assert [e.evaluate(0.5, 0.5) for e in seg.twist.expressions] == pytest.approx([0, 0.02, 0, 0.1])


def test_named_paths_parse_into_the_task_paths():
    d = dance({"duration": 12, "twist": {"path": {"circle": {"radius": 0.04, "period": 10, "turns": 1, "ramp": 1,
                                                             "center_direction": [0, 1, 0]}}}},
              {"duration": 9, "twist": {"path": {"square": {"side": 0.04, "speed": 0.02}}}},
              {"duration": 2, "twist": {"path": {"line": {"delta": [0, 0, 0.02], "speed": 0.01}}}})
    circle = d.segments[0].twist.build_path()
    assert circle.duration == pytest.approx(11.0)
    assert circle.center_offset == pytest.approx([0, 0.04, 0])
    assert d.segments[1].twist.build_path().duration == pytest.approx(8.0)
    assert d.segments[2].twist.build_path().displacement(2.0) == pytest.approx([0, 0, 0.02, 0])


def test_mixed_dances_parse_and_round_trip():
    d = dance({"name": "up", "duration": 1, "velocity": [0, 0.1, 0, 0]},
              {"name": "circle", "duration": 12, "twist": {"path": {"circle": {"radius": 0.04, "period": 10}}}},
              {"name": "slide", "duration": 1, "twist": {"vx": "0.01*s"}})
    assert [s.is_twist for s in d.segments] == [False, True, True]
    again = parse_dance(d.to_mapping(), "again.yaml")
    assert again == d
    assert d.reordered(NAMES) == d


@pytest.mark.parametrize("segment, field, message", [
    ({"velocity": [0, 0, 0, 0], "twist": {"vx": 0}}, "velocity/twist", "not both"),
    ({"twist": {"vw": 0}}, "twist", "unknown key"),
    ({"twist": {}}, "twist", "at least one of vx, vy, vz, pitch"),
    ({"twist": [0, 0, 0, 0]}, "twist", "must be a mapping"),
    ({"twist": {"vx": 0, "frame": "base"}}, "twist.frame", "'world' or 'ee'"),
    ({"twist": {"vx": "sin(time)"}}, "twist.vx", "unknown name 'time'"),
    ({"twist": {"vx": "log(s - 1)"}}, "twist.vx", "log"),
    ({"twist": {"vx": 0, "path": {"circle": {"radius": 0.04, "period": 10}}}}, "twist.path", "remove 'vx'"),
    ({"twist": {"frame": "ee", "path": {"circle": {"radius": 0.04, "period": 10}}}}, "twist.frame", "world"),
    ({"twist": {"path": {"spiral": {}}}}, "twist.path", "unknown path 'spiral'"),
    ({"twist": {"path": {"circle": {"radius": 0.04}}}}, "twist.path.circle", "missing: period"),
    ({"twist": {"path": {"circle": {"radius": 0.04, "period": 10, "turn": 1}}}}, "twist.path.circle",
     "unknown key"),
    ({"twist": {"path": {"circle": {"radius": "big", "period": 10}}}}, "twist.path.circle.radius",
     "must be a number"),
    ({"twist": {"path": {"circle": {"radius": -0.04, "period": 10}}}}, "twist.path.circle", "radius_m"),
    ({"twist": {"path": {"circle": {"radius": 0.04, "period": 10, "counterclockwise": 1}}}},
     "twist.path.circle.counterclockwise", "true or false"),
    ({"twist": {"path": {"line": {"delta": [0, 1], "speed": 0.1}}}}, "twist.path.line.delta", "list of 3"),
    ({"twist": {"path": {"circle": {"radius": 0.04, "period": 20}}}}, "twist.path", "longer than the segment"),
])
def test_bad_twist_segments_are_clear_errors(segment, field, message):
    with pytest.raises(DanceError) as info:
        dance({"name": "bad", "duration": 12, **segment})
    assert info.value.field == field
    assert info.value.segment_name == "bad"
    assert message in str(info.value)
    assert str(info.value).startswith("t.yaml: segment 0 'bad': ")


def test_a_twist_dance_has_no_precomputed_schedule():
    d = dance({"name": "go", "duration": 1, "twist": {"vz": 0.01}})
    with pytest.raises(DanceError, match="DancePlayer") as info:
        command_schedule(d)
    assert info.value.field == "twist"
    with pytest.raises(ValueError, match="needs the robot model"):
        DancePlayer(d)
    with pytest.raises(ValueError, match="model's joint order"):
        DancePlayer(parse_dance({"joints": NAMES[::-1], "segments": [{"duration": 1, "twist": {"vz": 0.01}}]}),
                    MODEL)


# ----------------------------------------------------------------------------- the player
def test_player_first_tick_of_a_twist_is_the_exact_inverse_of_the_fd_jacobian():
    d = dance({"duration": 1, "twist": {"vx": 0.01, "vy": -0.02, "vz": 0.005, "pitch": 0.1}})
    tick = DancePlayer(d, MODEL).command(0, Q_FRONT)
    # no path error at the first tick; feed-forward over the hold interval = the constant velocity
    expected = np.linalg.solve(fd_jacobian(Q_FRONT), [0.01, -0.02, 0.005, 0.1])
    np.testing.assert_allclose(tick.qdot, expected, atol=1e-7)
    assert tick.segment_index == 0 and tick.twist.path_error == pytest.approx(np.zeros(4), abs=1e-15)


def test_player_plays_joint_segments_as_the_schedule_and_zero_after_the_end():
    d = dance({"duration": 0.1, "velocity": [0, "s", 0, 0]}, {"duration": 0.1, "twist": {"vz": 0.01}})
    p = DancePlayer(d, MODEL)
    for k in range(5):
        np.testing.assert_array_equal(p.command(k, SLEEP_POSITIONS).qdot, command_schedule(
            parse_dance({"joints": NAMES, "segments": [{"duration": 0.1, "velocity": [0, "s", 0, 0]}]}))[k])
    assert p.command(5, SLEEP_POSITIONS).twist is not None
    done = p.command(10, SLEEP_POSITIONS)
    assert done.segment_index == -1 and not done.qdot.any()
    with pytest.raises(ValueError, match="tick"):
        p.command(-1, SLEEP_POSITIONS)


def test_player_dithers_twist_commands_to_the_goal_quantum_and_leads_the_servo_ramp():
    servo = default_servo()
    d = dance({"duration": 1, "twist": {"vy": 0.02}})
    p = DancePlayer(d, MODEL, servo)
    assert p.servo_lag_s == pytest.approx(0.3)
    q = servo.velocity_resolution
    for k in range(10):
        u = p.command(k, Q_FRONT).qdot
        np.testing.assert_allclose(np.abs(u) / q - np.floor(np.abs(u) / q), 0.5 * (u != 0), atol=1e-9)


def test_player_docstring_example():
    import doctest

    assert doctest.testmod(player).failed == 0


# ----------------------------------------------------------------------------- prediction
def test_prediction_of_a_circle_is_a_pure_numpy_closed_loop():
    """Ideal servos (servo None): q advances by the held command over each tick. The oracle: the
    exact circle, a finite-difference Jacobian, the undamped inverse, feed-forward over the hold
    interval plus 4/s x the path error, Euler over each period."""
    rate, T = 50.0, 0.02
    d = dance({"name": "circle", "duration": 4, "twist": {"path": {"circle": {"radius": 0.04, "period": 4,
                                                                              "center_direction": [0, 1, 0]}}}})
    pred = predict_trajectory(d, Q_FRONT, model=MODEL)
    path = circle_path(0.04, 4, 1.0, (0, 1, 0))
    x0 = fd_task_pose(Q_FRONT)
    q = Q_FRONT.copy()
    qs = [q.copy()]
    for k in range(int(4 * rate)):
        t = k * T
        x_ref = x0 + path.displacement(t)
        ff = (path.displacement(t + T) - path.displacement(t)) / T
        e = x_ref - fd_task_pose(q)
        q = q + T * np.linalg.solve(fd_jacobian(q), ff + 4.0 * e)
        qs.append(q.copy())
    ticks = np.array([np.argmin(np.abs(pred.t - k * T)) for k in range(len(qs))])
    np.testing.assert_allclose(pred.q[ticks], np.array(qs), atol=1e-6)
    assert len(pred.twist_ticks) == 200
    # a joint velocity held over a tick leaves the point off its curved path by up to a T²/2
    # (a = r ω² = 0.1 m/s²); the loop (K = 4/s) removes it at K T per tick: e <= a T/(2K) = 0.25 mm
    worst = max(tk.twist.position_error_m for tk in pred.twist_ticks)
    assert worst < 0.04 * (2 * math.pi / 4) ** 2 * T / (2 * 4.0)


# ----------------------------------------------------------------------------- refusals
def violations(d, q0=Q_FRONT, servo=None):
    v = check_dance_on_arm(d, MODEL, q0, servo=servo)
    return v.violations


def test_a_twist_that_would_cross_a_joint_limit_is_refused_with_time_and_place():
    # pitch up at 0.5 rad/s for 5 s: the wrist would pass its lower limit (-1.745 rad)
    vs = violations(dance({"name": "nod", "duration": 5, "twist": {"pitch": -0.5}}))
    lower = [v for v in vs if v.kind == "lower" and v.joint == "wrist_angle"]
    assert lower and lower[0].segment_name == "nod"
    assert "in segment 0 'nod'" in lower[0].message and "t=" in lower[0].message
    assert 0.0 < lower[0].t < 5.0


def test_a_twist_that_would_exceed_a_velocity_limit_is_refused():
    # 1 m/s sideways at 0.2 m from the waist axis: the waist would turn at 5 rad/s > pi
    vs = violations(dance({"name": "dash", "duration": 0.2, "twist": {"vy": 1.0}}))
    assert any(v.kind == "velocity" and v.joint == "waist" and v.t == 0.0 for v in vs)


def test_a_twist_that_would_pass_near_the_straight_arm_is_refused():
    # reach out at 4 cm/s for 4 s from 0.20 m: the arm straightens near 0.32 m, about t = 3 s, before
    # the point falls behind its path
    vs = violations(dance({"name": "reach", "duration": 4, "twist": {"vx": 0.04}}))
    sing = [v for v in vs if v.kind == "singularity"]
    assert sing and sing[0].segment_name == "reach" and 2.5 < sing[0].t < 3.5
    assert all(sing[0].t <= v.t for v in vs if v.kind == "path")


def test_a_twist_that_would_leave_the_workspace_is_refused():
    # down at 5 cm/s for 3 s from 0.10 m: the gripper point would go through the table (z = 0)
    vs = violations(dance({"name": "dive", "duration": 3, "twist": {"vz": -0.05}}))
    floor = [v for v in vs if v.kind == "workspace"]
    assert floor and floor[0].segment_name == "dive"
    assert 2.0 - 0.1 < floor[0].t < 2.0 + 0.1  # 0.10 m / 0.05 m/s
    assert "q = (" in floor[0].message


def test_a_path_out_of_reach_is_refused_where_the_arm_stops_following():
    # 0.2 m outward at 4 cm/s: past the arm's reach (about 0.3 m) the point falls behind its path
    vs = violations(dance({"name": "far", "duration": 5.5, "twist": {
        "path": {"line": {"delta": [0.2, 0, 0], "speed": 0.04}}}}))
    path = [v for v in vs if v.kind == "path"]
    assert path and path[0].segment_name == "far"
    assert "reference point (" in path[0].message


def test_the_circle_dance_is_accepted_on_the_xs_sdk_servo():
    from pathlib import Path

    from xsarm_twist.core.dance import load_dance

    d = load_dance(Path(__file__).resolve().parents[3] / "dances" / "circle.yaml", NAMES)
    v = check_dance_on_arm(d, MODEL, SLEEP_POSITIONS, servo=default_servo())
    assert v.accepted, v.message
    circle = [tk for tk in v.prediction.twist_ticks if tk.t >= d.segments[2].t_start + 2.0]
    assert max(tk.twist.position_error_m for tk in circle) < 0.5e-3
