"""The stage cost of a kernel module: ``stage(x, u, zd, q, r, dt)``, the ``L = T l(x, u)`` of eq. 2-3.

The text is appended to a system's module (:mod:`vmcdp_cli.model.codegen`), after ``PLAN_DIMS`` and
``ANGLE_PLAN`` (:func:`vmcdp_cli.planning.kernels.fastpath.kernel_module_source`), and uses that
module's ``njit``, ``_CACHE`` and ``_wrap``. The quadratic tracking and minimum-time costs are fixed
text (:data:`QUADRATIC_COST`, :data:`MINIMUM_TIME_COST`); an expression cost is printed from its
sympy trees by :mod:`vmcdp_cli.model.expression_printer` (:func:`expression_cost_source`).
"""

from __future__ import annotations

from vmcdp_cli.model.expression_printer import ExpressionPrinter, checked, indent_lines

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
        branch.append(f"c_{j} = " + checked(f"(zd[{int(a)}] - _wrap((zd[{int(a)}] - x[{int(i)}])))"))
        names[x_syms[int(i)]] = f"c_{j}"
    pr = ExpressionPrinter(names, first_local=len(branch))
    pr.count([lx, lu])
    a, b = checked(pr.expr(lx)), checked(pr.expr(lu))
    lines = branch + pr.lines + [f"return dt * ({a} + {b})"]
    return f'''

@njit(cache=_CACHE, error_model="numpy")
def stage(x, u, zd, q, r, dt):
    """Expression cost T (l_x + l_u)."""
{indent_lines(lines)}
'''
