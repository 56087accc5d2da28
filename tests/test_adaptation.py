"""Eq. 40 and its guard."""

import numpy as np

from vmcdp_cli.model.adaptation import AdaptationRule
from vmcdp_cli.model.systems import SkidSteer, UAVRates, inertia_params

I_TRUE = inertia_params(np.array([[0.09, 0, 0.01], [0, 0.05, 0], [0.01, 0, 0.3]]))
I_HAT = inertia_params(np.diag([0.07, 0.07, 0.1]))


def test_eq40_step_written_out():
    s = UAVRates()
    x = np.array([1.9, 2.05, 0.98])
    z = np.array([2.0, 2.0, 1.0])
    u, _ = s.id_control(x[None], z, I_HAT)
    x_pred = s.step(x[None], u, I_HAT)[0]
    x_meas = s.step(x[None], u, I_TRUE)[0]
    alpha = np.array([1e-3] * 3 + [1e-4] * 3)
    new, why = AdaptationRule(alpha).update(s, I_HAT, x, z, x_meas, x_pred)
    assert why == ""
    jac = s.control_param_jacobian(x[None], z, I_HAT)
    g = s.input_matrix(x[None], I_HAT)[0]
    np.testing.assert_allclose(new, I_HAT - np.diag(alpha) @ jac.T @ g.T @ (x_meas - x_pred), atol=1e-15)
    assert not new.flags.writeable


def test_no_error_no_update():
    s = UAVRates()
    x = np.array([1.0, 0.5, 0.2])
    new, why = AdaptationRule(np.asarray(1e-3)).update(s, I_HAT, x, x, x, x)
    np.testing.assert_array_equal(new, I_HAT)


def test_non_physical_estimate_is_rejected_and_kept():
    s = UAVRates()
    x = np.array([1.9, 2.05, 0.98])
    z = np.array([2.0, 2.0, 1.0])
    u, _ = s.id_control(x[None], z, I_HAT)
    x_pred = s.step(x[None], u, I_HAT)[0]
    x_meas = x_pred + np.array([5.0, -5.0, 5.0])
    new, why = AdaptationRule(np.asarray(10.0)).update(s, I_HAT, x, z, x_meas, x_pred)
    assert "positive definite" in why or "bound" in why
    np.testing.assert_array_equal(new, I_HAT)


def test_non_finite_step_is_rejected():
    s = UAVRates()
    x = np.array([1.0, 1.0, 1.0])
    new, why = AdaptationRule(np.asarray(np.inf)).update(s, I_HAT, x, x + 0.01, x + 1.0, x)
    assert why == "non-finite estimate"
    np.testing.assert_array_equal(new, I_HAT)


def test_bounds_reject_a_step():
    s = SkidSteer()
    x = np.array([0.0, 0.0, 0.0])
    z = np.array([0.1, 0.001])
    rule = AdaptationRule(np.asarray(2.0), lower=np.array([-0.1]), upper=np.array([0.1]))
    u, _ = s.id_control(x[None], z, [0.0])
    x_pred = s.step(x[None], u, [0.0])[0]
    x_meas = x_pred + np.array([0.0, 0.0, 1.0])  # turned 1 rad more than predicted: b_c pushed up
    new, why = rule.update(s, np.array([0.0]), x, z, x_meas, x_pred)
    assert why == "above bound: b_c"
    np.testing.assert_array_equal(new, [0.0])


def test_skid_bias_estimate_moves_toward_the_true_bias():
    s = SkidSteer()
    x = np.array([1.0, 1.0, 0.3])
    z = np.array([1.15, 1.1])
    b_true, b_hat = np.deg2rad(-3.0), 0.0
    u, _ = s.id_control(x[None], z, [b_hat])
    x_pred = s.step(x[None], u, [b_hat])[0]
    x_meas = s.step(x[None], u, [b_true])[0]
    new, _ = AdaptationRule(np.asarray(5.0)).update(s, np.array([b_hat]), x, z, x_meas, x_pred)
    assert b_true < new[0] < b_hat
