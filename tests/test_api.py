"""The public Python API (issue 25 part 1): load, Controller, simulate -> RunResult, save.

Coarse Example 1 (9-node grids, a few seconds of closed loop) so that every test runs in seconds.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

import vmcdp_cli
from vmcdp_cli.errors import ConfigError, ControllerStateError, ResultsExistError, SimulationError
from vmcdp_cli.experiment.simulate import trajectory_columns
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config

from .conftest import CONFIGS, coarse_uav

COARSE = ["grid.nodes=9", "action_grid.nodes=9", "simulation.horizon=2.0"]


@pytest.fixture(scope="module")
def scenario():
    return vmcdp_cli.load(CONFIGS / "uav.yaml", COARSE)


def user_loop(scenario, method: str, steps: int):
    """A user-written closed loop: the controller in a loop that steps the scenario's true plant."""
    system = scenario.problem.system
    controller = scenario.controller(method)
    x = scenario.initial_state.copy()
    controls, estimates = [], []
    for step in range(steps):
        estimates.append(controller.theta_hat.copy())
        u = controller.act(x, t=step * system.dt)
        x_next = system.step(x[None], u[None], scenario.theta_true)[0]
        controller.observe(x, u, x_next)
        controls.append(u)
        x = x_next
    return np.array(controls), np.array(estimates), controller


def test_load_is_the_same_scenario_as_the_spec_path(scenario):
    built = build_scenario(parse_config(coarse_uav(nodes=9, action_nodes=9, horizon=2.0)))
    assert scenario.config == built.config
    assert scenario.steps == built.steps == 20
    assert scenario.name == built.name and scenario.methods == built.methods
    assert scenario.simulation.target_tol == built.simulation.target_tol


def test_load_raises_config_error_with_the_field_path():
    with pytest.raises(ConfigError) as caught:
        vmcdp_cli.load(CONFIGS / "uav.yaml", ["grid.nodes=-3"])
    paths = [path for path, _ in caught.value.problems]
    assert any(p.startswith("grid.nodes") for p in paths), paths


def test_load_refuses_a_malformed_override():
    with pytest.raises(ConfigError) as caught:
        vmcdp_cli.load(CONFIGS / "uav.yaml", ["grid.nodes"])
    assert caught.value.problems[0][0] == "--set"


@pytest.mark.parametrize("method", ["id-vmc-vi", "id-vi"])
def test_controller_step_for_step_equals_simulate(scenario, method):
    result = vmcdp_cli.simulate(scenario, method)
    traj = result.trajectory
    assert len(traj) > 5
    controls, estimates, controller = user_loop(scenario, method, len(traj))
    u_cols = [f"u{i}" for i in range(scenario.problem.system.m)]
    theta_cols = [f"theta{i}" for i in range(scenario.problem.system.p)]
    np.testing.assert_allclose(controls, traj[u_cols].to_numpy(float), rtol=0, atol=1e-12)
    np.testing.assert_allclose(estimates, traj[theta_cols].to_numpy(float), rtol=0, atol=1e-12)
    # the estimate moved: the comparison covers adaptation, not only a constant theta
    assert np.max(np.abs(estimates[-1] - estimates[0])) > 1e-9
    assert controller.steps == len(traj)


def test_observe_applies_exactly_one_guarded_eq40_step(scenario):
    system = scenario.problem.system
    controller = scenario.controller("id-vmc-vi")
    x = scenario.initial_state.copy()
    for step in range(3):
        theta_before = controller.theta_hat
        u = controller.act(x, t=step * system.dt)
        x_next = system.step(x[None], u[None], scenario.theta_true)[0]
        x_pred = system.step(x[None], u[None], theta_before)[0]
        expected, why = scenario.adaptation.update(system, theta_before, x, controller.last_info.plan.target, x_next, x_pred)
        rejected = controller.observe(x, u, x_next)
        assert rejected == why == controller.last_info.rejection
        np.testing.assert_array_equal(controller.theta_hat, expected)
        assert not np.array_equal(controller.theta_hat, theta_before)  # the step was taken, once
        x = x_next
    assert not controller.theta_hat.flags.writeable


def test_observe_without_act_is_refused(scenario):
    controller = scenario.controller("id-vi")
    x = scenario.initial_state
    with pytest.raises(ControllerStateError):
        controller.observe(x, np.zeros(scenario.problem.system.m), x)
    u = controller.act(x)
    controller.observe(x, u, x)
    with pytest.raises(ControllerStateError):  # one observe per act
        controller.observe(x, u, x)


def test_reset_returns_to_the_initial_estimate(scenario):
    controls, _, controller = user_loop(scenario, "id-vmc-vi", 4)
    assert not np.array_equal(controller.theta_hat, scenario.theta_initial)
    controller.reset()
    np.testing.assert_array_equal(controller.theta_hat, scenario.theta_initial)
    assert controller.steps == 0 and controller.last_info is None
    again = controller.act(scenario.initial_state, t=0.0)
    np.testing.assert_array_equal(again, controls[0])


def test_act_takes_an_explicit_command(scenario):
    controller = scenario.controller("id-vi")
    command = np.array([0.0, 0.0, 0.0])
    controller.act(scenario.initial_state, command=command)
    np.testing.assert_array_equal(controller.last_info.command, command)
    controller.reset()
    controller.act(scenario.initial_state, t=0.0)
    np.testing.assert_array_equal(controller.last_info.command, scenario.command(0.0))


def test_run_result_frames_and_status(scenario):
    result = vmcdp_cli.simulate(scenario, "id-vmc-vi")
    assert list(result.trajectory.columns) == trajectory_columns(scenario)
    assert result.status == result.summary["status"] == result.totals.status
    assert result.summary["steps"] == len(result.trajectory)
    assert result.summary["performance_index"] == pytest.approx(result.trajectory["stage_cost"].sum(), rel=1e-12)


