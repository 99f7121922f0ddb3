"""``xsarm-twist kinematics``: the PX100's pose, Jacobians, twists and manipulability at one q.

Examples::

    xsarm-twist kinematics --q 0 0 0 0
    xsarm-twist kinematics --q 0 -0.5 0.3 0.2 --qdot 0.1 0.5 0 0 --json
"""

from __future__ import annotations

import argparse
import math
import sys

from xsarm_twist.commands.common import JOINTS, finite_float, joint_values


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``kinematics`` subcommand."""
    p = subparsers.add_parser(
        "kinematics",
        help="pose, Jacobians, twists and manipulability of the PX100 at one configuration",
        description=(
            "Print the pose of px100/ee_gripper_link in px100/base_link, the space Jacobian J_s "
            "(base frame) and body Jacobian J_b (ee frame), the twists V_s = J_s qdot and "
            "V_b = J_b qdot, the ee point velocity p_dot = v_s + w_s x p, and manipulability "
            "measures. Twists and Jacobian rows are ordered (angular w, linear v). Units: rad, "
            "rad/s, m, m/s."
        ),
    )
    p.add_argument(
        "--q", required=True, nargs="+", type=finite_float, action=joint_values("rad"),
        metavar="Q", help="joint positions waist shoulder elbow wrist_angle [rad]",
    )  # fmt: skip
    p.add_argument(
        "--qdot", nargs="+", type=finite_float, action=joint_values("rad/s"), metavar="QDOT",
        default=[0.0, 0.0, 0.0, 0.0], help="joint velocities [rad/s] (default: zeros)",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.set_defaults(run=run)
    return p


def compute(q, qdot) -> dict:
    """Return every quantity the command prints, as plain Python (JSON-ready) values."""
    import numpy as np

    from ..core import kinematics as kin
    from ..core.lie import ANG, LIN, quaternion_xyzw_from_rotation
    from ..core.model import px100_model

    model = px100_model()
    assert model.joint_names == JOINTS
    q = np.asarray(q, dtype=np.float64)
    qdot = np.asarray(qdot, dtype=np.float64)
    T, Js = kin.fk_and_jacobian_space(model, q)
    Jb = kin.jacobian_body(model, q)
    Vs = Js @ qdot
    Vb = Jb @ qdot
    p_dot = kin.ee_point_velocity(model, q, qdot)
    man = kin.manipulability(model, q)

    def clean(a):
        return (np.asarray(a, dtype=np.float64) + 0.0).tolist()  # + 0.0: no "-0.0" in the output

    return {
        "robot": model.name,
        "joint_names": list(model.joint_names),
        "q": clean(q),
        "qdot": clean(qdot),
        "T_base_ee": clean(T),
        "translation": clean(T[:3, 3]),
        "quaternion_xyzw": clean(quaternion_xyzw_from_rotation(T[:3, :3])),
        "J_space": clean(Js),
        "J_body": clean(Jb),
        "V_space": clean(Vs),
        "V_body": clean(Vb),
        "omega_space": clean(Vs[ANG]),
        "v_space": clean(Vs[LIN]),
        "p_dot": clean(p_dot),
        "manipulability": {
            "yoshikawa": float(man.yoshikawa),
            "condition_number": float(man.condition_number),
            "singular_values": clean(man.singular_values),
            "angular_axes": {"lengths": clean(man.angular_axes.lengths), "directions": clean(man.angular_axes.directions)},
            "linear_axes": {"lengths": clean(man.linear_axes.lengths), "directions": clean(man.linear_axes.directions)},
            "straight_arm_distance": float(man.straight_arm_distance),
            "elbow_singular_angle": kin.elbow_singular_angle(model),
        },
        "limit_violations": [
            {"joint": v.joint, "value": v.value, "lower": v.lower, "upper": v.upper} for v in model.check_q(q)
        ],
        "frames": {
            "base": model.base_frame,
            "ee": model.ee_frame,
            "T_base_ee": f"pose of {model.ee_frame} in {model.base_frame}",
            "J_space": f"space Jacobian, {model.base_frame} coordinates",
            "J_body": f"body Jacobian, {model.ee_frame} coordinates",
            "V_space": f"spatial twist in {model.base_frame}; v = velocity of the point at its origin",
            "V_body": f"body twist in {model.ee_frame}",
            "p_dot": f"velocity of the {model.ee_frame} origin in {model.base_frame} (v_s + w_s x p)",
            "ellipsoid_directions": f"columns, {model.base_frame} axes",
            "twist_order": "(omega, v): rows/entries 0-2 angular, 3-5 linear",
        },
        "units": {
            "q": "rad",
            "qdot": "rad/s",
            "T_base_ee": "rotation unitless, translation m",
            "quaternion_xyzw": "unit quaternion, scalar last",
            "J_space": "rows 0-2 rad/s per rad/s, rows 3-5 m/s per rad/s",
            "J_body": "rows 0-2 rad/s per rad/s, rows 3-5 m/s per rad/s",
            "V_space": "omega rad/s, v m/s",
            "V_body": "omega rad/s, v m/s",
            "p_dot": "m/s",
            "yoshikawa": "mixed (product of singular values of J_body)",
            "angular_axes": "rad/s per unit |qdot|",
            "linear_axes": "m/s per unit |qdot|",
            "straight_arm_distance": "rad",
        },
    }


def _z(v: float, prec: int = 6) -> float:
    """Print values that round to zero as 0 (not "-0.000000")."""
    return 0.0 if abs(v) < 0.5 * 10.0**-prec else v


def _fmt_row(label: str, values, width: int = 13, prec: int = 6) -> str:
    return f"  {label:<6}" + "".join(f"{_z(v, prec):>{width}.{prec}f}" for v in values)


def _table(r: dict) -> str:
    f = r["frames"]
    names = r["joint_names"]
    out = [
        f"PX100 kinematics ({' '.join(names)})",
        "  q    [rad]   " + " ".join(f"{v:.6g}" for v in r["q"]),
        "  qdot [rad/s] " + " ".join(f"{v:.6g}" for v in r["qdot"]),
        "",
        f"T_base_ee: pose of {f['ee']} in {f['base']} (translation [m])",
    ]
    out += [_fmt_row("", row) for row in r["T_base_ee"]]
    out.append("  translation [m]  " + "  ".join(f"{_z(v):.6f}" for v in r["translation"]))
    out.append("  quaternion (x, y, z, w)  " + "  ".join(f"{_z(v):.6f}" for v in r["quaternion_xyzw"]))
    rows = ("wx", "wy", "wz", "vx", "vy", "vz")
    header = "  " + " " * 6 + "".join(f"{n:>13}" for n in names)
    for key, title in (("J_space", f"J_space (J_s, {f['base']} coordinates)"), ("J_body", f"J_body (J_b, {f['ee']} coordinates)")):
        out += ["", f"{title}: rows w [rad/s per rad/s], v [m/s per rad/s]", header]
        out += [_fmt_row(rows[i], row) for i, row in enumerate(r[key])]
    out += ["", "Twists (w [rad/s], v [m/s]) and ee point velocity [m/s]", "  " + " " * 11 + "".join(f"{n:>11}" for n in rows)]
    out.append(f"  {'V_space':<9}" + "".join(f"{_z(v):>11.6f}" for v in r["V_space"]) + f"   in {f['base']}")
    out.append(f"  {'V_body':<9}" + "".join(f"{_z(v):>11.6f}" for v in r["V_body"]) + f"   in {f['ee']}")
    out.append(f"  {'p_dot':<9}" + " " * 33 + "".join(f"{_z(v):>11.6f}" for v in r["p_dot"]) + f"   in {f['base']}")
    m = r["manipulability"]
    out += [
        "",
        "Manipulability",
        f"  yoshikawa sqrt(det(J_b^T J_b))   {m['yoshikawa']:.6g}",
        f"  condition number of J_b          {m['condition_number']:.6g}",
        "  angular ellipsoid semi-axes      " + "  ".join(f"{_z(v, 9):.6g}" for v in m["angular_axes"]["lengths"]) + "  [rad/s]",
        "  linear (p_dot) semi-axes         " + "  ".join(f"{v:.6g}" for v in m["linear_axes"]["lengths"]) + "  [m/s]",
        f"  straight-arm distance |q3 - ({m['elbow_singular_angle']:.4f})|  "
        f"{m['straight_arm_distance']:.6f} rad ({math.degrees(m['straight_arm_distance']):.2f} deg)",
    ]
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    """Compute and print; warnings (joint limits) go to stderr."""
    import json

    result = compute(args.q, args.qdot)
    for v in result["limit_violations"]:
        side = "below its lower" if v["value"] < v["lower"] else "above its upper"
        limit = v["lower"] if v["value"] < v["lower"] else v["upper"]
        print(
            f"xsarm-twist kinematics: warning: {v['joint']} = {v['value']:.6g} rad is {side} limit "
            f"{limit:.6g} rad; computed anyway",
            file=sys.stderr,
        )
    if args.json:
        print(json.dumps(result))
    else:
        print(_table(result))
    return 0
