"""``compare``: one problem, several methods, our numbers beside the paper's.

The methods are run here, or taken from existing run directories (``--from``)
so that a long VI run need not be repeated. The compare directory then holds

* ``trajectory.csv`` and ``summary.csv``: the rows of every method, merged;
* ``table.csv``: tidy, one row per method, metric and source (vmcdp or paper);
* ``table.md``: laid out like the paper's table, with ratios both ways;
* ``config.yaml`` and ``manifest.json`` (machine, version, commit, the source of each method).

The paper's values come from ``configs/paper_tables.yaml`` (the key is the
config's ``paper_reference``), never from code.
"""

from __future__ import annotations

import csv
import json
import os
import re
from pathlib import Path

import pandas as pd
import yaml

from . import __version__
from .config import Scenario, dump_config
from .errors import ConfigError
from .results import cpu_model, git_commit, prepare_directory
from .solvers import BASELINES, PLANNERS

LABEL = {"vi": "VI", "id-vi": "ID-VI", "id-vmc-vi": "ID-VMC-VI", "lqr": "LQR", "nmpc": "NMPC"}
#: Table order: the paper's methods, then the baselines outside the paper (no paper column).
ORDER = ("vi", "id-vi", "id-vmc-vi", *BASELINES)
_UNITS = {"B": 1, "KiB": 2**10, "MiB": 2**20, "GiB": 2**30}


def parse_bytes(text: str | float) -> float:
    """``"3.15 MiB"`` -> bytes."""
    if isinstance(text, (int, float)):
        return float(text)
    m = re.fullmatch(r"\s*([0-9.eE+-]+)\s*(B|KiB|MiB|GiB)\s*", str(text))
    if not m:
        raise ConfigError.single("paper_tables", f"cannot read the memory value {text!r}")
    return float(m.group(1)) * _UNITS[m.group(2)]


def human_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} B" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} GiB"


def human_seconds(s: float) -> str:
    if s != s:  # NaN
        return "n/a"
    if s < 1e-3:
        return f"{s * 1e6:.3g} µs"
    if s < 1:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"


def load_paper(config_path: Path, key: str | None) -> dict | None:
    """The paper's table ``key`` from ``paper_tables.yaml`` beside the config (or in ./configs)."""
    if not key:
        return None
    for folder in (config_path.parent, Path("configs")):
        f = folder / "paper_tables.yaml"
        if f.is_file():
            tables = yaml.safe_load(f.read_text())
            if key not in tables:
                raise ConfigError.single("paper_reference", f"{key!r} is not a table in {f}")
            return tables[key]
    raise ConfigError.single("paper_reference", "paper_tables.yaml not found beside the config or in configs/")


def _read_run(run_dir: Path) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    for name in ("trajectory.csv", "summary.csv", "config.yaml"):
        if not (run_dir / name).is_file():
            raise ConfigError.single("--from", f"{run_dir} holds no {name}")
    return (
        pd.read_csv(run_dir / "trajectory.csv"),
        pd.read_csv(run_dir / "summary.csv"),
        yaml.safe_load((run_dir / "config.yaml").read_text()),
    )


def _describe(config: dict, summary_row: pd.Series) -> str:
    steps = int(summary_row["steps"])
    timed = int(summary_row.get("timed_steps", steps))
    horizon = config["simulation"]["horizon"]
    first = steps - timed
    return f"{steps} steps run ({horizon:g} s horizon); CPU time over {timed} steps (steps {first}-{steps - 1})"


