"""Readers for the Interbotix configuration files and the gripper geometry (no ROS).

- :mod:`.configs`: readers for Interbotix motor and mode configs, and the gripper geometry.

The servo model the simulated arm drives is :mod:`xsarm_twist.core.servo`.
"""
