"""A small, safe expression language for joint-velocity profiles in dance files.

An expression is a formula in two time variables, both in seconds:

=========  =================================================================
``t``      time since the dance started [s]
``s``      time since the current segment started [s]
=========  =================================================================

Allowed: numbers (``2``, ``0.5``, ``1e-3``), the names ``t``, ``s``, ``pi``, ``e``, the operators
``+ - * / **`` (``**`` binds tighter than unary minus, as in Python: ``-s**2 == -(s**2)``), unary
``+``/``-``, parentheses, and these functions:

==================  ==============================================================
``sin cos tan``     trigonometry [rad]
``exp log sqrt``    ``log`` is the natural logarithm
``tanh abs sign``   ``sign(0) == 0``
``min(a, b, ...)``  two or more arguments; ``max`` likewise
``clip(x, lo, hi)`` ``min(max(x, lo), hi)``
``smoothstep(x)``   ``3x² − 2x³`` of ``x`` clipped to [0, 1]: a 0→1 ramp with zero slope at
                    both ends
==================  ==============================================================

Anything else (attribute access, subscripts, strings, lambdas, comprehensions, comparisons, other
names or functions) is rejected when the expression is parsed, with an :class:`ExpressionError`
that names the offending text, its column (1-based) and what is allowed.

How it is kept safe: the text is parsed with :mod:`ast` and only a whitelist of node types is
accepted; the tree is turned into nested Python closures over ``math`` (scalars) or ``numpy``
(arrays). User text is never passed to ``eval``, ``exec`` or ``compile``. Inputs are bounded: at
most :data:`MAX_LENGTH` characters, :data:`MAX_NODES` tree nodes and :data:`MAX_DEPTH` nesting;
every number is a float (no unbounded integer arithmetic); a power's exponent must satisfy
``|exponent| <= MAX_EXPONENT``. Sub-expressions without ``t`` or ``s`` are folded to constants at
parse time, so ``9**9**9`` or ``1/0`` fail there. At evaluation, a domain error (``sqrt(-1)``),
a division by zero or any non-finite result raises :class:`ExpressionError` naming ``t`` and ``s``:
a velocity command is never NaN or infinite.

Example:
    >>> f = parse_expression("0.5*sin(2*pi*s)")
    >>> round(f.evaluate(3.25, 0.25), 12)
    0.5
    >>> sorted(f.variables)
    ['s']
    >>> f.evaluate(np.array([0.0, 0.25]), np.array([0.0, 0.25])).round(12).tolist()
    [0.0, 0.5]
"""

from __future__ import annotations

import ast
import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = [
    "CONSTANTS",
    "FUNCTIONS",
    "MAX_DEPTH",
    "MAX_EXPONENT",
    "MAX_LENGTH",
    "MAX_NODES",
    "VARIABLES",
    "Expression",
    "ExpressionError",
    "parse_expression",
]

MAX_LENGTH = 500
"""Longest accepted expression text [characters]."""
MAX_NODES = 200
"""Most syntax-tree nodes in one expression."""
MAX_DEPTH = 100
"""Deepest nesting of operators and calls in one expression."""
MAX_EXPONENT = 100.0
"""Largest accepted ``|exponent|`` of ``**``; larger ones are refused (``9**9**9``)."""

VARIABLES = ("t", "s")
CONSTANTS = {"pi": math.pi, "e": math.e}

_Fn = Callable[[Any, Any], Any]


class ExpressionError(ValueError):
    """An expression is malformed, uses something not allowed, or evaluates to a non-finite value.

    Attributes:
        text: The expression text.
        column: 1-based column of the offending token in ``text``, or None (evaluation errors).
        token: The offending source text, or None.
    """

    def __init__(self, message: str, text: str = "", column: int | None = None,
                 token: str | None = None) -> None:
        super().__init__(message)
        self.text = text
        self.column = column
        self.token = token


