"""compare, plot and bench on tiny configs: files exist, the table has its rows, PNGs are non-empty."""

import csv
import shutil

import pandas as pd
from typer.testing import CliRunner

from vmcdp_cli.cli import app

from .conftest import CONFIGS, coarse_uav, load_yaml

runner = CliRunner()


def _tiny_uav(write_config, tmp_path):
    data = coarse_uav(nodes=5, action_nodes=5, horizon=0.4, methods=["vi", "id-vi", "id-vmc-vi"])
    cfg = write_config(data, "uav_tiny.yaml")
    shutil.copy(CONFIGS / "paper_tables.yaml", tmp_path / "paper_tables.yaml")
    return cfg


def _is_png(path):
    data = path.read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 2000


def test_compare_writes_the_paper_table_and_reuses_runs(write_config, tmp_path):
    cfg = _tiny_uav(write_config, tmp_path)
    vi_run = tmp_path / "vi_run"
    assert runner.invoke(app, ["run", str(cfg), "-m", "vi", "--out", str(vi_run)]).exit_code == 0
    out = tmp_path / "cmp"
    result = runner.invoke(app, ["compare", str(cfg), "--out", str(out), "--from", str(vi_run)])
    assert result.exit_code == 0, result.output
    for name in ("table.csv", "table.md", "trajectory.csv", "summary.csv", "config.yaml", "manifest.json"):
        assert (out / name).is_file(), name
    table = pd.read_csv(out / "table.csv")
    for metric in ("cpu_time_per_step", "memory_table", "memory_peak", "performance_index", "time_ratio_to_id-vmc-vi"):
        assert metric in set(table["metric"]), metric
    assert set(table["method"]) == {"vi", "id-vi", "id-vmc-vi"}
    paper = table[table["source"] == "paper"]
    assert float(paper[(paper["method"] == "vi") & (paper["metric"] == "cpu_time_per_step")]["value"].iloc[0]) == 23.8
    md = (out / "table.md").read_text()
    for row in ("Average CPU time per step", "Memory (tables", "Memory (measured peak", "Performance index"):
        assert row in md
    assert "354GB" in md and f"from `{vi_run}`" in md
    with (out / "trajectory.csv").open() as fh:
        methods = {r["method"] for r in csv.DictReader(fh)}
    assert methods == {"vi", "id-vi", "id-vmc-vi"}

    result = runner.invoke(app, ["plot", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("fig1_states", "fig2_controls", "fig3_param_error", "table_bars"):
        assert _is_png(out / "plots" / f"{name}.png"), name


def test_plot_example_2_figures(write_config, tmp_path):
    data = load_yaml("skid_steer.yaml")
    data["grid"]["nodes"] = 25
    data["pcp"]["nodes"] = 25
    data["simulation"]["horizon"] = 1.0
    cfg = write_config(data)
    run = tmp_path / "run"
    assert runner.invoke(app, ["run", str(cfg), "--out", str(run)]).exit_code == 0
    result = runner.invoke(app, ["plot", str(run), "--format", "png"])
    assert result.exit_code == 0, result.output
    for name in ("fig4_path", "fig5_heading", "fig6_controls", "fig7_bias_error"):
        assert _is_png(run / "plots" / f"{name}.png"), name


def test_plot_refuses_a_directory_without_results(tmp_path):
    result = runner.invoke(app, ["plot", str(tmp_path)])
    assert result.exit_code == 2
    assert "trajectory.csv" in result.output


def test_bench_writes_bench_csv(write_config, tmp_path):
    cfg = write_config(coarse_uav(nodes=5, action_nodes=5, methods=["id-vmc-vi"]))
    out = tmp_path / "bench"
    result = runner.invoke(app, ["bench", str(cfg), "--steps", "4", "--repeat", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    rows = pd.read_csv(out / "bench.csv")
    assert list(rows["method"]) == ["id-vmc-vi"]
    assert rows["timed_steps"].iloc[0] == 6  # 2 repeats x (4 - 1 warm-up)
    for col in ("plan_s_min", "plan_s_median", "plan_s_p95", "plan_s_max", "realtime_factor", "threads"):
        assert col in rows.columns
    r = rows.iloc[0]
    assert r["plan_s_min"] <= r["plan_s_median"] <= r["plan_s_p95"] <= r["plan_s_max"]


def test_scaling_study_writes_csv_and_figure(write_config, tmp_path, monkeypatch):
    import vmcdp_cli.bench as bench

    monkeypatch.setitem(bench.SCALING_NODES, "id-vmc-vi", [11, 21, 41])
    cfg = write_config(coarse_uav(nodes=5, action_nodes=5, methods=["id-vmc-vi"]))
    out = tmp_path / "scaling"
    result = runner.invoke(app, ["bench", str(cfg), "--scaling", "--steps", "3", "--out", str(out)])
    assert result.exit_code == 0, result.output
    rows = pd.read_csv(out / "scaling.csv")
    assert list(rows["nodes_per_axis"]) == [11, 21, 41]
    assert (rows["table_bytes"].diff().dropna() > 0).all()  # memory grows with D
    assert _is_png(out / "scaling.png")
    assert "time_slope" in pd.read_csv(out / "slopes.csv").columns
