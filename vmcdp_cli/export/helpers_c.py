"""Fixed C helpers of an exported controller: the numba path's small functions, operation for operation.

Each helper is emitted only when the controller uses it (``-Wall -Werror`` rejects unused static
functions). See :mod:`vmcdp_cli.model.angles`, :mod:`vmcdp_cli.model.saturation` and the ``_lstsq`` of
:mod:`vmcdp_cli.model.codegen` for the Python sides.
"""

from __future__ import annotations

ALWAYS = r'''
/* Python's builtin min / max as numba compiles them: the first argument unless the second is
   strictly smaller / larger (a NaN first argument is kept) */
static double vmcdp_fmin(double a, double b) { return b < a ? b : a; }
static double vmcdp_fmax(double a, double b) { return b > a ? b : a; }

/* np.mod(a, b) for b > 0 (numpy's divmod rule) */
static double vmcdp_np_mod(double a, double b)
{
    double mod = fmod(a, b);
    if (mod != 0.0) {
        if ((b < 0) != (mod < 0)) mod += b;
    } else {
        mod = b < 0 ? -0.0 : 0.0;
    }
    return mod;
}

/* angle wrap to (-pi, pi], bit for bit vmcdp_cli.model.angles.wrap */
static double vmcdp_wrap(double a)
{
    const double pi = 3.141592653589793, two_pi = 6.283185307179586;
    double y = a + pi, w;
    if (y >= 0.0 && y < two_pi) w = y - pi;
    else if (y < 0.0 && y > -two_pi) w = (y + two_pi) - pi;
    else w = vmcdp_np_mod(y, two_pi) - pi;
    return w == -pi ? pi : w;
}
'''

SQ = "static double vmcdp_sq(double a) { return a * a; }\n"
SIGN = ("/* np.sign: NaN stays NaN */\n"
        "static double vmcdp_sign(double a) { return a > 0.0 ? 1.0 : (a < 0.0 ? -1.0 : (a == 0.0 ? 0.0 : a)); }\n")  # fmt: skip
HEAVISIDE = ("/* codegen._heaviside: H(0) = 1/2, NaN stays NaN */\n"
             "static double vmcdp_heaviside(double a)\n{\n    if (a > 0.0) return 1.0;\n"
             "    if (a < 0.0) return 0.0;\n    return a == 0.0 ? 0.5 : a;\n}\n")  # fmt: skip
NP_MINMAX = {
    "vmcdp_np_minimum": "/* np.minimum: NaN if either is NaN */\n"
    "static double vmcdp_np_minimum(double a, double b) { return (a != a || b != b) ? a + b : (b < a ? b : a); }\n",
    "vmcdp_np_maximum": "/* np.maximum: NaN if either is NaN */\n"
    "static double vmcdp_np_maximum(double a, double b) { return (a != a || b != b) ? a + b : (b > a ? b : a); }\n",
}

SCALE_INTO_BOX = r'''
/* in place: u <- c + s (u - c) with the largest s in (0, 1] keeping u in [lo, hi] (saturation.scale_into_box) */
static void vmcdp_scale_into_box(double u[], const double lo[], const double hi[], const double c[], int m)
{
    double s = 1.0;
    int j, finite = 1;
    for (j = 0; j < m; ++j)
        if (!(u[j] - u[j] == 0.0)) finite = 0;
    if (!finite) {
        for (j = 0; j < m; ++j) u[j] = vmcdp_fmin(vmcdp_fmax(u[j], lo[j]), hi[j]);
        return;
    }
    for (j = 0; j < m; ++j) {
        double d = u[j] - c[j];
        if (u[j] > hi[j]) s = vmcdp_fmin(s, (hi[j] - c[j]) / d);
        else if (u[j] < lo[j]) s = vmcdp_fmin(s, (lo[j] - c[j]) / d);
    }
    if (s < 1.0)
        for (j = 0; j < m; ++j) u[j] = vmcdp_fmin(vmcdp_fmax(c[j] + s * (u[j] - c[j]), lo[j]), hi[j]);
}
'''

