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
the reference, which lives with the parsed trees in
:class:`~vmcdp_cli.model.systems.expression_dynamics.ExpressionDynamics`. The system is constructed from
those trees with its ID law's ``r`` (``solver.id_steps``, resolved before construction) and never
changes afterwards. Symbols are declared real, so the derivative of ``abs`` is ``sign`` (and of
``sign``, ``min``, ``max`` a Dirac delta or a Heaviside step, evaluated as 0 and a step).
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.codegen import KernelSpec, expression_system_source, header_dependencies
from vmcdp_cli.expr.jit_cache import load_kernel_module
from vmcdp_cli.model.saturation import kernel_dependencies
from vmcdp_cli.expr.step_reach import plan_step_bound
from vmcdp_cli.model.systems.base import ControlAffineSystem
from vmcdp_cli.model.systems.expression_dynamics import ExpressionDynamics

_NO_CONSTS = np.zeros(0)


class ExpressionSystem(ControlAffineSystem):
    """``x+ = F(x, theta) + G(x, theta) u`` from expression strings, with its ID law and backend fixed at construction.

    Parameters
    ----------
    dynamics : ExpressionDynamics
        The parsed F and G (:mod:`vmcdp_cli.model.systems.expression_dynamics`).
    compiled : bool
        Evaluate through the generated numba kernels (``solver.backend: numba``), else the interpreter.
    saturation : {"per_axis", "scale"}
        How the ID law brings its control into the box.
    id_steps : int
        Steps r of the ID law (``solver.id_steps`` resolved; 1 is eq. 7). The kernel source is printed
        once, here, for this r: nothing changes it afterwards.

    See Also
    --------
    from_expressions : the same from the expression strings.
    """

    def __init__(
        self, dynamics: ExpressionDynamics, compiled: bool = True, saturation: str = "per_axis", id_steps: int = 1
    ):
        self.dynamics = dynamics
        self.state_names = dynamics.state_names
        self.control_names = dynamics.control_names
        self.param_names = dynamics.param_names
        self.dt = dynamics.dt
        self.u_lower = dynamics.u_lower
        self.u_upper = dynamics.u_upper
        self.angle_dims = dynamics.angle_dims
        self._x, self._theta, self._u = dynamics.x_symbols, dynamics.theta_symbols, dynamics.u_symbols
        self._f, self._g, self._df, self._dg = dynamics.f, dynamics.g, dynamics.df, dynamics.dg
        self.compiled = bool(compiled)
        self.saturation = saturation
        self.id_steps = int(id_steps)
        self._dependencies = kernel_dependencies(saturation)
        self._source = expression_system_source(
            self._f, self._g, self._df, self._dg, self._x, self._theta, self.u_lower, self.u_upper, self.angle_dims,
            self.dt, self.saturation, self.id_steps,
        )  # fmt: skip
        self._kernels = None

    @classmethod
    def from_expressions(
        cls,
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
    ) -> "ExpressionSystem":
        """The system of these expressions (parameters as in :class:`ExpressionDynamics`, then as the constructor)."""
        dynamics = ExpressionDynamics(states, controls, parameters, constants, drift, input_matrix, u_lower, u_upper,
                                      dt, angles)  # fmt: skip
        return cls(dynamics, compiled=compiled, saturation=saturation, id_steps=id_steps)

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

    def drift(self, x, theta):
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if self.compiled:
            return self._module().drift_batch(np.ascontiguousarray(x), np.asarray(theta, float), _NO_CONSTS)
        return self.dynamics.drift(x, theta)

    def input_matrix(self, x, theta):
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if self.compiled:
            return self._module().input_matrix_batch(np.ascontiguousarray(x), np.asarray(theta, float), _NO_CONSTS)
        return self.dynamics.input_matrix(x, theta)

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
        return self.dynamics.param_derivatives(x, theta)

    def param_derivatives(self, x, theta):
        return self._param_derivatives(np.atleast_2d(np.asarray(x, dtype=float))[:1], np.asarray(theta, float))

    def state_jacobian(self, x, u, theta):
        """``d(F + G u)/dx`` (N, n, n) from the sympy derivatives (compiled when ``compiled``, else interpreted)."""
        x = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=float)))
        u = np.ascontiguousarray(np.broadcast_to(np.atleast_2d(np.asarray(u, dtype=float)), (x.shape[0], self.m)))
        theta = np.asarray(theta, dtype=float)
        if self.compiled and self.id_steps > 1:
            return self._module().state_jacobian_batch(x, u, theta, _NO_CONSTS)
        return self.dynamics.state_jacobian(x, u, theta)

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
