"""Record a test node's session on the lock-stepped clock: deterministic bags, fast, for the grader's tests.

The grading session's nodes (the embedded arm in velocity mode with the handout's mode file and no
quantisation, the state publisher at the session's TF rate, the joint-truth publisher, the recorder)
and the test node (:class:`tests.student_nodes.px100_jac_ex.FrameListener`) run in one process on
the runner's simulated clock. After the dance the node leaves the way its ``main`` does: a zero
command (unless it plants ``no_stop_on_exit``), then it is gone, and the arm is recorded 2 s more.

Run as a module, one bag folder per spec::

    python -m tests.student_nodes.lockstep OUT_DIR NAME=PITFALL,PITFALL[@TWIST_TOPIC] ... [--seconds S]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

#: How long a node runs [s]: its 9 s dance and 1.5 s of zeros (or of turning, with no_stop_on_exit).
NODE_SECONDS = 10.5


def record(out: Path, pitfalls: list[str], seconds: float = NODE_SECONDS, twist_topic: str | None = None) -> Path:
    import rclpy
    from sensor_msgs.msg import JointState

    from tests.student_nodes.px100_jac_ex import FrameListener
    from xsarm_twist.core import contract
    from xsarm_twist.resources import data_path
    from xsarm_twist.ros.arm_node import ArmSimNode
    from xsarm_twist.ros.grade_session import GRADE_PROFILE, GRADE_TF_RATE_HZ, WATCH_AFTER_S, GradeWatchNode
    from xsarm_twist.ros.recorder import RecorderNode, default_topics
    from xsarm_twist.ros.runner import Runner
    from xsarm_twist.ros.state_publisher import StatePublisherNode

    out.mkdir(parents=True, exist_ok=True)
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    runner = Runner(fast=True, context=ctx)
    try:
        kw = runner.node_kwargs
        arm = runner.add(ArmSimNode(namespace="px100", **kw(profile=GRADE_PROFILE, quantize=0,
                                                              mode_configs=str(data_path("config", "modes_velocity.yaml")))))
        runner.add(StatePublisherNode(namespace="px100", **kw(publish_frequency=GRADE_TF_RATE_HZ)))
        runner.add(GradeWatchNode(arm, **kw()))
        topics = default_topics()
        topics[contract.resolve_topic(contract.SIM_JOINT_TRUTH, "/px100")] = JointState
        recorder = runner.add(RecorderNode(str(out / "run.mcap"), topics, metadata={"pitfalls": ",".join(pitfalls)},
                                           **kw()))
        runner.run(duration_s=0.5, handle_signals=False)
        node = runner.add(FrameListener(pitfalls=pitfalls, twist_topic=twist_topic, **kw()))
        runner.run(duration_s=seconds, handle_signals=False)
        node.stop()
        runner.run(duration_s=0.02, handle_signals=False)
        runner.nodes.remove(node)
        runner.executor.remove_node(node)
        node.destroy_node()
        runner.run(duration_s=WATCH_AFTER_S, handle_signals=False)
        recorder.close()
    finally:
        runner.shutdown()
        if ctx.ok():
            rclpy.shutdown(context=ctx)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("out")
    p.add_argument("specs", nargs="+", help="NAME=PITFALL,PITFALL[@TWIST_TOPIC] (NAME= for none)")
    p.add_argument("--seconds", type=float, default=NODE_SECONDS)
    a = p.parse_args(argv)
    for spec in a.specs:
        name, _, rest = spec.partition("=")
        planted, _, topic = rest.partition("@")
        record(Path(a.out) / name, [x for x in planted.split(",") if x], a.seconds, topic or None)
        print(f"recorded {name}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
