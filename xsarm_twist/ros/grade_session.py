"""A live grading session: the embedded arm, a recorder, and a student's node as a process of its own.

:class:`GradeWatchNode` sits beside the simulated arm in the same process: after each of the arm's
steps it publishes the simulator's own joint truth on ``/<robot>/sim/joint_truth`` (the reference
the node is graded against; nothing of ours publishes the student's topics), follows the arm
commands the node sends, and lists the topics other processes publish. :func:`run_session` runs
the whole session (see :mod:`xsarm_twist.commands.grade`) and returns a :class:`GradeSession`.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from interbotix_xs_msgs.msg import JointGroupCommand
from rclpy.node import Node
from sensor_msgs.msg import JointState

from xsarm_twist.core import contract
from xsarm_twist.ros.conversions import ns_to_stamp
from xsarm_twist.ros.node_utils import OUTPUT_QOS, STATE_QOS

__all__ = ["GradeWatchNode", "GradeSession", "run_session", "GRADE_TF_RATE_HZ", "QUIET_S", "MIN_SESSION_S",
           "WATCH_AFTER_S", "GRADE_PROFILE"]

#: The state publisher's cap in a grading session [Hz]: TF at about 15 Hz, as in Interbotix's simulator,
#: so that a timer-paced node sees windows of one and of two TF intervals.
GRADE_TF_RATE_HZ = 15.0
#: The servo profile of the session: the real arm's ramps, limits and latency, without its
#: quantisation (joint_states stay exact, so a correct node can reach the numerical limit).
GRADE_PROFILE = "hardware"
#: The session ends when the node's commands have been zero or absent this long after it moved the arm [s].
QUIET_S = 2.0
#: ... but never sooner than this after its first command [s]: the handout's dance runs 10 s (wake
#: up 1 s, freeze 2 s, dance 7 s, freeze), and its 2 s freeze must not be taken for the end.
MIN_SESSION_S = 10.0
#: After SIGINT, the arm is watched this long [s].
WATCH_AFTER_S = 2.0
#: The arm moved when a joint went faster than this [rad/s].
MOVED_RAD_S = 0.05


class GradeWatchNode(Node):
    """Publishes the arm's joint truth after each step and follows the commands and the graph."""

    def __init__(self, arm, robot: str = contract.DEFAULT_ROBOT, **kwargs):
        super().__init__("xsarm_twist_grade_watch", **kwargs)
        self.arm = arm
        ns = f"/{robot}"
        self.truth_pub = self.create_publisher(JointState, contract.resolve_topic(contract.SIM_JOINT_TRUTH, ns),
                                               OUTPUT_QOS)
        self.create_subscription(JointState, f"{ns}/{contract.JOINT_STATES}", self._on_joint_state, STATE_QOS)
        self.create_subscription(JointGroupCommand, f"{ns}/{contract.JOINT_GROUP_COMMAND}", self._on_command,
                                 STATE_QOS)
        self.names = list(arm.joint_order)
        self.moved = False
        #: When the first command arrived and the last one that was not all zeros (monotonic) [ns].
        self.first_cmd_ns: int | None = None
        self.max_speed = 0.0
        self.last_nonzero_cmd_ns: int | None = None
        self.commands = 0
        self.speed_now = 0.0
        self._last_truth_ns: int | None = None
        self.foreign: dict[str, set[str]] = {}

    def _on_joint_state(self, _msg) -> None:
        state = self.arm.true_state()
        if state is None:
            return
        stamp, q, qd = state
        if self._last_truth_ns is not None and stamp <= self._last_truth_ns:
            return
        self._last_truth_ns = stamp
        msg = JointState()
        msg.header.stamp = ns_to_stamp(stamp)
        msg.name = self.names
        msg.position = [float(x) for x in q]
        msg.velocity = [float(x) for x in qd]
        self.truth_pub.publish(msg)
        self.speed_now = float(np.max(np.abs(qd))) if len(qd) else 0.0
        self.max_speed = max(self.max_speed, self.speed_now)
        if self.speed_now > MOVED_RAD_S:
            self.moved = True

    def _on_command(self, msg) -> None:
        self.commands += 1
        if self.first_cmd_ns is None:
            self.first_cmd_ns = time.monotonic_ns()
        if any(abs(c) > 1e-9 for c in msg.cmd):
            self.last_nonzero_cmd_ns = time.monotonic_ns()

    def survey(self, own: set[str]) -> None:
        """Note every topic some node outside this process publishes (name → types)."""
        for topic, types in self.get_topic_names_and_types():
            try:
                infos = self.get_publishers_info_by_topic(topic)
            except Exception:  # a topic gone between the two calls
                continue
            if any(i.node_name not in own for i in infos):
                self.foreign.setdefault(topic, set()).update(types)


