"""The model part of an exported controller: an expression system's kernels, printed as C99.

Every system gives the same C functions (the C twins of the numba header's ``make_aux``,
``id_step``, ``node_state``, see :mod:`vmcdp_cli.model.codegen`), plus what the fallback and eq. 40 need:

* ``vmcdp_make_aux(theta, aux)``; ``vmcdp_id_step(x, z, aux, u, xn)``; ``vmcdp_node_state(z, z_goal, aux, x)``;
* ``vmcdp_model_step(x, u, aux, xn)`` (the nominal ``F + G u``), ``vmcdp_input_matrix(x, aux, g)`` (``G``, row-major);
* with adaptation: ``vmcdp_control_param_jacobian(x, z, theta, aux, jac)`` (``du/dtheta``, (m, p) row-major)
  (for the r-step law that of its first control, and ``vmcdp_predicted_aim``: :func:`_multistep_adaptation_c`)
  and ``vmcdp_params_admissible(theta)``;
* ``vmcdp_stage(x, u, zd)``, from :mod:`.cost_c`.

Expression (and linear) systems are printed from their validated sympy trees with
:class:`~vmcdp_cli.export.c_printer.MirroredC99Printer`: F, G, dF/dtheta, dG/dtheta and, for the
r-step law, ``d(F + G u)/dx`` (the trees the numba path prints). The built-in UAV and skid-steer
systems, whose numba kernels are hand-written (``vmcdp_cli/model/systems/uav.py``, ``skid_steer.py``),
get their fixed C twins, operation for operation, from :mod:`.builtin_models_c`.
"""

from __future__ import annotations

from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.model.codegen import state_jacobian_trees
from vmcdp_cli.model.expression_printer import indent_lines
from vmcdp_cli.export.c_printer import MirroredC99Printer, c_number


def saturation_c(saturation: str, m: int) -> str:
    """Lines that saturate ``u`` in place (per axis or by scaling, :mod:`vmcdp_cli.model.saturation`)."""
    if saturation == "scale":
        return "    vmcdp_scale_into_box(u, vmcdp_u_lower, vmcdp_u_upper, vmcdp_scale_center, VMCDP_M);"
    return ("    for (j = 0; j < VMCDP_M; ++j) u[j] = vmcdp_fmin(vmcdp_fmax(u[j], vmcdp_u_lower[j]), vmcdp_u_upper[j]);")


