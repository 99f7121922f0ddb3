#!/usr/bin/env python3
"""Lookup-by-lookup comparison of two tf2 implementations on a recording's /tf and /tf_static.

Step 1, once per implementation, with the interpreter and ``PYTHONPATH`` that select it:
``python tools/tf2_lookup_compare.py lookups RUN.mcap OUT.json`` replays the recording's
``/tf_static`` and ``/tf`` messages in log order into a ``tf2_ros.Buffer`` (of whichever tf2_ros
imports) and, after every ``/tf`` message, asks the same questions: each frame from ``world`` and from
the arm's base at time zero, at the message's stamp, 13 ms before it (interpolation), 7 ms after it
(the future) and 10.5 s before it (the past, beyond the cache), ``can_transform`` for each, and a
``lookup_transform_full`` across 50 ms through ``world``. Every answer (the transform, or the
exception's class and text) goes into OUT.json.

Step 2: ``python tools/tf2_lookup_compare.py compare A.json B.json`` counts the questions whose
answers agree: same outcome, same stamp and frames, same exception class and message, poses within
``--atol`` (quaternions compared up to sign).

The real tf2 is not part of this project; to compare against it, build ros2/geometry2's tf2,
tf2_py, tf2_msgs (and put tf2_ros_py's sources) somewhere of your own and point PYTHONPATH and
LD_LIBRARY_PATH there for step 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys


def read_tf(path: str):
    """(topic, TFMessage) in log order for /tf and /tf_static of an MCAP file."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message
    from tf2_msgs.msg import TFMessage

    with open(path, "rb") as f:
        reader = make_reader(f)
        for _schema, channel, message in reader.iter_messages(topics=["/tf", "/tf_static"], log_time_order=True):
            yield channel.topic, deserialize_message(message.data, TFMessage)


def answer(fn):
    try:
        out = fn()
    except Exception as e:  # every tf2 exception is an answer to compare
        return {"error": type(e).__name__, "message": str(e)}
    if isinstance(out, bool | int):
        return {"value": bool(out)}
    t, r = out.transform.translation, out.transform.rotation
    return {"stamp": [out.header.stamp.sec, out.header.stamp.nanosec], "frame_id": out.header.frame_id,
            "child_frame_id": out.child_frame_id, "t": [t.x, t.y, t.z], "q": [r.x, r.y, r.z, r.w]}


def lookups(mcap_path: str, out_path: str) -> int:
    import tf2_ros
    from rclpy.time import Time
    from tf2_ros.buffer import Buffer

    buffer = Buffer()
    frames: list[str] = []
    results = []
    n_tf = 0
    for topic, msg in read_tf(mcap_path):
        for tr in msg.transforms:
            for name in (tr.header.frame_id, tr.child_frame_id):
                if name not in frames:
                    frames.append(name)
            if topic == "/tf_static":
                buffer.set_transform_static(tr, "recording")
            else:
                buffer.set_transform(tr, "recording")
        if topic != "/tf" or not msg.transforms:
            continue
        n_tf += 1
        s = msg.transforms[0].header.stamp
        t_ns = s.sec * 1_000_000_000 + s.nanosec
        times = {"zero": 0, "stamp": t_ns, "stamp-13ms": t_ns - 13_000_000, "stamp+7ms": t_ns + 7_000_000,
                 "stamp-10.5s": max(1, t_ns - 10_500_000_000)}
        bases = [f for f in ("world", next((f for f in frames if f.endswith("/base_link")), "world"))]
        for target in dict.fromkeys(bases):
            for source in frames:
                for label, ns in times.items():
                    key = f"{n_tf} {target}<-{source} @{label}"
                    results.append([key, answer(
                        lambda t=target, s=source, n=ns: buffer.lookup_transform(t, s, Time(nanoseconds=n)))])
                    results.append([key + " can", answer(
                        lambda t=target, s=source, n=ns: buffer.can_transform(t, s, Time(nanoseconds=n)))])
        ee = next((f for f in frames if f.endswith("/ee_gripper_link")), None)
        if ee is not None:
            results.append([f"{n_tf} full {ee}@t <- {ee}@t-50ms via world", answer(
                lambda e=ee, n=t_ns: buffer.lookup_transform_full(e, Time(nanoseconds=n), e,
                                                                  Time(nanoseconds=n - 50_000_000), "world"))])
    with open(out_path, "w") as f:
        json.dump({"tf2_ros": tf2_ros.__file__, "tf_messages": n_tf, "frames": frames, "results": results}, f)
    print(f"{len(results)} answers after {n_tf} /tf messages, {len(frames)} frames, tf2_ros from {tf2_ros.__file__}")
    return 0


