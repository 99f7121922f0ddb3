# Motor config of the PincherX 100 (PX100), in the Interbotix xs_sdk format.
#
# Written from the published description of the Interbotix px100 motor config (interbotix_xsarm_control);
# the values are the ones the Interbotix stack uses, so this file can be passed to the real driver:
#   ros2 launch interbotix_xsarm_control xsarm_control.launch.py robot_model:=px100 \
#       motor_configs:=/abs/path/to/config/px100.yaml
# xsarm_twist's own simulator reads it with xsarm_twist.sim.configs.load_motor_config.

# Serial port of the U2D2 adapter (the Interbotix udev rule creates this name).
port: /dev/ttyDXL

# Joint order of the joint-state message and of the implicit group "all".
joint_order: [waist, shoulder, elbow, wrist_angle, gripper]

# Sleep pose [rad], one per joint_order entry; the simulators also start here.
sleep_positions: [0, -1.88, 1.5, 0.8, 0]

joint_state_publisher:
  update_rate: 100            # [Hz] one bus read of position/velocity/load per tick
  publish_states: true
  topic_name: joint_states    # relative: /px100/joint_states under the robot namespace

# Groups for commands/joint_group; "all" (= joint_order) always exists and is not listed.
groups:
  arm: [waist, shoulder, elbow, wrist_angle]

# The gripper servo turns a horn that pushes two fingers; finger position from the angle θ:
#   d = horn_radius·sin θ + sqrt(arm_length² − (horn_radius·cos θ)²)   (0.019494 m at θ = 0)
grippers:
  gripper:
    horn_radius: 0.014        # [m]
    arm_length: 0.024         # [m]
    left_finger: left_finger
    right_finger: right_finger

# The PX100 has no motors that mirror another (shadows) or share a joint (sisters).
shadows: {}
sisters: {}

# EEPROM registers written at startup when load_configs is true (torque must be off to write them).
#   Baud_Rate 3          = 1 Mbps
#   Return_Delay_Time 0  = answer at once
#   Drive_Mode           0 normal, 1 reversed direction; the driver adds 4 at run time for time profiles
#   Velocity_Limit 131   = 131 × 0.229 rpm = 3.1415 rad/s; also bounds Goal_Velocity in velocity mode
#   Min/Max_Position_Limit [ticks], rad = (ticks − 2048)·π/2048; enforced by the servo only in
#                        single-turn position mode, never in velocity mode
#   Secondary_ID 255     = none
motors:
  waist:
    ID: 1
    Baud_Rate: 3
    Return_Delay_Time: 0
    Drive_Mode: 0
    Velocity_Limit: 131
    Min_Position_Limit: 0       # −π
    Max_Position_Limit: 4095    # +π
    Secondary_ID: 255
  shoulder:
    ID: 2
    Baud_Rate: 3
    Return_Delay_Time: 0
    Drive_Mode: 1
    Velocity_Limit: 131
    Min_Position_Limit: 784     # −1.9390 rad (−111.1°)
    Max_Position_Limit: 3265    # +1.8669 rad (+107.0°)
    Secondary_ID: 255
  elbow:
    ID: 3
    Baud_Rate: 3
    Return_Delay_Time: 0
    Drive_Mode: 1
    Velocity_Limit: 131
    Min_Position_Limit: 671     # −2.1123 rad (−121.0°)
    Max_Position_Limit: 3094    # +1.6045 rad (+91.9°)
    Secondary_ID: 255
  wrist_angle:
    ID: 4
    Baud_Rate: 3
    Return_Delay_Time: 0
    Drive_Mode: 1
    Velocity_Limit: 131
    Min_Position_Limit: 910     # −1.7457 rad (−100.0°)
    Max_Position_Limit: 3447    # +2.1460 rad (+123.0°)
    Secondary_ID: 255
  gripper:
    ID: 5
    Baud_Rate: 3
    Return_Delay_Time: 0
    Drive_Mode: 0
    Velocity_Limit: 131
    Min_Position_Limit: 0
    Max_Position_Limit: 4095
    Secondary_ID: 255
