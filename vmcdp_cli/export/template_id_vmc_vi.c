/* ---------------------------------------------------------------------------------------------
 * ID-VMC-VI's planning step (eq. 11-18): vmcdp_cli/planning/kernels/template.py's vmc_plan and
 * _pcp_values_into, and the planner around it (vmcdp_cli/planning/id_vmc_vi.py).
 * ------------------------------------------------------------------------------------------- */

static void vmcdp_method_init(vmcdp_state *s) { (void)s; }

/* max(delta, abs(d)) with Python's max: a NaN d leaves delta */
static double vmcdp_maxabs(double delta, double d) { return fabs(d) > delta ? fabs(d) : delta; }

/* ReferenceRule.reference: the rule's reference, kept clear of the obstacles when asked */
static void vmcdp_reference(const double x[], const double z_d[], double ref[])
{
    double base[VMCDP_K];
    int a;
    for (a = 0; a < VMCDP_K; ++a) {
        base[a] = VMCDP_REF_CURRENT_STATE ? x[vmcdp_plan_dims[a]] : vmcdp_ref_point[a];
        if (vmcdp_angle_plan[a]) base[a] = vmcdp_wrap(base[a]);
    }
    if (!VMCDP_REF_KEEP_CLEAR || VMCDP_NREF == 0) {
        for (a = 0; a < VMCDP_K; ++a) ref[a] = base[a];
        return;
    }
    (void)vmcdp_clear_reference(base, z_d, ref);
}

/* eq. 15 over the PCP nodes: fills s->points and iterates s->value (_pcp_values_into) */
static void vmcdp_pcp_values(vmcdp_state *s, const double z_ref[], const double z_d[], const double aux[])
{
    double axis[VMCDP_K], x[VMCDP_N], xn[VMCDP_N], u[VMCDP_M];
    double length2 = 0.0, h = VMCDP_V_MAX / (VMCDP_KN - 1);
    int i, a, sweep;
    for (a = 0; a < VMCDP_K; ++a) axis[a] = z_d[a] - z_ref[a];
    for (a = 0; a < VMCDP_K; ++a)
        if (vmcdp_angle_plan[a]) axis[a] = vmcdp_wrap(axis[a]);
    for (a = 0; a < VMCDP_K; ++a) length2 += axis[a] * axis[a];
    for (i = 0; i < VMCDP_KN; ++i) {
        double vn = 0.0;
        int at_target, outside;
        for (a = 0; a < VMCDP_K; ++a) {
            s->points[i][a] = z_ref[a] + vmcdp_v_nodes[i] * axis[a];
            if (vmcdp_angle_plan[a]) s->points[i][a] = vmcdp_wrap(s->points[i][a]);
        }
        vmcdp_node_state(s->points[i], z_d, aux, x);
        vmcdp_id_step(x, z_d, aux, u, xn);
        s->cost[i] = vmcdp_stage(x, u, z_d);
        for (a = 0; a < VMCDP_K; ++a) {
            if (vmcdp_angle_plan[a]) {
                double along = vmcdp_v_nodes[i] * axis[a];
                vn += (along + vmcdp_wrap(xn[vmcdp_plan_dims[a]] - (z_ref[a] + along))) * axis[a];
            } else {
                vn += (xn[vmcdp_plan_dims[a]] - z_ref[a]) * axis[a];
            }
        }
        vn /= length2;
        at_target = vmcdp_dist_z(s->points[i], z_d) <= VMCDP_REACH_TOL;
        outside = vn < -1e-9 * h || vn > VMCDP_V_MAX + 1e-9 * h;
        s->j0[i] = 0;
        s->w1[i] = 0.0;
        if (at_target) {
            s->status[i] = 3;
        } else if (vmcdp_point_hits(x)) {
            s->status[i] = 4;
        } else if (outside || vmcdp_segment_hits(x, xn)) {
            s->status[i] = 2;
        } else if (vmcdp_dist(xn, z_d) <= VMCDP_REACH_TOL) {
            s->status[i] = 1;
        } else {
            double pos = vn / h, fb = floor(pos);
            int b;
            if (!(fb >= 0.0)) b = 0; /* NaN too: numba's int(NaN) is the most negative integer */
            else if (fb > VMCDP_KN - 2) b = VMCDP_KN - 2;
            else b = (int)fb;
            s->status[i] = 0;
            s->j0[i] = b;
            s->w1[i] = vmcdp_fmin(vmcdp_fmax(pos - b, 0.0), 1.0);
        }
    }
    for (i = 0; i < VMCDP_KN; ++i) {
        if (s->status[i] == 3) s->value[i] = 0.0;
        else if (s->status[i] == 4) s->value[i] = VMCDP_PENALTY;
    }
    s->sweeps = 0;
    s->converged = 0;
    for (sweep = 1; sweep <= VMCDP_MAX_SWEEPS; ++sweep) {
        double delta = 0.0;
        s->sweeps = sweep;
        for (i = 0; i < VMCDP_KN; ++i) {
            double val;
            switch (s->status[i]) {
            case 0: val = s->cost[i] + (1.0 - s->w1[i]) * s->value[s->j0[i]] + s->w1[i] * s->value[s->j0[i] + 1]; break;
            case 1: val = s->cost[i]; break;
            case 2: val = s->cost[i] + VMCDP_PENALTY; break;
            case 3: val = 0.0; break;
            default: val = VMCDP_PENALTY; break;
            }
            s->next_value[i] = val < VMCDP_PENALTY ? val : VMCDP_PENALTY; /* min(val, penalty) */
            if (val != val) s->next_value[i] = val;
            delta = vmcdp_maxabs(delta, s->next_value[i] - s->value[i]);
        }
        for (i = 0; i < VMCDP_KN; ++i) s->value[i] = s->next_value[i];
        if (delta < VMCDP_TOL) {
            s->converged = 1;
            break;
        }
    }
}

