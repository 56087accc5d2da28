"""The ``vmcdp`` command line.

Each command parses its arguments, calls one library function and maps the
typed errors to exit codes: 0 success, 2 bad config or usage (the message names
the field or file), 1 runtime failure (what was computed stays on disk),
128 + N when signal N (SIGINT, SIGTERM, SIGHUP) stopped it (rows kept, manifest
``interrupted``). The library never exits the process; only :func:`main` does,
through Typer.
"""

from __future__ import annotations

import json
import secrets
import sys
import warnings
from collections.abc import Callable
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path
from typing import Optional

import typer
from rich import box
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from vmcdp_cli import api
from vmcdp_cli.errors import ConfigError, ConfigWarning, ResultsNotWritten, SimulationError, VmcdpError
from vmcdp_cli.formatting import format_bytes, format_seconds
from vmcdp_cli.store.results import command_as_typed
from vmcdp_cli.signals import exit_code, ignore_signals, interruptible, interruption_of, signal_name
from vmcdp_cli.spec.schema import unique_methods
from vmcdp_cli.planning import BASELINES, METHODS

#: The paper's methods, which ``compare`` runs by default (the baselines on request).
PAPER_METHODS = tuple(m for m in METHODS if m not in BASELINES)

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Dynamic-programming optimal control with search-space dimension reduction (VI, ID-VI, ID-VMC-VI).",
)
err = Console(stderr=True, highlight=False, soft_wrap=True)
out = Console(highlight=False, width=120)


def _fail_config(exc: ConfigError) -> None:
    for path, message in exc.problems:
        err.print(f"{path}: {message}" if path else message, markup=False)
    raise typer.Exit(2)


#: The ConfigWarnings already printed by the running command: each is printed once (issue 24: ``plot``
#: built the config three times and printed its rank warning three times).
_shown_warnings: set[str] = set()


def _show_warning(message, category, filename, lineno, file=None, line=None):  # noqa: ARG001
    if issubclass(category, ConfigWarning):
        text = str(message)
        if text not in _shown_warnings:
            _shown_warnings.add(text)
            err.print(f"warning: {text}", markup=False)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


_default_showwarning = warnings.showwarning


@contextmanager
def _exit_codes(kept: Callable[[], Path | None] = lambda: None):
    """Map typed errors to exit codes: ConfigError -> 2, SimulationError -> 1, a signal -> 128 + its number.

    SIGINT, SIGTERM and SIGHUP are turned into an interruption for the whole
    command (:mod:`vmcdp_cli.signals`); ConfigWarnings are printed as ``warning:``
    lines. ``kept`` names the directory whose partial results survive.
    """
    previous = warnings.showwarning
    warnings.showwarning = _show_warning
    _shown_warnings.clear()  # once per command
    try:
        with interruptible(), warnings.catch_warnings():
            warnings.simplefilter("always", ConfigWarning)
            warnings.showwarning = _show_warning
            try:
                yield
            except (VmcdpError, OSError):
                raise
            except Exception as exc:  # a signal inside a compiled kernel arrives as a SystemError
                stop = interruption_of(exc)
                if stop is None:
                    raise
                raise stop from None
    except ConfigError as exc:
        _fail_config(exc)
    except SimulationError as exc:
        rows = getattr(exc, "rows", None)
        if rows:
            _print_summary(rows)
        err.print(f"error: {exc}", markup=False)
        where = getattr(exc, "kept", None) if isinstance(exc, ResultsNotWritten) else kept()
        if where is not None and Path(where).exists():
            err.print(f"partial results kept in {where}", markup=False)
        raise typer.Exit(1) from None
    except KeyboardInterrupt as exc:
        err.print(f"interrupted by {signal_name(exc)}", markup=False)
        if kept() is not None and Path(kept()).exists():
            err.print(f"partial results kept in {kept()}", markup=False)
        raise typer.Exit(exit_code(exc)) from None
    except OSError as exc:  # the disk filled up, a file vanished: a runtime failure, never a traceback
        err.print(f"error: {exc}", markup=False)
        raise typer.Exit(1) from None
    finally:
        warnings.showwarning = previous


