"""Exact branch and bound over the action lattice for the VI Bellman minimum (eq. 4).

For one state ``x_i`` the Bellman minimum is

    min_a  T (l_x(x_i) + l_u(u_a)) + V(F_i + G_i u_a)

over the ``A = prod(D_c)`` actions of the lattice. The exhaustive kernels in
:mod:`.vi_exhaustive` evaluate every action. Here the lattice is split recursively
into axis-aligned blocks (an action tree, :func:`.action_tree.build_action_tree`) and a
block is only opened when a lower bound of its best total can still beat the
best total found so far:

* control part: the smallest ``l_u`` over the block's actions (precomputed per
  block, so any control cost works, not only separable quadratics);
* future part: the next states of a block lie in the box
  ``F_i + G_i [u_lo, u_hi]`` (interval arithmetic, ``G_i`` constant for the
  state). Multilinear interpolation is a convex combination of the corners of
  the cell holding the point, so on that box it is bounded below by the
  smallest node value of the cells the box touches: a range minimum over V,
  answered from a sparse table (:func:`.range_min.build_range_min`, rebuilt once per
  sweep, ``(1 + floor(log2 min D)) * D^n`` entries). A box that sticks out of
  the grid also admits ``penalty``; one that comes within ``reach_tol`` of the
  target admits 0 (the target rule).

Blocks are opened best bound first from a binary heap; the search stops when
the smallest open bound exceeds the best total by more than a round-off
margin (``1e-12 (1 + |best|)``), so the minimum is the exhaustive scan's and
exact ties are still visited: among equal totals the smallest action index
wins, as in the exhaustive general kernel. The previous sweep's argmin of a
state (``hint``) is evaluated first, which gives a tight incumbent at once.

Nothing of size state x action is held: per thread the heap holds at most one
entry per tree node.

Compilation: :func:`vi_min_over_actions_bnb` is a thin ``prange`` over chunks of
rows calling the serial worker :func:`_bnb_rows`, which holds the search with
its helpers inlined. A prange body is outlined and compiled a second time by
numba's parfor lowering; with the whole search in it a cold compile took
minutes, with the worker it takes seconds for the same speed (see
:data:`_IR_SIMPLIFY_ONLY`). Besides the rows' own arrays the kernel takes the named structures of
:mod:`vmcdp_cli.planning.kernels.kernel_args` (``ActionSet``, ``SharedG``, ``ValueGrid``, ``Bellman``,
``Constraints``) and the :class:`~.action_tree.ActionTree`; the worker reads their fields into locals
once per call, so its search is the same code as with positional arrays. The planner passes every
array in one type (``kernel_args.kernel_array``), so one specialisation serves every call.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numba.core.cpu_options import ParallelOptions

from vmcdp_cli.planning.kernels.range_min import range_min
from vmcdp_cli.planning.kernels.vi_exhaustive import _interp, _interp3


@njit(cache=True, inline="always")
def _total(value, drift, g, gi, i, actions, a, state_cost, control_cost, lower, spacing, nodes, strides,
           z_d, tol2, penalty, dt, y, base, frac):  # fmt: skip
    """``T (l_x + l_u) + V(next)`` of one (state, action) pair, the exhaustive kernels' arithmetic."""
    n = drift.shape[1]
    m = actions.shape[1]
    dist2 = 0.0
    for r in range(n):
        acc = drift[i, r]
        for c in range(m):
            acc += g[gi, r, c] * actions[a, c]
        y[r] = acc
        diff = acc - z_d[r]
        dist2 += diff * diff
    if dist2 <= tol2:
        future = 0.0
    elif n == 3:
        future = _interp3(value, y[0], y[1], y[2], lower, spacing, nodes, strides, penalty)
    else:
        future = _interp(value, y, lower, spacing, nodes, strides, penalty, base, frac)
    return dt * (state_cost[i] + control_cost[a]) + future


