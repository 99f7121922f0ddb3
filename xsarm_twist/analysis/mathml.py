"""Presentation MathML for the report's method section, written without any network dependency.

Browsers render MathML Core natively (Chromium ≥ 109, Firefox, Safari), so the report needs no
MathJax or web fonts. The helpers below build MathML strings; :func:`method_equations` assembles
the equations the course asks students to report, with the PX100's numbers taken from the model
(screw axes, home pose M) and the closed-form J_s(q) from :mod:`xsarm_twist.analysis.derive`.

Why hand-written MathML and sympy's own presentation printer for J_s (and not latex2mathml):
rendered side by side in Debian's headless Chromium, all three give the same layout once the page
names a font with an OpenType MATH table (``MATH_FONTS``; without one Chromium neither stretches
fences nor places accents, whatever the generator). sympy's printer needs only two fixes
(:func:`tidy_sympy_mathml`: a true minus sign, numeric subscripts as ``<mn>``), and the rest needs
constructs no converter emits well: accents as ``<mover accent="true">``, fences as ``<mo>``
pairs around their content so they stretch, units in ``<mtext>``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from html import escape

import numpy as np

from xsarm_twist.core.model import RobotModel

__all__ = ["MATH_FONTS", "mi", "mn", "mo", "row", "sub", "sup", "frac", "matrix", "math_block", "math_inline",
           "method_equations", "estimator_formula", "tidy_sympy_mathml", "resolved_rate_equations", "tex", "prose",
           "plain", "literal"]

MATH_FONTS = ('"STIX Two Math", "Cambria Math", "Latin Modern Math", "Libertinus Math", "DejaVu Math TeX Gyre", '
              '"TeX Gyre Termes Math", math')
"""CSS font stack for ``<math>``: fonts with a MATH table on Windows, macOS and Linux, then the generic."""


def mi(x: str, normal: bool = False) -> str:
    return f'<mi mathvariant="normal">{escape(x)}</mi>' if normal else f"<mi>{escape(x)}</mi>"


def mn(x) -> str:
    return f"<mn>{escape(str(x))}</mn>"


def mo(x: str, stretchy: bool | None = None) -> str:
    attr = "" if stretchy is None else f' stretchy="{str(stretchy).lower()}"'
    return f"<mo{attr}>{escape(x)}</mo>"


def row(*parts: str) -> str:
    return "<mrow>" + "".join(parts) + "</mrow>"


def sub(base: str, s: str) -> str:
    return f"<msub>{base}{s}</msub>"


def sup(base: str, s: str) -> str:
    return f"<msup>{base}{s}</msup>"


def frac(a: str, b: str) -> str:
    return f"<mfrac>{a}{b}</mfrac>"


def dot(x: str) -> str:
    # U+02D9 DOT ABOVE as an accent: the math font places it over the base's own top
    return f'<mover accent="true">{x}<mo>\u02d9</mo></mover>'


def hat(x: str) -> str:
    # U+02C6 MODIFIER LETTER CIRCUMFLEX, not stretched: a small hat centred on the base
    return f'<mover accent="true">{x}<mo stretchy="false">\u02c6</mo></mover>'


def text(x: str) -> str:
    return f"<mtext>{escape(x)}</mtext>"


def space(em: float = 0.5) -> str:
    return f'<mspace width="{em}em"></mspace>'


def _tall(x: str) -> bool:
    """Whether MathML content is taller than a line of text (a table of rows, a fraction, an operator with
    limits)."""
    return x.count("<mtr>") > 1 or any(tag in x for tag in ("<mfrac", "<munder", "<msubsup><mo"))


def fenced(x: str, left: str = "(", right: str = ")") -> str:
    # prefix and postfix forms explicit, so that a pair around tall content stretches to it; around a
    # line of text they do not stretch: Chromium gives a stretchy fence a fifth of an em of space on its
    # inner side even when it has nothing to stretch to ("2 ( xy − zw )"; Firefox does not)
    stretchy = "true" if _tall(x) else "false"
    return row(f'<mo form="prefix" stretchy="{stretchy}" lspace="0em" rspace="0em">{escape(left)}</mo>', x,
               f'<mo form="postfix" stretchy="{stretchy}" lspace="0em" rspace="0em">{escape(right)}</mo>')


def matrix(rows: Sequence[Sequence[str]], left: str = "[", right: str = "]") -> str:
    body = "".join("<mtr>" + "".join(f"<mtd>{c}</mtd>" for c in r) + "</mtr>" for r in rows)
    return fenced(f"<mtable>{body}</mtable>", left, right)


def math_block(*parts: str) -> str:
    return '<math display="block">' + row(*parts) + "</math>"


def math_inline(*parts: str) -> str:
    return "<math>" + row(*parts) + "</math>"


def _num(x: float, digits: int = 6) -> str:
    v = float(x) + 0.0
    if v == int(v) and abs(v) < 1e6:
        s = str(int(v))
    else:
        s = f"{v:.{digits}g}"
    return row(mo("−"), mn(s[1:])) if s.startswith("-") else mn(s)


# ------------------------------------------------------------------ common symbols
def _T(k: str = "") -> str:
    return sub(mi("T"), mn(k) if k.isdigit() else row(*_index(k))) if k else mi("T")


def _index(k: str) -> list[str]:
    # "k-1" → k − 1, "k+1" → k + 1, "k-½" → k − ½
    for op, sym in (("-", "−"), ("+", "+")):
        if op in k:
            a, b = k.split(op, 1)
            return [mi(a), mo(sym), mn(b) if b[0].isdigit() or b == "½" else mi(b)]
    return [mi(k)]


def _t(k: str) -> str:
    return sub(mi("t"), row(*_index(k)))


def _V(s: str = "s") -> str:
    return sub(mi("𝒱"), mi(s))


def _bracket(x: str) -> str:
    return fenced(x, "[", "]")


def _inv(x: str) -> str:
    return sup(x, row(mo("−"), mn(1)))


def _T_inv(k: str) -> str:
    # T_k^{-1} as one <msubsup>: the −1 stands above the index, not after it as msup(msub(T, k), −1) puts it
    return f"<msubsup>{mi('T')}{row(*_index(k))}{row(mo('−'), mn(1))}</msubsup>"


def _q(i: str) -> str:
    return sub(mi("q"), mi(i) if not i.isdigit() else mn(i))


def _S(i: str) -> str:
    return sub(mi("S"), mi(i) if not i.isdigit() else mn(i))


def _exp(S: str, q: str) -> str:
    return sup(mi("e", normal=True), row(_bracket(S), q))


# ------------------------------------------------------------------ equations
def _quaternion() -> str:
    x, y, z, w = mi("x"), mi("y"), mi("z"), mi("w")

    def sq(a):
        return sup(a, mn(2))

    def one_minus(a, b):
        return row(mn(1), mo("−"), mn(2), fenced(row(sq(a), mo("+"), sq(b))))

    def two(a, b, op, c, d):
        return row(mn(2), fenced(row(a, b, mo(op), c, d)))

    R = matrix([
        [one_minus(y, z), two(x, y, "−", z, w), two(x, z, "+", y, w)],
        [two(x, y, "+", z, w), one_minus(x, z), two(y, z, "−", x, w)],
        [two(x, z, "−", y, w), two(y, z, "+", x, w), one_minus(x, y)],
    ])
    return math_block(mi("R"), fenced(row(x, mo(","), y, mo(","), z, mo(","), w)), mo("="), R, mo(","),
                      space(1), _T(), mo("="), matrix([[mi("R"), mi("p")], [mn(0), mn(1)]]), mo(","), space(1),
                      mi("p"), mo("="), fenced(row(sub(mi("t"), mi("x")), mo(","), sub(mi("t"), mi("y")), mo(","),
                                                   sub(mi("t"), mi("z")))))


def _twist_definition() -> str:
    w = sub(mi("ω"), mi("s"))
    v = sub(mi("v"), mi("s"))
    return math_block(_bracket(_V()), mo("="), dot(_T()), _inv(_T()), mo("="),
                      matrix([[_bracket(w), v], [mn(0), mn(0)]]), mo(","), space(1),
                      _inv(_T()), mo("="), matrix([[sup(mi("R"), mi("T", normal=True)),
                                                    row(mo("−"), sup(mi("R"), mi("T", normal=True)), mi("p"))],
                                                   [mn(0), mn(1)]]), mo(","), space(1),
                      _bracket(w), mo("="), dot(mi("R")), sup(mi("R"), mi("T", normal=True)), mo(","), space(0.5),
                      v, mo("="), dot(mi("p")), mo("−"), dot(mi("R")), sup(mi("R"), mi("T", normal=True)), mi("p"))


def _estimators() -> dict[str, tuple[str, str]]:
    """Each estimator's formula: name → (MathML row, the instant it is stamped at)."""
    Tk, Tk1, Tkp = _T("k"), _T("k-1"), _T("k+1")
    dt = row(_t("k"), mo("−"), _t("k-1"))
    mid = sub(mi("t"), row(mi("k"), mo("−"), frac(mn(1), mn(2))))
    Vhat = hat(_V())
    # the difference operator upright, as in print: U+2206 INCREMENT (the forward-difference sign) is never
    # italicised; Greek Δ with mathvariant="normal" would be, but Firefox then leaves a gap before the t
    delta = mi("\u2206")
    return {
        "classroom_timer": (row(_bracket(row(Vhat, fenced(_t("k")))), mo("="),
                                frac(row(Tk, mo("−"), Tk1), row(delta, mi("t"))), _T_inv("k"), mo(","), space(0.6),
                                delta, mi("t"), mo("="), mn("0.1"), space(0.2), text("s")), "t_k"),
        "classroom": (row(_bracket(row(Vhat, fenced(_t("k")))), mo("="), frac(row(Tk, mo("−"), Tk1), fenced(dt)),
                          _T_inv("k")), "t_k"),
        "log_midpoint": (row(row(Vhat, fenced(mid)), mo("="),
                             frac(sup(row(mi("log", normal=True), fenced(row(Tk, _T_inv("k-1")))), mo("∨")), fenced(dt)),
                             mo(","), space(0.6), mid, mo("="), frac(row(_t("k-1"), mo("+"), _t("k")), mn(2))), "mid"),
        "midpoint_inverse": (row(_bracket(row(Vhat, fenced(mid))), mo("="), frac(row(Tk, mo("−"), Tk1), fenced(dt)),
                                 _inv(fenced(frac(row(Tk, mo("+"), Tk1), mn(2))))), "mid"),
        "central": (row(_bracket(row(Vhat, fenced(_t("k")))), mo("="),
                        frac(row(Tkp, mo("−"), Tk1), row(_t("k+1"), mo("−"), _t("k-1"))), _T_inv("k")), "t_k"),
    }


