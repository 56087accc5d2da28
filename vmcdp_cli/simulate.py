"""The closed loop of Algorithm 1: plan on the estimate, step the true plant, adapt, repeat.

At every step ``t_i``:

1. ``u, info = planner.plan(x, z_d(t_i), theta_hat)`` (timed with ``perf_counter``
   around the planner only);
2. ``x_pred = F(x, theta_hat) + G(x, theta_hat) u`` and ``x_next`` from the true
   parameters;
3. ``L = T l(x, u)`` is added to the performance index;
4. ``theta_hat`` takes one guarded eq. 40 step.

Compiled kernels are warmed up before step 0. Step 0 runs under ``tracemalloc``
to measure the planner's peak memory; because that slows it and absorbs the
remaining one-time costs, the timing statistics exclude it whenever more than
one step was run.
"""

from __future__ import annotations

import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .config import Scenario
from .errors import SimulationError
from .solvers import make_planner


def trajectory_columns(scenario: Scenario) -> list[str]:
    """Column names of trajectory.csv for a scenario."""
    system = scenario.problem.system
    k = len(system.plan_dims)
    p = system.p
    cols = ["method", "step", "t"]
    cols += [f"x{i}" for i in range(system.n)]
    cols += [f"xd{i}" for i in range(k)]
    cols += [f"u{i}" for i in range(system.m)]
    cols += [f"theta{i}" for i in range(p)]
    cols += [f"theta_err{i}" for i in range(p)]
    cols += [f"target{i}" for i in range(k)]
    cols += ["pcp", "plan_s", "sweeps", "converged", "lookahead_steps", "feasible", "stage_cost", "cost_to_date"]
    cols += ["error_norm", "param_error", "adapt_rejected"]
    cols += [f"clearance_{o.name}" for o in scenario.problem.constraints.obstacles]
    return cols


@dataclass
class MethodSummary:
    """Per-method totals; one row of summary.csv."""

    method: str
    steps: int = 0
    performance_index: float = 0.0
    plan_times: list[float] = field(default_factory=list)
    table_bytes: int = 0
    peak_bytes: int = 0
    search_space_nodes: int = 0
    final_error: float = float("nan")
    all_converged: bool = True
    nonconverged_steps: int = 0
    sweeps_total: int = 0
    rejected_updates: int = 0
    infeasible_steps: int = 0
    reached: bool = False
    arrival_time: float = float("nan")
    param_error_initial: float = float("nan")
    param_error_final: float = float("nan")
    min_clearance: dict[str, float] = field(default_factory=dict)
    warm_start: bool = True
    status: str = "complete"

    def row(self) -> dict:
        times = np.asarray(self.plan_times)
        timed = times[1:] if len(times) > 1 else times
        out = {
            "method": self.method,
            "status": self.status,
            "steps": self.steps,
            "performance_index": self.performance_index,
            "plan_s_mean": float(np.mean(timed)) if len(timed) else float("nan"),
            "plan_s_median": float(np.median(timed)) if len(timed) else float("nan"),
            "plan_s_max": float(np.max(timed)) if len(timed) else float("nan"),
            "plan_s_first": float(times[0]) if len(times) else float("nan"),
            "timed_steps": len(timed),
            "table_bytes": self.table_bytes,
            "peak_bytes": self.peak_bytes,
            "search_space_nodes": self.search_space_nodes,
            "final_error": self.final_error,
            "converged": self.all_converged,
            "nonconverged_steps": self.nonconverged_steps,
            "sweeps_mean": self.sweeps_total / max(self.steps, 1),
            "rejected_updates": self.rejected_updates,
            "infeasible_steps": self.infeasible_steps,
            "reached": self.reached,
            "arrival_time": self.arrival_time,
            "param_error_initial": self.param_error_initial,
            "param_error_final": self.param_error_final,
            "warm_start": self.warm_start,
        }
        for name, value in self.min_clearance.items():
            out[f"min_clearance_{name}"] = value
        return out


