"""``xsarm-twist sweep``: each twist estimator's error versus the pose sampling rate, and its order.

Drives the servo model (ideal profile, velocity mode, commands every <= 1 ms) through a smooth
motion of all four joints, samples the end-effector pose at each rate, applies each estimator, and
compares with the exact twist J_s(q(t)) qdot(t) at the estimate's own stamp. Fits the slope of
log RMS error against log dt: about 1 for the classroom forward difference (stamped at the end of
its interval), about 2 for the log and the midpoint-inverse (stamped at the midpoint) and the
central difference. No ROS: a dance played through ROS is a staircase of velocity commands whose
kinks hide the estimators' orders (see xsarm_twist.analysis.sweep).

Examples::

    xsarm-twist sweep
    xsarm-twist sweep --rates 10 30 100 300 --estimators log_midpoint classroom --json
    xsarm-twist sweep --rates 10,30,100,300          # commas work too
    xsarm-twist sweep --out runs/sweep       # also writes sweep.png and sweep.json
"""

from __future__ import annotations

import argparse
import sys

from xsarm_twist.commands.common import bounded_float, output_dir

MAX_SWEEP_S = 60.0
"""Longest accepted sweep motion [s] (samples = duration x rate, up to 10 kHz)."""


def _rates(text: str) -> list[float]:
    """One --rates token: a rate or a comma-separated list of rates [Hz], each in (0, 10000]."""
    import math

    try:
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a rate [Hz] (give them as 10 100 or 10,100)") from None
    if not values or any(not (math.isfinite(v) and 0 < v <= 10000) for v in values):
        raise argparse.ArgumentTypeError(f"rates must be in (0, 10000] Hz, got {text!r}")
    return values


def _estimators(text: str) -> list[str]:
    """One --estimators token: a name or a comma-separated list of names."""
    from xsarm_twist.core.estimators import ESTIMATORS

    names = [x.strip() for x in text.split(",") if x.strip()]
    bad = [n for n in names if n not in ESTIMATORS]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown estimator(s) {bad or text!r}; choose from {','.join(ESTIMATORS)}")
    return names


def _flat(tokens) -> list | None:
    return None if tokens is None else [x for t in tokens for x in t]


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand."""
    p = subparsers.add_parser(
        "sweep",
        help="estimator error vs sampling rate on the servo model, with fitted orders",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    p.add_argument("--rates", type=_rates, nargs="+", action="extend", default=None, metavar="HZ",
                   help="pose sampling rates [Hz], at least two, as 10 100 or 10,100 (default 10 20 50 100 200)")
    p.add_argument("--estimators", type=_estimators, nargs="+", action="extend", default=None, metavar="NAME",
                   help="estimators, as log_midpoint classroom or log_midpoint,classroom "
                        "(default: all of log_midpoint, midpoint_inverse, central, classroom)")
    p.add_argument("--duration", type=bounded_float(0.0, MAX_SWEEP_S, "s"), default=4.0, metavar="S",
                   help=f"length of the motion [s], at most {MAX_SWEEP_S:g} (default 4)")
    p.add_argument("--out", metavar="DIR", type=output_dir, default=None, help="also write DIR/sweep.png and DIR/sweep.json")
    p.add_argument("--json", action="store_true", help="print one JSON object (slopes and the table)")
    p.set_defaults(run=run)
    return p


def format_sweep_table(d: dict) -> str:
    lines = [f"RMS error against the exact twist, {d['duration_s']:g} s smooth motion "
             f"(RMS |w_s| {d['rms_twist_angular']:.3g} rad/s, |v_s| {d['rms_twist_linear']:.3g} m/s)", ""]
    rates = d["rates_hz"]
    head = (f"  {'estimator':<17}" + "".join(f"{f'{r:g} Hz':>22}" for r in rates)
            + f"{'slope':>8}{'ω':>6}{'v':>6}{'expected':>10}")
    lines += [head, f"  {'':<17}" + "".join(f"{'w [rad/s] / v [m/s]':>22}" for _ in rates), "  " + "-" * (len(head) - 2)]
    for name in d["estimators"]:
        rows = {r["rate_hz"]: r for r in d["table"] if r["estimator"] == name}
        cells = "".join(f"{rows[r]['rms_error_angular']:>11.3g}/{rows[r]['rms_error_linear']:<10.3g}" for r in rates)
        exp = d["expected_order"].get(name)
        lines.append(f"  {name:<17}{cells}{d['slopes'][name]:>8.2f}{d['slopes_angular'][name]:>6.2f}"
                     f"{d['slopes_linear'][name]:>6.2f}{exp if exp is not None else '—':>10}")
    lines.append("  slope: least-squares fit of log RMS relative error vs log dt (1 = first order, 2 = second); ω, v: "
                 "the same per part (the report's sweep plot shows these)")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from xsarm_twist.analysis.sweep import DEFAULT_RATES, run_sweep
    from xsarm_twist.core.estimators import ESTIMATORS

    def progress(line: str) -> None:
        print(f"xsarm-twist sweep: {line}", file=sys.stderr, flush=True)

    rates = sorted(set(_flat(args.rates) or DEFAULT_RATES))
    estimators = list(dict.fromkeys(_flat(args.estimators) or ESTIMATORS))
    if len(rates) < 2:
        print(f"xsarm-twist sweep: error: --rates needs at least two rates (different ones) to fit an order, got {rates}",
              file=sys.stderr)
        return 2
    try:
        result = run_sweep(rates, estimators, args.duration, progress=progress)
    except ValueError as exc:
        print(f"xsarm-twist sweep: error: {exc}", file=sys.stderr)
        return 2
    d = result.as_dict()
    if args.out:
        from xsarm_twist.analysis.plots import plot_sweep

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        d["plot"] = str(plot_sweep(d, out / "sweep.png"))
        (out / "sweep.json").write_text(json.dumps(d, indent=2) + "\n")
    if args.json:
        print(json.dumps(d))
    else:
        print(format_sweep_table(d))
        if args.out:
            print(f"\nwrote {Path(args.out) / 'sweep.png'} and {Path(args.out) / 'sweep.json'}")
    return 0
