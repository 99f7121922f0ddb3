"""The commander's state machine (xsarm_twist.core.dance.session) without ROS, one test per fault.

Each test plays a dance on the servo model (tests/core/dance/session_harness.py) and injects one
fault. The oracle is the model arm's TRUE positions and the commands that reached it, not what
the session reports about itself: the fault is named in the outcome, the zeros follow at once (in
the same batch of actions that names the fault) or within the stale timeout plus one check period
of the last fresh joint state, no joint comes within the margin of a stop, and no command of the
dance is sent after the fault.
"""

from __future__ import annotations

import numpy as np
import pytest
from session_harness import MS, Harness

from xsarm_twist.core import contract
from xsarm_twist.core.dance import load_dance, parse_dance_text
from xsarm_twist.core.dance.session import (
    FREEZE_RAD,
    MODE_POLL_S,
    Call,
    DanceSession,
    DriverKind,
    Fault,
    Outcome,
    Send,
    SessionConfig,
    State,
)
from xsarm_twist.core.model import px100_model
from xsarm_twist.core.monitor import JointSample
from xsarm_twist.resources import data_path

JOINTS = "joints: [waist, shoulder, elbow, wrist_angle]\n"
#: 8 s of waist at 0.3 rad/s, and the shoulder and elbow lifting the arm a little.
LONG = ("name: long\n" + JOINTS + "segments:\n"
        "  - {name: turn, duration: 8.0, velocity: [0.3, 0.05, -0.05, 0.0]}\n")
#: Zeros within the stale timeout plus one check period of the last fresh joint state [s].
ZERO_BOUND_S = contract.STALE_TIMEOUT_S + 0.02


def dance(text=LONG):
    return parse_dance_text(text, joint_names=px100_model().joint_names)


def running(h: Harness, after_s: float = 1.0) -> None:
    assert h.run(5.0, until=lambda: h.session.state is State.RUNNING), h.session.refusal
    h.run(after_s)


def nonzero_after(h: Harness, t_ns: int) -> list:
    return [(t, c) for t, c in h.sent if t > t_ns and np.any(c != 0.0)]


def first_zero_after(h: Harness, t_ns: int) -> int:
    return next(t for t, c in h.sent if t >= t_ns and not np.any(c))


def assert_outside_margins(h: Harness) -> None:
    d, joint = h.closest_to_a_limit()
    assert d > contract.LIMIT_MARGIN_RAD, f"{joint} came within {d:.4f} rad of its stop"


def test_the_handout_dance_on_the_hardware_model_is_done_as_predicted():
    h = Harness(load_dance(str(data_path("dances", "handout.yaml")), joint_names=px100_model().joint_names))
    h.run_to_end()
    assert h.session.outcome is Outcome.DONE, h.session.problems
    assert h.session.exit_code == 0 and h.finish is not None and h.finish.outcome is Outcome.DONE
    assert not np.any(h.sent[-1][1]) and not np.any(h.bank.true_velocities()[:4])
    assert_outside_margins(h)


def test_frozen_joint_states_while_velocity_is_commanded_stop_the_dance():
    """A relay that repeats the last positions with fresh stamps: the session must not integrate
    its resolved-rate loop on a state that does not respond."""
    h = Harness(dance())
    running(h)
    t_freeze = h.now_ns
    h.frozen_q = h.bank.read().positions[:4].copy()
    h.run_to_end()
    assert h.session.outcome is Outcome.ABORTED and h.session.faults == [Fault.FROZEN]
    assert "does not follow the commands" in h.session.problems[0]
    t_zero = first_zero_after(h, t_freeze)
    # the waist at 0.3 rad/s shows FREEZE_RAD of missing motion within this; then the zero at once
    bound = FREEZE_RAD / 0.05 * 1e9 + 0.1e9
    assert t_zero - t_freeze <= bound
    assert not nonzero_after(h, t_zero)
    h.run(0.5)  # the servo ramp (300 ms) ends
    assert np.all(h.bank.true_velocities()[:4] == 0.0)


def test_the_zeros_come_in_the_same_batch_of_actions_that_names_the_fault():
    h = Harness(dance())
    running(h)
    actions = h.session.signal("SIGTSTP", h.now_ns)
    assert [a for a in actions if isinstance(a, Send)] and all(not np.any(a.qdot) for a in actions
                                                                 if isinstance(a, Send))


@pytest.mark.parametrize("jump", [0.3, -0.3])
def test_a_joint_state_that_jumps_stops_the_dance(jump):
    h = Harness(dance())
    running(h)
    t = h.now_ns
    h.jump = np.array([0.0, jump, 0.0, 0.0])
    h.run_to_end()
    assert h.session.faults == [Fault.JUMP] and "jumped" in h.session.problems[0]
    # the mode is re-read first (a restarted driver may be in position mode): one tick more
    assert first_zero_after(h, t) - t <= h.state_period_ns + h.tick_ns and not nonzero_after(h, t + h.state_period_ns)