def _requested_methods(requested: list[str] | None, option: str = "--method") -> list[str] | None:
    """The methods named on the command line, checked against ``solvers.METHODS``, repeats dropped (warned)."""
    if not requested:
        return None
    bad = [m for m in requested if m not in METHODS]
    if bad:
        raise ConfigError.single(option, f"unknown method {bad[0]!r}; choose from {', '.join(METHODS)}")
    return unique_methods(list(requested), option)


def _default_out(kind: str, config: str) -> Path:
    """``results/<kind>/<stem>-<time>-<8 hex digits>``: unique even for runs started in the same second.

    Eight random hex digits (32 bits) make two names drawn in the same second collide with
    probability about 1e-10 per pair; four (16 bits) collided in CI in 50 draws. A name already on
    disk is never returned.
    """
    while True:
        name = f"{Path(config).stem}-{datetime.now():%Y%m%d-%H%M%S}-{secrets.token_hex(4)}"
        candidate = Path(f"results/{kind}") / name
        if not candidate.exists():
            return candidate


def _fmt_bytes(n: float) -> str:
    return format_bytes(n)


def _fmt_ms(seconds: float) -> str:
    return format_seconds(seconds)


def _print_summary(rows: list[dict]) -> None:
    """The table printed after ``run``: one column per method, one line per quantity.

    Status, arrival, final error, the smallest clearance to any obstacle, infeasible steps
    (the lookahead found no feasible candidate), violating steps (an executed step crossed a
    constraint), and the per-step planning time: first step, median and mean over every step.
    """
    clearance_cols = sorted({c for r in rows for c in r if c.startswith("min_clearance_")})

    def arrival(r):
        a = r.get("arrival_time", float("nan"))
        return "-" if a != a else f"{a:.4g} s"

    def clearance(r):
        values = [r[c] for c in clearance_cols if c in r]
        return f"{min(values):.4g}" if values else "-"

    lines: list[tuple[str, Callable[[dict], str]]] = [
        ("status", lambda r: str(r.get("status", ""))),
        ("steps", lambda r: str(r["steps"])),
        ("performance index", lambda r: f"{r['performance_index']:.4g}"),
        ("reached", lambda r: str(r.get("reached", ""))),
        ("arrival", arrival),
        ("final error", lambda r: f"{r['final_error']:.3g}"),
    ]
    if clearance_cols:
        lines.append(("min clearance", clearance))
    if any("return_mean" in r for r in rows):  # a gymnasium plant: the environment's own score
        lines += [
            ("episodes (mean length)", lambda r: f"{r.get('episodes', '-')} ({r.get('length_mean', float('nan')):.4g})"),
            ("return mean ± std", lambda r: f"{r.get('return_mean', float('nan')):.4g} ± {r.get('return_std', float('nan')):.3g}"),
        ]
    lines += [
        ("infeasible steps", lambda r: str(r.get("infeasible_steps", 0))),
        ("fallback steps", lambda r: str(r.get("fallback_steps", 0))),
        ("non-converged steps", lambda r: str(r.get("nonconverged_steps", 0))),
        ("violating steps", lambda r: str(r.get("violating_steps", 0))),
        ("plan first", lambda r: _fmt_ms(r["plan_s_first"])),
        ("plan median", lambda r: _fmt_ms(r["plan_s_median"])),
        ("plan mean", lambda r: _fmt_ms(r["plan_s_mean"])),
        ("table", lambda r: _fmt_bytes(r["table_bytes"])),
        ("peak", lambda r: _fmt_bytes(r["peak_bytes"])),
        ("converged", lambda r: str(r["converged"])),
    ]
    table = Table(title="vmcdp summary", box=box.SIMPLE_HEAD)
    table.add_column("")
    for r in rows:
        table.add_column(r["method"], justify="right")
    for label, cell in lines:
        table.add_row(label, *[cell(r) for r in rows])
    out.print(table)


def _id_law_line(scenario) -> str:
    """What ``--dry-run`` says about the inverse-dynamics law the ID methods will use (issues 10, 15)."""
    system = scenario.problem.system
    r = int(getattr(system, "id_steps", 1))
    law = "one-step (eq. 7)" if r == 1 else f"{r}-step (solver.id_steps, beyond the paper)"
    return f"id law: {law}, saturation {system.saturation}"


