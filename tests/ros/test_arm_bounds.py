"""The embedded arm against issue 19's position-mode inputs, over real DDS on the fast sim clock.

Goals beyond the joints' limits, non-finite goals, trajectories too long, too large or too far in
time, and a gripper closed in PWM mode with nothing to stop it but its fingers. Oracles: the motor
config's registers (read with PyYAML), the URDF's finger limits, the XL430's Velocity_Limit (131 ×
0.229 rpm) and the joint states the node publishes. Time is the process's CPU time (``resource``).
"""

from __future__ import annotations

import math
import resource

import numpy as np
import pytest
import yaml
from builtin_interfaces.msg import Duration
from interbotix_xs_msgs.msg import JointGroupCommand, JointSingleCommand, JointTrajectoryCommand
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from tests.ros.helpers import fast_runner, ros_context
from tests.ros.xs_api_client import XsApiClient
from xsarm_twist.core.servo import dynamixel as dxl
from xsarm_twist.resources import data_path
from xsarm_twist.ros.arm_node import (
    MAX_TRAJECTORY_BYTES,
    MAX_TRAJECTORY_DURATION_S,
    MAX_TRAJECTORY_POINTS,
    ArmSimNode,
)

pytestmark = pytest.mark.timeout(180)
PERIOD = 0.01  # hardware joint-state period [s]
V_LIMIT = 131 * 0.229 * 2 * math.pi / 60  # [rad/s]
MOTORS = yaml.safe_load(data_path("config", "px100.yaml").read_text())["motors"]
ARM = ["waist", "shoulder", "elbow", "wrist_angle"]


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _arm(runner, modes="modes_position.yaml", **params):
    return runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(
        profile="hardware", mode_configs=str(data_path("config", modes)), **params)))


def _point(t, positions):
    ns = int(t * 1e9)
    return JointTrajectoryPoint(positions=positions, time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9))


def _arm_states(api, n0):
    msgs = api.states[n0:]
    return (np.array([[m.header.stamp.sec + m.header.stamp.nanosec * 1e-9] for m in msgs])[:, 0],
            np.array([m.position[:4] for m in msgs]), np.array([m.velocity[:4] for m in msgs]))


@pytest.mark.parametrize("goal", [[3.4e38, -1.88, 1.5, 0.8], [10.0, 10.0, 10.0, 10.0]], ids=["3.4e38", "ten"])
def test_position_goals_are_clamped_to_the_registers_and_reached_at_the_velocity_limit(goal):
    with ros_context() as ctx, fast_runner(ctx) as runner:
        _arm(runner)
        api = XsApiClient(runner)
        api.connect()
        api.call("set_operating_modes", cmd_type="group", name="arm", mode="position", profile_type="velocity",
                 profile_velocity=0, profile_acceleration=0)  # "unlimited": the servo's own limit remains
        n0 = len(api.states)
        api.pub_group.publish(JointGroupCommand(name="arm", cmd=goal))
        api.wait(4.0)
        _, q, v = _arm_states(api, n0)
        assert np.max(np.abs(v)) <= V_LIMIT + dxl.VELOCITY_UNIT  # reported in 0.229 rpm counts
        step = np.max(np.abs(np.diff(q, axis=0)))
        assert step <= V_LIMIT * PERIOD * 1.5 + dxl.RAD_PER_TICK  # 100 Hz states, stamp jitter, a tick
        urdf_upper = {"waist": 3.141582653589793, "shoulder": 1.8675022996339325, "elbow": 1.6057029118347832,
                      "wrist_angle": 2.1467549799530254}
        for i, j in enumerate(ARM):
            if goal[i] > 3.5:
                register = (MOTORS[j]["Max_Position_Limit"] - 2048) * math.pi / 2048
                assert q[-1, i] == pytest.approx(min(register, urdf_upper[j]), abs=dxl.RAD_PER_TICK)


def test_a_non_finite_goal_is_refused_with_a_warning_and_nothing_moves():
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = _arm(runner)
        api = XsApiClient(runner)
        api.connect()
        api.wait(2.5)  # at rest on its encoder ticks (the mode file's 2 s time profile)
        q0, goals = arm.bank.true_positions().copy(), arm.bank.goals
        for bad in (math.nan, math.inf):
            api.pub_group.publish(JointGroupCommand(name="arm", cmd=[0.0, bad, 0.0, 0.0]))
            api.pub_single.publish(JointSingleCommand(name="elbow", cmd=bad))
        api.wait(1.0)
        np.testing.assert_array_equal(arm.bank.true_positions(), q0)
        assert arm.bank.goals == goals
        assert arm._throttle.counts.get("group_value", 0) == 2 and arm._throttle.counts.get("single", 0) == 2


