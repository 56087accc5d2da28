"""Stage costs ``L(x, u) = T * l(x, u)``, with ``l`` the running cost per unit time.

Every cost here is separable, ``l = l_x(x, z_d) + l_u(u)``: the VI kernel adds a
state column and a control row instead of evaluating a state x action table.

* :class:`QuadraticTrackingCost`: ``l = (z_d - z)^T Q (z_d - z) + u^T R u`` (paper eq. 49,
  Example 1), with ``z`` the planning coordinates of ``x``.
* :class:`MinimumTimeCost`: ``l = 1`` (Example 2), so the performance index is the
  arrival time in seconds.
* :class:`ExpressionCost`: ``l_x`` and ``l_u`` from two whitelisted expressions.

What the planners, the kernels' source generation, LQR and NMPC read from a cost is the
:class:`Cost` protocol; all three classes satisfy it.

The time step T is not held by a cost: the system owns it (``system.dt``) and every caller
passes it to :meth:`Cost.stage` and :meth:`Cost.stage_floor`, so a cost and its system cannot
disagree about it. An expression cost's formulas may use ``T``; its value is a constant of the
formula, given (from the system) when the formula is parsed.

Angles (issue 19): ``angle_plan`` lists the planning coordinates that are angles. A
quadratic cost wraps their components of ``z_d - z`` to (-pi, pi] before weighting
them. An expression cost reads each such state in the branch nearest its command,
``x_i -> x_i_d - wrap(x_i_d - x_i)`` (a multiple of 2 pi away from ``x_i``), before
evaluating, so ``th_d - th`` in the expression is the wrapped difference and a
periodic term (``cos(th)``) is unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal, Protocol, runtime_checkable

import numpy as np

from vmcdp_cli.model.systems.base import wrap_angle

#: What a stage cost's formula is: the compiled kernels and the C export print one stage function per kind.
CostKind = Literal["quadratic", "minimum_time", "expression"]
#: Every :data:`CostKind`: the compiled kernels, the C export and NMPC each have a form for all of them.
COST_KINDS: tuple[str, ...] = ("quadratic", "minimum_time", "expression")


@dataclass(frozen=True)
class SymbolicCost:
    """``l_x(x, z_d)`` and ``l_u(u)`` as sympy trees, with the symbols they are written over.

    Attributes
    ----------
    x : tuple of sympy.Symbol, length n
        The state symbols.
    z_d : tuple of sympy.Symbol, length k
        The command symbols, one per planning coordinate.
    u : tuple of sympy.Symbol, length m
        The control symbols.
    state_part : sympy expression
        ``l_x`` over ``x`` and ``z_d`` (``T`` and the constants already folded in).
    control_part : sympy expression
        ``l_u`` over ``u``.
    angle_pairs : tuple of (int, int)
        ``(a, i)``: state ``i`` is an angle and planning coordinate ``a``; it is read in the branch
        nearest its command, ``z_d[a] - wrap(z_d[a] - x[i])``, before ``l_x`` is evaluated.
    """

    x: tuple
    z_d: tuple
    u: tuple
    state_part: object
    control_part: object
    angle_pairs: tuple[tuple[int, int], ...] = ()

    def tracked_plan_dims(self) -> tuple[int, ...]:
        """Indices of the command symbols ``l_x`` uses (empty when it uses none)."""
        used = self.state_part.free_symbols
        return tuple(i for i, s in enumerate(self.z_d) if s in used)


@runtime_checkable
class Cost(Protocol):
    """What every part of vmcdp reads from a stage cost ``L = T (l_x(x, z_d) + l_u(u))``.

    Attributes
    ----------
    kind : {"quadratic", "minimum_time", "expression"}
        The form of the formula (the compiled kernels and the C export print one stage function per kind).
    plan_dims : tuple of int
        The state components the command ``z_d`` (k,) stands for.
    nonnegative : bool
        Whether every stage cost is known to be >= 0 (the lookahead prunes only then).
    """

    kind: CostKind
    plan_dims: tuple[int, ...]
    nonnegative: bool

    def state_part(self, x: np.ndarray, z_d: np.ndarray) -> np.ndarray:
        """``l_x`` for x of shape (N, n) and the command z_d (k,); shape (N,)."""
        ...

    def control_part(self, u: np.ndarray) -> np.ndarray:
        """``l_u`` for u of shape (M, m); shape (M,)."""
        ...

    def stage(self, x: np.ndarray, u: np.ndarray, z_d: np.ndarray, dt: float) -> np.ndarray:
        """``L = T l`` for paired rows of x (N, n) and u (N, m), time step ``dt`` = T; shape (N,)."""
        ...

    def stage_floor(self, dt: float) -> float:
        """A lower bound of every stage cost at time step ``dt`` that the lookahead may prune with; 0.0: none."""
        ...

    def weights(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(Q (k, k), R (m, m))`` of a quadratic cost over the planning coordinates; None for any other form."""
        ...

    def symbolic_cost(self) -> SymbolicCost | None:
        """The sympy trees of ``l_x`` and ``l_u`` where the cost is written as formulas; None otherwise."""
        ...

    def tracked_plan_dims(self) -> tuple[int, ...]:
        """Indices (into the k planning coordinates) of the command components the cost penalises; empty: none."""
        ...


