"""The multi-step inverse-dynamics law (``solver.id_steps``, issue 10): numpy reference and rank diagnosis.

The paper's law (eq. 7) is the case ``r = 1``. For ``r > 1`` the control is the first of ``r`` controls
``U = (u_0, ..., u_{r-1})`` that take the nominal model to the target in ``r`` steps::

    x_{k+1} = F(x_k) + G(x_k) u_k,   x_r(U) = x_target

solved by Gauss-Newton from ``U = 0``: with the stacked ``r``-step input Jacobian

    J(U) = d x_r / d U = [ A_{r-1} ... A_1 G_0 | ... | A_{r-1} G_{r-2} | G_{r-1} ],
    A_k = dF/dx (x_k) + sum_j u_{k,j} dG_{:,j}/dx (x_k)                (n, n)

each iteration is ``U <- U + J^+ (x_target - x_r(U))`` (the minimum-norm step, through the same
least-squares kernel as eq. 7). For a linear system one iteration is exact (``U = J^+ (x_target - A^r x)``,
the minimum-norm deadbeat sequence); for a nonlinear one the iterations stop when the residual is below
:data:`RESIDUAL_TOL` (relative) or after :data:`GN_ITERATIONS`. The first control is then saturated
(``solver.saturation``) and applied for one step; the law is re-solved at every step (receding horizon).

The compiled kernels (:func:`vmcdp_cli.model.codegen.expression_system_source`) follow this module operation for
operation; this module is the reference (``solver.backend: numpy``) and also gives the diagnosis of
``validate`` (:func:`diagnose`) and ``du_0/dtheta`` for eq. 40 (:func:`control_param_jacobian`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Gauss-Newton iterations of the r-step law at most.
GN_ITERATIONS = 8
#: Stop when max |x_target - x_r| <= RESIDUAL_TOL * max(1, max |x_target|).
RESIDUAL_TOL = 1e-12
#: Largest r that ``id_steps: auto`` tries beyond n (the controllability index of a linear system is <= n).
MAX_AUTO_STEPS = 8
#: Relative step of the central differences of du_0/dtheta when ``r m > n`` (``FD_STEP max(1, |theta_k|)``).
FD_STEP = 1e-6
#: Grid nodes sampled (besides the initial state and the commands) for the rank diagnosis.
SAMPLE_NODES = 64


def rollout(system, x: np.ndarray, useq: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Nominal states ``x_0 .. x_r`` under ``useq``; x (N, n), useq (N, r, m) -> (N, r + 1, n)."""
    r = useq.shape[1]
    out = np.empty((x.shape[0], r + 1, x.shape[1]))
    out[:, 0] = x
    for k in range(r):
        out[:, k + 1] = system.step(out[:, k], useq[:, k], theta)
    return out


