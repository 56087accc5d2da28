/* ---------------------------------------------------------------------------------------------
 * ID-VI's planning step (eq. 8-10) over the state grid: vmcdp_cli/planning/kernels/template.py's
 * id_vi_plan, id_vi_values and _id_vi_nodes_into, and the planner around it
 * (vmcdp_cli/planning/id_vi.py: the command is a candidate itself when no node is within reach_tol).
 * ------------------------------------------------------------------------------------------- */

/* the grid's nodes in flat-index order (Grid.points: np.linspace per axis, meshgrid "ij") */
static void vmcdp_method_init(vmcdp_state *s)
{
    int i, a;
    for (i = 0; i < VMCDP_KN; ++i) {
        int rest = i;
        for (a = VMCDP_K - 1; a >= 0; --a) {
            s->points[i][a] = vmcdp_grid_axes[a][rest % vmcdp_grid_nodes[a]];
            rest /= vmcdp_grid_nodes[a];
        }
    }
}

/* eq. 8 policy evaluation on the grid (id_vi_values): iterates s->value in place */
static void vmcdp_id_vi_values(vmcdp_state *s, const double z_d[], const double aux[])
{
    double x[VMCDP_N], xn[VMCDP_N], u[VMCDP_M], zn[VMCDP_K];
    int offset[VMCDP_CORNERS];
    int i, a, c, sweep, n_live = 0;
    for (c = 0; c < VMCDP_CORNERS; ++c) {
        offset[c] = 0;
        for (a = 0; a < VMCDP_K; ++a) offset[c] += ((c >> (VMCDP_K - 1 - a)) & 1) * vmcdp_grid_strides[a];
    }
    for (i = 0; i < VMCDP_KN; ++i) {
        double cost;
        int terminal, node_bad, step_bad, inside = 1, flat = 0, at_target, next_terminal, next_bad;
        vmcdp_node_state(s->points[i], z_d, aux, x);
        vmcdp_id_step(x, z_d, aux, u, xn);
        cost = vmcdp_stage(x, u, z_d);
        for (a = 0; a < VMCDP_K; ++a) {
            zn[a] = xn[vmcdp_plan_dims[a]];
            if (vmcdp_grid_periodic[a]) /* Grid.wrap */
                zn[a] = vmcdp_grid_lower[a] + vmcdp_np_mod(zn[a] - vmcdp_grid_lower[a], 6.283185307179586);
        }
        terminal = vmcdp_dist_z(zn, z_d) <= VMCDP_REACH_TOL;
        node_bad = vmcdp_point_hits(x);
        step_bad = vmcdp_segment_hits(x, xn);
        for (a = 0; a < VMCDP_K; ++a) {
            double slack = 1e-9 * vmcdp_grid_spacing[a], pos, b;
            int cell;
            if (!(zn[a] >= vmcdp_grid_lower[a] - slack && zn[a] <= vmcdp_grid_upper[a] + slack)) inside = 0;
            pos = (zn[a] - vmcdp_grid_lower[a]) / vmcdp_grid_spacing[a];
            b = floor(pos);
            if (!(b >= 0.0)) b = 0.0; /* also NaN */
            if (b > vmcdp_grid_nodes[a] - 2) b = vmcdp_grid_nodes[a] - 2;
            cell = (int)b;
            s->frac[i][a] = vmcdp_fmin(vmcdp_fmax(pos - cell, 0.0), 1.0);
            flat += cell * vmcdp_grid_strides[a];
        }
        s->cell0[i] = flat;
        at_target = vmcdp_dist_z(s->points[i], z_d) <= VMCDP_REACH_TOL;
        next_terminal = terminal && !step_bad;
        next_bad = !inside || step_bad;
        s->pin_zero[i] = (char)at_target;
        s->pin_pen[i] = (char)(node_bad && !at_target);
        s->live[i] = (char)!(next_terminal || next_bad || s->pin_zero[i] || s->pin_pen[i]);
        s->base[i] = cost + (next_bad ? VMCDP_PENALTY : 0.0);
    }
    for (i = 0; i < VMCDP_KN; ++i) {
        if (s->pin_zero[i]) s->value[i] = 0.0;
        if (s->pin_pen[i]) s->value[i] = VMCDP_PENALTY;
    }
    /* each live node's corners and weights once per planning step, weights multiplied in axis order */
    for (i = 0; i < VMCDP_KN; ++i) {
        s->row_of[i] = -1;
        if (!s->live[i]) continue;
        s->row_of[i] = n_live;
        for (c = 0; c < VMCDP_CORNERS; ++c) {
            double w = 1.0;
            for (a = 0; a < VMCDP_K; ++a) w *= ((c >> (VMCDP_K - 1 - a)) & 1) ? s->frac[i][a] : 1.0 - s->frac[i][a];
            s->weight[n_live][c] = w;
            s->corner[n_live][c] = s->cell0[i] + offset[c];
        }
        ++n_live;
    }
    s->sweeps = 0;
    s->converged = 0;
    for (sweep = 1; sweep <= VMCDP_MAX_SWEEPS; ++sweep) {
        double delta = 0.0;
        s->sweeps = sweep;
        for (i = 0; i < VMCDP_KN; ++i) {
            double acc = 0.0, val, d;
            int j = s->row_of[i];
            if (j >= 0)
                for (c = 0; c < VMCDP_CORNERS; ++c) acc += s->weight[j][c] * s->value[s->corner[j][c]];
            val = vmcdp_fmin(s->base[i] + acc, VMCDP_PENALTY);
            if (s->pin_zero[i]) val = 0.0;
            if (s->pin_pen[i]) val = VMCDP_PENALTY;
            s->next_value[i] = val;
            d = fabs(val - s->value[i]);
            if (d > delta || d != d) delta = d == d ? d : INFINITY;
        }
        for (i = 0; i < VMCDP_KN; ++i) s->value[i] = s->next_value[i];
        if (delta < VMCDP_TOL) {
            s->converged = 1;
            break;
        }
    }
}