class _EvalError(Exception):
    """Raised inside the closures; turned into ExpressionError with the t, s context."""


# ----------------------------------------------------------------------------- function tables
def _nan_in(args: tuple[float, ...]) -> bool:
    return any(a != a for a in args)  # NaN is the only float not equal to itself


def _min(*args: float) -> float:
    return math.nan if _nan_in(args) else min(args)


def _max(*args: float) -> float:
    return math.nan if _nan_in(args) else max(args)


def _clip(x: float, lo: float, hi: float) -> float:
    return _min(_max(x, lo), hi)


def _sign(x: float) -> float:
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0 if x == 0.0 else math.nan


def _smoothstep(x: float) -> float:
    c = _clip(x, 0.0, 1.0)
    return c * c * (3.0 - 2.0 * c)


def _pow(base: float, exponent: float) -> float:
    if not abs(exponent) <= MAX_EXPONENT:
        raise _EvalError(f"exponent {exponent:g} outside |exponent| <= {MAX_EXPONENT:g}")
    return math.pow(base, exponent)  # ValueError for (-8) ** 0.5, OverflowError for 1e200 ** 2


def _vmin(*args: Any) -> Any:
    return functools.reduce(np.minimum, args)


def _vmax(*args: Any) -> Any:
    return functools.reduce(np.maximum, args)


def _vclip(x: Any, lo: Any, hi: Any) -> Any:
    return np.minimum(np.maximum(x, lo), hi)


def _vsmoothstep(x: Any) -> Any:
    c = np.clip(x, 0.0, 1.0)
    return c * c * (3.0 - 2.0 * c)


def _vpow(base: Any, exponent: Any) -> Any:
    if not np.all(np.abs(exponent) <= MAX_EXPONENT):
        bad = np.asarray(exponent)[~(np.abs(exponent) <= MAX_EXPONENT)].flat[0]
        raise _EvalError(f"exponent {bad:g} outside |exponent| <= {MAX_EXPONENT:g}")
    return np.power(base, exponent)


# name: (min arity, max arity or None for variadic, scalar implementation, array implementation)
FUNCTIONS: dict[str, tuple[int, int | None, Callable[..., Any], Callable[..., Any]]] = {
    "sin": (1, 1, math.sin, np.sin),
    "cos": (1, 1, math.cos, np.cos),
    "tan": (1, 1, math.tan, np.tan),
    "exp": (1, 1, math.exp, np.exp),
    "log": (1, 1, math.log, np.log),
    "sqrt": (1, 1, math.sqrt, np.sqrt),
    "tanh": (1, 1, math.tanh, np.tanh),
    "abs": (1, 1, math.fabs, np.abs),
    "sign": (1, 1, _sign, np.sign),
    "min": (2, None, _min, _vmin),
    "max": (2, None, _max, _vmax),
    "clip": (3, 3, _clip, _vclip),
    "smoothstep": (1, 1, _smoothstep, _vsmoothstep),
}
"""The callable functions: name → (min arity, max arity or None, scalar impl, numpy impl)."""

_ALLOWED_NAMES = ", ".join([*VARIABLES, *CONSTANTS, *FUNCTIONS])
_ALLOWED_SUMMARY = (
    "expressions may use numbers, t, s, pi, e, + - * / **, parentheses and the functions "
    + ", ".join(FUNCTIONS)
)
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}

# Human names for constructs people try; anything else gets its class name.
_FORBIDDEN = {
    ast.Attribute: "attribute access",
    ast.Subscript: "subscripts",
    ast.Lambda: "lambda",
    ast.ListComp: "comprehensions",
    ast.SetComp: "comprehensions",
    ast.DictComp: "comprehensions",
    ast.GeneratorExp: "generator expressions",
    ast.List: "lists",
    ast.Tuple: "tuples",
    ast.Set: "sets",
    ast.Dict: "dicts",
    ast.Compare: "comparisons",
    ast.BoolOp: "and/or",
    ast.IfExp: "if/else expressions",
    ast.NamedExpr: "assignment (:=)",
    ast.JoinedStr: "strings",
    ast.Starred: "starred arguments",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
    ast.Slice: "slices",
}