def test_joint_states_stamped_ahead_of_the_clock_stop_the_dance():
    h = Harness(dance())
    running(h)
    t = h.now_ns
    h.stamp_offset_ns = 300 * MS
    h.run_to_end()
    assert h.session.faults == [Fault.AHEAD] and "ahead of this node's clock" in h.session.problems[0]
    assert first_zero_after(h, t) - t <= h.state_period_ns


@pytest.mark.parametrize("offset_ms", [-90, 0, 90])
def test_zeros_within_the_stale_timeout_of_the_last_fresh_state_whatever_the_stamps(offset_ms):
    """Stamps inside the tolerance, early or late, then the driver dies (issue item 7)."""
    h = Harness(dance())
    running(h)
    h.stamp_offset_ns = offset_ms * MS
    h.run(0.5)
    h.silent = True
    t_last = h.now_ns
    h.run_to_end()
    assert h.session.faults == [Fault.GAP], h.session.problems
    assert first_zero_after(h, t_last) - t_last <= ZERO_BOUND_S * 1e9
    assert not nonzero_after(h, first_zero_after(h, t_last))


def test_stamps_that_step_back_stop_the_dance():
    h = Harness(dance())
    running(h)
    t = h.now_ns
    h.stamp_offset_ns = -300 * MS
    h.run_to_end()
    assert h.session.faults == [Fault.CLOCK_BACK] and "went back" in h.session.problems[0]
    assert not nonzero_after(h, t)


def test_joint_states_that_stop_and_come_back_never_resume_the_dance():
    h = Harness(dance())
    running(h)
    h.silent = True
    t_last = h.now_ns
    h.run(0.5)
    h.silent = False
    h.run_to_end()
    assert h.session.faults == [Fault.GAP]
    t_zero = first_zero_after(h, t_last)
    assert t_zero - t_last <= ZERO_BOUND_S * 1e9 and not nonzero_after(h, t_zero)


def test_a_mode_change_by_another_client_ends_the_commands_without_a_zero():
    """Position mode mid-dance: after the session learns it, nothing more is sent (a zero would
    be a goal of 0 rad), and it learns it within one poll period of get_robot_info."""
    h = Harness(dance())
    running(h)
    t = h.now_ns
    h.set_mode("position")
    h.run_to_end()
    assert h.session.outcome is Outcome.ABORTED and Fault.MODE in h.session.faults, h.session.problems
    after = [c for tc, c in h.sent if tc > t]
    assert len(after) <= MODE_POLL_S / 0.02 + 2, "commands kept going after the mode change"
    assert not any(not np.any(c) for c in after), "a zero, i.e. a goal of 0 rad, after the mode change"
    polls = [c for c in h.calls if c.service == contract.GET_ROBOT_INFO]
    assert len(polls) >= 2  # the probe, then the poll while dancing


def test_a_mode_change_reported_by_get_robot_info_is_named():
    h = Harness(dance())
    running(h)
    n = len(h.sent)
    actions = h.session.robot_info("position", "time")
    assert h.session.faults == [Fault.MODE] and "position mode" in h.session.problems[0]
    assert not [a for a in actions if isinstance(a, Send)] and len(h.sent) == n


def test_torque_off_by_another_client_gets_zeros_while_still_in_velocity_mode():
    h = Harness(dance())
    running(h)
    actions = h.session.registers("Torque_Enable", [1, 0, 1, 1])
    sends = [a for a in actions if isinstance(a, Send)]
    assert h.session.faults == [Fault.TORQUE] and sends and not any(np.any(a.qdot) for a in sends)


def test_the_torque_is_polled_while_dancing():
    h = Harness(dance())
    running(h, after_s=1.0)
    regs = [c.fields["reg"] for c in h.calls if c.service == contract.GET_MOTOR_REGISTERS]
    assert regs.count("Torque_Enable") >= int(1.0 / MODE_POLL_S) - 1


def test_another_publisher_on_the_command_topic_refuses_the_start_and_is_named():
    h = Harness(dance())
    h.intruder_name = "/px100/teleop"
    h.run_to_end()
    assert h.session.outcome is Outcome.REFUSED and "/px100/teleop" in h.session.refusal
    assert not nonzero_after(h, 0)