@dataclass(frozen=True)
class QuadraticTrackingCost:
    """Quadratic tracking cost; Q is (k, k) over planning coordinates, R is (m, m)."""

    kind: ClassVar[CostKind] = "quadratic"

    q: np.ndarray
    r: np.ndarray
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

    def stage(self, x: np.ndarray, u: np.ndarray, z_d: np.ndarray, dt: float) -> np.ndarray:
        """``L = T l`` for paired rows of x (N, n) and u (N, m), shape (N,)."""
        return dt * (self.state_part(x, z_d) + self.control_part(u))

    def stage_floor(self, dt: float) -> float:
        """0.0: no positive bound is used (Q, R >= 0 make every stage cost >= 0)."""
        return 0.0

    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """``(Q (k, k), R (m, m))`` as given."""
        return self.q, self.r

    def symbolic_cost(self) -> None:
        """None: the kernels print the quadratic form from :meth:`weights`."""
        return None

    def tracked_plan_dims(self) -> tuple[int, ...]:
        """The planning coordinates with a nonzero diagonal weight in Q."""
        return tuple(int(i) for i in np.flatnonzero(np.abs(np.diag(np.asarray(self.q, dtype=float))) > 0))


@dataclass(frozen=True)
class MinimumTimeCost:
    """``l = 1``: every step costs T."""

    kind: ClassVar[CostKind] = "minimum_time"

    plan_dims: tuple[int, ...] = field(default=())
    nonnegative: bool = True

    def stage_floor(self, dt: float) -> float:
        """A lower bound of every stage cost (the lookahead prunes with it): exactly T."""
        return dt

    def state_part(self, x: np.ndarray, z_d: np.ndarray) -> np.ndarray:
        """``l_x = 1``, shape (N,)."""
        return np.ones(np.atleast_2d(x).shape[0])

    def control_part(self, u: np.ndarray) -> np.ndarray:
        """``l_u = 0``, shape (M,)."""
        return np.zeros(np.atleast_2d(u).shape[0])

    def stage(self, x: np.ndarray, u: np.ndarray, z_d: np.ndarray, dt: float) -> np.ndarray:
        """``L = T``, shape (N,)."""
        return dt * self.state_part(x, z_d)

    def weights(self) -> None:
        """None: not a quadratic form."""
        return None

    def symbolic_cost(self) -> None:
        """None: not written as formulas."""
        return None

    def tracked_plan_dims(self) -> tuple[int, ...]:
        """Empty: the cost penalises no command component (arrival means reaching the whole command)."""
        return ()


