"""``run_sweep``: the library function behind ``vmcdp sweep``, executed on Dask.

Each cell of a :class:`~vmcdp_cli.sweep_definition.SweepDefinition` runs as one
``dask.distributed`` task that calls :func:`vmcdp_cli.runner.run_experiment`
into ``DIR/cells/<id>/`` (a normal run directory whose manifest also records
``sweep_cell`` and ``executor``). By default the tasks go to a ``LocalCluster``
on this machine (one process per worker, one thread each, so numba kernels do
not oversubscribe the cores); given a scheduler address, the same tasks go to
that cluster through ``Client(address)``. The workers of a remote cluster must
have vmcdp installed and see ``DIR`` on a shared filesystem.

A sweep directory holds

* ``manifest.json``: the sweep definition, scheduler, versions, commit, start
  and end, status (``running``, ``complete``, ``failed`` when a cell failed,
  ``interrupted``) and the cell counts;
* ``sweep.csv``: one row per cell and method (``cell``, ``sample``, the swept keys,
  ``method``, ``status``, ``reason``, ``executor``, then the summary columns),
  rewritten after every finished cell;
* ``methods.csv`` (sweeps of two or more methods): one row per cell with each
  method's ``performance_index`` side by side and each later method's relative
  difference to the first one listed, ``(PI_m - PI_first) / PI_first``;
* ``cells/<id>/``: the run directories.

Running the same sweep into the same directory skips the cells whose run
directory is complete and has the same config; failed and interrupted cells run
again.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import ConfigError, ResultsExistError, SimulationError
from .results import Manifest
from .runner import SUMMARY_COLUMNS
from .signals import deferred, settle
from .sweep_definition import Cell, SweepDefinition, expand_cells, validate_cells

#: Leading columns of sweep.csv before the swept keys (``sample`` only for Monte Carlo sweeps).
ID_COLUMNS = ["cell", "sample"]
#: Columns after the swept keys, before the summary columns.
CELL_COLUMNS = ["method", "status", "reason", "executor"]


@dataclass
class SweepCounts:
    """Cell counts shown by the progress bar and written to the manifest."""

    total: int = 0
    done: int = 0
    failed: int = 0
    skipped: int = 0
    running: int = 0
    interrupted: int = 0

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("total", "done", "failed", "skipped", "running", "interrupted")}


@dataclass
class SweepResult:
    out: Path
    counts: SweepCounts
    status: str
    table: pd.DataFrame = field(default_factory=pd.DataFrame)


def run_cell(
    data: dict,
    methods: list[str],
    cell_dir: str,
    cell_info: dict,
    executor: str | None,
    command_line: list[str],
    config_path: str,
) -> dict:
    """Run one cell into ``cell_dir`` (a Dask task; runs on a worker).

    Returns
    -------
    dict
        ``status`` (``complete`` or ``failed``), ``reason`` and ``executor`` (``local`` or the worker's address).
    """
    from .config import build_scenario, parse_config
    from .runner import run_experiment

    address = executor or _worker_address()
    scenario = build_scenario(parse_config(data))
    try:
        run_experiment(
            scenario, methods, cell_dir, overwrite=True, command_line=command_line, config_path=config_path,
            manifest_extra={"sweep_cell": cell_info, "executor": address}, keep_going=True,
        )  # fmt: skip
    except SimulationError as exc:
        return {"status": "failed", "reason": str(exc), "executor": address}
    except Exception as exc:  # a cell's failure of any kind is recorded; the sweep goes on
        return {"status": "failed", "reason": f"{type(exc).__name__}: {exc}", "executor": address}
    return {"status": "complete", "reason": "", "executor": address}


def _worker_address() -> str:
    from distributed import get_worker

    try:
        return get_worker().address
    except ValueError:  # not on a worker (called directly)
        return "local"


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _cell_is_complete(cell: Cell, cell_dir: Path, methods: list[str]) -> bool:
    manifest = _read_json(cell_dir / "manifest.json")
    if not manifest or manifest.get("status") != "complete" or manifest.get("methods") != list(methods):
        return False
    try:
        return (cell_dir / "config.yaml").read_text(encoding="utf-8") == cell.config_text
    except OSError:
        return False


def prepare_sweep_directory(out: Path, definition: SweepDefinition, cells: list[Cell], overwrite: bool) -> None:
    """Create ``out``, clear it (``overwrite``) or check that it holds the same sweep (resume)."""
    if out.exists() and not out.is_dir():
        raise ResultsExistError.single(str(out), "exists and is not a directory")
    manifest = _read_json(out / "manifest.json") if out.is_dir() else None
    if overwrite:
        shutil.rmtree(out / "cells", ignore_errors=True)
        shutil.rmtree(out / "plots", ignore_errors=True)
        for name in ("sweep.csv", "manifest.json"):
            (out / name).unlink(missing_ok=True)
    elif out.is_dir() and any(out.iterdir()):
        if not manifest or manifest.get("kind") != "sweep":
            raise ResultsExistError.single(str(out), "already holds results that are not a sweep; pass --overwrite")
        if _identity(manifest.get("definition") or {}) != _identity(_comparable(definition)):
            raise ResultsExistError.single(
                str(out), "holds a different sweep; pass --overwrite to replace it or choose another --out"
            )
        for cell in cells:
            config = out / "cells" / cell.id / "config.yaml"
            if config.is_file() and config.read_text(encoding="utf-8") != cell.config_text:
                raise ResultsExistError.single(
                    str(out), f"cell {cell.id} was run with another config (was the base config edited?); "
                    "pass --overwrite to start over",
                )  # fmt: skip
    (out / "cells").mkdir(parents=True, exist_ok=True)


def _identity(definition: dict) -> dict:
    """What makes two sweeps the same: everything but where the files were named from."""
    return {k: v for k, v in definition.items() if k not in ("config", "sweep_file", "description")}


def _comparable(definition: SweepDefinition) -> dict:
    """The definition as it round-trips through JSON (so a stored one compares equal)."""
    return json.loads(json.dumps(definition.as_dict()))


def _value_text(value) -> object:
    return json.dumps(value) if isinstance(value, (list, dict)) else value


def collect_table(out: Path, definition: SweepDefinition, cells: list[Cell], outcome: dict[str, dict]) -> pd.DataFrame:
    """sweep.csv: one row per cell and method, from the cells' summary.csv and manifest.json."""
    rows = []
    keys = definition.keys
    for cell in cells:
        cell_dir = out / "cells" / cell.id
        manifest = _read_json(cell_dir / "manifest.json") or {}
        result = outcome.get(cell.id, {})
        status = result.get("status") or manifest.get("status") or "not run"
        reason = result.get("reason") or manifest.get("error") or ""
        executor = result.get("executor") or manifest.get("executor") or ""
        summary = {}
        if (cell_dir / "summary.csv").is_file():
            try:
                frame = pd.read_csv(cell_dir / "summary.csv")
                summary = {r["method"]: r for r in frame.to_dict("records")}
            except (pd.errors.EmptyDataError, KeyError):
                summary = {}
        for method in definition.methods:
            row = {"cell": cell.id, "sample": cell.sample} if definition.random else {"cell": cell.id}
            row.update({k: _value_text(cell.params.get(k)) for k in keys})
            found = summary.get(method)
            if found is not None:
                method_status = str(found.get("status", status))
            else:  # every method of a cell is attempted: no row means it failed before its first step
                method_status = {"complete": "not run", "running": "interrupted"}.get(status, status)
            row.update(method=method, status=method_status, reason=_reason_for(method, method_status, reason),
                       executor=executor)  # fmt: skip
            for col, value in (found or {}).items():
                if col not in ("method", "status"):
                    row[col] = value
            rows.append(row)
    columns = (ID_COLUMNS if definition.random else ["cell"]) + keys + CELL_COLUMNS
    frame = pd.DataFrame(rows)
    extra = [c for c in SUMMARY_COLUMNS if c not in ("method", "status")]
    extra += [c for c in frame.columns if c not in columns and c not in extra]
    return frame.reindex(columns=columns + extra)


def _reason_for(method: str, status: str, reason: str) -> str:
    """The part of a cell's failure message about ``method`` (messages are ``method: what``, joined by "; ")."""
    if status == "complete" or not reason:
        return ""
    parts = [p.removeprefix("SimulationError: ") for p in str(reason).split("; ")]
    mine = [p for p in parts if p.startswith(f"{method}:")]
    return "; ".join(mine) if mine else str(reason)


def methods_side_by_side(table: pd.DataFrame, metric: str = "performance_index") -> pd.DataFrame:
    """One row per cell: the swept keys, ``metric`` of each method and each later method's relative difference.

    Parameters
    ----------
    table : DataFrame
        ``sweep.csv`` (one row per cell and method).

    Returns
    -------
    DataFrame
        Columns ``cell`` (``sample``), the swept keys, ``<metric>[<method>]`` per method in the
        order of ``table``, then ``relative_difference[<method>]`` = ``(m - first) / first`` per
        later method; NaN where either row is not complete.
    """
    methods = list(dict.fromkeys(table["method"]))
    index = [c for c in table.columns[: list(table.columns).index("method")]]
    values = pd.to_numeric(table[metric], errors="coerce").where(table["status"] == "complete")
    rows = []
    for _, group in table.groupby("cell", sort=False):
        row = group.iloc[0][index].to_dict()
        by_method = dict(zip(group["method"], values[group.index]))
        row.update({f"{metric}[{m}]": by_method.get(m, np.nan) for m in methods})
        first = by_method.get(methods[0], np.nan)
        for m in methods[1:]:
            row[f"relative_difference[{m}]"] = (by_method.get(m, np.nan) - first) / first
        rows.append(row)
    return pd.DataFrame(rows)


def _write_table(out: Path, table: pd.DataFrame) -> None:
    tmp = out / "sweep.csv.tmp"
    table.to_csv(tmp, index=False)
    tmp.replace(out / "sweep.csv")
    if table["method"].nunique() >= 2:
        tmp = out / "methods.csv.tmp"
        methods_side_by_side(table).to_csv(tmp, index=False)
        tmp.replace(out / "methods.csv")


def _open_client(scheduler: str | None, workers: int):
    """A Dask client: a LocalCluster of ``workers`` single-threaded processes, or ``Client(scheduler)``."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError.single("--scheduler", f"cannot connect to {scheduler}: {exc}") from None
    # One task per worker thread at a time, so "running" counts what is executing.
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0}):
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
            silence_logs=logging.ERROR, env={"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
        )  # fmt: skip
    return Client(cluster), cluster


def run_sweep(
    definition: SweepDefinition,
    out_dir: str | Path,
    overwrite: bool = False,
    scheduler: str | None = None,
    workers: int = 1,
    command_line: list[str] | None = None,
    progress: Callable[[SweepCounts], None] | None = None,
    cells: list[Cell] | None = None,
) -> SweepResult:
    """Validate every cell, then run the cells not yet complete on Dask.

    Parameters
    ----------
    definition : SweepDefinition
    out_dir : path
        The sweep directory.
    overwrite : bool
        Start over instead of resuming.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); a LocalCluster otherwise.
    workers : int
        Worker processes of the LocalCluster (ignored with ``scheduler``).
    progress : callable, optional
        Called with the counts whenever they change.
    cells : list of Cell, optional
        Already validated cells (from :func:`prepare_cells`).

    Returns
    -------
    SweepResult

    Raises
    ------
    ConfigError
        A cell is invalid (nothing has run), the directory holds another sweep, or the scheduler
        cannot be reached.
    KeyboardInterrupt
        After cancelling the remaining tasks and marking the sweep ``interrupted``.
    """
    import dask
    import distributed

    from . import __version__

    out = Path(out_dir)
    cells = cells if cells is not None else prepare_cells(definition)
    prepare_sweep_directory(out, definition, cells, overwrite)
    todo = [c for c in cells if not _cell_is_complete(c, out / "cells" / c.id, definition.methods)]
    counts = SweepCounts(total=len(cells), skipped=len(cells) - len(todo))
    outcome: dict[str, dict] = {}
    manifest = Manifest(out / "manifest.json", command_line or [], definition.config_path, definition.methods)
    manifest.data.update(
        kind="sweep", vmcdp_version=__version__, dask=dask.__version__, distributed=distributed.__version__,
        definition=_comparable(definition), grid_keys=list(definition.grid), random_keys=list(definition.random),
        scheduler=scheduler or "local", workers=None, cells=counts.as_dict(),
    )  # fmt: skip
    manifest.save()

    def report() -> None:
        manifest.data["cells"] = counts.as_dict()
        manifest.save()
        if progress is not None:
            progress(counts)

    report()
    client = cluster = None
    futures: dict = {}
    status = "complete"
    try:
        if todo:
            client, cluster = _open_client(scheduler, workers)
            manifest.data["workers"] = sorted(client.scheduler_info().get("workers", {}))
            executor = "local" if cluster is not None else None
            line = list(command_line or [])
            for cell in todo:
                info = {"id": cell.id, "sample": cell.sample, "params": cell.params}
                future = client.submit(
                    run_cell, cell.data, definition.methods, str((out / "cells" / cell.id).resolve()), info,
                    executor, line, definition.config_path, pure=False, key=f"vmcdp-cell-{cell.id}-{time.time_ns()}",
                )  # fmt: skip
                futures[future] = cell
            _collect(client, futures, outcome, counts, report,
                     on_done=lambda: _write_table(out, collect_table(out, definition, cells, outcome)))
        if counts.failed:
            status = "failed"
    except Exception:
        status = "failed"
        raise
    except KeyboardInterrupt:
        status = "interrupted"
        pending = [f for f in futures if futures[f].id not in outcome]
        if client is not None and pending:
            client.cancel(pending)
        for f in pending:
            outcome[futures[f].id] = {"status": "interrupted", "reason": "the sweep was interrupted"}
        counts.interrupted, counts.running = len(pending), 0
        raise
    finally:
        late_stop = None
        try:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        except KeyboardInterrupt as stop:  # Ctrl-C while the cluster shuts down: the sweep still ends marked
            status, late_stop = "interrupted", stop
        if status == "interrupted":  # a cell that finished while the tasks were being cancelled is complete
            by_id = {c.id: c for c in cells}
            for cid, result in outcome.items():
                if result["status"] != "interrupted":
                    continue
                if _cell_is_complete(by_id[cid], out / "cells" / cid, definition.methods):
                    outcome[cid] = {"status": "complete", "reason": ""}
                    counts.done, counts.interrupted = counts.done + 1, counts.interrupted - 1
        with deferred():  # a further signal waits until the table and the manifest are written
            table = collect_table(out, definition, cells, outcome)
            _write_table(out, table)
            manifest.data["cells"] = counts.as_dict()
            error = None if status == "complete" else f"{counts.failed} of {counts.total} cells failed"
            if status == "interrupted":
                error = "interrupted by the user"
            elif status == "failed" and sys.exc_info()[1] is not None:
                error = f"{type(sys.exc_info()[1]).__name__}: {sys.exc_info()[1]}"
            manifest.finish(status, error)
            settle()  # the sweep's table and manifest are final: a later signal changes nothing, and is ignored
        if late_stop is not None:
            raise late_stop
    return SweepResult(out, counts, status, table)


def _collect(
    client, futures: dict, outcome: dict, counts: SweepCounts, report: Callable[[], None], on_done: Callable[[], None]
) -> None:
    """Wait for the tasks, recording each cell as it finishes (then ``on_done()``); refresh the counts every second."""
    from distributed import wait

    pending = set(futures)
    while pending:
        try:
            done, pending = wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
        except TimeoutError:
            done = set()
        for future in done:
            cell = futures[future]
            try:
                result = future.result()
            except Exception as exc:  # the task itself died (a worker lost, say): the cell failed
                result = {"status": "failed", "reason": f"{type(exc).__name__}: {exc}", "executor": ""}
            outcome[cell.id] = result
            if result["status"] == "complete":
                counts.done += 1
            else:
                counts.failed += 1
        if done:
            on_done()
        processing = sum(len(v) for v in client.processing().values())
        threads = sum(client.nthreads().values())
        counts.running = min(processing, threads, len(pending))
        report()


def prepare_cells(definition: SweepDefinition) -> list[Cell]:
    """Expand and validate every cell (nothing runs; ConfigError names the first bad cell)."""
    cells = expand_cells(definition)
    if not cells:
        raise ConfigError.single("--grid", "the sweep has no cells")
    return validate_cells(cells, definition.methods)


def summarise(table: pd.DataFrame, metric: str = "performance_index") -> pd.DataFrame:
    """Per method: cells, complete, failed and the metric's mean, min and max over complete rows."""
    rows = []
    for method, group in table.groupby("method", sort=False):
        ok = group[group["status"] == "complete"]
        values = pd.to_numeric(ok[metric], errors="coerce") if metric in ok else pd.Series(dtype=float)
        rows.append({
            "method": method, "rows": len(group), "complete": len(ok),
            "failed": int((group["status"] != "complete").sum()),
            "mean": float(values.mean()) if len(values) else np.nan,
            "min": float(values.min()) if len(values) else np.nan,
            "max": float(values.max()) if len(values) else np.nan,
        })  # fmt: skip
    return pd.DataFrame(rows)