def estimator_formula(name: str) -> str:
    """Inline MathML of one estimator's formula (names as in the summary's ``estimators`` block).

    Raises:
        KeyError: an unknown estimator name.
    """
    return math_inline(_estimators()[name][0])


def _labelled(label: str, formula: str) -> str:
    """A display equation with the name of what it is above it (HTML)."""
    return f'<p class="eqlabel">{escape(label)}:</p>' + math_block(formula)


def _discrete_forms() -> list[tuple[str, str, str]]:
    f = _estimators()
    return [
        ("classroom_timer and classroom: forward difference stamped at the end",
         "The handout's node (classroom_timer) runs this on a 10 Hz timer with the latest transform and a fixed "
         "Δt = 0.1 s (the first equation); the classroom estimator (the second) is the same formula on every TF "
         "sample with Δt from the message stamps. Both are first order: the difference belongs to the interval's "
         "midpoint but is stamped at its end, an error of about $(Δt/2)\\,|d𝒱/dt|$.",
         _labelled("classroom_timer (the handout's node)", f["classroom_timer"][0])
         + _labelled("classroom (every TF sample)", f["classroom"][0])),
        ("log_midpoint (ours): matrix logarithm stamped at the midpoint",
         "Exact for a constant twist over the interval; second order otherwise, error ≈ $Δt^2\\,|𝒱̈|/24$, with Δt "
         "from the message stamps [s].", math_block(f["log_midpoint"][0])),
        ("midpoint_inverse: difference times the inverse of the mean pose",
         "The same difference with the inverse of the average pose, stamped at the midpoint — second order.",
         math_block(f["midpoint_inverse"][0])),
        ("central: symmetric difference over two intervals",
         "Stamped at the middle sample, so it answers one sample late; second order.", math_block(f["central"][0])),
    ]


