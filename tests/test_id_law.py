"""The inverse-dynamics law (eq. 7) and the system derivatives used by eq. 40."""

import numpy as np
import pytest

from vmcdp_cli.model.systems import LinearSystem, SkidSteer, UAVRates, inertia_params

I_TRUE = inertia_params(np.array([[0.09, 0, 0.01], [0, 0.05, 0], [0.01, 0, 0.3]]))
I_HAT = inertia_params(np.diag([0.07, 0.07, 0.1]))


def test_uav_pinv_matches_numpy_pinv(rng):
    s = UAVRates()
    x = rng.normal(size=(5, 3))
    np.testing.assert_allclose(s.input_matrix_pinv(x, I_TRUE), np.linalg.pinv(s.input_matrix(x, I_TRUE)), atol=1e-12)


@pytest.mark.parametrize("theta", [I_TRUE, I_HAT])
def test_id_law_lands_exactly_on_a_reachable_target(theta, rng):
    """With the nominal model, an admissible unsaturated control reaches the target in one step."""
    s = UAVRates()
    x = rng.uniform(-1, 3, size=(300, 3))
    target = x + rng.uniform(-0.05, 0.05, size=x.shape)
    u, u_raw = s.id_control(x, target, theta)
    reachable = s.admissible(u_raw)
    assert reachable.sum() > 50
    np.testing.assert_allclose(s.step(x[reachable], u[reachable], theta), target[reachable], atol=1e-12)


def test_saturation_is_never_exceeded(rng):
    s = UAVRates()
    x = rng.uniform(-1, 3, size=(1000, 3))
    target = rng.uniform(-10, 10, size=(1000, 3))
    u, u_raw = s.id_control(x, target, I_HAT)
    assert np.all(np.abs(u) <= 0.8)
    assert np.any(np.abs(u_raw) > 0.8)  # the test exercises saturation
    sk = SkidSteer()
    xs = np.column_stack([rng.uniform(0, 10, (500, 2)), rng.uniform(-np.pi, np.pi, 500)])
    us, _ = sk.id_control(xs, rng.uniform(-20, 20, (500, 2)), np.array([0.0]))
    assert np.all((us[:, 0] >= 0) & (us[:, 0] <= 2.0))
    assert np.all(np.abs(us[:, 1]) <= np.deg2rad(30) + 1e-15)


def test_uav_drift_matches_eq_47_for_one_state():
    s = UAVRates(dt=0.1)
    inertia = np.array([[0.09, 0, 0.01], [0, 0.05, 0], [0.01, 0, 0.3]])
    w = np.array([0.3, -1.2, 2.0])
    u = np.array([0.1, -0.2, 0.3])
    expected = w - 0.1 * np.linalg.inv(inertia) @ np.cross(w, inertia @ w) + 0.1 * np.linalg.inv(inertia) @ u
    np.testing.assert_allclose(s.step(w[None], u[None], I_TRUE)[0], expected, atol=1e-14)


def _finite_difference_jacobian(system, x, z, theta):
    """Reference du/dtheta by central differences, written out here."""
    jac = np.zeros((system.m, system.p))
    for k in range(system.p):
        h = 1e-7
        tp, tm = theta.copy(), theta.copy()
        tp[k] += h
        tm[k] -= h
        jac[:, k] = (system.id_control(x, z, tp)[1][0] - system.id_control(x, z, tm)[1][0]) / (2 * h)
    return jac


def test_uav_analytic_param_jacobian_matches_finite_differences(rng):
    s = UAVRates()
    for _ in range(20):
        w = rng.uniform(-1, 3, 3)
        z = w + rng.uniform(-0.02, 0.02, 3)  # unsaturated
        np.testing.assert_allclose(
            s.control_param_jacobian(w[None], z, I_HAT), _finite_difference_jacobian(s, w[None], z, I_HAT), atol=1e-6
        )


def test_param_jacobian_is_of_the_unsaturated_law_eq_35():
    """Far targets saturate u, but du/dtheta is that of G^+ [x_t - F] (eq. 35)."""
    s = UAVRates()
    w = np.array([0.5, -0.2, 0.1])
    z = np.array([5.0, 0.0, 0.0])
    h = 1e-7
    for k in range(6):
        tp, tm = I_HAT.copy(), I_HAT.copy()
        tp[k] += h
        tm[k] -= h
        fd = (s.inverse_dynamics(w[None], z, tp)[0] - s.inverse_dynamics(w[None], z, tm)[0]) / (2 * h)
        np.testing.assert_allclose(s.control_param_jacobian(w[None], z, I_HAT)[:, k], fd, atol=1e-6)


def test_skid_steer_pinv_and_bias_jacobian(rng):
    s = SkidSteer()
    x = np.column_stack([rng.uniform(0, 10, (6, 2)), rng.uniform(-np.pi, np.pi, 6)])
    np.testing.assert_allclose(s.input_matrix_pinv(x, [0.0]), np.linalg.pinv(s.input_matrix(x, [0.0])), atol=1e-12)
    x1 = np.array([[1.0, 1.0, 0.7]])
    z = np.array([1.1, 1.15])
    np.testing.assert_allclose(
        s.control_param_jacobian(x1, z, np.array([0.01])), _finite_difference_jacobian(s, x1, z, np.array([0.01])),
        atol=1e-6,
    )  # fmt: skip


def test_base_class_finite_difference_jacobian_on_linear_system(rng):
    """A system without analytic derivatives uses the base-class central differences."""

    class Scaled(LinearSystem):
        param_names = ("gain",)

        def input_matrix(self, x, theta):
            return np.broadcast_to(self.b * theta[0], (np.atleast_2d(x).shape[0],) + self.b.shape)

    s = Scaled(np.eye(2), np.array([[1.0, 0.0], [0.0, 2.0]]), [-10, -10], [10, 10], 0.1)
    x = np.array([[0.2, -0.3]])
    z = np.array([0.25, -0.2])
    theta = np.array([1.5])
    # u = (z - x) / (gain * b_ii): du/dgain = -(z - x) / (gain^2 b_ii)
    expected = (-(z - x[0]) / (theta[0] ** 2 * np.array([1.0, 2.0])))[:, None]
    np.testing.assert_allclose(s.control_param_jacobian(x, z, theta), expected, rtol=1e-6)
