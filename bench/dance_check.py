"""The dance pre-flight check's own speed: ``check_dance_on_arm`` of each shipped dance.

What the demo pays before the arm moves (its preflight, and the commander node again from the
arm's measured start): the check of a dance from the sleep pose through xs_sdk's 300 ms time
profile with goal truncation (so the prediction and its untruncated variant). Each checkout is
timed in a fresh process (one warm-up check, then ``repeats`` timed ones per dance), in CPU time
(``time.process_time``, less sensitive to a loaded machine than wall time) and wall time; the
best of all runs is reported. Every run also prints a digest of the verdict (accepted, the
closest straight-arm approach, the refusal message, every array of the prediction and its
variants, the twist ticks' commands), so two checkouts can be compared for identical results.

Run alone, before/after side by side (the processes alternate, so a change in load hits both):

    python bench/dance_check.py [--repeats N] [--rounds R] [--before REV_OR_DIR]

``--long`` instead checks the longest, fastest legal twist dance once (the shipped circle with
58 turns at 1 kHz: 600 s, 600 000 ticks) and reports its CPU and wall time and the process's
peak resident memory (:func:`run_long`; ``make bench`` includes it).

``--before`` is a git revision of this repository (exported to a temporary folder with
``git archive``) or a folder that holds an ``xsarm_twist`` package; the report then gives the
speed-up per dance and says whether the digests agree.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DANCES = ("handout", "wave", "figure_eight", "circle")

_WORKER = r"""
import hashlib, json, sys, time
import numpy as np
from xsarm_twist.core.dance import check_dance_on_arm, default_servo, load_dance
from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
from xsarm_twist.resources import data_path

repeats = int(sys.argv[1])
model = px100_model()
out = {}
for name in sys.argv[2:]:
    dance = load_dance(data_path("dances", name + ".yaml"), joint_names=model.joint_names)
    def check():
        return check_dance_on_arm(dance, model, SLEEP_POSITIONS, servo=default_servo())
    verdict = check()  # warm-up (imports, caches)
    cpu, wall = [], []
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        check()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    h = hashlib.sha256()
    a = verdict.closest_straight_arm
    h.update(repr((verdict.accepted, a.distance, a.t, a.segment_index, verdict.message)).encode())
    for p in (verdict.prediction, *verdict.prediction.variants):
        for arr in (p.t, p.q, p.qdot, p.qdot_cmd, p.segment):
            h.update(np.ascontiguousarray(arr).tobytes())
        for tick in p.twist_ticks:
            h.update(np.ascontiguousarray(tick.qdot).tobytes())
    out[name] = {"cpu_s": cpu, "wall_s": wall, "digest": h.hexdigest()[:16],
                 "samples": int(len(verdict.prediction.t)), "accepted": verdict.accepted}
print(json.dumps(out))
"""


_LONG_WORKER = r"""
import json, resource, sys, time
from xsarm_twist.core.dance import check_dance_on_arm, default_servo, parse_dance
from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
from xsarm_twist.core.safe_yaml import load_yaml
from xsarm_twist.resources import data_path

duration, rate = float(sys.argv[1]), int(sys.argv[2])
mapping = load_yaml(data_path("dances", "circle.yaml").read_text())
mapping["rate_hz"] = rate
seg = mapping["segments"][2]  # the circle; the other segments last 10 s
seg["duration"] = duration - 10.0
# whole turns of 10 s after a 1 s ramp (and a 1 s ramp down), the rest held: back where it began
seg["twist"]["path"]["circle"]["turns"] = float(max(1.0, (duration - 10.0 - 2.0) // 10.0))  # >= 22 s
model = px100_model()
dance = parse_dance(mapping, joint_names=model.joint_names)
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
c0, w0 = time.process_time(), time.perf_counter()
verdict = check_dance_on_arm(dance, model, SLEEP_POSITIONS, servo=default_servo())
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
print(json.dumps({"duration_s": dance.duration, "rate_hz": rate, "cpu_s": cpu, "wall_s": wall,
                  "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                  "rss_before_check_mb": rss0 / 1024.0, "accepted": verdict.accepted,
                  "samples": int(len(verdict.prediction.t)),
                  "twist_ticks": len(verdict.prediction.twist_ticks)}))
"""


def run_long(duration_s: float = 600.0, rate_hz: int = 1000) -> dict:
    """The check of a long twist dance (the shipped circle lasting ``duration_s`` with as many
    whole turns as fit, at ``rate_hz``; the default, 600 s at 1 kHz with 58 turns, is the longest
    and fastest a dance may be) in a fresh process: CPU and wall time [s] and the process's peak
    resident memory [MB]."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    proc = subprocess.run([sys.executable, "-c", _LONG_WORKER, repr(float(duration_s)), str(rate_hz)], env=env,
                          cwd=tempfile.gettempdir(), capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"the long-dance check failed:\n{proc.stderr}")
    return json.loads(proc.stdout)


def _checkout(before: str) -> tuple[str, tempfile.TemporaryDirectory | None]:
    """A folder holding the ``xsarm_twist`` of ``before`` (a folder, or a git revision exported)."""
    if Path(before, "xsarm_twist").is_dir():
        return str(Path(before).resolve()), None
    tmp = tempfile.TemporaryDirectory(prefix="dance_check_")
    archive = Path(tmp.name, "src.tar")
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), before], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(tmp.name)  # our own repository's files
    return tmp.name, tmp