@app.command()
def run(
    config: str = typer.Argument(..., help="YAML problem spec"),
    method: Optional[list[str]] = typer.Option(None, "--method", "-m", help=f"{', '.join(METHODS)} (repeatable)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Run directory [results/runs/<stem>-<time>-<hex>]"),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace results already in --out"),
    overrides: Optional[list[str]] = typer.Option(None, "--set", help="Override a field: path.to.field=value"),
    dry_run: bool = typer.Option(
        False, "--dry-run", help="Print the resolved config, the estimates and the pre-flight (a few nominal steps "
        "of each method, timed here); write nothing"),
    no_preflight: bool = typer.Option(False, "--no-preflight", help="With --dry-run: skip the pre-flight"),
    backend: str = typer.Option("python", "--backend", help="python, or c: plan through the exported C controller "
                                "(id-vmc-vi, id-vi; needs a C compiler)"),
) -> None:
    """Run the closed loop for each method and write CSV results."""
    target: Path | None = None
    with _exit_codes(lambda: target):
        requested = _requested_methods(method)
        scenario = api.load(config, overrides or [], methods=requested)
        methods = requested or list(scenario.methods)
        estimates = api.estimate(scenario, methods, check=False)
        if dry_run:
            out.print(scenario.config_yaml(), markup=False)
            out.print(_id_law_line(scenario), markup=False)
            for m, e in estimates.items():
                out.print(
                    f"{m}: search space {e['search_space']} = {e['search_space_nodes']} nodes; "
                    f"table ~ {_fmt_bytes(e['table_bytes'])}; peak ~ {_fmt_bytes(e['peak_bytes'])}; "
                    f"time: {e['time_note']}",
                    markup=False,
                )
            if not no_preflight:
                api.estimate(scenario, methods)  # refuses a method that does not fit in memory
                _print_preflight(scenario, methods)
            return
        api.estimate(scenario, methods)
        target = out_dir or _default_out("runs", config)
        with _bar() as bar:
            rows = api.run(
                scenario, methods, target, overwrite=overwrite, backend=backend, command_line=command_as_typed(),
                config_path=str(config), progress=_progress_factory(bar, scenario.steps),
                manifest_extra={"overrides": list(overrides or [])},
            )  # fmt: skip
    _print_summary(rows)
    out.print(f"results written to {target}", markup=False)


@app.command("export")
def export_controller(
    config: str = typer.Argument(..., help="YAML problem spec"),
    method: str = typer.Option("id-vmc-vi", "--method", "-m", help="id-vmc-vi or id-vi (vi, lqr, nmpc are refused)"),
    out_dir: Path = typer.Option(..., "--out", help="Directory for vmcdp_controller.h/.c, main.c and the Makefile"),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace exported files already in --out"),
    overrides: Optional[list[str]] = typer.Option(None, "--set", help="Override a field: path.to.field=value"),
) -> None:
    """Write a dependency-free C99 controller (one planning step per call) for the config."""
    from vmcdp_cli.export.writer import ExportError, export_refusal, write_controller

    with _exit_codes():
        if method in ("vi", "lqr", "nmpc"):  # refused whatever the config holds
            raise ExportError.single(*export_refusal(None, method))
        scenario = api.load(config, overrides or [], methods=[method])
        paths = write_controller(scenario, method, out_dir, overwrite=overwrite)
    for path in paths:
        out.print(f"wrote {path}", markup=False)
    out.print(f"build the example driver with: make -C {out_dir}", markup=False)


def _progress_factory(bar, total):
    def progress(name: str):
        task = bar.add_task(name, total=total)
        return lambda step, _total: bar.update(task, completed=step)

    return progress


def _bar():
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=err)


