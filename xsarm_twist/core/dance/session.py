"""The dance commander as a ROS-free state machine: inputs in, actions out.

A :class:`DanceSession` plays one dance on one arm. It knows no ROS and no wall clock of its own:
the node (``ros/dance_node.py``) feeds it what arrives and carries out what it returns.

Inputs (each returns a list of actions):

- :meth:`~DanceSession.joint_state` ``(sample, now_ns)``: a joint state and when it arrived;
- :meth:`~DanceSession.tick` ``(now_ns)``: the node clock's timers (the dance's ticks and the
  fast check timer); :meth:`~DanceSession.watchdog` ``(wall_s, now_ns)``: a steady clock, for a
  node clock that does not run;
- :meth:`~DanceSession.robot_info`, :meth:`~DanceSession.registers`,
  :meth:`~DanceSession.service_reply`: the answers of the calls it asked for;
- :meth:`~DanceSession.graph` ``(command_publishers, state_publishers)``: who publishes on the
  command topic besides this commander, and who publishes the joint states;
- :meth:`~DanceSession.command_seen` ``(publisher_id, cmd, now_ns)``: a message on the command
  topic (its publisher if the transport says, else None);
- :meth:`~DanceSession.signal` ``(kind)``: a stop signal (SIGINT, SIGTERM, SIGHUP, SIGQUIT,
  SIGTSTP) or an error.

Actions: :class:`Send` (a joint-group velocity command), :class:`Phase`, :class:`TwistOutput`,
:class:`Call` (a service of the driver, by its name in :mod:`xsarm_twist.core.contract`),
:class:`Log`, :class:`AlignTicks` (restart the dance timer at the first command) and
:class:`Finish` (the outcome and its figures).

States: waiting → probing → (switching) → ready → running → stopping → (restoring) → finished.
The outcome (:class:`Outcome`) is ``done`` only if the dance ran as predicted.

Faults (:class:`Fault`) are inputs with a rule each. While the dance runs, each one stops it at
once and ends it ``aborted`` with the reason, and the dance is never resumed:

- ``frozen``: a joint that does not follow the velocity this session commanded: the servo model
  of the safety filter (its ramp, the driver's truncation) says it should have moved
  :data:`FREEZE_RAD` and it moved less than a tenth of that (a relay that repeats the last
  positions with fresh stamps, a blocked joint, a joint no longer in velocity mode). The
  resolved-rate loop never runs on a state that does not respond;
- ``jump``: a joint moved further between two joint states than its velocity limit allows;
- ``ahead`` and ``clock_back``: the clock-step rule of :mod:`xsarm_twist.core.stamps` (a stamp
  ahead of this node's clock, or one that steps back); freshness is measured from the earlier of
  stamp and arrival, so the zeros follow the last fresh joint state by the stale timeout plus
  one check period, whatever the stamps do;
- ``gap``: no fresh joint state for ``stale_timeout_s``: zeros, and no resumption when states
  come back (they may come from a restarted driver);
- ``mode`` and ``torque``: ``get_robot_info`` (and ``get_motor_registers`` Torque_Enable) are
  re-read every :data:`MODE_POLL_S`; a group no longer in velocity mode gets nothing more (a zero
  would be a position goal of 0 rad), torque off gets zeros (so that torque on does not resume
  the last goal);
- ``intruder``: another publisher on the command topic (the graph), or a command seen that this
  session did not send: refused before the start, stopped (zeros) during the dance, and named;
- ``restart``: the joint states come from another publisher than at the start;
- ``stall``: this process did not run for longer than the stale timeout (SIGSTOP, swap, a long
  pause), or a supervisor zeroed the group because our commands stopped;
- ``signal``: a stop signal, Ctrl-Z (SIGTSTP) included: zeros, then the stop sequence.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xsarm_twist.core import contract
from xsarm_twist.core.dance.checks import check_dance_on_arm
from xsarm_twist.core.dance.handover import CheckedStart
from xsarm_twist.core.dance.model import Dance, DanceError, command_times
from xsarm_twist.core.dance.player import DancePlayer
from xsarm_twist.core.kinematics import elbow_singular_angle, straight_arm_distance
from xsarm_twist.core.monitor import JointSample
from xsarm_twist.core.safety import STALE, SafetyConfig, SafetyFilter, ServoRamp
from xsarm_twist.core.stamps import AHEAD, DUPLICATE, STEP_BACK, classify_clock_step, sample_time_ns

__all__ = [
    "AlignTicks", "Call", "DanceSession", "DriverKind", "Fault", "Finish", "Log", "Outcome", "Phase", "Send",
    "SessionConfig", "State", "TwistOutput",
]

#: Slack when comparing clock times [s] (node times are float seconds ~1.8e9 s in real time).
TIME_SLACK_S = 1e-6
#: How many zero commands are sent on the way out (a lost message must not leave the arm moving).
ZERO_REPEATS = 3
#: How long the way out waits for proof that the arm stopped [s].
STOP_CONFIRM_TIMEOUT_S = 4.0
#: A joint is at rest when it moved less than this between two joint states [rad] (2 encoder ticks) ...
REST_TOLERANCE_RAD = 0.0031
#: ... for at least this long [s], after the zeros.
REST_WINDOW_S = 0.15
#: In real time, a commander this late [s] stops the dance.
MAX_REAL_TIME_LAG_S = 1.0
#: The mode and torque are re-read this often while dancing [s].
MODE_POLL_S = 0.2
#: After a fault that a mode change can cause, how long the session waits for get_robot_info
#: before it sends zeros without knowing the mode [s].
MODE_CONFIRM_TIMEOUT_S = 0.5
#: A joint that should have moved this far under our commands [rad] ...
FREEZE_RAD = 0.03
#: ... and moved less than this fraction of it, along the commanded direction, is frozen.
FREEZE_FRACTION = 0.1
#: The windows over which a joint's motion is compared with the commanded one [s].
FREEZE_WINDOWS_S = (0.35, 0.6, 1.0)
#: A joint state stamped s is compared with the motion expected up to s and up to s minus this
#: [s]: the command's way to the servo (DDS, the driver, a busy machine), the driver's read latency
#: and its publish period (xs_sdk_sim.py's 30 Hz) may hide that much.
FREEZE_LATENCY_S = 0.2
#: How long a sent command is remembered to recognise it on the command topic [s].
SENT_MEMORY_S = 2.0
#: The name :meth:`DanceSession.graph` takes for a publisher whose node is not discovered yet.
UNNAMED = "?"
#: By default the dance starts no sooner than this after the session's first tick [s], the time
#: DDS discovery usually needs to show the other publishers on the command topic. A participant
#: that missed this node's first announcements shows only at its next periodic one (Fast DDS: every
#: 3 s); then the dance is stopped when it appears (graph), or at its first command.
DISCOVERY_S = 1.0
#: How long a publisher without a name is waited for before the start is refused anyway [s].
NAME_DISCOVERY_S = 1.0
#: Node names on the command topic that are not intruders: a supervisor zeroes, never dances.
SUPERVISOR_NODE = "arm_supervisor"


class State(enum.Enum):
    """Where the session is."""

    WAITING = "waiting"
    PROBING = "probing"
    SWITCHING = "switching"
    READY = "ready"
    RUNNING = "running"
    STOPPING = "stopping"
    RESTORING = "restoring"
    FINISHED = "finished"


class Outcome(enum.Enum):
    """How a session ended."""

    DONE = "done"
    INCOMPLETE = "incomplete"
    ABORTED = "aborted"
    REFUSED = "refused"
    STOPPED = "stopped"


class DriverKind(enum.Enum):
    """Which driver serves the arm: the servo model of the prediction follows it."""

    XS_SDK = "xs_sdk"  # Interbotix's driver of the real arm: goal truncation and the profile's ramp
    INTERBOTIX_SIM = "xs_sdk_sim.py"  # Interbotix's simulator: every goal at once, exactly
    OURS = "xsarm_twist"  # the embedded simulator: registers as on the servo
    UNKNOWN = "unknown"  # treated as xs_sdk


class Fault(enum.Enum):
    """The faults the session stops for (module docstring)."""

    FROZEN = "frozen"
    JUMP = "jump"
    AHEAD = "ahead"
    CLOCK_BACK = "clock_back"
    GAP = "gap"
    MODE = "mode"
    TORQUE = "torque"
    INTRUDER = "intruder"
    RESTART = "restart"
    STALL = "stall"
    SIGNAL = "signal"
    CLOCK = "clock"
    ERROR = "error"


@dataclass(frozen=True, eq=False)
class Send:
    """Publish ``qdot`` [rad/s] on the group's command topic."""

    qdot: np.ndarray