def tidy_sympy_mathml(sympy_mathml: str) -> str:
    """Tidy sympy's presentation MathML of J_s: a true minus sign (U+2212), numeric subscripts as ``<mn>``,
    parentheses that neither stretch nor take operator spacing."""
    out = sympy_mathml.replace("<mo>-</mo>", "<mo>\u2212</mo>")
    # the parentheses of sin(q₁) hold one line: not stretchy, no spacing (Chromium spaces a stretchy one)
    for fence in ("(", ")"):
        out = out.replace(f"<mo>{fence}</mo>", f'<mo stretchy="false" lspace="0em" rspace="0em">{fence}</mo>')
    return re.sub(r"<msub><mi>([A-Za-z])</mi><mi>(\d+)</mi></msub>", r"<msub><mi>\1</mi><mn>\2</mn></msub>", out)


def _home_pose(model: RobotModel) -> str:
    M = np.asarray(model.M_base_ee)
    return math_block(mi("M"), mo("="), matrix([[_num(M[r, c]) for c in range(4)] for r in range(4)]),
                      space(1), text(f"({model.ee_frame} in {model.base_frame} at q = 0; translation in m)"))


def screw_table_html(model: RobotModel) -> str:
    """An HTML table of the model's screw axes S_i = (ω_i, v_i), one row per joint."""
    S = np.asarray(model.S_space)
    head = "<tr><th>i</th><th>joint</th><th>ω<sub>x</sub> [1]</th><th>ω<sub>y</sub> [1]</th><th>ω<sub>z</sub> [1]</th>" \
           "<th>v<sub>x</sub> [m]</th><th>v<sub>y</sub> [m]</th><th>v<sub>z</sub> [m]</th></tr>"
    rows = []
    for i, name in enumerate(model.joint_names):
        cells = "".join(f"<td>{(S[r, i] + 0.0):.6g}</td>" for r in range(6))
        rows.append(f"<tr><td>{i + 1}</td><td>{escape(name)}</td>{cells}</tr>")
    return f'<table class="num">{head}{"".join(rows)}</table>'


