#!/usr/bin/env python3
"""Project 1 node, in the course handout's shape, with the blanks filled in correctly.

The "clean" student node: the handout's imports, class FrameListener(Node), its 10 Hz timer that
looks up world <- px100/ee_gripper_link at rclpy.time.Time(), the ground-truth twist from
[V_s] = dT/dt T^-1 published on /end_eff_vel, the Jacobian twist J_s(q) qdot, their difference on
/vel_err, and the handout's dance (stretch, freeze, dance, freeze) on px100/commands/joint_group.
Done right:

- the quaternion is (x, y, z, w), scalar last, as geometry_msgs has it;
- dt is the difference of the two transforms' stamps (not the timer period), and a timer tick
  with no new transform publishes nothing;
- the finite difference (T - T_old)/dt is the derivative at the middle of the interval, so it is
  paired with the pose, the joint angles and the joint velocities of that middle instant;
- J_s is built column by column from the screw axes of the URDF (shoulder 0.0931 m above the
  base, in metres), each column the screw axis moved by the product of the exponentials of the
  joints before it;
- joint states are read by joint name, never by index, and qdot is what the servos report
  (averaged over the same interval as the transforms), not what was commanded;
- the dance clock starts at the first transform and runs on its stamps, so it works with a
  simulated clock (use_sim_time) as well as in real time;
- on exit (Ctrl-C, kill, or an error) the arm gets a zero velocity command before the node ends.

Parameters: target_frame (default px100/ee_gripper_link), dance_duration [s] (default 10: the
handout's; the dance phase runs from 3 s to dance_duration).
"""

# Import the ROS client library for Python
import rclpy  # noqa: I001 - the imports in the handout's order

# Enables the use of rclpy's Node class
from rclpy.node import Node

# Base class to handle exceptions
from tf2_ros import TransformException

# Stores known frames and offers frame graph requests
from tf2_ros.buffer import Buffer

# Easy way to request and receive coordinate frame transform information
from tf2_ros.transform_listener import TransformListener

# We need the joint command message to send velocity commands to joints
from interbotix_xs_msgs.msg import JointGroupCommand

# Import the 'Twist' message type from the 'geometry_msgs' package
from geometry_msgs.msg import Twist

# Include joint state message
from sensor_msgs.msg import JointState

# Math library
import math
from math import sin, pi

# Numpy library
import numpy as np

# Our additions: the zero command on exit, and the recent joint states
import signal
from collections import deque

from rclpy.duration import Duration
from rclpy.signals import SignalHandlerOptions

ARM_JOINTS = ("waist", "shoulder", "elbow", "wrist_angle")

