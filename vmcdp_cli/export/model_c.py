"""The model part of an exported controller: the system's kernels and the stage cost, as C99.

Every system gives the same C functions (the C twins of the numba header's ``make_aux``,
``id_step``, ``node_state``, see :mod:`vmcdp_cli.model.codegen`), plus what the fallback and eq. 40 need:

* ``vmcdp_make_aux(theta, aux)``; ``vmcdp_id_step(x, z, aux, u, xn)``; ``vmcdp_node_state(z, z_goal, aux, x)``;
* ``vmcdp_model_step(x, u, aux, xn)`` (the nominal ``F + G u``), ``vmcdp_input_matrix(x, aux, g)`` (``G``, row-major);
* with adaptation: ``vmcdp_control_param_jacobian(x, z, theta, aux, jac)`` (``du/dtheta``, (m, p) row-major)
  and ``vmcdp_params_admissible(theta)``;
* ``vmcdp_stage(x, u, zd)``.

Expression (and linear) systems are printed from their validated sympy trees with
:class:`~vmcdp_cli.export.c_printer.MirroredC99Printer`: F, G, dF/dtheta, dG/dtheta and, for the
r-step law, ``d(F + G u)/dx`` (the trees the numba path prints). The built-in UAV and skid-steer
systems, whose numba kernels are hand-written (``vmcdp_cli/model/systems/uav.py``, ``skid_steer.py``),
get their fixed C twins here, operation for operation.
"""

from __future__ import annotations

from vmcdp_cli.expr._lazy import sympy as sp
from vmcdp_cli.model.codegen import state_jacobian_trees
from vmcdp_cli.export.c_printer import MirroredC99Printer, c_number


def _lines(lines: list[str], depth: int = 1) -> str:
    pad = "    " * depth
    return "\n".join(pad + line for line in lines)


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
{_lines(fg)}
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
{_lines(wrap)}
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
        out.append(f'''
/* dF/dtheta (n, p) and dG/dtheta (n, m, p), row-major, at one state */
static void vmcdp_param_derivatives(const double x[], const double theta[], double df[], double dg[])
{{
    (void)x;
    (void)theta;
{_lines(d_lines)}
}}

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
{_lines(lift)}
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

static int vmcdp_params_admissible(const double theta[])
{{
    int k;
    for (k = 0; k < VMCDP_P; ++k)
        if (!vmcdp_finite(theta[k])) return 0;
    return 1;
}}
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
{_lines(a_lines)}
}}

/* the unsaturated r-step law: useq (r m,) with x_r = z, Gauss-Newton from 0 (vmcdp_cli.model.multistep) */
static void vmcdp_id_sequence(const double x[], const double z[], const double aux[], double useq[])
{{
    double f[VMCDP_N], g[VMCDP_N * VMCDP_M], a[VMCDP_N * VMCDP_N], states[VMCDP_ID_STEPS + 1][VMCDP_N];
    double jac[VMCDP_N * VMCDP_RM], prod[VMCDP_N * VMCDP_N], tmp[VMCDP_N * VMCDP_N], r[VMCDP_N], du[VMCDP_RM];
    double top = 1.0, scale, worst;
    int i, j, k, l, q, it;
    for (j = 0; j < VMCDP_RM; ++j) useq[j] = 0.0;
    for (i = 0; i < VMCDP_N; ++i) top = vmcdp_fmax(top, fabs(z[i]));
    scale = VMCDP_RESIDUAL_TOL * top;
    for (it = 0; it < VMCDP_GN_ITERATIONS; ++it) {{
        for (i = 0; i < VMCDP_N; ++i) states[0][i] = x[i];
        for (k = 0; k < VMCDP_ID_STEPS; ++k) {{
            vmcdp_drift_and_input(states[k], aux, f, g);
            for (i = 0; i < VMCDP_N; ++i) {{
                double acc = 0.0;
                for (j = 0; j < VMCDP_M; ++j) acc += g[i * VMCDP_M + j] * useq[k * VMCDP_M + j];
                states[k + 1][i] = f[i] + acc;
            }}
        }}
        for (i = 0; i < VMCDP_N; ++i) r[i] = z[i] - states[VMCDP_ID_STEPS][i];
{_lines(wrap, 2)}
        worst = 0.0;
        for (i = 0; i < VMCDP_N; ++i) worst = vmcdp_fmax(worst, fabs(r[i]));
        if (!(worst > scale)) break;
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


UAV_C = r'''
/* Example 1, paper eq. 47: the C twin of vmcdp_cli/model/systems/uav.py's kernels.
   aux = [T, u_max (3), I (9), I^-1 (9), scale (1)] */
static int vmcdp_inverse3(const double a[9], double inv[9])
{
    /* Gauss-Jordan elimination with partial pivoting (np.linalg.inv is LU with partial pivoting) */
    double m[3][6];
    int i, j, k;
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 6; ++j) m[i][j] = j < 3 ? a[3 * i + j] : (j - 3 == i ? 1.0 : 0.0);
    for (k = 0; k < 3; ++k) {
        int piv = k;
        double pv;
        for (i = k + 1; i < 3; ++i)
            if (fabs(m[i][k]) > fabs(m[piv][k])) piv = i;
        if (piv != k)
            for (j = 0; j < 6; ++j) {
                double t = m[k][j];
                m[k][j] = m[piv][j];
                m[piv][j] = t;
            }
        pv = m[k][k];
        if (pv == 0.0) {
            for (i = 0; i < 9; ++i) inv[i] = NAN;
            return 0;
        }
        for (j = 0; j < 6; ++j) m[k][j] /= pv;
        for (i = 0; i < 3; ++i) {
            double fct;
            if (i == k) continue;
            fct = m[i][k];
            for (j = 0; j < 6; ++j) m[i][j] -= fct * m[k][j];
        }
    }
    for (i = 0; i < 3; ++i)
        for (j = 0; j < 3; ++j) inv[3 * i + j] = m[i][j + 3];
    return 1;
}