def expression_system_c(system, adaptation: bool) -> str:
    """C model of an expression or linear system (printed from its :meth:`expression_trees`)."""
    trees = system.expression_trees()
    f, g, df, dg = trees.drift, trees.input_matrix, trees.drift_param_derivatives, trees.input_param_derivatives
    xs, thetas = trees.x, trees.theta
    n, m, p = len(f), system.m, len(thetas)
    names = {s: f"x[{i}]" for i, s in enumerate(xs)} | {t: f"aux[{k}]" for k, t in enumerate(thetas)}
    pr = MirroredC99Printer(names)
    fg = [f"f[{i}] = {pr.expr(e)};" for i, e in enumerate(f)]
    fg += [f"g[{i * m + j}] = {pr.expr(e)};" for i, row in enumerate(g) for j, e in enumerate(row)]
    wrap = [f"r[{a}] = vmcdp_wrap(r[{a}]);" for a in system.angle_dims]
    sat = saturation_c(system.saturation, m)
    out = [f'''
static void vmcdp_make_aux(const double theta[], double aux[])
{{
    int k;
    for (k = 0; k < VMCDP_NAUX; ++k) aux[k] = k < VMCDP_P ? theta[k] : 0.0;
}}

/* F (n,) and G (n, m) row-major at one state (drift_and_input) */
static void vmcdp_drift_and_input(const double x[], const double aux[], double f[], double g[])
{{
    (void)x;
    (void)aux;
{indent_lines(fg)}
}}

static void vmcdp_model_step(const double x[], const double u[], const double aux[], double xn[])
{{
    double f[VMCDP_N], g[VMCDP_N * VMCDP_M];
    int i, j;
    vmcdp_drift_and_input(x, aux, f, g);
    for (i = 0; i < VMCDP_N; ++i) {{
        double acc = 0.0;
        for (j = 0; j < VMCDP_M; ++j) acc += g[i * VMCDP_M + j] * u[j];
        xn[i] = f[i] + acc;
    }}
}}

#if VMCDP_ADAPTATION
static void vmcdp_input_matrix(const double x[], const double aux[], double g[])
{{
    double f[VMCDP_N];
    vmcdp_drift_and_input(x, aux, f, g);
}}
#endif

static void vmcdp_node_state(const double z[], const double z_goal[], const double aux[], double x[])
{{
    int i;
    (void)z_goal;
    (void)aux;
    for (i = 0; i < VMCDP_N; ++i) x[i] = z[i];
}}
''']
    if system.id_steps > 1:
        out.append(_multistep_c(system, f, g, xs, thetas, sat))
    else:
        out.append(f'''
/* eq. 7 toward z (the planning space is the state), saturation, eq. 1 */
static void vmcdp_id_step(const double x[], const double z[], const double aux[], double u[], double xn[])
{{
    double f[VMCDP_N], g[VMCDP_N * VMCDP_M], r[VMCDP_N];
    int i, j;
    vmcdp_drift_and_input(x, aux, f, g);
    for (i = 0; i < VMCDP_N; ++i) r[i] = z[i] - f[i];
{indent_lines(wrap)}
    vmcdp_lstsq(g, r, u, VMCDP_N, VMCDP_M);
{sat}
    for (i = 0; i < VMCDP_N; ++i) {{
        double acc = 0.0;
        for (j = 0; j < VMCDP_M; ++j) acc += g[i * VMCDP_M + j] * u[j];
        xn[i] = f[i] + acc;
    }}
}}
''')
    if adaptation and p > 0:
        dnames = {s: f"x[{i}]" for i, s in enumerate(xs)} | {t: f"theta[{k}]" for k, t in enumerate(thetas)}
        dpr = MirroredC99Printer(dnames)
        d_lines = [f"df[{i * p + k}] = {dpr.expr(e)};" for i, row in enumerate(df) for k, e in enumerate(row)]
        d_lines += [f"dg[{(i * m + j) * p + k}] = {dpr.expr(e)};"
                    for i, row in enumerate(dg) for j, col in enumerate(row) for k, e in enumerate(col)]  # fmt: skip
        lift = [f"res[{a}] = vmcdp_wrap(res[{a}]);" for a in system.angle_dims]
        if system.id_steps == 1 or system.id_steps * m == n:  # the wide r-step law differentiates numerically
            out.append(f'''
/* dF/dtheta (n, p) and dG/dtheta (n, m, p), row-major, at one state */
static void vmcdp_param_derivatives(const double x[], const double theta[], double df[], double dg[])
{{
    (void)x;
    (void)theta;
{indent_lines(d_lines)}
}}
''')
        if system.id_steps > 1:
            out.append(_multistep_adaptation_c(system))
        else:
            out.append(f'''

/* du/dtheta (m, p) of the unsaturated eq. 7 law toward z: the derivative of the pseudo-inverse
   (Golub and Pereyra), as ExpressionSystem.control_param_jacobian */
static int vmcdp_control_param_jacobian(const double x[], const double z[], const double theta[], const double aux[],
                                        double jac[])
{{
    double f[VMCDP_N], g[VMCDP_N * VMCDP_M], gp[VMCDP_M * VMCDP_N], res[VMCDP_N];
    double df[VMCDP_N * VMCDP_P], dg[VMCDP_N * VMCDP_M * VMCDP_P];
    double pn[VMCDP_N * VMCDP_N], pm[VMCDP_M * VMCDP_M], gpgpt[VMCDP_M * VMCDP_M], dgk[VMCDP_N * VMCDP_M];
    double dgp[VMCDP_M * VMCDP_N];
    int i, j, k, l, q;
    vmcdp_drift_and_input(x, aux, f, g);
    vmcdp_pinv(g, gp, VMCDP_N, VMCDP_M);
    for (i = 0; i < VMCDP_N; ++i) res[i] = z[i] - f[i];
{indent_lines(lift)}
    vmcdp_param_derivatives(x, theta, df, dg);
    /* pn = I - G G+ (n, n); pm = I - G+ G (m, m); gpgpt = G+ G+^T (m, m) */
    for (i = 0; i < VMCDP_N; ++i)
        for (l = 0; l < VMCDP_N; ++l) {{
            double acc = 0.0;
            for (j = 0; j < VMCDP_M; ++j) acc += g[i * VMCDP_M + j] * gp[j * VMCDP_N + l];
            pn[i * VMCDP_N + l] = (i == l ? 1.0 : 0.0) - acc;
        }}
    for (j = 0; j < VMCDP_M; ++j)
        for (q = 0; q < VMCDP_M; ++q) {{
            double acc = 0.0, acc2 = 0.0;
            for (i = 0; i < VMCDP_N; ++i) {{
                acc += gp[j * VMCDP_N + i] * g[i * VMCDP_M + q];
                acc2 += gp[j * VMCDP_N + i] * gp[q * VMCDP_N + i];
            }}
            pm[j * VMCDP_M + q] = (j == q ? 1.0 : 0.0) - acc;
            gpgpt[j * VMCDP_M + q] = acc2;
        }}
    for (k = 0; k < VMCDP_P; ++k) {{
        for (i = 0; i < VMCDP_N; ++i)
            for (j = 0; j < VMCDP_M; ++j) dgk[i * VMCDP_M + j] = dg[(i * VMCDP_M + j) * VMCDP_P + k];
        /* dgp = -G+ dG G+ + G+ G+^T dG^T (I - G G+) + (I - G+ G) dG^T G+^T G+  (m, n) */
        for (j = 0; j < VMCDP_M; ++j)
            for (l = 0; l < VMCDP_N; ++l) {{
                double a1 = 0.0, a2 = 0.0, a3 = 0.0;
                for (i = 0; i < VMCDP_N; ++i) {{
                    double gdg = 0.0;
                    for (q = 0; q < VMCDP_M; ++q) gdg += gp[j * VMCDP_N + i] * dgk[i * VMCDP_M + q] * gp[q * VMCDP_N + l];
                    a1 += gdg;
                }}
                for (q = 0; q < VMCDP_M; ++q) {{
                    double s2 = 0.0;
                    for (i = 0; i < VMCDP_N; ++i) s2 += dgk[i * VMCDP_M + q] * pn[i * VMCDP_N + l];
                    a2 += gpgpt[j * VMCDP_M + q] * s2;
                }}
                for (q = 0; q < VMCDP_M; ++q) {{
                    double s3 = 0.0;
                    for (i = 0; i < VMCDP_N; ++i) {{
                        double gtg = 0.0;
                        int r2;
                        for (r2 = 0; r2 < VMCDP_M; ++r2) gtg += gp[r2 * VMCDP_N + i] * gp[r2 * VMCDP_N + l];
                        s3 += dgk[i * VMCDP_M + q] * gtg;
                    }}
                    a3 += pm[j * VMCDP_M + q] * s3;
                }}
                dgp[j * VMCDP_N + l] = -a1 + a2 + a3;
            }}
        for (j = 0; j < VMCDP_M; ++j) {{
            double acc = 0.0, acc2 = 0.0;
            for (i = 0; i < VMCDP_N; ++i) {{
                acc += dgp[j * VMCDP_N + i] * res[i];
                acc2 += gp[j * VMCDP_N + i] * df[i * VMCDP_P + k];
            }}
            jac[j * VMCDP_P + k] = acc - acc2;
        }}
    }}
    return 1;
}}
''')
        out.append('''
static int vmcdp_params_admissible(const double theta[])
{
    int k;
    for (k = 0; k < VMCDP_P; ++k)
        if (!vmcdp_finite(theta[k])) return 0;
    return 1;
}
''')
    return "\n".join(out)


