"""Generated kernels exploit the structure of G the expressions reveal (issue 30), with unchanged results.

Kinds: a property of the printer (which systems get the diagonal solve, which the once-per-step inverse
of a G over the parameters only), agreement between methods (the diagonal solve against the general QR
solve ``_lstsq`` and numpy's ``lstsq``; the constant-G step against numpy's least-squares step; the
diagonal-inertia Example 1 UAV written as expressions against the built-in UAV with the same diagonal
inertia, every method along the closed loop). Speed is not asserted (the machine running the suite is
shared).
"""

from __future__ import annotations

import numpy as np
import pytest

from vmcdp_cli.model.codegen import constant_input, diagonal_input
from vmcdp_cli.model.systems.expression import ExpressionSystem
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.experiment.simulate import simulate

from .conftest import coarse_uav, load_yaml

#: Eq. 47 with I = diag(Ixx, Iyy, Izz), as the shipped config writes it: G = T diag(1 / I).
DIAGONAL_UAV = load_yaml("uav_diagonal_expressions.yaml")["system"]
INERTIA = [0.07, 0.07, 0.1]


def _builtin(methods) -> dict:
    data = coarse_uav(nodes=9, action_nodes=9, horizon=1.0, methods=list(methods))
    data["adaptation"] = {"enabled": False, "true_values": INERTIA + [0.0, 0.0, 0.0],
                          "initial_estimate": INERTIA + [0.0, 0.0, 0.0]}  # fmt: skip
    return data


def _expressions(methods) -> dict:
    data = _builtin(methods)
    data["system"] = dict(DIAGONAL_UAV)
    data["adaptation"] = {"enabled": False, "true_values": INERTIA, "initial_estimate": INERTIA}
    return data


def _system(data):
    return build_scenario(parse_config(data)).problem.system


def _small(input_matrix, parameters=("k",), angles=("a",), id_steps=1) -> ExpressionSystem:
    """A two-state system with drift ``(a + T b, b - T sin(a) k)`` and the given G (trees over a, b, k)."""
    return ExpressionSystem.from_expressions(
        ["a", "b"], [f"u{j}" for j in range(len(input_matrix[0]))], list(parameters), {},
        ["a + T * b", "b - T * sin(a) * k"], input_matrix, [-2.0] * len(input_matrix[0]), [2.0] * len(input_matrix[0]),
        0.1, angles=list(angles), id_steps=id_steps,
    )  # fmt: skip


STATE_DIAGONAL = [["1 + a**2", "0"], ["0", "2 + cos(b)"]]
CONSTANT_GENERAL = [["k", "2 * k"], ["0.5", "3"]]  # not symmetric: a transposed G+ changes u


def _id_step_source(system) -> str:
    source = system.kernel_spec().source
    return source[source.index("def id_step"):]


def test_which_g_gets_which_solve():
    """Diagonal over the state: the division per row; over the parameters only: G+ in make_aux; else QR."""
    assert "_diagonal_solve(g, r, u)" in _id_step_source(_small(STATE_DIAGONAL))
    state_full = _small([["1 + a**2", "b"], ["0.5", "2"]])
    assert "_lstsq(g, r, u)" in _id_step_source(state_full) and "_input_pinv" not in state_full.kernel_spec().source
    for system in (_system(_expressions(["id-vi"])), _system(load_yaml("uav_expressions.yaml")), _small(CONSTANT_GENERAL)):
        source = system.kernel_spec().source
        assert "_input_pinv(g, aux, " in source[source.index("def make_aux"):source.index("def drift_and_input")]
        assert "_lstsq" not in _id_step_source(system) and "_diagonal_solve" not in source
    rect = load_yaml("double_integrator.yaml")  # 2 x 1 G over constants only: its least-squares inverse too
    rect["solver"]["id_steps"] = 1
    assert "_input_pinv(g, aux, " in _system(rect).kernel_spec().source
    assert "_input_pinv" not in _small(CONSTANT_GENERAL, id_steps=2).kernel_spec().source  # the r-step law
    import sympy as sp

    x = sp.Symbol("x", real=True)
    assert diagonal_input([[x, sp.Integer(0)], [sp.Float(0.0), 2 * x]])
    assert diagonal_input([[x, x - x], [sp.Integer(0), x]])  # sympy reduces x - x to 0
    # zero only by an identity sympy does not apply on its own: conservatively the general solve
    assert not diagonal_input([[x, sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1], [sp.Integer(0), x]])
    assert not diagonal_input([[x, x * 0 + sp.Symbol("y")], [sp.Integer(0), x]])  # a term that is not zero
    assert not diagonal_input([[x, sp.Integer(0)]])  # not square
    k = sp.Symbol("k", real=True)
    assert constant_input([[k, 2 * k], [sp.Float(0.5), sp.Integer(3)]], [k])
    assert not constant_input([[k, x]], [k]) and not constant_input([], [k])


