"""The twist monitor: the pose-derived twist of the end effector against ``J_s(q) q̇``, live.

Subscribes ``/<robot>/joint_states``, ``/tf`` and ``/tf_static``. Each new sample of the chain
``world_frame → ee_frame`` (one per TF message of robot_state_publisher) yields one comparison at
the midpoint of its interval, with dt from the stamps and q, q̇ taken at that same instant
(:class:`xsarm_twist.core.comparison.TwistComparator`). ``estimator:=classroom`` instead
reproduces the course handout: a 10 Hz timer, the latest transform, a fixed 0.1 s.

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

import time

import numpy as np
from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from tf2_msgs.msg import TFMessage

from xsarm_twist.core.comparison import DEFAULT_QDOT_SOURCE, ClassroomComparator, Comparison, TwistComparator
from xsarm_twist.core.estimators import ESTIMATORS
from xsarm_twist.core.model import RobotModel, px100_model
from xsarm_twist.core.urdf import Urdf, UrdfError
from xsarm_twist.resources import data_path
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
    Throttle,
    arm_namespace,
    declare,
    quiet_publisher,
    run_node,
)
from xsarm_twist.core.tf_graph import TfError, TfGraph

#: A joint state older than this when a pose arrives means the data is stale [s].
STALE_S = 0.5
#: The URDF frames are named with this prefix; a robot_name other than it renames them.
_URDF_PREFIX = "px100/"


def arm_chain_parents(robot: str, base_frame: str, ee_frame: str) -> dict[str, str]:
    """``{child: parent}`` of every link on the arm's own chain base → ee, from the PX100 URDF.

    These edges come from the arm's URDF (fixed and moving joints alike); the monitor's TF graph
    refuses a static transform that would give one of these frames another parent (a latched
    ``/tf_static`` ``world -> ee`` shortcut), whichever arrives first. Frames named
    ``<robot>/...`` are looked up as ``px100/...``. Returns {} when the frames are not the URDF's.
    """
    prefix = f"{robot}/"

    def to_urdf(frame: str) -> str:
        return _URDF_PREFIX + frame[len(prefix):] if frame.startswith(prefix) else frame

    def from_urdf(frame: str) -> str:
        return prefix + frame[len(_URDF_PREFIX):] if frame.startswith(_URDF_PREFIX) else frame

    try:
        chain = Urdf.from_file(data_path("urdf", "px100.urdf")).chain(to_urdf(base_frame), to_urdf(ee_frame))
    except (UrdfError, OSError):
        return {}
    return {from_urdf(j.child): from_urdf(j.parent) for j in chain}


class TwistMonitorNode(Node):
    """Compare the TF-derived end-effector twist with the Jacobian twist and publish both."""

    def __init__(self, model: RobotModel | None = None, **kwargs):
        super().__init__("twist_monitor", **kwargs)
        self.robot = declare(self, "robot_name", "px100")
        self.world_frame = declare(self, "world_frame", "world")
        self.ee_frame = declare(self, "ee_frame", f"{self.robot}/ee_gripper_link")
        self.base_frame = declare(self, "base_frame", f"{self.robot}/base_link")
        self.estimator = declare(self, "estimator", "log_midpoint")
        self.qdot_source = declare(self, "qdot_source", DEFAULT_QDOT_SOURCE)
        self.classroom_period = float(declare(self, "classroom_period", 0.1))
        self.singular_warn = float(declare(self, "singular_warn_rad", 0.05))
        #: With parameter measure_latency: per TF message that completed a comparison, the times
        #: (arrival → /vel_err published, arrival → all outputs published, stamp → arrival) [ns].
        self.latency_log: list[tuple[int, int, int]] | None = [] if declare(self, "measure_latency", False) else None
        self._t_vel_err_ns = 0
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"estimator must be one of {ESTIMATORS}, got {self.estimator!r}")
        self.model = model or px100_model()
        self.joint_names = list(self.model.joint_names)
        self._throttle = Throttle(self)
        # the clock only times out frames that are no longer updated (TfGraph expire_s)
        self.tf = TfGraph(fixed_parents=arm_chain_parents(self.robot, self.base_frame, self.ee_frame),
                          clock=lambda: self.get_clock().now().nanoseconds)
        self._have_world_base = False
        self.comparisons = 0
        self.classroom = self.estimator == "classroom"
        if self.classroom:
            self.comparator = ClassroomComparator(self.model, self.classroom_period)
            self.create_timer(self.classroom_period, self._on_classroom_tick)
            self._latest_state = None
            self._previous_state = None
        else:
            self.comparator = TwistComparator(self.model, self.estimator, self.qdot_source)
            self.tf.watch(self.world_frame, self.ee_frame, self._on_pose)

        ns = arm_namespace(self, self.robot)  # /<robot> in the root namespace, else the node's own
        # the handout's names, relative: /end_eff_vel and /vel_err in the root namespace
        self.pub_end_eff_vel = quiet_publisher(self, Twist, "end_eff_vel", OUTPUT_QOS)
        self.pub_vel_err = quiet_publisher(self, Twist, "vel_err", OUTPUT_QOS)
        self.pub_measured = quiet_publisher(self, TwistStamped, f"{ns}/twist/measured", OUTPUT_QOS)
        self.pub_jacobian = quiet_publisher(self, TwistStamped, f"{ns}/twist/jacobian", OUTPUT_QOS)
        self.pub_error = quiet_publisher(self, TwistStamped, f"{ns}/twist/error", OUTPUT_QOS)
        self.pub_pdot = quiet_publisher(self, Vector3Stamped, f"{ns}/ee_point_velocity", OUTPUT_QOS)
        self.pub_manip = quiet_publisher(self, Float64MultiArray, f"{ns}/manipulability", OUTPUT_QOS)
        self.pub_contrib = {
            j: quiet_publisher(self, TwistStamped, f"{ns}/twist/contribution/{j}", OUTPUT_QOS)
            for j in self.joint_names
        }
        self.create_subscription(JointState, f"{ns}/joint_states", self._on_joint_state, STATE_QOS)
        self.create_subscription(TFMessage, "/tf", self._on_tf, TF_QOS)
        self.create_subscription(TFMessage, "/tf_static", self._on_tf_static, TF_STATIC_QOS)
        self.get_logger().info(
            f"twist monitor: {self.world_frame} <- {self.ee_frame}, estimator {self.estimator}, "
            f"qdot from {self.qdot_source}; joint states from {ns}/joint_states; publishing "
            f"{self.pub_end_eff_vel.topic_name}, {self.pub_vel_err.topic_name} and {ns}/twist/*"
        )

    # ------------------------------------------------------------------ inputs
    def _on_joint_state(self, msg: JointState) -> None:
        try:
            s = joint_sample(msg, self.joint_names)
        except MessageError as exc:
            self._throttle.warn("joint_state", f"joint_states ignored: {exc}")
            return
        if self.classroom:
            if self._latest_state is None or s.stamp_ns > self._latest_state.stamp_ns:
                self._previous_state, self._latest_state = self._latest_state, s
            return
        for c in self._guard(lambda: self.comparator.add_joint_state(s.stamp_ns, s.q, s.qdot)) or []:
            self._publish(c)
        reason = self.comparator.last_reason
        # refused (implausible), held back (a stamp far from the stream) or late: one key per cause
        for prefix, key in (("joint state refused", "js_refused"), ("joint state held back", "js_held"),
                            ("joint state stamp", "js_stamp")):
            if reason and reason.startswith(prefix):
                self._throttle.warn(key, f"joint_states: {reason}")

    def _on_tf(self, msg: TFMessage) -> None:
        if self.latency_log is None:
            self._guard(lambda: self.tf.set_transforms(tf_message_items(msg)))
        else:
            t_arrival = time.time_ns()
            n = self.comparisons
            t0 = time.perf_counter_ns()
            self._guard(lambda: self.tf.set_transforms(tf_message_items(msg)))
            if self.comparisons > n and msg.transforms:
                # (TF arrival → /vel_err published, → every output published, TF stamp → arrival) [ns];
                # the last is only meaningful when the publisher stamps with this machine's wall clock
                self.latency_log.append((self._t_vel_err_ns - t0, time.perf_counter_ns() - t0,
                                         t_arrival - stamp_to_ns(msg.transforms[0].header.stamp)))
        self._report_rejected()

    def _on_tf_static(self, msg: TFMessage) -> None:
        self._guard(lambda: self.tf.set_transforms(tf_message_items(msg), static=True))
        self._report_rejected()
        self._update_world_base()

    def _report_rejected(self) -> None:
        if self.tf.rejected:
            self._throttle.warn("tf_rejected", f"TF ignored: {self.tf.rejected[-1]}")
            self.tf.rejected.clear()

    def _update_world_base(self) -> None:
        try:
            T = self.tf.lookup(self.world_frame, self.base_frame)
        except TfError:
            return
        self.comparator.set_world_base(T)
        if not self._have_world_base:
            self._have_world_base = True
            self.get_logger().info(f"{self.world_frame} <- {self.base_frame} from /tf_static: t = {T[:3, 3].round(6)}")

    def _guard(self, fn):
        """Run one step of the pipeline; a bug or bad data is logged, never fatal."""
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - the monitor must survive anything a topic carries
            self._throttle.warn(f"exc_{type(exc).__name__}", f"monitor step failed: {type(exc).__name__}: {exc}")
            return None

    # ------------------------------------------------------------------ comparisons
    def _on_pose(self, stamp_ns: int, T_world_ee: np.ndarray) -> None:
        if not self._have_world_base:
            self._update_world_base()
        c = self._guard(lambda: self.comparator.add_pose(stamp_ns, T_world_ee))
        if c is not None:
            self._publish(c)
            return
        reason = self.comparator.last_reason or ""
        if self.comparator.joints.stamps:
            age = (stamp_ns - self.comparator.joints.stamps[-1]) * 1e-9
            if age > STALE_S:
                self._throttle.warn("stale", f"joint states are {age:.2f} s older than TF: stale data")
                return
        if reason and not reason.startswith(("first pose", "waiting")):
            # e.g. no joint states around the instant, a repeated stamp, or no velocity field with
            # qdot_source measured: say so, or the user sees silence on /vel_err
            self._throttle.warn(f"pose_{reason[:20]}", f"pose at {stamp_ns * 1e-9:.3f} s gave no comparison: {reason}")

    def _on_classroom_tick(self) -> None:
        s = self._latest_state
        if s is None:
            return
        try:
            T = self.tf.lookup(self.world_frame, self.ee_frame)  # the latest transform, as in the handout
        except TfError as exc:
            self._throttle.warn("classroom_tf", f"classroom: no transform yet: {exc}")
            return
        qdot = s.qdot
        if qdot is None and self._previous_state is not None:
            p = self._previous_state
            qdot = (s.q - p.q) / ((s.stamp_ns - p.stamp_ns) * 1e-9)
        stamp = self.get_clock().now().nanoseconds
        c = self._guard(lambda: self.comparator.tick(T, s.q, qdot, stamp))
        if c is not None:
            self._publish(c)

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
    """Entry point ``twist_node``: ``ros2 run xsarm_twist twist_node --ros-args -p estimator:=classroom``."""
    return run_node(TwistMonitorNode, args=args)


if __name__ == "__main__":
    raise SystemExit(main())
