"""The dynamics of an expression system, parsed once: ``x+ = F(x, theta) + G(x, theta) u`` as sympy trees.

:class:`ExpressionDynamics` is what a config's ``system: {kind: expression}`` section means before any
inverse-dynamics law is chosen: the parsed trees of ``F`` and ``G``, their parameter derivatives, the
control box, and the numpy interpreter (:func:`vmcdp_cli.expr.expressions.evaluate`, the reference) over
them. It exists before the system does, so that ``solver.id_steps: auto`` can be resolved through the
ID-law diagnosis (:func:`vmcdp_cli.model.multistep.diagnose`, which needs only these evaluations) and the
:class:`~vmcdp_cli.model.systems.expression.ExpressionSystem` constructed once, with its ``r``, from the
same trees.
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.expr.expressions import ExpressionError, evaluate, parse
from vmcdp_cli.model.systems.base import ControlAffineSystem


class ExpressionDynamics:
    """``F`` and ``G`` of an expression system as sympy trees, with their numpy interpreter.

    Parameters
    ----------
    states, controls, parameters : list of str
        Names of the n states, m controls and p uncertain parameters.
    constants : dict of str to float
        Named constants the expressions may use.
    drift : list of str or float, length n
        One expression of ``F`` per state.
    input_matrix : list of lists of str or float, shape (n, m)
        The expressions of ``G``.
    u_lower, u_upper : array_like, shape (m,)
        The control box.
    dt : float
        The time step T (the expressions may use ``T``).
    angles : list of str
        States whose differences wrap to (-pi, pi].
    discretization : str, optional
        When given, ``drift`` and ``input_matrix`` are the continuous ``f`` and ``g`` of ``xdot = f + g u`` and
        are made discrete first (:func:`vmcdp_cli.model.systems.continuous.discretize`: ``euler``,
        ``semi_implicit``, ``zoh`` or ``rk4``); every attribute below is then of the discrete step.
    velocities : list of str
        The velocity states of ``semi_implicit``.

    Attributes
    ----------
    x_symbols, theta_symbols, u_symbols : list of sympy.Symbol
        The state (n), parameter (p) and control (m) symbols the trees are written in.
    f : list of sympy.Expr, length n
    g : list of lists of sympy.Expr, shape (n, m)
    df : list of lists of sympy.Expr, shape (n, p)
        ``dF/dtheta``.
    dg : nested lists of sympy.Expr, shape (n, m, p)
        ``dG/dtheta``.

    Raises
    ------
    ExpressionError
        An expression that does not parse, or a parameter derivative that is undefined (nan or zoo);
        :class:`~vmcdp_cli.model.systems.continuous.DiscretizationError` (a subclass) for a discretisation
        that would not stay control-affine.
    """

    def __init__(
        self,
        states: list[str],
        controls: list[str],
        parameters: list[str],
        constants: dict[str, float],
        drift: list,
        input_matrix: list[list],
        u_lower,
        u_upper,
        dt: float,
        angles: list[str] = (),
        discretization: str | None = None,
        velocities: list[str] = (),
    ):
        self.state_names = tuple(states)
        self.control_names = tuple(controls)
        self.param_names = tuple(parameters)
        self.dt = float(dt)
        self.u_lower = np.asarray(u_lower, dtype=float)
        self.u_upper = np.asarray(u_upper, dtype=float)
        self.angle_dims = tuple(states.index(a) for a in angles)
        self.x_symbols = [sp.Symbol(f"x_{i}", real=True) for i in range(len(states))]
        self.theta_symbols = [sp.Symbol(f"theta_{k}", real=True) for k in range(len(parameters))]
        self.u_symbols = [sp.Symbol(f"u_{j}", real=True) for j in range(len(controls))]
        symbols: dict[str, object] = {name: s for name, s in zip(states, self.x_symbols)}
        symbols.update({name: s for name, s in zip(parameters, self.theta_symbols)})
        symbols.update({name: sp.Float(v) for name, v in constants.items()})
        symbols["T"] = sp.Float(self.dt)
        self.f = [parse(e, symbols) for e in drift]
        self.g = [[parse(e, symbols) for e in row] for row in input_matrix]
        self.discretization = discretization
        if discretization is not None:  # the continuous f and g become the discrete F and G here, before anything
            from vmcdp_cli.model.systems.continuous import discretize

            labels = dict(zip(self.theta_symbols, self.param_names)) | dict(zip(self.u_symbols, self.control_names))
            self.f, self.g = discretize(self.f, self.g, self.x_symbols, self.u_symbols, self.dt, discretization,
                                        self.state_names, tuple(states.index(v) for v in velocities), labels)  # fmt: skip
        self.df = [[sp.diff(f, t) for t in self.theta_symbols] for f in self.f]
        self.dg = [[[sp.diff(g, t) for t in self.theta_symbols] for g in row] for row in self.g]
        bad = (sp.nan, sp.zoo, sp.oo, -sp.oo)
        for i, row in enumerate(self.df):
            for k, d in enumerate(row):
                if d.has(*bad):
                    raise ExpressionError(f"drift.{i}: its derivative by {parameters[k]!r} is undefined")
        for i, row in enumerate(self.dg):
            for j, col in enumerate(row):
                for k, d in enumerate(col):
                    if d.has(*bad):
                        raise ExpressionError(f"input_matrix.{i}.{j}: its derivative by {parameters[k]!r} is undefined")
        self._jac = None

    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def m(self) -> int:
        return len(self.control_names)

    @property
    def p(self) -> int:
        return len(self.param_names)

    # The same eq. 1 step and angle-wrapped difference as every system, over this class's F and G.
    step = ControlAffineSystem.step
    state_difference = ControlAffineSystem.state_difference

    def _values(self, x: np.ndarray, theta: np.ndarray) -> dict:
        vals = {s: x[:, i] for i, s in enumerate(self.x_symbols)}
        vals.update({s: float(theta[k]) for k, s in enumerate(self.theta_symbols)})
        return vals

    def drift(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``F(x, theta)`` by the interpreter; x (N, n) -> (N, n)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        vals = self._values(x, np.asarray(theta, dtype=float))
        return np.stack([evaluate(f, vals, (x.shape[0],)) for f in self.f], axis=-1)

    def input_matrix(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``G(x, theta)`` by the interpreter; x (N, n) -> (N, n, m)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        vals = self._values(x, np.asarray(theta, dtype=float))
        shape = (x.shape[0],)
        return np.stack([np.stack([evaluate(g, vals, shape) for g in row], axis=-1) for row in self.g], axis=-2)

    def state_jacobian(self, x: np.ndarray, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``d(F + G u)/dx`` by the interpreter from the sympy derivatives; x (N, n), u (N, m) -> (N, n, n)."""
        x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=float)))
        u = np.ascontiguousarray(np.broadcast_to(np.atleast_2d(np.asarray(u, dtype=float)), (x.shape[0], self.m)))
        if self._jac is None:
            from vmcdp_cli.model.codegen import state_jacobian_trees

            self._jac = state_jacobian_trees(self.f, self.g, self.x_symbols, self.u_symbols)
        vals = self._values(x, np.asarray(theta, dtype=float))
        vals.update({s: u[:, j] for j, s in enumerate(self.u_symbols)})
        shape = (x.shape[0],)
        return np.stack([np.stack([evaluate(e, vals, shape) for e in row], axis=-1) for row in self._jac], axis=-2)

    def param_derivatives(self, x: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``dF/dtheta`` (n, p) and ``dG/dtheta`` (n, m, p) by the interpreter at one state x (1, n)."""
        vals = self._values(np.atleast_2d(np.asarray(x, dtype=float))[:1], np.asarray(theta, dtype=float))
        df = np.array([[evaluate(d, vals, (1,))[0] for d in row] for row in self.df]).reshape(self.n, self.p)
        dg = np.array([[[evaluate(d, vals, (1,))[0] for d in col] for col in row] for row in self.dg])
        return df, dg.reshape(self.n, self.m, self.p)
