"""The dance commander node: a :class:`~xsarm_twist.core.dance.session.DanceSession` with ROS around it.

The session holds every decision (the state machine, the faults it stops for, the endings; see
:mod:`xsarm_twist.core.dance.session`). This node only reads parameters, feeds the session what
arrives (joint states, the commands seen on the command topic, the graph's publishers, the
driver's answers, signals, its timers) and carries out the actions it returns: publish a command,
a phase or a twist tick, call a service, log.

Topics and services, all under the arm's namespace ``/<robot>`` (``/<robot_name>`` for a node in
the root namespace, the node's namespace otherwise: :func:`xsarm_twist.ros.node_utils.arm_prefix`)
and named in :mod:`xsarm_twist.core.contract`: publishes ``commands/joint_group``
(``JointGroupCommand``, group ``arm``, and subscribes to it to see commands it did not send),
``dance/phase`` (``std_msgs/String``, transient local), in twist segments ``twist/commanded``
(``TwistStamped``, world: linear = the ee_gripper_link origin's velocity [m/s], angular.y = the
pitch rate [rad/s]), ``twist/path_error`` (``Vector3Stamped`` [m], world) and
``twist/pitch_error`` (``Float64`` [rad]); subscribes to ``joint_states``; calls
``get_robot_info``, ``get_motor_registers`` and ``set_operating_modes``.

Every way out (end, refusal, SIGINT, SIGTERM, SIGHUP, SIGQUIT, SIGTSTP, an exception, the context
shut down) commands zero velocity first (:func:`xsarm_twist.ros.node_utils.run_node`), unless the
group is known to be in another mode than velocity.
"""

from __future__ import annotations

import signal
import time

import numpy as np
from geometry_msgs.msg import TwistStamped, Vector3Stamped
from interbotix_xs_msgs.msg import JointGroupCommand
from interbotix_xs_msgs.srv import OperatingModes, RegisterValues, RobotInfo
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from xsarm_twist.core import contract
from xsarm_twist.core.dance import Dance, load_dance
from xsarm_twist.core.dance.handover import CheckedStart
from xsarm_twist.core.dance.session import (
    DISCOVERY_S,
    UNNAMED,
    ZERO_REPEATS,
    AlignTicks,
    Call,
    DanceSession,
    Finish,
    Log,
    Phase,
    Send,
    SessionConfig,
    State,
    TwistOutput,
)
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.resources import data_path
from xsarm_twist.ros import node_utils
from xsarm_twist.ros.conversions import MessageError, joint_sample, ns_to_stamp, twist_stamped
from xsarm_twist.ros.node_utils import STATE_QOS, STOP_SIGNALS, Throttle, arm_namespace, declare

PHASE_QOS = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
#: The commander also stops (instead of being suspended) on Ctrl-Z.
DANCE_STOP_SIGNALS = STOP_SIGNALS + tuple(getattr(signal, n) for n in ("SIGTSTP",) if hasattr(signal, n))
#: How often the graph's publishers are read [s].
GRAPH_POLL_S = 0.1
SERVICES = {contract.GET_ROBOT_INFO: RobotInfo, contract.GET_MOTOR_REGISTERS: RegisterValues,
            contract.SET_OPERATING_MODES: OperatingModes}