def _jacobian_columns() -> str:
    # Ad of the running product, named T_{i−1} and written out in its own equation: the product inside
    # Ad's subscript would put the exponents' indices at a third script level, too small to read
    Ti = sub(mi("T"), row(mi("i"), mo("−"), mn(1)))
    product = row(_exp(_S("1"), _q("1")), mo("⋯"), _exp(sub(mi("S"), row(mi("i"), mo("−"), mn(1))),
                                                     sub(mi("q"), row(mi("i"), mo("−"), mn(1)))))
    return (math_block(sub(mi("J"), row(mi("s"), mn(1))), mo("="), _S("1"), mo(","), space(1),
                       sub(mi("J"), row(mi("s"), mi("i"))), mo("="), sub(mi("Ad", normal=True), Ti), fenced(_S("i")),
                       mo(","), space(1), Ti, mo("="), product)
            + math_block(sub(mi("Ad", normal=True), mi("T")), mo("="),
                         matrix([[mi("R"), mn(0)], [row(_bracket(mi("p")), mi("R")), mi("R")]]), mo(","), space(1),
                         mi("T"), mo("="), matrix([[mi("R"), mi("p")], [mn(0), mn(1)]])))


def _twist_equations() -> str:
    w, v = sub(mi("ω"), mi("s")), sub(mi("v"), mi("s"))
    qd = dot(mi("q"))
    return math_block(_V(), mo("="), sub(mi("J"), mi("s")), fenced(mi("q")), qd, mo("="),
                      row(*[x for i in (1, 2) for x in (sub(mi("J"), row(mi("s"), mn(i))), sub(qd, mn(i)), mo("+"))]),
                      mo("⋯"), mo(","), space(1), dot(mi("p")), mo("="), v, mo("+"), w, mo("×"), mi("p"), mo(","),
                      space(1), _V("b"), mo("="), sub(mi("Ad", normal=True), _inv(_T())), _V())


def _comparison() -> str:
    ts = sup(mi("t"), mo("*"))
    e = mi("e")
    qd = dot(mi("q"))
    return math_block(e, fenced(ts), mo("="), hat(_V()), fenced(ts), mo("−"), sub(mi("J"), mi("s")),
                      fenced(row(mi("q"), fenced(ts))), qd, fenced(ts), mo(","), space(1), qd, mo("≈"),
                      frac(row(mi("q"), fenced(_t("k")), mo("−"), mi("q"), fenced(_t("k-1"))),
                           row(_t("k"), mo("−"), _t("k-1"))))


def method_equations(model: RobotModel, jacobian_mathml: str | None = None) -> list[tuple[str, str, str]]:
    """The method section as (heading, explanation, MathML) triples, heading and explanation as HTML
    (:func:`prose`: text with inline MathML).

    Args:
        model: The robot: its screw axes and home pose are printed from it.
        jacobian_mathml: Presentation MathML of the symbolic J_s(q) (from
            :func:`xsarm_twist.analysis.derive.format_mathml`); omitted when None.
    """
    out = [
        ("Quaternion (x, y, z, w) to rotation matrix",
         "ROS sends unit quaternions scalar last, (x, y, z, w) (pitfall 1: the textbook's scalar-first "
         "formula with ROS's order gives a wrong rotation). With the translation t this gives the "
         "homogeneous transform $T = T_{world\\,ee}$ of each TF sample.", _quaternion()),
        ("Twist from the transform and its derivative",
         "The spatial twist $𝒱_s = (ω_s, v_s)$ in world coordinates (MR eq. 3.70); $v_s$ is the velocity of the "
         "body point at the world origin, not of the gripper.", _twist_definition()),
    ]
    out.extend(_discrete_forms())
    out.append(("Screw axes and home pose of the " + model.name.upper(),
                f"From the URDF chain {model.base_frame} → {model.ee_frame} at q = 0: for a revolute joint with "
                "unit axis ω through the point q, S = (ω, −ω × q) (MR §4.1).",
                screw_table_html(model) + _home_pose(model)))
    out.append(("Forward kinematics by the product of exponentials",
                "MR eq. 4.14 and Rodrigues' formula (eq. 3.51).", _poe()))
    out.append(("Space Jacobian",
                "Column i is joint i's screw axis carried to the present configuration by the joints before it "
                "(MR eq. 5.11): the running product of all earlier exponentials, not only the previous one "
                "(pitfall 2).", _jacobian_columns()))
    if jacobian_mathml:
        out.append(("$J_s(q)$ of the " + model.name.upper() + " in closed form",
                    "Derived symbolically with sympy from the screw axes above (trigsimp); q = (waist, shoulder, "
                    "elbow, wrist_angle) [rad], lengths in m: the ω rows are in rad/s and the v rows in m/s per "
                    "rad/s of joint rate. The wrist does not appear: the last column of $J_s$ never depends on its "
                    "own joint.",
                    '<math display="block" class="wide">' + row(sub(mi("J"), mi("s")), fenced(mi("q")), mo("="),
                                                                 tidy_sympy_mathml(jacobian_mathml))
                    + "</math>"))
    out.append(("Twist and velocity equations",
                "The Jacobian twist, the velocity of the end-effector point (pitfall 12) and the body twist.",
                _twist_equations()))
    out.append(("What is compared",
                "Both twists at the same instant $t^*$ (the estimate's stamp), q interpolated there and $q̇$ the secant of "
                "the joint positions over the same pose interval (not the command sent now, pitfall 8).",
                _comparison()))
    return [(prose(h), prose(e), m) for h, e, m in out]