def simulate(
    scenario: Scenario,
    method: str,
    write_row: Callable[[dict], None],
    on_step: Callable[[int, int], None] | None = None,
) -> MethodSummary:
    """Run the closed loop for one method, writing each step's row as it is produced.

    Parameters
    ----------
    scenario : Scenario
    method : {"vi", "id-vi", "id-vmc-vi"}
    write_row : callable
        Receives one dict per step (keys of :func:`trajectory_columns`).
    on_step : callable, optional
        ``on_step(step, total)`` after each step, for progress display.

    Returns
    -------
    MethodSummary

    Raises
    ------
    SimulationError
        Non-finite state, control or cost, or a state that stays off the grid.
        Rows written before the failure are kept.
    """
    problem = scenario.problem
    system, cost = problem.system, problem.cost
    planner = make_planner(method, problem)
    spec = scenario.spec.simulation
    obstacles = problem.constraints.obstacles
    summary = MethodSummary(method=method, search_space_nodes=planner.search_space_nodes)
    summary.warm_start = problem.settings.warm_start
    summary.min_clearance = {o.name: float("inf") for o in obstacles}
    x = scenario.initial_state.copy()
    theta_hat = scenario.theta_initial.copy()
    theta_hat.flags.writeable = False
    theta_true = scenario.theta_true
    has_params = system.p > 0
    summary.param_error_initial = float(np.linalg.norm(theta_hat - theta_true)) if has_params else float("nan")
    total = 0.0
    off_grid = 0
    rejected_run = 0
    max_rejections = scenario.spec.adaptation.max_consecutive_rejections
    for o in obstacles:
        summary.min_clearance[o.name] = float(o.clearance(x[None])[0])
    planner.warm_up(x, scenario.command(0.0), theta_hat)  # JIT compilation stays out of timed/traced steps
    for step in range(scenario.steps):
        t = step * system.dt
        z_d = scenario.command(t)
        if step == 0:
            tracemalloc.start()
            tracemalloc.reset_peak()
        start = time.perf_counter()
        u, info = planner.plan(x, z_d, theta_hat)
        elapsed = time.perf_counter() - start
        if step == 0:
            summary.peak_bytes = int(tracemalloc.get_traced_memory()[1])
            tracemalloc.stop()
        summary.plan_times.append(elapsed)
        summary.table_bytes = max(summary.table_bytes, planner.table_bytes)
        u = np.asarray(u, dtype=float)
        x_pred = system.step(x[None], u[None], theta_hat)[0]
        x_next = system.step(x[None], u[None], theta_true)[0]
        stage = float(cost.stage(x[None], u[None], z_d)[0])
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(x_next)) and np.isfinite(stage)):
            summary.status = "failed"
            summary.performance_index = total
            raise SimulationError(f"{method}: non-finite state or control at step {step} (t = {t:.3f} s)", summary)
        total += stage
        theta_new, rejected = scenario.adaptation.update(system, theta_hat, x, info.target, x_next, x_pred)
        row = {"method": method, "step": step, "t": t}
        row.update({f"x{i}": v for i, v in enumerate(x)})
        row.update({f"xd{i}": v for i, v in enumerate(z_d)})
        row.update({f"u{i}": v for i, v in enumerate(u)})
        row.update({f"theta{i}": v for i, v in enumerate(theta_hat)})
        row.update({f"theta_err{i}": v for i, v in enumerate(theta_hat - theta_true)})
        target = info.target if info.target is not None else np.full(len(z_d), np.nan)
        row.update({f"target{i}": v for i, v in enumerate(target)})
        error = float(np.linalg.norm(system.project(x) - z_d))
        row.update(
            pcp=info.pcp,
            plan_s=elapsed,
            sweeps=info.sweeps,
            converged=info.converged,
            lookahead_steps=info.lookahead_steps,
            feasible=info.feasible,
            stage_cost=stage,
            cost_to_date=total,
            error_norm=error,
            param_error=float(np.linalg.norm(theta_hat - theta_true)) if has_params else float("nan"),
            adapt_rejected=rejected,
        )
        for o in obstacles:
            c = float(o.segment_clearance(x[None], x_next[None])[0])
            row[f"clearance_{o.name}"] = c
            summary.min_clearance[o.name] = min(summary.min_clearance[o.name], c)
        write_row(row)
        summary.steps = step + 1
        summary.sweeps_total += info.sweeps
        summary.nonconverged_steps += 0 if info.converged else 1
        summary.all_converged &= bool(info.converged)
        summary.rejected_updates += 1 if rejected else 0
        summary.infeasible_steps += 0 if info.feasible else 1
        theta_hat = theta_new
        x = x_next
        rejected_run = rejected_run + 1 if rejected else 0
        if rejected_run >= max_rejections:
            summary.status = "failed"
            summary.performance_index = total
            raise SimulationError(
                f"{method}: the parameter estimate diverged: {rejected_run} updates in a row were refused "
                f"(last: {rejected}) at step {step}",
                summary,
            )
        if on_step is not None:
            on_step(step + 1, scenario.steps)
        if problem.state_grid.contains(system.project(x)):
            off_grid = 0
        else:
            off_grid += 1
            if off_grid >= spec.max_off_grid_steps:
                summary.status = "failed"
                summary.performance_index = total
                raise SimulationError(
                    f"{method}: the state left the grid at step {step + 2 - off_grid} and did not come back "
                    f"within {spec.max_off_grid_steps} steps",
                    summary,
                )
        if np.linalg.norm(system.project(x) - z_d) <= spec.target_tol and not summary.reached:
            if spec.stop_at_target:
                summary.reached = True
                summary.arrival_time = (step + 1) * system.dt
                break
    summary.performance_index = total
    z_final = system.project(x)
    summary.final_error = float(np.linalg.norm(z_final - scenario.command((summary.steps) * system.dt)))
    if not spec.stop_at_target:
        summary.reached = summary.final_error <= spec.target_tol
    summary.param_error_final = float(np.linalg.norm(theta_hat - theta_true)) if has_params else float("nan")
    return summary
