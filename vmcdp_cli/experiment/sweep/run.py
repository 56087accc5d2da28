"""``run_sweep``: the library function behind ``vmcdp sweep``, executed on Dask.

Each cell of a :class:`~vmcdp_cli.experiment.sweep.definition.SweepDefinition` runs as one
``dask.distributed`` task that calls :func:`vmcdp_cli.experiment.runner.run_experiment`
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
directory is complete and has the same config (:func:`cell_is_complete`); failed,
interrupted and damaged cells run again. One driver writes a sweep directory at a
time (its lock, :meth:`vmcdp_cli.store.outdir.OutputDirectory.claim`); each cell task
claims its cell first (:func:`run_cell`), so a task of an earlier, killed driver
finishes before the cell is looked at again, and a cell already written is
reported, not recomputed. ``sweep.csv`` and the manifest's counts say what the
cells' files say (:func:`cell_state`).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from vmcdp_cli.errors import ConfigError, ResultsExistError, SimulationError
from vmcdp_cli.store.results import Manifest
from vmcdp_cli.store.sweep_tables import methods_side_by_side
from vmcdp_cli.experiment.runner import SUMMARY_COLUMNS
from vmcdp_cli.signals import deferred, settle, signal_name
from vmcdp_cli.experiment.sweep.definition import MAX_CELLS, Cell, SweepDefinition, expand_cells, validate_cells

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
    config_text: str | None = None,
) -> dict:
    """Run one cell into ``cell_dir`` (a Dask task; runs on a worker).

    The cell is claimed first (``cells/.<id>.vmcdp-cell-lock``, waited for): a task of an earlier
    driver still running the same cell (an orphan of a killed driver) finishes first. A cell whose
    directory is then complete with this config (:func:`cell_is_complete`: written by that orphan,
    or by a worker that died before its result reached the driver) is not run again.

    Returns
    -------
    dict
        ``status`` (``complete`` or ``failed``), ``reason``, ``executor`` (``local`` or the address
        of the worker that wrote the files on disk) and ``reused`` (True when the cell was found complete).
    """
    from vmcdp_cli.spec.load import scenario_from_mapping
    from vmcdp_cli.store.outdir import FileLock
    from vmcdp_cli.experiment.runner import run_experiment

    address = executor or _worker_address()
    path = Path(cell_dir)
    cell = Cell(cell_info["id"], cell_info.get("params", {}), cell_info.get("sample"), data, config_text or "")
    claim = FileLock(path.parent / f".{path.name}.vmcdp-cell-lock")
    claim.acquire(block=True)
    try:
        if config_text is not None and cell_is_complete(cell, path, methods):
            found = _read_json(path / "manifest.json") or {}
            return {"status": "complete", "reason": "", "executor": found.get("executor") or "", "reused": True}
        scenario = scenario_from_mapping(data)
        try:
            run_experiment(
                scenario, methods, path, overwrite=True, command_line=command_line, config_path=config_path,
                manifest_extra={"sweep_cell": cell_info, "executor": address}, keep_going=True,
            )  # fmt: skip
        except SimulationError as exc:
            return {"status": "failed", "reason": str(exc), "executor": address, "reused": False}
        except Exception as exc:  # a cell's failure of any kind is recorded; the sweep goes on
            return {"status": "failed", "reason": f"{type(exc).__name__}: {exc}", "executor": address, "reused": False}
        return {"status": "complete", "reason": "", "executor": address, "reused": False}
    finally:
        claim.release()


def _worker_address() -> str:
    from distributed import get_worker

    try:
        return get_worker().address
    except ValueError:  # not on a worker (called directly)
        return "local"


def _read_json(path: Path) -> dict | None:
    from vmcdp_cli.store.outdir import read_manifest

    return read_manifest(path.parent) if path.name == "manifest.json" else None


def cell_is_complete(cell: Cell, cell_dir: Path, methods: list[str]) -> bool:
    """True when ``cell_dir`` holds this cell's complete result, every file agreeing with the manifest.

    The manifest says ``complete``, names this cell (``sweep_cell.id``) and these methods, the
    resolved ``config.yaml`` is this cell's, and ``summary.csv`` has a ``complete`` row for every
    method. Anything else (failed, interrupted, running, another config, a missing or damaged
    file) is run again on resume.
    """
    manifest = _read_json(cell_dir / "manifest.json")
    if not manifest or manifest.get("status") != "complete" or manifest.get("methods") != list(methods):
        return False
    if (manifest.get("sweep_cell") or {}).get("id") != cell.id:
        return False
    try:
        if (cell_dir / "config.yaml").read_text(encoding="utf-8") != cell.config_text:
            return False
        summary = pd.read_csv(cell_dir / "summary.csv")
    except (OSError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError):
        return False
    if not {"method", "status"} <= set(summary.columns):
        return False
    status = dict(zip(summary["method"].astype(str), summary["status"].astype(str)))
    return all(status.get(m) == "complete" for m in methods)


_cell_is_complete = cell_is_complete  # the name earlier code used


def prepare_sweep_directory(out: Path, definition: SweepDefinition, cells: list[Cell], overwrite: bool) -> None:
    """Check that ``out`` may be written: empty, or (resume) the same sweep, or (``overwrite``) a vmcdp result.

    Reads only; :func:`run_sweep` calls it before connecting to the scheduler and again once it holds
    the lock of ``out``. ``--overwrite`` never removes a directory that is not a vmcdp result
    (:func:`vmcdp_cli.store.outdir.check_output_path`).
    """
    from vmcdp_cli.store.outdir import check_output_path

    check_output_path(out, overwrite=True)  # refuses a file, a symlink, a directory that is not a vmcdp result
    if overwrite or not out.is_dir() or not any(out.iterdir()):
        return
    manifest = _read_json(out / "manifest.json")
    if not manifest or manifest.get("kind") != "sweep":
        raise ResultsExistError.single(str(out), "already holds results that are not a sweep; pass --overwrite")
    if _identity(manifest.get("definition") or {}) != _identity(_comparable(definition)):
        raise ResultsExistError.single(
            str(out), "holds a different sweep; pass --overwrite to replace it or choose another --out"
        )
    for cell in cells:
        config = out / "cells" / cell.id / "config.yaml"
        try:
            differs = config.is_file() and config.read_text(encoding="utf-8") != cell.config_text
        except (OSError, UnicodeDecodeError):
            differs = True
        if differs:
            raise ResultsExistError.single(
                str(out), f"cell {cell.id} was run with another config (was the base config edited?); "
                "pass --overwrite to start over",
            )  # fmt: skip


def _clear(out: Path) -> None:
    """Remove the sweep in ``out`` (checked to be a vmcdp result) and leave ``out`` empty; called under its lock."""
    import secrets

    if out.exists():
        old = out.parent / f".{out.name}.vmcdp-old-{secrets.token_hex(4)}"
        os.rename(out, old)
        shutil.rmtree(old, ignore_errors=True)
    out.mkdir()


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
        status, reason, executor = cell_state(cell, cell_dir, definition.methods, outcome.get(cell.id, {}))
        summary = {}
        if _own_manifest(cell, cell_dir) is not None and (cell_dir / "summary.csv").is_file():
            try:
                frame = pd.read_csv(cell_dir / "summary.csv")
                summary = {r["method"]: r for r in frame.to_dict("records")}
            except (OSError, ValueError, KeyError, pd.errors.ParserError, pd.errors.EmptyDataError):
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


def _own_manifest(cell: Cell, cell_dir: Path) -> dict | None:
    """The cell directory's manifest when it is this cell's (it names this cell, or no cell: hand-made)."""
    manifest = _read_json(cell_dir / "manifest.json")
    if manifest is None or (manifest.get("sweep_cell") or {}).get("id", cell.id) != cell.id:
        return None
    return manifest


def cell_state(cell: Cell, cell_dir: Path, methods: list[str], result: dict) -> tuple[str, str, str]:
    """A cell's ``(status, reason, executor)`` for sweep.csv: what its directory on disk says.

    The files decide: a finished run on disk (its manifest ``complete``, ``failed`` or
    ``interrupted``) gives the status, the reason and the executor (the worker that wrote the
    files), whatever its task returned. The task's result (``result``) is used only when the
    directory holds no finished run of this cell: the task died (a worker lost) or never started.
    """
    manifest = _own_manifest(cell, cell_dir)
    on_disk = manifest.get("status") if manifest else None
    if on_disk in ("complete", "failed", "interrupted"):
        reason = "" if on_disk == "complete" else str(manifest.get("error") or result.get("reason") or "")
        return on_disk, reason, str(manifest.get("executor") or "")
    if result:
        return str(result["status"]), str(result.get("reason") or ""), str(result.get("executor") or "")
    return ("interrupted" if on_disk == "running" else "not run"), "", ""


def _reason_for(method: str, status: str, reason: str) -> str:
    """The part of a cell's failure message about ``method`` (messages are ``method: what``, joined by "; ")."""
    if status == "complete" or not reason:
        return ""
    parts = [p.removeprefix("SimulationError: ") for p in str(reason).split("; ")]
    mine = [p for p in parts if p.startswith(f"{method}:")]
    return "; ".join(mine) if mine else str(reason)


