"""NMPC baseline: direct multiple shooting on CasADi, solved by IPOPT at every step.

The nonlinear program, built once per run (one ``casadi.nlpsol`` function whose
parameters are the current state ``x0``, the estimate ``theta_hat`` and the command
``z_d``)::

    min   sum_{i<N} T l(X_i, U_i; z_d) + w_N T l_x(X_N; z_d)
    s.t.  X_0 = x0,  X_{i+1} = F(X_i, theta_hat) + G(X_i, theta_hat) U_i   (i < N)
          u_lower <= U_i <= u_upper
          every segment X_i -> X_{i+1} outside every circular obstacle (radius + nmpc.obstacle_margin)
          state bounds on X_1 .. X_N

with N = ``nmpc.horizon`` and w_N = ``nmpc.terminal_weight``. F and G come from
each system's :meth:`~vmcdp_cli.model.systems.base.ControlAffineSystem.symbolic_model` translated by
:func:`vmcdp_cli.planning.baselines.symbolic.to_casadi` (the same formulas the simulator steps).

Stage cost: the problem's own. A quadratic cost is written directly; an expression
cost is translated from its validated tree. A minimum-time cost (``l = 1``, Example 2)
has no gradient toward the goal, so the NMPC uses a tracking proxy: the smoothed
distance to the command ``l_x = sqrt(|z - z_d|^2 + eps^2)`` with ``eps = 0.01`` (units
of the planning coordinates) and ``l_u = 0``: over a short horizon, going as fast as
the constraints allow toward the goal is what minimum time asks for. The arrival time
is measured by the closed loop, as for every method.

Segments between samples: for a segment of length ``s`` whose end points are both at
squared distance ``>= r^2 + s^2/4`` from a circle's centre, every point of the segment
lies outside the circle (the squared distance along the segment is a parabola in the
segment parameter with curvature ``2 s^2``, so it dips at most ``s^2/4`` below the
smaller end value). NMPC therefore imposes, for each segment and obstacle, that
constraint at both end points: smooth, exact at the samples, and conservative by at
most ``s^2/4`` in the squared distance (0.01 m^2 at Example 2's 0.2 m steps).

Warm start: the previous solution shifted by one step (last control and state
repeated); the first step starts from a rollout of the saturated ID law (eq. 7)
toward the command on the nominal model.

When IPOPT does not report success: a returned point whose constraint violation is
below ``nmpc.constraint_tol`` is used (``converged = False``); otherwise the next
control of the previous plan is applied (``feasible = False``), for at most N steps
in a row, after which (or on the first step) the run fails with a SimulationError.
IPOPT's banner and iteration output are switched off. Every step reports the largest
constraint violation of the point the solver returned (``PlanInfo.extra["plan_violation"]``, the
``plan_violation`` column of trajectory.csv).

:class:`NMPCPlanner` is also the base of the other NMPC solvers (``nmpc.solver``):
:mod:`.nmpc_fatrop` (the same NLP in FATROP's stage-wise form) and :mod:`.nmpc_rti`
(the real-time iteration). They share the model, the cost terms, the bounds, the warm
start, the shift and the fallback above; each builds its own program (``_build_solver``)
and solves it (``_solve``), in its own variable layout (``_split`` / ``_join``).
"""

from __future__ import annotations

import numpy as np

from vmcdp_cli.model.constraints import CircleObstacle, StateBox
from vmcdp_cli.model.costs import COST_KINDS, Cost
from vmcdp_cli.errors import ConfigError, SimulationError
from vmcdp_cli.model.problem import Problem
from vmcdp_cli.model.tracking import plan_angles
from vmcdp_cli.planning.base import PlanInfo, Planner

INSTALL_HINT = "pip install -e '.[nmpc]' (or pip install casadi)"
#: Smoothing of the distance proxy for minimum-time costs, in planning-coordinate units.
PROXY_EPS = 1e-2


