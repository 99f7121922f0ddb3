"""The dance commander: plays a dance in velocity mode, safely, and always stops the arm.

Sequence: wait for joint states (and, on sim time, for ``/clock``) → ask the arm for its
``arm`` group's mode and profile (``get_robot_info``, then ``get_motor_registers``
Profile_Acceleration; the mode file ``mode_config`` only as a fallback, with a warning) →
predict the dance from the *current* state through that servo ramp and refuse it, before any
motion, if it would come within the margin of a joint limit, exceed a velocity limit or come too
close to the straight arm (:func:`xsarm_twist.core.dance.check_dance_on_arm`, the one check that
``xsarm-twist dance --check``, ``singularities`` and ``demo`` use too) → optionally switch the group to velocity mode → play the
commands at the instants the prediction used, as the prediction computed them
(:class:`xsarm_twist.core.dance.DancePlayer`: joint segments precomputed, twist segments by resolved
rate from the measured joint states) through the safety filter → zeros, confirmed by the joint states showing the arm at rest → only then, optionally,
back to the original mode. After that switch nothing more is sent: in position mode a zero
would be a goal of 0 rad.

Honest endings: the result is ``done`` only if the dance ran as predicted. Commands zeroed for
stale joint states, joint states rejected as implausible, the arm more than
``prediction_tolerance_rad`` away from the prediction along the way or at the end, a clock that
jumps (e.g. a lock-stepped ``sim --fast`` clock racing ahead of this process), an arm that
restarted mid-dance: each ends as ``incomplete`` or ``aborted`` with figures, and ``main``
returns 1.

Command stream: a command is sent when it changes, and repeated every ``keepalive_s`` (0.2 s)
otherwise, so that a supervisor with a 0.5 s command timeout never zeroes a live dance.

Stale check on its own fast timer (``state_check_period_s``, steady clock): at any dance rate
the zeros follow ``stale_timeout_s`` + one check period after the joint states stop.

Every way out (end, refusal, SIGINT, SIGTERM, SIGHUP, SIGQUIT, an exception, the context shut
down) commands zero velocity first (:func:`xsarm_twist.ros.node_utils.run_node`).

Publishes ``/<robot>/commands/joint_group`` (``interbotix_xs_msgs/JointGroupCommand``, group
``arm``) and the current segment name on ``/<robot>/dance/phase`` (``std_msgs/String``); in twist
segments, at every tick, the task velocity asked for on ``/<robot>/twist/commanded``
(``TwistStamped``, frame ``world``: linear = velocity of the ee_gripper_link origin [m/s], angular.y
= the pitch rate [rad/s], angular.x/z = 0), the point path error p_ref − p on
``/<robot>/twist/path_error`` (``Vector3Stamped`` [m], world) and the pitch error θ_ref − θ on
``/<robot>/twist/pitch_error`` (``std_msgs/Float64`` [rad]), where
``/<robot>`` is ``/<robot_name>`` for a node in the root namespace and the node's namespace otherwise
(:func:`xsarm_twist.ros.node_utils.arm_prefix`).
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from interbotix_xs_msgs.msg import JointGroupCommand
from interbotix_xs_msgs.srv import OperatingModes, RegisterValues, RobotInfo
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from xsarm_twist.core import contract
from xsarm_twist.core.contract import LIMIT_MARGIN_RAD
from xsarm_twist.core.dance import (
    Dance,
    DanceError,
    DancePlayer,
    check_dance_on_arm,
    command_times,
    load_dance,
)
from xsarm_twist.core.dance.handover import CheckedStart
from xsarm_twist.core.kinematics import elbow_singular_angle, straight_arm_distance
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.safety import STALE, SafetyConfig, SafetyFilter, ServoRamp
from xsarm_twist.resources import data_path
from xsarm_twist.ros.conversions import MessageError, joint_sample, ns_to_stamp, twist_stamped
from xsarm_twist.ros.node_utils import STATE_QOS, Throttle, arm_namespace, declare, run_node

PHASE_QOS = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
#: Slack when comparing clock times [s]: node times are float seconds since the epoch (~1.8e9 s,
#: resolved to ~0.4 µs), so "0.2 s later" must not miss by a rounding error and wait a tick more.
TIME_SLACK_S = 1e-6
#: How many zero commands are sent on the way out (a lost message must not leave the arm moving).
ZERO_REPEATS = 3
#: How long the way out waits for proof that the arm stopped [s]. Fast DDS acknowledges a
#: reliable sample only at the writer's next periodic heartbeat (3 s by default), which is why
#: acknowledgements took 1.7-3.0 s; joint states that show the arm at rest come within a few
#: of its periods, and either proves the zeros arrived.
STOP_CONFIRM_TIMEOUT_S = 4.0
#: A joint is at rest when it moved less than this between two joint states [rad] (2 encoder ticks).
REST_TOLERANCE_RAD = 0.0031
#: In real time, a commander this late [s] stops the dance (something is badly wrong).
MAX_REAL_TIME_LAG_S = 1.0
#: ... for at least this long [s], after the zeros.
REST_WINDOW_S = 0.15
#: A joint-state stamp this far ahead of the node clock is rejected [s].
FUTURE_STAMP_TOLERANCE_S = 0.5


class DanceCommanderNode(Node):
    """Play a dance on the ``arm`` group in velocity mode behind the safety filter.

    Args:
        model: The robot model (default: the PX100 from the URDF).
        dance: The dance, already parsed (by ``xsarm-twist dance`` or ``demo``); None: the node
            reads the parameter ``dance_file`` (default: the handout's dance), as when started
            alone with ``ros2 run``. A given dance is not read again; ``dance_file`` then only
            names it in the log.
        **kwargs: For :class:`rclpy.node.Node` (``parameter_overrides``, ``namespace``, ...).

    Raises:
        DanceError: the dance file is invalid, the dance names a joint the model does not have,
            or a parameter is out of range.
    """

    def __init__(self, model: RobotModel | None = None, dance: Dance | None = None,
                 checked: CheckedStart | None = None, **kwargs):
        super().__init__("dance_commander", **kwargs)
        # a pre-flight verdict of this very dance (xsarm-twist demo's): taken instead of a second
        # prediction when the arm's first joint state, servo ramp, margin and compensation are the
        # ones it was computed with (CheckedStart.applies_to), else the node computes its own
        self._checked, self._given_dance = checked, dance
        self.robot = declare(self, "robot_name", "px100")
        self.group = declare(self, "group", "arm")
        self.dance_file = declare(self, "dance_file", "") or (
            dance.source if dance is not None else str(data_path("dances", "handout.yaml")))
        self.switch_modes = bool(declare(self, "switch_modes", False))
        self.mode_config = declare(self, "mode_config", "") or str(data_path("config", "modes_velocity.yaml"))
        self.margin = float(declare(self, "limit_margin", LIMIT_MARGIN_RAD))
        self.stale_timeout = float(declare(self, "stale_timeout_s", contract.STALE_TIMEOUT_S))
        self.start_delay = float(declare(self, "start_delay_s", 0.0))
        self.wait_timeout = float(declare(self, "wait_for_state_s", 10.0))
        self.keepalive = float(declare(self, "keepalive_s", contract.KEEPALIVE_S))
        self.tolerance = float(declare(self, "prediction_tolerance_rad", 0.1))
        self.check_period = float(declare(self, "state_check_period_s", 0.02))
        self.max_lag_periods = float(declare(self, "max_tick_lag_periods", 3.0))
        self.probe_timeout = float(declare(self, "probe_timeout_s", 2.0))
        # twist segments compensate the servo ramp and goal truncation the arm reports; false for
        # servos that follow every command at once and exactly (the simulator's ideal profile)
        self.compensate_servo = bool(declare(self, "compensate_servo", True))
        for name, value in (("limit_margin", self.margin), ("stale_timeout_s", self.stale_timeout),
                            ("keepalive_s", self.keepalive), ("prediction_tolerance_rad", self.tolerance),
                            ("state_check_period_s", self.check_period), ("wait_for_state_s", self.wait_timeout)):
            if not (np.isfinite(value) and value > 0) and not (name == "limit_margin" and value == 0):
                raise DanceError(f"parameter {name} must be a positive number, got {value}")
        self.model = model or px100_model()
        self.joint_names = list(self.model.joint_names)

        self.dance = load_dance(self.dance_file, joint_names=self.joint_names) if dance is None else dance
        if list(self.dance.joints) != self.joint_names:
            self.dance = self.dance.reordered(self.joint_names)
        # The exact instants the prediction uses; the ticks send the player's commands at these and
        # nothing else (joint segments: the precomputed values; twist segments: from the joint states).
        self._times = command_times(self.dance)
        self._player: DancePlayer | None = None
        self._peak_command = 0.0
        self._q3_singular = elbow_singular_angle(self.model)
        self._elbow = self.model.index_of("elbow")
        ns = self.arm_ns = arm_namespace(self, self.robot)  # /<robot> in the root namespace, else the node's
        self.cmd_pub = self.create_publisher(JointGroupCommand, f"{ns}/commands/joint_group", STATE_QOS)
        self.phase_pub = self.create_publisher(String, f"{ns}/{contract.DANCE_PHASE}", PHASE_QOS)
        self.twist_pub = self.create_publisher(TwistStamped, f"{ns}/{contract.TWIST_COMMANDED}", STATE_QOS)
        self.path_error_pub = self.create_publisher(Vector3Stamped, f"{ns}/{contract.TWIST_PATH_ERROR}", STATE_QOS)
        self.pitch_error_pub = self.create_publisher(Float64, f"{ns}/{contract.TWIST_PITCH_ERROR}", STATE_QOS)
        self.twist_ticks = 0
        self.max_path_error_m = 0.0
        self.create_subscription(JointState, f"{ns}/joint_states", self._on_joint_state, STATE_QOS)
        self.modes_client = self.create_client(OperatingModes, f"{ns}/set_operating_modes")
        self.info_client = self.create_client(RobotInfo, f"{ns}/get_robot_info")
        self.registers_client = self.create_client(RegisterValues, f"{ns}/get_motor_registers")
        self._throttle = Throttle(self)

        # waiting → probing → (switching) → running → stopping → (restoring) → finished
        self.state = "waiting"
        self.outcome: str | None = None  # done | incomplete | aborted | refused | stopped
        self.finished = False
        self.refusal: str | None = None
        self.problems: list[str] = []
        self.phase: str | None = None
        self.filter_flags: dict[str, int] = {}
        self.commands_sent = 0
        self.rejected_states = 0
        self.max_deviation = 0.0
        self.servo: ServoRamp | None = None
        self.servo_source = ""
        self.prediction = None
        self.safety: SafetyFilter | None = None
        self._group_mode: str | None = None  # as the arm reports it; None = not known
        self._original_mode: tuple | None = None  # (mode, profile_type, PV, PA) to restore
        self._switched = False
        self._q: np.ndarray | None = None
        self._q_stamp_ns: int | None = None
        self._q_seen_wall = 0.0
        self._rest_votes = 0
        self._rest_ref = None
        self._t_created_wall = time.monotonic()
        self._t_created_ns: int | None = None
        self._t_start_ns: int | None = None
        self._tick = 0
        self._last_tick_ns: int | None = None
        self.late_ticks = 0
        self.max_lag_s = 0.0
        self._last_sent: np.ndarray | None = None
        self._last_sent_s = 0.0
        self._q_seen_s = 0.0
        self._stale_zeroed = 0
        self._futures: dict[str, object] = {}
        self._probe_started = 0.0
        self._ready_since = 0.0
        self._stop_started: float | None = None
        self._stop_sent_ns = 0
        self._deviation_at: tuple[float, str, float] | None = None
        self._behind: tuple[float, str, float, float] | None = None
        self._readers = 0  # most readers of our commands seen (the arm, a supervisor, ...)
        self._period = 1.0 / float(self.dance.rate_hz)
        self.timer = self.create_timer(self._period, self._on_tick)
        # The fast timer (node clock, so a lock-stepped run stays deterministic): stale check,
        # keep-alive, probe and stop sequence, whatever the dance rate.
        self.fast_timer = self.create_timer(self.check_period, self._on_fast)
        # The watchdog (steady clock): a sim clock that never starts or stops advancing.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.watchdog = self.create_timer(0.1, self._on_watchdog, clock=steady)
        self._clock_seen = (0, time.monotonic())  # (node clock ns, wall s when it last advanced)
        self.get_logger().info(
            f"dance '{self.dance.name}' ({self.dance.duration:.1f} s, {len(self.dance.segments)} segments) "
            f"from {self.dance_file}; commands at {self.dance.rate_hz:g} Hz"
        )

    # ------------------------------------------------------------------ inputs
    def _on_joint_state(self, msg: JointState) -> None:
        try:
            s = joint_sample(msg, self.joint_names)
        except MessageError as exc:
            self._throttle.warn("js", f"joint_states ignored: {exc}")
            return
        now = self.get_clock().now().nanoseconds
        clock_running = now > 0
        if clock_running and (s.stamp_ns - now) * 1e-9 > FUTURE_STAMP_TOLERANCE_S:
            self.rejected_states += 1
            self._throttle.warn("future", f"joint state stamped {(s.stamp_ns - now) * 1e-9:.3f} s in the future "
                                f"of this node's clock rejected ({self.rejected_states} so far)")
            return
        if self._q_stamp_ns is not None and s.stamp_ns <= self._q_stamp_ns:
            back = (self._q_stamp_ns - s.stamp_ns) * 1e-9
            if self.state == "running" and back > 1.0:
                self._abort(f"joint-state stamps went back by {back:.3f} s: the arm (or its simulator) restarted")
            return
        if self._q is not None and self._q_stamp_ns is not None:
            gap = (s.stamp_ns - self._q_stamp_ns) * 1e-9
            jump = np.abs(s.q - self._q)
            reach = np.asarray(self.model.velocity_limits) * min(gap, 1.0) * 1.5 + 0.05
            if self.state == "running" and np.any(jump > reach):
                j = int(np.argmax(jump - reach))
                self._abort(f"{self.joint_names[j]} jumped by {jump[j]:.3f} rad in {gap:.3f} s: the arm "
                            "(or its simulator) restarted or was moved; the dance is not continued")
            if self.state == "stopping" and s.stamp_ns > self._stop_sent_ns:
                self._update_rest(s)
        self._q, self._q_stamp_ns = s.q, s.stamp_ns
        self._q_seen_s = self._now_s()
        self._q_seen_wall = time.monotonic()
        if self.state == "running" and self.prediction is not None and self._t_start_ns is not None:
            self._track(s.stamp_ns, s.q)

    def _update_rest(self, s) -> None:
        """At rest: within REST_TOLERANCE_RAD for REST_WINDOW_S (and reported velocities ~0)."""
        moving = s.qdot is not None and np.any(np.abs(s.qdot) > 0.012)
        if self._rest_ref is None or moving or np.any(np.abs(s.q - self._rest_ref[1]) > REST_TOLERANCE_RAD):
            self._rest_ref = (s.stamp_ns, s.q.copy())
            self._rest_votes = 0
        elif (s.stamp_ns - self._rest_ref[0]) * 1e-9 >= REST_WINDOW_S:
            self._rest_votes = 2

    def _track(self, stamp_ns: int, q: np.ndarray) -> None:
        t = (stamp_ns - self._t_start_ns) * 1e-9
        if t < 0:
            return
        dev = self.prediction.deviation(t, q)
        # along the way the ramp may lag the prediction by up to v·τ/2 on an arm without a ramp
        allow = self.tolerance + (self.servo.ramp_duration(0.0, 1.0) if self.servo else 0.0) * \
            self._peak_command if len(self._times) else self.tolerance
        j = int(np.argmax(dev))
        if dev[j] > self.max_deviation:
            self.max_deviation = float(dev[j])
            self._deviation_at = (t, self.joint_names[j], float(dev[j]))
        if dev[j] > allow:
            if self._behind is None or dev[j] - allow > self._behind[2] - self._behind[3]:
                self._behind = (t, self.joint_names[j], float(dev[j]), allow)
            self._throttle.warn("behind", f"{self.joint_names[j]} is {dev[j]:.3f} rad from its predicted "
                                f"position at t={t:.2f} s (tolerance {allow:.3f} rad)")

    # ------------------------------------------------------------------ timers
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_fast(self) -> None:
        now = self._now_s()
        if self.state == "running":
            age = self._state_age()
            if self._last_sent is not None and np.any(self._last_sent != 0.0) and age is not None \
                    and age > self.stale_timeout:
                self._zero_for_stale(f"joint states {age:.3f} s old (timeout {self.stale_timeout:g} s)")
            elif self._last_sent is not None and now - self._last_sent_s >= self.keepalive - TIME_SLACK_S:
                self._send(self._last_sent, force=True)
        elif self.state == "stopping":
            self._progress_stop(now)
        elif self.state == "restoring":
            fut = self._futures.get("restore")
            if fut is None or fut.done() or now - self._stop_started > STOP_CONFIRM_TIMEOUT_S + 5.0:
                if fut is not None and not fut.done():
                    self.problems.append("the switch back to the original mode was not answered")
                self._complete()
        elif self.state in ("probing", "switching", "ready"):
            self._on_tick()

    def _zero_for_stale(self, why: str) -> None:
        self._stale_zeroed += 1
        self.filter_flags[STALE] = self.filter_flags.get(STALE, 0) + 1
        self._throttle.warn("stale", f"{why}: commanding zero")
        self._send(np.zeros(len(self.joint_names)), force=True)

    def _on_watchdog(self) -> None:
        wall = time.monotonic()
        ns = self.get_clock().now().nanoseconds
        if ns != self._clock_seen[0]:
            self._clock_seen = (ns, wall)
        stalled = wall - self._clock_seen[1]
        if self.state == "waiting" and wall - self._t_created_wall > self.wait_timeout + 1.0:
            if ns == 0:
                self._refuse("use_sim_time is set but no /clock arrived within "
                             f"{self.wait_timeout:g} s: is the simulator running (xsarm-twist sim --fast)?")
            elif self._q is None:
                self._refuse(f"no joint states on {self.arm_ns}/joint_states within {self.wait_timeout:g} s")
        elif stalled > 1.0 and self.state == "running":
            # the node clock stopped (sim time without /clock): its timers stop too
            if self._last_sent is not None and np.any(self._last_sent != 0.0) and \
                    wall - self._q_seen_wall > self.stale_timeout:
                self._zero_for_stale(f"the clock stopped and no joint state for {wall - self._q_seen_wall:.3f} s")
            self._abort(f"the clock stopped advancing ({stalled:.1f} s): is /clock still published?")
        elif stalled > STOP_CONFIRM_TIMEOUT_S and self.state in ("stopping", "restoring", "probing", "switching",
                                                                 "ready"):
            self.problems.append(f"the clock stopped advancing for {stalled:.1f} s")
            if self.state in ("probing", "switching", "ready"):
                self._refuse("the clock stopped advancing before the dance could start")
            else:
                self._complete()

    def _state_age(self) -> float | None:
        if self._q_stamp_ns is None:
            return None
        now = self.get_clock().now().nanoseconds
        return (now - self._q_stamp_ns) * 1e-9

    # ------------------------------------------------------------------ state machine
    def _on_tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        if self._t_created_ns is None:
            self._t_created_ns = now
        if self.state == "waiting":
            self._wait(now)
        elif self.state == "probing":
            self._probe()
        elif self.state == "switching":
            fut = self._futures.get("switch")
            if fut is not None and fut.done():
                self._switched = True
                self._group_mode = "velocity"
                self._ready()
            elif self._now_s() - self._probe_started > self.probe_timeout + 5.0:
                self._refuse("set_operating_modes did not answer")
        elif self.state == "ready":
            age = self._state_age()
            if age is not None and age <= self.stale_timeout / 2:
                self._begin(now)
            elif self._now_s() - self._ready_since > self.wait_timeout:
                self._refuse(f"no fresh joint state within {self.wait_timeout:g} s after the check")
        elif self.state == "running":
            self._run(now)

    def _wait(self, now: int) -> None:
        if self._q is None or now == 0:
            return
        if (now - self._t_created_ns) * 1e-9 < self.start_delay:
            return
        self.state = "probing"
        self._probe_started = self._now_s()
        self._probe()

    def _probe(self) -> None:
        """Read the group's mode, profile type and Profile_Acceleration from the arm."""
        waited = self._now_s() - self._probe_started
        if "info" not in self._futures and self.info_client.service_is_ready():
            self._futures["info"] = self.info_client.call_async(RobotInfo.Request(cmd_type="group", name=self.group))
        if "regs" not in self._futures and self.registers_client.service_is_ready():
            self._futures["regs"] = self.registers_client.call_async(
                RegisterValues.Request(cmd_type="group", name=self.group, reg="Profile_Acceleration"))
        if "pv" not in self._futures and self.registers_client.service_is_ready():
            self._futures["pv"] = self.registers_client.call_async(
                RegisterValues.Request(cmd_type="group", name=self.group, reg="Profile_Velocity"))
        info, regs = self._futures.get("info"), self._futures.get("regs")
        if regs is None and info is not None and info.done() and not self._arm_has_registers_service():
            regs = "absent"  # the arm answered but serves no get_motor_registers: do not wait for it
        pending = [f for f in (info, regs) if f is not None and f != "absent" and not f.done()]
        if pending and waited < self.probe_timeout:
            return
        if (info is None or regs is None) and waited < self.probe_timeout:
            return
        mode = ptype = None
        if info is not None and info.done() and info.result() is not None and info.result().mode:
            mode, ptype = info.result().mode, info.result().profile_type or "velocity"
        pa = None
        if regs not in (None, "absent") and regs.done() and regs.result() is not None and len(regs.result().values):
            values = set(int(v) for v in regs.result().values)
            pa = max(values)  # the slowest ramp of the group coasts furthest
        fallback = self._mode_file_profile()
        if mode is None:
            self.get_logger().warning(f"{self.arm_ns}/get_robot_info did not answer: the group's mode is not known")
        if pa is None or ptype is None:
            ptype = ptype or fallback[0]
            pa = fallback[1] if pa is None else pa
            self.get_logger().warning(
                f"the arm did not report Profile_Acceleration (get_motor_registers): assuming "
                f"{ptype} profile {pa} from {self.mode_config}")
            self.servo_source = f"mode file {self.mode_config}"
        else:
            self.servo_source = "the arm's registers"
        self._group_mode = mode
        self.servo = ServoRamp.xs_sdk(ptype, pa)
        pv, fut = fallback[2], self._futures.get("pv")
        if fut is not None and fut.done() and fut.result() is not None and len(fut.result().values):
            pv = int(fut.result().values[0])
        self._original_mode = (mode, ptype, pv, pa)
        self._validate_and_start()

    def _arm_has_registers_service(self) -> bool:
        """True unless the node that serves get_robot_info serves no get_motor_registers (the
        graph's plain service list also names services that only have clients, like ours)."""
        info, regs = self.info_client.srv_name, self.registers_client.srv_name
        try:
            for name, ns in self.get_node_names_and_namespaces():
                if name == self.get_name() and ns == self.get_namespace():
                    continue
                served = {s for s, _ in self.get_service_names_and_types_by_node(name, ns)}
                if info in served:
                    return regs in served
        except Exception:  # a node that left meanwhile: keep waiting for the timeout
            return True
        return True

    def _mode_file_profile(self) -> tuple[str, int, int]:
        from xsarm_twist.sim.configs import ModeSettings, load_mode_config

        try:  # the simulator's own reader: bounded YAML, checked fields, the driver's defaults
            g = load_mode_config(self.mode_config).groups.get(self.group, ModeSettings())
            return (g.profile_type, g.profile_acceleration, g.profile_velocity)
        except Exception as exc:  # a missing or bad file: the xs_sdk default, said out loud
            self.get_logger().warning(f"mode file {self.mode_config} unreadable ({exc}): assuming "
                                      "time profile 300 ms")
            return ("time", 300, 2000)

    def _validate_and_start(self) -> None:
        if self._group_mode not in (None, "velocity") and not self.switch_modes:
            self._refuse(f"group '{self.group}' is in {self._group_mode} mode: velocity commands would be "
                         "position goals; start the arm with a velocity mode file or pass --switch-modes")
            return
        try:
            checked = self._checked
            if checked is not None and checked.applies_to(self._given_dance, self.model, self._q, servo=self.servo,
                                                          margin=self.margin, compensate_servo=self.compensate_servo):
                verdict = checked.verdict  # the same computation, already done
                self.get_logger().info("pre-flight verdict taken: the arm's start, servo ramp and margin are "
                                       "the ones it was computed from")
            else:
                verdict = check_dance_on_arm(self.dance, self.model, self._q, margin=self.margin,
                                             servo=self.servo, compensate_servo=self.compensate_servo)
            self.prediction = verdict.raise_if_refused()
        except DanceError as exc:
            self._refuse(str(exc))
            return
        self._peak_command = float(np.max(np.abs(self.prediction.qdot_cmd)))
        # the control law the prediction used, with the same servo ramp
        self._player = DancePlayer(self.dance, self.model, self.servo, self.compensate_servo)
        self.safety = SafetyFilter(SafetyConfig.from_model(
            self.model, position_margin=self.margin, stale_timeout=self.stale_timeout, servo=self.servo))
        self.get_logger().info(
            f"servo ramp: {self.servo.profile_type} profile, Profile_Acceleration {self.servo.profile_acceleration} "
            f"(from {self.servo_source}); predicted end pose "
            + ", ".join(f"{n}={v:.3f}" for n, v in zip(self.joint_names, self.prediction.end_q)) + " rad")
        if self.switch_modes and self._group_mode != "velocity":
            if not self.modes_client.service_is_ready():
                self._refuse(f"{self.arm_ns}/set_operating_modes is not available for --switch-modes")
                return
            _, ptype, pv, pa = self._original_mode
            self._futures["switch"] = self.modes_client.call_async(OperatingModes.Request(
                cmd_type="group", name=self.group, mode="velocity", profile_type=ptype,
                profile_velocity=pv, profile_acceleration=pa))
            self.state = "switching"
            return
        self._ready()

    def _ready(self) -> None:
        """Start at the next tick with a fresh joint state (the prediction took a while, and no
        callback ran meanwhile)."""
        self.state = "ready"
        self._ready_since = self._now_s()

    def _begin(self, now: int) -> None:
        self.state = "running"
        self._t_start_ns = now
        self._tick = 0
        self._last_tick_ns = None
        self.timer.reset()  # ticks at exactly start + k·period
        self.get_logger().info(f"dance '{self.dance.name}' starts")
        self._run(now)

    def _run(self, now: int) -> None:
        expected = self._tick * self._period
        elapsed = (now - self._t_start_ns) * 1e-9
        lag = elapsed - expected
        sim_time = bool(self.get_parameter("use_sim_time").value)
        if (sim_time and lag > self.max_lag_periods * self._period) or lag > MAX_REAL_TIME_LAG_S \
                or lag < -self._period:
            self._abort(f"the clock advanced {elapsed:.3f} s in {self._tick} ticks of {self._period:g} s: this "
                        "process cannot follow it (a lock-stepped --fast clock runs ahead of a separate "
                        "commander); the dance would be distorted, so it is stopped. Run it in real time, "
                        "or with xsarm-twist demo --fast")
            return
        if self._last_tick_ns is not None and self.safety is not None:
            held = (now - self._last_tick_ns) * 1e-9 - self._period
            if held > 0.0:  # the last command was held longer than a period: so does the model
                self.safety.hold(held)
        self._last_tick_ns = now
        if lag >= self._period:  # real time, late (a busy machine): catch up, keep the phases on time
            skipped = int(lag / self._period)
            self._tick += skipped
            self.late_ticks += skipped
            self.max_lag_s = max(self.max_lag_s, lag)
            self._throttle.warn("late", f"commander {lag * 1e3:.0f} ms late: {skipped} tick(s) skipped to "
                                "stay on time")
        k = self._tick
        self._tick += 1
        if k >= len(self._times):
            self._end_of_dance()
            return
        t = float(self._times[k])
        i = self.dance.segment_index(t)
        segment = self.dance.segments[i].name
        if segment != self.phase:
            self.phase = segment
            self.phase_pub.publish(String(data=segment))
        try:
            tick = self._player.command(k, self._q)
        except (DanceError, ValueError) as exc:
            self._abort(f"cannot compute the command at t={t:.3f} s ({segment}): {exc}")
            return
        if tick.twist is not None:
            self._publish_twist(now, tick.twist)
        age = self._state_age()
        gradient = np.zeros(len(self.joint_names))
        gradient[self._elbow] = 1.0 if self._q[self._elbow] >= self._q3_singular else -1.0
        result = self.safety.filter(
            tick.qdot, self._q, age, singularity_measure=straight_arm_distance(self._q, self.model),
            dt=self._period, singularity_gradient=gradient)
        for flag in result.flags:
            self.filter_flags[flag] = self.filter_flags.get(flag, 0) + 1
        for reason in result.reasons:
            # one key per rule and joint, never a changing number (each reason names its joint first)
            head = reason.split(":")[0]
            joint = head if head in self.joint_names else "all"
            self._throttle.warn(f"safety_{'+'.join(sorted(result.flags))}_{joint}", f"safety: {reason}")
        if STALE in result.flags:
            self._stale_zeroed += 1
        self._send(result.qdot)

    def _publish_twist(self, now_ns: int, step) -> None:
        """``twist/commanded`` (world: linear = point velocity [m/s], angular.y = pitch rate
        [rad/s]), ``twist/path_error`` [m] and ``twist/pitch_error`` [rad], stamped at the tick."""
        v = step.task_velocity_commanded
        self.twist_pub.publish(twist_stamped(np.array([0.0, v[3], 0.0, v[0], v[1], v[2]]),
                                             contract.WORLD_FRAME, now_ns))
        e = step.path_error
        err = Vector3Stamped()
        err.header.stamp, err.header.frame_id = ns_to_stamp(now_ns), contract.WORLD_FRAME
        err.vector.x, err.vector.y, err.vector.z = (float(x) for x in e[:3])
        self.path_error_pub.publish(err)
        self.pitch_error_pub.publish(Float64(data=float(e[3])))
        self.twist_ticks += 1
        self.max_path_error_m = max(self.max_path_error_m, step.position_error_m)

    def _send(self, qdot, force: bool = False) -> None:
        qdot = np.asarray(qdot, dtype=float)
        if not force and self._last_sent is not None and np.array_equal(qdot, self._last_sent) and \
                self._now_s() - self._last_sent_s < self.keepalive - TIME_SLACK_S:
            return
        self.cmd_pub.publish(JointGroupCommand(name=self.group, cmd=[float(v) for v in qdot]))
        self.commands_sent += 1
        self._readers = max(self._readers, self.cmd_pub.get_subscription_count())
        self._last_sent = qdot.copy()
        self._last_sent_s = self._now_s()

    # ------------------------------------------------------------------ endings
    def _refuse(self, why: str) -> None:
        self.refusal = why
        self.get_logger().error(f"dance refused before any motion: {why}")
        self.outcome = "refused"
        self._start_stop()

    def _abort(self, why: str) -> None:
        if self.state not in ("running", "switching", "ready"):
            return
        self.problems.append(why)
        self.get_logger().error(f"dance aborted: {why}")
        self.outcome = "aborted"
        self._start_stop()

    def _end_of_dance(self) -> None:
        self.outcome = "done"
        self._start_stop()

    def request_stop(self, why: str = "interrupted") -> None:
        """Stop now (a signal, an exception): zeros at once, then the normal stop sequence."""
        if self.state in ("stopping", "restoring") or self.finished:
            self._send_zeros()
            return
        if self.outcome is None:
            self.outcome = "stopped"
            self.get_logger().warning(f"dance {why}: stopping the arm")
        self._start_stop()

    def _start_stop(self) -> None:
        was_running = self.state in ("running", "switching", "ready")
        self.state = "stopping"
        self.timer.cancel()
        self._send_zeros()
        self._stop_started = self._now_s()
        self._stop_sent_ns = self.get_clock().now().nanoseconds
        self._rest_votes = 0
        self._rest_ref = None
        if self.phase not in (None, "done") or was_running:
            self.phase = "done"
            self.phase_pub.publish(String(data="done"))
        if not was_running and not self._switched:
            self._complete()  # nothing moved: no need to wait for the arm

    def _send_zeros(self) -> None:
        """Command zero velocity, only while the group is (or may be) in velocity mode."""
        if self._group_mode not in (None, "velocity"):
            return  # in position mode a zero is a goal of 0 rad: send nothing
        for _ in range(ZERO_REPEATS):
            try:
                self.cmd_pub.publish(JointGroupCommand(name=self.group, cmd=[0.0] * len(self.joint_names)))
                self.commands_sent += 1
            except Exception as exc:  # context already gone: nothing more can be sent
                self.get_logger().error(f"could not command zero velocity: {exc}")
                return
        self._last_sent = np.zeros(len(self.joint_names))
        self._last_sent_s = self._now_s()

    def _progress_stop(self, now: float) -> None:
        acked = False
        try:
            acked = bool(self.cmd_pub.wait_for_all_acked(Duration(seconds=0)))  # a look, never a wait
        except Exception:
            acked = False
        at_rest = self._rest_votes >= 2
        if now - self._stop_started < STOP_CONFIRM_TIMEOUT_S and not at_rest:
            if now - self._last_sent_s >= self.keepalive - TIME_SLACK_S:
                self._send_zeros()
            return
        if not at_rest:
            if self._q_seen_s < self._stop_started:
                self.problems.append(f"no joint states after the zero command within {STOP_CONFIRM_TIMEOUT_S:g} s "
                                     f"({'acknowledged' if acked else 'not acknowledged'} by the arm): check the arm")
            else:
                self.problems.append(f"the joint states still show motion {STOP_CONFIRM_TIMEOUT_S:g} s after the "
                                     "zero command: check the arm")
            self.get_logger().error(self.problems[-1])
        if self.outcome == "done":
            self._final_check()
        if self._switched and self._original_mode and self._original_mode[0] not in (None, "velocity"):
            mode, ptype, pv, pa = self._original_mode
            if self.modes_client.service_is_ready():
                self._futures["restore"] = self.modes_client.call_async(OperatingModes.Request(
                    cmd_type="group", name=self.group, mode=mode, profile_type=ptype,
                    profile_velocity=pv, profile_acceleration=pa))
            self._group_mode = mode  # from now on nothing is sent
            self.state = "restoring"
            self._stop_started = now
            return
        self._complete()

    def _final_check(self) -> None:
        if self._stale_zeroed:
            self.problems.append(f"{self._stale_zeroed} command(s) zeroed for stale joint states")
        if self.rejected_states:
            self.problems.append(f"{self.rejected_states} joint state(s) rejected as stamped in the future")
        if self._q is not None and self.prediction is not None:
            dev = np.min([np.abs(self._q - p.end_q) for p in (self.prediction, *self.prediction.variants)], axis=0)
            j = int(np.argmax(dev))
            if dev[j] > self.tolerance:
                self.problems.append(
                    f"the arm ended {dev[j]:.3f} rad from the predicted end pose at {self.joint_names[j]} "
                    f"(measured {self._q[j]:.3f}, predicted {self.prediction.end_q[j]:.3f} rad; tolerance "
                    f"{self.tolerance:g} rad)")
        if self._behind is not None:
            t, joint, dev, allow = self._behind
            self.problems.append(f"the arm fell behind its prediction: {joint} {dev:.3f} rad off at t={t:.2f} s "
                                 f"(tolerance {allow:.3f} rad)")
        flags = {k: v for k, v in self.filter_flags.items() if k != STALE}
        if flags:  # a note: what counts is whether the motion still matched the prediction
            self.get_logger().info(f"the safety filter changed commands (ticks per rule): {flags}")
        if self.problems:
            self.outcome = "incomplete"

    def _complete(self) -> None:
        if self.finished:
            return
        self.state = self.outcome or "stopped"
        self.finished = True
        for t in (self.timer, self.fast_timer, self.watchdog):
            t.cancel()
        late = (f"; {self.late_ticks} tick(s) skipped, up to {self.max_lag_s * 1e3:.0f} ms late"
                if self.late_ticks else "")
        if self.outcome == "done":
            self.get_logger().info(f"dance '{self.dance.name}' done as predicted (largest deviation "
                                   f"{self.max_deviation:.3f} rad{late}); arm at rest")
        elif self.outcome == "incomplete":
            self.get_logger().error(f"dance '{self.dance.name}' NOT executed as predicted: " + "; ".join(self.problems))
        elif self.outcome in ("aborted", "stopped"):
            extra = f": {'; '.join(self.problems)}" if self.problems else ""
            self.get_logger().info(f"dance '{self.dance.name}' {self.outcome}; arm commanded to zero{extra}")

    @property
    def exit_code(self) -> int:
        """0 for ``done`` (or a clean stop on request), 1 otherwise."""
        if self.outcome == "done" or (self.outcome == "stopped" and not self.problems):
            return 0
        return 1

    # ------------------------------------------------------------------ ways out
    def stop_arm(self) -> None:
        """Command zero velocity to the whole group if it is in velocity mode (safe to repeat)."""
        self._send_zeros()

    def on_shutdown(self) -> None:
        """Last call before the node is destroyed: zeros if the stop sequence did not finish.

        If the node's context is already shut down, the zeros go out through a fresh context of
        their own (:func:`emergency_zero`).
        """
        if self.finished:
            return
        if self.context.ok():
            self._send_zeros()
        elif self._group_mode in (None, "velocity"):
            sent = emergency_zero(f"{self.arm_ns}/commands/joint_group", self.group, len(self.joint_names),
                                  readers=self._readers)
            print(f"dance_commander: context shut down mid-dance; zero velocity "
                  f"{'sent through a fresh context' if sent else 'could NOT be sent: check the arm'}")


def emergency_zero(topic: str, group: str, n: int, timeout_s: float = 3.0, readers: int = 1) -> bool:
    """Publish zero velocity on ``topic`` from a new rclpy context (the node's is gone).

    Sends as soon as one reader matched, and again once ``readers`` (as many as the node's own
    publisher had) matched or ``timeout_s`` passed; True if any reader matched.
    """
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    try:
        node = rclpy.create_node("dance_commander_emergency", context=ctx)
        pub = node.create_publisher(JointGroupCommand, topic, STATE_QOS)
        deadline = time.monotonic() + timeout_s
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        if pub.get_subscription_count() == 0:
            return False
        # the arm matched; send now, then again once other readers (a supervisor, a recorder)
        # had time to match too
        for _ in range(ZERO_REPEATS):
            pub.publish(JointGroupCommand(name=group, cmd=[0.0] * n))
        count, stable_since = pub.get_subscription_count(), time.monotonic()
        while time.monotonic() < deadline and (pub.get_subscription_count() < readers
                                               or time.monotonic() - stable_since < 0.3):
            time.sleep(0.02)
            if pub.get_subscription_count() != count:
                count, stable_since = pub.get_subscription_count(), time.monotonic()
        for _ in range(ZERO_REPEATS):
            pub.publish(JointGroupCommand(name=group, cmd=[0.0] * n))
        time.sleep(0.3)  # let the reliable writer deliver before the participant goes away
        node.destroy_node()
        return True
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)


def _on_exit(node: DanceCommanderNode) -> None:
    node.on_shutdown()


def main(args=None) -> int:
    """Entry point ``dance_node``: ``ros2 run xsarm_twist dance_node --ros-args -p dance_file:=...``."""
    holder = {}

    def make():
        holder["node"] = DanceCommanderNode()
        return holder["node"]

    code = run_node(make, args=args, on_exit=_on_exit)
    node = holder.get("node")
    return code or (node.exit_code if node is not None else 1)


if __name__ == "__main__":
    raise SystemExit(main())
