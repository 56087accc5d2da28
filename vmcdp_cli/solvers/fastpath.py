"""Compiled planning path (numba) for systems that provide compiled kernels.

A system opts in with ``compiled_kernels()``, returning two ``@njit`` functions

* ``id_step(x, z, aux, u_out, x_out)``: the saturated ID control toward planning
  point ``z`` and the nominal next state;
* ``node_state(z, z_goal, aux, x_out)``: the full state standing at planning node ``z``;

and ``kernel_aux(theta)``, a float array of whatever those kernels need (computed
once per planning step). The stage cost must be quadratic or minimum-time and
the constraints circles. Then ID-VMC-VI runs its value iteration and lookahead,
and ID-VI its lookahead, entirely in compiled code.

The numpy implementations in :mod:`.common`, :mod:`.id_vi` and :mod:`.id_vmc_vi`
are the reference; tests check that both choose the same state-to-reach and
control.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..costs import MinimumTimeCost, QuadraticTrackingCost
from ..constraints import CircleObstacle


class CompiledModel:
    """What the compiled kernels need besides the system's own functions."""

    def __init__(self, problem):
        system, cost, cons = problem.system, problem.cost, problem.constraints
        self.id_step, self.node_state = system.compiled_kernels()
        self.plan_dims = np.asarray(system.plan_dims, dtype=np.int64)
        k, m = len(system.plan_dims), system.m
        if isinstance(cost, QuadraticTrackingCost):
            self.cost_kind, self.q, self.r = 0, np.asarray(cost.q, float), np.asarray(cost.r, float)
        else:
            self.cost_kind, self.q, self.r = 1, np.zeros((k, k)), np.zeros((m, m))
        obs = [c for c in cons.items if isinstance(c, CircleObstacle)]
        self.centers = np.array([o.center for o in obs], dtype=float).reshape(-1, 2)
        self.radii = np.array([o.radius for o in obs], dtype=float)
        self.cdims = np.array([o.dims for o in obs], dtype=np.int64).reshape(-1, 2)
        self.n, self.m = system.n, m


def supports_fast_path(problem) -> bool:
    """Whether the compiled path applies to ``problem``."""
    system, cost, cons = problem.system, problem.cost, problem.constraints
    if problem.settings.backend != "numba" or not hasattr(system, "compiled_kernels"):
        return False
    if not isinstance(cost, (QuadraticTrackingCost, MinimumTimeCost)):
        return False
    return all(isinstance(c, CircleObstacle) for c in cons.items)


@njit(cache=True)
def _stage(x, u, z_d, plan_dims, cost_kind, q, r, dt):
    if cost_kind == 1:
        return dt
    total = 0.0
    k = plan_dims.shape[0]
    for a in range(k):
        ea = z_d[a] - x[plan_dims[a]]
        for b in range(k):
            total += ea * q[a, b] * (z_d[b] - x[plan_dims[b]])
    m = u.shape[0]
    for a in range(m):
        for b in range(m):
            total += u[a] * r[a, b] * u[b]
    return dt * total


@njit(cache=True)
def _segment_hits(xa, xb, centers, radii, cdims):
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
    return False


@njit(cache=True)
def _point_hits(x, centers, radii, cdims):
    for c in range(radii.shape[0]):
        px, py = x[cdims[c, 0]] - centers[c, 0], x[cdims[c, 1]] - centers[c, 1]
        if np.sqrt(px * px + py * py) - radii[c] < 0.0:
            return True
    return False


@njit(cache=True)
def _dist(x, plan_dims, z):
    s = 0.0
    for a in range(plan_dims.shape[0]):
        d = x[plan_dims[a]] - z[a]
        s += d * d
    return np.sqrt(s)


@njit(cache=True)
def lookahead_kernel(
    id_step, x0, z_d, aux, cands, values, max_steps, reach_tol, plan_dims, cost_kind, q, r, dt, centers, radii,
    cdims, n, m, prune,
):  # fmt: skip
    """Eq. 9 / 16 rollouts, one candidate at a time; returns (score (K,), steps (K,)).

    Same rules as :func:`..common.lookahead`; a rollout is abandoned (+inf) once
    cost so far + V exceeds the best finished score, when ``prune``.
    """
    k = cands.shape[0]
    score = np.full(k, np.inf)
    steps = np.zeros(k, np.int64)
    best = np.inf
    x = np.empty(n)
    xn = np.empty(n)
    u = np.empty(m)
    # candidates with small V first: they tend to finish cheaply and tighten the pruning bound early
    order = np.argsort(values, kind="mergesort") if prune else np.arange(k)
    for i in order:
        z = cands[i]
        if _dist(x0, plan_dims, z) <= reach_tol and _dist_z(z, z_d) > reach_tol:
            continue  # already here and not the command: not a state-to-reach
        for a in range(n):
            x[a] = x0[a]
        total = 0.0
        done = False
        for step in range(1, max_steps + 1):
            id_step(x, z, aux, u, xn)
            total += _stage(x, u, z_d, plan_dims, cost_kind, q, r, dt)
            steps[i] = step
            finite = True
            for a in range(n):
                if not np.isfinite(xn[a]):
                    finite = False
            if not finite or _segment_hits(x, xn, centers, radii, cdims):
                break
            for a in range(n):
                x[a] = xn[a]
            if _dist(x, plan_dims, z) <= reach_tol:
                done = True
                break
            if prune and total + values[i] > best:
                break
        if done:
            score[i] = total + values[i]
            if score[i] < best:
                best = score[i]
    return score, steps


