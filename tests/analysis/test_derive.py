"""The symbolic J_s(q): equal to the numeric Jacobian, to finite differences of FK, and printable."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp

from tests.analysis.helpers import run_cli
from xsarm_twist.analysis.derive import (
    entries_as_strings,
    format_latex,
    format_markdown,
    format_plain,
    jacobian_space_function,
    joint_symbols,
    symbolic_jacobian_space,
)
from xsarm_twist.core.kinematics import fk_space, jacobian_space
from xsarm_twist.core.lie import inverse_se3, vee6
from xsarm_twist.core.model import px100_model


@pytest.fixture(scope="module")
def model():
    return px100_model()


@pytest.fixture(scope="module")
def J(model):
    return symbolic_jacobian_space(model)


def _random_q(model, n, seed):
    rng = np.random.default_rng(seed)
    # beyond the limits too: the formula must hold for any angle
    return rng.uniform(model.lower - 1.0, model.upper + 1.0, size=(n, model.n))


def test_equals_the_numeric_jacobian_at_200_random_configurations(model, J):
    f = jacobian_space_function(model)
    q = _random_q(model, 200, seed=5)
    for qk in q:  # one at a time ...
        np.testing.assert_allclose(f(qk), jacobian_space(model, qk), rtol=0, atol=1e-12)
    np.testing.assert_allclose(f(q), jacobian_space(model, q), rtol=0, atol=1e-12)  # ... and as a batch


def test_equals_finite_differences_of_fk(model):
    # an oracle that shares no code with either Jacobian: [V_s] = Ṫ T⁻¹ by central differences
    f = jacobian_space_function(model)
    h = 1e-6
    for qk in _random_q(model, 10, seed=11):
        T_inv = inverse_se3(fk_space(model, qk))
        cols = []
        for i in range(model.n):
            dq = np.zeros(model.n)
            dq[i] = h
            Tdot = (fk_space(model, qk + dq) - fk_space(model, qk - dq)) / (2 * h)
            cols.append(vee6(Tdot @ T_inv))
        np.testing.assert_allclose(f(qk), np.array(cols).T, atol=1e-8)


def test_structure_waist_column_is_S1_and_no_column_depends_on_its_own_joint(model, J):
    assert J.shape == (6, model.n)
    assert list(J[:, 0]) == [sp.Integer(x) for x in (0, 0, 1, 0, 0, 0)]
    q = joint_symbols(model.n)
    for i in range(model.n):
        for k in range(i, model.n):  # column i depends on q1 … q_{i-1} only (MR eq. 5.11)
            assert not J[:, i].has(q[k]), (i, k)
    # the closed form combines the angles: sin(q2 + q3) appears, not a product of sines and cosines
    assert J[5, 3].has(sp.cos(q[1] + q[2]))


def test_printed_forms(model, J):
    s = entries_as_strings(J)
    assert s[3][1] == "-0.0931*cos(q1)" and s[0][1] == "-sin(q1)" and s[2][0] == "1"
    plain = format_plain(J, model.joint_names)
    assert "column 4 (wrist_angle)" in plain and "0.1*cos(q2 + q3)" in plain
    latex = format_latex(J)
    assert latex.startswith("J_s(q) = \\begin{bmatrix}") and latex.endswith("\\end{bmatrix}")
    md = format_markdown(J, model.joint_names)
    assert md.count("\n|") >= 7 and "$\\omega_x$" in md


def test_derive_command_formats(capsys):
    code, out, err = run_cli(capsys, "derive", "--json")
    assert code == 0 and err == ""
    r = json.loads(out)
    assert r["joint_names"] == ["waist", "shoulder", "elbow", "wrist_angle"]
    assert len(r["J_space"]) == 6 and all(len(row) == 4 for row in r["J_space"])
    # the JSON strings evaluate back to the matrix
    q1, q2, q3, q4 = sp.symbols("q1:5", real=True)
    M = sp.Matrix([[sp.sympify(e, locals={"q1": q1, "q2": q2, "q3": q3, "q4": q4}) for e in row]
                   for row in r["J_space"]])
    qv = [0.3, -0.4, 0.5, 0.1]
    num = np.array(M.subs(dict(zip((q1, q2, q3, q4), qv))).evalf(), dtype=float)
    np.testing.assert_allclose(num, jacobian_space(px100_model(), qv), atol=1e-12)
    for flag, marker in (("--latex", "\\begin{bmatrix}"), ("--markdown", "| $v_z$ |"), (None, "column 1 (waist)")):
        code, out, _ = run_cli(capsys, "derive", *([flag] if flag else []))
        assert code == 0 and marker in out
    code, _, err = run_cli(capsys, "derive", "--latex", "--markdown")
    assert code == 2 and "not allowed with" in err
