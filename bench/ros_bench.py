"""ROS-side benchmarks: monitor cost per pose sample, end-to-end latency, simulator real-time factor.

Every figure is measured in this run on this machine; nothing is a timed assertion.
"""

from __future__ import annotations

import os
import subprocess
import sys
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


#: The pose the benchmarks feed the monitor: a motion-capture body on the gripper, a frame of its own
#: (an edge world -> px100/ee_gripper_link into the arm's URDF tree is another publisher's, refused).
POSE_FRAME = "mocap/px100_ee"


def monitor_cost(n: int = 3000) -> dict:
    """Per pose sample, without DDS: the core comparison alone, and the monitor's TF-graph path."""
    from xsarm_twist.core.comparison import TwistComparator
    from xsarm_twist.core.kinematics import fk_space
    from xsarm_twist.core.lie import quaternion_xyzw_from_rotation
    from xsarm_twist.core.model import px100_model
    from xsarm_twist.core.tf_graph import TfGraph, TransformItem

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


def monitor_wake_penalty(n: int = 300) -> dict:
    """The monitor's callbacks, no DDS: TF arrival → /vel_err published, back to back against with
    a 10 ms idle gap before each sample (what 100 Hz looks like to the CPU). On a VM the same work
    takes several times longer right after an idle gap (caches, clock and vCPU wake-up); this puts
    a number on it beside the end-to-end figures."""
    import rclpy
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage

    from xsarm_twist.core.kinematics import fk_space
    from xsarm_twist.core.model import px100_model
    from xsarm_twist.ros.conversions import ns_to_stamp, transform_stamped
    from xsarm_twist.ros.monitor_node import TwistMonitorNode

    model = px100_model()
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    node = TwistMonitorNode(context=ctx, parameter_overrides=[Parameter("measure_latency", value=True),
                                                             Parameter("ee_frame", value=POSE_FRAME)])
    out = {}
    try:
        k = 0
        for label, gap in (("back_to_back", 0.0), ("after_10ms_idle", 0.01)):
            node.latency_log.clear()
            for _ in range(n):
                q, _ = _trajectory(k * 0.01)
                stamp = 1_000_000_000 + k * 10_000_000
                js = JointState(name=ARM, position=q.tolist())
                js.header.stamp = ns_to_stamp(stamp)
                node._on_joint_state(js)
                node._on_tf(TFMessage(transforms=[transform_stamped("world", POSE_FRAME, stamp,
                                                                    fk_space(model, q))]))
                k += 1
                if gap:
                    time.sleep(gap)
            lat = np.array(node.latency_log, dtype=float)[:, 0] * 1e-3
            out[label] = {"p50_us": float(np.percentile(lat, 50)), "p99_us": float(np.percentile(lat, 99))}
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    out["idle_penalty_p50"] = out["after_10ms_idle"]["p50_us"] / out["back_to_back"]["p50_us"]
    return out


def latency(rate_hz: float, seconds: float) -> dict:
    """TF arrival → ``/vel_err`` published (and → every output published), inside the monitor,
    with a feeder process publishing joint states and TF in real time at ``rate_hz``; plus the DDS
    transport delay (feeder publish → monitor callback), all from the monitor's own log.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from xsarm_twist.ros.monitor_node import TwistMonitorNode

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    node = TwistMonitorNode(context=ctx, parameter_overrides=[Parameter("measure_latency", value=True),
                                                             Parameter("ee_frame", value=POSE_FRAME)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    feeder = subprocess.Popen([sys.executable, os.path.join(os.path.dirname(__file__), "feeder.py"), str(rate_hz),
                               str(seconds)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    try:
        deadline = time.monotonic() + seconds + 30
        while feeder.poll() is None and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        for _ in range(50):
            ex.spin_once(timeout_sec=0.005)
    finally:
        if feeder.poll() is None:
            feeder.kill()
        feeder.wait(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    log = np.array(node.latency_log, dtype=float) * 1e-6
    out = {"rate_hz": rate_hz, "sent": int(seconds * rate_hz), "received": int(len(log))}
    if len(log):
        vel_err, every, transport = log[:, 0], log[:, 1], log[:, 2]
        out.update({
            "p50_ms": float(np.percentile(vel_err, 50)), "p99_ms": float(np.percentile(vel_err, 99)),
            "max_ms": float(vel_err.max()),
            "all_outputs_p50_ms": float(np.percentile(every, 50)),
            "all_outputs_p99_ms": float(np.percentile(every, 99)),
            "transport_p50_ms": float(np.percentile(transport, 50)),
            "transport_p99_ms": float(np.percentile(transport, 99)),
        })
    return out


def simulator_rtf(sim_s: float = 10.0, repeats: int = 5) -> dict:
    """Arm node + state publisher at 100 Hz (TF every joint state) on the lock-stepped clock."""
    import rclpy

    from xsarm_twist.ros.arm_node import ArmSimNode
    from xsarm_twist.ros.runner import Runner
    from xsarm_twist.ros.state_publisher import StatePublisherNode

    walls = []
    for _ in range(repeats):
        ctx = rclpy.Context()
        rclpy.init(args=[], context=ctx)
        runner = Runner(fast=True, context=ctx)
        try:
            runner.add(ArmSimNode(namespace="px100", **runner.node_kwargs(profile="hardware")))
            runner.add(StatePublisherNode(namespace="px100", **runner.node_kwargs(publish_frequency=100.0)))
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
    print("  monitor wake-up penalty ...", file=sys.stderr, flush=True)
    out["monitor_wake"] = monitor_wake_penalty()
    for rate, secs in ((100.0, 5.0), (1000.0, 3.0)):
        print(f"  end-to-end latency at {rate:g} Hz ...", file=sys.stderr, flush=True)
        out[f"latency_{int(rate)}hz"] = latency(rate, secs)
    return out


if __name__ == "__main__":
    import json

    print(json.dumps(run(), indent=2))