def _poe() -> str:
    return math_block(_T(), fenced(mi("q")), mo("="), _exp(_S("1"), _q("1")), _exp(_S("2"), _q("2")), mo("⋯"),
                      _exp(_S("n"), _q("n")), mi("M"), mo(","), space(1),
                      sup(mi("e", normal=True), row(_bracket(mi("ω")), mi("θ"))), mo("="), mi("I"), mo("+"),
                      mi("sin"), mi("θ"), _bracket(mi("ω")), mo("+"), fenced(row(mn(1), mo("−"), mi("cos"), mi("θ"))),
                      sup(_bracket(mi("ω")), mn(2)))


# ------------------------------------------------------------------ resolved rate (twist segments)
def _p_dot_rows() -> str:
    p, eye = mi("p"), mi("I")
    Jp = sub(mi("J"), dot(mi("p")))
    Jth = sub(mi("J"), mi("θ"))
    yee = sub(hat(mi("y")), text("ee"))
    Js = sub(mi("J"), mi("s"))
    return (math_block(dot(p), mo("="), sub(mi("v"), mi("s")), mo("+"), sub(mi("ω"), mi("s")), mo("×"), p, mo("="),
                       matrix([[row(mo("−"), _bracket(p)), eye]]), _V(), mo(","), space(1), Jp, mo("="),
                       matrix([[row(mo("−"), _bracket(p)), eye]]), Js)
            + math_block(dot(mi("θ")), mo("="), sup(yee, mi("T", normal=True)), sub(mi("ω"), mi("s")), mo(","),
                         space(1), Jth, mo("="), matrix([[sup(yee, mi("T", normal=True)), mn(0)]]), Js, mo(","),
                         space(1), sub(mi("J"), text("task")), mo("="), matrix([[Jp], [Jth]]), mo(","), space(1),
                         dot(mi("x")), mo("="), fenced(row(dot(p), mo(","), dot(mi("θ")))), mo("="),
                         sub(mi("J"), text("task")), dot(mi("q"))))


def _dls(epsilon: float, lambda_max: float, length_m: float) -> str:
    A, W, lam = mi("A"), mi("W"), mi("λ")
    sig = sub(mi("σ"), text("min"))
    eps = mi("ε")
    lam2 = sup(lam, mn(2))
    xcmd = sub(dot(mi("x")), text("cmd"))
    AT = sup(A, mi("T", normal=True))
    # λ² = 0 for σ_min ≥ ε and (1 − (σ_min/ε)²) λ_max² below: one formula with min(·, 1)
    cases = row(fenced(row(mn(1), mo("−"), sup(row(mi("min", normal=True), fenced(row(frac(sig, eps), mo(","),
                                                                                        mn(1)))), mn(2)))),
                sup(sub(lam, text("max")), mn(2)))
    return (math_block(A, mo("="), W, sub(mi("J"), text("task")), mo(","), space(0.6), W, mo("="),
                       row(mi("diag", normal=True), fenced(row(mn(1), mo(","), mn(1), mo(","), mn(1), mo(","),
                                                               mi("L")))), mo(","), space(1),
                       dot(mi("q")), mo("="), AT, _inv(fenced(row(A, AT, mo("+"), lam2, mi("I")))), W, xcmd, mo("="),
                       "<munder>" + mo("∑") + mi("i") + "</munder>",
                       frac(sub(mi("σ"), mi("i")), row(sup(sub(mi("σ"), mi("i")), mn(2)), mo("+"), lam2)),
                       sub(mi("v"), mi("i")), sup(sub(mi("u"), mi("i")), mi("T", normal=True)), W, xcmd)
            + math_block(lam2, mo("="), cases, mo(","), space(1), eps, mo("="), _num(epsilon), space(0.2),
                         text("m/rad"), mo(","), space(0.6), sub(lam, text("max")), mo("="), _num(lambda_max),
                         space(0.2), text("m/rad"), mo(","), space(0.6), mi("L"), mo("="), _num(length_m), space(0.2),
                         text("m")))


