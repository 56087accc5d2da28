"""Figures of a sweep directory, from ``sweep.csv`` (and the key roles in ``manifest.json``) only.

Written into ``DIR/plots/``, for a metric (default ``performance_index``, any numeric
column of sweep.csv with ``--metric``):

* ``sweep_<metric>_vs_<key>``: the metric against each grid key, one line per method
  (and per value of the other grid keys); with Monte Carlo keys too, the mean over the
  samples with a band of one standard deviation;
* ``sweep_<metric>_heatmap``: for exactly two grid keys, one heat map per method;
* ``sweep_<metric>_distribution``: for Monte Carlo keys, a histogram and a box plot per
  method (per grid point when there are grid keys);
* ``sweep_<metric>_vs_<key>_draws``: the metric against each drawn entry of a Monte Carlo key
  that varies (which initial error matters), one colour per method;
* ``sweep_<metric>_method_difference``: for two or more methods, each later method's
  relative difference to the first one, ``(m - first) / first`` in percent, one bar per cell
  (labelled by its grid values), from :func:`vmcdp_cli.store.sweep_tables.methods_side_by_side`.

Only rows whose ``status`` is ``complete`` are drawn; titles say how many failed.
List values (a step-size vector, say) are drawn as categories with compact labels.
"""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from vmcdp_cli.errors import ConfigError  # noqa: E402

_FIXED = {"cell", "sample", "method", "status", "reason", "executor"}


def _style(method: str) -> tuple[dict, str]:
    from vmcdp_cli.plots.style import METHOD_LABEL, METHOD_STYLE

    return dict(METHOD_STYLE.get(method, {})), METHOD_LABEL.get(method, method)


def compact_label(text) -> str:
    """A short label for a swept value: ``[0.001, 0.001, 0.0001]`` -> ``[1e-03 x2, 1e-04]``."""
    try:
        value = json.loads(text) if isinstance(text, str) else text
    except ValueError:
        return str(text)
    if isinstance(value, dict):  # a whole section swept as one value: {rule: point, point: [0, 0, 0]}
        return " ".join(f"{k}={compact_label(v)}" for k, v in value.items())
    if not isinstance(value, list):
        return f"{value:.4g}" if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)
    parts = []
    for item, run in itertools.groupby(value):
        count = len(list(run))
        label = f"{item:.3g}" if isinstance(item, (int, float)) else compact_label(item)
        parts.append(label if count == 1 else f"{label} x{count}")
    return "[" + ", ".join(parts) + "]"


def _roles(run_dir: Path, table: pd.DataFrame) -> tuple[list[str], list[str]]:
    """Grid keys and Monte Carlo keys of a sweep (from its manifest, else from the column layout)."""
    try:
        manifest = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
        grid, random = list(manifest.get("grid_keys", [])), list(manifest.get("random_keys", []))
        if set(grid + random) <= set(table.columns) and grid + random:
            return grid, random
    except (OSError, ValueError):
        pass
    cols = list(table.columns)
    keys = [c for c in cols[: cols.index("method")] if c not in _FIXED] if "method" in cols else []
    return (keys, []) if "sample" not in cols else ([], keys)


def _numeric(series: pd.Series) -> np.ndarray | None:
    values = pd.to_numeric(series, errors="coerce")
    return None if values.isna().any() else values.to_numpy(dtype=float)


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def _axis_positions(values: pd.Series) -> tuple[np.ndarray, list[str] | None, bool]:
    """x positions of each row's value; category labels (or None for a numeric axis); log scale?"""
    numeric = _numeric(values)
    if numeric is not None:
        positive = numeric[numeric > 0]
        log = len(positive) == len(numeric) and len(numeric) and positive.max() / positive.min() >= 10
        return numeric, None, bool(log)
    order = list(dict.fromkeys(values.astype(str)))
    index = {v: i for i, v in enumerate(order)}
    return np.array([index[v] for v in values.astype(str)], dtype=float), [compact_label(v) for v in order], False