def random_lookups(seed: int, steps: int, out_path: str) -> int:
    """The same comparison on a synthetic, seeded stream built to reach every branch of tf2: random
    trees with re-parenting and loops, statics, stamps out of order, duplicates, data older than the
    cache, scaled, negated, zero and NaN inputs, clear(), and lookups at every kind of time."""
    import random

    import tf2_ros
    from geometry_msgs.msg import TransformStamped
    from rclpy.duration import Duration
    from rclpy.time import Time
    from tf2_ros.buffer import Buffer

    rng = random.Random(seed)
    buffer = Buffer(cache_time=Duration(seconds=2))
    frames = ["world"] + [f"f{i}" for i in range(7)]
    stamps: list[int] = [1_000_000_000]
    results = []

    def unit_quaternion():
        q = [rng.gauss(0, 1) for _ in range(4)]
        n = math.sqrt(sum(c * c for c in q))
        q = [c / n for c in q]
        r = rng.random()
        if r < 0.05:
            q = [0.0, 0.0, 0.0, 0.0]
        elif r < 0.15:
            q = [c * 1.003 for c in q]
        elif r < 0.2:
            q = [0.0, 0.0, 0.0, rng.choice([1.0, -1.0])]
        return q

    def when() -> int:
        r = rng.random()
        base = rng.choice(stamps)
        if r < 0.15:
            return 0
        if r < 0.45:
            return base
        if r < 0.8:
            return max(1, base + rng.randint(-300_000_000, 300_000_000))
        return max(1, base + rng.choice([-1, 1]) * rng.randint(1_000_000_000, 4_000_000_000))

    for step in range(steps):
        op = rng.random()
        if op < 0.75:
            child = rng.choice(frames[1:])
            i = frames.index(child)
            parent = rng.choice(frames[:i]) if rng.random() < 0.97 else rng.choice(frames)
            r = rng.random()
            if r < 0.7:
                t = stamps[-1] + rng.randint(10_000_000, 120_000_000)
            elif r < 0.85:
                t = max(1, stamps[-1] - rng.randint(0, 300_000_000))
            elif r < 0.95:
                t = rng.choice(stamps)
            else:
                t = max(1, stamps[-1] - rng.randint(2_000_000_000, 5_000_000_000))
            stamps.append(max(stamps[-1], t))
            m = TransformStamped()
            m.header.frame_id = parent if rng.random() < 0.95 else "/" + parent
            m.child_frame_id = child
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
            xyz = [rng.uniform(-1, 1) for _ in range(3)]
            if rng.random() < 0.02:
                xyz[0] = math.nan
            m.transform.translation.x, m.transform.translation.y, m.transform.translation.z = xyz
            q = unit_quaternion()
            m.transform.rotation.x, m.transform.rotation.y, m.transform.rotation.z, m.transform.rotation.w = q
            if rng.random() < 0.08:
                buffer.set_transform_static(m, "fuzz")
            else:
                buffer.set_transform(m, "fuzz")
        elif op < 0.77:
            buffer.clear()
        for _ in range(6):
            target, source = rng.choice(frames + ["ghost"]), rng.choice(frames)
            t1, t2 = when(), when()
            key = f"{step} {target}<-{source} @{t1}"
            results.append([key, answer(lambda a=target, b=source, n=t1: buffer.lookup_transform(
                a, b, Time(nanoseconds=n)))])
            results.append([key + " can", answer(lambda a=target, b=source, n=t1: buffer.can_transform(
                a, b, Time(nanoseconds=n)))])
            fixed = rng.choice(frames)
            results.append([key + f" full @{t2} via {fixed}", answer(
                lambda a=target, b=source, n=t1, m=t2, f=fixed: buffer.lookup_transform_full(
                    a, Time(nanoseconds=n), b, Time(nanoseconds=m), f))])
            results.append([key + " latest", answer(lambda a=target, b=source: _time_answer(
                buffer.get_latest_common_time(a, b)))])
        if step % 25 == 0:
            results.append([f"{step} yaml", {"text": buffer.all_frames_as_yaml()}])
            results.append([f"{step} string", {"text": buffer.all_frames_as_string()}])
    with open(out_path, "w") as f:
        json.dump({"tf2_ros": tf2_ros.__file__, "tf_messages": steps, "frames": frames, "results": results}, f)
    print(f"{len(results)} answers after {steps} random steps, tf2_ros from {tf2_ros.__file__}")
    return 0


