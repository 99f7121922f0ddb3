"""The XL430-W250's Present_Load register and the effort xs_sdk makes of it.

=====================  ==========================================  =============================
quantity               unit                                        source
=====================  ==========================================  =============================
Present_Load (126)     0.1 % of the stall torque, −1000 … 1000     ROBOTIS e-Manual, XL430-W250
stall torque           1.4 N·m at 11.1 V                           e-Manual (the 11.1 V figures,
                                                                   as the speed model uses)
joint_states effort    Present_Load × 2.69                         the Interbotix driver
=====================  ==========================================  =============================

The Interbotix driver reads Present_Current where a servo has it and Present_Load otherwise (the
XL430 has no current sensor), and converts the value with dynamixel-workbench's
``convertValue2Current`` for every model but the XL-320: raw × 2.69 [mA per count]. So on a PX100
``joint_states.effort`` is the load register times 2.69, in units the message calls mA although it
is a share of the stall torque: 1000 counts (the stall torque) read as 2690.

Sign: a positive load is a torque in the joint's positive direction (the servos of joints that
run reversed, Drive_Mode bit 0, report position and load reversed alike).

Example:
    >>> int(load_raw(0.7)), float(driver_effort(load_raw(0.7)))
    (500, 1345.0)
"""

from __future__ import annotations

import numpy as np

__all__ = ["STALL_TORQUE_NM", "LOAD_LIMIT_RAW", "EFFORT_PER_LOAD_COUNT", "load_raw", "driver_effort"]

STALL_TORQUE_NM = 1.4
"""XL430-W250 stall torque at 11.1 V [N·m]: 1000 Present_Load counts."""

LOAD_LIMIT_RAW = 1000
"""Largest |Present_Load| [0.1 % counts]."""

EFFORT_PER_LOAD_COUNT = 2.69
"""dynamixel-workbench's current unit [mA per count], which xs_sdk applies to Present_Load."""


def load_raw(torque_nm) -> np.ndarray:
    """Present_Load counts for a motor torque [N·m]: 0.1 % of the stall torque, rounded, clipped to ±1000.

    Raises:
        ValueError: A torque that is not finite.
    """
    tau = np.asarray(torque_nm, dtype=np.float64)
    if not np.all(np.isfinite(tau)):
        raise ValueError(f"torque must be finite [N·m], got {tau.tolist()}")
    raw = np.rint(tau / STALL_TORQUE_NM * LOAD_LIMIT_RAW)
    return np.clip(raw, -LOAD_LIMIT_RAW, LOAD_LIMIT_RAW).astype(np.int64)


def driver_effort(raw) -> np.ndarray:
    """The ``joint_states`` effort xs_sdk reports for Present_Load counts ``raw`` (× 2.69)."""
    return np.asarray(raw, dtype=np.float64) * EFFORT_PER_LOAD_COUNT
