"""Tests of the whitelisted expression language for dance velocity profiles."""

from __future__ import annotations

import ast
import builtins
import doctest
import math
import time

import numpy as np
import pytest

from xsarm_twist.core.dance import expressions
from xsarm_twist.core.dance.expressions import (
    MAX_EXPONENT,
    MAX_LENGTH,
    Expression,
    ExpressionError,
    parse_expression,
)

T_GRID = np.linspace(0.0, 7.3, 41)
S_GRID = np.linspace(0.0, 2.9, 41)

# (expression, the same formula written with Python's math module)
REFERENCE = [
    ("0.3", lambda t, s: 0.3),
    ("t", lambda t, s: t),
    ("-s", lambda t, s: -s),
    ("+s - -t", lambda t, s: s + t),
    ("sin(2*pi*t)", lambda t, s: math.sin(2 * math.pi * t)),
    ("0.5*(1 - cos(2*pi*s/3))", lambda t, s: 0.5 * (1 - math.cos(2 * math.pi * s / 3))),
    ("tan(0.2*t)", lambda t, s: math.tan(0.2 * t)),
    ("exp(-s/4)*e", lambda t, s: math.exp(-s / 4) * math.e),
    ("log(1 + t)", lambda t, s: math.log(1 + t)),
    ("sqrt(t + s)", lambda t, s: math.sqrt(t + s)),
    ("abs(t - 3)", lambda t, s: abs(t - 3)),
    ("tanh(s - 1)", lambda t, s: math.tanh(s - 1)),
    ("sign(t - 2)", lambda t, s: float(np.sign(t - 2))),
    ("min(t, s, 1.5)", lambda t, s: min(t, s, 1.5)),
    ("max(t - 4, s - 1)", lambda t, s: max(t - 4, s - 1)),
    ("clip(t - 3, -0.5, 0.5)", lambda t, s: min(max(t - 3, -0.5), 0.5)),
    ("s**2 - t**0.5 + 2**-1", lambda t, s: s**2 - t**0.5 + 0.5),
    ("-s**2", lambda t, s: -(s**2)),  # ** binds tighter than unary minus, as in Python
    ("2**3**2", lambda t, s: 2.0 ** 9.0),  # right-associative
    ("t/(1 + s)", lambda t, s: t / (1 + s)),
    ("smoothstep(s/2)", lambda t, s: (lambda x: x * x * (3 - 2 * x))(min(max(s / 2, 0), 1))),
    ("0.6*pi*s/4*cos(pi*s**2/8)", lambda t, s: 0.6 * math.pi * s / 4 * math.cos(math.pi * s**2 / 8)),
]


@pytest.mark.parametrize(("text", "reference"), REFERENCE, ids=[r[0] for r in REFERENCE])
def test_values_match_python_math_on_a_grid(text, reference):
    e = parse_expression(text)
    for t in T_GRID:
        for s in S_GRID[::5]:
            assert e.evaluate(float(t), float(s)) == pytest.approx(reference(t, s), rel=1e-13,
                                                                    abs=1e-13)


@pytest.mark.parametrize("text", [r[0] for r in REFERENCE])
def test_vectorised_evaluation_equals_scalar(text):
    e = parse_expression(text)
    tt, ss = np.meshgrid(T_GRID, S_GRID, indexing="ij")
    vector = e.evaluate(tt, ss)
    assert vector.shape == tt.shape and vector.dtype == np.float64
    scalar = np.array([[e.evaluate(float(a), float(b)) for a, b in zip(ra, rb)]
                       for ra, rb in zip(tt, ss)])
    np.testing.assert_allclose(vector, scalar, rtol=1e-14, atol=1e-14)


def test_broadcasting_and_scalar_types():
    e = parse_expression("t + 10*s")
    np.testing.assert_array_equal(e.evaluate(np.array([0.0, 1.0]), 2.0), [20.0, 21.0])
    assert isinstance(e.evaluate(1, 2), float)
    assert isinstance(e.evaluate(np.float64(1.0), np.array(2.0)), float)
    # A constant expression still returns an array of the inputs' shape.
    np.testing.assert_array_equal(parse_expression("2*pi").evaluate(np.zeros(3), np.zeros(3)),
                                  np.full(3, 2 * math.pi))


def test_constants_are_folded_and_variables_reported():
    e = parse_expression("2*pi")
    assert e.is_constant and e.constant_value == 2 * math.pi and e.variables == frozenset()
    assert parse_expression("sin(t)").variables == {"t"}
    assert parse_expression("s*t").variables == {"s", "t"}
    assert not parse_expression("0*s").is_constant  # no algebraic simplification
    assert parse_expression(" sin(s) ").text == "sin(s)"


