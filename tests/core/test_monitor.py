"""TwistMonitor: TF items, joint states and ticks in; comparisons and typed reasons out."""

from __future__ import annotations

import numpy as np
import pytest

from xsarm_twist.core.comparison import ClassroomComparator, Skip, TwistComparator
from xsarm_twist.core.kinematics import fk_space, twist_space
from xsarm_twist.core.lie import adjoint, quaternion_xyzw_from_rotation
from xsarm_twist.core.monitor import JointSample, TwistMonitor
from xsarm_twist.core.tf_graph import TransformItem
from xsarm_twist.core.urdf import Urdf
from xsarm_twist.resources import data_path

SEC = 1_000_000_000
DT = 10_000_000  # 100 Hz, as in test_comparison, whose 2e-3 bound for this motion holds here
T0 = 100 * SEC
BASE, EE = "px100/base_link", "px100/ee_gripper_link"
P_WORLD_BASE = (0.1, -0.2, 0.05)


def q_of(t):
    q0 = np.array([0.2, -0.4, 0.5, 0.3])
    a = np.array([0.5, 0.3, 0.4, 0.6])
    w = 2 * np.pi * np.array([0.5, 0.7, 0.9, 0.6])
    return q0 + a * np.sin(w * t), a * w * np.cos(w * t)


def item(parent, child, stamp_ns, T):
    return TransformItem(parent, child, int(stamp_ns), tuple(T[:3, 3]), tuple(quaternion_xyzw_from_rotation(T[:3, :3])))


def T_world_base():
    T = np.eye(4)
    T[:3, 3] = P_WORLD_BASE
    return T


URDF = Urdf.from_file(data_path("urdf", "px100.urdf"))
ARM_JOINTS = ("waist", "shoulder", "elbow", "wrist_angle")


def static_items():
    """/tf_static as a state publisher sends it: world -> base and the URDF's fixed joints."""
    fixed = [item(j.parent, j.child, 0, j.transform()) for j in URDF.fixed_joints() if j.child != BASE]
    return [item("world", BASE, 0, T_world_base()), *fixed]


def arm_items(q, stamp_ns):
    """/tf for joint positions q (the arm's four; the gripper's joints at their lower limits)."""
    positions = dict(zip(ARM_JOINTS, q))
    out = []
    for j in URDF.moving_joints():
        value = positions.get(j.name, j.lower if np.isfinite(j.lower) else 0.0)
        out.append(item(j.parent, j.child, stamp_ns, j.transform(value)))
    return out


def test_event_driven_equals_the_comparator_and_the_analytic_twist(model):
    mon = TwistMonitor(model)
    step = mon.add_tf(static_items(), T0, static=True)
    assert step.world_base_found and np.allclose(mon.T_world_base, T_world_base())
    oracle = TwistComparator(model, T_world_base=T_world_base())
    got, want, skips = [], [], []
    for k in range(60):
        t_ns = T0 + k * DT
        q, qd = q_of(k * DT * 1e-9)
        s = mon.add_joint_state(JointSample(t_ns, q, None), t_ns)
        got += s.comparisons
        want += oracle.add_joint_state(t_ns, q, None)
        s = mon.add_tf(arm_items(q, t_ns), t_ns)
        got += s.comparisons
        skips += s.skips
        c = oracle.add_pose(t_ns, T_world_base() @ fk_space(model, q))
        want += [c] if c is not None else []
    assert [s.kind for s in skips] == [Skip.FIRST_POSE]
    assert len(got) == len(want) == 59
    Ad = adjoint(T_world_base())
    for a, b in zip(got, want):
        assert a.stamp_ns == b.stamp_ns
        np.testing.assert_allclose(a.V_measured_world, b.V_measured_world, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.V_jacobian_world, b.V_jacobian_world, rtol=0, atol=1e-12)
        # independent oracle: the analytic twist at the midpoint, within the estimator's dt² error
        q, qd = q_of((a.stamp_ns - T0) * 1e-9)
        np.testing.assert_allclose(a.V_measured_world, Ad @ twist_space(model, q, qd), atol=2e-3)


def test_typed_reasons_for_joint_states_and_stale_data(model):
    mon = TwistMonitor(model)
    mon.add_tf(static_items(), T0, static=True)
    q, _ = q_of(0.0)
    assert mon.add_joint_state(JointSample(T0, q, None), T0).skips == []
    assert [s.kind for s in mon.add_joint_state(JointSample(T0, q, None), T0).skips] == [Skip.JOINT_LATE]
    bad = mon.add_joint_state(JointSample(T0 + DT, q * np.nan, None), T0 + DT).skips
    assert [s.kind for s in bad] == [Skip.JOINT_REFUSED] and bad[0].stamp_ns == T0 + DT
    # poses continue for a second after the last joint state
    kinds = []
    for k in range(80):
        t_ns = T0 + k * DT
        kinds += [s.kind for s in mon.add_tf(arm_items(q, t_ns), t_ns).skips]
    assert kinds[0] is Skip.FIRST_POSE and kinds[-1] is Skip.STALE_JOINTS
    assert "stale" in str(mon.add_tf(arm_items(q, T0 + 80 * DT), T0 + 80 * DT).skips[0])