def build_table(summary: pd.DataFrame, sources: dict[str, str], paper: dict | None, scenario: Scenario):
    """Tidy rows and the markdown table."""
    methods = [m for m in ORDER if m in set(summary["method"])]
    rows = []
    by = {m: summary[summary["method"] == m].iloc[-1] for m in methods}
    for m in methods:
        r = by[m]
        rows += [
            {"method": m, "metric": "cpu_time_per_step", "source": "vmcdp", "value": r["plan_s_mean"], "unit": "s"},
            {"method": m, "metric": "cpu_time_per_step_median", "source": "vmcdp", "value": r["plan_s_median"],
             "unit": "s"},
            {"method": m, "metric": "cpu_time_first_step", "source": "vmcdp", "value": r["plan_s_first"],
             "unit": "s"},
            {"method": m, "metric": "memory_table", "source": "vmcdp", "value": r["table_bytes"], "unit": "B"},
            {"method": m, "metric": "memory_peak", "source": "vmcdp", "value": r["peak_bytes"], "unit": "B"},
            {"method": m, "metric": "performance_index", "source": "vmcdp", "value": r["performance_index"],
             "unit": ""},
            {"method": m, "metric": "search_space_nodes", "source": "vmcdp", "value": r["search_space_nodes"],
             "unit": "nodes"},
        ]  # fmt: skip
        if paper and m in paper["methods"]:
            pm = paper["methods"][m]
            rows += [
                {"method": m, "metric": "cpu_time_per_step", "source": "paper", "value": pm["cpu_time_per_step"],
                 "unit": "s"},
                {"method": m, "metric": "memory_table", "source": "paper", "value": parse_bytes(pm["memory"]),
                 "unit": "B"},
                {"method": m, "metric": "performance_index", "source": "paper", "value": pm["performance_index"],
                 "unit": ""},
            ]  # fmt: skip
    ref = "id-vmc-vi" if "id-vmc-vi" in methods else None
    if ref:
        for m in methods:
            if m == ref:
                continue
            for metric, col in (("time_ratio_to_id-vmc-vi", "plan_s_mean"), ("memory_ratio_to_id-vmc-vi", "table_bytes")):
                rows.append({"method": m, "metric": metric, "source": "vmcdp",
                             "value": by[m][col] / by[ref][col], "unit": "x"})  # fmt: skip
            rows.append({"method": m, "metric": "peak_ratio_to_id-vmc-vi", "source": "vmcdp",
                         "value": by[m]["peak_bytes"] / by[ref]["peak_bytes"], "unit": "x"})  # fmt: skip
            if paper and m in paper["methods"] and ref in paper["methods"]:
                pm, pr = paper["methods"][m], paper["methods"][ref]
                rows.append({"method": m, "metric": "time_ratio_to_id-vmc-vi", "source": "paper",
                             "value": pm["cpu_time_per_step"] / pr["cpu_time_per_step"], "unit": "x"})  # fmt: skip
                rows.append({"method": m, "metric": "memory_ratio_to_id-vmc-vi", "source": "paper",
                             "value": parse_bytes(pm["memory"]) / parse_bytes(pr["memory"]), "unit": "x"})  # fmt: skip
    table = pd.DataFrame(rows)

    def val(m, metric, source):
        sel = table[(table["method"] == m) & (table["metric"] == metric) & (table["source"] == source)]
        return float(sel["value"].iloc[0]) if len(sel) else None

    def sources_of(m):
        return ("(vmcdp)",) if m in BASELINES else ("(vmcdp)", "(paper)")

    header = ["", *[f"{LABEL[m]} {src}" for m in methods for src in sources_of(m)]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]

    def line(label, fmt, metric, paper_metric=True):
        cells = [label]
        for m in methods:
            v = val(m, metric, "vmcdp")
            p = val(m, metric, "paper") if paper_metric else None
            cells += [fmt(v) if v is not None else "—"]
            if m not in BASELINES:
                cells += [fmt(p) if p is not None else "—"]
        lines.append("| " + " | ".join(cells) + " |")

    space = ["Search space"]
    for m in methods:
        space += [_space(scenario, m)]
        if m not in BASELINES:
            space += [paper["methods"][m]["search_space"] if paper and m in paper["methods"] else "—"]
    lines.append("| " + " | ".join(space) + " |")
    line("Average CPU time per step", human_seconds, "cpu_time_per_step")
    line("Median CPU time per step", human_seconds, "cpu_time_per_step_median", paper_metric=False)
    line("CPU time of the first step", human_seconds, "cpu_time_first_step", paper_metric=False)
    line("Memory (tables, the paper's way)", human_bytes, "memory_table")
    line("Memory (measured peak, tracemalloc)", human_bytes, "memory_peak", paper_metric=False)
    pi = ["Performance index"]
    for m in methods:
        v = val(m, "performance_index", "vmcdp")
        steps = int(by[m]["steps"])
        partial = steps < scenario.steps and not scenario.spec.simulation.stop_at_target
        pi.append(f"{v:.4g}" + (f" (first {steps} of {scenario.steps} steps only)" if partial else ""))
        p = val(m, "performance_index", "paper")
        if m not in BASELINES:
            pi.append(f"{p:.4g}" if p is not None else "—")
    lines.append("| " + " | ".join(pi) + " |")
    if ref:
        line("Time ratio to ID-VMC-VI", lambda v: f"{v:,.4g}x", "time_ratio_to_id-vmc-vi")
        line("Memory ratio to ID-VMC-VI (tables)", lambda v: f"{v:,.4g}x", "memory_ratio_to_id-vmc-vi")
        line("Memory ratio to ID-VMC-VI (peak)", lambda v: f"{v:,.4g}x", "peak_ratio_to_id-vmc-vi", paper_metric=False)
    notes = [f"- {LABEL[m]}: {sources[m]}" for m in methods]
    if paper:
        tr = paper.get("text_ratios", {})
        stated = [f"{v:,}x faster than {LABEL[m]}" for m, v in tr.get("time", {}).items()]
        stated += [f"{v:,}x less memory than {LABEL[m]}" for m, v in tr.get("memory", {}).items()]
        if stated:
            notes.append("- The paper's text states that ID-VMC-VI is " + "; ".join(stated) + ".")
        notes += [f"- {f}" for f in paper.get("footnotes", [])]
    notes.append(
        "- CPU time is `time.perf_counter` around the planner only, averaged over the timed steps "
        "(step 0 included; JIT compilation is warmed up before it). "
        "Memory (tables) counts the arrays that scale with the search space; the measured peak is the "
        "tracemalloc peak of a separate, untimed call on step 0's inputs. Ratios are method / ID-VMC-VI."
    )
    return table, lines, notes


