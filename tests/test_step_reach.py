"""A system written in YAML gets the minimum-time lookahead bound a built-in one gets.

The bound needs the most the planning coordinates can move in one step (``max_plan_step``).
The skid-steer vehicle states it (T V_max); an expression or linear system derives it from its
own F and G (:mod:`vmcdp_cli.expr.step_reach`). Checked here: exact values where the answer is known
by hand, that no state and control ever moves farther (a property over random draws), ``inf``
where no bound exists, and that the pruned lookahead of a YAML minimum-time problem keeps the
exhaustive winner while rolling out less than with V alone.
"""

import math

import numpy as np
import pytest
import sympy as sp

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning.kernels.fastpath import CompiledModel, fast_lookahead, fast_pcp_values
from vmcdp_cli.expr.step_reach import sup_abs
from vmcdp_cli.model.systems.linear import LinearSystem

from .conftest import load_yaml


def _point_minimum_time():
    """Issue 16's planar point (x+ = x + T u, |u_i| <= 1, an obstacle on the straight line), in minimum time."""
    data = load_yaml("point_obstacle.yaml")
    data["cost"] = {"kind": "minimum_time"}
    data["grid"]["nodes"] = 21
    data["pcp"]["nodes"] = 31
    data["methods"] = ["id-vi", "id-vmc-vi"]
    return build_scenario(parse_config(data))


def test_sup_abs_on_trees_whose_bound_is_known_by_hand():
    x, y = sp.symbols("x y", real=True)
    assert sup_abs(sp.Float(-3.5)) == 3.5
    assert sup_abs(sp.Float(0.1) * sp.cos(x)) == pytest.approx(0.1, rel=1e-15)
    assert sup_abs(2 * sp.sin(x) * sp.cos(y) + sp.Float(0.5) * sp.sin(y)) == pytest.approx(2.5, rel=1e-15)
    assert sup_abs(sp.sin(x) ** 2) == pytest.approx(1.0, rel=1e-15)
    # unbounded over the real line, or a function the enclosure is not trusted for: no bound
    for expr in (x, x * sp.sin(y), sp.exp(sp.sin(x)), 1 / (2 + sp.sin(x)), sp.sqrt(x**2), sp.Abs(sp.sin(x)), sp.tanh(x)):
        assert sup_abs(expr) == math.inf


def test_expression_systems_derive_the_reach_of_their_planning_coordinates(rng):
    point = _point_minimum_time().problem.system
    assert point.max_plan_step() == pytest.approx(0.1 * math.sqrt(2.0), rel=1e-15)  # T |(1, 1)|, at a corner
    unicycle = build_scenario(parse_config(load_yaml("unicycle.yaml"))).problem.system
    assert unicycle.max_plan_step() == pytest.approx(0.1 * math.sqrt(3.0), rel=1e-15)  # |T cos|, |T sin|, T: each <= T
    for system in (point, unicycle):
        n, m = system.n, system.m
        x = rng.normal(0.0, 20.0, (5000, n))  # far off any grid: the bound holds for every state
        u = rng.uniform(system.u_lower, system.u_upper, (5000, m))
        u[:500] = np.where(rng.random((500, m)) < 0.5, system.u_lower, system.u_upper)  # box corners
        moved = np.linalg.norm(system.step(x, u, np.zeros(len(system.param_names))) - x, axis=1)
        assert moved.max() <= system.max_plan_step() * (1 + 1e-12)
        assert moved.max() >= 0.5 * system.max_plan_step()  # not vacuous
    # the double integrator's position moves by its velocity, which is unbounded: no bound
    assert build_scenario(parse_config(load_yaml("double_integrator.yaml"))).problem.system.max_plan_step() == math.inf


def test_linear_systems_bound_only_rows_that_integrate():
    # per row sum_j |B_pj| max(|lo_j|, |hi_j|) with max|u| = (3, 2): rows 0.1 * 3 + 0.05 * 2 and 0.2 * 2
    integrator = LinearSystem(np.eye(2), [[0.1, 0.05], [0.0, 0.2]], [-1.0, -2.0], [3.0, 1.0], 0.1)
    assert integrator.max_plan_step() == pytest.approx(math.hypot(0.4, 0.4), rel=1e-14)
    drifting = LinearSystem([[1.0, 0.1], [0.0, 1.0]], [[0.0], [0.1]], [-1.0], [1.0], 0.1)
    assert drifting.max_plan_step() == math.inf


def test_a_yaml_minimum_time_problem_prunes_with_the_bound_and_keeps_the_exhaustive_winner(rng):
    sc = _point_minimum_time()
    prob = sc.problem
    model = CompiledModel(prob)
    assert model.prune_bound == (pytest.approx(0.1), pytest.approx(0.1 * math.sqrt(2.0)))
    z_d = sc.command(0.0)
    theta = sc.theta_initial
    steps_with, steps_without, compared = 0, 0, 0
    for _ in range(10):
        x0 = rng.uniform(0.0, 1.5, 2)
        ref_state = prob.reference.reference(prob.system.project(x0), z_d)
        pts, v, _, _ = fast_pcp_values(model, prob, ref_state, z_d, theta, prob.pcp_values(), np.zeros(prob.pcp_nodes))
        full, _ = fast_lookahead(model, prob, x0, z_d, theta, pts, v, prune=False)
        with_bound, steps_bound = fast_lookahead(model, prob, x0, z_d, theta, pts, v, prune=True)
        bound = model.prune_bound
        model.prune_bound = (0.0, np.inf)  # V alone
        v_only, steps_v = fast_lookahead(model, prob, x0, z_d, theta, pts, v, prune=True)
        model.prune_bound = bound
        if np.isfinite(full).any():
            compared += 1
            assert np.argmin(with_bound) == np.argmin(full) == np.argmin(v_only)
            assert with_bound.min() == full.min()
        steps_with += steps_bound.sum()
        steps_without += steps_v.sum()
    assert compared >= 5
    assert steps_with < steps_without


def test_only_trusted_trees_get_a_finite_bound():
    """A tree with a function outside the trusted set (here ``exp``) gives ``inf`` wherever that function sits:
    under a sum, a power or a sine, though sympy's interval evaluation would return a finite enclosure for each
    (``[1 + 1/e, 1 + e]``, its square, ``[sin(1/e), 1]``); a constant that is not real gives ``inf`` too
    (issue 31: mutmut survivors that ended the tree walk at the first trusted node, or took the real part)."""
    x = sp.Symbol("x")
    inner = sp.exp(sp.sin(x))
    for expr in (1 + inner, (1 + inner) ** 2, sp.sin(inner), 1 + sp.sqrt(-2)):
        assert sup_abs(expr) == math.inf, expr
    assert sup_abs(sp.sin(x) + 2 * sp.cos(x) ** 2) == 3.0  # trusted: |sin| + 2 cos^2 <= 3, enclosed exactly


def test_plan_step_bound_adds_the_drift_and_the_control_terms_and_skips_a_zero_width_control():
    """By hand: x+ = x + 1 + 2 u1 + x u2 with u1 in [-1, 3] and u2 fixed at 0 moves at most 1 + 2 * 3 = 7 (the
    unbounded ``x u2`` never acts: its control's box is one point)."""
    from vmcdp_cli.expr.step_reach import plan_step_bound

    x = sp.Symbol("x")
    bound = plan_step_bound([x + 1], [[sp.Integer(2), x]], [x], [0], np.array([-1.0, 0.0]), np.array([3.0, 0.0]))
    assert bound == 7.0
