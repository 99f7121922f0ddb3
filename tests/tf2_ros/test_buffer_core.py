"""The embedded tf2 buffer, semantic by semantic, with the numbers and messages tf2 gives.

Poses are checked against an independent oracle (scipy's Rotation and Slerp, numpy products);
messages are tf2's texts (tf2/src/cache.cpp and buffer_core.cpp of ros2/geometry2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import tf2_py
import tf2_ros
from rclpy.duration import Duration
from rclpy.time import Time
from scipy.spatial.transform import Rotation
from tf2_ros.buffer import Buffer

from .helpers import at, interpolated, pose, pose_of, rotvec_quat, stamp, transform

# Products of a handful of unit quaternions and 3-vectors: rounding of a few ulps.
ATOL = 1e-12

Q_A0 = rotvec_quat([0.0, 0.0, 0.3])
Q_A1 = rotvec_quat([0.2, -0.1, 1.1])
Q_B = rotvec_quat([0.5, 0.0, 0.0])


def chain_buffer(**kwargs) -> Buffer:
    """world -> a (moving, samples at 1, 2, 3 s), a -> b (moving, samples at 1.5 and 2.5 s)."""
    b = Buffer(**kwargs)
    b.set_transform(transform("world", "a", 1.0, (1.0, 0.0, 0.0), Q_A0), "test")
    b.set_transform(transform("world", "a", 2.0, (2.0, 1.0, 0.0), Q_A1), "test")
    b.set_transform(transform("world", "a", 3.0, (3.0, 1.0, 0.5), Q_A0), "test")
    b.set_transform(transform("a", "b", 1.5, (0.0, 0.1, 0.0), Q_B), "test")
    b.set_transform(transform("a", "b", 2.5, (0.0, 0.3, 0.0), Q_A1), "test")
    return b


def assert_pose(msg, expected: np.ndarray) -> None:
    np.testing.assert_allclose(pose_of(msg), expected, atol=ATOL, rtol=0)


# ---------------------------------------------------------------------------------- time zero


def test_time_zero_is_the_latest_common_time_of_the_chain():
    b = chain_buffer()
    out = b.lookup_transform("world", "b", Time())
    # world->a is known up to 3.0 s, a->b up to 2.5 s: the chain only up to 2.5 s
    assert (out.header.stamp.sec, out.header.stamp.nanosec) == (2, 500_000_000)
    assert out.header.frame_id == "world" and out.child_frame_id == "b"
    T_world_a = interpolated(2.5, 2.0, (2.0, 1.0, 0.0), Q_A1, 3.0, (3.0, 1.0, 0.5), Q_A0)
    assert_pose(out, T_world_a @ pose((0.0, 0.3, 0.0), Q_A1))
    assert b.get_latest_common_time("world", "b") == Time(seconds=2.5)
    assert b.get_latest_common_time("world", "a") == Time(seconds=3)


def test_static_links_do_not_limit_the_latest_common_time():
    b = chain_buffer()
    b.set_transform_static(transform("b", "tool", 0.0, (0.0, 0.0, 0.05)), "test")
    assert b.lookup_transform("world", "tool", Time()).header.stamp == stamp(2.5)
    only_static = Buffer()
    only_static.set_transform_static(transform("world", "base", 7.0, (1.0, 2.0, 3.0)), "test")
    out = only_static.lookup_transform("world", "base", Time())
    assert out.header.stamp == stamp(0.0)  # every link static: time zero
    assert (out.transform.translation.x, out.transform.translation.y, out.transform.translation.z) == (1, 2, 3)


def test_latest_common_time_across_two_branches():
    b = chain_buffer()
    b.set_transform(transform("world", "c", 2.2, (0.0, 0.0, 1.0)), "test")
    b.set_transform(transform("world", "c", 2.8, (0.0, 0.0, 2.0)), "test")
    # b's branch is known up to 2.5 s, c's up to 2.8 s
    out = b.lookup_transform("c", "b", Time())
    assert out.header.stamp == stamp(2.5)
    T_world_c = pose((0.0, 0.0, 1.0 + (2.5 - 2.2) / 0.6), (0, 0, 0, 1))
    T_world_b = interpolated(2.5, 2.0, (2.0, 1.0, 0.0), Q_A1, 3.0, (3.0, 1.0, 0.5), Q_A0) @ pose((0, 0.3, 0), Q_A1)
    assert_pose(out, np.linalg.inv(T_world_c) @ T_world_b)


# ---------------------------------------------------------------------------------- interpolation


@pytest.mark.parametrize("t_s", [1.0, 1.25, 1.5, 1.9, 2.0, 2.75])
def test_interpolation_linear_translation_and_slerp(t_s):
    b = chain_buffer()
    out = b.lookup_transform("world", "a", at(t_s))
    assert out.header.stamp == stamp(t_s)
    if t_s <= 2.0:
        expected = interpolated(t_s, 1.0, (1.0, 0.0, 0.0), Q_A0, 2.0, (2.0, 1.0, 0.0), Q_A1)
    else:
        expected = interpolated(t_s, 2.0, (2.0, 1.0, 0.0), Q_A1, 3.0, (3.0, 1.0, 0.5), Q_A0)
    assert_pose(out, expected)


def test_slerp_takes_the_short_way_when_the_quaternions_have_opposite_signs():
    # 170 deg and -170 deg about z are 20 deg apart; the long way round is 340 deg
    q0 = rotvec_quat([0.0, 0.0, math.radians(170)])
    q1 = tuple(-c for c in rotvec_quat([0.0, 0.0, math.radians(-170)]))
    b = Buffer()
    b.set_transform(transform("world", "a", 0.0, (0, 0, 0), q0), "test")
    b.set_transform(transform("world", "a", 1.0, (0, 0, 0), q1), "test")
    out = b.lookup_transform("world", "a", at(0.5))
    r = out.transform.rotation
    yaw = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_euler("xyz")[2]
    assert abs(abs(yaw) - math.pi) < 1e-12  # halfway is 180 deg, not 0 deg


def test_between_samples_with_different_parents_the_older_sample_is_used():
    b = Buffer()
    b.set_transform(transform("world", "p1", 0.0, (1.0, 0.0, 0.0)), "test")
    b.set_transform_static(transform("world", "p2", 0.0, (0.0, 5.0, 0.0)), "test")
    b.set_transform_static(transform("world", "p1", 0.0, (1.0, 0.0, 0.0)), "test")
    b.set_transform(transform("p1", "c", 1.0, (0.1, 0.0, 0.0)), "test")
    b.set_transform(transform("p2", "c", 2.0, (0.2, 0.0, 0.0)), "test")
    # re-parented: before 2 s under p1, from 2 s under p2; no interpolation across the change
    assert pose_of(b.lookup_transform("world", "c", at(1.0)))[:3, 3] == pytest.approx([1.1, 0, 0], abs=ATOL)
    assert pose_of(b.lookup_transform("world", "c", at(1.5)))[:3, 3] == pytest.approx([1.1, 0, 0], abs=ATOL)
    assert pose_of(b.lookup_transform("world", "c", at(2.0)))[:3, 3] == pytest.approx([0.2, 5, 0], abs=ATOL)
    assert pose_of(b.lookup_transform("world", "c", Time()))[:3, 3] == pytest.approx([0.2, 5, 0], abs=ATOL)
    assert "Frame c exists with parent p2." in b.all_frames_as_string()


# ---------------------------------------------------------------------------------- extrapolation


def test_extrapolation_into_the_future_and_the_past_with_tf2s_messages():
    b = chain_buffer()
    with pytest.raises(tf2_ros.ExtrapolationException) as future:
        b.lookup_transform("world", "b", at(2.75))
    assert str(future.value) == (
        "Lookup would require extrapolation into the future.  Requested time 2.750000 but the latest data "
        "is at time 2.500000, when looking up transform from frame [b] to frame [world]")
    with pytest.raises(tf2_ros.ExtrapolationException) as past:
        b.lookup_transform("world", "a", at(0.5))
    assert str(past.value) == (
        "Lookup would require extrapolation into the past.  Requested time 0.500000 but the earliest data "
        "is at time 1.000000, when looking up transform from frame [a] to frame [world]")
    assert isinstance(past.value, tf2_ros.TransformException)


def test_a_single_sample_answers_only_its_own_stamp():
    b = Buffer()
    b.set_transform(transform("world", "a", 4.0, (1.0, 0.0, 0.0)), "test")
    assert b.lookup_transform("world", "a", at(4.0)).header.stamp == stamp(4.0)
    with pytest.raises(tf2_ros.ExtrapolationException) as e:
        b.lookup_transform("world", "a", at(4.5))
    assert str(e.value) == ("Lookup would require extrapolation at time 4.500000, but only time 4.000000 is in "
                            "the buffer, when looking up transform from frame [a] to frame [world]")


def test_extrapolation_on_the_target_side_names_both_frames():
    b = chain_buffer()
    b.set_transform(transform("world", "c", 1.0), "test")
    b.set_transform(transform("world", "c", 2.0), "test")
    ok, why = b.can_transform_core("c", "a", at(2.5))
    assert not ok
    assert why == ("Lookup would require extrapolation into the future.  Requested time 2.500000 but the latest "
                   "data is at time 2.000000, when looking up transform from frame [a] to frame [c]")


# ---------------------------------------------------------------------------------- cache time


def test_cache_time_prunes_before_each_insertion_and_refuses_older_data():
    b = Buffer(cache_time=Duration(seconds=2))
    for t in range(11):
        b.set_transform(transform("world", "a", float(t), (float(t), 0.0, 0.0)), "test")
    # inserting 10 s pruned what was older than 9 s - 2 s: 7, 8, 9 and 10 s remain
    with pytest.raises(tf2_ros.ExtrapolationException, match="earliest data is at time 7.000000"):
        b.lookup_transform("world", "a", at(6.5))
    assert b.lookup_transform("world", "a", at(7.25)).transform.translation.x == pytest.approx(7.25, abs=ATOL)
    # older than 10 s - 2 s: refused, and the insertion pruned with the newest stamp, 10 s: 7 s is gone
    b.set_transform(transform("world", "a", 7.5, (100.0, 0.0, 0.0)), "test")
    with pytest.raises(tf2_ros.ExtrapolationException, match="earliest data is at time 8.000000"):
        b.lookup_transform("world", "a", at(7.5))
    b.set_transform(transform("world", "a", 8.5, (100.0, 0.0, 0.0)), "test")  # within the span: kept
    assert b.lookup_transform("world", "a", at(8.5)).transform.translation.x == pytest.approx(100.0)


def test_default_cache_time_is_ten_seconds():
    b = Buffer()
    for t in range(0, 31):
        b.set_transform(transform("world", "a", float(t)), "test")
    assert b.can_transform("world", "a", at(20.0))
    assert not b.can_transform("world", "a", at(18.5))


# ---------------------------------------------------------------------------------- statics


def test_static_transforms_never_expire_and_survive_clear():
    b = Buffer(cache_time=Duration(seconds=1))
    b.set_transform_static(transform("world", "base", 0.0, (0.0, 0.0, 0.1)), "test")
    b.set_transform(transform("base", "ee", 1000.0, (0.3, 0.0, 0.0)), "test")
    b.set_transform(transform("base", "ee", 1001.0, (0.4, 0.0, 0.0)), "test")
    out = b.lookup_transform("world", "ee", at(1000.5))
    assert pose_of(out)[:3, 3] == pytest.approx([0.35, 0.0, 0.1], abs=ATOL)
    assert b.lookup_transform("world", "base", at(123456.0)).header.stamp == stamp(123456.0)
    b.clear()
    assert not b.can_transform("world", "ee", Time())
    assert b.can_transform("world", "base", at(5.0))


def test_a_static_transform_replaces_a_frames_history_and_the_reverse():
    b = Buffer()
    b.set_transform(transform("world", "a", 1.0, (1.0, 0.0, 0.0)), "test")
    b.set_transform(transform("world", "a", 2.0, (2.0, 0.0, 0.0)), "test")
    b.set_transform_static(transform("world", "a", 0.0, (9.0, 0.0, 0.0)), "test")
    assert b.lookup_transform("world", "a", at(1.5)).transform.translation.x == 9.0
    b.set_transform(transform("world", "a", 5.0, (5.0, 0.0, 0.0)), "test")
    assert not b.can_transform("world", "a", at(1.5))
    assert b.lookup_transform("world", "a", Time()).transform.translation.x == 5.0


# ---------------------------------------------------------------------------------- full lookup


def test_lookup_transform_full_through_a_fixed_frame():
    # a robot base moving in the world, with a camera fixed on it
    b = Buffer()
    qa, qb = rotvec_quat([0, 0, 0.2]), rotvec_quat([0, 0, 0.6])
    b.set_transform(transform("world", "base", 1.0, (1.0, 0.0, 0.0), qa), "test")
    b.set_transform(transform("world", "base", 2.0, (2.0, 0.5, 0.0), qb), "test")
    b.set_transform_static(transform("base", "camera", 0.0, (0.1, 0.0, 0.3), rotvec_quat([0, 0.4, 0])), "test")
    out = b.lookup_transform_full("camera", at(2.0), "camera", at(1.0), "world")
    T_w_cam = {t: pose(x, q) @ pose((0.1, 0.0, 0.3), rotvec_quat([0, 0.4, 0]))
               for t, x, q in ((1.0, (1.0, 0.0, 0.0), qa), (2.0, (2.0, 0.5, 0.0), qb))}
    assert_pose(out, np.linalg.inv(T_w_cam[2.0]) @ T_w_cam[1.0])
    assert out.header.stamp == stamp(2.0)  # the target time
    assert (out.header.frame_id, out.child_frame_id) == ("camera", "camera")
    assert b.can_transform_full("camera", at(2.0), "camera", at(1.0), "world")
    assert not b.can_transform_full("camera", at(2.5), "camera", at(1.0), "world")
    with pytest.raises(tf2_ros.LookupException, match='"nowhere" passed to lookupTransform argument fixed_frame'):
        b.lookup_transform_full("camera", at(2.0), "camera", at(1.0), "nowhere")


# ---------------------------------------------------------------------------------- errors


def test_can_transform_returns_false_with_tf2s_reason_and_never_raises():
    b = chain_buffer()
    b.set_transform(transform("elsewhere", "island", 2.0), "test")
    assert b.can_transform("world", "b", at(2.0)) == 1
    assert b.can_transform("world", "nope", Time()) == 0
    assert b.can_transform("world", "b", at(99.0)) == 0
    assert b.can_transform("world", "island", Time()) == 0
    assert b.can_transform("", "b", Time()) == 0
    assert type(b.can_transform("world", "b", at(2.0))) is int  # 1 or 0, as the real bindings return
    assert b.can_transform("world", "nope", Time(), return_debug_tuple=True) == (
        0, 'Invalid frame ID "nope" passed to canTransform argument source_frame - frame does not exist')
    assert b.can_transform("/world", "b", Time(), return_debug_tuple=True) == (
        0, "Invalid frame ID \"/world\" passed to canTransform argument target_frame - in tf2 frame_ids "
        "cannot start with a '/'")


def test_lookup_errors_are_tf2s_exceptions_with_tf2s_messages():
    b = chain_buffer()
    b.set_transform(transform("elsewhere", "island", 2.0), "test")
    with pytest.raises(tf2_ros.LookupException) as e:
        b.lookup_transform("world", "px100/ee_gripper_link", Time())
    assert str(e.value) == '"px100/ee_gripper_link" passed to lookupTransform argument source_frame does not exist. '
    with pytest.raises(tf2_ros.ConnectivityException) as e:
        b.lookup_transform("world", "island", at(2.0))
    assert str(e.value) == ("Could not find a connection between 'world' and 'island' because they are not part of "
                            "the same tree.Tf has two or more unconnected trees.")
    with pytest.raises(tf2_ros.InvalidArgumentException) as e:
        b.lookup_transform("", "b", Time())
    assert str(e.value) == 'Invalid argument "" passed to lookupTransform argument target_frame - in tf2 frame_ids ' \
        "cannot be empty"
    for cls in (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException,
                tf2_ros.InvalidArgumentException, tf2_ros.TimeoutException):
        assert issubclass(cls, tf2_ros.TransformException)
        assert cls is getattr(tf2_py, cls.__name__)


def test_a_loop_in_the_tree_is_a_lookup_error():
    b = Buffer()
    b.set_transform_static(transform("a", "b", 0.0), "test")
    b.set_transform_static(transform("b", "a", 0.0), "test")
    b.set_transform_static(transform("world", "w", 0.0), "test")
    with pytest.raises(tf2_ros.LookupException, match="The tf tree is invalid because it contains a loop."):
        b.lookup_transform("world", "a", Time())


def test_same_frame_is_identity_even_for_an_unknown_frame():
    b = chain_buffer()
    out = b.lookup_transform("ghost", "ghost", at(3.0))
    assert out.header.stamp == stamp(3.0)
    assert (out.transform.rotation.w, out.transform.translation.x) == (1.0, 0.0)
    assert b.lookup_transform("a", "a", Time()).header.stamp == stamp(3.0)  # the frame's newest sample
    assert b.can_transform("ghost", "ghost", Time())


# ---------------------------------------------------------------------------------- inputs


def test_inputs_tf2_ignores_and_what_it_normalises():
    b = Buffer()
    b.set_transform(transform("/world", "/a", 1.0, (1.0, 0.0, 0.0)), "test")  # leading slashes stripped
    assert b.lookup_transform("world", "a", Time()).transform.translation.x == 1.0
    b.set_transform(transform("world", "world", 1.0), "test")  # TF_SELF_TRANSFORM
    b.set_transform(transform("world", "", 1.0), "test")  # TF_NO_CHILD_FRAME_ID
    b.set_transform(transform("world", "n", 1.0, (math.nan, 0.0, 0.0)), "test")  # TF_NAN_INPUT
    b.set_transform(transform("world", "z", 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)), "test")  # zero quaternion
    assert b._getFrameStrings() == ["a", "world"]
    # tf2 keeps the rotation of a quaternion's matrix: a scaled quaternion is accepted and normalised,
    # and the sign is the matrix's (w >= 0 when the trace is positive)
    b.set_transform(transform("world", "s", 1.0, (0, 0, 0), (0.0, 0.0, 0.0, 2.0)), "test")
    b.set_transform(transform("world", "m", 1.0, (0, 0, 0), (0.0, 0.0, -0.6, -0.8)), "test")
    r = b.lookup_transform("world", "s", Time()).transform.rotation
    assert (r.x, r.y, r.z, r.w) == (0.0, 0.0, 0.0, 1.0)
    r = b.lookup_transform("world", "m", Time()).transform.rotation
    assert (r.x, r.y, r.z, r.w) == pytest.approx((0.0, 0.0, 0.6, 0.8), abs=1e-15)


def test_times_as_messages_or_rclpy_times_and_nothing_else():
    b = chain_buffer()
    assert b.lookup_transform("world", "a", stamp(1.5)) == b.lookup_transform("world", "a", at(1.5))
    with pytest.raises(TypeError, match="time must have sec and nanosec, or nanoseconds."):
        b.lookup_transform("world", "a", 1.5)
    with pytest.raises(TypeError):
        b.lookup_transform("world", 3, Time())


def test_an_exact_duplicate_is_stored_once():
    b = Buffer()
    for _ in range(3):
        b.set_transform(transform("world", "a", 1.0, (1.0, 0.0, 0.0)), "test")
    b.set_transform(transform("world", "a", 2.0, (1.0, 0.0, 0.0)), "test")
    assert "rate: 2.000" in b.all_frames_as_yaml()


# ---------------------------------------------------------------------------------- introspection


def test_all_frames_as_yaml_and_as_string_in_tf2s_format():
    b = Buffer()
    assert b.all_frames_as_yaml() == "[]"
    b.set_transform(transform("world", "a", 1.0), "alice")
    b.set_transform(transform("world", "a", 3.0), "alice")
    b.set_transform_static(transform("a", "b", 0.0), "bob")
    assert b.all_frames_as_yaml() == (
        "a: \n  parent: 'world'\n  broadcaster: 'alice'\n  rate: 1.000\n  most_recent_transform: 3.000000\n"
        "  oldest_transform: 1.000000\n  buffer_length: 2.000\n"
        "b: \n  parent: 'a'\n  broadcaster: 'bob'\n  rate: 10000.000\n  most_recent_transform: 0.000000\n"
        "  oldest_transform: 0.000000\n  buffer_length: 0.000\n")
    assert b.all_frames_as_string() == "Frame a exists with parent world.\nFrame b exists with parent a.\n"
    assert b._frameExists("world") and not b._frameExists("c")
    assert b._getFrameStrings() == ["a", "world", "b"]


# ---------------------------------------------------------------------------------- velocity


def test_lookup_velocity_by_differencing_over_the_averaging_interval():
    moving, turning = Buffer(), Buffer()
    for i in range(5):
        moving.set_transform(transform("world", "ee", float(i), (3.0 * i, 0.0, 0.0)), "test")
        turning.set_transform(transform("world", "ee", float(i), (0, 0, 0), rotvec_quat([0, 0, 0.5 * i])), "test")
    (vx, vy, vz), (wx, wy, wz) = moving.lookupVelocityCore("ee", "world", at(2.0), Duration(seconds=1))
    assert (vx, vy, vz, wx, wy, wz) == pytest.approx((3.0, 0, 0, 0, 0, 0), abs=1e-9)
    (vx, vy, vz), (wx, wy, wz) = turning.lookupVelocityCore("ee", "world", at(2.0), Duration(seconds=1))
    assert (vx, vy, vz, wx, wy, wz) == pytest.approx((0, 0, 0, 0, 0, 0.5), abs=1e-9)
    full = turning.lookupVelocityFullCore("ee", "world", "world", (0, 0, 0), "ee", at(2.0), Duration(seconds=1))
    assert full == turning.lookupVelocityCore("ee", "world", at(2.0), Duration(seconds=1))
