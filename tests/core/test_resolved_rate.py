"""Resolved-rate control of the gripper point.

Oracles: central finite differences of FK (the task Jacobian), numpy.linalg.lstsq (the undamped
solution) and scipy.optimize.least_squares on the damped objective (the damped solution), the
damping law written out, and closed-loop simulations of a 0.04 m circle, integrated exactly in
joint space and through the servo model (``xsarm_twist.core.servo.bank.ServoBank``) at 50 Hz with
zero-order hold. Tolerances come from the step sizes (see each test).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import least_squares

from xsarm_twist.core.kinematics import elbow_singular_angle, fk_space, jacobian_body
from xsarm_twist.core.resolved_rate import (
    DEFAULT_EPSILON,
    DEFAULT_LAMBDA_MAX,
    DampedLeastSquares,
    TwistTracker,
    VelocityDither,
    damping_factor,
    pitch_from_rotation,
    resolve_rate,
    task_jacobian,
    task_pose,
)
from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.core.servo.bank import JointSpec, ServoBank, get_profile
from xsarm_twist.core.task_paths import circle_path, line_path

Q_CIRCLE = np.array([0.0, -0.6, 0.6, 0.6])
"""Start pose of the circle tests: the gripper point at (0.166, 0, 0.131) m, pitch 0.6 rad."""
DT = 0.02  # 50 Hz command rate [s]
RADIUS = 0.04
FD_STEP = 1e-6  # central-difference step [rad]: truncation ~h²·|x'''| ~1e-13, rounding ~1e-16·0.2/h ~ 2e-11
FD_TOL = 1e-8


def _random_q(model, rng, n, margin=0.1):
    return rng.uniform(model.lower + margin, model.upper - margin, size=(n, model.n))


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


# --------------------------------------------------------------------------- task space


def test_pitch_is_q2_plus_q3_plus_q4_for_the_px100(model, rng):
    for q in _random_q(model, rng, 50):
        x = task_pose(model, q)
        assert _wrap(x[3] - (q[1] + q[2] + q[3])) == pytest.approx(0.0, abs=1e-12)
        np.testing.assert_allclose(x[:3], fk_space(model, q)[:3, 3], atol=1e-15)


def test_task_jacobian_against_finite_differences_of_fk(model, rng):
    for q in _random_q(model, rng, 40):
        J_world = task_jacobian(model, q, "world")
        J_ee = task_jacobian(model, q, "ee")
        R_world_ee = fk_space(model, q)[:3, :3]  # T_world_base is the identity for the PX100
        for i in range(model.n):
            dq = np.zeros(model.n)
            dq[i] = FD_STEP
            xp, xm = task_pose(model, q + dq), task_pose(model, q - dq)
            d = (xp - xm) / (2 * FD_STEP)
            d[3] = _wrap(xp[3] - xm[3]) / (2 * FD_STEP)
            np.testing.assert_allclose(J_world[:, i], d, atol=FD_TOL)
            np.testing.assert_allclose(J_ee[:3, i], R_world_ee.T @ d[:3], atol=FD_TOL)
            assert J_ee[3, i] == J_world[3, i]
        # the ee rows are the body Jacobian's linear rows (MR eq. 5.18), an independent code path
        np.testing.assert_allclose(J_ee[:3], jacobian_body(model, q)[3:], atol=1e-14)
        np.testing.assert_allclose(J_world[3], [0.0, 1.0, 1.0, 1.0], atol=1e-14)


def test_pitch_from_rotation_over_the_whole_circle():
    for theta in np.linspace(-math.pi + 1e-9, math.pi - 1e-9, 37):
        for psi in (-2.0, 0.0, 1.0):
            c, s, cz, sz = math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
            R = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]) @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
            assert pitch_from_rotation(R) == pytest.approx(theta, abs=1e-12)


# --------------------------------------------------------------------------- solver


def _damped_oracles(J, xdot, lam, w):
    """argmin ‖W(J q̇ − ẋ)‖² + λ²‖q̇‖², twice: scipy.optimize.least_squares on the stacked residual
    [W(J q̇ − ẋ); λ q̇] (with its exact Jacobian [W J; λ I]), and LAPACK's least squares on the same
    augmented system (scipy.linalg.lstsq): neither goes through the SVD filter σ/(σ² + λ²)."""
    A = np.vstack([w[:, None] * J, lam * np.eye(J.shape[1])])
    b = np.concatenate([w * xdot, np.zeros(J.shape[1])])
    r = least_squares(lambda qd: A @ qd - b, np.zeros(J.shape[1]), jac=lambda qd: A,
                      xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return r.x, scipy.linalg.lstsq(A, b)[0]


def test_solver_equals_lstsq_away_from_singularities(model, rng):
    solver = DampedLeastSquares()
    n_checked = 0
    for q in _random_q(model, rng, 60):
        J = task_jacobian(model, q)
        xdot = np.append(rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.5, 0.5))
        sol = solver.solve(J, xdot)
        if sol.sigma_min < DEFAULT_EPSILON:
            continue
        n_checked += 1
        assert sol.damping == 0.0 and sol.scale == 1.0
        ref = np.linalg.lstsq(J, xdot, rcond=None)[0]
        # J is square and invertible here: relative error ~ cond(J)·eps
        np.testing.assert_allclose(sol.qdot, ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(sol.task_velocity_achieved, xdot, atol=1e-12)
        np.testing.assert_allclose(sol.residual, 0.0, atol=1e-12)
    assert n_checked > 30


@pytest.mark.parametrize("offset", [0.2, 0.05, 0.01, 0.0])
def test_solver_near_the_straight_arm_against_the_damped_objective(model, offset):
    # q3 → the straight-arm angle: σ_min of W J falls towards 0
    q = np.array([0.3, 0.2, elbow_singular_angle(model) + offset, 0.4])
    solver = DampedLeastSquares()
    J = task_jacobian(model, q)
    xdot = np.array([0.02, -0.01, 0.015, 0.1])
    sol = solver.solve(J, xdot)
    w = solver.weights
    s = np.linalg.svd(w[:, None] * J, compute_uv=False)
    lam_expected = DEFAULT_LAMBDA_MAX * math.sqrt(max(0.0, 1.0 - (s[-1] / DEFAULT_EPSILON) ** 2))
    assert sol.damping == pytest.approx(lam_expected, abs=1e-15)
    if offset <= 0.05:
        assert sol.damping > 0.0
    # the damped problem is well conditioned (σ² + λ² ≥ λ²): agreement to ~cond·eps
    for ref in _damped_oracles(J, xdot, sol.damping, w):
        np.testing.assert_allclose(sol.qdot, ref, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(sol.residual, xdot - J @ sol.qdot, atol=1e-15)
    # the damped solution's norm is bounded by ‖W ẋ‖ / (2λ) (max of σ/(σ² + λ²))
    if sol.damping > 0.0:
        assert np.linalg.norm(sol.qdot) <= np.linalg.norm(w * xdot) / (2 * sol.damping) * (1 + 1e-12)


def test_damping_grows_monotonically_as_sigma_min_falls(model):
    q3s = elbow_singular_angle(model)
    offsets = np.linspace(0.6, 0.0, 121)  # elbow approaching the straight arm
    sig, lam = [], []
    for d in offsets:
        sol = resolve_rate(model, [0.0, 0.3, q3s + d, 0.2], [0.01, 0.0, 0.0, 0.0])
        sig.append(sol.sigma_min)
        lam.append(sol.damping)
    sig, lam = np.array(sig), np.array(lam)
    order = np.argsort(-sig)  # σ_min falling
    assert np.all(np.diff(lam[order]) >= 0.0)
    assert lam[order][0] == 0.0 and lam[order][-1] == pytest.approx(DEFAULT_LAMBDA_MAX, rel=1e-6)
    # the law itself: 0 from ε up, λ_max at 0, continuous at ε, strictly growing below ε
    grid = np.linspace(0.0, 2 * DEFAULT_EPSILON, 401)
    vals = np.array([damping_factor(s) for s in grid])
    assert np.all(np.diff(vals) <= 0.0)
    assert np.all(np.diff(vals[grid < DEFAULT_EPSILON]) < 0.0)
    assert vals[0] == DEFAULT_LAMBDA_MAX and np.all(vals[grid >= DEFAULT_EPSILON] == 0.0)
    # just below ε: λ = λ_max·sqrt(1 − (1 − δ)²) ≈ λ_max·sqrt(2δ), continuous at ε
    assert damping_factor(DEFAULT_EPSILON * (1 - 1e-9)) == pytest.approx(DEFAULT_LAMBDA_MAX * math.sqrt(2e-9), rel=1e-6)


def test_velocity_limits_scale_the_whole_command(model):
    q = np.array([0.0, -0.6, 0.6, 0.6])
    xdot = [0.0, 1.0, 0.0, 0.0]  # too fast for the waist: 1.0 / 0.166 m = 6 rad/s
    free = resolve_rate(model, q, xdot)
    lim = np.full(4, math.pi)
    sol = resolve_rate(model, q, xdot, qdot_limits=lim)
    assert np.max(np.abs(sol.qdot) / lim) == pytest.approx(1.0)
    assert sol.scale == pytest.approx(1.0 / np.max(np.abs(free.qdot) / lim))
    np.testing.assert_allclose(sol.qdot, free.qdot * sol.scale, atol=1e-15)
    np.testing.assert_allclose(sol.task_velocity_achieved, np.asarray(xdot) * sol.scale, atol=1e-12)


def test_ee_frame_request_moves_along_the_gripper_axes(model, rng):
    for q in _random_q(model, rng, 10):
        R = fk_space(model, q)[:3, :3]
        v_ee = np.array([0.01, 0.0, -0.02])
        a = resolve_rate(model, q, np.append(v_ee, 0.05), frame="ee")
        b = resolve_rate(model, q, np.append(R @ v_ee, 0.05), frame="world")
        if a.sigma_min >= DEFAULT_EPSILON:
            np.testing.assert_allclose(a.qdot, b.qdot, atol=1e-12)
        # the damped solution is the same either way: W J rotated is W J with the same σ
        np.testing.assert_allclose(a.singular_values, b.singular_values, atol=1e-12)


def test_bad_inputs_raise_clear_errors(model):
    with pytest.raises(ValueError, match=r"q must have shape \(4,\)"):
        task_jacobian(model, [0, 0, 0])
    with pytest.raises(ValueError, match="q must be finite"):
        task_pose(model, [0, math.nan, 0, 0])
    with pytest.raises(ValueError, match=r"unknown frame 'base'; valid frames: \['world', 'ee'\]"):
        task_jacobian(model, [0, 0, 0, 0], "base")
    with pytest.raises(ValueError, match=r"task_velocity must have shape \(4,\)"):
        resolve_rate(model, [0, 0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="task_velocity must be finite"):
        resolve_rate(model, [0, 0, 0, 0], [0, 0, math.inf, 0])
    with pytest.raises(ValueError, match=r"J_task must have shape \(4, n\)"):
        DampedLeastSquares().solve(np.zeros((6, 4)), [0, 0, 0, 0])
    with pytest.raises(ValueError, match=r"qdot_limits must have shape \(4,\)"):
        resolve_rate(model, [0, 0, 0, 0], [0, 0, 0, 0], qdot_limits=[1, 1])
    with pytest.raises(ValueError, match="qdot_limits must be finite and > 0"):
        resolve_rate(model, [0, 0, 0, 0], [0, 0, 0, 0], qdot_limits=[1, 0, 1, 1])
    with pytest.raises(ValueError, match="epsilon must be > 0"):
        DampedLeastSquares(epsilon=0.0)
    with pytest.raises(ValueError, match="lambda_max must be >= 0"):
        DampedLeastSquares(lambda_max=-1.0)
    with pytest.raises(ValueError, match="pitch_length_m must be finite and > 0"):
        DampedLeastSquares(pitch_length_m=0.0)
    with pytest.raises(ValueError, match="sigma_min must be >= 0"):
        damping_factor(-1e-3)
    with pytest.raises(ValueError, match=r"R_world_ee must have shape \(3, 3\)"):
        pitch_from_rotation(np.eye(4))
    with pytest.raises(ValueError, match="gain_position must be finite and >= 0"):
        TwistTracker(model, lambda t: [0, 0, 0, 0], gain_position=-1.0)
    with pytest.raises(ValueError, match="period_s must be finite and > 0"):
        TwistTracker(model, lambda t: [0, 0, 0, 0], period_s=0.0)
    with pytest.raises(ValueError, match="servo_lag_s must be finite and >= 0"):
        TwistTracker(model, lambda t: [0, 0, 0, 0], servo_lag_s=math.nan)
    with pytest.raises(ValueError, match="reference must be a TaskPath or a function"):
        TwistTracker(model, [0, 0, 0, 0])
    with pytest.raises(ValueError, match="a TaskPath is given in world"):
        TwistTracker(model, circle_path(0.04, 10.0), frame="ee")
    with pytest.raises(ValueError, match=r"x0 must have shape \(4,\)"):
        TwistTracker(model, lambda t: [0, 0, 0, 0], x0=[0, 0, 0])
    tr = TwistTracker(model, lambda t: [0, 0, 0], period_s=DT)
    with pytest.raises(ValueError, match=r"reference velocity must have shape \(4,\)"):
        tr.step(0.0, Q_CIRCLE)
    tr = TwistTracker(model, lambda t: [0, 0, 0, 0])
    tr.step(1.0, Q_CIRCLE)
    with pytest.raises(ValueError, match="earlier than the previous tick"):
        tr.step(0.5, Q_CIRCLE)
    with pytest.raises(ValueError, match=r"q_measured must have shape \(4,\)"):
        tr.step(1.5, [0, 0])
    with pytest.raises(ValueError, match="t must be a finite number"):
        tr.step(math.nan, Q_CIRCLE)
    with pytest.raises(ValueError, match="quantum must be finite and > 0"):
        VelocityDither(0.0, 4)
    with pytest.raises(ValueError, match=r"qdot must have shape \(4,\)"):
        VelocityDither(0.024, 4)([0.0])


# --------------------------------------------------------------------------- tracker


def _fit_circle(P):
    """Geometric least-squares circle in the xy plane: (radius, RMS radial deviation) [m]."""
    x, y = P[:, 0], P[:, 1]
    c0 = np.array([x.mean(), y.mean()])

    def resid(c):
        return np.hypot(x - c[0], y - c[1]) - np.hypot(x - c[0], y - c[1]).mean()

    c = least_squares(resid, c0, xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    r = np.hypot(x - c[0], y - c[1])
    R = r.mean()
    return R, math.sqrt(np.mean((r - R) ** 2))


def _run_exact(model, path, gain, samples_per_tick=10):
    """Closed loop with q̇ held over each tick and integrated exactly (q(t) is linear in t)."""
    tr = TwistTracker(model, path, gain_position=gain, gain_pitch=gain, period_s=DT)
    q = Q_CIRCLE.copy()
    X, steps, accel = [], [], []
    for k in range(int(round(path.duration / DT)) + 1):
        st = tr.step(k * DT, q)
        steps.append(st)
        # second derivative of x along the held q̇: d²/ds² x(q + s q̇), central differences in s [s]
        h = 1e-3
        xp, x0, xm = (task_pose(model, q + s * st.qdot) for s in (h, 0.0, -h))
        accel.append(np.abs(xp - 2 * x0 + xm) / h ** 2)
        X.extend(task_pose(model, q + st.qdot * DT * j / samples_per_tick) for j in range(samples_per_tick))
        q = q + st.qdot * DT
    return np.array(X), steps, np.array(accel)


def test_circle_exact_integration_within_the_step_size_bound(model):
    gain = 4.0
    path = circle_path(RADIUS, period_s=10.0, turns=1.0, ramp_s=2.0)
    X, steps, accel = _run_exact(model, path, gain)
    assert max(s.solution.damping for s in steps) == 0.0  # far from any singularity
    # Per tick the held q̇ misses the reference by d = ½ (J̇ q̇) dt² + O(dt³); with feedback
    # e ← (1 − K dt) e − d, so |e| ≤ max|d| / (K dt) = max|J̇ q̇| dt / (2K). The 1.5 covers the
    # O(dt³) part; samples between ticks add at most max|J̇ q̇| (dt/2)² / 2.
    a_max = accel.max(axis=0)
    bound = 1.5 * a_max * DT / (2 * gain) + a_max * DT ** 2 / 8 + 1e-12
    b_pos, b_pitch = float(bound[:3].max()), float(bound[3])
    assert b_pos < 2e-4  # the bound itself is tighter than the hardware targets
    errors = np.array([s.path_error for s in steps])
    assert np.abs(errors[:, :3]).max() <= b_pos
    R, rms = _fit_circle(X)
    assert abs(R - RADIUS) <= b_pos
    assert rms <= b_pos
    assert np.ptp(X[:, 2]) <= 2 * b_pos
    assert np.ptp(X[:, 3]) <= 2 * b_pitch  # pitch is linear in q for the PX100: ~rounding only
    # the reference path itself is the exact circle
    refs = np.array([s.x_reference for s in steps])
    centre = task_pose(model, Q_CIRCLE)[:3] + path.center_offset
    np.testing.assert_allclose(np.linalg.norm(refs[:, :2] - centre[:2], axis=1), RADIUS, atol=1e-15)


def _bank(model, profile, **overrides):
    specs = [JointSpec(n, float(lo), float(hi), float(v))
             for n, lo, hi, v in zip(model.joint_names, model.lower, model.upper, model.velocity_limits)]
    bank = ServoBank(specs, get_profile(profile, **overrides), Q_CIRCLE)
    # the commander's velocity mode: time profile, Profile_Acceleration 300 ms (config/modes_velocity.yaml)
    bank.set_operating_mode(list(model.joint_names), "velocity", "time", 2000, 300)
    return bank


def _run_servo(model, path, bank, tracker, dither=None, samples_per_tick=2):
    """Closed loop through the servo model: read joint states, step the tracker, command, hold."""
    names = list(model.joint_names)
    X, T = [], []
    for k in range(int(round(path.duration / DT)) + 1):
        st = tracker.step(k * DT, bank.read().positions)
        bank.command_many(names, (st.qdot if dither is None else dither(st.qdot)).tolist())
        for j in range(samples_per_tick):
            bank.step(DT / samples_per_tick)
            X.append(task_pose(model, bank.read().positions))  # the recorded (reported) joint states
            T.append(k * DT + DT * (j + 1) / samples_per_tick)
    return np.array(X), np.array(T)


# Hardware model: Goal_Velocity truncated to 0.0239808 rad/s steps, a 300 ms velocity ramp
# re-started by every command (a lag of about τ = 0.3 s − dt/2 at 50 Hz) and joint states quantised
# to 4096 ticks/rev. The tracker gets the lag's lead term and the dither for the truncation.
HARDWARE_LAG_S = 0.3 - DT / 2


def test_circle_through_the_hardware_servo_model_meets_the_targets(model):
    path = circle_path(RADIUS, period_s=10.0, turns=1.0, ramp_s=2.0)
    bank = _bank(model, "hardware")
    tracker = TwistTracker(model, path, period_s=DT, servo_lag_s=HARDWARE_LAG_S)
    X, T = _run_servo(model, path, bank, tracker, VelocityDither(dxl.VELOCITY_UNIT, model.n))
    inside = T <= path.duration
    R, rms = _fit_circle(X[inside])
    assert abs(R - RADIUS) <= 1e-3
    assert rms <= 0.5e-3
    assert np.ptp(X[inside, 2]) <= 1e-3
    assert np.ptp(X[inside, 3]) <= 0.01


def test_circle_through_the_ideal_servo_model_is_as_tight_as_exact(model):
    # the ideal profile follows each goal at once: ZOH at 50 Hz is exactly the exact integration
    path = circle_path(RADIUS, period_s=10.0, turns=1.0, ramp_s=2.0)
    X_exact, _, _ = _run_exact(model, path, 4.0, samples_per_tick=2)
    tracker = TwistTracker(model, path, period_s=DT)
    X, T = _run_servo(model, path, _bank(model, "ideal"), tracker)
    # _run_servo samples at the end of each half tick, _run_exact at its start
    np.testing.assert_allclose(X[:-1], X_exact[1:], atol=1e-12)


def test_servo_lag_without_the_lead_enlarges_the_circle_by_the_loop_resonance(model):
    # quantisation off, so that only the lag acts; cruise only (no ramp), steady state after 3 s
    gain, period = 4.0, 8.0
    path = circle_path(RADIUS, period_s=period, turns=2.0, ramp_s=0.0)
    bank = _bank(model, "hardware", quantize=False, read_latency_s=0.0, stamp_jitter_s=0.0)
    X, T = _run_servo(model, path, bank, TwistTracker(model, path, gain_position=gain, gain_pitch=gain, period_s=DT))
    R, _ = _fit_circle(X[(T > 3.0) & (T <= path.duration)])
    w, tau = 2 * math.pi / period, HARDWARE_LAG_S
    expected = abs(complex(gain, w)) / abs(complex(gain - tau * w * w, w))  # (K + s)/(τs² + s + K) at s = jω
    assert expected > 1.02
    # the lag is only approximately first order and the task map is nonlinear: a few % of the effect
    assert R / RADIUS == pytest.approx(expected, abs=0.1 * (expected - 1.0))
    # with the lead term the same run is back on the circle
    bank = _bank(model, "hardware", quantize=False, read_latency_s=0.0, stamp_jitter_s=0.0)
    tracker = TwistTracker(model, path, gain_position=gain, gain_pitch=gain, period_s=DT, servo_lag_s=tau)
    X, T = _run_servo(model, path, bank, tracker)
    R, _ = _fit_circle(X[(T > 3.0) & (T <= path.duration)])
    assert abs(R - RADIUS) < 0.1 * RADIUS * (expected - 1.0)


def test_path_error_decays_with_the_feedback_gain(model):
    # the reference starts 5 mm above the arm and stands still: e_k = (1 − K dt)^k e_0 (+ O(e²))
    gain = 5.0
    x_meas = task_pose(model, Q_CIRCLE)
    e0 = np.array([0.0, 0.0, 0.005, 0.02])
    tr = TwistTracker(model, lambda t: [0.0, 0.0, 0.0, 0.0], gain_position=gain, gain_pitch=gain,
                      period_s=DT, x0=x_meas + e0)
    q = Q_CIRCLE.copy()
    for k in range(51):
        st = tr.step(k * DT, q)
        expected = (1 - gain * DT) ** k * e0
        # the nonlinearity of x(q) along one step: |d| ≲ ½ |x''| (K e dt)², relative 1e-2 here
        np.testing.assert_allclose(st.path_error, expected, atol=1e-2 * np.abs(e0).max() * (1 - gain * DT) ** k + 1e-12)
        q = q + st.qdot * DT
    # without feedback nothing pulls the arm to the reference: the error stays
    tr = TwistTracker(model, lambda t: [0.0, 0.0, 0.0, 0.0], gain_position=0.0, gain_pitch=0.0,
                      period_s=DT, x0=x_meas + e0)
    assert not np.any(tr.step(0.0, Q_CIRCLE).qdot)


def test_function_reference_is_integrated_like_the_exact_path(model):
    path = circle_path(RADIUS, period_s=6.0, turns=0.5, ramp_s=1.0)
    a = TwistTracker(model, path, period_s=DT)
    b = TwistTracker(model, path.velocity, period_s=DT)  # Simpson steps of ≤ 5 ms
    q = Q_CIRCLE.copy()
    for k in range(int(path.duration / DT) + 1):
        sa, sb = a.step(k * DT, q), b.step(k * DT, q)
        # Simpson: error ~ h⁴ |x⁽⁵⁾| / 180 per unit time; the ramp's smoothstep has a jerk kink,
        # so allow 1e-9 m
        np.testing.assert_allclose(sb.x_reference, sa.x_reference, atol=1e-9)
        np.testing.assert_allclose(sb.qdot, sa.qdot, atol=1e-7)
        q = q + sa.qdot * DT


def test_ee_frame_reference_moves_along_the_gripper(model):
    # 2 cm/s along the gripper's own x axis for 2 s at constant pitch: a straight line in world
    R0 = fk_space(model, Q_CIRCLE)[:3, :3]
    p0 = task_pose(model, Q_CIRCLE)
    tr = TwistTracker(model, lambda t: [0.02, 0.0, 0.0, 0.0], frame="ee", period_s=DT)
    q = Q_CIRCLE.copy()
    for k in range(101):
        st = tr.step(k * DT, q)
        q = q + st.qdot * DT
    x = task_pose(model, q)
    d = x[:3] - p0[:3]
    assert d @ R0[:, 0] == pytest.approx(0.02 * 101 * DT, abs=2e-4)  # within the loop's lag
    # off the line only by the step-size error of the loop, |J̇ q̇| dt / (2K) ≈ 1e-5 m here
    assert np.linalg.norm(d - (d @ R0[:, 0]) * R0[:, 0]) < 3e-5
    assert x[3] == pytest.approx(p0[3], abs=1e-9)


def test_line_at_two_cm_per_second_to_the_left(model):
    path = line_path([0.0, 0.04, 0.0], 0.02, ramp_s=0.5)
    X, steps, _ = _run_exact(model, path, 4.0)
    x0 = task_pose(model, Q_CIRCLE)
    np.testing.assert_allclose(X[-1, :3] - x0[:3], [0.0, 0.04, 0.0], atol=2e-5)
    assert np.abs(X[:, [0, 2]] - x0[[0, 2]]).max() < 1e-4  # along y only
    assert np.ptp(X[:, 3]) < 1e-9


def test_velocity_dither_delivers_the_asked_velocity_on_average():
    rng = np.random.default_rng(4)
    q = dxl.VELOCITY_UNIT
    d = VelocityDither(q, 4)
    asked = rng.uniform(-0.3, 0.3, size=(500, 4))
    delivered = []
    for a in asked:
        out = d(a)
        k = np.trunc(out.astype(np.float32).astype(np.float64) / q)  # the driver's cast, after float32
        np.testing.assert_allclose(out, (k + 0.5 * np.sign(k)) * q, atol=1e-12)
        delivered.append(k * q)
        assert np.all(np.abs(d.owed) <= q / 2 + 1e-15)
    # the position error (∫ asked − delivered) stays within half a quantum-period per joint
    np.testing.assert_allclose(np.sum(asked - np.array(delivered), axis=0), d.owed, atol=1e-12)
    d.reset()
    assert np.all(d.owed == 0.0)


def test_lead_term_never_asks_the_reference_before_its_start(model):
    # a velocity function may be undefined before t = 0 (e.g. sqrt(t)); the lead's backward
    # difference must treat the time before the first tick as rest
    def ref(t):
        if t < 2.0:
            raise ValueError(f"reference asked at t = {t}")
        return [0.0, 0.01 * math.sqrt(t - 2.0), 0.0, 0.0]

    tr = TwistTracker(model, ref, period_s=DT, servo_lag_s=HARDWARE_LAG_S)
    q = Q_CIRCLE.copy()
    for k in range(5):
        st = tr.step(2.0 + k * DT, q)
        assert np.all(np.isfinite(st.qdot))
        q = q + st.qdot * DT
    assert st.task_velocity_feedforward[1] > 0.0
