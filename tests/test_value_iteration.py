"""VI against the discrete LQR, VI streaming memory, and the methods against each other."""

import tracemalloc

import numpy as np
from scipy.linalg import solve_discrete_are

from vmcdp_cli.constraints import ConstraintSet
from vmcdp_cli.costs import QuadraticTrackingCost
from vmcdp_cli.grid import Grid
from vmcdp_cli.problem import Problem, SolverSettings
from vmcdp_cli.reference import ReferenceRule
from vmcdp_cli.solvers import make_planner
from vmcdp_cli.systems import LinearSystem, UAVRates, inertia_params

T = 0.1


def _scalar_problem(nodes: int, action_nodes: int) -> tuple[Problem, np.ndarray]:
    a, b = np.array([[1.0]]), np.array([[T]])
    q, r = np.eye(1), 0.1 * np.eye(1)
    system = LinearSystem(a, b, [-6.0], [6.0], T)
    prob = Problem(
        system, QuadraticTrackingCost(q, r, T, (0,)), ConstraintSet(), Grid.uniform([-2.0], [2.0], nodes),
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
        UAVRates(), QuadraticTrackingCost(np.eye(3), 0.01 * np.eye(3), T, (0, 1, 2)), ConstraintSet(),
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
