"""Present_Load counts and xs_sdk's effort for the XL430-W250."""

from __future__ import annotations

import numpy as np
import pytest

from xsarm_twist.sim.load import driver_effort, load_raw


def test_units_and_limits():
    # 0.1 % of the 1.4 N·m stall torque per count; xs_sdk multiplies by dynamixel-workbench's 2.69
    np.testing.assert_array_equal(load_raw([0.0, 1.4, -0.7, 0.0014, 5.0, -5.0]), [0, 1000, -500, 1, 1000, -1000])
    assert driver_effort(1000) == pytest.approx(2690.0)
    with pytest.raises(ValueError, match="torque must be finite"):
        load_raw([np.inf])
