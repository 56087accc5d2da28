"""Continuous-time models made discrete before any system is built (issue 27).

A config may write its model as ``xdot = f(x, theta) + g(x, theta) u`` (``system.time: continuous``);
:func:`discretize` turns the parsed sympy trees of ``f`` and ``g`` into the trees of the discrete step
``x+ = F(x, theta) + G(x, theta) u`` that every planner, the symbolic Jacobians, the compiled path
(codegen) and the baselines take. The control is held over the step (zero-order hold) in every scheme:

* ``euler``: ``x+ = x + T (f + g u)``; always control-affine.
* ``semi_implicit``: the velocities first, ``v+ = v + T (f_v + g_v u)``, then every other state with the
  new velocities, ``p+ = p + T (f_p + g_p u)`` evaluated at ``(p, v+)`` (Pendulum-v1's own step).
  Control-affine when ``f_p`` and ``g_p`` are affine in the velocities.
* ``rk4``: the classical fourth-order Runge-Kutta step; control-affine only where the stages stay affine
  in u (a linear ``f`` with a constant ``g``, say), refused otherwise.
* ``zoh``: the exact discretisation of a linear time-invariant model ``xdot = A x + c + B u``, through
  :func:`scipy.signal.cont2discrete` (the constant ``c`` as one more, constant, input).

Whether a scheme stayed control-affine is decided on the trees (the second derivative of every ``x+`` in
the controls must vanish); a scheme that did not is refused with one sentence
(:class:`DiscretizationError`), never approximated.
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.expr.expressions import FUNCTIONS, ExpressionError

#: The discretisations of ``system.discretization``.
DISCRETIZATIONS = ("euler", "semi_implicit", "zoh", "rk4")


class DiscretizationError(ExpressionError):
    """A discretisation that is not available for this model; the message says why in one sentence."""


def _allowed_functions() -> set:
    return {getattr(sp, name) for name, _ in FUNCTIONS.values()}


def _zero_at_random_points(expr, rng: np.random.Generator) -> bool:
    """Whether ``expr`` is 0: numerically at three random points first (cheap), then symbolically."""
    if expr == 0:
        return True
    free = sorted(expr.free_symbols, key=str)
    for _ in range(3):
        point = {s: sp.Float(rng.uniform(-1.3, 1.7)) for s in free}
        try:
            value = complex(expr.xreplace(point).evalf())
        except (TypeError, ValueError):  # DiracDelta and friends: no number
            return False
        if abs(value) > 1e-9:
            return False
    return sp.simplify(expr) == 0


def split_affine(
    exprs: list, u: list, names: tuple[str, ...], method: str, labels: dict | None = None
) -> tuple[list, list[list]]:
    """``F`` and ``G`` of ``x+ = F + G u`` from trees of ``x+`` written in the controls ``u``.

    Parameters
    ----------
    exprs : list of sympy.Expr, length n
        ``x+`` of each state, in the state, parameter and control symbols.
    u : list of sympy.Symbol, length m
    names : tuple of str, length n
        The state names (for the message).
    method : str
        The discretisation (for the message).
    labels : dict, optional
        Symbol -> the config's name of it (the controls, for the message).

    Returns
    -------
    F : list of sympy.Expr, length n
    G : list of lists of sympy.Expr, shape (n, m)

    Raises
    ------
    DiscretizationError
        An ``x+`` that is not affine in the controls, or that uses a function outside the whitelist.
    """
    rng = np.random.default_rng(0)
    labels = labels or {}
    at_zero = {s: sp.Integer(0) for s in u}
    allowed = _allowed_functions()
    f_out, g_out = [], []
    for i, e in enumerate(exprs):
        for j, uj in enumerate(u):
            for k in range(j, len(u)):
                if not _zero_at_random_points(sp.diff(e, uj, u[k]), rng):
                    raise DiscretizationError(
                        f"{method} of this model is not control-affine: the next {names[i]!r} is not affine in "
                        f"the control (its second derivative in {labels.get(u[k], str(u[k]))} does not vanish); choose euler"
                        + (" or semi_implicit" if method != "semi_implicit" else "")
                    )
        f_i = e.xreplace(at_zero)
        g_i = [sp.diff(e, uj).xreplace(at_zero) for uj in u]
        for tree in (f_i, *g_i):
            bad = sorted({type(a).__name__ for a in tree.atoms(sp.Function) if type(a) not in allowed})
            if bad or tree.has(sp.nan, sp.zoo, sp.oo, -sp.oo):
                raise DiscretizationError(
                    f"{method} of this model leaves the next {names[i]!r} undefined or outside the allowed "
                    f"functions ({', '.join(bad) or 'an infinite value'}); choose euler"
                )
        f_out.append(f_i)
        g_out.append(g_i)
    return f_out, g_out


def _flow(f: list, g: list[list], u: list) -> list:
    """``f + g u`` of each state."""
    return [fi + sum((gij * uj for gij, uj in zip(row, u)), sp.Integer(0)) for fi, row in zip(f, g)]


def _at(exprs: list, x: list, values: list) -> list:
    swap = dict(zip(x, values))
    return [e.xreplace(swap) for e in exprs]


def _zoh(f: list, g: list[list], x: list, dt: float, names: tuple[str, ...], labels: dict) -> tuple[list, list[list]]:
    """The exact discretisation of ``xdot = A x + c + B u`` (numbers only) through scipy."""
    from scipy.signal import cont2discrete

    n, m = len(f), len(g[0]) if g else 0
    xs = set(x)
    a = np.zeros((n, n))
    c = np.zeros(n)
    b = np.zeros((n, m))
    for i in range(n):
        jac = [sp.diff(f[i], xj) for xj in x]
        offset = f[i].xreplace({xj: sp.Integer(0) for xj in x})
        rest = sp.expand(f[i] - offset - sum((d * xj for d, xj in zip(jac, x)), sp.Integer(0)))
        if any(d.free_symbols for d in jac) or offset.free_symbols or rest != 0:
            extra = sorted(labels.get(s, str(s)) for s in f[i].free_symbols - xs)
            why = f"it uses the parameters {', '.join(extra)}" if extra else "it is not linear in the states"
            raise DiscretizationError(
                f"zoh is exact for linear time-invariant models only, and the drift of {names[i]!r} is not one "
                f"({why}); choose euler, semi_implicit or rk4"
            )
        a[i] = [float(d) for d in jac]
        c[i] = float(offset)
        for j in range(m):
            if g[i][j].free_symbols:
                raise DiscretizationError(
                    f"zoh is exact for linear time-invariant models only, and the input matrix entry of "
                    f"{names[i]!r} depends on {', '.join(sorted(labels.get(s, str(s)) for s in g[i][j].free_symbols))}; "
                    "choose euler, semi_implicit or rk4"
                )
            b[i, j] = float(g[i][j])
    ad, bd, *_ = cont2discrete((a, np.hstack([b, c[:, None]]), np.eye(n), np.zeros((n, m + 1))), dt, method="zoh")
    f_out = [sum((sp.Float(ad[i, j]) * x[j] for j in range(n)), sp.Float(bd[i, m])) for i in range(n)]
    g_out = [[sp.Float(bd[i, j]) for j in range(m)] for i in range(n)]
    return f_out, g_out


def discretize(
    f: list,
    g: list[list],
    x: list,
    u: list,
    dt: float,
    method: str,
    names: tuple[str, ...],
    velocity_dims: tuple[int, ...] = (),
    labels: dict | None = None,
) -> tuple[list, list[list]]:
    """The discrete step ``x+ = F + G u`` of ``xdot = f + g u`` with the control held over ``dt``.

    Parameters
    ----------
    f : list of sympy.Expr, length n
        The continuous drift, in the state symbols ``x`` (and parameter symbols).
    g : list of lists of sympy.Expr, shape (n, m)
        The continuous input matrix.
    x : list of sympy.Symbol, length n
    u : list of sympy.Symbol, length m
        Symbols for the controls (they appear in no returned tree).
    dt : float
        The time step T, s.
    method : {"euler", "semi_implicit", "zoh", "rk4"}
    names : tuple of str, length n
        The state names (for messages).
    velocity_dims : tuple of int
        ``semi_implicit``: the indices of the velocity states, stepped first.
    labels : dict, optional
        Symbol -> the name the config gave it (state and parameter names, for messages).

    Returns
    -------
    F : list of sympy.Expr, length n
    G : list of lists of sympy.Expr, shape (n, m)

    Raises
    ------
    DiscretizationError
        A scheme that would not stay control-affine here, ``zoh`` of a model that is not linear
        time-invariant, or an unknown scheme.
    """
    T = sp.Float(dt)
    labels = dict(zip(x, names)) | dict(labels or {})
    if method == "zoh":
        return _zoh(f, g, x, dt, names, labels)
    if method == "euler":
        return [xi + T * fi for xi, fi in zip(x, f)], [[T * gij for gij in row] for row in g]
    if method == "semi_implicit":
        flow = _flow(f, g, u)
        nxt = list(x)
        for i in velocity_dims:
            nxt[i] = x[i] + T * flow[i]
        with_new_velocities = _at(flow, [x[i] for i in velocity_dims], [nxt[i] for i in velocity_dims])
        exprs = [nxt[i] if i in velocity_dims else x[i] + T * with_new_velocities[i] for i in range(len(x))]
        return split_affine(exprs, u, names, method, labels)
    if method == "rk4":
        def rate(state: list) -> list:
            return _at(_flow(f, g, u), x, state)

        k1 = rate(x)
        k2 = rate([xi + T / 2 * k for xi, k in zip(x, k1)])
        k3 = rate([xi + T / 2 * k for xi, k in zip(x, k2)])
        k4 = rate([xi + T * k for xi, k in zip(x, k3)])
        exprs = [xi + T / 6 * (a + 2 * b + 2 * c + d) for xi, a, b, c, d in zip(x, k1, k2, k3, k4)]
        return split_affine(exprs, u, names, method, labels)
    raise DiscretizationError(f"unknown discretization {method!r}; choose one of {', '.join(DISCRETIZATIONS)}")


def discretize_linear(a, b, dt: float, method: str) -> tuple[np.ndarray, np.ndarray]:
    """``(A_d (n, n), B_d (n, m))`` of ``xdot = A x + B u`` by :func:`discretize` (one implementation).

    Raises
    ------
    DiscretizationError
        ``semi_implicit`` (a linear system has no named velocities: write it as an expression system).
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    n, m = b.shape
    if method == "semi_implicit":
        raise DiscretizationError(
            "semi_implicit needs named velocity states, which a linear system does not have; write the model as "
            "kind: expression with system.velocities, or choose euler, zoh or rk4"
        )
    x = [sp.Symbol(f"x_{i}", real=True) for i in range(n)]
    u = [sp.Symbol(f"u_{j}", real=True) for j in range(m)]
    f = [sum((sp.Float(a[i, j]) * x[j] for j in range(n)), sp.Integer(0)) for i in range(n)]
    g = [[sp.Float(b[i, j]) for j in range(m)] for i in range(n)]
    fd, gd = discretize(f, g, x, u, dt, method, tuple(f"x{i}" for i in range(n)))
    ad = np.array([[float(sp.diff(fi, xj)) for xj in x] for fi in fd]).reshape(n, n)
    bd = np.array([[float(e) for e in row] for row in gd]).reshape(n, m)
    return ad, bd
