"""NMPC by the real-time iteration (RTI): one Gauss-Newton SQP step per planning step.

The program is :mod:`.nmpc_stagewise`'s (the NLP of :mod:`.nmpc` in stage order). At every
planning step the RTI linearises it once at a point ``w_bar`` and solves one QP for the step
``d``::

    min_d  1/2 d' H d + grad f(w_bar)' d
    s.t.   lbg - g(w_bar) <= J_g(w_bar) d <= ubg - g(w_bar)
           lbx - w_bar    <=          d  <= ubx - w_bar

and takes the full step, ``w = w_bar + d``; the first control of ``w`` is applied.

Linearisation point: the previous step's ``w`` shifted by one stage (every state and control
moved up one, the last repeated), with its first state replaced by the measured state ``x(t)``
(the stage-0 rows are linearised where the plant is; the equality ``x_0 = x(t)`` is then met
exactly). On the first step there is no previous solution to linearise at: the same stage-wise
NLP is solved to convergence by IPOPT (``nmpc.max_iter``, ``nmpc.tol``) from the rollout of the
saturated ID law, as :mod:`.nmpc` does; its time is the first step's. (Full Gauss-Newton steps
from that rollout, which may cross an obstacle, meet linearised obstacle rows no step can satisfy
and stop there; CasADi's line-search ``sqpmethod`` did not converge on such a case either, so the
RTI starts from a converged solution, as RTI schemes are meant to.)

Hessian: ``H`` is the Hessian of the objective alone, the curvature of the dynamics and the
obstacle rows (their multipliers' terms) left out. For the quadratic tracking cost
``sum T (e' Q e + u' R u)`` with the tracking error ``e`` affine in the state (angles wrapped by
``atan2(sin, cos)``, whose second derivative is 0) that is exactly the Gauss-Newton Hessian
``2 T (J_e' Q J_e + R)`` of its residuals; for the minimum-time proxy ``T sqrt(|e|^2 + eps^2)``
it is the generalised Gauss-Newton Hessian of that convex function of ``e``. Both are positive
semidefinite. An expression cost need not be convex: its Hessian's stage blocks are projected
onto the positive semidefinite matrices (eigenvalues below 0 set to 0) before the QP.

QP: CasADi's ``conic`` with the plugin ``nmpc.qp_solver``: ``hpipm`` (a Riccati-based interior
point method given the stage structure N, nx, nu, ng), ``qpoases`` (active set, dense) or
``osqp`` (ADMM, sparse). HPIPM boxes every variable; CasADi writes an infinite bound as +-1e8
by default, at which HPIPM's interior point stalls, so infinite bounds on the step are written
as +-``HPIPM_INF`` = 1e4 (no step of these problems comes near it).

Failures: a step whose QP the plugin does not report solved is judged as IPOPT's unsuccessful
solves are (:class:`.nmpc.NMPCPlanner`): used when the new point violates no constraint by more
than ``nmpc.constraint_tol``, otherwise the previous plan's next control is applied
(``feasible = False``) for at most N steps in a row; on the first step the run fails. Every
step reports the largest constraint violation of the nonlinear program at ``w`` (an RTI
iterate is not a converged solution: its dynamics gaps are second order in ``d``), and
``converged`` says whether the QP was solved (on the first step: whether IPOPT succeeded).
"""

from __future__ import annotations

import ctypes
import io
import os
import sys
from contextlib import contextmanager, redirect_stdout

import numpy as np

from vmcdp_cli.errors import SimulationError
from vmcdp_cli.planning.baselines.nmpc_stagewise import StagewiseNMPCPlanner

#: What an infinite bound of the QP step becomes for HPIPM (see the module docstring).
HPIPM_INF = 1e4


@contextmanager
def quiet_c_stdout():
    """Discard what is printed to standard output while the block runs, from Python or from C.

    qpOASES prints its copyright banner from C++ whenever a solver is constructed, whatever its
    ``printLevel``; CasADi passes C++ output to Python's ``sys.stdout``, plain C output goes to file
    descriptor 1. The CLI's output (and tables printed to a pipe) must not carry it.
    """
    try:
        sys.stdout.flush()
    except (AttributeError, ValueError):  # a closed or replaced sys.stdout
        pass
    libc = ctypes.CDLL(None)
    libc.fflush(None)
    saved, devnull = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        with redirect_stdout(io.StringIO()):
            yield
    finally:
        libc.fflush(None)
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def psd_blocks(hessian: np.ndarray, sizes: list[int]) -> np.ndarray:
    """Project each diagonal block of ``hessian`` onto the positive semidefinite matrices.

    Parameters
    ----------
    hessian : ndarray, shape (s, s)
        Symmetric, block diagonal with blocks of ``sizes`` (``sum(sizes) == s``).
    sizes : list of int

    Returns
    -------
    ndarray, shape (s, s)
        The same blocks with their negative eigenvalues set to 0 (the nearest PSD matrix in the
        Frobenius norm); zero off the blocks.
    """
    out = np.zeros_like(hessian)
    start = 0
    for size in sizes:
        block = hessian[start : start + size, start : start + size]
        values, vectors = np.linalg.eigh(0.5 * (block + block.T))
        out[start : start + size, start : start + size] = (vectors * np.maximum(values, 0.0)) @ vectors.T
        start += size
    return out