def test_save_writes_the_run_directory_and_refuses_an_existing_one(scenario, tmp_path):
    result = vmcdp_cli.simulate(scenario, "id-vi")
    out = tmp_path / "run"
    assert result.save(out) == out
    saved = pd.read_csv(out / "trajectory.csv")
    assert list(saved.columns) == trajectory_columns(scenario)
    np.testing.assert_allclose(saved["u0"].to_numpy(), result.trajectory["u0"].to_numpy(float), rtol=1e-15, atol=0)
    summary = pd.read_csv(out / "summary.csv")
    assert summary.loc[0, "status"] == result.status
    assert summary.loc[0, "performance_index"] == pytest.approx(result.summary["performance_index"], rel=1e-15)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["vmcdp_result"] == "run" and manifest["methods"] == ["id-vi"]
    assert manifest["status"] == ("complete" if result.status == "complete" else "failed")
    assert (out / "config.yaml").read_text() == scenario.config_yaml()
    with pytest.raises(ResultsExistError):
        result.save(out)
    assert pd.read_csv(out / "trajectory.csv").equals(saved)  # the refused save left it as it was
    result.save(out, overwrite=True)
    assert len(pd.read_csv(out / "trajectory.csv")) == len(saved)


def test_save_matches_what_run_writes(scenario, tmp_path):
    """The same directory format: the columns of both files, and every non-timing value."""
    result = vmcdp_cli.simulate(scenario, "id-vi")
    result.save(tmp_path / "saved")
    try:
        vmcdp_cli.run(scenario, ["id-vi"], tmp_path / "ran")
    except SimulationError:
        pass  # a not_reached run is still written
    for name in ("trajectory.csv", "summary.csv"):
        a, b = pd.read_csv(tmp_path / "saved" / name), pd.read_csv(tmp_path / "ran" / name)
        assert list(a.columns) == list(b.columns)
        timing = [c for c in a.columns if c.startswith(("plan_s", "peak_bytes"))]
        pd.testing.assert_frame_equal(a.drop(columns=timing), b.drop(columns=timing))
    assert (tmp_path / "saved" / "config.yaml").read_text() == (tmp_path / "ran" / "config.yaml").read_text()


def test_a_failed_loop_is_a_result_with_its_rows(tmp_path):
    data = coarse_uav(horizon=2.0)
    data["adaptation"]["max_consecutive_rejections"] = 1
    data["adaptation"]["upper"] = list(np.asarray(data["adaptation"]["initial_estimate"], dtype=float))
    data["adaptation"]["lower"] = list(np.asarray(data["adaptation"]["initial_estimate"], dtype=float) - 1e-12)
    scenario = build_scenario(parse_config(data))
    result = vmcdp_cli.simulate(scenario, "id-vmc-vi")
    assert result.status == "failed" and "diverged" in result.reason
    assert len(result.trajectory) == 1
    result.save(tmp_path / "failed")
    assert json.loads((tmp_path / "failed" / "manifest.json").read_text())["status"] == "failed"


def test_every_public_name_resolves_and_import_stays_cheap():
    for name in vmcdp_cli.__all__:
        assert getattr(vmcdp_cli, name) is not None
    with pytest.raises(AttributeError):
        vmcdp_cli.no_such_name  # noqa: B018
    code = "import sys, vmcdp_cli; print(sorted(m for m in ('vmcdp_cli.api', 'pandas') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_value_function_is_the_planners_as_a_result_object(scenario):
    from vmcdp_cli.planning import make_planner

    z_d = scenario.command(0.0)
    vf = vmcdp_cli.value_function(scenario, "id-vi")
    values, sweeps, converged = make_planner("id-vi", scenario.problem).value_function(z_d, scenario.theta_initial)
    np.testing.assert_array_equal(vf.values, values)
    assert (vf.sweeps, vf.converged) == (sweeps, converged)
    assert vf.nodes.shape == (scenario.problem.state_grid.size, 3)
    np.testing.assert_array_equal(vf.command, z_d)
    # the command is a node of the coarse grid and costs nothing to stay at
    at_command = np.flatnonzero(np.all(np.abs(vf.nodes - z_d) < 1e-12, axis=1))
    assert len(at_command) == 1 and vf.values[at_command[0]] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_array_equal(vf.argmin(), z_d)
    assert list(vf.frame().columns) == ["z0", "z1", "z2", "value"]


def test_value_function_of_the_pcp_line(scenario):
    vf = vmcdp_cli.value_function(scenario, "id-vmc-vi")
    assert vf.pcp is not None and vf.pcp.shape == (scenario.problem.pcp_nodes,)
    expected = vf.reference + vf.pcp[:, None] * (vf.command - vf.reference)  # eq. 11
    np.testing.assert_allclose(vf.nodes, expected, rtol=0, atol=1e-12)
    assert vf.values.shape == vf.pcp.shape and "v" in vf.frame().columns
    with pytest.raises(ConfigError):
        vmcdp_cli.value_function(scenario, "lqr")


def test_controller_value_function_leaves_its_warm_start_alone(scenario):
    plain, _, _ = user_loop(scenario, "id-vi", 4)
    system = scenario.problem.system
    controller = scenario.controller("id-vi")
    x = scenario.initial_state.copy()
    for step in range(4):
        vf = controller.value_function(x, t=step * system.dt)
        np.testing.assert_array_equal(vf.theta_hat, controller.theta_hat)
        u = controller.act(x, t=step * system.dt)
        np.testing.assert_array_equal(u, plain[step])
        x_next = system.step(x[None], u[None], scenario.theta_true)[0]
        controller.observe(x, u, x_next)
        x = x_next
