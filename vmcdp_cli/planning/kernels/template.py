# ruff: noqa: F821
"""Generic planning kernels, specialised per system by :mod:`vmcdp_cli.model.codegen` (never imported as is).

This file is *source text*: :func:`vmcdp_cli.model.codegen.kernel_module_source` appends it to a
generated header that defines, as module-level ``@njit`` functions,

* ``make_aux(theta, consts) -> aux``: per-step data of the system (computed once per step);
* ``id_step(x, z, aux, u, xn)``: the saturated ID control toward planning point ``z`` and the
  nominal next state;
* ``node_state(z, z_goal, aux, x)``: the full state standing at planning node ``z``;
* ``stage(x, u, z_d, q, r, dt)``: the stage cost ``L = T l``;

and the resulting module is imported from the vmcdp cache directory. The kernels below call
those functions as globals, so no dispatcher is ever an argument and numba's cache hits across
processes (issue 17). ``_CACHE`` is defined by the header.

The kernels take their data as the named structures of :mod:`vmcdp_cli.planning.kernels.kernel_args`
(one type each, defined there once): ``system`` (``KernelSystem``: ``make_aux`` constants, planning
coordinates, ``dt``, sizes), ``cost`` (``StageCost``), ``cons`` (``Constraints``: circles and one row
per bounded coordinate of every state box), ``grid`` (``StateGrid``), ``ev`` (``Evaluation``), ``look``
(``Lookahead``), ``line`` (``PcpLine``); the entry points called from Python, at the end, take each as
the plain tuple of its fields and name it. A box is convex, so a segment violates it iff an end does.

Kernels with per-node or per-rollout-step loops are split in two: an outer function that
allocates the arrays (and returns them) and an inner one, named ``_..._into``, that takes them
as parameters and works on :func:`~vmcdp_cli.planning.kernels.borrowed.borrowed` views of its parameters
(and of the fields of its structure parameters, which the caller holds as well; the constraints are
rebuilt there as a ``Constraints`` of borrowed views), so that the many small calls of its loops (ID
step, stage cost, constraint checks) pay no reference counting.

The numpy code in :mod:`vmcdp_cli.planning.common` is the reference; every rule here mirrors it.
"""

from vmcdp_cli.planning.kernels.borrowed import borrowed
from vmcdp_cli.planning.kernels.kernel_args import (
    Constraints, Evaluation, KernelSystem, Lookahead, PcpLine, StageCost, StateGrid,
)  # fmt: skip


@njit(cache=_CACHE, inline="always")
def _point_hits(x, cons):
    """Whether state ``x`` violates a constraint of ``cons`` (a ``Constraints``)."""
    centers, radii, cdims, bdim, blo, bhi = cons.centers, cons.radii, cons.cdims, cons.bdim, cons.blo, cons.bhi
    for c in range(radii.shape[0]):
        px, py = x[cdims[c, 0]] - centers[c, 0], x[cdims[c, 1]] - centers[c, 1]
        if np.sqrt(px * px + py * py) - radii[c] < 0.0:
            return True
    for b in range(bdim.shape[0]):
        v = x[bdim[b]]
        if v < blo[b] or v > bhi[b]:
            return True
    return False


@njit(cache=_CACHE, inline="always")
def _segment_hits(xa, xb, cons):
    """Whether the segment from ``xa`` to ``xb`` crosses a constraint of ``cons`` (a ``Constraints``)."""
    centers, radii, cdims, bdim, blo, bhi = cons.centers, cons.radii, cons.cdims, cons.bdim, cons.blo, cons.bhi
    for c in range(radii.shape[0]):
        ax, ay = xa[cdims[c, 0]], xa[cdims[c, 1]]
        bx, by = xb[cdims[c, 0]], xb[cdims[c, 1]]
        cx, cy = centers[c, 0], centers[c, 1]
        dx, dy = bx - ax, by - ay
        den = dx * dx + dy * dy
        t = 0.0
        if den > 0:
            t = ((cx - ax) * dx + (cy - ay) * dy) / den
            t = min(max(t, 0.0), 1.0)
        px, py = ax + t * dx - cx, ay + t * dy - cy
        if np.sqrt(px * px + py * py) - radii[c] < 0.0:
            return True
    for b in range(bdim.shape[0]):
        va, vb = xa[bdim[b]], xb[bdim[b]]
        if va < blo[b] or va > bhi[b] or vb < blo[b] or vb > bhi[b]:
            return True
    return False


