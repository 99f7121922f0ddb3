"""The space Jacobian J_s(q) in closed form, derived symbolically from the model's screw axes.

The derivation is the product of exponentials (MR §5.1.1, eq. 5.11) carried out by sympy:

    J_s1 = S_1,   J_si = Ad(e^[S_1]q_1 ⋯ e^[S_{i−1}]q_{i−1}) S_i,

with e^[S]θ from MR eq. 3.51 / 3.88 (rotation by Rodrigues' formula, translation
(Iθ + (1 − cos θ)[ω] + (θ − sin θ)[ω]²) v) and Ad_T = [[R, 0], [[p]R, R]] (MR eq. 3.83). The screw
axes come from :class:`~xsarm_twist.core.model.RobotModel` (derived from the URDF), never typed in.
Their float entries are turned into exact rationals through their shortest decimal form
(0.0931 → 931/10000) so that ``trigsimp`` can combine sin q2 cos q3 + cos q2 sin q3 into
sin(q2 + q3) exactly; printing turns them back into decimals.

Example:
    >>> from xsarm_twist.core.model import px100_model
    >>> J = symbolic_jacobian_space(px100_model())
    >>> J[:, 0].T.tolist()               # the waist column is S_1
    [[0, 0, 1, 0, 0, 0]]
    >>> str(J[0, 1])                     # ω_x of the shoulder column
    '-sin(q1)'
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np
import sympy as sp

from xsarm_twist.core.model import RobotModel

__all__ = [
    "ROW_NAMES",
    "joint_symbols",
    "symbolic_jacobian_space",
    "jacobian_space_function",
    "to_decimal",
    "format_plain",
    "format_latex",
    "format_markdown",
    "entries_as_strings",
    "format_mathml",
]

ROW_NAMES = ("ω_x", "ω_y", "ω_z", "v_x", "v_y", "v_z")
"""Rows of a (ω, v) Jacobian."""
_ROW_ASCII = ("omega_x", "omega_y", "omega_z", "v_x", "v_y", "v_z")
_ROW_LATEX = (r"\omega_x", r"\omega_y", r"\omega_z", "v_x", "v_y", "v_z")


def joint_symbols(n: int) -> tuple[sp.Symbol, ...]:
    """Return the real symbols q1 … qn [rad]."""
    return tuple(sp.symbols(f"q1:{n + 1}", real=True))


def _exact(x: float) -> sp.Rational:
    # repr() is the shortest decimal that round-trips: 0.0931 stays 0.0931, not its binary value
    return sp.Rational(repr(float(x))) if x != 0.0 else sp.Integer(0)


def _skew(w) -> sp.Matrix:
    return sp.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _exp_screw(S: sp.Matrix, theta: sp.Symbol) -> sp.Matrix:
    """e^[S]θ for a unit screw: revolute |ω| = 1 (MR eq. 3.88) or prismatic ω = 0, |v| = 1."""
    w, v = S[:3, 0], S[3:, 0]
    T = sp.eye(4)
    if all(x == 0 for x in w):
        T[:3, 3] = v * theta
        return T
    W = _skew(w)
    R = sp.eye(3) + sp.sin(theta) * W + (1 - sp.cos(theta)) * W * W
    G = sp.eye(3) * theta + (1 - sp.cos(theta)) * W + (theta - sp.sin(theta)) * W * W
    T[:3, :3] = R
    T[:3, 3] = G * v
    return T


def _adjoint(T: sp.Matrix) -> sp.Matrix:
    R, p = T[:3, :3], T[:3, 3]
    Ad = sp.zeros(6, 6)
    Ad[:3, :3] = R
    Ad[3:, 3:] = R
    Ad[3:, :3] = _skew(p) * R
    return Ad


def _screws(model: RobotModel) -> list[sp.Matrix]:
    S = np.asarray(model.S_space, dtype=float)
    cols = []
    for i in range(model.n):
        w = S[:3, i]
        norm = float(np.linalg.norm(w)) or float(np.linalg.norm(S[3:, i]))
        if abs(norm - 1.0) > 1e-12:
            raise ValueError(f"screw axis {i} ({model.joint_names[i]}) is not normalised: |ω| or |v| = {norm}")
        cols.append(sp.Matrix([_exact(x) for x in S[:, i]]))
    return cols


@functools.lru_cache(maxsize=4)
def _symbolic_cached(model: RobotModel) -> sp.ImmutableMatrix:
    q = joint_symbols(model.n)
    S = _screws(model)
    T = sp.eye(4)
    cols = []
    for i in range(model.n):
        col = S[i] if i == 0 else _adjoint(T) * S[i]
        cols.append(col.applyfunc(lambda e: sp.trigsimp(sp.expand(e))))
        T = T * _exp_screw(S[i], q[i])
    return sp.ImmutableMatrix(sp.Matrix.hstack(*cols))


def symbolic_jacobian_space(model: RobotModel) -> sp.Matrix:
    """Return J_s(q) (6×n, rows (ω, v), base coordinates) as a sympy matrix in q1 … qn.

    Args:
        model: The robot; its ``S_space`` columns must be unit screws.

    Returns:
        The simplified symbolic space Jacobian; lengths are exact rationals [m].

    Raises:
        ValueError: a screw axis is not normalised.
    """
    return sp.Matrix(_symbolic_cached(model))


def jacobian_space_function(model: RobotModel) -> Callable[[np.ndarray], np.ndarray]:
    """Return a numpy function q ↦ J_s(q) compiled from the symbolic form.

    The function takes q [rad] of shape (n,) or (N, n) and returns (6, n) or (N, 6, n).
    """
    J = symbolic_jacobian_space(model)
    q = joint_symbols(model.n)
    entries = [[sp.lambdify(q, J[r, c], "numpy") for c in range(model.n)] for r in range(6)]

    def J_space(qv) -> np.ndarray:
        qv = np.asarray(qv, dtype=float)
        if qv.ndim not in (1, 2) or qv.shape[-1] != model.n:
            raise ValueError(f"q must have shape ({model.n},) or (N, {model.n}) [rad], got {qv.shape}")
        args = [qv[..., k] for k in range(model.n)]
        shape = qv.shape[:-1]
        out = np.empty(shape + (6, model.n))
        for r in range(6):
            for c in range(model.n):
                out[..., r, c] = np.broadcast_to(entries[r][c](*args), shape)
        return out

    return J_space


def to_decimal(expr: sp.Expr) -> sp.Expr:
    """Print-ready copy of ``expr``: rational constants as decimals (931/10000 → 0.0931).

    A rational factor in front of a sum is multiplied into it first, so that
    ``(350 sin q2 − 1000 cos q2 − 931) cos q1 / 10000`` prints as
    ``(0.035 sin q2 − 0.1 cos q2 − 0.0931) cos q1``.
    """
    expr = sp.sympify(expr)
    if expr.is_Mul:
        coeff, rest = expr.as_coeff_Mul()
        factors = list(sp.Mul.make_args(rest))
        k = next((i for i, f in enumerate(factors) if f.is_Add), None)
        if coeff != 1 and coeff.is_Rational and k is not None:
            factors[k] = sp.expand(coeff * factors[k])
            expr = sp.Mul(*factors, evaluate=False)
    return expr.xreplace({r: sp.Float(float(r)) for r in expr.atoms(sp.Rational) if not r.is_Integer})


def _decimal_matrix(J: sp.Matrix) -> sp.Matrix:
    return J.applyfunc(to_decimal)


def entries_as_strings(J: sp.Matrix) -> list[list[str]]:
    """Each entry as a plain string with decimal constants, e.g. ``-0.0931*cos(q1)``."""
    D = _decimal_matrix(J)
    return [[sp.sstr(D[r, c], full_prec=False) for c in range(J.shape[1])] for r in range(J.shape[0])]


def format_plain(J: sp.Matrix, joint_names: tuple[str, ...]) -> str:
    """A readable plain-text listing, one column (joint) at a time, aligned by row."""
    S = entries_as_strings(J)
    lines = [
        f"J_s(q): space Jacobian, rows (omega [rad/s], v [m/s]) per unit joint rate, q = (q1..q{len(joint_names)}) "
        f"= ({', '.join(joint_names)}) [rad], lengths in m",
    ]
    for c, name in enumerate(joint_names):
        lines.append("")
        lines.append(f"column {c + 1} ({name}):" + ("  J_s1 = S_1" if c == 0 else
                                                     f"  J_s{c + 1} = Ad(e^[S1]q1" + (" ... " if c > 1 else "")
                                                     + (f"e^[S{c}]q{c}" if c > 1 else "") + f") S_{c + 1}"))
        for r in range(6):
            lines.append(f"  {_ROW_ASCII[r]:<8} = {S[r][c]}")
    return "\n".join(lines)


def format_latex(J: sp.Matrix) -> str:
    """``J_s(q) = \\begin{bmatrix} … \\end{bmatrix}`` with decimal constants."""
    D = _decimal_matrix(J)
    body = sp.latex(D, mat_delim="", mat_str="bmatrix", full_prec=False)
    return f"J_s(q) = {body}"


def format_markdown(J: sp.Matrix, joint_names: tuple[str, ...]) -> str:
    """A Markdown table: one row per twist component, one column per joint, LaTeX math cells."""
    D = _decimal_matrix(J)
    head = "| | " + " | ".join(f"{name} ($q_{c + 1}$)" for c, name in enumerate(joint_names)) + " |"
    sep = "|---|" + "---|" * len(joint_names)
    rows = [head, sep]
    for r in range(6):
        cells = " | ".join(f"${sp.latex(D[r, c], full_prec=False)}$" for c in range(len(joint_names)))
        rows.append(f"| ${_ROW_LATEX[r]}$ | {cells} |")
    rows.append("")
    rows.append("Space Jacobian $J_s(q)$ (rows $(\\omega, v)$, base coordinates, lengths in m); "
                "$\\mathcal{V}_s = J_s(q)\\,\\dot q$.")
    return "\n".join(rows)


def format_mathml(J: sp.Matrix) -> str:
    """Presentation MathML (a ``<mrow>``, no ``<math>`` wrapper) of J with decimal constants."""
    return sp.mathml(_decimal_matrix(J), printer="presentation")
