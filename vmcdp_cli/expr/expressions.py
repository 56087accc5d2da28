"""Whitelisted arithmetic expressions from configs, without ``eval`` or ``exec``.

An expression string is parsed with :func:`ast.parse` and walked; only these
nodes are accepted:

* numbers (int or float literals);
* names that were declared (states, controls, parameters, constants, ``T``);
* the operators ``+ - * / **`` and unary ``+ -``;
* calls of the allow-listed functions in :data:`FUNCTIONS`, positional arguments only.

Anything else (attribute access, subscripts, lambdas, comprehensions,
strings, keyword arguments, unknown names such as ``__import__``) is rejected
with :class:`ExpressionError` naming the offending token. The accepted tree is
turned into a sympy expression (for symbolic derivatives) and evaluated by
:func:`evaluate`, a small interpreter over sympy trees built on numpy ufuncs;
no Python code is generated or executed from config text.
"""

from __future__ import annotations

import ast
import keyword
import math
import re

import numpy as np

from vmcdp_cli.expr._lazy import sympy as sp

#: Allow-listed functions: name -> (name of the sympy constructor, number of arguments).
FUNCTIONS: dict[str, tuple[str, int]] = {
    "sin": ("sin", 1),
    "cos": ("cos", 1),
    "tan": ("tan", 1),
    "asin": ("asin", 1),
    "acos": ("acos", 1),
    "atan": ("atan", 1),
    "atan2": ("atan2", 2),
    "sinh": ("sinh", 1),
    "cosh": ("cosh", 1),
    "tanh": ("tanh", 1),
    "exp": ("exp", 1),
    "log": ("log", 1),
    "sqrt": ("sqrt", 1),
    "abs": ("Abs", 1),
    "sign": ("sign", 1),
    "min": ("Min", 2),
    "max": ("Max", 2),
}

_NUMPY_NAMES = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "asin": np.arcsin, "acos": np.arccos, "atan": np.arctan,
    "sinh": np.sinh, "cosh": np.cosh, "tanh": np.tanh, "exp": np.exp, "log": np.log, "Abs": np.abs,
    "sign": np.sign,
}  # fmt: skip
_NUMPY: dict = {}


def _numpy_functions() -> dict:
    """sympy function class -> numpy ufunc (built on first use, so sympy is imported lazily)."""
    if not _NUMPY:
        _NUMPY.update({getattr(sp, name): f for name, f in _NUMPY_NAMES.items()})
    return _NUMPY

NAME_PATTERN = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
RESERVED = set(FUNCTIONS) | {"T", "pi", "E"}


class ExpressionError(ValueError):
    """An expression uses something outside the whitelist; the message names it."""


def check_name(name: str) -> str | None:
    """Why ``name`` cannot be declared, or None if it can."""
    if not NAME_PATTERN.match(name):
        return f"{name!r} is not a plain identifier (letters, digits and _; starting with a letter)"
    if keyword.iskeyword(name):
        return f"{name!r} is a Python keyword"
    if name in RESERVED:
        return f"{name!r} is reserved (a function name, T, pi or E)"
    return None


_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}