@njit(cache=True, inline="always")
def _total_shared(value, drift, i, displacement, a, state_cost, control_cost, lower, spacing, nodes, strides,
                  z_d, tol2, penalty, dt, y, base, frac):  # fmt: skip
    """:func:`_total` for a G shared by all states, with ``displacement[a] = G u_a`` precomputed."""
    n = drift.shape[1]
    if n == 3:
        y0 = drift[i, 0] + displacement[a, 0]
        y1 = drift[i, 1] + displacement[a, 1]
        y2 = drift[i, 2] + displacement[a, 2]
        if (y0 - z_d[0]) ** 2 + (y1 - z_d[1]) ** 2 + (y2 - z_d[2]) ** 2 <= tol2:
            future = 0.0
        else:
            future = _interp3(value, y0, y1, y2, lower, spacing, nodes, strides, penalty)
    else:
        dist2 = 0.0
        for r in range(n):
            y[r] = drift[i, r] + displacement[a, r]
            dist2 += (y[r] - z_d[r]) ** 2
        if dist2 <= tol2:
            future = 0.0
        else:
            future = _interp(value, y, lower, spacing, nodes, strides, penalty, base, frac)
    return dt * (state_cost[i] + control_cost[a]) + future


@njit(cache=True, inline="always")
def _segment_crosses(x_rows, i, y, centers, radii, cdims, bdim, blo, bhi):
    """Whether the step from ``x_rows[i]`` to ``y`` crosses a state constraint.

    The arithmetic of :meth:`vmcdp_cli.model.constraints.CircleObstacle.segment_clearance` (closest point of
    the segment to each centre, ``hypot`` minus the radius, negative inside) and of
    :meth:`~vmcdp_cli.model.constraints.StateBox.segment_violated` (a box is convex: a segment leaves it iff
    an end does), so the compiled search excludes exactly the successors the numpy path penalises.
    """
    for c in range(radii.shape[0]):
        ax = x_rows[i, cdims[c, 0]]
        ay = x_rows[i, cdims[c, 1]]
        dx = y[cdims[c, 0]] - ax
        dy = y[cdims[c, 1]] - ay
        cx = centers[c, 0]
        cy = centers[c, 1]
        den = dx * dx + dy * dy
        t = 0.0
        if den > 0:
            t = ((cx - ax) * dx + (cy - ay) * dy) / den
            t = min(max(t, 0.0), 1.0)
        if np.hypot(ax + t * dx - cx, ay + t * dy - cy) - radii[c] < 0.0:
            return True
    for b in range(bdim.shape[0]):
        va = x_rows[i, bdim[b]]
        vb = y[bdim[b]]
        if va < blo[b] or va > bhi[b] or vb < blo[b] or vb > bhi[b]:
            return True
    return False


@njit(cache=True, inline="always")
def _total_constrained(value, drift, g, gi, i, actions, a, shared, displacement, state_cost, control_cost, lower,
                       spacing, nodes, strides, z_d, tol2, penalty, dt, y, base, frac, x_rows, centers, radii, cdims,
                       bdim, blo, bhi):  # fmt: skip
    """:func:`_total` with state constraints: a step that crosses one contributes ``penalty``.

    The order of the rules is the numpy path's: interpolation (``penalty`` off the grid), then the
    target rule (0 within ``reach_tol``), then the constraint (``penalty``, whatever the other two gave).
    """
    n = drift.shape[1]
    m = actions.shape[1]
    dist2 = 0.0
    for r in range(n):
        if shared:
            acc = drift[i, r] + displacement[a, r]
        else:
            acc = drift[i, r]
            for c in range(m):
                acc += g[gi, r, c] * actions[a, c]
        y[r] = acc
        diff = acc - z_d[r]
        dist2 += diff * diff
    if _segment_crosses(x_rows, i, y, centers, radii, cdims, bdim, blo, bhi):
        future = penalty
    elif dist2 <= tol2:
        future = 0.0
    else:
        future = _interp(value, y, lower, spacing, nodes, strides, penalty, base, frac)
    return dt * (state_cost[i] + control_cost[a]) + future


