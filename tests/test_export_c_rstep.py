"""Eq. 40 with the r-step ID law through the exported C controller (issue 29).

Agreement between implementations: the closed loop closed entirely in C (``vmcdp_step`` plans,
``vmcdp_observe`` adapts the estimate) equals the compiled Python loop of
:func:`vmcdp_cli.experiment.simulate.simulate`, whose eq. 40 uses the numpy reference
:func:`vmcdp_cli.model.multistep.control_param_jacobian` and :func:`~vmcdp_cli.model.multistep.predicted_aim`:
states, controls and parameter estimates within 1e-9, the same PCP node, state-to-reach and refusal
every step, the same performance index. The system is the double integrator of
``configs/double_integrator.yaml`` given an unknown mass (in G) and an unknown linear drag (in F), so
that both dF/dtheta and dG/dtheta enter the sensitivity; r = 2 makes the r-step input Jacobian square
(r m = n = 2: implicit differentiation), r = 3 makes it wide (r m = 3 > 2: central differences of the C
law itself).
"""

from __future__ import annotations

import copy
import subprocess

import numpy as np
import pytest

from vmcdp_cli.export import write_controller
from vmcdp_cli.export.library import SANITIZE_FLAGS, CPlanner, build_library, compile_sources
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config

from .conftest import load_yaml

TOL = 1e-9


def _uncertain_double_integrator(r: int, derivative: str = "predicted", gain: bool = False) -> dict:
    """The double integrator with mass M (true 1.3, guess 1.0) and drag c (true 0.5, guess 0.2) adapted.

    A coarse grid (21 x 21 states, 21 PCP nodes) and a 2 s run keep the test fast; the command is a
    node, the drift pulls the guesses off so that the prediction error drives eq. 40 every step.
    """
    data = load_yaml("double_integrator.yaml")
    system = data["system"]
    system["parameters"] = ["M", "c"]
    system["drift"] = ["p + T * v", "v - T * c * v"]
    system["input_matrix"] = [["T**2 / (2 * M)"], ["T / M"]]
    if gain:  # the second row's gain is M itself: dG/dM is no multiple of G, so every u_k of the rollout counts
        system["input_matrix"] = [["T**2 / 2"], ["T * M"]]
    data["grid"]["nodes"] = 21
    data["pcp"]["nodes"] = 21
    data["solver"]["id_steps"] = r
    data["solver"]["lookahead"]["max_steps"] = 40
    data["adaptation"] = {"enabled": True, "true_values": [1.3, 0.5], "initial_estimate": [1.0, 0.2],
                          "step_size": [2.0, 2.0], "lower": [0.2, 0.0], "upper": [5.0, 3.0],
                          "derivative": derivative}  # fmt: skip
    data["simulation"]["horizon"] = 2.0
    data["methods"] = ["id-vmc-vi"]
    return data


CASES = {"square_r2": (2, "predicted"), "wide_r3": (3, "predicted"), "square_r2_target": (2, "target"),
         "gain_r2": (2, "predicted", True)}


def _scenario(data):
    return build_scenario(parse_config(copy.deepcopy(data)))


def _python_loop(data):
    rows = []
    summary = simulate(_scenario(data), "id-vmc-vi", rows.append)
    return rows, summary


def _c_closed_loop(scenario, rows, tmp_path):
    """Close the loop in C alone, checking every step against the Python row; the performance index."""
    controller = build_library(scenario, "id-vmc-vi", tmp_path)
    assert controller.adaptive
    system, cost = scenario.problem.system, scenario.problem.cost
    v_nodes = scenario.problem.pcp_values()
    x = scenario.initial_state.copy()
    total, moved = 0.0, 0
    for row in rows:
        step = row["step"]
        for i in range(system.n):
            assert abs(x[i] - row[f"x{i}"]) <= TOL, (step, "x", i)
        theta = controller.theta
        for i in range(system.p):
            assert abs(theta[i] - row[f"theta{i}"]) <= TOL, (step, "theta", i)
        z_d = np.array([row[f"xd{i}"] for i in range(len(system.plan_dims))])
        u, status = controller.step(x, z_d)
        assert status == (0 if row["feasible"] else 1), step
        for j in range(system.m):
            assert abs(u[j] - row[f"u{j}"]) <= TOL, (step, "u", j)
        for i in range(len(system.plan_dims)):
            assert abs(controller.state.target[i] - row[f"target{i}"]) <= TOL, (step, "target", i)
        if status == 0:
            assert float(v_nodes[int(controller.state.best)]) == row["pcp"], step  # the same PCP node
        x_next = system.step(x[None], u[None], scenario.theta_true)[0]
        total += float(cost.stage(x[None], u[None], z_d, system.dt)[0])
        assert controller.observe(x, u, x_next) == row["adapt_rejected"], step
        moved += int(np.any(controller.theta != theta))
        x = x_next
    return total, moved


