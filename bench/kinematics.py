"""Kinematics benchmarks: ours vs Pinocchio vs modern_robotics, measured side by side in one run.

Per call (best of N with timeit): FK, space Jacobian, FK + J_s, one streaming estimator step
(log of the relative pose of two samples, divided by dt). Batches of 100 000: FK + J_s for 100 000
configurations (ours vectorised vs a Python loop over Pinocchio) and relative-pose logs per second.

Use from a runner::

    import kinematics  # with bench/ on sys.path
    results = kinematics.run()

or standalone (one thread; prints a table and writes bench/results_kinematics.json)::

    python bench/kinematics.py [--quick]

numpy is imported inside the functions so that the standalone entry can pin BLAS/OpenMP to one
thread before numpy loads.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import timeit
from pathlib import Path

HERE = Path(__file__).resolve().parent
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")


def _interleaved_best_us(fns: dict, number: int, repeat: int) -> dict:
    """Best-of-``repeat`` µs per call for several functions, timed in turns.

    Alternating the contenders inside each repeat exposes them to the same machine state, so a
    burst of background load cannot favour one of them.
    """
    timers = {k: timeit.Timer(f) for k, f in fns.items()}
    best = dict.fromkeys(fns, float("inf"))
    for _ in range(repeat):
        for k, t in timers.items():
            best[k] = min(best[k], t.timeit(number) / number * 1e6)
    return best


def _best_s(fn, repeat: int) -> float:
    return min(timeit.Timer(fn).repeat(repeat=repeat, number=1))


def _import_xsarm():
    try:
        import xsarm_twist  # noqa: F401
    except ImportError:  # running from a checkout without an install
        sys.path.insert(0, str(HERE.parent))


def run(n_batch: int = 100_000, quick: bool = False) -> dict:
    """Measure and return the results as a JSON-ready dict.

    Args:
        n_batch: Batch size for the vectorised measurements.
        quick: Fewer repeats (for smoke tests); numbers are noisier.

    Returns:
        ``{"per_call_us": {...}, "batch": {...}, "ratios": {...}, "machine": {...}}``. Missing
        references (Pinocchio or modern_robotics not installed) are reported as None.
    """
    _import_xsarm()
    import numpy as np

    from xsarm_twist.core import kinematics as kin
    from xsarm_twist.core.estimators import TwistEstimator, estimate_twists, log_pairs
    from xsarm_twist.core.model import px100_model
    from xsarm_twist.resources import data_path

    number, repeat = (2_000, 3) if quick else (10_000, 40)  # many short repeats: a noisy neighbour hits few
    batch_repeat = 2 if quick else 10  # the VM is noisy: 21–40 ms for the same 100 000-batch
    model = px100_model()
    rng = np.random.default_rng(0)
    q = rng.uniform(model.lower, model.upper)
    Q = rng.uniform(model.lower, model.upper, size=(n_batch, model.n))

    # consecutive poses of a smooth motion at 100 Hz: realistic (small) relative rotations
    t = np.arange(n_batch + 1) * 0.01
    Qt = 0.5 * np.sin(2 * np.pi * 0.7 * t[:, None] + np.arange(4)) + [0.0, -0.4, 0.5, 0.3]
    Tt = kin.fk_space(model, Qt)
    Ta, Tb = Tt[:-1], Tt[1:]

    est = TwistEstimator("log_midpoint")
    poses = [Tt[0], Tt[1]]
    clock = [0.0]

    def step():
        clock[0] += 0.01
        return est.push(clock[0], poses[int(clock[0] * 100) & 1])

    # per-call contenders: {quantity: {implementation: fn}}, timed interleaved per quantity
    calls: dict[str, dict] = {
        "fk": {"ours": lambda: kin.fk_space(model, q)},
        "jacobian_space": {"ours": lambda: kin.jacobian_space(model, q)},
        "fk_and_jacobian": {"ours": lambda: kin.fk_and_jacobian_space(model, q)},
        "estimator_step": {"ours": step},
    }
    slow: dict[str, dict] = {  # 100× slower: fewer calls per repeat
        "fk": {"ours_poe": lambda: kin.fk_space_poe(model, q)},
        "jacobian_space": {"ours_poe": lambda: kin.jacobian_space_poe(model, q)},
        "estimator_step": {},
    }

    batch: dict[str, dict[str, float | None] | int] = {"n": n_batch}
    t_ours = _best_s(lambda: kin.fk_and_jacobian_space(model, Q), batch_repeat)
    batch["fk_jacobian_per_s"] = {"ours_vectorised": n_batch / t_ours}
    t_logs = _best_s(lambda: log_pairs(Ta, Tb), batch_repeat)
    batch["log_pairs_per_s"] = {"ours_vectorised": n_batch / t_logs}
    t_est = _best_s(lambda: estimate_twists(t, Tt), batch_repeat)  # + validation, stamps, dt
    batch["estimate_twists_samples_per_s"] = {"ours_vectorised": (n_batch + 1) / t_est}

    # ---------------------------------------------------------------- Pinocchio
    try:
        import pinocchio as pin
    except ImportError:
        pin = None
    if pin is not None:
        pm = pin.buildModelFromUrdf(str(data_path("urdf", "px100.urdf")))
        pd = pm.createData()
        fid = pm.getFrameId(model.ee_frame)
        idx = [pm.joints[pm.getJointId(n)].idx_q for n in model.joint_names]
        qp = pin.neutral(pm)
        qp[idx] = q
        WORLD = pin.ReferenceFrame.WORLD

        def pin_fk():
            pin.forwardKinematics(pm, pd, qp)
            return pin.updateFramePlacement(pm, pd, fid)

        def pin_fk_jac():
            J = pin.computeFrameJacobian(pm, pd, qp, fid, WORLD)
            return pin.updateFramePlacement(pm, pd, fid).homogeneous, J

        calls["fk"]["pinocchio"] = pin_fk
        calls["jacobian_space"]["pinocchio"] = lambda: pin.computeFrameJacobian(pm, pd, qp, fid, WORLD)
        calls["fk_and_jacobian"]["pinocchio"] = pin_fk_jac
        A, B = pin.SE3(Tt[0]), pin.SE3(Tt[1])
        calls["estimator_step"]["pinocchio_log6"] = lambda: pin.log6(B * A.inverse()).vector / 0.01

        Qp = np.tile(pin.neutral(pm), (n_batch, 1))
        Qp[:, idx] = Q
        rows = list(Qp)

        def pin_loop():
            for qq in rows:
                J = pin.computeFrameJacobian(pm, pd, qq, fid, WORLD)
                T = pin.updateFramePlacement(pm, pd, fid).homogeneous
            return T, J

        batch["fk_jacobian_per_s"]["pinocchio_loop"] = n_batch / _best_s(pin_loop, max(1, batch_repeat // 2))
        n_log = min(n_batch, 20_000)
        se3a = [pin.SE3(x) for x in Ta[:n_log]]
        se3b = [pin.SE3(x) for x in Tb[:n_log]]

        def pin_log_loop():
            for a, b in zip(se3a, se3b):
                v = pin.log6(b * a.inverse()).vector
            return v

        batch["log_pairs_per_s"]["pinocchio_loop_se3_objects"] = n_log / _best_s(pin_log_loop, batch_repeat)
    else:
        batch["fk_jacobian_per_s"]["pinocchio_loop"] = None

    # ---------------------------------------------------------------- modern_robotics
    try:
        import modern_robotics as mr
    except ImportError:
        mr = None
    if mr is not None:
        M, S = np.array(model.M_base_ee), np.array(model.S_space)
        T0, T1 = Tt[0], Tt[1]
        slow["fk"]["modern_robotics"] = lambda: mr.FKinSpace(M, S, q)
        slow["jacobian_space"]["modern_robotics"] = lambda: mr.JacobianSpace(S, q)
        slow["estimator_step"]["modern_robotics_log6"] = lambda: mr.se3ToVec(mr.MatrixLog6(T1 @ mr.TransInv(T0))) / 0.01

    per: dict[str, dict[str, float | None]] = {}
    for key, fns in calls.items():
        per[key] = _interleaved_best_us(fns, number, repeat)
    for key, fns in slow.items():
        per[key].update(_interleaved_best_us(fns, max(50, number // 100), max(3, repeat // 3)))
    for key, impl in (
        ("fk", "pinocchio"), ("jacobian_space", "pinocchio"), ("fk_and_jacobian", "pinocchio"),
        ("estimator_step", "pinocchio_log6"), ("fk", "modern_robotics"), ("jacobian_space", "modern_robotics"),
        ("estimator_step", "modern_robotics_log6"),
    ):  # fmt: skip
        per[key].setdefault(impl, None)  # reference not installed

    pin_j = per["jacobian_space"].get("pinocchio")
    pin_loop_rate = batch["fk_jacobian_per_s"].get("pinocchio_loop")
    ratios = {
        "jacobian_per_call_vs_pinocchio": None if not pin_j else per["jacobian_space"]["ours"] / pin_j,
        "batch_fk_jacobian_vs_pinocchio_loop": (
            None if not pin_loop_rate else batch["fk_jacobian_per_s"]["ours_vectorised"] / pin_loop_rate
        ),
        "batch_log_pairs_per_s": batch["log_pairs_per_s"]["ours_vectorised"],
    }
    return {
        "per_call_us": per,
        "batch": batch,
        "ratios": ratios,
        "machine": {
            "python": platform.python_version(),
            "numpy": np.__version__,
            "pinocchio": getattr(pin, "__version__", None),
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
            "threads": {v: os.environ.get(v) for v in THREAD_VARS},
        },
        "settings": {"number": number, "repeat": repeat, "batch_repeat": batch_repeat, "quick": quick},
    }


def format_table(res: dict) -> str:
    """Return a readable table of :func:`run`'s results."""

    def f(x, unit=""):
        return "      n/a" if x is None else f"{x:9.2f}{unit}"

    lines = ["per call [µs]            ours  ours_poe  pinocchio  modern_robotics"]
    for key in ("fk", "jacobian_space", "fk_and_jacobian"):
        r = res["per_call_us"][key]
        lines.append(
            f"  {key:<18}{f(r['ours'])} {f(r.get('ours_poe'))} {f(r.get('pinocchio'))}  {f(r.get('modern_robotics'))}"
        )
    r = res["per_call_us"]["estimator_step"]
    lines.append(
        f"  {'estimator_step':<18}{f(r['ours'])} {'':>9} {f(r.get('pinocchio_log6'))}  {f(r.get('modern_robotics_log6'))}"
        "   (log_midpoint push / log6 of T_b T_a⁻¹)"
    )
    b = res["batch"]
    lines += [
        f"batch of {b['n']}  [M per s]",
        f"  FK + J_s   ours vectorised {b['fk_jacobian_per_s']['ours_vectorised'] / 1e6:7.2f}"
        f"   Pinocchio Python loop {_m(b['fk_jacobian_per_s'].get('pinocchio_loop'))}",
        f"  log pairs  ours vectorised {b['log_pairs_per_s']['ours_vectorised'] / 1e6:7.2f}"
        f"   Pinocchio loop (SE3 objects) {_m(b['log_pairs_per_s'].get('pinocchio_loop_se3_objects'))}",
        f"  estimate_twists (validate + log_midpoint) {b['estimate_twists_samples_per_s']['ours_vectorised'] / 1e6:7.2f}",
        "ratios",
    ]
    for k, v in res["ratios"].items():
        lines.append(f"  {k:<40} {'n/a' if v is None else f'{v:.3g}'}")
    return "\n".join(lines)


def _m(x) -> str:
    return "    n/a" if x is None else f"{x / 1e6:7.2f}"


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (noisier)")
    parser.add_argument("--out", default=str(HERE / "results_kinematics.json"), help="JSON output file")
    args = parser.parse_args(argv)
    res = run(quick=args.quick)
    print(format_table(res))
    Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    for _var in THREAD_VARS:  # before numpy is imported (inside run)
        os.environ.setdefault(_var, "1")
    sys.exit(main())