class RTINMPCPlanner(StagewiseNMPCPlanner):
    name = "nmpc-rti"
    solver_name = "sqp_rti"
    solver_label = "the real-time iteration"
    gap_sign = -1.0  # HPIPM's layout: A_k x_k + B_k u_k - x_{k+1}

    @staticmethod
    def estimate(problem) -> dict:
        out = StagewiseNMPCPlanner.estimate(problem)
        out["search_space"] += ", one QP per step"
        out["time_note"] = "not estimated: one QP per step (vmcdp bench measures it)"
        return out

    def _build_solver(self, ca) -> None:
        system, st = self.problem.system, self.problem.nmpc
        n, m, horizon = system.n, system.m, self.horizon
        prog = self._stagewise_program(ca)
        self.block_sizes = [n + m] * horizon + [n]
        blocks = ca.diagcat(*[ca.Sparsity.dense(s, s) for s in self.block_sizes])
        hessian = ca.hessian(prog.f, prog.w)[0] + ca.SX.zeros(blocks)  # dense stage blocks (the PSD projection fills them)
        jacobian = ca.jacobian(prog.g, prog.w)
        self._linearise = ca.Function(
            "rti_linearise", [prog.w, prog.p], [prog.g, jacobian, ca.gradient(prog.f, prog.w), hessian]
        )
        self._constraints = ca.Function("rti_constraints", [prog.w, prog.p], [prog.g])
        self._convexify = self.problem.cost.kind == "expression"  # its Hessian may be indefinite
        self.lbg, self.ubg = prog.lbg, prog.ubg
        self.stage_constraints = prog.ng
        plugin = st.qp_solver
        opts: dict = {"print_time": False, "error_on_fail": False}
        if plugin == "hpipm":
            opts |= {"N": horizon, "nx": [n] * (horizon + 1), "nu": [m] * horizon + [0], "ng": prog.ng,
                     "inf": HPIPM_INF, "hpipm": {"mode": "robust", "iter_max": 200}}  # fmt: skip
        elif plugin == "qpoases":
            opts |= {"printLevel": "none"}
        elif plugin == "osqp":
            opts |= {"osqp": {"verbose": False, "eps_abs": 1e-8, "eps_rel": 1e-8, "max_iter": 20000, "polish": True}}
        start = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "error_on_fail": False,
                 "ipopt.max_iter": int(st.max_iter), "ipopt.tol": float(st.tol)}  # fmt: skip
        nlp = {"x": prog.w, "p": prog.p, "f": prog.f, "g": prog.g}
        self.initial_solver = ca.nlpsol("nmpc_rti_start", "ipopt", nlp, start)
        with quiet_c_stdout():
            self.qp = ca.conic("nmpc_rti_qp", plugin, {"h": hessian.sparsity(), "a": jacobian.sparsity()}, opts)

    def _solve(self, guess: np.ndarray, params: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, str, int]:
        """One SQP step from ``guess``; on the first step, IPOPT to convergence (module docstring)."""
        if self._guess is None:
            return self._solve_to_convergence(guess, params)
        g, jac, grad, hess = self._linearise(guess, params)
        g = np.asarray(g).ravel()
        if self._convexify:
            hess = psd_blocks(np.asarray(hess.full()), self.block_sizes)
        lbx, ubx = self.lbx - guess, self.ubx - guess
        plugin = self.problem.nmpc.qp_solver
        try:
            sol = self.qp(h=hess, g=grad, a=jac, lba=self.lbg - g, uba=self.ubg - g, lbx=lbx, ubx=ubx)
        except RuntimeError as exc:  # OSQP, for one, raises on a QP it cannot set up (a non-convex one)
            reason = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
            return np.full_like(guess, np.nan), np.full_like(self.lbg, np.nan), False, f"{plugin}: error: {reason}", 1
        stats = self.qp.stats()
        w = guess + np.asarray(sol["x"]).ravel()
        solved = bool(stats.get("success", False)) and bool(np.all(np.isfinite(w)))
        status = f"{plugin}: {stats.get('return_status', 'unknown')}"
        return w, np.asarray(self._constraints(w, params)).ravel(), solved, status, 1

    def _solve_to_convergence(self, guess: np.ndarray, params: np.ndarray):
        try:
            sol = self.initial_solver(x0=guess, p=params, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        except RuntimeError as exc:
            raise SimulationError(f"{self.name}: IPOPT stopped with an error on the first step: {exc}") from None
        stats = self.initial_solver.stats()
        status = f"first step, ipopt: {stats.get('return_status', 'unknown')}"
        w, g = np.asarray(sol["x"]).ravel(), np.asarray(sol["g"]).ravel()
        return w, g, bool(stats.get("success", False)), status, int(stats.get("iter_count", 0))
