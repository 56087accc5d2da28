"""``run_experiment``: the library function behind ``vmcdp run``.

It writes the run directory described in :mod:`vmcdp_cli.store.results` (in a hidden
sibling, published when the run ends: :mod:`vmcdp_cli.store.outdir`) and runs each
method's closed loop in turn. A method that fails (or ends with any status other
than ``complete``: ``not_reached`` when it did not reach the command or ran most steps
on the fallback, :func:`vmcdp_cli.experiment.simulate.outcome_status`) does not stop the others; once all have run,
:class:`RunIncomplete` reports every method that did not complete. An
interruption (Ctrl-C, SIGTERM, SIGHUP) stops at once. Whatever happens, the rows
computed so far stay on disk, every method that started has a ``summary.csv``
row with its status, and ``manifest.json`` records how the run ended. When a file
cannot be written (a full disk), nothing is published (:class:`ResultsNotWritten`):
a previous result in ``out_dir`` stays as it was.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from vmcdp_cli.control.scenario import Scenario
from vmcdp_cli.errors import ConfigError, ResultsNotWritten, SimulationError
from vmcdp_cli.store.outdir import OutputDirectory, atomic_write_text
from vmcdp_cli.store.results import AtomicCsv, CsvAppender, Manifest
from vmcdp_cli.signals import deferred, interruption_of, signal_name
from vmcdp_cli.experiment.episodes import EPISODE_COLUMNS, PLANT_SUMMARY_COLUMNS, simulate_plant, with_episodes
from vmcdp_cli.experiment.simulate import MethodSummary, simulate, trajectory_columns
from vmcdp_cli.plots.problem_facts import MANIFEST_KEY as FACTS_KEY, problem_facts

SUMMARY_COLUMNS = [
    "method", "status", "steps", "performance_index", "plan_s_mean", "plan_s_median", "plan_s_max",
    "plan_s_first", "timed_steps", "table_bytes", "peak_bytes", "search_space_nodes", "final_error",
    "converged", "nonconverged_steps", "sweeps_mean", "rejected_updates", "infeasible_steps", "fallback_steps", "violating_steps", "reached",
    "arrival_time", "param_error_initial", "param_error_final", "warm_start",
    # classical VI's work per planning step (issue 30; NaN for the other methods)
    "evaluation_sweeps_mean", "pairs_visited_mean",
]  # fmt: skip


class RunIncomplete(SimulationError):
    """Every method ran, but at least one did not end ``complete`` (CLI exit 1).

    ``rows`` holds the summary row of every method, in order.
    """

    def __init__(self, message: str, rows: list[dict]):
        super().__init__(message)
        self.rows = rows


def summary_columns(scenario: Scenario) -> list[str]:
    plant = PLANT_SUMMARY_COLUMNS if scenario.plant is not None else []
    return SUMMARY_COLUMNS + [f"min_clearance_{o.name}" for o in scenario.problem.constraints.obstacles] + plant


def partial_summary_row(method: str, status: str, rows: list[dict]) -> dict:
    """The summary row of a method stopped before it returned its totals, computed from its trajectory rows.

    Quantities the rows do not hold (table and peak bytes) are NaN.
    """
    out: dict = dict.fromkeys(SUMMARY_COLUMNS, float("nan"))
    out.update(method=method, status=status, steps=len(rows), timed_steps=0, converged=False, reached=False)
    if not rows:
        return out
    times = np.asarray([r["plan_s"] for r in rows], dtype=float)
    timed = times[1:] if len(times) > 1 else times
    last = rows[-1]
    out.update(
        performance_index=last["cost_to_date"],
        plan_s_mean=float(np.mean(timed)),
        plan_s_median=float(np.median(timed)),
        plan_s_max=float(np.max(timed)),
        plan_s_first=float(times[0]),
        timed_steps=len(timed),
        final_error=last["error_norm"],
        converged=all(bool(r["converged"]) for r in rows),
        nonconverged_steps=sum(0 if r["converged"] else 1 for r in rows),
        sweeps_mean=float(np.mean([r["sweeps"] for r in rows])),
        rejected_updates=sum(1 if r["adapt_rejected"] else 0 for r in rows),
        infeasible_steps=sum(0 if r["feasible"] else 1 for r in rows),
        fallback_steps=sum(1 if r.get("fallback") else 0 for r in rows),
        param_error_initial=rows[0]["param_error"],
        param_error_final=last["param_error"],
    )
    for key, column in (("evaluation_sweeps", "evaluation_sweeps_mean"), ("pairs_visited", "pairs_visited_mean")):
        counted = [float(r[key]) for r in rows if key in r]
        if counted and len(counted) == len(rows):
            out[column] = float(np.mean(counted))
    for key in last:
        if key.startswith("clearance_"):
            out[f"min_{key}"] = min(float(r[key]) for r in rows)
    return out


class _Episodes:
    """episodes.csv of a run on a gymnasium plant (issue 27): each method's episodes, written when it ends."""

    def __init__(self, scenario: Scenario, stage: Path):
        self.scenario = scenario
        self.table = AtomicCsv(stage / "episodes.csv", EPISODE_COLUMNS) if scenario.plant is not None else None

    def record(self, row: dict, method: str, written: list[dict], totals=None) -> tuple[dict, str]:
        """Write the method's episodes; its summary row with what they add, and the reason of a changed status."""
        row, episodes, reason = with_episodes(row, method, written, self.scenario, totals)
        for r in episodes:
            self.table.write(r)
        return row, reason


