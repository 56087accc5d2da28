"""The README's "From Python" block runs as written and does what it says (so it cannot rot).

The block is taken from README.md and executed in a scratch directory holding a link to ``configs/``
(what it writes stays out of the repository). Its own loop's controls must equal those of
``simulate`` (the command's closed loop) to 1e-12, and the figure and the run directory must exist.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def readme_python_block() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## From Python", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the From Python section holds one python block"
    return blocks[0]


def test_readme_python_block_runs_and_its_loop_equals_simulate(tmp_path, monkeypatch):
    matplotlib.use("Agg")
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(readme_python_block(), "README.md (From Python)", "exec"), namespace)  # noqa: S102
    scenario, result = namespace["scenario"], namespace["result"]
    traj = result.trajectory
    assert len(traj) == scenario.steps == 30  # the coarse override of the block, no early stop
    u_cols = [f"u{i}" for i in range(scenario.problem.system.m)]
    np.testing.assert_allclose(np.array(namespace["controls"]), traj[u_cols].to_numpy(float), rtol=0, atol=1e-12)
    # the loop's final estimate is the simulator's (one eq. 40 step past the last row's)
    final_error = np.linalg.norm(namespace["controller"].theta_hat - scenario.theta_true)
    assert abs(final_error - result.summary["param_error_final"]) <= 1e-12
    assert final_error < result.summary["param_error_initial"]  # the estimate moved toward the truth
    assert (tmp_path / "uav_rates.png").stat().st_size > 0
    run_dir = tmp_path / "runs" / "from-python"
    assert json.loads((run_dir / "manifest.json").read_text())["methods"] == ["id-vmc-vi"]
    saved = pd.read_csv(run_dir / "trajectory.csv")
    np.testing.assert_allclose(saved[u_cols].to_numpy(), traj[u_cols].to_numpy(float), rtol=1e-15, atol=0)
