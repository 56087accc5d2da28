"""Benchmarks: planning-step times along the closed loop, and a scaling study over node counts.

Benchmarks measure; nothing here asserts a time. ``bench`` runs the closed
loop of each method for ``steps`` steps, ``repeat`` times with a fresh planner,
and times every step: JIT compilation happens in the planner's warm-up before
step 0 and the tracemalloc measurement is a separate untimed call, so step 0 is
a real planning step; it is also reported on its own (``plan_s_first``). VI
reports the pairs it visited beside the exhaustive scan's count for the same
sweeps, and the pairs it visits per second. Further configs (``--also``) are
timed back to back in the same call with the same methods and overrides, so a
system and its expression twin are compared on the same machine state
(:func:`relative_to_first_config`). ``scaling`` does the same over a range of node
counts and fits log-log slopes of time and memory against D.

Two memory columns, of different kinds (see :data:`MEMORY_MEASURES`):
``table_bytes`` is a *formula*, the bytes of the arrays a planner reports as
scaling with its search space (it cannot disagree with the expected power of D);
``peak_bytes`` is *measured*, the tracemalloc peak of a separate planning call on step 0's inputs, and is the evidence.

Every bench or scaling directory gets a ``manifest.json`` (:func:`bench_manifest`)
naming the commit, command line, resolved config, versions and machine.
"""

from __future__ import annotations

import dataclasses
import os
import platform
from pathlib import Path

import numpy as np

from vmcdp_cli.control.scenario import Scenario
from vmcdp_cli.spec.build import build_scenario, config_dict, dump_config
from vmcdp_cli.spec.schema import ConfigSpec
from vmcdp_cli.errors import ConfigError
from vmcdp_cli.store.results import Manifest, cpu_model
from vmcdp_cli.experiment.simulate import simulate

#: Node counts of the scaling study, per method (issue 5).
SCALING_NODES = {
    "id-vmc-vi": [25, 50, 100, 200, 400],
    "id-vi": [11, 21, 31, 41, 51, 61],
    "vi": [5, 9, 13, 17, 21],
}


#: What each memory column of bench.csv / scaling.csv is: a byte-count formula or a measurement.
MEMORY_MEASURES = {
    "table_bytes": "formula: bytes of the arrays the planner reports as scaling with its search space",
    "peak_bytes": "measured: tracemalloc peak of the planner's step 0 (includes temporaries)",
}


def bench_manifest(
    target: Path, command_line: list[str], config_path: str, spec: ConfigSpec, methods: list[str], kind: str
) -> Manifest:
    """Start ``target/manifest.json`` (status ``running``) and write ``target/config.yaml``.

    The caller calls ``finish("complete")`` on the returned manifest once the results are written.

    Parameters
    ----------
    kind : {"bench", "scaling", "startup"}
    """
    import numba
    import scipy

    manifest = Manifest(target / "manifest.json", list(command_line), str(config_path), list(methods))
    manifest.data.update(
        vmcdp_result=kind,
        kind=kind,
        machine=f"{cpu_model()}, {os.cpu_count()} cores",
        numba=numba.__version__,
        scipy=scipy.__version__,
        threads=thread_count(),
        memory_columns=MEMORY_MEASURES,
        resolved_config=config_dict(spec),
    )
    if kind == "scaling":
        manifest.data["nodes_per_axis"] = {m: list(SCALING_NODES[m]) for m in methods}
    manifest.save()
    (target / "config.yaml").write_text(dump_config(spec), encoding="utf-8")
    return manifest


def thread_count() -> int:
    try:
        import numba

        return int(numba.get_num_threads())
    except Exception:  # pragma: no cover - numba is a dependency
        return os.cpu_count() or 1


def step_time_fields(times: np.ndarray, first: list[float], dt: float) -> dict:
    """The timing columns of a bench.csv row from every timed step's seconds and each repeat's step 0."""
    t = np.asarray(times, dtype=float)
    return {
        "timed_steps": len(t),
        "plan_s_first": float(np.mean(first)),
        "plan_s_min": float(t.min()),
        "plan_s_median": float(np.median(t)),
        "plan_s_p95": float(np.percentile(t, 95)),
        "plan_s_max": float(t.max()),
        "realtime_factor": float(np.median(t) / dt),
    }


