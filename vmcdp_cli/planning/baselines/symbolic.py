"""The symbolic baselines' tools: evaluating sympy trees, and translating them to CasADi.

The baselines (``lqr``, ``nmpc``) need the model as formulas rather than as numpy
callables: LQR differentiates it (analytic Jacobians by sympy), NMPC hands it to
CasADi and IPOPT. Each system gives its own formulas,
:meth:`~vmcdp_cli.model.systems.base.ControlAffineSystem.symbolic_model` (a
:class:`~vmcdp_cli.model.systems.symbolic.SymbolicModel` over real symbols ``x_i``, ``u_j``,
``theta_k``); this module works on them.

* :class:`ExpressionBatch` evaluates a list of sympy expressions at one point with
  :func:`vmcdp_cli.expr.expressions.evaluate` after common-subexpression elimination;
  nothing is compiled from text.
* :func:`to_casadi` walks a sympy tree and builds the same expression from CasADi
  symbols. Only allow-listed node types are accepted (numbers, symbols, ``+ * **``
  and the functions of :data:`vmcdp_cli.expr.expressions.FUNCTIONS`); anything else is
  refused with :class:`TranslationError`.
* :class:`Linearisation` evaluates ``A = d(F + G u)/dx`` and ``B = G`` of a model.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from vmcdp_cli.expr.expressions import evaluate
from vmcdp_cli.model.systems.symbolic import SymbolicModel


class TranslationError(ValueError):
    """A sympy node that has no allow-listed CasADi counterpart; the message names it."""


class ExpressionBatch:
    """Evaluate several sympy expressions at one point, sharing common subexpressions.

    Parameters
    ----------
    exprs : list of sympy expressions
    """

    def __init__(self, exprs: list):
        self.replacements, self.reduced = sp.cse([sp.sympify(e) for e in exprs])

    def __call__(self, values: dict) -> np.ndarray:
        """Values of the expressions, shape (len(exprs),), for ``values``: symbol -> float."""
        vals = dict(values)
        for sym, sub in self.replacements:
            vals[sym] = evaluate(sub, vals, (1,))
        return np.array([evaluate(e, vals, (1,))[0] for e in self.reduced])


# ------------------------------------------------------------- sympy -> CasADi
_UNARY = {
    sp.sin: "sin", sp.cos: "cos", sp.tan: "tan", sp.asin: "asin", sp.acos: "acos", sp.atan: "atan",
    sp.sinh: "sinh", sp.cosh: "cosh", sp.tanh: "tanh", sp.exp: "exp", sp.log: "log", sp.Abs: "fabs",
    sp.sign: "sign",
}  # fmt: skip


def to_casadi(expr, mapping: dict):
    """The CasADi expression of a sympy tree.

    Parameters
    ----------
    expr : sympy expression
    mapping : dict
        sympy Symbol -> CasADi expression (SX/MX scalar) standing for it.

    Returns
    -------
    casadi.SX or casadi.MX (or float for a constant)

    Raises
    ------
    TranslationError
        A node outside the allow-list, or a symbol missing from ``mapping``.
    """
    import casadi as ca

    memo: dict = {}

    def walk(e):
        if e in memo:
            return memo[e]
        if e.is_Number or e in (sp.pi, sp.E):
            if not e.is_finite:
                raise TranslationError(f"{e} is not a finite number")
            out = float(e)
        elif e.is_Symbol:
            if e not in mapping:
                raise TranslationError(f"unknown symbol {e}")
            out = mapping[e]
        elif e.is_Add:
            out = walk(e.args[0])
            for a in e.args[1:]:
                out = out + walk(a)
        elif e.is_Mul:
            out = walk(e.args[0])
            for a in e.args[1:]:
                out = out * walk(a)
        elif e.is_Pow:
            base, power = e.args
            if power == sp.Rational(1, 2):
                out = ca.sqrt(walk(base))
            elif power.is_Integer:
                out = walk(base) ** int(power)
            else:
                out = walk(base) ** walk(power)
        elif isinstance(e, sp.atan2):
            out = ca.atan2(walk(e.args[0]), walk(e.args[1]))
        elif isinstance(e, (sp.Min, sp.Max)):
            op = ca.fmin if isinstance(e, sp.Min) else ca.fmax
            out = walk(e.args[0])
            for a in e.args[1:]:
                out = op(out, walk(a))
        elif isinstance(e, sp.Heaviside):
            # from derivatives of min/max; H(0) = 1/2, as in expressions.evaluate
            out = 0.5 * (1.0 + ca.sign(walk(e.args[0])))
        elif isinstance(e, sp.DiracDelta):
            out = 0.0  # from derivatives of sign: zero almost everywhere, as in expressions.evaluate
        elif e.func in _UNARY and len(e.args) == 1:
            out = getattr(ca, _UNARY[e.func])(walk(e.args[0]))
        else:
            raise TranslationError(f"{e.func.__name__} ({e}) has no CasADi translation")
        memo[e] = out
        return out

    return walk(sp.sympify(expr))


def casadi_available() -> bool:
    """Whether CasADi can be imported."""
    try:
        import casadi  # noqa: F401
    except ImportError:
        return False
    return True


class Linearisation:
    """``A = d(F + G u)/dx`` and ``B = G`` of a symbolic model at one point, analytic.

    The Jacobian is differentiated once by sympy. It is evaluated by a CasADi function
    translated from the sympy tree when CasADi is installed (microseconds), else by
    :class:`ExpressionBatch` (the numpy interpreter over sympy trees, about 10 us per
    operation); both evaluate the same expressions.

    Parameters
    ----------
    model : SymbolicModel
    backend : {"auto", "casadi", "sympy"}
    """

    def __init__(self, model: SymbolicModel, backend: str = "auto"):
        self.model = model
        n, m = len(model.x), len(model.u)
        self.shape_a, self.shape_b = (n, n), (n, m)
        exprs = list(model.state_jacobian()) + list(model.input_matrix)
        self.backend = ("casadi" if casadi_available() else "sympy") if backend == "auto" else backend
        if self.backend == "casadi":
            import casadi as ca

            xs, us = ca.SX.sym("x", n), ca.SX.sym("u", m)
            ts = ca.SX.sym("theta", len(model.theta))
            mapping = {s: xs[i] for i, s in enumerate(model.x)} | {s: us[j] for j, s in enumerate(model.u)}
            mapping |= {s: ts[k] for k, s in enumerate(model.theta)}
            out = ca.vertcat(*[to_casadi(e, mapping) for e in exprs]) if exprs else ca.SX(0, 1)
            self._function = ca.Function("linearisation", [xs, us, ts], [out])
        else:
            self._batch = ExpressionBatch(exprs)

    def __call__(self, x: np.ndarray, u: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A (n, n), B (n, m)) at state ``x`` (n,), control ``u`` (m,), parameters ``theta`` (p,)."""
        if self.backend == "casadi":
            flat = np.asarray(self._function(x, u, theta)).ravel()
        else:
            m = self.model
            values = dict(zip(m.x, map(float, x))) | dict(zip(m.u, map(float, u)))
            values |= dict(zip(m.theta, map(float, theta)))
            flat = self._batch(values)
        na = self.shape_a[0] * self.shape_a[1]
        return flat[:na].reshape(self.shape_a), flat[na:].reshape(self.shape_b)
