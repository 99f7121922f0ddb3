"""The twist monitor: the pose-derived twist of the end effector against ``J_s(q) q̇``, live.

Subscribes ``/<robot>/joint_states``, ``/tf`` and ``/tf_static``. Each new sample of the chain
``world_frame → ee_frame`` (one per TF message of robot_state_publisher) yields one comparison at
the midpoint of its interval, with dt from the stamps and q, q̇ taken at that same instant
(:class:`xsarm_twist.core.comparison.TwistComparator`); ``estimator:=classroom`` does that with the
handout's forward difference. ``estimator:=classroom_timer`` instead reproduces the course
handout's whole node: a 10 Hz timer, the latest transform, a fixed 0.1 s.

Publishes (twists are (ω, v) in ``world_frame`` coordinates):

=====================================  ==================================  =========================
``/end_eff_vel``                       ``geometry_msgs/Twist``             measured twist (handout)
``/vel_err``                           ``geometry_msgs/Twist``             measured − Jacobian
``/<robot>/twist/measured``            ``geometry_msgs/TwistStamped``      measured twist
``/<robot>/twist/jacobian``            ``geometry_msgs/TwistStamped``      J q̇
``/<robot>/twist/error``               ``geometry_msgs/TwistStamped``      measured − Jacobian
``/<robot>/ee_point_velocity``         ``geometry_msgs/Vector3Stamped``    ṗ of the ee origin [m/s]
``/<robot>/manipulability``            ``std_msgs/Float64MultiArray``      [yoshikawa, condition,
                                                                           straight-arm distance]
``/<robot>/twist/contribution/<j>``    ``geometry_msgs/TwistStamped``      column j × q̇_j
=====================================  ==================================  =========================

Names (:func:`xsarm_twist.ros.node_utils.arm_prefix`): in the root namespace ``/<robot>`` is
``/<robot_name>`` and the handout's topics are ``/end_eff_vel`` and ``/vel_err``, exactly; pushed
into a namespace (``-r __ns:=/arm1``) every name is in it (``/arm1/joint_states``,
``/arm1/end_eff_vel``, ``/arm1/twist/measured``). TF stays on the absolute ``/tf`` and ``/tf_static``.
"""

from __future__ import annotations

import math
import time

from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from tf2_msgs.msg import TFMessage

from xsarm_twist.core import contract
from xsarm_twist.core.comparison import (
    DEFAULT_QDOT_SOURCE,
    QDOT_SOURCES,
    ROUTINE_SKIPS,
    Comparison,
    NoComparison,
    Skip,
)
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.monitor import (  # noqa: F401 - arm_chain_parents and STALE_S re-exported
    CLASSROOM_PERIOD_S,
    DEFAULT_ESTIMATOR,
    DEFAULT_ROBOT,
    MONITOR_ESTIMATORS,
    NO_JOINT_STATES_WARN_S,
    STALE_S,
    WORLD_FRAME,
    JointStateSilence,
    MonitorStep,
    TwistMonitor,
    arm_chain_parents,
    base_frame_of,
    ee_frame_of,
)
from xsarm_twist.core.tf_graph import MAX_FRAME_ID_CHARS
from xsarm_twist.ros.conversions import (
    MessageError,
    joint_sample,
    ns_to_stamp,
    stamp_to_ns,
    tf_message_items,
    twist_msg,
    twist_stamped,
)
from xsarm_twist.ros.node_utils import (
    OUTPUT_QOS,
    STATE_QOS,
    TF_QOS,
    TF_STATIC_QOS,
    ParameterError,
    Throttle,
    arm_namespace,
    check_choice,
    check_number,
    check_robot_name,
    declare,
    quiet_publisher,
    run_node,
)

#: Warning keys (one throttle each) of the joint-state refusals.
_JOINT_SKIP_KEYS = {Skip.JOINT_REFUSED: "js_refused", Skip.JOINT_HELD: "js_held", Skip.JOINT_LATE: "js_stamp"}


