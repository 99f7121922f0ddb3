"""``xsarm-twist columns``: each column of the PX100's J_s(q) as a screw, and each joint's share.

Column i of the space Jacobian is the twist the tool gets when joint i alone turns at 1 rad/s.
For each column: the unit axis w, a point q on it (the one closest to the base origin,
q = w x v), the pitch h = w.v (0 for a revolute joint), how fast the tool point moves, and one
sentence of meaning. With --qdot, each joint's contribution J_i qdot_i to the twist and its
share of |w_s|, |v_s| and of the tool point velocity |p_dot| (signed component along the total,
so the shares of one part add up to 100 %). With --twist VX VY VZ PITCH_RATE instead, the inverse:
the joint velocities the damped least-squares solver chooses for that motion of the gripper point
(linear velocity [m/s] in world, or in the gripper's own axes with --frame ee, and pitch rate
[rad/s]), the damping, the twist they achieve, and each joint's share of it. Base frame
px100/base_link; rad, rad/s, m, m/s.

Examples::

    xsarm-twist columns --q 0 -0.5 0.3 0.2
    xsarm-twist columns --q 0 -0.5 0.3 0.2 --qdot 0.3 0.5 -0.4 0 --json
    xsarm-twist columns --q 0 -0.6 0.6 0.6 --twist 0 0.02 0 0
    xsarm-twist columns --q 0 -0.6 0.6 0.6 --twist 0.02 0 0 0 --frame ee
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
    motion = p.add_mutually_exclusive_group()
    motion.add_argument("--qdot", nargs="+", type=finite_float, action=joint_values("rad/s"), metavar="QDOT",
                        default=None, help="joint velocities [rad/s]: also show each joint's share of the twist")
    motion.add_argument("--twist", nargs=4, type=finite_float, metavar=("VX", "VY", "VZ", "PITCH_RATE"),
                        default=None,
                        help="desired motion of the gripper point: linear velocity [m/s] and pitch rate "
                             "[rad/s]; shows the joint velocities the solver chooses and each joint's share")
    p.add_argument("--frame", choices=("world", "ee"), default="world",
                   help="frame of --twist's linear velocity: world, or ee = the gripper's own axes "
                        "(default: world; only used with --twist)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)
    return p


def _clean(a) -> list | float | None:
    import numpy as np

    if a is None:
        return None
    return (np.asarray(a, dtype=float) + 0.0).tolist()


def compute(q, qdot=None, twist=None, frame: str = "world") -> dict:
    """Return the columns (and shares, or the resolved twist) as JSON-ready values.

    Args:
        q: Joint positions [rad], 4 values.
        qdot: Joint velocities [rad/s] to split into shares, or None.
        twist: Desired (v_x, v_y, v_z [m/s], pitch rate [rad/s]) of the gripper point, or None;
            the solver's q̇ is then split into shares too.
        frame: Frame of ``twist``'s linear part, ``world`` or ``ee``.
    """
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
    if twist is not None:
        out["resolve"] = _resolve(model, q, twist, frame)
        qdot = out["resolve"]["qdot"]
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


def _resolve(model, q, twist, frame: str) -> dict:
    from xsarm_twist.analysis.columns import resolve_twist
    from xsarm_twist.core.resolved_rate import DampedLeastSquares, task_pose

    solver = DampedLeastSquares()
    r = resolve_twist(model, q, twist, frame, solver)
    sol = r.solution
    return {
        "frame": frame,
        "ee_frame": model.ee_frame,
        "world_frame": model.world_frame,
        "task_pose": _clean(task_pose(model, q)),
        "desired": _clean(sol.task_velocity_desired),
        "qdot": _clean(sol.qdot),
        "achieved": _clean(sol.task_velocity_achieved),
        "residual": _clean(sol.residual),
        "singular_values": _clean(sol.singular_values),
        "damping": sol.damping,
        "epsilon": solver.epsilon,
        "lambda_max": solver.lambda_max,
        "pitch_length_m": solver.pitch_length_m,
        "task_columns": _clean(r.J_task),
        "shares": [{"joint": s.joint, "qdot": s.qdot, "contribution": _clean(s.contribution),
                    "share_point": s.share_point, "share_pitch": s.share_pitch} for s in r.shares],
        "units": {"desired": "(m/s, m/s, m/s, rad/s)", "task_pose": "(m, m, m, rad)",
                  "singular_values": "m/rad (pitch row weighted by pitch_length_m)", "damping": "m/rad"},
    }


def _vec(v, fmt: str = "+.5f") -> str:
    return "(" + ", ".join(format(x, fmt) for x in v) + ")"


def _resolve_table(r: dict) -> list[str]:
    s = r["resolve"]
    where = s["world_frame"] if s["frame"] == "world" else f"{s['ee_frame']} (the gripper's own axes)"
    lam = s["damping"]
    damp = (f"no damping (smallest singular value {s['singular_values'][-1]:.4g} >= epsilon {s['epsilon']:g})"
            if lam == 0.0 else
            f"damping lambda = {lam:.4g} m/rad (smallest singular value {s['singular_values'][-1]:.4g} < "
            f"epsilon {s['epsilon']:g}: near a singularity, part of the motion is given up)")
    lines = [f"Resolved rate at q = ({', '.join(f'{v:.4g}' for v in r['q'])}) rad: gripper point "
             f"{_vec(s['task_pose'][:3], '.4f')} m, pitch {s['task_pose'][3]:.4f} rad", "",
             f"  desired   v = {_vec(s['desired'][:3])} m/s in {where}, pitch rate {s['desired'][3]:+.5f} rad/s",
             f"  qdot        = {_vec(s['qdot'])} rad/s   (damped least squares on the task rows of J_s)",
             f"  achieved  v = {_vec(s['achieved'][:3])} m/s, pitch rate {s['achieved'][3]:+.5f} rad/s",
             f"  residual    = {_vec(s['residual'][:3])} m/s, {s['residual'][3]:+.5f} rad/s",
             f"  singular values of the task rows: {_vec(s['singular_values'], '.4g')} m/rad; {damp}", ""]
    head = f"  {'joint':<12} {'qdot':>9} {'J_task,i qdot_i (v | pitch rate)':>44} {'of |v|':>8} {'of pitch':>9}"
    lines += [head, "  " + "-" * (len(head) - 2)]
    for sh in s["shares"]:
        c = sh["contribution"]
        tw = " ".join(f"{v:+.5f}" for v in c[:3]) + f" | {c[3]:+.5f}"
        lines.append(f"  {sh['joint']:<12} {sh['qdot']:>9.4g} {tw:>44} {_pct(sh['share_point']):>8} "
                     f"{_pct(sh['share_pitch']):>9}")
    lines += ["  shares: signed component along the achieved motion; each part's shares add up to 100 %", ""]
    return lines


def _pct(x) -> str:
    return "—" if x is None else f"{x:+.1f}%"


def _table(r: dict) -> str:
    lines = _resolve_table(r) if "resolve" in r else []
    lines += [f"Columns of J_s(q) for {r['robot']} at q = ({', '.join(f'{v:.4g}' for v in r['q'])}) rad, "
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

    r = compute(args.q, args.qdot, args.twist, args.frame)
    try:
        print(json.dumps(r) if args.json else _table(r), flush=True)
    except BrokenPipeError:  # `xsarm-twist columns | head`: the reader has what it wanted
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit's flush
    return 0