def _one(pythonpath: str, repeats: int, dances: tuple[str, ...]) -> dict:
    env = dict(os.environ, PYTHONPATH=pythonpath)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        env.setdefault(var, "1")
    proc = subprocess.run([sys.executable, "-c", _WORKER, str(repeats), *dances], env=env, cwd=tempfile.gettempdir(),
                          capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"the timing process for {pythonpath} failed:\n{proc.stderr}")
    return json.loads(proc.stdout)


def run(repeats: int = 5, rounds: int = 1, before: str | None = None, dances: tuple[str, ...] = DANCES) -> dict:
    """Best CPU and wall time per dance of this checkout (and of ``before``, with the ratios)."""
    sides = {"after": (str(ROOT), None)}
    if before is not None:
        sides = {"before": _checkout(before), **sides}
    try:
        runs: dict[str, list[dict]] = {side: [] for side in sides}
        for _ in range(rounds):
            for side, (path, _tmp) in sides.items():
                runs[side].append(_one(path, repeats, dances))
    finally:
        for _path, tmp in sides.values():
            if tmp is not None:
                tmp.cleanup()
    out: dict = {"repeats": repeats, "rounds": rounds, "dances": {}}
    for name in dances:
        row: dict = {}
        for side, results in runs.items():
            row[side] = {"cpu_s_best": min(min(r[name]["cpu_s"]) for r in results),
                         "wall_s_best": min(min(r[name]["wall_s"]) for r in results),
                         "digest": results[0][name]["digest"], "samples": results[0][name]["samples"]}
        if "before" in row:
            row["speedup_cpu"] = row["before"]["cpu_s_best"] / row["after"]["cpu_s_best"]
            row["speedup_wall"] = row["before"]["wall_s_best"] / row["after"]["wall_s_best"]
            row["identical"] = row["before"]["digest"] == row["after"]["digest"]
        out["dances"][name] = row
    if before is not None:
        out["before"] = before
    return out


def table(result: dict) -> str:
    """A readable table of :func:`run`'s result."""
    lines = []
    for name, row in result["dances"].items():
        a = row["after"]
        text = f"{name:<13} {a['cpu_s_best'] * 1e3:7.1f} ms CPU, {a['wall_s_best'] * 1e3:7.1f} ms wall"
        if "before" in row:
            b = row["before"]
            text = (f"{name:<13} before {b['cpu_s_best'] * 1e3:7.1f} ms, after {a['cpu_s_best'] * 1e3:6.1f} ms CPU: "
                    f"{row['speedup_cpu']:4.1f}x (wall {b['wall_s_best'] * 1e3:.0f} -> {a['wall_s_best'] * 1e3:.0f} ms, "
                    f"{row['speedup_wall']:.1f}x); results {'identical' if row['identical'] else 'DIFFER'}")
        lines.append(text)
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5, help="timed checks per dance and process (default 5)")
    p.add_argument("--rounds", type=int, default=2, help="processes per checkout, alternating (default 2)")
    p.add_argument("--before", default=None, help="a git revision or a folder with xsarm_twist to compare with")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--long", action="store_true",
                   help="instead: check a 600 s twist dance at 1 kHz once (time and peak memory)")
    args = p.parse_args(argv)
    if args.repeats < 1 or args.rounds < 1:
        p.error("--repeats and --rounds must be at least 1")
    if args.long:
        print(json.dumps(run_long(), indent=2))
        return 0
    result = run(args.repeats, args.rounds, args.before)
    print(json.dumps(result, indent=2) if args.json else table(result))
    same = all(row.get("identical", True) for row in result["dances"].values())
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
