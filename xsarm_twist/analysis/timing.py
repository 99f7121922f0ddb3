"""Timing facts of a recording, measured from its own stamps: stream rates, the handout timer's
window scaling (pitfall 6) and the servo's velocity ramp.

Everything here is computed from what the file holds, so the report can justify the sampling
period and the differencing window with this run's numbers rather than nominal ones.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from xsarm_twist.core import contract
from xsarm_twist.core.model import RobotModel

__all__ = ["stream_rate", "tf_pose_stamps", "classroom_window_factors", "velocity_ramp", "stream_timing"]

#: The handout's timer period and fixed dt [s].
CLASSROOM_PERIOD_S = 0.1


def stream_rate(stamps_ns: Sequence[int]) -> dict | None:
    """Rate and interval statistics of a stream of stamps [ns] (None with fewer than 3).

    Returns:
        ``count``, ``rate_hz`` (1 / median interval), ``median_dt``, ``mean_dt``, ``min_dt``,
        ``max_dt``, ``std_dt`` [s], and ``non_increasing`` (intervals ≤ 0).
    """
    s = np.asarray(stamps_ns, dtype=np.int64)
    if s.shape[0] < 3:
        return None
    d = np.diff(s) * 1e-9
    pos = d[d > 0]
    if pos.size == 0:
        return None
    med = float(np.median(pos))
    return {
        "count": int(s.shape[0]),
        "rate_hz": 1.0 / med,
        "median_dt": med,
        "mean_dt": float(pos.mean()),
        "min_dt": float(pos.min()),
        "max_dt": float(pos.max()),
        "std_dt": float(pos.std()),
        "non_increasing": int((d <= 0).sum()),
    }


def _chain_links(model: RobotModel) -> set[str]:
    """Child links of the moving joints base → ee (from the shipped URDF, when it names them)."""
    try:
        from xsarm_twist.core.urdf import Urdf
        from xsarm_twist.resources import data_path

        urdf = Urdf.from_file(data_path("urdf", f"{model.name}.urdf"))
        return {j.child for j in urdf.chain(model.base_frame, model.ee_frame) if j.type != "fixed"}
    except (FileNotFoundError, ValueError):
        return set()


def tf_pose_stamps(rec, model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """(log times, stamps) [ns] of the /tf messages that move the arm's chain, one per message.

    A message counts when it carries a transform of a moving link of the chain base → ee (any
    transform when the links are unknown); its stamp is the newest such transform's.
    """
    links = _chain_links(model)
    logs, stamps = [], []
    for log, items in rec.tf:
        st = [it.stamp_ns for it in items if not links or it.child in links]
        if st:
            logs.append(int(log))
            stamps.append(max(st))
    return np.asarray(logs, dtype=np.int64), np.asarray(stamps, dtype=np.int64)


def classroom_window_factors(logs_ns: np.ndarray, stamps_ns: np.ndarray, period_s: float = CLASSROOM_PERIOD_S
                             ) -> dict | None:
    """What a fixed-period timer dividing by its nominal period does to the twist (pitfall 6).

    A timer every ``period_s`` of reception time takes the latest pose; the pose difference it
    forms spans the interval between the stamps of the two poses it got, but it divides by
    ``period_s``. The twist it reports is the true (average) twist times
    factor = (stamp_k − stamp_{k−1}) / period_s: 0 when no new pose arrived, 2 when it missed one.

    Returns:
        ``ticks``, ``min``, ``max``, ``median``, ``mean``, ``std`` of the factors, ``fraction_off``
        (|factor − 1| > 5 %), ``zero`` (ticks without a new pose); None with too few poses.
    """
    if logs_ns.shape[0] < 3:
        return None
    order = np.argsort(logs_ns, kind="stable")
    logs, stamps = logs_ns[order], stamps_ns[order]
    period_ns = int(round(period_s * 1e9))
    ticks = np.arange(logs[0], logs[-1] + 1, period_ns)
    idx = np.searchsorted(logs, ticks, side="right") - 1
    latest = np.maximum.accumulate(stamps)[idx]
    f = np.diff(latest) * 1e-9 / period_s
    if f.size < 2:
        return None
    return {
        "period_s": period_s,
        "ticks": int(f.size),
        "min": float(f.min()),
        "max": float(f.max()),
        "median": float(np.median(f)),
        "mean": float(f.mean()),
        "std": float(f.std()),
        "fraction_off": float(np.mean(np.abs(f - 1.0) > 0.05)),
        "zero": int(np.sum(f == 0.0)),
    }


def velocity_ramp(rec, model: RobotModel, min_speed: float = 0.1) -> dict | None:
    """How long the joints took to reach the first commanded velocity (the servo's ramp).

    Looks at the first dance phase: for the joint with the largest steady speed there (the median
    |q̇| over the phase's second half, reported velocities), the time from the first sample above
    5 % of it to the first at or above 95 %, scaled by 1/0.9 to the full 0 → 100 % of a linear ramp.

    Returns:
        ``joint``, ``phase``, ``steady_speed`` [rad/s], ``ramp_s`` [s]; None when the joint states
        carry no velocities, there are no phases, or nothing moved by ``min_speed`` [rad/s].
    """
    js = rec.joint_states
    if js.velocity is None or not rec.phases or len(js) < 5:
        return None
    phases = sorted(rec.phases)
    start = phases[0][0]
    end = phases[1][0] if len(phases) > 1 else int(js.log_ns[-1])
    best = None
    for name in model.joint_names:
        if name not in js.names:
            continue
        j = js.index(name)
        mask = (js.log_ns >= start) & (js.log_ns < end)
        t = js.stamps_ns[mask] * 1e-9
        v = np.abs(js.velocity[mask, j])
        if t.size < 5 or not np.all(np.isfinite(v)):
            continue
        steady = float(np.median(v[t >= t[0] + 0.5 * (t[-1] - t[0])]))
        if steady < min_speed or (best is not None and steady <= best[1]):
            continue
        above5 = np.nonzero(v > 0.05 * steady)[0]
        above95 = np.nonzero(v >= 0.95 * steady)[0]
        if above5.size == 0 or above95.size == 0:
            continue
        best = (name, steady, float(t[above95[0]] - t[above5[0]]) / 0.9)
    if best is None:
        return None
    return {"joint": best[0], "phase": phases[0][1], "steady_speed": best[1], "ramp_s": best[2]}


def stream_timing(rec, model: RobotModel) -> dict:
    """All timing facts of a recording (see the module docstring); missing streams give None."""
    js = rec.joint_states
    logs, stamps = tf_pose_stamps(rec, model)
    duration = rec.duration_s
    commands = rec.topics.get(contract.resolve_topic(contract.JOINT_GROUP_COMMAND, f"/{rec.robot}"), 0)
    return {
        "joint_states": stream_rate(js.stamps_ns) if len(js) else None,
        "tf": stream_rate(np.sort(stamps)) if stamps.size else None,
        "tf_reception": stream_rate(np.sort(logs)) if logs.size else None,
        "classroom_window": classroom_window_factors(logs, stamps),
        "commands_per_s": (commands / duration) if commands and duration > 0 else None,
        "velocity_ramp": velocity_ramp(rec, model),
        "duration_s": duration,
    }