@pytest.mark.parametrize("case", ["points", "bytes", "duration"])
def test_trajectories_beyond_the_bounds_are_refused_with_the_bound_and_joint_states_go_on(case):
    """Issue 19: 3·10⁵ points stopped joint states for 24.9 s; a point at 2^31 s blocked every later
    trajectory until a mode switch."""
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = _arm(runner)
        api = XsApiClient(runner)
        api.connect()
        here = list(arm.bank.true_positions()[:4])
        if case == "points":
            points = [_point(k * 0.001, here) for k in range(MAX_TRAJECTORY_POINTS + 1)]
            bound = f"more than {MAX_TRAJECTORY_POINTS}"
        elif case == "bytes":
            wide = here + [0.0] * 20_000  # one point of 160 kB: the message exceeds the byte bound
            points = [_point(k * 0.1, wide) for k in range(8)]
            bound = f"more than {MAX_TRAJECTORY_BYTES}"
        else:
            points = [_point(0.0, here), _point(2.0**31 - 1, here)]
            bound = f"more than {MAX_TRAJECTORY_DURATION_S:g} s"
        n0 = len(api.states)
        cpu = _cpu_s()
        api.pub_traj.publish(JointTrajectoryCommand(cmd_type="group", name="arm", traj=JointTrajectory(points=points)))
        api.wait(1.0)
        assert _cpu_s() - cpu < 30.0  # the refusal costs what reading the message does, at most
        assert arm.trajectory_refusals and bound in arm.trajectory_refusals[-1]
        assert len(api.states) - n0 >= 0.9 / PERIOD  # joint states at their rate meanwhile
        # and the next trajectory runs
        goal = [here[0] + 0.2, *here[1:]]
        api.pub_traj.publish(JointTrajectoryCommand(cmd_type="group", name="arm", traj=JointTrajectory(
            points=[_point(0.0, here), _point(1.0, goal)])))
        api.wait(4.0)
        assert len(arm.trajectory_refusals) == 1
        assert arm.bank.true_positions()[0] == pytest.approx(dxl.quantize_position(goal[0]), abs=1e-12)


def test_a_trajectory_faster_than_the_servo_is_played_at_the_velocity_limit():
    """Issue 19: a 2-point trajectory to [5, 5, 5, 5] in 0.5 s ran at 12.5 rad/s."""
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = _arm(runner)
        api = XsApiClient(runner)
        api.connect()
        here = list(arm.bank.true_positions()[:4])
        api.call("set_motor_registers", cmd_type="group", name="arm", reg="Profile_Velocity", value=500)
        n0 = len(api.states)
        api.pub_traj.publish(JointTrajectoryCommand(cmd_type="group", name="arm", traj=JointTrajectory(
            points=[_point(0.0, here), _point(0.5, [5.0] * 4)])))
        api.wait(4.0)
        _, q, v = _arm_states(api, n0)
        assert np.max(np.abs(v)) <= V_LIMIT + dxl.VELOCITY_UNIT
        assert np.max(np.abs(np.diff(q, axis=0))) <= V_LIMIT * PERIOD * 1.5 + dxl.RAD_PER_TICK


@pytest.mark.parametrize("pwm", [-250.0, -885.0, 885.0])
def test_the_fingers_stop_at_their_urdf_limits_in_pwm_mode(pwm):
    """Interbotix's API closes the gripper in PWM mode and stops it by its own timer; a late timer
    (a loaded machine) drove the left finger to 0.0117 m, past its 0.015 m mechanical limit."""
    with ros_context() as ctx, fast_runner(ctx) as runner:
        arm = _arm(runner)
        api = XsApiClient(runner)
        api.connect()
        assert arm.bank.mode("gripper") == "pwm"
        finger = api.index["left_finger"]
        n0 = len(api.states)
        api.pub_single.publish(JointSingleCommand(name="gripper", cmd=pwm))  # and no timer to stop it
        api.wait(3.0)
        left = np.array([m.position[finger] for m in api.states[n0:]])
        right = np.array([m.position[api.index["right_finger"]] for m in api.states[n0:]])
        tol = 0.014 * dxl.RAD_PER_TICK  # one encoder tick of the horn (radius 14 mm) in finger travel
        assert left.min() >= 0.015 - tol and left.max() <= 0.037 + tol
        assert np.all(right == -left)
        assert left[-1] == pytest.approx(0.015 if pwm < 0 else 0.037, abs=tol)
        assert any(e.joint == "gripper" for e in arm.stop_events)
