"""A test client that talks to an xs_sdk the way Interbotix's Python API does (written from its calls).

What the API does, and so what this client does, on a fast runner's sim clock:

- creates clients for all seven xs_sdk services and waits for every one of them;
- waits for a first ``joint_states`` message and maps joint names to indices;
- asks ``get_robot_info`` for the ``arm`` group and the ``gripper`` single;
- before a move writes ``Profile_Velocity`` = moving_time·1000 and ``Profile_Acceleration`` =
  accel_time·1000 with ``set_motor_registers`` (only when they change), then publishes the goal
  on ``commands/joint_group`` (or ``commands/joint_single``) and waits for the moving time;
- drives the gripper with PWM on ``commands/joint_single`` and sends 0 when ``left_finger``
  passes the limit that get_robot_info reported (its 50 Hz check);
- sends a Cartesian line as a ``JointTrajectoryCommand`` with waypoint moves of 0.2 s / 0.1 s.

No Interbotix code is used; the inverse kinematics is a numeric solve through our own FK.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Duration
from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand, JointTrajectoryCommand
from interbotix_xs_msgs.srv import MotorGains, OperatingModes, Reboot, RegisterValues, RobotInfo, TorqueEnable
from rclpy.node import Node
from scipy.optimize import least_squares
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tests.ros.helpers import call_service, run_sim_until
from xsarm_twist.core.kinematics import fk_space
from xsarm_twist.core.model import px100_model

SERVICES = {
    "set_operating_modes": OperatingModes,
    "set_motor_pid_gains": MotorGains,
    "set_motor_registers": RegisterValues,
    "get_motor_registers": RegisterValues,
    "get_robot_info": RobotInfo,
    "torque_enable": TorqueEnable,
    "reboot_motors": Reboot,
}


def ik_position_pitch(model, p_base_ee, pitch: float, q_guess) -> np.ndarray:
    """Joint angles [rad] that put ee_gripper_link at ``p_base_ee`` [m] with the given pitch.

    The PX100 has 4 joints: waist = atan2(y, x); the three pitch joints sum to the pitch (with
    the y axes of shoulder/elbow/wrist, a positive joint angle pitches the gripper down).
    """
    p = np.asarray(p_base_ee, dtype=float)

    def residual(q):
        T = fk_space(model, q)
        return np.concatenate([T[:3, 3] - p, [q[1] + q[2] + q[3] - pitch], [q[0] - math.atan2(p[1], p[0])]])

    sol = least_squares(residual, np.asarray(q_guess, dtype=float), xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert np.max(np.abs(sol.fun)) < 1e-9, f"IK did not converge: residual {sol.fun}"
    return sol.x


class XsApiClient:
    """Interbotix-API-like client on a fast Runner (each "wait" advances sim time)."""

    def __init__(self, runner, ns="/px100"):
        self.runner = runner
        self.ns = ns
        self.node = runner.add(Node("robot_manipulation", **runner.node_kwargs()))
        self.clients = {name: self.node.create_client(t, f"{ns}/{name}") for name, t in SERVICES.items()}
        self.pub_group = self.node.create_publisher(JointGroupCommand, f"{ns}/commands/joint_group", 10)
        self.pub_single = self.node.create_publisher(JointSingleCommand, f"{ns}/commands/joint_single", 10)
        self.pub_traj = self.node.create_publisher(JointTrajectoryCommand, f"{ns}/commands/joint_trajectory", 10)
        self.states: list[JointState] = []
        self.node.create_subscription(JointState, f"{ns}/joint_states", self.states.append, 10)
        self.moving_time, self.accel_time = 2.0, 0.3  # the API's defaults
        self.model = px100_model()

    # ------------------------------------------------------------------ plumbing
    def connect(self):
        for name, client in self.clients.items():
            assert run_sim_until(self.runner, client.service_is_ready, 5.0), f"service {name} missing"
        assert run_sim_until(self.runner, lambda: bool(self.states), 5.0), "no joint_states"
        self.index = {n: i for i, n in enumerate(self.states[-1].name)}
        self.arm = self.call("get_robot_info", cmd_type="group", name="arm")
        self.gripper = self.call("get_robot_info", cmd_type="single", name="gripper")
        self.joint_commands = self.positions(self.arm.joint_names)

    def call(self, service, **fields):
        t = SERVICES[service]
        return call_service(self.runner, self.clients[service], t.Request(**fields))

    def positions(self, names) -> np.ndarray:
        msg = self.states[-1]
        return np.array([msg.position[self.index[n]] for n in names])

    def wait(self, seconds: float):
        run_sim_until(self.runner, lambda: False, seconds)

    def now_s(self) -> float:
        return self.runner.now_ns * 1e-9

    # ------------------------------------------------------------------ the API's moves
    def set_trajectory_time(self, moving_time=None, accel_time=None):
        if moving_time is not None and moving_time != self.moving_time:
            self.moving_time = moving_time
            self.call("set_motor_registers", cmd_type="group", name="arm", reg="Profile_Velocity",
                      value=int(moving_time * 1000))
        if accel_time is not None and accel_time != self.accel_time:
            self.accel_time = accel_time
            self.call("set_motor_registers", cmd_type="group", name="arm", reg="Profile_Acceleration",
                      value=int(accel_time * 1000))

    def set_joint_positions(self, goal, moving_time=None, accel_time=None):
        """Publish a group goal and wait its moving time (+0.5 s to see it settle); return the move."""
        self.set_trajectory_time(moving_time, accel_time)
        self.joint_commands = np.asarray(goal, dtype=float)
        n0 = len(self.states)
        self.pub_group.publish(JointGroupCommand(name="arm", cmd=[float(v) for v in goal]))
        self.wait(self.moving_time + 0.5)
        return self.motion(self.states[n0:], list(self.arm.joint_names))

    def set_single_joint_position(self, joint, position, moving_time=None, accel_time=None):
        self.set_trajectory_time(moving_time, accel_time)
        self.joint_commands[list(self.arm.joint_names).index(joint)] = position
        n0 = len(self.states)
        self.pub_single.publish(JointSingleCommand(name=joint, cmd=float(position)))
        self.wait(self.moving_time + 0.5)
        return self.motion(self.states[n0:], [joint])

    def set_ee_position(self, x, z, moving_time=None):
        q = ik_position_pitch(self.model, [x, 0.0, z], 0.0, [0.0, 0.0, 0.0, 0.0])
        return q, self.set_joint_positions(q, moving_time)

    def gripper_pwm(self, pwm: float, timeout_s: float = 3.0):
        """release (+pwm) or grasp (−pwm): send PWM, and 0 once left_finger passes its limit."""
        finger = self.index[self.gripper.joint_names[0]]
        lower, upper = self.gripper.joint_lower_limits[0], self.gripper.joint_upper_limits[0]
        self.pub_single.publish(JointSingleCommand(name="gripper", cmd=float(pwm)))

        def passed():
            pos = self.states[-1].position[finger]
            return pos >= upper if pwm > 0 else pos <= lower

        reached = run_sim_until(self.runner, passed, timeout_s)
        self.pub_single.publish(JointSingleCommand(name="gripper", cmd=0.0))
        self.wait(0.2)
        return reached, float(self.states[-1].position[finger])

    def cartesian_z(self, dz: float, moving_time=None, wp_period=0.05, wp_moving=0.2, wp_accel=0.1):
        """A straight line of the end effector by dz [m] as a joint trajectory (the API's method)."""
        moving_time = self.moving_time if moving_time is None else moving_time
        q = np.asarray(self.joint_commands, dtype=float)
        p0 = fk_space(self.model, q)[:3, 3]
        n = int(moving_time / wp_period)
        traj = JointTrajectory(joint_names=list(self.arm.joint_names))
        for i in range(n + 1):
            if i > 0:
                q = ik_position_pitch(self.model, p0 + [0.0, 0.0, dz * i / n], float(q[1] + q[2] + q[3]), q)
            ns = int(round(i * wp_period * 1e9))
            traj.points.append(JointTrajectoryPoint(
                positions=[float(v) for v in q], time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)))
        accel = self.accel_time
        self.set_trajectory_time(wp_moving, wp_accel)
        traj.points[0].positions = [float(v) for v in self.positions(self.arm.joint_names)]
        n0 = len(self.states)
        self.pub_traj.publish(JointTrajectoryCommand(cmd_type="group", name="arm", traj=traj))
        self.wait(moving_time + wp_moving + 0.5)
        self.joint_commands = q
        self.accel_time = accel  # as the API: it keeps its own accel_time variable
        return p0, q, self.motion(self.states[n0:], list(self.arm.joint_names))

    # ------------------------------------------------------------------ measurement
    def motion(self, states, names):
        """(start, end) [s] of the motion seen in ``states`` (reported |velocity| > 0) and the final positions."""
        idx = [self.index[n] for n in names]
        moving = [s for s in states if any(s.velocity[i] != 0.0 for i in idx)]
        t = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in moving]
        final = np.array([states[-1].position[i] for i in idx])
        return (t[0], t[-1]) if t else (None, None), final
