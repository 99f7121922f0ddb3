<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>xsarm_twist</name>
  <version>0.1.0</version>
  <description>
    Proves, live and on recordings, that the PincherX 100's space Jacobian predicts its end-effector
    twist: a twist monitor, a safe velocity-mode dance commander, an embedded PX100 simulator,
    MCAP recording, analysis and teaching tools.
  </description>
  <maintainer email="dev@example.com">xsarm_twist developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every dependency is imported by the package (tests/test_package_xml.py checks both ways). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>interbotix_xs_msgs</exec_depend>
  <!-- not imported: the recorder reads its .msg files for commands/joint_trajectory's schema -->
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-sympy</exec_depend>
  <exec_depend>python3-jinja2</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- pip-only keys of rosdep (rosdep install uses pip for them) -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>python3-websocket</test_depend>
  <test_depend>pinocchio</test_depend>
  <!-- the student-node and tf2 tests use the real tf2_ros (the venv has a stand-in, compat/tf2_ros) -->
  <test_depend>tf2_ros</test_depend>
  <test_depend>tf2_py</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
