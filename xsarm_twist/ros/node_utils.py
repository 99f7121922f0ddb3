"""Small helpers shared by the nodes: parameters, QoS profiles, names, throttled logging, clean main()."""

from __future__ import annotations

import math
import signal
import sys
import time
from collections.abc import Callable

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from xsarm_twist.core import contract
from xsarm_twist.core.text import escape_control

#: /tf_static is latched: a late subscriber still gets every static transform.
TF_STATIC_QOS = QoSProfile(
    depth=100,
    history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    reliability=ReliabilityPolicy.RELIABLE,
)
TF_QOS = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
#: Joint states and commands, as xs_sdk declares them (depth 10).
STATE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
#: Monitor outputs: deep enough that a recorder in the same process never drops a sample.
OUTPUT_QOS = QoSProfile(depth=50, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)


try:  # Iron and newer
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
except ImportError:  # Humble
    from rclpy.qos_event import PublisherEventCallbacks, SubscriptionEventCallbacks


def _no_default_events(cls):
    try:
        return cls(use_default_callbacks=False)
    except TypeError:  # an rclpy without the option: keep its defaults
        return None


def quiet_publisher(node: Node, msg_type, topic: str, qos):
    """A publisher without rclpy's default QoS-event handler.

    Each default handler is one more entity in every executor wait set; a node with many outputs
    (the monitor) or a recorder with many inputs then pays for them at every callback. The other
    side of a QoS mismatch still reports it.
    """
    return node.create_publisher(msg_type, topic, qos, event_callbacks=_no_default_events(PublisherEventCallbacks))


def quiet_subscription(node: Node, msg_type, topic: str, callback, qos, **kwargs):
    """A subscription without rclpy's default QoS-event handler (see :func:`quiet_publisher`)."""
    return node.create_subscription(
        msg_type, topic, callback, qos, event_callbacks=_no_default_events(SubscriptionEventCallbacks), **kwargs
    )


class ParameterError(ValueError):
    """A node parameter that cannot be used; the message is one line that names it.

    ``xsarm-twist`` prints it as ``xsarm-twist <cmd>: error: <message>`` and exits with status 2,
    as for a bad option (``exit_status``, read by :mod:`xsarm_twist.cli`); a node's own entry point
    (``ros2 run``) prints ``error: <message>`` and exits with 2 (:func:`run_node`).
    """

    exit_status = 2


def _shown(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _kind(default) -> str:
    if isinstance(default, bool):
        return "a boolean"
    if isinstance(default, (int, float)):
        return "a number"
    if isinstance(default, str):
        return "a string"
    if isinstance(default, (list, tuple)):
        return f"a list of {_kind(default[0]).split(' ', 1)[1]}s" if default else "a list"
    return type(default).__name__


def _coerce(name: str, value, default):
    """``value`` as the type of ``default`` (an int for a float is fine), else ParameterError."""
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        value = float(value) if ok else value
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, str):
        ok = isinstance(value, str)
    elif isinstance(default, (list, tuple)):
        item = default[0] if default else None
        ok = isinstance(value, (list, tuple))
        if ok and item is not None:
            try:
                value = [_coerce(name, v, item) for v in value]
            except ParameterError:
                ok = False
        ok = ok or (not default and value is None)
    else:
        ok = True
    if not ok:
        raise ParameterError(f"parameter {name!r} must be {_kind(default)}, got {_shown(value)}")
    return value