@njit(cache=_CACHE, inline="always")
def _dist(x, plan_dims, z):
    """Distance from state ``x``'s planning coordinates to ``z``, angle components wrapped."""
    s = 0.0
    for a in range(plan_dims.shape[0]):
        d = x[plan_dims[a]] - z[a]
        if HAS_ANGLES and ANGLE_PLAN[a]:
            d = _wrap(d)
        s += d * d
    return np.sqrt(s)


@njit(cache=_CACHE, inline="always")
def _dist_z(a, b):
    """Distance between planning points, angle components wrapped."""
    s = 0.0
    for i in range(a.shape[0]):
        d = a[i] - b[i]
        if HAS_ANGLES and ANGLE_PLAN[i]:
            d = _wrap(d)
        s += d ** 2
    return np.sqrt(s)


@njit(cache=_CACHE)
def _periodic_axis(a, lower, upper):
    """Whether grid axis ``a`` is an angle spanning a full turn (the rule of :meth:`vmcdp_cli.model.grid.Grid.uniform`)."""
    return HAS_ANGLES and ANGLE_PLAN[a] and abs(upper[a] - lower[a] - 2.0 * np.pi) <= FULL_TURN_TOL


@njit(cache=_CACHE)
def control_toward(x, z, aux, system):
    """The saturated ID control toward ``z``, shape (m,) (``system``: a ``KernelSystem``'s fields, see :func:`lookahead_kernel`)."""
    system = KernelSystem(*system)
    u = np.empty(system.m)
    id_step(x, z, aux, u, np.empty(system.n))
    return u


@njit(cache=_CACHE)
def _steps_at_least(distance, reach_tol, step_reach):
    """Fewest steps that can bring a state ``distance`` away to within ``reach_tol`` of a point (>= 1).

    ``step_reach`` bounds the planning displacement of one step (inf: unknown, then 1).
    """
    need = 1.0
    if step_reach < np.inf and step_reach > 0.0:
        need = max(1.0, np.ceil((distance - reach_tol) / (step_reach * (1.0 + 1e-9))))
    return need


@njit(cache=_CACHE)
def _lookahead(x0, z_d, aux, cands, values, prune, system, cost, cons, ev, look):
    """:func:`lookahead_kernel` on the named structures; returns (score (K,), steps (K,))."""
    k = cands.shape[0]
    score = np.full(k, np.inf)
    steps = np.zeros(k, np.int64)
    bound = np.empty(k)  # the score's lower bound before any step
    _score_bounds_into(x0, cands, values, system, ev, look, bound)
    # candidates with small bounds first: they tend to finish cheaply and tighten the pruning bound early
    order = np.argsort(bound, kind="mergesort") if prune else np.arange(k)
    _lookahead_into(x0, z_d, aux, cands, values, prune, system, cost, cons, ev, look, order, bound, score, steps,
                    np.empty(system.n), np.empty(system.n), np.empty(system.m))  # fmt: skip
    return score, steps


