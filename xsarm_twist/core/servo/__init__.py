"""Pure-Python model of the PX100's servos (no ROS): what the arm node simulates and the dance
prediction integrates.

- :mod:`.dynamixel`: XL430-W250 register units and conversions (ticks, 0.229 rpm, profiles),
  and the control table.
- :mod:`.profiles`: :class:`SimProfile` and the ``hardware``, ``interbotix-sim`` and ``ideal``
  profiles.
- :mod:`.motion`: the closed-form motion planner (constant-acceleration pieces, ramps,
  trapezoids, stop contacts).
- :mod:`.servo_state`: one servo's registers and goals, and the value types (JointSpec,
  JointReading, StopEvent).
- :mod:`.engines`: one integration engine per mode, exact (``hardware``, ``ideal``) and
  ``xs_sdk_sim.py``-like nominal (``interbotix-sim``).
- :mod:`.bank`: :class:`ServoBank`, the operating-mode/profile model behind the simulated arm
  node (it checks input and delegates to its engine); re-exports the public names above.
"""
