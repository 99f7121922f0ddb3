# Mode config for velocity control of the PX100 arm: the file the course handout asks you to write.
#
# Do not edit the installed interbotix_xsarm_control/config/modes.yaml; pass this file instead
# (the path must be absolute):
#   ros2 launch interbotix_xsarm_control xsarm_control.launch.py robot_model:=px100 \
#       mode_configs:=/abs/path/to/config/modes_velocity.yaml            # real arm
#   ... the same with use_sim:=true                                      # Interbotix simulator
# xsarm_twist's simulator reads it with xsarm_twist.sim.configs.load_mode_config.
#
# Keys that are left out take the driver's defaults: operating_mode position, profile_type velocity,
# profile_velocity 0, profile_acceleration 0, torque_enable true.

groups:
  arm:                          # waist, shoulder, elbow, wrist_angle (the "arm" group of px100.yaml)
    # commands/joint_group values are joint velocities [rad/s]; the driver writes
    # Goal_Velocity = trunc(cmd / 0.0239808), so |cmd| < 0.024 rad/s does not move the joint, and
    # the last goal stays in force until you send another one (send zeros before you stop).
    operating_mode: velocity
    # time profile: Profile_Acceleration is a ramp time in ms (Drive_Mode bit 2 set).
    profile_type: time
    # Profile_Velocity is the move time of a position-mode move [ms]; velocity mode ignores it.
    profile_velocity: 2000
    # each change of goal velocity is ramped linearly over 300 ms: the measured joint velocity lags
    # the command by up to 0.3 s.
    profile_acceleration: 300
    torque_enable: true

singles:
  gripper:
    # PWM mode: the command is Goal_PWM (0.113 % steps, ±885); the Interbotix gripper API uses
    # ±150…350 (positive opens). Mode names are case-insensitive (the handout writes PWM).
    operating_mode: pwm
    torque_enable: true