static void vmcdp_inertia(const double theta[], double inertia[9])
{
    inertia[0] = theta[0]; inertia[4] = theta[1]; inertia[8] = theta[2];
    inertia[1] = inertia[3] = theta[3];
    inertia[2] = inertia[6] = theta[4];
    inertia[5] = inertia[7] = theta[5];
}

static void vmcdp_make_aux(const double theta[], double aux[])
{
    double inertia[9], inv[9];
    int a;
    vmcdp_inertia(theta, inertia);
    (void)vmcdp_inverse3(inertia, inv);
    for (a = 0; a < 4; ++a) aux[a] = vmcdp_consts[a];
    aux[22] = vmcdp_consts[4];
    for (a = 0; a < 9; ++a) {
        aux[4 + a] = inertia[a];
        aux[13 + a] = inv[a];
    }
}

static void vmcdp_id_step(const double x[], const double z[], const double aux[], double u[], double xn[])
{
    double dt = aux[0];
    double iw0 = aux[4] * x[0] + aux[5] * x[1] + aux[6] * x[2];
    double iw1 = aux[7] * x[0] + aux[8] * x[1] + aux[9] * x[2];
    double iw2 = aux[10] * x[0] + aux[11] * x[1] + aux[12] * x[2];
    double g0 = x[1] * iw2 - x[2] * iw1, g1 = x[2] * iw0 - x[0] * iw2, g2 = x[0] * iw1 - x[1] * iw0;
    double d0 = (z[0] - x[0]) / dt, d1 = (z[1] - x[1]) / dt, d2 = (z[2] - x[2]) / dt;
    double raw0 = aux[4] * d0 + aux[5] * d1 + aux[6] * d2 + g0;
    double raw1 = aux[7] * d0 + aux[8] * d1 + aux[9] * d2 + g1;
    double raw2 = aux[10] * d0 + aux[11] * d1 + aux[12] * d2 + g2;
    double r0, r1, r2;
    if (aux[22] != 0.0) {
        double lo[3], hi[3], c[3] = {0.0, 0.0, 0.0};
        int a;
        for (a = 0; a < 3; ++a) {
            hi[a] = aux[1 + a];
            lo[a] = -aux[1 + a];
        }
        u[0] = raw0; u[1] = raw1; u[2] = raw2;
        vmcdp_scale_into_box(u, lo, hi, c, 3);
    } else {
        u[0] = vmcdp_fmin(vmcdp_fmax(raw0, -aux[1]), aux[1]);
        u[1] = vmcdp_fmin(vmcdp_fmax(raw1, -aux[2]), aux[2]);
        u[2] = vmcdp_fmin(vmcdp_fmax(raw2, -aux[3]), aux[3]);
    }
    r0 = u[0] - g0; r1 = u[1] - g1; r2 = u[2] - g2;
    xn[0] = x[0] + dt * (aux[13] * r0 + aux[14] * r1 + aux[15] * r2);
    xn[1] = x[1] + dt * (aux[16] * r0 + aux[17] * r1 + aux[18] * r2);
    xn[2] = x[2] + dt * (aux[19] * r0 + aux[20] * r1 + aux[21] * r2);
}

