"""Expression-defined systems: the whitelist parser, sympy derivatives, and the UAV written as expressions."""

import numpy as np
import pytest
import sympy as sp

from vmcdp_cli.expr.expressions import ExpressionError, evaluate, parse
from vmcdp_cli.model.systems import UAVRates, inertia_params
from vmcdp_cli.model.systems.expression import ExpressionSystem

X, Y = sp.symbols("x y")
SYMS = {"x": X, "y": Y, "T": sp.Float(0.1)}


@pytest.mark.parametrize(
    "text,token",
    [
        ("x.real", "attribute access"),
        ("x[0]", "subscript"),
        ("(lambda: 1)()", "plain function calls"),
        ("[x for x in y]", "comprehension"),
        ("__import__('os')", "__import__"),
        ("open('f')", "'open'"),
        ("z + 1", "unknown name 'z'"),
        ("'a'", "only numbers"),
        ("x if y else 1", "conditional"),
        ("x < y", "comparison"),
        ("x % 2", "'%'"),
        ("x // 2", "'//'"),
        ("sin(x, y)", "sin takes 1"),
        ("max(x, y=1)", "argument"),
        ("x +", "syntax error"),
        ("1 / 0", "division by zero"),
        ("(x := 2)", "assignment"),
        ("True", "only numbers"),
    ],
)
def test_parser_rejects_and_names_the_token(text, token):
    with pytest.raises(ExpressionError) as err:
        parse(text, SYMS)
    assert token in str(err.value)


def test_parser_accepts_arithmetic_and_allowed_functions(rng):
    e = parse("atan2(y, x) + sqrt(abs(x)) * exp(-y**2) - max(x, y) / (2 + cos(x)) + pi * T", SYMS)
    x, y = rng.normal(size=50), rng.normal(size=50)
    ref = np.arctan2(y, x) + np.sqrt(np.abs(x)) * np.exp(-(y**2)) - np.maximum(x, y) / (2 + np.cos(x)) + np.pi * 0.1
    np.testing.assert_allclose(evaluate(e, {X: x, Y: y}, (50,)), ref, rtol=1e-13, atol=1e-13)


def _uav_expressions():
    """The UAV of eq. 47 written out as expression strings, generated here with sympy."""
    w = sp.Matrix(sp.symbols("wx wy wz"))
    ixx, iyy, izz, ixy, ixz, iyz = sp.symbols("Ixx Iyy Izz Ixy Ixz Iyz")
    inertia = sp.Matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    t = sp.Symbol("T")
    inv = inertia.inv()
    drift = w - t * inv * w.cross(inertia * w)
    g = t * inv
    return [str(e) for e in drift], [[str(g[i, j]) for j in range(3)] for i in range(3)]


def test_expression_uav_reproduces_the_built_in_system(rng):
    drift, gmat = _uav_expressions()
    expr = ExpressionSystem.from_expressions(
        ["wx", "wy", "wz"], ["ux", "uy", "uz"], ["Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"], {}, drift, gmat,
        [-0.8] * 3, [0.8] * 3, 0.1,
    )  # fmt: skip
    built = UAVRates(dt=0.1)
    theta = inertia_params(np.array([[0.09, 0, 0.01], [0, 0.05, 0], [0.01, 0, 0.3]]))
    x = rng.uniform(-1, 3, (200, 3))
    u = rng.uniform(-0.8, 0.8, (200, 3))
    np.testing.assert_allclose(expr.drift(x, theta), built.drift(x, theta), rtol=0, atol=1e-12)
    np.testing.assert_allclose(expr.input_matrix(x, theta), built.input_matrix(x, theta), rtol=0, atol=1e-12)
    np.testing.assert_allclose(expr.step(x, u, theta), built.step(x, u, theta), rtol=0, atol=1e-12)
    z = x + rng.uniform(-0.1, 0.1, x.shape)
    np.testing.assert_allclose(expr.id_control(x, z, theta)[1], built.id_control(x, z, theta)[1], atol=1e-10)
    # du/dtheta from sympy derivatives of F and G against the analytic built-in form
    for i in range(10):
        np.testing.assert_allclose(
            expr.control_param_jacobian(x[i : i + 1], z[i], theta),
            built.control_param_jacobian(x[i : i + 1], z[i], theta),
            rtol=1e-8, atol=1e-8,
        )  # fmt: skip


def test_expression_jacobian_for_a_non_square_input_matrix(rng):
    """du/dtheta through the pseudo-inverse derivative, against central differences of u."""
    s = ExpressionSystem.from_expressions(
        ["a", "b", "c"], ["u"], ["k"], {}, ["a + T*b", "b - T*k*a", "c"], [["T*k"], ["T"], ["T*sin(a)"]],
        [-10.0], [10.0], 0.1,
    )  # fmt: skip
    theta = np.array([0.7])
    for _ in range(5):
        x = rng.normal(size=(1, 3))
        z = rng.normal(size=3)
        h = 1e-6
        fd = (s.inverse_dynamics(x, z, theta + h) - s.inverse_dynamics(x, z, theta - h)) / (2 * h)
        np.testing.assert_allclose(s.control_param_jacobian(x, z, theta)[:, 0], fd[0], rtol=1e-6, atol=1e-8)