@njit(cache=True, inline="always")
def _future_bound(table, drift, g, gi, i, u_center, u_half, shared, block_centre, block_half, b, lower, spacing,
                  nodes, strides, z_d, tol2, penalty, lo, hi, count, digit):  # fmt: skip
    """Lower bound of V over the next states of action block ``b`` from state ``i``.

    With ``shared`` the block's box ``G [u_lo, u_hi]`` is ``block_centre[b] +- block_half[b]``
    (precomputed, round-off margin included); otherwise it is formed from ``g[gi]``.
    """
    n = drift.shape[1]
    m = u_center.shape[1]
    dist2 = 0.0
    inside = True
    sticks_out = False
    for r in range(n):
        if shared:
            centre = drift[i, r] + block_centre[b, r]
            half = block_half[b, r]
        else:
            centre = drift[i, r]
            half = 0.0
            for c in range(m):
                gv = g[gi, r, c]
                centre += gv * u_center[b, c]
                half += abs(gv) * u_half[b, c]
            half += 1e-12 * (abs(centre) + half) + 1e-300  # covers the round-off of the pointwise sums
        y_lo = centre - half
        y_hi = centre + half
        if z_d[r] < y_lo:
            dist2 += (y_lo - z_d[r]) ** 2
        elif z_d[r] > y_hi:
            dist2 += (z_d[r] - y_hi) ** 2
        p_lo = (y_lo - lower[r]) / spacing[r]
        p_hi = (y_hi - lower[r]) / spacing[r]
        top = nodes[r] - 1
        if p_hi < -1e-9 or p_lo > top + 1e-9:
            inside = False
        if p_lo < -1e-9 or p_hi > top + 1e-9:
            sticks_out = True
        if inside:
            lo[r] = max(0, int(np.floor(max(p_lo, -1.0))))
            hi[r] = min(top, int(np.ceil(min(p_hi, top + 1.0))))
    bound = np.inf
    if sticks_out:
        bound = penalty
    if inside:
        v = range_min(table, lo, hi, strides, count, digit)
        if v < bound:
            bound = v
    if dist2 <= tol2 * (1.0 + 1e-9) and bound > 0.0:
        bound = 0.0
    return bound


@njit(cache=True, inline="always")
def _future_bound3(table, f0, f1, f2, block_centre, block_half, b, lower, inv_spacing, nodes, strides, z_d, tol2,
                   penalty, lo, hi, count, digit):  # fmt: skip
    """:func:`_future_bound` for n = 3 and a shared G, unrolled (positions by multiplying by 1 / spacing,
    whose round-off the box margin covers)."""
    dist2 = 0.0
    inside = True
    sticks_out = False
    for r in range(3):
        centre = (f0 if r == 0 else (f1 if r == 1 else f2)) + block_centre[b, r]
        half = block_half[b, r]
        y_lo = centre - half
        y_hi = centre + half
        z = z_d[r]
        if z < y_lo:
            dist2 += (y_lo - z) * (y_lo - z)
        elif z > y_hi:
            dist2 += (z - y_hi) * (z - y_hi)
        p_lo = (y_lo - lower[r]) * inv_spacing[r]
        p_hi = (y_hi - lower[r]) * inv_spacing[r]
        top = nodes[r] - 1
        if p_hi < -1e-9 or p_lo > top + 1e-9:
            inside = False
            break
        if p_lo < -1e-9 or p_hi > top + 1e-9:
            sticks_out = True
        lo[r] = max(0, int(np.floor(max(p_lo, -1.0))))
        hi[r] = min(top, int(np.ceil(min(p_hi, top + 1.0))))
    if not inside:
        bound = penalty
        for r in range(3):  # the target rule still applies to a box off the grid
            centre = (f0 if r == 0 else (f1 if r == 1 else f2)) + block_centre[b, r]
            half = block_half[b, r]
            z = z_d[r]
            if r == 0:
                dist2 = 0.0
            if z < centre - half:
                dist2 += (centre - half - z) ** 2
            elif z > centre + half:
                dist2 += (z - centre - half) ** 2
        if dist2 <= tol2 * (1.0 + 1e-9) and bound > 0.0:
            bound = 0.0
        return bound
    bound = range_min(table, lo, hi, strides, count, digit)
    if sticks_out and penalty < bound:
        bound = penalty
    if dist2 <= tol2 * (1.0 + 1e-9) and bound > 0.0:
        bound = 0.0
    return bound