@app.command()
def compare(
    config: str = typer.Argument(..., help="YAML problem spec"),
    methods: str = typer.Option(",".join(PAPER_METHODS), "--methods", help="Comma-separated methods"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Compare directory [results/compare/<stem>-<time>]"),
    sources: Optional[list[Path]] = typer.Option(None, "--from", help="Reuse methods from an existing run directory"),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace results already in --out"),
    overrides: Optional[list[str]] = typer.Option(None, "--set", help="Override a field: path.to.field=value"),
    allow_mismatch: bool = typer.Option(
        False, "--allow-mismatch", help="Reuse --from runs whose resolved config differs (the differences are recorded)"
    ),
) -> None:
    """Run (or reuse) several methods and write the paper's table beside vmcdp's."""
    target: Path | None = None
    with _exit_codes(lambda: target):
        chosen = _requested_methods([m.strip() for m in methods.split(",") if m.strip()], "--methods")
        if not chosen:
            raise ConfigError.single("--methods", "names no method")
        scenario = api.load(config, overrides or [], methods=chosen)
        api.estimate(scenario, chosen)
        target = out_dir or _default_out("compare", config)
        with _bar() as bar:
            result = api.compare(
                scenario, config, chosen, target, list(sources or []), overwrite, command_as_typed(),
                progress=_progress_factory(bar, scenario.steps), allow_mismatch=allow_mismatch,
            )  # fmt: skip
    out.print(result["table_md"], markup=False)
    not_complete = result.get("not_complete", {})
    for m, status in not_complete.items():
        err.print(f"warning: {m} ended {status}: it did not do its task (see the table's status rows)", markup=False)
    out.print(f"compare results written to {result['out']}", markup=False)
    if "failed" in not_complete.values():  # a runtime failure is exit 1, with the table and every row on disk
        raise typer.Exit(code=1)


@app.command()
def plot(
    run_dir: Path = typer.Argument(..., help="A run, compare or sweep directory"),
    fmt: str = typer.Option("png", "--format", help="png, pdf or svg"),
    metric: Optional[str] = typer.Option(
        None, "--metric", help="Sweep directories: the sweep.csv column to draw [performance_index]"
    ),
    episodes: Optional[int] = typer.Option(
        None, "--episodes", help="Gymnasium plants: episodes per method in the episode figures [3]"
    ),
) -> None:
    """Draw the figures of a run, compare or sweep directory from its CSV files (nothing is recomputed)."""
    from vmcdp_cli.plots.run import plot_directory

    with _exit_codes():
        written = plot_directory(run_dir, fmt, metric, episodes)
    for path in written:
        out.print(str(path), markup=False)


@app.command()
def bench(
    config: str = typer.Argument(..., help="YAML problem spec"),
    method: Optional[list[str]] = typer.Option(None, "--method", "-m", help="Methods to time (repeatable)"),
    steps: int = typer.Option(20, "--steps", min=2, help="Closed-loop steps per repeat (every step is timed; step 0 is also reported on its own)"),
    repeat: int = typer.Option(3, "--repeat", min=1, help="Repeats, each with a fresh planner"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Where bench.csv goes [results/bench/<stem>-<time>]"),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace results already in --out"),
    overrides: Optional[list[str]] = typer.Option(None, "--set", help="Override a field: path.to.field=value"),
    scaling: bool = typer.Option(False, "--scaling", help="Sweep the node count per method instead"),
    also: Optional[list[str]] = typer.Option(
        None, "--also", help="Another config timed back to back with the same methods and overrides "
        "(repeatable; e.g. a system and its expression twin); bench.csv gets each row's config and its "
        "median against the first config's"),
    startup: bool = typer.Option(
        False, "--startup", help="Time whole `vmcdp run` commands instead, in fresh processes: one with an "
        "empty private JIT cache (cold), then --repeat with the cache it left (warm), and `vmcdp --help`; "
        "writes startup.csv"),
    backend: str = typer.Option("python", "--backend", help="python, or c: also time the exported C controller "
                                "(id-vmc-vi, id-vi) next to the compiled Python step, with its object-file and state sizes"),
) -> None:
    """Time planning steps along the closed loop (or run the scaling study, or time whole runs cold and warm)."""
    with _exit_codes():
        requested = _requested_methods(method)
        if startup and scaling:
            raise ConfigError.single("--startup", "times whole runs of one config; it does not combine with "
                                     "--scaling or --also")  # fmt: skip
        kind = "scaling" if scaling else "startup" if startup else "bench"
        target = out_dir or _default_out("bench" if startup else kind, config)
        result = api.bench(
            config, target, requested, overrides or [], steps, repeat, kind, also or [], backend, overwrite,
            command_as_typed(),
        )  # fmt: skip
        rows, slopes = result.rows, result.slopes
    if startup:
        out.print((target / "startup.md").read_text(encoding="utf-8"), markup=False)
        out.print(f"written to {target}", markup=False)
        return
    table = Table(title=f"vmcdp {kind}", box=box.SIMPLE_HEAD)
    several = not scaling and len({r["config"] for r in rows}) > 1
    cols = (["config"] if several else []) + ["method"] + (["D"] if scaling else [])
    cols += ["nodes", "min", "median", "p95", "max", "RT factor", "table", "peak", "threads"]
    cols += ["vs first config"] if several else []
    for c in cols:
        table.add_column(c)
    for r in rows:
        cells = ([Path(r["config"]).name] if several else []) + [r["method"]] + ([str(r["nodes_per_axis"])] if scaling else [])
        cells += [str(r["search_space_nodes"])]
        cells += [format_seconds(r[k]) for k in ("plan_s_min", "plan_s_median", "plan_s_p95", "plan_s_max")]
        cells += [f"{r['realtime_factor']:.3g}", _fmt_bytes(r["table_bytes"]), _fmt_bytes(r["peak_bytes"]), str(r["threads"])]
        if several:
            ratio = r["median_vs_first_config"]
            cells.append("—" if ratio != ratio else f"{ratio:.3g}x")
        table.add_row(*cells)
    out.print(table)
    if scaling:
        for s in slopes:
            out.print(
                f"{s['method']}: time ~ D^{s['time_slope']:.2f}, table bytes (formula) ~ D^{s['table_bytes_slope']:.2f}, "
                f"measured peak ~ D^{s['peak_bytes_slope']:.2f}",
                markup=False,
            )
    out.print(f"written to {target}", markup=False)


@app.command()
def sweep(
    config: Optional[str] = typer.Argument(None, help="Base YAML problem spec (optional with --sweep FILE naming one)"),
    grid: Optional[list[str]] = typer.Option(
        None, "--grid", help="Grid key and YAML list: 'adaptation.step_size=[1e-3, 2e-3]' (repeatable; Cartesian product)"
    ),
    random: Optional[list[str]] = typer.Option(
        None, "--random", help="Monte Carlo key: 'KEY=uniform(lo, hi)', loguniform(lo, hi), "
        "normal(mu, sigma, lower=, upper=); scale=path.to.field multiplies each draw (repeatable)",
    ),
    samples: Optional[int] = typer.Option(None, "--samples", min=1, help="Monte Carlo draws (with --random)"),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed of the Monte Carlo draws (>= 0) [0]"),
    method: Optional[list[str]] = typer.Option(None, "--method", "-m", help="Methods per cell (repeatable)"),
    overrides: Optional[list[str]] = typer.Option(None, "--set", help="Fixed override for every cell: path=value"),
    out_dir: Optional[Path] = typer.Option(
        None, "--out", help="Sweep directory (default results/sweeps/<stem>-<time>; give it to resume)"
    ),
    scheduler: Optional[str] = typer.Option(
        None, "--scheduler", help="Address of a running Dask scheduler (tcp://host:8786); a local cluster otherwise"
    ),
    workers: Optional[int] = typer.Option(
        None, "--workers", min=1, help="Local worker processes [CPU count]; ignored with --scheduler"
    ),
    sweep_file: Optional[Path] = typer.Option(None, "--sweep", help="Sweep file (YAML) with config, grid, random ..."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Start over instead of resuming into --out"),
    max_cells: int = typer.Option(
        10_000, "--max-cells", min=1, help="Refuse a sweep of more cells than this (checked before any cell is built)"
    ),
) -> None:
    """Run a parameter study or Monte Carlo study, one run directory per cell, on Dask."""
    import os

    target: Path | None = None
    with _exit_codes(lambda: target):
        plan = api.prepare_sweep(
            config, sweep_file, grid or [], random or [], samples, seed, method, overrides or [], max_cells, scheduler
        )  # fmt: skip
        cells = plan.cells
        stem = sweep_file.stem if sweep_file else Path(plan.config_path).stem
        target = out_dir or _default_out("sweeps", stem)
        n_workers = workers or os.cpu_count() or 1
        where = scheduler or f"a local cluster of {n_workers} worker process(es)"
        shown: dict = {}

        def started() -> None:  # the directory is claimed and the scheduler reached: say what runs
            err.print(f"{len(cells)} cells x {len(plan.methods)} method(s) on {where}", markup=False)
            bar = Progress(
                TextColumn("cells"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"),
                TimeElapsedColumn(), console=err,
            )  # fmt: skip
            bar.start()
            shown.update(bar=bar, task=bar.add_task("", total=len(cells)))

        def progress(c) -> None:
            if "bar" in shown:
                shown["bar"].update(
                    shown["task"], completed=c.done + c.failed + c.skipped,
                    description=f"done {c.done} failed {c.failed} running {c.running} skipped {c.skipped}",
                )  # fmt: skip

        try:
            result = api.sweep(
                plan, target, overwrite=overwrite, scheduler=scheduler, workers=n_workers,
                command_line=command_as_typed(), progress=progress, started=started,
            )  # fmt: skip
        finally:
            if "bar" in shown:
                shown["bar"].stop()
    table = Table(title="vmcdp sweep: performance index over complete cells", box=box.SIMPLE_HEAD)
    for col in ("method", "rows", "complete", "failed", "mean", "min", "max"):
        table.add_column(col)
    for r in api.sweep_summary(result.table).to_dict("records"):
        table.add_row(r["method"], str(r["rows"]), str(r["complete"]), str(r["failed"]),
                      *(f"{r[k]:.4g}" for k in ("mean", "min", "max")))  # fmt: skip
    out.print(table)
    c = result.counts
    out.print(
        f"{c.total} cells: {c.done + c.failed} run, {c.skipped} already complete, {c.failed} failed; "
        f"sweep written to {target}",
        markup=False,
    )
    if c.failed:
        for r in result.table[result.table["status"] != "complete"].drop_duplicates("cell").to_dict("records"):
            err.print(f"{r['cell']} failed: {r['reason']}", markup=False)


@app.command()
def validate(
    config: str = typer.Argument(..., help="YAML problem spec"),
    method: Optional[list[str]] = typer.Option(None, "--method", "-m", help="Check for these methods instead"),
    overrides: Optional[list[str]] = typer.Option(None, "--set", help="Override a field: path.to.field=value"),
    no_preflight: bool = typer.Option(
        False, "--no-preflight", help="Skip the pre-flight (a few nominal steps of each method, timed here: can "
        "the ID methods move toward the command, how long will each method take)"),
) -> None:
    """Check a config and report every problem at once; then the pre-flight of each method."""
    with _exit_codes():
        requested = _requested_methods(method)
        scenario = api.load(config, overrides or [], methods=requested)
        shown = requested or list(scenario.methods)
        if "id-vmc-vi" in shown:
            first = scenario.waypoints[0] if len(scenario.waypoints) else scenario.command(0.0)
            z0 = scenario.problem.system.project(scenario.initial_state)
            warning = scenario.problem.reference.line_warning(z0, first)
            if warning:
                err.print(f"warning: {warning}", markup=False)
        out.print(f"{config}: ok ({scenario.config['system']['kind']}, methods: {', '.join(shown)})", markup=False)
        if not no_preflight:
            api.estimate(scenario, shown)
            _print_preflight(scenario, shown)


def _print_preflight(scenario, methods: list[str]) -> None:
    """The pre-flight (:mod:`vmcdp_cli.experiment.preflight`): one line per method, its warnings as ``warning:`` lines."""
    from vmcdp_cli.experiment.preflight import preflight_method

    for method in methods:  # printed as each finishes: one step of a large problem may take minutes
        result = preflight_method(scenario, method)
        out.print(f"pre-flight {result.line(scenario)}", markup=False)
        for text in result.warnings:
            err.print(f"warning: {text}", markup=False)


@app.command()
def schema() -> None:
    """Print the JSON Schema of configs (for editor validation and completion)."""
    from vmcdp_cli.spec.schema import ConfigSpec

    out.print(json.dumps(ConfigSpec.model_json_schema(), indent=2), markup=False, soft_wrap=True)


def main() -> None:
    """The console script. Once the command has returned (and said how it ended), signals are ignored,
    so that the interpreter's shutdown cannot turn its exit code into -2 or -15 (:mod:`vmcdp_cli.signals`)."""
    try:
        app()
    except VmcdpError as exc:  # a typed error that a command did not map: still no traceback
        err.print(f"error: {exc}", markup=False)
        sys.exit(1)
    except KeyboardInterrupt as exc:  # a signal outside a command's own handling (without the start-up handler)
        err.print(f"interrupted by {signal_name(exc)}", markup=False)
        sys.exit(exit_code(exc))
    finally:
        ignore_signals()


if __name__ == "__main__":
    main()
