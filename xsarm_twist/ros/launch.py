"""Start the nodes for the ``xsarm-twist`` subcommands: the only place a command reaches rclpy.

The commands in :mod:`xsarm_twist.commands` parse and check their arguments, then call one of
these: :func:`run_sim` (arm simulator + state publisher), :func:`run_monitor`, :func:`run_record`,
:func:`run_demo` (the whole pipeline on the lock-stepped clock). Each initialises ROS, runs, and
shuts ROS down again, also after an error. :func:`node_parameters` turns a command's options into
parameter overrides that leave out what the command line's ``--ros-args`` set, and
:func:`local_dds_for_demo` keeps a self-contained run's DDS traffic on this machine.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from xsarm_twist.core import contract
from xsarm_twist.ros import node_utils

# ------------------------------------------------------------------------------ parameters


def _flatten(prefix: str, value, out: set[str]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out.add(prefix)


def ros_parameter_names(ros_args: Sequence[str]) -> dict[str, str]:
    """Parameters the ROS arguments set: ``-p NAME:=VALUE`` (value text) and the names in every
    ``--params-file`` (value ``""``; an unreadable file is left for rclpy to report)."""
    found: dict[str, str] = {}
    ros_args = list(ros_args)
    for flag, arg in zip(ros_args, ros_args[1:]):
        if flag in ("-p", "--param") and ":=" in arg:
            name, value = arg.split(":=", 1)
            found[name.rsplit(":", 1)[-1]] = value
        elif flag == "--params-file":
            try:
                from xsarm_twist.core.safe_yaml import load_yaml

                with open(arg, encoding="utf-8") as f:
                    doc = load_yaml(f.read())
            except Exception:  # noqa: BLE001 - unreadable or not YAML: rclpy reports it
                continue
            names: set[str] = set()
            for section in (doc or {}).values() if isinstance(doc, dict) else ():
                if isinstance(section, dict) and isinstance(section.get("ros__parameters"), dict):
                    _flatten("", section["ros__parameters"], names)
            found.update({n: found.get(n, "") for n in names})
    return found


def node_parameters(ros_args: Sequence[str], **values) -> list[Parameter]:
    """``rclpy`` Parameters for a node from a command's options, leaving out those ``ros_args`` set
    (ROS arguments win: rclpy would otherwise let code overrides beat them)."""
    given = ros_parameter_names(ros_args)
    return [Parameter(name, value=value) for name, value in values.items() if name not in given]


# ------------------------------------------------------------------------------ discovery


def knows_discovery_range() -> bool:
    """True when the installed ROS 2 reads ``ROS_AUTOMATIC_DISCOVERY_RANGE`` (Iron and newer);
    False for Humble, which knows only ``ROS_LOCALHOST_ONLY``."""
    distro = os.environ.get("ROS_DISTRO", "").lower()
    if distro:
        return distro not in ("foxy", "galactic", "humble")
    try:  # rclpy's event_handler module came with Iron, with the discovery range
        return importlib.util.find_spec("rclpy.event_handler") is not None
    except ImportError:
        return True


def local_dds_for_demo() -> None:
    """Keep a self-contained run's DDS on this machine, in a domain of its own unless one was chosen.

    Only the embedded ``demo`` calls this; every other command leaves the discovery settings as the
    user set them (an arm may be on another computer). Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE``
    (Iron and newer) and, where the distribution knows only that (Humble), ``ROS_LOCALHOST_ONLY``.
    It must run before ROS is initialised.
    """
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    if not knows_discovery_range():
        os.environ["ROS_LOCALHOST_ONLY"] = "1"


# ------------------------------------------------------------------------------ sim


def remaps_for_one_node(ros_args: Sequence[str], node_name: str) -> list[str]:
    """The ROS arguments with every node-name remap (``-r __node:=X``, ``__name:=X``) narrowed to the
    node called ``node_name`` (``-r node_name:__node:=X``).

    A process that holds several nodes gets the command line's ROS arguments in one context, and a
    bare ``__node`` remap would rename all of them alike (two nodes of one name, colliding parameter
    services). Namespace remaps (``__ns``), topic remaps and parameters still apply to every node.
    """
    out = list(ros_args)
    for i in range(1, len(out)):
        if out[i - 1] in ("-r", "--remap") and out[i].startswith(("__node:=", "__name:=")):
            out[i] = f"{node_name}:{out[i]}"
    return out


@dataclass(frozen=True)
class SimInfo:
    """What ``run_sim`` started, for the command's banner."""

    arm_ns: str
    profile: str
    rate_hz: float


