"""Where the PX100 loses mobility: manipulability over the (shoulder, elbow) plane, and the dances.

For a waist + planar 3R arm, J_s loses rank only when the shoulder, elbow and wrist axes lie in
one plane (the straight arm): the waist column is the only one with an ω_z part, and the three
parallel planar columns are dependent exactly when their axes are coplanar, which depends on the
elbow angle alone: q3 = q3_singular = −atan2(0.1, 0.035) ≈ −1.2341 rad for the PX100 (and
q3_singular + π, outside the elbow's limits). Yoshikawa's measure √det(J_bᵀJ_b) does not depend
on the waist, so a map over (shoulder, elbow) at a fixed wrist angle shows all of it.

Each dance in ``dances/`` is checked from the sleep pose by the commander's own pre-flight check
(:func:`~xsarm_twist.core.dance.check_dance_on_arm`, through xs_sdk's default servo ramp), and
its closest approach to the singular set and the check's verdict are reported: the map cannot
disagree with ``xsarm-twist dance --check`` or with the commander.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xsarm_twist.core.dance import default_servo
from xsarm_twist.core.kinematics import elbow_singular_angle, manipulability
from xsarm_twist.core.model import SLEEP_POSITIONS, RobotModel
from xsarm_twist.core.safety import ServoRamp

#: The servo ramp ``dance --check`` assumes, and the commander reads from the simulated arm.
COMMANDER_SERVO = default_servo()

__all__ = ["ManipulabilityMap", "DancePass", "manipulability_map", "singular_elbow_angles", "dance_passes"]


@dataclass(frozen=True)
class ManipulabilityMap:
    """Yoshikawa manipulability on a (shoulder, elbow) grid at one wrist angle.

    Attributes:
        shoulder: Grid [rad], shape (nx,), from the shoulder's lower to its upper limit.
        elbow: Grid [rad], shape (ny,), likewise.
        yoshikawa: Values, shape (ny, nx) (row = elbow).
        wrist: The wrist angle [rad].
        waist: The waist angle [rad] (the measure does not depend on it).
    """

    shoulder: np.ndarray
    elbow: np.ndarray
    yoshikawa: np.ndarray
    wrist: float
    waist: float = 0.0


@dataclass(frozen=True)
class DancePass:
    """How close one dance comes to the straight-arm singularity.

    Attributes:
        name: Dance name.
        file: Its file.
        min_distance: Smallest straight-arm distance |q3 − q3_singular| [rad].
        t: When [s since the dance started].
        segment: The segment active then.
        q: Joint positions then [rad], model order.
        accepted: The pre-flight check's verdict (False: the commander refuses the dance).
        violations: The check's violations, one sentence each (empty if accepted).
        min_yoshikawa: Smallest Yoshikawa measure along the prediction.
        t_min_yoshikawa: When [s].
        shoulder, elbow: The predicted path in the (shoulder, elbow) plane [rad].
    """

    name: str
    file: str
    min_distance: float
    t: float
    segment: str
    q: np.ndarray
    accepted: bool
    violations: tuple[str, ...]
    min_yoshikawa: float
    t_min_yoshikawa: float
    shoulder: np.ndarray
    elbow: np.ndarray


def singular_elbow_angles(model: RobotModel) -> list[float]:
    """Elbow angles [rad] of the straight-arm singularity inside the elbow's limits."""
    q3s = elbow_singular_angle(model)
    j = model.index_of("elbow") if "elbow" in model.joint_names else 2
    lo, hi = float(model.lower[j]), float(model.upper[j])
    out = []
    for k in range(-2, 3):
        for base in (q3s, q3s + math.pi):
            a = base + 2.0 * math.pi * k
            if lo <= a <= hi and all(abs(a - b) > 1e-12 for b in out):
                out.append(a)
    return sorted(out)


def manipulability_map(model: RobotModel, wrist: float = 0.0, n: int = 161, waist: float = 0.0) -> ManipulabilityMap:
    """Yoshikawa manipulability over the shoulder and elbow limits at a fixed wrist angle.

    Args:
        model: A waist + planar 3R model (PX100), joints waist, shoulder, elbow, wrist_angle.
        wrist: Wrist angle [rad].
        n: Grid points per axis (≥ 2).
        waist: Waist angle [rad]; no effect on the measure.
    """
    if n < 2:
        raise ValueError(f"n must be >= 2, got {n}")
    if not math.isfinite(wrist):
        raise ValueError(f"wrist must be finite [rad], got {wrist}")
    i_sh, i_el, i_wr = (model.index_of(nm) for nm in ("shoulder", "elbow", "wrist_angle"))
    sh = np.linspace(model.lower[i_sh], model.upper[i_sh], n)
    el = np.linspace(model.lower[i_el], model.upper[i_el], n)
    S, E = np.meshgrid(sh, el)  # rows = elbow
    q = np.zeros(S.shape + (model.n,))
    q[..., model.index_of("waist")] = waist
    q[..., i_sh] = S
    q[..., i_el] = E
    q[..., i_wr] = wrist
    y = np.asarray(manipulability(model, q).yoshikawa)
    return ManipulabilityMap(sh, el, y, float(wrist), float(waist))


def dance_passes(model: RobotModel, files: Sequence[str | Path], q0: Sequence[float] = SLEEP_POSITIONS,
                 dt: float = 0.002, servo: ServoRamp | None = COMMANDER_SERVO) -> list[DancePass]:
    """Check each dance from ``q0`` as the commander does and find its closest approach to the straight arm.

    Args:
        model: The robot.
        files: Dance files.
        q0: Start positions [rad], model order (default: the sleep pose).
        dt: Prediction step [s].
        servo: The arm's servo ramp (default: :func:`~xsarm_twist.core.dance.default_servo`, as
            ``dance --check`` assumes); None: servos that follow each command at once (the
            closest approaches the dance files' headers quote).

    Raises:
        DanceError: a file is not a valid dance.
    """
    from xsarm_twist.core.dance import check_dance_on_arm, load_dance

    out = []
    for f in files:
        dance = load_dance(f, joint_names=model.joint_names)
        verdict = check_dance_on_arm(dance, model, np.asarray(q0, dtype=float), servo=servo, dt=dt)
        pred, closest = verdict.prediction, verdict.closest_straight_arm
        q = pred.q
        y = np.asarray(manipulability(model, q).yoshikawa)
        ky = int(np.argmin(y))
        out.append(DancePass(dance.name, str(f), closest.distance, closest.t, pred.segment_name(closest.segment_index),
                             closest.q, verdict.accepted, tuple(v.message for v in verdict.violations),
                             float(y[ky]), float(pred.t[ky]),
                             q[:, model.index_of("shoulder")].copy(), q[:, model.index_of("elbow")].copy()))
    return out
