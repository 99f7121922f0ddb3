"""ROS-side benchmarks: monitor cost per pose sample, end-to-end latency, simulator real-time factor.

Every figure is measured in this run on this machine; nothing is a timed assertion.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))

ARM = ["waist", "shoulder", "elbow", "wrist_angle"]


def _trajectory(t):
    q0 = np.array([0.2, -0.4, 0.5, 0.3])
    a = np.array([0.5, 0.3, 0.4, 0.6])
    w = 2 * np.pi * np.array([0.5, 0.7, 0.9, 0.6])
    return q0 + a * np.sin(w * t), a * w * np.cos(w * t)


def monitor_cost(n: int = 3000) -> dict:
    """Per pose sample, without DDS: the core comparison alone, and the monitor's TF-graph path."""
    from xsarm_twist.core.comparison import TwistComparator
    from xsarm_twist.core.kinematics import fk_space
    from xsarm_twist.core.lie import quaternion_xyzw_from_rotation
    from xsarm_twist.core.model import px100_model
    from xsarm_twist.ros.tf_graph import TfGraph, TransformItem

    model = px100_model()
    dt_ns = 10_000_000
    samples = []
    for k in range(n):
        q, qd = _trajectory(k * 0.01)
        samples.append((1_000_000_000 + k * dt_ns, q, qd, fk_space(model, q)))
    comp = TwistComparator(model)
    t0 = time.perf_counter()
    for stamp, q, _qd, T in samples:
        comp.add_joint_state(stamp, q, None)
        comp.add_pose(stamp, T)
    core_us = (time.perf_counter() - t0) / n * 1e6

    items = [TransformItem("world", "px100/ee_gripper_link", s, tuple(T[:3, 3]),
                           tuple(quaternion_xyzw_from_rotation(T[:3, :3]))) for s, _, _, T in samples]
    comp = TwistComparator(model)
    graph = TfGraph()
    graph.watch("world", "px100/ee_gripper_link", lambda s, T: comp.add_pose(s, T))
    t0 = time.perf_counter()
    for (stamp, q, _qd, _), item in zip(samples, items):
        comp.add_joint_state(stamp, q, None)
        graph.set_transforms([item])
    graph_us = (time.perf_counter() - t0) / n * 1e6
    return {"core_comparison_us": core_us, "tf_graph_and_comparison_us": graph_us, "samples": n}


def latency(rate_hz: float, seconds: float) -> dict:
    """Round trip TF publish → monitor (another process) → /px100/twist/error received, wall clock.

    The feeder publishes the joint state and the TF of each sample; the latency of sample k is the
    time from publishing its TF to receiving the comparison that sample completed.
    """
    import rclpy
    from geometry_msgs.msg import TwistStamped
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage

    from xsarm_twist.core.kinematics import fk_space
    from xsarm_twist.core.model import px100_model
    from xsarm_twist.ros.conversions import ns_to_stamp, stamp_to_ns, transform_stamped
    from xsarm_twist.ros.node_utils import OUTPUT_QOS

    model = px100_model()
    monitor = subprocess.Popen([sys.executable, "-m", "xsarm_twist.cli", "monitor"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, start_new_session=True)
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    node = rclpy.create_node("latency_feeder", context=ctx)
    sent: dict[int, float] = {}
    lat: list[float] = []
    stamps: list[int] = []

    def on_error(msg):
        t_recv = time.perf_counter()
        s = stamp_to_ns(msg.header.stamp)
        k = int(np.searchsorted(stamps, s))  # the sample whose interval ends after the midpoint
        if k < len(stamps) and stamps[k] in sent:
            lat.append(t_recv - sent[stamps[k]])

    node.create_subscription(TwistStamped, "/px100/twist/error", on_error, OUTPUT_QOS)
    js_pub = node.create_publisher(JointState, "/px100/joint_states", 10)
    tf_pub = node.create_publisher(TFMessage, "/tf", 100)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.005)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    try:
        deadline = time.monotonic() + 20
        while (tf_pub.get_subscription_count() == 0 or js_pub.get_subscription_count() == 0) and \
                time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)
        period = 1.0 / rate_hz
        n = int(seconds * rate_hz)
        t_start = time.perf_counter()
        base_ns = time.time_ns()
        for k in range(n):
            target = t_start + k * period
            while time.perf_counter() < target:
                pass
            stamp = base_ns + int(k * period * 1e9)
            q, _ = _trajectory(k * period)
            m = JointState(name=ARM, position=q.tolist())
            m.header.stamp = ns_to_stamp(stamp)
            js_pub.publish(m)
            stamps.append(stamp)
            tf = TFMessage(transforms=[transform_stamped("world", "px100/ee_gripper_link", stamp, fk_space(model, q))])
            sent[stamp] = time.perf_counter()
            tf_pub.publish(tf)
        time.sleep(0.5)
    finally:
        stop.set()
        th.join(timeout=5)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        monitor.terminate()
        try:
            monitor.wait(timeout=5)
        except subprocess.TimeoutExpired:
            monitor.kill()
    arr = np.array(lat) * 1e3
    return {
        "rate_hz": rate_hz,
        "sent": len(stamps),
        "received": int(arr.size),
        "p50_ms": float(np.percentile(arr, 50)) if arr.size else None,
        "p99_ms": float(np.percentile(arr, 99)) if arr.size else None,
        "max_ms": float(arr.max()) if arr.size else None,
    }


