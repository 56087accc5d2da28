"""The NMPC solvers besides IPOPT (issue 28): FATROP and the real-time iteration (RTI).

References: IPOPT on the same NLP (agreement between methods), the discrete algebraic Riccati
equation solved by scipy.linalg.solve_discrete_are (the infinite-horizon LQR gain
K = (R + B'PB)^-1 B'PA, e.g. Anderson & Moore, Optimal Control: Linear Quadratic Methods, 1990,
ch. 2-3), and properties (clearance, fallback counts, exit codes).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.errors import ConfigError, SimulationError
from vmcdp_cli.methods import METHOD_LABELS, METHOD_NAMES, NMPC_NAMES
from vmcdp_cli.planning import make_planner

from .conftest import SMOKE_TARGET_TOL, coarse_uav, load_yaml
from .test_baselines import A, B, closed_loop, linear_config

casadi = pytest.importorskip("casadi", reason="CasADi is not installed: pip install -e '.[nmpc]'")

QP_SOLVERS = ("hpipm", "qpoases", "osqp")
SINGLE_INTEGRATOR = {"kind": "linear", "A": [[1, 0], [0, 1]], "B": [[0.1, 0], [0, 0.1]], "u_lower": [-2, -2],
                     "u_upper": [2, 2]}  # fmt: skip
DISC = {"center": [2.0, 0.1], "radius": 0.8, "name": "D"}


def rti(data: dict, qp: str) -> dict:
    data = dict(data, methods=["nmpc-rti"])
    data["nmpc"] = dict(data.get("nmpc") or {}, qp_solver=qp)
    return data


# ------------------------------------------------------------------ agreement with IPOPT
def test_fatrop_first_control_equals_ipopt_and_fatrop_sees_the_stages(rng):
    scenario = build_scenario(parse_config(coarse_uav(methods=["nmpc", "nmpc-fatrop"])))
    ipopt, fatrop = make_planner("nmpc", scenario.problem), make_planner("nmpc-fatrop", scenario.problem)
    theta, z_d = scenario.theta_initial, scenario.command(0.0)
    for _ in range(3):
        x = rng.uniform(-0.5, 2.5, 3)
        ipopt.reset()
        fatrop.reset()
        u_ipopt, info_ipopt = ipopt.plan(x, z_d, theta)
        u_fatrop, info_fatrop = fatrop.plan(x, z_d, theta)
        assert info_ipopt.converged and info_fatrop.converged
        # both converge to tol = 1e-8 on the same NLP: the first controls agree far below the control scale (1)
        np.testing.assert_allclose(u_fatrop, u_ipopt, atol=1e-6)
    stats = fatrop.solver.stats()  # CasADi found the stage structure (N stages, not one general NLP)
    horizon = scenario.problem.nmpc.horizon
    assert stats["N"] == horizon and list(stats["nx"]) == [3] * (horizon + 1)
    assert list(stats["nu"]) == [3] * horizon + [0]


@pytest.mark.parametrize("qp", QP_SOLVERS)
def test_rti_closed_loop_tracks_ipopt_on_example_1(qp):
    # Example 1 (coarse, 30 steps): RTI linearises at the shifted previous solution, which is nearly optimal
    # for the next step, so one QP per step stays within 1e-5 of IPOPT's converged controls (measured ~1.3e-6);
    # linearising at the unshifted previous solution instead drifts by ~1.6e-4
    data = coarse_uav(horizon=3.0, methods=["nmpc"])
    _, u_ipopt, *_ = closed_loop(data, "nmpc")
    _, u_rti, summary, rows = closed_loop(rti(data, qp), "nmpc-rti")
    assert summary.infeasible_steps == 0 and summary.all_converged
    np.testing.assert_allclose(u_rti, u_ipopt, atol=1e-5)
    assert rows[1]["plan_violation"] > 0  # an RTI iterate is not a converged NLP solution, and says so
    assert max(r["plan_violation"] for r in rows) < 1e-3


@pytest.mark.parametrize("qp", QP_SOLVERS)
def test_rti_on_a_linear_system_is_the_lqr_closed_loop(qp):
    # linear dynamics, quadratic cost, no active bound: each RTI QP is the MPC problem itself; with N = 60
    # the finite-horizon MPC equals the infinite-horizon LQR up to the closed-loop modes^60
    x0 = np.array([0.3, -0.2])
    data = linear_config(x0, horizon=1.0, nmpc={"horizon": 60, "tol": 1e-10})
    x, u, summary, _ = closed_loop(rti(data, qp), "nmpc-rti")
    a, b, dt = np.array(A), np.array(B), 0.1
    q, r = dt * np.eye(2), dt * np.array([[0.1]])  # the stage cost T (x'Qx + u'Ru) of linear_config
    p = solve_discrete_are(a, b, q, r)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    ref = [x0]
    for _ in range(len(x) - 1):
        ref.append((a - b @ k) @ ref[-1])
    ref = np.array(ref)
    assert summary.infeasible_steps == 0 and summary.all_converged
    np.testing.assert_allclose(u, -ref @ k.T, atol=1e-5)
    np.testing.assert_allclose(x, ref, atol=1e-6)


def test_rti_respects_an_active_control_bound_like_ipopt():
    data = linear_config([3.0, -2.0], u_max=0.5, horizon=2.0)
    _, u_ipopt, *_ = closed_loop(data, "nmpc")
    _, u_rti, *_ = closed_loop(rti(data, "hpipm"), "nmpc-rti")
    assert np.all(np.abs(u_rti) <= 0.5 + 1e-12) and np.sum(np.abs(np.abs(u_rti[:, 0]) - 0.5) < 1e-6) >= 3
    np.testing.assert_allclose(u_rti, u_ipopt, atol=1e-6)  # a linear-quadratic QP with bounds is the NLP


# ------------------------------------------------------------------ obstacles
@pytest.mark.parametrize("method,qp", [("nmpc-fatrop", None), *[("nmpc-rti", q) for q in QP_SOLVERS]])
def test_each_solver_keeps_the_closed_loop_outside_an_obstacle(method, qp):
    data = linear_config([0.0, 0.0], system=SINGLE_INTEGRATOR, obstacles=[DISC], command=(4.0, 0.0), horizon=6.0,
                         r=(0.01, 0.01), nmpc={"horizon": 15}, methods=[method])  # fmt: skip
    if qp:
        data = rti(data, qp)
    x, _, summary, rows = closed_loop(data, method)
    assert summary.min_clearance["D"] >= 0.0 and summary.violating_steps == 0
    assert np.linalg.norm(x[-1] - [4.0, 0.0]) < 0.05
    assert np.min(np.hypot(x[:, 0] - 2.0, x[:, 1] - 0.1)) < 0.8 + 0.1  # the disc was in the way
    assert all(np.isfinite(r["plan_violation"]) for r in rows)


@pytest.mark.parametrize("method", ["nmpc-fatrop", "nmpc-rti"])
def test_each_solver_on_example_2_arrives_without_collision(method):
    data = load_yaml("skid_steer.yaml")
    data["methods"] = [method]
    _, _, summary, _ = closed_loop(data, method)
    assert summary.reached and summary.arrival_time < 12.0
    assert min(summary.min_clearance.values()) >= 0.0 and summary.violating_steps == 0


# ------------------------------------------------------------------ failures and fallback
def test_rti_failed_qp_falls_back_on_the_previous_plan_then_fails_cleanly():
    scenario = build_scenario(parse_config(rti(linear_config([0.3, -0.2], nmpc={"horizon": 3}), "hpipm")))
    planner = make_planner("nmpc-rti", scenario.problem)
    x, z_d, theta = np.array([0.3, -0.2]), np.zeros(2), np.zeros(0)
    planner.plan(x, z_d, theta)
    _, info = planner.plan(x, z_d, theta)  # a real RTI step: one QP
    assert info.feasible and info.converged and info.sweeps == 1
    plan_u = planner._split(planner._guess)[1]

    class Failing:  # the QP plugin giving up with a useless point
        def __call__(self, **kw):
            return {"x": np.full(kw["g"].shape[0], np.nan)}

        def stats(self):
            return {"success": False, "return_status": "MAX_ITER"}

    planner.qp = Failing()
    for i in range(3):
        u, info = planner.plan(x, z_d, theta)
        assert not info.feasible and not info.converged and info.extra["fallback"] == "previous_plan"
        assert "MAX_ITER" in info.extra["sqp_rti_status"] and info.extra["plan_violation"] == np.inf
        np.testing.assert_allclose(u, plan_u[min(i, 2)], atol=1e-12)
    with pytest.raises(SimulationError, match="nmpc-rti: the real-time iteration found no feasible plan .*4 steps"):
        planner.plan(x, z_d, theta)


def test_fallback_steps_are_counted_in_the_summary(monkeypatch):
    from vmcdp_cli.planning.baselines.nmpc_rti import RTINMPCPlanner

    real = RTINMPCPlanner._solve
    calls = {"n": 0}

    def every_third_fails(self, guess, params):
        calls["n"] += 1
        w, g, ok, status, it = real(self, guess, params)
        return (w * np.nan, g, False, "forced", it) if calls["n"] % 3 == 0 else (w, g, ok, status, it)

    monkeypatch.setattr(RTINMPCPlanner, "_solve", every_third_fails)
    _, _, summary, rows = closed_loop(rti(linear_config([0.3, -0.2], horizon=1.2), "hpipm"), "nmpc-rti")
    failed = [r for r in rows if not r["feasible"]]
    assert summary.infeasible_steps == len(failed) == 4 and summary.nonconverged_steps == 4
    assert {r["fallback"] for r in failed} == {"previous_plan"}


# ------------------------------------------------------------------ configuration
def test_nmpc_solver_selects_the_planner_and_the_pinned_methods_ignore_it():
    from vmcdp_cli.planning.baselines.nmpc import NMPCPlanner
    from vmcdp_cli.planning.baselines.nmpc_fatrop import FatropNMPCPlanner
    from vmcdp_cli.planning.baselines.nmpc_rti import RTINMPCPlanner

    for solver, cls in (("ipopt", NMPCPlanner), ("fatrop", FatropNMPCPlanner), ("sqp_rti", RTINMPCPlanner)):
        problem = build_scenario(parse_config(linear_config([0.3, -0.2], nmpc={"solver": solver}))).problem
        assert type(make_planner("nmpc", problem)) is cls
        assert type(make_planner("nmpc-fatrop", problem)) is FatropNMPCPlanner
        assert type(make_planner("nmpc-rti", problem)) is RTINMPCPlanner
    # default: IPOPT, as before issue 28
    assert type(make_planner("nmpc", build_scenario(parse_config(linear_config([0.0, 0.0]))).problem)) is NMPCPlanner


def test_registry_gives_every_nmpc_row_a_label_and_the_tables_their_order():
    from vmcdp_cli.experiment import compare
    from vmcdp_cli.plots import run as plotting

    assert NMPC_NAMES == ("nmpc", "nmpc-fatrop", "nmpc-rti")
    assert [METHOD_LABELS[m] for m in NMPC_NAMES] == ["NMPC", "NMPC-FATROP", "NMPC-RTI"]
    assert compare.ORDER == plotting.METHOD_ORDER == METHOD_NAMES
    assert compare.LABEL == plotting.METHOD_LABEL == METHOD_LABELS


@pytest.mark.parametrize(
    "nmpc,methods,field",
    [
        ({"qp_solver": "osqp"}, ["nmpc"], "nmpc.qp_solver"),  # a QP solver where no QP is solved
        ({"qp_solver": "osqp", "solver": "fatrop"}, ["nmpc", "nmpc-fatrop"], "methods.1"),  # FATROP twice
        ({"solver": "sqp_rti"}, ["nmpc-rti", "nmpc"], "methods.1"),  # the RTI twice
        ({"solver": "cplex"}, ["nmpc"], "nmpc.solver"),
        ({"qp_solver": "gurobi"}, ["nmpc-rti"], "nmpc.qp_solver"),
    ],
)
def test_wrong_solver_settings_name_the_field(nmpc, methods, field):
    with pytest.raises(ConfigError) as exc:
        parse_config(linear_config([0.0, 0.0], nmpc=nmpc, methods=methods))
    assert field in [path for path, _ in exc.value.problems], exc.value.problems


@pytest.mark.parametrize(
    "nmpc,method,missing,field,sentence",
    [
        ({}, "nmpc-fatrop", ("nlpsol", "fatrop"), "methods.0", "casadi.has_nlpsol('fatrop') is False"),
        ({"solver": "fatrop"}, "nmpc", ("nlpsol", "fatrop"), "nmpc.solver", "casadi.has_nlpsol('fatrop') is False"),
        ({}, "nmpc-rti", ("conic", "hpipm"), "nmpc.qp_solver", "casadi.has_conic('hpipm') is False"),
        ({"qp_solver": "qpoases"}, "nmpc-rti", ("conic", "qpoases"), "nmpc.qp_solver", "has_conic('qpoases')"),
        ({}, "nmpc-rti", ("nlpsol", "ipopt"), "methods.0", "solves its first step with it"),  # IPOPT starts the RTI
    ],
)
def test_a_solver_missing_from_casadi_exits_2_with_a_sentence(
    monkeypatch, write_config, tmp_path, nmpc, method, missing, field, sentence
):  # fmt: skip
    kind, name = missing
    real = getattr(casadi, f"has_{kind}")
    monkeypatch.setattr(casadi, f"has_{kind}", lambda plugin: plugin != name and real(plugin))
    data = linear_config([0.3, -0.2], nmpc=nmpc, methods=[method])
    with pytest.raises(ConfigError) as exc:
        parse_config(data)
    assert [p for p, _ in exc.value.problems] == [field] and sentence in str(exc.value)
    result = CliRunner().invoke(app, ["run", str(write_config(data)), "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and sentence in result.output and "Traceback" not in result.output
    assert not (tmp_path / "r").exists()
    # a planner built directly (library use, no config check) refuses the same way
    scenario = build_scenario(parse_config(linear_config([0.3, -0.2], methods=["lqr"])))
    problem = scenario.problem
    import dataclasses

    settings = dataclasses.replace(problem.nmpc, solver=nmpc.get("solver", problem.nmpc.solver),
                                   qp_solver=nmpc.get("qp_solver", problem.nmpc.qp_solver))  # fmt: skip
    with pytest.raises(ConfigError, match=sentence.replace("(", r"\(").replace(")", r"\)")):
        make_planner(method, dataclasses.replace(problem, nmpc=settings))


def test_qpoases_banner_stays_out_of_the_cli_output(write_config, tmp_path):
    data = rti(linear_config([0.3, -0.2], horizon=0.3), "qpoases")
    data["simulation"]["target_tol"] = SMOKE_TARGET_TOL  # a 0.3 s run need not reach: this test is about the output
    result = CliRunner().invoke(app, ["run", str(write_config(data)), "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert "qpOASES" not in result.output


def test_psd_projection_of_the_stage_blocks(rng):
    from vmcdp_cli.planning.baselines.nmpc_rti import psd_blocks

    sizes = [3, 2]
    blocks = [rng.normal(size=(s, s)) for s in sizes]
    h = np.zeros((5, 5))
    h[:3, :3], h[3:, 3:] = blocks[0] + blocks[0].T, blocks[1] @ blocks[1].T  # indefinite, PSD
    out = psd_blocks(h, sizes)
    assert np.all(out[:3, 3:] == 0) and np.all(out[3:, :3] == 0)
    np.testing.assert_allclose(out[3:, 3:], h[3:, 3:], atol=1e-12)  # a PSD block is kept
    values = np.linalg.eigvalsh(out[:3, :3])
    assert values.min() >= -1e-12
    # nearest PSD matrix in the Frobenius norm: no random PSD matrix is closer (brute-force check)
    best = np.linalg.norm(out[:3, :3] - h[:3, :3])
    for _ in range(200):
        m = rng.normal(size=(3, 3))
        assert np.linalg.norm(m @ m.T - h[:3, :3]) >= best - 1e-12


def test_rti_with_an_expression_cost_takes_the_projected_hessian_and_matches_the_quadratic_cost():
    # the same cost written as an expression: its Hessian goes through the PSD projection (already PSD
    # here, so unchanged) and the closed loop equals the quadratic cost's
    data = rti(linear_config([0.3, -0.2], horizon=1.0, q=(2.0, 0.5), r=(0.1,)), "hpipm")
    _, u_quadratic, *_ = closed_loop(data, "nmpc-rti")
    data["cost"] = {"kind": "expression", "state": "2 * (x0_d - x0)**2 + 0.5 * (x1 - x1_d)**2",
                    "control": "0.1 * u0**2"}  # fmt: skip
    scenario = build_scenario(parse_config(data))
    assert make_planner("nmpc-rti", scenario.problem)._convexify
    _, u_expression, *_ = closed_loop(data, "nmpc-rti")
    np.testing.assert_allclose(u_expression, u_quadratic, atol=1e-9)
