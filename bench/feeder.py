"""Publish joint states and the matching TF of a smooth PX100 motion at a fixed rate, in real time.

``python bench/feeder.py RATE_HZ SECONDS``: stamps are this machine's wall clock at publish time,
so a subscriber on the same machine can measure transport delay. Used by bench/ros_bench.py.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def main(rate_hz: float, seconds: float) -> int:
    import rclpy
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage

    from xsarm_twist.core.kinematics import fk_space
    from xsarm_twist.core.model import px100_model
    from xsarm_twist.ros.conversions import ns_to_stamp, transform_stamped

    model = px100_model()
    rclpy.init(args=[])
    node = rclpy.create_node("bench_feeder")
    js_pub = node.create_publisher(JointState, "/px100/joint_states", 10)
    tf_pub = node.create_publisher(TFMessage, "/tf", 100)
    deadline = time.monotonic() + 20
    while (js_pub.get_subscription_count() == 0 or tf_pub.get_subscription_count() == 0) and time.monotonic() < deadline:
        time.sleep(0.02)
    time.sleep(0.5)
    q0 = np.array([0.2, -0.4, 0.5, 0.3])
    a = np.array([0.5, 0.3, 0.4, 0.6])
    w = 2 * np.pi * np.array([0.5, 0.7, 0.9, 0.6])
    period = 1.0 / rate_hz
    t_start = time.perf_counter()
    for k in range(int(seconds * rate_hz)):
        target = t_start + k * period
        left = target - time.perf_counter()
        if left > 0:
            time.sleep(left)
        q = q0 + a * np.sin(w * k * period)
        stamp = time.time_ns()
        m = JointState(name=["waist", "shoulder", "elbow", "wrist_angle"], position=q.tolist())
        m.header.stamp = ns_to_stamp(stamp)
        js_pub.publish(m)
        tf_pub.publish(TFMessage(transforms=[transform_stamped("world", "mocap/px100_ee", stamp,
                                                                fk_space(model, q))]))
    time.sleep(0.3)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main(float(sys.argv[1]), float(sys.argv[2])))