@njit(cache=_CACHE)
def _score_bounds_into(x0, cands, values, system, ev, look, bound):
    """``bound[i]``: V + ``stage_floor`` x the fewest steps to candidate i (lowered by 1e-9 relative, for round-off)."""
    x0, cands, values, bound = borrowed(x0), borrowed(cands), borrowed(values), borrowed(bound)
    plan_dims = borrowed(system.plan_dims)
    reach_tol, stage_floor, step_reach = ev.reach_tol, look.stage_floor, look.step_reach
    for i in range(cands.shape[0]):
        floor = 0.0
        if stage_floor > 0.0:
            floor = stage_floor * _steps_at_least(_dist(x0, plan_dims, cands[i]), reach_tol, step_reach)
        bound[i] = values[i] + floor * (1.0 - 1e-9)


@njit(cache=_CACHE)
def _lookahead_into(x0, z_d, aux, cands, values, prune, system, cost, cons, ev, look, order, bound, score, steps, x,
                    xn, u):  # fmt: skip
    """The rollouts of :func:`_lookahead`, written into ``score`` and ``steps`` (x, xn, u: scratch)."""
    x0, z_d, aux, cands, values = borrowed(x0), borrowed(z_d), borrowed(aux), borrowed(cands), borrowed(values)
    plan_dims, q, r = borrowed(system.plan_dims), borrowed(cost.q), borrowed(cost.r)
    order, bound = borrowed(order), borrowed(bound)
    hits = Constraints(borrowed(cons.centers), borrowed(cons.radii), borrowed(cons.cdims), borrowed(cons.bdim),
                       borrowed(cons.blo), borrowed(cons.bhi))  # fmt: skip
    score, steps, x, xn, u = borrowed(score), borrowed(steps), borrowed(x), borrowed(xn), borrowed(u)
    dt, reach_tol, max_steps = system.dt, ev.reach_tol, look.max_steps
    stage_floor, step_reach = look.stage_floor, look.step_reach
    n = x.shape[0]
    best = np.inf
    for i in order:
        z = cands[i]
        if _dist(x0, plan_dims, z) <= reach_tol and _dist_z(z, z_d) > reach_tol:
            continue  # already here and not the command: not a state-to-reach
        if prune and bound[i] > best:
            continue  # its score is at least its bound > best: it can neither win nor tie
        for a in range(n):
            x[a] = x0[a]
        total = 0.0
        done = False
        for step in range(1, max_steps + 1):
            id_step(x, z, aux, u, xn)
            total += stage(x, u, z_d, q, r, dt)
            steps[i] = step
            finite = True
            for a in range(n):
                if not np.isfinite(xn[a]):
                    finite = False
            if not finite or _segment_hits(x, xn, hits):
                break
            for a in range(n):
                x[a] = xn[a]
            gap = _dist(x, plan_dims, z)
            if gap <= reach_tol:
                done = True
                break
            if prune:
                rest = 0.0
                if stage_floor > 0.0:  # at least one more step, each costing at least stage_floor
                    rest = stage_floor * _steps_at_least(gap, reach_tol, step_reach) * (1.0 - 1e-9)
                if total + values[i] + rest > best:
                    break
        if done:
            score[i] = total + values[i]
            if score[i] < best:
                best = score[i]


@njit(cache=_CACHE)
def _pcp_values(z_ref, z_d, aux, line, initial, system, cost, cons, ev):
    """:func:`pcp_value_kernel` on the named structures: eq. 15 over the PCP nodes; returns (points, V, sweeps, converged)."""
    kn = line.v_nodes.shape[0]
    kd = z_ref.shape[0]
    points = np.empty((kn, kd))
    value = initial.copy()
    sweeps, converged = _pcp_values_into(
        z_ref, z_d, aux, line, system, cost, cons, ev, points, value, np.empty(kd), np.empty(kn),
        np.zeros(kn, np.int64), np.zeros(kn), np.zeros(kn, np.int64), np.empty(kn), np.empty(system.n),
        np.empty(system.n), np.empty(system.m))  # fmt: skip
    return points, value, sweeps, converged


