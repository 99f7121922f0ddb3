"""TF graph filled by hand: look-ups, chains, interpolation, typed errors and chain events."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from xsarm_twist.core.tf_graph import (
    MAX_STAMP_NS,
    MAX_TRANSLATION_M,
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


# ------------------------------------------------------------------ hostile input (issue 9)


def arm_like_graph(**kw):
    """world -static-> base -moving-> l1 -moving-> ee -static-> tip, moving samples every 50 ms."""
    g = TfGraph(**kw)
    g.set_transforms([item("world", "base", 0, (0, 0, 0.1)), item("ee", "tip", 0, (0.05, 0, 0))], static=True,
                     now_ns=0)
    return g


T_ARM = 200 * SEC


def moving(g, k, now_ns=None):
    t = T_ARM + k * SEC // 20
    return g.set_transforms([item("base", "l1", t, (0.1 * k, 0, 0)), item("l1", "ee", t, (0, 0.2, 0))],
                            now_ns=t if now_ns is None else now_ns)


def test_implausible_values_and_stamps_are_refused_by_name():
    g = arm_like_graph()
    moving(g, 0)
    bad = [
        TransformItem("base", "l1", 2 * SEC, (1.7e308, 0, 0), (0, 0, 0, 1)),  # finite, absurd
        TransformItem("base", "l1", 2 * SEC, (1.7e308, 1.7e308, 0), (0, 0, 0, 1)),  # |p| overflows
        TransformItem("base", "l1", 2 * SEC, (MAX_TRANSLATION_M, 1, 0), (0, 0, 0, 1)),
        TransformItem("base", "l1", -1, (0, 0, 0), (0, 0, 0, 1)),
        TransformItem("base", "l1", MAX_STAMP_NS + 1, (0, 0, 0), (0, 0, 0, 1)),
        TransformItem("base", "x" * 300, 2 * SEC, (0, 0, 0), (0, 0, 0, 1)),
        TransformItem("base", "l1", 2 * SEC, (0, 0), (0, 0, 0, 1)),
    ]
    assert g.set_transforms(bad, now_ns=T_ARM) == 0
    assert sum("max_translation_m" in r for r in g.rejected) == 3
    assert sum("MAX_STAMP_NS" in r for r in g.rejected) == 2
    assert any("MAX_FRAME_ID_CHARS" in r for r in g.rejected)
    assert any("3 values" in r for r in g.rejected)
    # a static edge is held to the same bounds
    assert not g.set_transform(item("world", "far", 0, (2e3, 0, 0)), static=True, now_ns=T_ARM)
    assert g.counts["value"] == 5
    np.testing.assert_allclose(g.lookup("base", "l1", T_ARM), pose((0, 0, 0), (0, 0, 0)), atol=0)


def test_a_frame_keeps_its_parent_and_static_and_moving_edges_never_replace_each_other():
    g = arm_like_graph()
    seen = []
    g.watch("world", "tip", lambda t, T: seen.append(t))
    for k in range(3):
        moving(g, k)
    # a /tf_static world -> ee would cut the moving joints out of the chain
    assert not g.set_transform(item("world", "ee", 0, (0.2, 0, 0.2)), static=True, now_ns=T_ARM)
    assert "already has parent 'l1'" in g.rejected[-1]
    assert not g.set_transform(item("base", "l1", 0, (0, 0, 0)), static=True, now_ns=T_ARM)
    assert "is moving" in g.rejected[-1]
    assert not g.set_transform(item("world", "base", 3 * SEC, (0, 0, 0)), now_ns=T_ARM)
    assert "is static" in g.rejected[-1]
    for k in range(3, 6):
        moving(g, k)
    assert len(seen) == 6
    assert g.chain("world", "tip") == ([], ["tip", "ee", "l1", "base"])


def test_fixed_parents_hold_whatever_arrives_first():
    """The arm's own chain, named up front: a shortcut that is first on the wire is still refused."""
    g = TfGraph(fixed_parents={"ee": "l1", "l1": "base"})
    assert not g.set_transform(item("world", "ee", 0, (0.2, 0, 0.2)), static=True, now_ns=0)
    assert "belongs to the arm's tree under 'l1'" in g.rejected[-1]
    g.set_transform(item("world", "base", 0, (0, 0, 0)), static=True, now_ns=0)
    moving(g, 0)
    assert g.chain("world", "ee") == ([], ["ee", "l1", "base"])
    # a moving source of the same frame (motion capture) is refused too, first or not
    h = TfGraph(fixed_parents={"ee": "l1"})
    assert not h.set_transform(item("world", "ee", SEC, (0.2, 0, 0.2)), now_ns=0)
    assert h.counts == {"foreign": 1} and h.parent("ee") is None


