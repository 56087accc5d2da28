"""The public Python API: what ``vmcdp`` does, callable from a program, a notebook or a test.

Every name here is re-exported by :mod:`vmcdp_cli` (lazily: ``import vmcdp_cli`` stays cheap), and
the ``vmcdp`` command is a thin layer over these functions, so nothing the command does is out of
reach from Python. The library never exits: a wrong config raises
:class:`~vmcdp_cli.errors.ConfigError` (its ``problems`` name the field paths), a runtime failure
:class:`~vmcdp_cli.errors.SimulationError`.

>>> import vmcdp_cli as vm
>>> scenario = vm.load("configs/uav.yaml", overrides=["simulation.horizon=1"])  # doctest: +SKIP
>>> result = vm.simulate(scenario, "id-vmc-vi")                                   # doctest: +SKIP
>>> result.trajectory[["t", "x0", "u0"]]                                          # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from vmcdp_cli.control.controller import Controller, StepInfo
from vmcdp_cli.control.scenario import Scenario, SimulationSettings
from vmcdp_cli.control.value_function import ValueFunction, value_function
from vmcdp_cli.errors import ConfigError, SimulationError
from vmcdp_cli.experiment.bench_run import BenchResult, OtherConfig, bench_directory
from vmcdp_cli.experiment.estimate import check_memory, estimate_method
from vmcdp_cli.experiment.runner import (
    backend_planners, run_experiment, summary_row_of, write_run_directory,
)  # fmt: skip
from vmcdp_cli.experiment.episodes import closed_loop as _simulate_loop
from vmcdp_cli.experiment.episodes import with_episodes
from vmcdp_cli.experiment.simulate import MethodSummary, trajectory_columns
from vmcdp_cli.spec.load import apply_overrides, check_and_build, read_yaml, validate_schema
from vmcdp_cli.spec.schema import ConfigSpec

__all__ = [
    "BenchResult", "Controller", "RunResult", "Scenario", "SimulationSettings", "StepInfo", "SweepPlan",
    "ValueFunction", "bench", "compare", "estimate", "load", "prepare_sweep", "run", "simulate", "sweep",
    "sweep_summary", "value_function",
]  # fmt: skip

#: Callback factory of the runs: ``progress(method)`` returns ``on_step(step, total)``.
Progress = Callable[[str], Callable[[int, int], None]]


def _load_spec(
    path: str | Path, overrides: Sequence[str] = (), methods: Sequence[str] | None = None
) -> tuple[ConfigSpec, Scenario]:
    """The validated spec and its scenario, the system constructed once for the checks and the scenario."""
    spec = validate_schema(apply_overrides(read_yaml(path), list(overrides)))
    return spec, check_and_build(spec, list(methods) if methods is not None else None)


def load(path: str | Path, overrides: Sequence[str] = (), methods: Sequence[str] | None = None) -> Scenario:
    """Read, override, validate and build a config file.

    Parameters
    ----------
    path : str or Path
        A YAML problem spec (``configs/*.yaml`` or a user's own system).
    overrides : sequence of str
        ``"path.to.field=value"`` items, applied before validation (what ``vmcdp run --set`` takes);
        each value is parsed as YAML.
    methods : sequence of str, optional
        The methods that will run: the method-dependent checks follow these (default: the config's).

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        Every problem found, each with its field path (``exc.problems``: ``[(path, message), ...]``).
    """
    return _load_spec(path, overrides, methods)[1]


def estimate(scenario: Scenario, methods: Sequence[str], check: bool = True) -> dict[str, dict]:
    """Search-space size and estimated table and peak bytes of each method, before anything runs.

    Parameters
    ----------
    check : bool
        Raise when a method's estimated peak exceeds the available memory.

    Returns
    -------
    dict
        ``{method: {"search_space", "search_space_nodes", "table_bytes", "peak_bytes", "time_note"}}``.

    Raises
    ------
    ConfigError
        A method that cannot run on this scenario, or (``check``) one that would not fit in memory.
    """
    found = {m: estimate_method(scenario, m) for m in methods}
    if check:
        check_memory(found)
    return found


@dataclass
class RunResult:
    """The closed loop of one method, in memory: its rows, its totals, how it ended.

    Attributes
    ----------
    scenario : Scenario
    method : str
    rows : list of dict
        One dict per executed step (the keys of ``trajectory.csv``, plus the planner's work counters).
    totals : MethodSummary or None
        The loop's totals (None only when it failed before producing any).
    error : SimulationError or None
        The failure that stopped the loop (``status`` is then not ``complete``).
    """

    scenario: Scenario
    method: str
    rows: list[dict]
    totals: MethodSummary | None
    error: SimulationError | None = None

    @property
    def trajectory(self) -> pd.DataFrame:
        """The rows as a DataFrame with the columns of ``trajectory.csv``, in order (one row per step)."""
        return pd.DataFrame(self.rows, columns=trajectory_columns(self.scenario))

    @property
    def summary(self) -> dict[str, Any]:
        """The method's ``summary.csv`` row (performance index, plan times, status, ...; with a gymnasium plant
        also the returns over its episodes)."""
        row = summary_row_of(self.method, self.totals, self.error, self.rows)
        return with_episodes(row, self.method, self.rows, self.scenario, self.totals or getattr(self.error, "summary", None))[0]

    @property
    def status(self) -> str:
        """``complete``, ``not_reached``, ``constraint_violated`` or ``failed``."""
        return str(self.summary["status"])

    @property
    def reason(self) -> str:
        """Why the status is not ``complete`` (empty when it is)."""
        if self.error is not None:
            return str(self.error)
        row = summary_row_of(self.method, self.totals, None, self.rows)
        return with_episodes(row, self.method, self.rows, self.scenario, self.totals)[2] or (
            self.totals.reason if self.totals is not None else "")

    def save(self, out_dir: str | Path, overwrite: bool = False, config_path: str | None = None) -> Path:
        """Write the run directory ``vmcdp run`` writes (``config.yaml``, ``manifest.json``,
        ``trajectory.csv``, ``summary.csv``), atomically: it appears whole or not at all.

        Parameters
        ----------
        out_dir : str or Path
        overwrite : bool
            Replace an existing vmcdp result in ``out_dir``.
        config_path : str, optional
            The config file to record in the manifest.

        Returns
        -------
        Path
            ``out_dir``.

        Raises
        ------
        ResultsExistError
            ``out_dir`` holds results and ``overwrite`` is False (or it is not a vmcdp result).
        ResultsNotWritten
            A file could not be written; nothing was published.
        """

        def replay(method: str, write: Callable[[dict], None]) -> MethodSummary:
            for row in self.rows:
                write(row)
            if self.error is not None:
                raise self.error
            return self.totals

        write_run_directory(self.scenario, [self.method], out_dir, replay, overwrite, [], config_path)
        return Path(out_dir)


def simulate(
    scenario: Scenario,
    method: str,
    on_step: Callable[[int, int], None] | None = None,
    planner=None,
) -> RunResult:
    """Run the closed loop of ``method`` on ``scenario`` in memory (Algorithm 1 with the true plant: the config's
    own system, or the episodes of its gymnasium plant, ``plant: {kind: gymnasium}``).

    Parameters
    ----------
    scenario : Scenario
    method : str
        One of :data:`vmcdp_cli.planning.METHODS`.
    on_step : callable, optional
        ``on_step(step, total)`` after each step.
    planner : Planner, optional
        Plan with this planner instead of the method's own.

    Returns
    -------
    RunResult
        Also when the loop failed (``status == "failed"``, ``error`` set, the rows so far kept).

    Raises
    ------
    ConfigError
        An unknown method.
    KeyboardInterrupt
        A signal stopped the loop.
    """
    rows: list[dict] = []
    try:
        totals = _simulate_loop(scenario, method, rows.append, on_step, planner)
    except SimulationError as exc:
        return RunResult(scenario, method, rows, exc.summary, exc)
    return RunResult(scenario, method, rows, totals)


def run(
    scenario: Scenario,
    methods: Sequence[str] | None,
    out_dir: str | Path,
    overwrite: bool = False,
    backend: str = "python",
    progress: Progress | None = None,
    command_line: Sequence[str] | None = None,
    config_path: str | None = None,
    manifest_extra: dict | None = None,
) -> list[dict]:
    """What ``vmcdp run`` does: each method's closed loop, streamed into the run directory ``out_dir``.

    Parameters
    ----------
    methods : sequence of str or None
        Default: the config's methods.
    backend : {"python", "c"}
        ``c`` plans through the exported C controller (id-vmc-vi, id-vi; needs a C compiler).
    progress : callable, optional
        ``progress(method)`` returns an ``on_step(step, total)`` callback.
    command_line, config_path, manifest_extra
        Recorded in ``manifest.json``.

    Returns
    -------
    list of dict
        The ``summary.csv`` rows, one per method.

    Raises
    ------
    RunIncomplete
        A method did not end ``complete`` (all ran; ``exc.rows`` holds every summary row).
    ConfigError, ResultsExistError, ResultsNotWritten
        As :func:`vmcdp_cli.experiment.runner.run_experiment`.
    """
    chosen = list(methods or scenario.methods)
    factory = backend_planners(backend, scenario, chosen)
    extra = dict(manifest_extra or {}) | ({"backend": "c"} if factory else {})
    return run_experiment(
        scenario, chosen, out_dir, overwrite=overwrite, command_line=list(command_line or []),
        config_path=config_path, progress=progress, manifest_extra=extra or None, planner_factory=factory,
    )  # fmt: skip


def compare(
    scenario: Scenario,
    config_path: str | Path,
    methods: Sequence[str],
    out_dir: str | Path,
    sources: Sequence[str | Path] = (),
    overwrite: bool = False,
    command_line: Sequence[str] | None = None,
    progress: Progress | None = None,
    allow_mismatch: bool = False,
) -> dict:
    """What ``vmcdp compare`` does: run (or reuse from ``sources``) the methods and write the paper's
    table beside vmcdp's into the compare directory ``out_dir``.

    Returns
    -------
    dict
        ``table_md`` (the markdown table), ``out`` (the directory) and ``not_complete``
        (``{method: status}`` of the methods that ran to their end without doing their task).

    Raises
    ------
    ConfigError
        A ``--from`` run that does not fit (another config, an unfinished method, a bad file).
    SimulationError
        A method run here failed; what it wrote is published under ``runs/``.
    """
    from vmcdp_cli.experiment.compare import compare as compare_directory

    return compare_directory(
        scenario, Path(config_path), list(methods), Path(out_dir), [Path(s) for s in sources], overwrite,
        list(command_line or []), progress=progress, allow_mismatch=allow_mismatch,
    )  # fmt: skip


def bench(
    config: str | Path,
    out_dir: str | Path,
    methods: Sequence[str] | None = None,
    overrides: Sequence[str] = (),
    steps: int = 20,
    repeat: int = 3,
    kind: str = "bench",
    also: Sequence[str | Path] = (),
    backend: str = "python",
    overwrite: bool = False,
    command_line: Sequence[str] | None = None,
) -> BenchResult:
    """What ``vmcdp bench`` does: time planning steps along the closed loop and publish ``out_dir``.

    Parameters
    ----------
    config : str or Path
        The config file (``startup`` runs it in fresh ``vmcdp run`` processes).
    methods : sequence of str, optional
        Default: the config's methods.
    kind : {"bench", "scaling", "startup"}
        Step times; the node-count scaling study; or whole runs cold and warm.
    also : sequence of paths
        Further configs timed back to back with the same methods and overrides (``bench`` only).
    backend : {"python", "c"}
        ``c`` also times the exported C controller (``bench`` only).

    Returns
    -------
    BenchResult

    Raises
    ------
    ConfigError
        A bad config (any of them, checked before anything is timed), a bad combination of options.
    """
    if kind not in ("bench", "scaling", "startup"):
        raise ConfigError.single("kind", f"unknown bench kind {kind!r}; choose bench, scaling or startup")
    requested = list(methods) if methods else None
    spec, scenario = _load_spec(config, overrides, requested)
    chosen = requested or list(spec.methods)
    estimate(scenario, chosen)
    if also and kind == "scaling":
        raise ConfigError.single("--also", "times configs back to back; it does not combine with --scaling")
    if kind == "startup" and also:
        raise ConfigError.single("--startup", "times whole runs of one config; it does not combine with "
                                 "--scaling or --also")  # fmt: skip
    others = []
    for path in also:  # every config is checked before anything is timed
        other, other_scenario = _load_spec(path, overrides, chosen)
        estimate(other_scenario, chosen)
        others.append(OtherConfig(str(path), other, other_scenario))
    return bench_directory(
        str(config), spec, scenario, chosen, Path(out_dir), kind, steps=steps, repeat=repeat, overwrite=overwrite,
        command_line=list(command_line or []), others=others, backend=backend, requested=requested or [],
        overrides=list(overrides),
    )  # fmt: skip


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: its definition and every cell, built and checked before anything runs."""

    definition: Any  # vmcdp_cli.experiment.sweep.definition.SweepDefinition
    cells: list

    @property
    def methods(self) -> list[str]:
        """The methods each cell runs."""
        return list(self.definition.methods)

    @property
    def config_path(self) -> str:
        """The base config file."""
        return str(self.definition.config_path)


def prepare_sweep(
    config: str | Path | None = None,
    sweep_file: str | Path | None = None,
    grid: Sequence[str] = (),
    random: Sequence[str] = (),
    samples: int | None = None,
    seed: int | None = None,
    methods: Sequence[str] | None = None,
    overrides: Sequence[str] = (),
    max_cells: int = 10_000,
    scheduler: str | None = None,
) -> SweepPlan:
    """Define a parameter or Monte Carlo study and validate every cell (what ``vmcdp sweep`` checks first).

    Parameters
    ----------
    config : path, optional
        The base config (optional when ``sweep_file`` names one).
    sweep_file : path, optional
        A sweep file (YAML: config, grid, random, samples, seed, methods, overrides).
    grid : sequence of str
        ``"key=[v1, v2]"`` items (Cartesian product).
    random : sequence of str
        ``"key=uniform(lo, hi)"``, ``loguniform``, ``normal`` items (Monte Carlo, ``samples`` draws).
    max_cells : int
        Refuse a sweep of more cells (checked before any cell is built).
    scheduler : str, optional
        A Dask scheduler address, checked for form before the cells are validated.

    Raises
    ------
    ConfigError
        A bad definition, scheduler address, or cell (named by its parameters).
    """
    from vmcdp_cli.experiment.sweep.definition import define_sweep
    from vmcdp_cli.experiment.sweep.run import check_scheduler_address, prepare_cells

    definition = define_sweep(
        None if config is None else str(config), None if sweep_file is None else str(sweep_file),
        list(grid) or None, list(random) or None, samples, seed, list(methods) if methods else None,
        list(overrides) or None,
    )  # fmt: skip
    if scheduler:
        check_scheduler_address(scheduler)  # before the cells are validated: a typo costs nothing
    return SweepPlan(definition, prepare_cells(definition, max_cells))


def sweep(
    plan: SweepPlan,
    out_dir: str | Path,
    overwrite: bool = False,
    scheduler: str | None = None,
    workers: int = 1,
    command_line: Sequence[str] | None = None,
    progress: Callable | None = None,
    started: Callable[[], None] | None = None,
):
    """Run the cells of ``plan`` not yet complete in ``out_dir`` on Dask (resuming a previous sweep there).

    Parameters
    ----------
    scheduler : str, optional
        Address of a running Dask scheduler; a local cluster of ``workers`` processes otherwise.
    progress : callable, optional
        Called with the cell counts whenever they change.
    started : callable, optional
        Called once the directory is claimed and the scheduler reached.

    Returns
    -------
    SweepResult
        ``out``, ``counts``, ``status`` and ``table`` (the rows of ``sweep.csv``).
    """
    from vmcdp_cli.experiment.sweep.run import run_sweep

    return run_sweep(
        plan.definition, out_dir, overwrite=overwrite, scheduler=scheduler, workers=workers,
        command_line=list(command_line or []), progress=progress, cells=plan.cells, started=started,
    )  # fmt: skip


def sweep_summary(table: pd.DataFrame, metric: str = "performance_index") -> pd.DataFrame:
    """Per method: rows, complete and failed cells, and the mean, min and max of ``metric`` over complete ones."""
    from vmcdp_cli.experiment.sweep.run import summarise

    return summarise(table, metric)