def bench_method(scenario: Scenario, method: str, steps: int, repeat: int, planner_factory=None,
                 trajectories: list | None = None) -> dict:  # fmt: skip
    """Time ``method``'s planning steps; returns one bench.csv row.

    Every step is timed, step 0 included: compilation is done (and cached) by the planner's warm-up
    before step 0, and the traced memory measurement is a separate untimed call. Step 0 is also
    reported on its own (``plan_s_first``, the mean over repeats): for VI it is the one solve that
    starts from V = 0. Where the planner counts its work (VI), the median pairs visited per step and
    the exhaustive scan's count for the same sweeps (states x actions x (sweeps + 1)) are reported.
    ``planner_factory(method)``, when given, makes each repeat's fresh planner (``--backend c``);
    ``trajectories``, when given, receives each repeat's trajectory rows (a list of dicts per repeat).
    """
    limited = dataclasses.replace(scenario, steps=max(2, steps))
    times: list[float] = []
    first: list[float] = []
    pairs: list[float] = []
    exhaustive: list[float] = []
    sweeps: list[float] = []
    evaluation: list[float] = []
    table = peak = 0
    nodes = 0
    prob = scenario.problem
    pairs_per_sweep = prob.state_grid.size * prob.action_grid.size if method == "vi" and prob.action_grid else 0
    for _ in range(max(1, repeat)):
        rows: list[dict] = []
        if planner_factory is None:
            summary = simulate(limited, method, rows.append)
        else:
            summary = simulate(limited, method, rows.append, planner=planner_factory(method))
        if trajectories is not None:
            trajectories.append(rows)
        times.extend(summary.plan_times)
        first.extend(summary.plan_times[:1])
        for r in rows:
            if "pairs_visited" in r:
                pairs.append(float(r["pairs_visited"]))
                exhaustive.append(float(pairs_per_sweep * (int(r["sweeps"]) + 1)))
                sweeps.append(float(r["sweeps"]))
                evaluation.append(float(r.get("evaluation_sweeps", 0)))
        table = max(table, summary.table_bytes)
        peak = max(peak, summary.peak_bytes)
        nodes = summary.search_space_nodes
    t = np.asarray(times)
    if t.size < 2:
        raise ConfigError.single(
            "simulation.stop_at_target",
            f"{method} reached the target after its first step, leaving one step to time; "
            "start farther from the target or set simulation.stop_at_target=false",
        )
    return {
        "method": method,
        "search_space_nodes": nodes,
        **step_time_fields(t, first, scenario.problem.system.dt),
        "pairs_visited_median": float(np.median(pairs)) if pairs else float("nan"),
        "pairs_exhaustive_median": float(np.median(exhaustive)) if exhaustive else float("nan"),
        # VI's full (improvement) sweeps and its evaluation sweeps per step (issue 30)
        "sweeps_median": float(np.median(sweeps)) if sweeps else float("nan"),
        "evaluation_sweeps_median": float(np.median(evaluation)) if evaluation else float("nan"),
        # every timed step's pairs over every timed step's time (one row per step, so the lists align)
        "pairs_per_s": float(np.sum(pairs) / np.sum(t)) if pairs and len(pairs) == len(t) else float("nan"),
        "table_bytes": table,
        "peak_bytes": peak,
        "threads": thread_count(),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
    }


def relative_to_first_config(rows: list[dict]) -> list[dict]:
    """Add ``median_vs_first_config``: each row's median over the same method's median in the first config.

    Rows carry a ``config`` label; the first config's rows (and a method it did not time) get NaN.
    """
    if not rows:
        return rows
    first = rows[0]["config"]
    base = {r["method"]: r["plan_s_median"] for r in rows if r["config"] == first}
    out = []
    for r in rows:
        ref = base.get(r["method"]) if r["config"] != first else None
        out.append({**r, "median_vs_first_config": float(r["plan_s_median"] / ref) if ref else float("nan")})
    return out


#: Columns of ``bench.md``: (header, bench.csv column, kind of value).
BENCH_MD_COLUMNS = (
    ("config", "config", "text"),
    ("method", "method", "text"),
    ("search-space nodes", "search_space_nodes", "count"),
    ("timed steps", "timed_steps", "count"),
    ("first step", "plan_s_first", "seconds"),
    ("min", "plan_s_min", "seconds"),
    ("median", "plan_s_median", "seconds"),
    ("p95", "plan_s_p95", "seconds"),
    ("max", "plan_s_max", "seconds"),
    ("real-time factor", "realtime_factor", "number"),
    ("pairs visited per step", "pairs_visited_median", "number"),
    ("pairs of the exhaustive scan", "pairs_exhaustive_median", "number"),
    ("pairs per second", "pairs_per_s", "number"),
    ("median vs first config", "median_vs_first_config", "number"),
    ("table bytes (formula)", "table_bytes", "bytes"),
    ("peak bytes (measured)", "peak_bytes", "bytes"),
    ("threads", "threads", "count"),
)
#: Columns of the rows table of ``scaling.md`` (from scaling.csv).
SCALING_MD_COLUMNS = (
    ("method", "method", "text"),
    ("D", "nodes_per_axis", "count"),
    ("search-space nodes", "search_space_nodes", "count"),
    ("median", "plan_s_median", "seconds"),
    ("table bytes (formula)", "table_bytes", "bytes"),
    ("peak bytes (measured)", "peak_bytes", "bytes"),
)
#: Columns of the slopes table of ``scaling.md`` (from slopes.csv).
SLOPES_MD_COLUMNS = (
    ("method", "method", "text"),
    ("time slope", "time_slope", "number"),
    ("table bytes slope (formula)", "table_bytes_slope", "number"),
    ("peak bytes slope (measured)", "peak_bytes_slope", "number"),
)


