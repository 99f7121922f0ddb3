"""The predicted-clearance table that a shipped dance file states in its header.

:func:`clearance_header` predicts a dance from a start pose exactly as the shipped dances'
headers were computed (:func:`~xsarm_twist.core.dance.prediction.predict_trajectory`, dt = 2 ms,
no servo ramp, the commander's own control law for twist segments, and a second prediction with
xs_sdk's 300 ms time profile and goal truncation) and returns the table's lines, each starting with
``#   ``, ready to paste into a dance file. ``tests/core/dance/test_dance.py`` reads the numbers
back from every shipped file and compares them with the predictor, so a header cannot drift from
the dance it describes.

Units: rad, rad/s, s, m (heights), mm (path errors).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from xsarm_twist.core.dance.model import Dance
from xsarm_twist.core.dance.prediction import Prediction, predict_trajectory

__all__ = ["clearance_header", "twist_segment_errors"]


def twist_segment_errors(prediction: Prediction) -> dict[str, tuple[float, float]]:
    """Largest predicted path error per twist segment.

    Args:
        prediction: A prediction whose dance has twist segments.

    Returns:
        ``{segment name: (largest |p_ref − p| [m], largest |θ_ref − θ| [rad])}`` over the
        segment's ticks, in segment order; empty for a dance without twist segments.
    """
    out: dict[str, list[float]] = {}
    for tick in prediction.twist_ticks:
        name = prediction.segment_name(tick.segment_index)
        worst = out.setdefault(name, [0.0, 0.0])
        worst[0] = max(worst[0], tick.twist.position_error_m)
        worst[1] = max(worst[1], abs(tick.twist.pitch_error_rad))
    return {name: (a, b) for name, (a, b) in out.items()}


def clearance_header(dance: Dance, model: Any, q0: Any, dt: float = 0.002) -> str:
    """Return the header table of predicted clearances of ``dance`` from ``q0``.

    Lines (each prefixed ``#   ``): per joint the smallest distance to its lower and upper limit
    with the time; the closest approach to the straight-arm singularity (elbow = −atan2(0.1,
    0.035) on the PX100) with its segment; the peak |command| per joint against the velocity
    limit; the same singularity distance and the smallest limit clearance with xs_sdk's 300 ms time
    profile and goal truncation; the end pose; the lowest and highest gripper point above
    ``base_link``; and for each twist segment its largest path and pitch error, without servo
    ramp and with xs_sdk's.

    Args:
        dance: The dance (its joints a subset of ``model.joint_names``).
        model: The robot model (limits, velocity limits, geometry), e.g. ``px100_model()``.
        q0: Start pose [rad], shape (n,), in ``model.joint_names`` order.
        dt: Largest prediction step [s].

    Raises:
        ValueError, DanceError: as :func:`predict_trajectory`.

    Example (the waist turns by 0.5 rad in 1 s):
        >>> from xsarm_twist.core.dance import parse_dance
        >>> from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
        >>> d = parse_dance({"joints": ["waist"], "segments": [{"duration": 1,
        ...                  "velocity": ["0.5*(1 - cos(2*pi*s))"]}]})
        >>> lines = clearance_header(d, px100_model(), SLEEP_POSITIONS).splitlines()
        >>> print(lines[1]); print(lines[8])
        #   waist           3.1416 at t =  0.000 s     2.6416 at t =  1.000 s
        #   end pose: [0.5000, -1.8800, 1.5000, 0.8000] rad
    """
    from xsarm_twist.core.dance.checks import check_dance_on_arm, default_servo
    from xsarm_twist.core.kinematics import straight_arm_distance
    from xsarm_twist.core.resolved_rate import task_pose

    names = tuple(model.joint_names)
    d = dance.reordered(names)
    lower = np.asarray(model.lower, dtype=float)
    upper = np.asarray(model.upper, dtype=float)
    vmax = np.asarray(model.velocity_limits, dtype=float)
    twist_model = model if d.has_twist else None
    plain = predict_trajectory(d, q0, lower, upper, vmax, dt=dt, model=twist_model)
    verdict = check_dance_on_arm(d, model, q0, servo=default_servo(), dt=dt)
    servo = verdict.prediction

    def measure(q: np.ndarray) -> float:
        return float(straight_arm_distance(q, model))

    singular = -float(np.arctan2(0.1, 0.035))
    lines = ["clearance [rad]   to lower limit            to upper limit"]
    for name, (lo, hi) in plain.limit_clearance().items():
        lines.append(f"{name:<15} {lo.distance:.4f} at t = {lo.t:6.3f} s     {hi.distance:.4f} at t = {hi.t:6.3f} s")
    a = plain.measure_approach(measure)
    crossed = bool(np.any(plain.q[:, names.index("elbow")] < singular)) if "elbow" in names else False
    lines.append(f"straight-arm singularity (elbow = {singular:.4f} rad): closest {a.distance:.4f} rad at "
                 f"t = {a.t:.3f} s ({plain.segment_name(a.segment_index)}), "
                 f"{'crossed' if crossed else 'never crossed'}")
    peak = np.max(np.abs(plain.qdot_cmd), axis=0)
    lines.append("peak |command| [rad/s]: " + ", ".join(f"{n} {p:.3f}" for n, p in zip(names, peak))
                 + f" (limit {math.floor(1e4 * float(vmax.min())) / 1e4:.4f})")  # rounded down
    # with the servo: the closest over the prediction and its variant without truncation (the check's)
    s_clear = min(min(lo.distance, hi.distance) for p in (servo, *servo.variants)
                  for lo, hi in p.limit_clearance().values())
    lines.append(f"with xs_sdk's 300 ms time profile and goal truncation: singularity "
                 f"{verdict.closest_straight_arm.distance:.4f} rad, smallest limit clearance {s_clear:.4f} rad")
    lines.append("end pose: [" + ", ".join(f"{v:.4f}" for v in plain.end_q + 0.0) + "] rad")
    heights = np.array([task_pose(model, q)[2] for q in plain.q])
    lines.append(f"gripper (ee_gripper_link) height: lowest {heights.min():.3f} m, highest {heights.max():.3f} m "
                 "above base_link")
    for label, p in (("no ramp", plain), ("xs_sdk servo", servo)):
        for name, (err_m, err_rad) in twist_segment_errors(p).items():
            lines.append(f"{name} path error ({label}): largest {1e3 * err_m:.3f} mm, pitch {err_rad:.4f} rad")
    return "\n".join("#   " + line for line in lines)