def test_a_publisher_that_appears_mid_dance_stops_it_and_is_named():
    h = Harness(dance())
    running(h)
    t = h.now_ns
    h.intruder_name = "/lab/second_dance"
    h.run_to_end()
    assert h.session.faults == [Fault.INTRUDER] and "/lab/second_dance" in h.session.problems[0]
    assert first_zero_after(h, t) - t <= 20 * MS and not nonzero_after(h, t + 20 * MS)


def test_commands_we_did_not_send_stop_the_dance():
    """A 50 Hz teleop the graph does not show (only its commands are seen)."""
    h = Harness(dance())
    running(h)
    t = h.now_ns
    h.intruder_cmd = np.array([0.0, 0.4, 0.0, 0.0])
    h.run(0.1)
    h.intruder_cmd = None
    h.run_to_end()
    assert h.session.faults == [Fault.INTRUDER] and "did not send" in h.session.problems[0]
    assert "0.400" in h.session.problems[0]
    assert first_zero_after(h, t) - t <= 20 * MS


def test_our_own_commands_seen_on_the_topic_are_recognised():
    h = Harness(dance())
    h.run_to_end()
    assert h.session.outcome is Outcome.DONE  # the harness echoes every command back


def test_a_restarted_driver_never_gets_the_old_dance():
    h = Harness(dance())
    running(h, after_s=2.0)
    t = h.now_ns
    h.restart_driver()
    h.run_to_end()
    assert h.session.outcome is Outcome.ABORTED
    assert h.session.faults[0] in (Fault.RESTART, Fault.JUMP), h.session.problems
    assert not nonzero_after(h, t)
    h.run(0.5)
    assert np.all(h.bank.true_velocities()[:4] == 0.0)


def test_a_restart_seen_only_in_the_graph_rereads_the_mode_before_a_zero():
    h = Harness(dance())
    running(h)
    h.state_publisher = "/px100/xs_sdk#restarted"
    t = h.now_ns
    h.answer_calls = False
    h.run(0.1)
    assert h.session.faults == [Fault.RESTART]
    assert not [c for tc, c in h.sent if tc > t], "a zero before the new driver's mode was known"
    actions = h.session.robot_info("velocity", "time")
    assert [a for a in actions if isinstance(a, Send)]  # velocity mode: now the zero is safe


@pytest.mark.parametrize("kind", ["SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGTSTP"])
def test_a_stop_signal_zeroes_then_stops(kind):
    h = Harness(dance())
    running(h)
    t = h.now_ns
    h._do(h.session.signal(kind, h.now_ns))
    h.run_to_end()
    assert h.session.outcome is Outcome.STOPPED and h.session.faults == [Fault.SIGNAL]
    assert first_zero_after(h, t) == t and not nonzero_after(h, t)
    assert h.session.exit_code == 0
    h.run(0.5)
    assert np.all(h.bank.true_velocities()[:4] == 0.0)


def test_ctrl_z_is_explained():
    h = Harness(dance())
    running(h)
    actions = h.session.signal("SIGTSTP", h.now_ns)
    assert any("Ctrl-Z" in a.message for a in actions if hasattr(a, "message"))


#: Shoulder up from the sleep pose towards its upper limit (1.8675 rad), predicted to stop 0.078 rad
#: before it (51 Goal_Velocity units of 0.0239808 rad/s for 3 s).
TOWARDS_A_STOP = ("name: towards\n" + JOINTS + "segments:\n"
                  "  - {name: up, duration: 3.0, velocity: [0.0, 1.2231, 0.0, 0.0]}\n")


@pytest.mark.parametrize("stall_at_s", [1.0, 2.0, 2.7, 2.8, 2.9])
def test_a_stall_of_the_commander_is_bounded_by_the_arm_timeout_outside_the_margin(stall_at_s):
    """SIGSTOP for 0.9 s: the arm's 0.5 s command timeout zeroes the last command, and the filter
    kept that command safe to hold for 0.5 s plus the ramp."""
    h = Harness(dance(TOWARDS_A_STOP), command_timeout_s=contract.ARM_COMMAND_TIMEOUT_S)
    running(h, after_s=stall_at_s)
    h.stalled = True
    h.run(0.9)
    h.stalled = False
    h.run_to_end()
    assert h.session.faults == [Fault.STALL], h.session.problems
    h.run(0.5)
    assert_outside_margins(h)
    assert np.all(h.bank.true_velocities()[:4] == 0.0)


def test_without_the_persistence_rule_the_same_stall_reaches_the_margin():
    """The oracle above is not vacuous: with the filter's hold one period long, it fails."""
    h = Harness(dance(TOWARDS_A_STOP), config=SessionConfig(command_persist_s=None),
                command_timeout_s=contract.ARM_COMMAND_TIMEOUT_S)
    running(h, after_s=2.8)
    h.stalled = True
    h.run(0.9)
    h.stalled = False
    h.run_to_end()
    assert h.closest_to_a_limit()[0] <= contract.LIMIT_MARGIN_RAD