LSTSQ = r'''
/* Moore-Penrose pseudo-inverse gp (m, n) of g (n, m), both row-major: one-sided Jacobi SVD with
   numpy's cutoff (singular values above 1e-15 times the largest) */
static void vmcdp_pinv(const double g[], double gp[], int n, int m)
{
    double a[VMCDP_N * VMCDP_LSQ_COLS], v[VMCDP_LSQ_COLS * VMCDP_LSQ_COLS], sigma[VMCDP_LSQ_COLS], top = 0.0;
    int i, j, p, q, sweep;
    for (i = 0; i < n * m; ++i) a[i] = g[i];
    for (p = 0; p < m; ++p)
        for (q = 0; q < m; ++q) v[p * m + q] = p == q ? 1.0 : 0.0;
    for (sweep = 0; sweep < 60; ++sweep) {
        int rotated = 0;
        for (p = 0; p < m - 1; ++p)
            for (q = p + 1; q < m; ++q) {
                double alpha = 0.0, beta = 0.0, gamma = 0.0, zeta, t, c, s;
                for (i = 0; i < n; ++i) {
                    alpha += a[i * m + p] * a[i * m + p];
                    beta += a[i * m + q] * a[i * m + q];
                    gamma += a[i * m + p] * a[i * m + q];
                }
                if (gamma == 0.0 || fabs(gamma) <= 1e-15 * sqrt(alpha * beta)) continue;
                rotated = 1;
                zeta = (beta - alpha) / (2.0 * gamma);
                t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                c = 1.0 / sqrt(1.0 + t * t);
                s = c * t;
                for (i = 0; i < n; ++i) {
                    double ap = a[i * m + p], aq = a[i * m + q];
                    a[i * m + p] = c * ap - s * aq;
                    a[i * m + q] = s * ap + c * aq;
                }
                for (i = 0; i < m; ++i) {
                    double vp = v[i * m + p], vq = v[i * m + q];
                    v[i * m + p] = c * vp - s * vq;
                    v[i * m + q] = s * vp + c * vq;
                }
            }
        if (!rotated) break;
    }
    for (j = 0; j < m; ++j) {
        double s2 = 0.0;
        for (i = 0; i < n; ++i) s2 += a[i * m + j] * a[i * m + j];
        sigma[j] = sqrt(s2);
        if (sigma[j] > top) top = sigma[j];
    }
    for (j = 0; j < m; ++j)
        for (i = 0; i < n; ++i) {
            double acc = 0.0;
            int l;
            for (l = 0; l < m; ++l)
                if (sigma[l] > 1e-15 * top) acc += v[j * m + l] * a[i * m + l] / (sigma[l] * sigma[l]);
            gp[j * n + i] = acc;
        }
}

/* least squares g u = r (g (n, m) row-major): Householder QR, the pseudo-inverse when g is
   rank-deficient or wide; step for step the _lstsq of vmcdp_cli.model.codegen */
static void vmcdp_lstsq(const double g[], const double r[], double u[], int n, int m)
{
    double a[VMCDP_N * VMCDP_LSQ_COLS], b[VMCDP_N], scale = 0.0;
    int i, j, k, ok, all_finite = 1;
    for (i = 0; i < n * m; ++i) a[i] = g[i];
    for (i = 0; i < n; ++i) b[i] = r[i];
    for (i = 0; i < n * m; ++i) scale = vmcdp_fmax(scale, fabs(a[i]));
    ok = m <= n && scale > 0.0 && scale - scale == 0.0;
    if (ok) {
        for (k = 0; k < m; ++k) {
            double norm = 0.0, alpha, v0, vnorm2, s;
            for (i = k; i < n; ++i) norm += a[i * m + k] * a[i * m + k];
            norm = sqrt(norm);
            if (norm <= 1e-13 * scale * (n > m ? n : m)) {
                ok = 0;
                break;
            }
            alpha = a[k * m + k] >= 0.0 ? -norm : norm;
            v0 = a[k * m + k] - alpha;
            vnorm2 = v0 * v0;
            for (i = k + 1; i < n; ++i) vnorm2 += a[i * m + k] * a[i * m + k];
            a[k * m + k] = alpha;
            if (vnorm2 > 0.0) {
                for (j = k + 1; j < m; ++j) {
                    s = v0 * a[k * m + j];
                    for (i = k + 1; i < n; ++i) s += a[i * m + k] * a[i * m + j];
                    s = 2.0 * s / vnorm2;
                    a[k * m + j] -= s * v0;
                    for (i = k + 1; i < n; ++i) a[i * m + j] -= s * a[i * m + k];
                }
                s = v0 * b[k];
                for (i = k + 1; i < n; ++i) s += a[i * m + k] * b[i];
                s = 2.0 * s / vnorm2;
                b[k] -= s * v0;
                for (i = k + 1; i < n; ++i) b[i] -= s * a[i * m + k];
            }
        }
    }
    if (ok) {
        for (k = m - 1; k >= 0; --k) {
            double s = b[k];
            for (j = k + 1; j < m; ++j) s -= a[k * m + j] * u[j];
            u[k] = s / a[k * m + k];
        }
        return;
    }
    for (i = 0; i < n * m; ++i)
        if (!(g[i] - g[i] == 0.0)) all_finite = 0;
    if (!all_finite) {
        for (j = 0; j < m; ++j) u[j] = NAN;
        return;
    }
    {
        double gp[VMCDP_LSQ_COLS * VMCDP_N];
        vmcdp_pinv(g, gp, n, m);
        for (j = 0; j < m; ++j) {
            double s = 0.0;
            for (i = 0; i < n; ++i) s += gp[j * n + i] * r[i];
            u[j] = s;
        }
    }
}
'''

