"""Tests of the twist estimators on an analytic PX100 trajectory, with tolerances derived from the
trajectory's own derivatives (their Taylor expansions), plus stream rules and validation.

Truth: V(t) = J_s(q(t)) q̇(t) at the estimate's stamp. Leading error terms (derived by Taylor and
Magnus expansion about the stamp, h = dt; [·] is the 4×4 matrix form, ad_V = [[ [ω], 0 ], [ [v], [ω] ]]):

* log_midpoint:      h² (V̈/24 − ad_V V̇/12)
* midpoint_inverse:  h² (V̈/24 − ad_V V̇/12 − vee([V]³)/12)
* central:           vee_skew(h²/6 ([V̈] + 2[V̇][V] + [V][V̇] + [V]³))
* classroom:         vee_raw(−h/2 ([V̇] + [V]²))          (first order)

The next terms are smaller by a factor ~(2π f h)² (second-order methods) or ~2π f h (classroom).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import logm

from xsarm_twist.core.estimators import (
    ESTIMATORS,
    Estimate,
    TwistEstimator,
    estimate_twists,
    log_pairs,
    validate_pose,
)
from xsarm_twist.core.lie import ANG, LIN, exp_se3, hat3, hat6, inverse_se3, log_se3, vee6

F_MAX = 1.0  # [Hz] fastest joint frequency of the nominal motion


def ad(V):
    A = np.zeros(V.shape[:-1] + (6, 6))
    A[..., :3, :3] = hat3(V[..., ANG])
    A[..., 3:, :3] = hat3(V[..., LIN])
    A[..., 3:, 3:] = hat3(V[..., ANG])
    return A


def vee_skew(X):
    W = X[..., :3, :3]
    w = 0.5 * np.stack([W[..., 2, 1] - W[..., 1, 2], W[..., 0, 2] - W[..., 2, 0], W[..., 1, 0] - W[..., 0, 1]], -1)
    return np.concatenate([w, X[..., :3, 3]], -1)


def vee_raw(X):
    W = X[..., :3, :3]
    return np.concatenate([np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1), X[..., :3, 3]], -1)


def leading_error(traj, method, ts, h):
    V, Vd, Vdd = traj.V(ts), traj.V_dot(ts), traj.V_ddot(ts)
    X, Xd, Xdd = hat6(V), hat6(Vd), hat6(Vdd)
    h = np.asarray(h)[..., None]
    adVVd = np.einsum("nij,nj->ni", ad(V), Vd)
    if method == "log_midpoint":
        return h**2 * (Vdd / 24 - adVVd / 12)
    if method == "midpoint_inverse":
        return h**2 * (Vdd / 24 - adVVd / 12 - vee_skew(X @ X @ X) / 12)
    if method == "central":
        return h**2 / 6 * vee_skew(Xdd + 2 * Xd @ X + X @ Xd + X @ X @ X)
    return -h / 2 * vee_raw(Xd + X @ X)


def sampled(traj, rate_hz, duration=10.0):
    t = np.arange(0.0, duration, 1.0 / rate_hz)
    return t, traj.poses(t)


def errors(traj, method, rate_hz, duration=10.0):
    t, T = sampled(traj, rate_hz, duration)
    res = estimate_twists(t, T, method)
    return res, res.V_world - traj.V(res.stamps)


def rms(x):
    return float(np.sqrt(np.mean(np.sum(x * x, axis=-1))))


def norms(x):
    return np.linalg.norm(x[:, ANG], axis=1), np.linalg.norm(x[:, LIN], axis=1)


# ----------------------------------------------------------------------------------- accuracy


def test_nominal_trajectory_is_nominal(nominal_trajectory, model):
    t = np.arange(0.0, 10.0, 0.01)
    V = nominal_trajectory.V(t)
    assert 0.8 < rms(V[:, ANG]) < 1.2 and 0.08 < rms(V[:, LIN]) < 0.15
    q = nominal_trajectory.q(t)
    assert np.all((q > model.lower) & (q < model.upper))


def test_log_midpoint_meets_the_research_accuracy_at_100hz(nominal_trajectory):
    """RMS ≤ 1e-4 rad/s and 2e-5 m/s; per sample within its own dt²·(|V̈|/24 + |ad_V V̇|/12) bound."""
    res, err = errors(nominal_trajectory, "log_midpoint", 100)
    assert rms(err[:, ANG]) <= 1e-4 and rms(err[:, LIN]) <= 2e-5
    ts, h = res.stamps, 0.01
    V, Vd, Vdd = nominal_trajectory.V(ts), nominal_trajectory.V_dot(ts), nominal_trajectory.V_ddot(ts)
    adVVd = np.einsum("nij,nj->ni", ad(V), Vd)
    for part in (ANG, LIN):
        bound = h * h * (np.linalg.norm(Vdd[:, part], axis=1) / 24 + np.linalg.norm(adVVd[:, part], axis=1) / 12)
        # 1 %: room for the O(h⁴) terms, ~(2π f h)² ≈ 4e-3 of the leading one; floor where bound ≈ 0
        assert np.all(np.linalg.norm(err[:, part], axis=1) <= 1.01 * bound + 1e-2 * bound.max())


@pytest.mark.parametrize("method", ["log_midpoint", "midpoint_inverse", "central"])
def test_second_order_estimators_follow_their_leading_error_term(nominal_trajectory, method):
    res, err = errors(nominal_trajectory, method, 100)
    e = leading_error(nominal_trajectory, method, res.stamps, 0.01)
    resid = (2 * math.pi * F_MAX * 0.01) ** 2  # relative size of the next term, ≈ 4e-3
    for part in (ANG, LIN):
        assert np.abs(err[:, part] - e[:, part]).max() <= 2.5 * resid * np.abs(e[:, part]).max()


def test_classroom_is_first_order_and_follows_its_leading_term(nominal_trajectory):
    res, err = errors(nominal_trajectory, "classroom", 1000, duration=2.0)
    e = leading_error(nominal_trajectory, "classroom", res.stamps, 0.001)
    resid = 2 * math.pi * F_MAX * 0.001  # next term relative to the first-order one
    for part in (ANG, LIN):
        assert np.abs(err[:, part] - e[:, part]).max() <= 2.5 * resid * np.abs(e[:, part]).max()


def test_classroom_error_is_far_larger_than_log_midpoint(nominal_trajectory):
    _, err_c = errors(nominal_trajectory, "classroom", 100)
    _, err_l = errors(nominal_trajectory, "log_midpoint", 100)
    assert rms(err_c[:, ANG]) >= 10 * rms(err_l[:, ANG])
    assert rms(err_c[:, LIN]) >= 10 * rms(err_l[:, LIN])


@pytest.mark.parametrize("method", ESTIMATORS)
def test_convergence_order(nominal_trajectory, method):
    """Halving dt divides the error by 2^order: 4 for the midpoint/central forms, 2 for classroom."""
    order = 1 if method == "classroom" else 2
    _, e50 = errors(nominal_trajectory, method, 50)
    _, e100 = errors(nominal_trajectory, method, 100)
    for part in (ANG, LIN):
        ratio = rms(e50[:, part]) / rms(e100[:, part])
        # the next term changes the ratio by ~(2π f dt)^order of the 50 Hz step: 2.5 % / 13 %
        assert 2**order * 0.9 <= ratio <= 2**order * 1.1, (part, ratio)


def test_log_midpoint_is_exact_for_a_constant_twist_even_at_large_steps():
    V = np.array([0.5, -1.2, 2.7, 0.3, 0.1, -0.2])  # |ω| ≈ 3 rad/s: 0.3 rad per 10 Hz step
    T0 = exp_se3([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    t = np.arange(0.0, 2.0, 0.1)
    T = exp_se3(t[:, None] * V) @ T0
    res = estimate_twists(t, T)
    assert np.abs(res.V_world - V).max() <= 1e-13
    classroom = estimate_twists(t, T, "classroom").V_world
    assert np.abs(classroom - V).max() > 0.1


def test_irregular_stamps_use_the_actual_dt(nominal_trajectory):
    """Pitfall 6: dt from the stamps. With 8–12 ms jittered intervals the log estimate keeps its
    second-order accuracy per interval; dividing by a nominal 10 ms instead is far worse."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.008, 0.012, 800))
    T = nominal_trajectory.poses(t)
    res = estimate_twists(t, T)
    dt = np.diff(t)
    e = leading_error(nominal_trajectory, "log_midpoint", res.stamps, dt)
    err = res.V_world - nominal_trajectory.V(res.stamps)
    assert np.abs(err - e).max() <= 2.5 * (2 * math.pi * F_MAX * 0.012) ** 2 * np.abs(e).max()
    nominal = log_pairs(T[:-1], T[1:]) / 0.01
    assert rms((nominal - nominal_trajectory.V(res.stamps))[:, ANG]) > 100 * rms(err[:, ANG])