@njit(cache=_CACHE)
def _pcp_values_into(z_ref, z_d, aux, line, system, cost, cons, ev, points, value, axis, node_cost, j0, w1, status,
                     new, x, xn, u):  # fmt: skip
    """The body of :func:`_pcp_values`: fills ``points`` and iterates ``value`` in place; returns (sweeps, converged).

    ``status`` per node: 0 live, 1 next at target, 2 next bad, 3 pinned 0, 4 pinned penalty.
    """
    z_ref, z_d, aux, v_nodes = borrowed(z_ref), borrowed(z_d), borrowed(aux), borrowed(line.v_nodes)
    plan_dims, q, r = borrowed(system.plan_dims), borrowed(cost.q), borrowed(cost.r)
    hits = Constraints(borrowed(cons.centers), borrowed(cons.radii), borrowed(cons.cdims), borrowed(cons.bdim),
                       borrowed(cons.blo), borrowed(cons.bhi))  # fmt: skip
    points, value = borrowed(points), borrowed(value)
    axis, node_cost, j0, w1, status = borrowed(axis), borrowed(node_cost), borrowed(j0), borrowed(w1), borrowed(status)
    new, x, xn, u = borrowed(new), borrowed(x), borrowed(xn), borrowed(u)
    v_max, dt = line.v_max, system.dt
    tol, max_sweeps, penalty, reach_tol = ev.tol, ev.max_sweeps, ev.penalty, ev.reach_tol
    kn = v_nodes.shape[0]
    kd = z_ref.shape[0]
    for a in range(kd):
        axis[a] = z_d[a] - z_ref[a]
    for a in range(kd):
        if HAS_ANGLES and ANGLE_PLAN[a]:
            axis[a] = _wrap(axis[a])  # the short way round
    length2 = 0.0
    for a in range(kd):
        length2 += axis[a] * axis[a]
    h = v_max / (kn - 1)
    for i in range(kn):
        for a in range(kd):
            points[i, a] = z_ref[a] + v_nodes[i] * axis[a]
            if HAS_ANGLES and ANGLE_PLAN[a]:
                points[i, a] = _wrap(points[i, a])
        node_state(points[i], z_d, aux, x)
        id_step(x, z_d, aux, u, xn)
        node_cost[i] = stage(x, u, z_d, q, r, dt)
        vn = 0.0
        for a in range(kd):
            if HAS_ANGLES and ANGLE_PLAN[a]:  # unwrapped along the line, as seen from this node's point (pcp.pcp_parameter)
                along = v_nodes[i] * axis[a]
                vn += (along + _wrap(xn[plan_dims[a]] - (z_ref[a] + along))) * axis[a]
            else:
                vn += (xn[plan_dims[a]] - z_ref[a]) * axis[a]
        vn /= length2
        at_target = _dist_z(points[i], z_d) <= reach_tol
        outside = vn < -1e-9 * h or vn > v_max + 1e-9 * h
        if at_target:
            status[i] = 3
        elif _point_hits(x, hits):
            status[i] = 4
        elif outside or _segment_hits(x, xn, hits):
            status[i] = 2
        elif _dist(xn, plan_dims, z_d) <= reach_tol:
            status[i] = 1
        else:
            pos = vn / h
            b = min(max(int(np.floor(pos)), 0), kn - 2)
            j0[i] = b
            w1[i] = min(max(pos - b, 0.0), 1.0)
    for i in range(kn):
        if status[i] == 3:
            value[i] = 0.0
        elif status[i] == 4:
            value[i] = penalty
    sweeps = 0
    converged = False
    for sweep in range(1, max_sweeps + 1):
        sweeps = sweep
        delta = 0.0
        for i in range(kn):
            s = status[i]
            if s == 0:
                val = node_cost[i] + (1.0 - w1[i]) * value[j0[i]] + w1[i] * value[j0[i] + 1]
            elif s == 1:
                val = node_cost[i]
            elif s == 2:
                val = node_cost[i] + penalty
            elif s == 3:
                val = 0.0
            else:
                val = penalty
            new[i] = min(val, penalty)
            delta = max(delta, abs(new[i] - value[i]))
        for i in range(kn):
            value[i] = new[i]
        if delta < tol:
            converged = True
            break
    return sweeps, converged


