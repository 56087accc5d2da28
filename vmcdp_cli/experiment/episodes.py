"""The closed loop on a real plant: seeded gymnasium episodes driven through the public ``Controller`` (issue 27).

For each method and each episode ``i`` (``plant.episodes`` of them), the environment is reset with the
seed ``plant.seed + i`` and the :class:`~vmcdp_cli.control.controller.Controller` with it (the first
estimate, no warm start). Then, at each step:

1. ``x`` is the observation map of the latest observation; a dynamic-programming method
   (:data:`vmcdp_cli.experiment.simulate.GRID_METHODS`) refuses a state off its grid at once (its table
   says nothing there), with the episode, the step and the state named;
2. ``u = controller.act(x, t=t_k)``, ``t_k`` the time since the reset;
3. ``env.step(action map of u)``: the environment's reward, termination and truncation are recorded;
   its next observation gives ``x_next``;
4. ``controller.observe(x, u, x_next)``: the guarded eq. 40 step of the estimate;

until the environment terminates or truncates the episode, or ``simulation.horizon / simulation.dt``
steps have passed. vmcdp's own columns (the stage cost ``L = T l`` of the config's cost, the plan, the
timings) are written beside the environment's (``reward``, ``return_to_date``, ``terminated``,
``truncated``); ``step`` counts on across the episodes, ``episode_step`` from 0 in each.
:func:`episode_rows` turns the rows of one method into the rows of ``episodes.csv``.
"""

from __future__ import annotations

import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from vmcdp_cli.control.controller import Controller
from vmcdp_cli.control.scenario import Scenario
from vmcdp_cli.errors import ConfigError, SimulationError
from vmcdp_cli.experiment.simulate import FALLBACK_MAJORITY, GRID_METHODS, MethodSummary, simulate
from vmcdp_cli.model.plant import GymPlant
from vmcdp_cli.model.tracking import tracking_error
from vmcdp_cli.planning.fallback import NoSafeControlError

#: The columns of episodes.csv, one row per method and episode.
EPISODE_COLUMNS = ["method", "episode", "seed", "return", "length", "ended", "solved", "cost", "plan_s_median",
                   "plan_s_max"]  # fmt: skip
#: The summary.csv columns a gymnasium plant adds (over the episodes that ran to their end).
PLANT_SUMMARY_COLUMNS = ["episodes", "length_mean", "return_mean", "return_std", "return_min", "return_max", "solved_episodes",
                         "reward_threshold"]  # fmt: skip


@dataclass
class PlantSummary(MethodSummary):
    """The totals of a method on a gymnasium plant: :class:`MethodSummary` plus the environment's threshold.

    ``performance_index`` is the mean over the episodes of vmcdp's own cost (``Σ L`` per episode).
    """

    reward_threshold: float | None = None
    episodes_run: int = 0


def closed_loop(
    scenario: Scenario,
    method: str,
    write_row: Callable[[dict], None],
    on_step: Callable[[int, int], None] | None = None,
    planner=None,
) -> MethodSummary:
    """The closed loop of ``method``: :func:`simulate_plant` for a gymnasium plant, else
    :func:`vmcdp_cli.experiment.simulate.simulate` (the config's own model). Parameters as theirs."""
    if scenario.plant is None:
        return simulate(scenario, method, write_row, on_step, planner)
    return simulate_plant(scenario, method, write_row, on_step, planner)


