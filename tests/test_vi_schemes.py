"""Classical VI's two iteration schemes reach the same fixed point (issue 30).

``solver.vi.scheme: value_iteration`` (full Bellman sweeps only, the reference) against
``modified_policy_iteration`` (improvement sweeps each followed by evaluation sweeps of the greedy
policy), agreement between methods on coarse grids of

* Example 1 (``configs/uav.yaml``: shared G, an inertia estimate with products of inertia),
* Example 2's state-dependent G ``T [cos th, 0; sin th, 0; 0, 1]`` on the full state
  (``configs/unicycle.yaml``; its periodic heading takes the unrolled-grid kernels),
* an expression system (``configs/double_integrator.yaml``),
* a constrained expression system (``configs/point_obstacle.yaml``), on the compiled branch and bound.

Both schemes stop on the same rule (a full sweep that changes V by less than ``tol``); the
distance of either to the fixed point is about ``tol / (1 - rho)`` with ``rho`` the rate at which
the reference converges, which is close to 1 on these undiscounted problems (hundreds of
sweeps). The comparison therefore runs at ``tol = 1e-10`` and allows ``1e-7``.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from tests.conftest import load_yaml
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.planning import make_planner
from vmcdp_cli.model.systems import inertia_params

TOL = 1e-10
V_ATOL = 1e-7  # 1e3 tol: see the module docstring

CASES = {
    "example1": ("uav.yaml", 9, 9),
    "example2_g": ("unicycle.yaml", [5, 5, 13], [3, 11]),
    "expression": ("double_integrator.yaml", 21, 7),
    "obstacle": ("point_obstacle.yaml", 11, 5),
}


def scheme_config(case: str, scheme: str, tol: float = TOL, backend: str = "numba", warm: bool = False,
                  evaluation_sweeps: int = 20) -> dict:  # fmt: skip
    name, grid, actions = CASES[case]
    data = copy.deepcopy(load_yaml(name))
    data["grid"]["nodes"] = grid
    data["action_grid"] = {**data.get("action_grid", {}), "nodes": actions}
    data["solver"].update(tol=tol, warm_start=warm, backend=backend, max_sweeps=5000,
                          vi={"scheme": scheme, "evaluation_sweeps": evaluation_sweeps})  # fmt: skip
    data["methods"] = ["vi"]
    return data


def _theta(case: str, scenario):
    if case == "example1":  # products of inertia: G = T I^-1 couples the axes
        return inertia_params(np.array([[0.07, 0.004, -0.006], [0.004, 0.06, 0.003], [-0.006, 0.003, 0.1]]))
    return scenario.theta_initial


def bellman_minimum(planner, value, z_d, theta):
    """One exact Bellman minimum (eq. 4) over every node: (min (K,), argmin (K,)), the planner's own search."""
    prob, nodes = planner.problem, planner.nodes
    g = np.ascontiguousarray(prob.system.input_matrix(nodes, theta))
    if np.all(g == g[:1]):
        g = np.ascontiguousarray(g[:1])
    best, arg, _ = planner._min_over_actions(
        value, nodes, np.ascontiguousarray(prob.system.drift(nodes, theta)), g,
        np.ascontiguousarray(prob.cost.state_part(nodes, z_d)), z_d,
    )  # fmt: skip
    return best, arg


def solve(case: str, scheme: str, **kw):
    scenario = build_scenario(parse_config(scheme_config(case, scheme, **kw)))
    planner = make_planner("vi", scenario.problem)
    z_d, theta = scenario.command(0.0), _theta(case, scenario)
    value, sweeps, converged = planner.value_function(z_d, theta)
    return planner, value, sweeps, converged, z_d, theta


@pytest.mark.parametrize("case", list(CASES))
def test_modified_policy_iteration_reaches_the_reference_fixed_point(case):
    """V to 1e-7 and the greedy action at every node equal (ties aside), with fewer full sweeps and pairs."""
    ref, v_ref, sweeps_ref, conv_ref, z_d, theta = solve(case, "value_iteration")
    new, v_new, sweeps_new, conv_new, _, _ = solve(case, "modified_policy_iteration")
    assert conv_ref and conv_new
    assert ref._uses_branch_and_bound() and new._uses_branch_and_bound()  # the compiled search, constraints too
    np.testing.assert_allclose(v_new, v_ref, rtol=0, atol=V_ATOL)
    best_ref, arg_ref = bellman_minimum(ref, v_ref, z_d, theta)
    best_new, arg_new = bellman_minimum(new, v_new, z_d, theta)
    # each result is a fixed point to its tolerance: one more full sweep moves it by less than tol
    live = ~(np.isclose(v_ref, 0.0, atol=0) | (v_ref >= ref.problem.settings.penalty))
    assert np.max(np.abs(np.minimum(best_new, new.problem.settings.penalty) - v_new)[live], initial=0.0) < TOL
    differ = np.flatnonzero(arg_new != arg_ref)
    if differ.size:  # only exact ties (to the V tolerance) may pick another action
        totals = _totals_of(ref, v_ref, z_d, theta, differ, arg_new[differ])
        np.testing.assert_allclose(totals, best_ref[differ], rtol=0, atol=2 * V_ATOL)
    assert differ.size <= 0.01 * len(arg_ref), differ.size
    assert new.evaluation_sweeps > 0
    assert sweeps_new < sweeps_ref and new.pairs_visited < ref.pairs_visited, (sweeps_new, sweeps_ref)


