"""The exported C controller (issue 29) equals the compiled Python controller step for step.

Each case exports a config, compiles it with ``-std=c99 -Wall -Wextra -Werror -pedantic``, loads it
through ctypes and runs the closed loop of :func:`vmcdp_cli.experiment.simulate.simulate` with the C planner
(:class:`vmcdp_cli.export.library.CPlanner`) beside the compiled Python one (agreement between
implementations): the states agree within 1e-9, the chosen PCP node, the state-to-reach, the
feasibility and the fallback's kind are the same at every step, and so is the performance index.
A missing C compiler is an error here (CI has one), never a skip.
"""

from __future__ import annotations

import copy
import subprocess

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.export import ExportError, controller_sources, write_controller
from vmcdp_cli.export.c_printer import check_c_tokens
from vmcdp_cli.export.library import (
    SANITIZE_FLAGS,
    CompilerNotFoundError,
    CPlanner,
    build_library,
    compile_sources,
    find_c_compiler,
)
from vmcdp_cli.experiment.simulate import simulate

from .conftest import coarse_uav, load_yaml

TOL = 1e-9


def _uav():
    data = coarse_uav(horizon=2.0)
    return data


def _skid():
    data = load_yaml("skid_steer.yaml")
    data["pcp"]["nodes"] = 40
    data["simulation"]["horizon"] = 8.0
    return data


def _short(name: str, horizon: float):
    data = load_yaml(f"{name}.yaml")
    data["simulation"]["horizon"] = horizon
    return data


def _no_keep_clear():
    """Example point_obstacle with the VMC line left blocked: the safe fallback runs on several steps."""
    data = load_yaml("point_obstacle.yaml")
    data["reference"]["keep_clear"] = False
    return data


def _state_box():
    data = load_yaml("point_obstacle.yaml")
    data["constraints"]["state_bounds"] = {"lower": [-0.01, -0.01], "upper": [5.0, 4.6], "dims": [0, 1]}
    data["simulation"]["horizon"] = 4.0
    return data


def _at_command(name: str, state: list[float]):
    """A run that starts at its command: the command itself is the only candidate at distance 0 that counts."""
    data = _short(name, 1.0)
    data["simulation"]["initial_state"] = state
    return data


def _off_grid_command():
    data = _short("point_obstacle", 8.0)
    data["command"]["steps"] = [{"t": 0.0, "value": [4.93, 4.87]}]
    data["methods"] = ["id-vmc-vi", "id-vi"]  # vi needs the command on a node
    return data


CASES = {
    "uav": _uav,
    "skid_steer": _skid,
    "drag_velocity": lambda: _short("drag_velocity", 6.0),  # the command switches at t = 5 s
    "unicycle": lambda: _short("unicycle", 2.0),
    "double_integrator": lambda: _short("double_integrator", 2.0),  # the r-step law (solver.id_steps: 10)
    "point_obstacle": lambda: _short("point_obstacle", 3.0),
    "point_obstacle_no_keep_clear": _no_keep_clear,
    "point_obstacle_state_box": _state_box,
    "double_integrator_at_command": lambda: _at_command("double_integrator", [0.0, 0.0]),
    "uav_at_command": lambda: _at_command("uav", [2.0, 2.0, 1.0]),  # the degenerate VMC line
    "point_obstacle_off_grid_command": lambda: _off_grid_command(),  # ID-VI: the command is a candidate itself
}


def _scenario(data):
    return build_scenario(parse_config(copy.deepcopy(data)))


def _python_loop(data, method="id-vmc-vi"):
    rows = []
    summary = simulate(_scenario(data), method, rows.append)
    return rows, summary


def _c_loop(data, tmp_path, method="id-vmc-vi"):
    scenario = _scenario(data)
    planner = CPlanner.from_scenario(scenario, tmp_path, method)
    rows = []
    summary = simulate(scenario, method, rows.append, planner=planner)
    return rows, summary, scenario


def _same(a, b) -> bool:
    return (np.isnan(a) and np.isnan(b)) or abs(a - b) <= TOL


