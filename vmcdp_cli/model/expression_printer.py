"""Print validated sympy trees as numba source text, one expression at a time.

Security (issue 9): no config text reaches ``exec``, ``eval`` or ``compile``. The printer sees
only the sympy tree that :func:`vmcdp_cli.expr.expressions.parse` built from the whitelisted AST, and
emits only

* internal names: array slots ``x[i]``, ``u[j]``, ``zd[i]``, ``aux[k]``, ``theta[k]`` and locals
  ``c_<n>`` (never a name from the config: states, parameters and constants were replaced by
  internal symbols or by their float values at parse time);
* float literals written with ``repr(float(value))``;
* the allow-listed functions as ``np.<name>`` and the helpers ``_sq``, ``_heaviside`` and ``_wrap``;
* the operators ``+ - * / **`` and parentheses.

Every printed expression is checked token by token (:mod:`tokenize`) against exactly that list
before it is placed in a module (:func:`check_tokens`, :func:`checked`); anything else raises
:class:`CodegenError`. The modules around the printed lines are assembled by
:mod:`vmcdp_cli.model.codegen` (systems) and :mod:`vmcdp_cli.model.cost_source` (costs) from fixed
text written in this package.

Evaluation order
----------------
The printer mirrors :func:`vmcdp_cli.expr.expressions.evaluate` node for node (left-to-right ``Add``
and ``Mul`` over ``args``, ``x**2`` as ``x*x``, ``x**-1`` as ``1/x``, ``x**(1/2)`` as ``sqrt``),
so the compiled and the numpy reference evaluations give the same floating-point result.
Identical sub-trees are computed once (exact: the same sub-tree, evaluated the same way), and
maximal sub-trees that depend on the parameters only are hoisted into ``make_aux``, computed once
per planning step.
"""

from __future__ import annotations

import io
import re
import tokenize
from collections import Counter

from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.expr.expressions import ExpressionError


class CodegenError(ExpressionError):
    """A tree holds something the printer does not emit, or printed text failed the token check."""


_FUNC_NAMES = {
    "sin": "np.sin", "cos": "np.cos", "tan": "np.tan", "asin": "np.arcsin", "acos": "np.arccos",
    "atan": "np.arctan", "sinh": "np.sinh", "cosh": "np.cosh", "tanh": "np.tanh", "exp": "np.exp",
    "log": "np.log", "Abs": "np.abs", "sign": "np.sign",
}  # fmt: skip
_FUNCS: dict = {}


def _functions() -> dict:
    """sympy function class -> printed numpy function (filled on first use: sympy loads lazily)."""
    if not _FUNCS:
        _FUNCS.update({getattr(sp, name): code for name, code in _FUNC_NAMES.items()})
    return _FUNCS


#: The ``np.<name>`` attributes printed code may use (the C printer translates exactly these).
NP_ATTRIBUTES = {"sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh", "exp", "log",
                 "abs", "sign", "sqrt", "minimum", "maximum"}  # fmt: skip
#: The array names printed code may index.
SLOT_NAMES = {"x", "u", "zd", "aux", "theta"}
_HELPERS = {"np", "_sq", "_heaviside", "_wrap"}
_OPS = {"+", "-", "*", "/", "**", "(", ")", "[", "]", ",", "."}
_LOCAL = re.compile(r"^c_[0-9]+$")


def check_tokens(code: str) -> None:
    """Raise :class:`CodegenError` unless ``code`` uses only the printer's whitelisted tokens."""
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(code).readline))
    except (tokenize.TokenError, SyntaxError) as exc:
        raise CodegenError(f"generated code does not tokenize: {exc}") from None
    prev = None
    for tok in tokens:
        kind, text = tok.type, tok.string
        if kind in (tokenize.NEWLINE, tokenize.NL, tokenize.ENDMARKER):
            continue
        if kind == tokenize.NUMBER:
            if not re.fullmatch(r"[0-9]+(\.[0-9]*)?([eE][-+]?[0-9]+)?", text):
                raise CodegenError(f"number {text!r} is not allowed in generated code")
        elif kind == tokenize.OP:
            if text not in _OPS:
                raise CodegenError(f"operator {text!r} is not allowed in generated code")
        elif kind == tokenize.NAME:
            if prev == ".":
                if text not in NP_ATTRIBUTES:
                    raise CodegenError(f"attribute {text!r} is not allowed in generated code")
            elif not (text in SLOT_NAMES or text in _HELPERS or _LOCAL.match(text)):
                raise CodegenError(f"name {text!r} is not allowed in generated code")
        else:
            raise CodegenError(f"token {text!r} is not allowed in generated code")
        prev = text


def number_literal(e) -> str:
    """``e`` as a float literal (``repr(float(e))``, parenthesised when negative); a non-finite one is refused."""
    v = float(e)
    if v != v or v in (float("inf"), float("-inf")):
        raise CodegenError(f"non-finite constant {e} in an expression")
    text = repr(v)
    return f"({text})" if v < 0 or text.startswith("-") else text