def input_jacobian(system, states: np.ndarray, useq: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Stacked r-step input Jacobian ``d x_r / d U`` along a rollout; states (N, r+1, n) -> (N, n, r m)."""
    n, r, m = states.shape[2], useq.shape[1], useq.shape[2]
    jac = np.empty((states.shape[0], n, r * m))
    prod = np.broadcast_to(np.eye(n), (states.shape[0], n, n)).copy()
    for k in range(r - 1, -1, -1):
        g = system.input_matrix(states[:, k], theta)
        jac[:, :, k * m : (k + 1) * m] = prod @ g
        if k > 0:
            prod = prod @ system.state_jacobian(states[:, k], useq[:, k], theta)
    return jac


def _residual(system, target: np.ndarray, last: np.ndarray) -> np.ndarray:
    return system.state_difference(target, last)


def control_sequence(system, x: np.ndarray, x_target: np.ndarray, theta: np.ndarray, r: int) -> np.ndarray:
    """Unsaturated r-step law: ``U`` with ``x_r(U) = x_target`` by Gauss-Newton from 0; (N, n) -> (N, r, m)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    target = np.broadcast_to(np.asarray(x_target, dtype=float), x.shape)
    useq = np.zeros((x.shape[0], r, system.m))
    live = np.ones(x.shape[0], dtype=bool)
    scale = RESIDUAL_TOL * np.maximum(1.0, np.max(np.abs(target), axis=-1))
    with np.errstate(all="ignore"):
        for _ in range(GN_ITERATIONS):
            idx = np.flatnonzero(live)
            if idx.size == 0:
                break
            states = rollout(system, x[idx], useq[idx], theta)
            res = _residual(system, target[idx], states[:, -1])
            done = ~(np.max(np.abs(res), axis=-1) > scale[idx])  # NaN counts as done: it will not improve
            live[idx[done]] = False
            keep = ~done
            if not keep.any():
                break
            idx, states, res = idx[keep], states[keep], res[keep]
            jac = input_jacobian(system, states, useq[idx], theta)
            bad = ~np.all(np.isfinite(jac), axis=(1, 2))
            if bad.any():  # a diverged model: the compiled kernel's pinv gives NaN there too
                useq[idx[bad]] = np.nan
                live[idx[bad]] = False
                idx, jac, res = idx[~bad], jac[~bad], res[~bad]
            step = np.einsum("kij,kj->ki", np.linalg.pinv(jac), res)
            useq[idx] += step.reshape(len(idx), r, system.m)
    return useq


def first_control(system, x, x_target, theta, r: int) -> np.ndarray:
    """``u_0`` of the unsaturated r-step law, shape (N, m)."""
    return control_sequence(system, x, x_target, theta, r)[:, 0]


def control_param_jacobian(system, x: np.ndarray, x_target: np.ndarray, theta: np.ndarray, r: int) -> np.ndarray:
    """``du_0/dtheta`` of the unsaturated r-step law toward ``x_target`` at one state, shape (m, p).

    When the r-step input Jacobian J is square (``r m = n``: the solution U is unique), implicit
    differentiation of ``x_r(U, theta) = x_target``: ``dU/dtheta = -J^+ dx_r/dtheta`` (J^+ = J^-1), with the parameter
    sensitivity propagated along the rollout, ``S_{k+1} = A_k S_k + dF/dtheta(x_k) + dG/dtheta(x_k) u_k``.
    Otherwise (``r m > n``) U is the one the Gauss-Newton iterations from 0 select, whose derivative has no
    closed form: central differences of the law itself (step ``1e-6 max(1, |theta_k|)``).
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))[:1]
    theta = np.asarray(theta, dtype=float)
    if r * system.m != system.n:
        jac = np.zeros((system.m, system.p))
        for k in range(system.p):
            h = FD_STEP * max(1.0, abs(theta[k]))
            tp, tm = theta.copy(), theta.copy()
            tp[k] += h
            tm[k] -= h
            jac[:, k] = (first_control(system, x, x_target, tp, r)[0] - first_control(system, x, x_target, tm, r)[0])
            jac[:, k] /= 2.0 * h
        return jac
    useq = control_sequence(system, x, x_target, theta, r)
    states = rollout(system, x, useq, theta)
    jac = input_jacobian(system, states, useq, theta)[0]
    sens = np.zeros((system.n, system.p))
    for k in range(r):
        df, dg = system.param_derivatives(states[:, k], theta)
        a = system.state_jacobian(states[:, k], useq[:, k], theta)[0]
        sens = a @ sens + df + np.einsum("ijk,j->ik", dg, useq[0, k])
    if not (np.all(np.isfinite(jac)) and np.all(np.isfinite(sens))):
        return np.full((system.m, system.p), np.nan)  # eq. 40 then refuses the step (non-finite estimate)
    du = -np.linalg.pinv(jac) @ sens
    return du[: system.m]


def predicted_aim(system, x: np.ndarray, target: np.ndarray, x_predicted: np.ndarray, theta: np.ndarray, r: int):
    """The aim of the paper's derivative form for the r-step law, shape (n,).

    The r-step nominal prediction under the control actually applied (recovered from the one-step
    prediction, ``u = G^+ (x_hat_1 - F)``, exact for a G of full column rank) followed by the law's own
    ``u_1 .. u_{r-1}`` toward ``target``: the law aimed there returns the applied control when J is
    square (the substitution after eq. 35, r steps ahead). Equals ``target`` when nothing saturated.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))[:1]
    useq = control_sequence(system, x, target, theta, r)
    g = system.input_matrix(x, theta)[0]
    if not np.all(np.isfinite(g)):
        return np.full(system.n, np.nan)
    applied = np.linalg.pinv(g) @ system.state_difference(np.asarray(x_predicted, float), system.drift(x, theta)[0])
    useq[0, 0] = applied
    return rollout(system, x, useq, theta)[0, -1]