def _assert_same_loop(py_rows, c_rows, scenario):
    system = scenario.problem.system
    k = len(system.plan_dims)
    assert len(py_rows) == len(c_rows) > 0
    for a, b in zip(py_rows, c_rows):
        step = a["step"]
        for i in range(system.n):
            assert abs(a[f"x{i}"] - b[f"x{i}"]) <= TOL, (step, i)
        for j in range(system.m):
            assert abs(a[f"u{j}"] - b[f"u{j}"]) <= TOL, (step, j)
        for i in range(k):
            assert _same(a[f"target{i}"], b[f"target{i}"]), (step, "target", i)
            assert _same(a[f"reference{i}"], b[f"reference{i}"]), (step, "reference", i)
        assert (a["pcp"] == b["pcp"]) or (np.isnan(a["pcp"]) and np.isnan(b["pcp"])), step  # same PCP node
        assert a["feasible"] == b["feasible"] and a["fallback"] == b["fallback"], step
        assert a["lookahead_steps"] == b["lookahead_steps"] and a["sweeps"] == b["sweeps"], step


@pytest.mark.parametrize("case", list(CASES))
def test_closed_loop_through_c_equals_the_compiled_python_loop(case, tmp_path):
    data = CASES[case]()
    py_rows, py_summary = _python_loop(data)
    c_rows, c_summary, scenario = _c_loop(data, tmp_path)
    _check_loops(case, py_rows, py_summary, c_rows, c_summary, scenario, tmp_path)


#: ID-VI on the same cases; Example 2's grid coarsened to 51 x 51 ((10, 10) stays a node), the UAV's is 9^3.
ID_VI_CASES = [c for c in CASES if c not in ("uav_at_command",)]


@pytest.mark.parametrize("case", ID_VI_CASES)
def test_id_vi_closed_loop_through_c_equals_the_compiled_python_loop(case, tmp_path):
    data = CASES[case]()
    if case == "skid_steer":
        data["grid"]["nodes"] = 51
    py_rows, py_summary = _python_loop(data, "id-vi")
    c_rows, c_summary, scenario = _c_loop(data, tmp_path, "id-vi")
    _check_loops(case, py_rows, py_summary, c_rows, c_summary, scenario, tmp_path)


def _check_loops(case, py_rows, py_summary, c_rows, c_summary, scenario, tmp_path):
    _assert_same_loop(py_rows, c_rows, scenario)
    assert abs(py_summary.performance_index - c_summary.performance_index) <= TOL * max(1.0, abs(py_summary.performance_index))
    assert py_summary.status == c_summary.status
    if case == "point_obstacle_no_keep_clear" and c_summary.method == "id-vmc-vi":  # the safe fallback ran, and agreed
        assert c_summary.infeasible_steps > 0
    if case == "skid_steer":  # the minimum-time pruning bound is live in this case
        assert "VMCDP_PRUNE 1" in (tmp_path / "vmcdp_controller.c").read_text()


@pytest.mark.parametrize("case", ["uav", "skid_steer", "drag_velocity"])
def test_eq40_in_c_equals_the_python_adaptation_along_the_loop(case, tmp_path):
    """Closing the loop entirely in C (vmcdp_observe updates the estimate) gives the Python loop's estimates."""
    data = CASES[case]()
    py_rows, _ = _python_loop(data)
    scenario = _scenario(data)
    controller = build_library(scenario, "id-vmc-vi", tmp_path)
    assert controller.adaptive
    system = scenario.problem.system
    x = scenario.initial_state.copy()
    for row in py_rows:
        for i in range(system.n):
            assert abs(x[i] - row[f"x{i}"]) <= TOL, (row["step"], i)
        theta_c = controller.theta
        for i in range(system.p):
            assert abs(theta_c[i] - row[f"theta{i}"]) <= TOL, (row["step"], i)
        z_d = np.array([row[f"xd{i}"] for i in range(len(system.plan_dims))])
        u, status = controller.step(x, z_d)
        assert status >= 0
        for j in range(system.m):
            assert abs(u[j] - row[f"u{j}"]) <= TOL, (row["step"], j)
        x_next = system.step(x[None], u[None], scenario.theta_true)[0]
        assert controller.observe(x, u, x_next) == row["adapt_rejected"]
        x = x_next


