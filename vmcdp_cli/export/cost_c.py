"""The stage cost of an exported controller as C99: ``vmcdp_stage(x, u, zd)``, the C twin of :mod:`vmcdp_cli.model.cost_source`.

Quadratic tracking (:data:`QUADRATIC_C`) and minimum time (:data:`MINIMUM_TIME_C`) are fixed text;
an expression cost is printed from its validated sympy trees by
:class:`~vmcdp_cli.export.c_printer.MirroredC99Printer` (:func:`expression_cost_c`).
"""

from __future__ import annotations

from vmcdp_cli.export.c_printer import MirroredC99Printer
from vmcdp_cli.model.expression_printer import indent_lines


QUADRATIC_C = r'''
/* quadratic tracking: T [(z_d - z)^T Q (z_d - z) + u^T R u], angles wrapped (cost_source.QUADRATIC_COST) */
static double vmcdp_stage(const double x[], const double u[], const double zd[])
{
    double total = 0.0;
    int a, b;
    for (a = 0; a < VMCDP_K; ++a) {
        double ea = zd[a] - x[vmcdp_plan_dims[a]];
        if (vmcdp_angle_plan[a]) ea = vmcdp_wrap(ea);
        for (b = 0; b < VMCDP_K; ++b) {
            double eb = zd[b] - x[vmcdp_plan_dims[b]];
            if (vmcdp_angle_plan[b]) eb = vmcdp_wrap(eb);
            total += ea * vmcdp_q[a][b] * eb;
        }
    }
    for (a = 0; a < VMCDP_M; ++a)
        for (b = 0; b < VMCDP_M; ++b) total += u[a] * vmcdp_r[a][b] * u[b];
    return VMCDP_DT * total;
}
'''

MINIMUM_TIME_C = r'''
/* minimum time: every step costs T */
static double vmcdp_stage(const double x[], const double u[], const double zd[])
{
    (void)x; (void)u; (void)zd;
    return VMCDP_DT;
}
'''


def expression_cost_c(sym) -> str:
    """``vmcdp_stage`` printed from an expression cost's trees (as :func:`vmcdp_cli.model.cost_source.expression_cost_source`).

    ``sym`` is the cost's :class:`~vmcdp_cli.model.costs.SymbolicCost`.
    """
    names = {s: f"x[{i}]" for i, s in enumerate(sym.x)} | {s: f"zd[{i}]" for i, s in enumerate(sym.z_d)}
    names |= {s: f"u[{j}]" for j, s in enumerate(sym.u)}
    lines = []
    for j, (a, i) in enumerate(sym.angle_pairs, start=1):
        lines.append(f"double c_{j} = (zd[{int(a)}] - vmcdp_wrap((zd[{int(a)}] - x[{int(i)}])));")
        names[sym.x[int(i)]] = f"c_{j}"
    pr = MirroredC99Printer(names)
    lines.append(f"return VMCDP_DT * ({pr.expr(sym.state_part)} + {pr.expr(sym.control_part)});")
    return f'''
/* expression cost T (l_x + l_u) */
static double vmcdp_stage(const double x[], const double u[], const double zd[])
{{
    (void)x; (void)u; (void)zd;
{indent_lines(lines)}
}}
'''
