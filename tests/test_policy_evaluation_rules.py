"""The stopping rule, warm start, constraint pinning and byte count of eq. 8's policy evaluation.

Added for mutants that survived ``mutmut`` (docs/testing.md). On the single integrator of
``test_policy_evaluation_reference`` every successor is a node, so starting from V = 0 the
value of a node that arrives in L steps is exact after L sweeps, and the sweep after the
longest chain changes nothing: the number of sweeps is known in advance.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning import make_planner

from .test_policy_evaluation_reference import PENALTY, T, U_MAX, grid_nodes, integrator_config, rollout_value

BACKENDS = ["numpy", "numba"]
CORNER = np.array([0.0, 0.0])


def _steps_to_arrive(x: np.ndarray, z_d: np.ndarray) -> int:
    """Saturated steps of the ID policy from x to z_d: per axis |d| / (T u_max), rounded up."""
    return int(np.max(np.ceil(np.abs(z_d - x) / (T * U_MAX) - 1e-12)))


def _scenario(backend, command=CORNER, **solver):
    data = integrator_config(backend, command)
    data["solver"].update(solver)
    return build_scenario(parse_config(data))


@pytest.mark.parametrize("backend", BACKENDS)
def test_sweeps_stop_one_after_the_longest_chain(backend):
    sc = _scenario(backend)
    longest = max(_steps_to_arrive(x, CORNER) for x in grid_nodes())
    assert longest == 4
    _, sweeps, converged = make_planner("id-vi", sc.problem).value_function(CORNER, sc.theta_initial)
    assert converged and sweeps == longest + 1


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_capped_evaluation_is_reported_unconverged_with_the_partial_values(backend):
    sc = _scenario(backend, max_sweeps=2)
    value, sweeps, converged = make_planner("id-vi", sc.problem).value_function(CORNER, sc.theta_initial)
    assert sweeps == 2 and not converged
    for x, v in zip(grid_nodes(), value):
        if _steps_to_arrive(x, CORNER) <= 2:
            assert v == pytest.approx(rollout_value(x, CORNER), rel=1e-12, abs=1e-12)
        else:  # two stage costs of the chain, then V = 0 from the start
            assert v < rollout_value(x, CORNER) - 1e-6


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_warm_start_from_the_fixed_point_stops_after_one_sweep(backend):
    sc = _scenario(backend, warm_start=True)
    planner = make_planner("id-vi", sc.problem)
    first, sweeps_first, _ = planner.value_function(CORNER, sc.theta_initial)
    again, sweeps_again, converged = planner.value_function(CORNER, sc.theta_initial)
    assert sweeps_first == 5 and sweeps_again == 1 and converged
    np.testing.assert_allclose(again, first, rtol=1e-12)
    planner.reset()
    assert planner.value_function(CORNER, sc.theta_initial)[1] == 5


@pytest.mark.parametrize("backend", BACKENDS)
def test_nodes_inside_an_obstacle_and_steps_across_it_cost_the_penalty(backend):
    data = integrator_config(backend, CORNER)
    data["constraints"] = {"obstacles": [{"center": [1.0, 1.0], "radius": 0.3}]}
    sc = build_scenario(parse_config(data))
    value = make_planner("id-vi", sc.problem).value_function(CORNER, sc.theta_initial)[0]
    nodes = grid_nodes()
    inside = np.linalg.norm(nodes - [1.0, 1.0], axis=1) < 0.3
    assert inside.sum() == 1
    np.testing.assert_array_equal(value[inside], PENALTY)
    # (1.5, 2) steps to (1, 1): into the obstacle, so the step is infeasible
    i = int(np.flatnonzero(np.all(nodes == [1.5, 2.0], axis=1))[0])
    assert value[i] == PENALTY
    # a node whose chain stays clear keeps its rollout cost
    j = int(np.flatnonzero(np.all(nodes == [0.5, 1.0], axis=1))[0])
    assert value[j] == pytest.approx(rollout_value(nodes[j], CORNER), rel=1e-12)


def test_id_vi_table_bytes_count_its_arrays():
    """V twice, the stage-cost column, the CSR transition (K x 2^d stored weights), three flag
    columns and the node coordinates; index dtypes as scipy stores this matrix."""
    sc = _scenario("numpy")
    planner = make_planner("id-vi", sc.problem)
    assert planner.table_bytes == 0  # nothing planned yet
    planner.value_function(CORNER, sc.theta_initial)
    k, s = len(grid_nodes()), 4
    csr = sp.csr_matrix((np.zeros(k * s), np.zeros(k * s, np.int64), np.arange(0, k * s + 1, s)), shape=(k, k))
    expected = 8 * k * 2 + 8 * k + 8 * k * s + csr.indices.nbytes + csr.indptr.nbytes + 3 * k + 8 * k * 2
    assert planner.table_bytes == expected