# ----------------------------------------------------------------------------------- stream rules


def test_pitfall7_first_sample_yields_nothing_and_no_spike(nominal_trajectory):
    t, T = sampled(nominal_trajectory, 100, duration=0.5)
    est = TwistEstimator()
    assert est.push(t[0], T[0]) is None
    first = est.push(t[1], T[1])
    assert isinstance(first, Estimate) and first.stamp == pytest.approx(0.005, abs=1e-15)
    truth = nominal_trajectory.V(np.array([first.stamp]))[0]
    assert np.abs(first.V_world - truth).max() < 1e-3  # an estimate, not a spike from a zero "old" pose
    res = estimate_twists(t, T)
    assert res.stamps.shape == (t.size - 1,) and res.V_world.shape == (t.size - 1, 6)


def test_non_increasing_stamps_are_skipped_and_reported():
    V = np.array([0.0, 0.0, 1.0, 0.1, 0.0, 0.0])
    t = np.array([0.0, 0.01, 0.01, 0.005, 0.02, 0.03])
    T = exp_se3(np.maximum.accumulate(t)[:, None] * V)
    res = estimate_twists(t, T)
    assert res.skipped.tolist() == [2, 3]
    assert np.all(np.isfinite(res.V_world))
    kept = estimate_twists(np.delete(t, [2, 3]), np.delete(T, [2, 3], axis=0))
    assert np.array_equal(res.V_world, kept.V_world) and np.array_equal(res.stamps, kept.stamps)
    assert np.allclose(res.V_world, V, atol=1e-12)
    est = TwistEstimator()
    out = [est.push(ti, Ti) for ti, Ti in zip(t, T)]
    assert [o is None for o in out] == [True, False, True, True, False, False]
    assert est.skipped == [2, 3] and est.n_pushed == 6
    est.reset()
    assert est.skipped == [] and est.push(0.0, T[0]) is None