def simulator_rtf(sim_s: float = 10.0, repeats: int = 3) -> dict:
    """Arm node + state publisher at 100 Hz (TF every joint state) on the lock-stepped clock."""
    import rclpy
    from rclpy.parameter import Parameter

    from xsarm_twist.ros.arm_node import ArmSimNode
    from xsarm_twist.ros.runner import Runner
    from xsarm_twist.ros.state_publisher import StatePublisherNode

    walls = []
    for _ in range(repeats):
        ctx = rclpy.Context()
        rclpy.init(args=[], context=ctx)
        runner = Runner(fast=True, context=ctx)
        try:
            def kw(runner=runner, **p):
                k = runner.node_kwargs()
                k["parameter_overrides"] += [Parameter(a, value=b) for a, b in p.items()]
                return k

            runner.add(ArmSimNode(namespace="px100", **kw(profile="hardware")))
            runner.add(StatePublisherNode(namespace="px100", **kw(publish_frequency=100.0)))
            runner.run(duration_s=0.2, handle_signals=False)
            t0 = time.perf_counter()
            runner.run(duration_s=sim_s, handle_signals=False)
            walls.append(time.perf_counter() - t0)
        finally:
            runner.shutdown()
            rclpy.shutdown(context=ctx)
    best = min(walls)
    return {"sim_s": sim_s, "wall_s_best": best, "wall_s_all": walls, "real_time_factor": sim_s / best}


def demo_wall(repeats: int = 2) -> dict:
    """Wall time of ``xsarm-twist demo --fast`` (handout dance, hardware profile), start-up included."""
    import tempfile

    walls = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "xsarm_twist.cli", "demo", "--fast", "--no-report", "--json",
                            "--out", d], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            walls.append(time.perf_counter() - t0)
    return {"wall_s_best": min(walls), "wall_s_all": walls}


def run() -> dict:
    out = {}
    print("  monitor cost per pose sample ...", file=sys.stderr, flush=True)
    out["monitor_cost"] = monitor_cost()
    print("  simulator real-time factor ...", file=sys.stderr, flush=True)
    out["simulator"] = simulator_rtf()
    print("  demo --fast wall time ...", file=sys.stderr, flush=True)
    out["demo_fast"] = demo_wall()
    for rate, secs in ((100.0, 5.0), (1000.0, 3.0)):
        print(f"  end-to-end latency at {rate:g} Hz ...", file=sys.stderr, flush=True)
        out[f"latency_{int(rate)}hz"] = latency(rate, secs)
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
