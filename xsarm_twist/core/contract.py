"""The contract in one place: names, frames, topics and thresholds every layer agrees on (no ROS).

The nodes, the recorder, the offline reader, the report and the command line read these instead of
spelling them again. Topic names are relative to the arm's namespace (``/<robot>`` for a node in the
root namespace, the node's own otherwise: :func:`xsarm_twist.ros.node_utils.arm_prefix`), except the
TF topics, which are absolute as robot_state_publisher publishes them, and the handout's outputs,
which are relative to the monitor's own namespace (so ``/end_eff_vel`` in the root namespace).

Example:
    >>> ee_frame("arm1"), JOINT_STATES, HANDOUT_ERROR
    ('arm1/ee_gripper_link', 'joint_states', 'vel_err')
"""

from __future__ import annotations

import re

# ---------------------------------------------------------------------------------- robot and frames
#: The robot name Interbotix's launch files use for the PX100; it prefixes namespaces and frames.
DEFAULT_ROBOT = "px100"
#: The unprefixed root frame of Interbotix's description (``use_world_frame:=true``).
WORLD_FRAME = "world"
#: The arm's base link and end effector, without the ``<robot>/`` prefix.
BASE_LINK = "base_link"
EE_LINK = "ee_gripper_link"
#: The joint group of the four arm joints, as in the motor config's ``groups:``.
ARM_GROUP = "arm"
#: The joints a PX100's joint states name (xs_sdk: the arm's four, the gripper and its two fingers).
JOINT_NAMES = ("waist", "shoulder", "elbow", "wrist_angle", "gripper", "left_finger", "right_finger")


#: A robot name is one ROS name token: it prefixes topics (``/<robot>/joint_states``) and frames.
_ROBOT_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
#: Longest robot name [characters]: its frames (``<robot>/ee_gripper_link``) stay well inside the
#: TF graph's frame-id bound and DDS's topic-name limit.
MAX_ROBOT_NAME_CHARS = 64


def check_robot_name(robot_name: str) -> str:
    """Return ``robot_name`` if it is one ROS name token (letters, digits, ``_``; not starting with a
    digit, no ``__``) of at most :data:`MAX_ROBOT_NAME_CHARS` characters, else raise ValueError
    naming it.

    >>> check_robot_name("arm1")
    'arm1'
    """
    if isinstance(robot_name, str) and len(robot_name) > MAX_ROBOT_NAME_CHARS:
        raise ValueError(f"robot_name must be at most {MAX_ROBOT_NAME_CHARS} characters, got "
                         f"{len(robot_name)} ({robot_name[:20]!r}...)")
    if not isinstance(robot_name, str) or not _ROBOT_NAME.match(robot_name) or "__" in robot_name:
        shown = repr(robot_name)
        raise ValueError(
            f"robot_name must be one ROS name token (letters, digits and '_', not starting with a digit), "
            f"got {shown if len(shown) <= 60 else shown[:57] + '...'}"
        )
    return robot_name


def base_frame(robot: str = DEFAULT_ROBOT) -> str:
    """The base frame of ``robot`` (``px100/base_link``)."""
    return f"{robot}/{BASE_LINK}"


def ee_frame(robot: str = DEFAULT_ROBOT) -> str:
    """The end-effector frame of ``robot`` (``px100/ee_gripper_link``)."""
    return f"{robot}/{EE_LINK}"


# ---------------------------------------------------------------------------------- xs_sdk names
#: Relative to the arm's namespace (docs/xs-sdk-contract.md).
JOINT_STATES = "joint_states"
JOINT_GROUP_COMMAND = "commands/joint_group"
JOINT_SINGLE_COMMAND = "commands/joint_single"
JOINT_TRAJECTORY_COMMAND = "commands/joint_trajectory"
ROBOT_DESCRIPTION = "robot_description"
SET_OPERATING_MODES = "set_operating_modes"
GET_ROBOT_INFO = "get_robot_info"
TORQUE_ENABLE = "torque_enable"
REBOOT_MOTORS = "reboot_motors"
SET_MOTOR_PID_GAINS = "set_motor_pid_gains"
SET_MOTOR_REGISTERS = "set_motor_registers"
GET_MOTOR_REGISTERS = "get_motor_registers"
#: Absolute, as robot_state_publisher publishes them.
TF = "/tf"
TF_STATIC = "/tf_static"