class _TimeValue:
    def __init__(self, t):
        self.header = type("H", (), {"stamp": t.to_msg(), "frame_id": "", })()
        self.child_frame_id = ""
        self.transform = type("T", (), {"translation": type("V", (), {"x": 0.0, "y": 0.0, "z": 0.0})(),
                                        "rotation": type("Q", (), {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0})()})()


def _time_answer(t):
    return _TimeValue(t)


def same_pose(a: dict, b: dict, atol: float) -> tuple[bool, float]:
    dt = max(abs(x - y) for x, y in zip(a["t"], b["t"]))
    dot = sum(x * y for x, y in zip(a["q"], b["q"]))
    dq = min(max(abs(x - y) for x, y in zip(a["q"], b["q"])), max(abs(x + y) for x, y in zip(a["q"], b["q"])))
    ok = dt <= atol and dq <= atol and math.isfinite(dot)
    return ok, max(dt, dq)


def compare(a_path: str, b_path: str, atol: float) -> int:
    with open(a_path) as f:
        a = json.load(f)
    with open(b_path) as f:
        b = json.load(f)
    if [k for k, _ in a["results"]] != [k for k, _ in b["results"]]:
        print("the two runs asked different questions (different recordings?)")
        return 2
    counts = {"same transform": 0, "same error": 0, "same bool": 0, "same text": 0, "different": 0}
    worst = 0.0
    shown = 0
    for (key, x), (_, y) in zip(a["results"], b["results"]):
        if "t" in x and "t" in y and x["stamp"] == y["stamp"] and x["frame_id"] == y["frame_id"] \
                and x["child_frame_id"] == y["child_frame_id"]:
            ok, err = same_pose(x, y, atol)
            worst = max(worst, err)
            kind = "same transform" if ok else "different"
        elif "error" in x and x == y:
            kind = "same error"
        elif ("value" in x or "text" in x) and x == y:
            kind = "same bool" if "value" in x else "same text"
        else:
            kind = "different"
        counts[kind] += 1
        if kind == "different" and shown < 10:
            print(f"DIFFERENT {key}:\n  {a_path}: {x}\n  {b_path}: {y}")
            shown += 1
    total = len(a["results"])
    print(f"{total} questions after {a['tf_messages']} /tf messages over {len(a['frames'])} frames: "
          + ", ".join(f"{v} {k}" for k, v in counts.items())
          + f"; largest pose difference {worst:.3g} (translation in m, quaternion components)")
    return 0 if counts["different"] == 0 else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("lookups", help="replay a recording into tf2_ros.Buffer and write every answer")
    p.add_argument("mcap")
    p.add_argument("out")
    r = sub.add_parser("random", help="the same on a seeded synthetic stream (every branch of tf2)")
    r.add_argument("seed", type=int)
    r.add_argument("out")
    r.add_argument("--steps", type=int, default=2000)
    c = sub.add_parser("compare", help="compare two answer files")
    c.add_argument("a")
    c.add_argument("b")
    c.add_argument("--atol", type=float, default=1e-12)
    args = ap.parse_args(argv)
    if args.cmd == "lookups":
        return lookups(args.mcap, args.out)
    if args.cmd == "random":
        return random_lookups(args.seed, args.steps, args.out)
    return compare(args.a, args.b, args.atol)


if __name__ == "__main__":
    sys.exit(main())
