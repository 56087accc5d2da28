"""Classical VI (eq. 4-6) against a brute-force Bellman iteration written in this file.

Two YAML expression systems on a 9 x 9 grid over [-1, 1]^2 with a 5 x 5 action grid:

* a pendulum-like system whose input matrix G depends on the state, so the compiled
  VI goes through the general-G kernel (``vi_min_over_actions``), while the numpy
  reference streams the actions in several chunks (``solver.chunk_mib`` tiny);
* an unstable system with two circular obstacles, so that VI penalises nodes
  inside the large one, steps that cross the small one, and successors that leave the grid.

The brute force evaluates every (state, action) pair at once (the grids are tiny)
with its own bilinear interpolation and its own segment-circle distance.
"""

from __future__ import annotations

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning import make_planner

T = 0.1
PENALTY = 1000.0
LOWER, UPPER, NODES = np.array([-1.0, -1.0]), np.array([1.0, 1.0]), 9
Q, R = np.array([1.0, 0.5]), np.array([0.1, 0.2])
# an asymmetric action grid: with a symmetric one, F + G u and F - G u range over the same set
ACTION_LOWER, ACTION_UPPER = np.array([-1.0, -0.5]), np.array([0.6, 1.0])
TINY_CHUNK_MIB = 0.001  # 1048 B: 6 (state, action) pairs per numpy chunk, so 5 chunks of the 25 actions

PENDULUM = {
    "drift": ["p + T * q", "q - T * 0.5 * sin(3 * p)"],
    "input_matrix": [["T * (1 + 0.8 * q**2)", "0"], ["-T * 0.6 * p", "T * (1 + 0.5 * cos(2 * p))"]],
}
UNSTABLE = {"drift": ["p + 0.4 * p**3", "q + 0.4 * q**3 + T * 0.3 * p"], "input_matrix": [["3 * T", "0"], ["0", "3 * T"]]}
# a large obstacle holding grid nodes, and a small one between nodes that only the segment check sees
OBSTACLES = ({"center": (-0.3, -0.4), "radius": 0.3}, {"center": (0.375, 0.125), "radius": 0.08})


def vi_config(system: dict, backend: str, command, sweeps: int, obstacles=(), chunk_mib=TINY_CHUNK_MIB) -> dict:
    data = {
        "name": "vi_reference",
        "system": {"kind": "expression", "states": ["p", "q"], "controls": ["a", "b"],
                   "u_lower": [-1.0, -1.0], "u_upper": [1.0, 1.0], **system},
        "cost": {"kind": "quadratic", "Q": Q.tolist(), "R": R.tolist()},
        "grid": {"lower": LOWER.tolist(), "upper": UPPER.tolist(), "nodes": NODES},
        "action_grid": {"nodes": 5, "lower": ACTION_LOWER.tolist(), "upper": ACTION_UPPER.tolist()},
        "pcp": {"nodes": 5},
        "command": {"steps": [{"t": 0.0, "value": list(command)}]},
        "solver": {"tol": 1e-13, "max_sweeps": sweeps, "penalty": PENALTY, "warm_start": False,
                   "backend": backend, "chunk_mib": chunk_mib,
                   "vi": {"scheme": "value_iteration"}},  # the brute force below is Jacobi sweeps of eq. 4
        "simulation": {"dt": T, "horizon": 1.0, "initial_state": [-0.9, 0.9]},
        "methods": ["vi"],
    }  # fmt: skip
    if obstacles:
        data["constraints"] = {"obstacles": [{"center": list(o["center"]), "radius": o["radius"]} for o in obstacles]}
    return data


# ------------------------------------------------------------------ brute force
def _nodes() -> np.ndarray:
    axis = np.linspace(-1.0, 1.0, NODES)
    return np.array([[a, b] for a in axis for b in axis])


def _actions() -> np.ndarray:
    a_axis = np.linspace(ACTION_LOWER[0], ACTION_UPPER[0], 5)
    b_axis = np.linspace(ACTION_LOWER[1], ACTION_UPPER[1], 5)
    return np.array([[a, b] for a in a_axis for b in b_axis])