def _multistep_c(system, f, g, xs, thetas, sat: str) -> str:
    """``vmcdp_state_jacobian``, ``vmcdp_id_sequence`` and ``vmcdp_id_step`` of the r-step law (``id_steps > 1``)."""
    from vmcdp_cli.model.multistep import GN_ITERATIONS, RESIDUAL_TOL

    m = system.m
    u_syms = [sp.Symbol(f"u_{j}", real=True) for j in range(m)]
    jac = state_jacobian_trees(f, g, xs, u_syms)
    names = {s: f"x[{i}]" for i, s in enumerate(xs)} | {t: f"aux[{k}]" for k, t in enumerate(thetas)}
    names |= {s: f"u[{j}]" for j, s in enumerate(u_syms)}
    pr = MirroredC99Printer(names)
    n = len(f)
    a_lines = [f"a[{i * n + j}] = {pr.expr(e)};" for i, row in enumerate(jac) for j, e in enumerate(row)]
    wrap = [f"r[{a}] = vmcdp_wrap(r[{a}]);" for a in system.angle_dims]
    return f'''
#define VMCDP_GN_ITERATIONS {int(GN_ITERATIONS)}
#define VMCDP_RESIDUAL_TOL {c_number(RESIDUAL_TOL)}

/* d(F + G u)/dx (n, n) row-major at one state and control */
static void vmcdp_state_jacobian(const double x[], const double aux[], const double u[], double a[])
{{
    (void)x;
    (void)aux;
    (void)u;
{indent_lines(a_lines)}
}}

/* nominal states x_0 .. x_r under useq (r m,): multistep.rollout */
static void vmcdp_rollout(const double x[], const double useq[], const double aux[], double states[][VMCDP_N])
{{
    double f[VMCDP_N], g[VMCDP_N * VMCDP_M];
    int i, j, k;
    for (i = 0; i < VMCDP_N; ++i) states[0][i] = x[i];
    for (k = 0; k < VMCDP_ID_STEPS; ++k) {{
        vmcdp_drift_and_input(states[k], aux, f, g);
        for (i = 0; i < VMCDP_N; ++i) {{
            double acc = 0.0;
            for (j = 0; j < VMCDP_M; ++j) acc += g[i * VMCDP_M + j] * useq[k * VMCDP_M + j];
            states[k + 1][i] = f[i] + acc;
        }}
    }}
}}

/* the stacked r-step input Jacobian d x_r / d U (n, r m) row-major along a rollout: multistep.input_jacobian */
static void vmcdp_input_jacobian(double states[][VMCDP_N], const double useq[], const double aux[], double jac[])
{{
    double f[VMCDP_N], g[VMCDP_N * VMCDP_M], a[VMCDP_N * VMCDP_N], prod[VMCDP_N * VMCDP_N], tmp[VMCDP_N * VMCDP_N];
    int i, j, k, l, q;
    for (i = 0; i < VMCDP_N; ++i)
        for (l = 0; l < VMCDP_N; ++l) prod[i * VMCDP_N + l] = i == l ? 1.0 : 0.0;
    for (k = VMCDP_ID_STEPS - 1; k >= 0; --k) {{
        vmcdp_drift_and_input(states[k], aux, f, g);
        for (i = 0; i < VMCDP_N; ++i)
            for (j = 0; j < VMCDP_M; ++j) {{
                double acc = 0.0;
                for (l = 0; l < VMCDP_N; ++l) acc += prod[i * VMCDP_N + l] * g[l * VMCDP_M + j];
                jac[i * VMCDP_RM + k * VMCDP_M + j] = acc;
            }}
        if (k == 0) break;
        vmcdp_state_jacobian(states[k], aux, useq + k * VMCDP_M, a);
        for (i = 0; i < VMCDP_N; ++i)
            for (l = 0; l < VMCDP_N; ++l) {{
                double acc = 0.0;
                for (q = 0; q < VMCDP_N; ++q) acc += prod[i * VMCDP_N + q] * a[q * VMCDP_N + l];
                tmp[i * VMCDP_N + l] = acc;
            }}
        for (i = 0; i < VMCDP_N * VMCDP_N; ++i) prod[i] = tmp[i];
    }}
}}

/* the unsaturated r-step law: useq (r m,) with x_r = z, Gauss-Newton from 0 (vmcdp_cli.model.multistep) */
static void vmcdp_id_sequence(const double x[], const double z[], const double aux[], double useq[])
{{
    double states[VMCDP_ID_STEPS + 1][VMCDP_N], jac[VMCDP_N * VMCDP_RM], r[VMCDP_N], du[VMCDP_RM];
    double top = 1.0, scale, worst;
    int i, j, it;
    for (j = 0; j < VMCDP_RM; ++j) useq[j] = 0.0;
    for (i = 0; i < VMCDP_N; ++i) top = vmcdp_fmax(top, fabs(z[i]));
    scale = VMCDP_RESIDUAL_TOL * top;
    for (it = 0; it < VMCDP_GN_ITERATIONS; ++it) {{
        vmcdp_rollout(x, useq, aux, states);
        for (i = 0; i < VMCDP_N; ++i) r[i] = z[i] - states[VMCDP_ID_STEPS][i];
{indent_lines(wrap, 2)}
        worst = 0.0;
        for (i = 0; i < VMCDP_N; ++i) worst = vmcdp_fmax(worst, fabs(r[i]));
        if (!(worst > scale)) break;
        vmcdp_input_jacobian(states, useq, aux, jac);
        vmcdp_lstsq(jac, r, du, VMCDP_N, VMCDP_RM);
        for (j = 0; j < VMCDP_RM; ++j) useq[j] += du[j];
    }}
}}

/* the first control of the r-step law toward z, saturation, eq. 1 */
static void vmcdp_id_step(const double x[], const double z[], const double aux[], double u[], double xn[])
{{
    double useq[VMCDP_RM];
    int j;
    vmcdp_id_sequence(x, z, aux, useq);
    for (j = 0; j < VMCDP_M; ++j) u[j] = useq[j];
{sat}
    vmcdp_model_step(x, u, aux, xn);
}}
'''