def missing_casadi_plugins(solver: str, qp_solver: str) -> list[tuple[str, str]]:
    """The CasADi plugins ``nmpc.solver = solver`` needs that this CasADi build lacks.

    Returns ``[(kind, sentence)]`` with ``kind`` ``"nlp"`` (the NLP solver) or ``"qp"`` (the QP
    plugin of the real-time iteration); empty when everything is there (or CasADi itself is
    missing, which :meth:`NMPCPlanner.unavailable` reports).
    """
    try:
        import casadi as ca
    except ImportError:
        return []
    out = []
    nlp = {"ipopt": "ipopt", "fatrop": "fatrop", "sqp_rti": "ipopt"}[solver]  # the RTI's first step is IPOPT's
    if not ca.has_nlpsol(nlp):
        out.append(("nlp", f"the NLP solver {nlp} is not in this CasADi build (casadi.has_nlpsol('{nlp}') is False)"
                    + (", and the real-time iteration solves its first step with it" if solver == "sqp_rti" else "")
                    + "; install a CasADi wheel that ships it or choose another nmpc solver"))
    if solver == "sqp_rti" and not ca.has_conic(qp_solver):
        out.append(("qp", f"the QP solver {qp_solver} is not in this CasADi build (casadi.has_conic('{qp_solver}') "
                    "is False); choose another nmpc.qp_solver (hpipm, qpoases, osqp) or install a CasADi that ships it"))
    return out


