"""Pre-flight of ``validate`` and ``run --dry-run`` (issue 24): can each method move, and how long will it take?

For every method, a short closed loop on the *nominal* model (the initial estimate of the parameters is
taken as the truth, nothing is adapted) from the initial state toward the first waypoint or command:

* **ID-VI and ID-VMC-VI**: up to :data:`PREFLIGHT_STEPS` steps (fewer once :data:`PREFLIGHT_BUDGET_S` of
  planning time is spent, at least one). A warning says when the method *cannot move toward the
  command*: more than :data:`vmcdp_cli.experiment.simulate.FALLBACK_MAJORITY` of those steps had no feasible candidate
  and used the fallback; or the distance to go (around blocking obstacles,
  :func:`.solvers.fallback.distance_to_go`), continued at the rate of the later half of those steps, would not come within
  ``simulation.target_tol`` before the run ends (a pendulum chattering at the bottom); or no admissible
  control kept the step clear of the constraints.
* **LQR and NMPC**: the same loop, for their time per step only.
* **VI**: a planning step may run up to ``solver.max_sweeps`` value-iteration sweeps over the whole
  state x action space (minutes in 4-6 dimensions), so it is timed on the real problem with the sweeps per
  step capped at :data:`VI_CALIBRATION_SWEEPS`: the time per sweep is measured, and a step is estimated as
  one sweep (a warm-started step that has converged) to ``max_sweeps`` sweeps.

Every time is measured here, on this machine, after the kernels were compiled (``warm_up``); the time per
run is the median time per step times the run's steps. A run estimated at more than
:data:`LONG_RUN_S` gets a warning (for VI: when even one sweep per step would take that long).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from vmcdp_cli.control.scenario import Scenario
from vmcdp_cli.errors import SimulationError
from vmcdp_cli.formatting import format_seconds
from vmcdp_cli.planning import make_planner
from vmcdp_cli.planning.fallback import NoSafeControlError, distance_to_go
from vmcdp_cli.model.tracking import cost_tracked_dims

#: Planning steps of the nominal pre-flight loop, at most.
PREFLIGHT_STEPS = 10
#: Planning seconds after which a method's pre-flight loop stops (after the step that passed it).
PREFLIGHT_BUDGET_S = 10.0
#: Value-iteration sweeps per step in VI's timing (the real problem, sweeps capped).
VI_CALIBRATION_SWEEPS = 3
#: A run estimated to take longer than this is warned about.
LONG_RUN_S = 3600.0
ID_METHODS = ("id-vi", "id-vmc-vi")


@dataclass
class MethodPreflight:
    """What the pre-flight found for one method.

    Attributes
    ----------
    method : str
    steps : int
        Nominal steps planned.
    fallback_steps : int
        Of those, the steps with no feasible candidate (the fallback chose the control).
    distance_start, distance_end : float
        Distance to go (planning coordinates, around blocking obstacles) before and after the steps.
    seconds_per_step : float
        Median measured planning time per step (VI: per sweep, see ``per_sweep``).
    seconds_per_run : tuple of float
        Estimated (low, high) planning time of the whole run; equal for all but VI.
    per_sweep : bool
        VI only: ``seconds_per_step`` is the time of one sweep.
    stopped : str
        Why the loop stopped early (an exception's message), or empty.
    warnings : list of str
    """

    method: str
    steps: int = 0
    fallback_steps: int = 0
    distance_start: float = float("nan")
    distance_end: float = float("nan")
    distances: list[float] = dataclasses.field(default_factory=list)
    seconds_per_step: float = float("nan")
    seconds_per_run: tuple[float, float] = (float("nan"), float("nan"))
    per_sweep: bool = False
    stopped: str = ""
    warnings: list[str] = dataclasses.field(default_factory=list)

    def line(self, scenario: Scenario) -> str:
        """One line for the terminal: the method's time estimate and what its nominal steps did."""
        low, high = self.seconds_per_run
        if not self.steps:
            return f"{self.method}: not timed, its first nominal step stopped ({self.stopped})"
        if self.per_sweep:
            sweeps = scenario.problem.settings.max_sweeps
            text = (f"{self.method}: {format_seconds(self.seconds_per_step)} per value-iteration sweep (timed here); "
                    f"a step runs 1 to {sweeps} sweeps: {format_seconds(self.seconds_per_step)} - "
                    f"{format_seconds(self.seconds_per_step * sweeps)} per step, "
                    f"{format_seconds(low)} - {format_seconds(high)} per run of {scenario.steps} steps")  # fmt: skip
        else:
            text = (f"{self.method}: {format_seconds(self.seconds_per_step)} per step (median of {self.steps} timed "
                    f"here), about {format_seconds(low)} per run of {scenario.steps} steps")  # fmt: skip
        if self.method in ID_METHODS:
            text += (f"; nominal pre-flight: {self.fallback_steps} of {self.steps} steps on the fallback, distance "
                     f"to go {self.distance_start:.4g} -> {self.distance_end:.4g}")  # fmt: skip
        if self.stopped:
            text += f"; stopped at {self.stopped}"
        return text


def _goal(scenario: Scenario, t: float) -> np.ndarray:
    return scenario.waypoints[0] if len(scenario.waypoints) else scenario.command(t)


def _capped(scenario: Scenario, max_sweeps: int):
    """The scenario's problem with at most ``max_sweeps`` value-iteration sweeps per step."""
    problem = scenario.problem
    settings = dataclasses.replace(problem.settings, max_sweeps=min(max_sweeps, problem.settings.max_sweeps))
    return dataclasses.replace(problem, settings=settings)


def preflight_method(scenario: Scenario, method: str) -> MethodPreflight:
    """Time ``method`` on this machine and, for an ID method, check that it moves toward the command."""
    result = MethodPreflight(method)
    is_vi = method == "vi"
    problem = _capped(scenario, VI_CALIBRATION_SWEEPS) if is_vi else scenario.problem
    system = problem.system
    planner = make_planner(method, problem)
    x = scenario.initial_state.copy()
    theta = scenario.theta_initial.copy()
    k = len(system.plan_dims)
    dims = scenario.error_dims or cost_tracked_dims(problem.cost, k)
    z_d = _goal(scenario, 0.0)
    result.distance_start = float(distance_to_go(problem, system.project(x)[None], z_d, dims)[0])
    planner.warm_up(x, z_d, theta)
    times, sweeps = [], []
    spent = 0.0
    limit = 2 if is_vi else PREFLIGHT_STEPS
    for step in range(min(limit, scenario.steps)):
        z_d = _goal(scenario, step * system.dt)
        start = time.perf_counter()
        try:
            u, info = planner.plan(x, z_d, theta)
        except (NoSafeControlError, SimulationError) as exc:
            result.stopped = f"step {step}: {exc}"
            break
        elapsed = time.perf_counter() - start
        times.append(elapsed)
        sweeps.append(max(int(info.sweeps), 1))
        spent += elapsed
        result.steps += 1
        result.fallback_steps += 0 if info.feasible else 1
        x = system.step(x[None], np.asarray(u, dtype=float)[None], theta)[0]
        if not np.all(np.isfinite(x)):
            result.stopped = f"step {step}: the nominal state became non-finite"
            break
        result.distances.append(float(distance_to_go(problem, system.project(x)[None], z_d, dims)[0]))
        if spent > PREFLIGHT_BUDGET_S and not is_vi:
            break
    result.distance_end = float(distance_to_go(problem, system.project(x)[None], z_d, dims)[0]) if result.steps else result.distance_start
    if times:
        if is_vi:
            result.per_sweep = True
            result.seconds_per_step = float(np.sum(times) / np.sum(sweeps))
            max_sweeps = scenario.problem.settings.max_sweeps
            result.seconds_per_run = (result.seconds_per_step * scenario.steps,
                                      result.seconds_per_step * max_sweeps * scenario.steps)  # fmt: skip
        else:
            result.seconds_per_step = float(np.median(times))
            result.seconds_per_run = (result.seconds_per_step * scenario.steps,) * 2
    result.warnings = _warnings(scenario, result)
    return result


def _warnings(scenario: Scenario, r: MethodPreflight) -> list[str]:
    from vmcdp_cli.experiment.simulate import FALLBACK_MAJORITY

    out = []
    if r.method in ID_METHODS:
        why = ""
        if r.stopped:
            why = f"its nominal closed loop stopped at {r.stopped}"
        elif r.steps and r.fallback_steps > FALLBACK_MAJORITY * r.steps:
            why = (f"{r.fallback_steps} of its first {r.steps} nominal steps had no feasible candidate (the ID law "
                   "reaches none of its states-to-reach) and ran on the fallback")  # fmt: skip
        elif r.steps and not _on_course(scenario, r):
            why = (f"in its first {r.steps} nominal steps the distance to go went {r.distance_start:.4g} -> "
                   f"{r.distance_end:.4g}: at that rate it would not arrive within the run's {scenario.steps} steps")  # fmt: skip
        if why:
            out.append(f"pre-flight: {r.method} cannot move toward the command: {why}; a problem that must first "
                       "move away from the command (a swing-up, a detour) or whose ID law saturates is outside what "
                       "its candidates reach; expect status not_reached")  # fmt: skip
    low, high = r.seconds_per_run
    if np.isfinite(low) and low > LONG_RUN_S:
        out.append(f"pre-flight: {r.method} is estimated to take {'at least ' if r.per_sweep else ''}"
                   f"{format_seconds(low)} per run ({scenario.steps} steps), more than an hour")  # fmt: skip
    elif r.per_sweep and np.isfinite(high) and high > LONG_RUN_S:
        out.append(f"pre-flight: {r.method} may take up to {format_seconds(high)} per run if its steps need "
                   f"{scenario.problem.settings.max_sweeps} sweeps (solver.max_sweeps), more than an hour")  # fmt: skip
    return out


def _on_course(scenario: Scenario, r: MethodPreflight) -> bool:
    """Whether the pre-flight's nominal steps, continued at the rate of their later half, arrive within
    ``simulation.target_tol`` of the command before the run ends (linear extrapolation of the distance to go)."""
    tol = scenario.simulation.target_tol
    if r.distance_end <= tol:
        return True
    # the rate of the later half of the steps: a system starting at rest gains speed (a double integrator's
    # distance falls quadratically at first), a chattering one does not
    path = [r.distance_start, *r.distances]
    half = len(path) // 2
    rate = (path[half] - path[-1]) / max(len(path) - 1 - half, 1)
    if not rate > 0.0:
        return False
    return (r.distance_end - tol) / rate <= scenario.steps - r.steps


def preflight(scenario: Scenario, methods: list[str]) -> list[MethodPreflight]:
    """:func:`preflight_method` for each of ``methods``, in order."""
    return [preflight_method(scenario, m) for m in methods]
