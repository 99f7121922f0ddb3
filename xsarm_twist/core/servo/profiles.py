"""Behaviour profiles of the servo model: how faithful to which original it is.

A :class:`SimProfile` is a frozen record of switches (publish rate, ramp, quantisation, limits,
integration mode, latency and jitter); :data:`PROFILES` holds the three named ones (``hardware``,
``interbotix-sim``, ``ideal``; :mod:`xsarm_twist.core.servo.bank` describes what each means) and
:func:`get_profile` returns one with some fields replaced. ``nominal_integration`` chooses the
integration engine (:func:`xsarm_twist.core.servo.engines.make_engine`).

Example:
    >>> get_profile("interbotix-sim").rate_hz, get_profile("ideal", rate_hz=50.0).rate_hz
    (30.0, 50.0)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from xsarm_twist.core import contract

__all__ = ["SimProfile", "PROFILES", "get_profile"]


@dataclass(frozen=True)
class SimProfile:
    """How the model behaves; :mod:`xsarm_twist.core.servo.bank` describes the three named profiles.

    Attributes:
        name: ``hardware``, ``interbotix-sim``, ``ideal`` or a name of your own.
        rate_hz: Joint-state publish rate [Hz]; also the tick rate of ``nominal_integration``.
        report_velocity: Fill ``JointReading.velocities`` (else None, like ``xs_sdk_sim.py``).
        report_effort: Fill ``JointReading.efforts`` (zeros: there is no load model).
        ramp: Honour Profile_Acceleration in velocity mode.
        quantize: 4096-tick positions, 0.229 rpm velocities, Goal_Velocity truncated toward zero,
            integer Goal_PWM.
        enforce_limits: Mechanical stops at the URDF limits (clamp, zero velocity, StopEvent).
        clamp_velocity: Goal_Velocity limited to Velocity_Limit 131 counts, Goal_PWM to 885.
        nominal_integration: Emulate ``xs_sdk_sim.py``: every :meth:`~xsarm_twist.core.servo.bank.ServoBank.step` is one tick
            of exactly ``1/rate_hz`` of motion whatever its ``dt``, plus that node's quirks
            (waypoint moves, torque without effect, stored velocity → position target).
        read_latency_s: Bus read latency [s] added to the stamp.
        stamp_jitter_s: Standard deviation [s] of Gaussian stamp jitter, clipped to ±3σ, seeded.
        substep_s: Largest internal integration step [s], > 0. Motion is integrated in closed form
            and stop contacts are located exactly, so no result depends on it.
        seed: Seed of the jitter generator.
        supports_current_modes: Accept ``current`` and ``current_based_position`` (False for the
            XL430-W250 in ``hardware``).
    """

    name: str
    rate_hz: float
    report_velocity: bool
    report_effort: bool
    ramp: bool
    quantize: bool
    enforce_limits: bool
    clamp_velocity: bool
    nominal_integration: bool
    read_latency_s: float
    stamp_jitter_s: float
    substep_s: float
    seed: int = 0
    supports_current_modes: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"SimProfile.name must be a non-empty string, got {self.name!r}")
        checks = (
            ("rate_hz", self.rate_hz, lambda x: x > 0),
            ("read_latency_s", self.read_latency_s, lambda x: x >= 0),
            ("stamp_jitter_s", self.stamp_jitter_s, lambda x: x >= 0),
            ("substep_s", self.substep_s, lambda x: x > 0),
        )
        for field_name, value, ok in checks:
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
                raise ValueError(f"SimProfile.{field_name} out of range: {value!r}")


_HARDWARE, _INTERBOTIX_SIM, _IDEAL = contract.PROFILE_NAMES
PROFILES: dict[str, SimProfile] = {
    _HARDWARE: SimProfile(
        name=_HARDWARE,
        rate_hz=100.0,
        report_velocity=True,
        report_effort=True,
        ramp=True,
        quantize=True,
        enforce_limits=True,
        clamp_velocity=True,
        nominal_integration=False,
        read_latency_s=0.002,
        stamp_jitter_s=0.0002,
        substep_s=0.001,
        supports_current_modes=False,
    ),
    _INTERBOTIX_SIM: SimProfile(
        name=_INTERBOTIX_SIM,
        rate_hz=30.0,
        report_velocity=False,
        report_effort=False,
        ramp=False,
        quantize=False,
        enforce_limits=False,
        clamp_velocity=False,
        nominal_integration=True,
        read_latency_s=0.0,
        stamp_jitter_s=0.0,
        substep_s=1.0 / 30.0,
    ),
    _IDEAL: SimProfile(
        name=_IDEAL,
        rate_hz=100.0,
        report_velocity=True,
        report_effort=False,
        ramp=False,
        quantize=False,
        enforce_limits=True,
        clamp_velocity=False,
        nominal_integration=False,
        read_latency_s=0.0,
        stamp_jitter_s=0.0,
        substep_s=0.001,
    ),
}
"""The named profiles: ``hardware``, ``interbotix-sim``, ``ideal``."""


def get_profile(name: str, **overrides) -> SimProfile:
    """Return a named profile, optionally with some fields replaced.

    Args:
        name: ``hardware``, ``interbotix-sim`` or ``ideal``.
        **overrides: SimProfile fields to change, e.g. ``rate_hz=50.0, stamp_jitter_s=0.0``.

    Raises:
        ValueError: unknown profile name or field (the message lists the valid ones), or an
            out-of-range value.

    Example:
        >>> get_profile("hardware", read_latency_s=0.005).read_latency_s
        0.005
    """
    if name not in PROFILES:
        raise ValueError(f"unknown simulation profile {name!r}; valid profiles: {sorted(PROFILES)}")
    valid = [f.name for f in dataclasses.fields(SimProfile)]
    unknown = sorted(set(overrides) - set(valid))
    if unknown:
        raise ValueError(f"unknown SimProfile field(s) {unknown}; valid fields: {valid}")
    return dataclasses.replace(PROFILES[name], **overrides)