def simulate_plant(
    scenario: Scenario,
    method: str,
    write_row: Callable[[dict], None],
    on_step: Callable[[int, int], None] | None = None,
    planner=None,
) -> PlantSummary:
    """Run ``scenario.plant.episodes`` seeded episodes of ``method`` on the gymnasium plant.

    Parameters
    ----------
    scenario : Scenario
        With ``scenario.plant`` set.
    method : str
    write_row : callable
        Receives one dict per step (the keys of :func:`vmcdp_cli.experiment.simulate.trajectory_columns`).
    on_step : callable, optional
        ``on_step(step, total)`` after each step (``total``: episodes x the longest episode).
    planner : Planner, optional
        Plan with this planner instead of the method's own.

    Returns
    -------
    PlantSummary

    Raises
    ------
    SimulationError
        A state off the grid of a dynamic-programming method, a non-finite state, control or cost, or no
        constraint-safe control; the rows written so far are kept and the error carries the totals so far.
    ConfigError
        The environment cannot be opened (see :class:`vmcdp_cli.model.plant.GymPlant`).
    """
    settings = scenario.plant
    problem = scenario.problem
    target_tol = scenario.simulation.target_tol
    system, cost, constraints = problem.system, problem.cost, problem.constraints
    controller = Controller(scenario, method, planner)
    plant = GymPlant(settings, system.state_names, system.control_names, scenario.constants)
    summary = PlantSummary(method=method, search_space_nodes=controller.planner.search_space_nodes,
                           reward_threshold=plant.reward_threshold)  # fmt: skip
    summary.warm_start = problem.settings.warm_start
    summary.min_clearance = {o.name: float("inf") for o in constraints.obstacles}
    theta_true = scenario.theta_true
    has_params = system.p > 0
    k = len(system.plan_dims)
    dims = scenario.error_dims or tuple(range(k))
    grid = problem.state_grid
    total_steps = settings.episodes * scenario.steps
    costs: list[float] = []
    ended_off: list[int] = []  # episodes whose last state is farther than simulation.target_tol from the command
    step = 0

    def fail(message: str) -> SimulationError:
        summary.status = "failed"
        summary.performance_index = float(np.mean(costs)) if costs else float("nan")
        return SimulationError(f"{method}: {message}", summary)

    try:
        x, _ = plant.reset(0)
        controller.warm_up(x, t=0.0)  # JIT compilation stays out of the timed steps
        tracemalloc.start()  # the planner's peak on step 0's inputs, untimed, as the model loop measures it
        tracemalloc.reset_peak()
        try:
            controller.planner.plan(x, controller.command_at(0.0), controller.theta_hat)
        except NoSafeControlError:
            pass
        finally:
            summary.peak_bytes = int(tracemalloc.get_traced_memory()[1])
            tracemalloc.stop()
        summary.param_error_initial = float(np.linalg.norm(controller.theta_hat - theta_true)) if has_params else float("nan")
        for episode in range(settings.episodes):
            if episode:
                x, _ = plant.reset(episode)
            controller.reset()
            episode_cost = episode_return = 0.0
            for k_ep in range(scenario.steps):
                t = k_ep * system.dt
                where = f"episode {episode} (seed {settings.episode_seed(episode)}), step {k_ep}"
                if method in GRID_METHODS and not bool(grid.contains(system.project(x))):
                    raise fail(f"{where}: the observed state {np.round(x, 6).tolist()} lies outside the grid "
                               f"(lower {grid.lower.tolist()}, upper {grid.upper.tolist()}); widen grid or check "
                               "plant.observation")  # fmt: skip
                theta_hat, waypoint = controller.theta_hat, controller.waypoint
                try:
                    u = controller.act(x, t=t)
                except NoSafeControlError as exc:
                    raise fail(f"{where}: {exc}") from None
                info, z_d, elapsed = controller.last_info.plan, controller.last_info.command, controller.last_info.plan_s
                summary.plan_times.append(elapsed)
                summary.table_bytes = max(summary.table_bytes, controller.planner.table_bytes)
                if not np.all(np.isfinite(u)):
                    raise fail(f"{where}: non-finite control")
                x_next, reward, terminated, truncated, _ = plant.step(u)
                stage = float(cost.stage(x[None], u[None], z_d, system.dt)[0])
                if not (np.all(np.isfinite(x_next)) and np.isfinite(stage) and np.isfinite(reward)):
                    raise fail(f"{where}: non-finite state, cost or reward")
                episode_cost += stage
                episode_return += reward
                rejected = controller.observe(x, u, x_next)
                violated = [c.name for c in constraints.items if c.segment_violated(x[None], x_next[None])[0]]
                if violated:
                    summary.violating_steps += 1
                    if summary.status == "complete":
                        summary.status = "constraint_violated"
                        summary.first_violation = f"{where} crossed {', '.join(violated)}"
                target = info.target if info.target is not None else np.full(len(z_d), np.nan)
                reference = info.reference if info.reference is not None else np.full(k, np.nan)
                row = {"method": method, "step": step, "t": t}
                row.update({f"x{i}": v for i, v in enumerate(x)})
                row.update({f"xd{i}": v for i, v in enumerate(z_d)})
                row.update({f"u{i}": v for i, v in enumerate(u)})
                row.update({f"theta{i}": v for i, v in enumerate(theta_hat)})
                row.update({f"theta_err{i}": v for i, v in enumerate(theta_hat - theta_true)})
                row.update({f"target{i}": v for i, v in enumerate(target)})
                row.update({f"reference{i}": v for i, v in enumerate(reference)})
                row.update(
                    pcp=info.pcp, plan_s=elapsed, sweeps=info.sweeps, converged=info.converged,
                    lookahead_steps=info.lookahead_steps, feasible=info.feasible, stage_cost=stage,
                    cost_to_date=episode_cost, error_norm=float(tracking_error(system, system.project(x), z_d, dims)),
                    param_error=float(np.linalg.norm(theta_hat - theta_true)) if has_params else float("nan"),
                    adapt_rejected=rejected, waypoint=waypoint, fallback=controller.last_info.fallback,
                    violated=";".join(violated), plan_violation=info.extra.get("plan_violation", float("nan")),
                    episode=episode, episode_step=k_ep, reward=reward, return_to_date=episode_return,
                    terminated=terminated, truncated=truncated,
                )  # fmt: skip
                for o in constraints.obstacles:
                    c = float(o.segment_clearance(x[None], x_next[None])[0])
                    row[f"clearance_{o.name}"] = c
                    summary.min_clearance[o.name] = min(summary.min_clearance[o.name], c)
                write_row(row)
                step += 1
                summary.steps = step
                summary.sweeps_total += info.sweeps
                summary.nonconverged_steps += 0 if info.converged else 1
                summary.all_converged &= bool(info.converged)
                summary.rejected_updates += 1 if rejected else 0
                summary.infeasible_steps += 0 if info.feasible else 1
                summary.fallback_steps += 1 if row["fallback"] else 0
                if on_step is not None:
                    on_step(step, total_steps)
                x = x_next
                if terminated or truncated:
                    break
            costs.append(episode_cost)
            summary.episodes_run = episode + 1
            summary.final_error = float(tracking_error(system, system.project(x), scenario.command(0.0), dims))
            if not summary.final_error <= target_tol:
                ended_off.append(episode)
    finally:
        plant.close()
    summary.performance_index = float(np.mean(costs))
    summary.param_error_final = float(np.linalg.norm(controller.theta_hat - theta_true)) if has_params else float("nan")
    if summary.status == "complete" and summary.reward_threshold is None:
        summary.status, summary.reason = unthresholded_outcome(summary, ended_off, settings.episodes, target_tol)
    summary.reached = summary.status == "complete"
    if summary.status == "constraint_violated":
        summary.reason = summary.first_violation
    return summary