# ---------------------------------------------------------------------------------- our outputs
#: The handout's outputs (geometry_msgs/Twist), relative to the monitor's namespace.
HANDOUT_TWIST = "end_eff_vel"
HANDOUT_ERROR = "vel_err"
#: The monitor's stamped and derived outputs, relative to the arm's namespace.
TWIST_MEASURED = "twist/measured"
TWIST_JACOBIAN = "twist/jacobian"
TWIST_ERROR = "twist/error"
EE_POINT_VELOCITY = "ee_point_velocity"
#: One per joint: ``twist/contribution/<joint>``, column j of J_s times q̇_j.
TWIST_CONTRIBUTION = "twist/contribution"
MANIPULABILITY = "manipulability"
#: The commander's current segment (std_msgs/String, transient local).
DANCE_PHASE = "dance/phase"
#: The commander, in twist segments only, once per tick (relative to the arm's namespace):
#: the task velocity it asked for (TwistStamped, frame world, stamped at the tick): linear = the
#: velocity of the ee_gripper_link origin [m/s] (feed-forward + gain x path error, not v_s),
#: angular.y = the pitch rate [rad/s] (angular.x and .z are 0: not task components);
TWIST_COMMANDED = "twist/commanded"
#: the point path error p_ref - p_measured [m] (Vector3Stamped, frame world);
TWIST_PATH_ERROR = "twist/path_error"
#: the pitch error θ_ref - θ_measured [rad] (std_msgs/Float64; its stamp is the path error's).
TWIST_PITCH_ERROR = "twist/pitch_error"

#: The embedded simulator's own joint truth (unquantised positions and velocities at the model's
#: time), published only by ``xsarm-twist grade`` beside the arm, relative to the arm's namespace: the
#: reference a student's node is graded against. Nothing else publishes or needs it.
SIM_JOINT_TRUTH = "sim/joint_truth"

#: The message type of every topic above, by its name in this module (``pkg/msg/Type``).
TOPIC_TYPES = {
    JOINT_STATES: "sensor_msgs/msg/JointState",
    JOINT_GROUP_COMMAND: "interbotix_xs_msgs/msg/JointGroupCommand",
    JOINT_SINGLE_COMMAND: "interbotix_xs_msgs/msg/JointSingleCommand",
    JOINT_TRAJECTORY_COMMAND: "interbotix_xs_msgs/msg/JointTrajectoryCommand",
    ROBOT_DESCRIPTION: "std_msgs/msg/String",
    TF: "tf2_msgs/msg/TFMessage",
    TF_STATIC: "tf2_msgs/msg/TFMessage",
    HANDOUT_TWIST: "geometry_msgs/msg/Twist",
    HANDOUT_ERROR: "geometry_msgs/msg/Twist",
    TWIST_MEASURED: "geometry_msgs/msg/TwistStamped",
    TWIST_JACOBIAN: "geometry_msgs/msg/TwistStamped",
    TWIST_ERROR: "geometry_msgs/msg/TwistStamped",
    EE_POINT_VELOCITY: "geometry_msgs/msg/Vector3Stamped",
    MANIPULABILITY: "std_msgs/msg/Float64MultiArray",
    DANCE_PHASE: "std_msgs/msg/String",
    TWIST_COMMANDED: "geometry_msgs/msg/TwistStamped",
    TWIST_PATH_ERROR: "geometry_msgs/msg/Vector3Stamped",
    TWIST_PITCH_ERROR: "std_msgs/msg/Float64",
    SIM_JOINT_TRUTH: "sensor_msgs/msg/JointState",
}
#: The topics of a run as the recorder records them, in its order: role -> name in this module.
RUN_TOPICS = {
    "joint_states": JOINT_STATES,
    "joint_group": JOINT_GROUP_COMMAND,
    "tf": TF,
    "tf_static": TF_STATIC,
    "end_eff_vel": HANDOUT_TWIST,
    "vel_err": HANDOUT_ERROR,
    "measured": TWIST_MEASURED,
    "jacobian": TWIST_JACOBIAN,
    "error": TWIST_ERROR,
    "ee_point_velocity": EE_POINT_VELOCITY,
    "manipulability": MANIPULABILITY,
    "phases": DANCE_PHASE,
}
#: The commander's twist-segment topics the recorder records too (after RUN_TOPICS): role -> name.
TWIST_DANCE_TOPICS = {
    "twist_commanded": TWIST_COMMANDED,
    "path_error": TWIST_PATH_ERROR,
    "pitch_error": TWIST_PITCH_ERROR,
}
#: The rest of what the xs_sdk driver subscribes to (Interbotix's Python API sends single-joint moves
#: and the gripper on joint_single, Cartesian moves on joint_trajectory) and the latched URDF the
#: state publisher offers; the recorder records these after the two sets above: role -> name.
DRIVER_TOPICS = {
    "joint_single": JOINT_SINGLE_COMMAND,
    "joint_trajectory": JOINT_TRAJECTORY_COMMAND,
    "robot_description": ROBOT_DESCRIPTION,
}
_HANDOUT_TOPICS = (HANDOUT_TWIST, HANDOUT_ERROR)


