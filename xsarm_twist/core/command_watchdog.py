"""When to stop a joint group whose velocity commands stopped arriving (pure logic, no ROS).

The XL430 keeps its last Goal_Velocity forever, and xs_sdk polls the bus all the time, so the
servo's own Bus_Watchdog never trips when a client dies: a commander killed with SIGKILL leaves the
arm moving until it hits a stop. :class:`CommandWatchdog` is the decision part of a supervisor that
runs beside the driver and commands zero velocity when the commands on the group stop while the
last one was nonzero.

It must never send a zero that the driver could read as a position goal (0 rad on every joint, a
sweep of the whole arm). So it zeroes only while the group is known to be in velocity mode, and it
knows the mode only from answers of ``get_robot_info``: when commands go stale it first asks for a
fresh answer (:attr:`Decision.QUERY`) and zeroes (:attr:`Decision.ZERO`) only if that answer, taken
after the commands went stale, says ``velocity``. With the mode unknown (no answer) it sends
nothing and says so (:attr:`Decision.WARN`).

Times are in seconds on one clock (the node clock); commands are in the group's joint order.

Example:
    >>> w = CommandWatchdog(["waist", "shoulder"], timeout_s=0.5)
    >>> w.on_group_command(0.0, [0.3, 0.0]); w.poll(0.4).action
    'none'
    >>> w.poll(0.6).action
    'query'
    >>> w.on_mode(0.61, "velocity"); w.poll(0.62).action
    'zero'
    >>> w.on_group_command(0.63, [0.0, 0.0]); w.poll(5.0).action
    'none'
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Decision:
    """What the supervisor should do now.

    Attributes:
        action: ``none``, ``query`` (ask get_robot_info for the group's mode now), ``zero``
            (publish a zero velocity command for the group) or ``warn`` (stale nonzero commands
            but the mode is unknown: send nothing, log ``message``).
        message: Why, for the log (empty for ``none``).
    """

    action: str
    message: str = ""

    NONE = "none"
    QUERY = "query"
    ZERO = "zero"
    WARN = "warn"


def _check_time(name: str, t) -> float:
    if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
        raise ValueError(f"{name} must be a finite time [s], got {t!r}")
    return float(t)


class CommandWatchdog:
    """Track the commands of one joint group and decide when to zero it.

    Args:
        joints: The group's joints, in the order of its JointGroupCommand (e.g. waist, shoulder,
            elbow, wrist_angle).
        timeout_s: How long commands may pause [s], > 0. It must exceed the client's keep-alive
            period (a commander that resends an unchanged command every 0.2 s needs > 0.2 s).
        query_timeout_s: How long to wait for a mode answer before calling the mode unknown [s].

    Raises:
        ValueError: no or duplicate joints, or a timeout that is not finite and > 0.
    """

    def __init__(self, joints: Sequence[str], timeout_s: float, query_timeout_s: float = 1.0):
        joints = list(joints)
        if not joints or len(set(joints)) != len(joints) or not all(isinstance(j, str) and j for j in joints):
            raise ValueError(f"joints must be unique non-empty names, got {joints!r}")
        for name, value in (("timeout_s", timeout_s), ("query_timeout_s", query_timeout_s)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0 [s], got {value!r}")
        self.joints = joints
        self.timeout_s = float(timeout_s)
        self.query_timeout_s = float(query_timeout_s)
        self._index = {j: i for i, j in enumerate(joints)}
        self.last_values = [0.0] * len(joints)
        self.last_command_s: float | None = None
        self._covered_until_s = -math.inf  # a trajectory under way counts as commands until its end
        self.mode: str | None = None
        self.mode_time_s: float | None = None
        self._stale_since_s: float | None = None
        self._query_sent_s: float | None = None  # a query without an answer yet
        self._last_query_s: float | None = None
        self._warned = False

    # ------------------------------------------------------------------ inputs
    def on_group_command(self, t_s: float, values: Sequence[float]) -> None:
        """A JointGroupCommand for the group (any publisher, the supervisor's own zeros included).

        Raises:
            ValueError: wrong number of values (the driver ignores such a command too).
        """
        t = _check_time("t_s", t_s)
        vals = [float(v) for v in values]
        if len(vals) != len(self.joints):
            raise ValueError(f"{len(vals)} values for the {len(self.joints)} joints {self.joints}")
        self.last_values = vals
        self._commanded(t)

    def on_single_command(self, t_s: float, joint: str, value: float) -> None:
        """A JointSingleCommand; joints outside the group are ignored."""
        t = _check_time("t_s", t_s)
        if joint in self._index:
            self.last_values[self._index[joint]] = float(value)
            self._commanded(t)

    def on_trajectory(self, t_s: float, duration_s: float, last_values: Sequence[float]) -> None:
        """A trajectory for the group: commands until ``t_s + duration_s``, ending at ``last_values``."""
        t = _check_time("t_s", t_s)
        d = _check_time("duration_s", duration_s)
        vals = [float(v) for v in last_values]
        if len(vals) != len(self.joints):
            raise ValueError(f"{len(vals)} values for the {len(self.joints)} joints {self.joints}")
        self.last_values = vals
        self._covered_until_s = t + max(0.0, d)
        self._commanded(t + max(0.0, d))

    def on_mode(self, t_s: float, mode: str | None) -> None:
        """An answer of get_robot_info for the group (``None``: no answer, the mode is unknown)."""
        self.mode_time_s = _check_time("t_s", t_s)
        self.mode = mode if isinstance(mode, str) and mode else None
        self._query_sent_s = None

    def on_query_sent(self, t_s: float) -> None:
        """The supervisor sent the mode query that :meth:`poll` asked for."""
        self._query_sent_s = self._last_query_s = _check_time("t_s", t_s)

    def _commanded(self, t: float) -> None:
        self.last_command_s = t if self.last_command_s is None else max(self.last_command_s, t)
        self._stale_since_s = None
        self._warned = False

    # ------------------------------------------------------------------ decision
    @property
    def moving(self) -> bool:
        """Whether the last command of some joint was nonzero."""
        return any(v != 0.0 for v in self.last_values)

    def poll(self, t_s: float) -> Decision:
        """Decide what to do at time ``t_s`` (call it periodically, e.g. at 20 Hz)."""
        t = _check_time("t_s", t_s)
        if self.last_command_s is None or not self.moving or t < self._covered_until_s:
            return Decision(Decision.NONE)
        if t - self.last_command_s <= self.timeout_s:
            return Decision(Decision.NONE)
        if self._stale_since_s is None:
            self._stale_since_s = t
        fresh = self.mode_time_s is not None and self.mode_time_s >= self._stale_since_s
        if fresh and self.mode == "velocity":
            return Decision(Decision.ZERO, (
                f"no command for {t - self.last_command_s:.2f} s (timeout {self.timeout_s:g} s) while the last was "
                f"nonzero {self.last_values}: commanding zero velocity"
            ))
        if fresh and self.mode is not None:
            # the last commands were goals of another mode (positions): nothing to stop
            self.last_values = [0.0] * len(self.joints)
            return Decision(Decision.NONE)
        if self._query_sent_s is not None and t - self._query_sent_s <= self.query_timeout_s:
            return Decision(Decision.NONE)  # an answer is on its way
        timed_out = self._query_sent_s is not None
        self._query_sent_s = None
        if (fresh or timed_out) and not self._warned:  # answered "unknown", or no answer in time
            self._warned = True
            return Decision(Decision.WARN, (
                f"commands stopped {t - self.last_command_s:.2f} s ago while the last was nonzero, but the "
                "group's operating mode is unknown (get_robot_info gave no mode): sending nothing"
            ))
        last = self._last_query_s
        if last is not None and last >= self._stale_since_s and t - last < self.query_timeout_s:
            return Decision(Decision.NONE)  # asked recently: do not flood the driver
        return Decision(Decision.QUERY)

    def on_zero_sent(self, t_s: float) -> None:
        """The supervisor published the zero command (its own message may also come back)."""
        self.last_values = [0.0] * len(self.joints)
        self._commanded(_check_time("t_s", t_s))
