"""Figures from result files only: ``trajectory.csv``, ``config.yaml`` and (for compare folders) ``table.csv``.

Nothing is recomputed: the config is read only for names, limits, obstacles
and the reference point. Line styles follow the paper: ID-VI solid, ID-VMC-VI
dashed, VI dotted, commands dash-dotted; the baselines outside the paper: LQR dash-dot-dot (red),
NMPC long dashes (purple).

Figures, in ``DIR/plots/``:

* systems without obstacles (Example 1): ``fig1_states``, ``fig2_controls``, ``fig3_param_error``;
* systems with obstacles (Example 2): ``fig4_path``, ``fig5_heading``, ``fig6_controls``,
  ``fig7_bias_error``;
* compare folders: ``table_bars`` (CPU time per step and memory, vmcdp beside the paper).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .errors import ConfigError  # noqa: E402

METHOD_STYLE = {
    "id-vi": {"linestyle": "-", "color": "tab:blue"},
    "id-vmc-vi": {"linestyle": "--", "color": "tab:orange"},
    "vi": {"linestyle": ":", "color": "tab:green"},
    "lqr": {"linestyle": (0, (3, 1, 1, 1)), "color": "tab:red"},
    "nmpc": {"linestyle": (0, (6, 2)), "color": "tab:purple"},
}
METHOD_LABEL = {"vi": "VI", "id-vi": "ID-VI", "id-vmc-vi": "ID-VMC-VI", "lqr": "LQR", "nmpc": "NMPC"}
METHOD_ORDER = ("vi", "id-vi", "id-vmc-vi", "lqr", "nmpc")
COMMAND_STYLE = {"linestyle": "-.", "color": "0.3", "linewidth": 1.0}


def _load(run_dir: Path) -> tuple[pd.DataFrame, dict]:
    """trajectory.csv and config.yaml of a result directory, each checked (exit 2 naming the file).

    The config must validate (for the methods in the trajectory) and the trajectory
    must have every column that config gives it; a last line cut off mid-write is
    dropped with a warning; rows with an empty method, step or time, or a method
    vmcdp does not know, are refused.
    """
    import warnings

    from .config import build_scenario, parse_config
    from .errors import ConfigWarning
    from .inputs import read_csv_file, read_yaml_file
    from .simulate import trajectory_columns
    from .solvers import METHODS

    traj = run_dir / "trajectory.csv"
    cfg = run_dir / "config.yaml"
    if not traj.exists():
        raise ConfigError.single(str(run_dir), "holds no trajectory.csv (is it a run or compare directory?)")
    if not cfg.exists():
        raise ConfigError.single(str(run_dir), "holds no config.yaml")
    config = read_yaml_file(cfg)
    if not isinstance(config, dict):
        raise ConfigError.single(str(cfg), "is not a vmcdp config (not a mapping)")
    data = read_csv_file(traj, ["method", "step", "t"])
    if data.attrs.get("dropped_partial_line"):
        warnings.warn(f"{traj}: the last line is incomplete (the run was cut off); it is ignored", ConfigWarning)
    if data.empty:
        raise ConfigError.single(str(traj), "has no rows")
    bad = data[["method", "step", "t"]].isna().any(axis=1)
    if bad.any():
        raise ConfigError.single(str(traj), f"line {int(bad.to_numpy().argmax()) + 2} has an empty method, step or t")
    unknown = sorted(set(data["method"].astype(str)) - set(METHODS))
    if unknown:
        raise ConfigError.single(str(traj), f"holds rows of unknown method {unknown[0]!r}")
    try:
        scenario = build_scenario(parse_config(config, methods=list(dict.fromkeys(data["method"]))))
    except ConfigError as exc:
        raise ConfigError([(f"{cfg}: {p}" if p else str(cfg), m) for p, m in exc.problems]) from None
    missing = [c for c in trajectory_columns(scenario) if c not in data.columns]
    if missing:
        raise ConfigError.single(
            str(traj), f"lacks the column(s) {', '.join(missing[:6])} that {cfg.name} implies; "
            "the two files come from different runs"
        )  # fmt: skip
    return data, config


def _names(config: dict) -> tuple[list[str], list[str], list[str], list[float], list[float]]:
    from .config import build_scenario, parse_config

    scenario = build_scenario(parse_config(config))
    s = scenario.problem.system
    return list(s.state_names), list(s.control_names), list(s.param_names), list(s.u_lower), list(s.u_upper)


def _units(kind: str) -> tuple[str, str, str]:
    return {
        "uav_rates": ("rad/s", "N m", "kg m$^2$"),
        "skid_steer": ("", "", "deg/s"),
    }.get(kind, ("", "", ""))


def _methods(data: pd.DataFrame) -> list[str]:
    order = list(METHOD_ORDER)
    present = list(dict.fromkeys(data["method"]))
    return [m for m in order if m in present] + [m for m in present if m not in order]


def _save(fig, out: Path, name: str, fmt: str) -> Path:
    path = out / f"{name}.{fmt}"
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_states(data, config, out, fmt) -> Path:
    states, *_ = _names(config)
    unit = _units(config["system"]["kind"])[0]
    k = sum(1 for c in data.columns if c.startswith("xd"))
    fig, axes = plt.subplots(k, 1, figsize=(8, 2.4 * k), sharex=True, squeeze=False)
    for i in range(k):
        ax = axes[i, 0]
        first = data[data["method"] == _methods(data)[0]]
        ax.plot(first["t"], first[f"xd{i}"], label="command", **COMMAND_STYLE)
        for m in _methods(data):
            g = data[data["method"] == m]
            ax.plot(g["t"], g[f"x{i}"], label=METHOD_LABEL.get(m, m), **METHOD_STYLE.get(m, {}))
        ax.set_ylabel(f"{states[i]} ({unit})" if unit else states[i])
        ax.grid(alpha=0.3)
        inset = ax.inset_axes([0.55, 0.12, 0.4, 0.5])
        t_end = min(1.5, float(data["t"].max()))
        for m in _methods(data):
            g = data[(data["method"] == m) & (data["t"] <= t_end)]
            inset.plot(g["t"], g[f"x{i}"], **METHOD_STYLE.get(m, {}))
        g = first[first["t"] <= t_end]
        inset.plot(g["t"], g[f"xd{i}"], **COMMAND_STYLE)
        inset.set_title("rising phase", fontsize=7)
        inset.tick_params(labelsize=6)
    axes[0, 0].legend(fontsize=8, loc="lower left")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle("State responses to the step commands")
    return _save(fig, out, "fig1_states", fmt)


def plot_controls(data, config, out, fmt, name="fig2_controls") -> Path:
    _, controls, _, lo, hi = _names(config)
    kind = config["system"]["kind"]
    scale = [1.0] * len(controls)
    labels = list(controls)
    if kind == "skid_steer":
        scale = [1.0, 180.0 / np.pi]
        labels = ["V (m/s)", "omega (deg/s)"]
    elif _units(kind)[1]:
        labels = [f"{c} ({_units(kind)[1]})" for c in controls]
    m_count = len(controls)
    fig, axes = plt.subplots(m_count, 1, figsize=(8, 2.2 * m_count), sharex=True, squeeze=False)
    for j in range(m_count):
        ax = axes[j, 0]
        for m in _methods(data):
            g = data[data["method"] == m]
            ax.plot(g["t"], g[f"u{j}"] * scale[j], label=METHOD_LABEL.get(m, m), **METHOD_STYLE.get(m, {}))
        for limit in (lo[j], hi[j]):
            ax.axhline(limit * scale[j], color="red", linewidth=0.8, linestyle=(0, (4, 2)))
        ax.set_ylabel(labels[j])
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle("Controls with their limits (red)")
    return _save(fig, out, name, fmt)


def plot_param_error(data, config, out, fmt, name="fig3_param_error") -> Path:
    _, _, params, _, _ = _names(config)
    kind = config["system"]["kind"]
    unit = _units(kind)[2]
    scale = 180.0 / np.pi if kind == "skid_steer" else 1.0
    p = len(params)
    if p == 0:
        fig, ax = plt.subplots(figsize=(6, 2))
        ax.text(0.5, 0.5, "no uncertain parameters", ha="center", va="center")
        ax.set_axis_off()
        return _save(fig, out, name, fmt)
    fig, axes = plt.subplots(p, 1, figsize=(8, 1.8 * p + 0.6), sharex=True, squeeze=False)
    for k in range(p):
        ax = axes[k, 0]
        for m in _methods(data):
            g = data[data["method"] == m]
            ax.plot(g["t"], g[f"theta_err{k}"] * scale, label=METHOD_LABEL.get(m, m), **METHOD_STYLE.get(m, {}))
        ax.axhline(0.0, color="0.5", linewidth=0.6)
        ax.set_ylabel(f"err {params[k]}" + (f" ({unit})" if unit else ""), fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle("Estimation error (estimate minus true value)")
    return _save(fig, out, name, fmt)


def plot_path(data, config, out, fmt) -> Path:
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    for i, ob in enumerate(config.get("constraints", {}).get("obstacles", [])):
        circle = plt.Circle(ob["center"], ob["radius"], color="0.6", alpha=0.5)
        ax.add_patch(circle)
        ax.annotate(ob.get("name") or f"O{i + 1}", ob["center"], ha="center", va="center")
    for m in _methods(data):
        g = data[data["method"] == m]
        ax.plot(g["x0"], g["x1"], label=METHOD_LABEL.get(m, m), **METHOD_STYLE.get(m, {}))
    start = config["simulation"]["initial_state"]
    target = config["command"]["steps"][-1]["value"]
    ax.plot(start[0], start[1], "ks", label="start")
    ax.plot(target[0], target[1], "r*", markersize=12, label="target")
    ref = _reference_point(config)
    if ref is not None:
        ax.plot(ref[0], ref[1], "b^", label=f"reference ({ref[0]:.3f}, {ref[1]:.3f})")
        ax.plot([ref[0], target[0]], [ref[1], target[1]], color="b", linewidth=0.6, linestyle=":")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("Paths with the obstacles to scale")
    return _save(fig, out, "fig4_path", fmt)


def _reference_point(config):
    from .config import build_scenario, parse_config

    return build_scenario(parse_config(config)).reference_point


def plot_heading(data, config, out, fmt) -> Path:
    fig, ax = plt.subplots(figsize=(8, 3))
    for m in _methods(data):
        g = data[data["method"] == m]
        ax.plot(g["t"], np.degrees(g["x2"]), label=METHOD_LABEL.get(m, m), **METHOD_STYLE.get(m, {}))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("heading (deg)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Heading angle")
    return _save(fig, out, "fig5_heading", fmt)


def plot_table_bars(table: pd.DataFrame, out: Path, fmt: str) -> Path:
    """Log-scale bars of CPU time per step and of memory per method, vmcdp beside the paper."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, metric, label in (
        (axes[0], "cpu_time_per_step", "CPU time per step (s)"),
        (axes[1], "memory_table", "memory (bytes)"),
    ):
        sub = table[table["metric"] == metric]
        methods = [m for m in METHOD_ORDER if m in set(sub["method"])]
        x = np.arange(len(methods))
        for off, source, color in ((-0.2, "vmcdp", "tab:blue"), (0.2, "paper", "0.6")):
            vals = [sub[(sub["method"] == m) & (sub["source"] == source)]["value"] for m in methods]
            vals = [float(v.iloc[0]) if len(v) else np.nan for v in vals]
            ax.bar(x + off, vals, width=0.4, color=color, label=source)
        if metric == "memory_table":
            peak = table[(table["metric"] == "memory_peak") & (table["source"] == "vmcdp")]
            vals = [peak[peak["method"] == m]["value"] for m in methods]
            ax.scatter(x - 0.2, [float(v.iloc[0]) if len(v) else np.nan for v in vals], color="k", marker="_",
                       s=400, label="vmcdp measured peak", zorder=3)  # fmt: skip
        ax.set_xticks(x, [METHOD_LABEL.get(m, m) for m in methods])
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle("vmcdp against the paper")
    fig.tight_layout()
    return _save(fig, out, "table_bars", fmt)