int vmcdp_step(vmcdp_state *s, const double x[VMCDP_N], const double command[VMCDP_K], double u[VMCDP_M])
{
    double aux[VMCDP_NAUX], xn[VMCDP_N], length2 = 0.0;
    int a, i, prune, best = -1;
    vmcdp_make_aux(s->theta, aux);
    vmcdp_reference(x, command, s->reference);
    for (a = 0; a < VMCDP_M; ++a) u[a] = 0.0;
    s->fallback = VMCDP_FALLBACK_NONE;
    for (a = 0; a < VMCDP_K; ++a) {
        double d = command[a] - s->reference[a];
        if (vmcdp_angle_plan[a]) d = vmcdp_wrap(d);
        length2 += d * d;
    }
    if (length2 <= VMCDP_DEGENERATE_LENGTH * VMCDP_DEGENERATE_LENGTH) {
        /* the reference sits at the command: the ID law toward it (the warm start is kept) */
        vmcdp_id_step(x, command, aux, u, xn);
        s->best = -2;
        s->sweeps = 0;
        s->converged = 1;
        s->lookahead_steps = 1;
        for (a = 0; a < VMCDP_K; ++a) s->target[a] = command[a];
        return VMCDP_DEGENERATE;
    }
    if (!(VMCDP_WARM_START && s->has_value))
        for (i = 0; i < VMCDP_KN; ++i) s->value[i] = 0.0;
    vmcdp_pcp_values(s, s->reference, command, aux);
    s->has_value = 1;
    prune = VMCDP_PRUNE;
    if (prune)
        for (i = 0; i < VMCDP_KN; ++i)
            if (!(s->value[i] >= 0.0)) prune = 0;
    vmcdp_lookahead(x, command, aux, prune, (const double (*)[VMCDP_K])s->points, s->value, VMCDP_KN, s->score,
                    s->steps, s->bound, s->order, s->order_tmp);
    {
        double top = INFINITY;
        for (i = 0; i < VMCDP_KN; ++i)
            if (s->score[i] < top) {
                top = s->score[i];
                best = i;
            }
    }
    s->best = best;
    if (best < 0) {
        s->lookahead_steps = 1;
        return vmcdp_safe_fallback(s, x, command, aux, u);
    }
    for (a = 0; a < VMCDP_K; ++a) s->target[a] = s->points[best][a];
    vmcdp_id_step(x, s->target, aux, u, xn);
    s->lookahead_steps = s->steps[best];
    return VMCDP_OK;
}

double vmcdp_pcp_of(const vmcdp_state *s)
{
    if (s->best == -2) return 1.0;
    if (s->best < 0) return NAN;
    return vmcdp_v_nodes[s->best];
}