static void vmcdp_node_state(const double z[], const double z_goal[], const double aux[], double x[])
{
    int a;
    (void)z_goal;
    (void)aux;
    for (a = 0; a < 3; ++a) x[a] = z[a];
}

/* w+ = w + T I^-1 (u - w x I w) */
static void vmcdp_model_step(const double x[], const double u[], const double aux[], double xn[])
{
    double dt = aux[0];
    double iw0 = aux[4] * x[0] + aux[5] * x[1] + aux[6] * x[2];
    double iw1 = aux[7] * x[0] + aux[8] * x[1] + aux[9] * x[2];
    double iw2 = aux[10] * x[0] + aux[11] * x[1] + aux[12] * x[2];
    double r0 = u[0] - (x[1] * iw2 - x[2] * iw1), r1 = u[1] - (x[2] * iw0 - x[0] * iw2);
    double r2 = u[2] - (x[0] * iw1 - x[1] * iw0);
    xn[0] = x[0] + dt * (aux[13] * r0 + aux[14] * r1 + aux[15] * r2);
    xn[1] = x[1] + dt * (aux[16] * r0 + aux[17] * r1 + aux[18] * r2);
    xn[2] = x[2] + dt * (aux[19] * r0 + aux[20] * r1 + aux[21] * r2);
}

#if VMCDP_ADAPTATION
/* G = T I^-1 */
static void vmcdp_input_matrix(const double x[], const double aux[], double g[])
{
    int a;
    (void)x;
    for (a = 0; a < 9; ++a) g[a] = aux[0] * aux[13 + a];
}

/* du/dtheta_k = E_k (z - w) / T + w x (E_k w): u is linear in I (UAVRates.control_param_jacobian) */
static int vmcdp_control_param_jacobian(const double x[], const double z[], const double theta[], const double aux[],
                                        double jac[])
{
    static const int pairs[6][2] = {{0, 0}, {1, 1}, {2, 2}, {0, 1}, {0, 2}, {1, 2}};
    int k, i;
    (void)theta;
    for (k = 0; k < 6; ++k) {
        double e[9] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, ed[3], ew[3];
        e[3 * pairs[k][0] + pairs[k][1]] = 1.0;
        e[3 * pairs[k][1] + pairs[k][0]] = 1.0;
        for (i = 0; i < 3; ++i) {
            ed[i] = e[3 * i] * (z[0] - x[0]) + e[3 * i + 1] * (z[1] - x[1]) + e[3 * i + 2] * (z[2] - x[2]);
            ew[i] = e[3 * i] * x[0] + e[3 * i + 1] * x[1] + e[3 * i + 2] * x[2];
        }
        jac[0 * 6 + k] = ed[0] / aux[0] + (x[1] * ew[2] - x[2] * ew[1]);
        jac[1 * 6 + k] = ed[1] / aux[0] + (x[2] * ew[0] - x[0] * ew[2]);
        jac[2 * 6 + k] = ed[2] / aux[0] + (x[0] * ew[1] - x[1] * ew[0]);
    }
    return 1;
}

/* finite and a positive definite inertia (UAVRates.params_admissible), by Cholesky */
static int vmcdp_params_admissible(const double theta[])
{
    double a[9], l[9] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    int i, j, k;
    for (k = 0; k < 6; ++k)
        if (!vmcdp_finite(theta[k])) return 0;
    vmcdp_inertia(theta, a);
    for (j = 0; j < 3; ++j) {
        double d = a[4 * j];
        for (k = 0; k < j; ++k) d -= l[3 * j + k] * l[3 * j + k];
        if (!(d > 0.0)) return 0;
        l[4 * j] = sqrt(d);
        for (i = j + 1; i < 3; ++i) {
            double s = a[3 * i + j];
            for (k = 0; k < j; ++k) s -= l[3 * i + k] * l[3 * j + k];
            l[3 * i + j] = s / l[4 * j];
        }
    }
    return 1;
}
#endif
'''

SKID_C = r'''
/* Example 2, paper eq. 50: the C twin of vmcdp_cli/model/systems/skid_steer.py's kernels.
   aux = [T, V_max, omega_max, b_c, scale] */
