/* ---------------------------------------------------------------------------------------------
 * The algorithm of one ID-VMC-VI planning step (vmcdp_cli/export/controller_template.c).
 *
 * Fixed text, appended by vmcdp_cli.export.writer after the generated constants and the printed
 * model. Every function mirrors, rule for rule and in the same order of operations, the compiled
 * Python path: vmcdp_cli/planning/kernels/template.py (value iteration over the PCP nodes, eq. 15;
 * lookahead, eq. 16, with the minimum-time pruning bound; eq. 18), vmcdp_cli/model/reference.py (the
 * reference rule and keeping the VMC line clear), vmcdp_cli/planning/fallback.py (the
 * constraint-safe fallback) and vmcdp_cli/model/adaptation.py (eq. 40). No allocation, no mutable
 * globals: everything that changes lives in the caller's vmcdp_state.
 * ------------------------------------------------------------------------------------------- */

static int vmcdp_finite(double a) { return a - a == 0.0; }
static void vmcdp_method_init(vmcdp_state *s);

static int vmcdp_point_hits(const double x[])
{
    int c, b;
    for (c = 0; c < VMCDP_NC; ++c) {
        double px = x[vmcdp_cdims[c][0]] - vmcdp_centers[c][0], py = x[vmcdp_cdims[c][1]] - vmcdp_centers[c][1];
        if (sqrt(px * px + py * py) - vmcdp_radii[c] < 0.0) return 1;
    }
    for (b = 0; b < VMCDP_NR; ++b) {
        double v = x[vmcdp_bdim[b]];
        if (v < vmcdp_blo[b] || v > vmcdp_bhi[b]) return 1;
    }
    return 0;
}

static int vmcdp_segment_hits(const double xa[], const double xb[])
{
    int c, b;
    for (c = 0; c < VMCDP_NC; ++c) {
        double ax = xa[vmcdp_cdims[c][0]], ay = xa[vmcdp_cdims[c][1]];
        double bx = xb[vmcdp_cdims[c][0]], by = xb[vmcdp_cdims[c][1]];
        double cx = vmcdp_centers[c][0], cy = vmcdp_centers[c][1];
        double dx = bx - ax, dy = by - ay, den = dx * dx + dy * dy, t = 0.0, px, py;
        if (den > 0) {
            t = ((cx - ax) * dx + (cy - ay) * dy) / den;
            t = vmcdp_fmin(vmcdp_fmax(t, 0.0), 1.0);
        }
        px = ax + t * dx - cx;
        py = ay + t * dy - cy;
        if (sqrt(px * px + py * py) - vmcdp_radii[c] < 0.0) return 1;
    }
    for (b = 0; b < VMCDP_NR; ++b) {
        double va = xa[vmcdp_bdim[b]], vb = xb[vmcdp_bdim[b]];
        if (va < vmcdp_blo[b] || va > vmcdp_bhi[b] || vb < vmcdp_blo[b] || vb > vmcdp_bhi[b]) return 1;
    }
    return 0;
}

/* distance from a state's planning coordinates to z, angle components wrapped */
static double vmcdp_dist(const double x[], const double z[])
{
    double s = 0.0;
    int a;
    for (a = 0; a < VMCDP_K; ++a) {
        double d = x[vmcdp_plan_dims[a]] - z[a];
        if (vmcdp_angle_plan[a]) d = vmcdp_wrap(d);
        s += d * d;
    }
    return sqrt(s);
}

/* distance between planning points, angle components wrapped */
static double vmcdp_dist_z(const double a[], const double b[])
{
    double s = 0.0;
    int i;
    for (i = 0; i < VMCDP_K; ++i) {
        double d = a[i] - b[i];
        if (vmcdp_angle_plan[i]) d = vmcdp_wrap(d);
        s += d * d;
    }
    return sqrt(s);
}

static double vmcdp_steps_at_least(double distance)
{
    double need = 1.0;
    if (VMCDP_STEP_REACH < INFINITY && VMCDP_STEP_REACH > 0.0)
        need = vmcdp_fmax(1.0, ceil((distance - VMCDP_REACH_TOL) / (VMCDP_STEP_REACH * (1.0 + 1e-9))));
    return need;
}

