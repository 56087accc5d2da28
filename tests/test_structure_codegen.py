"""Generated kernels exploit a diagonal G the expressions reveal (issue 30), with unchanged results.

Kinds: a property of the printer (which systems get the diagonal solve), agreement between methods
(the diagonal solve against the general QR solve ``_lstsq`` and numpy's ``lstsq``; the diagonal-inertia
Example 1 UAV written as expressions against the built-in UAV with the same diagonal inertia, every
method along the closed loop). Speed is not asserted (the machine running the suite is shared).
"""

from __future__ import annotations

import numpy as np
import pytest

from vmcdp_cli.model.codegen import diagonal_input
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


def test_only_a_square_g_with_zero_off_diagonal_trees_gets_the_diagonal_solve():
    diag = _system(_expressions(["id-vi"]))
    assert "_diagonal_solve(g, r, u)" in diag.kernel_spec().source
    full = _system(load_yaml("uav_expressions.yaml"))  # full inertia: coupled G
    assert "_diagonal_solve" not in full.kernel_spec().source and "_lstsq(g, r, u)" in full.kernel_spec().source
    rect = load_yaml("double_integrator.yaml")  # 2 x 1 G
    rect["solver"]["id_steps"] = 1
    assert "_diagonal_solve" not in _system(rect).kernel_spec().source
    import sympy as sp

    x = sp.Symbol("x", real=True)
    assert diagonal_input([[x, sp.Integer(0)], [sp.Float(0.0), 2 * x]])
    assert diagonal_input([[x, x - x], [sp.Integer(0), x]])  # sympy reduces x - x to 0
    # zero only by an identity sympy does not apply on its own: conservatively the general solve
    assert not diagonal_input([[x, sp.sin(x) ** 2 + sp.cos(x) ** 2 - 1], [sp.Integer(0), x]])
    assert not diagonal_input([[x, x * 0 + sp.Symbol("y")], [sp.Integer(0), x]])  # a term that is not zero
    assert not diagonal_input([[x, sp.Integer(0)]])  # not square


def test_diagonal_solve_equals_the_general_solve(rng):
    """Random diagonals (either sign, wide range) and the rank-deficient and non-finite cases, which go to _lstsq."""
    module = _system(_expressions(["id-vi"]))._module()
    u, u_ref = np.empty(3), np.empty(3)
    for _ in range(200):
        g = np.diag(rng.choice([-1.0, 1.0], 3) * 10.0 ** rng.uniform(-6, 6, 3))
        r = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 3)
        module._diagonal_solve(g, r, u)
        module._lstsq(g, r, u_ref)
        np.testing.assert_allclose(u, u_ref, rtol=1e-14, atol=0)
        np.testing.assert_allclose(u, np.linalg.lstsq(g, r, rcond=None)[0], rtol=1e-14, atol=0)
    for bad in (np.diag([1.0, 0.0, 2.0]), np.diag([1.0, 1e-300, 2.0]), np.diag([1.0, np.nan, 2.0]),
                np.diag([np.inf, 1.0, 1.0])):  # fmt: skip
        r = np.array([0.3, -0.2, 0.5])
        module._diagonal_solve(bad, r, u)
        module._lstsq(bad, r, u_ref)
        np.testing.assert_array_equal(u, u_ref)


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