# Screw axes in the world frame at the zero pose, from the PX100 URDF [rad, m]:
# waist about z at the base; shoulder about y at 0.0931 m; elbow about y at (0.035, 0, 0.1931);
# wrist about y at (0.135, 0, 0.1931). S = (w, v) with v = -w x q.
SCREW_AXES = np.array([
    [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, -0.0931, 0.0, 0.0],
    [0.0, 1.0, 0.0, -0.1931, 0.0, 0.035],
    [0.0, 1.0, 0.0, -0.1931, 0.0, 0.135],
]).T


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_twist(S, theta):
    """e^([S] theta) for a unit rotation axis: Rodrigues for R, the screw formula for p."""
    w, v = S[:3], S[3:]
    W = skew(w)
    R = np.eye(3) + sin(theta) * W + (1.0 - math.cos(theta)) * W @ W
    p = (np.eye(3) * theta + (1.0 - math.cos(theta)) * W + (theta - sin(theta)) * W @ W) @ v
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def adjoint(T):
    R, p = T[:3, :3], T[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[3:, 3:] = R
    Ad[3:, :3] = skew(p) @ R
    return Ad


class FrameListener(Node):
    """
    Subclass of the Node class from rclpy.node and is part of the ROS 2 Python API.
    The class listens to coordinate transformations and
    publishes the end-effector velocity at a specific time interval.
    """

    def __init__(self):
        """
        Class constructor to set up the node
        """

        # Initiate the Node class's constructor and give it a name
        super().__init__('map_base_link_frame_listener')

        # Declare and acquire `target_frame` parameter
        self.declare_parameter('target_frame', 'px100/ee_gripper_link')
        self.target_frame = self.get_parameter(
            'target_frame').get_parameter_value().string_value
        self.declare_parameter('dance_duration', 10.0)
        self.dance_duration = self.get_parameter('dance_duration').get_parameter_value().double_value

        self.tf_buffer = Buffer()
        self.tf_listener = TransformListener(self.tf_buffer, self)

        # Create publisher(s)
        # Create joint angular velocity publishers (after editing the yaml file)
        self.a_pub = self.create_publisher(JointGroupCommand, '/px100/commands/joint_group', 1)  # arm publisher
        # Velocity publisher
        self.publisher_vel = self.create_publisher(
            Twist,
            '/end_eff_vel',
            1)
        # Velocity error publisher
        self.publisher_vel_err = self.create_publisher(
            Twist,
            '/vel_err',
            1)

        # Call on_timer function on a set interval
        timer_period = 0.1
        self.timer = self.create_timer(timer_period, self.on_timer)

        # Past variables' initialization: the previous pose and its stamp (the derivative needs two)
        self.homogeneous_matrix_old = np.zeros((4, 4))  # Past homogeneous matrix
        self.homogeneous_matrix_old[3, 3] = 1.0
        self.t_old = None  # stamp of the previous pose [s]
        self.ti = None  # Initial time: the stamp of the first transform [s]

        # Define your jacobian matrix (computed from the joint angles in on_timer)
        self.J = np.zeros((6, 4))  # Initial jacobian

        # Create the subscriber
        self.subscription = self.create_subscription(
            JointState,
            '/px100/joint_states',
            self.listener_callback,
            100)

        # Create joint position variable (initialization)
        self.angles = [0.0, 0.0, 0.0, 0.0]
        # the last two seconds of joint states: (stamp [s], angles, velocities), to match the poses' stamps
        self.history = deque(maxlen=400)
        # measured twists waiting for the joint states of their interval: (t0, t1, omega, v)
        self.pending = deque(maxlen=20)

    def quaternion_to_homogeneous(self, qx, qy, qz, qw):
        """
        Convert a quaternion into a rotation matrix
        (geometry_msgs order: x, y, z, then the scalar w)
        """
        n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        x, y, z, w = qx / n, qy / n, qz / n, qw / n

        # Calculate the rotation matrix
        rotation_matrix = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])

        # A 4x4 homogeneous transformation matrix with zero translational elements (filled in by the caller)
        homogeneous_matrix = np.eye(4)
        homogeneous_matrix[:3, :3] = rotation_matrix

        return homogeneous_matrix

    def space_jacobian(self, q):
        """J_s(q): column i is S_i moved by e^[S_1]q_1 ... e^[S_(i-1)]q_(i-1)."""
        J = np.zeros((6, 4))
        T = np.eye(4)
        for i in range(4):
            J[:, i] = adjoint(T) @ SCREW_AXES[:, i]
            T = T @ exp_twist(SCREW_AXES[:, i], q[i])
        return J

    def joints_between(self, t0, t1):
        """Joint angles at the middle of [t0, t1] and the time average of the reported joint
        velocities over it (linear between joint states, so a missed joint state does no harm)."""
        if not any(t0 <= s[0] <= t1 for s in self.history):
            return None
        stamps = np.array([s[0] for s in self.history])
        angles = np.array([s[1] for s in self.history])
        velocities = np.array([s[2] for s in self.history])
        t_mid = 0.5 * (t0 + t1)
        grid = np.linspace(t0, t1, 41)
        q_mid = np.array([np.interp(t_mid, stamps, angles[:, j]) for j in range(4)])
        qdot = np.array([np.interp(grid, stamps, velocities[:, j]).mean() for j in range(4)])
        return q_mid, qdot

    def dance_command(self, t):
        """The handout's dance [rad/s] at t seconds since the first transform."""
        if t <= 1:
            # Stretch the arm a bit
            return [0.0, 1.0, -1.0, 0.0]
        elif t <= 3:
            # Freeze
            return [0.0, 0.0, 0.0, 0.0]
        elif t <= self.dance_duration:
            # Dance
            return [0.3, 0.0, sin(2 * pi * (t - 3)), 0.0]
        # Freeze again
        return [0.0, 0.0, 0.0, 0.0]

    def on_timer(self):
        """
        Callback function.
        This function gets called at the specific time interval.
        """
        # Store frame names in variables that will be used to
        # compute transformations
        from_frame_rel = self.target_frame
        to_frame_rel = 'world'

        trans = None

        try:
            now = rclpy.time.Time()
            trans = self.tf_buffer.lookup_transform(
                to_frame_rel,
                from_frame_rel,
                now)
        except TransformException as ex:
            self.get_logger().info(
                f'Could not transform {to_frame_rel} to {from_frame_rel}: {ex}')
            return

        t = trans.header.stamp.sec + trans.header.stamp.nanosec * 1e-9  # Time stamp in seconds
        if self.ti is None:
            self.ti = t

        # Publish velocity commands
        a_msg = JointGroupCommand()  # Message type: JointGroupCommand
        a_msg.name = 'arm'
        a_msg.cmd = self.dance_command(t - self.ti)
        self.a_pub.publish(a_msg)

        # Get the homogeneous matrix
        homogeneous_matrix = self.quaternion_to_homogeneous(
            trans.transform.rotation.x, trans.transform.rotation.y,
            trans.transform.rotation.z, trans.transform.rotation.w)
        homogeneous_matrix[0, 3] = trans.transform.translation.x
        homogeneous_matrix[1, 3] = trans.transform.translation.y
        homogeneous_matrix[2, 3] = trans.transform.translation.z

        if self.t_old is None or t <= self.t_old:
            # nothing to differentiate yet (first pose, or no new transform since the last tick)
            if self.t_old is None:
                self.homogeneous_matrix_old, self.t_old = homogeneous_matrix, t
            return
        dt = t - self.t_old

        # Compute the time derivative of T using numerical differentiation: the derivative at the middle
        homogeneous_matrix_deriv = (homogeneous_matrix - self.homogeneous_matrix_old) / dt  # Transformation derivative
        homogeneous_matrix_mid = 0.5 * (homogeneous_matrix + self.homogeneous_matrix_old)
        t0 = self.t_old
        self.homogeneous_matrix_old, self.t_old = homogeneous_matrix, t  # Update your old records
        homogeneous_matrix_inv = np.linalg.inv(homogeneous_matrix_mid)
        # Compute the matrix form of the twist: [V_s] = dT/dt T^-1
        vel_brack = homogeneous_matrix_deriv @ homogeneous_matrix_inv
        ang_vel = np.array([vel_brack[2, 1], vel_brack[0, 2], vel_brack[1, 0]])  # Angular velocity of the gripper in world
        trans_vel = vel_brack[:3, 3]  # Velocity of the point at the origin of {s}, in world

        # Publish the velocity message
        vel_msg = Twist()
        vel_msg.linear.x = float(trans_vel[0])
        vel_msg.linear.y = float(trans_vel[1])
        vel_msg.linear.z = float(trans_vel[2])
        vel_msg.angular.x = float(ang_vel[0])
        vel_msg.angular.y = float(ang_vel[1])
        vel_msg.angular.z = float(ang_vel[2])
        self.publisher_vel.publish(vel_msg)

        # Compute twist using jacobian, with the joint states of the same interval (once they are
        # all here: they may arrive after the transforms computed from them)
        self.pending.append((t0, t, ang_vel, trans_vel))
        self.publish_errors()

    def publish_errors(self):
        """Publish the error of every measured twist whose interval the joint states now cover."""
        while self.pending and self.history and self.history[-1][0] >= self.pending[0][1]:
            t0, t, ang_vel, trans_vel = self.pending.popleft()
            joints = self.joints_between(t0, t)
            if joints is None:
                continue
            q_mid, qdot = joints
            self.J = self.space_jacobian(q_mid)
            vel_from_jac = self.J @ qdot.reshape(4, 1)

            # Publish the velocity error message
            vel_err_msg = Twist()
            vel_err_msg.linear.x = float(trans_vel[0] - vel_from_jac[3, 0])
            vel_err_msg.linear.y = float(trans_vel[1] - vel_from_jac[4, 0])
            vel_err_msg.linear.z = float(trans_vel[2] - vel_from_jac[5, 0])
            vel_err_msg.angular.x = float(ang_vel[0] - vel_from_jac[0, 0])
            vel_err_msg.angular.y = float(ang_vel[1] - vel_from_jac[1, 0])
            vel_err_msg.angular.z = float(ang_vel[2] - vel_from_jac[2, 0])
            self.publisher_vel_err.publish(vel_err_msg)

    def listener_callback(self, data):
        """
        Callback function: the arm's joint angles and velocities, by name.
        """
        if not all(name in data.name for name in ARM_JOINTS):
            return
        index = [data.name.index(name) for name in ARM_JOINTS]
        self.angles = [data.position[i] for i in index]
        if len(data.velocity) == len(data.name):
            velocities = [data.velocity[i] for i in index]
        elif self.history:
            # no velocities reported: the slope of the positions since the last joint state
            t_prev, q_prev, _ = self.history[-1]
            dt = data.header.stamp.sec + data.header.stamp.nanosec * 1e-9 - t_prev
            velocities = [(a - b) / dt if dt > 0 else 0.0 for a, b in zip(self.angles, q_prev)]
        else:
            velocities = [0.0] * 4
        stamp = data.header.stamp.sec + data.header.stamp.nanosec * 1e-9
        self.history.append((stamp, list(self.angles), velocities))
        self.publish_errors()

    def stop_arm(self):
        """Send zero joint velocities and wait (briefly) until the driver has them."""
        a_msg = JointGroupCommand()
        a_msg.name = 'arm'
        a_msg.cmd = [0.0, 0.0, 0.0, 0.0]
        self.a_pub.publish(a_msg)
        self.a_pub.wait_for_all_acked(Duration(seconds=1.0))


def main(args=None):

    # Initialize the rclpy library; our own signal handling, so that the node can still stop the
    # arm after Ctrl-C (rclpy's handler would shut the context down first)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)

    # Ctrl-C or kill only asks the spin loop to end (an exception raised at an arbitrary point
    # inside rclpy could leave it half-way through taking a message)
    stop_requested = []
    signal.signal(signal.SIGINT, lambda signum, frame: stop_requested.append(signum))
    signal.signal(signal.SIGTERM, lambda signum, frame: stop_requested.append(signum))

    # Create the node
    frame_listener_node = FrameListener()

    # Spin the node so the callback function is called.
    # Publish any pending messages to the topics.
    try:
        while rclpy.ok() and not stop_requested:
            rclpy.spin_once(frame_listener_node, timeout_sec=0.1)
    finally:
        # whatever ended the loop, the arm must not keep the last velocity
        frame_listener_node.stop_arm()

    # Shutdown the ROS client library for Python
    frame_listener_node.destroy_node()
    rclpy.shutdown()


if __name__ == '__main__':
    main()
