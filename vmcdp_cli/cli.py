"""The ``vmcdp`` command line.

Each command parses its arguments, calls one library function and maps the
typed errors to exit codes: 0 success, 2 bad config or usage (the message names
the field), 1 runtime failure (what was computed stays on disk). The library
never exits the process; only :func:`main` does, through Typer.
"""

from __future__ import annotations

import json
import sys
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

from .config import ConfigSpec, build_scenario, dump_config, load_config
from .errors import ConfigError, SimulationError, VmcdpError
from .estimate import check_memory, estimate_method
from .solvers import METHODS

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


@contextmanager
def _exit_codes(kept: Callable[[], Path | None] = lambda: None):
    """Map typed errors to exit codes: ConfigError -> 2, SimulationError or Ctrl-C -> 1.

    ``kept`` names the directory whose partial results survive a runtime failure.
    """
    try:
        yield
    except ConfigError as exc:
        _fail_config(exc)
    except (SimulationError, KeyboardInterrupt) as exc:
        err.print(f"error: {exc}" if isinstance(exc, SimulationError) else "interrupted", markup=False)
        if kept() is not None:
            err.print(f"partial results kept in {kept()}", markup=False)
        raise typer.Exit(1) from None


def _methods(requested: list[str] | None, spec: ConfigSpec) -> list[str]:
    if not requested:
        return list(spec.methods)
    bad = [m for m in requested if m not in METHODS]
    if bad:
        raise ConfigError.single("--method", f"unknown method {bad[0]!r}; choose from {', '.join(METHODS)}")
    return list(dict.fromkeys(requested))


def _fmt_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return str(n)


def _print_summary(rows: list[dict]) -> None:
    table = Table(title="vmcdp summary", box=box.SIMPLE_HEAD)
    for col in ("method", "steps", "PI", "plan median", "plan mean", "table", "peak", "final error", "converged"):
        table.add_column(col)
    for r in rows:
        table.add_row(
            r["method"],
            str(r["steps"]),
            f"{r['performance_index']:.4g}",
            f"{r['plan_s_median'] * 1e3:.3g} ms",
            f"{r['plan_s_mean'] * 1e3:.3g} ms",
            _fmt_bytes(r["table_bytes"]),
            _fmt_bytes(r["peak_bytes"]),
            f"{r['final_error']:.3g}",
            str(r["converged"]),
        )
    out.print(table)


@app.command()
def run(
    config: str = typer.Argument(..., help="YAML problem spec"),
    method: Optional[list[str]] = typer.Option(None, "--method", "-m", help="vi, id-vi or id-vmc-vi (repeatable)"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Run directory [results/runs/<stem>-<time>]"),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace results already in --out"),
    overrides: Optional[list[str]] = typer.Option(None, "--set", help="Override a field: path.to.field=value"),
    dry_run: bool = typer.Option(False, "--dry-run", help="Print the resolved config and estimates; compute nothing"),
) -> None:
    """Run the closed loop for each method and write CSV results."""
    target: Path | None = None
    with _exit_codes(lambda: target):
        spec = load_config(config, overrides or [])
        methods = _methods(method, spec)
        scenario = build_scenario(spec)
        estimates = {m: estimate_method(scenario, m) for m in methods}
        if dry_run:
            out.print(dump_config(spec), markup=False)
            for m, e in estimates.items():
                out.print(
                    f"{m}: search space {e['search_space']} = {e['search_space_nodes']} nodes; "
                    f"table ~ {_fmt_bytes(e['table_bytes'])}; peak ~ {_fmt_bytes(e['peak_bytes'])}; "
                    f"time: {e['time_note']}",
                    markup=False,
                )
            return
        check_memory(estimates)
        target = out_dir or Path("results/runs") / f"{Path(config).stem}-{datetime.now():%Y%m%d-%H%M%S}"
        from .runner import run_experiment

        with _bar() as bar:
            rows = run_experiment(
                scenario, methods, target, overwrite=overwrite, command_line=sys.argv, config_path=str(config),
                progress=_progress_factory(bar, scenario.steps),
            )  # fmt: skip
    _print_summary(rows)
    out.print(f"results written to {target}", markup=False)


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
    methods: str = typer.Option("vi,id-vi,id-vmc-vi", "--methods", help="Comma-separated methods"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Compare directory [results/compare/<stem>-<time>]"),
    sources: Optional[list[Path]] = typer.Option(None, "--from", help="Reuse methods from an existing run directory"),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace results already in --out"),
    overrides: Optional[list[str]] = typer.Option(None, "--set", help="Override a field: path.to.field=value"),
) -> None:
    """Run (or reuse) several methods and write the paper's table beside vmcdp's."""
    from .compare import compare as run_compare

    with _exit_codes():
        spec = load_config(config, overrides or [])
        chosen = _methods([m.strip() for m in methods.split(",") if m.strip()], spec)
        scenario = build_scenario(spec)
        check_memory({m: estimate_method(scenario, m) for m in chosen})
        target = out_dir or Path("results/compare") / f"{Path(config).stem}-{datetime.now():%Y%m%d-%H%M%S}"
        with _bar() as bar:
            result = run_compare(
                scenario, Path(config), chosen, target, list(sources or []), overwrite, sys.argv,
                progress=_progress_factory(bar, scenario.steps),
            )  # fmt: skip
    out.print(result["table_md"], markup=False)
    out.print(f"compare results written to {result['out']}", markup=False)


