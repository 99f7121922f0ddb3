"""Error of each twist estimator versus sampling rate, on a smooth motion with a known exact twist.

Why not through ROS: the slope of log error against log dt is only visible when the motion is
smooth and the reference is exact. A dance played by the commander is a staircase of
piecewise-constant velocity commands (50 Hz by default, at most 1 kHz), so every command step is a
kink in q(t) that the pose differences straddle, and the reference the monitor compares against
(J_s q̇ with q̇ from the joint states) is itself sampled. Both floors hide the estimators' own
orders at the higher rates, and a ROS run per rate costs seconds. Instead the sweep drives the
servo model (:class:`~xsarm_twist.core.servo.bank.ServoBank`, ``ideal`` profile, velocity mode) directly
with the exact average velocity of an analytic motion over each command step (≤ 1 ms), so the
integrated joint positions equal q(t) at every command instant to rounding; poses are FK of those
positions, sampled at each rate; and each estimate is compared with the exact twist
J_s(q(t*)) q̇(t*) at the estimate's own stamp t* (the interval midpoint, or t_k for the
``classroom`` and ``central`` formulas). The remaining error is the estimator's alone.

The motion: q_i(t) = c_i + A_i (1 − cos 2π f_i t) — at rest at t = 0, within the PX100's limits
and well away from the straight-arm singularity (RMS |ω_s| 1.7 rad/s, |v_s| 0.32 m/s over 4 s).

Expected orders (Taylor expansion, docs/method.md): ``classroom`` (forward difference stamped at
the end of its interval) 1; ``log_midpoint``, ``midpoint_inverse`` (stamped at the midpoint) and
``central`` 2. The slope is fitted to the log RMS of the dimensionless error
sqrt(|e_ω|²/W² + |e_v|²/U²), W and U the motion's RMS |ω_s| and |v_s|; per-part slopes too.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from xsarm_twist.core.estimators import ESTIMATORS, estimate_twists
from xsarm_twist.core.kinematics import fk_space, jacobian_space
from xsarm_twist.core.lie import ANG, LIN, adjoint
from xsarm_twist.core.model import RobotModel, px100_model

__all__ = ["DEFAULT_RATES", "SmoothMotion", "SweepRow", "SweepResult", "default_motion", "run_sweep", "fit_slope"]

DEFAULT_RATES = (10.0, 20.0, 50.0, 100.0, 200.0)
"""Pose sampling rates [Hz] of the default sweep."""
MAX_COMMAND_STEP_S = 1e-3
"""Longest command step of the servo model [s] (1 kHz, the commander's highest rate)."""
EXPECTED_ORDER = {"classroom": 1, "log_midpoint": 2, "midpoint_inverse": 2, "central": 2}


@dataclass(frozen=True)
class SmoothMotion:
    """q_i(t) = c_i + A_i (1 − cos 2π f_i t) [rad]: smooth, at rest at t = 0.

    Attributes:
        center: c [rad], shape (n,).
        amplitude: A [rad], shape (n,).
        frequency: f [Hz], shape (n,).
    """

    center: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray

    def q(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)[..., None]
        return self.center + self.amplitude * (1.0 - np.cos(2.0 * math.pi * self.frequency * t))

    def qdot(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)[..., None]
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * w * np.sin(w * t)


def default_motion() -> SmoothMotion:
    """The sweep's PX100 motion: every joint moves, peak rates 0.9–1.3 rad/s."""
    return SmoothMotion(center=np.array([-0.3, -0.3, -0.2, 0.0]),
                        amplitude=np.array([0.3, 0.2, 0.25, 0.3]),
                        frequency=np.array([0.5, 0.6, 0.8, 0.7]))


@dataclass(frozen=True)
class SweepRow:
    """One estimator at one rate: RMS/max error against the exact twist (ω [rad/s], v [m/s])."""

    estimator: str
    rate_hz: float
    dt: float
    samples: int
    rms_error_angular: float
    rms_error_linear: float
    max_error_angular: float
    max_error_linear: float
    rms_error_relative: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class SweepResult:
    """Everything a sweep measured.

    Attributes:
        rows: One per (estimator, rate).
        slopes: Fitted slope of log RMS relative error vs log dt, per estimator.
        slopes_angular / slopes_linear: The same per part.
        rms_twist_angular / rms_twist_linear: The motion's scale W [rad/s], U [m/s].
        duration_s: Length of the motion [s].
        motion: The motion used.
    """

    rows: list[SweepRow]
    slopes: dict[str, float]
    slopes_angular: dict[str, float]
    slopes_linear: dict[str, float]
    rms_twist_angular: float
    rms_twist_linear: float
    duration_s: float
    motion: SmoothMotion
    estimators: tuple[str, ...] = field(default=())
    rates: tuple[float, ...] = field(default=())

    def table(self, estimator: str) -> list[SweepRow]:
        return sorted((r for r in self.rows if r.estimator == estimator), key=lambda r: r.rate_hz)

    def as_dict(self) -> dict:
        m = self.motion
        return {
            "slopes": dict(self.slopes),
            "slopes_angular": dict(self.slopes_angular),
            "slopes_linear": dict(self.slopes_linear),
            "expected_order": {e: EXPECTED_ORDER.get(e) for e in self.estimators},
            "rates_hz": list(self.rates),
            "estimators": list(self.estimators),
            "table": [r.as_dict() for r in self.rows],
            "rms_twist_angular": self.rms_twist_angular,
            "rms_twist_linear": self.rms_twist_linear,
            "duration_s": self.duration_s,
            "motion": {"form": "q_i(t) = c_i + A_i (1 - cos(2 pi f_i t))", "center": m.center.tolist(),
                       "amplitude": m.amplitude.tolist(), "frequency_hz": m.frequency.tolist()},
            "reference": "exact J_s(q(t*)) qdot(t*) at each estimate's stamp t*",
            "driver": f"ServoBank 'ideal' profile, velocity mode, commands every <= {MAX_COMMAND_STEP_S * 1e3:g} ms",
            "units": {"rms_error_angular": "rad/s", "rms_error_linear": "m/s", "dt": "s",
                      "rms_error_relative": "dimensionless"},
        }


def fit_slope(dt: Sequence[float], err: Sequence[float]) -> float:
    """Least-squares slope of log(err) against log(dt); NaN with fewer than 2 usable points."""
    x = np.log(np.asarray(dt, dtype=float))
    y = np.asarray(err, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y) & (y > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(x[ok], np.log(y[ok]), 1)[0])


def _servo_positions(model: RobotModel, motion: SmoothMotion, rate_hz: float, duration_s: float) -> np.ndarray:
    """Joint positions at the sample instants k/rate, as the servo model integrates them."""
    from xsarm_twist.core.servo.bank import JointSpec, ServoBank, get_profile

    period = 1.0 / rate_hz
    m = max(1, math.ceil(period / MAX_COMMAND_STEP_S - 1e-9))
    h = period / m
    n_samples = int(math.floor(duration_s * rate_hz + 1e-9)) + 1
    specs = [JointSpec(name, float(lo), float(hi), float(v))
             for name, lo, hi, v in zip(model.joint_names, model.lower, model.upper, model.velocity_limits)]
    q0 = motion.q(0.0)
    bank = ServoBank(specs, get_profile("ideal", rate_hz=rate_hz), q0)
    bank.set_operating_mode(list(model.joint_names), "velocity")
    names = list(model.joint_names)
    out = np.empty((n_samples, model.n))
    out[0] = bank.true_positions()
    # the exact mean velocity over each command step, so positions are exact at the step ends
    t_cmd = np.arange((n_samples - 1) * m + 1) * h
    q_cmd = motion.q(t_cmd)
    v_cmd = np.diff(q_cmd, axis=0) / h
    for k in range(n_samples - 1):
        for j in range(m):
            bank.command_many(names, v_cmd[k * m + j].tolist())
            bank.step(h)
        out[k + 1] = bank.true_positions()
    return out


def run_sweep(
    rates: Sequence[float] = DEFAULT_RATES,
    estimators: Sequence[str] = ESTIMATORS,
    duration_s: float = 4.0,
    model: RobotModel | None = None,
    motion: SmoothMotion | None = None,
    progress: Callable[[str], None] | None = None,
) -> SweepResult:
    """Measure every estimator at every rate (see the module docstring).

    Args:
        rates: Pose sampling rates [Hz], each > 0.
        estimators: Names from :data:`~xsarm_twist.core.estimators.ESTIMATORS`.
        duration_s: Length of the motion [s]; at least 3 samples at the slowest rate.
        model: The robot (default PX100).
        motion: The joint motion (default :func:`default_motion`).
        progress: Called with one line of text per rate.

    Raises:
        ValueError: an unknown estimator, a non-positive rate, too short a duration.
    """
    model = model or px100_model()
    motion = motion or default_motion()
    rates = tuple(float(r) for r in rates)
    estimators = tuple(estimators)
    bad = [e for e in estimators if e not in ESTIMATORS]
    if bad:
        raise ValueError(f"unknown estimator(s) {bad}; choose from {list(ESTIMATORS)}")
    if not rates or any(not (math.isfinite(r) and r > 0) for r in rates):
        raise ValueError(f"rates must be positive numbers [Hz], got {list(rates)}")
    if not estimators:
        raise ValueError("no estimators to sweep")
    if duration_s * min(rates) < 3.0:
        raise ValueError(f"duration {duration_s} s gives fewer than 4 samples at {min(rates):g} Hz")

    T_wb = np.asarray(model.T_world_base)
    Ad_wb = adjoint(T_wb)
    t_fine = np.linspace(0.0, duration_s, 2001)
    V_fine = np.einsum("ij,njk,nk->ni", Ad_wb, jacobian_space(model, motion.q(t_fine)), motion.qdot(t_fine))
    W = float(np.sqrt(np.mean(np.sum(V_fine[:, ANG] ** 2, axis=1))))
    U = float(np.sqrt(np.mean(np.sum(V_fine[:, LIN] ** 2, axis=1))))

    rows: list[SweepRow] = []
    for rate in rates:
        q = _servo_positions(model, motion, rate, duration_s)
        t = np.arange(q.shape[0]) / rate
        T = T_wb @ fk_space(model, q)
        for name in estimators:
            res = estimate_twists(t, T, name)
            ts = res.stamps
            V_true = np.einsum("ij,njk,nk->ni", Ad_wb, jacobian_space(model, motion.q(ts)), motion.qdot(ts))
            e = res.V_world - V_true
            ea = np.linalg.norm(e[:, ANG], axis=1)
            el = np.linalg.norm(e[:, LIN], axis=1)
            rel = np.sqrt((ea / W) ** 2 + (el / U) ** 2)
            rows.append(SweepRow(name, rate, 1.0 / rate, int(ts.shape[0]),
                                 float(np.sqrt(np.mean(ea**2))), float(np.sqrt(np.mean(el**2))),
                                 float(ea.max()), float(el.max()), float(np.sqrt(np.mean(rel**2)))))
        if progress:
            best = min((r for r in rows if r.rate_hz == rate), key=lambda r: r.rms_error_relative)
            progress(f"{rate:g} Hz: {q.shape[0]} poses; best {best.estimator} {100 * best.rms_error_relative:.3g} %")

    def slopes(attr: str) -> dict[str, float]:
        out = {}
        for name in estimators:
            tab = sorted((r for r in rows if r.estimator == name), key=lambda r: r.dt)
            out[name] = fit_slope([r.dt for r in tab], [getattr(r, attr) for r in tab])
        return out

    return SweepResult(rows, slopes("rms_error_relative"), slopes("rms_error_angular"), slopes("rms_error_linear"),
                       W, U, float(duration_s), motion, estimators, rates)
