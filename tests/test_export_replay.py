"""The bench-only C replay (``bench --backend c``'s "timed in C" row) runs the closed loop's own steps.

Kind (docs/testing.md): agreement between methods. The states and commands of a closed loop through the
exported C controller (``--backend c``, Python's eq. 40 estimate copied into the C state each step) are
replayed by ``vmcdp_bench_replay`` (the C state's own eq. 40 between steps, as a C caller runs it); each
replayed step must return that loop's control, to 1e-9 (the C and Python eq. 40 agree to round-off,
tests/test_export_c.py). A replay fed the wrong state or command (an offset error) gives other controls.
Timing is not asserted.
"""

from __future__ import annotations

import numpy as np
import pytest

from vmcdp_cli.export.library import c_planner_factory
from vmcdp_cli.export.replay import replay_step_seconds
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config

from .conftest import coarse_uav


@pytest.mark.parametrize("adaptation", [False, True])
def test_the_replay_returns_the_closed_loops_controls(adaptation, tmp_path):
    data = coarse_uav(horizon=2.0, methods=["id-vmc-vi"])
    data["adaptation"]["enabled"] = adaptation
    data["command"]["steps"].append({"t": 1.0, "value": [1.0, 2.5, -0.5]})  # a second command: each step reads its own
    scenario = build_scenario(parse_config(data))
    factory = c_planner_factory(scenario, ["id-vmc-vi"], tmp_path)
    rows: list[dict] = []
    simulate(scenario, "id-vmc-vi", rows.append, planner=factory("id-vmc-vi"))
    system = scenario.problem.system
    states = np.array([[r[f"x{i}"] for i in range(system.n)] for r in rows])
    commands = np.array([[r[f"xd{i}"] for i in range(len(system.plan_dims))] for r in rows])
    u_loop = np.array([[r[f"u{j}"] for j in range(system.m)] for r in rows])
    seconds, statuses, u = replay_step_seconds(factory.directories["id-vmc-vi"], states, commands, system.m)
    assert len(rows) == 20 and seconds.shape == (20,) and np.all(seconds > 0) and np.all(statuses == 0)
    np.testing.assert_allclose(u, u_loop, rtol=0, atol=1e-9)
    # a replay one step out of phase is not the loop: the check above can fail
    _, _, shifted = replay_step_seconds(factory.directories["id-vmc-vi"], states[1:], commands[1:], system.m)
    assert np.max(np.abs(shifted - u_loop[:-1])) > 1e-6