#: numba's parallel pipeline with every parallel transformation off. :func:`_bnb_rows` holds no
#: parallel loop (the caller runs it once per chunk of rows, from a prange), but this pipeline's IR
#: simplification (copy propagation over the inlined helpers' array arguments) leaves about a third
#: of the reference-count calls of the serial pipeline, and the search runs ~1.35x faster for it
#: (one 41^3 x 41^3 Example 1 sweep). Nothing in it may become a parfor: no array expressions.
_IR_SIMPLIFY_ONLY = ParallelOptions({
    "comprehension": False, "reduction": False, "inplace_binop": False, "setitem": False, "numpy": False,
    "stencil": False, "fusion": False, "prange": False,
})  # fmt: skip

#: The warning numba gives for :data:`_IR_SIMPLIFY_ONLY` (no parallel loop was made, as intended).
NO_PARALLEL_LOOP_WARNING = "\nThe keyword argument 'parallel=True' was specified but no transformation"


@njit(cache=True, error_model="numpy", parallel=_IR_SIMPLIFY_ONLY)
def _bnb_rows(start, stop, value, table, drift, g, state_cost, x_rows, hint, acts, tree, shared, grid, bell, cons,
              best, best_action, pairs, bounds):  # fmt: skip
    """Rows ``start .. stop - 1`` of :func:`vi_min_over_actions_bnb`, serially, into its output arrays.

    The parallel kernel is a thin loop over chunks of rows that calls this worker: parfor lowering
    (which outlines and compiles a prange body a second time) then handles a few lines instead of
    the whole search, which keeps the cold compile short. ``error_model="numpy"`` is what a parfor
    body gets, so the arithmetic is the one the search had inside the prange.
    """
    actions, control_cost = acts.actions, acts.control_cost
    tree_lo, tree_hi, u_center, u_half, cost_min = tree.lo, tree.hi, tree.u_center, tree.u_half, tree.cost_min
    child_start, child_count, action_strides = tree.child_start, tree.child_count, tree.action_strides
    displacement, block_centre, block_half = shared.displacement, shared.block_centre, shared.block_half
    lower, spacing, nodes, strides = grid.lower, grid.spacing, grid.counts, grid.strides
    z_d, penalty, dt = bell.z_d, bell.penalty, bell.dt
    tol2 = bell.reach_tol * bell.reach_tol
    centers, radii, cdims, bdim, blo, bhi = cons.centers, cons.radii, cons.cdims, cons.bdim, cons.blo, cons.bhi
    inv_spacing = np.empty(spacing.shape[0])
    for r in range(spacing.shape[0]):  # a loop, not an array expression: nothing here may become a parfor
        inv_spacing[r] = 1.0 / spacing[r]
    n = drift.shape[1]
    m = actions.shape[1]
    n_blocks = cost_min.shape[0]
    shared_g = g.shape[0] == 1
    constrained = radii.shape[0] + bdim.shape[0] > 0
    fast3 = shared_g and n == 3 and m == 3 and not constrained
    heap_key = np.empty(n_blocks)
    heap_block = np.empty(n_blocks, np.int64)
    y = np.empty(n)
    base = np.empty(n, np.int64)
    frac = np.empty(n)
    lo = np.empty(n, np.int64)
    hi = np.empty(n, np.int64)
    count = np.empty(n, np.int64)
    digit = np.empty(n, np.int64)
    a_idx = np.empty(m, np.int64)
    for i in range(start, stop):
        gi = 0 if shared_g else i
        f0 = drift[i, 0]
        f1 = drift[i, 1] if n > 1 else 0.0
        f2 = drift[i, 2] if n > 2 else 0.0
        top = np.inf
        arg = -1
        visited = 0
        bounded = 0
        h = hint[i]
        if h >= 0 and constrained:
            top = _total_constrained(value, drift, g, gi, i, actions, h, shared_g, displacement, state_cost,
                                     control_cost, lower, spacing, nodes, strides, z_d, tol2, penalty, dt, y, base,
                                     frac, x_rows, centers, radii, cdims, bdim, blo, bhi)  # fmt: skip
        elif h >= 0 and shared_g:
            top = _total_shared(value, drift, i, displacement, h, state_cost, control_cost, lower, spacing,
                                nodes, strides, z_d, tol2, penalty, dt, y, base, frac)  # fmt: skip
        elif h >= 0:
            top = _total(value, drift, g, gi, i, actions, h, state_cost, control_cost, lower, spacing, nodes,
                         strides, z_d, tol2, penalty, dt, y, base, frac)  # fmt: skip
        if h >= 0:
            arg = h
            visited += 1
        fixed = dt * state_cost[i]
        heap_key[0] = fixed + dt * cost_min[0]
        heap_block[0] = 0
        size = 1
        while size > 0:
            key = heap_key[0]
            b = heap_block[0]
            if key > top + 1e-12 * (1.0 + abs(top)):
                break
            # pop the root of the heap
            size -= 1
            if size > 0:
                last_key = heap_key[size]
                last_block = heap_block[size]
                p = 0
                while True:
                    c1 = 2 * p + 1
                    if c1 >= size:
                        break
                    if c1 + 1 < size and heap_key[c1 + 1] < heap_key[c1]:
                        c1 += 1
                    if heap_key[c1] >= last_key:
                        break
                    heap_key[p] = heap_key[c1]
                    heap_block[p] = heap_block[c1]
                    p = c1
                heap_key[p] = last_key
                heap_block[p] = last_block
            if child_count[b] == 0 and fast3:
                # Example 1's case (n = m = 3, shared G) unrolled; the same arithmetic as _total_shared
                s_i = state_cost[i]
                for j0 in range(tree_lo[b, 0], tree_hi[b, 0] + 1):
                    for j1 in range(tree_lo[b, 1], tree_hi[b, 1] + 1):
                        a01 = j0 * action_strides[0] + j1 * action_strides[1]
                        for j2 in range(tree_lo[b, 2], tree_hi[b, 2] + 1):
                            a = a01 + j2 * action_strides[2]
                            y0 = f0 + displacement[a, 0]
                            y1 = f1 + displacement[a, 1]
                            y2 = f2 + displacement[a, 2]
                            if (y0 - z_d[0]) ** 2 + (y1 - z_d[1]) ** 2 + (y2 - z_d[2]) ** 2 <= tol2:
                                future = 0.0
                            else:
                                future = _interp3(value, y0, y1, y2, lower, spacing, nodes, strides, penalty)
                            total = dt * (s_i + control_cost[a]) + future
                            visited += 1
                            if total < top or (total == top and a < arg):
                                top = total
                                arg = a
                continue
            if child_count[b] == 0:
                for c in range(m):
                    a_idx[c] = tree_lo[b, c]
                while True:
                    a = 0
                    for c in range(m):
                        a += a_idx[c] * action_strides[c]
                    if constrained:
                        total = _total_constrained(value, drift, g, gi, i, actions, a, shared_g, displacement,
                                                   state_cost, control_cost, lower, spacing, nodes, strides, z_d,
                                                   tol2, penalty, dt, y, base, frac, x_rows, centers, radii, cdims,
                                                   bdim, blo, bhi)  # fmt: skip
                    elif shared_g:
                        total = _total_shared(value, drift, i, displacement, a, state_cost, control_cost, lower,
                                              spacing, nodes, strides, z_d, tol2, penalty, dt, y, base, frac)  # fmt: skip
                    else:
                        total = _total(value, drift, g, gi, i, actions, a, state_cost, control_cost, lower,
                                       spacing, nodes, strides, z_d, tol2, penalty, dt, y, base, frac)  # fmt: skip
                    visited += 1
                    if total < top or (total == top and a < arg):
                        top = total
                        arg = a
                    c = m - 1
                    while c >= 0:
                        a_idx[c] += 1
                        if a_idx[c] <= tree_hi[b, c]:
                            break
                        a_idx[c] = tree_lo[b, c]
                        c -= 1
                    if c < 0:
                        break
                continue
            margin = top + 1e-12 * (1.0 + abs(top))
            for kid in range(child_start[b], child_start[b] + child_count[b]):
                fixed_kid = fixed + dt * cost_min[kid]
                if fixed_kid > margin:
                    continue
                if fast3:
                    bound = fixed_kid + _future_bound3(table, f0, f1, f2, block_centre, block_half, kid, lower,
                                                       inv_spacing, nodes, strides, z_d, tol2, penalty, lo, hi, count,
                                                       digit)  # fmt: skip
                else:
                    bound = fixed_kid + _future_bound(table, drift, g, gi, i, u_center, u_half, shared_g,
                                                      block_centre, block_half, kid, lower, spacing, nodes,
                                                      strides, z_d, tol2, penalty, lo, hi, count, digit)  # fmt: skip
                if constrained and fixed_kid + penalty < bound:
                    bound = fixed_kid + penalty  # a successor that crosses a constraint contributes penalty
                bounded += 1
                if bound > margin:
                    continue
                # push
                p = size
                size += 1
                while p > 0:
                    parent = (p - 1) // 2
                    if heap_key[parent] <= bound:
                        break
                    heap_key[p] = heap_key[parent]
                    heap_block[p] = heap_block[parent]
                    p = parent
                heap_key[p] = bound
                heap_block[p] = kid
        best[i] = top
        best_action[i] = max(arg, 0)
        pairs[i] = visited
        bounds[i] = bounded


