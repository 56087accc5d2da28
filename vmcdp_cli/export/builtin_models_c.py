"""The C twins of the built-in systems' hand-written numba kernels, for the exported controller.

:data:`UAV_C` (Example 1, paper eq. 47, ``vmcdp_cli/model/systems/uav.py``) and :data:`SKID_C`
(Example 2, paper eq. 50, ``vmcdp_cli/model/systems/skid_steer.py``) define the same C functions as a
printed expression system (:mod:`.model_c`): ``vmcdp_make_aux``, ``vmcdp_id_step``,
``vmcdp_node_state``, ``vmcdp_model_step``, ``vmcdp_input_matrix`` and, with adaptation,
``vmcdp_control_param_jacobian`` and ``vmcdp_params_admissible``, operation for operation as the
numba kernels compute them (the C and Python runs agree to round-off, ``tests/test_export_c.py``).
"""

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