def unthresholded_outcome(summary: MethodSummary, ended_off: list[int], episodes: int,
                          target_tol: float) -> tuple[str, str]:  # fmt: skip
    """The status of a plant run that ran to its end on an environment with no reward threshold.

    With a threshold the environment says what solved means (:func:`plant_outcome`); without one (Pendulum-v1),
    vmcdp's own rules of the model loop (:func:`vmcdp_cli.experiment.simulate.outcome_status`) apply per
    episode: ``not_reached`` when more than :data:`FALLBACK_MAJORITY` of the steps used a fallback (the
    method's own plan did not do the task), or when an episode ended farther than ``target_tol`` from the
    command; else ``complete``.

    Parameters
    ----------
    summary : MethodSummary
        The totals (``steps``, ``fallback_steps``).
    ended_off : list of int
        The episodes whose last state is farther than ``target_tol`` from the command.
    episodes : int
        Episodes run.
    target_tol : float
        ``simulation.target_tol``.
    """
    if summary.fallback_steps > FALLBACK_MAJORITY * summary.steps:
        return "not_reached", (f"{summary.fallback_steps} of {summary.steps} steps used a fallback (more than "
                               f"{FALLBACK_MAJORITY:.0%}): the method's own plan did not do the task")  # fmt: skip
    if ended_off:
        shown = ", ".join(str(e) for e in ended_off[:5]) + (", ..." if len(ended_off) > 5 else "")
        return "not_reached", (f"{len(ended_off)} of {episodes} episodes ended farther than simulation.target_tol = "
                               f"{target_tol:g} from the command (episodes {shown})")  # fmt: skip
    return "complete", ""