def run_sim(ros_args: Sequence[str], *, robot: str, profile: str, rate_hz: float, tf_rate_hz: float,
            mode_config: str = "", motor_config: str = "", command_timeout_s: float = contract.ARM_COMMAND_TIMEOUT_S,
            fast: bool = False,
            duration_s: float | None = None, on_ready: Callable[[SimInfo], None] | None = None) -> str:
    """Run the embedded PX100 (arm node + state publisher) in namespace ``/<robot>`` until stopped.

    Args:
        ros_args: ``--ros-args ...`` of the command line (they win over the values here).
        robot: Robot name (namespace and frame prefix).
        profile: Servo profile name (:data:`xsarm_twist.core.contract.PROFILE_NAMES`).
        rate_hz: Joint-state rate [Hz]; 0 means the profile's.
        tf_rate_hz: The state publisher's cap [Hz].
        mode_config: Interbotix mode config file ("" = ours).
        motor_config: Interbotix motor config file ("" = ours).
        command_timeout_s: Zero a velocity goal not renewed for this long [s]; 0 = never (as the real
            servo); by default :data:`~xsarm_twist.core.contract.ARM_COMMAND_TIMEOUT_S`.
        fast: Lock-stepped sim clock on ``/clock`` instead of real time.
        duration_s: Stop after this long [s] (None: until a stop signal).
        on_ready: Called once both nodes exist.

    Returns:
        Why the run ended (:meth:`xsarm_twist.ros.runner.Runner.run`).
    """
    from xsarm_twist.ros.arm_node import ArmSimNode, node_name_for
    from xsarm_twist.ros.runner import Runner
    from xsarm_twist.ros.state_publisher import StatePublisherNode

    # the arm node is xs_sdk (xs_sdk_sim with the interbotix-sim profile); a -r __node:= renames it alone
    arm_name = node_name_for(ros_parameter_names(ros_args).get("profile") or profile)
    rclpy.init(args=remaps_for_one_node(ros_args, arm_name), signal_handler_options=SignalHandlerOptions.NO)
    runner = Runner(fast=fast)
    try:
        def kw(**params):
            out = runner.node_kwargs()
            out["parameter_overrides"] += node_parameters(ros_args, **params)
            return out

        # in namespace /ROBOT, as Interbotix's launch file starts xs_sdk and robot_state_publisher
        # (-r __ns:=... in the ROS arguments moves both)
        arm = runner.add(ArmSimNode(arm_name, namespace=robot, **kw(
            robot_name=robot, profile=profile, rate_hz=float(rate_hz),
            mode_configs=mode_config, motor_configs=motor_config,
            command_timeout_s=float(command_timeout_s))))
        runner.add(StatePublisherNode(namespace=robot, **kw(robot_name=robot, publish_frequency=float(tf_rate_hz))))
        if on_ready is not None:
            on_ready(SimInfo(arm.arm_ns, arm.profile.name, arm.profile.rate_hz))
        return runner.run(duration_s=duration_s)
    finally:
        runner.shutdown()
        if rclpy.ok():
            rclpy.shutdown()


# ------------------------------------------------------------------------------ monitor


def run_monitor(ros_args: Sequence[str], **params) -> int:
    """Run the twist monitor node alone until stopped; ``params`` are its parameters. Returns the exit code."""
    from xsarm_twist.ros.monitor_node import TwistMonitorNode

    overrides = node_parameters(ros_args, **params)
    return node_utils.run_node(lambda: TwistMonitorNode(parameter_overrides=overrides), args=list(ros_args),
                               parameter_errors="raise")


# ------------------------------------------------------------------------------ record