def streams(nominal_trajectory):
    t, T = sampled(nominal_trajectory, 100, duration=3.0)
    t = np.insert(t, [50, 120, 121], [t[49], t[100], t[119] - 1e-3])  # repeated and backwards stamps
    T = np.insert(T, [50, 120, 121], T[[49, 100, 119]], axis=0)
    rng = np.random.default_rng(5)
    big = exp_se3(np.concatenate([rng.normal(size=(300, 3)) * 1.5, rng.normal(size=(300, 3))], 1))
    return [(t, T), (np.arange(300) * 0.01, big)]  # the second has relative rotations up to ~π


@pytest.mark.parametrize("method", ESTIMATORS)
def test_stream_equals_batch_sample_by_sample(nominal_trajectory, method):
    for t, T in streams(nominal_trajectory):
        res = estimate_twists(t, T, method)
        est = TwistEstimator(method)
        out = [e for e in (est.push(ti, Ti) for ti, Ti in zip(t, T)) if e is not None]
        assert len(out) == res.stamps.size and est.skipped == res.skipped.tolist()
        stamps = np.array([e.stamp for e in out])
        V = np.array([e.V_world for e in out])
        assert np.array_equal(stamps, res.stamps)
        scale = np.linalg.norm(res.V_world, axis=1, keepdims=True)
        assert np.all(np.abs(V - res.V_world) <= 1e-15 * scale)


def test_unknown_method_lists_the_choices():
    with pytest.raises(ValueError, match=r"unknown estimator 'forward'; choose one of \('log_midpoint'"):
        TwistEstimator("forward")
    with pytest.raises(ValueError, match="unknown estimator"):
        estimate_twists([0.0, 1.0], np.broadcast_to(np.eye(4), (2, 4, 4)), "forward")


def test_short_inputs_give_empty_results():
    I2 = np.broadcast_to(np.eye(4), (2, 4, 4))
    assert estimate_twists(np.empty(0), np.empty((0, 4, 4))).V_world.shape == (0, 6)
    assert estimate_twists([0.0], I2[:1]).stamps.shape == (0,)
    assert estimate_twists([0.0, 0.1], I2, "central").V_world.shape == (0, 6)
    est = TwistEstimator("central")
    assert est.push(0.0, np.eye(4)) is None and est.push(0.1, np.eye(4)) is None
    e = est.push(0.2, np.eye(4))
    assert e.stamp == 0.1 and np.array_equal(e.V_world, np.zeros(6))