@dataclass(frozen=True)
class Phase:
    """Publish the current segment's name (``done`` at the end)."""

    name: str


@dataclass(frozen=True)
class TwistOutput:
    """Publish a twist segment's tick: commanded task velocity and path/pitch error at ``now_ns``."""

    now_ns: int
    step: Any


@dataclass(frozen=True)
class Call:
    """Call the driver's service ``service`` (a name of :mod:`xsarm_twist.core.contract`)."""

    service: str
    fields: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Log:
    """Log ``message`` at ``level`` (debug, info, warning, error); with a ``key``, throttled per key."""

    level: str
    message: str
    key: str | None = None


@dataclass(frozen=True)
class AlignTicks:
    """Restart the dance-rate timer now: the dance's ticks are start + k·period."""


@dataclass(frozen=True)
class Finish:
    """The session ended with ``outcome``; nothing more is sent."""

    outcome: Outcome
    problems: tuple[str, ...] = ()


@dataclass(frozen=True)
class SessionConfig:
    """The commander's settings (the node's parameters).

    Attributes:
        group: The joint group commanded.
        margin: Distance kept from every joint limit [rad].
        stale_timeout_s: Largest age of the joint state a command may rest on [s].
        start_delay_s: Wait this long after the first tick before probing [s].
        wait_timeout_s: How long to wait for joint states (and /clock) [s].
        keepalive_s: An unchanged command is repeated this often [s].
        tolerance_rad: Largest deviation from the prediction of a run that is ``done`` [rad].
        max_tick_lag_periods: On sim time, a clock more than this many periods ahead of the
            ticks stops the dance.
        probe_timeout_s: How long to wait for the driver's answers before the fallbacks [s].
        compensate_servo: Twist segments compensate the servo ramp and truncation.
        switch_modes: Switch the group to velocity mode first, and back at the end.
        sim_time: The node follows /clock.
        discovery_s: The dance starts no sooner than this after the first tick [s]: DDS discovery
            shows the other publishers on the command topic meanwhile (0 for nodes in one process).
        command_persist_s: How long the last command may persist when nothing more arrives: the
            watchdog's timeout (the arm's ``command_timeout_s`` or a supervisor's) [s]; the safety
            filter keeps every command safe to hold that long, plus the servo's ramp.
        fallback_profile: (profile_type, Profile_Acceleration, Profile_Velocity) when the driver
            does not report them.
        fallback_source: Where the fallback comes from (for the log).
        arm_ns: The arm's namespace (for messages only).
    """

    group: str = contract.ARM_GROUP
    margin: float = contract.LIMIT_MARGIN_RAD
    stale_timeout_s: float = contract.STALE_TIMEOUT_S
    start_delay_s: float = 0.0
    wait_timeout_s: float = 10.0
    keepalive_s: float = contract.KEEPALIVE_S
    tolerance_rad: float = 0.1
    max_tick_lag_periods: float = 3.0
    probe_timeout_s: float = 2.0
    compensate_servo: bool = True
    switch_modes: bool = False
    sim_time: bool = False
    command_persist_s: float | None = None
    fallback_profile: tuple[str, int, int] = ("time", 300, 2000)
    fallback_source: str = "the xs_sdk default"
    arm_ns: str = "/px100"
    discovery_s: float = DISCOVERY_S

    def __post_init__(self) -> None:
        for name in ("stale_timeout_s", "keepalive_s", "tolerance_rad", "wait_timeout_s", "probe_timeout_s",
                     "max_tick_lag_periods"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0):
                raise DanceError(f"parameter {name} must be a positive number, got {value}")
        for name in ("margin", "start_delay_s", "discovery_s"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0):
                raise DanceError(f"parameter {name} must be a number >= 0, got {value}")
        if self.command_persist_s is not None:
            value = float(self.command_persist_s)
            if not (math.isfinite(value) and value >= 0):
                raise DanceError(f"parameter command_persist_s must be a number >= 0, got {value}")