def episode_rows(method: str, rows: list[dict], seed: int, max_steps: int,
                 threshold: float | None = None) -> list[dict]:  # fmt: skip
    """The ``episodes.csv`` rows of one method, from its trajectory rows.

    Parameters
    ----------
    method : str
    rows : list of dict
        The method's trajectory rows (with ``episode``, ``reward``, ``terminated``, ``truncated``,
        ``stage_cost``, ``plan_s``), in order.
    seed : int
        ``plant.seed`` (episode i was reset with ``seed + i``).
    max_steps : int
        ``simulation.horizon / simulation.dt``: an episode this long that neither terminated nor
        truncated ended by vmcdp's horizon.
    threshold : float, optional
        The return that counts as solved; None: ``solved`` is left empty.

    Returns
    -------
    list of dict
        Keys :data:`EPISODE_COLUMNS`; ``ended`` is ``terminated``, ``truncated``, ``horizon``, or ``stopped``
        (the run failed or was interrupted in that episode: its return is partial).
    """
    by: dict[int, list[dict]] = {}
    for r in rows:
        by.setdefault(int(r["episode"]), []).append(r)
    out = []
    for episode, group in by.items():
        last = group[-1]
        if bool(last["terminated"]):
            ended = "terminated"
        elif bool(last["truncated"]):
            ended = "truncated"
        elif len(group) >= max_steps:
            ended = "horizon"
        else:
            ended = "stopped"
        ret = float(sum(float(r["reward"]) for r in group))
        times = np.asarray([float(r["plan_s"]) for r in group])
        out.append({
            "method": method, "episode": episode, "seed": seed + episode, "return": ret, "length": len(group),
            "ended": ended, "solved": "" if threshold is None or ended == "stopped" else bool(ret >= threshold),
            "cost": float(sum(float(r["stage_cost"]) for r in group)), "plan_s_median": float(np.median(times)),
            "plan_s_max": float(np.max(times)),
        })  # fmt: skip
    return out


def plant_summary_fields(episodes: list[dict], threshold: float | None) -> dict:
    """The :data:`PLANT_SUMMARY_COLUMNS` of one method from its :func:`episode_rows` (finished episodes only).

    ``return_std`` is the population standard deviation (``ddof = 0``, as ``numpy.std``).
    """
    done = [e for e in episodes if e["ended"] != "stopped"]
    returns = np.asarray([e["return"] for e in done], dtype=float)
    nan = float("nan")
    return {
        "episodes": len(done),
        "length_mean": float(np.mean([e["length"] for e in done])) if done else nan,
        "return_mean": float(np.mean(returns)) if len(returns) else nan,
        "return_std": float(np.std(returns)) if len(returns) else nan,
        "return_min": float(np.min(returns)) if len(returns) else nan,
        "return_max": float(np.max(returns)) if len(returns) else nan,
        "solved_episodes": sum(1 for e in done if e["solved"] is True) if threshold is not None else nan,
        "reward_threshold": nan if threshold is None else float(threshold),
    }


def plant_outcome(row: dict, fields: dict) -> tuple[str, str]:
    """The status and reason of a finished plant run: ``not_reached`` when an episode was not solved."""
    status = str(row.get("status", "complete"))
    threshold = fields.get("reward_threshold")
    if status != "complete" or threshold is None or not np.isfinite(threshold):
        return status, ""
    unsolved = int(fields["episodes"]) - int(fields["solved_episodes"])
    if unsolved:
        return "not_reached", (f"{unsolved} of {fields['episodes']} episodes were not solved "
                               f"(return below {threshold:g})")  # fmt: skip
    return status, ""