@pytest.mark.parametrize(("case", "method"), [("point_obstacle_no_keep_clear", "id-vmc-vi"), ("skid_steer", "id-vmc-vi"),
                                             ("point_obstacle_state_box", "id-vi")])  # fmt: skip
def test_sanitized_example_driver_reproduces_the_loop(case, method, tmp_path):
    """main.c + the controller under -fsanitize=address,undefined, fed the Python loop's states, prints its controls.

    With adaptation (Example 2) the driver's vmcdp_observe calls update the estimate as the Python loop does.
    """
    data = CASES[case]()
    rows, _ = _python_loop(data, method)
    scenario = _scenario(data)
    write_controller(scenario, method, tmp_path)
    exe = compile_sources(tmp_path, tmp_path / "driver", ["main.c", "vmcdp_controller.c"], SANITIZE_FLAGS, shared=False)
    system = scenario.problem.system
    lines = []
    for r in rows:
        lines.append(" ".join(repr(float(r[f"x{i}"])) for i in range(system.n)) + " "
                     + " ".join(repr(float(r[f"xd{i}"])) for i in range(len(system.plan_dims))))  # fmt: skip
    proc = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "runtime error" not in proc.stderr and "AddressSanitizer" not in proc.stderr
    out = [list(map(float, line.split())) for line in proc.stdout.strip().splitlines()]
    assert len(out) == len(rows)
    for r, o in zip(rows, out):
        assert all(abs(o[j] - r[f"u{j}"]) <= TOL for j in range(system.m)), r["step"]
        assert int(o[-1]) == (0 if r["feasible"] else 1)


