"""Rules of the numpy lookahead (eq. 9 / 16) that mutation testing showed untested (docs/testing.md).

* pruning really prunes: with ``prune=True`` some rollouts that the exhaustive search finishes
  score +inf, while the winner and its score stay those of the exhaustive search;
* the command stays a candidate when the state is already on it, among other candidates;
* an integer current state is rolled out as floats; ``steps`` are integers;
* a candidate reached in exactly ``lookahead.max_steps`` steps counts, one step more does not.
"""

import numpy as np

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning import make_planner
from vmcdp_cli.planning.common import lookahead

from .conftest import coarse_uav


def _uav():
    sc = build_scenario(parse_config(coarse_uav(nodes=9)))
    return sc, sc.problem, sc.command(0.0)


def test_pruning_drops_losing_rollouts_but_keeps_the_winner():
    sc, prob, z_d = _uav()
    planner = make_planner("id-vi", prob)
    values = planner.value_function(z_d, sc.theta_initial)[0]
    assert values.min() == 0.0  # V = 0 at the command: pruning must still apply
    x0 = np.array([0.4, 0.1, -0.3])
    full, steps_full = lookahead(prob, x0, z_d, sc.theta_initial, planner.nodes, values, prune=False)
    pruned, _ = lookahead(prob, x0, z_d, sc.theta_initial, planner.nodes, values, prune=True)
    assert np.argmin(pruned) == np.argmin(full) and pruned.min() == full.min()
    dropped = np.isfinite(full) & np.isinf(pruned)
    assert dropped.sum() > 10, dropped.sum()
    assert np.issubdtype(steps_full.dtype, np.integer)
    # prune=None means the setting, which is on by default
    assert prob.settings.lookahead_prune
    default, _ = lookahead(prob, x0, z_d, sc.theta_initial, planner.nodes, values)
    np.testing.assert_array_equal(default, pruned)


def test_the_command_stays_a_candidate_when_the_state_is_on_it():
    sc, prob, z_d = _uav()
    cands = np.vstack([z_d, z_d + [0.5, 0.0, 0.0], z_d - [0.0, 0.5, 0.0]])
    score, steps = lookahead(prob, z_d.copy(), z_d, sc.theta_initial, cands, np.zeros(3), prune=False)
    assert np.isfinite(score[0]) and steps[0] == 1
    assert np.all(np.isfinite(score[1:]))


def test_an_integer_state_is_rolled_out_as_floats():
    sc, prob, z_d = _uav()
    cands = np.array([[0.5, 0.5, 0.5], [2.0, 2.0, 1.0], [1.0, -0.5, 0.5]])
    values = np.array([1.0, 0.0, 2.0])
    as_int, _ = lookahead(prob, np.array([1, 0, 0]), z_d, sc.theta_initial, cands, values, prune=False)
    as_float, _ = lookahead(prob, np.array([1.0, 0.0, 0.0]), z_d, sc.theta_initial, cands, values, prune=False)
    np.testing.assert_array_equal(as_int, as_float)
    assert np.isfinite(as_float).sum() >= 2


def test_a_candidate_reached_in_exactly_max_steps_counts():
    """Single integrator (one saturated step = 0.5 in p): (1.5, 0) takes 3 steps, (2, 0) takes 4."""
    from .test_policy_evaluation_reference import integrator_config

    data = integrator_config("numpy", (0.0, 0.0))
    data["solver"]["lookahead"]["max_steps"] = 3
    sc = build_scenario(parse_config(data))
    cands = np.array([[1.5, 0.0], [2.0, 0.0], [0.5, 0.0]])
    score, steps = lookahead(sc.problem, np.zeros(2), np.zeros(2), sc.theta_initial, cands, np.zeros(3), prune=False)
    assert np.isfinite(score[0]) and steps[0] == 3
    assert np.isinf(score[1])
    assert np.isfinite(score[2]) and steps[2] == 1