@app.command()
def plot(
    run_dir: Path = typer.Argument(..., help="A run or compare directory"),
    fmt: str = typer.Option("png", "--format", help="png, pdf or svg"),
) -> None:
    """Draw the figures of a run or compare directory from its CSV files (nothing is recomputed)."""
    from .plotting import plot_directory

    with _exit_codes():
        written = plot_directory(run_dir, fmt)
    for path in written:
        out.print(str(path), markup=False)


@app.command()
def bench(
    config: str = typer.Argument(..., help="YAML problem spec"),
    method: Optional[list[str]] = typer.Option(None, "--method", "-m", help="Methods to time (repeatable)"),
    steps: int = typer.Option(20, "--steps", min=2, help="Closed-loop steps per repeat (the first is discarded)"),
    repeat: int = typer.Option(3, "--repeat", min=1, help="Repeats, each with a fresh planner"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Where bench.csv goes [results/bench/<stem>-<time>]"),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace results already in --out"),
    overrides: Optional[list[str]] = typer.Option(None, "--set", help="Override a field: path.to.field=value"),
    scaling: bool = typer.Option(False, "--scaling", help="Sweep the node count per method instead"),
) -> None:
    """Time planning steps along the closed loop (or run the scaling study)."""
    import pandas as pd

    from .bench import (
        bench_manifest, bench_method, plot_scaling, scaling_study, write_bench_markdown, write_scaling_markdown,
    )  # fmt: skip
    from .results import prepare_directory

    with _exit_codes():
        spec = load_config(config, overrides or [])
        chosen = _methods(method, spec)
        scenario = build_scenario(spec)
        check_memory({m: estimate_method(scenario, m) for m in chosen})
        kind = "scaling" if scaling else "bench"
        target = out_dir or Path(f"results/{kind}") / f"{Path(config).stem}-{datetime.now():%Y%m%d-%H%M%S}"
        prepare_directory(target, overwrite)
        manifest = bench_manifest(target, sys.argv, config, spec, chosen, kind)
        if scaling:
            rows, slopes = scaling_study(spec, chosen, steps)
            pd.DataFrame(rows).to_csv(target / "scaling.csv", index=False)
            pd.DataFrame(slopes).to_csv(target / "slopes.csv", index=False)
            plot_scaling(rows, slopes, target / "scaling.png")
            write_scaling_markdown(rows, slopes, target / "scaling.md")
        else:
            rows = [bench_method(scenario, m, steps, repeat) for m in chosen]
            pd.DataFrame(rows).to_csv(target / "bench.csv", index=False)
            write_bench_markdown(rows, target / "bench.md")
        manifest.finish("complete")
    table = Table(title=f"vmcdp {kind}", box=box.SIMPLE_HEAD)
    cols = ["method"] + (["D"] if scaling else []) + ["nodes", "min", "median", "p95", "max", "RT factor", "table", "peak", "threads"]
    for c in cols:
        table.add_column(c)
    for r in rows:
        cells = [r["method"]] + ([str(r["nodes_per_axis"])] if scaling else [])
        cells += [str(r["search_space_nodes"])]
        cells += [f"{r[k] * 1e3:.4g} ms" for k in ("plan_s_min", "plan_s_median", "plan_s_p95", "plan_s_max")]
        cells += [f"{r['realtime_factor']:.3g}", _fmt_bytes(r["table_bytes"]), _fmt_bytes(r["peak_bytes"]), str(r["threads"])]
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
def validate(config: str = typer.Argument(..., help="YAML problem spec")) -> None:
    """Check a config and report every problem at once."""
    with _exit_codes():
        spec = load_config(config)
        build_scenario(spec)
    out.print(f"{config}: ok ({spec.system.kind}, methods: {', '.join(spec.methods)})", markup=False)


@app.command()
def schema() -> None:
    """Print the JSON Schema of configs (for editor validation and completion)."""
    out.print(json.dumps(ConfigSpec.model_json_schema(), indent=2), markup=False, soft_wrap=True)


def main() -> None:
    try:
        app()
    except VmcdpError as exc:  # a typed error that a command did not map: still no traceback
        err.print(f"error: {exc}", markup=False)
        sys.exit(1)


if __name__ == "__main__":
    main()