def declare(node: Node, name: str, default):
    """Declare a parameter once and return its value, of the default's type.

    Any value may be given (``-p``, a params file, an override), and an integer stands for a
    float; one of another type is a :class:`ParameterError` naming the parameter and what it must
    be (rclpy would raise its own exception, a traceback at the command line). Nodes that own
    parameters call this; range checks follow with :func:`check_number` and :func:`check_choice`.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    try:
        value = node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True)).value
    except Exception as exc:  # rclpy's ParameterException family: one line instead of a traceback
        raise ParameterError(f"parameter {name!r}: {' '.join(str(exc).split())[:200]}") from None
    return _coerce(name, value, default)


def check_number(name: str, value: float, *, low: float | None = None, high: float | None = None,
                 allow: tuple[float, ...] = ()) -> float:
    """``value`` if finite and within ``[low, high]`` (or one of ``allow``), else ParameterError."""
    v = float(value)
    if v in allow:
        return v
    if not math.isfinite(v) or (low is not None and v < low) or (high is not None and v > high):
        span = f"[{low:g}, {high:g}]" if low is not None and high is not None else (
            f">= {low:g}" if low is not None else f"<= {high:g}")
        extra = f" (or {', '.join(f'{a:g}' for a in allow)})" if allow else ""
        raise ParameterError(f"parameter {name!r} must be finite and in {span}{extra}, got {_shown(value)}")
    return v


def check_choice(name: str, value: str, choices) -> str:
    """``value`` if one of ``choices``, else ParameterError listing them."""
    if value not in choices:
        raise ParameterError(f"parameter {name!r} must be one of {list(choices)}, got {_shown(value)}")
    return value


def check_robot_name(robot_name: str) -> str:
    """:func:`xsarm_twist.core.contract.check_robot_name` for a node's parameter: a bad name is a
    :class:`ParameterError` (one line, exit status 2)."""
    try:
        return contract.check_robot_name(robot_name)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None


def arm_prefix(node_namespace: str, robot_name: str) -> str:
    """The absolute namespace under which a node in ``node_namespace`` finds the arm (no trailing /).

    The naming rule of every node here: a node in the root namespace talks to the arm under
    ``/<robot_name>`` (where Interbotix's launch file puts ``xs_sdk``: ``/px100/joint_states``); a
    node pushed into a namespace (``-r __ns:=/arm1``) uses that namespace (``/arm1/joint_states``).

    >>> arm_prefix("/", "px100"), arm_prefix("/arm1", "arm1"), arm_prefix("/lab/arm2", "px100")
    ('/px100', '/arm1', '/lab/arm2')
    """
    check_robot_name(robot_name)
    ns = node_namespace.rstrip("/")
    return ns if ns else f"/{robot_name}"


def in_namespace(node_namespace: str, name: str) -> str:
    """``name`` resolved in ``node_namespace``, absolute: ``("/", "vel_err")`` → ``/vel_err``,
    ``("/arm1", "vel_err")`` → ``/arm1/vel_err`` (what rclpy does with a relative name)."""
    return f"{node_namespace.rstrip('/')}/{name}"


def arm_namespace(node: Node, robot_name: str) -> str:
    """:func:`arm_prefix` for ``node``'s own namespace (after any ``-r __ns:=`` remapping)."""
    return arm_prefix(node.get_namespace(), robot_name)


class Throttle:
    """Log a given key at most once per ``period_s`` of wall time, counting what was suppressed."""

    def __init__(self, node: Node, period_s: float = 2.0):
        self._node = node
        self._period = period_s
        self._last: dict[str, float] = {}
        self.counts: dict[str, int] = {}

    def warn(self, key: str, message: str) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1
        now = time.monotonic()
        if now - self._last.get(key, -1e9) >= self._period:
            self._last[key] = now
            n = self.counts[key]
            suffix = f" ({n} so far)" if n > 1 else ""
            # a frame id or a name from a topic may hold ESC or NUL: never raw into a terminal
            self._node.get_logger().warning(escape_control(f"{message}{suffix}"))


#: The signals that end a node cleanly: Ctrl-C, kill, the terminal closed, Ctrl-\\.
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")
                     if hasattr(signal, name))
#: How long run_node keeps spinning for a node's own stop sequence after a signal [s].
STOP_SEQUENCE_TIMEOUT_S = 15.0


