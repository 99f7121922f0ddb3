"""Pure-Python model of the PX100's servos and of the Interbotix configuration files (no ROS).

- :mod:`.dynamixel`: XL430-W250 register units and conversions (ticks, 0.229 rpm, profiles).
- :mod:`.servo`: :class:`ServoBank`, the operating-mode/profile model behind the simulated arm
  node, with the ``hardware``, ``interbotix-sim`` and ``ideal`` profiles.
- :mod:`.configs`: readers for Interbotix motor and mode configs, and the gripper geometry.
"""