@njit(cache=_CACHE)
def _choose(score):
    """Index of the smallest finite score (first on ties), -1 if none is finite."""
    best = -1
    top = np.inf
    for i in range(score.shape[0]):
        if score[i] < top:
            top = score[i]
            best = i
    return best


@njit(cache=_CACHE)
def _may_prune(look, value):
    """Whether the lookahead may prune: the setting allows it and V >= 0 at every candidate (no NaN)."""
    if not look.prune:
        return False
    for i in range(value.shape[0]):
        if not (value[i] >= 0.0):
            return False
    return True


@njit(cache=_CACHE)
def _vmc_plan(x, z_d, z_ref, theta, line, initial, system, cost, cons, ev, look):
    """One ID-VMC-VI planning step (eq. 11-18) in one call.

    Arguments as :func:`vmc_plan`'s, the structures named.

    Returns
    -------
    u : (m,) control toward the chosen PCP point (meaningless when ``best == -1``)
    best : int, chosen PCP node; -1 if no candidate was feasible; -2 if the VMC line is degenerate
        (its length is at most ``DEGENERATE_LENGTH``), when ``u`` is the ID control toward ``z_d``
    target : (k,) the chosen point (a copy; ``z_d`` when degenerate)
    value : (K,) V over the PCP nodes (``initial`` when degenerate); sweeps : int; converged : bool
    steps : int, l of the choice (1 when degenerate)
    """
    aux = make_aux(theta, system.consts)
    u = np.zeros(system.m)
    xn = np.empty(system.n)
    length2 = 0.0
    for a in range(z_ref.shape[0]):
        d = z_d[a] - z_ref[a]
        if HAS_ANGLES and ANGLE_PLAN[a]:
            d = _wrap(d)
        length2 += d * d
    if length2 <= DEGENERATE_LENGTH * DEGENERATE_LENGTH:
        id_step(x, z_d, aux, u, xn)
        return u, -2, z_d.copy(), initial.copy(), 0, True, 1
    points, value, sweeps, converged = _pcp_values(z_ref, z_d, aux, line, initial, system, cost, cons, ev)
    score, steps = _lookahead(x, z_d, aux, points, value, _may_prune(look, value), system, cost, cons, ev,
                                    look)  # fmt: skip
    best = _choose(score)
    chosen_steps = 0
    target = np.full(z_ref.shape[0], np.nan)
    if best >= 0:
        target[:] = points[best]
        id_step(x, target, aux, u, xn)
        chosen_steps = steps[best]
    return u, best, target, value, sweeps, converged, chosen_steps