def _message_class(type_name: str) -> type:
    """``pkg/msg/Type`` → the generated Python class."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def resolve_topics(node, wanted: list[str], known: dict[str, type], timeout_s: float = 3.0) -> dict[str, type]:
    """Topic → message class for ``wanted``: from ``known``, else from the ROS graph.

    Raises:
        ValueError: A topic not in ``known`` has no publisher within ``timeout_s``, or several types.
    """
    out = {t: known[t] for t in wanted if t in known}
    pending = [t for t in wanted if t not in known]
    deadline = time.monotonic() + timeout_s
    while pending:
        graph = dict(node.get_topic_names_and_types())
        for topic in list(pending):
            types = graph.get(topic)
            if types:
                if len(types) > 1:
                    raise ValueError(f"{topic} is published with several types: {types}")
                out[topic] = _message_class(types[0])
                pending.remove(topic)
        if pending and time.monotonic() > deadline:
            raise ValueError(
                f"cannot learn the type of {pending}: no publisher seen within {timeout_s:.0f} s "
                f"(known without a publisher: {sorted(known)})"
            )
        if pending:
            time.sleep(0.1)
    return {t: out[t] for t in wanted}


@dataclass
class RecordResult:
    """How ``run_record`` ended.

    Attributes:
        code: The exit code of the node's run (0 = ended normally).
        started: Whether the recorder node was created.
        error: Why the topics could not be resolved (None when they were).
        counts: Messages in the file per topic (what its summary says).
        lost_counts: Messages received but not in the file, per topic.
        errors: One line per kind of failure (write, summary, deleted file, metadata).
        warnings: Conditions that cost no message.
        finished: The file has its summary and footer, and ``metadata.yaml`` is written.
        vanished: The file was deleted while recording.
        duration_s: Wall time from the first message to the end [s] (None: no message).
        transport_lost: Messages DDS reported lost before they reached the recorder, per topic.
        incompatible: Topics with a publisher of incompatible QoS (never matched) → the policy.
    """

    code: int
    started: bool = False
    error: str | None = None
    counts: dict[str, int] = field(default_factory=dict)
    lost_counts: dict[str, int] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    finished: bool = False
    vanished: bool = False
    duration_s: float | None = None
    transport_lost: dict[str, int] = field(default_factory=dict)
    incompatible: dict[str, str] = field(default_factory=dict)

    @property
    def total_messages(self) -> int:
        return sum(self.counts.values())

    @property
    def write_errors(self) -> int:
        """Messages lost (the sum of :attr:`lost_counts`)."""
        return sum(self.lost_counts.values())


def run_record(ros_args: Sequence[str], out: str, *, robot: str, topics: list[str] | None = None,
               metadata: dict[str, str] | None = None, use_sim_time: bool = False, duration_s: float | None = None,
               wait_s: float | None = None, progress: Callable[[float, int], None] | None = None) -> RecordResult:
    """Record a live system's topics to the MCAP file ``out`` until a stop signal or ``duration_s``.

    Args:
        ros_args: ``--ros-args ...`` of the command line.
        out: The MCAP file to write (in a bag folder of its own).
        robot: Robot name; the default topics are those of a monitor in the namespace the ROS
            arguments give (``-r __ns:=/arm1``).
        topics: Topics to record (None: the run's topics, :func:`xsarm_twist.ros.recorder.default_topics`).
        metadata: Key/value pairs for the file's metadata record.
        use_sim_time: Stamp with ``/clock``.
        duration_s: Wall time to record from the first message received [s] (None: until a stop signal).
        wait_s: Wall time to wait for the first message before giving up [s] (None: no limit).
        progress: Called every 5 s of wall time with (elapsed [s], messages so far).
    """
    from xsarm_twist.ros.recorder import RecorderNode, default_topics

    state: dict = {"recorder": None, "error": None}

    def make_node():
        probe = rclpy.create_node("xsarm_twist_record_probe")
        try:
            known = default_topics(robot, probe.get_namespace())
            chosen = resolve_topics(probe, topics, known) if topics else known
        except ValueError as exc:
            state["error"] = str(exc)
            raise
        finally:
            probe.destroy_node()
        params = node_parameters(ros_args, use_sim_time=bool(use_sim_time))
        node = RecorderNode(out, chosen, metadata=dict(metadata or {}), parameter_overrides=params)
        state["recorder"] = node
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        t0 = time.monotonic()
        if progress is not None:
            node.create_timer(5.0, lambda: progress(time.monotonic() - t0, node.total_messages()), clock=wall)

        def check_time() -> None:
            # Wall clock: a duration means seconds of recording, also when stamps follow /clock; and
            # from the first message, so that discovery does not eat into it.
            first = node.first_message_monotonic
            now = time.monotonic()
            if first is None:
                if wait_s is not None and now - t0 >= wait_s:
                    node.finished = True
            elif duration_s is not None and now - first >= duration_s:
                node.finished = True

        if duration_s is not None or wait_s is not None:
            node.create_timer(0.01, check_time, clock=wall)
        return node

    # every stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT) ends the spin; close() writes the footer
    code = node_utils.run_node(make_node, args=list(ros_args), on_exit=lambda node: node.close(),
                               parameter_errors="raise")
    recorder = state["recorder"]
    if recorder is None:
        return RecordResult(code=code, error=state["error"])
    recorder.close()
    first = recorder.first_message_monotonic
    return RecordResult(code=code, started=True, counts=recorder.message_counts, lost_counts=recorder.lost_counts,
                        errors=recorder.errors, warnings=recorder.warnings,
                        finished=recorder.metadata_path is not None, vanished=recorder.failed is not None,
                        duration_s=None if first is None else recorder.closed_monotonic - first,
                        transport_lost={t: n for t, n in recorder.transport_lost_counts.items() if n},
                        incompatible=dict(recorder.incompatible))


# ------------------------------------------------------------------------------ dance


def run_dance(ros_args: Sequence[str], *, model, dance, **params) -> int:
    """Run the dance commander on ``dance`` against whatever arm is running, until it finished
    or was stopped (:func:`xsarm_twist.ros.dance_node.run_commander`).

    Args:
        ros_args: ``--ros-args ...`` of the command line (they win over ``params``).
        model: The robot model.
        dance: The parsed dance (:class:`~xsarm_twist.core.dance.Dance`).
        **params: The commander's parameters (``dance_file``, ``switch_modes``, ...).

    Returns:
        The commander's exit code: 0 for a dance done as predicted or a clean stop, else 1.
    """
    from xsarm_twist.ros.dance_node import DanceCommanderNode, run_commander

    overrides = node_parameters(ros_args, **params)
    return run_commander(lambda: DanceCommanderNode(model=model, dance=dance, parameter_overrides=overrides),
                         args=list(ros_args), parameter_errors="raise")


# ------------------------------------------------------------------------------ demo


def run_demo(mcap_path: str, *, profile: str, rate_hz: float, tf_rate_hz: float, estimator: str,
             qdot_source: str, fast: bool, dance_file: str | None = None, dance=None, checked=None,
             metadata: dict[str, str] | None = None,
             progress: Callable[[str, float, float, int], None] | None = None) -> dict:
    """Run the arm simulator, state publisher, monitor, recorder and dance commander in one process.

    Args:
        mcap_path: The recording to write.
        profile: Servo profile name.
        rate_hz: Joint-state rate [Hz].
        tf_rate_hz: The state publisher's cap [Hz].
        estimator: The monitor's estimator.
        qdot_source: The monitor's joint-velocity source.
        fast: Lock-stepped sim clock instead of real time.
        dance_file: The dance (None: the handout's).
        dance: The parsed dance (:class:`~xsarm_twist.core.dance.Dance`), handed to the commander so the
            file is not parsed twice; None: the commander reads ``dance_file``.
        checked: The pre-flight verdict of ``dance``
            (:class:`~xsarm_twist.core.dance.handover.CheckedStart`), taken by the commander when its
            inputs are the arm's (else the commander checks again).
        metadata: The recording's metadata record.
        progress: Called as the run goes with (phase or state, elapsed [s], dance duration [s], comparisons).

    Returns:
        Facts about the run: why it ended, the commander's state and refusal, the safety filter's
        interventions, mechanical stops hit, the live comparisons, wall time [s], the file and the
        message counts (of the topics that got messages).
    """
    from xsarm_twist.core.model import px100_model
    from xsarm_twist.ros.arm_node import ArmSimNode
    from xsarm_twist.ros.dance_node import DanceCommanderNode
    from xsarm_twist.ros.monitor_node import TwistMonitorNode
    from xsarm_twist.ros.recorder import RecorderNode
    from xsarm_twist.ros.runner import Runner
    from xsarm_twist.ros.state_publisher import StatePublisherNode

    model = px100_model()
    rclpy.init(args=[])
    runner = Runner(fast=fast)
    try:
        kw = runner.node_kwargs
        # the arm's own command timeout bounds a stalled commander (docs/real-arm.md)
        arm = runner.add(ArmSimNode(namespace="px100", **kw(profile=profile, rate_hz=float(rate_hz),
                                                           command_timeout_s=contract.ARM_COMMAND_TIMEOUT_S)))
        runner.add(StatePublisherNode(namespace="px100", **kw(publish_frequency=float(tf_rate_hz))))
        monitor = runner.add(TwistMonitorNode(model=model, **kw(estimator=estimator, qdot_source=qdot_source)))
        recorder = runner.add(RecorderNode(str(mcap_path), metadata=dict(metadata or {}), **kw()))
        dance_params = {"dance_file": str(dance_file)} if dance_file else {}
        dance_params["discovery_wait_s"] = 0.0  # every node is in this process: nothing to discover
        if profile == "ideal":  # its servos follow every goal at once and exactly: nothing to compensate
            dance_params["compensate_servo"] = False
        commander = runner.add(DanceCommanderNode(model=model, dance=dance, checked=checked, **kw(**dance_params)))
        total = commander.dance.duration
        t_wall = time.monotonic()

        def on_progress(elapsed: float) -> None:
            if progress:
                progress(commander.phase or commander.state, elapsed, total, monitor.comparisons)

        reason = runner.run(until=lambda: commander.finished, duration_s=total + 30.0,
                            wall_timeout_s=max(120.0, 3 * total + 30), on_progress=on_progress)
        if reason == "done" and commander.state == "done":
            runner.run(duration_s=0.3, wall_timeout_s=10.0)  # let the last samples reach the recorder
        wall = time.monotonic() - t_wall
        recorder.close()  # the file whole, its counts final: what was lost is known now
        return {
            "reason": reason,
            "commander_state": commander.state,
            "refusal": commander.refusal,
            "filter_flags": dict(commander.filter_flags),
            "stop_events": [f"{e.joint} {e.limit} at {e.time:.2f} s" for e in arm.stop_events],
            "live_comparisons": monitor.comparisons,
            "wall_s": wall,
            "mcap": str(mcap_path),
            # the topics in the recording (a channel exists from its first message): the
            # commander's twist topics stay silent in a dance without twist segments
            "counts": {t: n for t, n in recorder.message_counts.items() if n},
            # messages the recorder received but could not write (a full disk), per topic, and why
            "lost": {t: n for t, n in recorder.lost_counts.items() if n},
            "transport_lost": {t: n for t, n in recorder.transport_lost_counts.items() if n},
            "recording_errors": recorder.errors,
        }
    finally:
        runner.shutdown()
        if rclpy.ok():
            rclpy.shutdown()


# ------------------------------------------------------------------------------ grade


def run_grade_session(command: Sequence[str], out, *, duration_s: float, progress: Callable[[str], None] | None = None):
    """Run a student's node (``command``, a process of its own) against the embedded arm in real time
    and record the session into the bag folder ``out``; see :mod:`xsarm_twist.ros.grade_session`.

    Returns:
        The :class:`~xsarm_twist.ros.grade_session.GradeSession` (its ``verdict`` says why the node
        cannot be graded, None when it can).
    """
    from xsarm_twist.ros.grade_session import choose_domain, run_session

    # a domain of its own, on this machine: the node inherits the environment
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(choose_domain())
    if not knows_discovery_range():
        os.environ["ROS_LOCALHOST_ONLY"] = "1"
    return run_session(list(command), out, duration_s=duration_s, progress=progress)
