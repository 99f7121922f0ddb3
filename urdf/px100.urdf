<?xml version="1.0"?>
<!--
  PincherX 100 (px100), kinematic model for xsarm_twist.

  Written for this project from the published Interbotix joint table (their px100.urdf.xacro, read
  and re-derived): the same link and joint names, origins, axes and limits as the xacro-generated
  robot_description with robot_name:=px100 use_world_frame:=true, so TF frames and joint names match
  the real stack. Visual geometry is simple boxes and cylinders (no meshes); masses are the published
  link masses with small diagonal inertias (dynamics are not used by this project).

  Lengths in metres, angles in radians. Limits: waist +/-(pi - 1e-5); shoulder -111..107 deg;
  elbow -121..92 deg; wrist_angle -100..123 deg; velocity limits pi rad/s (fingers 1 m/s).
-->
<robot name="px100">
  <material name="interbotix_black"><color rgba="0.15 0.15 0.15 1.0"/></material>
  <material name="interbotix_grey"><color rgba="0.55 0.55 0.58 1.0"/></material>

  <link name="world"/>
  <joint name="fixed" type="fixed">
    <parent link="world"/>
    <child link="px100/base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="px100/base_link">
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><box size="0.10 0.10 0.04"/></geometry>
      <material name="interbotix_black"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.395887"/>
      <inertia ixx="0.0004" iyy="0.0004" izz="0.0006" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="waist" type="revolute">
    <parent link="px100/base_link"/>
    <child link="px100/shoulder_link"/>
    <origin xyz="0 0 0.05085" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141582653589793" upper="3.141582653589793" effort="1" velocity="3.141592653589793"/>
    <dynamics friction="0.1" damping="0.1"/>
  </joint>

  <link name="px100/shoulder_link">
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.04"/></geometry>
      <material name="interbotix_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.072587"/>
      <inertia ixx="2e-5" iyy="2e-5" izz="2e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="shoulder" type="revolute">
    <parent link="px100/shoulder_link"/>
    <child link="px100/upper_arm_link"/>
    <origin xyz="0 0 0.04225" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9373154697137058" upper="1.8675022996339325" effort="2" velocity="3.141592653589793"/>
    <dynamics friction="0.1" damping="0.1"/>
  </joint>

  <link name="px100/upper_arm_link">
    <visual>
      <origin xyz="0.0175 0 0.05" rpy="0 -0.3366 0"/>
      <geometry><box size="0.025 0.03 0.106"/></geometry>
      <material name="interbotix_black"/>
    </visual>
    <inertial>
      <origin xyz="0.0175 0 0.05" rpy="0 0 0"/>
      <mass value="0.082923"/>
      <inertia ixx="8e-5" iyy="8e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="px100/upper_arm_link"/>
    <child link="px100/forearm_link"/>
    <origin xyz="0.035 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.111848394913139" upper="1.6057029118347832" effort="2" velocity="3.141592653589793"/>
    <dynamics friction="0.1" damping="0.1"/>
  </joint>

  <link name="px100/forearm_link">
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.025 0.03 0.1"/></geometry>
      <material name="interbotix_grey"/>
    </visual>
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.073058"/>
      <inertia ixx="1e-5" iyy="7e-5" izz="7e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="wrist_angle" type="revolute">
    <parent link="px100/forearm_link"/>
    <child link="px100/gripper_link"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7453292519943295" upper="2.1467549799530254" effort="1" velocity="3.141592653589793"/>
    <dynamics friction="0.1" damping="0.1"/>
  </joint>

  <link name="px100/gripper_link">
    <visual>
      <origin xyz="0.03 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.035 0.045 0.06"/></geometry>
      <material name="interbotix_black"/>
    </visual>
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.069929"/>
      <inertia ixx="2e-5" iyy="3e-5" izz="3e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="ee_arm" type="fixed">
    <parent link="px100/gripper_link"/>
    <child link="px100/ee_arm_link"/>
    <origin xyz="0.063 0 0" rpy="0 0 0"/>
  </joint>

  <link name="px100/ee_arm_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-9" iyy="1e-9" izz="1e-9" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="gripper" type="continuous">
    <parent link="px100/ee_arm_link"/>
    <child link="px100/gripper_prop_link"/>
    <origin xyz="0.0055 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="1" velocity="3.141592653589793"/>
    <dynamics friction="0.1" damping="0.1"/>
  </joint>

  <link name="px100/gripper_prop_link">
    <visual>
      <geometry><box size="0.004 0.028 0.006"/></geometry>
      <material name="interbotix_grey"/>
    </visual>
    <inertial>
      <mass value="0.00434"/>
      <inertia ixx="1e-7" iyy="1e-7" izz="1e-7" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="gripper_bar" type="fixed">
    <parent link="px100/ee_arm_link"/>
    <child link="px100/gripper_bar_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="px100/gripper_bar_link">
    <visual>
      <origin xyz="0.0115 0 0" rpy="0 0 0"/>
      <geometry><box size="0.023 0.08 0.015"/></geometry>
      <material name="interbotix_black"/>
    </visual>
    <inertial>
      <origin xyz="0.0115 0 0" rpy="0 0 0"/>
      <mass value="0.034199"/>
      <inertia ixx="2e-5" iyy="2e-6" izz="2e-5" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="ee_bar" type="fixed">
    <parent link="px100/gripper_bar_link"/>
    <child link="px100/fingers_link"/>
    <origin xyz="0.023 0 0" rpy="0 0 0"/>
  </joint>

  <link name="px100/fingers_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-9" iyy="1e-9" izz="1e-9" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="left_finger" type="prismatic">
    <parent link="px100/fingers_link"/>
    <child link="px100/left_finger_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.015" upper="0.037" effort="5" velocity="1"/>
    <dynamics friction="0.1" damping="0.1"/>
  </joint>

  <link name="px100/left_finger_link">
    <visual>
      <origin xyz="0.0135 0.005 0" rpy="0 0 0"/>
      <geometry><box size="0.027 0.01 0.015"/></geometry>
      <material name="interbotix_grey"/>
    </visual>
    <inertial>
      <origin xyz="0.0135 0.005 0" rpy="0 0 0"/>
      <mass value="0.016246"/>
      <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="right_finger" type="prismatic">
    <parent link="px100/fingers_link"/>
    <child link="px100/right_finger_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.037" upper="-0.015" effort="5" velocity="1"/>
    <dynamics friction="0.1" damping="0.1"/>
    <mimic joint="left_finger" multiplier="-1" offset="0"/>
  </joint>

  <link name="px100/right_finger_link">
    <visual>
      <origin xyz="0.0135 -0.005 0" rpy="0 0 0"/>
      <geometry><box size="0.027 0.01 0.015"/></geometry>
      <material name="interbotix_grey"/>
    </visual>
    <inertial>
      <origin xyz="0.0135 -0.005 0" rpy="0 0 0"/>
      <mass value="0.016246"/>
      <inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="ee_gripper" type="fixed">
    <parent link="px100/fingers_link"/>
    <child link="px100/ee_gripper_link"/>
    <origin xyz="0.027575 0 0" rpy="0 0 0"/>
  </joint>

  <link name="px100/ee_gripper_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-9" iyy="1e-9" izz="1e-9" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
</robot>