def _totals_of(planner, value, z_d, theta, rows, actions):
    """T (l_x + l_u) + V(next) of given (node, action) pairs by numpy (the numpy path's successor rules)."""
    prob = planner.problem
    x = planner.nodes[rows]
    u = planner.actions[actions]
    nxt = prob.system.step(x, u, theta)
    future = prob.state_grid.interpolate(value, nxt, outside=prob.settings.penalty)
    from vmcdp_cli.model.tracking import plan_distance

    future = np.where(plan_distance(prob.system, nxt, z_d) <= prob.settings.reach_tol, 0.0, future)
    if prob.constraints:
        future = np.where(prob.constraints.segment_violated(x, nxt), prob.settings.penalty, future)
    stage = prob.cost.state_part(x, z_d) + planner.control_cost[actions]
    return prob.system.dt * stage + future


def test_closed_loop_controls_are_the_reference_ones_with_fewer_sweeps():
    """Example 1, warm-started planning steps: the same control at every step, and the work counted per step."""
    out = {}
    for scheme in ("value_iteration", "modified_policy_iteration"):
        data = scheme_config("example1", scheme, tol=1e-6, warm=True)
        data["simulation"]["horizon"] = 0.4
        rows: list[dict] = []
        summary = simulate(build_scenario(parse_config(data)), "vi", rows.append)
        out[scheme] = (rows, summary)
    ref_rows, new_rows = out["value_iteration"][0], out["modified_policy_iteration"][0]
    assert len(ref_rows) == len(new_rows) == 4
    for r, q in zip(ref_rows, new_rows):
        np.testing.assert_array_equal([q["u0"], q["u1"], q["u2"]], [r["u0"], r["u1"], r["u2"]])
        assert q["converged"] and r["converged"]
        assert r["evaluation_sweeps"] == 0 and q["evaluation_sweeps"] > 0
        assert q["sweeps"] < r["sweeps"] and q["pairs_visited"] < r["pairs_visited"]
    assert out["modified_policy_iteration"][1].performance_index == pytest.approx(
        out["value_iteration"][1].performance_index, rel=1e-12
    )


def test_zero_evaluation_sweeps_is_value_iteration():
    """evaluation_sweeps = 0 runs the reference's iteration: the same V, sweeps and pairs."""
    ref, v_ref, sweeps_ref, _, _, _ = solve("expression", "value_iteration", tol=1e-6)
    new, v_new, sweeps_new, _, _, _ = solve("expression", "modified_policy_iteration", tol=1e-6, evaluation_sweeps=0)
    np.testing.assert_array_equal(v_new, v_ref)
    assert sweeps_new == sweeps_ref and new.pairs_visited == ref.pairs_visited and new.evaluation_sweeps == 0


def test_scheme_is_a_config_field_with_a_named_error():
    from vmcdp_cli.errors import ConfigError

    data = scheme_config("expression", "value_iteration")
    data["solver"]["vi"]["scheme"] = "gauss_seidel"
    with pytest.raises(ConfigError, match="solver.vi.scheme"):
        parse_config(data)
    data["solver"]["vi"] = {"evaluation_sweeps": -1}
    with pytest.raises(ConfigError, match="solver.vi.evaluation_sweeps"):
        parse_config(data)
    assert build_scenario(parse_config(load_yaml("uav.yaml"))).problem.settings.vi_scheme == "modified_policy_iteration"


# ------------------------------------------------------------------ state constraints on the compiled search
@pytest.mark.parametrize("scheme", ["value_iteration", "modified_policy_iteration"])
def test_constrained_vi_compiled_equals_the_numpy_path(scheme):
    """point_obstacle on a coarse grid: the compiled branch and bound gives the numpy path's V and trajectory."""
    out = {}
    for backend in ("numba", "numpy"):
        data = scheme_config("obstacle", scheme, tol=1e-6, backend=backend, warm=True)
        scenario = build_scenario(parse_config(data))
        planner = make_planner("vi", scenario.problem)
        assert planner._uses_branch_and_bound() == (backend == "numba")
        value, sweeps, _ = planner.value_function(scenario.command(0.0), scenario.theta_initial)
        rows: list[dict] = []
        summary = simulate(scenario, "vi", rows.append)
        out[backend] = (value, sweeps, rows, summary)
    np.testing.assert_allclose(out["numba"][0], out["numpy"][0], rtol=0, atol=1e-9)
    assert out["numba"][1] == out["numpy"][1]
    fast, ref = out["numba"][2], out["numpy"][2]
    assert len(fast) == len(ref) and out["numba"][3].reached and out["numba"][3].violating_steps == 0
    for a, b in zip(fast, ref):
        np.testing.assert_array_equal([a["x0"], a["x1"], a["u0"], a["u1"]], [b["x0"], b["x1"], b["u0"], b["u1"]])