def _feedback(k_p: float, k_theta: float) -> str:
    x, xref, xmeas = mi("x"), sub(mi("x"), text("ref")), sub(mi("x"), text("meas"))
    K = mi("K")
    return math_block(sub(dot(x), text("cmd")), mo("="), sub(dot(x), text("ff")), mo("+"), K,
                      fenced(row(xref, mo("−"), xmeas)), mo(","), space(1), K, mo("="),
                      row(mi("diag", normal=True), fenced(row(sub(mi("K"), mi("p")), mo(","), sub(mi("K"), mi("p")),
                                                              mo(","), sub(mi("K"), mi("p")), mo(","),
                                                              sub(mi("K"), mi("θ"))))),
                      mo(","), space(0.6), sub(mi("K"), mi("p")), mo("="), _num(k_p), space(0.2), text("1/s"), mo(","),
                      space(0.6), sub(mi("K"), mi("θ")), mo("="), _num(k_theta), space(0.2), text("1/s")) + \
        math_block(xref, fenced(_t("k")), mo("="), xref, fenced(_t("k-1")), mo("+"),
                      "<msubsup>" + mo("∫", stretchy=False) + _t("k-1") + _t("k") + "</msubsup>",
                      sub(dot(x), text("ref")), space(0.15), mi("d", normal=True), mi("t"))


def resolved_rate_equations() -> list[tuple[str, str, str]]:
    """The method of the twist segments as (heading, explanation, MathML) triples (heading and explanation
    HTML, as in :func:`method_equations`), in the notation of
    :func:`method_equations`, with the solver's and the tracker's parameters from
    :mod:`xsarm_twist.core.resolved_rate`."""
    from xsarm_twist.core import resolved_rate as rr

    out = [
        ("Task rows: the gripper point's velocity and the pitch rate",
         "A twist segment asks for the velocity $ṗ$ of the ee_gripper_link origin in world and the pitch rate $θ̇$ "
         "(the four components a 4-joint arm can follow independently). $ṗ$ is not $v_s$, the velocity of the body "
         "point at the world origin (pitfall 12): the point rows are $[−[p]\\,I]\\,J_s$. The pitch rate is $ω_s$ "
         "along the gripper's y axis, about which shoulder, elbow and wrist turn; for the PX100 that row is (0, 1, 1, 1).",
         _p_dot_rows()),
        ("Damped least squares (singularity robust)",
         "The joint velocities minimise $‖W(J_{task}\\,q̇ − ẋ_{cmd})‖^2 + λ^2‖q̇‖^2$; W weighs a pitch of 1 rad like "
         "L metres, so the singular values $σ_i$ of A are in m/rad. Away from singularities ($σ_{min} ≥ ε$) λ = 0 "
         "and this is the exact inverse ($J_{task}$ is 4×4); the damping switches on as the smallest singular value "
         "falls below ε and grows to $λ_{max}$ at the singularity (Chiaverini, Siciliano & Egeland 1994; MoveIt "
         "Servo likewise scales its command down as the condition number grows), which bounds $‖q̇‖$ there and gives up the motion along the "
         "lost direction.", _dls(rr.DEFAULT_EPSILON, rr.DEFAULT_LAMBDA_MAX, rr.DEFAULT_PITCH_LENGTH_M)),
        ("Feed-forward plus feedback on the integrated reference path",
         "The reference $x_{ref} = (p_{ref}, θ_{ref})$ starts at the pose measured at the segment's first tick and "
         "integrates the dance's velocity; the command adds K times the path error to the feed-forward, so that "
         "drift from discrete commands, the servo ramp and quantised velocities decays as $e^{−K t}$ instead of "
         "accumulating. The joint velocities then pass the same safety filter as a joint segment's. The recorded "
         "path error $e = x_{ref} − x_{meas}$ is what the tables and the path figure show.",
         _feedback(rr.DEFAULT_GAIN_POSITION, rr.DEFAULT_GAIN_PITCH)),
    ]
    return [(prose(h), prose(e), m) for h, e, m in out]


# ------------------------------------------------------------------ prose: text with inline maths
#: Multi-letter names set upright as one identifier (any other ASCII run is one upright name too:
#: ``ref``, ``cmd``, ``world``); a single letter is italic.
_FUNCTIONS = ("det", "log", "exp", "sin", "cos", "min", "max", "diag", "Ad")
_ACCENTS = {"\u0307": "\u02d9", "\u0308": "\u00a8", "\u0302": "\u02c6"}
_FENCES = set("()[]|‖{}⟨⟩")
_SUBSCRIPTS = dict(zip("0123456789+−=()aehijklmnoprstuvxβγρφχ", "₀₁₂₃₄₅₆₇₈₉₊₋₌₍₎ₐₑₕᵢⱼₖₗₘₙₒₚᵣₛₜᵤᵥₓᵦᵧᵨᵩᵪ"))
_SUPERSCRIPTS = dict(zip("0123456789+−=()inT", "⁰¹²³⁴⁵⁶⁷⁸⁹⁺⁻⁼⁽⁾ⁱⁿᵀ"))


