"""The closed loop of Algorithm 1: plan on the estimate, step the true plant, adapt, repeat.

The simulator is a client of :class:`vmcdp_cli.control.controller.Controller` (the same object a user
puts in their own loop); it adds the true plant, the constraint checks, the rows and the totals.
At every step ``t_i``:

1. ``u = controller.act(x, t=t_i)``: ``planner.plan(x, z_d(t_i), theta_hat)`` (timed with
   ``perf_counter`` around the planner only), with ``z_d`` the first waypoint not yet reached
   (``command.waypoints``), then the command;
2. ``x_pred = F(x, theta_hat) + G(x, theta_hat) u`` and ``x_next`` from the true
   parameters;
3. the executed segment ``x -> x_next`` is checked against every state
   constraint: a crossing sets the status ``constraint_violated`` (the run goes
   on, is never ``reached``, and the CLI exits 1);
4. ``L = T l(x, u)`` is added to the performance index;
5. ``controller.observe(x, u, x_next)``: ``theta_hat`` takes one guarded eq. 40 step and the
   waypoint reached is passed.

The status says whether the method achieved its task (:func:`outcome_status`): ``complete``
only when the command was reached (``reached``: within ``simulation.target_tol`` at the end,
or on arrival when the run stops there) with at most half of the executed steps on a fallback
(:data:`FALLBACK_MAJORITY`); ``not_reached`` otherwise, with the reason in ``MethodSummary.reason``.

The state grid is the discretisation of the dynamic-programming methods (:data:`GRID_METHODS`):
only their runs stop when the state stays off it (``simulation.max_off_grid_steps``); for LQR and
NMPC the grid is no constraint (an explicit ``constraints.state_bounds`` is one).

Compiled kernels are warmed up before step 0. The planner's peak memory is
measured under ``tracemalloc`` in a separate, untimed call on the step-0 inputs,
after which the planner is reset; every step, step 0 included, is then timed
without tracing (``plan_s_first`` reports step 0 on its own).
"""

from __future__ import annotations

import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from vmcdp_cli.control.scenario import Scenario
from vmcdp_cli.errors import SimulationError
from vmcdp_cli.methods import PAPER_NAMES
from vmcdp_cli.control.controller import Controller
from vmcdp_cli.planning.fallback import NoSafeControlError
from vmcdp_cli.model.tracking import tracking_error


#: A method ends ``not_reached`` when more than this fraction of its executed steps used a fallback
#: (the constraint-safe fallback of the ID methods, NMPC's previous plan): "most steps on the fallback".
FALLBACK_MAJORITY = 0.5
#: The methods the state grid discretises (their runs stop when the state stays off it).
GRID_METHODS = PAPER_NAMES  # the paper's three dynamic-programming methods, from the registry