class DanceSession:
    """One dance on one arm, from the first joint state to the arm at rest (module docstring).

    Args:
        dance: The dance, in ``model.joint_names`` order or reorderable to it.
        model: The robot model (joint names, limits, velocity limits, geometry).
        config: The settings.
        checked: A pre-flight verdict of this dance, taken when it applies to the arm's start.
        now_ns: The node clock at creation [ns].
        wall_s: A steady clock at creation [s].
    """

    def __init__(self, dance: Dance, model: Any, config: SessionConfig | None = None,
                 checked: CheckedStart | None = None, now_ns: int = 0, wall_s: float = 0.0):
        self.config = config or SessionConfig()
        self.model = model
        self.joint_names = list(model.joint_names)
        self._given_dance = dance
        self.dance = dance if list(dance.joints) == self.joint_names else dance.reordered(self.joint_names)
        self._checked = checked
        self._times = command_times(self.dance)
        self._period = 1.0 / float(self.dance.rate_hz)
        self._n = len(self.joint_names)
        self._q3_singular = elbow_singular_angle(model)
        self._elbow = model.index_of("elbow")
        self._vmax = np.asarray(model.velocity_limits, dtype=float)

        self.state = State.WAITING
        self.outcome: Outcome | None = None
        self.refusal: str | None = None
        self.problems: list[str] = []
        self.faults: list[Fault] = []
        self.phase: str | None = None
        self.filter_flags: dict[str, int] = {}
        self.commands_sent = 0
        self.rejected_states = 0
        self.stale_zeroed = 0
        self.max_deviation = 0.0
        self.late_ticks = 0
        self.max_lag_s = 0.0
        self.twist_ticks = 0
        self.max_path_error_m = 0.0
        self.servo: ServoRamp | None = None
        self.servo_source = ""
        self.prediction = None
        self.safety: SafetyFilter | None = None
        self.group_mode: str | None = None  # as the arm reports it; None = not known
        self.driver_kind = DriverKind.UNKNOWN
        self._driver_name: str | None = None
        self._may_send_zeros = True  # False after a restart until the new driver's mode is known
        self._original_mode: tuple | None = None
        self._switched = False
        self._player: DancePlayer | None = None
        self._peak_command = 0.0

        self._q: np.ndarray | None = None
        self._q_stamp_ns: int | None = None
        self._q_time_ns: int | None = None  # sample_time_ns of the newest joint state
        self._q_seen_ns = 0
        self._q_seen_wall: float | None = None
        self._rest_votes = 0
        self._rest_ref = None
        self._t_created_ns: int | None = None
        self._t_created_wall = wall_s
        self._clock_seen = (now_ns, wall_s)
        self._t_start_ns: int | None = None
        self._tick = 0
        self._last_tick_ns: int | None = None
        self._last_call_ns: int | None = None
        self._last_sent: np.ndarray | None = None
        self._last_sent_ns = 0
        self._sent: deque = deque()
        self._probe_started_ns = 0
        self._answers: dict[str, Any] = {}
        self._pending: set[str] = set()
        self._ready_since_ns = 0
        self._stop_started_ns = 0
        self._stop_sent_ns = 0
        self._behind: tuple[float, str, float, float] | None = None
        self._last_poll_ns: int | None = None
        self._others: tuple[str, ...] = ()
        self._state_publishers: frozenset[str] | None = None
        self._expect_cum = np.zeros((2, self._n))  # expected displacement since the start [rad] (servo, goals)
        self._expect_hist: deque = deque()  # (node clock ns, _expect_cum then)
        self._q_hist: deque = deque()  # (stamp ns, q) of the joint states since the start
        self._want_info = False
        self._zeros_deadline_ns = 0
        self._unnamed_since_ns: int | None = None
        self._unnamed_intruder = False
        self._now_ns = now_ns

    # ------------------------------------------------------------------ properties
    @property
    def finished(self) -> bool:
        return self.state is State.FINISHED

    @property
    def exit_code(self) -> int:
        """0 for ``done`` (or a clean stop on request), 1 otherwise."""
        if self.outcome is Outcome.DONE or (self.outcome is Outcome.STOPPED and not self.problems):
            return 0
        return 1

    @property
    def moving(self) -> bool:
        """True while the session may have the arm moving (a nonzero last command or a dance on)."""
        return self.state in (State.READY, State.RUNNING, State.SWITCHING)

    @property
    def zeros_allowed(self) -> bool:
        """Whether a zero command is safe now: the group is (or may be) in velocity mode."""
        return self.group_mode in (None, "velocity") and self._may_send_zeros

    def state_age(self, now_ns: int) -> float | None:
        """Age of the newest joint state [s]: from the earlier of its stamp and its arrival."""
        return None if self._q_time_ns is None else (now_ns - self._q_time_ns) * 1e-9

    # ------------------------------------------------------------------ inputs
    def joint_state(self, sample: JointSample, now_ns: int, wall_s: float | None = None) -> list:
        """A joint state (in the model's joint order) arrived at ``now_ns`` (node clock)."""
        out: list = []
        if self.finished:
            return out
        self._now_ns = max(self._now_ns, now_ns)
        clock_running = now_ns > 0
        step = classify_clock_step(sample.stamp_ns, now_ns, self._q_stamp_ns) if clock_running else (
            DUPLICATE if self._q_stamp_ns is not None and sample.stamp_ns <= self._q_stamp_ns else "fresh")
        if step == AHEAD:
            ahead = (sample.stamp_ns - now_ns) * 1e-9
            if self.state is State.RUNNING:
                self._abort(out, Fault.AHEAD, f"a joint state stamped {ahead:.3f} s ahead of this node's clock: "
                            "the driver's clock stepped forward or disagrees with ours")
            else:
                self.rejected_states += 1
                out.append(Log("warning", f"joint state stamped {ahead:.3f} s in the future of this node's "
                               f"clock rejected ({self.rejected_states} so far)", "future"))
            return out
        if step == STEP_BACK:
            back = (self._q_stamp_ns - sample.stamp_ns) * 1e-9
            if self.state is State.RUNNING:
                self._confirm_mode_first()
                self._abort(out, Fault.CLOCK_BACK, f"joint-state stamps went back by {back:.3f} s: the arm (or its "
                            "simulator) restarted or its clock stepped back; the dance is not continued")
                return out
            # before the dance: a new stream (a restarted simulator); start over from it
            self._q_stamp_ns = None
        elif step == DUPLICATE:
            return out
        if self._q is not None and self._q_stamp_ns is not None and self.state is State.RUNNING:
            gap = (sample.stamp_ns - self._q_stamp_ns) * 1e-9
            jump = np.abs(sample.q - self._q)
            reach = self._vmax * min(gap, 1.0) * 1.5 + 0.05
            if np.any(jump > reach):
                j = int(np.argmax(jump - reach))
                self._confirm_mode_first()
                self._abort(out, Fault.JUMP, f"{self.joint_names[j]} jumped by {jump[j]:.3f} rad in {gap:.3f} s: "
                            "the arm (or its simulator) restarted or was moved; the dance is not continued")
                return out
        if self.state is State.STOPPING and sample.stamp_ns > self._stop_sent_ns:
            self._update_rest(sample)
        self._q, self._q_stamp_ns = sample.q, sample.stamp_ns
        self._q_time_ns = sample_time_ns(sample.stamp_ns, now_ns) if clock_running else sample.stamp_ns
        self._q_seen_ns = now_ns
        self._q_seen_wall = wall_s
        if self.state is State.RUNNING:
            self._check_frozen(out, sample.stamp_ns, sample.q)
            if self.state is State.RUNNING and self.prediction is not None and self._t_start_ns is not None:
                self._track(out, sample.stamp_ns, sample.q)
        return out

    def tick(self, now_ns: int) -> list:
        """A timer of the node clock fired (the dance's, or the fast check timer)."""
        out: list = []
        self._now_ns = now_ns
        if self._t_created_ns is None:
            self._t_created_ns = now_ns
        s = self.state
        if s is State.WAITING:
            self._wait(out, now_ns)
        elif s is State.PROBING:
            self._probe(out, now_ns)
        elif s is State.SWITCHING:
            if "switch" in self._answers:
                if self._answers["switch"]:
                    self._switched = True
                    self.group_mode = "velocity"
                    self._ready(now_ns)
                else:
                    self._refuse(out, "set_operating_modes did not switch the group to velocity mode")
            elif (now_ns - self._probe_started_ns) * 1e-9 > self.config.probe_timeout_s + 5.0:
                self._refuse(out, "set_operating_modes did not answer")
        elif s is State.READY:
            self._start_if_fresh(out, now_ns)
        elif s is State.RUNNING:
            self._running(out, now_ns)
        elif s is State.STOPPING:
            self._progress_stop(out, now_ns)
        elif s is State.RESTORING:
            waited = (now_ns - self._stop_started_ns) * 1e-9
            if "restore" in self._answers or waited > STOP_CONFIRM_TIMEOUT_S + 5.0:
                if "restore" not in self._answers:
                    self.problems.append("the switch back to the original mode was not answered")
                self._complete(out)
        self._last_call_ns = now_ns
        return out

    def watchdog(self, wall_s: float, now_ns: int) -> list:
        """The steady clock's timer: a node clock that never starts or stops advancing."""
        out: list = []
        if self.finished:
            return out
        if now_ns != self._clock_seen[0]:
            self._clock_seen = (now_ns, wall_s)
        stalled = wall_s - self._clock_seen[1]
        cfg = self.config
        if self.state is State.WAITING and wall_s - self._t_created_wall > cfg.wait_timeout_s + 1.0:
            if now_ns == 0:
                self._refuse(out, "use_sim_time is set but no /clock arrived within "
                             f"{cfg.wait_timeout_s:g} s: is the simulator running (xsarm-twist sim --fast)?")
            elif self._q is None:
                self._refuse(out, f"no joint states on {cfg.arm_ns}/joint_states within {cfg.wait_timeout_s:g} s")
        elif stalled > 1.0 and self.state is State.RUNNING:
            if self._last_sent is not None and np.any(self._last_sent != 0.0):
                out.append(Log("warning", "the clock stopped: commanding zero", "stale"))
                self._send_zeros(out, now_ns)
            self._abort(out, Fault.CLOCK, f"the clock stopped advancing ({stalled:.1f} s): is /clock still published?")
        elif stalled > STOP_CONFIRM_TIMEOUT_S and self.state in (State.STOPPING, State.RESTORING, State.PROBING,
                                                                 State.SWITCHING, State.READY):
            self.problems.append(f"the clock stopped advancing for {stalled:.1f} s")
            if self.state in (State.PROBING, State.SWITCHING, State.READY):
                self._refuse(out, "the clock stopped advancing before the dance could start")
            else:
                self._complete(out)
        return out

    def robot_info(self, mode: str | None, profile_type: str | None = None) -> list:
        """``get_robot_info`` for the group answered (``mode`` None: it did not answer)."""
        out: list = []
        self._pending.discard(contract.GET_ROBOT_INFO)
        if self.state is State.PROBING:
            self._answers["info"] = (mode, profile_type)
        elif mode and self.state in (State.RUNNING, State.STOPPING) and not self._may_send_zeros:
            # after a fault that a mode change or a restart can cause: only a fresh answer says
            # whether a zero is safe to send
            self.group_mode = mode
            self._may_send_zeros = mode == "velocity"
            if mode != "velocity":
                self.faults.append(Fault.MODE)
                self.problems.append(f"the group '{self.config.group}' is in {mode} mode: nothing more is sent (a "
                                     "zero would be a position goal of 0 rad)")
                out.append(Log("error", self.problems[-1]))
            self._send_zeros(out, self._now_ns)
        elif mode and mode != "velocity" and self.state in (State.READY, State.RUNNING, State.STOPPING):
            was = self.state
            self.group_mode = mode  # from now on nothing is sent: a zero would be a position goal
            why = (f"the group '{self.config.group}' was switched to {mode} mode by another client: nothing more "
                   "is sent (a velocity command would be a position goal)")
            if was is State.STOPPING:
                self.problems.append(why)
            elif was is State.READY:
                self._refuse(out, why)
            else:
                self._abort(out, Fault.MODE, why)
        return out

    def registers(self, reg: str, values: Sequence[int] | None) -> list:
        """``get_motor_registers`` for the group answered ``values`` (None: not served or no answer)."""
        out: list = []
        self._pending.discard(f"{contract.GET_MOTOR_REGISTERS}:{reg}")
        if self.state is State.PROBING:
            self._answers[reg] = None if values is None else [int(v) for v in values]
        elif reg == "Torque_Enable" and values is not None and len(values) and self.state is State.RUNNING:
            if any(int(v) == 0 for v in values):
                self._abort(out, Fault.TORQUE, f"torque was switched off on the group '{self.config.group}' by "
                            "another client: zeros sent, so that torque on does not resume the last command")
        return out

    def driver(self, node_name: str) -> list:
        """The node that serves ``get_robot_info`` (its fully qualified name), from the graph."""
        self._driver_name = node_name
        return []

    def _classify_driver(self) -> DriverKind:
        """xs_sdk, Interbotix's xs_sdk_sim.py or our simulator: by the driver's node name and the
        registers it answers (xs_sdk_sim.py answers only Profile_Velocity and Profile_Acceleration)."""
        name = (self._driver_name or "").rsplit("/", 1)[-1]
        torque = self._answers.get("Torque_Enable")
        if name == "xs_sdk":
            return DriverKind.XS_SDK
        if name == "xs_sdk_sim":
            if torque == []:
                return DriverKind.INTERBOTIX_SIM
            if torque:
                return DriverKind.OURS
        return DriverKind.UNKNOWN

    def service_reply(self, service: str, ok: bool) -> list:
        """``set_operating_modes`` answered (``ok``: the switch was made)."""
        out: list = []
        if service != contract.SET_OPERATING_MODES:
            return out
        if self.state is State.SWITCHING:
            self._answers["switch"] = bool(ok)
        elif self.state is State.RESTORING:
            self._answers["restore"] = bool(ok)
            if not ok:
                self.problems.append("the switch back to the original mode failed")
        return out

    def graph(self, command_publishers: Sequence[str], state_publishers: Sequence[str] = ()) -> list:
        """Who else publishes on the command topic (node names, :data:`UNNAMED` for one whose name is
        not discovered yet; this commander excluded), and who publishes the joint states (any
        identity that changes when the driver restarts)."""
        out: list = []
        others = tuple(sorted(p for p in command_publishers if SUPERVISOR_NODE not in p))
        self._others = others
        named = [p for p in others if p != UNNAMED]
        if others and not named and self.state in (State.WAITING, State.PROBING, State.SWITCHING, State.READY):
            # discovery sees the endpoint before its node's name: wait a little for the name
            self._unnamed_since_ns = self._unnamed_since_ns or self._now_ns
            if (self._now_ns - self._unnamed_since_ns) * 1e-9 < NAME_DISCOVERY_S:
                return out
        who = ", ".join(named) if named else "a node whose name is not discovered yet"
        if others and self.state in (State.WAITING, State.PROBING, State.SWITCHING, State.READY):
            self._refuse(out, f"another publisher on {self.config.arm_ns}/{contract.JOINT_GROUP_COMMAND}: "
                         f"{who}; two commanders would interleave their commands")
            return out
        if others and self.state is State.RUNNING:
            self._unnamed_intruder = not named
            self._abort(out, Fault.INTRUDER, f"another publisher appeared on {self.config.arm_ns}/"
                        f"{contract.JOINT_GROUP_COMMAND}: {who}; zeros sent, the dance is stopped")
            return out
        if named and self._unnamed_intruder and self.state in (State.STOPPING, State.RESTORING):
            self._unnamed_intruder = False  # its name arrived after the stop: say who it was
            self.problems.append(f"the other publisher on {self.config.arm_ns}/{contract.JOINT_GROUP_COMMAND} "
                                 f"is {who}")
            out.append(Log("error", self.problems[-1]))
        self._unnamed_since_ns = None
        current = frozenset(state_publishers)
        if not current:
            return out
        if self._state_publishers is None or self.state not in (State.RUNNING, State.STOPPING):
            if self.state is not State.STOPPING:
                self._state_publishers = current
        elif self.state is State.RUNNING and not (current & self._state_publishers):
            self._confirm_mode_first()
            self._abort(out, Fault.RESTART, f"the joint states now come from {', '.join(sorted(current))} instead of "
                        f"{', '.join(sorted(self._state_publishers))}: the driver restarted; the dance is not continued")
        return out

    def command_seen(self, publisher_id: str | None, cmd: Sequence[float], now_ns: int) -> list:
        """A message on the command topic: ``publisher_id`` ``"self"`` or None when the transport
        does not tell (then it is ours if it equals a command sent in the last SENT_MEMORY_S)."""
        out: list = []
        if publisher_id == "self" or self.state not in (State.READY, State.RUNNING, State.SWITCHING):
            return out
        values = tuple(float(np.float32(v)) for v in cmd)
        if publisher_id is None and any(values == sent for _, sent in self._sent):
            return out
        who = publisher_id or (", ".join(self._others) if self._others else "a publisher this node does not know")
        if SUPERVISOR_NODE in who and not any(values):
            self._abort(out, Fault.STALL, f"{who} zeroed the group: this commander's commands stopped for longer "
                        "than the supervisor's timeout; the dance is not continued")
            return out
        shown = "[" + ", ".join(f"{v:.3f}" for v in values) + "]"
        if self.state is State.RUNNING:
            self._abort(out, Fault.INTRUDER, f"a command this commander did not send ({shown}, from {who}) on "
                        f"{self.config.arm_ns}/{contract.JOINT_GROUP_COMMAND}: zeros sent, the dance is stopped")
        else:
            self._refuse(out, f"a command this commander did not send ({shown}, from {who}) on the command topic")
        return out

    def signal(self, kind: str, now_ns: int | None = None) -> list:
        """A stop signal (``SIGINT``, ``SIGTSTP``, ...) or an error: zeros now, then the stop sequence."""
        out: list = []
        now = self._now_ns if now_ns is None else now_ns
        if self.state in (State.STOPPING, State.RESTORING) or self.finished:
            self._send_zeros(out, now)
            return out
        why = f"interrupted by {kind}" if kind.startswith("SIG") else kind
        if kind == "SIGTSTP":
            why += " (Ctrl-Z): the arm is stopped rather than left moving while this process would be suspended"
        if self.outcome is None:
            self.outcome = Outcome.STOPPED
            out.append(Log("warning", f"dance {why}: stopping the arm"))
        self.faults.append(Fault.SIGNAL if kind.startswith("SIG") else Fault.ERROR)
        self._start_stop(out, now)
        return out

    # ------------------------------------------------------------------ before the dance
    def _wait(self, out: list, now_ns: int) -> None:
        if self._q is None or now_ns == 0:
            return
        if (now_ns - self._t_created_ns) * 1e-9 < self.config.start_delay_s:
            return
        self.state = State.PROBING
        self._probe_started_ns = now_ns
        g = self.config.group
        out.append(Call(contract.GET_ROBOT_INFO, {"cmd_type": "group", "name": g}))
        for reg in ("Profile_Acceleration", "Profile_Velocity", "Torque_Enable"):
            out.append(Call(contract.GET_MOTOR_REGISTERS, {"cmd_type": "group", "name": g, "reg": reg}))
        self._probe(out, now_ns)

    def _probe(self, out: list, now_ns: int) -> None:
        """Take the group's mode, profile type and Profile_Acceleration, or the fallbacks at the timeout."""
        cfg = self.config
        waited = (now_ns - self._probe_started_ns) * 1e-9
        if (any(k not in self._answers for k in ("info", "Profile_Acceleration", "Torque_Enable"))
                or self._driver_name is None) and waited < cfg.probe_timeout_s:
            return  # the answers, and the driver's name from the graph (its kind follows from both)
        mode = ptype = None
        info = self._answers.get("info")
        if info is not None and info[0]:
            mode, ptype = info[0], info[1] or "velocity"
        pa_values = self._answers.get("Profile_Acceleration")
        pa = max(pa_values) if pa_values else None  # the slowest ramp of the group coasts furthest
        fallback = cfg.fallback_profile
        if mode is None:
            out.append(Log("warning", f"{cfg.arm_ns}/get_robot_info did not answer: the group's mode is not known"))
        if pa is None or ptype is None:
            ptype = ptype or fallback[0]
            pa = fallback[1] if pa is None else pa
            out.append(Log("warning", f"the arm did not report Profile_Acceleration (get_motor_registers): assuming "
                           f"{ptype} profile {pa} from {cfg.fallback_source}"))
            self.servo_source = cfg.fallback_source
        else:
            self.servo_source = "the arm's registers"
        self.group_mode = mode
        self.driver_kind = self._classify_driver()
        if self.driver_kind is DriverKind.INTERBOTIX_SIM:
            # xs_sdk_sim.py integrates every goal at once and exactly: no ramp, no truncation
            self.servo = ServoRamp(ptype, 0)
            out.append(Log("info", f"driver {self._driver_name}: Interbotix's xs_sdk_sim.py (it answers no register "
                           "but the profile's), so the prediction has no ramp and no goal truncation"))
        else:
            self.servo = ServoRamp.xs_sdk(ptype, pa)
        pv_values = self._answers.get("Profile_Velocity")
        pv = pv_values[0] if pv_values else fallback[2]
        self._original_mode = (mode, ptype, pv, pa)
        self._validate_and_start(out, now_ns)

    def _validate_and_start(self, out: list, now_ns: int) -> None:
        cfg = self.config
        if self.group_mode not in (None, "velocity") and not cfg.switch_modes:
            self._refuse(out, f"group '{cfg.group}' is in {self.group_mode} mode: velocity commands would be "
                         "position goals; start the arm with a velocity mode file or pass --switch-modes")
            return
        try:
            checked = self._checked
            if checked is not None and checked.applies_to(self._given_dance, self.model, self._q, servo=self.servo,
                                                          margin=cfg.margin, compensate_servo=cfg.compensate_servo):
                verdict = checked.verdict
                out.append(Log("info", "pre-flight verdict taken: the arm's start, servo ramp and margin are "
                               "the ones it was computed from"))
            else:
                verdict = check_dance_on_arm(self.dance, self.model, self._q, margin=cfg.margin,
                                             servo=self.servo, compensate_servo=cfg.compensate_servo)
            self.prediction = verdict.raise_if_refused()
        except DanceError as exc:
            self._refuse(out, str(exc))
            return
        self._peak_command = float(np.max(np.abs(self.prediction.qdot_cmd)))
        self._player = DancePlayer(self.dance, self.model, self.servo, cfg.compensate_servo)
        self.safety = SafetyFilter(SafetyConfig.from_model(
            self.model, position_margin=cfg.margin, stale_timeout=cfg.stale_timeout_s, servo=self.servo,
            command_persist_s=cfg.command_persist_s))
        out.append(Log("info", f"servo ramp: {self.servo.profile_type} profile, Profile_Acceleration "
                       f"{self.servo.profile_acceleration} (from {self.servo_source}); predicted end pose "
                       + ", ".join(f"{n}={v:.3f}" for n, v in zip(self.joint_names, self.prediction.end_q)) + " rad"))
        if cfg.switch_modes and self.group_mode != "velocity":
            _, ptype, pv, pa = self._original_mode
            out.append(Call(contract.SET_OPERATING_MODES, {
                "cmd_type": "group", "name": cfg.group, "mode": "velocity", "profile_type": ptype,
                "profile_velocity": pv, "profile_acceleration": pa}))
            self.state = State.SWITCHING
            return
        self._ready(now_ns)

    def _ready(self, now_ns: int) -> None:
        """Start at the next tick with a fresh joint state (the prediction took a while)."""
        self.state = State.READY
        self._ready_since_ns = now_ns

    def _start_if_fresh(self, out: list, now_ns: int) -> None:
        if self._others:  # a publisher whose name is being discovered: no start meanwhile
            return
        if self._t_created_ns is not None and (now_ns - self._t_created_ns) * 1e-9 < self.config.discovery_s:
            return  # give discovery the time to show every other publisher first
        age = self.state_age(now_ns)
        if age is not None and age <= self.config.stale_timeout_s / 2:
            self._begin(out, now_ns)
        elif (now_ns - self._ready_since_ns) * 1e-9 > self.config.wait_timeout_s:
            self._refuse(out, f"no fresh joint state within {self.config.wait_timeout_s:g} s after the check")

    def _begin(self, out: list, now_ns: int) -> None:
        self.state = State.RUNNING
        self._t_start_ns = now_ns
        self._tick = 0
        self._last_tick_ns = None
        self._last_poll_ns = now_ns
        self._expect_cum = np.zeros((2, self._n))
        self._expect_hist = deque([(now_ns, self._expect_cum.copy())])
        self._q_hist = deque()
        out.append(AlignTicks())
        out.append(Log("info", f"dance '{self.dance.name}' starts"))
        self._run(out, now_ns)

    # ------------------------------------------------------------------ the dance
    def _running(self, out: list, now_ns: int) -> None:
        cfg = self.config
        if self._last_call_ns is not None and now_ns < self._last_call_ns:
            self._abort(out, Fault.CLOCK, f"this node's clock went back by {(self._last_call_ns - now_ns) * 1e-9:.3f} s: "
                        "the dance's timing is lost, so it is stopped")
            return
        if not cfg.sim_time and self._last_call_ns is not None and \
                (now_ns - self._last_call_ns) * 1e-9 > cfg.stale_timeout_s:
            self._abort(out, Fault.STALL, f"this commander did not run for {(now_ns - self._last_call_ns) * 1e-9:.3f} s "
                        "(a stopped or starved process): the arm kept the last command meanwhile, bounded by the "
                        "arm's command timeout; the dance is not continued")
            return
        due = self._t_start_ns + self._tick * self._period * 1e9
        if now_ns >= due - TIME_SLACK_S * 1e9:
            self._run(out, now_ns)
        if self.state is not State.RUNNING:
            return
        age = self.state_age(now_ns)
        if self._last_sent is not None and np.any(self._last_sent != 0.0) and age is not None \
                and age > cfg.stale_timeout_s:
            self._stale(out, now_ns, f"joint states {age:.3f} s old (timeout {cfg.stale_timeout_s:g} s)")
            return
        if self._last_sent is not None and (now_ns - self._last_sent_ns) * 1e-9 >= cfg.keepalive_s - TIME_SLACK_S:
            self._send(out, self._last_sent, now_ns, force=True)
        if self._last_poll_ns is not None and (now_ns - self._last_poll_ns) * 1e-9 >= MODE_POLL_S - TIME_SLACK_S:
            self._last_poll_ns = now_ns
            g = cfg.group
            if contract.GET_ROBOT_INFO not in self._pending:
                self._pending.add(contract.GET_ROBOT_INFO)
                out.append(Call(contract.GET_ROBOT_INFO, {"cmd_type": "group", "name": g}))
            key = f"{contract.GET_MOTOR_REGISTERS}:Torque_Enable"
            if self.servo_source == "the arm's registers" and key not in self._pending and \
                    self.driver_kind is not DriverKind.INTERBOTIX_SIM:
                self._pending.add(key)
                out.append(Call(contract.GET_MOTOR_REGISTERS, {"cmd_type": "group", "name": g, "reg": "Torque_Enable"}))

    def _stale(self, out: list, now_ns: int, why: str) -> None:
        self.stale_zeroed += 1
        self.filter_flags[STALE] = self.filter_flags.get(STALE, 0) + 1
        out.append(Log("warning", f"{why}: commanding zero", "stale"))
        self._send(out, np.zeros(self._n), now_ns, force=True)
        self._abort(out, Fault.GAP, f"{why}: zeros sent; the dance is not resumed on joint states that come back "
                    "(they may come from a restarted driver)")

    def _run(self, out: list, now_ns: int) -> None:
        cfg = self.config
        expected = self._tick * self._period
        elapsed = (now_ns - self._t_start_ns) * 1e-9
        lag = elapsed - expected
        if (cfg.sim_time and lag > cfg.max_tick_lag_periods * self._period) or lag > MAX_REAL_TIME_LAG_S \
                or lag < -self._period:
            self._abort(out, Fault.CLOCK, f"the clock advanced {elapsed:.3f} s in {self._tick} ticks of "
                        f"{self._period:g} s: this process cannot follow it (a lock-stepped --fast clock runs ahead "
                        "of a separate commander); the dance would be distorted, so it is stopped. Run it in real "
                        "time, or with xsarm-twist demo --fast")
            return
        if self._last_tick_ns is not None:
            held = (now_ns - self._last_tick_ns) * 1e-9 - self._period
            if held > 0.0:  # the last command was held longer than a period: so does the model
                self.safety.hold(held)
        self._last_tick_ns = now_ns
        if lag >= self._period:  # real time, late (a busy machine): catch up, keep the phases on time
            skipped = int(lag / self._period)
            self._tick += skipped
            self.late_ticks += skipped
            self.max_lag_s = max(self.max_lag_s, lag)
            out.append(Log("warning", f"commander {lag * 1e3:.0f} ms late: {skipped} tick(s) skipped to stay on time",
                           "late"))
        k = self._tick
        self._tick += 1
        if k >= len(self._times):
            self.outcome = Outcome.DONE
            self._start_stop(out, now_ns)
            return
        t = float(self._times[k])
        segment = self.dance.segments[self.dance.segment_index(t)].name
        if segment != self.phase:
            self.phase = segment
            out.append(Phase(segment))
        try:
            tick = self._player.command(k, self._q)
        except (DanceError, ValueError) as exc:
            self._abort(out, Fault.ERROR, f"cannot compute the command at t={t:.3f} s ({segment}): {exc}")
            return
        if tick.twist is not None:
            out.append(TwistOutput(now_ns, tick.twist))
            self.twist_ticks += 1
            self.max_path_error_m = max(self.max_path_error_m, tick.twist.position_error_m)
        gradient = np.zeros(self._n)
        gradient[self._elbow] = 1.0 if self._q[self._elbow] >= self._q3_singular else -1.0
        w_before = self.safety.servo_velocity
        result = self.safety.filter(
            tick.qdot, self._q, self.state_age(now_ns), singularity_measure=straight_arm_distance(self._q, self.model),
            dt=self._period, singularity_gradient=gradient)
        goals = np.array([self.servo.goal(float(u)) for u in result.qdot])
        self._expect_cum = self._expect_cum + np.array(
            [0.5 * (w_before + self.safety.servo_velocity), goals]) * self._period
        self._expect_hist.append((now_ns + int(round(self._period * 1e9)), self._expect_cum.copy()))
        while len(self._expect_hist) > 2 and self._expect_hist[1][0] < now_ns - 2 * 10**9:
            self._expect_hist.popleft()
        for flag in result.flags:
            self.filter_flags[flag] = self.filter_flags.get(flag, 0) + 1
        for reason in result.reasons:
            head = reason.split(":")[0]  # one key per rule and joint (each reason names its joint first)
            joint = head if head in self.joint_names else "all"
            out.append(Log("warning", f"safety: {reason}", f"safety_{'+'.join(sorted(result.flags))}_{joint}"))
        if STALE in result.flags:
            self.stale_zeroed += 1
            self._send(out, result.qdot, now_ns)
            self._abort(out, Fault.GAP, "the joint state was stale at a tick: zeros sent; the dance is not resumed")
            return
        self._send(out, result.qdot, now_ns)

    def _expected_at(self, t_ns: int) -> np.ndarray | None:
        """The expected displacements since the start at ``t_ns`` [rad], shape (2, n): through the
        servo model, and of the goals themselves; linear between ticks."""
        hist = self._expect_hist
        if not hist or t_ns < hist[0][0]:
            return None
        prev = hist[0]
        for entry in hist:
            if entry[0] >= t_ns:
                span = entry[0] - prev[0]
                w = 0.0 if span <= 0 else (t_ns - prev[0]) / span
                return prev[1] + w * (entry[1] - prev[1])
            prev = entry
        return prev[1]

    def _check_frozen(self, out: list, stamp_ns: int, q: np.ndarray) -> None:
        """A joint that does not follow what we commanded (the module docstring's ``frozen``).

        Over each window of FREEZE_WINDOWS_S back from a joint state, its measured displacement
        is compared with the expectations that bracket the arm: the servo model's (ramp and
        truncation, as the safety filter models them) and the goals' own (an arm without a ramp),
        each with the window's ends taken at the stamps and FREEZE_LATENCY_S before them (what the
        driver's latency and publish period may hide). A joint is frozen if all of them expect the
        same direction and more than FREEZE_RAD, and it moved less than FREEZE_FRACTION of the
        smallest.
        """
        hist = self._q_hist
        hist.append((stamp_ns, q.copy()))
        while len(hist) > 2 and hist[1][0] < stamp_ns - int(1e9 * max(FREEZE_WINDOWS_S)):
            hist.popleft()
        lag = int(FREEZE_LATENCY_S * 1e9)
        ends = [self._expected_at(stamp_ns - lag), self._expected_at(stamp_ns)]
        if ends[0] is None:
            return
        for window in FREEZE_WINDOWS_S:
            start = None
            for t0, q0 in hist:
                if t0 > stamp_ns - int(window * 1e9):
                    break
                start = (t0, q0)
            if start is None:
                continue
            bases = [self._expected_at(start[0] - lag), self._expected_at(start[0])]
            if any(b is None for b in bases):
                continue
            # every lag in [0, FREEZE_LATENCY_S] at either end, through either model
            e = np.array([end[m] - base[m] for end in ends for base in bases for m in (0, 1)])
            direction = np.sign(e[0])
            same = np.all(np.sign(e) == direction, axis=0)
            lower = np.min(np.abs(e), axis=0)
            moved = (q - start[1]) * direction
            stuck = same & (lower > FREEZE_RAD) & (moved < FREEZE_FRACTION * lower)
            if np.any(stuck):
                j = int(np.argmax(np.where(stuck, lower, -1.0)))
                self._confirm_mode_first()
                self._abort(out, Fault.FROZEN, f"{self.joint_names[j]} does not follow the commands: it moved "
                            f"{moved[j]:+.3f} rad in {(stamp_ns - start[0]) * 1e-9:.3f} s where the commanded "
                            f"velocity should have moved it at least {lower[j]:.3f} rad (frozen joint states, a "
                            "blocked joint, or a joint no longer in velocity mode)")
                return

    def _track(self, out: list, stamp_ns: int, q: np.ndarray) -> None:
        t = (stamp_ns - self._t_start_ns) * 1e-9
        if t < 0:
            return
        dev = self.prediction.deviation(t, q)
        # along the way the ramp may lag the prediction by up to v·τ/2 on an arm without a ramp
        allow = self.config.tolerance_rad + (self.servo.ramp_duration(0.0, 1.0) if self.servo else 0.0) * \
            self._peak_command if len(self._times) else self.config.tolerance_rad
        j = int(np.argmax(dev))
        if dev[j] > self.max_deviation:
            self.max_deviation = float(dev[j])
        if dev[j] > allow:
            if self._behind is None or dev[j] - allow > self._behind[2] - self._behind[3]:
                self._behind = (t, self.joint_names[j], float(dev[j]), allow)
            out.append(Log("warning", f"{self.joint_names[j]} is {dev[j]:.3f} rad from its predicted position at "
                           f"t={t:.2f} s (tolerance {allow:.3f} rad)", "behind"))

    def _send(self, out: list, qdot: np.ndarray, now_ns: int, force: bool = False) -> None:
        qdot = np.asarray(qdot, dtype=float)
        if not force and self._last_sent is not None and np.array_equal(qdot, self._last_sent) and \
                (now_ns - self._last_sent_ns) * 1e-9 < self.config.keepalive_s - TIME_SLACK_S:
            return
        out.append(Send(qdot.copy()))
        self._remember(qdot, now_ns)

    def _remember(self, qdot: np.ndarray, now_ns: int) -> None:
        self.commands_sent += 1
        self._last_sent = qdot.copy()
        self._last_sent_ns = now_ns
        self._sent.append((now_ns, tuple(float(np.float32(v)) for v in qdot)))
        while self._sent and (now_ns - self._sent[0][0]) * 1e-9 > SENT_MEMORY_S:
            self._sent.popleft()

    def _send_zeros(self, out: list, now_ns: int) -> None:
        """Command zero velocity, only while the group is (or may be) in velocity mode."""
        if not self.zeros_allowed:
            return  # in position mode a zero is a goal of 0 rad: send nothing
        zeros = np.zeros(self._n)
        for _ in range(ZERO_REPEATS):
            out.append(Send(zeros))
            self._remember(zeros, now_ns)

    def _confirm_mode_first(self) -> None:
        """A fault that a mode change or a restarted driver can cause: the group's mode is re-read
        before even a zero is sent (in position mode a zero is a goal of 0 rad); without an answer
        within MODE_CONFIRM_TIMEOUT_S the zeros go out anyway."""
        self._may_send_zeros = False
        self._want_info = True
        self._zeros_deadline_ns = self._now_ns + int(MODE_CONFIRM_TIMEOUT_S * 1e9)

    # ------------------------------------------------------------------ endings
    def _refuse(self, out: list, why: str) -> None:
        if self.state in (State.STOPPING, State.RESTORING, State.FINISHED):
            return
        self.refusal = why
        out.append(Log("error", f"dance refused before any motion: {why}"))
        self.outcome = Outcome.REFUSED
        self._start_stop(out, self._now_ns)

    def _abort(self, out: list, fault: Fault, why: str) -> None:
        if self.state not in (State.RUNNING, State.SWITCHING, State.READY):
            return
        self.problems.append(why)
        self.faults.append(fault)
        out.append(Log("error", f"dance aborted: {why}"))
        self.outcome = Outcome.ABORTED
        self._start_stop(out, self._now_ns)

    def _start_stop(self, out: list, now_ns: int) -> None:
        was_running = self.state in (State.RUNNING, State.SWITCHING, State.READY)
        self.state = State.STOPPING
        self._send_zeros(out, now_ns)
        if self._want_info:
            self._want_info = False
            self._pending.add(contract.GET_ROBOT_INFO)
            out.append(Call(contract.GET_ROBOT_INFO, {"cmd_type": "group", "name": self.config.group}))
        self._stop_started_ns = now_ns
        self._stop_sent_ns = now_ns
        self._rest_votes = 0
        self._rest_ref = None
        if self.phase not in (None, "done") or was_running:
            self.phase = "done"
            out.append(Phase("done"))
        if not was_running and not self._switched:
            self._complete(out)  # nothing moved: no need to wait for the arm

    def _update_rest(self, s: JointSample) -> None:
        """At rest: within REST_TOLERANCE_RAD for REST_WINDOW_S (and reported velocities ~0)."""
        moving = s.qdot is not None and np.any(np.abs(s.qdot) > 0.012)
        if self._rest_ref is None or moving or np.any(np.abs(s.q - self._rest_ref[1]) > REST_TOLERANCE_RAD):
            self._rest_ref = (s.stamp_ns, s.q.copy())
            self._rest_votes = 0
        elif (s.stamp_ns - self._rest_ref[0]) * 1e-9 >= REST_WINDOW_S:
            self._rest_votes = 2

    def _progress_stop(self, out: list, now_ns: int) -> None:
        if not self._may_send_zeros and self.group_mode in (None, "velocity") and now_ns >= self._zeros_deadline_ns:
            self._may_send_zeros = True  # the driver did not say: the mode it had is the best guess
            out.append(Log("warning", "get_robot_info did not answer after the fault: commanding zero anyway"))
            self._send_zeros(out, now_ns)
        waited = (now_ns - self._stop_started_ns) * 1e-9
        at_rest = self._rest_votes >= 2
        if waited < STOP_CONFIRM_TIMEOUT_S and not at_rest:
            if (now_ns - self._last_sent_ns) * 1e-9 >= self.config.keepalive_s - TIME_SLACK_S:
                self._send_zeros(out, now_ns)
            return
        if not at_rest:
            if self._q_seen_ns < self._stop_started_ns:
                self.problems.append(f"no joint states after the zero command within {STOP_CONFIRM_TIMEOUT_S:g} s: "
                                     "check the arm")
            else:
                self.problems.append(f"the joint states still show motion {STOP_CONFIRM_TIMEOUT_S:g} s after the "
                                     "zero command: check the arm")
            out.append(Log("error", self.problems[-1]))
        if self.outcome is Outcome.DONE:
            self._final_check(out)
        if self._switched and self._original_mode and self._original_mode[0] not in (None, "velocity"):
            mode, ptype, pv, pa = self._original_mode
            out.append(Call(contract.SET_OPERATING_MODES, {
                "cmd_type": "group", "name": self.config.group, "mode": mode, "profile_type": ptype,
                "profile_velocity": pv, "profile_acceleration": pa}))
            self.group_mode = mode  # from now on nothing is sent
            self.state = State.RESTORING
            self._stop_started_ns = now_ns
            return
        self._complete(out)

    def _final_check(self, out: list) -> None:
        if self.stale_zeroed:
            self.problems.append(f"{self.stale_zeroed} command(s) zeroed for stale joint states")
        if self.rejected_states:
            self.problems.append(f"{self.rejected_states} joint state(s) rejected as stamped in the future")
        if self._q is not None and self.prediction is not None:
            dev = np.min([np.abs(self._q - p.end_q) for p in (self.prediction, *self.prediction.variants)], axis=0)
            j = int(np.argmax(dev))
            if dev[j] > self.config.tolerance_rad:
                self.problems.append(
                    f"the arm ended {dev[j]:.3f} rad from the predicted end pose at {self.joint_names[j]} "
                    f"(measured {self._q[j]:.3f}, predicted {self.prediction.end_q[j]:.3f} rad; tolerance "
                    f"{self.config.tolerance_rad:g} rad)")
        if self._behind is not None:
            t, joint, dev, allow = self._behind
            self.problems.append(f"the arm fell behind its prediction: {joint} {dev:.3f} rad off at t={t:.2f} s "
                                 f"(tolerance {allow:.3f} rad)")
        flags = {k: v for k, v in self.filter_flags.items() if k != STALE}
        if flags:  # a note: what counts is whether the motion still matched the prediction
            out.append(Log("info", f"the safety filter changed commands (ticks per rule): {flags}"))
        if self.problems:
            self.outcome = Outcome.INCOMPLETE

    def _complete(self, out: list) -> None:
        if self.finished:
            return
        self.state = State.FINISHED
        if self.outcome is None:
            self.outcome = Outcome.STOPPED
        late = (f"; {self.late_ticks} tick(s) skipped, up to {self.max_lag_s * 1e3:.0f} ms late"
                if self.late_ticks else "")
        name = self.dance.name
        if self.outcome is Outcome.DONE:
            out.append(Log("info", f"dance '{name}' done as predicted (largest deviation "
                           f"{self.max_deviation:.3f} rad{late}); arm at rest"))
        elif self.outcome is Outcome.INCOMPLETE:
            out.append(Log("error", f"dance '{name}' NOT executed as predicted: " + "; ".join(self.problems)))
        elif self.outcome in (Outcome.ABORTED, Outcome.STOPPED):
            extra = f": {'; '.join(self.problems)}" if self.problems else ""
            out.append(Log("info", f"dance '{name}' {self.outcome.value}; arm commanded to zero{extra}"))
        out.append(Finish(self.outcome, tuple(self.problems)))
