"""Figures from result files only: ``trajectory.csv``, ``config.yaml``, ``manifest.json`` and ``table.csv``.

Nothing is recomputed and no scenario is built: ``config.yaml`` is read as data (the command, the
initial state, the state bounds, the obstacles, the time step) and what only the built scenario
knows (names, control box, planning and angle coordinates, the reference point) comes from the
facts the run wrote into ``manifest.json`` (:mod:`vmcdp_cli.plots.problem_facts`). Line styles follow the paper: ID-VI solid, ID-VMC-VI
dashed, VI dotted, commands dash-dotted; the baselines outside the paper: LQR dash-dot-dot (red),
NMPC long dashes (purple).

Figures, in ``DIR/plots/``:

* systems without obstacles (Example 1): ``fig1_states`` (every state with its command drawn as a
  step over the whole run, its ``state_bounds`` in red and a rising-phase panel beside it),
  ``fig2_controls``, ``fig3_param_error``, and ``fig4_path`` when the system has an x-y plane
  (states named ``x`` and ``y``, or two planning coordinates);
* systems with obstacles (Example 2): ``fig4_path``, ``fig5_heading`` (skid-steer), ``fig6_controls``,
  ``fig7_bias_error``;
* the estimation-error figure only for a system with uncertain parameters; controls are drawn as
  held over each step (zero-order hold);
* compare folders: ``table_bars`` (CPU time per step and memory, vmcdp beside the paper);
* a gymnasium plant (issue 27): the figures above of each method's first episode, and
  ``episodes_states``, ``episodes_controls`` and ``episodes_returns`` (:mod:`vmcdp_cli.plots.episodes`).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from vmcdp_cli.errors import ConfigError  # noqa: E402
from vmcdp_cli.plots.lines import held, save_figure as _save, wrapped_angle_line  # noqa: E402,F401
from vmcdp_cli.methods import METHOD_NAMES  # noqa: E402
from vmcdp_cli.plots.problem_facts import ProblemFacts, has_problem_facts, read_problem_facts  # noqa: E402

#: Line styles, labels and order from the registry (vmcdp_cli.methods).
from vmcdp_cli.plots.style import COMMAND_STYLE, METHOD_LABEL, METHOD_ORDER, METHOD_STYLE  # noqa: E402,F401


def _load(run_dir: Path) -> tuple[pd.DataFrame, dict, ProblemFacts]:
    """trajectory.csv, config.yaml and the manifest's problem facts of a result directory, each checked.

    Every refusal is a :class:`ConfigError` naming the file (exit 2). The config must pass the schema
    (it is read as data, nothing is built); the manifest's facts (the run wrote them) must be of the
    config's system; the trajectory must have the state, command, control and estimation-error
    columns those facts imply, and no more. Only a directory without the facts (an older vmcdp's)
    has its scenario built, once (:func:`legacy_facts`). A last line cut off mid-write is dropped
    with a warning; rows with an empty method, step or time, or a method vmcdp does not know, are
    refused.
    """
    import warnings

    from pydantic import ValidationError

    from vmcdp_cli.errors import ConfigWarning
    from vmcdp_cli.spec.load import schema_problems
    from vmcdp_cli.spec.schema import ConfigSpec
    from vmcdp_cli.spec.inputs import read_csv_file, read_yaml_file, require_finite, require_numeric
    from vmcdp_cli.store.outdir import check_result_manifest

    traj = run_dir / "trajectory.csv"
    cfg = run_dir / "config.yaml"
    if not traj.exists():
        raise ConfigError.single(str(run_dir), "holds no trajectory.csv (is it a run or compare directory?)")
    if not cfg.exists():
        raise ConfigError.single(str(run_dir), "holds no config.yaml")
    manifest = check_result_manifest(run_dir, str(run_dir), None, required=False)  # a failed run is drawn, a running one not
    config = read_yaml_file(cfg)
    if not isinstance(config, dict):
        raise ConfigError.single(str(cfg), "is not a vmcdp config (not a mapping)")
    try:
        ConfigSpec.model_validate(config)  # the schema only: the fields drawn below have their shapes
    except ValidationError as exc:
        raise ConfigError([(f"{cfg}: {p}" if p else str(cfg), m) for p, m in schema_problems(exc)]) from None
    if has_problem_facts(manifest):
        facts = read_problem_facts(manifest, run_dir / "manifest.json")
        _check_same_run(config, facts, cfg)
    data = read_csv_file(traj, ["method", "step", "t"], numeric=["step", "t"])
    if data.attrs.get("dropped_partial_line"):
        warnings.warn(f"{traj}: the last line is incomplete (the run was cut off); it is ignored", ConfigWarning)
    if data.empty:
        raise ConfigError.single(str(traj), "has no rows")
    bad = data[["method", "step", "t"]].isna().any(axis=1)
    if bad.any():
        raise ConfigError.single(str(traj), f"line {int(bad.to_numpy().argmax()) + 2} has an empty method, step or t")
    unknown = sorted(set(data["method"].astype(str)) - set(METHOD_NAMES))
    if unknown:
        raise ConfigError.single(str(traj), f"holds rows of unknown method {unknown[0]!r}")
    if not has_problem_facts(manifest):
        facts = legacy_facts(config, cfg, list(dict.fromkeys(data["method"].astype(str))))
    drawn = facts.columns()
    missing = [c for c in drawn if c not in data.columns]
    if missing:
        raise ConfigError.single(
            str(traj), f"lacks the column(s) {', '.join(missing[:6])} that {cfg.name} and manifest.json imply; "
            "the two files come from different runs"
        )  # fmt: skip
    require_numeric(data, drawn, str(traj))
    require_finite(data, ["step", "t", *drawn], str(traj))  # vmcdp never writes a non-finite one
    extra = [c for c in facts.beyond_columns() if c in data.columns]
    if extra:
        raise ConfigError.single(
            str(traj), f"has the column {extra[0]}, more than {cfg.name} and manifest.json imply; the files come from different runs"
        )
    return data, config, facts


def legacy_facts(config: dict, cfg: Path, methods: list[str]) -> ProblemFacts:
    """The facts of a directory whose manifest lacks them (written by a vmcdp before issue 25, or by hand).

    The one case where plot builds the scenario: once, from ``config.yaml`` with the cross-field
    checks for the ``methods`` of the trajectory, warning that it does (run again to plot without).
    """
    import warnings

    from vmcdp_cli.errors import ConfigWarning
    from vmcdp_cli.plots.problem_facts import MANIFEST_KEY, problem_facts
    from vmcdp_cli.spec.build import build_scenario
    from vmcdp_cli.spec.load import parse_config

    warnings.warn(f"{cfg.parent / 'manifest.json'} holds no facts of the problem (a run of an older vmcdp): the "
                  "scenario is built once from config.yaml to draw it; run it again to plot without", ConfigWarning)
    try:
        scenario = build_scenario(parse_config(config, methods=methods))
    except ConfigError as exc:
        raise ConfigError([(f"{cfg}: {p}" if p else str(cfg), m) for p, m in exc.problems]) from None
    return read_problem_facts({MANIFEST_KEY: problem_facts(scenario)}, cfg.parent / "manifest.json")


def _check_same_run(config: dict, facts: ProblemFacts, cfg: Path) -> None:
    """Refuse a config.yaml that is not of the system the manifest's facts describe (files of two runs)."""
    kind = config["system"]["kind"]
    if kind != facts.kind:
        raise ConfigError.single(
            f"{cfg}: system.kind", f"is {kind!r} but manifest.json describes a {facts.kind!r} system; the two files "
            "come from different runs"
        )  # fmt: skip
    sizes = [("simulation.initial_state", len(config["simulation"]["initial_state"]), facts.n)]
    sizes += [(f"command.steps.{i}.value", len(step["value"]), len(facts.plan_dims))
              for i, step in enumerate(config["command"]["steps"])]  # fmt: skip
    for field, have, want in sizes:
        if have != want:
            raise ConfigError.single(
                f"{cfg}: {field}", f"has {have} values but manifest.json describes {want}; the two files come from "
                "different runs"
            )  # fmt: skip


def _units(kind: str) -> tuple[str, str, str]:
    return {
        "uav_rates": ("rad/s", "N m", "kg m$^2$"),
        "skid_steer": ("", "", "deg/s"),
    }.get(kind, ("", "", ""))


def _methods(data: pd.DataFrame) -> list[str]:
    order = list(METHOD_ORDER)
    present = list(dict.fromkeys(data["method"]))
    return [m for m in order if m in present] + [m for m in present if m not in order]


def _dt(data: pd.DataFrame, config: dict) -> float:
    try:
        return float(config["simulation"]["dt"])
    except (KeyError, TypeError, ValueError):
        t = np.unique(data["t"].to_numpy(dtype=float))
        return float(np.median(np.diff(t))) if len(t) > 1 else 1.0


def command_steps(config: dict, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """The piecewise-constant command over ``[0, t_end]``: times ``(J + 1,)`` and values ``(J + 1, k)``.

    Each command step holds from its time until the next; the last holds to ``t_end``.
    """
    steps = sorted(config["command"]["steps"], key=lambda s: float(s.get("t", 0.0)))
    times = [float(s.get("t", 0.0)) for s in steps if float(s.get("t", 0.0)) <= t_end]
    values = [list(map(float, s["value"])) for s in steps if float(s.get("t", 0.0)) <= t_end]
    if not times:
        times, values = [0.0], [list(map(float, steps[0]["value"]))]
    times = [min(times[0], 0.0)] + times[1:]
    return np.array(times + [t_end]), np.array(values + [values[-1]])


def state_bounds(config: dict) -> dict[int, tuple[float, float]]:
    """State index -> (lower, upper) of ``constraints.state_bounds``."""
    sb = (config.get("constraints") or {}).get("state_bounds")
    if not sb:
        return {}
    return {int(d): (float(lo), float(hi)) for d, lo, hi in zip(sb["dims"], sb["lower"], sb["upper"])}


def _draw_bounds(ax, bounds: tuple[float, float] | None, scale: float = 1.0) -> None:
    if bounds is None:
        return
    for limit in bounds:
        if np.isfinite(limit):
            ax.axhline(limit * scale, color="red", linewidth=0.8, linestyle=(0, (4, 2)))


def plot_states(data, config, facts: ProblemFacts, out, fmt) -> Path:
    """Each state against time with its command (a step) and its bounds; a rising-phase panel beside it."""
    states = list(facts.state_names)
    plan = list(facts.plan_dims)
    unit = _units(facts.kind)[0]
    methods = _methods(data)
    t_max = float(data["t"].max())
    dt = _dt(data, config)
    t_end = t_max + dt
    cmd_t, cmd_v = command_steps(config, t_end)
    bounds = state_bounds(config)
    window = min(1.5, 0.2 * t_end)
    zoom = t_end > 2 * window
    n = len(states)
    fig, axes = plt.subplots(
        n, 2 if zoom else 1, figsize=(10 if zoom else 8, 2.4 * n), squeeze=False, sharex="col",
        gridspec_kw={"width_ratios": [3, 1]} if zoom else None,
    )  # fmt: skip
    for i in range(n):
        panels = [(axes[i, 0], t_end)] + ([(axes[i, 1], window)] if zoom else [])
        for ax, until in panels:
            if i in plan:
                ax.plot(cmd_t, cmd_v[:, plan.index(i)], drawstyle="steps-post", label="command", **COMMAND_STYLE)
            for m in methods:
                g = data[(data["method"] == m) & (data["t"] <= until + 1e-9)]
                t_line, y_line = g["t"].to_numpy(float), g[f"x{i}"].to_numpy(float)
                if i in facts.angle_dims:  # wrapped, in the branch nearest the command (issue 24)
                    near = g[f"xd{plan.index(i)}"].to_numpy(float) if i in plan else None
                    t_line, y_line = wrapped_angle_line(t_line, y_line, near)
                ax.plot(t_line, y_line, label=METHOD_LABEL.get(m, m), **METHOD_STYLE.get(m, {}))
            _draw_bounds(ax, bounds.get(i))
            ax.set_xlim(0.0, until)
            ax.grid(alpha=0.3)
        axes[i, 0].set_ylabel(f"{states[i]} ({unit})" if unit else states[i])
    if zoom:
        axes[0, 1].set_title(f"rising phase (first {window:.3g} s)", fontsize=8)
        axes[-1, 1].set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8, loc="best")
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle("State responses to the commands" + (" (bounds red)" if bounds else ""))
    fig.tight_layout()
    return _save(fig, out, "fig1_states", fmt)


def plot_controls(data, config, facts: ProblemFacts, out, fmt, name="fig2_controls") -> Path:
    """Each control against time, held over its step, with the control box."""
    controls, lo, hi = list(facts.control_names), facts.u_lower, facts.u_upper
    kind = facts.kind
    scale = [1.0] * len(controls)
    labels = list(controls)
    if kind == "skid_steer":
        scale = [1.0, 180.0 / np.pi]
        labels = ["V (m/s)", "omega (deg/s)"]
    elif _units(kind)[1]:
        labels = [f"{c} ({_units(kind)[1]})" for c in controls]
    m_count = len(controls)
    fig, axes = plt.subplots(m_count, 1, figsize=(8, 2.2 * m_count), sharex=True, squeeze=False)
    dt = _dt(data, config)
    for j in range(m_count):
        ax = axes[j, 0]
        for m in _methods(data):
            g = data[data["method"] == m]
            t, u = held(g["t"].to_numpy(), g[f"u{j}"].to_numpy() * scale[j], dt)
            ax.plot(t, u, drawstyle="steps-post", label=METHOD_LABEL.get(m, m), **METHOD_STYLE.get(m, {}))
        for limit in (lo[j], hi[j]):
            ax.axhline(limit * scale[j], color="red", linewidth=0.8, linestyle=(0, (4, 2)))
        ax.set_ylabel(labels[j])
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("time (s)")
    fig.suptitle("Controls (held over each step) with their limits (red)")
    return _save(fig, out, name, fmt)


def plot_param_error(data, config, facts: ProblemFacts, out, fmt, name="fig3_param_error") -> Path:
    """The estimation error of each uncertain parameter against time."""
    params = list(facts.param_names)
    kind = facts.kind
    unit = _units(kind)[2]
    scale = 180.0 / np.pi if kind == "skid_steer" else 1.0
    p = len(params)
    if p == 0:
        raise ValueError("a system without uncertain parameters has no estimation-error figure")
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


def planar_axes(facts: ProblemFacts) -> tuple[int, int] | None:
    """The state indices of an x-y plane, when the system has one.

    States named ``x`` and ``y`` (any case) give the plane; otherwise a system that plans
    over exactly two of its coordinates (Example 2's position) uses those. A two-state
    system planned over both (a position and a velocity, say) has no plane.
    """
    names = [str(n).lower() for n in facts.state_names]
    if "x" in names and "y" in names:
        return names.index("x"), names.index("y")
    if len(facts.plan_dims) == 2 and facts.n > 2:
        return int(facts.plan_dims[0]), int(facts.plan_dims[1])
    return None


def plot_path(data, config, facts: ProblemFacts, out, fmt) -> Path:
    """The x-y path of each method with the obstacles, the state bounds, start, target and reference."""
    i, j = planar_axes(facts) or (0, 1)
    plan = list(facts.plan_dims)
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    for k, ob in enumerate((config.get("constraints") or {}).get("obstacles", []) or []):
        circle = plt.Circle(ob["center"], ob["radius"], color="0.6", alpha=0.5)
        ax.add_patch(circle)
        ax.annotate(ob.get("name") or f"O{k + 1}", ob["center"], ha="center", va="center")
    bounds = state_bounds(config)
    if i in bounds or j in bounds:
        (x0, x1), (y0, y1) = bounds.get(i, (-np.inf, np.inf)), bounds.get(j, (-np.inf, np.inf))
        for v in (x0, x1):
            if np.isfinite(v):
                ax.axvline(v, color="red", linewidth=0.8, linestyle=(0, (4, 2)))
        for v in (y0, y1):
            if np.isfinite(v):
                ax.axhline(v, color="red", linewidth=0.8, linestyle=(0, (4, 2)))
    for m in _methods(data):
        g = data[data["method"] == m]
        ax.plot(g[f"x{i}"], g[f"x{j}"], label=METHOD_LABEL.get(m, m), **METHOD_STYLE.get(m, {}))
    start = config["simulation"]["initial_state"]
    ax.plot(start[i], start[j], "ks", label="start")
    if i in plan and j in plan:
        for n_step, step in enumerate(config["command"]["steps"]):
            value = step["value"]
            ax.plot(value[plan.index(i)], value[plan.index(j)], "r*", markersize=12,
                    label="target" if n_step == 0 else None)  # fmt: skip
    ref = facts.reference_point
    if ref is not None and i in plan and j in plan:
        target = config["command"]["steps"][-1]["value"]
        r = (ref[plan.index(i)], ref[plan.index(j)])
        t = (target[plan.index(i)], target[plan.index(j)])
        ax.plot(*r, "b^", label=f"reference ({r[0]:.3f}, {r[1]:.3f})")
        ax.plot([r[0], t[0]], [r[1], t[1]], color="b", linewidth=0.6, linestyle=":")
    names = list(facts.state_names)
    ax.set_aspect("equal")
    ax.set_xlabel(f"{names[i]} (m)" if facts.kind == "skid_steer" else names[i])
    ax.set_ylabel(f"{names[j]} (m)" if facts.kind == "skid_steer" else names[j])
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    has_obstacles = bool((config.get("constraints") or {}).get("obstacles"))
    ax.set_title("Paths with the obstacles to scale" if has_obstacles else "Paths in the plane")
    return _save(fig, out, "fig4_path", fmt)


def plot_heading(data, out, fmt) -> Path:
    """The heading (state 2 of the skid-steer vehicle) in degrees against time."""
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


def bar_sources(table: pd.DataFrame) -> tuple[tuple[float, str, str], ...]:
    """(offset, source, colour) of the bars of ``table_bars``: the paper's only when the table holds its values."""
    if bool((table["source"] == "paper").any()):
        return ((-0.2, "vmcdp", "tab:blue"), (0.2, "paper", "0.6"))
    return ((0.0, "vmcdp", "tab:blue"),)


def plot_table_bars(table: pd.DataFrame, out: Path, fmt: str) -> Path:
    """Log-scale bars of CPU time per step and of memory per method, vmcdp beside the paper.

    A table without the paper's values (a config without ``paper_reference``) gets vmcdp's bars alone.
    """
    bars = bar_sources(table)
    with_paper = len(bars) > 1
    width = 0.4 if with_paper else 0.6
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, metric, label in (
        (axes[0], "cpu_time_per_step", "CPU time per step (s)"),
        (axes[1], "memory_table", "memory (bytes)"),
    ):
        sub = table[table["metric"] == metric]
        methods = [m for m in METHOD_ORDER if m in set(sub["method"])]
        x = np.arange(len(methods))
        for off, source, color in bars:
            vals = [sub[(sub["method"] == m) & (sub["source"] == source)]["value"] for m in methods]
            vals = [float(v.iloc[0]) if len(v) else np.nan for v in vals]
            ax.bar(x + off, vals, width=width, color=color, label=source)
        if metric == "memory_table":
            peak = table[(table["metric"] == "memory_peak") & (table["source"] == "vmcdp")]
            vals = [peak[peak["method"] == m]["value"] for m in methods]
            ax.scatter(x + bars[0][0], [float(v.iloc[0]) if len(v) else np.nan for v in vals], color="k", marker="_",
                       s=400, label="vmcdp measured peak", zorder=3)  # fmt: skip
        ax.set_xticks(x, [METHOD_LABEL.get(m, m) for m in methods])
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle("vmcdp against the paper" if with_paper else "vmcdp: CPU time per step and memory")
    fig.tight_layout()
    return _save(fig, out, "table_bars", fmt)


def plot_directory(run_dir: str | Path, fmt: str = "png", metric: str | None = None,
                   episodes: int | None = None) -> list[Path]:  # fmt: skip
    """Write every figure that applies to ``run_dir`` into ``run_dir/plots``.

    A sweep directory (one holding ``sweep.csv``) gets the figures of
    :mod:`vmcdp_cli.plots.sweep`, of ``metric`` (default the performance index). A directory of a
    gymnasium plant (its trajectory has an ``episode`` column) gets each method's first episode in the
    time figures and the figures of :mod:`vmcdp_cli.plots.episodes` (the first ``episodes`` episodes per
    method, default :data:`vmcdp_cli.plots.episodes.DEFAULT_EPISODES`, and the histogram of returns).
    """
    if fmt not in ("png", "pdf", "svg"):
        raise ConfigError.single("--format", "must be png, pdf or svg")
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ConfigError.single(str(run_dir), "is not a directory")
    if (run_dir / "sweep.csv").is_file():
        from vmcdp_cli.plots.sweep import plot_sweep

        return plot_sweep(run_dir, fmt, metric)
    if metric is not None:
        raise ConfigError.single("--metric", "applies to sweep directories (with a sweep.csv) only")
    if episodes is not None and episodes < 1:
        raise ConfigError.single("--episodes", f"must be at least 1, got {episodes}")
    from vmcdp_cli.plots.episodes import DEFAULT_EPISODES, check_episode_columns, has_episodes, plot_episodes

    every, config, facts = _load(run_dir)
    plant = has_episodes(every)
    if episodes is not None and not plant:
        raise ConfigError.single("--episodes", "applies to runs on a gymnasium plant only (a trajectory with episodes)")
    data = every
    if plant:  # the time figures draw each method's first episode (its episodes would be joined into one line)
        check_episode_columns(every, str(run_dir / "trajectory.csv"))
        data = every[every["episode"] == every.groupby("method")["episode"].transform("min")]
    table_path = run_dir / "table.csv"
    table = None
    if table_path.exists():
        from vmcdp_cli.spec.inputs import read_csv_file

        table = read_csv_file(table_path, ["method", "metric", "source", "value"], numeric=["value"])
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
    has_params = facts.p > 0
    if (config.get("constraints") or {}).get("obstacles"):
        written.append(plot_path(data, config, facts, out, fmt))
        if facts.kind == "skid_steer":
            written.append(plot_heading(data, out, fmt))
        written.append(plot_controls(data, config, facts, out, fmt, name="fig6_controls"))
        if has_params:
            written.append(plot_param_error(data, config, facts, out, fmt, name="fig7_bias_error"))
    else:
        written.append(plot_states(data, config, facts, out, fmt))
        if planar_axes(facts) is not None:
            written.append(plot_path(data, config, facts, out, fmt))
        written.append(plot_controls(data, config, facts, out, fmt))
        if has_params:
            written.append(plot_param_error(data, config, facts, out, fmt))
    if plant:
        written += plot_episodes(run_dir, every, config, facts, out, fmt, episodes or DEFAULT_EPISODES, _dt(data, config))
    if table is not None:
        written.append(plot_table_bars(table, out, fmt))
    return written