@njit(cache=_CACHE)
def _id_vi_nodes_into(z_d, aux, grid, system, cost, cons, ev, cell0, frac, base, live, pin_zero, pin_pen, x, xn, u,
                      zn):  # fmt: skip
    """The per-node part of :func:`_id_vi_values`: the policy's next state, cell, weights and flags of every node."""
    z_d, aux = borrowed(z_d), borrowed(aux)
    nodes, lower, upper = borrowed(grid.nodes), borrowed(grid.lower), borrowed(grid.upper)
    spacing, counts, strides = borrowed(grid.spacing), borrowed(grid.counts), borrowed(grid.strides)
    plan_dims, q, r = borrowed(system.plan_dims), borrowed(cost.q), borrowed(cost.r)
    hits = Constraints(borrowed(cons.centers), borrowed(cons.radii), borrowed(cons.cdims), borrowed(cons.bdim),
                       borrowed(cons.blo), borrowed(cons.bhi))  # fmt: skip
    cell0, frac = borrowed(cell0), borrowed(frac)
    base, live, pin_zero, pin_pen = borrowed(base), borrowed(live), borrowed(pin_zero), borrowed(pin_pen)
    x, xn, u, zn = borrowed(x), borrowed(xn), borrowed(u), borrowed(zn)
    dt, penalty, reach_tol = system.dt, ev.penalty, ev.reach_tol
    kn, kd = nodes.shape
    for i in range(kn):
        node_state(nodes[i], z_d, aux, x)
        id_step(x, z_d, aux, u, xn)
        cost_i = stage(x, u, z_d, q, r, dt)
        for a in range(kd):
            zn[a] = xn[plan_dims[a]]
            if _periodic_axis(a, lower, upper):  # Grid.wrap
                zn[a] = lower[a] + np.mod(zn[a] - lower[a], 2.0 * np.pi)
        terminal = _dist_z(zn, z_d) <= reach_tol
        node_bad = _point_hits(x, hits)
        step_bad = _segment_hits(x, xn, hits)
        inside = True
        flat = 0
        for a in range(kd):
            slack = 1e-9 * spacing[a]
            if not (zn[a] >= lower[a] - slack and zn[a] <= upper[a] + slack):
                inside = False
            pos = (zn[a] - lower[a]) / spacing[a]
            b = np.floor(pos)
            if not (b >= 0.0):  # also NaN
                b = 0.0
            if b > counts[a] - 2:
                b = counts[a] - 2
            cell = int(b)
            frac[i, a] = min(max(pos - cell, 0.0), 1.0)
            flat += cell * strides[a]
        cell0[i] = flat
        at_target = _dist_z(nodes[i], z_d) <= reach_tol
        next_terminal = terminal and not step_bad
        next_bad = (not inside) or step_bad
        pin_zero[i] = at_target
        pin_pen[i] = node_bad and not at_target
        live[i] = not (next_terminal or next_bad or pin_zero[i] or pin_pen[i])
        base[i] = cost_i + (penalty if next_bad else 0.0)


@njit(cache=_CACHE)
def _id_vi_values(z_d, aux, grid, initial, system, cost, cons, ev):
    """Policy evaluation of eq. 8 at the nodes of ``grid``; returns (V (K,), sweeps, converged).

    ``initial`` (K,) is the first V; the named structures as in :func:`_lookahead`. The stencil,
    flags and stopping rule are those of :func:`vmcdp_cli.planning.common.id_policy_step`,
    :meth:`vmcdp_cli.model.grid.Grid.stencil` and :func:`vmcdp_cli.planning.common.evaluate_policy`; the
    corner order and the summation order are the same, so the values agree to round-off.
    """
    kn, kd = grid.nodes.shape
    strides = grid.strides
    tol, max_sweeps, penalty = ev.tol, ev.max_sweeps, ev.penalty
    s_count = 1 << kd
    offset = np.zeros(s_count, np.int64)  # flat offset of each cell corner, in Grid.stencil's order
    for c in range(s_count):
        for a in range(kd):
            offset[c] += ((c >> (kd - 1 - a)) & 1) * strides[a]
    cell0 = np.empty(kn, np.int64)  # flat index of the cell's first corner
    frac = np.empty((kn, kd))
    base = np.empty(kn)
    live = np.empty(kn, np.bool_)
    pin_zero = np.empty(kn, np.bool_)
    pin_pen = np.empty(kn, np.bool_)
    _id_vi_nodes_into(z_d, aux, grid, system, cost, cons, ev, cell0, frac, base, live, pin_zero, pin_pen,
                      np.empty(system.n), np.empty(system.n), np.empty(system.m), np.empty(kd))  # fmt: skip
    value = initial.copy()
    for i in range(kn):
        if pin_zero[i]:
            value[i] = 0.0
        if pin_pen[i]:
            value[i] = penalty
    # The policy is fixed during evaluation, so each live node's corner indices and weights are
    # computed once per planning step (the weights multiplied in Grid.stencil's axis order, so
    # every sweep sums exactly the products the numpy reference sums).
    n_live = 0
    for i in range(kn):
        if live[i]:
            n_live += 1
    row_of = np.full(kn, -1, np.int64)
    corner = np.empty((n_live, s_count), np.int64)
    weight = np.empty((n_live, s_count))
    j = 0
    for i in range(kn):
        if live[i]:
            row_of[i] = j
            for c in range(s_count):
                w = 1.0
                for a in range(kd):
                    w *= frac[i, a] if (c >> (kd - 1 - a)) & 1 else 1.0 - frac[i, a]
                weight[j, c] = w
                corner[j, c] = cell0[i] + offset[c]
            j += 1
    new = np.empty(kn)
    sweeps = 0
    converged = False
    for sweep in range(1, max_sweeps + 1):
        sweeps = sweep
        delta = 0.0
        for i in range(kn):
            acc = 0.0
            j = row_of[i]
            if j >= 0:
                for c in range(s_count):
                    acc += weight[j, c] * value[corner[j, c]]
            val = min(base[i] + acc, penalty)
            if pin_zero[i]:
                val = 0.0
            if pin_pen[i]:
                val = penalty
            new[i] = val
            d = abs(val - value[i])
            if d > delta or d != d:
                delta = d if d == d else np.inf
        for i in range(kn):
            value[i] = new[i]
        if delta < tol:
            converged = True
            break
    return value, sweeps, converged