def parse(text: str, symbols: dict[str, sp.Symbol]) -> sp.Expr:
    """Parse a whitelisted expression into sympy.

    Parameters
    ----------
    text : str
    symbols : dict
        Declared names (including ``T`` and constants) to sympy symbols or numbers.

    Raises
    ------
    ExpressionError
    """
    if not isinstance(text, str):
        if isinstance(text, (int, float)) and not isinstance(text, bool):
            return sp.Float(text) if isinstance(text, float) else sp.Integer(text)
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}")
    if len(text) > 10_000:
        raise ExpressionError("expression longer than 10000 characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"syntax error in {text!r}: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExpressionError(f"expression nested too deeply: {text[:40]!r}...") from None

    def seg(node) -> str:
        return ast.get_source_segment(text.strip(), node) or type(node).__name__

    def walk(node) -> sp.Expr:
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise ExpressionError(f"only numbers are allowed as literals, not {seg(node)!r}")
            _check_magnitude(node.value, seg(node))
            return sp.Integer(node.value) if isinstance(node.value, int) else sp.Float(node.value)
        if isinstance(node, ast.Name):
            if node.id == "pi":
                return sp.pi
            if node.id not in symbols:
                raise ExpressionError(f"unknown name {node.id!r}")
            return symbols[node.id]
        if isinstance(node, ast.BinOp):
            op = type(node.op)
            if op not in _BINOPS:
                raise ExpressionError(f"operator {_token(node.op)!r} is not allowed (in {seg(node)!r})")
            a, b = walk(node.left), walk(node.right)
            if _is_constant(a) and _is_constant(b):
                return _fold_binop(op, a, b, seg(node))
            if op is ast.Pow and _is_constant(b):
                _check_magnitude(float(b), seg(node))
            if op is ast.Add:
                return _checked(a + b, seg(node))
            if op is ast.Sub:
                return _checked(a - b, seg(node))
            if op is ast.Mult:
                return _checked(a * b, seg(node))
            if op is ast.Div:
                if b.is_number and b == 0:
                    raise ExpressionError(f"division by zero in {seg(node)!r}")
                return _checked(a / b, seg(node))
            return _checked(a**b, seg(node))
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -walk(node.operand)
            if isinstance(node.op, ast.UAdd):
                return walk(node.operand)
            raise ExpressionError(f"operator {_token(node.op)!r} is not allowed (in {seg(node)!r})")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                raise ExpressionError(f"only plain function calls are allowed, not {seg(node.func)!r}")
            name = node.func.id
            if name not in FUNCTIONS:
                raise ExpressionError(f"function {name!r} is not allowed; allowed: {', '.join(sorted(FUNCTIONS))}")
            if node.keywords:
                raise ExpressionError(f"keyword arguments are not allowed in {seg(node)!r}")
            func_name, arity = FUNCTIONS[name]
            func = getattr(sp, func_name)
            if len(node.args) != arity:
                raise ExpressionError(f"{name} takes {arity} argument(s), got {len(node.args)}")
            args = [walk(a) for a in node.args]
            if all(_is_constant(a) for a in args):
                return _fold_call(name, args, seg(node))
            return _checked(func(*args), seg(node))
        kind = {
            ast.Attribute: "attribute access",
            ast.Subscript: "subscript",
            ast.Lambda: "lambda",
            ast.ListComp: "comprehension",
            ast.GeneratorExp: "comprehension",
            ast.SetComp: "comprehension",
            ast.DictComp: "comprehension",
            ast.Compare: "comparison",
            ast.BoolOp: "boolean operator",
            ast.IfExp: "conditional expression",
            ast.NamedExpr: "assignment",
        }.get(type(node), type(node).__name__)
        raise ExpressionError(f"{kind} is not allowed: {seg(node)!r}")

    try:
        expr = walk(tree)
    except RecursionError:
        raise ExpressionError(f"expression nested too deeply: {text[:40]!r}...") from None
    if expr.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
        raise ExpressionError(f"{text!r} is infinite or undefined (division by zero?)")
    if expr.has(sp.I) or any(not n.is_real for n in expr.atoms(sp.Number)):
        raise ExpressionError(f"{text!r} has a complex value")
    return expr


#: Constants (literals and every constant sub-expression) are refused above this magnitude.
MAX_MAGNITUDE = 1e300


def _check_magnitude(value, token: str) -> None:
    try:
        v = float(value)
    except OverflowError:
        raise ExpressionError(f"constant {token!r} exceeds {MAX_MAGNITUDE:g} in magnitude") from None
    if v != v:
        raise ExpressionError(f"constant {token!r} is undefined (NaN)")
    if abs(v) > MAX_MAGNITUDE:
        raise ExpressionError(f"constant {token!r} exceeds {MAX_MAGNITUDE:g} in magnitude")


def _is_constant(e) -> bool:
    return bool(e.is_number)


def _checked(e, token: str):
    """``e`` after checking that no constant inside it is complex, infinite or too large."""
    for n in e.atoms(sp.Number):
        if not n.is_real or n.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            raise ExpressionError(f"{token!r} is infinite, undefined or complex")
        _check_magnitude(n, token)
    return e


def _constant(value, token: str):
    """A checked sympy number from a Python int or float result of constant folding."""
    if isinstance(value, complex):
        raise ExpressionError(f"{token!r} has a complex value")
    _check_magnitude(value, token)
    return sp.Integer(value) if isinstance(value, int) else sp.Float(value)


def _as_python(e):
    """A folded constant as a Python int (exact integers) or float."""
    if e.is_Integer:
        return int(e)
    return float(e)


def _fold_binop(op, a, b, token: str):
    """Fold ``a op b`` for two constants with Python numbers, refusing overflow, complex and undefined results.

    Never builds an exact big integer: the magnitude of a power is bounded through logarithms
    before it is computed.
    """
    fa, fb = _as_python(a), _as_python(b)
    if op is ast.Add:
        return _constant(fa + fb, token)
    if op is ast.Sub:
        return _constant(fa - fb, token)
    if op is ast.Mult:
        return _constant(fa * fb, token)
    if op is ast.Div:
        if fb == 0:
            raise ExpressionError(f"division by zero in {token!r}")
        if isinstance(fa, int) and isinstance(fb, int):
            return _checked(sp.Rational(fa, fb), token)
        return _constant(fa / fb, token)
    # power
    if fa == 0:
        if fb < 0:
            raise ExpressionError(f"division by zero in {token!r}")
        return _constant(1 if fb == 0 else 0, token)
    if fa < 0 and float(fb) != int(fb):
        raise ExpressionError(f"{token!r} has a complex value (negative base, fractional exponent)")
    if abs(float(fb)) * math.log10(abs(float(fa))) > math.log10(MAX_MAGNITUDE):
        raise ExpressionError(f"{token!r} exceeds {MAX_MAGNITUDE:g} in magnitude")
    if isinstance(fa, int) and isinstance(fb, int) and fb >= 0:
        return _constant(fa**fb, token)  # bounded by the check above
    try:
        return _constant(float(fa) ** float(fb), token)
    except (OverflowError, ZeroDivisionError):
        raise ExpressionError(f"{token!r} exceeds {MAX_MAGNITUDE:g} in magnitude") from None


_MATH = {
    "sin": math.sin, "cos": math.cos, "tan": math.tan, "asin": math.asin, "acos": math.acos, "atan": math.atan,
    "atan2": math.atan2, "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh, "exp": math.exp,
    "log": math.log, "sqrt": math.sqrt, "abs": abs, "sign": lambda v: float((v > 0) - (v < 0)),
    "min": min, "max": max,
}  # fmt: skip


def _fold_call(name: str, args, token: str):
    """Fold an allow-listed function of constants in floating point, refusing undefined results."""
    try:
        value = _MATH[name](*[float(a) for a in args])
    except ValueError:
        raise ExpressionError(f"{token!r} is undefined or complex (outside the domain of {name})") from None
    except OverflowError:
        raise ExpressionError(f"{token!r} exceeds {MAX_MAGNITUDE:g} in magnitude") from None
    if name == "log" and float(args[0]) == 0:
        raise ExpressionError(f"{token!r} is undefined (log of zero)")
    return _constant(float(value), token)


def _token(op) -> str:
    return {
        ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|", ast.BitXor: "^",
        ast.LShift: "<<", ast.RShift: ">>", ast.Invert: "~", ast.Not: "not",
    }.get(type(op), type(op).__name__)  # fmt: skip


def evaluate(expr: sp.Expr, values: dict[sp.Symbol, np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
    """Evaluate a sympy tree built by :func:`parse` (or its derivatives) with numpy.

    Parameters
    ----------
    expr : sympy expression over the symbols in ``values``
    values : dict
        Symbol -> array (broadcastable to ``shape``) or float.
    shape : tuple
        Shape of the result.
    """

    def ev(e):
        if e.is_Number or e in (sp.pi, sp.E):
            return np.full(shape, float(e))
        if e.is_Symbol:
            return np.broadcast_to(np.asarray(values[e], dtype=float), shape)
        if e.is_Add:
            out = ev(e.args[0])
            for a in e.args[1:]:
                out = out + ev(a)
            return out
        if e.is_Mul:
            out = ev(e.args[0])
            for a in e.args[1:]:
                out = out * ev(a)
            return out
        if e.is_Pow:
            base, power = e.args
            if power == sp.Rational(1, 2):
                return np.sqrt(ev(base))
            if power.is_Integer and int(power) == -1:
                return 1.0 / ev(base)
            if power.is_Integer and int(power) == 2:
                b = ev(base)
                return b * b
            return np.power(ev(base), ev(power))
        if isinstance(e, sp.atan2):
            return np.arctan2(ev(e.args[0]), ev(e.args[1]))
        if isinstance(e, sp.Min):
            return np.minimum.reduce([ev(a) for a in e.args])
        if isinstance(e, sp.Max):
            return np.maximum.reduce([ev(a) for a in e.args])
        func = _numpy_functions().get(e.func)
        if func is not None:
            return func(ev(e.args[0]))
        if isinstance(e, sp.Heaviside):
            return np.heaviside(ev(e.args[0]), 0.5)
        if isinstance(e, sp.DiracDelta):
            return np.zeros(shape)
        raise ExpressionError(f"cannot evaluate {e} ({e.func})")

    with np.errstate(all="ignore"):
        return np.asarray(ev(expr), dtype=float)