def test_the_example_compiles_with_one_make(tmp_path):
    write_controller(_scenario(CASES["uav"]()), "id-vmc-vi", tmp_path)
    proc = subprocess.run(["make", "-s"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    run = subprocess.run([str(tmp_path / "vmcdp_controller")], input="0 0 0 2 2 1\n", capture_output=True, text=True)
    assert run.returncode == 0 and len(run.stdout.split()) == 4


@pytest.mark.parametrize("method", ["vi", "lqr", "nmpc"])
def test_methods_without_an_export_are_refused_with_a_sentence(method):
    with pytest.raises(ExportError) as info:
        controller_sources(_scenario(CASES["uav"]()), method)
    path, message = info.value.problems[0]
    assert path == "method" and method in message and "export" in message


def test_a_missing_compiler_names_what_to_install(monkeypatch):
    import vmcdp_cli.export.library as library

    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(library.shutil, "which", lambda name: None)
    with pytest.raises(CompilerNotFoundError) as info:
        find_c_compiler()
    assert "install" in str(info.value) and "gcc" in str(info.value)


def test_the_machine_running_the_tests_has_a_c_compiler():
    assert find_c_compiler()  # an error, not a skip, where CI lost its compiler


@pytest.mark.parametrize("code", ["x[0]; system(1)", "x[0] + y", "x[0] ? 1 : 2", "getenv(x[0])", "x[0] /* c */"])
def test_the_c_token_check_rejects_anything_off_the_whitelist(code):
    from vmcdp_cli.model.expression_printer import CodegenError

    with pytest.raises(CodegenError):
        check_c_tokens(code)
    assert check_c_tokens("(vmcdp_sq(x[0]) + (3.0 * sin(aux[1])))")


# ------------------------------------------------------------------------------------------- CLI
def _cli():
    from typer.testing import CliRunner

    from vmcdp_cli.cli.app import app

    return CliRunner(), app


@pytest.mark.parametrize("method", ["vi", "lqr", "nmpc"])
def test_cli_export_of_a_method_without_an_export_exits_2_with_a_sentence(method, write_config, tmp_path):
    runner, app = _cli()
    cfg = write_config(CASES["uav"]())
    result = runner.invoke(app, ["export", str(cfg), "--method", method, "--out", str(tmp_path / "c")])
    assert result.exit_code == 2
    assert f"method: {method}" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "c").exists()


def test_cli_export_writes_the_four_files_and_refuses_to_overwrite(write_config, tmp_path):
    runner, app = _cli()
    cfg = write_config(CASES["skid_steer"]())
    out = tmp_path / "c"
    result = runner.invoke(app, ["export", str(cfg), "--method", "id-vmc-vi", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == sorted(["vmcdp_controller.h", "vmcdp_controller.c", "main.c", "Makefile"])
    header = (out / "vmcdp_controller.h").read_text()
    assert "vmcdp_observe" in header and "crossed[0]: O1" in header
    again = runner.invoke(app, ["export", str(cfg), "--method", "id-vmc-vi", "--out", str(out)])
    assert again.exit_code == 2 and "--overwrite" in again.output


def test_cli_run_with_backend_c_equals_the_python_run(write_config, tmp_path):
    import pandas as pd

    runner, app = _cli()
    cfg = write_config(CASES["point_obstacle"]())
    py, c = tmp_path / "py", tmp_path / "c"
    python_run = runner.invoke(app, ["run", str(cfg), "-m", "id-vmc-vi", "--out", str(py)])
    assert python_run.exit_code in (0, 1), python_run.output  # 1: the short case may end not_reached
    result = runner.invoke(app, ["run", str(cfg), "-m", "id-vmc-vi", "--backend", "c", "--out", str(c)])
    assert result.exit_code == python_run.exit_code, result.output
    a, b = pd.read_csv(py / "summary.csv"), pd.read_csv(c / "summary.csv")
    assert a["status"][0] == b["status"][0]  # the same outcome through C
    assert abs(a["performance_index"][0] - b["performance_index"][0]) <= TOL * abs(a["performance_index"][0])
    ta, tb = pd.read_csv(py / "trajectory.csv"), pd.read_csv(c / "trajectory.csv")
    assert np.allclose(ta[["x0", "x1"]].to_numpy(), tb[["x0", "x1"]].to_numpy(), rtol=0.0, atol=TOL)
    refused = runner.invoke(app, ["run", str(cfg), "-m", "vi", "--backend", "c", "--out", str(tmp_path / "d")])
    assert refused.exit_code == 2 and "--backend: vi cannot be exported" in refused.output


def test_cli_run_with_backend_c_and_no_compiler_exits_2_naming_what_to_install(write_config, tmp_path, monkeypatch):
    import vmcdp_cli.export.library as library

    runner, app = _cli()
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(library.shutil, "which", lambda name: None)
    cfg = write_config(CASES["point_obstacle"]())
    result = runner.invoke(app, ["run", str(cfg), "-m", "id-vmc-vi", "--backend", "c", "--out", str(tmp_path / "c")])
    assert result.exit_code == 2 and "install" in result.output and "Traceback" not in result.output


def test_cli_bench_with_backend_c_adds_the_c_rows_with_their_sizes(write_config, tmp_path):
    """Functional only (3 steps, 1 repeat): the C rows are there, beside the Python ones; no timing is asserted."""
    import pandas as pd

    runner, app = _cli()
    cfg = write_config(CASES["uav"]())
    out = tmp_path / "b"
    result = runner.invoke(app, ["bench", str(cfg), "-m", "id-vmc-vi", "--backend", "c", "--steps", "3", "--repeat", "1",
                                 "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    rows = pd.read_csv(out / "bench.csv")
    assert list(rows["method"]) == ["id-vmc-vi", "id-vmc-vi (c)", "id-vmc-vi (c, timed in C)"]
    assert list(rows["backend"]) == ["python", "c", "c"]
    c_row, in_c = rows.iloc[1], rows.iloc[2]
    assert c_row["object_bytes"] > 0 and c_row["state_bytes"] > 0
    # the same loops replayed in C: as many timed steps, none on the fallback, times positive and finite
    assert in_c["timed_steps"] == c_row["timed_steps"] and in_c["replayed_fallback_steps"] == 0
    assert 0 < in_c["plan_s_min"] <= in_c["plan_s_median"] <= in_c["plan_s_max"] < np.inf