class _Tex:
    """A parser of the report's inline notation, a small subset of TeX (see :func:`tex`)."""

    def __init__(self, src: str):
        import unicodedata

        self.s = unicodedata.normalize("NFD", src)  # ṗ → p + U+0307: every accent is a mover
        self.i = 0

    def peek(self) -> str:
        return self.s[self.i] if self.i < len(self.s) else ""

    def expr(self, stop: str = "") -> list:
        items = []
        while self.i < len(self.s) and self.peek() != stop:
            if self.peek().isspace():
                self.i += 1
                continue
            items.append(self.scripts(self.atom()))
        if stop:
            if self.peek() != stop:
                raise ValueError(f"unbalanced {{ in {self.s!r}")
            self.i += 1
        return items

    def group(self) -> tuple:
        """The next atom, or a braced group, as an item."""
        while self.peek().isspace():
            self.i += 1
        if self.peek() == "{":
            self.i += 1
            return ("row", self.expr("}"))
        return self.atom()

    def atom(self) -> tuple:
        c = self.peek()
        if not c:
            raise ValueError(f"a script without a base in {self.s!r}")
        if c == "\\":
            j = self.i + 1
            while j < len(self.s) and self.s[j].isascii() and self.s[j].isalpha():
                j += 1
            name = self.s[self.i + 1:j] or self.s[j:j + 1]
            self.i = j if self.s[self.i + 1:j] else j + 1
            if name in ("dot", "ddot", "hat"):
                return self.accented(self.group(), {"dot": "\u02d9", "ddot": "\u00a8", "hat": "\u02c6"}[name])
            if name == "text":
                if self.peek() != "{":
                    raise ValueError(f"\\text needs {{…}} in {self.s!r}")
                end = self.s.index("}", self.i)
                t = self.s[self.i + 1:end]
                self.i = end + 1
                return ("text", t)
            if name in ("sqrt", "frac"):
                args = [self.group()] + ([self.group()] if name == "frac" else [])
                return (name, *args)
            if name == ",":
                return ("space", "0.17em")
            if name in ("{", "}"):
                return ("op", name)
            if name in _FUNCTIONS:
                return ("id_normal", name)
            raise ValueError(f"unknown \\{name} in {self.s!r}")
        if c == "{":
            self.i += 1
            return self.marks(("row", self.expr("}")))
        self.i += 1
        if c.isdigit():
            j = self.i
            while j < len(self.s) and (self.s[j].isdigit() or (self.s[j] == "." and j + 1 < len(self.s)
                                                                and self.s[j + 1].isdigit())):
                j += 1
            t = c + self.s[self.i:j]
            self.i = j
            return self.marks(("num", t))
        if c.isascii() and c.isalpha():
            j = self.i
            while j < len(self.s) and self.s[j].isascii() and self.s[j].isalpha():
                j += 1
            t = c + self.s[self.i:j]
            self.i = j
            return self.marks(("id", t))
        if c.isalpha():
            return self.marks(("id", c))
        if c == "ᵀ":
            return ("op", c)  # never a base: scripts() attaches it
        return self.marks(("op", c))

    def marks(self, item: tuple) -> tuple:
        """Combining accents after an atom (q̇, 𝒱̈, x̂) as accents over it."""
        while self.peek() in _ACCENTS:
            item = self.accented(item, _ACCENTS[self.peek()])
            self.i += 1
        return item

    @staticmethod
    def accented(item: tuple, accent: str) -> tuple:
        return ("accent", item, accent)

    def scripts(self, base: tuple) -> tuple:
        sub_, sup_ = None, None
        while True:
            c = self.peek()
            if c == "_" and sub_ is None:
                self.i += 1
                sub_ = self.group()
            elif c == "^" and sup_ is None:
                self.i += 1
                sup_ = self.group()
            elif c == "ᵀ" and sup_ is None:
                self.i += 1
                sup_ = ("id_normal", "T")
            else:
                break
        if sub_ is None and sup_ is None:
            return base
        return ("scripts", base, sub_, sup_)


def _unary(items: list, k: int) -> bool:
    """Whether the sign at ``items[k]`` is a unary one: first in its row, or after an operator or an
    opening fence (then it takes no space from what comes before it)."""
    if k == 0:
        return True
    prev = items[k - 1]
    return prev[0] == "op" and prev[1] not in ")]|‖}⟩"


def _render(item: tuple) -> str:
    kind = item[0]
    if kind == "row":
        return row(*(f'<mo form="prefix">{escape("−" if x[1] == "-" else x[1])}</mo>'
                     if x[0] == "op" and x[1] in "−-+" and _unary(item[1], k) else _render(x)
                     for k, x in enumerate(item[1])))
    if kind == "id":
        return mi(item[1])
    if kind == "id_normal":
        return mi(item[1], normal=True)
    if kind == "num":
        return mn(item[1])
    if kind == "text":
        return text(item[1])
    if kind == "space":
        return f'<mspace width="{item[1]}"></mspace>'
    if kind == "op":
        c = item[1]
        if c in _FENCES:  # tight in every browser: no operator spacing inside a pair of fences
            return f'<mo stretchy="false" lspace="0em" rspace="0em">{escape(c)}</mo>'
        if c == "/":
            return f'<mo lspace="0em" rspace="0em">{escape(c)}</mo>'
        return mo("−" if c == "-" else c)
    if kind == "accent":
        accent = item[2]
        return f'<mover accent="true">{_render(item[1])}<mo stretchy="false">{accent}</mo></mover>'
    if kind == "sqrt":
        return f"<msqrt>{_render(item[1])}</msqrt>"
    if kind == "frac":
        return frac(_render(item[1]), _render(item[2]))
    if kind == "scripts":
        base, s, p = _render(item[1]), item[2], item[3]
        if s is not None and p is not None:
            return f"<msubsup>{base}{_render(s)}{_render(p)}</msubsup>"
        return sub(base, _render(s)) if s is not None else sup(base, _render(p))
    raise ValueError(f"unknown item {kind}")  # pragma: no cover - the parser makes only the kinds above


