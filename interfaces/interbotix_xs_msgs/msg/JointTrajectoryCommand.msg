# 'single' or 'group', the joint or group name, and the trajectory to follow.
string cmd_type
string name
trajectory_msgs/JointTrajectory traj
