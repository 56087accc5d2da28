"""The l-step lookahead of eq. 9 / 16 against rollouts written out here."""

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning.common import lookahead

from .conftest import coarse_uav, load_yaml


def _brute_rollout(problem, x0, z_d, theta, cand, value):
    s, cost = problem.system, problem.cost
    x, total = np.array(x0, dtype=float), 0.0
    for _ in range(problem.settings.lookahead_max_steps):
        u, _ = s.id_control(x[None], cand, theta)
        xn = s.step(x[None], u, theta)[0]
        total += cost.stage(x[None], u, z_d, s.dt)[0]
        if problem.constraints and problem.constraints.segment_violated(x[None], xn[None])[0]:
            return np.inf
        x = xn
        if np.linalg.norm(s.project(x) - cand) <= problem.settings.reach_tol:
            return total + value
    return np.inf


def test_uav_lookahead_scores_match_single_rollouts(rng):
    sc = build_scenario(parse_config(coarse_uav()))
    prob = sc.problem
    x0 = np.array([0.3, 0.1, -0.2])
    z_d = np.array([2.0, 2.0, 1.0])
    cands = rng.uniform(-1, 3, (40, 3))
    values = rng.uniform(0, 2, 40)
    score, steps = lookahead(prob, x0, z_d, sc.theta_initial, cands, values, prune=False)
    expected = [_brute_rollout(prob, x0, z_d, sc.theta_initial, c, v) for c, v in zip(cands, values)]
    np.testing.assert_allclose(score, expected, rtol=1e-12)
    assert np.isfinite(score).sum() > 10


def test_skid_lookahead_marks_obstacle_crossings_infinite():
    sc = build_scenario(parse_config(load_yaml("skid_steer.yaml")))
    prob = sc.problem
    x0 = np.array([0.0, 0.0, np.pi / 4])
    z_d = np.array([10.0, 10.0])
    cands = np.array([[6.0, 6.0], [2.0, 1.5], [1.0, 1.0]])  # through O2 / short of it / short and clear
    score, _ = lookahead(prob, x0, z_d, sc.theta_initial, cands, np.zeros(3), prune=False)
    assert np.isinf(score[0])
    assert np.isfinite(score[1]) and np.isfinite(score[2])
    for i in (1, 2):
        assert score[i] == _brute_rollout(prob, x0, z_d, sc.theta_initial, cands[i], 0.0)


def test_a_candidate_at_the_current_state_is_not_a_state_to_reach():
    sc = build_scenario(parse_config(load_yaml("skid_steer.yaml")))
    prob = sc.problem
    z_d = np.array([10.0, 10.0])
    x0 = np.array([5.0, 0.5, 0.0])
    cands = np.array([[5.0, 0.5], [5.5, 0.5]])
    score, _ = lookahead(prob, x0, z_d, sc.theta_initial, cands, np.zeros(2))
    assert np.isinf(score[0]) and np.isfinite(score[1])
    # ... unless it is the command itself
    score, _ = lookahead(prob, np.array([10.0, 10.0, 0.0]), z_d, sc.theta_initial, z_d[None], np.zeros(1))
    assert np.isfinite(score[0])


@pytest.mark.parametrize("config", ["uav", "skid"])
def test_pruned_lookahead_picks_the_same_candidate_as_exhaustive_search(config, rng):
    from vmcdp_cli.planning import make_planner

    if config == "uav":
        sc = build_scenario(parse_config(coarse_uav(nodes=9)))
        states = [rng.uniform(-0.5, 2.5, 3) for _ in range(12)]
    else:
        data = load_yaml("skid_steer.yaml")
        data["grid"]["nodes"] = 25
        sc = build_scenario(parse_config(data))
        states = [np.array([*rng.uniform(0, 3, 2), rng.uniform(-np.pi, np.pi)]) for _ in range(12)]
    prob = sc.problem
    z_d = sc.command(0.0)
    for method in ("id-vi", "id-vmc-vi"):
        planner = make_planner(method, prob)
        for x0 in states:
            if method == "id-vi":
                cands = planner.nodes
                values = planner.value_function(z_d, sc.theta_initial)[0]
            else:
                ref = prob.reference.reference(prob.system.project(x0), z_d)
                cands, values, _, _ = planner.value_function(ref, z_d, sc.theta_initial)
            full, _ = lookahead(prob, x0, z_d, sc.theta_initial, cands, values, prune=False)
            pruned, _ = lookahead(prob, x0, z_d, sc.theta_initial, cands, values, prune=True)
            assert np.argmin(pruned) == np.argmin(full)
            assert pruned.min() == full.min()
            assert np.all(pruned[np.isfinite(pruned)] == full[np.isfinite(pruned)])
