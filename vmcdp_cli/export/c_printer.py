"""Print validated sympy trees as C99 with sympy's C code printer, checked token by token.

:class:`MirroredC99Printer` is :class:`sympy.printing.c.C99CodePrinter` (its function table, its
``fabs``, ``atan2``, ``asin`` ... names) with the few overrides that make the printed C evaluate
every tree exactly as the numba path does (:class:`vmcdp_cli.model.expression_printer.ExpressionPrinter`, which
mirrors :func:`vmcdp_cli.expr.expressions.evaluate`):

* ``Add`` and ``Mul`` left to right over ``args``, parenthesised (sympy's printer reorders factors
  and turns ``a * b**-1`` into ``a / b``, a different rounding);
* ``x**2`` as ``vmcdp_sq(x)`` (``x * x``), ``x**-1`` as ``(1.0 / x)``, ``x**(1/2)`` as ``sqrt``;
* numbers as ``repr(float(value))`` (the numba path's literals; sympy prints 17 digits and
  ``M_PI``, which C99 does not define);
* ``sign``, ``Heaviside``, ``Min`` and ``Max`` through helpers with numpy's NaN rules
  (``np.sign``, ``np.minimum``); ``DiracDelta`` as ``0.0`` (the numba path's reading).

Security (issue 9, as :mod:`vmcdp_cli.model.expression_printer`): only internal slot names (``x[i]``, ``u[j]``,
``zd[i]``, ``aux[k]``, ``theta[k]``, locals ``c_<n>``), float literals, the C counterparts of the
numba path's allow-listed functions and the operators reach the C text; every printed expression
is checked against exactly that list (:func:`check_c_tokens`), anything else raises
:class:`~vmcdp_cli.model.expression_printer.CodegenError`.
"""

from __future__ import annotations

import re

from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.model.expression_printer import NP_ATTRIBUTES, SLOT_NAMES, CodegenError

#: C name of each numpy function the numba printer may emit (``np.<name>``), so that the C
#: whitelist is the numba whitelist translated, nothing more.
C_FUNCTIONS = {
    "sin": "sin", "cos": "cos", "tan": "tan", "arcsin": "asin", "arccos": "acos", "arctan": "atan",
    "arctan2": "atan2", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh", "exp": "exp", "log": "log",
    "abs": "fabs", "sign": "vmcdp_sign", "sqrt": "sqrt", "minimum": "vmcdp_np_minimum",
    "maximum": "vmcdp_np_maximum",
}  # fmt: skip
assert set(C_FUNCTIONS) == NP_ATTRIBUTES, "the C function table must translate the numba whitelist exactly"
#: Helpers of the numba header (``_sq``, ``_heaviside``, ``_wrap``) and ``pow`` for a general power.
C_HELPERS = {"vmcdp_sq", "vmcdp_heaviside", "vmcdp_wrap", "pow"}
_C_NAMES = set(C_FUNCTIONS.values()) | C_HELPERS | SLOT_NAMES
_TOKEN = re.compile(
    r"\s*(?:(?P<number>[0-9]+(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?)|(?P<name>[A-Za-z_][A-Za-z_0-9]*)|(?P<op>[-+*/()\[\],]))"
)
_LOCAL = re.compile(r"^c_[0-9]+$")


def check_c_tokens(code: str) -> str:
    """Return ``code`` unchanged if it uses only whitelisted C tokens, else raise :class:`CodegenError`."""
    pos = 0
    text = code.rstrip()
    while pos < len(text):
        match = _TOKEN.match(text, pos)
        if match is None or match.end() == pos:
            raise CodegenError(f"character {text[pos:].lstrip()[:1]!r} is not allowed in generated C code")
        name = match.group("name")
        if name is not None and not (name in _C_NAMES or _LOCAL.match(name)):
            raise CodegenError(f"name {name!r} is not allowed in generated C code")
        pos = match.end()
    return code


def c_number(value) -> str:
    """A finite float as the numba path writes it (``repr``), parenthesised when negative."""
    v = float(value)
    if v != v or v in (float("inf"), float("-inf")):
        raise CodegenError(f"non-finite constant {value} in an expression")
    text = repr(v)
    if "e" not in text and "." not in text:
        text += ".0"
    return f"({text})" if text.startswith("-") else text


class MirroredC99Printer:
    """sympy's C99 printer, evaluating trees in the numba path's order (module docstring).

    Parameters
    ----------
    names : dict
        Symbol -> slot text (``"x[0]"``); every free symbol needs one.
    """

    def __init__(self, names: dict):
        from sympy.printing.c import C99CodePrinter

        outer = self

        class _Printer(C99CodePrinter):
            def _print_Symbol(self, e):
                try:
                    return outer.names[e]
                except KeyError:
                    raise CodegenError(f"symbol {e} has no slot") from None

            def _print_Add(self, e, order=None):
                return "(" + " + ".join(self._print(a) for a in e.args) + ")"

            def _print_Mul(self, e):
                return "(" + " * ".join(self._print(a) for a in e.args) + ")"

            def _print_Pow(self, e, rational=False):
                base, power = e.args
                if power == sp.Rational(1, 2):
                    return f"sqrt({self._print(base)})"
                if power.is_Integer and int(power) == -1:
                    return f"(1.0 / {self._print(base)})"
                if power.is_Integer and int(power) == 2:
                    return f"vmcdp_sq({self._print(base)})"
                return f"pow({self._print(base)}, {self._print(power)})"

            def _print_Number(self, e):
                return c_number(e)

            _print_Float = _print_Integer = _print_Rational = _print_Number
            _print_Half = _print_One = _print_NegativeOne = _print_Zero = _print_Number

            def _print_NumberSymbol(self, e):
                return c_number(e)

            _print_Pi = _print_Exp1 = _print_NumberSymbol

            def _print_sign(self, e):
                return f"vmcdp_sign({self._print(e.args[0])})"

            def _print_Heaviside(self, e):
                return f"vmcdp_heaviside({self._print(e.args[0])})"

            def _print_DiracDelta(self, e):
                return "0.0"

            def _minmax(self, e, fn):
                code = self._print(e.args[0])
                for a in e.args[1:]:
                    code = f"{fn}({code}, {self._print(a)})"
                return code

            def _print_Min(self, e):
                return self._minmax(e, "vmcdp_np_minimum")

            def _print_Max(self, e):
                return self._minmax(e, "vmcdp_np_maximum")

            def emptyPrinter(self, e):
                raise CodegenError(f"cannot print {e} ({type(e).__name__}) as C")

            def _print_not_supported(self, e):
                raise CodegenError(f"cannot print {e} ({type(e).__name__}) as C")

        self.names = dict(names)
        self._printer = _Printer()

    def expr(self, e) -> str:
        """C text of ``e``, checked against the whitelist."""
        return check_c_tokens(self._printer.doprint(e))