@njit(cache=True, parallel=True)
def vi_min_over_actions_bnb(value, table, drift, g, state_cost, x_rows, hint, acts, tree, shared, grid, bell, cons):
    """Exact ``min_a { dt (s_i + c_a) + V(F_i + G_i u_a) }`` and its argmin for every row i, by branch and bound.

    Parameters
    ----------
    value : (K,) table over the grid; table : (levels, K) its :func:`.range_min.build_range_min`
    drift : (C, n) F at the rows; g : (C, n, m) G at the rows, or (1, n, m) for a G shared by all rows
    state_cost : (C,)
    x_rows : (C, n) the states the steps start from (read only with constraints)
    hint : (C,) int64 action evaluated first per row (-1: none)
    acts : ActionSet, ``actions`` (A, m) and ``control_cost`` (A,)
    tree : :class:`.action_tree.ActionTree` of the action lattice
    shared : SharedG, ``displacement`` (A, n) ``G u_a`` and ``block_centre``, ``block_half`` (B, n) the box
        ``G [u_lo, u_hi]`` of each block (:func:`.action_tree.shared_displacements`), used when G is shared
        (``g.shape[0] == 1``); ignored otherwise
    grid : ValueGrid, ``lower``, ``spacing`` (n,) float, ``counts``, ``strides`` (n,) int64
    bell : Bellman, ``z_d`` (n,) the target (next states within ``reach_tol`` of it have V = 0),
        ``penalty`` and ``dt``
    cons : Constraints, circles ``centers``, ``radii``, ``cdims`` (R, 2), (R,), (R, 2) int64 and box rows
        ``bdim``, ``blo``, ``bhi`` (B,) int64, (B,), (B,): a step whose segment crosses one contributes
        ``penalty`` (:func:`_segment_crosses`); all empty for an unconstrained problem

    Returns
    -------
    best : (C,) float; best_action : (C,) int64 (smallest index among exact ties)
    pairs : (C,) int64 (state, action) pairs evaluated; bounds : (C,) int64 blocks bounded
    """
    rows = drift.shape[0]
    best = np.empty(rows)
    best_action = np.zeros(rows, np.int64)
    pairs = np.zeros(rows, np.int64)
    bounds = np.zeros(rows, np.int64)
    n_chunks = min(rows, 256)
    for ch in prange(n_chunks):
        _bnb_rows(ch * rows // n_chunks, (ch + 1) * rows // n_chunks, value, table, drift, g, state_cost, x_rows,
                  hint, acts, tree, shared, grid, bell, cons, best, best_action, pairs, bounds)  # fmt: skip
    return best, best_action, pairs, bounds
