"""``xsarm-twist columns``: each column of the PX100's J_s(q) as a screw, and each joint's share.

Column i of the space Jacobian is the twist the tool gets when joint i alone turns at 1 rad/s.
For each column: the unit axis w, a point q on it (the one closest to the base origin,
q = w x v), the pitch h = w.v (0 for a revolute joint), how fast the tool point moves, and one
sentence of meaning. With --qdot, each joint's contribution J_i qdot_i to the twist and its
share of |w_s|, |v_s| and of the tool point velocity |p_dot| (signed component along the total,
so the shares of one part add up to 100 %). Base frame px100/base_link; rad, rad/s, m, m/s.

Examples::

    xsarm-twist columns --q 0 -0.5 0.3 0.2
    xsarm-twist columns --q 0 -0.5 0.3 0.2 --qdot 0.3 0.5 -0.4 0 --json
"""

from __future__ import annotations

import argparse
import math
import sys

from xsarm_twist.commands.common import finite_float, joint_values


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``columns`` subcommand."""
    p = subparsers.add_parser(
        "columns",
        help="each Jacobian column as a screw (axis, point, pitch, meaning) and each joint's share",
        description=" ".join(__doc__.split("\n\n")[1].split()),
    )
    p.add_argument("--q", required=True, nargs="+", type=finite_float, action=joint_values("rad"),
                   metavar="Q", help="joint positions waist shoulder elbow wrist_angle [rad]")
    p.add_argument("--qdot", nargs="+", type=finite_float, action=joint_values("rad/s"), metavar="QDOT",
                   default=None, help="joint velocities [rad/s]: also show each joint's share of the twist")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)
    return p


def _clean(a) -> list | float | None:
    import numpy as np

    if a is None:
        return None
    return (np.asarray(a, dtype=float) + 0.0).tolist()


def compute(q, qdot=None) -> dict:
    """Return the columns (and shares) as JSON-ready values."""
    from xsarm_twist.analysis.columns import jacobian_columns, joint_shares
    from xsarm_twist.core.model import px100_model

    model = px100_model()
    cols = jacobian_columns(model, q)
    out = {
        "robot": model.name,
        "frame": model.base_frame,
        "q": list(map(float, q)),
        "columns": [
            {
                "joint": c.joint,
                "column": _clean(c.column),
                "axis": _clean(c.axis),
                "point": _clean(c.point),
                "pitch": c.pitch if math.isfinite(c.pitch) else "inf",
                "revolute": c.revolute,
                "tool_velocity_per_unit_rate": _clean(c.tool_velocity),
                "tool_speed_per_unit_rate": c.tool_speed,
                "meaning": c.meaning,
            }
            for c in cols
        ],
        "units": {"column": "(rad/s, m/s) per rad/s", "point": "m", "pitch": "m/rad",
                  "tool_velocity_per_unit_rate": "m/s per rad/s", "share_*": "percent"},
    }
    if qdot is not None:
        V, p_dot, shares = joint_shares(model, q, qdot)
        out["qdot"] = list(map(float, qdot))
        out["V_space"] = _clean(V)
        out["p_dot"] = _clean(p_dot)
        out["shares"] = [
            {"joint": s.joint, "qdot": s.qdot, "twist": _clean(s.twist), "tool_velocity": _clean(s.tool_velocity),
             "share_angular": s.share_angular, "share_linear": s.share_linear, "share_tool": s.share_tool}
            for s in shares
        ]
    return out


def _pct(x) -> str:
    return "—" if x is None else f"{x:+.1f}%"


def _table(r: dict) -> str:
    lines = [f"Columns of J_s(q) for {r['robot']} at q = ({', '.join(f'{v:.4g}' for v in r['q'])}) rad, "
             f"{r['frame']} coordinates", ""]
    head = f"  {'joint':<12} {'axis w':>24} {'point q = w x v [m]':>28} {'pitch':>6} {'|p_dot|/rate':>13}"
    lines += [head, "  " + "-" * (len(head) - 2)]
    for c in r["columns"]:
        axis = "(" + ", ".join(f"{v:+.3f}" for v in c["axis"]) + ")"
        point = "—" if c["point"] is None else "(" + ", ".join(f"{v:+.4f}" for v in c["point"]) + ")"
        pitch = c["pitch"] if isinstance(c["pitch"], str) else f"{c['pitch']:.3g}"
        lines.append(f"  {c['joint']:<12} {axis:>24} {point:>28} {pitch:>6} {c['tool_speed_per_unit_rate']:>9.4f} m/s")
    lines.append("")
    for c in r["columns"]:
        lines.append("  " + c["meaning"] + ".")
    if "shares" in r:
        V, pd = r["V_space"], r["p_dot"]
        lines += ["", f"Twist for qdot = ({', '.join(f'{v:.4g}' for v in r['qdot'])}) rad/s:",
                  "  w_s   = (" + ", ".join(f"{v:+.5f}" for v in V[:3]) + ") rad/s",
                  "  v_s   = (" + ", ".join(f"{v:+.5f}" for v in V[3:]) + ") m/s  (velocity of the point at the base origin)",
                  "  p_dot = (" + ", ".join(f"{v:+.5f}" for v in pd) + ") m/s  (velocity of the tool point)", ""]
        head = f"  {'joint':<12} {'qdot':>8} {'J_i qdot_i (w | v)':>62} {'of |w|':>8} {'of |v_s|':>9} {'of |p_dot|':>10}"
        lines += [head, "  " + "-" * (len(head) - 2)]
        for s in r["shares"]:
            tw = " ".join(f"{v:+.4f}" for v in s["twist"][:3]) + " | " + " ".join(f"{v:+.4f}" for v in s["twist"][3:])
            lines.append(f"  {s['joint']:<12} {s['qdot']:>8.4g} {tw:>62} {_pct(s['share_angular']):>8} "
                         f"{_pct(s['share_linear']):>9} {_pct(s['share_tool']):>10}")
        lines.append("  shares: signed component along the total; each part's shares add up to 100 %")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import json

    r = compute(args.q, args.qdot)
    try:
        print(json.dumps(r) if args.json else _table(r), flush=True)
    except BrokenPipeError:  # `xsarm-twist columns | head`: the reader has what it wanted
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
    return 0