# ----------------------------------------------------------------------------- compiler
class _Node:
    """A compiled sub-expression: either a constant or a closure ``f(t, s)``."""

    __slots__ = ("const", "fn")

    def __init__(self, fn: _Fn | None = None, const: float | None = None) -> None:
        self.fn = fn
        self.const = const


class _Compiler:
    """Validates an ``ast`` tree against the whitelist and builds closures for it."""

    def __init__(self, text: str, vector: bool, lead: int = 0) -> None:
        self.text = text  # stripped of leading blanks, which ``ast`` rejects
        self.lead = lead  # how many were stripped, to report columns in the caller's text
        self.vector = vector
        self.pow = _vpow if vector else _pow
        self.variables: set[str] = set()
        self.nodes = 0

    def error(self, message: str, node: ast.AST, allowed: str = _ALLOWED_SUMMARY) -> ExpressionError:
        column = getattr(node, "col_offset", None)
        column = None if column is None else column + 1 + self.lead
        token = ast.get_source_segment(self.text, node)
        where = f" at column {column}" if column is not None else ""
        short = token if token is None or len(token) <= 40 else token[:37] + "..."
        shown = f" ({short!r})" if token is not None and token not in message else ""
        return ExpressionError(f"{message}{shown}{where}; {allowed}", self.text, column, token)

    def fold(self, fn: _Fn, node: ast.AST) -> _Node:
        """Evaluate a sub-expression that uses neither t nor s once, now."""
        try:
            value = fn(0.0, 0.0)
        except (_EvalError, ArithmeticError, ValueError) as exc:
            raise self.error(f"cannot evaluate: {_describe(exc)}", node) from None
        with np.errstate(all="ignore"):
            value = float(value)
        if not math.isfinite(value):
            raise self.error(f"evaluates to {value}", node)
        return _Node(const=value)

    def compile(self, node: ast.AST, depth: int = 0) -> _Node:
        self.nodes += 1
        if self.nodes > MAX_NODES:
            raise self.error(f"expression too complex (more than {MAX_NODES} elements)", node,
                             "simplify it")
        if depth > MAX_DEPTH:
            raise self.error(f"expression nested too deeply (more than {MAX_DEPTH} levels)", node,
                             "simplify it")
        if isinstance(node, ast.Constant):
            return self.constant(node)
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.UnaryOp):
            return self.unary(node, depth)
        if isinstance(node, ast.BinOp):
            return self.binop(node, depth)
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        what = _FORBIDDEN.get(type(node), f"'{type(node).__name__}'")
        raise self.error(f"{what} not allowed", node)

    def constant(self, node: ast.Constant) -> _Node:
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            what = "strings" if isinstance(value, (str, bytes)) else f"the constant {value!r}"
            raise self.error(f"{what} not allowed", node)
        try:
            number = float(value)
        except OverflowError:
            raise self.error("number too large", node) from None
        if not math.isfinite(number):
            raise self.error("number too large", node)
        return _Node(const=number)

    def name(self, node: ast.Name) -> _Node:
        ident = node.id
        if ident in CONSTANTS:
            return _Node(const=CONSTANTS[ident])
        if ident == "t":
            self.variables.add("t")
            return _Node(fn=lambda t, s: t)
        if ident == "s":
            self.variables.add("s")
            return _Node(fn=lambda t, s: s)
        if ident in FUNCTIONS:
            raise self.error(f"'{ident}' is a function: call it as {ident}(...)", node)
        raise self.error(f"unknown name '{ident}'", node, "allowed: " + _ALLOWED_NAMES)

    def unary(self, node: ast.UnaryOp, depth: int) -> _Node:
        if not isinstance(node.op, (ast.UAdd, ast.USub)):
            symbol = {ast.Not: "not", ast.Invert: "~"}.get(type(node.op), type(node.op).__name__)
            raise self.error(f"operator '{symbol}' not allowed", node,
                             "allowed operators: + - * / ** and unary + -")
        operand = self.compile(node.operand, depth + 1)
        if isinstance(node.op, ast.UAdd):
            return operand
        if operand.const is not None:
            return _Node(const=-operand.const)
        f = operand.fn
        return _Node(fn=lambda t, s: -f(t, s))

    def binop(self, node: ast.BinOp, depth: int) -> _Node:
        symbol = _BINOPS.get(type(node.op))
        if symbol is None:
            raise self.error("operator not allowed", node,
                             "allowed operators: + - * / ** and unary + -")
        left = self.compile(node.left, depth + 1)
        right = self.compile(node.right, depth + 1)
        if symbol == "**" and right.const is not None and not abs(right.const) <= MAX_EXPONENT:
            raise self.error(f"exponent {right.const:g} too large", node,
                             f"|exponent| must be <= {MAX_EXPONENT:g}")
        fn = self._binop_closure(symbol, left, right)
        if left.const is not None and right.const is not None:
            return self.fold(fn, node)
        return _Node(fn=fn)

    def _binop_closure(self, symbol: str, left: _Node, right: _Node) -> _Fn:
        # Specialised closures: a constant operand costs no call.
        a, b = left.const, right.const
        lf, rf = _as_fn(left), _as_fn(right)
        if symbol == "**":
            p = self.pow
            if b is not None:
                if b == 2.0:
                    return lambda t, s: _square(lf(t, s))
                return lambda t, s: p(lf(t, s), b)
            if a is not None:
                return lambda t, s: p(a, rf(t, s))
            return lambda t, s: p(lf(t, s), rf(t, s))
        if a is not None and b is not None:
            return {"+": lambda t, s: a + b, "-": lambda t, s: a - b,
                    "*": lambda t, s: a * b, "/": lambda t, s: a / b}[symbol]
        if a is not None:
            return {"+": lambda t, s: a + rf(t, s), "-": lambda t, s: a - rf(t, s),
                    "*": lambda t, s: a * rf(t, s), "/": lambda t, s: a / rf(t, s)}[symbol]
        if b is not None:
            return {"+": lambda t, s: lf(t, s) + b, "-": lambda t, s: lf(t, s) - b,
                    "*": lambda t, s: lf(t, s) * b, "/": lambda t, s: lf(t, s) / b}[symbol]
        return {"+": lambda t, s: lf(t, s) + rf(t, s), "-": lambda t, s: lf(t, s) - rf(t, s),
                "*": lambda t, s: lf(t, s) * rf(t, s),
                "/": lambda t, s: lf(t, s) / rf(t, s)}[symbol]

    def call(self, node: ast.Call, depth: int) -> _Node:
        func = node.func
        if not isinstance(func, ast.Name):
            raise self.error("only the listed functions may be called", node)
        name = func.id
        if name not in FUNCTIONS:
            if name in VARIABLES or name in CONSTANTS:
                raise self.error(f"'{name}' is not a function", func,
                                 "functions: " + ", ".join(FUNCTIONS))
            raise self.error(f"unknown function '{name}'", func,
                             "allowed functions: " + ", ".join(FUNCTIONS))
        if node.keywords:
            raise self.error("keyword arguments not allowed", node.keywords[0])
        lo, hi, scalar_impl, vector_impl = FUNCTIONS[name]
        n = len(node.args)
        if n < lo or (hi is not None and n > hi):
            expected = f"{lo}" if lo == hi else (f"at least {lo}" if hi is None else f"{lo}..{hi}")
            raise self.error(f"{name}() takes {expected} argument(s), got {n}", node,
                             "allowed: " + _ALLOWED_NAMES)
        args = [self.compile(arg, depth + 1) for arg in node.args]
        impl = vector_impl if self.vector else scalar_impl
        fns = [_as_fn(arg) for arg in args]
        if n == 1:
            f0 = fns[0]
            fn: _Fn = lambda t, s: impl(f0(t, s))  # noqa: E731
        elif n == 2:
            f0, f1 = fns
            fn = lambda t, s: impl(f0(t, s), f1(t, s))  # noqa: E731
        else:
            fn = lambda t, s: impl(*[f(t, s) for f in fns])  # noqa: E731
        if all(arg.const is not None for arg in args):
            return self.fold(fn, node)
        return _Node(fn=fn)


