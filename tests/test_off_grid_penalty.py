"""Successors that leave the ID-VI grid or the ID-VMC-VI line cost the penalty (eq. 8 / eq. 15).

A 1-D system with a strong drift to the right, ``p+ = p + 0.5 + T a`` with ``|a| <= 1``
(``T = 0.1``), on the grid [0, 2] with 9 nodes. One step moves p right by 0.4 to 0.6,
so from nodes close to the right end the successor leaves the grid whatever the ID
law does, and a command to the left of a node can never be reached from it.

The reference is the policy-evaluation fixed point computed here with ``np.interp``
and an explicit off-box test: ``V(p) = min(L + V(p+), penalty)``, where ``V(p+)`` is the
penalty off the box and 0 at the command.
"""

from __future__ import annotations

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning import make_planner

T = 0.1
PENALTY = 1000.0
NODES = np.linspace(0.0, 2.0, 9)


def drift_config(backend: str, command: float) -> dict:
    return {
        "name": "drift_right",
        "system": {"kind": "expression", "states": ["p"], "controls": ["a"], "drift": ["p + 0.5"],
                   "input_matrix": [["T"]], "u_lower": [-1.0], "u_upper": [1.0]},
        "cost": {"kind": "quadratic", "Q": [1.0], "R": [0.1]},
        "grid": {"lower": [0.0], "upper": [2.0], "nodes": len(NODES)},
        "pcp": {"nodes": len(NODES), "v_max": 1.0},
        "command": {"steps": [{"t": 0.0, "value": [command]}]},
        "solver": {"tol": 1e-12, "max_sweeps": 1000, "penalty": PENALTY, "warm_start": False, "backend": backend},
        "simulation": {"dt": T, "horizon": 1.0, "initial_state": [0.0]},
        "methods": ["id-vi", "id-vmc-vi"],
    }  # fmt: skip


def reference_value(points: np.ndarray, command: float, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Fixed point of the ID policy's evaluation over ``points`` (sorted or reversed), V interpolated
    linearly between them and the penalty outside [lo, hi]; also returns which successors are off."""
    u = np.clip((command - (points + 0.5)) / T, -1.0, 1.0)
    nxt = points + 0.5 + T * u
    stage = T * ((command - points) ** 2 + 0.1 * u**2)
    off = (nxt < lo - 1e-12) | (nxt > hi + 1e-12)
    terminal = np.abs(nxt - command) <= 1e-6
    at_target = np.abs(points - command) <= 1e-6
    order = np.argsort(points)
    value = np.zeros(len(points))
    for _ in range(5000):
        future = np.interp(nxt, points[order], value[order])
        future = np.where(off, PENALTY, np.where(terminal, 0.0, future))
        new = np.minimum(stage + future, PENALTY)
        new[at_target] = 0.0
        if np.max(np.abs(new - value)) < 1e-13:
            return new, off & ~at_target  # the command itself is pinned to 0
        value = new
    raise AssertionError("reference did not converge")


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("command", [2.0, 1.0])
def test_id_vi_penalises_successors_that_leave_the_grid(backend, command):
    sc = build_scenario(parse_config(drift_config(backend, command)))
    value, _, converged = make_planner("id-vi", sc.problem).value_function(np.array([command]), sc.theta_initial)
    assert converged
    expected, off = reference_value(NODES, command, 0.0, 2.0)
    assert off.any()  # the case exercises the off-grid rule
    np.testing.assert_array_equal(value[off], PENALTY)
    np.testing.assert_allclose(value, expected, rtol=1e-10, atol=1e-9)
    assert np.any(expected < 0.5 * PENALTY)  # and not everything is the penalty


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("reference,command", [(0.0, 2.0), (1.75, 0.75)])
def test_id_vmc_vi_penalises_successors_that_leave_the_line(backend, reference, command):
    """(0 -> 2): successors overshoot the command end (v+ > 1); (1.75 -> 0.75): the drift carries
    them behind the reference state (v+ < 0). Both are off the PCP line [0, v_max]."""
    sc = build_scenario(parse_config(drift_config(backend, command)))
    planner = make_planner("id-vmc-vi", sc.problem)
    points, value, _, converged = planner.value_function(np.array([reference]), np.array([command]), sc.theta_initial)
    assert converged
    z = reference + np.linspace(0.0, 1.0, len(NODES)) * (command - reference)
    np.testing.assert_allclose(points[:, 0], z, atol=1e-12)
    expected, off = reference_value(z, command, min(reference, command), max(reference, command))
    assert off.any()
    np.testing.assert_array_equal(value[off], PENALTY)
    np.testing.assert_allclose(value, expected, rtol=1e-10, atol=1e-9)