@njit(cache=_CACHE)
def _id_vi_plan(x, z_d, theta, grid, initial, command_candidate, system, cost, cons, ev, look):
    """One ID-VI planning step (eq. 8-10) in one call; same returns as :func:`vmc_plan` (no points).

    ``x`` (n,), ``z_d`` (k,), ``theta`` (p,), ``initial`` (K,) over ``grid.nodes``; the named structures
    as in :func:`_lookahead`. With ``command_candidate`` the command ``z_d`` (V = 0) is scored
    after the nodes and wins only when strictly better (the numpy reference appends it last and
    takes the first minimum); ``best == K`` then stands for it.
    """
    aux = make_aux(theta, system.consts)
    nodes = grid.nodes
    value, sweeps, converged = _id_vi_values(z_d, aux, grid, initial, system, cost, cons, ev)
    score, steps = _lookahead(x, z_d, aux, nodes, value, _may_prune(look, value), system, cost, cons, ev,
                                    look)  # fmt: skip
    best = _choose(score)
    u = np.zeros(system.m)
    chosen_steps = 0
    xn = np.empty(system.n)
    if command_candidate:
        cmd = np.empty((1, z_d.shape[0]))
        cmd[0] = z_d
        score_c, steps_c = _lookahead(x, z_d, aux, cmd, np.zeros(1), False, system, cost, cons, ev, look)
        if score_c[0] < (score[best] if best >= 0 else np.inf):
            id_step(x, z_d, aux, u, xn)
            return u, nodes.shape[0], value, sweeps, converged, steps_c[0]
    if best >= 0:
        id_step(x, nodes[best], aux, u, xn)
        chosen_steps = steps[best]
    return u, best, value, sweeps, converged, chosen_steps


# Entry points called from Python. numba dispatches a plain tuple about three times faster than a named
# one (about 0.5 us per structure per call, which was half of an Example 1 ID-VMC-VI step), so these take
# each structure of kernel_args as the plain tuple of its fields (``tuple(structure)``, the order of its
# class) and name it here, once per call; the kernels above take the named structures.


