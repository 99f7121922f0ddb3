"""Twist segments from a synthetic recording whose path error, gripper path and velocities are known.

The file is written here with mcap + mcap_ros2 (no ROS): joint states at 100 Hz in which only the
waist turns, at a constant rate, so that the gripper point moves on a horizontal circle about the
z axis (p(t) = Rz(q1(t)) p(0), ṗ = q̇1 ẑ × p, θ̇ = 0, in closed form); the TF a state publisher
would send of it; and, in the phase ``turn`` only, the commander's topics at 50 Hz with a
constructed path error of constant size (|e_p| = A at every tick, e_θ = ±B) and a constructed
command. The oracles are those constructed values and the closed forms, not the code under test.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.writer import Writer

from xsarm_twist.analysis.analyze import summarize_recording
from xsarm_twist.analysis.recording import read_recording
from xsarm_twist.analysis.twist_segments import measured_task_velocity, twist_segments
from xsarm_twist.commands.demo import format_twist_table
from xsarm_twist.core.kinematics import fk_space
from xsarm_twist.core.model import px100_model
from xsarm_twist.ros.msgdefs import message_definition

T0_NS = 1_800_000_000_000_000_000
JS_DT_NS = 10_000_000  # 100 Hz
TICK_NS = 20_000_000  # 50 Hz
Q_START = np.array([0.0, 0.0796, 1.0402, -1.1198])  # gripper point at (0.20, 0, 0.10) m, pitch 0
WAIST_RATE = 0.6 * math.pi  # rad/s: 1.2 pi, more than half a turn, in the 2 s of 'turn'
TURN = (1.0, 3.0)  # s: the twist segment
A_M = 2e-4  # |path error| at every tick [m]
B_RAD = 3e-3  # |pitch error| at every tick [rad]


def _stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _waist(t: float) -> float:
    """Waist angle [rad] at t [s]: still, then a constant rate in 'turn', then still."""
    return WAIST_RATE * (min(max(t, TURN[0]), TURN[1]) - TURN[0])


def _q(t: float) -> np.ndarray:
    return Q_START + np.array([_waist(t), 0.0, 0.0, 0.0])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _quat(R: np.ndarray) -> dict:
    # R = Rz(ψ) Ry(θ) for every pose of the PX100: from its matrix, with the trace method
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    return {"x": (R[2, 1] - R[1, 2]) / (4 * w), "y": (R[0, 2] - R[2, 0]) / (4 * w),
            "z": (R[1, 0] - R[0, 1]) / (4 * w), "w": w}



def write_twist_recording(path: Path, duration_s: float = 4.0) -> dict:
    """Write the recording; return the constructed values per tick and the start pose."""
    model = px100_model()
    T_start = np.asarray(model.T_world_base) @ fk_space(model, Q_START)
    p0 = T_start[:3, 3]
    w = Writer(str(path))
    schemas = {}

    def schema(name: str):
        if name not in schemas:
            schemas[name] = w.register_msgdef(name, message_definition(name))
        return schemas[name]

    w.add_metadata("xsarm_twist", {"profile": "ideal", "estimator": "log_midpoint"})
    w.write_message("/tf_static", schema("tf2_msgs/msg/TFMessage"), {"transforms": [{
        "header": {"stamp": _stamp(T0_NS), "frame_id": "world"}, "child_frame_id": "px100/base_link",
        "transform": {"translation": {"x": 0.0, "y": 0.0, "z": 0.0}, "rotation": {"w": 1.0}}}]}, log_time=T0_NS)
    w.write_message("/px100/dance/phase", schema("std_msgs/msg/String"), {"data": "hold"}, log_time=T0_NS)
    ticks = {"stamps_ns": [], "e": [], "e_th": [], "cmd": []}
    n_js = int(round(duration_s * 1e9 / JS_DT_NS))
    phase_at = {int(TURN[0] * 1e9): "turn", int(TURN[1] * 1e9): "done"}
    for k in range(n_js + 1):
        ns = k * JS_DT_NS
        t = ns * 1e-9
        if ns in phase_at:
            w.write_message("/px100/dance/phase", schema("std_msgs/msg/String"), {"data": phase_at[ns]},
                            log_time=T0_NS + ns)
        q = _q(t)
        w.write_message("/px100/joint_states", schema("sensor_msgs/msg/JointState"), {
            "header": {"stamp": _stamp(T0_NS + ns), "frame_id": ""}, "name": list(model.joint_names),
            "position": q.tolist(), "velocity": [], "effort": []}, log_time=T0_NS + ns + 1_000_000)
        T = np.asarray(model.T_world_base) @ fk_space(model, q)
        w.write_message("/tf", schema("tf2_msgs/msg/TFMessage"), {"transforms": [{
            "header": {"stamp": _stamp(T0_NS + ns), "frame_id": "px100/base_link"},
            "child_frame_id": "px100/ee_gripper_link",
            "transform": {"translation": dict(zip("xyz", T[:3, 3].tolist())), "rotation": _quat(T[:3, :3])}}]},
            log_time=T0_NS + ns + 1_500_000)
        tick = ns + 5_000_000  # ticks 5 ms after a joint state, received 2 ms later
        if TURN[0] * 1e9 <= tick < TURN[1] * 1e9 and (tick - int(TURN[0] * 1e9) - 5_000_000) % TICK_NS == 0:
            i = len(ticks["stamps_ns"])
            phi = 0.7 * i
            e = A_M * np.array([math.cos(phi), math.sin(phi), 0.0])
            e_th = B_RAD * (-1) ** i
            cmd = [0.01 * i, -0.02, 0.003, 0.001 * i]
            stamp, log = T0_NS + tick, T0_NS + tick + 2_000_000
            w.write_message("/px100/twist/commanded", schema("geometry_msgs/msg/TwistStamped"), {
                "header": {"stamp": _stamp(stamp), "frame_id": "world"},
                "twist": {"linear": dict(zip("xyz", cmd[:3])), "angular": {"x": 0.0, "y": cmd[3], "z": 0.0}}},
                log_time=log)
            w.write_message("/px100/twist/path_error", schema("geometry_msgs/msg/Vector3Stamped"), {
                "header": {"stamp": _stamp(stamp), "frame_id": "world"}, "vector": dict(zip("xyz", e.tolist()))},
                log_time=log)
            w.write_message("/px100/twist/pitch_error", schema("std_msgs/msg/Float64"), {"data": e_th},
                            log_time=log)
            for key, v in (("stamps_ns", stamp), ("e", e), ("e_th", e_th), ("cmd", cmd)):
                ticks[key].append(v)
    w.finish()
    return {"p0": p0, "pitch0": float(Q_START[1] + Q_START[2] + Q_START[3]),
            **{k: np.asarray(v) for k, v in ticks.items()}}


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    path = tmp_path_factory.mktemp("twist") / "run.mcap"
    made = write_twist_recording(path)
    return read_recording(path), made


def test_the_reader_pairs_the_commanders_topics(synthetic):
    rec, made = synthetic
    tc = rec.twist_commands
    assert len(tc) == len(made["stamps_ns"]) == 100  # 2 s at 50 Hz
    np.testing.assert_array_equal(tc.stamps_ns, made["stamps_ns"])
    np.testing.assert_array_equal(tc.task_velocity, made["cmd"])  # (v_x, v_y, v_z, angular.y)
    np.testing.assert_array_equal(tc.path_error_world, made["e"])
    np.testing.assert_array_equal(tc.pitch_error, made["e_th"])


def test_path_error_statistics_are_the_constructed_ones(synthetic):
    rec, _ = synthetic
    (seg,) = twist_segments(rec)
    d = seg.as_dict(rec.origin_ns)
    assert d["name"] == "turn" and d["ticks"] == 100
    # |e_p| = A at every tick, so RMS = max = A; |e_θ| = B at every tick
    assert d["rms_path_error_m"] == pytest.approx(A_M, rel=1e-12)
    assert d["max_path_error_m"] == pytest.approx(A_M, rel=1e-12)
    assert d["max_pitch_error_rad"] == pytest.approx(B_RAD, rel=1e-12)
    assert d["rms_pitch_error_rad"] == pytest.approx(B_RAD, rel=1e-12)
    # the phase 'turn' starts at t = 1 s after the first message (log time of the 'hold' event)
    assert d["t_start"] == pytest.approx(1.0, abs=1e-9) and d["t_end"] == pytest.approx(3.0, abs=1e-9)


def test_desired_path_is_the_commanders_measured_pose_plus_the_error(synthetic):
    rec, made = synthetic
    (seg,) = twist_segments(rec)
    # the commander held the joint state of 5 ms before the tick (received 1 ms after its stamp,
    # the tick's messages 2 ms after the tick): its gripper point is Rz(q1) p0 in closed form
    t_js = (made["stamps_ns"] - T0_NS - 5_000_000) * 1e-9
    p_meas = np.array([_rz(_waist(t)) @ made["p0"] for t in t_js])
    # rounding: FK of a 0.2 m arm in float64 (~1e-16 m) and the quaternion round trip of none (joint states)
    np.testing.assert_allclose(seg.desired[:, :3], p_meas + made["e"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(seg.desired[:, 3], made["pitch0"] + made["e_th"], rtol=0, atol=1e-12)


def test_measured_velocity_is_the_point_velocity_not_v_s(synthetic):
    rec, made = synthetic
    (seg,) = twist_segments(rec)
    mid = (made["stamps_ns"] - T0_NS + TICK_NS // 2) * 1e-9
    inside = (mid > TURN[0] + 0.02) & (mid < TURN[1] - 0.02)  # away from the rate's two steps
    p = np.array([_rz(_waist(t)) @ made["p0"] for t in mid[inside]])
    pdot = WAIST_RATE * np.c_[-p[:, 1], p[:, 0], np.zeros(len(p))]  # ω ẑ × p
    # central differences over 10 ms on a circle: relative error (ω Δt)²/6 ≈ 6e-5 of |ṗ| ≈ 0.38 m/s,
    # and linear interpolation between samples (Δt²/8)|p⃛| ≈ 1.7e-5 m/s: 1e-4 m/s bounds both
    np.testing.assert_allclose(seg.measured[inside, :3], pdot, rtol=0, atol=1e-4)
    np.testing.assert_allclose(seg.measured[inside, 3], 0.0, rtol=0, atol=1e-9)  # the pitch does not change
    # the spatial twist's v_s would be 0 here (a rotation about the world z axis through the origin)
    assert np.min(np.linalg.norm(seg.measured[inside, :3], axis=1)) > 0.3


def test_a_circular_desired_path_gets_circle_metrics(synthetic):
    rec, made = synthetic
    (seg,) = twist_segments(rec)
    d = seg.as_dict(rec.origin_ns)
    r = math.hypot(made["p0"][0], made["p0"][1])
    # the desired points are on the circle of radius r, moved by |e| = A: the fit is within A of r
    assert d["desired_circle"]["radius_mm"] == pytest.approx(1e3 * r, abs=1e3 * A_M)
    # the recorded path from TF is the exact circle about the z axis (quaternion round trip ~1e-12 m)
    assert d["circle"]["radius_mm"] == pytest.approx(1e3 * r, abs=1e-6)
    assert d["circle"]["rms_radial_mm"] < 1e-6 and d["circle"]["height_pp_mm"] < 1e-6
    assert d["circle"]["center_m"][:2] == pytest.approx([0.0, 0.0], abs=1e-9)


def test_summary_and_table_carry_the_segment(synthetic):
    rec, _ = synthetic
    analysis = summarize_recording(rec)
    (entry,) = analysis.summary["twist_segments"]
    assert entry["name"] == "turn" and len(analysis.twist_segments) == 1
    table = format_twist_table(analysis.summary)
    assert "turn" in table and f"{1e3 * A_M:.3f}" in table and "circle of radius" in table
    assert format_twist_table({"phases": []}) == ""


def test_no_twist_topics_no_segments(tmp_path):
    from tests.analysis.test_recording import write_recording

    write_recording(tmp_path / "plain.mcap")
    rec = read_recording(tmp_path / "plain.mcap")
    assert rec.twist_commands is None and twist_segments(rec) == []


def test_measured_velocity_needs_two_poses():
    from xsarm_twist.analysis.paths import EePath

    one = EePath(np.array([0], dtype=np.int64), np.zeros((1, 3)), np.zeros(1))
    with pytest.raises(ValueError, match="at least 2 poses"):
        measured_task_velocity(one, [0])


def _circle(n: int = 200, r: float = 0.04, height_pp: float = 0.0, turns: float = 1.0) -> np.ndarray:
    """x_ref per tick of a circle about (0.2, 0.04) m whose height varies by ``height_pp`` [m] (two waves)."""
    a = np.linspace(0.0, 2.0 * math.pi * turns, n)
    return np.c_[0.2 + r * np.cos(a), 0.04 + r * np.sin(a), 0.1 + 0.5 * height_pp * np.sin(2.0 * a), np.zeros(n)]


def test_a_circle_whose_height_varies_is_a_circle_with_its_height_as_a_figure():
    from xsarm_twist.analysis.twist_segments import path_kind

    # the real-time circle: 1.05 mm of height peak-to-peak, more than 1 % of its 40 mm radius
    kind, fit = path_kind(_circle(height_pp=1.05e-3))
    assert kind == "circle"
    assert fit.height_pp_m == pytest.approx(1.05e-3, rel=1e-3) and fit.radius_m == pytest.approx(0.04, rel=1e-9)
    assert path_kind(_circle(turns=0.4))[0] == "path"  # less than half a turn is an arc, not a circle


def test_a_square_is_a_path_and_a_nod_a_still_point():
    from xsarm_twist.analysis.twist_segments import describe_path, path_kind

    s = np.linspace(0.0, 1.0, 50, endpoint=False)
    edges = [np.c_[0.2 + 0.06 * s, 0 * s], np.c_[0.26 + 0 * s, 0.06 * s], np.c_[0.26 - 0.06 * s, 0.06 + 0 * s],
             np.c_[0.2 + 0 * s, 0.06 - 0.06 * s]]
    xy = np.vstack(edges + [[[0.2, 0.0]]])
    square = np.c_[xy, np.full(len(xy), 0.1), np.zeros(len(xy))]
    assert path_kind(square) == ("path", None)
    d = describe_path(square[:, :3], square[:, 3])
    assert d["length_mm"] == pytest.approx(240.0, rel=1e-9)  # four 60 mm sides
    assert d["extent_mm"] == pytest.approx([60.0, 60.0, 0.0], abs=1e-9) and d["start_to_end_mm"] < 1e-9
    nod = np.c_[np.tile([0.2, 0.0, 0.1], (40, 1)) + 1e-5 * np.arange(40)[:, None], 0.4 * np.sin(np.linspace(0, 3, 40))]
    assert path_kind(nod) == ("still point", None)
    nan = np.full((3, 4), np.nan)
    assert path_kind(np.vstack([nan, nod]))[0] == "still point"  # ticks before the first joint state left out


def test_every_segment_entry_has_every_key(synthetic):
    rec, _ = synthetic
    (seg,) = twist_segments(rec)
    d = seg.as_dict(rec.origin_ns)
    assert d["path"]["kind"] == seg.kind == "circle"
    assert d["still_point"] is None
    assert d["path"]["recorded"]["points"] == len(seg.path.stamps_ns)
    # a constant waist rate turns the gripper point about z: between the first and the last pose the arc is r φ
    # (the chords of 100 Hz samples are shorter by φ_step²/24 of it, 1e-5)
    r = math.hypot(*seg.path.p_world[0, :2])
    turned = WAIST_RATE * (seg.path.stamps_ns[-1] - seg.path.stamps_ns[0]) * 1e-9
    assert TURN[0] * 1e9 <= seg.path.stamps_ns[0] - T0_NS and seg.path.stamps_ns[-1] - T0_NS <= TURN[1] * 1e9
    assert d["path"]["recorded"]["length_mm"] == pytest.approx(1e3 * r * turned, rel=1e-4)