/* stable merge sort of idx[0..n) by key (numpy's argsort(kind="mergesort")), scratch tmp */
static void vmcdp_argsort(const double key[], int idx[], int tmp[], int n)
{
    int width, i, lo, mid, hi, a, b, k;
    for (i = 0; i < n; ++i) idx[i] = i;
    for (width = 1; width < n; width *= 2) {
        for (lo = 0; lo < n; lo += 2 * width) {
            mid = lo + width < n ? lo + width : n;
            hi = lo + 2 * width < n ? lo + 2 * width : n;
            a = lo; b = mid; k = lo;
            while (a < mid && b < hi) {
                /* take from the right only when strictly smaller (NaN sorts last, as in numpy) */
                double ka = key[idx[a]], kb = key[idx[b]];
                int right = (kb < ka) || (ka != ka && kb == kb);
                tmp[k++] = right ? idx[b++] : idx[a++];
            }
            while (a < mid) tmp[k++] = idx[a++];
            while (b < hi) tmp[k++] = idx[b++];
        }
        for (i = 0; i < n; ++i) idx[i] = tmp[i];
    }
}

/* eq. 9 / 16 rollouts over count candidates (lookahead_kernel): score, steps; bound, order, order_tmp scratch */
static void vmcdp_lookahead(const double x0[], const double z_d[], const double aux[], int prune,
                            const double (*cands)[VMCDP_K], const double values[], int count, double score[],
                            int steps[], double bound[], int order[], int order_tmp[])
{
    int i, a, step, o;
    double best = INFINITY;
    double x[VMCDP_N], xn[VMCDP_N], u[VMCDP_M];
    for (i = 0; i < count; ++i) {
        double floor_ = 0.0;
        score[i] = INFINITY;
        steps[i] = 0;
        if (VMCDP_STAGE_FLOOR > 0.0) floor_ = VMCDP_STAGE_FLOOR * vmcdp_steps_at_least(vmcdp_dist(x0, cands[i]));
        bound[i] = values[i] + floor_ * (1.0 - 1e-9);
    }
    if (prune) {
        vmcdp_argsort(bound, order, order_tmp, count);
    } else {
        for (i = 0; i < count; ++i) order[i] = i;
    }
    for (o = 0; o < count; ++o) {
        const double *z;
        double total = 0.0;
        int done = 0;
        i = order[o];
        z = cands[i];
        if (vmcdp_dist(x0, z) <= VMCDP_REACH_TOL && vmcdp_dist_z(z, z_d) > VMCDP_REACH_TOL) continue;
        if (prune && bound[i] > best) continue;
        for (a = 0; a < VMCDP_N; ++a) x[a] = x0[a];
        for (step = 1; step <= VMCDP_MAX_STEPS; ++step) {
            int finite = 1;
            double gap;
            vmcdp_id_step(x, z, aux, u, xn);
            total += vmcdp_stage(x, u, z_d);
            steps[i] = step;
            for (a = 0; a < VMCDP_N; ++a)
                if (!vmcdp_finite(xn[a])) finite = 0;
            if (!finite || vmcdp_segment_hits(x, xn)) break;
            for (a = 0; a < VMCDP_N; ++a) x[a] = xn[a];
            gap = vmcdp_dist(x, z);
            if (gap <= VMCDP_REACH_TOL) {
                done = 1;
                break;
            }
            if (prune) {
                double rest = 0.0;
                if (VMCDP_STAGE_FLOOR > 0.0) rest = VMCDP_STAGE_FLOOR * vmcdp_steps_at_least(gap) * (1.0 - 1e-9);
                if (total + values[i] + rest > best) break;
            }
        }
        if (done) {
            score[i] = total + values[i];
            if (score[i] < best) best = score[i];
        }
    }
}

/* --------------------------------------------------------------- the VMC reference (reference.py) */