def _space(scenario: Scenario, method: str) -> str:
    p = scenario.problem
    if method in BASELINES:
        return PLANNERS[method].estimate(p)["search_space"]
    if method == "id-vmc-vi":
        return f"{p.pcp_nodes} PCP nodes"
    g = " x ".join(str(n) for n in p.state_grid.nodes)
    if method == "id-vi":
        return f"{g} state nodes"
    a = " x ".join(str(n) for n in p.action_grid.nodes)
    return f"{g} states x {a} actions"


def compare(
    scenario: Scenario,
    config_path: Path,
    methods: list[str],
    out_dir: Path,
    sources: list[Path],
    overwrite: bool,
    command_line: list[str],
    progress=None,
) -> dict:
    """Run or reuse ``methods`` and write the compare directory; returns paths and the markdown."""
    from .runner import run_experiment

    paper = load_paper(config_path, scenario.spec.paper_reference)
    prepare_directory(out_dir, overwrite)
    trajectories, summaries, described = [], [], {}
    for src in sources:
        traj, summ, cfg = _read_run(src)
        for m in methods:
            if m in described or m not in set(summ["method"]):
                continue
            row = summ[summ["method"] == m].iloc[-1]
            if str(row.get("status", "complete")) != "complete":
                raise ConfigError.single("--from", f"{src}: method {m} did not complete ({row['status']})")
            trajectories.append(traj[traj["method"] == m])
            summaries.append(summ[summ["method"] == m].tail(1))
            described[m] = f"from `{src}`: {_describe(cfg, row)}"
    missing = [m for m in methods if m not in described]
    if missing:
        fresh = out_dir / "runs" / "-".join(missing)
        run_experiment(scenario, missing, fresh, overwrite=overwrite, command_line=command_line,
                       config_path=str(config_path), progress=progress)  # fmt: skip
        traj, summ, cfg = _read_run(fresh)
        trajectories.append(traj)
        summaries.append(summ)
        for m in missing:
            described[m] = f"run here: {_describe(cfg, summ[summ['method'] == m].iloc[-1])}"
    order = {m: i for i, m in enumerate(methods)}
    trajectory = pd.concat(trajectories, ignore_index=True)
    trajectory = trajectory.sort_values(["method", "step"], key=lambda s: s.map(order) if s.name == "method" else s)
    summary = pd.concat(summaries, ignore_index=True).sort_values("method", key=lambda s: s.map(order))
    trajectory.to_csv(out_dir / "trajectory.csv", index=False)
    summary.to_csv(out_dir / "summary.csv", index=False)
    (out_dir / "config.yaml").write_text(dump_config(scenario.spec), encoding="utf-8")
    table, lines, notes = build_table(summary, described, paper, scenario)
    table.to_csv(out_dir / "table.csv", index=False, quoting=csv.QUOTE_MINIMAL)
    machine = f"{cpu_model()}, {os.cpu_count()} cores"
    commit = git_commit() or "unknown"
    title = paper["title"] if paper else f"{scenario.spec.name}: vmcdp"
    md = [f"# {title}", "", f"vmcdp {__version__} (commit `{commit[:12]}`) on {machine}.", "", *lines, "", *notes, ""]
    (out_dir / "table.md").write_text("\n".join(md), encoding="utf-8")
    manifest = {
        "vmcdp_version": __version__,
        "git_commit": commit,
        "machine": machine,
        "command_line": command_line,
        "config": str(config_path),
        "methods": methods,
        "sources": described,
        "paper_reference": scenario.spec.paper_reference,
        "status": "complete",
    }
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return {"table_md": "\n".join(md), "out": str(out_dir)}