def _multistep_adaptation_c(system) -> str:
    """``vmcdp_control_param_jacobian`` (du_0/dtheta, (m, p) row-major) and ``vmcdp_predicted_aim`` of the r-step law.

    The C twins of :func:`vmcdp_cli.model.multistep.control_param_jacobian` (implicit differentiation along
    the rollout when ``r m = n``, central differences of the C law itself when ``r m > n``) and
    :func:`~vmcdp_cli.model.multistep.predicted_aim` (only where ``adaptation.derivative`` is ``predicted``).
    """
    from vmcdp_cli.model.multistep import FD_STEP

    wrap = [f"d[{a}] = vmcdp_wrap(d[{a}]);" for a in system.angle_dims]
    return f'''
#if VMCDP_RM == VMCDP_N
/* du_0/dtheta (m, p) of the unsaturated r-step law toward z, J square: implicit differentiation of
   x_r(U, theta) = z, dU/dtheta = -J^+ S with S_(k+1) = A_k S_k + dF/dtheta(x_k) + dG/dtheta(x_k) u_k
   (multistep.control_param_jacobian); NaN where the rollout is not finite (eq. 40 then refuses) */
static int vmcdp_control_param_jacobian(const double x[], const double z[], const double theta[], const double aux[],
                                        double jac[])
{{
    double useq[VMCDP_RM], states[VMCDP_ID_STEPS + 1][VMCDP_N], jx[VMCDP_N * VMCDP_RM], jp[VMCDP_RM * VMCDP_N];
    double sens[VMCDP_N * VMCDP_P], next[VMCDP_N * VMCDP_P], a[VMCDP_N * VMCDP_N];
    double df[VMCDP_N * VMCDP_P], dg[VMCDP_N * VMCDP_M * VMCDP_P];
    int i, j, k, l, q, finite = 1;
    vmcdp_id_sequence(x, z, aux, useq);
    vmcdp_rollout(x, useq, aux, states);
    vmcdp_input_jacobian(states, useq, aux, jx);
    for (i = 0; i < VMCDP_N * VMCDP_P; ++i) sens[i] = 0.0;
    for (k = 0; k < VMCDP_ID_STEPS; ++k) {{
        vmcdp_param_derivatives(states[k], theta, df, dg);
        vmcdp_state_jacobian(states[k], aux, useq + k * VMCDP_M, a);
        for (i = 0; i < VMCDP_N; ++i)
            for (l = 0; l < VMCDP_P; ++l) {{
                double acc = 0.0, du = 0.0;
                for (q = 0; q < VMCDP_N; ++q) acc += a[i * VMCDP_N + q] * sens[q * VMCDP_P + l];
                for (j = 0; j < VMCDP_M; ++j) du += dg[(i * VMCDP_M + j) * VMCDP_P + l] * useq[k * VMCDP_M + j];
                next[i * VMCDP_P + l] = acc + df[i * VMCDP_P + l] + du;
            }}
        for (i = 0; i < VMCDP_N * VMCDP_P; ++i) sens[i] = next[i];
    }}
    for (i = 0; i < VMCDP_N * VMCDP_RM; ++i)
        if (!vmcdp_finite(jx[i])) finite = 0;
    for (i = 0; i < VMCDP_N * VMCDP_P; ++i)
        if (!vmcdp_finite(sens[i])) finite = 0;
    if (!finite) {{
        for (i = 0; i < VMCDP_M * VMCDP_P; ++i) jac[i] = NAN;
        return 0;
    }}
    vmcdp_pinv(jx, jp, VMCDP_N, VMCDP_RM);
    for (j = 0; j < VMCDP_M; ++j)
        for (l = 0; l < VMCDP_P; ++l) {{
            double acc = 0.0;
            for (i = 0; i < VMCDP_N; ++i) acc += -jp[j * VMCDP_N + i] * sens[i * VMCDP_P + l];
            jac[j * VMCDP_P + l] = acc;
        }}
    return 1;
}}
#else
/* du_0/dtheta (m, p) of the unsaturated r-step law toward z, r m > n: U is the one Gauss-Newton from 0
   selects, so central differences of this C law itself, step {FD_STEP:g} max(1, |theta_k|)
   (multistep.control_param_jacobian) */
static int vmcdp_control_param_jacobian(const double x[], const double z[], const double theta[], const double aux[],
                                        double jac[])
{{
    double tp[VMCDP_P], aux_p[VMCDP_NAUX], up[VMCDP_RM], um[VMCDP_RM], h;
    int j, k;
    (void)aux;
    for (k = 0; k < VMCDP_P; ++k) {{
        for (j = 0; j < VMCDP_P; ++j) tp[j] = theta[j];
        h = {c_number(FD_STEP)} * vmcdp_fmax(1.0, fabs(theta[k]));
        tp[k] = theta[k] + h;
        vmcdp_make_aux(tp, aux_p);
        vmcdp_id_sequence(x, z, aux_p, up);
        tp[k] = theta[k] - h;
        vmcdp_make_aux(tp, aux_p);
        vmcdp_id_sequence(x, z, aux_p, um);
        for (j = 0; j < VMCDP_M; ++j) jac[j * VMCDP_P + k] = (up[j] - um[j]) / (2.0 * h);
    }}
    return 1;
}}
#endif

#if !VMCDP_DERIVATIVE_TARGET
/* the aim of eq. 34-35 for the r-step law (multistep.predicted_aim), (n,): the r-step nominal prediction
   under the applied control, recovered as G^+ (x_pred - F), then the law's own u_1 .. u_(r-1) toward z */
static void vmcdp_predicted_aim(const double x[], const double z[], const double x_pred[], const double aux[],
                                double aim[])
{{
    double useq[VMCDP_RM], f[VMCDP_N], g[VMCDP_N * VMCDP_M], gp[VMCDP_M * VMCDP_N], d[VMCDP_N];
    double states[VMCDP_ID_STEPS + 1][VMCDP_N];
    int i, j, finite = 1;
    vmcdp_id_sequence(x, z, aux, useq);
    vmcdp_drift_and_input(x, aux, f, g);
    for (i = 0; i < VMCDP_N * VMCDP_M; ++i)
        if (!vmcdp_finite(g[i])) finite = 0;
    if (!finite) {{
        for (i = 0; i < VMCDP_N; ++i) aim[i] = NAN;
        return;
    }}
    for (i = 0; i < VMCDP_N; ++i) d[i] = x_pred[i] - f[i];
{indent_lines(wrap)}
    vmcdp_pinv(g, gp, VMCDP_N, VMCDP_M);
    for (j = 0; j < VMCDP_M; ++j) {{
        double acc = 0.0;
        for (i = 0; i < VMCDP_N; ++i) acc += gp[j * VMCDP_N + i] * d[i];
        useq[j] = acc;
    }}
    vmcdp_rollout(x, useq, aux, states);
    for (i = 0; i < VMCDP_N; ++i) aim[i] = states[VMCDP_ID_STEPS][i];
}}
#endif
'''