OBSERVE = r'''
/* eq. 40: theta <- theta - alpha (du/dtheta)^T (dx+/du)^T x_tilde, guarded (vmcdp_cli.model.adaptation) */
int vmcdp_observe(vmcdp_state *s, const double x[VMCDP_N], const double u[VMCDP_M], const double x_next[VMCDP_N])
{
    double aux[VMCDP_NAUX], x_pred[VMCDP_N], x_tilde[VMCDP_N], aim[VMCDP_N], jac[VMCDP_M * VMCDP_P];
    double g[VMCDP_N * VMCDP_M], gradient[VMCDP_P], proposal[VMCDP_P], a_mat[VMCDP_P * VMCDP_N];
    int i, j, k, q;
    vmcdp_make_aux(s->theta, aux);
    vmcdp_model_step(x, u, aux, x_pred);
    for (i = 0; i < VMCDP_N; ++i) x_tilde[i] = x_next[i] - x_pred[i];
    for (i = 0; i < VMCDP_N; ++i)
        if (vmcdp_state_angle[i]) x_tilde[i] = vmcdp_wrap(x_tilde[i]);
#if VMCDP_ID_STEPS > 1 && !VMCDP_DERIVATIVE_TARGET
    /* the r-step law: the r-step prediction under the applied control (multistep.predicted_aim) */
    vmcdp_predicted_aim(x, s->target, x_pred, aux, aim);
#else
    for (k = 0; k < VMCDP_K; ++k) aim[k] = VMCDP_DERIVATIVE_TARGET ? s->target[k] : x_pred[vmcdp_plan_dims[k]];
#endif
    vmcdp_control_param_jacobian(x, aim, s->theta, aux, jac);
    vmcdp_input_matrix(x, aux, g);
    for (k = 0; k < VMCDP_P; ++k)
        for (i = 0; i < VMCDP_N; ++i) {
            double acc = 0.0;
            for (j = 0; j < VMCDP_M; ++j) acc += jac[j * VMCDP_P + k] * g[i * VMCDP_M + j];
            a_mat[k * VMCDP_N + i] = acc;
        }
    for (k = 0; k < VMCDP_P; ++k) {
        double acc = 0.0;
        for (i = 0; i < VMCDP_N; ++i) acc += a_mat[k * VMCDP_N + i] * x_tilde[i];
        gradient[k] = acc;
    }
    for (k = 0; k < VMCDP_P; ++k) {
        double acc = 0.0;
        for (q = 0; q < VMCDP_P; ++q) acc += vmcdp_gain[k][q] * gradient[q];
        proposal[k] = s->theta[k] - acc;
    }
    s->rejected = VMCDP_ACCEPTED;
    for (k = 0; k < VMCDP_P; ++k)
        if (!vmcdp_finite(proposal[k])) s->rejected = VMCDP_REJECT_NONFINITE;
    if (s->rejected == VMCDP_ACCEPTED && VMCDP_HAS_LOWER)
        for (k = 0; k < VMCDP_P; ++k)
            if (proposal[k] < vmcdp_theta_lower[k]) s->rejected = VMCDP_REJECT_BELOW;
    if (s->rejected == VMCDP_ACCEPTED && VMCDP_HAS_UPPER)
        for (k = 0; k < VMCDP_P; ++k)
            if (proposal[k] > vmcdp_theta_upper[k]) s->rejected = VMCDP_REJECT_ABOVE;
    if (s->rejected == VMCDP_ACCEPTED && !vmcdp_params_admissible(proposal)) s->rejected = VMCDP_REJECT_PHYSICAL;
    if (s->rejected == VMCDP_ACCEPTED)
        for (k = 0; k < VMCDP_P; ++k) s->theta[k] = proposal[k];
    return s->rejected;
}
'''