def tex(src: str) -> str:
    """Inline MathML of the report's notation, a small subset of TeX.

    A single letter is an italic identifier, a run of ASCII letters one upright name (``log``,
    ``ref``); ``_`` and ``^`` take the next atom or a ``{…}`` group; ``ᵀ`` is an upright
    superscript T; combining accents after an atom (q̇, 𝒱̈, x̂) and ``\\dot{…}``, ``\\ddot{…}``,
    ``\\hat{…}`` are ``<mover accent="true">``; ``\\text{…}``, ``\\sqrt{…}``, ``\\frac{…}{…}``,
    ``\\,`` (a thin space); any other character is an operator, fences without spacing.

    Example:
        >>> tex("J_s(q) q̇").count("<msub>"), tex("J_s(q) q̇").count('<mover accent="true">')
        (1, 1)

    Raises:
        ValueError: unbalanced braces, a script without a base or an unknown command.
    """
    return "<math>" + _render(("row", _Tex(src).expr())) + "</math>"


def literal(text: str) -> str:
    """``text`` (a name from a recording) for a :func:`prose` source: its ``$`` and ``\\`` stay what they are."""
    return str(text).replace("\\", "\\\\").replace("$", "\\$")


def _split_prose(src: str) -> list[str]:
    """Text and maths of a :func:`prose` source, alternating (text first); ``\\$`` and ``\\\\`` in the text
    are a literal ``$`` and ``\\``."""
    parts, buf, k = [], [], 0
    while k < len(src):
        c = src[k]
        if c == "\\" and k + 1 < len(src) and src[k + 1] in "$\\" and len(parts) % 2 == 0:
            buf.append(src[k + 1])
            k += 2
            continue
        if c == "$":
            parts.append("".join(buf))
            buf = []
        else:
            buf.append(c)
        k += 1
    parts.append("".join(buf))
    if len(parts) % 2 == 0:
        raise ValueError(f"unbalanced $ in {src!r}")
    return parts


def prose(src: str) -> str:
    """HTML of a sentence with inline maths between ``$…$`` (:func:`tex`); the text is escaped, and a name
    put in with :func:`literal` stays text whatever it holds.

    Example:
        >>> prose("the twist $𝒱_s$ & more").startswith("the twist <math>")
        True
        >>> prose("cost " + literal("$5"))
        'cost $5'
    """
    return "".join(escape(p, quote=False) if k % 2 == 0 else tex(p) for k, p in enumerate(_split_prose(src)))


def _plain_item(item: tuple) -> str:
    import unicodedata

    kind = item[0]
    if kind == "row":
        return "".join(_plain_item(x) for x in item[1])
    if kind in ("id", "id_normal", "num", "text"):
        return item[1]
    if kind == "space":
        return "\u2009"
    if kind == "op":
        c = {"-": "−"}.get(item[1], item[1])
        return f" {c} " if c in "=−+×≈≤≥" else c
    if kind == "accent":
        mark = {"\u02d9": "\u0307", "\u00a8": "\u0308", "\u02c6": "\u0302"}[item[2]]
        return unicodedata.normalize("NFC", _plain_item(item[1]) + mark)
    if kind == "sqrt":
        return "√(" + _plain_item(item[1]) + ")"
    if kind == "frac":
        return _plain_item(item[1]) + "/" + _plain_item(item[2])
    base = _plain_item(item[1])
    out = base
    for script, table in ((item[2], _SUBSCRIPTS), (item[3], _SUPERSCRIPTS)):
        if script is None:
            continue
        t = _plain_item(script)
        out += "".join(table[c] for c in t) if all(c in table for c in t) else ("_" if table is _SUBSCRIPTS
                                                                             else "^") + t
    return out


def plain(src: str) -> str:
    """A sentence of :func:`prose` as plain Unicode text (alt texts): scripts as Unicode sub- and
    superscripts where every character has one (J_s → Jₛ), else written out with ``_``/``^``.

    Example:
        >>> plain("the error $J_s(q) q̇$")
        'the error Jₛ(q)q̇'
    """
    return "".join(p if k % 2 == 0 else "".join(_plain_item(x) for x in _Tex(p).expr())
                   for k, p in enumerate(_split_prose(src)))