ARM_TREE = {"base": "world", "l1": "base", "ee": "l1", "fingers": "ee", "tip": "fingers"}


def arm_graph():
    return TfGraph(fixed_parents=ARM_TREE, cache_time_s=10.0)


def arm_static(g, now_ns):
    """The latched /tf_static of the arm: its fixed edges, sent once."""
    return g.set_transforms([item("world", "base", 0, (0, 0, 0.1)), item("ee", "fingers", 0, (0.02, 0, 0)),
                             item("fingers", "tip", 0, (0.03, 0, 0))], static=True, now_ns=now_ns)


def arm_moving(g, k):
    """The state publisher at 20 Hz: the arm's moving edges at stamp k / 20 s, received at once."""
    t = k * SEC // 20
    return g.set_transforms([item("base", "l1", t, (0, 0, 0.05), (0, 0, 0.01 * k)),
                             item("l1", "ee", t, (0.1, 0, 0), (0, 0.01 * k, 0))], now_ns=t)


#: The three foreign publishers of issue 19, at 100 Hz: what they send, and whether they start
#: before the arm's /tf_static.
FOREIGN = {
    "mocap_world_to_ee": (("world", "ee"), False),
    "evil_to_fingers_first": (("evil", "fingers"), True),
    "evil_to_base_first": (("evil", "base"), True),
}


