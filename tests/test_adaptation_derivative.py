"""Eq. 34-35: the adaptation derivative in the paper's form ("predicted") and toward the state-to-reach ("target").

Each form is checked against central differences of the law it differentiates, written out here:
``u(theta) = G^+(x, theta) [aim - F(x, theta)]`` with ``aim`` held fixed.
"""

import numpy as np
import pytest

from vmcdp_cli.model.adaptation import AdaptationRule
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.model.systems import UAVRates, inertia_params

from .conftest import load_yaml

I_TRUE = inertia_params(np.array([[0.09, 0, 0.01], [0, 0.05, 0], [0.01, 0, 0.3]]))
I_HAT = inertia_params(np.diag([0.07, 0.07, 0.1]))


def _law(system, x, aim, theta):
    g = system.input_matrix(x[None], theta)[0]
    f = system.drift(x[None], theta)[0]
    return np.linalg.pinv(g) @ system.state_difference(aim, f)


def _central_difference(system, x, aim, theta, h=1e-6):
    jac = np.zeros((system.m, system.p))
    for k in range(system.p):
        tp, tm = theta.copy(), theta.copy()
        tp[k] += h
        tm[k] -= h
        jac[:, k] = (_law(system, x, aim, tp) - _law(system, x, aim, tm)) / (2 * h)
    return jac


def _saturated_step(system, theta):
    """A state far from the command, so the ID control toward it saturates (Example 1's rising phase)."""
    x = np.array([0.2, -0.1, 0.05])
    z = np.array([2.0, 2.0, 1.0])
    u, u_raw = system.id_control(x[None], z, theta)
    assert np.any(np.abs(u_raw) > system.u_upper)  # the premise: saturated
    x_pred = system.step(x[None], u, theta)[0]
    x_meas = system.step(x[None], u, I_TRUE)[0]
    return x, z, x_pred, x_meas


def _drag_system():
    return build_scenario(parse_config(load_yaml("drag_velocity.yaml"))).problem.system


@pytest.mark.parametrize("make", [UAVRates, _drag_system], ids=["uav", "expression"])
def test_both_forms_match_central_differences_of_their_law(make):
    system = make()
    theta = I_HAT if system.p == 6 else np.array([0.17])
    x = np.array([0.2, -0.1, 0.05])[: system.n]
    aims = {"target": np.array([2.0, 2.0, 1.0])[: system.n], "predicted": x + np.array([0.3, 0.1, -0.2])[: system.n]}
    for aim in aims.values():
        analytic = system.control_param_jacobian(x[None], aim, theta)
        numeric = _central_difference(system, x, aim, theta)
        np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-8)


def test_predicted_form_differentiates_toward_the_nominal_prediction():
    s = UAVRates()
    x, z, x_pred, x_meas = _saturated_step(s, I_HAT)
    alpha = np.array([1e-3] * 3 + [1e-4] * 3)
    g = s.input_matrix(x[None], I_HAT)[0]
    expected = {
        "predicted": I_HAT - np.diag(alpha) @ _central_difference(s, x, x_pred, I_HAT).T @ g.T @ (x_meas - x_pred),
        "target": I_HAT - np.diag(alpha) @ _central_difference(s, x, z, I_HAT).T @ g.T @ (x_meas - x_pred),
    }
    got = {}
    for form in expected:
        got[form], why = AdaptationRule(alpha, derivative=form).update(s, I_HAT, x, z, x_meas, x_pred)
        assert why == ""
        np.testing.assert_allclose(got[form], expected[form], rtol=0, atol=1e-10)
    # saturated: the two forms give different steps (they agree only without saturation)
    assert np.max(np.abs(got["predicted"] - got["target"])) > 1e-6


def test_forms_agree_when_the_control_is_not_saturated():
    s = UAVRates()
    x = np.array([1.9, 2.05, 0.98])
    z = np.array([2.0, 2.0, 1.0])
    u, u_raw = s.id_control(x[None], z, I_HAT)
    np.testing.assert_array_equal(u, u_raw)
    x_pred = s.step(x[None], u, I_HAT)[0]
    x_meas = s.step(x[None], u, I_TRUE)[0]
    a = np.asarray(1e-3)
    new_p, _ = AdaptationRule(a, derivative="predicted").update(s, I_HAT, x, z, x_meas, x_pred)
    new_t, _ = AdaptationRule(a, derivative="target").update(s, I_HAT, x, z, x_meas, x_pred)
    np.testing.assert_allclose(new_p, new_t, rtol=0, atol=1e-12)


def test_config_default_is_the_papers_form():
    sc = build_scenario(parse_config(load_yaml("uav.yaml")))
    assert sc.adaptation.derivative == "predicted"
    data = load_yaml("uav.yaml")
    data["adaptation"]["derivative"] = "target"
    assert build_scenario(parse_config(data)).adaptation.derivative == "target"