def _dynamics(system: dict, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """x+ for every pair: x (N, 2), u (A, 2) -> (N, A, 2), written out from the expressions above."""
    p, q = x[:, 0:1], x[:, 1:2]
    a, b = u[None, :, 0], u[None, :, 1]
    if system is PENDULUM:
        f0, f1 = p + T * q, q - T * 0.5 * np.sin(3 * p)
        g00, g01, g10, g11 = T * (1 + 0.8 * q**2), 0.0, -T * 0.6 * p, T * (1 + 0.5 * np.cos(2 * p))
    else:
        f0, f1 = p + 0.4 * p**3, q + 0.4 * q**3 + T * 0.3 * p
        g00, g01, g10, g11 = 3 * T, 0.0, 0.0, 3 * T
    return np.stack([f0 + g00 * a + g01 * b, f1 + g10 * a + g11 * b], axis=-1)


def _bilinear(value: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Bilinear interpolation on the 9 x 9 grid (C order); PENALTY outside the box."""
    h = (UPPER - LOWER) / (NODES - 1)
    pos = (z - LOWER) / h
    outside = np.any((pos < -1e-9) | (pos > NODES - 1 + 1e-9), axis=-1)
    i0 = np.clip(np.floor(pos).astype(int), 0, NODES - 2)
    f = np.clip(pos - i0, 0.0, 1.0)
    table = value.reshape(NODES, NODES)
    i, j = i0[..., 0], i0[..., 1]
    fi, fj = f[..., 0], f[..., 1]
    out = (table[i, j] * (1 - fi) * (1 - fj) + table[i + 1, j] * fi * (1 - fj)
           + table[i, j + 1] * (1 - fi) * fj + table[i + 1, j + 1] * fi * fj)  # fmt: skip
    return np.where(outside, PENALTY, out)


def _segment_hits_circle(a: np.ndarray, b: np.ndarray, center, radius) -> np.ndarray:
    """Whether the segment a -> b passes strictly inside the circle (closest point of the segment)."""
    c = np.asarray(center)
    d = b - a
    t = np.clip(np.sum((c - a) * d, axis=-1) / np.maximum(np.sum(d * d, axis=-1), 1e-300), 0.0, 1.0)
    closest = a + t[..., None] * d
    return np.linalg.norm(closest - c, axis=-1) < radius


def bellman_totals(system, value, x, z_d, obstacles=()) -> np.ndarray:
    """L(x, u) + V(x+) for every row of x and every action, shape (N, A) (eq. 4 before the min)."""
    u = _actions()
    nxt = _dynamics(system, x, u)
    future = _bilinear(value, nxt)
    future = np.where(np.linalg.norm(nxt - z_d, axis=-1) <= 1e-6, 0.0, future)
    start = np.broadcast_to(x[:, None, :], nxt.shape)
    for ob in obstacles:
        future = np.where(_segment_hits_circle(start, nxt, **ob), PENALTY, future)
    state_cost = np.sum(Q * (z_d - x) ** 2, axis=-1)
    control_cost = np.sum(R * u**2, axis=-1)
    return T * (state_cost[:, None] + control_cost[None, :]) + future


def brute_force_vi(system, z_d, sweeps, obstacles=()) -> np.ndarray:
    x = _nodes()
    at_target = np.linalg.norm(x - z_d, axis=-1) <= 1e-6
    blocked = np.zeros(len(x), bool)
    for ob in obstacles:
        blocked |= (np.linalg.norm(x - np.asarray(ob["center"]), axis=-1) < ob["radius"]) & ~at_target
    value = np.zeros(len(x))
    value[blocked] = PENALTY
    for _ in range(sweeps):
        value = np.minimum(bellman_totals(system, value, x, z_d, obstacles).min(axis=1), PENALTY)
        value[at_target] = 0.0
        value[blocked] = PENALTY
    return value


def _planner(system, backend, z_d, sweeps, obstacles=(), chunk_mib=TINY_CHUNK_MIB):
    sc = build_scenario(parse_config(vi_config(system, backend, z_d, sweeps, obstacles, chunk_mib)))
    return make_planner("vi", sc.problem), sc


STATES = np.array([[-0.62, 0.33], [0.81, -0.77], [0.05, 0.45], [-0.3, -0.9], [0.44, 0.12], [0.97, 0.96]])


# ------------------------------------------------------------------------ tests
@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_vi_with_state_dependent_g_matches_the_brute_force(backend):
    """General-G kernel (numba) and the chunked numpy path, against the brute force after 6 sweeps."""
    z_d = np.array([0.5, 0.0])
    planner, sc = _planner(PENDULUM, backend, z_d, sweeps=6)
    assert len(planner.actions) > planner.pairs_per_chunk  # numpy streams the actions in several chunks
    g = sc.problem.system.input_matrix(_nodes(), sc.theta_initial)
    assert np.ptp(g, axis=0).max() > 0.1  # G really varies over the grid
    value = planner.value_function(z_d, sc.theta_initial)[0]
    expected = brute_force_vi(PENDULUM, z_d, 6)
    assert np.ptp(expected) > 0.5
    np.testing.assert_allclose(value, expected, rtol=1e-11, atol=1e-11)
    for x in STATES:
        u, _ = planner.plan(x, z_d, sc.theta_initial)
        totals = bellman_totals(PENDULUM, value, x[None], z_d)[0]
        chosen = int(np.flatnonzero(np.all(_actions() == u, axis=1))[0])
        assert totals[chosen] <= totals.min() + 1e-12, (x, u, _actions()[np.argmin(totals)])


def test_compiled_general_g_vi_equals_the_chunked_numpy_reference():
    """Agreement between the two implementations, value and greedy control, on a state-dependent G."""
    z_d = np.array([-0.25, 0.5])
    out = {}
    for backend in ("numpy", "numba"):
        planner, sc = _planner(PENDULUM, backend, z_d, sweeps=6)
        value = planner.value_function(z_d, sc.theta_initial)[0]
        controls = np.array([planner.plan(x, z_d, sc.theta_initial)[0] for x in STATES])
        out[backend] = (value, controls)
    np.testing.assert_allclose(out["numba"][0], out["numpy"][0], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(out["numba"][1], out["numpy"][1])


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_vi_with_an_obstacle_and_off_grid_successors_matches_the_brute_force(backend):
    """State constraints (nodes inside, steps across) and successors off the grid cost the penalty."""
    z_d = np.array([0.5, 0.25])
    planner, sc = _planner(UNSTABLE, backend, z_d, sweeps=8, obstacles=OBSTACLES, chunk_mib=1.0)
    value = planner.value_function(z_d, sc.theta_initial)[0]
    expected = brute_force_vi(UNSTABLE, z_d, 8, OBSTACLES)
    x = _nodes()
    inside = np.linalg.norm(x - OBSTACLES[0]["center"], axis=-1) < OBSTACLES[0]["radius"]
    assert inside.sum() >= 3
    # every action from a corner node leaves the grid: 1 + 0.4 - 0.3 > 1
    corner = int(np.flatnonzero(np.all(x == [1.0, 1.0], axis=1))[0])
    assert value[corner] == PENALTY
    np.testing.assert_array_equal(value[inside], PENALTY)
    # some node has a cheaper action that would cross the obstacle: the segment check matters
    totals = bellman_totals(UNSTABLE, expected, x, z_d, OBSTACLES)
    free = bellman_totals(UNSTABLE, expected, x, z_d)
    assert np.any(free.min(axis=1)[~inside] < totals.min(axis=1)[~inside] - 1e-6)
    np.testing.assert_allclose(value, expected, rtol=1e-11, atol=1e-11)
    for s in STATES:
        u, info = planner.plan(s, z_d, sc.theta_initial)
        row = bellman_totals(UNSTABLE, value, s[None], z_d, OBSTACLES)[0]
        chosen = int(np.flatnonzero(np.all(_actions() == u, axis=1))[0])
        assert row[chosen] <= row.min() + 1e-12, (s, u, _actions()[np.argmin(row)])
