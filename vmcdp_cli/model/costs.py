"""Stage costs ``L(x, u) = T * l(x, u)``, with ``l`` the running cost per unit time.

Every cost here is separable, ``l = l_x(x, z_d) + l_u(u)``: the VI kernel adds a
state column and a control row instead of evaluating a state x action table.

* :class:`QuadraticTrackingCost`: ``l = (z_d - z)^T Q (z_d - z) + u^T R u`` (paper eq. 49,
  Example 1), with ``z`` the planning coordinates of ``x``.
* :class:`MinimumTimeCost`: ``l = 1`` (Example 2), so the performance index is the
  arrival time in seconds.

Angles (issue 19): ``angle_plan`` lists the planning coordinates that are angles. A
quadratic cost wraps their components of ``z_d - z`` to (-pi, pi] before weighting
them. An expression cost reads each such state in the branch nearest its command,
``x_i -> x_i_d - wrap(x_i_d - x_i)`` (a multiple of 2 pi away from ``x_i``), before
evaluating, so ``th_d - th`` in the expression is the wrapped difference and a
periodic term (``cos(th)``) is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vmcdp_cli.model.systems.base import wrap_angle


@dataclass(frozen=True)
class QuadraticTrackingCost:
    """Quadratic tracking cost; Q is (k, k) over planning coordinates, R is (m, m)."""

    q: np.ndarray
    r: np.ndarray
    dt: float
    plan_dims: tuple[int, ...]
    nonnegative: bool = True  # Q, R are validated positive semi-definite
    angle_plan: tuple[int, ...] = ()  # planning coordinates that are angles (wrapped)

    def state_part(self, x: np.ndarray, z_d: np.ndarray) -> np.ndarray:
        """``l_x``, shape (N,), for x of shape (N, n)."""
        e = np.asarray(z_d) - np.atleast_2d(x)[:, list(self.plan_dims)]
        if self.angle_plan:
            a = list(self.angle_plan)
            e[:, a] = wrap_angle(e[:, a])
        return np.sum((e @ self.q) * e, axis=1)

    def control_part(self, u: np.ndarray) -> np.ndarray:
        """``l_u``, shape (M,), for u of shape (M, m)."""
        u = np.atleast_2d(u)
        return np.sum((u @ self.r) * u, axis=1)

    def stage(self, x: np.ndarray, u: np.ndarray, z_d: np.ndarray) -> np.ndarray:
        """``L = T l`` for paired rows of x (N, n) and u (N, m), shape (N,)."""
        return self.dt * (self.state_part(x, z_d) + self.control_part(u))


@dataclass(frozen=True)
class MinimumTimeCost:
    """``l = 1``: every step costs T."""

    dt: float
    plan_dims: tuple[int, ...] = field(default=())
    nonnegative: bool = True

    @property
    def stage_floor(self) -> float:
        """A lower bound of every stage cost (the lookahead prunes with it): exactly T."""
        return self.dt

    def state_part(self, x, z_d):
        return np.ones(np.atleast_2d(x).shape[0])

    def control_part(self, u):
        return np.zeros(np.atleast_2d(u).shape[0])

    def stage(self, x, u, z_d):
        return self.dt * self.state_part(x, z_d)


class ExpressionCost:
    """``l = l_x(x, z_d) + l_u(u)`` from two whitelisted expressions.

    ``l_x`` may use the state names and ``<name>_d`` for the command of each
    planning coordinate; ``l_u`` may use the control names. Its sign is not known,
    so the lookahead never prunes with it.
    """

    nonnegative = False

    def __init__(self, state_expr, control_expr, dt, plan_dims, state_names, control_names, constants, angle_plan=()):
        import sympy as sp

        from vmcdp_cli.expr.expressions import parse

        self.dt = float(dt)
        self.plan_dims = tuple(plan_dims)
        #: (planning coordinate a, state i) of each angle read in the branch nearest its command
        self.angle_pairs = tuple((int(a), int(self.plan_dims[a])) for a in angle_plan)
        self._x = [sp.Symbol(f"x_{i}") for i in range(len(state_names))]
        self._zd = [sp.Symbol(f"zd_{i}") for i in range(len(plan_dims))]
        self._u = [sp.Symbol(f"u_{j}") for j in range(len(control_names))]
        consts = {name: sp.Float(v) for name, v in constants.items()}
        sym_x = dict(zip(state_names, self._x)) | {f"{state_names[d]}_d": s for d, s in zip(plan_dims, self._zd)}
        self._lx = parse(state_expr, sym_x | consts | {"T": sp.Float(self.dt)})
        self._lu = parse(control_expr, dict(zip(control_names, self._u)) | consts | {"T": sp.Float(self.dt)})

    def state_part(self, x, z_d):
        from vmcdp_cli.expr.expressions import evaluate

        x = np.atleast_2d(x)
        vals = {s: x[:, i] for i, s in enumerate(self._x)} | {s: float(z_d[i]) for i, s in enumerate(self._zd)}
        for a, i in self.angle_pairs:  # the branch nearest the command, as the compiled stage
            zd = float(z_d[a])
            vals[self._x[i]] = zd - wrap_angle(zd - x[:, i])
        return evaluate(self._lx, vals, (x.shape[0],))

    def control_part(self, u):
        from vmcdp_cli.expr.expressions import evaluate

        u = np.atleast_2d(u)
        return evaluate(self._lu, {s: u[:, j] for j, s in enumerate(self._u)}, (u.shape[0],))

    def stage(self, x, u, z_d):
        return self.dt * (self.state_part(x, z_d) + self.control_part(u))
