"""The rule that an expression cost is never negative on the grid (issue 19 item 10).

The lookahead's pruning bound and the value iteration's stopping rule assume ``l >= 0``.
"""

from __future__ import annotations

import math

import numpy as np

from vmcdp_cli.expr.expressions import ExpressionError
from vmcdp_cli.model.grid import Grid
from vmcdp_cli.model.systems.base import ControlAffineSystem
from vmcdp_cli.spec.build import make_cost
from vmcdp_cli.spec.schema import ConfigSpec

#: Most state samples at which the sign of an expression cost is checked.
_COST_SIGN_STATE_SAMPLES = 200_000


def _lengths_fit(nodes, lower, upper, k: int) -> bool:
    """A grid of ``k`` axes can be built: ``nodes`` is one integer or ``k``, ``lower``/``upper`` have ``k`` entries."""
    return (isinstance(nodes, int) or len(nodes) == k) and len(lower) == k and len(upper) == k


def check_cost_sign(spec: ConfigSpec, system: ControlAffineSystem, k: int) -> list[tuple[str, str]]:
    """Refuse an expression cost that is negative at a grid node or control sample (issue 19 item 10).

    The lookahead's pruning bound and the value iteration's stopping rule assume
    ``l >= 0``. ``l = l_x(x, z_d) + l_u(u)`` is separable, so its minimum over the
    samples is ``min l_x + min l_u``: ``l_x`` at every grid node (at most
    :data:`_COST_SIGN_STATE_SAMPLES`, else a seeded uniform sample of nodes) for each
    command, ``l_u`` at the action-grid nodes or, without an action grid, the corners,
    centre and 64 seeded samples of the control box. A grid or action grid of the wrong
    length is skipped here (the length checks report it, naming ``grid.nodes`` or
    ``action_grid.nodes``); the control box stands in for an action grid that cannot be built.
    """
    try:
        cost = make_cost(spec, system)
    except (ExpressionError, ValueError):
        return []
    g = spec.grid
    if not _lengths_fit(g.nodes, g.lower, g.upper, k):
        return []
    grid = Grid.uniform(g.lower, g.upper, g.nodes)
    x0 = np.asarray(spec.simulation.initial_state, dtype=float)
    if len(x0) != system.n:
        return []
    rng = np.random.default_rng(0)
    size = math.prod(grid.nodes)
    if size <= _COST_SIGN_STATE_SAMPLES:
        z = np.stack(np.meshgrid(*grid.axes, indexing="ij"), axis=-1).reshape(-1, k)
    else:
        z = grid.lower + rng.random((_COST_SIGN_STATE_SAMPLES, k)) * (grid.upper - grid.lower)
    x = np.repeat(x0[None], len(z), axis=0)
    x[:, list(system.plan_dims)] = z
    lo, hi = np.asarray(system.u_lower, dtype=float), np.asarray(system.u_upper, dtype=float)
    ag = spec.action_grid
    a_lo, a_hi = (None, None) if ag is None else (lo if ag.lower is None else ag.lower, hi if ag.upper is None else ag.upper)
    if (
        ag is not None
        and _lengths_fit(ag.nodes, a_lo, a_hi, system.m)
        and math.prod([ag.nodes] * system.m if isinstance(ag.nodes, int) else ag.nodes) <= _COST_SIGN_STATE_SAMPLES
    ):
        a = Grid.uniform(a_lo, a_hi, ag.nodes)
        u = np.stack(np.meshgrid(*a.axes, indexing="ij"), axis=-1).reshape(-1, system.m)
    else:
        corners = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(system.m, -1).T
        u = np.vstack([corners[: 2**10], (lo + hi)[None] / 2, lo + rng.random((64, system.m)) * (hi - lo)])
    why = "vmcdp needs a stage cost >= 0 (the lookahead pruning and the stopping rule assume it)"
    with np.errstate(all="ignore"):
        lu = np.broadcast_to(np.asarray(cost.control_part(u), dtype=float), (len(u),))
        ju = int(np.nanargmin(lu)) if np.isfinite(lu).any() else 0
        for i, st in enumerate(spec.command.steps):
            lx = np.broadcast_to(np.asarray(cost.state_part(x, np.asarray(st.value, dtype=float)), dtype=float), (len(x),))
            jx = int(np.nanargmin(lx)) if np.isfinite(lx).any() else 0
            if lx[jx] + lu[ju] < 0:
                field = "cost.state" if lx[jx] < 0 else "cost.control"
                return [(field, f"the stage cost is negative ({lx[jx] + lu[ju]:.4g}) at the grid point "
                         f"{np.round(z[jx], 6).tolist()} with u = {np.round(u[ju], 6).tolist()} for command step {i}; "
                         + why)]  # fmt: skip
    return []
