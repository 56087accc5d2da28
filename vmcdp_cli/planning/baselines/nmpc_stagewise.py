"""The NMPC program in stage-wise form: what FATROP and the OCP-structured QP solvers (HPIPM) read.

The same multiple-shooting NLP as :mod:`.nmpc` (same cost, dynamics, control box, state
bounds and obstacle constraints), with the variables and constraints ordered by stage::

    w = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N]
    g = [gap_0, path_0, gap_1, path_1, ..., gap_{N-1}, path_{N-1}]

    gap_k  = s (x_{k+1} - F(x_k, u_k; theta_hat))                  (= 0, n rows)
    path_0 = [x_0 - x(t); obstacle rows of segment 0]               (x_0 pinned by an equality)
    path_k = [obstacle rows of segment k]                           (k >= 1)

with ``s = +1`` for FATROP (its structure detection looks for ``+I`` on ``x_{k+1}``) and
``s = -1`` for the QP plugins (HPIPM's layout is ``A_k x_k + B_k u_k - x_{k+1}``); the sign
does not change the problem. The control box and the state bounds on ``x_1 .. x_N`` are simple
bounds on w, as in :mod:`.nmpc`.

Obstacle rows: a path constraint may only depend on its own stage's ``(x_k, u_k)``, so the
segment ``x_k -> x_{k+1}`` of :mod:`.nmpc` is written with its end point as the predicted
``F(x_k, u_k)`` instead of the variable ``x_{k+1}``; for each obstacle and end point ``e`` of
the segment ``a = x_k -> b = F(x_k, u_k)`` (planning coordinates of the obstacle)::

    |e - c|^2 - (r + margin)^2 - |b - a|^2 / 4 >= 0

On every point that satisfies the dynamics (``gap = 0``) these are the very rows of
:mod:`.nmpc`, so the feasible set and the solutions are the same; only points off the dynamics
(an SQP iterate) see the difference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vmcdp_cli.planning.baselines.nmpc import NMPCPlanner


@dataclass
class StagewiseProgram:
    """The stage-wise NLP as CasADi expressions and numeric bounds.

    Attributes
    ----------
    w : casadi.SX, shape ((N+1) n + N m, 1)
        Decision variables in stage order.
    p : casadi.SX, shape (n + p + k, 1)
        Parameters ``[x(t); theta_hat; z_d]``.
    f : casadi.SX, scalar
        Objective.
    g : casadi.SX, shape (n_g, 1)
        Constraints in stage order.
    lbg, ubg : ndarray, shape (n_g,)
        Their bounds.
    equality : list of bool, length n_g
        Which rows are equalities (FATROP's ``equality`` hint).
    ng : list of int, length N + 1
        Path-constraint rows per stage (stage N has none).
    """

    w: object
    p: object
    f: object
    g: object
    lbg: np.ndarray
    ubg: np.ndarray
    equality: list[bool]
    ng: list[int]


class StagewiseNMPCPlanner(NMPCPlanner):
    """Base of the NMPC planners whose program is in stage order (FATROP, the real-time iteration)."""

    #: Sign s of the gap rows ``s (x_{k+1} - F(x_k, u_k))``.
    gap_sign = 1.0

    def _split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X (N+1, n), U (N, m)) from the stage-ordered ``[x_0, u_0, ..., x_N]``."""
        n, m, horizon = self.problem.system.n, self.problem.system.m, self.horizon
        stages = w[: horizon * (n + m)].reshape(horizon, n + m)
        return np.vstack([stages[:, :n], w[None, horizon * (n + m) :]]), stages[:, n:]

    def _join(self, big_x: np.ndarray, big_u: np.ndarray) -> np.ndarray:
        """Stage-ordered decision vector of X (N+1, n) and U (N, m)."""
        big_x, big_u = np.asarray(big_x, dtype=float), np.asarray(big_u, dtype=float)
        return np.concatenate([np.hstack([big_x[:-1], big_u]).ravel(), big_x[-1]])

    def _stagewise_program(self, ca) -> StagewiseProgram:
        """Build the program of the module docstring from the shared model functions."""
        system, cons, st = self.problem.system, self.problem.constraints, self.problem.nmpc
        n, m, horizon, dt = system.n, system.m, self.horizon, system.dt
        step, state_cost, control_cost = self.step_function, self.state_cost, self.control_cost
        ts, zs, x_now = ca.SX.sym("theta", system.p), ca.SX.sym("z_d", len(system.plan_dims)), ca.SX.sym("x0", n)
        xs = [ca.SX.sym(f"x_{i}", n) for i in range(horizon + 1)]
        us = [ca.SX.sym(f"u_{i}", m) for i in range(horizon)]
        objective = 0
        g, lbg, ubg, equality, ng = [], [], [], [], []

        def rows(expr, lower, upper, is_equality):
            size = int(expr.shape[0])
            g.append(expr)
            lbg.append(np.full(size, lower))
            ubg.append(np.full(size, upper))
            equality.extend([is_equality] * size)
            return size

        for i in range(horizon):
            objective += dt * (state_cost(xs[i], zs) + control_cost(us[i]))
            predicted = step(xs[i], us[i], ts)
            rows(self.gap_sign * (xs[i + 1] - predicted), 0.0, 0.0, True)
            path = rows(xs[0] - x_now, 0.0, 0.0, True) if i == 0 else 0
            for ob in cons.obstacles:
                dims, centre = list(ob.dims), np.asarray(ob.center, dtype=float)
                a, b = xs[i][dims], predicted[dims]
                quarter = ca.sumsqr(b - a) / 4.0
                for end in (a, b):
                    path += rows(ca.sumsqr(end - centre) - (ob.radius + st.obstacle_margin) ** 2 - quarter,
                                 0.0, np.inf, False)  # fmt: skip
            ng.append(path)
        ng.append(0)
        objective += st.terminal_weight * dt * state_cost(xs[horizon], zs)
        w = ca.vertcat(*[v for i in range(horizon) for v in (xs[i], us[i])], xs[horizon])
        return StagewiseProgram(
            w, ca.vertcat(x_now, ts, zs), objective, ca.vertcat(*g), np.concatenate(lbg), np.concatenate(ubg),
            equality, ng,
        )  # fmt: skip