def _write_table(out: Path, table: pd.DataFrame) -> None:
    """sweep.csv (and methods.csv) replaced atomically: a full disk leaves the previous file and no temporary one."""
    from vmcdp_cli.store.outdir import atomic_write_with

    atomic_write_with(out / "sweep.csv", lambda tmp: table.to_csv(tmp, index=False))
    if table["method"].nunique() >= 2:
        wide = methods_side_by_side(table)
        atomic_write_with(out / "methods.csv", lambda tmp: wide.to_csv(tmp, index=False))


#: Address schemes ``--scheduler`` accepts: what a ``dask scheduler`` listens on by default, and TLS.
SCHEDULER_SCHEMES = ("tcp", "tls")


def check_scheduler_address(address: str) -> None:
    """Refuse (ConfigError on ``--scheduler``) an address that is not ``[tcp://|tls://]host:port``.

    ``tls://`` also needs Dask's TLS settings (``distributed.comm.tls.ca-file`` and the client
    certificate, in the Dask config): without them it is refused here, before connecting.
    """
    from urllib.parse import urlsplit

    text = address if "://" in address else f"tcp://{address}"
    parts = urlsplit(text)
    if parts.scheme not in SCHEDULER_SCHEMES:
        raise ConfigError.single("--scheduler", f"{address}: the scheme {parts.scheme}:// is not supported; "
                                 f"give {' or '.join(s + '://host:port' for s in SCHEDULER_SCHEMES)}")  # fmt: skip
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None or parts.path not in ("", "/") or parts.query or parts.fragment:
        raise ConfigError.single("--scheduler", f"{address} is not an address of the form tcp://host:port")
    if parts.scheme == "tls":
        import dask

        if not (dask.config.get("distributed.comm.tls.ca-file", None) and dask.config.get("distributed.comm.tls.client.cert", None)):
            raise ConfigError.single("--scheduler", f"{address}: tls:// needs the Dask config's distributed.comm.tls "
                                     "ca-file and client cert (see the Dask TLS docs); none is set")  # fmt: skip