class DanceCommanderNode(Node):
    """Play a dance on the ``arm`` group in velocity mode behind the safety filter.

    Args:
        model: The robot model (default: the PX100 from the URDF).
        dance: The dance, already parsed; None: the node reads the parameter ``dance_file``
            (default: the handout's dance). A given dance is not read again.
        checked: A pre-flight verdict of ``dance`` (``xsarm-twist demo``'s), taken when it applies.
        **kwargs: For :class:`rclpy.node.Node` (``parameter_overrides``, ``namespace``, ...).

    Raises:
        DanceError: the dance file is invalid, names a joint the model lacks, or a parameter is
            out of range.
    """

    def __init__(self, model: RobotModel | None = None, dance: Dance | None = None,
                 checked: CheckedStart | None = None, **kwargs):
        super().__init__("dance_commander", **kwargs)
        self.robot = declare(self, "robot_name", contract.DEFAULT_ROBOT)
        group = declare(self, "group", contract.ARM_GROUP)
        self.dance_file = declare(self, "dance_file", "") or (
            dance.source if dance is not None else str(data_path("dances", "handout.yaml")))
        mode_config = declare(self, "mode_config", "") or str(data_path("config", "modes_velocity.yaml"))
        self.model = model or px100_model()
        ns = self.arm_ns = arm_namespace(self, self.robot)
        persist = float(declare(self, "command_persist_s", contract.ARM_COMMAND_TIMEOUT_S))
        config = SessionConfig(
            group=group, margin=float(declare(self, "limit_margin", contract.LIMIT_MARGIN_RAD)),
            stale_timeout_s=float(declare(self, "stale_timeout_s", contract.STALE_TIMEOUT_S)),
            start_delay_s=float(declare(self, "start_delay_s", 0.0)),
            wait_timeout_s=float(declare(self, "wait_for_state_s", 10.0)),
            keepalive_s=float(declare(self, "keepalive_s", contract.KEEPALIVE_S)),
            tolerance_rad=float(declare(self, "prediction_tolerance_rad", 0.1)),
            max_tick_lag_periods=float(declare(self, "max_tick_lag_periods", 3.0)),
            probe_timeout_s=float(declare(self, "probe_timeout_s", 2.0)),
            # twist segments compensate the servo ramp and truncation the arm reports; false for
            # servos that follow every command at once and exactly (the simulator's ideal profile)
            compensate_servo=bool(declare(self, "compensate_servo", True)),
            switch_modes=bool(declare(self, "switch_modes", False)),
            sim_time=bool(self.get_parameter("use_sim_time").value),
            command_persist_s=persist if persist > 0 else None,
            fallback_profile=self._mode_file_profile(mode_config, group), fallback_source=f"mode file {mode_config}",
            discovery_s=float(declare(self, "discovery_wait_s", DISCOVERY_S)), arm_ns=ns)
        check_period = float(declare(self, "state_check_period_s", 0.02))
        if not (np.isfinite(check_period) and check_period > 0):
            raise ValueError(f"parameter state_check_period_s must be a positive number, got {check_period}")
        self.dance = load_dance(self.dance_file, joint_names=self.model.joint_names) if dance is None else dance
        self.session = DanceSession(self.dance, self.model, config, checked,
                                    now_ns=self.get_clock().now().nanoseconds, wall_s=time.monotonic())
        self.dance = self.session.dance
        self.joint_names = self.session.joint_names
        self._topic = f"{ns}/{contract.JOINT_GROUP_COMMAND}"
        self.cmd_pub = self.create_publisher(JointGroupCommand, self._topic, STATE_QOS)
        self.phase_pub = self.create_publisher(String, f"{ns}/{contract.DANCE_PHASE}", PHASE_QOS)
        self.twist_pub = self.create_publisher(TwistStamped, f"{ns}/{contract.TWIST_COMMANDED}", STATE_QOS)
        self.path_error_pub = self.create_publisher(Vector3Stamped, f"{ns}/{contract.TWIST_PATH_ERROR}", STATE_QOS)
        self.pitch_error_pub = self.create_publisher(Float64, f"{ns}/{contract.TWIST_PITCH_ERROR}", STATE_QOS)
        self._state_topic = f"{ns}/{contract.JOINT_STATES}"
        self.create_subscription(JointState, self._state_topic, self._on_joint_state, STATE_QOS)
        self.create_subscription(JointGroupCommand, self._topic, self._on_command, STATE_QOS)
        self.clients_by_name = {name: self.create_client(t, f"{ns}/{name}") for name, t in SERVICES.items()}
        self._throttle = Throttle(self)
        self._queued: list[Call] = []  # calls waiting for their service
        self._futures: list[tuple[Call, object]] = []
        self._readers = 0  # most readers of our commands seen (the arm, a supervisor, ...)
        self._last_graph_ns: int | None = None
        self._driver_known = False
        self.finished = False
        period = 1.0 / float(self.dance.rate_hz)
        self.timer = self.create_timer(period, self._on_tick)  # the dance's ticks (aligned at the start)
        self.fast_timer = self.create_timer(check_period, self._on_tick)  # stale check, keep-alive, stop
        self.watchdog = self.create_timer(0.1, self._on_watchdog, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f"dance '{self.dance.name}' ({self.dance.duration:.1f} s, {len(self.dance.segments)} segments) "
            f"from {self.dance_file}; commands at {self.dance.rate_hz:g} Hz")

    # ------------------------------------------------------------------ what the session shows
    @property
    def state(self) -> str:
        """The session's state; after the end, its outcome (``done``, ``aborted``, ...)."""
        s = self.session
        return s.outcome.value if s.finished and s.outcome is not None else s.state.value

    @property
    def outcome(self) -> str | None:
        return None if self.session.outcome is None else self.session.outcome.value

    refusal = property(lambda self: self.session.refusal, doc="Why the dance was refused, or None.")
    problems = property(lambda self: self.session.problems, doc="What went wrong, one sentence each.")
    faults = property(lambda self: self.session.faults, doc="The faults the session stopped for.")
    filter_flags = property(lambda self: self.session.filter_flags, doc="Ticks per safety-filter rule.")
    phase = property(lambda self: self.session.phase, doc="The current segment, ``done`` at the end.")
    exit_code = property(lambda self: self.session.exit_code, doc="0 for done (or a clean stop), else 1.")
    prediction = property(lambda self: self.session.prediction, doc="The dance's prediction, once checked.")
    servo = property(lambda self: self.session.servo, doc="The servo ramp the prediction used.")

    # ------------------------------------------------------------------ inputs
    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_joint_state(self, msg: JointState) -> None:
        try:
            sample = joint_sample(msg, self.joint_names)
        except MessageError as exc:
            self._throttle.warn("js", f"joint_states ignored: {exc}")
            return
        self._do(self.session.joint_state(sample, self._now(), time.monotonic()))

    def _on_command(self, msg: JointGroupCommand) -> None:
        if msg.name == self.session.config.group:
            self._do(self.session.command_seen(None, list(msg.cmd), self._now()))

    def _on_tick(self) -> None:
        now = self._now()
        self._feed_replies()
        self._retry_calls()
        if self._last_graph_ns is None or (now - self._last_graph_ns) * 1e-9 >= GRAPH_POLL_S or \
                self.session.state is State.READY:
            self._last_graph_ns = now
            self._do(self.session.graph(*self._graph()))
        if self.session.state is State.PROBING and not self._driver_known:
            name = self._driver()
            if name:
                self._driver_known = True
                self._do(self.session.driver(name))
        self._do(self.session.tick(now))

    def _on_watchdog(self) -> None:
        self._do(self.session.watchdog(time.monotonic(), self._now()))

    def request_stop(self, why: str = "interrupted") -> None:
        """Stop now (a signal name such as ``SIGTSTP``, or why): zeros at once, then the stop sequence."""
        self._do(self.session.signal(why, self._now()))

    def _graph(self) -> tuple[list[str], list[str]]:
        """Other publishers on the command topic (node names), and the joint states' publishers."""
        me, others = (self.get_namespace().rstrip("/") + "/" + self.get_name()), []
        try:
            mine = 0
            for info in self.get_publishers_info_by_topic(self._topic):
                name = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                mine += name == me
                if "_NODE_NAME_UNKNOWN_" in name:
                    others.append(UNNAMED)  # discovered before its node's name
                elif name != me:
                    others.append(name)
            others += [me] * max(0, mine - 1)  # a second commander of the same name
            states = [f"{info.node_namespace.rstrip('/')}/{info.node_name}#{bytes(info.endpoint_gid).hex()}"
                      for info in self.get_publishers_info_by_topic(self._state_topic)]
        except Exception:  # a node that left meanwhile: read again next time
            return others, []
        return others, states

    # ------------------------------------------------------------------ services
    def _call(self, call: Call) -> None:
        client = self.clients_by_name[call.service]
        if not client.service_is_ready():
            self._queued.append(call)
            return
        self._futures.append((call, client.call_async(SERVICES[call.service].Request(**call.fields))))

    def _retry_calls(self) -> None:
        queued, self._queued = self._queued, []
        for call in queued:
            if call.service == contract.GET_MOTOR_REGISTERS and not self._driver_serves(call.service):
                self._do(self.session.registers(call.fields["reg"], None))  # a driver without registers
            else:
                self._call(call)

    def _driver(self) -> str | None:
        """The fully qualified name of the node that serves get_robot_info, or None."""
        info = self.clients_by_name[contract.GET_ROBOT_INFO].srv_name
        try:
            for name, ns in self.get_node_names_and_namespaces():
                if (name, ns) != (self.get_name(), self.get_namespace()) and \
                        info in {s for s, _ in self.get_service_names_and_types_by_node(name, ns)}:
                    return f"{ns.rstrip('/')}/{name}"
        except Exception:  # a node that left meanwhile: read again next time
            return None
        return None

    def _driver_serves(self, service: str) -> bool:
        """True unless the node that serves get_robot_info does not serve ``service`` (the graph's
        plain service list also names services that only have clients, like ours)."""
        info, wanted = self.clients_by_name[contract.GET_ROBOT_INFO].srv_name, self.clients_by_name[service].srv_name
        try:
            for name, ns in self.get_node_names_and_namespaces():
                if name == self.get_name() and ns == self.get_namespace():
                    continue
                served = {s for s, _ in self.get_service_names_and_types_by_node(name, ns)}
                if info in served:
                    return wanted in served
        except Exception:  # a node that left meanwhile: keep waiting for the timeout
            return True
        return True

    def _feed_replies(self) -> None:
        done = [(c, f) for c, f in self._futures if f.done()]
        self._futures = [(c, f) for c, f in self._futures if not f.done()]
        for call, fut in done:
            reply = fut.result() if fut.exception() is None else None
            if call.service == contract.GET_ROBOT_INFO:
                self._do(self.session.robot_info(reply.mode or None if reply else None,
                                                 reply.profile_type if reply else None))
            elif call.service == contract.GET_MOTOR_REGISTERS:
                self._do(self.session.registers(call.fields["reg"], list(reply.values) if reply else None))
            else:
                self._do(self.session.service_reply(call.service, reply is not None))

    # ------------------------------------------------------------------ actions
    def _do(self, actions: list) -> None:
        for a in actions:
            if isinstance(a, Send):
                self._publish(a.qdot)
            elif isinstance(a, Phase):
                self.phase_pub.publish(String(data=a.name))
            elif isinstance(a, TwistOutput):
                self._publish_twist(a.now_ns, a.step)
            elif isinstance(a, Call):
                self._call(a)
            elif isinstance(a, Log):
                self._log(a)
            elif isinstance(a, AlignTicks):
                self.timer.reset()  # ticks at exactly start + k·period
            elif isinstance(a, Finish):
                self.finished = True
                for t in (self.timer, self.fast_timer, self.watchdog):
                    t.cancel()

    def _log(self, a: Log) -> None:
        # one call site per severity: rclpy refuses a severity change at a call site
        log = self.get_logger()
        if a.level == "error":
            log.error(a.message)
        elif a.level == "warning" and a.key is not None:
            self._throttle.warn(a.key, a.message)
        elif a.level == "warning":
            log.warning(a.message)
        elif a.level == "info":
            log.info(a.message)
        else:
            log.debug(a.message)

    def _publish(self, qdot) -> None:
        try:
            self.cmd_pub.publish(JointGroupCommand(name=self.session.config.group, cmd=[float(v) for v in qdot]))
        except Exception as exc:  # context already gone: nothing more can be sent
            self.get_logger().error(f"could not command {list(qdot)}: {exc}")
            return
        self._readers = max(self._readers, self.cmd_pub.get_subscription_count())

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

    @staticmethod
    def _mode_file_profile(path: str, group: str) -> tuple[str, int, int]:
        from xsarm_twist.sim.configs import ModeSettings, load_mode_config

        try:  # the simulator's own reader: bounded YAML, checked fields, the driver's defaults
            g = load_mode_config(path).groups.get(group, ModeSettings())
            return (g.profile_type, g.profile_acceleration, g.profile_velocity)
        except Exception as exc:  # a missing or bad file: the xs_sdk default, said out loud
            print(f"dance_commander: mode file {path} unreadable ({exc}): assuming time profile 300 ms")
            return ("time", 300, 2000)

    # ------------------------------------------------------------------ the way out
    def on_shutdown(self) -> None:
        """Last call before the node is destroyed: zeros if the stop sequence did not finish.

        If the node's context is already shut down, the zeros go out through a fresh context of
        their own (:func:`xsarm_twist.ros.node_utils.emergency_zero`).
        """
        if self.finished or not self.session.zeros_allowed:
            return
        if self.context.ok():
            for _ in range(ZERO_REPEATS):
                self._publish(np.zeros(len(self.joint_names)))
        else:
            sent = node_utils.emergency_zero(self._topic, self.session.config.group, len(self.joint_names),
                                  readers=self._readers)
            print(f"dance_commander: context shut down mid-dance; zero velocity "
                  f"{'sent through a fresh context' if sent else 'could NOT be sent: check the arm'}")


def _on_exit(node: DanceCommanderNode) -> None:
    node.on_shutdown()


def run_commander(make_node, args=None, parameter_errors: str = "print") -> int:
    """Spin a commander made by ``make_node`` until it finished or was stopped; its exit code.

    ``parameter_errors``: as :func:`xsarm_twist.ros.node_utils.run_node` (``"raise"`` for the
    command line, which prints a bad parameter with its own prefix and exits 2).
    """
    return node_utils.run_node(make_node, args=args, on_exit=_on_exit, stop_signals=DANCE_STOP_SIGNALS,
                               parameter_errors=parameter_errors)


def main(args=None) -> int:
    """Entry point ``dance_node``: ``ros2 run xsarm_twist dance_node --ros-args -p dance_file:=...``."""
    return run_commander(DanceCommanderNode, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
