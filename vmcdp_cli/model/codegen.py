"""Print validated sympy trees as numba source, and assemble per-system kernel modules.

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
before it is placed in a module (:func:`check_tokens`); anything else raises
:class:`CodegenError`. The rest of a module is fixed text written in this package.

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
from dataclasses import dataclass

import numpy as np

from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.expr.expressions import ExpressionError


@dataclass(frozen=True)
class KernelSpec:
    """What a system gives the compiled path.

    Attributes
    ----------
    source : str
        Module header defining ``make_aux(theta, consts)``, ``id_step(x, z, aux, u, xn)`` and
        ``node_state(z, z_goal, aux, x)`` (printed, or imported from a built-in's module).
    dependencies : tuple of str
        Files the header imports ``@njit`` functions from (part of the cache key).
    consts : ndarray, shape (c,)
        Fixed numbers ``make_aux`` needs besides theta (time step, control bounds).
    """

    source: str
    dependencies: tuple[str, ...]
    consts: np.ndarray


class CodegenError(ExpressionError):
    """A tree holds something the printer does not emit, or printed text failed the token check."""


_FUNC_NAMES = {
    "sin": "np.sin", "cos": "np.cos", "tan": "np.tan", "asin": "np.arcsin", "acos": "np.arccos",
    "atan": "np.arctan", "sinh": "np.sinh", "cosh": "np.cosh", "tanh": "np.tanh", "exp": "np.exp",
    "log": "np.log", "Abs": "np.abs", "sign": "np.sign",
}  # fmt: skip
_FUNCS: dict = {}


def _functions() -> dict:
    if not _FUNCS:
        _FUNCS.update({getattr(sp, name): code for name, code in _FUNC_NAMES.items()})
    return _FUNCS
_NP_ATTRS = {"sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh", "exp", "log",
             "abs", "sign", "sqrt", "minimum", "maximum"}  # fmt: skip
_SLOTS = {"x", "u", "zd", "aux", "theta"}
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
                if text not in _NP_ATTRS:
                    raise CodegenError(f"attribute {text!r} is not allowed in generated code")
            elif not (text in _SLOTS or text in _HELPERS or _LOCAL.match(text)):
                raise CodegenError(f"name {text!r} is not allowed in generated code")
        else:
            raise CodegenError(f"token {text!r} is not allowed in generated code")
        prev = text


def _number(e) -> str:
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
    locals_taken : int
        Local names ``c_1`` .. ``c_<locals_taken>`` already used by lines the caller prints itself;
        the printer's own locals start after them.
    """

    def __init__(self, names: dict, hoist=frozenset(), hoist_names=None, hoist_first: int = 0, locals_taken: int = 0):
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
        self._counter = [int(locals_taken)]  # local names c_1, c_2, ... (shared with the make_aux printer)

    @property
    def hoisted_count(self) -> int:
        """How many values :attr:`hoisted` puts into ``aux`` (after ``aux[hoist_first - 1]``)."""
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
                self.hoisted.append(f"{slot} = {_checked(code)}")
                self._aux[e] = slot
            return self._aux[e]
        code = self._node(e)
        if self._counts[e] > 1 and not e.is_Atom:
            self._counter[0] += 1
            name = f"c_{self._counter[0]}"
            self.lines.append(f"{name} = {_checked(code)}")
            self._local[e] = name
            return name
        return code

    def _node(self, e) -> str:
        if e.is_Number or e in (sp.pi, sp.E):
            return _number(e)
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


def _checked(code: str) -> str:
    check_tokens(code)
    return code


HEADER = '''"""Generated by vmcdp (vmcdp_cli.model.codegen); do not edit. Regenerated from its hash when missing."""
import numpy as np
from numba import njit

from vmcdp_cli.model.angles import wrap as _wrap

_CACHE = globals().get("_CACHE", True)


@njit(cache=_CACHE, inline="always")
def _sq(a):
    return a * a


@njit(cache=_CACHE)
def _heaviside(a):
    if a > 0.0:
        return 1.0
    if a < 0.0:
        return 0.0
    return 0.5 if a == 0.0 else a

'''


def header_dependencies() -> tuple[str, ...]:
    """Files :data:`HEADER` imports ``@njit`` functions from: part of every generated module's cache key."""
    from vmcdp_cli.model import angles as angle_wrap

    return (angle_wrap.__file__,)


# Least squares G u = r through Householder QR (the pseudo-inverse solution when G has full
# column rank); a rank-deficient G falls back to numba's SVD pseudo-inverse, as numpy's pinv.
LSTSQ = '''

@njit(cache=_CACHE, error_model="numpy")
def _lstsq(g, r, u):
    n, m = g.shape
    a = g.copy()
    b = r.copy()
    scale = 0.0
    for i in range(n):
        for j in range(m):
            scale = max(scale, abs(a[i, j]))
    ok = m <= n and scale > 0.0 and np.isfinite(scale)
    if ok:
        for k in range(m):
            norm = 0.0
            for i in range(k, n):
                norm += a[i, k] * a[i, k]
            norm = np.sqrt(norm)
            if norm <= 1e-13 * scale * max(n, m):
                ok = False
                break
            alpha = -norm if a[k, k] >= 0.0 else norm
            v0 = a[k, k] - alpha
            vnorm2 = v0 * v0
            for i in range(k + 1, n):
                vnorm2 += a[i, k] * a[i, k]
            a[k, k] = alpha
            if vnorm2 > 0.0:
                for j in range(k + 1, m):
                    s = v0 * a[k, j]
                    for i in range(k + 1, n):
                        s += a[i, k] * a[i, j]
                    s = 2.0 * s / vnorm2
                    a[k, j] -= s * v0
                    for i in range(k + 1, n):
                        a[i, j] -= s * a[i, k]
                s = v0 * b[k]
                for i in range(k + 1, n):
                    s += a[i, k] * b[i]
                s = 2.0 * s / vnorm2
                b[k] -= s * v0
                for i in range(k + 1, n):
                    b[i] -= s * a[i, k]
    if ok:
        for k in range(m - 1, -1, -1):
            s = b[k]
            for j in range(k + 1, m):
                s -= a[k, j] * u[j]
            u[k] = s / a[k, k]
        return
    if not np.all(np.isfinite(g)):
        for j in range(m):
            u[j] = np.nan
        return
    gp = np.linalg.pinv(g)
    for j in range(m):
        s = 0.0
        for i in range(n):
            s += gp[j, i] * r[i]
        u[j] = s
'''


# Structure the expressions reveal (issue 30): a square G whose off-diagonal trees are identically zero
# is solved by one division per row instead of the Householder QR of _lstsq (two copies and the
# reflections per call). A zero, tiny (_lstsq's rank threshold) or non-finite diagonal entry hands the
# call to _lstsq, so the rank-deficient and non-finite cases are the general path's.
DIAGONAL_SOLVE = '''

@njit(cache=_CACHE, error_model="numpy")
def _diagonal_solve(g, r, u):
    n = g.shape[0]
    scale = 0.0
    for i in range(n):
        scale = max(scale, abs(g[i, i]))
    ok = scale > 0.0 and np.isfinite(scale)
    for i in range(n):
        if not (np.isfinite(g[i, i]) and abs(g[i, i]) > 1e-13 * scale * n):
            ok = False
    if not ok:
        _lstsq(g, r, u)
        return
    for i in range(n):
        u[i] = r[i] / g[i, i]
'''


def diagonal_input(g: list) -> bool:
    """Whether G (n lists of m sympy trees) is square with every off-diagonal tree identically zero.

    Only trees sympy itself reduces to the number 0 count (``is_zero is True``): a term that
    vanishes only for some states or parameters does not.
    """
    n = len(g)
    return n > 0 and all(len(row) == n for row in g) and all(
        g[i][j].is_zero is True for i in range(n) for j in range(n) if i != j
    )


def _indent(lines: list[str], depth: int = 1) -> str:
    pad = "    " * depth
    return "\n".join(pad + line for line in lines)


def expression_system_source(
    f: list, g: list, df: list, dg: list, x_syms: list, theta_syms: list, u_lower, u_upper, angle_dims, dt: float,
    saturation: str = "per_axis",
    id_steps: int = 1,
) -> str:
    """Module header for an expression system: ``make_aux``, ``id_step``, ``node_state`` and batches.

    Parameters
    ----------
    f : list of n sympy trees; g : n lists of m trees; df : n lists of p trees (dF/dtheta);
    dg : n lists of m lists of p trees (dG/dtheta)
    x_syms, theta_syms : the internal symbols of the state and the parameters
    u_lower, u_upper : (m,) control box; angle_dims : wrapped state components
    saturation : ``"per_axis"`` (clip each component) or ``"scale"`` (:mod:`vmcdp_cli.model.saturation`)
    id_steps : r of the ID law; ``r > 1`` prints the r-step law of :mod:`vmcdp_cli.model.multistep` as ``id_step``
        (Gauss-Newton on the r-step map; ``state_jacobian`` = d(F + G u)/dx printed from sympy derivatives)
    """
    n, m, p = len(f), len(g[0]) if g else 0, len(theta_syms)
    names = {s: f"x[{i}]" for i, s in enumerate(x_syms)} | {t: f"aux[{k}]" for k, t in enumerate(theta_syms)}
    pr = ExpressionPrinter(names, hoist=theta_syms, hoist_names={t: f"theta[{k}]" for k, t in enumerate(theta_syms)},
                           hoist_first=p)  # fmt: skip
    pr.count([*f, *[e for row in g for e in row]])
    body = [f"f[{i}] = {_checked(pr.expr(e))}" for i, e in enumerate(f)]
    body += [f"g[{i}, {j}] = {_checked(pr.expr(e))}" for i, row in enumerate(g) for j, e in enumerate(row)]
    fg_lines = pr.lines + body
    n_aux = p + pr.hoisted_count
    aux_lines = [f"aux = np.empty({n_aux})"] + [f"aux[{k}] = theta[{k}]" for k in range(p)] + pr.hoisted
    dnames = {s: f"x[{i}]" for i, s in enumerate(x_syms)} | {t: f"theta[{k}]" for k, t in enumerate(theta_syms)}
    dpr = ExpressionPrinter(dnames)
    dpr.count([e for row in df for e in row] + [e for row in dg for col in row for e in col])
    dbody = [f"df[{i}, {k}] = {_checked(dpr.expr(e))}" for i, row in enumerate(df) for k, e in enumerate(row)]
    dbody += [
        f"dg[{i}, {j}, {k}] = {_checked(dpr.expr(e))}"
        for i, row in enumerate(dg) for j, col in enumerate(row) for k, e in enumerate(col)
    ]  # fmt: skip
    d_lines = dpr.lines + dbody or ["pass"]
    lo = ", ".join(_number(v) for v in u_lower)
    hi = ", ".join(_number(v) for v in u_upper)
    wrap = "".join(f"\n    r[{a}] = _wrap(r[{a}])" for a in angle_dims)
    sat_header, sat_lines = _saturation_text(saturation, u_lower, u_upper, m)
    if id_steps > 1:
        return (
            HEADER + LSTSQ + sat_header
            + _common_text(n, m, p, n_aux, lo, hi, aux_lines, fg_lines, d_lines)
            + _multistep_text(f, g, x_syms, theta_syms, n, m, int(id_steps), angle_dims, sat_lines)
        )  # fmt: skip
    if diagonal_input(g):  # one division per row (DIAGONAL_SOLVE), the QR solve as its fallback
        return (
            HEADER + LSTSQ + DIAGONAL_SOLVE + sat_header
            + _common_text(n, m, p, n_aux, lo, hi, aux_lines, fg_lines, d_lines)
            + _one_step_text(n, m, wrap, sat_lines, solve="_diagonal_solve")
        )  # fmt: skip
    return (
        HEADER + LSTSQ + sat_header
        + _common_text(n, m, p, n_aux, lo, hi, aux_lines, fg_lines, d_lines)
        + _one_step_text(n, m, wrap, sat_lines)
    )  # fmt: skip


def _one_step_text(n: int, m: int, wrap: str, sat_lines: str, solve: str = "_lstsq") -> str:
    """``id_step`` of the paper's one-step law (eq. 7): least squares toward z, saturation, eq. 1.

    ``solve`` is the helper that solves ``G u = r``: ``_lstsq``, or ``_diagonal_solve`` for a diagonal G.
    """
    if solve not in ("_lstsq", "_diagonal_solve"):
        raise CodegenError(f"unknown solve {solve!r}")
    return f'''

@njit(cache=_CACHE, error_model="numpy")
def id_step(x, z, aux, u, xn):
    """Eq. 7 toward z (the target state is z: the planning space is the state), saturation, eq. 1."""
    f = np.empty({n})
    g = np.empty(({n}, {m}))
    drift_and_input(x, aux, f, g)
    r = np.empty({n})
    for i in range({n}):
        r[i] = z[i] - f[i]{wrap}
    {solve}(g, r, u)
{sat_lines}
    for i in range({n}):
        acc = 0.0
        for j in range({m}):
            acc += g[i, j] * u[j]
        xn[i] = f[i] + acc
'''


def _common_text(n, m, p, n_aux, lo, hi, aux_lines, fg_lines, d_lines) -> str:
    """The parts of an expression module besides ``id_step`` (shared by the one-step and r-step laws)."""
    return f'''

N_STATES, N_CONTROLS, N_PARAMS, N_AUX = {n}, {m}, {p}, {n_aux}
U_LOWER = np.array([{lo}])
U_UPPER = np.array([{hi}])


@njit(cache=_CACHE, error_model="numpy")
def make_aux(theta, consts):
    """Per-step data: the parameters, then every parameter-only sub-tree of F and G."""
{_indent(aux_lines)}
    return aux


@njit(cache=_CACHE, error_model="numpy")
def drift_and_input(x, aux, f, g):
    """F (n,) and G (n, m) at one state."""
{_indent(fg_lines)}


@njit(cache=_CACHE)
def node_state(z, z_goal, aux, x):
    for i in range({n}):
        x[i] = z[i]


@njit(cache=_CACHE, error_model="numpy")
def param_derivatives(x, theta, df, dg):
    """dF/dtheta (n, p) and dG/dtheta (n, m, p) at one state."""
{_indent(d_lines)}


@njit(cache=_CACHE, error_model="numpy")
def drift_batch(xs, theta, consts):
    aux = make_aux(theta, consts)
    out = np.empty((xs.shape[0], {n}))
    g = np.empty(({n}, {m}))
    for k in range(xs.shape[0]):
        drift_and_input(xs[k], aux, out[k], g)
    return out


@njit(cache=_CACHE, error_model="numpy")
def input_matrix_batch(xs, theta, consts):
    aux = make_aux(theta, consts)
    out = np.empty((xs.shape[0], {n}, {m}))
    f = np.empty({n})
    for k in range(xs.shape[0]):
        drift_and_input(xs[k], aux, f, out[k])
    return out


@njit(cache=_CACHE, error_model="numpy")
def step_batch(xs, us, theta, consts):
    aux = make_aux(theta, consts)
    out = np.empty((xs.shape[0], {n}))
    f = np.empty({n})
    g = np.empty(({n}, {m}))
    for k in range(xs.shape[0]):
        drift_and_input(xs[k], aux, f, g)
        for i in range({n}):
            acc = 0.0
            for j in range({m}):
                acc += g[i, j] * us[k, j]
            out[k, i] = f[i] + acc
    return out
'''


def state_jacobian_trees(f: list, g: list, x_syms: list, u_syms: list) -> list:
    """``d(F + G u)/dx`` as n lists of n sympy trees over the state, parameter and control symbols."""
    h = [f[i] + sp.Add(*[g[i][j] * u_syms[j] for j in range(len(u_syms))]) for i in range(len(f))]
    return [[sp.diff(h_i, x_l) for x_l in x_syms] for h_i in h]


def _multistep_text(f, g, x_syms, theta_syms, n: int, m: int, r: int, angle_dims, sat_lines: str) -> str:
    """``state_jacobian``, ``id_sequence`` (the unsaturated r-step law) and ``id_step`` for ``r > 1``.

    Step for step the numpy reference :func:`vmcdp_cli.model.multistep.control_sequence`.
    """
    from vmcdp_cli.model.multistep import GN_ITERATIONS, RESIDUAL_TOL

    u_syms = [sp.Symbol(f"u_{j}", real=True) for j in range(m)]
    jac = state_jacobian_trees(f, g, x_syms, u_syms)
    names = {s: f"x[{i}]" for i, s in enumerate(x_syms)} | {t: f"aux[{k}]" for k, t in enumerate(theta_syms)}
    names |= {s: f"u[{j}]" for j, s in enumerate(u_syms)}
    pr = ExpressionPrinter(names)
    pr.count([e for row in jac for e in row])
    body = [f"a[{i}, {j}] = {_checked(pr.expr(e))}" for i, row in enumerate(jac) for j, e in enumerate(row)]
    a_lines = pr.lines + body
    wrap = "".join(f"\n        r[{a}] = _wrap(r[{a}])" for a in angle_dims)
    rm = r * m
    return f'''

ID_STEPS, GN_ITERATIONS, RESIDUAL_TOL = {r}, {int(GN_ITERATIONS)}, {float(RESIDUAL_TOL)!r}


@njit(cache=_CACHE, error_model="numpy")
def state_jacobian(x, aux, u, a):
    """d(F + G u)/dx (n, n) at one state and control."""
{_indent(a_lines)}


@njit(cache=_CACHE, error_model="numpy")
def id_sequence(x, z, aux, useq):
    """The unsaturated r-step law: useq (r m,) with x_r = z, Gauss-Newton from 0 (vmcdp_cli.model.multistep)."""
    f = np.empty({n})
    g = np.empty(({n}, {m}))
    a = np.empty(({n}, {n}))
    states = np.empty(({r + 1}, {n}))
    jac = np.empty(({n}, {rm}))
    prod = np.empty(({n}, {n}))
    tmp = np.empty(({n}, {n}))
    r = np.empty({n})
    du = np.empty({rm})
    for j in range({rm}):
        useq[j] = 0.0
    top = 1.0
    for i in range({n}):
        top = max(top, abs(z[i]))
    scale = RESIDUAL_TOL * top
    for it in range(GN_ITERATIONS):
        for i in range({n}):
            states[0, i] = x[i]
        for k in range({r}):
            drift_and_input(states[k], aux, f, g)
            for i in range({n}):
                acc = 0.0
                for j in range({m}):
                    acc += g[i, j] * useq[k * {m} + j]
                states[k + 1, i] = f[i] + acc
        for i in range({n}):
            r[i] = z[i] - states[{r}, i]{wrap}
        worst = 0.0
        for i in range({n}):
            worst = max(worst, abs(r[i]))
        if not (worst > scale):
            break
        for i in range({n}):
            for l in range({n}):
                prod[i, l] = 1.0 if i == l else 0.0
        for k in range({r - 1}, -1, -1):
            drift_and_input(states[k], aux, f, g)
            for i in range({n}):
                for j in range({m}):
                    acc = 0.0
                    for l in range({n}):
                        acc += prod[i, l] * g[l, j]
                    jac[i, k * {m} + j] = acc
            if k == 0:
                break
            state_jacobian(states[k], aux, useq[k * {m}:(k + 1) * {m}], a)
            for i in range({n}):
                for l in range({n}):
                    acc = 0.0
                    for q in range({n}):
                        acc += prod[i, q] * a[q, l]
                    tmp[i, l] = acc
            for i in range({n}):
                for l in range({n}):
                    prod[i, l] = tmp[i, l]
        _lstsq(jac, r, du)
        for j in range({rm}):
            useq[j] += du[j]


@njit(cache=_CACHE, error_model="numpy")
def id_sequence_batch(xs, zs, theta, consts):
    """id_sequence at every row, shape (N, r m)."""
    aux = make_aux(theta, consts)
    out = np.empty((xs.shape[0], {rm}))
    for k in range(xs.shape[0]):
        id_sequence(xs[k], zs[k], aux, out[k])
    return out


@njit(cache=_CACHE, error_model="numpy")
def state_jacobian_batch(xs, us, theta, consts):
    """state_jacobian at every row, shape (N, n, n)."""
    aux = make_aux(theta, consts)
    out = np.empty((xs.shape[0], {n}, {n}))
    for k in range(xs.shape[0]):
        state_jacobian(xs[k], aux, us[k], out[k])
    return out


@njit(cache=_CACHE, error_model="numpy")
def id_step(x, z, aux, u, xn):
    """The first control of the r-step law toward z, saturation, eq. 1."""
    useq = np.empty({rm})
    id_sequence(x, z, aux, useq)
    for j in range({m}):
        u[j] = useq[j]
{sat_lines}
    f = np.empty({n})
    g = np.empty(({n}, {m}))
    drift_and_input(x, aux, f, g)
    for i in range({n}):
        acc = 0.0
        for j in range({m}):
            acc += g[i, j] * u[j]
        xn[i] = f[i] + acc
'''


def _saturation_text(saturation: str, u_lower, u_upper, m: int) -> tuple[str, str]:
    """Module-header text and ``id_step`` lines that saturate ``u`` in place (:mod:`vmcdp_cli.model.saturation`).

    ``per_axis`` gives the clipping loop (and no header text, so its modules are unchanged);
    ``scale`` imports :func:`vmcdp_cli.model.saturation.scale_into_box` and its centre.
    """
    if saturation == "per_axis":
        return "", (f"    for j in range({m}):\n"
                    "        u[j] = min(max(u[j], U_LOWER[j]), U_UPPER[j])")  # fmt: skip
    if saturation != "scale":
        raise CodegenError(f"unknown saturation {saturation!r}")
    from vmcdp_cli.model.saturation import scale_center

    centre = ", ".join(_number(v) for v in scale_center(u_lower, u_upper))
    header = ("\nfrom vmcdp_cli.model.saturation import scale_into_box as _scale_into_box\n"
              f"SCALE_CENTER = np.array([{centre}])\n")  # fmt: skip
    return header, "    _scale_into_box(u, U_LOWER, U_UPPER, SCALE_CENTER)"


def builtin_system_source(module: str, id_step: str, node_state: str, make_aux: str) -> str:
    """Module header for a built-in system whose ``@njit`` kernels live in ``module``."""
    for name in (id_step, node_state, make_aux):
        if not re.match(r"^[A-Za-z_][A-Za-z0-9_]*$", name):
            raise CodegenError(f"bad kernel name {name!r}")
    if not re.match(r"^vmcdp_cli(\.[A-Za-z_][A-Za-z0-9_]*)+$", module):
        raise CodegenError(f"bad module {module!r}")
    return HEADER + f"\nfrom {module} import {id_step} as id_step, {node_state} as node_state, {make_aux} as make_aux\n"


QUADRATIC_COST = '''

@njit(cache=_CACHE)
def stage(x, u, zd, q, r, dt):
    """Quadratic tracking: T [(z_d - z)^T Q (z_d - z) + u^T R u] over the planning coordinates (angles wrapped)."""
    total = 0.0
    k = PLAN_DIMS.shape[0]
    for a in range(k):
        ea = zd[a] - x[PLAN_DIMS[a]]
        if ANGLE_PLAN[a]:
            ea = _wrap(ea)
        for b in range(k):
            eb = zd[b] - x[PLAN_DIMS[b]]
            if ANGLE_PLAN[b]:
                eb = _wrap(eb)
            total += ea * q[a, b] * eb
    m = u.shape[0]
    for a in range(m):
        for b in range(m):
            total += u[a] * r[a, b] * u[b]
    return dt * total
'''

MINIMUM_TIME_COST = '''

@njit(cache=_CACHE)
def stage(x, u, zd, q, r, dt):
    """Minimum time: every step costs T."""
    return dt
'''


def expression_cost_source(lx, lu, x_syms, zd_syms, u_syms, angle_pairs=()) -> str:
    """``stage`` for an expression cost ``T (l_x(x, z_d) + l_u(u))``.

    ``angle_pairs`` holds ``(a, i)``: state ``i`` is an angle and planning coordinate ``a``; the
    state is read in the branch nearest its command, ``zd[a] - _wrap(zd[a] - x[i])``, as
    :meth:`vmcdp_cli.model.costs.ExpressionCost.state_part` does.
    """
    names = {s: f"x[{i}]" for i, s in enumerate(x_syms)} | {s: f"zd[{i}]" for i, s in enumerate(zd_syms)}
    names |= {s: f"u[{j}]" for j, s in enumerate(u_syms)}
    branch = []
    for j, (a, i) in enumerate(angle_pairs, start=1):
        branch.append(f"c_{j} = " + _checked(f"(zd[{int(a)}] - _wrap((zd[{int(a)}] - x[{int(i)}])))"))
        names[x_syms[int(i)]] = f"c_{j}"
    pr = ExpressionPrinter(names, locals_taken=len(branch))
    pr.count([lx, lu])
    a, b = _checked(pr.expr(lx)), _checked(pr.expr(lu))
    lines = branch + pr.lines + [f"return dt * ({a} + {b})"]
    return f'''

@njit(cache=_CACHE, error_model="numpy")
def stage(x, u, zd, q, r, dt):
    """Expression cost T (l_x + l_u)."""
{_indent(lines)}
'''