/* clearance of the segment a -> b to reference obstacle o, and the closest position t in [0, 1] */
static double vmcdp_segment_closest(const double a[], const double b[], int o, double *t)
{
    int i = vmcdp_ref_dims[o][0], j = vmcdp_ref_dims[o][1];
    double ax = a[i], ay = a[j], bx = b[i], by = b[j];
    double cx = vmcdp_ref_centers[o][0], cy = vmcdp_ref_centers[o][1];
    double dx = bx - ax, dy = by - ay, den = dx * dx + dy * dy, s = 0.0;
    if (den > 0.0) s = vmcdp_fmin(vmcdp_fmax(((cx - ax) * dx + (cy - ay) * dy) / den, 0.0), 1.0);
    *t = s;
    return hypot(ax + s * dx - cx, ay + s * dy - cy) - vmcdp_ref_radii[o];
}

/* the reference obstacles the segment a -> b crosses, ordered from a (stable); returns their count */
static int vmcdp_blocking(const double a[], const double b[], int out[])
{
    double pos[VMCDP_NREF_ARR];
    int count = 0, o, k;
    for (o = 0; o < VMCDP_NREF; ++o) {
        double t, clearance = vmcdp_segment_closest(a, b, o, &t);
        if (clearance < -VMCDP_BLOCK_TOL * vmcdp_fmax(1.0, vmcdp_ref_radii[o])) {
            /* insertion keeps equal positions in obstacle order, as Python's stable sort */
            k = count;
            while (k > 0 && pos[k - 1] > t) {
                pos[k] = pos[k - 1];
                out[k] = out[k - 1];
                --k;
            }
            pos[k] = t;
            out[k] = o;
            ++count;
        }
    }
    return count;
}