def markdown_table(rows: list[dict], columns) -> list[str]:
    """Lines of a markdown table of ``rows`` laid out by ``columns`` (see :data:`BENCH_MD_COLUMNS`)."""
    from vmcdp_cli.formatting import human_bytes, human_seconds

    def cell(value, kind: str) -> str:
        if kind == "text":
            return str(value)
        if value is None or value != value:  # NaN: the method has no such count
            return "—"
        if kind == "count":
            return f"{int(value)}"
        if kind == "seconds":
            return human_seconds(float(value))
        if kind == "bytes":
            return human_bytes(float(value))
        return f"{float(value):.3g}"

    lines = ["| " + " | ".join(h for h, _, _ in columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(r[c], k) for _, c, k in columns) + " |" for r in rows]
    return lines


def write_bench_markdown(rows: list[dict], path: Path) -> None:
    """``bench.md``: the bench rows as a table to quote (README blocks are checked against it)."""
    path.write_text("\n".join(markdown_table(rows, BENCH_MD_COLUMNS)) + "\n", encoding="utf-8")


def write_scaling_markdown(rows: list[dict], slopes: list[dict], path: Path) -> None:
    """``scaling.md``: the scaling rows and the fitted log-log slopes, table bytes labelled as a
    formula and peaks as measured."""
    lines = markdown_table(rows, SCALING_MD_COLUMNS) + [""] + markdown_table(slopes, SLOPES_MD_COLUMNS)
    lines += ["", f"- table bytes: {MEMORY_MEASURES['table_bytes']}", f"- peak bytes: {MEMORY_MEASURES['peak_bytes']}"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def resize(spec: ConfigSpec, method: str, nodes: int) -> ConfigSpec:
    """A copy of ``spec`` with ``nodes`` per axis in the search space of ``method``."""
    if method == "id-vmc-vi":
        return spec.model_copy(update={"pcp": spec.pcp.model_copy(update={"nodes": nodes})})
    update = {"grid": spec.grid.model_copy(update={"nodes": nodes})}
    if method == "vi" and spec.action_grid is not None:
        update["action_grid"] = spec.action_grid.model_copy(update={"nodes": nodes})
    return spec.model_copy(update=update)


def fitted_slope(d: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of log y against log D."""
    ok = (np.asarray(y) > 0) & np.isfinite(y)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(np.asarray(d)[ok]), np.log(np.asarray(y)[ok]), 1)[0])


def scaling_study(spec: ConfigSpec, methods: list[str], steps: int, nodes: dict[str, list[int]] | None = None):
    """Rows (method, D, ...) of the scaling study, and the fitted slopes per method."""
    nodes = nodes or SCALING_NODES
    for method in methods:
        if method not in nodes:
            raise ConfigError.single("--method", f"{method} has no grid whose node count could be scaled")
    rows = []
    for method in methods:
        for d in nodes[method]:
            scenario = build_scenario(resize(spec, method, d))
            row = bench_method(scenario, method, steps, repeat=1)
            row["nodes_per_axis"] = d
            rows.append(row)
    slopes = []
    for method in methods:
        sub = [r for r in rows if r["method"] == method]
        d = np.array([r["nodes_per_axis"] for r in sub], dtype=float)
        slopes.append({
            "method": method,
            "time_slope": fitted_slope(d, np.array([r["plan_s_median"] for r in sub])),
            "table_bytes_slope": fitted_slope(d, np.array([r["table_bytes"] for r in sub], dtype=float)),
            "table_bytes_kind": "formula",
            "peak_bytes_slope": fitted_slope(d, np.array([r["peak_bytes"] for r in sub], dtype=float)),
            "peak_bytes_kind": "measured (tracemalloc)",
        })  # fmt: skip
    return rows, slopes


def plot_scaling(rows: list[dict], slopes: list[dict], path: Path) -> None:
    """Log-log plot of planning time and memory against nodes per axis, with fitted slopes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vmcdp_cli.plots.style import METHOD_LABEL, METHOD_STYLE

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for s in slopes:
        m = s["method"]
        sub = [r for r in rows if r["method"] == m]
        d = [r["nodes_per_axis"] for r in sub]
        style, label = METHOD_STYLE.get(m, {}), METHOD_LABEL.get(m, m)
        axes[0].loglog(d, [r["plan_s_median"] for r in sub], marker="o", label=f"{label} (slope {s['time_slope']:.2f})", **style)
        axes[1].loglog(d, [r["table_bytes"] for r in sub], marker="o", label=f"{label} table, formula (slope {s['table_bytes_slope']:.2f})", **style)
        axes[1].loglog(d, [r["peak_bytes"] for r in sub], marker="x", alpha=0.5, label=f"{label} peak, measured (slope {s['peak_bytes_slope']:.2f})", **style)
    axes[0].set_xlabel("nodes per axis D")
    axes[0].set_ylabel("median planning time per step (s)")
    axes[1].set_xlabel("nodes per axis D")
    axes[1].set_ylabel("memory (bytes): table = formula, peak = tracemalloc")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("vmcdp scaling study")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