# ---------------------------------------------------------------- diagnosis
@dataclass(frozen=True)
class RankDiagnosis:
    """Rank of G and of the r-step input Jacobian at sampled states.

    Attributes
    ----------
    n : int
    samples : int
        States at which G's rank was checked.
    min_rank_g : int
        Smallest rank of G over the samples.
    index : int or None
        Smallest r at which the r-step input Jacobian has rank n at every state it was checked at (the
        controllability index there), None if none up to ``max_r``. With operating points, those states
        are the operating points and the Jacobian is taken along each one's steady control held r steps
        (:func:`steady_controls`); otherwise the samples at U = 0.
    max_r : int
    operating_points : int
        Operating points the index was computed at (0: at the samples, U = 0).
    """

    n: int
    samples: int
    min_rank_g: int
    index: int | None
    max_r: int
    operating_points: int = 0

    @property
    def invertible(self) -> bool:
        return self.min_rank_g == self.n


def steady_controls(system, states: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """The control that best holds each state, ``u = G^+ (x - F(x))`` clipped to the control box, shape (N, m).

    At a hover the thrust that balances gravity, at rest a zero torque: the operating point's own control,
    about which the rank of the r-step map says whether the ID law can move the state from there.
    """
    states = np.atleast_2d(np.asarray(states, dtype=float))
    with np.errstate(all="ignore"):
        g = system.input_matrix(states, theta)
        gap = system.state_difference(states, system.drift(states, theta))
        ok = np.all(np.isfinite(g), axis=(1, 2)) & np.all(np.isfinite(gap), axis=1)
        u = np.zeros((states.shape[0], system.m))
        if ok.any():
            u[ok] = np.einsum("kij,kj->ki", np.linalg.pinv(g[ok]), gap[ok])
    return np.clip(u, system.u_lower, system.u_upper)


def rank_at(system, states: np.ndarray, theta: np.ndarray, r: int, controls: np.ndarray | None = None) -> np.ndarray:
    """Rank of the r-step input Jacobian at each state, shape (N,), along ``controls`` (N, m) held r steps
    (default ``U = 0``)."""
    useq = np.zeros((states.shape[0], r, system.m))
    if controls is not None:
        useq[:] = np.asarray(controls, dtype=float)[:, None, :]
    with np.errstate(all="ignore"):
        jac = input_jacobian(system, rollout(system, states, useq, theta), useq, theta)
    ok = np.all(np.isfinite(jac), axis=(1, 2))
    ranks = np.zeros(states.shape[0], dtype=int)
    if ok.any():
        ranks[ok] = np.linalg.matrix_rank(jac[ok])
    return ranks


def diagnose(
    system, states: np.ndarray, theta: np.ndarray, max_r: int | None = None, operating: np.ndarray | None = None
) -> RankDiagnosis:
    """Rank of G at ``states`` (N, n) and the controllability index for parameters ``theta``.

    Parameters
    ----------
    operating : ndarray, shape (M, n), optional
        The operating points (initial state, commands): the index is computed there, along each one's
        steady control (:func:`steady_controls`), so that a quadrotor is diagnosed at hover and not at zero
        thrust (issue 24). Without them, at ``states`` with ``U = 0``.
    """
    n = system.n
    max_r = max(n, 1) + MAX_AUTO_STEPS - 1 if max_r is None else max_r
    at = states if operating is None else np.vstack([states, np.atleast_2d(operating)])
    min_rank = int(np.min(rank_at(system, at, theta, 1)))
    where = states if operating is None else np.atleast_2d(np.asarray(operating, dtype=float))
    controls = None if operating is None else steady_controls(system, where, theta)
    index = None
    for r in range(1, max_r + 1):
        if r * system.m < n:
            continue
        if np.all(rank_at(system, where, theta, r, controls) == n):
            index = r
            break
    return RankDiagnosis(n, len(at), min_rank, index, max_r, 0 if operating is None else len(where))


def sample_states(grid, extra: np.ndarray, seed: int = 0) -> np.ndarray:
    """Up to :data:`SAMPLE_NODES` grid nodes (a fixed random choice) plus ``extra`` states, shape (N, n)."""
    rng = np.random.default_rng(seed)
    size = grid.size
    count = min(size, SAMPLE_NODES)
    flat = np.sort(rng.choice(size, count, replace=False)) if size > count else np.arange(size)
    idx = np.array(np.unravel_index(flat, tuple(np.asarray(grid.nodes))), dtype=float).T
    nodes = np.asarray(grid.lower) + idx * np.asarray(grid.spacing)
    return np.vstack([np.atleast_2d(extra), nodes])
