"""VI against the discrete LQR, VI streaming memory, and the methods against each other."""

import dataclasses
import tracemalloc

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from vmcdp_cli.model.constraints import ConstraintSet
from vmcdp_cli.model.costs import QuadraticTrackingCost
from vmcdp_cli.model.grid import Grid
from vmcdp_cli.model.problem import Problem, SolverSettings
from vmcdp_cli.model.reference import ReferenceRule
from vmcdp_cli.planning import make_planner
from vmcdp_cli.model.systems import LinearSystem, UAVRates, inertia_params

T = 0.1


def _scalar_problem(nodes: int, action_nodes: int) -> tuple[Problem, np.ndarray]:
    a, b = np.array([[1.0]]), np.array([[T]])
    q, r = np.eye(1), 0.1 * np.eye(1)
    system = LinearSystem(a, b, [-6.0], [6.0], T)
    prob = Problem(
        system, QuadraticTrackingCost(q, r, (0,)), ConstraintSet(), Grid.uniform([-2.0], [2.0], nodes),
        Grid.uniform([-6.0], [6.0], action_nodes), 11, 1.0, ReferenceRule("current_state"),
        SolverSettings(tol=1e-10, max_sweeps=5000, reach_tol=1e-9),
    )  # fmt: skip
    # Reference: the undiscounted LQR cost-to-go x^T P x with the stage cost L = T (x^T Q x + u^T R u)
    # solves the discrete algebraic Riccati equation (scipy.linalg.solve_discrete_are).
    p = solve_discrete_are(a, b, T * q, T * r)
    return prob, p


def test_vi_approaches_the_discrete_lqr_cost():
    prob, p = _scalar_problem(201, 241)
    value, sweeps, converged = make_planner("vi", prob).value_function(np.zeros(1), np.zeros(0))
    assert converged
    for x0 in (1.0, -1.5, 0.5):
        lqr = p[0, 0] * x0**2
        assert abs(prob.state_grid.interpolate(value, np.array([x0])) - lqr) <= 0.01 * lqr  # 1 % tolerance


def test_vi_error_shrinks_as_the_grid_is_refined():
    errors = []
    for nodes, actions in ((21, 25), (81, 97)):
        prob, p = _scalar_problem(nodes, actions)
        value, _, _ = make_planner("vi", prob).value_function(np.zeros(1), np.zeros(0))
        errors.append(abs(prob.state_grid.interpolate(value, np.array([1.0])) - p[0, 0]))
    assert errors[1] < errors[0]


def test_vi_greedy_control_matches_lqr_gain_sign_and_size():
    prob, p = _scalar_problem(201, 241)
    a, b = np.array([[1.0]]), np.array([[T]])
    r = T * 0.1 * np.eye(1)
    gain = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)  # u = -K x
    u, _ = make_planner("vi", prob).plan(np.array([1.0]), np.zeros(1), np.zeros(0))
    assert abs(u[0] - (-gain[0, 0])) <= 0.1 * abs(gain[0, 0])


def _uav_problem(nodes: int, chunk_bytes: int) -> Problem:
    return Problem(
        UAVRates(), QuadraticTrackingCost(np.eye(3), 0.01 * np.eye(3), (0, 1, 2)), ConstraintSet(),
        Grid.uniform([-1] * 3, [3] * 3, nodes), Grid.uniform([-0.8] * 3, [0.8] * 3, nodes), 41, 1.0,
        ReferenceRule("current_state"), SolverSettings(max_sweeps=1, chunk_bytes=chunk_bytes),
    )  # fmt: skip


def test_vi_streams_state_action_pairs_in_bounded_chunks():
    """Peak memory of a VI sweep stays far below the D^(n+m) x 8 B of a full state-action table."""
    nodes = 13
    full_table = nodes**6 * 8  # 38.6 MB
    planner = make_planner("vi", _uav_problem(nodes, chunk_bytes=2**20))
    theta = inertia_params(np.diag([0.07, 0.07, 0.1]))
    tracemalloc.start()
    planner.value_function(np.array([2.0, 2.0, 1.0]), theta)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < full_table / 8, (peak, full_table)


def test_vi_result_does_not_depend_on_the_chunk_size():
    theta = inertia_params(np.diag([0.07, 0.07, 0.1]))
    z_d = np.array([2.0, 2.0, 1.0])
    small = make_planner("vi", _uav_problem(5, chunk_bytes=4096)).value_function(z_d, theta)[0]
    large = make_planner("vi", _uav_problem(5, chunk_bytes=2**26)).value_function(z_d, theta)[0]
    np.testing.assert_allclose(small, large, atol=1e-14)