class ExpressionPrinter:
    """Prints sympy trees to code lines with shared and hoisted sub-trees.

    Parameters
    ----------
    names : dict
        Symbol -> slot text (``"x[0]"``, ``"aux[2]"``); every free symbol needs one.
    hoist : set of Symbol, optional
        Symbols that are per-step constants (the parameters). A maximal sub-tree over these only
        is printed once into :attr:`hoisted` (for ``make_aux``) and referred to as ``aux[first + j]``.
    hoist_names : dict, optional
        Slot text of the hoist symbols inside ``make_aux`` (``theta[k]``).
    hoist_first : int
        Index in ``aux`` of the first hoisted value.
    first_local : int
        Locals ``c_1 .. c_<first_local>`` are the caller's (printed before these lines); this printer's
        first local is ``c_<first_local + 1>``.
    """

    def __init__(self, names: dict, hoist=frozenset(), hoist_names=None, hoist_first: int = 0, first_local: int = 0):
        self.names = dict(names)
        self.hoist = frozenset(hoist)
        self.hoist_names = dict(hoist_names or {})
        self.hoist_first = hoist_first
        self.lines: list[str] = []  # local assignments, in dependency order
        self.hoisted: list[str] = []  # make_aux lines: aux[...] = ...
        self._counts: Counter = Counter()
        self._local: dict = {}
        self._aux: dict = {}
        self._aux_locals: dict = {}
        self._counter = [int(first_local)]  # local names c_1, c_2, ... (shared with the make_aux printer)

    @property
    def hoisted_count(self) -> int:
        """How many values :attr:`hoisted` computes (``aux[hoist_first .. hoist_first + hoisted_count - 1]``)."""
        return len(self._aux)

    def count(self, exprs) -> None:
        """Register trees (before printing) so that repeated sub-trees are shared."""
        stack = list(exprs)
        while stack:
            e = stack.pop()
            self._counts[e] += 1
            if self._counts[e] == 1:
                stack.extend(e.args)

    def _hoistable(self, e) -> bool:
        return bool(self.hoist) and not e.is_Atom and bool(e.free_symbols) and e.free_symbols <= self.hoist

    def expr(self, e) -> str:
        """Code of ``e`` (an expression over slots and locals)."""
        if e in self._local:
            return self._local[e]
        if self._hoistable(e):
            if e not in self._aux:
                inner = ExpressionPrinter(self.hoist_names)
                inner._counts = self._counts
                inner._local = self._aux_locals
                inner._counter = self._counter
                code = inner.expr(e)
                self.hoisted.extend(inner.lines)
                inner.lines.clear()
                slot = f"aux[{self.hoist_first + len(self._aux)}]"
                self.hoisted.append(f"{slot} = {checked(code)}")
                self._aux[e] = slot
            return self._aux[e]
        code = self._node(e)
        if self._counts[e] > 1 and not e.is_Atom:
            self._counter[0] += 1
            name = f"c_{self._counter[0]}"
            self.lines.append(f"{name} = {checked(code)}")
            self._local[e] = name
            return name
        return code

    def _node(self, e) -> str:
        if e.is_Number or e in (sp.pi, sp.E):
            return number_literal(e)
        if e.is_Symbol:
            try:
                return self.names[e]
            except KeyError:
                raise CodegenError(f"symbol {e} has no slot") from None
        if e.is_Add or e.is_Mul:
            op = " + " if e.is_Add else " * "
            return "(" + op.join(self.expr(a) for a in e.args) + ")"
        if e.is_Pow:
            base, power = e.args
            if power == sp.Rational(1, 2):
                return f"np.sqrt({self.expr(base)})"
            if power.is_Integer and int(power) == -1:
                return f"(1.0 / {self.expr(base)})"
            if power.is_Integer and int(power) == 2:
                return f"_sq({self.expr(base)})"
            return f"({self.expr(base)} ** {self.expr(power)})"
        if isinstance(e, sp.atan2):
            return f"np.arctan2({self.expr(e.args[0])}, {self.expr(e.args[1])})"
        if isinstance(e, (sp.Min, sp.Max)):
            fn = "np.minimum" if isinstance(e, sp.Min) else "np.maximum"
            code = self.expr(e.args[0])
            for a in e.args[1:]:
                code = f"{fn}({code}, {self.expr(a)})"
            return code
        func = _functions().get(e.func)
        if func is not None:
            return f"{func}({self.expr(e.args[0])})"
        if isinstance(e, sp.Heaviside):
            return f"_heaviside({self.expr(e.args[0])})"
        if isinstance(e, sp.DiracDelta):
            return "0.0"
        raise CodegenError(f"cannot compile {e} ({e.func})")


def checked(code: str) -> str:
    """``code`` unchanged once :func:`check_tokens` passed it."""
    check_tokens(code)
    return code


def indent_lines(lines: list[str], depth: int = 1) -> str:
    """``lines`` joined, each indented by ``depth`` levels of four spaces (a function body)."""
    pad = "    " * depth
    return "\n".join(pad + line for line in lines)
