"""``run_experiment``: the library function behind ``vmcdp run``.

It writes the run directory described in :mod:`vmcdp_cli.results` and runs
each method's closed loop in turn. Whatever happens, the rows computed so far
stay on disk and ``manifest.json`` records how the run ended.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from .config import Scenario, dump_config
from .errors import SimulationError
from .results import CsvAppender, Manifest, prepare_directory
from .simulate import MethodSummary, simulate, trajectory_columns

SUMMARY_COLUMNS = [
    "method", "status", "steps", "performance_index", "plan_s_mean", "plan_s_median", "plan_s_max",
    "plan_s_first", "timed_steps", "table_bytes", "peak_bytes", "search_space_nodes", "final_error",
    "converged", "nonconverged_steps", "sweeps_mean", "rejected_updates", "infeasible_steps", "violating_steps", "reached",
    "arrival_time", "param_error_initial", "param_error_final", "warm_start",
]  # fmt: skip


def summary_columns(scenario: Scenario) -> list[str]:
    return SUMMARY_COLUMNS + [f"min_clearance_{o.name}" for o in scenario.problem.constraints.obstacles]


def run_experiment(
    scenario: Scenario,
    methods: list[str],
    out_dir: str | Path,
    overwrite: bool = False,
    command_line: list[str] | None = None,
    config_path: str | None = None,
    progress: Callable[[str], Callable[[int, int], None]] | None = None,
    manifest_extra: dict | None = None,
    keep_going: bool = False,
) -> list[dict]:
    """Run ``methods`` on ``scenario`` and write the results into ``out_dir``.

    Parameters
    ----------
    progress : callable, optional
        ``progress(method)`` returns an ``on_step(step, total)`` callback.
    manifest_extra : dict, optional
        Extra fields for ``manifest.json`` (a sweep cell records its parameters and executor).
    keep_going : bool
        Run the remaining methods after one fails, then raise one SimulationError naming every failure
        (a sweep compares methods cell by cell, so one method's failure must not hide the others').

    Returns
    -------
    list of dict
        One summary row per method.

    Raises
    ------
    ResultsExistError
        ``out_dir`` holds results and ``overwrite`` is False.
    SimulationError
        A closed loop failed; the rows computed so far and the partial summary stay on disk.
        Also raised after every method has run when one ended with a status other than
        ``complete`` (a constraint crossed by an executed step); its ``rows`` attribute then
        holds every method's summary row.
    """
    out = Path(out_dir)
    prepare_directory(out, overwrite)
    (out / "config.yaml").write_text(dump_config(scenario.spec), encoding="utf-8")
    manifest = Manifest(out / "manifest.json", command_line or [], config_path, list(methods))
    if manifest_extra:
        manifest.data.update(manifest_extra)
        manifest.save()
    trajectory = CsvAppender(out / "trajectory.csv", trajectory_columns(scenario))
    summaries = CsvAppender(out / "summary.csv", summary_columns(scenario))
    rows: list[dict] = []
    failures: list[str] = []
    try:
        for method in methods:
            on_step = progress(method) if progress else None
            try:
                summary: MethodSummary = simulate(scenario, method, trajectory.write, on_step)
            except SimulationError as exc:
                if exc.summary is not None:
                    summaries.write(exc.summary.row())
                    manifest.data.setdefault("method_status", {})[method] = exc.summary.status
                if not keep_going:
                    raise
                failures.append(str(exc))
                continue
            row = summary.row()
            summaries.write(row)
            rows.append(row)
            manifest.data.setdefault("method_status", {})[method] = summary.status
            if summary.status != "complete":
                failures.append(f"{method}: {summary.status} ({summary.first_violation or 'see summary.csv'})")
        if failures:
            # every method has finished; a run with a violated constraint is still a failure (exit 1)
            error = SimulationError("; ".join(failures))
            error.rows = rows
            raise error
    except KeyboardInterrupt:
        manifest.finish("interrupted", "interrupted by the user")
        raise
    except Exception as exc:
        manifest.finish("failed", f"{type(exc).__name__}: {exc}")
        raise
    finally:
        trajectory.close()
        summaries.close()
    manifest.finish("complete")
    return rows