def plot_directory(run_dir: str | Path, fmt: str = "png") -> list[Path]:
    """Write every figure that applies to ``run_dir`` into ``run_dir/plots``."""
    if fmt not in ("png", "pdf", "svg"):
        raise ConfigError.single("--format", "must be png, pdf or svg")
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError.single(str(run_dir), "is not a directory")
    data, config = _load(run_dir)
    table_path = run_dir / "table.csv"
    table = None
    if table_path.exists():
        from .inputs import read_csv_file

        table = read_csv_file(table_path, ["method", "metric", "source", "value"])
        if table.empty:
            raise ConfigError.single(str(table_path), "has no rows")
    out = run_dir / "plots"
    if out.exists() and not out.is_dir():
        raise ConfigError.single(str(out), "exists and is not a directory; move it away to plot here")
    try:
        out.mkdir(exist_ok=True)
    except OSError as exc:
        raise ConfigError.single(str(out), f"cannot be created: {exc.strerror or exc}") from None
    written = []
    if config.get("constraints", {}).get("obstacles"):
        written.append(plot_path(data, config, out, fmt))
        if config["system"]["kind"] == "skid_steer":
            written.append(plot_heading(data, config, out, fmt))
        written.append(plot_controls(data, config, out, fmt, name="fig6_controls"))
        written.append(plot_param_error(data, config, out, fmt, name="fig7_bias_error"))
    else:
        written.append(plot_states(data, config, out, fmt))
        written.append(plot_controls(data, config, out, fmt))
        written.append(plot_param_error(data, config, out, fmt))
    if table is not None:
        written.append(plot_table_bars(table, out, fmt))
    return written