def test_diagonal_solve_equals_the_general_solve(rng):
    """Random diagonals (either sign, wide range) and the rank-deficient and non-finite cases, which go to _lstsq."""
    module = _small(STATE_DIAGONAL)._module()
    u, u_ref = np.empty(2), np.empty(2)
    for _ in range(200):
        g = np.diag(rng.choice([-1.0, 1.0], 2) * 10.0 ** rng.uniform(-6, 6, 2))
        r = rng.normal(size=2) * 10.0 ** rng.uniform(-3, 3)
        module._diagonal_solve(g, r, u)
        module._lstsq(g, r, u_ref)
        np.testing.assert_allclose(u, u_ref, rtol=1e-14, atol=0)
        np.testing.assert_allclose(u, np.linalg.lstsq(g, r, rcond=None)[0], rtol=1e-14, atol=0)
    for bad in (np.diag([1.0, 0.0]), np.diag([1.0, 1e-300]), np.diag([1.0, np.nan]), np.diag([np.inf, 1.0])):
        r = np.array([0.3, -0.2])
        module._diagonal_solve(bad, r, u)
        module._lstsq(bad, r, u_ref)
        np.testing.assert_array_equal(u, u_ref)


def _least_squares_step(system, x, z, theta):
    """Eq. 7 by numpy: u = clip(lstsq(G, z - F)) with the angle of z - F wrapped, then x+ = F + G u."""
    f = system.drift(x[None], theta)[0]
    g = system.input_matrix(x[None], theta)[0]
    r = z - f
    r[0] = (r[0] + np.pi) % (2 * np.pi) - np.pi  # the angle a (wrap to [-pi, pi))
    u = np.clip(np.linalg.lstsq(g, r, rcond=None)[0], system.u_lower, system.u_upper)
    return u, f + g @ u


@pytest.mark.parametrize("input_matrix", [CONSTANT_GENERAL, [["k", "k"], ["k", "k"]], [["0.5 * k"], ["k"]]],
                         ids=["square", "rank_deficient", "rectangular"])  # fmt: skip
def test_constant_input_step_equals_the_least_squares_step(input_matrix, rng):
    """The once-per-step G+ gives numpy's least-squares control (saturated) and next state, wrap included."""
    system = _small(input_matrix)
    module = system._module()
    assert "_input_pinv" in system.kernel_spec().source
    u, xn = np.empty(system.m), np.empty(2)
    for _ in range(100):
        theta = np.array([rng.uniform(0.2, 3.0)])
        aux = module.make_aux(theta, np.zeros(0))
        x = rng.uniform(-3.0, 3.0, 2)
        z = x + rng.normal(scale=0.3, size=2) + np.array([2 * np.pi * rng.integers(-1, 2), 0.0])
        module.id_step(x, z, aux, u, xn)
        u_ref, xn_ref = _least_squares_step(system, x, z, theta)
        np.testing.assert_allclose(u, u_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(xn, xn_ref, rtol=1e-12, atol=1e-12)
    aux = module.make_aux(np.array([np.nan]), np.zeros(0))  # a non-finite G: no control, as _lstsq gives
    module.id_step(np.zeros(2), np.ones(2), aux, u, xn)
    assert np.all(np.isnan(u))


@pytest.mark.parametrize("method", ["id-vi", "id-vmc-vi", "vi"])
def test_diagonal_uav_written_as_expressions_equals_the_built_in(method):
    """The same trajectory and controls (1e-9) and performance index (1e-9) as the built-in UAV, diagonal inertia."""
    out = {}
    for name, data in (("builtin", _builtin([method])), ("expressions", _expressions([method]))):
        rows: list[dict] = []
        summary = simulate(build_scenario(parse_config(data)), method, rows.append)
        out[name] = (rows, summary)
    ref, new = out["builtin"][0], out["expressions"][0]
    assert len(ref) == len(new) == 10
    for key in ("x0", "x1", "x2", "u0", "u1", "u2"):
        np.testing.assert_allclose([r[key] for r in new], [r[key] for r in ref], rtol=0, atol=1e-9, err_msg=key)
    assert out["expressions"][1].performance_index == pytest.approx(out["builtin"][1].performance_index, abs=1e-9)
