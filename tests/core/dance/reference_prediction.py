"""The oracle of the prediction: :func:`predict_trajectory` as it was before it was vectorised.

Kept verbatim (from ``xsarm_twist/core/dance/prediction.py`` at commit 2d17843): the servo bank
stepped and read sample by sample, the turning points found while sampling, the measure row by
row. The vectorised prediction must reproduce it float for float.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from xsarm_twist.core.dance.model import Dance, command_times
from xsarm_twist.core.dance.player import DancePlayer, TickCommand
from xsarm_twist.core.dance.prediction import Prediction, _vector
from xsarm_twist.core.safety import ServoRamp


def _servo_bank(dance: Dance, q0: np.ndarray, servo: ServoRamp | None, quantize: bool):
    from xsarm_twist.core.servo.bank import JointSpec, ServoBank, get_profile

    if servo is None:
        profile = get_profile("ideal", enforce_limits=False)
    else:
        profile = get_profile("hardware", read_latency_s=0.0, stamp_jitter_s=0.0, enforce_limits=False,
                              quantize=quantize, clamp_velocity=servo.velocity_limit is not None)
    names = list(dance.joints)
    bank = ServoBank([JointSpec(n, -1.0, 1.0, 1.0, has_stops=False) for n in names], profile, q0)
    kind, accel = (servo.profile_type, servo.profile_acceleration) if servo is not None else ("time", 0)
    bank.set_operating_mode(names, "velocity", kind, 0, accel)
    return bank, names


def reference_predict_trajectory(dance: Dance, q0: Any, lower: Any = None, upper: Any = None,
                       vmax: Any = None, dt: float = 0.002, accel_time_s: float = 0.0,
                       servo: ServoRamp | None = None, quantize: bool | None = None,
                       model: Any = None, compensate_servo: bool = True) -> Prediction:
    """The pre-vectorisation predict_trajectory (commit 2d17843), verbatim: the oracle."""
    n = dance.n_joints
    q0 = _vector(q0, n, "q0", "rad")
    lower = None if lower is None else _vector(lower, n, "lower", "rad")
    upper = None if upper is None else _vector(upper, n, "upper", "rad")
    if vmax is not None:
        vmax = _vector(vmax, n, "vmax", "rad/s")
        if np.any(vmax <= 0):
            raise ValueError(f"vmax must be > 0, got {vmax}")
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be > 0 [s], got {dt}")
    tau = float(accel_time_s)
    if not (math.isfinite(tau) and tau >= 0.0):
        raise ValueError(f"accel_time_s must be >= 0 [s], got {tau}")
    if servo is not None and tau > 0.0:
        raise ValueError("give accel_time_s or servo, not both")
    if servo is None and tau > 0.0:
        servo = ServoRamp("time", max(1, round(1000.0 * tau)))
    if servo is not None and not isinstance(servo, ServoRamp):
        raise ValueError(f"servo must be a ServoRamp or None, got {type(servo).__name__}")
    if quantize is None:
        quantize = servo is not None and servo.velocity_resolution is not None

    times = command_times(dance)
    player = DancePlayer(dance, model, servo, compensate_servo)  # the commander's law, whatever the servo truncates
    twist_ticks: list[TickCommand] = []

    def command(k: int, q: np.ndarray) -> np.ndarray:
        tick = player.command(k, q)
        if tick.twist is not None:
            twist_ticks.append(tick)
        return tick.qdot

    def clip(u: np.ndarray) -> np.ndarray:
        return u if vmax is None else np.clip(u, -vmax, vmax)

    period = 1.0 / float(dance.rate_hz)
    substeps = max(1, math.ceil(period / dt - 1e-9))
    h = period / substeps
    bank, names = _servo_bank(dance, q0, servo, bool(quantize))

    u_k = command(0, q0) if len(times) else np.zeros(n)
    t_out, q_out, v_out, u_out, seg_out = [0.0], [q0.copy()], [np.zeros(n)], [u_k], [0]

    def sample(t: float, u: np.ndarray, index: int) -> None:
        q, v = bank.true_positions(), bank.true_velocities()
        q_a, v_a, t_a = q_out[-1], v_out[-1], t_out[-1]
        turning = (v_a * v) < 0.0
        if np.any(turning):  # add the turning point(s) between the two samples
            acc = (v - v_a) / (t - t_a)
            for j in np.flatnonzero(turning):
                t_star = -v_a[j] / acc[j]
                q_star = q_a.copy()
                q_star[j] = q_a[j] + v_a[j] * t_star + 0.5 * acc[j] * t_star ** 2
                for jj in range(n):  # the others: linear between the samples
                    if jj != j:
                        q_star[jj] = q_a[jj] + (q[jj] - q_a[jj]) * t_star / (t - t_a)
                t_out.append(t_a + t_star)
                q_out.append(q_star)
                v_out.append(np.where(np.arange(n) == j, 0.0, v_a))
                u_out.append(u)
                seg_out.append(index)
        t_out.append(t)
        q_out.append(q)
        v_out.append(v)
        u_out.append(u)
        seg_out.append(index)

    segment_of = dance.segment_indices(times) if len(times) else np.zeros(0, int)
    for k, t_k in enumerate(times):
        bank.command_many(names, clip(u_k))
        for i in range(1, substeps):
            bank.step(h)
            sample(float(t_k) + i * h, u_k, int(segment_of[k]))
        bank.step(h)
        t = float(t_k) + substeps * h
        idx = int(dance.segment_index(t)) if t < dance.duration else -1
        u_k = command(k + 1, bank.true_positions()) if k + 1 < len(times) else np.zeros(n)
        sample(t, u_k, idx)
    # After the last tick: zeros until every joint is at rest.
    bank.command_many(names, np.zeros(n))
    t = t_out[-1]
    tail = 0.0 if servo is None else servo.longest_ramp_s
    limit = t + tail + 2 * period
    while np.any(bank.true_velocities() != 0.0) and t < limit:
        bank.step(h)
        t += h
        sample(t, np.zeros(n), -1)
    return Prediction(dance, np.array(t_out), np.vstack(q_out), np.vstack(v_out), np.vstack(u_out),
                      np.array(seg_out, dtype=int), lower, upper, vmax,
                      0.0 if servo is None or not servo.ramps else servo.ramp_duration(0.0, 1.0), servo,
                      twist_ticks=tuple(twist_ticks))
