#!/usr/bin/env python3
"""A Project 1 node in the course handout's shape, written for the grader's tests (not a copy of anyone's).

Class ``FrameListener(Node)``: a 10 Hz timer looks up ``world <- px100/ee_gripper_link``, builds the
homogeneous matrix from the quaternion, differences it against the previous tick's, publishes the
ground truth on ``/end_eff_vel``, sends the dance's joint velocities on ``/px100/commands/joint_group``,
computes the Jacobian twist from the joint states and publishes the difference on ``/vel_err``.

With no pitfalls (the default) it does all of that correctly: R from (x, y, z, w) scalar last,
Δt from the stamps, nothing published before a second pose, the spatial twist to second order
(ω the angle-axis of R R_old⁻¹ over Δt, v = ṗ − ω × p at the interval's middle), J_s(q) from the URDF's screw axes in metres by the running product, q and q̇ by joint
name from the joint states, a zero command on exit. The parameter ``pitfalls`` (comma-separated
ids of docs/grading.md's table) plants bugs:

quaternion_order, fixed_dt, first_sample, body_twist, point_velocity, rows_swapped (both outputs),
units_mm, shoulder_height, previous_joint_only, joint_state_mapping (position[0, 2, 3, 4]),
joint_state_topic (subscribes to a misspelled topic: q stays zero; graded as joint_state_mapping),
commanded_qdot, no_stop_on_exit (keeps turning the waist and sends no zero on exit), joint_limit
(drives the shoulder into its lower stop), singular_pose (stretches the elbow to about 0.06 rad
from straight), no_dance (sends only zeros: never moves the arm). The dance is 9 s; then the node
keeps sending zeros (or turning, with no_stop_on_exit). The parameter ``twist_topic`` moves ``/end_eff_vel`` elsewhere (a misspelled topic).

Run it as a script (``python3 px100_jac_ex.py --ros-args -p pitfalls:=fixed_dt``) or construct
``FrameListener(pitfalls=...)`` in a process that already initialised rclpy.
"""

# Import the ROS client library for Python
import rclpy  # noqa: I001 - the handout's order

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

# 'Twist' represents linear and angular velocities in a 3D space
from geometry_msgs.msg import Twist

# Include joint state message
from sensor_msgs.msg import JointState

# Math library
from math import sin, cos, pi

# Numpy library
import numpy as np
from scipy.spatial.transform import Rotation

import signal

ARM = ("waist", "shoulder", "elbow", "wrist_angle")


def skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def exp_screw(S, theta):
    """e^[S]theta of a unit revolute screw axis S = (w, v) (Rodrigues, Modern Robotics eq. 3.88)."""
    W = skew(S[:3])
    R = np.eye(3) + sin(theta) * W + (1 - cos(theta)) * W @ W
    G = np.eye(3) * theta + (1 - cos(theta)) * W + (theta - sin(theta)) * W @ W
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = G @ S[3:]
    return T


def adjoint(T):
    R, p = T[:3, :3], T[:3, 3]
    A = np.zeros((6, 6))
    A[:3, :3] = R
    A[3:, 3:] = R
    A[3:, :3] = skew(p) @ R
    return A


def dance(t, planted):
    """The node's own dance: joint velocities [rad/s] at t [s] after its first transform."""
    if "no_dance" in planted:  # never moves the arm
        return [0.0, 0.0, 0.0, 0.0]
    if t <= 2.0:  # wake up: a smooth bump of the shoulder and the elbow (1 rad each)
        b = sin(pi * t / 2.0) ** 2
        cmd = [0.0, 1.0 * b, -1.0 * b, 0.0]
        if "joint_limit" in planted:
            cmd = [0.0, -0.6 * b, -1.0 * b, 0.0]  # the shoulder the wrong way: into its lower stop
        return cmd
    if t <= 3.0:  # freeze
        return [0.0, 0.0, 0.0, 0.0]
    if "singular_pose" in planted and t <= 6.4:  # reach out: the elbow to about 0.06 rad from straight, and back
        return [0.0, 0.0, -1.0, 0.0] if t <= 4.7 else [0.0, 0.0, 1.0, 0.0]
    if t <= 8.0:  # dance
        s = t - 3.0
        return [0.25 * sin(2 * pi * 0.2 * s), 0.2 * sin(2 * pi * 0.25 * s), 0.3 * sin(2 * pi * 0.3 * s),
                -0.3 * sin(2 * pi * 0.2 * s)]
    if "no_stop_on_exit" in planted:
        return [0.2, 0.0, 0.0, 0.0]  # keeps turning until someone stops it
    return [0.0, 0.0, 0.0, 0.0]


