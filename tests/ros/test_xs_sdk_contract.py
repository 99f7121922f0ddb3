"""The whole xs_sdk contract of the embedded arm, over real DDS on the fast sim clock.

Acceptance: a client that calls what Interbotix's Python API calls (tests/ros/xs_api_client.py)
against the simulator started with config/modes_position.yaml (Interbotix's default modes).
Oracles: the commanded goals, the moving times written to the registers, our FK (tested against
the URDF elsewhere) and the XL430 register units. Tolerances: one encoder tick (0.0015 rad) for
arrival, which the acceptance bound of 0.01 rad contains; durations are measured from the
reported velocities at 100 Hz, so one sample period (0.01 s) plus the last tick's approach is the
resolution, far inside the 10 % (5 % for the 1 s / 3 s register test) the contract asks for.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from interbotix_xs_msgs.msg import JointGroupCommand, JointTrajectoryCommand
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tests.ros.helpers import fast_runner, ros_context
from tests.ros.xs_api_client import XsApiClient
from xsarm_twist.core.kinematics import fk_space
from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.resources import data_path
from xsarm_twist.ros.arm_node import ArmSimNode

pytestmark = pytest.mark.timeout(120)
TICK = dxl.RAD_PER_TICK
PERIOD = 0.01  # hardware profile joint-state period [s]


def _arm(runner, modes="modes_position.yaml", **params):
    return runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(
        profile="hardware", mode_configs=str(data_path("config", modes)), **params)))


def _duration(motion) -> float:
    (t0, t1), _ = motion
    assert t0 is not None, "nothing moved"
    return t1 - t0 + PERIOD


def test_interbotix_api_sequence_arrives_and_lasts_its_moving_time():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        _arm(runner)
        api = XsApiClient(runner)
        api.connect()
        assert (api.arm.mode, api.arm.profile_type) == ("position", "time")
        assert list(api.arm.joint_names) == ["waist", "shoulder", "elbow", "wrist_angle"]
        assert api.gripper.mode == "pwm" and list(api.gripper.joint_names) == ["left_finger"]
        # the mode file's profile, read back in raw units (ms in a time profile)
        assert list(api.call("get_motor_registers", cmd_type="group", name="arm", reg="Profile_Velocity").values) \
            == [2000] * 4

        moves = []
        home = api.set_joint_positions([0.0] * 4)  # moving time 2.0 s from the mode file
        moves.append(("home", np.zeros(4), home, 2.0))
        q_ee, ee = api.set_ee_position(0.2, 0.2, moving_time=1.5)
        moves.append(("ee", q_ee, ee, 1.5))
        T = fk_space(api.model, api.positions(api.arm.joint_names))
        np.testing.assert_allclose(T[:3, 3], [0.2, 0.0, 0.2], atol=0.3 * 4 * TICK)  # ≤ 4 ticks × 0.3 m arm
        p0, q_end, line = api.cartesian_z(-0.05, moving_time=1.0)
        p1 = fk_space(api.model, api.positions(api.arm.joint_names))[:3, 3]
        np.testing.assert_allclose(p1 - p0, [0.0, 0.0, -0.05], atol=0.3 * 4 * TICK)
        assert np.max(np.abs(line[1] - q_end)) <= TICK
        # the line lasts its points plus the last waypoint move of 0.2 s
        assert _duration(line) == pytest.approx(1.0 + 0.2, rel=0.1)
        api.set_trajectory_time(1.0, 0.3)
        waist = api.set_single_joint_position("waist", math.pi / 4)
        moves.append(("waist", [math.pi / 4], waist, 1.0))
        opened, finger_open = api.gripper_pwm(250)
        closed, finger_closed = api.gripper_pwm(-250)
        sleep = api.set_joint_positions(list(api.arm.joint_sleep_positions), moving_time=3.0)
        moves.append(("sleep", np.array(api.arm.joint_sleep_positions), sleep, 3.0))

        for name, goal, motion, moving_time in moves:
            err = np.max(np.abs(motion[1] - np.asarray(goal)))
            assert err <= TICK, f"{name}: arrival error {err:.5f} rad"
            assert _duration(motion) == pytest.approx(moving_time, rel=0.1), name
        assert opened and closed
        assert finger_open >= api.gripper.joint_upper_limits[0] - 0.002
        assert finger_closed <= api.gripper.joint_lower_limits[0] + 0.002
        # the fingers stopped: the gripper's reported velocity is 0 after the zero PWM
        assert api.states[-1].velocity[api.index["gripper"]] == 0.0


@pytest.mark.parametrize("moving_time", [1.0, 3.0])
def test_profile_velocity_register_sets_the_move_time(moving_time):
    with ros_context() as ctx, fast_runner(ctx) as runner:
        _arm(runner)
        api = XsApiClient(runner)
        api.connect()
        api.call("set_motor_registers", cmd_type="group", name="arm", reg="Profile_Velocity",
                 value=int(moving_time * 1000))
        api.moving_time = moving_time
        motion = api.set_joint_positions([0.5, -0.3, 0.2, 0.1])
        assert _duration(motion) == pytest.approx(moving_time, rel=0.05)
        assert np.max(np.abs(motion[1] - [0.5, -0.3, 0.2, 0.1])) <= TICK


def test_registers_gains_and_reboot():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = _arm(runner)
        api = XsApiClient(runner)
        api.connect()

        def get(reg, cmd_type="group", name="arm"):
            return list(api.call("get_motor_registers", cmd_type=cmd_type, name=name, reg=reg).values)

        # the motor config's EEPROM values and the mode file's profile type (Drive_Mode bit 2)
        assert get("ID") == [1, 2, 3, 4]
        assert get("Velocity_Limit") == [131] * 4
        assert get("Drive_Mode") == [4, 5, 5, 5]
        assert get("Operating_Mode") == [3] * 4 and get("Operating_Mode", "single", "gripper") == [16]
        q = api.positions(api.arm.joint_names)
        assert get("Present_Position") == [int(round(v / TICK)) + 2048 for v in q]
        assert get("Torque_Enable") == [1] * 4
        # PID gains: stored and returned in register units
        api.call("set_motor_pid_gains", cmd_type="group", name="arm", kp_pos=800, ki_pos=10, kd_pos=5, k1=1, k2=2,
                 kp_vel=100, ki_vel=1920)
        assert get("Position_P_Gain") == [800] * 4 and get("Position_D_Gain") == [5] * 4
        assert get("Feedforward_2nd_Gain") == [2] * 4 and get("Velocity_I_Gain") == [1920] * 4
        assert get("Position_P_Gain", "single", "gripper") == [640]  # untouched default
        # a written register reads back; a Goal_Position write moves the joint like a command
        api.call("set_motor_registers", cmd_type="single", name="waist", reg="LED", value=1)
        assert get("LED", "single", "waist") == [1]
        api.call("set_motor_registers", cmd_type="single", name="waist", reg="Goal_Position", value=2048 + 256)
        api.wait(2.5)
        assert get("Present_Position", "single", "waist") == [2048 + 256]
        # EEPROM needs torque off: refused with torque on, and the node lives on
        api.call("set_motor_registers", cmd_type="single", name="waist", reg="Velocity_Limit", value=100)
        assert get("Velocity_Limit", "single", "waist") == [131]
        # bad names answer empty and the node keeps serving
        assert get("No_Such_Register") == []
        assert get("ID", "group", "no_group") == []
        assert get("ID", "single", "no_joint") == []
        assert get("ID", "bogus", "arm") == []
        api.call("set_motor_pid_gains", cmd_type="group", name="legs", kp_pos=1)
        api.call("reboot_motors", cmd_type="single", name="knee", enable=True, smart_reboot=False)
        assert get("ID") == [1, 2, 3, 4]

        # smart reboot of a group: no motor is in an error state, so nothing is rebooted
        api.call("torque_enable", cmd_type="group", name="arm", enable=False)
        api.call("reboot_motors", cmd_type="group", name="arm", enable=True, smart_reboot=True)
        assert get("Torque_Enable") == [0] * 4 and get("Profile_Velocity") == [2000] * 4
        # a plain reboot: RAM back to initial values (profile 0, gains default, LED off), EEPROM kept,
        # torque per `enable`
        api.call("reboot_motors", cmd_type="group", name="arm", enable=False, smart_reboot=False)
        assert get("Torque_Enable") == [0] * 4
        assert get("Profile_Velocity") == [0] * 4 and get("Profile_Acceleration") == [0] * 4
        assert get("Position_P_Gain") == [640] * 4 and get("LED", "single", "waist") == [0]
        assert get("Drive_Mode") == [4, 5, 5, 5] and get("ID") == [1, 2, 3, 4]
        before = arm.bank.true_positions().copy()
        api.call("reboot_motors", cmd_type="single", name="elbow", enable=True, smart_reboot=False)
        assert get("Torque_Enable") == [0, 0, 1, 0]
        api.wait(0.5)
        np.testing.assert_array_equal(arm.bank.true_positions(), before)  # a reboot moves nothing


def test_trajectory_in_velocity_mode_runs_at_its_point_times_and_rejections():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = _arm(runner, "modes_velocity.yaml")
        api = XsApiClient(runner)
        api.connect()
        assert api.arm.mode == "velocity"

        def point(t, v):
            ns = int(round(t * 1e9))
            return JointTrajectoryPoint(velocities=v, time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9))

        # 0.3 rad/s on the waist for 1.5 s (crossing a whole second: xs_sdk's nanosec-only bug would
        # cut it), then 0
        traj = JointTrajectory(points=[point(0.0, [0.3, 0, 0, 0]), point(1.5, [0.0, 0, 0, 0])])
        q0 = arm.bank.true_positions()[0]
        api.pub_traj.publish(JointTrajectoryCommand(cmd_type="group", name="arm", traj=traj))
        api.wait(0.2)
        # one running: a second is rejected
        api.pub_traj.publish(JointTrajectoryCommand(cmd_type="group", name="arm", traj=JointTrajectory(
            points=[point(0.0, [-1.0, 0, 0, 0]), point(0.5, [0.0, 0, 0, 0])])))
        api.wait(2.5)
        # ramp up and down are both 0.3 s (time profile, Profile_Acceleration 300): the area is v·1.5 s
        v = dxl.velocity_from_raw(dxl.goal_velocity_raw(np.float32(0.3)))
        assert arm.bank.true_positions()[0] - q0 == pytest.approx(v * 1.5, abs=1e-9)
        # fewer than 2 points, or the wrong field for the mode: rejected, nothing moves
        q1 = arm.bank.true_positions().copy()
        api.pub_traj.publish(JointTrajectoryCommand(cmd_type="group", name="arm", traj=JointTrajectory(
            points=[point(0.0, [1.0, 0, 0, 0])])))
        api.pub_traj.publish(JointTrajectoryCommand(cmd_type="group", name="arm", traj=JointTrajectory(points=[
            JointTrajectoryPoint(positions=[1.0, 0, 0, 0]), JointTrajectoryPoint(positions=[1.0, 0, 0, 0])])))
        api.pub_traj.publish(JointTrajectoryCommand(cmd_type="group", name="nope", traj=traj))
        api.wait(1.0)
        np.testing.assert_array_equal(arm.bank.true_positions(), q1)
        assert arm.context.ok()


def test_joint_states_carry_position_velocity_effort_in_the_hardware_profile():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        _arm(runner, "modes_velocity.yaml")
        api = XsApiClient(runner)
        api.connect()
        api.pub_group.publish(JointGroupCommand(name="arm", cmd=[0.5, 0.0, 0.0, 0.0]))
        api.wait(1.0)
        msg = api.states[-1]
        assert len(msg.name) == len(msg.position) == len(msg.velocity) == len(msg.effort) == 7
        assert msg.velocity[0] == pytest.approx(dxl.velocity_from_raw(dxl.goal_velocity_raw(0.5)), abs=1e-12)
        # effort as xs_sdk reports an XL430: Present_Load (0.1 % of the 1.4 N·m stall torque) × 2.69, the
        # load being gravity at the reported pose; oracle: Pinocchio's generalized gravity on the URDF
        import pinocchio as pin

        model = pin.buildModelFromUrdf(str(data_path("urdf", "px100.urdf")))
        q = pin.neutral(model)
        for name, value in zip(msg.name[:4], msg.position[:4]):
            q[model.joints[model.getJointId(name)].idx_q] = value
        gravity = pin.computeGeneralizedGravity(model, model.createData(), q)
        expected = [2.69 * round(1000 * gravity[model.joints[model.getJointId(n)].idx_v] / 1.4) for n in msg.name[:4]]
        np.testing.assert_allclose(msg.effort[:4], expected, rtol=0, atol=2.69 + 1e-9)  # one count
        assert abs(msg.effort[2]) > 100  # in the sleep pose the elbow holds the forearm (about 0.24 N·m)
        assert list(msg.effort[4:]) == [0.0] * 3  # the gripper's axis carries no weight; the fingers are 0 in xs_sdk
        loads = api.call("get_motor_registers", cmd_type="group", name="arm", reg="Present_Load").values
        np.testing.assert_allclose(np.array(loads) * 2.69, expected, rtol=0, atol=2.69 * 2)


def test_switching_to_position_mode_holds_and_back_to_velocity_starts_at_zero():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = _arm(runner, "modes_velocity.yaml")
        api = XsApiClient(runner)
        api.connect()
        api.pub_group.publish(JointGroupCommand(name="arm", cmd=[0.4, 0.2, 0.0, 0.0]))
        api.wait(1.0)
        api.call("set_operating_modes", cmd_type="group", name="arm", mode="position", profile_type="time",
                 profile_velocity=2000, profile_acceleration=300)
        q_switch = arm.bank.true_positions().copy()
        api.wait(3.0)
        assert np.max(np.abs(arm.bank.true_positions() - q_switch)) <= TICK / 2  # quantised goal, no motion
        api.call("set_operating_modes", cmd_type="group", name="arm", mode="velocity", profile_type="time",
                 profile_velocity=0, profile_acceleration=300)
        q_back = arm.bank.true_positions().copy()
        api.wait(2.0)
        np.testing.assert_array_equal(arm.bank.true_positions(), q_back)  # Goal_Velocity 0 after the switch
        assert api.call("get_motor_registers", cmd_type="group", name="arm", reg="Goal_Velocity").values.tolist() \
            == [0] * 4


def test_command_timeout_zeroes_a_stale_velocity_goal():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = _arm(runner, "modes_velocity.yaml", command_timeout_s=0.5)
        api = XsApiClient(runner)
        api.connect()
        api.pub_group.publish(JointGroupCommand(name="arm", cmd=[0.5, 0.0, 0.0, 0.0]))
        api.wait(0.3)
        assert arm.bank.goals["waist"] != 0.0  # within the timeout: still moving
        api.wait(0.3 + 2 * PERIOD)
        assert arm.bank.goals["waist"] == 0.0
        q = arm.bank.true_positions()[0]
        api.wait(1.0)
        assert arm.bank.true_positions()[0] == pytest.approx(q, abs=0.5 * 0.3)  # only the 0.3 s ramp down
        assert arm.bank.true_velocities()[0] == 0.0