class ExpressionCost:
    """``l = l_x(x, z_d) + l_u(u)`` from two whitelisted expressions.

    ``l_x`` may use the state names and ``<name>_d`` for the command of each
    planning coordinate; ``l_u`` may use the control names. Its sign is not known,
    so the lookahead never prunes with it.

    Parameters
    ----------
    state_expr, control_expr : str
        ``l_x`` and ``l_u``.
    dt : float
        The value ``T`` stands for in the expressions (the system's time step); folded into the trees
        when they are parsed and not kept (:meth:`stage` takes the time step from its caller).
    plan_dims : tuple of int
        The state components the command stands for.
    state_names, control_names : sequence of str
    constants : dict of str to float
        Named constants the expressions may use.
    angle_plan : tuple of int
        Planning coordinates that are angles (read in the branch nearest the command).
    """

    kind: CostKind = "expression"
    nonnegative = False

    def __init__(self, state_expr, control_expr, dt, plan_dims, state_names, control_names, constants, angle_plan=()):
        import sympy as sp

        from vmcdp_cli.expr.expressions import parse

        self.plan_dims = tuple(plan_dims)
        #: (planning coordinate a, state i) of each angle read in the branch nearest its command
        self.angle_pairs = tuple((int(a), int(self.plan_dims[a])) for a in angle_plan)
        xs = tuple(sp.Symbol(f"x_{i}") for i in range(len(state_names)))
        zds = tuple(sp.Symbol(f"zd_{i}") for i in range(len(plan_dims)))
        us = tuple(sp.Symbol(f"u_{j}") for j in range(len(control_names)))
        consts = {name: sp.Float(v) for name, v in constants.items()}
        sym_x = dict(zip(state_names, xs)) | {f"{state_names[d]}_d": s for d, s in zip(plan_dims, zds)}
        t_value = sp.Float(float(dt))
        lx = parse(state_expr, sym_x | consts | {"T": t_value})
        lu = parse(control_expr, dict(zip(control_names, us)) | consts | {"T": t_value})
        self._symbolic = SymbolicCost(xs, zds, us, lx, lu, self.angle_pairs)

    def symbolic_cost(self) -> SymbolicCost:
        """The parsed trees of ``l_x`` and ``l_u`` (what the kernels, the C export, LQR and NMPC print)."""
        return self._symbolic

    def weights(self) -> None:
        """None: an expression cost is not given as weights (LQR derives them from the trees when it can)."""
        return None

    def stage_floor(self, dt: float) -> float:
        """0.0: the sign of the expressions is not known, so no bound is used."""
        return 0.0

    def tracked_plan_dims(self) -> tuple[int, ...]:
        """The planning coordinates whose command symbol ``<name>_d`` appears in ``l_x``."""
        return self._symbolic.tracked_plan_dims()

    def state_part(self, x: np.ndarray, z_d: np.ndarray) -> np.ndarray:
        """``l_x``, shape (N,), for x of shape (N, n) and z_d (k,)."""
        from vmcdp_cli.expr.expressions import evaluate

        sym = self._symbolic
        x = np.atleast_2d(x)
        vals = {s: x[:, i] for i, s in enumerate(sym.x)} | {s: float(z_d[i]) for i, s in enumerate(sym.z_d)}
        for a, i in self.angle_pairs:  # the branch nearest the command, as the compiled stage
            zd = float(z_d[a])
            vals[sym.x[i]] = zd - wrap_angle(zd - x[:, i])
        return evaluate(sym.state_part, vals, (x.shape[0],))

    def control_part(self, u: np.ndarray) -> np.ndarray:
        """``l_u``, shape (M,), for u of shape (M, m)."""
        from vmcdp_cli.expr.expressions import evaluate

        u = np.atleast_2d(u)
        sym = self._symbolic
        return evaluate(sym.control_part, {s: u[:, j] for j, s in enumerate(sym.u)}, (u.shape[0],))

    def stage(self, x: np.ndarray, u: np.ndarray, z_d: np.ndarray, dt: float) -> np.ndarray:
        """``L = T l`` for paired rows of x (N, n) and u (N, m), shape (N,)."""
        return dt * (self.state_part(x, z_d) + self.control_part(u))
