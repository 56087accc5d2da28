"""compare, plot and bench on tiny configs: files exist, the table has its rows, PNGs are non-empty."""

import csv
import shutil

import pandas as pd
import numpy as np
import pytest
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app

from .conftest import CONFIGS, SMOKE_TARGET_TOL, coarse_uav, load_yaml

runner = CliRunner()


def _tiny_uav(write_config, tmp_path):
    data = coarse_uav(nodes=5, action_nodes=5, horizon=0.4, methods=["vi", "id-vi", "id-vmc-vi"],
                      target_tol=SMOKE_TARGET_TOL)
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
    # 1 s is far too short to arrive: the run ends not_reached (exit 1) and its directory is kept to plot
    assert runner.invoke(app, ["run", str(cfg), "--out", str(run)]).exit_code == 1
    result = runner.invoke(app, ["plot", str(run), "--format", "png"])
    assert result.exit_code == 0, result.output
    for name in ("fig4_path", "fig5_heading", "fig6_controls", "fig7_bias_error"):
        assert _is_png(run / "plots" / f"{name}.png"), name


def test_plot_refuses_a_directory_without_results(tmp_path):
    result = runner.invoke(app, ["plot", str(tmp_path)])
    assert result.exit_code == 2
    assert "trajectory.csv" in result.output


def test_bench_writes_bench_csv(write_config, tmp_path, monkeypatch):
    cfg = write_config(coarse_uav(nodes=5, action_nodes=5, methods=["id-vmc-vi"]))
    out = tmp_path / "bench"
    args = ["bench", str(cfg), "--steps", "4", "--repeat", "2", "--out", str(out)]
    monkeypatch.setattr("sys.argv", ["vmcdp", *args])  # what the manifest records
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    rows = pd.read_csv(out / "bench.csv")
    assert list(rows["method"]) == ["id-vmc-vi"]
    assert rows["timed_steps"].iloc[0] == 8  # 2 repeats x 4 steps: step 0 is timed too (compilation is warmed up before it)
    assert rows["plan_s_first"].iloc[0] > 0
    for col in ("plan_s_min", "plan_s_median", "plan_s_p95", "plan_s_max", "realtime_factor", "threads"):
        assert col in rows.columns
    r = rows.iloc[0]
    assert r["plan_s_min"] > 0
    assert r["realtime_factor"] == pytest.approx(r["plan_s_median"] / 0.1, rel=1e-12)  # T = 0.1 s
    assert r["search_space_nodes"] == 41  # the PCP nodes of configs/uav.yaml
    assert 0 < r["table_bytes"] and 0 < r["peak_bytes"]
    _check_bench_manifest(out, "bench", nodes=5)
    from vmcdp_cli.experiment.bench import BENCH_MD_COLUMNS

    from .test_committed_results import _check_md_against_csv, markdown_rows

    md_rows = markdown_rows((out / "bench.md").read_text().splitlines())
    _check_md_against_csv(md_rows, rows, BENCH_MD_COLUMNS, "bench.md")