static int vmcdp_coincide(double dx, double dy)
{
    if (fabs(dx) >= 1e-12 || fabs(dy) >= 1e-12) return 0;
    return hypot(dx, dy) < 1e-12;
}

static void vmcdp_make_aux(const double theta[], double aux[])
{
    aux[0] = vmcdp_consts[0];
    aux[1] = vmcdp_consts[1];
    aux[2] = vmcdp_consts[2];
    aux[3] = theta[0];
    aux[4] = vmcdp_consts[3];
}

static void vmcdp_id_step(const double x[], const double z[], const double aux[], double u[], double xn[])
{
    double dt = aux[0], vmax = aux[1], omax = aux[2], b = aux[3];
    double dx = z[0] - x[0], dy = z[1] - x[1];
    double head = vmcdp_coincide(dx, dy) ? x[2] : atan2(dy, dx);
    double c = cos(x[2]), s = sin(x[2]);
    double v_raw = (dx * c + dy * s) / dt, w_raw = vmcdp_wrap(head - (x[2] + dt * b)) / dt;
    if (aux[4] != 0.0) {
        double lo[2], hi[2], centre[2];
        lo[0] = 0.0; lo[1] = -omax;
        hi[0] = vmax; hi[1] = omax;
        centre[0] = 0.5 * vmax; centre[1] = 0.0;
        u[0] = v_raw;
        u[1] = w_raw;
        vmcdp_scale_into_box(u, lo, hi, centre, 2);
    } else {
        u[0] = vmcdp_fmin(vmcdp_fmax(v_raw, 0.0), vmax);
        u[1] = vmcdp_fmin(vmcdp_fmax(w_raw, -omax), omax);
    }
    xn[0] = x[0] + dt * u[0] * c;
    xn[1] = x[1] + dt * u[0] * s;
    xn[2] = x[2] + dt * (u[1] + b);
}

static void vmcdp_node_state(const double z[], const double z_goal[], const double aux[], double x[])
{
    double dx = z_goal[0] - z[0], dy = z_goal[1] - z[1];
    (void)aux;
    x[0] = z[0];
    x[1] = z[1];
    x[2] = vmcdp_coincide(dx, dy) ? 0.0 : atan2(dy, dx);
}

static void vmcdp_model_step(const double x[], const double u[], const double aux[], double xn[])
{
    double dt = aux[0], c = cos(x[2]), s = sin(x[2]);
    xn[0] = x[0] + dt * u[0] * c;
    xn[1] = x[1] + dt * u[0] * s;
    xn[2] = x[2] + dt * (u[1] + aux[3]);
}

#if VMCDP_ADAPTATION
static void vmcdp_input_matrix(const double x[], const double aux[], double g[])
{
    g[0] = aux[0] * cos(x[2]); g[1] = 0.0;
    g[2] = aux[0] * sin(x[2]); g[3] = 0.0;
    g[4] = 0.0; g[5] = aux[0];
}

/* V does not depend on b_c; omega = wrap(bearing - h - T b_c) / T: d omega / d b_c = -1 */
static int vmcdp_control_param_jacobian(const double x[], const double z[], const double theta[], const double aux[],
                                        double jac[])
{
    (void)x; (void)z; (void)theta; (void)aux;
    jac[0] = 0.0;
    jac[1] = -1.0;
    return 1;
}

static int vmcdp_params_admissible(const double theta[]) { return vmcdp_finite(theta[0]); }
#endif
'''


QUADRATIC_C = r'''
/* quadratic tracking: T [(z_d - z)^T Q (z_d - z) + u^T R u], angles wrapped (codegen.QUADRATIC_COST) */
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
    """``vmcdp_stage`` printed from an expression cost's trees (as :func:`vmcdp_cli.model.codegen.expression_cost_source`).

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
{_lines(lines)}
}}
'''