def _square(x: Any) -> Any:
    return x * x


def _as_fn(node: _Node) -> _Fn:
    if node.fn is not None:
        return node.fn
    c = node.const
    return lambda t, s: c


def _describe(exc: BaseException) -> str:
    if isinstance(exc, ZeroDivisionError):
        return "division by zero"
    if isinstance(exc, OverflowError):
        return "result too large"
    text = str(exc)
    return "math domain error (e.g. sqrt or log of a negative number)" if "domain" in text else text


# ----------------------------------------------------------------------------- public API
class Expression:
    """A parsed, validated expression in ``t`` and ``s``; create it with :func:`parse_expression`.

    Attributes:
        text: The source text.
        variables: The time variables it uses, a subset of ``{"t", "s"}``.
    """

    __slots__ = ("_scalar", "_vector", "constant_value", "text", "variables")

    def __init__(self, text: str, scalar: _Node, vector: _Node, variables: frozenset[str]) -> None:
        self.text = text
        self.variables = variables
        self.constant_value: float | None = scalar.const
        """The value if the expression uses neither t nor s, else None."""
        self._scalar = _as_fn(scalar)
        self._vector = _as_fn(vector)

    @classmethod
    def from_number(cls, value: float) -> Expression:
        """Wrap a finite number as a constant expression.

        Raises:
            ExpressionError: ``value`` is not a finite real number.
        """
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ExpressionError(f"expected a number, got {type(value).__name__} {value!r}")
        number = float(value)
        if not math.isfinite(number):
            raise ExpressionError(f"expected a finite number, got {number}")
        node = _Node(const=number)
        return cls(repr(value) if isinstance(value, (int, float)) else repr(number), node, node,
                   frozenset())

    @property
    def is_constant(self) -> bool:
        """True if the expression uses neither ``t`` nor ``s``."""
        return self.constant_value is not None

    def evaluate(self, t: Any, s: Any) -> Any:
        """Evaluate at dance time ``t`` and segment time ``s``.

        Args:
            t: Time since the dance started [s]: a number or an array.
            s: Time since the segment started [s]: a number or an array (broadcast with ``t``).

        Returns:
            A float for scalar inputs; for array inputs a float64 array of the broadcast shape
            (also for constant expressions).

        Raises:
            ExpressionError: a domain error, a division by zero, an exponent above
                :data:`MAX_EXPONENT` or a non-finite result; the message names ``t`` and ``s``.
        """
        if isinstance(t, (float, int)) and isinstance(s, (float, int)):
            return self._evaluate_scalar(float(t), float(s))
        t_arr = np.asarray(t, dtype=float)
        s_arr = np.asarray(s, dtype=float)
        if t_arr.ndim == 0 and s_arr.ndim == 0:
            return self._evaluate_scalar(float(t_arr), float(s_arr))
        return self._evaluate_vector(t_arr, s_arr)

    __call__ = evaluate

    def _evaluate_scalar(self, t: float, s: float) -> float:
        try:
            value = self._scalar(t, s)
        except (_EvalError, ArithmeticError, ValueError) as exc:
            raise self._runtime_error(_describe(exc), t, s) from None
        if not math.isfinite(value):
            raise self._runtime_error(f"non-finite result {value}", t, s)
        return float(value)

    def _evaluate_vector(self, t: np.ndarray, s: np.ndarray) -> np.ndarray:
        shape = np.broadcast_shapes(t.shape, s.shape)
        try:
            with np.errstate(all="ignore"):
                value = self._vector(t, s)
        except _EvalError as exc:
            raise self._runtime_error(str(exc), None, None) from None
        value = np.broadcast_to(np.asarray(value, dtype=float), shape)
        finite = np.isfinite(value)
        if not finite.all():
            k = np.flatnonzero(~finite.ravel())
            first = np.unravel_index(k[0], shape)
            tb, sb = np.broadcast_to(t, shape), np.broadcast_to(s, shape)
            raise self._runtime_error(
                f"non-finite result {value[first]} (domain error, division by zero or overflow;"
                f" {k.size} of {value.size} samples)", float(tb[first]), float(sb[first]))
        return np.array(value)  # a fresh, writable array

    def _runtime_error(self, what: str, t: float | None, s: float | None) -> ExpressionError:
        where = "" if t is None else f" at t={t:.6g} s, s={s:.6g} s"
        return ExpressionError(f"expression '{self.text}': {what}{where}", self.text)

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Expression):
            return NotImplemented
        if self.is_constant and other.is_constant:
            return self.constant_value == other.constant_value
        return self.text == other.text

    def __hash__(self) -> int:
        return hash(self.constant_value if self.is_constant else self.text)


