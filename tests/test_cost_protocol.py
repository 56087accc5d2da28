"""The :class:`~vmcdp_cli.model.costs.Cost` protocol, the time step held by the system alone, and each
system's own symbolic model (issue 25, part 2)."""

from __future__ import annotations

import typing

import numpy as np
import pytest

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.model.costs import COST_KINDS, Cost, CostKind, ExpressionCost, MinimumTimeCost, QuadraticTrackingCost
from vmcdp_cli.model.systems.base import ControlAffineSystem
from vmcdp_cli.model.tracking import cost_tracked_dims
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config

from .conftest import load_yaml


def _costs():
    quadratic = QuadraticTrackingCost(np.diag([1.0, 0.0]), 0.1 * np.eye(1), (0, 1))
    minimum_time = MinimumTimeCost((0, 1))
    expression = ExpressionCost("(p - p_d)**2 + T * v", "2 * u**2", 0.1, (0, 1), ("p", "v"), ("u",), {})
    return quadratic, minimum_time, expression


def test_every_cost_class_satisfies_the_protocol_and_names_its_kind():
    kinds = []
    for cost in _costs():
        assert isinstance(cost, Cost)
        kinds.append(cost.kind)
    assert kinds == ["quadratic", "minimum_time", "expression"]
    assert tuple(kinds) == COST_KINDS == typing.get_args(CostKind)


def test_a_cost_takes_the_time_step_from_its_caller_and_holds_none():
    x, u, z_d = np.array([[0.5, -1.0], [2.0, 0.3]]), np.array([[0.4], [-0.2]]), np.array([1.0, 0.0])
    for cost in _costs():
        assert not hasattr(cost, "dt")
        running = cost.state_part(x, z_d) + cost.control_part(u)
        for dt in (0.1, 0.25):
            np.testing.assert_allclose(cost.stage(x, u, z_d, dt), dt * running, rtol=1e-15, atol=0.0)
    quadratic, minimum_time, expression = _costs()
    assert minimum_time.stage_floor(0.25) == 0.25
    assert quadratic.stage_floor(0.25) == 0.0 and expression.stage_floor(0.25) == 0.0
    # T in an expression is a constant of the formula, folded in when it is parsed: 0.1 here
    assert expression.state_part(np.array([[1.0, 3.0]]), np.array([1.0, 0.0]))[0] == pytest.approx(0.3, rel=1e-15)


def test_each_cost_says_what_it_tracks_weights_and_trees():
    quadratic, minimum_time, expression = _costs()
    assert quadratic.tracked_plan_dims() == (0,)  # Q's zero diagonal entry drops v
    assert minimum_time.tracked_plan_dims() == ()
    assert expression.tracked_plan_dims() == (0,)  # p_d appears, v_d does not
    assert cost_tracked_dims(minimum_time, 2) == (0, 1)  # tracks nothing: the whole command counts
    q, r = quadratic.weights()
    np.testing.assert_array_equal(q, np.diag([1.0, 0.0]))
    np.testing.assert_array_equal(r, 0.1 * np.eye(1))
    assert minimum_time.weights() is None and expression.weights() is None
    assert quadratic.symbolic_cost() is None and minimum_time.symbolic_cost() is None
    sym = expression.symbolic_cost()
    assert (len(sym.x), len(sym.z_d), len(sym.u)) == (2, 2, 1)
    assert sym.state_part.free_symbols == {sym.x[0], sym.x[1], sym.z_d[0]}


@pytest.mark.parametrize("name", ["uav.yaml", "skid_steer.yaml"])
def test_a_built_problem_holds_the_time_step_in_its_system_only(name):
    data = load_yaml(name)
    data["simulation"]["dt"] = 0.05
    problem = build_scenario(parse_config(data)).problem
    assert problem.system.dt == 0.05
    assert not hasattr(problem.cost, "dt")
    from vmcdp_cli.planning.kernels.fastpath import CompiledModel

    model = CompiledModel(problem)
    assert model.dt == problem.system.dt


class _NoFormulas(ControlAffineSystem):
    state_names, control_names, param_names = ("x",), ("u",), ()
    u_lower, u_upper, dt = np.array([-1.0]), np.array([1.0]), 0.1

    def drift(self, x, theta):
        return np.atleast_2d(x)

    def input_matrix(self, x, theta):
        return np.full((np.atleast_2d(x).shape[0], 1, 1), self.dt)


def test_a_system_without_formulas_is_refused_naming_the_system_field():
    with pytest.raises(ConfigError) as info:
        _NoFormulas().symbolic_model()
    assert "system" in str(info.value) and "_NoFormulas has no symbolic model" in str(info.value)
