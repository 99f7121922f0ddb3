cmake_minimum_required(VERSION 3.16)
project(interbotix_xs_msgs C CXX)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(trajectory_msgs REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/JointGroupCommand.msg"
  "msg/JointSingleCommand.msg"
  "msg/JointTrajectoryCommand.msg"
  "srv/MotorGains.srv"
  "srv/OperatingModes.srv"
  "srv/Reboot.srv"
  "srv/RegisterValues.srv"
  "srv/RobotInfo.srv"
  "srv/TorqueEnable.srv"
  DEPENDENCIES trajectory_msgs)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