/* whether no grid node lies within reach_tol of the command (IDVIPlanner._command_off_grid) */
static int vmcdp_command_off_grid(const double z_d[])
{
    double node[VMCDP_K];
    int a;
    for (a = 0; a < VMCDP_K; ++a) {
        double z = z_d[a], idx;
        if (vmcdp_grid_periodic[a]) z = vmcdp_grid_lower[a] + vmcdp_np_mod(z - vmcdp_grid_lower[a], 6.283185307179586);
        idx = rint((z - vmcdp_grid_lower[a]) / vmcdp_grid_spacing[a]);
        idx = vmcdp_fmin(vmcdp_fmax(idx, 0.0), (double)(vmcdp_grid_nodes[a] - 1));
        node[a] = vmcdp_grid_lower[a] + idx * vmcdp_grid_spacing[a];
    }
    return vmcdp_dist_z(node, z_d) > VMCDP_REACH_TOL;
}

int vmcdp_step(vmcdp_state *s, const double x[VMCDP_N], const double command[VMCDP_K], double u[VMCDP_M])
{
    double aux[VMCDP_NAUX], xn[VMCDP_N];
    int a, i, prune, best = -1;
    vmcdp_make_aux(s->theta, aux);
    for (a = 0; a < VMCDP_M; ++a) u[a] = 0.0;
    for (a = 0; a < VMCDP_K; ++a) s->reference[a] = NAN; /* ID-VI has no VMC line */
    s->fallback = VMCDP_FALLBACK_NONE;
    if (!(VMCDP_WARM_START && s->has_value))
        for (i = 0; i < VMCDP_KN; ++i) s->value[i] = 0.0;
    vmcdp_id_vi_values(s, command, aux);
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
    if (vmcdp_command_off_grid(command)) {
        /* the command itself (V = 0) wins only when strictly better than every node */
        double cmd[1][VMCDP_K], zero[1] = {0.0}, score_c[1], bound_c[1];
        int steps_c[1], order_c[1], tmp_c[1];
        for (a = 0; a < VMCDP_K; ++a) cmd[0][a] = command[a];
        vmcdp_lookahead(x, command, aux, 0, (const double (*)[VMCDP_K])cmd, zero, 1, score_c, steps_c, bound_c,
                        order_c, tmp_c);
        if (score_c[0] < (best >= 0 ? s->score[best] : INFINITY)) {
            vmcdp_id_step(x, command, aux, u, xn);
            s->best = VMCDP_KN;
            for (a = 0; a < VMCDP_K; ++a) s->target[a] = command[a];
            s->lookahead_steps = steps_c[0];
            return VMCDP_OK;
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
    (void)s;
    return NAN; /* ID-VI has no PCP */
}