def test_vi_matches_a_brute_force_bellman_sweep():
    """One VI sweep against a loop over every (state, action) pair written here."""
    prob = _uav_problem(5, chunk_bytes=8192)
    planner = make_planner("vi", prob)
    theta = inertia_params(np.diag([0.07, 0.07, 0.1]))
    z_d = np.array([2.0, 2.0, 1.0])
    v1 = planner.value_function(z_d, theta)[0]  # one sweep from V = 0
    system, grid = prob.system, prob.state_grid
    expected = np.zeros(grid.size)
    for i, x in enumerate(grid.points()):
        if np.allclose(x, z_d):
            continue
        best = np.inf
        for u in prob.action_grid.points():
            nxt = system.step(x[None], u[None], theta)[0]
            future = 0.0 if grid.contains(nxt) else prob.settings.penalty
            best = min(best, T * ((z_d - x) @ (z_d - x) + 0.01 * u @ u) + future)
        expected[i] = min(best, prob.settings.penalty)
    np.testing.assert_allclose(v1, expected, atol=1e-12)


def test_compiled_vi_kernel_matches_the_numpy_reference():
    """Fast path against reference: values after three sweeps and the greedy control."""
    import dataclasses

    theta = inertia_params(np.diag([0.07, 0.07, 0.1]))
    z_d = np.array([2.0, 2.0, 1.0])
    out = {}
    for backend in ("numpy", "numba"):
        prob = _uav_problem(5, chunk_bytes=2**16)
        prob = dataclasses.replace(prob, settings=dataclasses.replace(prob.settings, max_sweeps=3, backend=backend))
        planner = make_planner("vi", prob)
        value = planner.value_function(z_d, theta)[0]
        u, _ = planner.plan(np.array([0.3, -0.2, 0.9]), z_d, theta)
        out[backend] = (value, u)
    np.testing.assert_allclose(out["numba"][0], out["numpy"][0], atol=1e-12)
    np.testing.assert_array_equal(out["numba"][1], out["numpy"][1])


# ---------------------------------------------------------------- branch and bound against the exhaustive scan
def _exhaustive_totals(prob, value, x_rows, theta, z_d):
    """Every (row, action) total T (l_x + l_u) + V(next) by numpy, shape (C, A): the brute-force reference."""
    system, grid, st = prob.system, prob.state_grid, prob.settings
    actions = prob.action_grid.points()
    nxt = system.drift(x_rows, theta)[:, None, :] + np.einsum("cij,aj->cai", system.input_matrix(x_rows, theta), actions)
    future = grid.interpolate(value, nxt, outside=st.penalty)
    future = np.where(np.linalg.norm(nxt - z_d, axis=-1) <= st.reach_tol, 0.0, future)
    stage = prob.cost.state_part(x_rows, z_d)[:, None] + prob.cost.control_part(actions)[None, :]
    return system.dt * stage + future


def _assert_same_minimum(prob, value, best, arg, theta, z_d, rows=None):
    """Minimum to 1e-12 (relative 1e-14 for totals near the penalty) and argmin equal to the exhaustive one,
    or an exact tie with it (same tolerance)."""
    x_rows = prob.state_grid.points() if rows is None else rows
    totals = _exhaustive_totals(prob, value, x_rows, theta, z_d)
    ref_arg = np.argmin(totals, axis=1)
    ref_best = totals[np.arange(len(x_rows)), ref_arg]
    np.testing.assert_allclose(best, ref_best, rtol=1e-14, atol=1e-12)
    differ = arg != ref_arg
    np.testing.assert_allclose(totals[np.flatnonzero(differ), arg[differ]], ref_best[differ], rtol=1e-14, atol=1e-12)
    return differ.mean()


def _planner_min(planner, value, theta, z_d, hint=None):
    """One branch-and-bound Bellman minimum over every node for a given V."""
    prob = planner.problem
    nodes = prob.state_grid.points()
    g = np.ascontiguousarray(prob.system.input_matrix(nodes, theta))
    if np.all(g == g[:1]):
        g = np.ascontiguousarray(g[:1])
    best, arg, pairs = planner._min_over_actions(
        value, nodes, np.ascontiguousarray(prob.system.drift(nodes, theta)), g,
        np.ascontiguousarray(prob.cost.state_part(nodes, z_d)), z_d, None, hint,
    )  # fmt: skip
    return best, arg, pairs


def _coupled_theta():
    """An inertia estimate with products of inertia, so that G = T I^-1 couples the axes."""
    return inertia_params(np.array([[0.07, 0.004, -0.006], [0.004, 0.06, 0.003], [-0.006, 0.003, 0.1]]))


