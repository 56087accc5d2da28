"""LQR baseline: the discrete-time LQR of the nominal model linearised about the command.

At every planning step, with the current estimate ``theta_hat`` and the command ``z_d``:

1. the command's full state ``x_d`` (the command itself: LQR needs the cost to weight
   the whole state) and its steady control ``u_ss = G^+(x_d) (x_d - F(x_d))``;
2. the analytic Jacobians ``A = d(F + G u)/dx`` and ``B = G`` at ``(x_d, u_ss)``
   (:class:`vmcdp_cli.planning.baselines.symbolic.Linearisation`);
3. ``P`` from the discrete algebraic Riccati equation
   (``scipy.linalg.solve_discrete_are``) with the stage weights scaled like every
   other method's cost, ``T Q`` and ``T R`` (``L = T l``), and
   ``K = (T R + B^T P B)^-1 B^T P A``;
4. ``u = sat(u_ss - K (x - x_d))`` (angle components of ``x - x_d`` wrapped).

``K`` and ``u_ss`` are kept while ``z_d`` and ``theta_hat`` stay the same, so with
adaptation off they are computed once per command.

When the command is not an equilibrium of the nominal model (``x_d - F(x_d)`` is not
in the range of G, or ``u_ss`` lies outside the control box) no control holds the
state at ``x_d``: the deviation dynamics keep the residual
``r = F(x_d) + G u_ss - x_d`` as a constant disturbance that the law ignores, and the
closed loop settles at an offset from the command. The residual is recorded in
``PlanInfo.extra["equilibrium_residual"]``.

Applicability: the cost must be quadratic over the whole state: ``cost.kind: quadratic``,
or an expression cost of that form (:func:`quadratic_weights`). A minimum-time cost
(Example 2) has no quadratic weights, and planning over position only leaves the heading
unweighted; both are refused with a ConfigError
(use ``nmpc``, which has a tracking proxy for minimum-time problems). State constraints
(obstacles) are not part of the LQR design; the closed loop reports any violation.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.model.costs import Cost
from vmcdp_cli.errors import ConfigError, SimulationError
from vmcdp_cli.model.problem import Problem
from vmcdp_cli.planning.base import PlanInfo, Planner


def quadratic_weights(cost: Cost, system) -> tuple[np.ndarray | None, np.ndarray | None, str | None]:
    """The weights ``Q`` (n, n) and ``R`` (m, m) of ``l = (x_d - x)^T Q (x_d - x) + u^T R u``.

    A quadratic cost gives them directly. An expression cost qualifies when ``l_x`` is a
    polynomial of degree <= 2 in the states whose gradient vanishes at the command for every
    command, and ``l_u`` one of degree <= 2 in the controls whose gradient vanishes at u = 0;
    then ``Q`` and ``R`` are half their (constant) Hessians, by sympy.

    Returns
    -------
    q, r : ndarray or None
    reason : str or None
        Why the cost has no such weights (then q and r are None).
    """
    weights = cost.weights()
    if weights is not None:
        dims = list(system.plan_dims)
        q = np.zeros((system.n, system.n))
        q[np.ix_(dims, dims)] = weights[0]
        return q, np.asarray(weights[1], dtype=float), None
    sym = cost.symbolic_cost()
    if sym is None:
        return None, None, (
            "lqr needs a quadratic cost (cost.kind: quadratic); a minimum-time cost has no quadratic weights "
            "to put in the Riccati equation (nmpc handles it)"
        )
    at_command = {x: sym.z_d[list(cost.plan_dims).index(i)] for i, x in enumerate(sym.x)}
    halves = []  # half the constant Hessians of l_x and l_u
    for expr, variables, where, what in (
        (sym.state_part, sym.x, at_command, "state"), (sym.control_part, sym.u, {u: 0 for u in sym.u}, "control"),
    ):  # fmt: skip
        try:
            degree = sp.Poly(expr, *variables).total_degree() if expr.free_symbols & set(variables) else 0
        except sp.PolynomialError:
            degree = None
        gradient = [sp.diff(expr, v) for v in variables]
        if degree is None or degree > 2 or any(sp.simplify(g.xreplace(where)) != 0 for g in gradient):
            return None, None, (
                f"lqr needs a cost quadratic in the state error and the control; the {what} part of this "
                f"expression cost is not of the form (x_d - x)^T Q (x_d - x) + u^T R u (nmpc handles it)"
            )
        halves.append(np.array([[float(sp.diff(g, v)) / 2 for v in variables] for g in gradient], dtype=float))
    return halves[0], halves[1], None


class LQRPlanner(Planner):
    name = "lqr"

    @staticmethod
    def unavailable(system, cost: Cost, constraints) -> str | None:
        """Why LQR cannot be used on this problem, or None."""
        if cost.weights() is None and cost.symbolic_cost() is None:
            return quadratic_weights(cost, system)[2]
        if len(system.plan_dims) != system.n:
            return (
                "lqr needs the cost to weight the whole state, but this system plans over "
                f"{len(system.plan_dims)} of its {system.n} states (nmpc handles it)"
            )
        return quadratic_weights(cost, system)[2]  # state constraints are not part of LQR

    @staticmethod
    def estimate(problem: Problem) -> dict:
        n, m = problem.system.n, problem.system.m
        table = 8 * (3 * n * n + 2 * n * m + n + m)
        return {
            "search_space": f"Riccati equation of the {n}-state linearisation",
            "search_space_nodes": 0,
            "table_bytes": table,
            "peak_bytes": 50 * table,
            "time_note": "not estimated: one Riccati solve per change of command or estimate (vmcdp bench measures it)",
        }

    def __init__(self, problem: Problem):
        super().__init__(problem)
        system = problem.system
        why = self.unavailable(system, problem.cost, problem.constraints)
        if why:
            raise ConfigError.single("methods", why)
        from vmcdp_cli.planning.baselines.symbolic import Linearisation  # sympy: imported only when LQR runs

        self.linearisation = Linearisation(system.symbolic_model())
        q, r, _ = quadratic_weights(problem.cost, system)
        self.q = system.dt * q
        self.r = system.dt * r
        self._key: tuple[bytes, bytes] | None = None
        self._gain: tuple[np.ndarray, np.ndarray, np.ndarray, float] | None = None

    @property
    def search_space_nodes(self) -> int:
        return 0

    def reset(self) -> None:
        self._key = None
        self._gain = None

    def gain(self, x_d: np.ndarray, theta_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Feedback gain about the command.

        Returns
        -------
        k : ndarray, shape (m, n)
        u_ss : ndarray, shape (m,)
            Steady control of eq. 7 at the command (unsaturated).
        residual : float
            ``|F(x_d) + G u_ss - x_d|``: zero when the command is an equilibrium.

        Raises
        ------
        SimulationError
            The Riccati equation has no stabilising solution for this linearisation.
        """
        system = self.problem.system
        row = x_d[None]
        u_ss = system.inverse_dynamics(row, row, theta_hat)[0]
        residual = float(np.linalg.norm(system.state_difference(system.step(row, u_ss[None], theta_hat)[0], x_d)))
        a, b = self.linearisation(x_d, u_ss, theta_hat)
        try:
            p = scipy.linalg.solve_discrete_are(a, b, self.q, self.r)
            k = np.linalg.solve(self.r + b.T @ p @ b, b.T @ p @ a)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise SimulationError(
                f"lqr: the Riccati equation has no stabilising solution at the command {np.round(x_d, 6).tolist()} "
                f"(is the linearisation stabilisable, and R positive definite?): {exc}"
            ) from None
        self._table_bytes = p.nbytes + k.nbytes + a.nbytes + b.nbytes + self.q.nbytes + self.r.nbytes
        return k, u_ss, residual

    def plan(self, x, z_d, theta_hat):
        system = self.problem.system
        x = np.asarray(x, dtype=float)
        theta_hat = np.asarray(theta_hat, dtype=float)
        x_d = np.asarray(system.target_state(x[None], np.asarray(z_d, dtype=float))[0], dtype=float)
        key = (x_d.tobytes(), theta_hat.tobytes())
        if key != self._key or self._gain is None:
            k, u_ss, residual = self.gain(x_d, theta_hat)
            self._key, self._gain = key, (k, u_ss, x_d, residual)
        k, u_ss, x_d, residual = self._gain
        u = system.saturate(u_ss - k @ system.state_difference(x, x_d))
        nxt = system.step(x[None], u[None], theta_hat)[0]
        info = PlanInfo(0, True, 1, system.project(nxt), feasible=True)
        info.extra["equilibrium_residual"] = residual
        return u, info
