"""Run several nodes in one process and one executor, in real time or on a lock-stepped sim clock.

``fast=True``: the runner owns the clock. It advances time straight to the next timer deadline of
any node, sets every node's ROS clock to it (the same override ``use_sim_time`` applies from
``/clock``, set directly so that no ``/clock`` callback runs per node and step), publishes
``/clock`` when a process outside this one subscribes to it, and runs callbacks in rounds until
no node has work left for another before advancing again. The rounds poll the nodes' timers and
subscriptions directly, as the executor's wait would find them ready, without rebuilding a wait set
per callback; the executor itself still waits every few steps, and every step while a request is
pending, for what only it serves (services, clients, guard conditions, QoS events). Messages between nodes of one process
are delivered by Fast DDS intra-process inside ``publish``, so each step's chain (arm → joint
state → TF → monitor → recorder) completes within that step. Before the first step it waits, in
wall time, for discovery and for transient-local history (``/tf_static``), so a run is
deterministic and limited only by CPU, not by wall time. ``fast=False``: plain real-time spinning.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable

import rclpy
import rclpy.exceptions
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock

from xsarm_twist.ros.conversions import ns_to_stamp

_TimerCancelled = getattr(rclpy.exceptions, "TimerCancelledError", InvalidHandle)  # Humble has none
_WITH_INFO = getattr(getattr(Subscription, "CallbackType", None), "WithMessageInfo", object())

#: Sim time starts at the wall time of the process start (whole seconds): recordings carry a real date, and
#: "no stamp yet" (0) is never a valid sample time.
SIM_START_NS = time.time_ns() // 1_000_000_000 * 1_000_000_000
#: Wall time without any delivery after which discovery counts as settled [s].
SETTLE_S = 0.05
#: Longest wall time the lock-stepped clock waits for one service response [s].
SERVICE_WAIT_S = 1.0
#: In fast mode, the executor's own wait runs every this many clock steps (services, clients, guard
#: conditions, QoS events), and in every step while a request of a runner node is pending.
EXECUTOR_EVERY = 5


def _call_timer_if_ready(tmr) -> bool:
    """Call a timer's callback if it is due (what the executor does for a ready timer)."""
    try:
        with tmr.handle:
            if not tmr.handle.is_timer_ready():
                return False
            # Kilted and newer: call_timer_with_info; Humble: call_timer. Either resets the timer.
            call = getattr(tmr.handle, "call_timer_with_info", None) or tmr.handle.call_timer
            call()
    except (InvalidHandle, _TimerCancelled):  # destroyed, or cancelled in between
        return False
    if tmr.callback is not None:
        tmr.callback()
    return True


def _take_and_call(sub) -> bool:
    """Take one message from a subscription and call its callback; False if none was waiting."""
    try:
        with sub.handle:
            taken = sub.handle.take_message(sub.msg_type, sub.raw)
    except InvalidHandle:
        return False
    if taken is None:
        return False
    msg, info = taken if isinstance(taken, tuple) else (taken, None)
    if getattr(sub, "_callback_type", None) is _WITH_INFO:
        sub.callback(msg, info)
    else:
        sub.callback(msg)
    return True