def resolve_topic(name: str, arm_ns: str, node_ns: str = "/") -> str:
    """The absolute name of one of the topics above.

    Args:
        name: A topic name of this module (``JOINT_STATES``, ``TF``, ``HANDOUT_ERROR``, ...).
        arm_ns: The arm's absolute namespace without a trailing ``/`` (``/px100``, ``/arm1``).
        node_ns: The monitor's namespace, for the handout's outputs (``/`` gives ``/vel_err``).

    >>> resolve_topic(JOINT_STATES, "/px100"), resolve_topic(TF, "/px100"), resolve_topic(HANDOUT_ERROR, "/px100")
    ('/px100/joint_states', '/tf', '/vel_err')
    """
    if name.startswith("/"):
        return name
    if name in _HANDOUT_TOPICS:
        return f"{node_ns.rstrip('/')}/{name}"
    return f"{arm_ns}/{name}"


def run_topics(arm_ns: str, node_ns: str = "/") -> dict[str, tuple[str, str]]:
    """``{role: (absolute topic, message type)}`` of a twist-monitor run, in the recorder's order.

    >>> run_topics("/px100")["joint_states"]
    ('/px100/joint_states', 'sensor_msgs/msg/JointState')
    """
    return {role: (resolve_topic(name, arm_ns, node_ns), TOPIC_TYPES[name]) for role, name in RUN_TOPICS.items()}


def twist_dance_topics(arm_ns: str) -> dict[str, tuple[str, str]]:
    """``{role: (absolute topic, message type)}`` of the commander's twist-segment outputs.

    >>> twist_dance_topics("/px100")["twist_commanded"]
    ('/px100/twist/commanded', 'geometry_msgs/msg/TwistStamped')
    """
    return {role: (resolve_topic(name, arm_ns), TOPIC_TYPES[name]) for role, name in TWIST_DANCE_TOPICS.items()}


def driver_topics(arm_ns: str) -> dict[str, tuple[str, str]]:
    """``{role: (absolute topic, message type)}`` of :data:`DRIVER_TOPICS`.

    >>> driver_topics("/px100")["joint_single"]
    ('/px100/commands/joint_single', 'interbotix_xs_msgs/msg/JointSingleCommand')
    """
    return {role: (resolve_topic(name, arm_ns), TOPIC_TYPES[name]) for role, name in DRIVER_TOPICS.items()}


#: The name of the MCAP metadata record our recorder writes and our reader looks for.
METADATA_NAME = "xsarm_twist"

# ---------------------------------------------------------------------------------- simulator
#: The servo-model profiles of the embedded simulator.
PROFILE_NAMES = ("hardware", "interbotix-sim", "ideal")

# ---------------------------------------------------------------------------------- safety
#: How close the commander lets a joint come to a URDF limit, in prediction and at run time [rad].
LIMIT_MARGIN_RAD = 0.05
#: A dance whose predicted straight-arm distance falls below this is refused [rad].
SINGULARITY_THRESHOLD_RAD = 0.15
#: A twist dance whose gripper point (ee_gripper_link origin) would go below this height in world is
#: refused: the plane of the arm's base, the table it stands on [m].
WORKSPACE_FLOOR_M = 0.0
#: A twist dance whose predicted point path error |p_ref - p| would exceed this is refused: the
#: reference leaves what the arm can reach or follow (ten times the circle's RMS target) [m].
PATH_ERROR_LIMIT_M = 0.005
#: Likewise for the pitch error |θ_ref - θ| [rad].
PITCH_ERROR_LIMIT_RAD = 0.05
#: The monitor flags (and the report marks) a pose closer than this to the straight arm [rad].
NEAR_SINGULAR_RAD = 0.05
#: The commander zeroes its command when the newest joint state is older than this [s].
STALE_TIMEOUT_S = 0.2
#: The commander repeats an unchanged command this often [s]; a supervisor's timeout must exceed it.
KEEPALIVE_S = 0.2
#: The embedded arm's ``command_timeout_s`` every launch asks for, and how long the commander's
#: safety filter assumes its last command may persist [s]: a joint in velocity mode whose goal no
#: command renewed for this long is zeroed. It exceeds the keep-alive period.
ARM_COMMAND_TIMEOUT_S = 0.5
#: The supervisor zeroes a group whose nonzero command has not been repeated for this long [s].
SUPERVISOR_TIMEOUT_S = 0.5