def _open_client(scheduler: str | None, workers: int):
    """A Dask client: a LocalCluster of ``workers`` single-threaded processes, or ``Client(scheduler)``."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        check_scheduler_address(scheduler)
        try:
            return Client(scheduler, timeout="10s"), None
        except Exception as exc:  # noqa: BLE001 - every way a connection fails is one line, exit 2
            text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError.single("--scheduler", f"cannot connect to {scheduler}: {text}") from None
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
    started: Callable[[], None] | None = None,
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
    started : callable, optional
        Called once the directory is claimed and the scheduler reached, before anything is written.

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

    from vmcdp_cli._version import __version__
    from vmcdp_cli.store.outdir import MARKER, OutputDirectory

    out = Path(out_dir)
    cells = cells if cells is not None else prepare_cells(definition)
    prepare_sweep_directory(out, definition, cells, overwrite)  # reads only: exit 2 here writes nothing
    client = cluster = None
    if scheduler:  # connect before anything is written: an unreachable scheduler is exit 2 with nothing on disk
        client, cluster = _open_client(scheduler, workers)
    claim = OutputDirectory(out, overwrite=True)
    try:
        claim.claim()  # one driver per sweep directory (exit 2 for a second one); stale staging removed
        prepare_sweep_directory(out, definition, cells, overwrite)  # again, under the lock
        if overwrite:
            _clear(out)
        (out / "cells").mkdir(parents=True, exist_ok=True)
    except BaseException:
        claim.release()
        if client is not None:
            client.close()
        raise
    try:
        if started is not None:
            started()
        return _run_claimed(definition, out, cells, overwrite, scheduler, workers, command_line, progress,
                            client, cluster, __version__, dask.__version__, distributed.__version__, MARKER)  # fmt: skip
    finally:
        claim.release()


def _run_claimed(definition, out, cells, overwrite, scheduler, workers, command_line, progress, client, cluster,
                 version, dask_version, distributed_version, marker) -> SweepResult:  # fmt: skip
    """The body of :func:`run_sweep` once ``out`` is locked (and, with ``scheduler``, the client connected)."""
    todo = [c for c in cells if not cell_is_complete(c, out / "cells" / c.id, definition.methods)]
    before = {c.id for c in cells} - {c.id for c in todo}
    counts = SweepCounts(total=len(cells), skipped=len(before))
    outcome: dict[str, dict] = {}
    manifest = Manifest(out / "manifest.json", command_line or [], definition.config_path, definition.methods)
    manifest.data.update(
        kind="sweep", vmcdp_version=version, dask=dask_version, distributed=distributed_version,
        definition=_comparable(definition), grid_keys=list(definition.grid), random_keys=list(definition.random),
        scheduler=scheduler or "local", workers=None, cells=counts.as_dict(),
    )  # fmt: skip
    manifest.data[marker] = "sweep"
    manifest.save()

    def report() -> None:
        manifest.data["cells"] = counts.as_dict()
        manifest.save()
        if progress is not None:
            progress(counts)

    futures: dict = {}
    status = "complete"
    stop_signal = None
    try:
        report()
        if todo:
            if client is None:
                client, cluster = _open_client(None, workers)
            manifest.data["workers"] = sorted(client.scheduler_info().get("workers", {}))
            executor = "local" if cluster is not None else None
            line = list(command_line or [])
            for cell in todo:
                info = {"id": cell.id, "sample": cell.sample, "params": cell.params}
                future = client.submit(
                    run_cell, cell.data, definition.methods, str((out / "cells" / cell.id).resolve()), info,
                    executor, line, definition.config_path, cell.config_text, pure=False,
                    key=f"vmcdp-cell-{cell.id}-{time.time_ns()}",
                )  # fmt: skip
                futures[future] = cell
            _collect(client, futures, outcome, counts, report, out, definition.methods,
                     on_done=lambda: _write_table(out, collect_table(out, definition, cells, outcome)))  # fmt: skip
    except Exception:
        status = "failed"
        raise
    except KeyboardInterrupt as exc:
        status, stop_signal = "interrupted", exc
        waiting = [f for f in futures if futures[f].id not in outcome]
        if client is not None and waiting:
            client.cancel(waiting)
        for f in waiting:
            outcome[futures[f].id] = {"status": "interrupted", "reason": "the sweep was interrupted"}
        raise
    finally:
        late_stop = None
        try:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
        except KeyboardInterrupt as stop:  # Ctrl-C while the cluster shuts down: the sweep still ends marked
            status, late_stop, stop_signal = "interrupted", stop, stop
        with deferred():  # a further signal waits until the table and the manifest are written
            table = collect_table(out, definition, cells, outcome)
            _write_table(out, table)
            _count_from_table(counts, table, before)  # the counts say what sweep.csv says
            if status != "interrupted":
                status = "failed" if counts.failed else status
            manifest.data["cells"] = counts.as_dict()
            error = None if status == "complete" else f"{counts.failed} of {counts.total} cells failed"
            if status == "interrupted":
                error = f"interrupted by {signal_name(stop_signal)}"
            elif sys.exc_info()[1] is not None:
                error = f"{type(sys.exc_info()[1]).__name__}: {sys.exc_info()[1]}"
            manifest.finish(status, error, signal_name(stop_signal) if stop_signal is not None else None)
            settle()  # the sweep's table and manifest are final: a later signal changes nothing, and is ignored
        if late_stop is not None:
            raise late_stop
    return SweepResult(out, counts, status, table)


def _count_from_table(counts: SweepCounts, table: pd.DataFrame, before: set[str]) -> None:
    """Set the cell counts from sweep.csv: a cell is done when all its rows are complete."""
    per_cell = table.groupby("cell", sort=False)["status"].agg(lambda s: "complete" if (s == "complete").all() else
                                                              ("interrupted" if (s.isin(["interrupted", "not run"])).all()
                                                               else "failed"))  # fmt: skip
    counts.skipped = sum(1 for c, st in per_cell.items() if c in before and st == "complete")
    counts.done = sum(1 for c, st in per_cell.items() if c not in before and st == "complete")
    counts.failed = sum(1 for st in per_cell if st == "failed")
    counts.interrupted = sum(1 for st in per_cell if st == "interrupted")
    counts.running = 0


def _collect(
    client, futures: dict, outcome: dict, counts: SweepCounts, report: Callable[[], None], out: Path,
    methods: list[str], on_done: Callable[[], None],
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
            if cell_is_complete(cell, out / "cells" / cell.id, methods):  # the files decide, not the task
                counts.done += 1
            else:
                counts.failed += 1
        if done:
            on_done()
        processing = sum(len(v) for v in client.processing().values())
        threads = sum(client.nthreads().values())
        counts.running = min(processing, threads, len(pending))
        report()


def prepare_cells(definition: SweepDefinition, max_cells: int = MAX_CELLS) -> list[Cell]:
    """Expand and validate every cell (nothing runs; ConfigError names the first bad cell).

    A sweep of more than ``max_cells`` cells is refused before any cell is built.
    """
    cells = expand_cells(definition, max_cells)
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