@dataclass
class GradeSession:
    """How a live session went.

    Attributes:
        command: The node's command line.
        reason: Why the session ended: ``quiet`` (its commands stopped after it moved the arm),
            ``exited`` (the node ended by itself), ``duration``, ``signal`` (we were interrupted).
        verdict: Why the node cannot be graded (None when it can).
        exit_code: The node's exit status (negative: the signal that ended it), None if it was killed.
        stderr_tail: The last lines of its standard error.
        interrupted_ns: When it was sent SIGINT (the recorder's clock) [ns], or None.
        moved: Whether the arm moved.
        foreign_topics: What other processes published: topic → types.
        wall_s: The session's wall time [s].
        bag: The bag folder.
    """

    command: list[str]
    reason: str = ""
    verdict: str | None = None
    exit_code: int | None = None
    stderr_tail: list[str] = field(default_factory=list)
    interrupted_ns: int | None = None
    moved: bool = False
    commands: int = 0
    foreign_topics: dict[str, list[str]] = field(default_factory=dict)
    wall_s: float = 0.0
    bag: str = ""
    domain_id: int = 0

    def as_dict(self) -> dict:
        return asdict(self)


def _tail(path: Path, n: int = 12) -> list[str]:
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return []
    return [ln for ln in lines if ln.strip()][-n:]