def parse_expression(text: str) -> Expression:
    """Parse and validate an expression in ``t`` and ``s`` (see the module docstring).

    Args:
        text: The expression, e.g. ``"0.4*(1 - cos(2*pi*s/3))"``.

    Returns:
        The compiled :class:`Expression`.

    Raises:
        ExpressionError: a syntax error, a forbidden construct, an unknown name or function, a
            wrong argument count, an over-long or over-complex text, or a constant part that
            cannot be evaluated (``1/0``, ``9**9**9``). The message names the offending token and
            its 1-based column, and lists what is allowed.

    Example:
        >>> parse_expression("sin(time)")
        Traceback (most recent call last):
        ...
        xsarm_twist.core.dance.expressions.ExpressionError: unknown name 'time' at column 5; allowed: t, s, pi, e, sin, cos, tan, exp, log, sqrt, tanh, abs, sign, min, max, clip, smoothstep
    """  # noqa: E501
    if not isinstance(text, str):
        raise ExpressionError(f"an expression must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression too long ({len(text)} > {MAX_LENGTH} characters)", text)
    # Same length, so columns stay valid; YAML folded strings may carry line breaks.
    flat = text.replace("\r", " ").replace("\n", " ").replace("\t", " ")
    stripped = flat.strip()
    if not stripped:
        raise ExpressionError("empty expression; " + _ALLOWED_SUMMARY, text)
    lead = len(flat) - len(flat.lstrip())
    try:
        tree = ast.parse(stripped, mode="eval")
    except SyntaxError as exc:
        column = None if exc.offset is None else exc.offset + lead
        where = f" at column {column}" if column is not None else ""
        raise ExpressionError(f"syntax error{where}: {exc.msg}", text, column) from None
    except (ValueError, MemoryError, RecursionError) as exc:
        raise ExpressionError(f"cannot parse expression: {exc}", text) from None
    scalar_compiler = _Compiler(stripped, vector=False, lead=lead)
    try:
        scalar = scalar_compiler.compile(tree.body)
        with np.errstate(all="ignore"):
            vector = _Compiler(stripped, vector=True, lead=lead).compile(tree.body)
    except ExpressionError as exc:
        exc.text = text
        raise
    except RecursionError:
        raise ExpressionError("expression nested too deeply", text) from None
    return Expression(stripped, scalar, vector, frozenset(scalar_compiler.variables))
