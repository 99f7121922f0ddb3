"""``xsarm-twist singularities``: where the PX100 loses mobility, and how close each dance passes.

Draws the Yoshikawa manipulability sqrt(det(J_b^T J_b)) over the shoulder and elbow limits at a
chosen wrist angle as a heat map (DIR/singularities.png), marks the straight-arm singularity
(elbow q3 = -atan2(0.1, 0.035) = -1.2341 rad, where J_s loses rank), and predicts every dance in
dances/ (or the files given) from the sleep pose to report its closest approach to it.

Examples::

    xsarm-twist singularities --out runs/singularities
    xsarm-twist singularities --wrist 0.5 --json
    xsarm-twist singularities --dance my_dance.yaml
"""

from __future__ import annotations

import argparse
import math
import sys

DEFAULT_OUT = "runs/singularities"


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``singularities`` subcommand."""
    from xsarm_twist.commands.common import bounded_int, finite_float, input_file, output_dir

    p = subparsers.add_parser(
        "singularities",
        help="manipulability map over (shoulder, elbow), the singular set, and each dance's closest pass",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    p.add_argument("--out", metavar="DIR", type=output_dir, default=None,
                   help="output folder for singularities.png (default: runs/singularities)")
    p.add_argument("--wrist", type=finite_float, default=0.0, metavar="Q4", help="wrist angle of the map [rad] (default 0)")
    p.add_argument("--grid", type=bounded_int(2, 2001), default=161, metavar="N",
                   help="grid points per axis, 2..2001 (default 161)")
    p.add_argument("--dance", action="append", type=input_file, default=None, metavar="FILE",
                   help="dance file(s) to check (repeatable; default: every dances/*.yaml)")
    p.add_argument("--no-plot", action="store_true", help="numbers only, no PNG")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)
    return p


def compute(wrist: float = 0.0, grid: int = 161, dances=None) -> tuple[dict, object, list]:
    """Return (JSON-ready result, ManipulabilityMap, DancePass list)."""
    from pathlib import Path

    import numpy as np

    from xsarm_twist.analysis.singularities import dance_passes, manipulability_map, singular_elbow_angles
    from xsarm_twist.core.contract import SINGULARITY_THRESHOLD_RAD
    from xsarm_twist.core.kinematics import elbow_singular_angle
    from xsarm_twist.core.model import SLEEP_POSITIONS, px100_model
    from xsarm_twist.resources import data_path

    model = px100_model()
    files = [Path(f) for f in dances] if dances else sorted(data_path("dances").glob("*.yaml"))
    mm = manipulability_map(model, wrist, grid)
    passes = dance_passes(model, files)
    k = np.unravel_index(int(np.argmax(mm.yoshikawa)), mm.yoshikawa.shape)
    result = {
        "robot": model.name,
        "wrist": float(wrist),
        "elbow_singular_angle": elbow_singular_angle(model),
        "elbow_singular_angle_deg": math.degrees(elbow_singular_angle(model)),
        "singular_elbow_angles_in_limits": singular_elbow_angles(model),
        "singular_set": "straight arm: elbow q3 = q3_singular, any waist, shoulder and wrist",
        "grid": {
            "shoulder": [float(mm.shoulder[0]), float(mm.shoulder[-1]), len(mm.shoulder)],
            "elbow": [float(mm.elbow[0]), float(mm.elbow[-1]), len(mm.elbow)],
            "yoshikawa_max": float(mm.yoshikawa.max()),
            "at": {"shoulder": float(mm.shoulder[k[1]]), "elbow": float(mm.elbow[k[0]])},
            "yoshikawa_min": float(mm.yoshikawa.min()),
        },
        "refusal_threshold": SINGULARITY_THRESHOLD_RAD,
        "start_pose": list(SLEEP_POSITIONS),
        "dances": [
            {"name": p.name, "file": p.file, "min_straight_arm_distance": p.min_distance,
             "min_straight_arm_distance_deg": math.degrees(p.min_distance), "t": p.t, "segment": p.segment,
             "q": (p.q + 0.0).tolist(), "min_yoshikawa": p.min_yoshikawa, "t_min_yoshikawa": p.t_min_yoshikawa,
             "within_refusal_threshold": bool(p.min_distance < SINGULARITY_THRESHOLD_RAD),
             "accepted": p.accepted, "violations": list(p.violations)}
            for p in passes
        ],
        "units": {"angles": "rad", "t": "s since the dance started", "yoshikawa": "mixed (rad, m)"},
    }
    return result, mm, passes


def write_plot(out_dir, mm, passes, model=None):
    """Write DIR/singularities.png; return its path."""
    from pathlib import Path

    from xsarm_twist.analysis.plots import plot_singularity_map
    from xsarm_twist.analysis.singularities import singular_elbow_angles
    from xsarm_twist.core.model import px100_model

    model = model or px100_model()
    i_sh, i_el = model.index_of("shoulder"), model.index_of("elbow")
    paths = [{"name": f"{p.name} (closest {p.min_distance:.3f} rad)", "shoulder": p.shoulder, "elbow": p.elbow,
              "closest": (float(p.q[i_sh]), float(p.q[i_el]))} for p in passes]
    limits = {"shoulder": (float(model.lower[i_sh]), float(model.upper[i_sh])),
              "elbow": (float(model.lower[i_el]), float(model.upper[i_el]))}
    return plot_singularity_map(mm.shoulder, mm.elbow, mm.yoshikawa, Path(out_dir) / "singularities.png",
                                singular_elbow_angles(model), mm.wrist, paths, limits)


def run(args: argparse.Namespace) -> int:
    import json

    from xsarm_twist.core.dance import DanceError

    if not args.no_plot and args.out is None:  # the default is checked only when it is used
        from xsarm_twist.commands.common import output_dir

        try:
            output_dir(DEFAULT_OUT)
        except argparse.ArgumentTypeError as exc:
            print(f"xsarm-twist singularities: error: {exc} (choose another with --out)", file=sys.stderr)
            return 2
    if args.grid < 2 or args.grid > 2001:
        print(f"xsarm-twist singularities: error: --grid must be in 2..2001, got {args.grid}", file=sys.stderr)
        return 2
    try:
        result, mm, passes = compute(args.wrist, args.grid, args.dance)
    except DanceError as exc:  # a wrong --dance file is a wrong argument, as for `dance --check`
        print(f"xsarm-twist singularities: error: {exc}", file=sys.stderr)
        return 2
    if not args.no_plot:
        result["plot"] = str(write_plot(args.out or DEFAULT_OUT, mm, passes))
    if args.json:
        print(json.dumps(result))
        return 0
    q3 = result["elbow_singular_angle"]
    lines = [f"PX100 straight-arm singularity: elbow q3 = {q3:.4f} rad ({math.degrees(q3):.1f} deg); "
             f"J_s loses rank there for any waist, shoulder and wrist angle.",
             f"Map at wrist {args.wrist:g} rad: Yoshikawa max {result['grid']['yoshikawa_max']:.4g} at shoulder "
             f"{result['grid']['at']['shoulder']:.3f}, elbow {result['grid']['at']['elbow']:.3f} rad.", "",
             f"Dances from the sleep pose {tuple(result['start_pose'])} rad, as `dance --check` judges them (refused below "
             f"{result['refusal_threshold']:g} rad):",
             f"  {'dance':<14} {'closest [rad]':>13} {'[deg]':>7} {'t [s]':>7}  {'segment':<12} {'min Yoshikawa':>13}  check"]
    for d in result["dances"]:
        lines.append(f"  {d['name']:<14} {d['min_straight_arm_distance']:>13.4f} "
                     f"{d['min_straight_arm_distance_deg']:>7.2f} {d['t']:>7.3f}  {d['segment']:<12} "
                     f"{d['min_yoshikawa']:>13.4g}  {'safe' if d['accepted'] else 'refused'}")
    if "plot" in result:
        lines += ["", f"wrote {result['plot']}"]
    print("\n".join(lines))
    return 0