def test_long_sums_are_accepted():
    e = parse_expression(" + ".join(f"{k}*s" for k in range(1, 46)))  # 45 terms, 44 levels deep
    assert e.evaluate(0.0, 1.0) == pytest.approx(45 * 46 / 2)


def test_function_edge_values():
    f = parse_expression
    assert f("sign(0)").constant_value == 0.0
    assert f("sign(-3)").constant_value == -1.0
    assert f("smoothstep(-1)").constant_value == 0.0
    assert f("smoothstep(0.5)").constant_value == 0.5
    assert f("smoothstep(7)").constant_value == 1.0
    assert f("clip(5, -1, 2)").constant_value == 2.0
    assert f("min(3, 1, 2)").constant_value == 1.0 and f("max(3, 1, 2, 7)").constant_value == 7.0


FORBIDDEN = [
    ("__import__('os')", r"unknown function '__import__' at column 1; allowed functions: sin"),
    ("t.__class__", r"attribute access not allowed .* at column 1"),
    ("t.real", r"attribute access not allowed"),
    ("[1][0]", r"subscripts not allowed"),
    ("lambda: 1", r"lambda not allowed"),
    ("'a'", r"strings not allowed"),
    ("f'{t}'", r"strings not allowed"),
    ("open", r"unknown name 'open' at column 1; allowed: t, s, pi, e, sin"),
    ("open('/etc/passwd')", r"unknown function 'open'"),
    ("9**9**9", r"exponent 3.8742e\+08 too large .* \|exponent\| must be <= 100"),
    ("2**t**200", r"exponent 200 too large .* at column 4"),
    ("[t for t in s]", r"comprehensions not allowed"),
    ("(t for t in s)", r"generator expressions not allowed"),
    ("{1: t}", r"dicts not allowed"),
    ("t, s", r"tuples not allowed"),
    ("t < 1", r"comparisons not allowed"),
    ("t and s", r"and/or not allowed"),
    ("t if s else 1", r"if/else expressions not allowed"),
    ("(a := 1)", r"assignment \(:=\) not allowed"),
    ("not t", r"operator 'not' not allowed"),
    ("~t", r"operator '~' not allowed"),
    ("t % 2", r"operator not allowed"),
    ("t // 2", r"operator not allowed"),
    ("True", r"the constant True not allowed"),
    ("None", r"the constant None not allowed"),
    ("1j", r"the constant 1j not allowed"),
    ("1e999", r"number too large"),
    ("sin", r"'sin' is a function: call it as sin\(...\)"),
    ("t(1)", r"'t' is not a function"),
    ("sin(t)(s)", r"only the listed functions may be called"),
    ("sin(x=t)", r"keyword arguments not allowed"),
    ("sin(*t)", r"starred arguments not allowed"),
    ("clip(t, 1)", r"clip\(\) takes 3 argument\(s\), got 2"),
    ("sin(t, s)", r"sin\(\) takes 1 argument\(s\), got 2"),
    ("max(t)", r"max\(\) takes at least 2 argument\(s\), got 1"),
    ("1/0", r"cannot evaluate: division by zero"),
    ("sqrt(-1)", r"cannot evaluate: math domain error"),
    ("(-8)**(1/3)", r"cannot evaluate: math domain error"),
    ("exp(1000)", r"cannot evaluate: result too large"),
    ("1e300*1e300", r"evaluates to inf"),
    ("t +* 2", r"syntax error at column 4"),
    ("t s", r"syntax error"),
    ("x = 1", r"syntax error"),
    ("", r"empty expression"),
    ("   ", r"empty expression"),
    ("1" * (MAX_LENGTH + 1), r"expression too long \(501 > 500 characters\)"),
    ("max(" + "t," * 200 + "t)", r"expression too complex \(more than 200 elements\)"),
    ("-" * 120 + "t", r"nested too deeply \(more than 100 levels\)"),
]


@pytest.mark.parametrize(("text", "match"), FORBIDDEN, ids=[f[0][:30] for f in FORBIDDEN])
def test_forbidden_constructs_are_rejected_with_a_message(text, match):
    with pytest.raises(ExpressionError, match=match):
        parse_expression(text)


def test_error_names_token_and_column_and_lists_allowed_names():
    with pytest.raises(ExpressionError) as info:
        parse_expression("sin(time)")
    assert str(info.value) == ("unknown name 'time' at column 5; allowed: t, s, pi, e, sin, cos, "
                               "tan, exp, log, sqrt, tanh, abs, sign, min, max, clip, smoothstep")
    assert (info.value.column, info.value.token, info.value.text) == (5, "time", "sin(time)")
    assert isinstance(info.value, ValueError)


