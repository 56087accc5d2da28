"""Linear time-invariant system ``x+ = A x + B u``, a control-affine system with no parameters.

Used as the LQR reference case: with a quadratic cost, the optimal undiscounted
cost-to-go is ``x^T P x`` with ``P`` from the discrete algebraic Riccati equation.
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.systems.base import ControlAffineSystem


class LinearDynamics:
    """``F(x) = A x`` and ``G = B`` with the control box: the linear system before its ID law is chosen.

    What the ID-law diagnosis (``solver.id_steps: auto``, :func:`vmcdp_cli.model.multistep.diagnose`)
    evaluates before the :class:`LinearSystem` is constructed with the ``r`` it gives.

    Parameters
    ----------
    a : array_like, shape (n, n)
    b : array_like, shape (n, m)
    u_lower, u_upper : array_like, shape (m,) or scalar
    """

    angle_dims: tuple[int, ...] = ()
    param_names: tuple[str, ...] = ()

    def __init__(self, a, b, u_lower, u_upper):
        self.a = np.atleast_2d(np.asarray(a, dtype=float))
        self.b = np.atleast_2d(np.asarray(b, dtype=float))
        m = self.b.shape[1]
        self.u_lower = np.broadcast_to(np.asarray(u_lower, dtype=float), (m,)).copy()
        self.u_upper = np.broadcast_to(np.asarray(u_upper, dtype=float), (m,)).copy()

    @property
    def n(self) -> int:
        return self.b.shape[0]

    @property
    def m(self) -> int:
        return self.b.shape[1]

    @property
    def p(self) -> int:
        return 0

    # The same eq. 1 step and difference as every system, over this class's F and G.
    step = ControlAffineSystem.step
    state_difference = ControlAffineSystem.state_difference

    def drift(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``A x``; x (N, n) -> (N, n)."""
        return np.atleast_2d(x) @ self.a.T

    def input_matrix(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``B`` at each state, shape (N, n, m)."""
        return np.broadcast_to(self.b, (np.atleast_2d(x).shape[0],) + self.b.shape)

    def state_jacobian(self, x: np.ndarray, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``A`` at each state, shape (N, n, n)."""
        return np.broadcast_to(self.a, (np.atleast_2d(x).shape[0],) + self.a.shape)


class LinearSystem(ControlAffineSystem):
    """``x+ = A x + B u`` with a box on u.

    Parameters
    ----------
    a : array_like, shape (n, n)
    b : array_like, shape (n, m)
    u_lower, u_upper : array_like, shape (m,) or scalar
    dt : float
    state_names, control_names : sequence of str, optional
    saturation : {"per_axis", "scale"}
    id_steps : int
        Steps r of the ID law (``solver.id_steps`` resolved before construction; 1 is eq. 7).
    """

    param_names: tuple[str, ...] = ()

    def __init__(self, a, b, u_lower, u_upper, dt: float, state_names=None, control_names=None,
                 saturation: str = "per_axis", id_steps: int = 1):  # fmt: skip
        self.dynamics = LinearDynamics(a, b, u_lower, u_upper)
        self.a, self.b = self.dynamics.a, self.dynamics.b
        n, m = self.b.shape
        self.state_names = tuple(state_names or (f"x{i}" for i in range(n)))
        self.control_names = tuple(control_names or (f"u{i}" for i in range(m)))
        self.u_lower, self.u_upper = self.dynamics.u_lower, self.dynamics.u_upper
        self.dt = float(dt)
        self.saturation = saturation
        self.id_steps = int(id_steps)

    def expression_trees(self):
        """``F = A x`` and ``G = B`` as sympy trees, with no parameters.

        Returns
        -------
        SystemTrees
            See :class:`vmcdp_cli.model.systems.symbolic.SystemTrees`; the numba kernels and the C export print them.
        """
        import sympy as sp

        from vmcdp_cli.model.systems.symbolic import SystemTrees

        n, m = self.b.shape
        xs = [sp.Symbol(f"x_{i}", real=True) for i in range(n)]
        f = [sp.Add(*[sp.Float(float(self.a[i, j])) * xs[j] for j in range(n)]) for i in range(n)]
        g = [[sp.Float(float(self.b[i, j])) for j in range(m)] for i in range(n)]
        return SystemTrees(xs, [], f, g, [[] for _ in range(n)], [[[] for _ in range(m)] for _ in range(n)])

    def symbolic_model(self):
        """``F = A x``, ``G = B`` as sympy matrices (:class:`~vmcdp_cli.model.systems.symbolic.SymbolicModel`)."""
        import sympy as sp

        from vmcdp_cli.model.systems.symbolic import SymbolicModel, real_symbols

        n, m, p = self.n, self.m, self.p
        x, u, theta = real_symbols("x", n), real_symbols("u", m), real_symbols("theta", p)
        drift = sp.Matrix(self.a.tolist()).applyfunc(sp.Float) * sp.Matrix(x)
        g = sp.Matrix(self.b.tolist()).applyfunc(sp.Float)
        return SymbolicModel(x, u, theta, sp.Matrix(drift).reshape(n, 1), sp.Matrix(g).reshape(n, m))

    def max_plan_step(self) -> float:
        """``sum_j |B_pj| max|u_j|`` per planning row where that row of A is the identity's, else inf."""
        from vmcdp_cli.expr.step_reach import plan_step_bound

        trees = self.expression_trees()
        return plan_step_bound(trees.drift, trees.input_matrix, trees.x, self.plan_dims, self.u_lower, self.u_upper)

    def kernel_spec(self):
        """The compiled path's view: F = A x and G = B printed as expressions (no parameters)."""
        from vmcdp_cli.model.codegen import KernelSpec, expression_system_source
        from vmcdp_cli.model.saturation import kernel_dependencies

        t = self.expression_trees()
        src = expression_system_source(t.drift, t.input_matrix, t.drift_param_derivatives, t.input_param_derivatives,
                                       t.x, t.theta, self.u_lower, self.u_upper, (), self.dt, self.saturation,
                                       self.id_steps)  # fmt: skip
        return KernelSpec(src, kernel_dependencies(self.saturation), np.zeros(0))

    def drift(self, x, theta):
        return self.dynamics.drift(x, theta)

    def input_matrix(self, x, theta):
        return self.dynamics.input_matrix(x, theta)

    def state_jacobian(self, x, u, theta):
        return self.dynamics.state_jacobian(x, u, theta)
