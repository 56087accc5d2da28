"""Continuous-time models (issue 27 section 2): each discretisation against a hand-computed step, zoh against
scipy, refusals with their field path, and a continuous config whose closed loop equals the discrete one.

Kinds (docs/testing.md): hand-computed reference steps written in the test (euler, semi_implicit, rk4); a
published reference (zoh against ``scipy.signal.cont2discrete`` and the matrix exponential of the augmented
matrix, Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23(3), 1978); agreement
between methods (a continuous zoh double integrator against configs/double_integrator.yaml's discrete one).
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from typer.testing import CliRunner

import vmcdp_cli as vm
from vmcdp_cli.cli.app import app
from vmcdp_cli.errors import ConfigError
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config

from .conftest import load_yaml

T = 0.05


def _expression(drift, g, scheme, velocities=(), states=("p", "v"), parameters=(), constants=None, dt=T):
    data = load_yaml("double_integrator.yaml")
    data["system"].update(
        states=list(states), controls=["f"], drift=list(drift), input_matrix=[list(r) for r in g],
        time="continuous", discretization=scheme, parameters=list(parameters), constants=constants or {},
    )  # fmt: skip
    if velocities:
        data["system"]["velocities"] = list(velocities)
    data["simulation"]["dt"] = dt
    data["methods"] = ["id-vmc-vi"]
    return data


def _system(data, backend="numpy"):
    data = copy.deepcopy(data)
    data["solver"]["backend"] = backend
    return build_scenario(parse_config(data)).problem.system


STATES = np.random.default_rng(7).uniform([-1.0, -2.0], [1.5, 2.0], size=(9, 2))
CONTROLS = np.random.default_rng(8).uniform(-1.0, 1.0, size=(9, 1))


def _steps(system, theta=()):
    return system.step(STATES, CONTROLS, np.asarray(theta, dtype=float))


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_euler_is_x_plus_T_times_the_flow(backend):
    """x+ = x + T (f + g u) by hand, for a nonlinear f and a state-dependent g."""
    system = _system(_expression(["v", "-2 * sin(p) - 0.3 * v"], [["0"], ["1 + 0.5 * cos(p)"]], "euler"), backend)
    p, v, u = STATES[:, 0], STATES[:, 1], CONTROLS[:, 0]
    expected = np.stack([p + T * v, v + T * (-2 * np.sin(p) - 0.3 * v + (1 + 0.5 * np.cos(p)) * u)], axis=1)
    np.testing.assert_allclose(_steps(system), expected, rtol=0, atol=1e-13)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_semi_implicit_is_pendulum_v1s_own_step(backend):
    """Pendulum-v1's step as its source writes it (gymnasium/envs/classic_control/pendulum.py, ``step``):
    newthdot = thdot + (3 g / (2 l) sin(th) + 3 / (m l^2) u) dt, newth = th + newthdot dt (no clip: |w| < 8)."""
    data = load_yaml("gym_pendulum.yaml")
    data.pop("plant")
    data["solver"]["backend"] = backend
    system = build_scenario(parse_config(data)).problem.system
    th, w, u = STATES[:, 0], STATES[:, 1], CONTROLS[:, 0] * 2
    newthdot = w + (3 * 10.0 / 2 * np.sin(th) + 3.0 * u) * 0.05
    expected = np.stack([th + newthdot * 0.05, newthdot], axis=1)
    got = system.step(STATES, CONTROLS * 2, np.zeros(0))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13)


def test_semi_implicit_uses_the_new_velocities_in_a_position_drift_affine_in_them():
    """p' = a(p) + c v with the new v (hand-computed), and a parameter in the velocity's drift."""
    data = _expression(["0.5 * p + 2 * v", "-k * v"], [["0"], ["1"]], "semi_implicit", velocities=["v"],
                       parameters=["k"])  # fmt: skip
    data["adaptation"] = {"enabled": False, "true_values": [0.7], "initial_estimate": [0.7]}
    system = _system(data)
    p, v, u = STATES[:, 0], STATES[:, 1], CONTROLS[:, 0]
    v_new = v + T * (-0.7 * v + u)
    expected = np.stack([p + T * (0.5 * p + 2 * v_new), v_new], axis=1)
    np.testing.assert_allclose(_steps(system, [0.7]), expected, rtol=0, atol=1e-13)


def test_rk4_of_the_double_integrator_is_its_exact_step():
    """RK4 of p' = v, v' = f with f held is exact (the Taylor series of exp(T A) ends at A^2): p + T v + T^2/2 f."""
    system = _system(_expression(["v", "0"], [["0"], ["1"]], "rk4"))
    p, v, u = STATES[:, 0], STATES[:, 1], CONTROLS[:, 0]
    np.testing.assert_allclose(_steps(system), np.stack([p + T * v + T**2 / 2 * u, v + T * u], axis=1), atol=1e-13)


def test_rk4_of_a_damped_oscillator_is_the_fourth_order_taylor_polynomial():
    """RK4 of a linear x' = A x + B u is x+ = P4(T A) x + T Q4(T A) B u (P4 = I + M + M^2/2 + M^3/6 + M^4/24,
    Q4 = I + M/2 + M^2/6 + M^3/24), written out here."""
    a = np.array([[0.0, 1.0], [-4.0, -0.5]])
    b = np.array([[0.0], [2.0]])
    system = _system(_expression(["v", "-4 * p - 0.5 * v"], [["0"], ["2"]], "rk4"))
    m = T * a
    p4 = np.eye(2) + m + m @ m / 2 + m @ m @ m / 6 + m @ m @ m @ m / 24
    q4 = np.eye(2) + m / 2 + m @ m / 6 + m @ m @ m / 24
    expected = STATES @ p4.T + CONTROLS @ (T * q4 @ b).T
    np.testing.assert_allclose(_steps(system), expected, rtol=0, atol=1e-13)


def test_zoh_of_a_linear_system_equals_scipy_cont2discrete():
    """``kind: linear`` with ``time: continuous, discretization: zoh``: A_d, B_d are scipy.signal.cont2discrete's."""
    a = [[0.0, 1.0], [-2.0, -0.3]]
    b = [[0.0], [1.0]]
    data = load_yaml("double_integrator.yaml")
    data["system"] = {"kind": "linear", "A": a, "B": b, "u_lower": [-1.0], "u_upper": [1.0], "time": "continuous",
                      "discretization": "zoh"}  # fmt: skip
    data["solver"]["id_steps"] = 2
    data["methods"] = ["id-vmc-vi"]
    system = build_scenario(parse_config(data)).problem.system
    ad, bd, *_ = scipy.signal.cont2discrete((np.array(a), np.array(b), np.eye(2), np.zeros((2, 1))), 0.1, method="zoh")
    np.testing.assert_allclose(system.a, ad, rtol=0, atol=1e-14)
    np.testing.assert_allclose(system.b, bd, rtol=0, atol=1e-14)
    assert not np.allclose(system.a, np.eye(2) + 0.1 * np.array(a), atol=1e-4)  # not Euler's