def test_columns_count_in_the_callers_text_with_leading_blanks():
    with pytest.raises(ExpressionError, match="at column 7;") as info:
        parse_expression("  1 + time")
    assert info.value.column == 7 and info.value.token == "time"
    with pytest.raises(ExpressionError, match="syntax error at column 6"):
        parse_expression("  t +* 2")


def test_line_breaks_from_folded_yaml_are_spaces():
    assert parse_expression("0.5 *\n sin(s)").evaluate(0.0, math.pi / 2) == pytest.approx(0.5)


def test_non_string_input_is_rejected():
    with pytest.raises(ExpressionError, match="must be a string, got int"):
        parse_expression(3)


RUNTIME = [
    ("sqrt(s - 1)", 0.5, 0.5, r"expression 'sqrt\(s - 1\)': math domain error .* at t=0.5 s, s=0.5 s"),
    ("log(s)", 0.0, 0.0, r"math domain error"),
    ("1/s", 1.0, 0.0, r"division by zero at t=1 s, s=0 s"),
    ("exp(t)", 2000.0, 0.0, r"result too large"),
    ("t*1e300*1e300", 1.0, 0.0, r"non-finite result inf"),
    ("t**s", 2.0, 2.0 * MAX_EXPONENT, r"exponent 200 outside \|exponent\| <= 100"),
    ("s**0.5", 1.0, -1.0, r"math domain error"),
]


@pytest.mark.parametrize(("text", "t", "s", "match"), RUNTIME, ids=[r[0] for r in RUNTIME])
def test_evaluation_errors_name_the_expression_and_instant(text, t, s, match):
    e = parse_expression(text)
    with pytest.raises(ExpressionError, match=match):
        e.evaluate(t, s)
    # The vectorised path refuses the same input (never returns NaN or inf).
    with pytest.raises(ExpressionError, match=r"non-finite result|exponent"):
        e.evaluate(np.array([1.0, t]), np.array([1.0, s]))


def test_vectorised_error_reports_first_bad_sample():
    with pytest.raises(ExpressionError, match=r"at t=2 s, s=0.5 s") as info:
        parse_expression("sqrt(s - 1)").evaluate(np.array([1.0, 2.0, 3.0]),
                                                 np.array([1.5, 0.5, 0.2]))
    assert "2 of 3 samples" in str(info.value)


def test_exponent_limit_is_inclusive():
    assert parse_expression(f"1.001**{MAX_EXPONENT:g}").constant_value == pytest.approx(
        1.001 ** MAX_EXPONENT)
    assert parse_expression("t**s").evaluate(1.5, MAX_EXPONENT) == pytest.approx(
        1.5 ** MAX_EXPONENT)


def test_only_ast_parsing_ever_calls_compile(monkeypatch):
    """User text reaches ``compile`` only through ``ast.parse`` (AST only, no bytecode)."""
    real_compile = builtins.compile
    calls = []

    def guarded_compile(source, filename, mode, flags=0, *args, **kwargs):
        calls.append(flags)
        assert flags & ast.PyCF_ONLY_AST, "compile() asked for bytecode"
        return real_compile(source, filename, mode, flags, *args, **kwargs)

    def no_eval(*args, **kwargs):
        raise AssertionError("eval/exec called")

    monkeypatch.setattr(builtins, "compile", guarded_compile)
    monkeypatch.setattr(builtins, "eval", no_eval)
    monkeypatch.setattr(builtins, "exec", no_eval)
    e = parse_expression("0.3*sin(2*pi*t) + s**2")
    assert e.evaluate(0.25, 1.0) == pytest.approx(1.3)
    e.evaluate(np.array([0.25]), np.array([1.0]))
    assert calls, "expected ast.parse to go through compile(..., PyCF_ONLY_AST)"


def test_from_number_and_equality():
    assert Expression.from_number(1).constant_value == 1.0
    assert Expression.from_number(1) == parse_expression("1.0")
    assert parse_expression("sin(t)") == parse_expression(" sin(t)")
    assert parse_expression("sin(t)") != parse_expression("sin(s)")
    assert len({parse_expression("2"), Expression.from_number(2.0)}) == 1
    for bad in (float("nan"), float("inf"), True, "1"):
        with pytest.raises(ExpressionError):
            Expression.from_number(bad)


def test_scalar_evaluation_is_fast():
    """The commander evaluates each joint's expression every period; aim: >= 100k evals/s."""
    e = parse_expression("0.3*sin(2*pi*t) + 0.1*(1 - cos(pi*s/2))")
    n = 20000
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        for k in range(n):
            e.evaluate(k * 1e-3, k * 5e-4)
        best = min(best, time.perf_counter() - start)
    assert n / best >= 100_000, f"{n / best:.0f} evaluations/s"


def test_docstring_examples():
    result = doctest.testmod(expressions)
    assert result.attempted > 0 and result.failed == 0
