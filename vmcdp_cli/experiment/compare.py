"""``compare``: one problem, several methods, our numbers beside the paper's.

The methods are run here, or taken from existing run directories (``--from``)
so that a long VI run need not be repeated. The compare directory then holds

* ``trajectory.csv`` and ``summary.csv``: the rows of every method, merged (and, on a gymnasium plant,
  ``episodes.csv``: every method's episodes, a ``--from`` run's included);
* ``table.csv``: tidy, one row per method, metric and source (vmcdp or paper);
* ``table.md``: laid out like the paper's table, with ratios both ways;
* ``config.yaml`` and ``manifest.json`` (machine, version, commit, the source of each method).

The paper's values come from ``configs/paper_tables.yaml`` (the key is the
config's ``paper_reference``), never from code; a config without
``paper_reference`` gets a table of vmcdp's columns only.

Every ``--from`` run is checked before anything is written: its files exist,
parse and have the expected columns, the method ran to its end (``complete``,
``not_reached`` or ``constraint_violated``: the table shows the status), and its
resolved config equals this one in everything but ``methods``, ``name``,
``paper_reference`` and the fields the run's own ``--set`` overrides named (those
are reported in ``config_mismatches`` all the same, and the table shows the run's
own search space); ``--allow-mismatch`` accepts any other difference and records
it. ``--out`` may not be, contain or lie inside a ``--from`` directory.

A method run here that does not reach the command is compared too (its status is
in the table); only a method that failed or was interrupted stops the compare.
Time and memory ratios are taken against ID-VMC-VI (the registry's ``RATIO_REFERENCE``) only when it ended
``complete``.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import ValidationError

from vmcdp_cli._version import __version__
from vmcdp_cli.control.scenario import Scenario
from vmcdp_cli.spec.build import config_dict, dump_config
from vmcdp_cli.spec.load import schema_problems
from vmcdp_cli.spec.schema import ConfigSpec
from vmcdp_cli.errors import ConfigError, ResultsNotWritten, SimulationError, VmcdpError
from vmcdp_cli.spec.inputs import read_csv_file, read_yaml_file, require_finite
from vmcdp_cli.store.outdir import OutputDirectory, atomic_write_text
from vmcdp_cli.store.results import base_manifest, cpu_model, git_commit
from vmcdp_cli.experiment.episodes import source_episodes
from vmcdp_cli.experiment.paper import load_paper, parse_bytes
from vmcdp_cli.experiment.simulate import RAN_TO_THE_END  # a method whose rows the table shows, with its status
from vmcdp_cli.experiment.rl_reference import load_rl_reference, plant_table
from vmcdp_cli.formatting import human_bytes, human_seconds
from vmcdp_cli.methods import BASELINE_NAMES, METHOD_LABELS, METHOD_NAMES, RATIO_REFERENCE
from vmcdp_cli.planning import planner_class
from vmcdp_cli.plots.problem_facts import MANIFEST_KEY as FACTS_KEY, problem_facts

#: Statuses a compare run here tabulates: ``RAN_TO_THE_END``, and ``failed`` (a method stopped partway, e.g. no
#: admissible control keeps the next step clear): its row shows the status and an index over the steps it ran,
#: so the table never hides a failure. An interrupted method stops the compare.
TABULATED = (*RAN_TO_THE_END, "failed")
#: Labels and table order from the registry (vmcdp_cli.methods): the paper's methods, then the
#: baselines outside the paper (no paper column).
LABEL = METHOD_LABELS
ORDER = METHOD_NAMES
#: The ratio rows' metric names and the table's label of the method they are taken against (the registry's).
_TIME_RATIO, _MEMORY_RATIO, _PEAK_RATIO = (f"{what}_ratio_to_{RATIO_REFERENCE}" for what in ("time", "memory", "peak"))
_REFERENCE_LABEL = METHOD_LABELS[RATIO_REFERENCE]
#: The summary.csv columns a compare table is built from (a run of an older vmcdp may lack newer ones).
_SUMMARY_USED = ("method", "steps", "performance_index", "plan_s_mean", "plan_s_median", "plan_s_first",
                 "table_bytes", "peak_bytes", "search_space_nodes")  # fmt: skip
#: summary.csv columns that hold numbers (or nothing); a --from file with text there is refused.
_SUMMARY_NUMERIC = ("steps", "performance_index", "plan_s_mean", "plan_s_median", "plan_s_max", "plan_s_first",
                    "timed_steps", "table_bytes", "peak_bytes", "search_space_nodes", "final_error",
                    "nonconverged_steps", "sweeps_mean", "rejected_updates", "infeasible_steps", "fallback_steps",
                    "violating_steps", "arrival_time", "param_error_initial", "param_error_final")  # fmt: skip
#: summary.csv columns that are finite in every row of a method that ran to its end (a NaN or inf there is refused).
_SUMMARY_FINITE = ("steps", "performance_index", "plan_s_mean", "plan_s_median", "plan_s_first", "table_bytes",
                   "peak_bytes", "search_space_nodes", "final_error")  # fmt: skip
#: Config fields that change no computed number (a --from run may differ in them).
_NOT_COMPUTED = ("methods", "name", "paper_reference")


def config_differences(a: dict, b: dict, prefix: str = "") -> list[tuple[str, str]]:
    """(dotted path, description) where two resolved configs differ in what they compute.

    ``methods``, ``name`` and ``paper_reference`` are excluded: they change no number.
    """
    out = []
    for key in sorted(set(a) | set(b), key=str):
        path = f"{prefix}{key}"
        if path in _NOT_COMPUTED:
            continue
        va, vb = a.get(key), b.get(key)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += config_differences(va, vb, f"{path}.")
        elif va != vb:
            out.append((path, f"{path} ({_short(va)} here, {_short(vb)} there)"))
    return out


def named_overrides(manifest: dict) -> list[str]:
    """The field paths a run overrode with ``--set KEY=VALUE``: its manifest's ``overrides`` or, for manifests
    written before that field, the ``--set`` items of its ``command_line``."""
    if isinstance(manifest.get("overrides"), list):
        values = [str(v) for v in manifest["overrides"]]
    else:
        items = [str(c) for c in manifest.get("command_line") or []]
        values = [items[i + 1] for i, item in enumerate(items) if item == "--set" and i + 1 < len(items)]
        values += [item[6:] for item in items if item.startswith("--set=")]
    keys = [".".join(k for k in v.split("=", 1)[0].strip().split(".") if k) for v in values if "=" in v]
    return [k for k in keys if k]


def _covered(path: str, keys: list[str]) -> bool:
    return any(path == k or path.startswith(k + ".") for k in keys)


def _short(value) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _read_run(run_dir: Path, scenario: Scenario | None = None, allow_mismatch: bool = False):
    """The trajectory, summary and resolved config of a run directory, each file checked.

    The run's resolved config must equal ``scenario``'s in everything but ``methods``
    and the fields its own command line overrode (``--set``, read from its
    manifest: a VI run shortened with ``--set simulation.horizon=0.3`` is the
    intended use); other differences are refused unless ``allow_mismatch``.

    Returns
    -------
    (trajectory, summary, config dict, differences from ``scenario``'s config)
    """
    if not run_dir.is_dir():
        raise ConfigError.single("--from", f"{run_dir} is not a directory")
    for name in ("trajectory.csv", "summary.csv", "config.yaml"):
        if not (run_dir / name).exists():
            raise ConfigError.single("--from", f"{run_dir} holds no {name}")
    from vmcdp_cli.store.outdir import check_result_manifest

    if scenario is not None:  # a --from source (a run made here was just written): a finished result only
        _check_source_manifest(run_dir, check_result_manifest(run_dir, "--from", ("complete", "failed"), required=True))
    cfg_path = run_dir / "config.yaml"
    cfg = read_yaml_file(cfg_path)
    if not isinstance(cfg, dict):
        raise ConfigError.single(str(cfg_path), "is not a vmcdp config (not a mapping)")
    differences: list[str] = []
    if scenario is not None:
        try:
            theirs = config_dict(ConfigSpec.model_validate(cfg))
        except ValidationError as exc:
            path, msg = schema_problems(exc)[0]
            raise ConfigError.single(str(cfg_path), f"is not a valid vmcdp config ({path}: {msg})") from None
        from vmcdp_cli.store.outdir import read_manifest

        overridden = named_overrides(read_manifest(run_dir) or {})
        found = config_differences(scenario.config, theirs)
        differences = [text for path, text in found if not _covered(path, overridden)]
        # what the run's own --set changed is accepted, never hidden: it is reported as a mismatch too
        own_overrides = [f"{text} [the run's own --set]" for path, text in found if _covered(path, overridden)]
        if differences and not allow_mismatch:
            shown = "; ".join(differences[:5]) + (f"; and {len(differences) - 5} more" if len(differences) > 5 else "")
            raise ConfigError.single(
                "--from", f"{run_dir} was run with a different config: {shown}. Pass --allow-mismatch to use it anyway"
            )
    else:
        own_overrides = []
    traj_required = ["method", "step", "t"]
    summary_numeric = list(_SUMMARY_NUMERIC)
    traj_numeric = ["step", "t"]
    if scenario is not None:
        system = scenario.problem.system
        traj_required += [f"x{i}" for i in range(system.n)] + [f"xd{i}" for i in range(len(system.plan_dims))]
        traj_required += [f"u{j}" for j in range(system.m)]
        traj_numeric = traj_required[1:] + [f"theta_err{i}" for i in range(system.p)]
        summary_numeric += [f"min_clearance_{o.name}" for o in scenario.problem.constraints.obstacles]
    trajectory = read_csv_file(run_dir / "trajectory.csv", traj_required, numeric=traj_numeric,
                               filled=["method", "step"])  # fmt: skip
    summary = read_csv_file(run_dir / "summary.csv", _SUMMARY_USED, numeric=summary_numeric,
                            filled=["method", "steps"])  # fmt: skip
    if summary.empty:
        raise ConfigError.single(str(run_dir / "summary.csv"), "has no rows (the run ended before any method finished)")
    require_finite(trajectory, traj_numeric, str(run_dir / "trajectory.csv"))  # the checks plot makes too
    ran = summary[summary["status"].astype(str).isin(RAN_TO_THE_END)] if "status" in summary.columns else summary
    require_finite(ran, _SUMMARY_FINITE, str(run_dir / "summary.csv"))
    return trajectory, summary, cfg, differences + own_overrides


def _check_source_manifest(run_dir: Path, manifest: dict) -> None:
    """A ``--from`` run is read when it is complete, or when it failed only by an outcome (issue 24).

    A run whose methods all ran to their end but some did not do their task (``not_reached``,
    ``constraint_violated``) has the manifest status ``failed``; it is compared (the table shows each
    status). A ``failed`` manifest whose method statuses do not say that (a crash, a full disk, or no
    method that ended short of ``complete``) is refused, as is every other status.
    """
    if manifest.get("status") == "complete":
        return
    statuses = manifest.get("method_status")
    statuses = list(statuses.values()) if isinstance(statuses, dict) else []
    if statuses and all(s in RAN_TO_THE_END for s in statuses) and any(s != "complete" for s in statuses):
        return
    raise ConfigError.single(
        "--from", f"{run_dir}: its manifest says status 'failed' and not every method ran to its end; only complete "
        "results, or runs whose methods all ran to their end (complete, not_reached, constraint_violated), are read"
    )


def _check_sources(out_dir: Path, sources: list[Path]) -> None:
    """--out may not be, contain or lie inside a --from directory (it would delete what it reads)."""
    out = out_dir.resolve()
    for src in sources:
        s = src.resolve()
        if out == s or s.is_relative_to(out) or out.is_relative_to(s):
            raise ConfigError.single("--out", f"{out_dir} overlaps the --from directory {src}; write the comparison elsewhere")


def _describe(config: dict, summary_row: pd.Series) -> str:
    steps = int(summary_row["steps"])
    timed = int(summary_row.get("timed_steps", steps))
    horizon = config["simulation"]["horizon"]
    first = steps - timed
    return f"{steps} steps run ({horizon:g} s horizon); CPU time over {timed} steps (steps {first}-{steps - 1})"


def build_table(summary: pd.DataFrame, sources: dict[str, str], paper: dict | None, scenario: Scenario,
                spaces: dict[str, str] | None = None):  # fmt: skip
    """Tidy rows and the markdown table; ``spaces`` gives the search space of reused runs (their own config)."""
    spaces = spaces or {}
    present = list(dict.fromkeys(summary["method"]))
    methods = [m for m in ORDER if m in present] + [m for m in present if m not in ORDER]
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
        rows += _outcome_rows(m, r, scenario)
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
    ref = RATIO_REFERENCE if RATIO_REFERENCE in methods else None
    # a time or memory ratio is taken only against a method that did its task (issue 24): a method
    # that did not reach the command, or reached it on the fallback, is no reference
    unreached_ref = ref is not None and not _achieved(by[ref])
    if unreached_ref:
        ref = None
    if ref:
        for m in methods:
            if m == ref:
                continue
            for metric, col in ((_TIME_RATIO, "plan_s_mean"), (_MEMORY_RATIO, "table_bytes")):
                rows.append({"method": m, "metric": metric, "source": "vmcdp",
                             "value": by[m][col] / by[ref][col], "unit": "x"})  # fmt: skip
            rows.append({"method": m, "metric": _PEAK_RATIO, "source": "vmcdp",
                         "value": by[m]["peak_bytes"] / by[ref]["peak_bytes"], "unit": "x"})  # fmt: skip
            if paper and m in paper["methods"] and ref in paper["methods"]:
                pm, pr = paper["methods"][m], paper["methods"][ref]
                rows.append({"method": m, "metric": _TIME_RATIO, "source": "paper",
                             "value": pm["cpu_time_per_step"] / pr["cpu_time_per_step"], "unit": "x"})  # fmt: skip
                rows.append({"method": m, "metric": _MEMORY_RATIO, "source": "paper",
                             "value": parse_bytes(pm["memory"]) / parse_bytes(pr["memory"]), "unit": "x"})  # fmt: skip
    table = pd.DataFrame(rows)

    def val(m, metric, source):
        sel = table[(table["method"] == m) & (table["metric"] == metric) & (table["source"] == source)]
        return float(sel["value"].iloc[0]) if len(sel) else None

    def has_paper(m):  # a paper column for the paper's methods, when the config reproduces a paper table
        return paper is not None and m not in BASELINE_NAMES

    header = ["", *[f"{_label(m)} {src}".strip() for m in methods
                    for src in (("(vmcdp)", "(paper)") if has_paper(m) else ("",) if paper is None else ("(vmcdp)",))]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]

    def line(label, fmt, metric, paper_metric=True):
        cells = [label]
        for m in methods:
            v = val(m, metric, "vmcdp")
            cells.append(fmt(v) if v is not None and np.isfinite(v) else "—")  # a method that failed early has none
            if has_paper(m):
                p = val(m, metric, "paper") if paper_metric else None
                cells.append(fmt(p) if p is not None else "—")
        lines.append("| " + " | ".join(cells) + " |")

    space = ["Search space"]
    for m in methods:
        space.append(spaces.get(m) or _space(scenario, m))
        if has_paper(m):
            space.append(paper["methods"][m]["search_space"] if m in paper["methods"] else "—")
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
        failed = "status" in by[m].index and str(by[m]["status"]) == "failed"
        partial = steps < scenario.steps and not scenario.simulation.stop_at_target and scenario.plant is None
        note = (f" (over the {steps} steps run before it failed)" if failed
                else f" (first {steps} of {scenario.steps} steps only)" if partial else "")  # fmt: skip
        pi.append(("—" if v is None or not np.isfinite(v) else f"{v:.4g}") + note)
        if has_paper(m):
            p = val(m, "performance_index", "paper")
            pi.append(f"{p:.4g}" if p is not None else "—")
    lines.append("| " + " | ".join(pi) + " |")
    status = ["Status"]
    for m in methods:
        status.append(str(by[m].get("status", "complete")) if "status" in by[m].index else "—")
        if has_paper(m):
            status.append("—")
    lines.append("| " + " | ".join(status) + " |")
    line("Reached the command", lambda v: "yes" if v else "no", "reached", paper_metric=False)
    line("Arrival time", human_seconds, "arrival_time", paper_metric=False)
    line("Final error", lambda v: f"{v:.3g}", "final_error", paper_metric=False)
    for o in scenario.problem.constraints.obstacles:
        line(f"Minimum clearance to {o.name}", lambda v: f"{v:.3g} m", f"min_clearance_{o.name}", paper_metric=False)
    line("Steps with no feasible candidate", lambda v: f"{v:.0f}", "infeasible_steps", paper_metric=False)
    line("Steps on the fallback", lambda v: f"{v:.0f}", "fallback_steps", paper_metric=False)
    line("Executed steps violating a constraint", lambda v: f"{v:.0f}", "violating_steps", paper_metric=False)
    if ref:
        line(f"Time ratio to {_REFERENCE_LABEL}", lambda v: f"{v:,.4g}x", _TIME_RATIO)
        line(f"Memory ratio to {_REFERENCE_LABEL} (tables)", lambda v: f"{v:,.4g}x", _MEMORY_RATIO)
        line(f"Memory ratio to {_REFERENCE_LABEL} (peak)", lambda v: f"{v:,.4g}x", _PEAK_RATIO, paper_metric=False)
    notes = [f"- {_label(m)}: {sources[m]}" for m in methods]
    if paper:
        tr = paper.get("text_ratios", {})
        stated = [f"{v:,}x faster than {_label(m)}" for m, v in tr.get("time", {}).items()]
        stated += [f"{v:,}x less memory than {_label(m)}" for m, v in tr.get("memory", {}).items()]
        if stated:
            notes.append(f"- The paper's text states that {_REFERENCE_LABEL} is " + "; ".join(stated) + ".")
        notes += [f"- {f}" for f in paper.get("footnotes", [])]
    notes.append(
        "- CPU time is `time.perf_counter` around the planner only, averaged over the timed steps "
        "(step 0 included; JIT compilation is warmed up before it). "
        "Memory (tables) counts the arrays that scale with the search space; the measured peak is the "
        f"tracemalloc peak of a separate, untimed call on step 0's inputs. Ratios are method / {_REFERENCE_LABEL}, "
        f"taken only when {_REFERENCE_LABEL} reached the command (status complete)."
    )
    if unreached_ref:
        notes.append(
            f"- No ratios: {_REFERENCE_LABEL} did not do its task (status {by[RATIO_REFERENCE].get('status', 'unknown')}), "
            "so it is no reference for the others' time or memory."
        )
    return table, lines, notes


def _achieved(r: pd.Series) -> bool:
    """Whether a method's summary row says it did its task: status ``complete`` (reached, mostly its own plan,
    no constraint crossed). A summary.csv of an older vmcdp without a status column counts as complete
    only where its ``reached`` column, when present, says so."""
    status = str(r.get("status", "complete")) if "status" in r.index else "complete"
    reached = r.get("reached", True) if "reached" in r.index else True
    return status == "complete" and str(reached) not in ("False", "false", "0", "0.0")


def _outcome_rows(method: str, r: pd.Series, scenario: Scenario) -> list[dict]:
    """Reached, arrival, final error, clearance, infeasible, fallback and constraint rows of a method.

    Shown for every problem, constrained or not (issue 24: without them a failed method looked like a
    result). Arrival is left out when the target was not reached (the table shows "—"), a clearance or a
    count when the summary has no column for it (a summary.csv of an older vmcdp).
    """
    rows = []
    if "reached" in r.index and str(r["reached"]) not in ("", "nan"):
        reached = 1.0 if str(r["reached"]) in ("True", "true", "1", "1.0") else 0.0
        rows.append({"method": method, "metric": "reached", "source": "vmcdp", "value": reached, "unit": ""})
    final = float(r.get("final_error", float("nan")))
    if np.isfinite(final):
        rows.append({"method": method, "metric": "final_error", "source": "vmcdp", "value": final, "unit": ""})
    arrival = float(r.get("arrival_time", float("nan")))
    if np.isfinite(arrival):
        rows.append({"method": method, "metric": "arrival_time", "source": "vmcdp", "value": arrival, "unit": "s"})
    for o in scenario.problem.constraints.obstacles:
        column = f"min_clearance_{o.name}"
        if column in r.index and np.isfinite(float(r[column])):
            rows.append({"method": method, "metric": column, "source": "vmcdp", "value": float(r[column]), "unit": "m"})
    for metric in ("infeasible_steps", "fallback_steps", "violating_steps"):
        if metric in r.index and np.isfinite(float(r[metric])):  # a summary.csv of an older vmcdp may lack them
            rows.append({"method": method, "metric": metric, "source": "vmcdp", "value": float(r[metric]),
                         "unit": "steps"})  # fmt: skip
    return rows


def _commit_note(run_dir: Path) -> str:
    """Where a reused run was made at another commit than this compare, say so (and name it)."""
    from vmcdp_cli.spec.inputs import read_text_file

    here = git_commit()
    try:
        theirs = json.loads(read_text_file(run_dir / "manifest.json", 1_000_000)).get("git_commit")
    except (ConfigError, ValueError, AttributeError):
        return "; its commit is unknown (no readable manifest.json)"
    if not theirs:
        return "; its commit is unknown"
    if here and theirs != here:
        return f"; made at commit `{theirs[:12]}`, not this table's `{here[:12]}`"
    return ""


def _label(method: str) -> str:
    return LABEL.get(method, method.upper())


def _run_space(cfg: dict, method: str) -> str | None:
    """The search space of ``method`` under a reused run's own resolved config, with the fields its
    ``--set`` changed (e.g. NMPC's horizon); None when that config cannot be built here."""
    import warnings

    from vmcdp_cli.spec.build import build_scenario

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # this config's warnings were the run's; the compare's own are shown
            return _space(build_scenario(ConfigSpec.model_validate(cfg)), method)
    except (ValidationError, VmcdpError, ValueError):
        return None


def _space(scenario: Scenario, method: str) -> str:
    p = scenario.problem
    if method in BASELINE_NAMES:
        return planner_class(method, p).estimate(p)["search_space"]
    if method == "id-vmc-vi":
        return f"{p.pcp_nodes} PCP nodes"
    g = " x ".join(str(n) for n in p.state_grid.nodes)
    if method == "id-vi":
        return f"{g} state nodes"
    a = " x ".join(str(n) for n in p.action_grid.nodes)
    return f"{g} states x {a} actions"


def _previous(out_dir: Path) -> str:
    return "keeps its previous results" if os.path.lexists(out_dir) else "was not created"


def compare(
    scenario: Scenario,
    config_path: Path,
    methods: list[str],
    out_dir: Path,
    sources: list[Path],
    overwrite: bool,
    command_line: list[str],
    progress=None,
    allow_mismatch: bool = False,
) -> dict:
    """Run or reuse ``methods`` and write the compare directory; returns paths and the markdown.

    Every input (paper table, ``--from`` runs) is read and checked before the
    output directory is claimed; the directory is written in a hidden sibling and
    published at the end (:mod:`vmcdp_cli.store.outdir`). When a method run here fails or
    is interrupted, what it wrote is published under ``runs/`` with a manifest
    saying so, and the error is raised again.
    """
    from vmcdp_cli.experiment.runner import RunIncomplete, run_experiment

    out_dir = Path(out_dir)
    paper = load_paper(config_path, scenario.paper_reference)
    plant_id = scenario.plant.env_id if scenario.plant is not None else None
    rl = load_rl_reference(config_path, plant_id) if plant_id else None  # published returns (issue 27)
    _check_sources(out_dir, sources)
    trajectories, summaries, described, mismatches = [], [], {}, {}
    episodes: list[pd.DataFrame] = []  # a gymnasium plant's episodes.csv rows, of every method
    spaces: dict[str, str] = {}  # a reused run's search space, from its own config (its --set included)
    for src in sources:
        traj, summ, cfg, differences = _read_run(src, scenario, allow_mismatch)
        for m in methods:
            if m in described or m not in set(summ["method"]):
                continue
            row = summ[summ["method"] == m].iloc[-1]
            if str(row.get("status", "complete")) not in RAN_TO_THE_END:
                raise ConfigError.single("--from", f"{src}: method {m} did not complete ({row['status']})")
            rows = traj[traj["method"] == m]
            recorded = (cfg.get("plant") or {}).get("trajectory_episodes")  # then the episodes are checked below
            if rows.empty or (recorded is None and len(rows) != int(row["steps"])):
                raise ConfigError.single(
                    str(src / "trajectory.csv"), f"holds {len(rows)} rows of {m} but summary.csv says {int(row['steps'])}"
                )
            trajectories.append(rows)
            summaries.append(summ[summ["method"] == m].tail(1))
            if plant_id:
                episodes.append(source_episodes(src, m, rows, recorded=recorded))
            described[m] = f"from `{src}`: {_describe(cfg, row)}{_commit_note(src)}"
            spaces[m] = _run_space(cfg, m)
            if differences:
                mismatches[m] = differences
                accepted = [d for d in differences if not d.endswith("[the run's own --set]")]
                own = [d.removesuffix(" [the run's own --set]") for d in differences if d not in accepted]
                if own:
                    described[m] += " (its own --set: " + "; ".join(own) + ")"
                if accepted:
                    described[m] += " (config differs, --allow-mismatch: " + "; ".join(accepted) + ")"
    claim = OutputDirectory(out_dir, overwrite)
    stage = claim.open()
    manifest = base_manifest("compare") | {
        "machine": f"{cpu_model()}, {os.cpu_count()} cores",
        "command_line": command_line,
        "config": str(config_path),
        "methods": methods,
        "sources": described,
        "config_mismatches": mismatches,
        "paper_reference": scenario.paper_reference,
        "status": "running",
        FACTS_KEY: problem_facts(scenario),  # what plot needs that only the built scenario knows
    }
    published = False
    try:
        missing = [m for m in methods if m not in described]
        if missing:
            fresh = stage / "runs" / "-".join(missing)
            try:
                try:
                    run_experiment(scenario, missing, fresh, overwrite=False, command_line=command_line,
                                   config_path=str(config_path), progress=progress)  # fmt: skip
                except RunIncomplete as exc:
                    # every method ran; those that did not reach, or failed partway, are compared, not lost
                    if len(exc.rows) != len(missing) or any(r.get("status") not in TABULATED for r in exc.rows):
                        raise
            except ResultsNotWritten as exc:  # a full disk: nothing of this compare is published either
                raise ResultsNotWritten(f"{exc}; nothing was published: {out_dir} {_previous(out_dir)}",
                                        claim.keep()) from exc  # fmt: skip
            except (SimulationError, KeyboardInterrupt) as exc:
                status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
                manifest.update(status=status, error=str(exc) or status)
                atomic_write_text(stage / "manifest.json", json.dumps(manifest, indent=2) + "\n")
                claim.publish()
                published = True
                raise
            traj, summ, cfg, _ = _read_run(fresh)
            trajectories.append(traj)
            summaries.append(summ)
            if plant_id:
                recorded = scenario.plant.trajectory_episodes
                episodes += [source_episodes(fresh, m, traj[traj["method"] == m], str(fresh), recorded) for m in missing]
            for m in missing:
                described[m] = f"run here: {_describe(cfg, summ[summ['method'] == m].iloc[-1])}"
        order = {m: i for i, m in enumerate(methods)}
        trajectory = pd.concat(trajectories, ignore_index=True)
        trajectory = trajectory.sort_values(["method", "step"], key=lambda s: s.map(order) if s.name == "method" else s)
        summary = pd.concat(summaries, ignore_index=True).sort_values("method", key=lambda s: s.map(order))
        trajectory.to_csv(stage / "trajectory.csv", index=False)
        summary.to_csv(stage / "summary.csv", index=False)
        if plant_id:  # every method's episodes, those of the --from runs included
            merged = pd.concat(episodes, ignore_index=True)
            merged.sort_values(["method", "episode"], key=lambda s: s.map(order) if s.name == "method" else s).to_csv(
                stage / "episodes.csv", index=False)
        atomic_write_text(stage / "config.yaml", scenario.config_yaml())
        table, lines, notes = build_table(summary, described, paper, scenario, spaces)
        table.to_csv(stage / "table.csv", index=False, quoting=csv.QUOTE_MINIMAL)
        commit = git_commit() or "unknown"
        title = paper["title"] if paper else f"{scenario.name}: vmcdp"
        md = [f"# {title}", "", f"vmcdp {__version__} (commit `{commit[:12]}`) on {manifest['machine']}.", "",
              *lines, "", *notes, ""]  # fmt: skip
        md += [*plant_table(summary, plant_id, rl), ""] if plant_id else []
        atomic_write_text(stage / "table.md", "\n".join(md))
        method_status = {str(r["method"]): str(r.get("status", "complete")) for _, r in summary.iterrows()}
        unfinished = {m: st for m, st in method_status.items() if st != "complete"}
        manifest.update(sources=described, status="complete", method_status=method_status)
        atomic_write_text(stage / "manifest.json", json.dumps(manifest, indent=2) + "\n")
        claim.publish()
        published = True
    except OSError as exc:  # a file of the compare could not be written: publish nothing, keep what was written
        reason = f"writing the results failed: {exc.strerror or exc}" + (f" ({exc.filename})" if exc.filename else "")
        raise ResultsNotWritten(f"{reason}; nothing was published: {out_dir} {_previous(out_dir)}", claim.keep()) from exc
    finally:
        if not published:
            claim.discard()
        claim.release()
    return {"table_md": "\n".join(md), "out": str(out_dir), "not_complete": unfinished}
