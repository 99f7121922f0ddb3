"""TF graph filled by hand: look-ups, chains, interpolation, typed errors and chain events."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from xsarm_twist.ros.tf_graph import (
    ConnectivityError,
    ExtrapolationError,
    TfGraph,
    TransformItem,
    UnknownFrameError,
)

SEC = 1_000_000_000


def item(parent, child, t_ns, p, rotvec=(0, 0, 0)):
    q = Rotation.from_rotvec(rotvec).as_quat()  # scipy is (x, y, z, w), like ROS
    return TransformItem(parent, child, int(t_ns), tuple(map(float, p)), tuple(map(float, q)))


def pose(p, rotvec):
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    T[:3, 3] = p
    return T


def test_lookup_returns_T_target_source_through_a_chain():
    g = TfGraph()
    g.set_transform(item("world", "base", 0, (1, 0, 0)), static=True)
    g.set_transform(item("base", "link", SEC, (0, 2, 0), (0, 0, np.pi / 2)))
    T = g.lookup("world", "link", SEC)
    expected = pose((1, 0, 0), (0, 0, 0)) @ pose((0, 2, 0), (0, 0, np.pi / 2))
    np.testing.assert_allclose(T, expected, atol=1e-12)
    # the inverse direction is the rigid inverse, and p_target = T_target_source @ p_source
    np.testing.assert_allclose(g.lookup("link", "world", SEC) @ T, np.eye(4), atol=1e-12)
    p_link = np.array([1.0, 0, 0, 1])
    np.testing.assert_allclose(T @ p_link, [1, 3, 0, 1], atol=1e-12)


def test_sibling_chain_goes_through_the_common_ancestor():
    g = TfGraph()
    g.set_transforms([item("base", "a", 0, (1, 0, 0)), item("base", "b", 0, (0, 1, 0), (0.3, 0, 0))], static=True)
    T_a_b = g.lookup("a", "b")
    np.testing.assert_allclose(T_a_b, np.linalg.inv(pose((1, 0, 0), (0, 0, 0))) @ pose((0, 1, 0), (0.3, 0, 0)),
                               atol=1e-12)


def test_interpolation_is_linear_in_translation_and_slerp_in_rotation():
    g = TfGraph()
    r0, r1 = np.array([0.1, -0.2, 0.3]), np.array([0.5, 0.4, -0.1])
    g.set_transforms([item("base", "ee", 0, (0, 0, 0), r0)])
    g.set_transforms([item("base", "ee", SEC, (1, 2, 3), r1)])
    T = g.lookup("base", "ee", SEC // 4)
    np.testing.assert_allclose(T[:3, 3], [0.25, 0.5, 0.75], atol=1e-12)
    oracle = Slerp([0, 1], Rotation.from_rotvec([r0, r1]))([0.25]).as_matrix()[0]
    np.testing.assert_allclose(T[:3, :3], oracle, atol=1e-12)


def test_typed_errors():
    g = TfGraph()
    g.set_transforms([item("base", "ee", SEC, (0, 0, 0)), item("other_root", "x", SEC, (0, 0, 0))])
    with pytest.raises(UnknownFrameError, match="'nowhere' does not exist"):
        g.lookup("base", "nowhere", SEC)
    with pytest.raises(ConnectivityError, match="not connected"):
        g.lookup("base", "x", SEC)
    with pytest.raises(ExtrapolationError, match="outside the data"):
        g.lookup("base", "ee", 2 * SEC)
    assert isinstance(ExtrapolationError("x"), LookupError)


def test_bad_transforms_are_rejected_with_reasons_and_lose_nothing():
    g = TfGraph()
    assert g.set_transform(item("base", "ee", SEC, (0, 0, 0)))
    bad = [
        TransformItem("base", "ee", 2 * SEC, (np.nan, 0, 0), (0, 0, 0, 1)),
        TransformItem("base", "ee", 3 * SEC, (0, 0, 0), (0, 0, 0, 2)),
        TransformItem("base", "base", 3 * SEC, (0, 0, 0), (0, 0, 0, 1)),
        TransformItem("", "ee", 3 * SEC, (0, 0, 0), (0, 0, 0, 1)),
        TransformItem("base", "ee", SEC, (5, 0, 0), (0, 0, 0, 1)),  # duplicate stamp
        TransformItem("ee", "base", 4 * SEC, (0, 0, 0), (0, 0, 0, 1)),  # a loop
    ]
    assert g.set_transforms(bad) == 0
    assert len(g.rejected) == len(bad)
    assert any("non-finite" in r for r in g.rejected)
    assert any("norm" in r for r in g.rejected)
    assert any("duplicate" in r for r in g.rejected)
    assert any("loop" in r for r in g.rejected)
    np.testing.assert_allclose(g.lookup("base", "ee", SEC), np.eye(4), atol=0)


def test_late_samples_are_inserted_in_order_and_history_is_bounded():
    g = TfGraph(cache_time_s=1.0)
    for k in (0, 2, 1):  # one out of order
        g.set_transform(item("base", "ee", k * SEC // 10, (k, 0, 0)))
    np.testing.assert_allclose(g.lookup("base", "ee", SEC // 20)[0, 3], 0.5, atol=1e-12)
    for k in range(3, 40):
        g.set_transform(item("base", "ee", k * SEC // 10, (k, 0, 0)))
    with pytest.raises(ExtrapolationError):
        g.lookup("base", "ee", 0)  # dropped: older than the cache
    assert g.latest_common_time("base", "ee") == 39 * SEC // 10


def test_watch_emits_once_per_complete_sample_in_stamp_order():
    g = TfGraph()
    seen = []
    g.watch("world", "ee", lambda t, T: seen.append((t, T[0, 3])))
    g.set_transform(item("world", "base", 0, (1, 0, 0)), static=True)
    # a two-edge moving chain; each message carries both edges with one stamp
    for k in range(1, 4):
        g.set_transforms([item("base", "l1", k * SEC, (k, 0, 0)), item("l1", "ee", k * SEC, (0.5, 0, 0))])
    assert [t for t, _ in seen] == [SEC, 2 * SEC, 3 * SEC]
    np.testing.assert_allclose([x for _, x in seen], [2.5, 3.5, 4.5], atol=1e-12)
    # an edge that lags: the sample waits until the chain covers it
    g.set_transforms([item("base", "l1", 4 * SEC, (4, 0, 0))])
    assert len(seen) == 3
    g.set_transforms([item("l1", "ee", 4 * SEC, (0.5, 0, 0))])
    assert [t for t, _ in seen][-1] == 4 * SEC
    # a late (older) sample never re-emits
    g.set_transforms([item("base", "l1", 3 * SEC + 1, (3, 0, 0)), item("l1", "ee", 3 * SEC + 1, (0.5, 0, 0))])
    assert len(seen) == 4


def test_static_only_chain_emits_nothing_and_identity_lookup():
    g = TfGraph()
    seen = []
    g.watch("world", "base", lambda t, T: seen.append(t))
    g.set_transform(item("world", "base", 0, (0, 0, 1)), static=True)
    assert seen == []
    np.testing.assert_allclose(g.lookup("base", "base"), np.eye(4))


def test_samples_before_a_late_static_edge_are_emitted_once_it_arrives():
    """/tf_static can reach a late reader after the first /tf: no sample may be lost to that."""
    g = TfGraph()
    seen = []
    g.watch("world", "ee", lambda t, T: seen.append((t, T[0, 3])))
    for k in range(1, 3):
        g.set_transform(item("base", "ee", k * SEC, (k, 0, 0)))
    assert seen == []  # world is unknown: nothing to emit yet
    g.set_transform(item("world", "base", 0, (10, 0, 0)), static=True)
    assert [t for t, _ in seen] == [SEC, 2 * SEC]
    np.testing.assert_allclose([x for _, x in seen], [11, 12], atol=1e-12)
    g.set_transform(item("base", "ee", 3 * SEC, (3, 0, 0)))
    assert [t for t, _ in seen] == [SEC, 2 * SEC, 3 * SEC]
