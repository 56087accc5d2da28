"""The compiled lookahead's pruning bound: cost so far + V + stage_floor x the fewest steps still needed.

With the minimum-time cost every stage costs exactly T (``stage_floor``), and the skid-steer vehicle
moves at most T V_max per step (``max_plan_step``), so a candidate d away needs at least
d / (T V_max) more steps. The bound is valid only if both facts are; then the pruned lookahead
must pick the exhaustive scan's winner with the same score.
"""

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning.kernels.fastpath import CompiledModel, fast_lookahead, fast_pcp_values

from .conftest import load_yaml


def _skid():
    data = load_yaml("skid_steer.yaml")
    data["grid"]["nodes"] = 25
    data["pcp"]["nodes"] = 40
    return build_scenario(parse_config(data))


def test_skid_steer_step_never_moves_farther_than_max_plan_step(rng):
    sc = _skid()
    system = sc.problem.system
    x = np.column_stack([rng.uniform(0, 10, 4000), rng.uniform(0, 10, 4000), rng.uniform(-np.pi, np.pi, 4000)])
    u = rng.uniform(system.u_lower, system.u_upper, (4000, 2))
    u[:200, 0] = system.u_upper[0]  # full speed: the bound is attained
    moved = np.linalg.norm(system.step(x, u, sc.theta_true)[:, :2] - x[:, :2], axis=1)
    assert moved.max() <= system.max_plan_step() * (1 + 1e-12)
    assert moved.max() >= system.max_plan_step() * (1 - 1e-12)  # and it is the tightest such bound


def test_the_minimum_time_bound_keeps_the_exhaustive_winner_and_skips_rollouts(rng):
    sc = _skid()
    prob = sc.problem
    model = CompiledModel(prob)
    assert model.prune_bound == (pytest.approx(prob.system.dt), pytest.approx(prob.system.dt * prob.system.u_upper[0]))
    z_d = sc.command(0.0)
    theta = sc.theta_initial
    steps_with, steps_without = 0, 0
    for _ in range(12):
        x0 = np.array([*rng.uniform(0.0, 3.0, 2), rng.uniform(-np.pi, np.pi)])
        ref_state = prob.reference.reference(prob.system.project(x0), z_d)
        pts, v, _, _ = fast_pcp_values(model, prob, ref_state, z_d, theta, prob.pcp_values(), np.zeros(prob.pcp_nodes))
        full, _ = fast_lookahead(model, prob, x0, z_d, theta, pts, v, prune=False)
        with_bound, steps_bound = fast_lookahead(model, prob, x0, z_d, theta, pts, v, prune=True)
        model.prune_bound = (0.0, np.inf)  # V alone, the bound of a cost with no known floor
        v_only, steps_v = fast_lookahead(model, prob, x0, z_d, theta, pts, v, prune=True)
        model.prune_bound = (prob.system.dt, prob.system.dt * prob.system.u_upper[0])
        if np.isfinite(full).any():
            assert np.argmin(with_bound) == np.argmin(full) == np.argmin(v_only)
            assert with_bound.min() == full.min()
        steps_with += steps_bound.sum()
        steps_without += steps_v.sum()
    assert steps_with < steps_without  # the floor term prunes rollouts that V alone cannot
