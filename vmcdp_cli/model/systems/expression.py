"""A control-affine system defined by expressions in a config (no Python needed).

F and G are whitelisted expressions (see :mod:`vmcdp_cli.expr.expressions`) over the
state names, parameter names, constants and ``T``; they may not depend on the
controls, which keeps the system control-affine. ``dF/dtheta`` and
``dG/dtheta`` are differentiated symbolically with sympy; ``du/dtheta`` of the
ID law then follows from the derivative of the pseudo-inverse (Golub and
Pereyra, 1973): ``d(G+) = -G+ dG G+ + G+ G+^T dG^T (I - G G+) + (I - G+ G) dG^T G+^T G+``.

Compiled path: the trees (and their derivatives) are printed to numba source by
:mod:`vmcdp_cli.model.codegen` at construction (only internal names and float literals reach the
source) and imported through the kernel cache on first use. ``drift``, ``input_matrix``,
``step`` and the parameter derivatives then run compiled for batches; with ``compiled=False``
(``solver.backend: numpy``) they use the numpy interpreter :func:`vmcdp_cli.expr.expressions.evaluate`,
the reference. Symbols are declared real, so the derivative of ``abs`` is ``sign`` (and of
``sign``, ``min``, ``max`` a Dirac delta or a Heaviside step, evaluated as 0 and a step).
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.model.codegen import KernelSpec, expression_system_source, header_dependencies
from vmcdp_cli.expr.expressions import ExpressionError, evaluate, parse
from vmcdp_cli.expr.jit_cache import load_kernel_module
from vmcdp_cli.model.saturation import kernel_dependencies
from vmcdp_cli.expr.step_reach import plan_step_bound
from vmcdp_cli.model.systems.base import ControlAffineSystem

_NO_CONSTS = np.zeros(0)


class ExpressionSystem(ControlAffineSystem):
    """``x+ = F(x, theta) + G(x, theta) u`` from expression strings."""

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
        compiled: bool = True,
        saturation: str = "per_axis",
        id_steps: int = 1,
    ):
        self.state_names = tuple(states)
        self.control_names = tuple(controls)
        self.param_names = tuple(parameters)
        self.dt = float(dt)
        self.u_lower = np.asarray(u_lower, dtype=float)
        self.u_upper = np.asarray(u_upper, dtype=float)
        self.angle_dims = tuple(states.index(a) for a in angles)
        self._x = [sp.Symbol(f"x_{i}", real=True) for i in range(len(states))]
        self._theta = [sp.Symbol(f"theta_{k}", real=True) for k in range(len(parameters))]
        symbols: dict[str, object] = {name: s for name, s in zip(states, self._x)}
        symbols.update({name: s for name, s in zip(parameters, self._theta)})
        symbols.update({name: sp.Float(v) for name, v in constants.items()})
        symbols["T"] = sp.Float(self.dt)
        self._f = [parse(e, symbols) for e in drift]
        self._g = [[parse(e, symbols) for e in row] for row in input_matrix]
        self._df = [[sp.diff(f, t) for t in self._theta] for f in self._f]
        self._dg = [[[sp.diff(g, t) for t in self._theta] for g in row] for row in self._g]
        bad = (sp.nan, sp.zoo, sp.oo, -sp.oo)
        for i, row in enumerate(self._df):
            for k, d in enumerate(row):
                if d.has(*bad):
                    raise ExpressionError(f"drift.{i}: its derivative by {parameters[k]!r} is undefined")
        for i, row in enumerate(self._dg):
            for j, col in enumerate(row):
                for k, d in enumerate(col):
                    if d.has(*bad):
                        raise ExpressionError(f"input_matrix.{i}.{j}: its derivative by {parameters[k]!r} is undefined")
        self.compiled = bool(compiled)
        self.saturation = saturation
        self._jac = None
        self._u = [sp.Symbol(f"u_{j}", real=True) for j in range(len(controls))]
        self._dependencies = kernel_dependencies(saturation)
        self.set_id_steps(id_steps)

    def set_id_steps(self, r: int) -> None:
        """Use the r-step ID law (:mod:`vmcdp_cli.model.multistep`; 1 is eq. 7) and print its kernels; before any run."""
        self.id_steps = int(r)
        self._source = expression_system_source(
            self._f, self._g, self._df, self._dg, self._x, self._theta, self.u_lower, self.u_upper, self.angle_dims,
            self.dt, self.saturation, self.id_steps,
        )  # fmt: skip
        self._kernels = None

    def max_plan_step(self) -> float:
        """The one-step reach of the planning coordinates, derived from F and G (:mod:`vmcdp_cli.expr.step_reach`)."""
        bound = self.__dict__.get("_plan_step_bound")
        if bound is None:  # sympy interval arithmetic: computed once
            bound = self.__dict__["_plan_step_bound"] = plan_step_bound(
                self._f, self._g, self._x, self.plan_dims, self.u_lower, self.u_upper
            )
        return bound

    def expression_trees(self):
        """The validated trees of F and G and their parameter derivatives
        (:class:`~vmcdp_cli.model.systems.symbolic.SystemTrees`: what the numba kernels and the C export print)."""
        from vmcdp_cli.model.systems.symbolic import SystemTrees

        return SystemTrees(self._x, self._theta, self._f, self._g, self._df, self._dg)

    def symbolic_model(self):
        """F and G as sympy matrices: the validated trees moved onto the real symbols of
        :class:`~vmcdp_cli.model.systems.symbolic.SymbolicModel`."""
        return self.expression_trees().symbolic_model(self.m)

    def kernel_spec(self) -> KernelSpec:
        """The compiled path's view of the system (printed from the sympy trees)."""
        return KernelSpec(self._source, self._dependencies, np.zeros(0))

    def _module(self):
        if self._kernels is None:
            self._kernels = load_kernel_module(self._source, (*self._dependencies, *header_dependencies()))
        return self._kernels

    def _values(self, x: np.ndarray, theta: np.ndarray) -> dict:
        vals = {s: x[:, i] for i, s in enumerate(self._x)}
        vals.update({s: float(theta[k]) for k, s in enumerate(self._theta)})
        return vals

    def drift(self, x, theta):
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if self.compiled:
            return self._module().drift_batch(np.ascontiguousarray(x), np.asarray(theta, float), _NO_CONSTS)
        vals = self._values(x, np.asarray(theta, dtype=float))
        return np.stack([evaluate(f, vals, (x.shape[0],)) for f in self._f], axis=-1)

    def input_matrix(self, x, theta):
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if self.compiled:
            return self._module().input_matrix_batch(np.ascontiguousarray(x), np.asarray(theta, float), _NO_CONSTS)
        vals = self._values(x, np.asarray(theta, dtype=float))
        shape = (x.shape[0],)
        return np.stack([np.stack([evaluate(g, vals, shape) for g in row], axis=-1) for row in self._g], axis=-2)

    def step(self, x, u, theta):
        if not self.compiled:
            return super().step(x, u, theta)
        x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=float)))
        u = np.ascontiguousarray(np.broadcast_to(np.atleast_2d(np.asarray(u, dtype=float)), (x.shape[0], self.m)))
        return self._module().step_batch(x, u, np.asarray(theta, float), _NO_CONSTS)

    def _param_derivatives(self, x: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dF/dtheta (n, p) and dG/dtheta (n, m, p) at one state."""
        if self.compiled:
            df, dg = np.zeros((self.n, self.p)), np.zeros((self.n, self.m, self.p))
            self._module().param_derivatives(np.asarray(x, float)[0], np.asarray(theta, float), df, dg)
            return df, dg
        vals = self._values(x, theta)
        df = np.array([[evaluate(d, vals, (1,))[0] for d in row] for row in self._df]).reshape(self.n, self.p)
        dg = np.array([[[evaluate(d, vals, (1,))[0] for d in col] for col in row] for row in self._dg])
        return df, dg.reshape(self.n, self.m, self.p)

    def param_derivatives(self, x, theta):
        return self._param_derivatives(np.atleast_2d(np.asarray(x, dtype=float))[:1], np.asarray(theta, float))

    def state_jacobian(self, x, u, theta):
        """``d(F + G u)/dx`` (N, n, n) from the sympy derivatives (compiled when ``compiled``, else interpreted)."""
        x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=float)))
        u = np.ascontiguousarray(np.broadcast_to(np.atleast_2d(np.asarray(u, dtype=float)), (x.shape[0], self.m)))
        theta = np.asarray(theta, dtype=float)
        if self.compiled and self.id_steps > 1:
            return self._module().state_jacobian_batch(x, u, theta, _NO_CONSTS)
        if self._jac is None:
            from vmcdp_cli.model.codegen import state_jacobian_trees

            self._jac = state_jacobian_trees(self._f, self._g, self._x, self._u)
        vals = self._values(x, theta)
        vals.update({s: u[:, j] for j, s in enumerate(self._u)})
        shape = (x.shape[0],)
        return np.stack([np.stack([evaluate(e, vals, shape) for e in row], axis=-1) for row in self._jac], axis=-2)

    def control_param_jacobian(self, x, z, theta):
        if self.id_steps > 1:
            from vmcdp_cli.model.multistep import control_param_jacobian

            return control_param_jacobian(self, x, self.target_state(np.atleast_2d(x), z)[0], theta, self.id_steps)
        x = np.atleast_2d(np.asarray(x, dtype=float))[:1]
        theta = np.asarray(theta, dtype=float)
        g = self.input_matrix(x, theta)[0]
        gp = np.linalg.pinv(g)
        residual = self.state_difference(self.target_state(x, z)[0], self.drift(x, theta)[0])
        df, dg = self._param_derivatives(x, theta)
        eye_n, eye_m = np.eye(self.n), np.eye(self.m)
        jac = np.zeros((self.m, self.p))
        for k in range(self.p):
            dgk = dg[:, :, k]
            dgp = -gp @ dgk @ gp + gp @ gp.T @ dgk.T @ (eye_n - g @ gp) + (eye_m - gp @ g) @ dgk.T @ gp.T @ gp
            jac[:, k] = dgp @ residual - gp @ df[:, k]
        return jac