def with_episodes(row: dict, method: str, rows: list[dict], scenario: Scenario,
                  totals: MethodSummary | None = None) -> tuple[dict, list[dict], str]:  # fmt: skip
    """A summary row with what a gymnasium plant adds: its episodes and the outcome they give.

    Parameters
    ----------
    row : dict
        The method's summary.csv row so far.
    method : str
    rows : list of dict
        The method's trajectory rows.
    scenario : Scenario
    totals : MethodSummary, optional
        The loop's totals (a :class:`PlantSummary` knows the environment's reward threshold).

    Returns
    -------
    row : dict
        ``row`` with :data:`PLANT_SUMMARY_COLUMNS`, and status ``not_reached`` (``reached`` False) when an
        episode of a run otherwise complete was not solved; ``row`` unchanged without a plant.
    episodes : list of dict
        The :func:`episode_rows` (empty without a plant).
    reason : str
        Why the status became ``not_reached`` (empty otherwise).
    """
    if scenario.plant is None:
        return row, [], ""
    threshold = getattr(totals, "reward_threshold", None)
    episodes = episode_rows(method, rows, scenario.plant.seed, scenario.steps, threshold)
    out = dict(row) | plant_summary_fields(episodes, threshold)
    out["status"], reason = plant_outcome(out, out)
    if reason:
        out["reached"] = False
    return out, episodes, reason


def source_episodes(run_dir: Path, method: str, trajectory: pd.DataFrame, where: str = "--from",
                    recorded: int | None = None) -> pd.DataFrame:  # fmt: skip
    """The ``episodes.csv`` rows of ``method`` in a run directory, checked against its trajectory rows.

    ``compare`` merges them into its own ``episodes.csv`` (a ``--from`` run's and those of the methods it
    ran itself), so that the compare directory holds every method's episodes.

    Parameters
    ----------
    run_dir : Path
        A run directory of a gymnasium plant.
    method : str
    trajectory : DataFrame
        The method's rows of the run's ``trajectory.csv`` (with ``episode`` and ``reward``).
    where : str
        The field a refusal names.
    recorded : int or None
        The run's ``plant.trajectory_episodes``: its trajectory holds the rows of the first this many episodes
        only (None: every episode's).

    Returns
    -------
    DataFrame
        Columns :data:`EPISODE_COLUMNS`, one row per episode of ``method``, in episode order.

    Raises
    ------
    ConfigError
        No ``episodes.csv``, a column missing, or rows that are not the trajectory's episodes (another set of
        episodes, or a return that is not the sum of the episode's rewards to 1e-6 relative): the files come
        from different runs.
    """
    from vmcdp_cli.spec.inputs import read_csv_file, require_finite

    path = Path(run_dir) / "episodes.csv"
    if not path.is_file():
        raise ConfigError.single(where, f"{run_dir} holds no episodes.csv (a run on a gymnasium plant writes one)")
    table = read_csv_file(path, EPISODE_COLUMNS, numeric=["episode", "seed", "return", "length", "cost"],
                          filled=["method", "episode"])  # fmt: skip
    require_finite(table, ["episode", "return", "length"], str(path))
    rows = table[table["method"].astype(str) == method].sort_values("episode")
    for column in ("episode", "reward"):
        if column not in trajectory.columns:
            raise ConfigError.single(str(Path(run_dir) / "trajectory.csv"), f"has episodes.csv but no {column} column")
    sums = pd.to_numeric(trajectory["reward"], errors="coerce").groupby(pd.to_numeric(trajectory["episode"])).sum()
    have = rows["episode"].astype(int).tolist()
    kept = have if recorded is None else have[:recorded]
    if kept != [int(e) for e in sums.index]:
        raise ConfigError.single(str(path), f"holds episodes {kept[:6]} of {method} but trajectory.csv has "
                                 f"{[int(e) for e in sums.index][:6]}; the files come from different runs")  # fmt: skip
    returns = rows["return"].to_numpy(dtype=float)[: len(kept)]
    off = np.abs(returns - sums.to_numpy(dtype=float)) > 1e-6 * (1.0 + np.abs(returns))
    if off.any():
        i = int(np.argmax(off))
        raise ConfigError.single(str(path), f"episode {have[i]} of {method} has return {returns[i]:g} but its rewards in "
                                 f"trajectory.csv sum to {float(sums.iloc[i]):g}; the files come from different runs")  # fmt: skip
    return rows[EPISODE_COLUMNS].reset_index(drop=True)