def test_zoh_of_an_affine_expression_system_equals_the_augmented_matrix_exponential():
    """x' = A x + c + B u: [A_d, B_d, d] is the top block row of expm(T [[A, B, c], [0, 0, 0]]) (Van Loan 1978)."""
    system = _system(_expression(["v", "-2 * p - 0.3 * v + 0.4"], [["0"], ["1.5"]], "zoh"))
    big = np.zeros((4, 4))
    big[:2, :2] = [[0.0, 1.0], [-2.0, -0.3]]
    big[:2, 2] = [0.0, 1.5]
    big[:2, 3] = [0.0, 0.4]
    e = scipy.linalg.expm(T * big)
    expected = STATES @ e[:2, :2].T + CONTROLS @ e[:2, 2:3].T + e[:2, 3]
    np.testing.assert_allclose(_steps(system), expected, rtol=0, atol=1e-13)


def test_a_continuous_zoh_double_integrator_runs_the_discrete_configs_closed_loop():
    """Agreement: configs/double_integrator.yaml (p+ = p + T v + T^2/2 f) written as p' = v, v' = f with zoh gives
    the same closed loop for id-vmc-vi (its compiled kernels print the discrete trees) and for the lqr and nmpc
    baselines (which linearise and predict with the discrete model)."""
    discrete = load_yaml("double_integrator.yaml")
    discrete["simulation"]["horizon"] = 1.0
    continuous = copy.deepcopy(discrete)
    continuous["system"].update(drift=["v", "0"], input_matrix=[["0"], ["1"]], time="continuous", discretization="zoh")
    for method in ("id-vmc-vi", "lqr", "nmpc"):
        runs = [vm.simulate(build_scenario(parse_config(d | {"methods": [method]})), method) for d in (discrete, continuous)]
        cols = ["x0", "x1", "u0", "stage_cost"]
        np.testing.assert_allclose(runs[1].trajectory[cols].to_numpy(), runs[0].trajectory[cols].to_numpy(),
                                   rtol=0, atol=1e-9)  # fmt: skip
        assert len(runs[0].rows) == 10


REFUSED = {
    "rk4 of a nonlinear pendulum": (
        _expression(["v", "-9.81 * sin(p)"], [["0"], ["1"]], "rk4"), "system.discretization", "not control-affine"),
    "semi_implicit with a position drift not affine in the velocity": (
        _expression(["v**2", "0"], [["0"], ["1"]], "semi_implicit", velocities=["v"]), "system.discretization",
        "not control-affine"),
    "zoh of a nonlinear model": (
        _expression(["v", "-sin(p)"], [["0"], ["1"]], "zoh"), "system.discretization", "linear time-invariant"),
    "zoh with a parameter": (
        _expression(["v", "-k * p"], [["0"], ["1"]], "zoh", parameters=["k"]), "system.discretization",
        "parameters k"),
    "continuous without a discretization": (
        _expression(["v", "0"], [["0"], ["1"]], None), "system.discretization", "is required"),
    "semi_implicit without velocities": (
        _expression(["v", "0"], [["0"], ["1"]], "semi_implicit"), "system.velocities", "velocity states"),
    "a velocity that is not a state": (
        _expression(["v", "0"], [["0"], ["1"]], "semi_implicit", velocities=["q"]), "system.velocities.0",
        "is not a state"),
}


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_refused_discretizations_name_the_field_in_one_sentence(case):
    data, path, text = REFUSED[case]
    with pytest.raises(ConfigError) as exc:
        build_scenario(parse_config(copy.deepcopy(data)))
    problems = dict(exc.value.problems)
    assert path in problems, exc.value.problems
    assert text in problems[path]
    assert problems[path].count(". ") == 0  # one sentence


def test_a_discretization_on_a_discrete_model_is_refused_and_the_cli_exits_2(write_config):
    data = load_yaml("double_integrator.yaml")
    data["system"]["discretization"] = "euler"
    result = CliRunner().invoke(app, ["validate", "--no-preflight", str(write_config(data))])
    assert result.exit_code == 2, result.output
    assert "system.discretization: applies only with system.time: continuous" in result.output
    assert "Traceback" not in result.output
    data = _expression(["v", "-9.81 * sin(p)"], [["0"], ["1"]], "rk4")
    result = CliRunner().invoke(app, ["validate", "--no-preflight", str(write_config(data, "rk4.yaml"))])
    assert result.exit_code == 2 and "system.discretization: rk4 of this model is not control-affine" in result.output