@njit(cache=_CACHE)
def lookahead_kernel(x0, z_d, aux, cands, values, prune, system, cost, cons, ev, look):
    """Eq. 9 / 16 rollouts, one candidate at a time; returns (score (K,), steps (K,)).

    ``cands`` (K, k) and ``values`` (K,) are the candidates and their V; ``system``, ``cost``,
    ``cons``, ``ev`` and ``look`` are the fields of a ``KernelSystem``, ``StageCost``, ``Constraints``,
    ``Evaluation`` and ``Lookahead`` (``ev.reach_tol``, ``look.max_steps`` and the pruning bound are
    read). Same rules as :func:`vmcdp_cli.planning.common.lookahead`. With ``prune`` (this call's
    choice: ``look.prune`` and V >= 0) a candidate is skipped, or its rollout abandoned (+inf), once a
    lower bound of its score exceeds the best finished score: cost so far + V + ``look.stage_floor`` x
    the fewest steps still needed (:func:`_steps_at_least`). ``stage_floor`` is a lower bound of every
    stage cost (T for the minimum-time cost, 0 otherwise) and ``look.step_reach`` one of the planning
    displacement of a step (:meth:`vmcdp_cli.model.systems.base.ControlAffineSystem.max_plan_step`).
    Such a candidate can neither win nor tie, so the winner is the exhaustive scan's.
    """
    return _lookahead(x0, z_d, aux, cands, values, prune, KernelSystem(*system), StageCost(*cost),
                      Constraints(*cons), Evaluation(*ev), Lookahead(*look))  # fmt: skip


@njit(cache=_CACHE)
def pcp_value_kernel(z_ref, z_d, aux, line, initial, system, cost, cons, ev):
    """Eq. 15 over the PCP nodes of ``line`` (a ``PcpLine``'s fields); returns (points (K, k), V (K,), sweeps, converged).

    ``initial`` (K,) is the first V; the other structures as in :func:`lookahead_kernel`.
    """
    return _pcp_values(z_ref, z_d, aux, PcpLine(*line), initial, KernelSystem(*system), StageCost(*cost),
                       Constraints(*cons), Evaluation(*ev))  # fmt: skip


@njit(cache=_CACHE)
def vmc_plan(x, z_d, z_ref, theta, line, initial, system, cost, cons, ev, look):
    """One ID-VMC-VI planning step (eq. 11-18) in one call: :func:`_vmc_plan` on the named structures.

    ``x`` (n,) the state, ``z_d`` (k,) the command, ``z_ref`` (k,) the reference state, ``theta`` (p,)
    the estimate, ``line`` a ``PcpLine``'s fields, ``initial`` (K,) the first V; the other structures
    as in :func:`lookahead_kernel`. Returns those of :func:`_vmc_plan`.
    """
    return _vmc_plan(x, z_d, z_ref, theta, PcpLine(*line), initial, KernelSystem(*system), StageCost(*cost),
                     Constraints(*cons), Evaluation(*ev), Lookahead(*look))  # fmt: skip


@njit(cache=_CACHE)
def id_vi_values(z_d, aux, grid, initial, system, cost, cons, ev):
    """Policy evaluation of eq. 8 at the nodes of ``grid`` (a ``StateGrid``'s fields); returns (V (K,), sweeps, converged).

    :func:`_id_vi_values` on the named structures (the others as in :func:`lookahead_kernel`).
    """
    return _id_vi_values(z_d, aux, StateGrid(*grid), initial, KernelSystem(*system), StageCost(*cost),
                         Constraints(*cons), Evaluation(*ev))  # fmt: skip


@njit(cache=_CACHE)
def id_vi_plan(x, z_d, theta, grid, initial, command_candidate, system, cost, cons, ev, look):
    """One ID-VI planning step (eq. 8-10) in one call: :func:`_id_vi_plan` on the named structures.

    ``grid`` is a ``StateGrid``'s fields, the others as in :func:`vmc_plan`; returns those of
    :func:`_id_vi_plan`.
    """
    return _id_vi_plan(x, z_d, theta, StateGrid(*grid), initial, command_candidate, KernelSystem(*system),
                       StageCost(*cost), Constraints(*cons), Evaluation(*ev), Lookahead(*look))  # fmt: skip
