"""Shared fixtures: a coarse Example 1 problem and tiny configs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def load_yaml(name: str) -> dict:
    return yaml.safe_load((CONFIGS / name).read_text())


#: ``simulation.target_tol`` of the short smoke runs of tests about files, exit codes and tables (not about
#: control): on a 5-node grid a run of a few tenths of a second ends 0.5-0.8 rad/s from the command, which
#: this tolerance counts as reached, so that those runs end ``complete`` (issue 24: not reaching is not complete).
SMOKE_TARGET_TOL = 1.0


def coarse_uav(nodes: int = 9, action_nodes: int = 9, horizon: float = 3.0, methods=None,
               target_tol: float | None = None) -> dict:  # fmt: skip
    """Example 1 on a coarse grid: [-1, 3] with 9 nodes keeps 2, 2 and 1 as nodes."""
    data = load_yaml("uav.yaml")
    if target_tol is not None:
        data["simulation"]["target_tol"] = target_tol
    data["grid"]["nodes"] = nodes
    data["action_grid"]["nodes"] = action_nodes
    data["simulation"]["horizon"] = horizon
    if methods is not None:
        data["methods"] = methods
    return data


@pytest.fixture
def uav_scenario():
    return build_scenario(parse_config(coarse_uav()))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def write_config(tmp_path):
    def _write(data: dict, name: str = "cfg.yaml") -> Path:
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data))
        return path

    return _write