def _frame(name: str, frame: str) -> str:
    """A frame-id parameter: non-empty, at most the TF graph's frame-id length."""
    if not frame or len(frame) > MAX_FRAME_ID_CHARS:
        raise ParameterError(f"parameter {name!r} must be a frame id of 1 to {MAX_FRAME_ID_CHARS} characters, "
                             f"got {len(frame)}: {frame[:40]!r}")
    return frame


class TwistMonitorNode(Node):
    """Compare the TF-derived end-effector twist with the Jacobian twist and publish both."""

    def __init__(self, model: RobotModel | None = None, **kwargs):
        super().__init__("twist_monitor", **kwargs)
        # every parameter checked at the door: a bad one is a ParameterError (one line, exit 2)
        self.robot = check_robot_name(declare(self, "robot_name", DEFAULT_ROBOT))
        self.world_frame = _frame("world_frame", declare(self, "world_frame", WORLD_FRAME))
        self.ee_frame = _frame("ee_frame", declare(self, "ee_frame", ee_frame_of(self.robot)))
        self.base_frame = _frame("base_frame", declare(self, "base_frame", base_frame_of(self.robot)))
        self.estimator = check_choice("estimator", declare(self, "estimator", DEFAULT_ESTIMATOR), MONITOR_ESTIMATORS)
        self.qdot_source = check_choice("qdot_source", declare(self, "qdot_source", DEFAULT_QDOT_SOURCE),
                                        QDOT_SOURCES)
        self.classroom_period = check_number("classroom_period", declare(self, "classroom_period", CLASSROOM_PERIOD_S),
                                             low=1e-3, high=10.0)
        self.singular_warn = check_number("singular_warn_rad",
                                          declare(self, "singular_warn_rad", contract.NEAR_SINGULAR_RAD),
                                          low=0.0, high=math.pi)
        no_js_warn = float(declare(self, "joint_state_warn_s", NO_JOINT_STATES_WARN_S))  # 0 = off; checked below
        #: With parameter measure_latency: per TF message that completed a comparison, the times
        #: (arrival → /vel_err published, arrival → all outputs published, stamp → arrival) [ns].
        self.latency_log: list[tuple[int, int, int]] | None = [] if declare(self, "measure_latency", False) else None
        self._t_vel_err_ns = 0
        self.model = model or px100_model()
        self.joint_names = list(self.model.joint_names)
        self._throttle = Throttle(self)
        #: Everything between the messages and the comparisons; the offline replay drives the same class.
        self.monitor = TwistMonitor(self.model, self.estimator, self.qdot_source, robot=self.robot,
                                    world_frame=self.world_frame, ee_frame=self.ee_frame,
                                    base_frame=self.base_frame, classroom_period_s=self.classroom_period)
        self.comparisons = 0
        self.classroom = self.monitor.classroom
        if self.classroom:
            self.create_timer(self.classroom_period, self._on_classroom_tick)

        ns = arm_namespace(self, self.robot)  # /<robot> in the root namespace, else the node's own
        # the handout's names, relative: /end_eff_vel and /vel_err in the root namespace
        self.pub_end_eff_vel = quiet_publisher(self, Twist, contract.HANDOUT_TWIST, OUTPUT_QOS)
        self.pub_vel_err = quiet_publisher(self, Twist, contract.HANDOUT_ERROR, OUTPUT_QOS)
        self.pub_measured = quiet_publisher(self, TwistStamped, f"{ns}/{contract.TWIST_MEASURED}", OUTPUT_QOS)
        self.pub_jacobian = quiet_publisher(self, TwistStamped, f"{ns}/{contract.TWIST_JACOBIAN}", OUTPUT_QOS)
        self.pub_error = quiet_publisher(self, TwistStamped, f"{ns}/{contract.TWIST_ERROR}", OUTPUT_QOS)
        self.pub_pdot = quiet_publisher(self, Vector3Stamped, f"{ns}/{contract.EE_POINT_VELOCITY}", OUTPUT_QOS)
        self.pub_manip = quiet_publisher(self, Float64MultiArray, f"{ns}/{contract.MANIPULABILITY}", OUTPUT_QOS)
        self.pub_contrib = {
            j: quiet_publisher(self, TwistStamped, f"{ns}/{contract.TWIST_CONTRIBUTION}/{j}", OUTPUT_QOS)
            for j in self.joint_names
        }
        self.joint_states_topic = f"{ns}/{contract.JOINT_STATES}"
        self.create_subscription(JointState, self.joint_states_topic, self._on_joint_state, STATE_QOS)
        #: Says when joint states do not arrive (checked on each TF message and on a timer).
        try:
            self.joint_state_silence = JointStateSilence(self._now_ns(), no_js_warn)
        except ValueError as exc:
            raise ParameterError(f"parameter 'joint_state_warn_s': {exc}") from None
        self._tf_seen = False
        if no_js_warn > 0:  # checked 4 times per period (at least once a second): said within 1/4 of it
            self.create_timer(min(1.0, no_js_warn / 4), self._check_joint_states)
        self.create_subscription(TFMessage, contract.TF, self._on_tf, TF_QOS)
        self.create_subscription(TFMessage, contract.TF_STATIC, self._on_tf_static, TF_STATIC_QOS)
        self.get_logger().info(
            f"twist monitor: {self.world_frame} <- {self.ee_frame}, estimator {self.estimator}, "
            f"qdot from {self.qdot_source}; joint states from {ns}/joint_states; publishing "
            f"{self.pub_end_eff_vel.topic_name}, {self.pub_vel_err.topic_name} and {ns}/twist/*"
        )

    @property
    def tf(self):
        """The monitor's TF graph (:class:`~xsarm_twist.core.tf_graph.TfGraph`)."""
        return self.monitor.tf

    @property
    def comparator(self):
        """The monitor's comparator (event-driven, or the classroom one)."""
        return self.monitor.comparator

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # ------------------------------------------------------------------ inputs
    def _on_joint_state(self, msg: JointState) -> None:
        self.joint_state_silence.joint_state(self._now_ns())
        try:
            s = joint_sample(msg, self.joint_names)
        except MessageError as exc:
            self._throttle.warn("joint_state", f"joint_states ignored: {exc}")
            return
        self._handle(self._guard(lambda: self.monitor.add_joint_state(s, self._now_ns())))

    def _check_joint_states(self) -> None:
        silent = self.joint_state_silence.due(self._now_ns())
        if silent is None:
            return
        since = "since the last one" if self.joint_state_silence.seen else "since start-up"
        tf = "TF arrives, so the arm's state publisher runs" if self._tf_seen else "no TF either"
        self.get_logger().warning(
            f"no joint states on {self.joint_states_topic} for {silent:.0f} s ({since}; {tf}): nothing to "
            f"compare, nothing on {self.pub_vel_err.topic_name}. Is the arm's driver running in this "
            f"namespace and ROS_DOMAIN_ID?")

    def _on_tf(self, msg: TFMessage) -> None:
        self._tf_seen = True
        self._check_joint_states()
        if self.latency_log is None:
            self._handle(self._guard(lambda: self.monitor.add_tf(tf_message_items(msg), self._now_ns())))
            return
        t_arrival = time.time_ns()
        n = self.comparisons
        t0 = time.perf_counter_ns()
        self._handle(self._guard(lambda: self.monitor.add_tf(tf_message_items(msg), self._now_ns())))
        if self.comparisons > n and msg.transforms:
            # (TF arrival → /vel_err published, → every output published, TF stamp → arrival) [ns];
            # the last is only meaningful when the publisher stamps with this machine's wall clock
            self.latency_log.append((self._t_vel_err_ns - t0, time.perf_counter_ns() - t0,
                                     t_arrival - stamp_to_ns(msg.transforms[0].header.stamp)))

    def _on_tf_static(self, msg: TFMessage) -> None:
        self._handle(self._guard(lambda: self.monitor.add_tf(tf_message_items(msg), self._now_ns(), static=True)))

    def _on_classroom_tick(self) -> None:
        self.classroom_tick(self._now_ns())

    def classroom_tick(self, now_ns: int) -> None:
        """One classroom timer tick at ``now_ns`` (the timer calls it with the node's clock)."""
        self._handle(self._guard(lambda: self.monitor.tick(now_ns)))

    def _guard(self, fn):
        """Run one step of the pipeline; a bug or bad data is logged, never fatal."""
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - the monitor must survive anything a topic carries
            self._throttle.warn(f"exc_{type(exc).__name__}", f"monitor step failed: {type(exc).__name__}: {exc}")
            return None

    # ------------------------------------------------------------------ outputs
    def _handle(self, step: MonitorStep | None) -> None:
        """Publish a step's comparisons and say why inputs gave none (throttled, one key per cause)."""
        if step is None:
            return
        for c in step.comparisons:
            self._publish(c)
        for skip in step.skips:
            self._warn_skip(skip)
        if step.tf_rejected:
            self._throttle.warn("tf_rejected", f"TF ignored: {step.tf_rejected[-1]}")
        if step.world_base_found:
            T = self.monitor.T_world_base
            self.get_logger().info(f"{self.world_frame} <- {self.base_frame} from /tf_static: t = {T[:3, 3].round(6)}")

    def _warn_skip(self, skip: NoComparison) -> None:
        kind = skip.kind
        if kind in ROUTINE_SKIPS:
            return
        if kind in _JOINT_SKIP_KEYS:
            self._throttle.warn(_JOINT_SKIP_KEYS[kind], f"joint_states: {skip.detail}")
        elif kind is Skip.STALE_JOINTS:
            self._throttle.warn("stale", skip.detail)
        elif kind is Skip.NO_TRANSFORM:
            self._throttle.warn("classroom_tf", skip.detail)
        elif kind is Skip.ERROR:
            self._throttle.warn(f"exc_{kind.name}", f"monitor step failed: {skip.detail}")
        else:
            # e.g. no joint states around the instant, a repeated stamp, or no velocity field with
            # qdot_source measured: say so, or the user sees silence on /vel_err
            at = "" if skip.stamp_ns is None else f" at {skip.stamp_ns * 1e-9:.3f} s"
            self._throttle.warn(f"pose_{kind.name}", f"input{at} gave no comparison: {skip.detail}")

    def _publish(self, c: Comparison) -> None:
        self.comparisons += 1
        frame = self.world_frame
        self.pub_end_eff_vel.publish(twist_msg(c.V_measured_world))
        self.pub_vel_err.publish(twist_msg(c.error_world))
        if self.latency_log is not None:
            self._t_vel_err_ns = time.perf_counter_ns()
        self.pub_measured.publish(twist_stamped(c.V_measured_world, frame, c.stamp_ns))
        self.pub_jacobian.publish(twist_stamped(c.V_jacobian_world, frame, c.stamp_ns))
        self.pub_error.publish(twist_stamped(c.error_world, frame, c.stamp_ns))
        v = Vector3Stamped()
        v.header.frame_id = frame
        v.header.stamp = ns_to_stamp(c.stamp_ns)
        v.vector.x, v.vector.y, v.vector.z = (float(x) for x in c.p_dot_world)
        self.pub_pdot.publish(v)
        arr = Float64MultiArray()
        arr.layout.dim = [MultiArrayDimension(label="yoshikawa,condition,straight_arm_distance", size=3, stride=3)]
        yoshikawa, condition = c.measures()
        arr.data = [yoshikawa, condition, c.straight_arm_distance]
        self.pub_manip.publish(arr)
        for j, row in zip(self.joint_names, c.contributions_world):
            self.pub_contrib[j].publish(twist_stamped(row, frame, c.stamp_ns))
        if c.straight_arm_distance < self.singular_warn:
            self._throttle.warn(
                "singular", f"near the straight-arm singularity ({c.straight_arm_distance:.3f} rad): J_s loses rank"
            )


def main(args=None) -> int:
    """Entry point ``twist_node``: ``ros2 run xsarm_twist twist_node --ros-args -p estimator:=classroom_timer``."""
    return run_node(TwistMonitorNode, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