def _interrupted(manifest: Manifest, summaries: AtomicCsv, method: str, written: list[dict], exc,
                 episodes: _Episodes | None = None) -> None:  # fmt: skip
    row = partial_summary_row(method, "interrupted", written)
    summaries.write(episodes.record(row, method, written)[0] if episodes is not None else row)
    manifest.method_done(method, "interrupted")
    manifest.finish("interrupted", f"{method} interrupted by {signal_name(exc)}", signal_name(exc))


def run_experiment(
    scenario: Scenario,
    methods: list[str],
    out_dir: str | Path,
    overwrite: bool = False,
    command_line: list[str] | None = None,
    config_path: str | None = None,
    progress: Callable[[str], Callable[[int, int], None]] | None = None,
    manifest_extra: dict | None = None,
    keep_going: bool = True,
    planner_factory: Callable[[str], object] | None = None,
) -> list[dict]:
    """Run ``methods`` on ``scenario`` and write the results into ``out_dir``.

    Parameters
    ----------
    progress : callable, optional
        ``progress(method)`` returns an ``on_step(step, total)`` callback.
    manifest_extra : dict, optional
        Extra fields for ``manifest.json`` (a sweep cell records its parameters and executor).
    keep_going : bool
        Run the remaining methods after one fails (the default), then raise one
        :class:`RunIncomplete` naming every failure; ``False`` stops at the first failed method.
    planner_factory : callable, optional
        ``planner_factory(method)`` gives the planner of each method (``--backend c``: the exported
        C controller); the solvers' own planner otherwise.

    Returns
    -------
    list of dict
        One summary row per method (all ``complete``).

    Raises
    ------
    ResultsExistError
        ``out_dir`` holds results and ``overwrite`` is False, or it is not a vmcdp result.
    ConfigError
        ``out_dir`` cannot be written, or another process writes to it.
    RunIncomplete
        Some method failed or ended with a status other than ``complete``; the
        other methods ran, and all rows and summaries are on disk.
    ResultsNotWritten
        A file could not be written (a full disk): nothing was published, ``out_dir``
        keeps its previous content, the partial files stay in the staging directory it names.
    KeyboardInterrupt
        A signal stopped the run (:class:`vmcdp_cli.signals.Interrupted`); rows,
        the interrupted method's summary row and the manifest are on disk.
    """

    def execute(method: str, write: Callable[[dict], None]) -> MethodSummary:
        on_step = progress(method) if progress else None
        loop = simulate if scenario.plant is None else simulate_plant  # the config's model, or a gymnasium plant
        if planner_factory is None:
            return loop(scenario, method, write, on_step)
        return loop(scenario, method, write, on_step, planner=planner_factory(method))

    rows, problems = write_run_directory(
        scenario, methods, out_dir, execute, overwrite, command_line, config_path, manifest_extra, keep_going
    )
    if problems:
        raise RunIncomplete("; ".join(problems), rows)
    return rows


def summary_row_of(method: str, summary: MethodSummary | None, error: SimulationError | None,
                   written: list[dict]) -> dict:  # fmt: skip
    """The summary.csv row of a method that returned ``summary`` or raised ``error``.

    A failure keeps the status its partial totals carry unless that says ``complete`` (then ``failed``);
    a failure without totals is summarised from its trajectory rows (:func:`partial_summary_row`).
    """
    if error is None:
        return summary.row()
    row = error.summary.row() if error.summary is not None else partial_summary_row(method, "failed", written)
    row["status"] = row.get("status") if row.get("status") not in (None, "complete") else "failed"
    return row