def _stop_group(proc: subprocess.Popen, pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def choose_domain() -> int:
    """A ROS domain for the session, other than the one the environment names (0–101)."""
    current = os.environ.get("ROS_DOMAIN_ID", "")
    choices = [d for d in range(1, 102) if str(d) != current]
    return random.SystemRandom().choice(choices)


def _verdict(session: GradeSession, watch: GradeWatchNode, published: int) -> str | None:
    handout = (f"/{contract.HANDOUT_TWIST}", f"/{contract.HANDOUT_ERROR}")
    theirs = {t: sorted(ty) for t, ty in watch.foreign.items() if not t.startswith(("/rosout", "/parameter_events"))}
    twist_like = {t: ty for t, ty in theirs.items() if any("Twist" in x for x in ty) and t not in handout}
    crashed = session.exit_code is not None and session.exit_code != 0 and session.reason == "exited"
    if crashed and not session.moved and published == 0:
        return f"the node crashed at start (exit status {session.exit_code}); its last lines of stderr follow"
    if published == 0:
        if twist_like:
            listed = ", ".join(f"{t} ({', '.join(ty)})" for t, ty in sorted(twist_like.items()))
            return (f"the node published no /end_eff_vel; it published {listed} — check the topic name and the "
                    "namespace (the handout's are /end_eff_vel and /vel_err, in the root namespace)")
        if theirs:
            listed = ", ".join(sorted(theirs))
            return f"the node published no /end_eff_vel (it published only {listed})"
        if crashed:
            return f"the node crashed (exit status {session.exit_code}) before publishing anything"
        return "the node never published anything (no /end_eff_vel, no other topic)"
    if not session.moved:
        cmd_topic = f"/{contract.DEFAULT_ROBOT}/{contract.JOINT_GROUP_COMMAND}"
        others = [t for t, ty in theirs.items() if any("JointGroupCommand" in x for x in ty) and t != cmd_topic]
        hint = (f"; it published JointGroupCommand on {', '.join(others)} instead of {cmd_topic}" if others else
                (f"; it sent {session.commands} commands on {cmd_topic} (all zero, or not for the group 'arm')"
                 if session.commands else f"; it sent nothing on {cmd_topic}"))
        return "the node never moved the arm" + hint
    return None


def run_session(command: list[str], out: str | Path, *, duration_s: float, progress=None) -> GradeSession:
    """Run one live session (see the module docstring); the bag goes to ``out`` (run.mcap + metadata.yaml).

    The process environment must already hold the session's DDS settings (a domain of its own,
    discovery on this machine): the node inherits it.
    """
    from xsarm_twist.resources import data_path
    from xsarm_twist.ros.arm_node import ArmSimNode
    from xsarm_twist.ros.recorder import RecorderNode, default_topics
    from xsarm_twist.ros.runner import Runner
    from xsarm_twist.ros.state_publisher import StatePublisherNode

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for stale in ("run.mcap", "metadata.yaml"):
        (out / stale).unlink(missing_ok=True)
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))  # set by the caller (launch.run_grade_session)
    env = dict(os.environ)
    session = GradeSession(command=list(command), bag=str(out), domain_id=domain)
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    runner = Runner(fast=False, context=ctx)
    proc = None
    pgid = None
    t_wall = time.monotonic()
    try:
        kw = runner.node_kwargs
        modes = str(data_path("config", "modes_velocity.yaml"))
        arm = runner.add(ArmSimNode(namespace=contract.DEFAULT_ROBOT, **kw(
            profile=GRADE_PROFILE, quantize=0, mode_configs=modes)))
        runner.add(StatePublisherNode(namespace=contract.DEFAULT_ROBOT, **kw(publish_frequency=GRADE_TF_RATE_HZ)))
        watch = runner.add(GradeWatchNode(arm, **kw()))
        topics = default_topics()
        topics[contract.resolve_topic(contract.SIM_JOINT_TRUTH, f"/{contract.DEFAULT_ROBOT}")] = JointState
        recorder = runner.add(RecorderNode(str(out / "run.mcap"), topics, metadata={
            "profile": GRADE_PROFILE, "grade_command": " ".join(command), "tf_rate_hz": str(GRADE_TF_RATE_HZ)},
            **kw()))
        own = {n.get_name() for n in runner.nodes}
        runner.run(duration_s=0.5, handle_signals=False)  # the arm publishing, TF latched, before the node starts
        stdout = open(out / "node.stdout.log", "wb")
        stderr = open(out / "node.stderr.log", "wb")
        try:
            proc = subprocess.Popen(command, env=env, stdout=stdout, stderr=stderr, stdin=subprocess.DEVNULL,
                                    start_new_session=True)
        except OSError as exc:
            session.verdict = f"cannot start {command[0]!r}: {exc.strerror or exc}"
            session.reason = "not started"
            return session
        finally:
            stdout.close()
            stderr.close()
        pgid = proc.pid  # its own session and process group
        if progress:
            progress(f"node started (pid {proc.pid}, ROS_DOMAIN_ID={domain})")
        t0 = time.monotonic()
        state = {"last_survey": 0.0}

        def until() -> bool:
            now = time.monotonic()
            if now - state["last_survey"] > 0.5:
                state["last_survey"] = now
                watch.survey(own)
            if proc.poll() is not None:
                session.reason = "exited"
                return True
            if watch.moved:
                last = watch.last_nonzero_cmd_ns
                quiet_since = (last * 1e-9) if last is not None else t0
                started = watch.first_cmd_ns * 1e-9 if watch.first_cmd_ns is not None else t0
                if (now - quiet_since >= QUIET_S and now - started >= MIN_SESSION_S
                        and watch.speed_now < MOVED_RAD_S):
                    session.reason = "quiet"
                    return True
            elif now - t0 > duration_s:
                return False
            return False

        reason = runner.run(until=until, duration_s=duration_s, handle_signals=True)
        if reason != "done":
            session.reason = reason
        if proc.poll() is None:
            session.interrupted_ns = recorder.get_clock().now().nanoseconds
            _stop_group(proc, pgid, signal.SIGINT)
            if progress:
                progress(f"session over ({session.reason}); SIGINT to the node, watching the arm {WATCH_AFTER_S:g} s")
        runner.run(duration_s=WATCH_AFTER_S, handle_signals=False)
        watch.survey(own)
        session.moved = watch.moved
        session.commands = watch.commands
        session.foreign_topics = {t: sorted(ty) for t, ty in watch.foreign.items()}
        published = recorder.message_counts.get(f"/{contract.HANDOUT_TWIST}", 0)
        if proc.poll() is None:
            _stop_group(proc, pgid, signal.SIGTERM)
            try:
                proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                _stop_group(proc, pgid, signal.SIGKILL)
                proc.wait(timeout=3.0)
        session.exit_code = proc.returncode
        session.stderr_tail = _tail(out / "node.stderr.log")
        session.verdict = _verdict(session, watch, published)
        return session
    finally:
        if proc is not None and proc.poll() is None:
            _stop_group(proc, pgid, signal.SIGKILL)
            try:
                proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                pass
        elif pgid is not None:  # children the node left behind in its group
            _stop_group(proc, pgid, signal.SIGKILL)
        runner.shutdown()
        if ctx.ok():
            rclpy.shutdown(context=ctx)
        session.wall_s = time.monotonic() - t_wall

