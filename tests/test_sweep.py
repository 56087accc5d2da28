"""``vmcdp sweep``: cells on a Dask LocalCluster and on a scheduler by address, resume, failures, the
distribution syntax, and plots of a sweep directory (coarse Example 1, 0.3 s horizon, 1 worker)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app
from vmcdp_cli.experiment.sweep.distributions import parse_distribution
from vmcdp_cli.errors import ConfigError
from vmcdp_cli.experiment.sweep.definition import define_sweep, draw_samples, expand_cells

from .conftest import SMOKE_TARGET_TOL, coarse_uav

runner = CliRunner()


@pytest.fixture
def tiny(write_config):
    data = coarse_uav(nodes=5, action_nodes=5, horizon=0.3, methods=["id-vmc-vi"], target_tol=SMOKE_TARGET_TOL)
    data["pcp"]["nodes"] = 5
    return write_config(data)


def _sweep(*args):
    return runner.invoke(app, ["sweep", *map(str, args)])


def _manifest(path):
    return json.loads(path.read_text())


def test_grid_sweep_on_the_local_cluster_writes_cells_and_resumes(tiny, tmp_path):
    out = tmp_path / "sw"
    grid = ["--grid", "adaptation.step_size=[1e-3, 2e-3]", "--grid", "pcp.nodes=[5, 9]"]
    result = _sweep(tiny, *grid, "--out", out, "--workers", 1)
    assert result.exit_code == 0, result.output
    cells = sorted(p.name for p in (out / "cells").iterdir())
    assert cells == ["c0000", "c0001", "c0002", "c0003"]
    table = pd.read_csv(out / "sweep.csv")
    assert len(table) == 4  # four cells x one method
    assert list(table.columns[:6]) == ["cell", "adaptation.step_size", "pcp.nodes", "method", "status", "reason"]
    assert "sample" not in table.columns  # a grid sweep draws no samples
    assert {"performance_index", "plan_s_median", "param_error_final"} <= set(table.columns)
    assert (table["status"] == "complete").all()
    # Cartesian product, first key slowest
    assert table["adaptation.step_size"].tolist() == [1e-3, 1e-3, 2e-3, 2e-3]
    assert table["pcp.nodes"].tolist() == [5, 9, 5, 9]
    # each cell is a normal run directory whose manifest records its parameters and executor
    cell = _manifest(out / "cells" / "c0003" / "manifest.json")
    assert cell["status"] == "complete" and cell["executor"] == "local"
    assert cell["sweep_cell"]["params"] == {"adaptation.step_size": 2e-3, "pcp.nodes": 9}
    assert "nodes: 9" in (out / "cells" / "c0003" / "config.yaml").read_text()
    # the swept value reaches the run: a larger step size moves the estimate further
    by_alpha = table.groupby("adaptation.step_size")["param_error_final"].first()
    assert by_alpha[2e-3] < by_alpha[1e-3]
    sweep = _manifest(out / "manifest.json")
    assert sweep["status"] == "complete" and sweep["kind"] == "sweep" and sweep["cells"]["done"] == 4
    assert sweep["scheduler"] == "local" and "distributed" in sweep

    started = {c: _manifest(out / "cells" / c / "manifest.json")["started"] for c in cells}
    again = _sweep(tiny, *grid, "--out", out, "--workers", 1)
    assert again.exit_code == 0, again.output
    assert "0 run, 4 already complete" in again.output
    assert {c: _manifest(out / "cells" / c / "manifest.json")["started"] for c in cells} == started
    assert len(pd.read_csv(out / "sweep.csv")) == 4

    other = _sweep(tiny, "--grid", "adaptation.step_size=[3e-3]", "--out", out)
    assert other.exit_code == 2 and "holds a different sweep" in other.output

    plotted = runner.invoke(app, ["plot", str(out)])
    assert plotted.exit_code == 0, plotted.output
    names = sorted(p.name for p in (out / "plots").iterdir())
    assert "sweep_performance_index_vs_adaptation.step_size.png" in names
    assert "sweep_performance_index_heatmap.png" in names


def test_sweep_on_a_scheduler_by_address_records_a_failing_cell(tiny, tmp_path):
    from distributed import LocalCluster

    out = tmp_path / "remote"
    # 1e3 makes the first estimate update non-physical; with max_consecutive_rejections=1 that cell fails.
    args = ["--grid", "adaptation.step_size=[1e-3, 1e3]", "--set", "adaptation.max_consecutive_rejections=1"]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        worker = next(iter(cluster.scheduler.workers))
        result = _sweep(tiny, *args, "-m", "id-vmc-vi", "-m", "id-vi", "--out", out,
                        "--scheduler", cluster.scheduler_address)  # fmt: skip
        assert result.exit_code == 0, result.output
    table = pd.read_csv(out / "sweep.csv")
    assert table["method"].tolist() == ["id-vmc-vi", "id-vi"] * 2
    # the failing cell still runs its second method, and each row gets its own method's reason
    assert table["status"].tolist() == ["complete", "complete", "failed", "failed"]
    assert table["reason"].iloc[2].startswith("id-vmc-vi: ") and "refused" in table["reason"].iloc[2]
    assert table["reason"].iloc[3].startswith("id-vi: ") and "refused" in table["reason"].iloc[3]
    assert not table["reason"].iloc[2].startswith("id-vmc-vi: id-vmc-vi: ")  # the method is named once
    assert table["executor"].tolist() == [worker] * 4
    side = pd.read_csv(out / "methods.csv")  # both methods of a cell on one row; NaN for the failed cell
    assert side["cell"].tolist() == ["c0000", "c0001"] and np.isnan(side["relative_difference[id-vi]"].iloc[1])
    pi = table["performance_index"].iloc[:2].to_numpy(dtype=float)
    assert side["relative_difference[id-vi]"].iloc[0] == pytest.approx((pi[1] - pi[0]) / pi[0], rel=1e-12)
    assert _manifest(out / "cells" / "c0001" / "manifest.json")["status"] == "failed"
    sweep = _manifest(out / "manifest.json")
    assert sweep["scheduler"] == cluster.scheduler_address
    assert sweep["status"] == "failed" and sweep["cells"]["failed"] == 1 and sweep["cells"]["done"] == 1


def test_a_bad_cell_is_exit_2_before_any_cell_runs(tiny, tmp_path):
    out = tmp_path / "bad"
    result = _sweep(tiny, "--grid", "pcp.nodes=[5, 9, 1]", "--out", out)
    assert result.exit_code == 2
    assert "cells.c0002.pcp.nodes" in result.output and "nothing was run" in result.output
    assert not out.exists()


@pytest.mark.parametrize(
    "option, expected",
    [
        ("adaptation.initial_estimate=uniform(1.5, 0.5)", "needs lo < hi"),
        ("adaptation.initial_estimate=gamma(1, 2)", "unknown distribution 'gamma'"),
        ("adaptation.initial_estimate=uniform(0.5, 1.5", "is not of the form name(arguments)"),
        ("adaptation.initial_estimate=normal(0, 1, lower=__import__('os'))", "not a number"),
        ("adaptation.initial_estimate=uniform(0.5, 1.5, scale=no.such.field)", "names no field"),
        ("adaptation.initial_estimate", "is not of the form path.to.field=distribution"),
    ],
)
def test_bad_distribution_syntax_is_exit_2_naming_the_option(tiny, tmp_path, option, expected):
    result = _sweep(tiny, "--random", option, "--samples", 3, "--out", tmp_path / "mc")
    assert result.exit_code == 2
    assert result.output.startswith("--random") and expected in result.output
    assert not (tmp_path / "mc").exists()


def test_monte_carlo_draws_are_reproducible_from_the_seed_and_scaled_elementwise(tiny):
    dist = "adaptation.initial_estimate=uniform(0.5, 1.5, scale=adaptation.true_values)"
    a = expand_cells(define_sweep(str(tiny), random=[dist], samples=20, seed=7))
    b = expand_cells(define_sweep(str(tiny), random=[dist], samples=20, seed=7))
    c = expand_cells(define_sweep(str(tiny), random=[dist], samples=20, seed=8))
    draws = np.array([cell.params["adaptation.initial_estimate"] for cell in a])
    assert draws.shape == (20, 6)
    assert np.array_equal(draws, [cell.params["adaptation.initial_estimate"] for cell in b])
    assert not np.array_equal(draws, [cell.params["adaptation.initial_estimate"] for cell in c])
    true = np.array([0.09, 0.05, 0.3, 0.0, 0.01, 0.0])  # configs/uav.yaml adaptation.true_values
    assert np.all(draws >= 0.5 * true - 1e-15) and np.all(draws <= 1.5 * true + 1e-15)
    assert np.all(draws[:, [3, 5]] == 0.0)  # a zero true value stays zero under a relative draw
    # the same numbers as numpy's Generator drawn directly (uniform on [0.5, 1.5), per sample)
    rng = np.random.default_rng(7)
    expected = np.array([rng.uniform(0.5, 1.5, size=6) * true for _ in range(20)])
    assert np.allclose(draws, expected, rtol=0, atol=1e-15)
    # the value reaches the cell's config
    assert a[3].data["adaptation"]["initial_estimate"] == draws[3].tolist()


def test_distribution_samples_follow_their_law():
    rng = np.random.default_rng(0)
    normal = parse_distribution("normal(1.0, 0.5, lower=0.2, upper=1.4)").draw(rng, (20000,))
    assert normal.min() >= 0.2 and normal.max() <= 1.4
    from scipy import stats

    ref = stats.truncnorm((0.2 - 1.0) / 0.5, (1.4 - 1.0) / 0.5, loc=1.0, scale=0.5)
    assert abs(normal.mean() - ref.mean()) < 4 * ref.std() / np.sqrt(20000)
    logu = parse_distribution("loguniform(1e-4, 1e-2)").draw(rng, (20000,))
    # log10 of a log-uniform draw on [1e-4, 1e-2] is uniform on [-4, -2]: mean -3, std 2/sqrt(12)
    assert abs(np.log10(logu).mean() + 3.0) < 4 * (2 / np.sqrt(12)) / np.sqrt(20000)
    per_entry = parse_distribution("uniform([0, 10], [1, 20])").draw(rng, (2,))
    assert 0 <= per_entry[0] < 1 and 10 <= per_entry[1] < 20


def test_grid_and_monte_carlo_share_draws_across_grid_points(tiny):
    definition = define_sweep(
        str(tiny), grid=["adaptation.step_size=[1e-3, 2e-3]"], random=["adaptation.initial_estimate=normal(0.1, 0.01)"],
        samples=3, seed=1,
    )  # fmt: skip
    cells = expand_cells(definition)
    assert len(cells) == 6 and [c.sample for c in cells] == [0, 1, 2, 0, 1, 2]
    assert cells[1].params["adaptation.initial_estimate"] == cells[4].params["adaptation.initial_estimate"]
    assert len(draw_samples(definition)) == 3


def test_sweep_file_defines_the_shipped_studies():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "sweeps"
    alpha = define_sweep(None, sweep_file=str(root / "alpha.yaml"))
    assert alpha.methods == ["id-vmc-vi", "id-vi"]
    values = alpha.grid["adaptation.step_size"]
    assert [1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4] in values and [1e-3] * 6 in values and len(values) == 4
    mc = define_sweep(None, sweep_file=str(root / "initial_estimate_mc.yaml"))
    assert mc.samples >= 50 and mc.methods == ["id-vmc-vi"] and "adaptation.initial_estimate" in mc.random
    with pytest.raises(ConfigError) as info:
        define_sweep(None, sweep_file=str(root / "alpha.yaml"), samples=3)
    assert info.value.problems[0][0] == "--samples"


def test_an_interrupted_sweep_keeps_finished_cells_and_resumes_the_rest(tiny, tmp_path):
    from vmcdp_cli.experiment.sweep.run import prepare_cells, run_sweep

    out = tmp_path / "int"
    definition = define_sweep(str(tiny), grid=["adaptation.step_size=[1e-3, 2e-3, 3e-3]"])
    cells = prepare_cells(definition)

    def ctrl_c_after_the_first_cell(counts):
        if counts.done >= 1:
            raise KeyboardInterrupt  # what Ctrl-C raises in the main thread while the sweep waits

    with pytest.raises(KeyboardInterrupt):
        run_sweep(definition, out, workers=1, progress=ctrl_c_after_the_first_cell, cells=cells)
    sweep = _manifest(out / "manifest.json")
    assert sweep["status"] == "interrupted"
    table = pd.read_csv(out / "sweep.csv")
    finished = table[table["status"] == "complete"]["cell"].tolist()
    assert len(finished) >= 1 and set(table["status"]) <= {"complete", "interrupted"}
    assert (table["status"] == "interrupted").sum() == 3 - len(finished) == sweep["cells"]["interrupted"]

    result = run_sweep(definition, out, workers=1, cells=cells)
    assert result.status == "complete" and result.counts.skipped == len(finished)
    assert result.counts.done == 3 - len(finished)
    assert (pd.read_csv(out / "sweep.csv")["status"] == "complete").all()


def test_monte_carlo_plots_from_sweep_csv_alone(tmp_path):
    """A hand-written Monte Carlo sweep.csv (no manifest: roles from the column layout) is enough to plot."""
    from vmcdp_cli.plots.sweep import compact_label

    folder = tmp_path / "mc"
    folder.mkdir()
    rng = np.random.default_rng(0)
    rows = []
    for s in range(12):
        draw = [float(v) for v in rng.uniform(0.5, 1.5, size=2)] + [0.0]
        for method in ("id-vmc-vi", "id-vi"):
            rows.append({"cell": f"c{s:04d}", "sample": s, "adaptation.initial_estimate": json.dumps(draw),
                         "method": method, "status": "failed" if s == 3 else "complete", "reason": "", "executor": "",
                         "performance_index": 1.0 + draw[0] ** 2, "steps": 10})  # fmt: skip
    pd.DataFrame(rows).to_csv(folder / "sweep.csv", index=False)
    result = runner.invoke(app, ["plot", str(folder)])
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in (folder / "plots").iterdir())
    assert names == [
        "sweep_performance_index_distribution.png", "sweep_performance_index_vs_adaptation.initial_estimate_draws.png"
    ]  # fmt: skip
    bad = runner.invoke(app, ["plot", str(folder), "--metric", "no_such_column"])
    assert bad.exit_code == 2 and bad.output.startswith("--metric: 'no_such_column' is not a summary column")
    assert compact_label("[0.001, 0.001, 0.001, 0.0001, 0.0001, 0.0001]") == "[0.001 x3, 0.0001 x3]"
    assert compact_label("5") == "5"


def test_methods_side_by_side_and_the_method_difference_plot(tmp_path):
    """methods.csv against a hand computation: each later method's (PI_m - PI_first) / PI_first per cell,
    NaN where a row is not complete; the plot of it comes from sweep.csv alone."""
    from vmcdp_cli.store.sweep_tables import methods_side_by_side
    from vmcdp_cli.plots.sweep import compact_label

    folder = tmp_path / "two"
    folder.mkdir()
    pis = {("c0000", "id-vi"): 2.0, ("c0000", "id-vmc-vi"): 2.15, ("c0000", "lqr"): 1.9,
           ("c0001", "id-vi"): 3.0, ("c0001", "id-vmc-vi"): 2.4, ("c0001", "lqr"): 9.0}  # fmt: skip
    rows = []
    for (cell, method), pi in pis.items():
        failed = cell == "c0001" and method == "lqr"
        rows.append({"cell": cell, "pcp": json.dumps({"nodes": 41, "v_max": 1.0 + 0.2 * (cell == "c0001")}),
                     "method": method, "status": "failed" if failed else "complete", "reason": "", "executor": "",
                     "performance_index": pi})  # fmt: skip
    table = pd.DataFrame(rows)
    wide = methods_side_by_side(table)
    assert list(wide["cell"]) == ["c0000", "c0001"]
    assert list(wide.columns[-5:]) == ["performance_index[id-vi]", "performance_index[id-vmc-vi]",
                                       "performance_index[lqr]", "relative_difference[id-vmc-vi]",
                                       "relative_difference[lqr]"]  # fmt: skip
    np.testing.assert_allclose(wide["relative_difference[id-vmc-vi]"], [0.15 / 2.0, -0.6 / 3.0], rtol=1e-12)
    assert wide["relative_difference[lqr]"].iloc[0] == pytest.approx(-0.1 / 2.0, rel=1e-12)
    assert np.isnan(wide["relative_difference[lqr]"].iloc[1])
    table.to_csv(folder / "sweep.csv", index=False)
    result = runner.invoke(app, ["plot", str(folder)])
    assert result.exit_code == 0, result.output
    assert (folder / "plots" / "sweep_performance_index_method_difference.png").is_file()
    assert compact_label('{"rule": "point", "point": [0.0, 0.0, 0.0]}') == "rule=point point=[0 x3]"


def test_ctrl_c_while_the_cluster_shuts_down_still_ends_the_sweep_marked(tiny, tmp_path, monkeypatch):
    import distributed

    from vmcdp_cli.experiment.sweep.run import prepare_cells, run_sweep

    definition = define_sweep(str(tiny), grid=["adaptation.step_size=[1e-3]"])
    cells = prepare_cells(definition)
    real_close, fired = distributed.LocalCluster.close, []

    def close_then_ctrl_c(self, *args, **kwargs):
        real_close(self, *args, **kwargs)
        if not fired:  # once: Ctrl-C lands after every cell finished, while the cluster closes
            fired.append(True)
            raise KeyboardInterrupt

    monkeypatch.setattr(distributed.LocalCluster, "close", close_then_ctrl_c)
    out = tmp_path / "late"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(definition, out, workers=1, cells=cells)
    sweep = _manifest(out / "manifest.json")
    assert sweep["status"] == "interrupted" and sweep["finished"]  # not left "running"
    assert pd.read_csv(out / "sweep.csv")["status"].tolist() == ["complete"]