@pytest.mark.parametrize("case", list(FOREIGN))
def test_a_foreign_publisher_never_displaces_the_arm_tree_and_it_recovers_within_a_second(case):
    """Whatever the order, a foreign moving edge into the arm's tree is refused: the chain events
    keep coming while it publishes, and still come when it stops (no 'already has parent')."""
    (parent, child), first = FOREIGN[case]
    g = arm_graph()
    seen = []
    g.watch("world", "tip", lambda t, T: seen.append(t))

    def foreign(j):  # 100 Hz, at current stamps
        return g.set_transform(item(parent, child, j * SEC // 100, (0.2, 0, 0.2)), now_ns=j * SEC // 100)

    if first:
        assert not foreign(0)
    assert arm_static(g, 0) == 3
    for k in range(1, 41):  # 2 s of the arm with the foreign publisher, five of its samples per arm sample
        for j in range(5 * k - 4, 5 * k + 1):
            assert not foreign(j)
        arm_moving(g, k)
    assert seen == [k * SEC // 20 for k in range(1, 41)]  # every arm sample
    stopped = len(seen)
    for k in range(41, 61):  # the foreign publisher stopped
        arm_moving(g, k)
    assert seen[stopped] == 41 * SEC // 20  # the first sample after it stopped
    assert g.chain("world", "tip") == ([], ["tip", "fingers", "ee", "l1", "base"])
    assert g.counts == {"foreign": 201 if first else 200}
    assert all("belongs to the arm's tree" in r for r in g.rejected)


def test_an_arm_edge_displaces_a_foreign_edge_that_would_make_it_a_loop():
    """A publisher that makes world a child of the arm's base, before the arm's /tf_static: the
    URDF's world -> base wins when it arrives (the foreign edge goes), then the arm runs."""
    g = arm_graph()
    seen = []
    g.watch("world", "tip", lambda t, T: seen.append(t))
    assert g.set_transform(item("base", "world", 0, (0, 0, -0.1)), now_ns=0)
    assert g.set_transform(item("base", "l1", 0, (0, 0, 0.05)), now_ns=0)
    assert arm_static(g, 0) == 3
    assert g.parent("world") is None and g.parent("base") == "world"
    assert g.counts == {"displaced": 1} and "closed a loop" in g.rejected[-1]
    for k in range(1, 5):
        arm_moving(g, k)
    assert len(seen) == 4
    # the other way around: the arm's edge is there first, the foreign one is the loop
    assert not g.set_transform(item("tip", "world", 5 * SEC, (0, 0, 0)), now_ns=5 * SEC)
    assert g.counts["loop"] == 1


def test_one_sample_stamped_far_ahead_poisons_nothing_and_a_real_jump_restarts_the_edge():
    g = arm_like_graph()
    seen = []
    g.watch("world", "ee", lambda t, T: seen.append(t))
    for k in range(5):
        moving(g, k)
    # one sample of one edge stamped at the largest ROS time
    assert not g.set_transform(item("base", "l1", MAX_STAMP_NS, (9, 9, 9)), now_ns=T_ARM)
    assert "held back" in g.rejected[-1] and g.counts["jump"] == 1
    for k in range(5, 25):
        moving(g, k)
    assert len(seen) == 25  # every good sample after it
    # a source whose clock jumped back by 199 s (a restarted simulator): both edges restart
    for k in range(3):
        t = SEC + k * SEC // 20
        g.set_transforms([item("base", "l1", t, (0, 0, 0)), item("l1", "ee", t, (0, 0.2, 0))], now_ns=T_ARM)
    assert g.counts["restart"] == 2
    assert seen[-2:] == [SEC + SEC // 20, SEC + 2 * SEC // 20]  # the watch followed at the second sample
    assert g.latest_common_time("world", "ee") == seen[-1]


def test_moving_edges_not_updated_expire_and_the_graph_is_bounded_under_a_flood():
    g = arm_like_graph(max_frames=200, expire_s=1.0)
    seen = []
    g.watch("world", "tip", lambda t, T: seen.append(t))
    n_arm = len(g)
    for k in range(40):  # 2 s of the arm at 20 Hz, each message followed by 50 never-repeated names
        moving(g, k)
        g.set_transforms([item("flood", f"f{k}_{i}", T_ARM + k, (0, 0, 0)) for i in range(50)],
                         now_ns=T_ARM + k * SEC // 20)
        assert len(g) <= 200
    assert len(seen) == 40  # the arm's chain was never disturbed
    assert g.counts["full"] > 0 and g.counts["expired"] > 0
    assert any("max_frames" in r for r in g.rejected)
    # once the flood stops, its frames expire and the graph is back to the arm
    moving(g, 40, now_ns=T_ARM + 10 * SEC)
    assert n_arm == 4 and len(g) == 5  # only the arm is left: world, base, l1, ee, tip
    assert g.frames() == {"world", "base", "l1", "ee", "tip"}


def test_static_chains_are_bounded_in_depth_and_cost_linear_work():
    def chain_cost(n, max_depth):
        g = TfGraph(max_depth=max_depth, max_frames=10 * n)
        items = [item(f"c{i}", f"c{i + 1}", 0, (0, 0, 0)) for i in range(n)]
        g.visits = 0
        g.set_transforms(items, static=True, now_ns=0)
        return g, g.visits

    g, _ = chain_cost(1000, max_depth=256)
    assert g.counts["depth"] > 0 and "max_depth 256" in next(r for r in g.rejected if "deep" in r)
    depth_256 = g.chain("c0", "c256")
    assert len(depth_256[1]) == 256
    with pytest.raises(ConnectivityError):
        g.chain("c0", "c258")  # c256 -> c257 refused: c257 -> c258 starts a new tree ...
    # ... so does a chain too deep cost O(n) in all, not O(n^2)
    _, v1 = chain_cost(2000, max_depth=100_000)
    _, v2 = chain_cost(8000, max_depth=100_000)
    assert v2 <= 4 * v1 + 100  # 4× the frames: at most 4× the edge visits
    g, _ = chain_cost(8000, max_depth=100_000)
    g.visits = 0
    g.lookup("c0", "c8000")
    assert g.visits <= 2 * 8001 + 10  # a look-up walks the chain, not the frame set


def test_lookups_cost_the_chain_length_whatever_the_number_of_frames():
    g = arm_like_graph(max_frames=100_000)
    moving(g, 0)
    g.set_transforms([item("junk", f"j{i}", T_ARM, (0, 0, 0)) for i in range(50_000)], now_ns=T_ARM)
    g.visits = 0
    g.lookup("world", "tip", T_ARM)
    assert g.visits <= 20
    with pytest.raises(UnknownFrameError, match="known frames: .* and 49986 more") as err:
        g.lookup("world", "nowhere", T_ARM)
    assert len(str(err.value)) < 1000  # names a few frames, never the whole set