class NMPCPlanner(Planner):
    name = "nmpc"
    #: ``nmpc.solver`` value and the solver's name in messages.
    solver_name = "ipopt"
    solver_label = "IPOPT"

    @staticmethod
    def unavailable(system, cost: Cost, constraints) -> str | None:
        """Why NMPC cannot be used on this problem, or None."""
        try:
            import casadi  # noqa: F401
        except ImportError:
            return f"nmpc needs CasADi, which is not installed: {INSTALL_HINT}"
        if getattr(cost, "kind", None) not in COST_KINDS:
            return f"nmpc cannot express a {type(cost).__name__} in CasADi"
        for c in constraints.items if constraints else ():
            if not isinstance(c, (CircleObstacle, StateBox)):
                return f"nmpc cannot express the constraint {type(c).__name__}"
        return None

    @staticmethod
    def estimate(problem: Problem) -> dict:
        n, m, horizon = problem.system.n, problem.system.m, problem.nmpc.horizon
        variables = (horizon + 1) * n + horizon * m
        table = 8 * variables * 6
        return {
            "search_space": f"{horizon}-step multiple-shooting NLP, {variables} variables",
            "search_space_nodes": 0,
            "table_bytes": table,
            "peak_bytes": 2**20 + 100 * table,
            "time_note": "not estimated: it depends on the solver's iterations per step (vmcdp bench measures it)",
        }

    def __init__(self, problem: Problem):
        super().__init__(problem)
        system, cost, cons = problem.system, problem.cost, problem.constraints
        why = self.unavailable(system, cost, cons)
        if why:
            raise ConfigError.single("methods", why)
        for kind, why in missing_casadi_plugins(self.solver_name, problem.nmpc.qp_solver):
            raise ConfigError.single("nmpc.qp_solver" if kind == "qp" else "nmpc.solver", why)
        import casadi as ca

        st = problem.nmpc
        n, m, p, k, horizon = system.n, system.m, system.p, len(system.plan_dims), st.horizon
        self.horizon = horizon
        from vmcdp_cli.planning.baselines.symbolic import to_casadi  # sympy: imported only when NMPC runs

        model = system.symbolic_model()
        xs, us, ts = ca.SX.sym("x", n), ca.SX.sym("u", m), ca.SX.sym("theta", p)
        zs = ca.SX.sym("z_d", k)
        mapping = {s: xs[i] for i, s in enumerate(model.x)} | {s: us[j] for j, s in enumerate(model.u)}
        mapping |= {s: ts[i] for i, s in enumerate(model.theta)}
        step = ca.Function("step", [xs, us, ts], [ca.vertcat(*[to_casadi(e, mapping) for e in model.next_state])])
        lx, lu = self._cost_terms(ca, xs, us, zs)
        state_cost = ca.Function("l_x", [xs, zs], [lx])
        control_cost = ca.Function("l_u", [us], [lu])
        #: (x, u, theta) -> next state, (x, z_d) -> l_x, u -> l_u: the pieces every NMPC solver builds on.
        self.step_function, self.state_cost, self.control_cost = step, state_cost, control_cost
        lbx_x, ubx_x = np.full((horizon + 1, n), -np.inf), np.full((horizon + 1, n), np.inf)
        for box in (c for c in cons.items if isinstance(c, StateBox)):
            lbx_x[1:, list(box.dims)] = np.maximum(lbx_x[1:, list(box.dims)], box.lower)
            ubx_x[1:, list(box.dims)] = np.minimum(ubx_x[1:, list(box.dims)], box.upper)
        self.lbx = self._join(lbx_x, np.tile(system.u_lower, (horizon, 1)))
        self.ubx = self._join(ubx_x, np.tile(system.u_upper, (horizon, 1)))
        self._build_solver(ca)
        self._guess: np.ndarray | None = None
        self._fallbacks = 0

    def _build_solver(self, ca) -> None:
        """IPOPT on the NLP of the module docstring: sets ``self.solver``, ``self.lbg``, ``self.ubg``."""
        system, cons, st = self.problem.system, self.problem.constraints, self.problem.nmpc
        n, m, horizon = system.n, system.m, self.horizon
        step, state_cost, control_cost = self.step_function, self.state_cost, self.control_cost
        ts, zs = ca.SX.sym("theta", system.p), ca.SX.sym("z_d", len(system.plan_dims))
        big_x, big_u = ca.SX.sym("X", n, horizon + 1), ca.SX.sym("U", m, horizon)
        x0 = ca.SX.sym("x0", n)
        dt = system.dt
        objective = 0
        g = [big_x[:, 0] - x0]
        lbg, ubg = [np.zeros(n)], [np.zeros(n)]
        for i in range(horizon):
            objective += dt * (state_cost(big_x[:, i], zs) + control_cost(big_u[:, i]))
            g.append(big_x[:, i + 1] - step(big_x[:, i], big_u[:, i], ts))
            lbg.append(np.zeros(n))
            ubg.append(np.zeros(n))
            for ob in cons.obstacles:
                dims, centre = list(ob.dims), np.asarray(ob.center, dtype=float)
                a, b = big_x[dims, i], big_x[dims, i + 1]
                quarter = ca.sumsqr(b - a) / 4.0
                for end in (a, b):
                    g.append(ca.sumsqr(end - centre) - (ob.radius + st.obstacle_margin) ** 2 - quarter)
                    lbg.append(np.zeros(1))
                    ubg.append(np.full(1, np.inf))
        objective += st.terminal_weight * dt * state_cost(big_x[:, horizon], zs)
        w = ca.vertcat(ca.vec(big_x), ca.vec(big_u))
        params = ca.vertcat(x0, ts, zs)
        opts = {
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "print_time": False,
            "ipopt.max_iter": int(st.max_iter),
            "ipopt.tol": float(st.tol),
            "error_on_fail": False,
        }
        self.solver = ca.nlpsol("nmpc", "ipopt", {"x": w, "p": params, "f": objective, "g": ca.vertcat(*g)}, opts)
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)

    def _cost_terms(self, ca, xs, us, zs):
        """CasADi ``l_x(x, z_d)`` and ``l_u(u)`` of the problem's cost (the proxy for minimum time)."""
        cost, dims = self.problem.cost, list(self.problem.system.plan_dims)
        angles = set(plan_angles(self.problem.system))  # wrapped by atan2(sin, cos), as the planners wrap them
        z = ca.vertcat(*[xs[d] for d in dims])
        e = ca.vertcat(*[
            ca.atan2(ca.sin(zs[a] - z[a]), ca.cos(zs[a] - z[a])) if a in angles else zs[a] - z[a]
            for a in range(len(dims))
        ])  # fmt: skip
        if cost.kind == "quadratic":
            q, r = cost.weights()
            return ca.mtimes([e.T, ca.DM(q), e]), ca.mtimes([us.T, ca.DM(r), us])
        if cost.kind == "minimum_time":
            return ca.sqrt(ca.sumsqr(e) + PROXY_EPS**2), ca.SX(0)
        sym = cost.symbolic_cost()
        mapping = {s: xs[i] for i, s in enumerate(sym.x)} | {s: zs[i] for i, s in enumerate(sym.z_d)}
        for a, i in sym.angle_pairs:  # the branch nearest the command, as ExpressionCost
            mapping[sym.x[i]] = zs[a] - e[a]
        from vmcdp_cli.planning.baselines.symbolic import to_casadi

        return to_casadi(sym.state_part, mapping), to_casadi(sym.control_part, {s: us[j] for j, s in enumerate(sym.u)})

    @property
    def search_space_nodes(self) -> int:
        return 0

    def reset(self) -> None:
        self._guess = None
        self._fallbacks = 0

    def _split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X (N+1, n), U (N, m)) from the decision vector ``[vec X; vec U]``."""
        n, m, horizon = self.problem.system.n, self.problem.system.m, self.horizon
        return w[: n * (horizon + 1)].reshape(horizon + 1, n), w[n * (horizon + 1) :].reshape(horizon, m)

    def _join(self, big_x: np.ndarray, big_u: np.ndarray) -> np.ndarray:
        """The decision vector of X (N+1, n) and U (N, m): the inverse of :meth:`_split`."""
        return np.concatenate([np.ravel(big_x), np.ravel(big_u)])

    def _initial_guess(self, x: np.ndarray, z_d: np.ndarray, theta_hat: np.ndarray) -> np.ndarray:
        """Rollout of the saturated ID law toward the command on the nominal model."""
        system = self.problem.system
        xs, us = [x], []
        for _ in range(self.horizon):
            u, _ = system.id_control(xs[-1][None], z_d, theta_hat)
            us.append(u[0])
            xs.append(system.step(xs[-1][None], u, theta_hat)[0])
        return self._join(np.array(xs), np.array(us))

    def _shifted(self, w: np.ndarray) -> np.ndarray:
        """The plan ``w`` one step later: every state and control moved up one, the last repeated."""
        big_x, big_u = self._split(w)
        big_x = np.vstack([big_x[1:], big_x[-1:]])
        big_u = np.vstack([big_u[1:], big_u[-1:]])
        return self._join(big_x, big_u)

    def _violation(self, w: np.ndarray, g: np.ndarray) -> float:
        over = np.concatenate([self.lbg - g, g - self.ubg, self.lbx - w, w - self.ubx])
        return float(np.max(over, initial=0.0))

    def _solve(self, guess: np.ndarray, params: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, str, int]:
        """Solve the program from ``guess``: (w, g(w), success, status, iterations)."""
        try:
            sol = self.solver(x0=guess, p=params, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        except RuntimeError as exc:
            raise SimulationError(f"{self.name}: {self.solver_label} stopped with an error: {exc}") from None
        stats = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        g = np.asarray(sol["g"]).ravel()
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False))
        iterations = int(stats.get("iter_count", 0))
        return w, g, success, status, iterations

    def plan(self, x, z_d, theta_hat):
        system = self.problem.system
        x = np.asarray(x, dtype=float)
        z_d = np.asarray(z_d, dtype=float)
        theta_hat = np.asarray(theta_hat, dtype=float)
        guess = self._initial_guess(x, z_d, theta_hat) if self._guess is None else self._guess.copy()
        guess[: system.n] = x
        params = np.concatenate([x, theta_hat, z_d])
        w, g, success, status, iterations = self._solve(guess, params)
        finite = bool(np.all(np.isfinite(w)) and np.all(np.isfinite(g)))
        violation = self._violation(w, g) if finite else float("inf")
        usable = np.all(np.isfinite(w)) and (success or violation <= self.problem.nmpc.constraint_tol)
        if usable:
            self._fallbacks = 0
            self._guess = self._shifted(w)
            u = system.saturate(self._split(w)[1][0])
            feasible = True
        else:
            if self._guess is None or self._fallbacks >= self.horizon:
                raise SimulationError(
                    f"{self.name}: {self.solver_label} found no feasible plan ({status}) from state "
                    f"{np.round(x, 6).tolist()} "
                    + ("with no previous plan to fall back on" if self._guess is None else
                       f"for {self._fallbacks + 1} steps in a row")
                )  # fmt: skip
            self._fallbacks += 1
            u = system.saturate(self._split(self._guess)[1][0])  # the previous plan's next control
            self._guess = self._shifted(self._guess)
            feasible = False
        self._table_bytes = w.nbytes + g.nbytes + guess.nbytes + self.lbx.nbytes * 2 + self.lbg.nbytes * 2
        nxt = system.step(x[None], u[None], theta_hat)[0]
        info = PlanInfo(iterations, success, self.horizon, system.project(nxt), feasible=feasible)
        info.extra[f"{self.solver_name}_status"] = status
        info.extra["plan_violation"] = violation
        if not feasible:
            info.extra["fallback"] = "previous_plan"
        return u, info
