# Mode config for position control of the PX100: the Interbotix default modes.
#
# Use it to go back to position control without touching the installed modes.yaml:
#   ros2 launch interbotix_xsarm_control xsarm_control.launch.py robot_model:=px100 \
#       mode_configs:=/abs/path/to/config/modes_position.yaml
#
# Keys that are left out take the driver's defaults: operating_mode position, profile_type velocity,
# profile_velocity 0, profile_acceleration 0, torque_enable true.

groups:
  arm:
    operating_mode: position    # commands are joint angles [rad]
    profile_type: time          # profile values are times in ms (what the Interbotix arm API assumes)
    profile_velocity: 2000      # every move takes 2 s from start to stop
    profile_acceleration: 300   # 0.3 s to speed up and 0.3 s to slow down (capped at half the move time)
    torque_enable: true

singles:
  gripper:
    operating_mode: pwm         # Goal_PWM, ±885 = ±100 %; the gripper API sends ±150…350
    torque_enable: true
