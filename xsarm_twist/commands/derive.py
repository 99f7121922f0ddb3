"""``xsarm-twist derive``: the PX100's space Jacobian J_s(q) in closed form, derived with sympy.

Builds J_s by the product of exponentials from the model's screw axes (read from the URDF):
J_s1 = S_1, J_si = Ad(e^[S1]q1 ... e^[S(i-1)]q(i-1)) S_i, simplified with trigsimp. Rows are
(omega [rad/s], v [m/s]) per unit joint rate, in px100/base_link coordinates; v is the velocity
of the body point at the base origin. Lengths in m.

Examples::

    xsarm-twist derive              # readable plain text, one column per joint
    xsarm-twist derive --latex      # paste into a report
    xsarm-twist derive --markdown   # a Markdown table
    xsarm-twist derive --json       # entries as strings
"""

from __future__ import annotations

import argparse

from xsarm_twist.commands.common import doc_description


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``derive`` subcommand."""
    p = subparsers.add_parser(
        "derive",
        help="the PX100's space Jacobian J_s(q) in closed form (sympy)",
        description=doc_description(__doc__),
    )
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--latex", action="store_true", help="print LaTeX (a bmatrix)")
    fmt.add_argument("--markdown", action="store_true", help="print a Markdown table with LaTeX cells")
    fmt.add_argument("--json", action="store_true", help="print one JSON object with the entries as strings")
    p.set_defaults(run=run)
    return p


def compute() -> dict:
    """Return the derivation as plain Python values (JSON-ready)."""
    import sympy as sp

    from xsarm_twist.analysis import derive
    from xsarm_twist.core.model import px100_model

    model = px100_model()
    J = derive.symbolic_jacobian_space(model)
    D = J.applyfunc(derive.to_decimal)
    return {
        "robot": model.name,
        "joint_names": list(model.joint_names),
        "symbols": [str(s) for s in derive.joint_symbols(model.n)],
        "rows": ["omega_x", "omega_y", "omega_z", "v_x", "v_y", "v_z"],
        "frame": model.base_frame,
        "J_space": derive.entries_as_strings(J),
        "J_space_latex": [[sp.latex(D[r, c], full_prec=False) for c in range(model.n)] for r in range(6)],
        "method": "J_s1 = S_1, J_si = Ad(e^[S1]q1 ... e^[S(i-1)]q(i-1)) S_i (MR eq. 5.11), trigsimp",
        "units": {"q": "rad", "rows 0-2": "rad/s per rad/s", "rows 3-5": "m/s per rad/s"},
        "_matrix": J,
        "_model": model,
    }


def run(args: argparse.Namespace) -> int:
    import json

    from xsarm_twist.analysis import derive

    result = compute()
    J, model = result.pop("_matrix"), result.pop("_model")
    if args.json:
        print(json.dumps(result))
    elif args.latex:
        print(derive.format_latex(J))
    elif args.markdown:
        print(derive.format_markdown(J, model.joint_names))
    else:
        print(derive.format_plain(J, model.joint_names))
    return 0