#: PlanInfo.extra entries passed on with each step's row (not written to trajectory.csv).
WORK_COUNTERS = ("pairs_visited", "blocks_bounded", "evaluation_sweeps")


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
    cols += [f"reference{i}" for i in range(k)]
    cols += ["waypoint", "fallback", "violated"]
    cols += ["plan_violation"]  # NMPC: largest constraint violation of the solver's point (NaN elsewhere)
    cols += [f"clearance_{o.name}" for o in scenario.problem.constraints.obstacles]
    if scenario.plant is not None:  # a gymnasium plant (issue 27): the environment's own columns, beside vmcdp's
        cols += ["episode", "episode_step", "reward", "return_to_date", "terminated", "truncated"]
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
    #: sums of the WORK_COUNTERS the planner reported, and the steps that reported them
    work_totals: dict[str, float] = field(default_factory=dict)
    work_steps: int = 0
    rejected_updates: int = 0
    infeasible_steps: int = 0
    fallback_steps: int = 0
    violating_steps: int = 0
    first_violation: str = ""
    reached: bool = False
    arrival_time: float = float("nan")
    param_error_initial: float = float("nan")
    param_error_final: float = float("nan")
    min_clearance: dict[str, float] = field(default_factory=dict)
    warm_start: bool = True
    status: str = "complete"
    reason: str = ""

    def _work_mean(self, key: str) -> float:
        """Mean per planning step of a work counter (NaN unless every step reported it)."""
        if key not in self.work_totals or self.work_steps != self.steps or not self.steps:
            return float("nan")
        return self.work_totals[key] / self.steps

    def row(self) -> dict:
        times = np.asarray(self.plan_times)
        timed = times  # step 0 included: compilation is warmed up and tracing is done before it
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
            "evaluation_sweeps_mean": self._work_mean("evaluation_sweeps"),
            "pairs_visited_mean": self._work_mean("pairs_visited"),
            "rejected_updates": self.rejected_updates,
            "infeasible_steps": self.infeasible_steps,
            "fallback_steps": self.fallback_steps,
            "violating_steps": self.violating_steps,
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
    planner=None,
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
    planner : Planner, optional
        Plan with this one instead of ``make_planner(method, problem)`` (the exported C
        controller of ``--backend c``, :class:`vmcdp_cli.export.library.CPlanner`).

    Returns
    -------
    MethodSummary

    Raises
    ------
    SimulationError
        Non-finite state, control or cost, a state that stays off the grid, or no control
        whose nominal step is constraint-free (nothing violating is executed). Rows
        written before the failure are kept. A constraint crossed by an executed step is
        no exception: the summary's status says ``constraint_violated``.
    """
    problem = scenario.problem
    system, cost = problem.system, problem.cost
    controller = Controller(scenario, method, planner)
    planner = controller.planner
    spec = scenario.simulation
    constraints = problem.constraints
    obstacles = constraints.obstacles
    summary = MethodSummary(method=method, search_space_nodes=planner.search_space_nodes)
    summary.warm_start = problem.settings.warm_start
    summary.min_clearance = {o.name: float("inf") for o in obstacles}
    x = scenario.initial_state.copy()
    theta_true = scenario.theta_true
    has_params = system.p > 0
    k = len(system.plan_dims)
    dims = scenario.error_dims or tuple(range(k))
    last_command_time = float(scenario.command_times[-1])
    summary.param_error_initial = (
        float(np.linalg.norm(controller.theta_hat - theta_true)) if has_params else float("nan")
    )
    total = 0.0
    off_grid = 0
    rejected_run = 0
    max_rejections = scenario.max_consecutive_rejections
    for o in obstacles:
        summary.min_clearance[o.name] = float(o.clearance(x[None])[0])

    def fail(message: str) -> SimulationError:
        summary.status = "failed"
        summary.performance_index = total
        return SimulationError(f"{method}: {message}", summary)

    controller.warm_up(x, t=0.0)  # JIT compilation stays out of timed/traced steps
    # peak memory of the planner's step 0, measured untimed (the planner alone, as the steps are timed);
    # reset() returns the controller to its fresh state
    tracemalloc.start()
    tracemalloc.reset_peak()
    try:
        planner.plan(x, controller.command_at(0.0), controller.theta_hat)
        summary.peak_bytes = int(tracemalloc.get_traced_memory()[1])
    except NoSafeControlError:
        summary.peak_bytes = int(tracemalloc.get_traced_memory()[1])
    finally:
        tracemalloc.stop()
    controller.reset()
    for step in range(scenario.steps):
        t = step * system.dt
        theta_hat = controller.theta_hat
        waypoint = controller.waypoint
        try:
            u = controller.act(x, t=t)
        except NoSafeControlError as exc:
            raise fail(f"step {step} (t = {t:.3f} s): {exc}; the run stops before executing a violating step") from None
        step_info = controller.last_info
        info, z_d, elapsed = step_info.plan, step_info.command, step_info.plan_s
        summary.plan_times.append(elapsed)
        summary.table_bytes = max(summary.table_bytes, planner.table_bytes)
        x_next = system.step(x[None], u[None], theta_true)[0]
        stage = float(cost.stage(x[None], u[None], z_d, system.dt)[0])
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(x_next)) and np.isfinite(stage)):
            raise fail(f"non-finite state or control at step {step} (t = {t:.3f} s)")
        total += stage
        rejected = controller.observe(x, u, x_next)  # one guarded eq. 40 step, and the waypoint progress
        violated = [c.name for c in constraints.items if c.segment_violated(x[None], x_next[None])[0]]
        if violated:
            summary.violating_steps += 1
            if summary.status == "complete":
                summary.status = "constraint_violated"
                summary.first_violation = (
                    f"the executed step {step} (t = {t:.3f} s) crossed {', '.join(violated)}"
                )
        row = {"method": method, "step": step, "t": t}
        row.update({f"x{i}": v for i, v in enumerate(x)})
        row.update({f"xd{i}": v for i, v in enumerate(z_d)})
        row.update({f"u{i}": v for i, v in enumerate(u)})
        row.update({f"theta{i}": v for i, v in enumerate(theta_hat)})
        row.update({f"theta_err{i}": v for i, v in enumerate(theta_hat - theta_true)})
        # which fallback chose the control: the ID methods name theirs; any other infeasible plan
        # (NMPC: IPOPT found none) applied its planner's own substitute
        fallback = step_info.fallback
        target = info.target if info.target is not None else np.full(len(z_d), np.nan)
        row.update({f"target{i}": v for i, v in enumerate(target)})
        reference = info.reference if info.reference is not None else np.full(k, np.nan)
        row.update({f"reference{i}": v for i, v in enumerate(reference)})
        error = float(tracking_error(system, system.project(x), z_d, dims))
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
            waypoint=waypoint,
            fallback=fallback,
            violated=";".join(violated),
            plan_violation=info.extra.get("plan_violation", float("nan")),
        )
        for o in obstacles:
            c = float(o.segment_clearance(x[None], x_next[None])[0])
            row[f"clearance_{o.name}"] = c
            summary.min_clearance[o.name] = min(summary.min_clearance[o.name], c)
        # work counters a planner reports (VI: pairs visited, blocks bounded) reach the row callback;
        # trajectory.csv keeps its fixed columns, the benchmark reads them
        row.update({k: v for k, v in info.extra.items() if k in WORK_COUNTERS})
        for key in WORK_COUNTERS:
            if key in info.extra:
                summary.work_totals[key] = summary.work_totals.get(key, 0.0) + float(info.extra[key])
        summary.work_steps += 1 if any(key in info.extra for key in WORK_COUNTERS) else 0
        write_row(row)
        summary.steps = step + 1
        summary.sweeps_total += info.sweeps
        summary.nonconverged_steps += 0 if info.converged else 1
        summary.all_converged &= bool(info.converged)
        summary.rejected_updates += 1 if rejected else 0
        summary.infeasible_steps += 0 if info.feasible else 1
        summary.fallback_steps += 1 if fallback else 0
        x = x_next
        rejected_run = rejected_run + 1 if rejected else 0
        if rejected_run >= max_rejections:
            raise fail(
                f"the parameter estimate diverged: {rejected_run} updates in a row were refused "
                f"(last: {rejected}) at step {step}"
            )
        if on_step is not None:
            on_step(step + 1, scenario.steps)
        if method not in GRID_METHODS or problem.state_grid.contains(system.project(x)):
            off_grid = 0
        else:
            off_grid += 1
            if off_grid >= spec.max_off_grid_steps:
                raise fail(
                    f"the state left the grid at step {step + 2 - off_grid} and did not come back "
                    f"within {spec.max_off_grid_steps} steps"
                )
        # the controller passes the waypoints (observe); arrival counts at the final command only
        within = float(tracking_error(system, system.project(x), z_d, dims)) <= spec.target_tol
        if waypoint < 0 and within and t + 1e-12 >= last_command_time and np.isnan(summary.arrival_time):
            # first arrival at the final command, recorded whether or not the run stops there
            summary.arrival_time = (step + 1) * system.dt
            if spec.stop_at_target:
                break
    summary.performance_index = total
    z_final = system.project(x)
    summary.final_error = float(tracking_error(system, z_final, scenario.command(summary.steps * system.dt), dims))
    arrived = not np.isnan(summary.arrival_time)
    if spec.stop_at_target:
        summary.reached = arrived
    else:
        summary.reached = arrived and summary.final_error <= spec.target_tol
    if summary.status == "constraint_violated":
        summary.reached = False
    summary.param_error_final = float(np.linalg.norm(controller.theta_hat - theta_true)) if has_params else float("nan")
    summary.status, summary.reason = outcome_status(summary, spec.target_tol, spec.stop_at_target,
                                                    last_command_time, system.dt)  # fmt: skip
    if summary.status == "constraint_violated":
        summary.reason = summary.first_violation
    return summary


#: Statuses of a method whose closed loop ran to its end (every step run, whether or not it did its task); what
#: ``vmcdp compare`` tabulates and ``vmcdp bench --startup`` keeps. ``failed`` and ``interrupted`` stopped partway.
RAN_TO_THE_END = ("complete", "not_reached", "constraint_violated")


def outcome_status(
    summary: MethodSummary, target_tol: float, stop_at_target: bool, last_command_time: float | None = None,
    dt: float = 0.0,
) -> tuple[str, str]:  # fmt: skip
    """The status a finished closed loop ends with, and why when it is not ``complete``.

    Parameters
    ----------
    summary : MethodSummary
        Totals of a loop that ran to its end (``reached``, ``final_error``, ``steps``,
        ``fallback_steps`` and a status so far of ``complete`` or ``constraint_violated``).
    target_tol : float
        ``simulation.target_tol``.
    stop_at_target : bool
        ``simulation.stop_at_target``: reaching means arriving once (the run stopped there),
        otherwise being within ``target_tol`` at the end as well.
    last_command_time, dt : float, optional
        The time of the last command step and the time step: a run that ends before the last command
        is issued is said so in the reason.

    Returns
    -------
    (status, reason)
        ``constraint_violated`` is kept; else ``not_reached`` when the command was not reached, or when
        more than :data:`FALLBACK_MAJORITY` of the executed steps used a fallback (the method's own plan
        did not do the task); else ``complete`` with an empty reason.
    """
    if summary.status != "complete":
        return summary.status, summary.reason
    if not summary.reached:
        if last_command_time is not None and last_command_time >= summary.steps * dt - 1e-12:
            return "not_reached", (
                f"the command was not reached: the run ended (t = {summary.steps * dt:g} s) before its last "
                f"command (t = {last_command_time:g} s) was issued"
            )
        if stop_at_target or np.isnan(summary.arrival_time):
            where = "never came within" if np.isnan(summary.arrival_time) else "was not within"
        else:
            where = "arrived but was not within"
        return "not_reached", (
            f"the command was not reached: the state {where} simulation.target_tol = {target_tol:g} of it "
            f"(final error {summary.final_error:.4g})"
        )
    if summary.steps and summary.fallback_steps > FALLBACK_MAJORITY * summary.steps:
        return "not_reached", (
            f"{summary.fallback_steps} of {summary.steps} steps used the fallback (more than "
            f"{FALLBACK_MAJORITY:.0%}): the method's own plan did not reach the command"
        )
    return "complete", ""
