"""``collect_table`` on hand-made cell directories: each row says what its own cell directory holds.

Kind: property tests, no run. A sweep directory of three cells is written by hand: the first
complete with a summary, the second without any file (never started), the third with a manifest
that says complete but no ``summary.csv`` (its methods failed before their first step). The rows of
the second and third cells must say "not run" and carry no metric: a table that kept the previous
cell's summary (the planted bug of issue 31) would show the first cell's numbers there.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from vmcdp_cli.experiment.sweep.run import collect_table
from vmcdp_cli.experiment.sweep.definition import Cell, SweepDefinition

METHODS = ["id-vi", "id-vmc-vi"]


def _definition() -> SweepDefinition:
    return SweepDefinition(config_path="base.yaml", base={}, fixed=[], grid={"pcp.nodes": [5, 9, 11]}, random={},
                           samples=0, seed=None, methods=METHODS)  # fmt: skip


def test_a_cell_without_summary_is_not_run_and_carries_no_other_cells_numbers(tmp_path):
    cells = [Cell(f"c000{i}", {"pcp.nodes": n}, None, {}) for i, n in enumerate((5, 9, 11))]
    first = tmp_path / "cells" / "c0000"
    first.mkdir(parents=True)
    (first / "manifest.json").write_text(json.dumps({"status": "complete", "executor": "local"}))
    pd.DataFrame({"method": METHODS, "status": ["complete", "complete"], "performance_index": [2.5, 2.75]}).to_csv(
        first / "summary.csv", index=False
    )
    (tmp_path / "cells" / "c0001").mkdir()  # never started: no file at all
    third = tmp_path / "cells" / "c0002"
    third.mkdir()
    (third / "manifest.json").write_text(json.dumps({"status": "complete", "executor": "local"}))

    table = collect_table(tmp_path, _definition(), cells, {})

    assert table["cell"].tolist() == ["c0000", "c0000", "c0001", "c0001", "c0002", "c0002"]
    assert table["method"].tolist() == METHODS * 3
    done = table[table["cell"] == "c0000"]
    assert done["status"].tolist() == ["complete", "complete"]
    assert done["performance_index"].tolist() == [2.5, 2.75]
    for cell in ("c0001", "c0002"):
        rows = table[table["cell"] == cell]
        assert rows["status"].tolist() == ["not run", "not run"], cell
        assert np.isnan(rows["performance_index"].to_numpy(dtype=float)).all(), cell
    assert table["pcp.nodes"].tolist() == [5, 5, 9, 9, 11, 11]  # each row its own cell's parameters
