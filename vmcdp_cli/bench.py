"""Benchmarks: planning-step times along the closed loop, and a scaling study over node counts.

Benchmarks measure; nothing here asserts a time. ``bench`` runs the closed
loop of each method for ``steps`` steps, ``repeat`` times with a fresh planner,
and discards the first step of every repeat (warm-up: JIT compilation and the
tracemalloc-instrumented step). ``scaling`` does the same over a range of node
counts and fits log-log slopes of time and memory against D.
"""

from __future__ import annotations

import dataclasses
import os
import platform
from pathlib import Path

import numpy as np

from .config import ConfigSpec, Scenario, build_scenario
from .errors import ConfigError
from .results import cpu_model
from .simulate import simulate

#: Node counts of the scaling study, per method (issue 5).
SCALING_NODES = {
    "id-vmc-vi": [25, 50, 100, 200, 400],
    "id-vi": [11, 21, 31, 41, 51, 61],
    "vi": [5, 9, 13, 17, 21],
}


def thread_count() -> int:
    try:
        import numba

        return int(numba.get_num_threads())
    except Exception:  # pragma: no cover - numba is a dependency
        return os.cpu_count() or 1


def bench_method(scenario: Scenario, method: str, steps: int, repeat: int) -> dict:
    """Time ``method``'s planning steps; returns one bench.csv row."""
    limited = dataclasses.replace(scenario, steps=max(2, steps))
    times: list[float] = []
    table = peak = 0
    nodes = 0
    for _ in range(max(1, repeat)):
        summary = simulate(limited, method, lambda row: None)
        times.extend(summary.plan_times[1:])
        table = max(table, summary.table_bytes)
        peak = max(peak, summary.peak_bytes)
        nodes = summary.search_space_nodes
    t = np.asarray(times)
    dt = scenario.problem.system.dt
    return {
        "method": method,
        "search_space_nodes": nodes,
        "timed_steps": len(t),
        "plan_s_min": float(t.min()),
        "plan_s_median": float(np.median(t)),
        "plan_s_p95": float(np.percentile(t, 95)),
        "plan_s_max": float(t.max()),
        "realtime_factor": float(np.median(t) / dt),
        "table_bytes": table,
        "peak_bytes": peak,
        "threads": thread_count(),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
    }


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
            "peak_bytes_slope": fitted_slope(d, np.array([r["peak_bytes"] for r in sub], dtype=float)),
        })  # fmt: skip
    return rows, slopes


def plot_scaling(rows: list[dict], slopes: list[dict], path: Path) -> None:
    """Log-log plot of planning time and memory against nodes per axis, with fitted slopes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plotting import METHOD_STYLE

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for s in slopes:
        m = s["method"]
        sub = [r for r in rows if r["method"] == m]
        d = [r["nodes_per_axis"] for r in sub]
        style = METHOD_STYLE.get(m, {})
        axes[0].loglog(d, [r["plan_s_median"] for r in sub], marker="o", label=f"{m} (slope {s['time_slope']:.2f})", **style)
        axes[1].loglog(d, [r["table_bytes"] for r in sub], marker="o", label=f"{m} table (slope {s['table_bytes_slope']:.2f})", **style)
        axes[1].loglog(d, [r["peak_bytes"] for r in sub], marker="x", alpha=0.5, label=f"{m} peak (slope {s['peak_bytes_slope']:.2f})", **style)
    axes[0].set_xlabel("nodes per axis D")
    axes[0].set_ylabel("median planning time per step (s)")
    axes[1].set_xlabel("nodes per axis D")
    axes[1].set_ylabel("memory (bytes)")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("vmcdp scaling study")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