def test_bench_also_times_a_second_config_back_to_back(write_config, tmp_path):
    """--also: each config's rows, its resolved config in the manifest, the median ratio to the first
    config's same method (checked by hand on the rows), and VI's pairs per second."""
    import json

    base = write_config(coarse_uav(nodes=5, action_nodes=5, methods=["id-vmc-vi"]), "a.yaml")
    other = coarse_uav(nodes=5, action_nodes=5, methods=["id-vmc-vi"])
    other["grid"]["lower"], other["grid"]["upper"] = [-2.0] * 3, [2.0] * 3  # 5 nodes: 2, 2 and 1 stay nodes
    twin = write_config(other, "b.yaml")
    out = tmp_path / "bench"
    result = runner.invoke(app, ["bench", str(base), "--also", str(twin), "-m", "vi", "-m", "id-vmc-vi",
                                 "--steps", "2", "--repeat", "1", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    rows = pd.read_csv(out / "bench.csv")
    assert list(zip(rows["config"], rows["method"])) == [
        (str(base), "vi"), (str(base), "id-vmc-vi"), (str(twin), "vi"), (str(twin), "id-vmc-vi")]  # fmt: skip
    assert rows["median_vs_first_config"].iloc[:2].isna().all()
    for i, j in ((2, 0), (3, 1)):
        expected = rows["plan_s_median"].iloc[i] / rows["plan_s_median"].iloc[j]
        assert rows["median_vs_first_config"].iloc[i] == pytest.approx(expected, rel=1e-12)
    vi = rows.iloc[0]
    assert vi["pairs_per_s"] > 0 and np.isnan(rows["pairs_per_s"].iloc[1])
    manifest = json.loads((out / "manifest.json").read_text())
    assert [a["config_path"] for a in manifest["also"]] == [str(twin)]
    assert manifest["also"][0]["resolved_config"]["grid"]["lower"] == [-2.0, -2.0, -2.0]
    refused = runner.invoke(app, ["bench", str(base), "--also", str(twin), "--scaling", "--out", str(tmp_path / "s")])
    assert refused.exit_code == 2 and refused.output.startswith("--also:")


def _check_bench_manifest(out, kind, nodes):
    """bench / scaling directories carry a manifest: commit, command line, config, versions, machine."""
    import json

    import yaml

    from vmcdp_cli.store.results import cpu_model, git_commit

    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["kind"] == kind
    assert manifest["git_commit"] == git_commit() and manifest["git_commit"]
    assert manifest["command_line"][1] == "bench" and str(out) in manifest["command_line"]
    assert manifest["machine"].startswith(cpu_model())
    for key in ("python", "numpy", "numba", "scipy", "vmcdp_version", "threads", "finished"):
        assert manifest[key], key
    assert manifest["resolved_config"]["grid"]["nodes"] == nodes
    assert yaml.safe_load((out / "config.yaml").read_text())["grid"]["nodes"] == nodes
    assert manifest["memory_columns"]["peak_bytes"].startswith("measured")
    return manifest


def test_scaling_study_writes_csv_and_figure(write_config, tmp_path, monkeypatch):
    import vmcdp_cli.experiment.bench as bench

    monkeypatch.setitem(bench.SCALING_NODES, "id-vmc-vi", [11, 21, 41])
    cfg = write_config(coarse_uav(nodes=5, action_nodes=5, methods=["id-vmc-vi"]))
    out = tmp_path / "scaling"
    args = ["bench", str(cfg), "--scaling", "--steps", "3", "--out", str(out)]
    monkeypatch.setattr("sys.argv", ["vmcdp", *args])
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    rows = pd.read_csv(out / "scaling.csv")
    assert list(rows["nodes_per_axis"]) == [11, 21, 41]
    assert (rows["table_bytes"].diff().dropna() > 0).all()  # the formula grows with D
    assert (rows["peak_bytes"].diff().dropna() > 0).all()  # and so does the measured peak
    assert _is_png(out / "scaling.png")
    slopes = pd.read_csv(out / "slopes.csv")
    assert "time_slope" in slopes.columns
    assert list(slopes["table_bytes_kind"]) == ["formula"]
    assert list(slopes["peak_bytes_kind"]) == ["measured (tracemalloc)"]
    assert "table bytes (formula)" in result.output and "measured peak" in result.output
    manifest = _check_bench_manifest(out, "scaling", nodes=5)
    md = (out / "scaling.md").read_text()
    assert "| table bytes (formula) | peak bytes (measured) |" in md
    from .test_committed_results import check_scaling_markdown

    check_scaling_markdown(out / "scaling.md")
    assert manifest["nodes_per_axis"] == {"id-vmc-vi": [11, 21, 41]}


def test_bench_reports_vi_pairs_against_the_exhaustive_count():
    """The branch-and-bound VI visits fewer pairs than the exhaustive scan, whose count for the same
    sweeps is states x actions x (sweeps + 1); every step, step 0 included, is timed."""
    from vmcdp_cli.experiment.bench import bench_method
    from vmcdp_cli.spec.build import build_scenario
    from vmcdp_cli.spec.load import parse_config

    from .conftest import coarse_uav

    sc = build_scenario(parse_config(coarse_uav(nodes=9, action_nodes=9, horizon=0.3, methods=["vi"])))
    row = bench_method(sc, "vi", steps=3, repeat=1)
    assert row["timed_steps"] == 3
    assert 0 < row["pairs_visited_median"] < row["pairs_exhaustive_median"]
    # the exhaustive count is a whole number of sweeps over 9^3 states x 9^3 actions
    assert row["pairs_exhaustive_median"] % (9**3 * 9**3) == 0
    assert row["plan_s_first"] > 0


def test_compare_shows_arrival_clearance_and_constraint_rows_for_a_constrained_config(write_config, tmp_path):
    """Issue 16's point with the line left blocked: the fallback steers some steps, and the table says so."""
    out = tmp_path / "obstacle"
    result = runner.invoke(app, ["compare", str(CONFIGS / "point_obstacle.yaml"), "--methods", "id-vmc-vi",
                                 "--set", "reference.keep_clear=false", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    table = pd.read_csv(out / "table.csv").set_index("metric")["value"]
    summary = pd.read_csv(out / "summary.csv").iloc[-1]
    assert summary["infeasible_steps"] > 0  # the case exercises the row
    for metric in ("arrival_time", "min_clearance_O1", "infeasible_steps", "violating_steps"):
        assert table[metric] == pytest.approx(float(summary[metric]), rel=1e-12), metric
    text = (out / "table.md").read_text(encoding="utf-8")
    assert f"| Steps with no feasible candidate | {int(summary['infeasible_steps'])} |" in text
    assert "| Minimum clearance to O1 |" in text
    plain = tmp_path / "plain"  # a config without constraints gets the outcome rows too (issue 24), no clearance
    cfg = write_config(coarse_uav(horizon=0.3, methods=["id-vmc-vi"]))
    assert runner.invoke(app, ["compare", str(cfg), "--out", str(plain)]).exit_code == 0
    metrics = set(pd.read_csv(plain / "table.csv")["metric"])
    assert {"reached", "final_error", "infeasible_steps", "fallback_steps", "violating_steps"} <= metrics
    assert not any(m.startswith("min_clearance_") for m in metrics)