# ----------------------------------------------------------------------------------- validation


def bad_poses():
    nan = np.eye(4)
    nan[0, 3] = np.nan
    scaled = np.eye(4)
    scaled[:3, :3] *= 1.001
    reflect = np.diag([1.0, 1.0, -1.0, 1.0])
    bottom = np.eye(4)
    bottom[3, 0] = 0.1
    return [
        (nan, "non-finite"),
        (scaled, r"not a rigid transform: max \|RᵀR − I\| = 0.002"),
        (reflect, r"det\(R\) = -1 < 0"),
        (bottom, r"bottom row \[0.1, 0.0, 0.0, 1.0\] is not \(0, 0, 0, 1\)"),
    ]


@pytest.mark.parametrize("index", range(4))
def test_invalid_poses_are_rejected_everywhere(index):
    T, pattern = bad_poses()[index]
    with pytest.raises(ValueError, match=pattern):
        validate_pose(T)
    stack = np.stack([np.eye(4), np.eye(4), T])
    with pytest.raises(ValueError, match=r"T_world_ee\[2\] (has|is)"):
        estimate_twists([0.0, 0.1, 0.2], stack)
    for method in ("log_midpoint", "central"):
        est = TwistEstimator(method)
        est.push(0.0, np.eye(4))
        with pytest.raises(ValueError, match=pattern):
            est.push(0.1, T)
        assert est.n_pushed == 1 and est.skipped == []


def test_stamp_and_shape_validation():
    I3 = np.broadcast_to(np.eye(4), (3, 4, 4))
    with pytest.raises(ValueError, match=r"stamps\[1\] = nan is not finite"):
        estimate_twists([0.0, np.nan, 0.2], I3)
    with pytest.raises(ValueError, match="stamps has 2 entries but there are 3 poses"):
        estimate_twists([0.0, 0.1], I3)
    with pytest.raises(ValueError, match=r"T_world_ee must have shape \(N, 4, 4\), got \(4, 4\)"):
        estimate_twists([0.0], np.eye(4))
    with pytest.raises(ValueError, match=r"must have shape \(4, 4\) or \(\.\.\., 4, 4\), got \(3, 3\)"):
        validate_pose(np.eye(3))
    est = TwistEstimator()
    with pytest.raises(ValueError, match="stamp inf is not finite"):
        est.push(math.inf, np.eye(4))
    with pytest.raises(ValueError, match=r"T must have shape \(4, 4\), got \(3, 3\)"):
        est.push(0.0, np.eye(3))


def test_validate_pose_accepts_float32_precision_poses(rng):
    T = exp_se3(rng.normal(size=(20, 6))).astype(np.float32)  # float32 storage: ~1e-7 errors
    assert validate_pose(T).dtype == np.float64


# ----------------------------------------------------------------------------------- pair log


def test_log_pairs_matches_log_of_relative_pose_and_scipy(rng):
    Ta = exp_se3(np.concatenate([rng.normal(size=(200, 3)) * 1.5, rng.normal(size=(200, 3))], 1))
    Tb = exp_se3(np.concatenate([rng.normal(size=(200, 3)) * 1.5, rng.normal(size=(200, 3))], 1))
    L = log_pairs(Ta, Tb)
    assert np.allclose(L, log_se3(Tb @ inverse_se3(Ta)), rtol=0, atol=1e-12)
    assert np.allclose(exp_se3(L) @ Ta, Tb, rtol=0, atol=1e-12)
    for k in range(10):
        rel = Tb[k] @ inverse_se3(Ta[k])
        if np.linalg.norm(L[k, ANG]) < math.pi - 0.1:  # logm's principal branch is well defined
            assert np.allclose(L[k], vee6(np.real(logm(rel))), atol=1e-10)
    with pytest.raises(ValueError, match=r"T_next must have the shape of T_prev"):
        log_pairs(Ta, Tb[:3])
    with pytest.raises(ValueError, match=r"T_prev must have shape \(N, 4, 4\)"):
        log_pairs(np.eye(4), np.eye(4))
