"""The behaviour profiles (xsarm_twist.core.servo.profiles): the named ones, overrides, bad values."""

from __future__ import annotations

import dataclasses
import math

import pytest

from xsarm_twist.core.servo.profiles import PROFILES, SimProfile, get_profile


def test_named_profiles():
    assert set(PROFILES) == {"hardware", "interbotix-sim", "ideal"}
    hw, sim, ideal = PROFILES["hardware"], PROFILES["interbotix-sim"], PROFILES["ideal"]
    assert (hw.rate_hz, hw.report_velocity, hw.ramp, hw.quantize, hw.enforce_limits, hw.clamp_velocity) == (
        100.0, True, True, True, True, True,
    )
    assert hw.read_latency_s == 0.002 and hw.stamp_jitter_s == 0.0002 and not hw.nominal_integration
    assert not hw.supports_current_modes
    assert (sim.rate_hz, sim.report_velocity, sim.ramp, sim.quantize, sim.enforce_limits) == (
        30.0, False, False, False, False,
    )
    assert sim.nominal_integration and sim.read_latency_s == 0.0
    assert ideal.report_velocity and not ideal.ramp and not ideal.quantize and not ideal.nominal_integration
    assert ideal.rate_hz == 100.0


def test_get_profile_overrides_and_errors():
    p = get_profile("ideal", rate_hz=250.0)
    assert p.rate_hz == 250.0 and p.name == "ideal" and PROFILES["ideal"].rate_hz == 100.0
    with pytest.raises(ValueError, match=r"valid profiles: \['hardware', 'ideal', 'interbotix-sim'\]"):
        get_profile("gazebo")
    with pytest.raises(ValueError, match="valid fields"):
        get_profile("ideal", rate=50.0)
    for field, bad in (("rate_hz", 0.0), ("rate_hz", math.nan), ("stamp_jitter_s", -1e-3), ("substep_s", 0.0)):
        with pytest.raises(ValueError, match=field):
            get_profile("hardware", **{field: bad})


def test_profiles_are_frozen_and_get_profile_returns_a_copy():
    p = get_profile("hardware", rate_hz=50.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.rate_hz = 10.0  # type: ignore[misc]
    assert PROFILES["hardware"].rate_hz == 100.0
    assert get_profile("hardware") == PROFILES["hardware"]


@pytest.mark.parametrize("bad", [True, "100", math.inf])
def test_sim_profile_rejects_non_numbers(bad):
    with pytest.raises(ValueError, match="rate_hz"):
        dataclasses.replace(PROFILES["ideal"], rate_hz=bad)
    with pytest.raises(ValueError, match="name"):
        SimProfile(**{**dataclasses.asdict(PROFILES["ideal"]), "name": ""})