static double vmcdp_norm_diff(const double a[], const double b[])
{
    double s = 0.0;
    int i;
    for (i = 0; i < VMCDP_K; ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
    return sqrt(s);
}

/* feet of the perpendiculars from base on the tangent lines from z_d to obstacle o (tangent_feet) */
static int vmcdp_tangent_feet(const double base[], const double z_d[], int o, double feet[2][VMCDP_K])
{
    int i = vmcdp_ref_dims[o][0], j = vmcdp_ref_dims[o][1], count = 0, side, a;
    double px = z_d[i], py = z_d[j], cx = vmcdp_ref_centers[o][0], cy = vmcdp_ref_centers[o][1];
    double radius = vmcdp_ref_radii[o] * (1.0 + VMCDP_REF_MARGIN);
    double dist = sqrt((cx - px) * (cx - px) + (cy - py) * (cy - py)), base_angle, half;
    if (dist <= radius) return 0;
    base_angle = atan2(cy - py, cx - px);
    half = asin(radius / dist);
    for (side = 0; side < 2; ++side) {
        double ang = side == 0 ? base_angle + half : base_angle - half;
        double dx = cos(ang), dy = sin(ang), t = (base[i] - px) * dx + (base[j] - py) * dy;
        if (t <= 0.0) continue;
        for (a = 0; a < VMCDP_K; ++a) feet[count][a] = base[a];
        feet[count][i] = px + t * dx;
        feet[count][j] = py + t * dy;
        ++count;
    }
    return count;
}

/* clear_reference: writes the reference into out; returns 1 when it is not base itself */
static int vmcdp_clear_reference(const double base[], const double z_d[], double out[])
{
    int blocking[VMCDP_NREF_ARR], considered[VMCDP_NREF_ARR], ranked[2 * VMCDP_NREF_ARR], other[VMCDP_NREF_ARR];
    double options[2 * VMCDP_NREF_ARR][VMCDP_K], feet[2][VMCDP_K];
    int n_block, n_cons = 0, round_, a, q, r, w;
    n_block = vmcdp_blocking(base, z_d, blocking);
    for (a = 0; a < VMCDP_K; ++a) out[a] = base[a];
    if (n_block == 0) return 0;
    for (round_ = 0; round_ < VMCDP_NREF; ++round_) {
        int n_opt = 0, n_rank = 0, group, pick = -1, used[2 * VMCDP_NREF_ARR];
        for (q = 0; q < n_block; ++q) {
            int seen = 0;
            for (r = 0; r < n_cons; ++r)
                if (considered[r] == blocking[q]) seen = 1;
            if (!seen) considered[n_cons++] = blocking[q];
        }
        for (r = 0; r < n_cons; ++r) {
            int nf = vmcdp_tangent_feet(base, z_d, considered[r], feet);
            for (q = 0; q < nf; ++q) {
                for (a = 0; a < VMCDP_K; ++a) options[n_opt][a] = feet[q][a];
                ++n_opt;
            }
        }
        if (n_opt == 0) return 0;
        /* _ranked: reachable in a straight line first, then by detour (ties within 1e-9 keep their order) */
        for (q = 0; q < n_opt; ++q) used[q] = 0;
        for (group = 0; group < 2; ++group) {
            for (;;) {
                double shortest = INFINITY;
                int any = 0;
                for (q = 0; q < n_opt; ++q) {
                    int crossing = vmcdp_blocking(base, options[q], other) > 0;
                    if (used[q] || crossing != group) continue;
                    any = 1;
                    shortest = vmcdp_fmin(shortest, vmcdp_norm_diff(options[q], base) + vmcdp_norm_diff(z_d, options[q]));
                }
                if (!any) break;
                for (q = 0; q < n_opt; ++q) {
                    int crossing = vmcdp_blocking(base, options[q], other) > 0;
                    double detour;
                    if (used[q] || crossing != group) continue;
                    detour = vmcdp_norm_diff(options[q], base) + vmcdp_norm_diff(z_d, options[q]);
                    if (detour <= shortest * (1.0 + 1e-9) + 1e-12) break;
                }
                used[q] = 1;
                ranked[n_rank++] = q;
            }
        }
        for (q = 0; q < n_rank; ++q) {
            if (vmcdp_blocking(options[ranked[q]], z_d, other) == 0) {
                pick = ranked[q];
                break;
            }
        }
        if (pick >= 0) {
            for (a = 0; a < VMCDP_K; ++a) out[a] = options[pick][a];
            return 1;
        }
        for (a = 0; a < VMCDP_K; ++a) out[a] = options[ranked[0]][a];
        n_block = vmcdp_blocking(out, z_d, other);
        w = 0;
        for (q = 0; q < n_block; ++q) {
            int seen = 0;
            for (r = 0; r < n_cons; ++r)
                if (considered[r] == other[q]) seen = 1;
            if (!seen) blocking[w++] = other[q];
        }
        n_block = w;
        if (n_block == 0) break;
    }
    return 1;
}

/* ------------------------------------------------------------------- the safe fallback (fallback.py) */

static double vmcdp_tracking_error(const double z[], const double z_d[])
{
    double s = 0.0;
    int t;
    for (t = 0; t < VMCDP_NTRACK; ++t) {
        int a = vmcdp_tracked[t];
        double d = z[a] - z_d[a];
        if (vmcdp_angle_plan[a]) d = vmcdp_wrap(d);
        s += d * d;
    }
    return sqrt(s);
}

/* distance_to_go: around the obstacles that block the straight line */
static double vmcdp_distance_to_go(const double z[], const double z_d[])
{
    double ref[VMCDP_K];
    if (VMCDP_NREF == 0) return vmcdp_tracking_error(z, z_d);
    if (vmcdp_clear_reference(z, z_d, ref)) return vmcdp_tracking_error(z, ref) + vmcdp_tracking_error(ref, z_d);
    return vmcdp_tracking_error(z, z_d);
}

static double vmcdp_circle_clearance(const double xa[], const double xb[], int c)
{
    double ax = xa[vmcdp_cdims[c][0]], ay = xa[vmcdp_cdims[c][1]];
    double dx = xb[vmcdp_cdims[c][0]] - ax, dy = xb[vmcdp_cdims[c][1]] - ay;
    double cx = vmcdp_centers[c][0], cy = vmcdp_centers[c][1], den = dx * dx + dy * dy, t = 0.0;
    if (den > 0) t = vmcdp_fmin(vmcdp_fmax(((cx - ax) * dx + (cy - ay) * dy) / den, 0.0), 1.0);
    return hypot(ax + t * dx - cx, ay + t * dy - cy) - vmcdp_radii[c];
}

/* how far inside constraint c (0 outside): CircleObstacle.depth, StateBox.depth */
static double vmcdp_depth(const double x[], int c)
{
    if (vmcdp_cons_kind[c] == 0) {
        int o = vmcdp_cons_index[c];
        double d = -(hypot(x[vmcdp_cdims[o][0]] - vmcdp_centers[o][0], x[vmcdp_cdims[o][1]] - vmcdp_centers[o][1])
                     - vmcdp_radii[o]);
        return d > 0.0 ? d : 0.0;
    } else {
        double worst = -INFINITY;
        int b;
        for (b = 0; b < VMCDP_NR; ++b) {
            if (vmcdp_box_of_row[b] != vmcdp_cons_index[c]) continue;
            worst = vmcdp_fmax(worst, vmcdp_fmax(vmcdp_blo[b] - x[vmcdp_bdim[b]], x[vmcdp_bdim[b]] - vmcdp_bhi[b]));
        }
        return worst > 0.0 ? worst : 0.0;
    }
}

static int vmcdp_segment_violated(const double xa[], const double xb[], int c)
{
    if (vmcdp_cons_kind[c] == 0) return vmcdp_circle_clearance(xa, xb, vmcdp_cons_index[c]) < 0.0;
    {
        int b;
        for (b = 0; b < VMCDP_NR; ++b) {
            if (vmcdp_box_of_row[b] != vmcdp_cons_index[c]) continue;
            if (xa[vmcdp_bdim[b]] < vmcdp_blo[b] || xa[vmcdp_bdim[b]] > vmcdp_bhi[b]) return 1;
            if (xb[vmcdp_bdim[b]] < vmcdp_blo[b] || xb[vmcdp_bdim[b]] > vmcdp_bhi[b]) return 1;
        }
    }
    return 0;
}

/* one candidate of the fallback: is its nominal step safe, and its progress */
static int vmcdp_fallback_candidate(vmcdp_state *s, const double x[], const double z_d[], const double aux[],
                                    const double u[], double dtg_here, int label, int *have, double *best_progress,
                                    double u_best[], double x_best[])
{
    double xn[VMCDP_N], z_next[VMCDP_K], progress;
    int ok = 1, a, c;
    vmcdp_model_step(x, u, aux, xn);
    for (a = 0; a < VMCDP_N; ++a)
        if (!vmcdp_finite(xn[a])) ok = 0;
    for (a = 0; a < VMCDP_M; ++a)
        if (!vmcdp_finite(u[a])) ok = 0;
    for (c = 0; c < VMCDP_NCONS && ok; ++c) {
        double start_depth = vmcdp_depth(x, c);
        int bad = start_depth > 0.0 ? vmcdp_depth(xn, c) >= start_depth : vmcdp_segment_violated(x, xn, c);
        if (bad) {
            s->crossed[c] = 1;
            ok = 0;
        }
    }
    if (!ok) return 0;
    for (a = 0; a < VMCDP_K; ++a) z_next[a] = xn[vmcdp_plan_dims[a]];
    progress = dtg_here - vmcdp_distance_to_go(z_next, z_d);
    if (!*have || progress > *best_progress || (progress != progress && *best_progress == *best_progress)) {
        *have = 1;
        *best_progress = progress;
        s->fallback = label;
        for (a = 0; a < VMCDP_M; ++a) u_best[a] = u[a];
        for (a = 0; a < VMCDP_N; ++a) x_best[a] = xn[a];
    }
    return 1;
}

/* safe_fallback: the safe admissible control with the most progress; VMCDP_NO_SAFE_CONTROL if none */
static int vmcdp_safe_fallback(vmcdp_state *s, const double x[], const double z_d[], const double aux[], double u[])
{
    double z_here[VMCDP_K], cand[VMCDP_M], xn[VMCDP_N], x_best[VMCDP_N], best_progress = -INFINITY, dtg_here;
    int have = 0, a, c, off, j;
    for (c = 0; c < VMCDP_NCONS_ARR; ++c) s->crossed[c] = 0;
    for (a = 0; a < VMCDP_K; ++a) z_here[a] = x[vmcdp_plan_dims[a]];
    dtg_here = vmcdp_distance_to_go(z_here, z_d);
    vmcdp_id_step(x, z_d, aux, cand, xn);
    vmcdp_fallback_candidate(s, x, z_d, aux, cand, dtg_here, VMCDP_FALLBACK_COMMAND, &have, &best_progress, u, x_best);
    if (VMCDP_K <= 4) {
        /* the 3^k block of grid nodes around the node nearest z_here, in itertools.product order */
        int n_off = 1, centre[VMCDP_K];
        for (a = 0; a < VMCDP_K; ++a) {
            double r = rint((z_here[a] - vmcdp_grid_lower[a]) / vmcdp_grid_spacing[a]);
            r = vmcdp_fmin(vmcdp_fmax(r, 0.0), (double)(vmcdp_grid_nodes[a] - 1));
            centre[a] = (int)r;
            n_off *= 3;
        }
        for (off = 0; off < n_off; ++off) {
            double node[VMCDP_K];
            int rest = off, inside = 1;
            for (a = VMCDP_K - 1; a >= 0; --a) {
                int idx = centre[a] + (rest % 3) - 1;
                rest /= 3;
                if (idx < 0 || idx >= vmcdp_grid_nodes[a]) inside = 0;
                node[a] = vmcdp_grid_lower[a] + idx * vmcdp_grid_spacing[a];
            }
            if (!inside) continue;
            vmcdp_id_step(x, node, aux, cand, xn);
            vmcdp_fallback_candidate(s, x, z_d, aux, cand, dtg_here, VMCDP_FALLBACK_NODE, &have, &best_progress, u,
                                     x_best);
        }
    }
    for (j = 0; j < VMCDP_NACT; ++j)
        vmcdp_fallback_candidate(s, x, z_d, aux, vmcdp_actions[j], dtg_here, VMCDP_FALLBACK_ACTION, &have,
                                 &best_progress, u, x_best);
    vmcdp_id_step(x, z_here, aux, cand, xn);
    vmcdp_fallback_candidate(s, x, z_d, aux, cand, dtg_here, VMCDP_FALLBACK_HOLD, &have, &best_progress, u, x_best);
    if (!have) {
        s->fallback = VMCDP_FALLBACK_NONE;
        for (a = 0; a < VMCDP_M; ++a) u[a] = 0.0;
        return VMCDP_NO_SAFE_CONTROL;
    }
    s->progress = best_progress;
    for (a = 0; a < VMCDP_K; ++a) s->target[a] = x_best[vmcdp_plan_dims[a]];
    return VMCDP_FALLBACK;
}

/* ------------------------------------------------------------------------------- the public calls */

void vmcdp_init(vmcdp_state *s)
{
    int i;
    for (i = 0; i < VMCDP_P_ARR; ++i) s->theta[i] = i < VMCDP_P ? vmcdp_theta_initial[i] : 0.0;
    vmcdp_method_init(s);
    vmcdp_reset(s);
}

void vmcdp_reset(vmcdp_state *s)
{
    int i;
    for (i = 0; i < VMCDP_KN; ++i) s->value[i] = 0.0;
    s->has_value = 0;
    s->best = -1;
    s->sweeps = 0;
    s->converged = 1;
    s->lookahead_steps = 0;
    s->fallback = VMCDP_FALLBACK_NONE;
    s->progress = 0.0;
    s->rejected = 0;
    for (i = 0; i < VMCDP_K; ++i) {
        s->target[i] = 0.0;
        s->reference[i] = 0.0;
    }
    for (i = 0; i < VMCDP_NCONS_ARR; ++i) s->crossed[i] = 0;
}

