"""Twist monitor (+ optional dance commander) for a ROS 2 Humble workspace with the Interbotix stack.

Start the arm first, in velocity mode with our mode config (real arm, or use_sim:=true):

    ros2 launch interbotix_xsarm_control xsarm_control.launch.py robot_model:=px100 \
        mode_configs:=$(ros2 pkg prefix xsarm_twist)/share/xsarm_twist/config/modes_velocity.yaml

then:

    ros2 launch xsarm_twist twist.launch.py                      # monitor only
    ros2 launch xsarm_twist twist.launch.py dance:=true          # monitor + handout dance
    ros2 launch xsarm_twist twist.launch.py dance:=true dance_file:=/abs/path/wave.yaml estimator:=classroom_timer

Several arms: one launch per arm, each pushed into the arm's namespace (the monitor then uses
/arm1/joint_states and publishes /arm1/end_eff_vel, /arm1/vel_err, /arm1/twist/*):

    ros2 launch xsarm_twist twist.launch.py robot_name:=arm1 namespace:=arm1
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from xsarm_twist.core.comparison import DEFAULT_QDOT_SOURCE, QDOT_SOURCES


def generate_launch_description():
    args = [
        DeclareLaunchArgument("robot_name", default_value="px100"),
        DeclareLaunchArgument("estimator", default_value="log_midpoint",
                              description="log_midpoint | midpoint_inverse | central | classroom | classroom_timer"),
        DeclareLaunchArgument("qdot_source", default_value=DEFAULT_QDOT_SOURCE, description=" | ".join(QDOT_SOURCES)),
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of the nodes; empty: the root, with the arm under /<robot_name>"),
        DeclareLaunchArgument("dance", default_value="false", description="also start the dance commander"),
        DeclareLaunchArgument("dance_file",
                              default_value=PathJoinSubstitution([FindPackageShare("xsarm_twist"), "dances", "handout.yaml"])),
        DeclareLaunchArgument("switch_modes", default_value="false",
                              description="switch the arm group to velocity mode via set_operating_modes"),
        DeclareLaunchArgument("use_sim_time", default_value="false"),
        DeclareLaunchArgument("supervisor", default_value="false",
                              description="also start arm_supervisor (zero velocity when commands stop)"),
        DeclareLaunchArgument("supervisor_timeout_s", default_value="0.5",
                              description="arm_supervisor timeout_s; must exceed the commander's 0.2 s keep-alive"),
    ]
    robot = LaunchConfiguration("robot_name")
    sim_time = LaunchConfiguration("use_sim_time")
    monitor = Node(
        package="xsarm_twist", executable="twist_node", name="twist_monitor", output="screen",
        namespace=LaunchConfiguration("namespace"),
        parameters=[{"robot_name": robot, "world_frame": "world",
                     "estimator": LaunchConfiguration("estimator"),
                     "qdot_source": LaunchConfiguration("qdot_source"), "use_sim_time": sim_time}],
    )
    dance = Node(
        package="xsarm_twist", executable="dance_node", name="dance_commander", output="screen",
        namespace=LaunchConfiguration("namespace"),
        condition=IfCondition(LaunchConfiguration("dance")),
        parameters=[{"robot_name": robot, "dance_file": LaunchConfiguration("dance_file"),
                     "switch_modes": LaunchConfiguration("switch_modes"), "use_sim_time": sim_time}],
        # the node handles SIGINT/SIGTERM itself so its last zero command goes out
        sigterm_timeout="5",
    )
    supervisor = Node(
        package="xsarm_twist", executable="supervisor_node", name="arm_supervisor", output="screen",
        namespace=robot, condition=IfCondition(LaunchConfiguration("supervisor")),
        parameters=[{"group": "arm", "timeout_s": LaunchConfiguration("supervisor_timeout_s"),
                     "use_sim_time": sim_time}],
    )
    return LaunchDescription(args + [monitor, dance, supervisor])
