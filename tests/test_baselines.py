"""The lqr and nmpc baselines (issue 12): references written here, agreement between methods, properties."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import sympy as sp
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.model.costs import ExpressionCost
from vmcdp_cli.errors import ConfigError, SimulationError
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.planning import make_planner
from vmcdp_cli.planning.baselines.symbolic import Linearisation, to_casadi
from vmcdp_cli.model.systems.expression import ExpressionSystem
from vmcdp_cli.model.systems.linear import LinearSystem

from .conftest import coarse_uav, load_yaml

try:
    import casadi
except ImportError:  # the nmpc extra is not installed: the LQR tests still run
    casadi = None
needs_casadi = pytest.mark.skipif(casadi is None, reason="CasADi is not installed: pip install -e '.[nmpc]'")

# a lightly damped oscillator, x+ = A x + B u (T = 0.1): open-loop unstable enough that the gain matters
A = [[1.0, 0.1], [-0.1, 1.02]]
B = [[0.0], [0.1]]


def linear_config(x0, u_max=100.0, methods=("lqr",), horizon=3.0, nmpc=None, obstacles=(), system=None, q=(1.0, 1.0),
                  r=(0.1,), command=(0.0, 0.0), grid=(-5.0, 5.0)):  # fmt: skip
    """A small linear-quadratic problem (grid and PCP only satisfy the schema; the baselines use neither)."""
    n = len(x0)
    data = {
        "name": "lq",
        "system": system or {"kind": "linear", "A": A, "B": B, "u_lower": [-u_max], "u_upper": [u_max]},
        "cost": {"kind": "quadratic", "Q": list(q), "R": list(r)},
        "constraints": {"obstacles": [dict(o) for o in obstacles]},
        "grid": {"lower": [grid[0]] * n, "upper": [grid[1]] * n, "nodes": 11},
        "pcp": {"nodes": 11, "v_max": 1.0},
        "command": {"steps": [{"t": 0.0, "value": list(command)}]},
        "simulation": {"dt": 0.1, "horizon": horizon, "initial_state": list(x0), "max_off_grid_steps": 1000},
        "methods": list(methods),
    }
    if nmpc:
        data["nmpc"] = nmpc
    return data


def closed_loop(data, method):
    rows = []
    scenario = build_scenario(parse_config(data))
    summary = simulate(scenario, method, rows.append)
    n, m = scenario.problem.system.n, scenario.problem.system.m
    x = np.array([[r[f"x{i}"] for i in range(n)] for r in rows])
    u = np.array([[r[f"u{j}"] for j in range(m)] for r in rows])
    return x, u, summary, rows


def riccati_by_iteration(a, b, q, r, sweeps=20000):
    """Brute-force reference: the Riccati difference equation iterated to its fixed point."""
    p = q.copy()
    for _ in range(sweeps):
        k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        p_new = q + a.T @ p @ (a - b @ k)
        if np.max(np.abs(p_new - p)) < 1e-14:
            break
        p = p_new
    return np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)


def test_lqr_on_a_linear_system_is_the_riccati_closed_loop():
    x0 = np.array([0.3, -0.2])
    x, u, summary, _ = closed_loop(linear_config(x0), "lqr")
    a, b = np.array(A), np.array(B)
    k = riccati_by_iteration(a, b, 0.1 * np.eye(2), 0.1 * np.array([[0.1]]))
    ref = [x0]
    for _ in range(len(x) - 1):
        ref.append((a - b @ k) @ ref[-1])
    np.testing.assert_allclose(x, np.array(ref), atol=1e-10)
    np.testing.assert_allclose(u, -(np.array(ref) @ k.T), atol=1e-10)
    assert np.linalg.norm(x[-1]) < 0.2 * np.linalg.norm(x0)  # the gain actually regulates


def test_lqr_holds_a_nonzero_equilibrium_command():
    # (I - A) x_d is in the range of B for x_d = (1, 0): u_ss = G^+(x_d - A x_d) holds it exactly
    x, _, summary, rows = closed_loop(linear_config([0.0, 0.0], command=(1.0, 0.0), horizon=20.0), "lqr")
    assert abs(rows[-1]["x0"] - 1.0) < 1e-6 and abs(rows[-1]["x1"]) < 1e-6


def test_lqr_reads_the_weights_of_a_quadratic_expression_cost():
    data = linear_config([0.3, -0.2], q=(2.0, 0.5), r=(0.1,))
    x_ref, u_ref, *_ = closed_loop(data, "lqr")
    data["cost"] = {"kind": "expression", "state": "2 * (x0_d - x0)**2 + 0.5 * (x1 - x1_d)**2 + 3",
                    "control": "0.1 * u0**2"}  # fmt: skip
    x, u, *_ = closed_loop(data, "lqr")
    np.testing.assert_allclose(x, x_ref, atol=1e-12)
    np.testing.assert_allclose(u, u_ref, atol=1e-12)
    for state, control in (("(x0_d - x0)**2 + x1**2", "u0**2"), ("(x0_d - x0)**4", "u0**2"),
                           ("(x0_d - x0)**2", "(u0 - 1)**2"), ("abs(x0_d - x0)", "u0**2")):  # fmt: skip
        data["cost"] = {"kind": "expression", "state": state, "control": control}
        with pytest.raises(ConfigError, match="quadratic in the state error and the control"):
            parse_config(data)


@needs_casadi
def test_nmpc_matches_lqr_without_active_constraints():
    x0 = [0.3, -0.2]
    nmpc = {"horizon": 60, "terminal_weight": 1.0, "tol": 1e-10}
    x_lqr, u_lqr, *_ = closed_loop(linear_config(x0, horizon=1.0), "lqr")
    x_mpc, u_mpc, summary, _ = closed_loop(linear_config(x0, horizon=1.0, nmpc=nmpc), "nmpc")
    assert summary.infeasible_steps == 0 and summary.all_converged
    # finite horizon 60 against infinite horizon: the difference decays like the closed-loop modes^60
    np.testing.assert_allclose(u_mpc, u_lqr, atol=1e-5)
    np.testing.assert_allclose(x_mpc, x_lqr, atol=1e-6)


@needs_casadi
def test_nmpc_one_step_horizon_is_the_analytic_minimiser_with_its_terminal_weight():
    # N = 1: min_u T (x'Qx + u'Ru) + w T (Ax + Bu)'Q(Ax + Bu)  =>  u = -(R + w B'QB)^-1 w B'QA x
    x0 = np.array([0.3, -0.2])
    a, b, q, r, w = np.array(A), np.array(B), np.eye(2), np.array([[0.1]]), 4.0
    _, u, *_ = closed_loop(linear_config(x0, horizon=0.1, nmpc={"horizon": 1, "terminal_weight": w}), "nmpc")
    want = -np.linalg.solve(r + w * b.T @ q @ b, w * b.T @ q @ a @ x0)
    np.testing.assert_allclose(u[0], want, rtol=1e-7, atol=1e-10)


@needs_casadi
def test_nmpc_respects_an_active_control_bound():
    u_max = 0.5
    x, u, summary, _ = closed_loop(linear_config([3.0, -2.0], u_max=u_max, horizon=2.0), "nmpc")
    assert np.all(np.abs(u) <= u_max + 1e-12)
    assert np.sum(np.abs(np.abs(u[:, 0]) - u_max) < 1e-6) >= 3  # the bound is active, not just respected
    _, u_free, *_ = closed_loop(linear_config([3.0, -2.0], horizon=2.0), "lqr")
    assert np.max(np.abs(u_free)) > 2 * u_max  # without the bound the optimal control would exceed it


@needs_casadi
def test_nmpc_keeps_the_closed_loop_outside_an_obstacle():
    # planar single integrator from (0, 0) to (4, 0); a disc sits just off the straight line
    system = {"kind": "linear", "A": [[1, 0], [0, 1]], "B": [[0.1, 0], [0, 0.1]], "u_lower": [-2, -2],
              "u_upper": [2, 2]}  # fmt: skip
    obstacle = {"center": [2.0, 0.1], "radius": 0.8, "name": "D"}
    data = linear_config([0.0, 0.0], system=system, obstacles=[obstacle], command=(4.0, 0.0), horizon=6.0,
                         r=(0.01, 0.01), nmpc={"horizon": 15})  # fmt: skip
    x, u, summary, rows = closed_loop(data, "nmpc")
    assert summary.min_clearance["D"] >= 0.0  # segments between the samples included
    assert np.linalg.norm(x[-1] - [4.0, 0.0]) < 0.05  # and it still gets there
    # the straight line would have crossed the disc: the constraint did the work
    assert np.min(np.hypot(x[:, 0] - 2.0, x[:, 1] - 0.1)) < 0.8 + 0.1
    data["nmpc"]["obstacle_margin"] = 0.25
    x, _, summary, _ = closed_loop(data, "nmpc")
    assert 0.25 <= summary.min_clearance["D"] < 0.25 + 0.1  # the margin is kept, and used


@needs_casadi
def test_nmpc_on_example_2_arrives_without_collision():
    data = load_yaml("skid_steer.yaml")
    data["methods"] = ["nmpc"]
    _, _, summary, _ = closed_loop(data, "nmpc")
    assert summary.reached and summary.arrival_time < 12.0
    assert min(summary.min_clearance.values()) >= 0.0
    assert summary.infeasible_steps == 0


@needs_casadi
def test_target_is_the_predicted_next_state_for_adaptation(rng):
    scenario = build_scenario(parse_config(coarse_uav(methods=["lqr", "nmpc"])))
    system, theta = scenario.problem.system, scenario.theta_initial
    for method in ("lqr", "nmpc"):
        planner = make_planner(method, scenario.problem)
        x = rng.uniform(-0.5, 2.5, 3)
        u, info = planner.plan(x, scenario.command(0.0), theta)
        np.testing.assert_allclose(info.target, system.step(x[None], u[None], theta)[0], atol=1e-12)


@needs_casadi
def test_example_1_known_model_nmpc_is_at_least_as_good_as_lqr():
    data = coarse_uav(horizon=3.0, methods=["lqr", "nmpc"])
    data["adaptation"]["enabled"] = False
    data["adaptation"]["initial_estimate"] = data["adaptation"]["true_values"]
    index = {m: closed_loop(data, m)[2].performance_index for m in ("lqr", "nmpc")}
    # NMPC minimises the index itself (with the control box) over its horizon; LQR clips an unconstrained law
    assert index["nmpc"] <= index["lqr"] * (1 + 1e-3)
    assert (index["lqr"] - index["nmpc"]) / index["nmpc"] < 0.05


# ------------------------------------------------------------------ translation
def _expression_system():
    return ExpressionSystem.from_expressions(
        ["p", "h"], ["v", "w"], ["k"], {"c": 0.5},
        ["p + T * c * sin(h) * k", "h + T * atan2(p, 1 + h**2)"],
        [["T * exp(-abs(h)) / (1 + k**2)", "0"], ["T * max(p, 0.1) * min(h, 2)", "T * sqrt(1 + p**2)"]],
        [-1, -1], [1, 1], 0.1,
    )  # fmt: skip


@needs_casadi
def test_expression_cost_translation_equals_numpy(rng):
    cost = ExpressionCost(
        "(p - p_d)**2 + sin(h)**2 * exp(-abs(p)) + max(p, h) - min(p_d, 1) + atan2(h, 2) + sqrt(1 + p**2) / c",
        "v**2 + 0.5 * abs(w) ** 3 + cosh(w) - log(1 + v**2)", 0.1, (0,), ["p", "h"], ["v", "w"], {"c": 2.0},
    )  # fmt: skip
    xs, zs, us = casadi.SX.sym("x", 2), casadi.SX.sym("z", 1), casadi.SX.sym("u", 2)
    sym = cost.symbolic_cost()
    mapping = {s: xs[i] for i, s in enumerate(sym.x)} | {sym.z_d[0]: zs[0]}
    lx = casadi.Function("lx", [xs, zs], [to_casadi(sym.state_part, mapping)])
    lu = casadi.Function("lu", [us], [to_casadi(sym.control_part, {s: us[j] for j, s in enumerate(sym.u)})])
    x = rng.uniform(-3, 3, (50, 2))
    z = rng.uniform(-3, 3, 50)
    u = rng.uniform(-3, 3, (50, 2))
    got_x = np.array([float(lx(x[i], z[i])) for i in range(50)])
    want_x = np.array([cost.state_part(x[i : i + 1], z[i : i + 1])[0] for i in range(50)])
    np.testing.assert_allclose(got_x, want_x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose([float(lu(ui)) for ui in u], cost.control_part(u), rtol=1e-12, atol=1e-12)


@needs_casadi
def test_symbolic_models_equal_the_numpy_systems(rng, uav_scenario):
    skid = build_scenario(parse_config(load_yaml("skid_steer.yaml"))).problem.system
    cases = [
        (uav_scenario.problem.system, np.array([0.09, 0.05, 0.3, 0.01, 0.01, -0.02])),
        (skid, np.array([-0.05])),
        (_expression_system(), np.array([0.7])),
        (LinearSystem([[1.0, 0.1], [-0.2, 0.9]], [[0.005], [0.1]], [-1.0], [1.0], 0.1), np.zeros(0)),
    ]
    for system, theta in cases:
        model = system.symbolic_model()
        xs, us, ts = casadi.SX.sym("x", system.n), casadi.SX.sym("u", system.m), casadi.SX.sym("t", system.p)
        mapping = {s: xs[i] for i, s in enumerate(model.x)} | {s: us[j] for j, s in enumerate(model.u)}
        mapping |= {s: ts[k] for k, s in enumerate(model.theta)}
        step = casadi.Function("f", [xs, us, ts], [casadi.vertcat(*[to_casadi(e, mapping) for e in model.next_state])])
        for _ in range(10):
            x, u = rng.uniform(-1.5, 1.5, system.n), rng.uniform(-1, 1, system.m)
            want = system.step(x[None], u[None], theta)[0]
            np.testing.assert_allclose(np.asarray(step(x, u, theta)).ravel(), want, rtol=1e-12, atol=1e-13)


@needs_casadi
def test_linearisation_backends_agree_with_finite_differences(rng, uav_scenario):
    for system, theta in ((uav_scenario.problem.system, uav_scenario.theta_true), (_expression_system(), [0.7])):
        theta = np.asarray(theta, dtype=float)
        model = system.symbolic_model()
        by_casadi, by_sympy = Linearisation(model, "casadi"), Linearisation(model, "sympy")
        for _ in range(12):  # both sides of the min/max kinks of the expression system
            x, u = rng.uniform(-1.5, 2.5, system.n), rng.uniform(-1, 1, system.m)
            a_c, b_c = by_casadi(x, u, theta)
            a_s, b_s = by_sympy(x, u, theta)
            np.testing.assert_allclose(a_c, a_s, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(b_c, b_s, rtol=1e-12, atol=1e-12)
            h = 1e-6
            fd = np.column_stack([
                (system.step((x + h * e)[None], u[None], theta)[0] - system.step((x - h * e)[None], u[None], theta)[0])
                / (2 * h) for e in np.eye(system.n)
            ])  # fmt: skip
            np.testing.assert_allclose(a_c, fd, atol=1e-6)
            np.testing.assert_allclose(b_c, system.input_matrix(x[None], theta)[0], atol=1e-14)


@needs_casadi
def test_translation_refuses_nodes_outside_the_allow_list():
    from vmcdp_cli.planning.baselines.symbolic import TranslationError

    x = sp.Symbol("x_0", real=True)
    with pytest.raises(TranslationError, match="gamma"):
        to_casadi(sp.gamma(x), {x: casadi.SX.sym("x")})
    with pytest.raises(TranslationError, match="unknown symbol"):
        to_casadi(x + sp.Symbol("y"), {x: casadi.SX.sym("x")})


# --------------------------------------------------------------- refusals
def test_lqr_refuses_minimum_time_with_the_reason(write_config, tmp_path):
    data = load_yaml("skid_steer.yaml")
    data["methods"] = ["lqr"]
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    assert exc.value.problems[0][0] == "methods.0" and "minimum-time" in exc.value.problems[0][1]
    result = CliRunner().invoke(app, ["run", str(write_config(load_yaml("skid_steer.yaml"))), "-m", "lqr",
                                      "--out", str(tmp_path / "r")])  # fmt: skip
    assert result.exit_code == 2 and "quadratic cost" in result.output
    assert not (tmp_path / "r").exists()


def test_nmpc_without_casadi_is_a_clear_config_error(monkeypatch, write_config, tmp_path):
    scenario = build_scenario(parse_config(coarse_uav()))
    monkeypatch.setitem(sys.modules, "casadi", None)  # `import casadi` now raises ImportError
    with pytest.raises(ConfigError, match=r"pip install -e '\.\[nmpc\]'"):
        make_planner("nmpc", scenario.problem)
    with pytest.raises(ConfigError) as exc:
        parse_config(coarse_uav(methods=["id-vmc-vi", "nmpc"]))
    assert exc.value.problems == [("methods.1", exc.value.problems[0][1])] and "CasADi" in str(exc.value)
    result = CliRunner().invoke(app, ["run", str(write_config(coarse_uav())), "-m", "nmpc",
                                      "--out", str(tmp_path / "r")])  # fmt: skip
    assert result.exit_code == 2 and ".[nmpc]" in result.output and "Traceback" not in result.output


# ------------------------------------------------------------------ reports
@needs_casadi
def test_compare_table_and_plots_show_the_baselines_without_paper_columns(tmp_path):
    import pandas as pd

    from vmcdp_cli.experiment.compare import build_table
    from vmcdp_cli.experiment.paper import load_paper
    from vmcdp_cli.plots.run import plot_directory
    from vmcdp_cli.experiment.runner import run_experiment

    from .conftest import CONFIGS

    from .conftest import SMOKE_TARGET_TOL

    scenario = build_scenario(parse_config(coarse_uav(horizon=0.5, methods=["lqr", "nmpc"], target_tol=SMOKE_TARGET_TOL)))
    run_experiment(scenario, ["lqr", "nmpc"], tmp_path / "run")
    summary = pd.read_csv(tmp_path / "run" / "summary.csv")
    # an ID-VMC-VI row to take ratios against (its numbers are not under test here)
    ref = summary.iloc[[0]].assign(method="id-vmc-vi", plan_s_mean=2e-5, table_bytes=1000, peak_bytes=2000,
                                   status="complete", reached=True)  # a reference that did its task
    summary = pd.concat([ref, summary], ignore_index=True)
    paper = load_paper(CONFIGS / "uav.yaml", "table1")
    table, lines, _ = build_table(summary, {m: "test" for m in summary["method"]}, paper, scenario)
    header = lines[0]
    assert "ID-VMC-VI (paper)" in header and "NMPC (vmcdp)" in header and "LQR (vmcdp)" in header
    assert "NMPC (paper)" not in header and "LQR (paper)" not in header
    assert all(line.count("|") == header.count("|") for line in lines)  # every row has one cell per column
    by = summary.set_index("method")
    for m in ("lqr", "nmpc"):
        sel = table[(table["method"] == m) & (table["metric"] == "time_ratio_to_id-vmc-vi")]
        assert list(sel["source"]) == ["vmcdp"]
        assert sel["value"].iloc[0] == pytest.approx(by.loc[m, "plan_s_mean"] / 2e-5, rel=1e-12)
    assert not ((table["method"].isin(["lqr", "nmpc"])) & (table["source"] == "paper")).any()
    written = plot_directory(tmp_path / "run")
    assert {p.name for p in written} >= {"fig1_states.png", "fig2_controls.png", "fig3_param_error.png"}


def test_scaling_study_refuses_the_baselines_cleanly():
    from vmcdp_cli.experiment.bench import scaling_study

    with pytest.raises(ConfigError, match="no grid"):
        scaling_study(parse_config(coarse_uav()), ["id-vmc-vi", "lqr"], steps=2)


@needs_casadi
def test_nmpc_falls_back_on_the_previous_plan_then_fails_cleanly():
    scenario = build_scenario(parse_config(linear_config([0.3, -0.2], nmpc={"horizon": 3})))
    planner = make_planner("nmpc", scenario.problem)
    x, z_d, theta = np.array([0.3, -0.2]), np.zeros(2), np.zeros(0)
    u0, info = planner.plan(x, z_d, theta)
    assert info.feasible and info.converged
    plan_u = planner._split(planner._guess)[1]  # the previous plan, shifted: its next controls first
    real = planner.solver

    class Failing:  # IPOPT giving up with a point that violates the dynamics
        def __call__(self, **kw):
            out = real(**kw)
            return {"x": out["x"] * np.nan, "g": out["g"]}

        def stats(self):
            return {"success": False, "return_status": "Restoration_Failed", "iter_count": 7}

    planner.solver = Failing()
    for i in range(3):
        u, info = planner.plan(x, z_d, theta)
        assert not info.feasible and info.extra["ipopt_status"] == "Restoration_Failed"
        np.testing.assert_allclose(u, plan_u[min(i, 2)], atol=1e-12)
    with pytest.raises(SimulationError, match="no feasible plan .*4 steps in a row"):
        planner.plan(x, z_d, theta)


@needs_casadi
def test_nmpc_failing_at_the_first_step_exits_1_without_a_traceback(write_config, tmp_path):
    system = {"kind": "linear", "A": [[1, 0], [0, 1]], "B": [[0.1, 0], [0, 0.1]], "u_lower": [-2, -2],
              "u_upper": [2, 2]}  # fmt: skip
    data = linear_config([0.0, 0.0], system=system, obstacles=[{"center": [2.0, 0.1], "radius": 0.8}],
                         command=(4.0, 0.0), r=(0.01, 0.01), nmpc={"horizon": 40, "max_iter": 1},
                         methods=["nmpc"])  # fmt: skip
    result = CliRunner().invoke(app, ["run", str(write_config(data)), "--out", str(tmp_path / "r")])
    assert result.exit_code == 1, result.output
    assert "nmpc: IPOPT found no feasible plan" in result.output and "Traceback" not in result.output


def test_every_registered_method_has_a_label_and_a_line_style():
    from vmcdp_cli.experiment import compare
    from vmcdp_cli.plots import run as plotting
    from vmcdp_cli.spec.schema import ConfigSpec
    from vmcdp_cli.planning import METHODS

    assert {"lqr", "nmpc"} <= set(METHODS)
    for m in METHODS:
        assert m in compare.LABEL and m in compare.ORDER
        assert m in plotting.METHOD_STYLE and m in plotting.METHOD_LABEL and m in plotting.METHOD_ORDER
    styles = [repr(sorted(plotting.METHOD_STYLE[m].items())) for m in METHODS]
    assert len(set(styles)) == len(styles)  # distinguishable lines
    # the config's methods follow the registry
    assert ConfigSpec.model_json_schema()["properties"]["methods"]["items"]["enum"] == list(METHODS)