def _save(fig, out: Path, name: str, fmt: str) -> Path:
    path = out / f"{_safe(name)}.{fmt}"
    from vmcdp_cli.store.outdir import atomic_write_with

    try:  # a full disk leaves the previous figure, never an empty file
        atomic_write_with(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=130, bbox_inches="tight"))
    finally:
        plt.close(fig)
    return path


def _failed_note(table: pd.DataFrame) -> str:
    failed = int((table["status"] != "complete").sum())
    return f" ({failed} of {len(table)} rows not complete, not drawn)" if failed else ""


def plot_against_key(table, ok, key, grid, random, metric, out, fmt) -> Path:
    others = [k for k in grid if k != key]
    x_all, labels, log = _axis_positions(table[key])
    x_of = dict(zip(table.index, x_all))
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for method, group in ok.groupby("method", sort=False):
        style, label = _style(method)
        combos = group.groupby([group[k].astype(str) for k in others], sort=False) if others else [((), group)]
        for combo, sub in combos:
            combo = combo if isinstance(combo, tuple) else (combo,)
            tag = label + "".join(f", {k}={compact_label(v)}" for k, v in zip(others, combo))
            xs = np.array([x_of[i] for i in sub.index])
            frame = pd.DataFrame({"x": xs, "y": sub[metric].to_numpy(dtype=float)}).groupby("x")["y"]
            mean, std = frame.mean(), frame.std()
            line = ax.plot(mean.index, mean.to_numpy(), marker="o", label=tag, **style)[0]
            if random:
                ax.fill_between(mean.index, (mean - std).to_numpy(), (mean + std).to_numpy(),
                                color=line.get_color(), alpha=0.15)  # fmt: skip
    bad = table[~table.index.isin(ok.index)]
    if len(bad):  # cells without a value: a red cross at the top edge, above their key value
        from matplotlib.transforms import blended_transform_factory

        ax.scatter([x_of[i] for i in bad.index], np.full(len(bad), 0.95), marker="x", color="red", clip_on=False,
                   transform=blended_transform_factory(ax.transData, ax.transAxes), label="not complete")  # fmt: skip
    if labels is not None:
        ax.set_xticks(range(len(labels)), labels, rotation=20, ha="right", fontsize=8)
        ax.set_xlim(-0.4, len(labels) - 0.6)
    elif log:
        ax.set_xscale("log")
    ax.set_xlabel(key)
    ax.set_ylabel(metric + (" (mean +- 1 std over samples)" if random else ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"{metric} against {key}{_failed_note(table)}", fontsize=10)
    return _save(fig, out, f"sweep_{metric}_vs_{key}", fmt)


def plot_heatmap(table, ok, grid, metric, out, fmt) -> Path:
    rows_key, cols_key = grid
    row_labels = list(dict.fromkeys(table[rows_key].astype(str)))
    col_labels = list(dict.fromkeys(table[cols_key].astype(str)))
    methods = list(dict.fromkeys(table["method"]))
    fig, axes = plt.subplots(1, len(methods), figsize=(4.8 * len(methods), 4.0), squeeze=False)
    for ax, method in zip(axes[0], methods):
        sub = ok[ok["method"] == method]
        grid_values = np.full((len(row_labels), len(col_labels)), np.nan)
        means = sub.groupby([sub[rows_key].astype(str), sub[cols_key].astype(str)])[metric].mean()
        for (r, c), v in means.items():
            grid_values[row_labels.index(r), col_labels.index(c)] = v
        image = ax.imshow(grid_values, origin="lower", aspect="auto", cmap="viridis")
        for (i, j), v in np.ndenumerate(grid_values):
            ax.text(j, i, "failed" if np.isnan(v) else f"{v:.4g}", ha="center", va="center", fontsize=7,
                    color="w" if not np.isnan(v) else "r")  # fmt: skip
        ax.set_xticks(range(len(col_labels)), [compact_label(v) for v in col_labels], fontsize=7, rotation=20)
        ax.set_yticks(range(len(row_labels)), [compact_label(v) for v in row_labels], fontsize=7)
        ax.set_xlabel(cols_key)
        ax.set_ylabel(rows_key)
        ax.set_title(_style(method)[1])
        fig.colorbar(image, ax=ax, label=metric)
    fig.suptitle(f"{metric}{_failed_note(table)}", fontsize=10)
    fig.tight_layout()
    return _save(fig, out, f"sweep_{metric}_heatmap", fmt)


def plot_distribution(table, ok, grid, metric, out, fmt) -> Path:
    fig, (hist, box) = plt.subplots(1, 2, figsize=(11, 4.2))
    groups, labels, colors = [], [], []
    every = ok[metric].to_numpy(dtype=float)
    bins = np.histogram_bin_edges(every, bins=min(30, max(5, len(every) // 4))) if len(every) else 10
    for method, group in ok.groupby("method", sort=False):
        style, label = _style(method)
        values = group[metric].to_numpy(dtype=float)
        hist.hist(values, bins=bins, alpha=0.5, label=f"{label} (n={len(values)})", color=style.get("color"))
        combos = group.groupby([group[k].astype(str) for k in grid], sort=False) if grid else [((), group)]
        for combo, sub in combos:
            combo = combo if isinstance(combo, tuple) else (combo,)
            groups.append(sub[metric].to_numpy(dtype=float))
            labels.append(label + "".join(f"\n{k.rsplit('.', 1)[-1]}={compact_label(v)}" for k, v in zip(grid, combo)))
            colors.append(style.get("color", "tab:blue"))
    hist.set_xlabel(metric)
    hist.set_ylabel("cells")
    hist.legend(fontsize=8)
    hist.grid(alpha=0.3)
    parts = box.boxplot(groups, patch_artist=True)
    for patch, color in zip(parts["boxes"], colors):
        patch.set_facecolor(color)
        patch.set_alpha(0.4)
    crowded = len(labels) > 3
    box.set_xticks(range(1, len(labels) + 1), labels, fontsize=7, rotation=30 if crowded else 0,
                   ha="right" if crowded else "center")  # fmt: skip
    box.set_ylabel(metric)
    box.grid(alpha=0.3, axis="y")
    fig.suptitle(f"Monte Carlo distribution of {metric}{_failed_note(table)}", fontsize=10)
    fig.tight_layout()
    return _save(fig, out, f"sweep_{metric}_distribution", fmt)


def _entries(series: pd.Series) -> np.ndarray | None:
    """The drawn values of a Monte Carlo key as a (rows, entries) array (None when not numeric)."""
    try:
        rows = [json.loads(v) if isinstance(v, str) else v for v in series]
        arr = np.array([np.atleast_1d(np.asarray(r, dtype=float)) for r in rows])
    except (TypeError, ValueError):
        return None
    return arr if arr.ndim == 2 else None


def plot_against_draws(table, ok, key, metric, out, fmt) -> Path | None:
    """The metric against each drawn entry of a Monte Carlo key (entries that vary), one colour per method."""
    values = _entries(ok[key])
    if values is None or not len(values):
        return None
    varying = [j for j in range(values.shape[1]) if np.ptp(values[:, j]) > 0]
    if not varying:
        return None
    cols = min(3, len(varying))
    rows = int(np.ceil(len(varying) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False, sharey=True)
    methods = ok["method"].to_numpy()
    y = ok[metric].to_numpy(dtype=float)
    for ax, j in zip(axes.flat, varying):
        for method in dict.fromkeys(methods):
            style, label = _style(method)
            mask = methods == method
            ax.scatter(values[mask, j], y[mask], s=14, color=style.get("color"), label=label, alpha=0.8)
        ax.set_xlabel(f"{key}[{j}]" if values.shape[1] > 1 else key, fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(varying):]:
        ax.set_axis_off()
    for r in range(rows):
        axes[r, 0].set_ylabel(metric)
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"{metric} against the drawn values of {key}{_failed_note(table)}", fontsize=10)
    fig.tight_layout()
    return _save(fig, out, f"sweep_{metric}_vs_{key}_draws", fmt)


def plot_method_difference(table, grid, metric, out, fmt) -> Path | None:
    from vmcdp_cli.store.sweep_tables import methods_side_by_side

    methods = list(dict.fromkeys(table["method"]))
    if len(methods) < 2 or not grid:
        return None
    wide = methods_side_by_side(table, metric)
    varying = [k for k in grid if wide[k].astype(str).nunique() > 1] or list(grid)
    labels = [", ".join(f"{k}={compact_label(r[k])}" for k in varying) for _, r in wide.iterrows()]
    later = methods[1:]
    height = 0.8 / len(later)
    fig, ax = plt.subplots(figsize=(9.0, 1.2 + 0.32 * len(wide) * max(1, len(later) * 0.6)))
    y = np.arange(len(wide), dtype=float)
    for j, m in enumerate(later):
        style, label = _style(m)
        values = 100.0 * wide[f"relative_difference[{m}]"].to_numpy(dtype=float)
        ax.barh(y + (j - (len(later) - 1) / 2) * height, np.nan_to_num(values), height=height,
                color=style.get("color"), label=f"{label} vs {_style(methods[0])[1]}")  # fmt: skip
        for yi, v in zip(y + (j - (len(later) - 1) / 2) * height, values):
            ax.annotate("not complete" if not np.isfinite(v) else f"{v:+.2f} %", (0, yi), xytext=(4, 0),
                        textcoords="offset points", va="center", fontsize=7)  # fmt: skip
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
    ax.axvline(0.0, color="black", lw=0.8)
    ax.set_xlabel(f"relative difference of {metric} to {_style(methods[0])[1]}, %")
    ax.grid(alpha=0.3, axis="x")
    ax.legend(fontsize=8, loc="best")
    ax.set_title(f"{metric}: methods compared cell by cell{_failed_note(table)}", fontsize=10)
    return _save(fig, out, f"sweep_{metric}_method_difference", fmt)


def plot_sweep(run_dir: str | Path, fmt: str = "png", metric: str | None = None) -> list[Path]:
    """Write the figures of a sweep directory into ``run_dir/plots``."""
    run_dir = Path(run_dir)
    path = run_dir / "sweep.csv"
    try:
        table = pd.read_csv(path)
    except (OSError, pd.errors.EmptyDataError, pd.errors.ParserError) as exc:
        raise ConfigError.single(str(path), f"cannot be read: {exc}") from None
    if table.empty or not {"method", "status"} <= set(table.columns):
        raise ConfigError.single(str(path), "has no rows, or no method and status columns")
    metric = metric or "performance_index"
    grid, random = _roles(run_dir, table)
    keys = set(_FIXED) | set(grid) | set(random)
    numeric = [c for c in table.columns if c not in keys and _numeric(table[c]) is not None]
    if metric not in table.columns or metric in keys:
        raise ConfigError.single(
            "--metric", f"{metric!r} is not a summary column of sweep.csv; choose from {', '.join(numeric)}"
        )
    ok = table[table["status"] == "complete"].copy()
    ok[metric] = pd.to_numeric(ok[metric], errors="coerce")
    ok = ok[np.isfinite(ok[metric].to_numpy(dtype=float))]
    out = run_dir / "plots"
    out.mkdir(exist_ok=True)
    written = [plot_against_key(table, ok, key, grid, random, metric, out, fmt) for key in grid]
    if len(grid) == 2:
        written.append(plot_heatmap(table, ok, grid, metric, out, fmt))
    if not random:
        path = plot_method_difference(table, grid, metric, out, fmt)
        if path is not None:
            written.append(path)
    if random:
        written.append(plot_distribution(table, ok, grid, metric, out, fmt))
        for key in random:
            path = plot_against_draws(table, ok, key, metric, out, fmt)
            if path is not None:
                written.append(path)
    return written
