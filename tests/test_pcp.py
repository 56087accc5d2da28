"""Eq. 11 / 12 and the degenerate VMC line."""

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.model.pcp import is_degenerate, pcp_parameter, pcp_point
from vmcdp_cli.planning import make_planner

from .conftest import coarse_uav


def test_eq11_eq12_round_trip(rng):
    for _ in range(10):
        ref, target = rng.normal(size=3), rng.normal(size=3)
        v = rng.uniform(-0.5, 1.5, 50)
        np.testing.assert_allclose(pcp_parameter(pcp_point(v, ref, target), ref, target), v, atol=1e-12)


def test_eq11_end_points():
    ref, target = np.array([1.0, 2.0]), np.array([4.0, -2.0])
    np.testing.assert_allclose(pcp_point(np.array([0.0, 1.0]), ref, target), [ref, target])


def test_eq12_is_the_orthogonal_projection(rng):
    ref, target = rng.normal(size=3), rng.normal(size=3)
    axis = target - ref
    normal = np.cross(axis, rng.normal(size=3))
    z = pcp_point(np.array([0.3]), ref, target) + normal
    np.testing.assert_allclose(pcp_parameter(z, ref, target), [0.3], atol=1e-12)


def test_degenerate_line_is_refused_by_eq12():
    assert is_degenerate(np.ones(3), np.ones(3))
    with pytest.raises(ValueError):
        pcp_parameter(np.zeros((1, 3)), np.ones(3), np.ones(3))


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("x", [(2.0, 2.0, 1.0), (1.5, -0.5, 0.8)])
def test_planner_holds_the_state_when_the_reference_is_at_the_target(backend, x):
    """x_ref = current state = x_d: the line is degenerate and the ID law holds the state.

    Reference (eq. 47, w+ = w + T I^-1 (u - w x I w)): holding w needs the gyroscopic torque
    u = w x (I w), with I the estimated inertia, here diag(0.07, 0.07, 0.1) (well inside 0.8 N m).
    """
    data = coarse_uav()
    data["solver"]["backend"] = backend
    sc = build_scenario(parse_config(data))
    planner = make_planner("id-vmc-vi", sc.problem)
    x = np.array(x)
    u, info = planner.plan(x, x.copy(), sc.theta_initial)
    assert info.degenerate
    inertia = np.diag(sc.theta_initial[:3])  # products of inertia are 0 in the initial estimate
    assert np.all(sc.theta_initial[3:] == 0)
    np.testing.assert_allclose(u, np.cross(x, inertia @ x), atol=1e-12)