def write_run_directory(
    scenario: Scenario,
    methods: list[str],
    out_dir: str | Path,
    execute: Callable[[str, Callable[[dict], None]], MethodSummary],
    overwrite: bool = False,
    command_line: list[str] | None = None,
    config_path: str | None = None,
    manifest_extra: dict | None = None,
    keep_going: bool = True,
) -> tuple[list[dict], list[str]]:
    """Write the run directory of ``methods``, each produced by ``execute(method, write_row)``.

    ``execute`` runs (or, for :meth:`vmcdp_cli.api.RunResult.save`, replays) one method's closed
    loop, passing each trajectory row to ``write_row``, and returns its totals or raises
    :class:`SimulationError`. Everything :func:`run_experiment` promises about the directory holds
    (atomic publication, a summary row and a manifest status for every method that started).

    Returns
    -------
    rows : list of dict
        One summary row per method that ran.
    problems : list of str
        One line per method that did not end ``complete`` (the manifest says ``failed`` when any).
    """
    target = OutputDirectory(Path(out_dir), overwrite)
    stage = target.open()
    trajectory = summaries = manifest = None
    write_error: OSError | None = None
    try:
        atomic_write_text(stage / "config.yaml", scenario.config_yaml())
        manifest = Manifest(stage / "manifest.json", command_line or [], config_path, list(methods))
        # what plot needs that only the built scenario knows: plot reads it here and builds nothing
        manifest.data[FACTS_KEY] = problem_facts(scenario)
        manifest.data.update(manifest_extra or {})
        manifest.save()
        trajectory = CsvAppender(stage / "trajectory.csv", trajectory_columns(scenario))
        summaries = AtomicCsv(stage / "summary.csv", summary_columns(scenario))
        episodes = _Episodes(scenario, stage)
        plant = scenario.plant
        rows: list[dict] = []
        problems: list[str] = []
        for method in methods:
            written: list[dict] = []

            def write(row: dict, _written=written) -> None:
                with deferred():  # a signal here waits until the row is both on disk and counted
                    if plant is None or plant.recorded(row):  # plant.trajectory_episodes: the first N only
                        trajectory.write(row)
                    _written.append(row)  # every row: episodes.csv and summary.csv count every episode

            summary: MethodSummary | None = None
            try:
                summary = execute(method, write)
                row, reason = episodes.record(summary_row_of(method, summary, None, written), method, written, summary)
                if reason:  # an episode of a gymnasium plant was not solved
                    summary.reason = reason
            except SimulationError as exc:
                row = episodes.record(summary_row_of(method, None, exc, written), method, written, exc.summary)[0]
                text = str(exc)  # simulate's own failures already name the method
                problems.append(text if text.startswith(f"{method}: ") else f"{method}: {text}")
            except KeyboardInterrupt as exc:
                _interrupted(manifest, summaries, method, written, exc, episodes)
                raise
            except Exception as exc:
                stop = interruption_of(exc)  # a signal raised inside a compiled kernel arrives wrapped
                if stop is not None:
                    _interrupted(manifest, summaries, method, written, stop, episodes)
                    raise stop from None
                summaries.write(episodes.record(partial_summary_row(method, "failed", written), method, written)[0])
                manifest.method_done(method, "failed")
                manifest.finish("failed", f"{method}: {type(exc).__name__}: {exc}")
                raise
            else:
                if row.get("status", "complete") != "complete":
                    detail = getattr(summary, "reason", "") or getattr(summary, "first_violation", "") or "see summary.csv"
                    problems.append(f"{method}: ended with status {row['status']} ({detail})")
            summaries.write(row)
            manifest.method_done(method, str(row.get("status", "complete")))
            rows.append(row)
            if problems and not keep_going:
                break
        if problems:
            manifest.finish("failed", "; ".join(problems))
        else:
            manifest.finish("complete")
        return rows, problems
    except OSError as exc:  # a file could not be written (a full disk): the outcome is decided in finally
        write_error = exc
        raise
    finally:
        with deferred():  # a signal here waits: closing the files and publishing are never cut short
            for fh in (trajectory, summaries):
                if fh is not None:
                    try:
                        fh.close()
                    except OSError as exc:  # the last buffered rows did not reach the disk
                        write_error = write_error or exc
            try:
                if write_error is not None:
                    raise _not_written(target, manifest, write_error) from write_error
                if manifest is None:  # stopped before anything was written
                    target.discard()
                else:
                    target.publish()
            finally:
                target.release()


def _not_written(target: OutputDirectory, manifest: Manifest | None, error: OSError) -> ResultsNotWritten:
    """The error of a run whose files could not all be written: nothing is published, the staging directory is kept.

    The kept manifest is marked ``failed`` with the write error when that still fits on the disk
    (otherwise it says ``running``, which is not the truth either way: the directory is not a result).
    """
    reason = f"writing the results failed: {error.strerror or error}" + (f" ({error.filename})" if error.filename else "")
    if manifest is not None:
        try:
            manifest.finish("failed", reason)
        except OSError:
            pass
    previous = "keeps its previous results" if os.path.lexists(target.target) else "was not created"
    kept = target.keep()
    return ResultsNotWritten(f"{reason}; nothing was published: {target.target} {previous}", kept)


def backend_planners(backend: str, scenario: Scenario, methods: list[str]) -> Callable[[str], object] | None:
    """The planner factory of a backend: None for ``"python"`` (each method's own planner); for ``"c"``,
    planners through the exported C controller (exported and compiled once per method).

    Raises
    ------
    ConfigError
        An unknown backend (field ``--backend``), or a method the C export does not cover.
    CompilerNotFoundError
        ``"c"`` without a C compiler.
    """
    if backend not in ("python", "c"):
        raise ConfigError.single("--backend", f"unknown backend {backend!r}; choose python or c")
    if backend == "python":
        return None
    from vmcdp_cli.export.library import c_planner_factory

    return c_planner_factory(scenario, methods)
