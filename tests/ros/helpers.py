"""Shared pieces for ROS tests: a fast runner with the embedded arm, and a probe node."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.node import Node

from xsarm_twist.ros.runner import Runner


@contextlib.contextmanager
def ros_context():
    """An rclpy context of its own for one test, always shut down."""
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    try:
        yield ctx
    finally:
        if ctx.ok():
            rclpy.shutdown(context=ctx)


@contextlib.contextmanager
def fast_runner(ctx):
    runner = Runner(fast=True, context=ctx)
    try:
        yield runner
    finally:
        runner.shutdown()


def run_sim_until(runner: Runner, predicate, sim_s: float, wall_s: float = 30.0) -> bool:
    """Step a fast runner until predicate() or sim_s of sim time; True if the predicate held."""
    t_end = runner.now_ns + int(sim_s * 1e9)
    deadline = time.monotonic() + wall_s
    while runner.now_ns < t_end and time.monotonic() < deadline:
        if predicate():
            return True
        runner.step()
    return bool(predicate())


def call_service(runner: Runner, client, request, sim_s: float = 2.0):
    assert run_sim_until(runner, client.service_is_ready, sim_s), f"service {client.srv_name} not ready"
    future = client.call_async(request)
    assert run_sim_until(runner, future.done, sim_s), f"service {client.srv_name} did not answer"
    return future.result()


class Probe(Node):
    """Collects every message of the topics it is asked to watch."""

    def __init__(self, name="probe", **kwargs):
        super().__init__(name, **kwargs)
        self.received: dict[str, list] = {}

    def watch(self, msg_type, topic, qos=10):
        self.received.setdefault(topic, [])
        self.create_subscription(msg_type, topic, lambda m, t=topic: self.received[t].append(m), qos)


@contextlib.contextmanager
def process(cmd: list[str], env_extra: dict | None = None):
    """Start a process in its own group and always end it (and its children) by its id."""
    env = dict(os.environ)
    env.update(env_extra or {})
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)


@contextlib.contextmanager
def spinning_nodes(ctx, nodes):
    """Spin the given nodes in one background thread (real time) until the block ends; then
    remove and destroy them."""
    import threading

    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ctx)
    for n in nodes:
        ex.add_node(n)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.01)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    try:
        yield nodes
    finally:
        stop.set()
        th.join(timeout=5)
        for n in nodes:
            ex.remove_node(n)
            n.destroy_node()


@contextlib.contextmanager
def spinning(ctx, name: str):
    """A node of the test's own, spun in a background thread (real time) until the block ends."""
    with spinning_nodes(ctx, [rclpy.create_node(name, context=ctx)]) as (node,):
        yield node


def local_dds_env() -> dict:
    """Environment for a process of a test: loopback discovery, the test run's domain."""
    return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": os.environ["ROS_DOMAIN_ID"]}


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "xsarm_twist.cli", *args]


#: ROS arguments for a real-time commander in a test whose subject is not the joint states' age: a
#: two-core CI machine can starve the simulator's process for more than the default 0.2 s, which the
#: commander rightly takes for a dead driver and ends the dance for. The stale rule itself is tested
#: with its default (tests/ros/test_dance_node.py, tests/core/dance/test_session.py).
TOLERANT_STALE_ARGS = ("--ros-args", "-p", "stale_timeout_s:=0.5")