def test_branch_and_bound_finds_the_exhaustive_minimum_for_any_table(rng):
    """Rough V (random, negative values, values above the penalty, target node not 0): the bound's
    off-grid penalty, target rule and range minimum are all exercised; shared G of Example 1."""
    prob = _uav_problem(7, chunk_bytes=2**20)
    prob = dataclasses.replace(prob, action_grid=Grid.uniform([-0.8] * 3, [0.8] * 3, 9),
                               settings=dataclasses.replace(prob.settings, reach_tol=0.2))  # fmt: skip
    planner = make_planner("vi", prob)
    theta, z_d = _coupled_theta(), np.array([1.0, 1.0, 1.0])
    size, penalty = prob.state_grid.size, prob.settings.penalty
    tables = (
        rng.uniform(1.0, 2 * penalty, size),  # all >= 1: only the target rule reaches below 1
        rng.uniform(penalty + 1.0, 2 * penalty, size),  # all above the penalty: leaving the grid wins
        rng.uniform(-1.0, 2 * penalty, size),  # negative values (a cost of either sign)
        np.linalg.norm(prob.state_grid.points() - z_d, axis=1) + rng.uniform(0, 0.1, size),  # smooth
    )
    for value in tables:
        best, arg, pairs = _planner_min(planner, value, theta, z_d)
        _assert_same_minimum(prob, value, best, arg, theta, z_d)


def test_branch_and_bound_value_iteration_equals_the_exhaustive_one_on_example_1():
    """Whole value functions (several sweeps) and greedy controls of both searches, and far fewer pairs."""
    theta, z_d = _coupled_theta(), np.array([2.0, 2.0, 1.0])
    out = {}
    for search in ("exhaustive", "branch_and_bound"):
        prob = _uav_problem(9, chunk_bytes=2**20)
        prob = dataclasses.replace(prob, settings=dataclasses.replace(prob.settings, max_sweeps=4))
        planner = make_planner("vi", prob)
        planner.search = search
        controls = [planner.plan(x, z_d, theta)[0] for x in (np.array([0.3, -0.2, 0.9]), np.array([2.5, 0.1, -0.7]))]
        info = planner.plan(np.array([0.3, -0.2, 0.9]), z_d, theta)[1]
        assert info.extra["pairs_visited"] == planner.pairs_visited
        if search == "exhaustive":  # every node x every action per sweep, plus the greedy row
            assert planner.pairs_visited == (info.sweeps * prob.state_grid.size + 1) * prob.action_grid.size
        out[search] = (planner._value.copy(), controls, planner.pairs_visited)
    np.testing.assert_allclose(out["branch_and_bound"][0], out["exhaustive"][0], rtol=0, atol=1e-12)
    for u_bnb, u_exh in zip(out["branch_and_bound"][1], out["exhaustive"][1]):
        np.testing.assert_array_equal(u_bnb, u_exh)
    assert out["branch_and_bound"][2] < 0.2 * out["exhaustive"][2], (out["branch_and_bound"][2], out["exhaustive"][2])


def _expression_config(drift, input_matrix, nodes=8, action_nodes=7):
    from tests.conftest import load_yaml

    data = load_yaml("drag_velocity.yaml")
    data["system"]["drift"] = drift
    data["system"]["input_matrix"] = input_matrix
    data["grid"] = {"lower": [-1.5, -1.5], "upper": [2.0, 2.0], "nodes": nodes}  # (1, 0.5) stays a node
    data["action_grid"] = {"nodes": action_nodes}
    return data