class Runner:
    """Own an executor, a set of nodes and (in fast mode) the simulated clock.

    Args:
        fast: Lock-stepped simulated time instead of real time.
        max_step_s: Upper bound on one clock advance in fast mode [s].
        context: rclpy context (default: the global one, which must be initialised).
    """

    def __init__(self, fast: bool, max_step_s: float = 0.01, context=None):
        self.fast = fast
        self.context = context
        self.executor = SingleThreadedExecutor(context=context)
        self.nodes: list[Node] = []
        self._max_step_ns = int(max_step_s * 1e9)
        self.now_ns = SIM_START_NS
        self._clock_node: Node | None = None
        self._clock_pub = None
        if fast:
            self._clock_node = Node("xsarm_twist_clock", context=context)
            self._clock_pub = self._clock_node.create_publisher(Clock, "/clock", 10)
        self.stop_requested = False
        self._unmatched = False
        self._feeds: dict = {}
        self._published: set[str] = set()  # topics runner nodes published to since the last poll round
        self._always_polled: set[str] = set()  # topics of publishers that could not be watched
        self._unwatchable: set[int] = set()
        self._given_up: set[int] = set()  # service requests that no longer hold the clock
        self._steps = 0

    def node_kwargs(self, **params) -> dict:
        """Keyword arguments to construct a node for this runner, with ``params`` as parameter
        overrides (``runner.node_kwargs(profile="ideal")``).

        In fast mode the nodes get no parameter services (and, on Jazzy and newer, no type
        description service): each service is one more entity that every executor wait scans, and
        nothing outside the process can keep up with a lock-stepped clock anyway.
        """
        kw = {"context": self.context} if self.context is not None else {}
        kw["parameter_overrides"] = []
        if self.fast:
            kw["start_parameter_services"] = False
            kw["parameter_overrides"].append(Parameter("start_type_description_service", value=False))
        kw["parameter_overrides"] += [Parameter(name, value=value) for name, value in params.items()]
        return kw

    def add(self, node: Node) -> Node:
        if self.fast:
            self._set_clock(node)
        self.executor.add_node(node)
        self.nodes.append(node)
        self._unmatched = True
        return node

    def wait_for_matching(self, timeout_s: float = 5.0) -> bool:
        """Wait (wall time) until every publisher of the runner's nodes is matched with every one of
        their subscriptions on its topic.

        DDS discovery is asynchronous even inside one process: a message published before its
        subscriber is matched is lost. In fast mode no sim time passes while waiting, so the first
        samples of a run are never dropped. Returns False if the timeout expired first.
        """
        self._unmatched = False
        self._update_feeds()
        wanted: dict[str, int] = {}
        for node in self.nodes:
            for sub in node.subscriptions:
                wanted[sub.topic_name] = wanted.get(sub.topic_name, 0) + 1
        pubs = [p for node in self.nodes for p in node.publishers if p.topic_name in wanted]
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() >= wanted[p.topic_name] for p in pubs):
                break
            time.sleep(0.002)
        else:
            return False
        # Matching is not the end of discovery: a transient-local reader (/tf_static) gets the
        # writer's history some milliseconds later, asynchronously. Run callbacks (no sim time
        # passes) until nothing has arrived for SETTLE_S, so every run starts from the same state.
        quiet_since = time.monotonic()
        while time.monotonic() < deadline:
            if self._drain_rounds() > 0:
                quiet_since = time.monotonic()
            elif time.monotonic() - quiet_since > SETTLE_S:
                return True
            time.sleep(0.002)
        return False

    # ------------------------------------------------------------------ fast-mode clock
    def _set_clock(self, node: Node) -> None:
        clock = node.get_clock()
        if not clock.ros_time_is_active:
            # what rclpy's TimeSource does for use_sim_time, without its /clock subscription
            clock._set_ros_time_is_active(True)
        clock.set_ros_time_override(rclpy.time.Time(nanoseconds=self.now_ns, clock_type=clock.clock_type))

    def _advance_to(self, t_ns: int) -> None:
        self.now_ns = t_ns
        for node in self.nodes:
            self._set_clock(node)
        if self._clock_pub.get_subscription_count() > 0:
            self._clock_pub.publish(Clock(clock=ns_to_stamp(t_ns)))

    def drain(self, max_callbacks: int = 100_000) -> int:
        """Run ready callbacks until none is ready; return how many ran."""
        if self._unmatched:
            self.wait_for_matching()
        return self._drain_rounds(max_callbacks)

    def _drain_rounds(self, max_callbacks: int = 100_000) -> int:
        # One wait yields what was ready when it was taken; a callback's own publications are only
        # seen by the next wait. Rounds repeat while the last one ran a callback of a node that can
        # hand work to another node of this runner, so a whole chain of hops (arm -> state
        # publisher -> monitor -> recorder) completes within the step.
        ran = 0
        while ran < max_callbacks:
            round_ran = 0
            more = False
            while True:
                try:
                    handler, _, node = self.executor.wait_for_ready_callbacks(timeout_sec=0.0)
                except (rclpy.executors.TimeoutException, rclpy.executors.ShutdownException):
                    break
                handler()
                if handler.exception() is not None:
                    raise handler.exception()
                round_ran += 1
                more = more or self._feeds.get(node, True)
            ran += round_ran
            if round_ran == 0 or not more:
                break
        return ran

    def _update_feeds(self) -> None:
        """Which nodes can make work for another node of this runner within a step: those that
        publish to a topic a runner node subscribes to, or that have service clients or servers
        (requests and responses are delivered like messages). Others end a drain early."""
        subscribed = {s.topic_name for n in self.nodes for s in n.subscriptions}
        self._feeds = {
            n: any(p.topic_name in subscribed for p in n.publishers) or bool(list(n.clients) or list(n.services))
            for n in self.nodes
        }

    def _next_deadline_ns(self) -> int:
        step = self._max_step_ns
        for node in self.nodes:
            for timer in node.timers:
                if timer.is_canceled():
                    continue
                left = timer.time_until_next_call()
                if left is not None and 0 < left < step:
                    step = left
        return self.now_ns + max(step, 1)

    def step(self) -> None:
        """Fast mode: advance the clock to the next deadline, then run what became ready.

        Timers and subscriptions, nearly all of a step's work, are polled directly
        (:meth:`_poll_rounds`); every :data:`EXECUTOR_EVERY` steps, and in every step while a
        request is pending, the executor also waits once for what only it serves (services,
        clients, guard conditions, QoS events, tasks of futures).
        """
        self._advance_to(self._next_deadline_ns())
        if self._unmatched:
            self.wait_for_matching()
        self._watch_publishers()  # publishers a node created since the last step
        self._poll_rounds()
        self._steps += 1
        if self._steps % EXECUTOR_EVERY == 0 or self._pending_requests():
            self._drain_rounds()
            self._settle_services()

    def _poll_rounds(self, max_callbacks: int = 100_000) -> int:
        """Run the nodes' ready timers and one message per ready subscription, node by node in
        the executor's order (timers, then subscriptions), in rounds while a round ran a callback
        of a node that feeds another; return how many ran.

        This is what the executor's wait would yield, without building a wait set per round: the
        executor rebuilds one from every entity of every node (QoS event handlers included) for
        each wait, which cost about half of a fast run's time. A take on an empty subscription
        and a timer's readiness check are single rcl calls.
        """
        ran = 0
        first = True
        again: set = set()  # subscriptions that gave a message: their queue may hold another
        while ran < max_callbacks:
            round_ran = 0
            more = False
            # After the first round only the subscriptions a message may have reached are polled:
            # those of topics a runner node published to since, and those that just gave one.
            # (Messages from outside the process wait at most until the next step's first round.)
            published, self._published = self._published, set()
            for node in self.nodes:
                feeds = self._feeds.get(node, True)
                for tmr in node.timers:
                    if _call_timer_if_ready(tmr):
                        round_ran += 1
                        more = more or feeds
                for sub in node.subscriptions:
                    if (not first and sub not in again and sub.topic_name not in published
                            and sub.topic_name not in self._always_polled):
                        continue
                    if _take_and_call(sub):
                        again.add(sub)
                        round_ran += 1
                        more = more or feeds
                    else:
                        again.discard(sub)
            ran += round_ran
            first = False
            if round_ran == 0 or not more:
                break
        return ran

    def _watch_publishers(self) -> None:
        """Note the topic of every publication by a runner node (for :meth:`_poll_rounds`)."""
        for node in self.nodes:
            for pub in node.publishers:
                if getattr(pub, "_xsarm_watched", False) or id(pub) in self._unwatchable:
                    continue
                original = pub.publish
                topic = pub.topic_name

                def publish(msg, _original=original, _topic=topic):
                    self._published.add(_topic)
                    return _original(msg)

                try:
                    pub.publish = publish
                    pub._xsarm_watched = True
                except AttributeError:  # a Publisher class without instance attributes (slots)
                    self._unwatchable.add(id(pub))
                    self._always_polled.add(topic)  # its subscribers are polled in every round

    def _pending_requests(self) -> bool:
        return any(not f.done() and id(f) not in self._given_up
                   for node in self.nodes for client in node.clients
                   for f in list(getattr(client, "_pending_requests", {}).values()))

    def _settle_services(self) -> None:
        """Hold the clock while a runner node waits for a service response.

        Requests and responses travel through DDS even within one process, so their delivery takes
        wall time, while the lock-stepped clock would run on meanwhile: how much sim time a call
        took would then depend on the machine's load, and runs would not repeat. A request that has
        no answer after :data:`SERVICE_WAIT_S` of wall time (a server outside this process that
        does not answer) no longer holds the clock; the node's own sim-time time-out then decides.
        """
        deadline = None
        while True:
            pending = [f for node in self.nodes for client in node.clients
                       for f in list(getattr(client, "_pending_requests", {}).values())
                       if not f.done() and id(f) not in self._given_up]
            if not pending:
                return
            now = time.monotonic()
            deadline = deadline or now + SERVICE_WAIT_S
            if now > deadline:
                self._given_up.update(id(f) for f in pending)
                return
            if self._drain_rounds() == 0:
                time.sleep(0.0005)

    # ------------------------------------------------------------------ running
    def run(
        self,
        until: Callable[[], bool] | None = None,
        duration_s: float | None = None,
        wall_timeout_s: float | None = None,
        on_progress: Callable[[float], None] | None = None,
        handle_signals: bool = True,
    ) -> str:
        """Run until ``until()`` is true, ``duration_s`` of (sim or real) time passed, a signal, or
        the wall-clock timeout. Returns the reason: ``'done'``, ``'duration'``, ``'signal'``, ``'timeout'``.
        """
        t0_wall = time.monotonic()
        t0 = self.elapsed_ns()
        old = {}
        if handle_signals:
            def _handler(signum, frame):
                self.stop_requested = True

            for s in (signal.SIGINT, signal.SIGTERM):
                try:
                    old[s] = signal.signal(s, _handler)
                except ValueError:  # not the main thread
                    pass
        last_progress = -1.0
        try:
            while True:
                if self.stop_requested:
                    return "signal"
                if until is not None and until():
                    return "done"
                elapsed = (self.elapsed_ns() - t0) * 1e-9
                if duration_s is not None and elapsed >= duration_s:
                    return "duration"
                if wall_timeout_s is not None and time.monotonic() - t0_wall > wall_timeout_s:
                    return "timeout"
                if on_progress is not None and time.monotonic() - last_progress > 0.2:
                    last_progress = time.monotonic()
                    on_progress(elapsed)
                if self.fast:
                    self.step()
                else:
                    try:
                        self.executor.spin_once(timeout_sec=0.02)
                    except ExternalShutdownException:
                        return "signal"
        finally:
            for s, h in old.items():
                signal.signal(s, h)

    def elapsed_ns(self) -> int:
        if self.fast:
            return self.now_ns
        return time.monotonic_ns()

    def shutdown(self) -> None:
        """Destroy every node (call each node's ``on_shutdown()`` first, while ROS is up)."""
        for node in self.nodes:
            hook = getattr(node, "on_shutdown", None)
            if hook is not None:
                try:
                    hook()
                except Exception as exc:  # keep going: every node must get its chance
                    node.get_logger().error(f"shutdown hook failed: {exc}")
        try:
            if self.fast:
                self.drain()
            else:
                deadline = time.monotonic() + 0.1
                while time.monotonic() < deadline:
                    self.executor.spin_once(timeout_sec=0.01)
        except Exception:
            pass
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.nodes.clear()
        if self._clock_node is not None:
            self._clock_node.destroy_node()
            self._clock_node = None
        self.executor.shutdown()