def test_constrained_branch_and_bound_finds_the_exhaustive_minimum_for_any_table(rng):
    """Rough tables (random, above the penalty, negative): min and argmin (ties aside) against every pair by numpy,
    with nodes inside the obstacle, steps that cross it, successors off the grid, and a state box."""
    data = scheme_config("obstacle", "value_iteration")
    data["constraints"]["state_bounds"] = {"dims": [0], "lower": [0.3], "upper": [4.6]}
    data["solver"]["lookahead"]["reach_tol"] = 0.3
    data["action_grid"]["nodes"] = 9  # 81 actions: more than one leaf block, so the block bounds are used
    scenario = build_scenario(parse_config(data))
    planner = make_planner("vi", scenario.problem)
    assert planner._uses_branch_and_bound()
    prob, z_d, theta = scenario.problem, scenario.command(0.0), scenario.theta_initial
    size, penalty = prob.state_grid.size, prob.settings.penalty
    tables = (rng.uniform(1.0, 2 * penalty, size), rng.uniform(penalty + 1.0, 2 * penalty, size),
              rng.uniform(-1.0, 2 * penalty, size), rng.uniform(0.0, 3.0, size))  # fmt: skip
    all_actions = np.arange(len(planner.actions))
    k = len(planner.nodes)
    crossed_any = False
    for value in tables:
        best, arg = bellman_minimum(planner, value, z_d, theta)
        rows = np.repeat(np.arange(k), len(all_actions))
        totals = _totals_of(planner, value, z_d, theta, rows, np.tile(all_actions, k)).reshape(k, -1)
        ref_arg = np.argmin(totals, axis=1)
        ref_best = totals[np.arange(k), ref_arg]
        np.testing.assert_allclose(best, ref_best, rtol=1e-14, atol=1e-12)
        differ = np.flatnonzero(arg != ref_arg)
        np.testing.assert_allclose(totals[differ, arg[differ]], ref_best[differ], rtol=1e-14, atol=1e-12)
        x = np.repeat(planner.nodes, len(all_actions), axis=0)
        crossed_any |= bool(prob.constraints.segment_violated(x, prob.system.step(x, np.tile(planner.actions, (k, 1)),
                                                                                 theta)).any())  # fmt: skip
    assert crossed_any
    assert planner.blocks_bounded > 0


def test_constrained_vi_memory_stays_o_of_the_state_grid():
    """table_bytes of a constrained, modified-policy-iteration plan: a few dozen K-sized arrays."""
    data = scheme_config("obstacle", "modified_policy_iteration", tol=1e-6)
    scenario = build_scenario(parse_config(data))
    planner = make_planner("vi", scenario.problem)
    planner.plan(np.array(scenario.initial_state), scenario.command(0.0), scenario.theta_initial)
    k = scenario.problem.state_grid.size
    assert planner.table_bytes < 64 * k * 8 + planner.tree.nbytes, planner.table_bytes


def test_dataclass_settings_default_to_the_new_scheme():
    from vmcdp_cli.model.problem import SolverSettings

    s = SolverSettings()
    assert s.vi_scheme == "modified_policy_iteration" and s.vi_evaluation_sweeps == 20
    assert dataclasses.replace(s, vi_scheme="value_iteration").vi_scheme == "value_iteration"


# ------------------------------------------------------------------ the work per step, reported
def test_work_per_step_reaches_summary_csv_and_bench_csv(tmp_path):
    """summary.csv: mean evaluation sweeps and pairs per step (NaN for ID-VI); bench.csv: median sweeps of both kinds."""
    import pandas as pd

    from vmcdp_cli.experiment.bench import bench_method
    from vmcdp_cli.experiment.runner import RunIncomplete, run_experiment

    data = scheme_config("obstacle", "modified_policy_iteration", tol=1e-6, warm=True)
    data["simulation"]["horizon"] = 0.5
    scenario = build_scenario(parse_config(data))
    rows: list[dict] = []
    simulate(scenario, "vi", rows.append)
    try:
        run_experiment(scenario, ["vi", "id-vi"], tmp_path / "run")
    except RunIncomplete:  # a 0.5 s run need not reach its command: the columns are what this test reads
        pass
    summary = pd.read_csv(tmp_path / "run" / "summary.csv").set_index("method")
    assert summary.loc["vi", "pairs_visited_mean"] == pytest.approx(np.mean([r["pairs_visited"] for r in rows]), rel=1e-12)
    evaluation = np.mean([r["evaluation_sweeps"] for r in rows])
    assert evaluation > 0 and summary.loc["vi", "evaluation_sweeps_mean"] == pytest.approx(evaluation, rel=1e-12)
    assert np.isnan(summary.loc["id-vi", "pairs_visited_mean"]) and np.isnan(summary.loc["id-vi", "evaluation_sweeps_mean"])
    bench = bench_method(scenario, "vi", steps=3, repeat=1)
    assert bench["sweeps_median"] == np.median([r["sweeps"] for r in rows[:3]])
    assert bench["evaluation_sweeps_median"] == np.median([r["evaluation_sweeps"] for r in rows[:3]])