def test_a_static_shortcut_of_the_arm_chain_is_reported(model):
    mon = TwistMonitor(model)
    step = mon.add_tf([item("world", EE, 0, np.eye(4))], T0, static=True)
    assert len(step.tf_rejected) == 1 and "belongs to the arm's tree" in step.tf_rejected[0]
    assert mon.tf.rejected == []  # handed over, not kept twice
    assert not step.world_base_found and mon.T_world_base is None


def test_classroom_ticks(model):
    period = 0.1
    mon = TwistMonitor(model, "classroom_timer", classroom_period_s=period)
    assert [s.kind for s in mon.tick(T0).skips] == [Skip.NO_JOINT_STATE]
    q1, _ = q_of(0.0)
    q2, _ = q_of(0.05)
    mon.add_joint_state(JointSample(T0, q1, None), T0)
    mon.add_joint_state(JointSample(T0 + 50_000_000, q2, None), T0 + 50_000_000)
    assert [s.kind for s in mon.tick(T0 + 60_000_000).skips] == [Skip.NO_TRANSFORM]
    mon.add_tf(static_items(), T0, static=True)
    mon.add_tf(arm_items(q1, T0), T0)
    assert [s.kind for s in mon.tick(T0 + 100_000_000).skips] == [Skip.FIRST_TICK]
    mon.add_tf(arm_items(q2, T0 + 50_000_000), T0 + 50_000_000)
    step = mon.tick(T0 + 200_000_000)
    assert step.skips == [] and len(step.comparisons) == 1
    c = step.comparisons[0]
    # the handout's numbers, by another route: fixed dt, the secant of the last two joint states
    oracle = ClassroomComparator(model, period, T_world_base())
    oracle.tick(T_world_base() @ fk_space(model, q1), q2, None, 0)
    want = oracle.tick(T_world_base() @ fk_space(model, q2), q2, (q2 - q1) / 0.05, T0 + 200_000_000)
    assert c.stamp_ns == T0 + 200_000_000 and c.dt == period
    np.testing.assert_allclose(c.qdot, (q2 - q1) / 0.05, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.V_measured_world, want.V_measured_world, rtol=0, atol=1e-12)
    np.testing.assert_allclose(c.V_jacobian_world, want.V_jacobian_world, rtol=0, atol=1e-12)


def test_bad_configuration_and_misuse(model):
    with pytest.raises(ValueError, match="estimator must be one of"):
        TwistMonitor(model, "nonsense")
    with pytest.raises(RuntimeError, match="classroom"):
        TwistMonitor(model).tick(T0)
    with pytest.raises(TypeError):
        TwistMonitor(model, "central", classroom_timer=True)  # the method is named by the estimator alone
    event_driven = TwistMonitor(model, "classroom")  # the handout's formula on every TF sample
    assert not event_driven.classroom and isinstance(event_driven.comparator, TwistComparator)
    with pytest.raises(RuntimeError, match="classroom_timer"):
        event_driven.tick(T0)
    timer = TwistMonitor(model, "classroom_timer")
    assert timer.classroom and isinstance(timer.comparator, ClassroomComparator)


def test_joint_state_silence_counts_on_the_receivers_clock():
    from xsarm_twist.core.monitor import JointStateSilence

    s = 1_000_000_000
    w = JointStateSilence(None, 2.0)
    assert w.due(0) is None  # a clock not running yet (sim time before /clock) counts nothing
    assert w.due(10 * s) is None  # the first check with a running clock starts the count
    assert w.due(11 * s) is None and w.due(12 * s) == 2.0
    assert w.due(13 * s) is None and w.due(14 * s) == 4.0  # once per period while it lasts
    assert w.due(5 * s) is None  # the clock jumped back (a sim clock took over): count again
    assert w.due(6 * s) is None and w.due(7 * s) == 2.0
    w.joint_state(7 * s)
    assert w.seen and w.due(8 * s) is None and w.due(9 * s) == 2.0
    assert JointStateSilence(s, 0.0).due(100 * s) is None  # 0: never
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="warn_after_s"):
            JointStateSilence(s, bad)


def test_the_arm_tree_is_fixed_whatever_arrives_first_and_another_world_frees_the_base(model):
    """Issue 19: a foreign edge into any frame of the arm's URDF tree is refused, static or moving."""
    mon = TwistMonitor(model)
    assert mon.tf.set_transform(item("evil", "px100/fingers_link", T0, np.eye(4)), now_ns=T0) is False
    assert mon.tf.set_transform(item("evil", BASE, T0, np.eye(4)), now_ns=T0) is False
    mon.add_tf(static_items(), T0, static=True)
    assert mon.tf.parent(BASE) == "world" and mon.tf.parent("px100/fingers_link") == "px100/gripper_bar_link"
    assert mon.tf.counts == {"foreign": 2}
    # with world_frame 'map' the URDF's world -> base is not imposed: map -> base carries the arm
    other = TwistMonitor(model, world_frame="map")
    assert other.tf.set_transform(item("map", BASE, 0, T_world_base()), static=True, now_ns=T0)
    assert not other.tf.set_transform(item("evil", "px100/fingers_link", T0, np.eye(4)), now_ns=T0)