def run_node(make_node: Callable[[], Node], args=None, on_exit: Callable[[Node], None] | None = None,
             parameter_errors: str = "print", stop_signals: tuple[int, ...] = STOP_SIGNALS) -> int:
    """Spin one node until it is ``finished``, a stop signal, an exception or the context ends.

    Stop signals are ``stop_signals``: by default SIGINT, SIGTERM, SIGHUP (also: the terminal
    closed) and SIGQUIT; the commander adds SIGTSTP (Ctrl-Z), so that it stops the arm rather
    than being suspended with a velocity command in force. rclpy's
    own signal handler would shut the context down before a final message could be published
    (pitfall 11), so it is replaced by ours: the signal only ends the spin loop. A node with a
    ``request_stop(why)`` method (the dance commander) is then asked to stop and spun on until it
    is ``finished`` (at most :data:`STOP_SEQUENCE_TIMEOUT_S`; a second signal cuts that short),
    so its stop sequence (zeros, proof the arm is at rest, mode switch back) runs with the
    executor spinning. An exception in a callback does the same (exit code 1). Finally
    ``on_exit(node)`` runs while ROS is still up, if it still is.

    A :class:`ParameterError` while the node is made is one line ``error: ...`` and exit status 2
    (``parameter_errors="print"``), or raised after ROS is shut down (``"raise"``: the command line
    prints it with its own prefix).

    Returns:
        1 after an error; else the node's own ``exit_code`` if it has one (the commander's:
        0 for a dance done as predicted), else 0. 1 if the node could not be made.
    """
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signals: list[int] = []

    def _handler(signum, frame):
        signals.append(signum)

    old = {}
    for s in stop_signals:
        try:
            old[s] = signal.signal(s, _handler)
        except (ValueError, OSError):  # not the main thread, or not settable here
            pass
    node = None
    code = 0
    try:
        try:
            node = make_node()
        except ParameterError as exc:  # a bad parameter: one line, exit 2, like a bad option
            if parameter_errors == "raise":
                raise
            print(f"error: {exc}", file=sys.stderr)
            code = 2
            return code
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor()
        executor.add_node(node)
        stopping_since = None
        errors = 0
        while rclpy.ok() and not getattr(node, "finished", False):
            if signals and stopping_since is None:
                stopping_since = time.monotonic()
                n_signals = len(signals)
                name = signal.Signals(signals[0]).name
                if hasattr(node, "request_stop"):
                    node.request_stop(name)
                else:
                    break
            if stopping_since is not None and (len(signals) > n_signals or
                                               time.monotonic() - stopping_since > STOP_SEQUENCE_TIMEOUT_S):
                break
            try:
                executor.spin_once(timeout_sec=0.02)
            except Exception as exc:  # keep the way out (zero command) even after a bug
                print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
                code = 1
                errors += 1
                if hasattr(node, "request_stop") and stopping_since is None:
                    stopping_since = time.monotonic()
                    n_signals = len(signals)
                    try:
                        node.request_stop(f"ended by an error ({type(exc).__name__})")
                    except Exception as exc2:
                        print(f"error while stopping: {exc2}", file=sys.stderr)
                        break
                elif errors > 100 or not hasattr(node, "request_stop"):
                    break
    except ParameterError:
        raise
    except Exception as exc:  # keep the way out (zero command) even after a bug
        print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None and on_exit is not None:
            try:
                on_exit(node)
            except Exception as exc:
                print(f"error during shutdown: {exc}", file=sys.stderr)
        if node is not None:
            try:
                node.destroy_node()
            except Exception:
                pass
        if rclpy.ok():
            rclpy.shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    if node is None:
        return code or 1
    return code or int(getattr(node, "exit_code", 0))


#: How many zero commands go out each time (a lost message must not leave the arm moving).
EMERGENCY_ZERO_REPEATS = 3


def emergency_zero(topic: str, group: str, n: int, timeout_s: float = 3.0, readers: int = 1) -> bool:
    """Publish zero velocity on ``topic`` from a new rclpy context (the node's is gone).

    Sends as soon as one reader matched, and again once ``readers`` (as many as the node's own
    publisher had) matched or ``timeout_s`` passed; True if any reader matched.
    """
    from interbotix_xs_msgs.msg import JointGroupCommand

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
        for _ in range(EMERGENCY_ZERO_REPEATS):  # the arm matched: send now, and again once the others did
            pub.publish(JointGroupCommand(name=group, cmd=[0.0] * n))
        count, stable_since = pub.get_subscription_count(), time.monotonic()
        while time.monotonic() < deadline and (pub.get_subscription_count() < readers
                                               or time.monotonic() - stable_since < 0.3):
            time.sleep(0.02)
            if pub.get_subscription_count() != count:
                count, stable_since = pub.get_subscription_count(), time.monotonic()
        for _ in range(EMERGENCY_ZERO_REPEATS):
            pub.publish(JointGroupCommand(name=group, cmd=[0.0] * n))
        time.sleep(0.3)  # let the reliable writer deliver before the participant goes away
        node.destroy_node()
        return True
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)