@njit(cache=True)
def _dist_z(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += (a[i] - b[i]) ** 2
    return np.sqrt(s)


@njit(cache=True)
def pcp_value_kernel(
    id_step, node_state, z_ref, z_d, aux, v_nodes, v_max, initial, tol, max_sweeps, penalty, reach_tol, plan_dims,
    cost_kind, q, r, dt, centers, radii, cdims, n, m,
):  # fmt: skip
    """Eq. 15 over the PCP nodes; returns (points (K, k), V (K,), sweeps, converged)."""
    kn = v_nodes.shape[0]
    kd = z_ref.shape[0]
    axis = z_d - z_ref
    length2 = 0.0
    for a in range(kd):
        length2 += axis[a] * axis[a]
    points = np.empty((kn, kd))
    cost = np.empty(kn)
    j0 = np.zeros(kn, np.int64)
    w1 = np.zeros(kn)
    status = np.zeros(kn, np.int64)  # 0 live, 1 next at target, 2 next bad, 3 pinned 0, 4 pinned penalty
    x = np.empty(n)
    xn = np.empty(n)
    u = np.empty(m)
    h = v_max / (kn - 1)
    for i in range(kn):
        for a in range(kd):
            points[i, a] = z_ref[a] + v_nodes[i] * axis[a]
        node_state(points[i], z_d, aux, x)
        id_step(x, z_d, aux, u, xn)
        cost[i] = _stage(x, u, z_d, plan_dims, cost_kind, q, r, dt)
        vn = 0.0
        for a in range(kd):
            vn += (xn[plan_dims[a]] - z_ref[a]) * axis[a]
        vn /= length2
        at_target = _dist_z(points[i], z_d) <= reach_tol
        outside = vn < -1e-9 * h or vn > v_max + 1e-9 * h
        if at_target:
            status[i] = 3
        elif _point_hits(x, centers, radii, cdims):
            status[i] = 4
        elif outside or _segment_hits(x, xn, centers, radii, cdims):
            status[i] = 2
        elif _dist(xn, plan_dims, z_d) <= reach_tol:
            status[i] = 1
        else:
            pos = vn / h
            b = min(max(int(np.floor(pos)), 0), kn - 2)
            j0[i] = b
            w1[i] = min(max(pos - b, 0.0), 1.0)
    value = initial.copy()
    for i in range(kn):
        if status[i] == 3:
            value[i] = 0.0
        elif status[i] == 4:
            value[i] = penalty
    new = np.empty(kn)
    sweeps = 0
    converged = False
    for sweep in range(1, max_sweeps + 1):
        sweeps = sweep
        delta = 0.0
        for i in range(kn):
            s = status[i]
            if s == 0:
                val = cost[i] + (1.0 - w1[i]) * value[j0[i]] + w1[i] * value[j0[i] + 1]
            elif s == 1:
                val = cost[i]
            elif s == 2:
                val = cost[i] + penalty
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
    return points, value, sweeps, converged


def fast_lookahead(model: CompiledModel, problem, x0, z_d, theta_hat, candidates, values, prune=None, aux=None):
    """Compiled twin of :func:`..common.lookahead` (same arguments and results up to pruning).

    ``aux`` is ``system.kernel_aux(theta_hat)`` when the caller already has it.
    """
    st = problem.settings
    aux = problem.system.kernel_aux(theta_hat) if aux is None else aux
    prune = st.lookahead_prune if prune is None else prune
    prune = bool(prune and getattr(problem.cost, "nonnegative", False) and np.all(values >= 0))
    return lookahead_kernel(
        model.id_step, np.asarray(x0, float), np.asarray(z_d, float), aux,
        np.ascontiguousarray(candidates, dtype=float), np.asarray(values, float), st.lookahead_max_steps,
        st.reach_tol, model.plan_dims, model.cost_kind, model.q, model.r, problem.system.dt, model.centers,
        model.radii, model.cdims, model.n, model.m, prune,
    )  # fmt: skip


def fast_pcp_values(model: CompiledModel, problem, reference_state, z_d, theta_hat, v_nodes, initial, aux=None):
    """Compiled twin of the eq. 15 value iteration of ID-VMC-VI."""
    st = problem.settings
    aux = problem.system.kernel_aux(theta_hat) if aux is None else aux
    return pcp_value_kernel(
        model.id_step, model.node_state, np.asarray(reference_state, float), np.asarray(z_d, float),
        aux, v_nodes, float(problem.v_max), np.asarray(initial, float), st.tol,
        st.max_sweeps, st.penalty, st.reach_tol, model.plan_dims, model.cost_kind, model.q, model.r,
        problem.system.dt, model.centers, model.radii, model.cdims, model.n, model.m,
    )  # fmt: skip


def fast_control(model: CompiledModel, x, z, aux) -> np.ndarray:
    """The saturated ID control toward ``z`` through the system's compiled kernel, shape (m,)."""
    u = np.empty(model.m)
    model.id_step(np.asarray(x, float), np.asarray(z, float), aux, u, np.empty(model.n))
    return u