@pytest.mark.parametrize("case", list(CASES))
def test_eq40_with_the_r_step_law_in_c_equals_the_python_loop(case, tmp_path):
    r = CASES[case][0]
    data = _uncertain_double_integrator(*CASES[case])
    rows, summary = _python_loop(data)
    scenario = _scenario(data)
    total, moved = _c_closed_loop(scenario, rows, tmp_path)
    assert abs(total - summary.performance_index) <= TOL * max(1.0, abs(summary.performance_index))
    assert moved >= len(rows) // 2  # eq. 40 was live: the estimate moved on most steps
    final = np.array([rows[-1][f"theta{i}"] for i in range(2)])
    assert np.all(np.abs(final - np.array([1.0, 0.2])) > 1e-3)  # both parameters adapted
    source = (tmp_path / "vmcdp_controller.c").read_text()
    assert f"#define VMCDP_RM {r}" in source and "#define VMCDP_N 2" in (tmp_path / "vmcdp_controller.h").read_text()


def test_the_c_planner_under_the_python_adaptation_equals_the_compiled_loop(tmp_path):
    """The other way round (``--backend c``): Python adapts, C plans; states, nodes and targets agree."""
    data = _uncertain_double_integrator(2)
    rows, summary = _python_loop(data)
    scenario = _scenario(data)
    c_rows = []
    c_summary = simulate(scenario, "id-vmc-vi", c_rows.append, planner=CPlanner.from_scenario(scenario, tmp_path))
    assert len(rows) == len(c_rows) > 0
    for a, b in zip(rows, c_rows):
        for key in ("x0", "x1", "u0", "target0", "target1", "theta0", "theta1"):
            assert abs(a[key] - b[key]) <= TOL, (a["step"], key)
        assert a["pcp"] == b["pcp"] or (np.isnan(a["pcp"]) and np.isnan(b["pcp"])), a["step"]
    assert abs(summary.performance_index - c_summary.performance_index) <= TOL * abs(summary.performance_index)


@pytest.mark.parametrize("case", ["square_r2", "wide_r3"])
def test_sanitized_driver_adapts_as_the_python_loop_with_the_r_step_law(case, tmp_path):
    """main.c under -fsanitize=address,undefined, fed the Python loop's states: its vmcdp_observe calls keep the
    estimate on the Python one's, so it prints the Python controls."""
    r, derivative = CASES[case]
    data = _uncertain_double_integrator(r, derivative)
    rows, _ = _python_loop(data)
    scenario = _scenario(data)
    write_controller(scenario, "id-vmc-vi", tmp_path)
    exe = compile_sources(tmp_path, tmp_path / "driver", ["main.c", "vmcdp_controller.c"], SANITIZE_FLAGS, shared=False)
    lines = [" ".join(repr(float(row[key])) for key in ("x0", "x1", "xd0", "xd1")) for row in rows]
    proc = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "runtime error" not in proc.stderr and "AddressSanitizer" not in proc.stderr
    out = [list(map(float, line.split())) for line in proc.stdout.strip().splitlines()]
    assert len(out) == len(rows)
    for row, o in zip(rows, out):
        assert abs(o[0] - row["u0"]) <= TOL, row["step"]


def test_the_formerly_refused_drag_velocity_with_two_steps_adapts_in_c_as_in_python(tmp_path):
    """``drag_velocity`` (nonlinear drag, c unknown) with ``solver.id_steps: 2``, which the export used to refuse:
    r m = 4 > n = 2 (central differences) and a Gauss-Newton law that iterates; a coarse grid, 3 s."""
    data = load_yaml("drag_velocity.yaml")
    data["solver"]["id_steps"] = 2
    data["simulation"]["horizon"] = 3.0
    data["grid"]["nodes"] = 22
    data["pcp"]["nodes"] = 21
    data["methods"] = ["id-vmc-vi"]
    rows, summary = _python_loop(data)
    total, moved = _c_closed_loop(_scenario(data), rows, tmp_path)
    assert abs(total - summary.performance_index) <= TOL * max(1.0, abs(summary.performance_index))
    assert moved > 0 and abs(rows[-1]["theta0"] - 0.1) > 1e-3