@pytest.mark.parametrize("step_s", [1.0, -1.0])
def test_a_node_clock_step_stops_the_dance(step_s):
    h = Harness(dance())
    running(h)
    n = len(h.sent)
    h.now_ns += int(step_s * 1e9)
    h.run_to_end()
    assert h.session.outcome is Outcome.ABORTED
    assert h.session.faults[0] in (Fault.STALL, Fault.CLOCK, Fault.GAP, Fault.CLOCK_BACK), h.session.problems
    after = [c for _, c in h.sent[n:]]
    first_zero = next(i for i, c in enumerate(after) if not np.any(c))
    assert first_zero <= 1 and not any(np.any(c) for c in after[first_zero:])


def test_a_dance_from_a_pose_it_cannot_leave_safely_is_refused_before_any_motion():
    h = Harness(dance(TOWARDS_A_STOP), q0=(0.0, 0.5, 0.0, 0.0))
    h.run_to_end()
    assert h.session.outcome is Outcome.REFUSED and not nonzero_after(h, 0)


def test_the_probe_asks_the_driver_for_mode_and_profile():
    h = Harness(dance())
    h.run(1.0)
    asked = [(c.service, c.fields.get("reg")) for c in h.calls][:3]
    assert asked == [(contract.GET_ROBOT_INFO, None), (contract.GET_MOTOR_REGISTERS, "Profile_Acceleration"),
                     (contract.GET_MOTOR_REGISTERS, "Profile_Velocity")]
    assert all(isinstance(c, Call) for c in h.calls)


def test_a_position_mode_arm_is_refused_without_switch_modes_and_gets_no_command():
    h = Harness(dance())
    h.set_mode("position")
    h.run_to_end()
    assert h.session.outcome is Outcome.REFUSED and "position mode" in h.session.refusal
    assert h.sent == []


def test_switch_modes_switches_and_switches_back_without_a_zero_after():
    h = Harness(dance("name: short\n" + JOINTS + "segments:\n  - {name: turn, duration: 1.0, velocity: [0.3, 0, 0, 0]}\n"),
                config=SessionConfig(switch_modes=True))
    h.set_mode("position")
    h.run_to_end()
    assert h.session.outcome is Outcome.DONE, h.session.problems
    assert h.bank.mode("waist") == "position"
    restore = [c for c in h.calls if c.service == contract.SET_OPERATING_MODES][-1]
    assert restore.fields["mode"] == "position"


def test_session_rejects_bad_settings():
    with pytest.raises(ValueError, match="stale_timeout_s"):
        SessionConfig(stale_timeout_s=0.0)
    with pytest.raises(ValueError, match="command_persist_s"):
        SessionConfig(command_persist_s=float("nan"))


def test_a_joint_state_before_the_clock_runs_is_kept():
    s = DanceSession(dance(), px100_model())
    s.joint_state(JointSample(0, np.zeros(4), None), 0)
    assert s.state_age(10**9) == pytest.approx(1.0)


# ----------------------------------------------------------------------------- the driver's kind
INTERBOTIX_REGISTERS = ("Profile_Velocity", "Profile_Acceleration")


@pytest.mark.parametrize("driver, answered, kind", [
    ("/px100/xs_sdk", None, DriverKind.XS_SDK),
    ("/px100/xs_sdk_sim", None, DriverKind.OURS),
    ("/px100/xs_sdk_sim", INTERBOTIX_REGISTERS, DriverKind.INTERBOTIX_SIM),
    ("/px100/someone_else", None, DriverKind.UNKNOWN),
])
def test_the_driver_kind_is_told_by_its_name_and_the_registers_it_answers(driver, answered, kind):
    h = Harness(dance(), driver=driver, registers_answered=answered)
    running(h, after_s=0.1)
    assert h.session.driver_kind is kind
    assert h.session.servo.ramps == (kind is not DriverKind.INTERBOTIX_SIM)


def test_the_handout_dance_on_interbotix_s_simulator_is_done():
    """xs_sdk_sim.py (no ramp, no truncation, 30 Hz): predicted with its own servo model."""
    handout = load_dance(str(data_path("dances", "handout.yaml")), joint_names=px100_model().joint_names)
    h = Harness(handout, profile="interbotix-sim", registers_answered=INTERBOTIX_REGISTERS)
    h.run_to_end()
    assert h.session.driver_kind is DriverKind.INTERBOTIX_SIM
    assert h.session.outcome is Outcome.DONE, h.session.problems