class FrameListener(Node):
    """Listens to the gripper's transform, publishes its twist, the Jacobian error, and dances."""

    def __init__(self, pitfalls=None, twist_topic=None, **kwargs):
        super().__init__('px100_twist_listener', **kwargs)
        self.declare_parameter('target_frame', 'px100/ee_gripper_link')
        self.target_frame = self.get_parameter('target_frame').get_parameter_value().string_value
        self.declare_parameter('pitfalls', '')
        given = self.get_parameter('pitfalls').get_parameter_value().string_value
        names = pitfalls if pitfalls is not None else [p.strip() for p in given.split(',') if p.strip()]
        self.planted = set(names)
        self.declare_parameter('twist_topic', '/end_eff_vel')
        twist_topic = twist_topic or self.get_parameter('twist_topic').get_parameter_value().string_value

        self.tf_buffer = Buffer()
        self.tf_listener = TransformListener(self.tf_buffer, self)

        self.a_pub = self.create_publisher(JointGroupCommand, '/px100/commands/joint_group', 1)
        self.publisher_vel = self.create_publisher(Twist, twist_topic, 1)
        self.publisher_vel_err = self.create_publisher(Twist, '/vel_err', 1)

        timer_period = 0.1
        self.timer = self.create_timer(timer_period, self.on_timer)

        # past pose: none yet (or, as the handout's skeleton, an identity/zero matrix)
        self.homogeneous_matrix_old = np.eye(4) if 'first_sample' in self.planted else None
        self.stamp_old = None
        self.t_first = None

        # screw axes at the zero pose, from the URDF [m]: shoulder 0.0931 m above the base
        h = 0.08945 if 'shoulder_height' in self.planted else 0.0931
        self.S = np.array([[0, 0, 1, 0, 0, 0],
                           [0, 1, 0, -h, 0, 0],
                           [0, 1, 0, -(h + 0.1), 0, 0.035],
                           [0, 1, 0, -(h + 0.1), 0, 0.135]], dtype=float).T
        if 'units_mm' in self.planted:
            self.S[3:] *= 1000.0
        self.J = np.zeros((6, 4))

        topic = '/px100/joint_state' if 'joint_state_topic' in self.planted else '/px100/joint_states'
        self.subscription = self.create_subscription(JointState, topic, self.listener_callback, 1)
        self.angles = [0.0, 0.0, 0.0, 0.0]
        self.speeds = [0.0, 0.0, 0.0, 0.0]
        self.finished = False

    # the handout's quaternion -> homogeneous matrix, as its blanks are filled
    def quaternion_to_matrix(self, q0, q1, q2, q3):
        if 'quaternion_order' in self.planted:
            w, x, y, z = q0, q1, q2, q3  # the textbook's scalar-first formula, fed (x, y, z, w)
        else:
            x, y, z, w = q0, q1, q2, q3
        rotation_matrix = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        homogeneous_matrix = np.eye(4)
        homogeneous_matrix[:3, :3] = rotation_matrix
        return homogeneous_matrix

    def jacobian(self, q):
        E = [exp_screw(self.S[:, i], q[i]) for i in range(4)]
        J = np.zeros((6, 4))
        P = np.eye(4)
        for i in range(4):
            A = (E[i - 1] if i > 0 else np.eye(4)) if 'previous_joint_only' in self.planted else P
            J[:, i] = adjoint(A) @ self.S[:, i]
            P = P @ E[i]
        return J

    def publish_twist(self, pub, V):
        if 'rows_swapped' in self.planted:
            V = np.concatenate([V[3:], V[:3]])
        msg = Twist()
        msg.angular.x, msg.angular.y, msg.angular.z = float(V[0]), float(V[1]), float(V[2])
        msg.linear.x, msg.linear.y, msg.linear.z = float(V[3]), float(V[4]), float(V[5])
        pub.publish(msg)

    def on_timer(self):
        from_frame_rel = self.target_frame
        to_frame_rel = 'world'
        try:
            now = rclpy.time.Time()
            trans = self.tf_buffer.lookup_transform(to_frame_rel, from_frame_rel, now)
        except TransformException as ex:
            self.get_logger().info(f'Could not transform {to_frame_rel} to {from_frame_rel}: {ex}',
                                   throttle_duration_sec=1.0)
            return
        r = trans.transform.rotation
        homogeneous_matrix = self.quaternion_to_matrix(r.x, r.y, r.z, r.w)
        homogeneous_matrix[0, 3] = trans.transform.translation.x
        homogeneous_matrix[1, 3] = trans.transform.translation.y
        homogeneous_matrix[2, 3] = trans.transform.translation.z
        stamp = trans.header.stamp.sec + trans.header.stamp.nanosec * 1e-9
        if self.t_first is None:
            self.t_first = stamp

        # the dance, on the transforms' clock
        a_msg = JointGroupCommand()
        a_msg.name = 'arm'
        a_msg.cmd = [float(c) for c in dance(stamp - self.t_first, self.planted)]

        T_old = self.homogeneous_matrix_old
        if T_old is None or (self.stamp_old is not None and stamp <= self.stamp_old and 'fixed_dt' not in self.planted):
            self.homogeneous_matrix_old, self.stamp_old = homogeneous_matrix, stamp
            self.a_pub.publish(a_msg)
            return
        if 'fixed_dt' in self.planted or self.stamp_old is None:
            dt = 0.1
        else:
            dt = stamp - self.stamp_old
        T = homogeneous_matrix
        if 'body_twist' in self.planted:
            W = np.linalg.inv(T) @ (T - T_old) / dt
            V = np.array([W[2, 1], W[0, 2], W[1, 0], W[0, 3], W[1, 3], W[2, 3]])
        elif 'first_sample' in self.planted or 'fixed_dt' in self.planted:
            W = (T - T_old) / dt @ np.linalg.inv(T)  # the handout's formula
            V = np.array([W[2, 1], W[0, 2], W[1, 0], W[0, 3], W[1, 3], W[2, 3]])
        else:
            # second order at the interval's middle: the rotation step's angle-axis, and the
            # velocity of the point at the world origin from the middle position
            w = Rotation.from_matrix(T[:3, :3] @ T_old[:3, :3].T).as_rotvec() / dt
            p_dot = (T[:3, 3] - T_old[:3, 3]) / dt
            V = np.concatenate([w, p_dot - np.cross(w, 0.5 * (T[:3, 3] + T_old[:3, 3]))])
        if 'point_velocity' in self.planted:
            V[3:] = (T[:3, 3] - T_old[:3, 3]) / dt
        self.homogeneous_matrix_old, self.stamp_old = T, stamp
        self.publish_twist(self.publisher_vel, V)

        self.a_pub.publish(a_msg)

        qdot = np.array(a_msg.cmd) if 'commanded_qdot' in self.planted else np.array(self.speeds)
        self.J = self.jacobian(np.array(self.angles))
        vel_from_jac = self.J @ qdot
        self.publish_twist(self.publisher_vel_err, V - vel_from_jac)

    def listener_callback(self, data):
        if 'joint_state_mapping' in self.planted:
            idx = [0, 2, 3, 4]
        else:
            idx = [list(data.name).index(n) for n in ARM]
        self.angles = [data.position[i] for i in idx]
        self.speeds = [data.velocity[i] for i in idx] if len(data.velocity) else [0.0] * 4

    def stop(self):
        """The arm at zero velocity (the way out of a correct node)."""
        if 'no_stop_on_exit' in self.planted:
            return
        msg = JointGroupCommand()
        msg.name = 'arm'
        msg.cmd = [0.0, 0.0, 0.0, 0.0]
        self.a_pub.publish(msg)


def main(args=None):
    from rclpy.signals import SignalHandlerOptions

    planted_stop = True
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    frame_listener_node = FrameListener()
    planted_stop = 'no_stop_on_exit' not in frame_listener_node.planted
    stop = []
    signal.signal(signal.SIGINT, lambda *a: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    try:
        while rclpy.ok() and not stop:
            rclpy.spin_once(frame_listener_node, timeout_sec=0.05)
    finally:
        if planted_stop:
            frame_listener_node.stop()
            for _ in range(3):
                rclpy.spin_once(frame_listener_node, timeout_sec=0.01)
        frame_listener_node.destroy_node()
        rclpy.shutdown()


if __name__ == '__main__':
    main()