@pytest.mark.parametrize(
    "drift,input_matrix",
    [
        # configs/drag_velocity.yaml: quadratic drag, constant G = T/m
        (None, None),
        # a state-dependent, coupled G (the input gain varies with the velocity)
        (["vx + T * 0.3 * vy", "vy - T * c * sin(vx)"],
         [["T * (1 + 0.4 * cos(vy))", "T * 0.3 * vx"], ["-T * 0.2 * vy", "T * (0.6 + 0.2 * vx**2)"]]),
    ],
)  # fmt: skip
def test_branch_and_bound_matches_exhaustive_on_expression_systems(drift, input_matrix, rng):
    from vmcdp_cli.spec.build import build_scenario
    from vmcdp_cli.spec.load import parse_config

    data = _expression_config(drift, input_matrix)
    if drift is None:
        from tests.conftest import load_yaml

        base = load_yaml("drag_velocity.yaml")
        data["system"]["drift"], data["system"]["input_matrix"] = base["system"]["drift"], base["system"]["input_matrix"]
    scenario = build_scenario(parse_config(data))
    prob = dataclasses.replace(scenario.problem, settings=dataclasses.replace(scenario.problem.settings, max_sweeps=5))
    theta, z_d = scenario.theta_initial, scenario.command(0.0)
    out = {}
    for search in ("exhaustive", "branch_and_bound"):
        planner = make_planner("vi", prob)
        planner.search = search
        u, _ = planner.plan(np.array([0.2, -0.4]), z_d, theta)
        out[search] = (planner._value.copy(), u)
    np.testing.assert_allclose(out["branch_and_bound"][0], out["exhaustive"][0], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(out["branch_and_bound"][1], out["exhaustive"][1])
    # a rough table on the same system: min and argmin (ties aside) against numpy over every pair
    planner = make_planner("vi", prob)
    value = rng.uniform(-1.0, 50.0, prob.state_grid.size)
    best, arg, _ = _planner_min(planner, value, theta, z_d)
    _assert_same_minimum(prob, value, best, arg, theta, z_d)


def test_branch_and_bound_result_does_not_depend_on_the_hint(rng):
    """The action tried first only changes the work, never the minimum or the argmin."""
    prob = _uav_problem(7, chunk_bytes=2**20)
    planner = make_planner("vi", prob)
    theta, z_d = _coupled_theta(), np.array([2.0, 2.0, 1.0])
    value = np.linalg.norm(prob.state_grid.points() - z_d, axis=1) ** 2
    none = _planner_min(planner, value, theta, z_d)
    hinted = _planner_min(planner, value, theta, z_d, rng.integers(0, prob.action_grid.size, prob.state_grid.size))
    np.testing.assert_array_equal(hinted[0], none[0])
    np.testing.assert_array_equal(hinted[1], none[1])


def test_branch_and_bound_memory_stays_far_below_a_state_action_table():
    """Peak traced memory of a branch-and-bound VI stays far below D^(n+m) x 8 B, and table_bytes is O(D^n)."""
    nodes = 13
    full_table = nodes**6 * 8
    planner = make_planner("vi", _uav_problem(nodes, chunk_bytes=2**20))
    assert planner.search == "branch_and_bound"
    theta = inertia_params(np.diag([0.07, 0.07, 0.1]))
    planner.warm_up(np.zeros(3), np.array([2.0, 2.0, 1.0]), theta)
    tracemalloc.start()
    planner.plan(np.zeros(3), np.array([2.0, 2.0, 1.0]), theta)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < full_table / 8, (peak, full_table)
    assert planner.table_bytes < 64 * nodes**3 * 8, planner.table_bytes  # a few dozen K-sized arrays at most


# ---------------------------------------------------------------- one compiled specialisation, honest estimate
def test_vi_kernels_are_compiled_for_one_argument_type_only():
    """warm_up, plans and both searches share one specialisation per kernel (a cold compile each).

    Property: numba compiles a kernel again for every new argument type, and a read-only grid array
    or a broadcast G is a different type from a writable one; with every call going through
    ``kernel_array`` the warm-up's specialisation is the one the plans use.
    """
    from vmcdp_cli.planning.kernels import range_min, vi_exhaustive as kernels, vi_branch_bound

    theta, z_d = _coupled_theta(), np.array([2.0, 2.0, 1.0])
    prob = _uav_problem(5, chunk_bytes=2**20)
    assert not prob.state_grid.lower.flags.writeable  # the array that used to add a specialisation
    planner = make_planner("vi", prob)
    for search in ("branch_and_bound", "exhaustive"):
        planner.search = search
        planner.reset()
        planner.warm_up(np.zeros(3), z_d, theta)
        for x in (np.array([0.3, -0.2, 0.9]), np.array([2.5, 0.1, -0.7])):
            planner.plan(x, z_d, theta)
    for kernel in (vi_branch_bound.vi_min_over_actions_bnb, range_min.build_range_min,
                   kernels.vi_min_over_actions_const_g):  # fmt: skip
        assert len(kernel.signatures) == 1, (kernel, kernel.signatures)


def test_vi_time_note_calls_the_exhaustive_count_an_upper_bound_where_branch_and_bound_runs(uav_scenario):
    """Property: the dry-run time note states the D^(n+m) count as a bound for branch and bound only."""
    from vmcdp_cli.experiment.estimate import estimate_method

    pairs = uav_scenario.problem.state_grid.size * uav_scenario.problem.action_grid.size
    note = estimate_method(uav_scenario, "vi")["time_note"]
    assert f"at most {pairs:.3g} state-action pairs" in note and "upper bound" in note, note
    prob = uav_scenario.problem
    numpy_backend = dataclasses.replace(prob, settings=dataclasses.replace(prob.settings, backend="numpy"))
    note = estimate_method(dataclasses.replace(uav_scenario, problem=numpy_backend), "vi")["time_note"]
    assert f"visits {pairs:.3g} state-action pairs (exhaustive scan)" in note and "upper bound" not in note, note
