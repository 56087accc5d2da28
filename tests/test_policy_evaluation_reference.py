"""ID-VI / ID-VMC-VI policy evaluation (eq. 8 / eq. 15) against references computed here.

The system is a planar single integrator written as a YAML expression system, so it goes through the same build path as any user system::

    p+ = p + T a,   q+ = q + T b,   |a| <= 5,  |b| <= 10,   T = 0.1

One saturated step moves p by at most 0.5 and q by at most 1.0, which is exactly one
grid cell of the grid used here ([0, 2] x [0, 3] with 5 x 4 nodes). From every node
the saturated ID policy toward a command that is a node therefore lands exactly on a
node (or on the command), so eq. 8's fixed point equals the cost of the deterministic
rollout from that node: a reference that needs no interpolation at all.

When the command is *not* a node, successors fall between nodes; the reference is
then the exact fixed point of the interpolated chain, obtained by a dense linear
solve with bilinear weights written out in this file (no code under test involved).

Planted bugs these tests catch (see docs/testing.md): the successor interpolated one
cell off or with its axes swapped, V scaled (``3 V + 0.5``), and the value function
ignored by the lookahead when the command is not a node.
"""

from __future__ import annotations

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning import make_planner

T = 0.1
U_MAX = np.array([5.0, 10.0])
Q = np.diag([1.0, 2.0])
R = np.diag([0.01, 0.02])
LOWER, UPPER, NODES = np.array([0.0, 0.0]), np.array([2.0, 3.0]), (5, 4)
PENALTY = 1000.0
BACKENDS = ["numpy", "numba"]


def integrator_config(backend: str, command, grid_nodes=NODES, pcp_nodes: int = 5, initial=(0.0, 0.0)) -> dict:
    """The single integrator above as a config mapping."""
    return {
        "name": "single_integrator",
        "system": {
            "kind": "expression",
            "states": ["p", "q"],
            "controls": ["a", "b"],
            "drift": ["p", "q"],
            "input_matrix": [["T", "0"], ["0", "T"]],
            "u_lower": (-U_MAX).tolist(),
            "u_upper": U_MAX.tolist(),
        },
        "cost": {"kind": "quadratic", "Q": np.diag(Q).tolist(), "R": np.diag(R).tolist()},
        "grid": {"lower": LOWER.tolist(), "upper": UPPER.tolist(), "nodes": list(grid_nodes)},
        "pcp": {"nodes": pcp_nodes, "v_max": 1.0},
        "command": {"steps": [{"t": 0.0, "value": list(command)}]},
        "solver": {
            "tol": 1e-11, "max_sweeps": 500, "penalty": PENALTY, "warm_start": False, "backend": backend,
            "lookahead": {"max_steps": 60, "reach_tol": 1e-6},
        },  # fmt: skip
        "simulation": {"dt": T, "horizon": 1.0, "initial_state": list(initial)},
        "methods": ["id-vi", "id-vmc-vi"],
    }


def _stage(x: np.ndarray, u: np.ndarray, z_d: np.ndarray) -> float:
    """Paper eq. 49 as a rate: L = T [(z_d - x)^T Q (z_d - x) + u^T R u]."""
    e = z_d - x
    return float(T * (e @ Q @ e + u @ R @ u))


def _id_step(x: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Saturated eq. 7 for this system: u = clip((target - x) / T), x+ = x + T u."""
    u = np.clip((target - x) / T, -U_MAX, U_MAX)
    return u, x + T * u


def rollout_value(x0: np.ndarray, z_d: np.ndarray, max_steps: int = 200) -> float:
    """Cost of following the saturated ID policy toward z_d from x0 until it arrives."""
    x, total = np.array(x0, dtype=float), 0.0
    for _ in range(max_steps):
        if np.linalg.norm(x - z_d) <= 1e-6:
            return total
        u, x_next = _id_step(x, z_d)
        total += _stage(x, u, z_d)
        x = x_next
    raise AssertionError("the reference rollout did not arrive")


def grid_nodes(nodes=NODES) -> np.ndarray:
    """Nodes in C order (last axis fastest), shape (K, 2)."""
    p = np.linspace(LOWER[0], UPPER[0], nodes[0])
    q = np.linspace(LOWER[1], UPPER[1], nodes[1])
    return np.array([[a, b] for a in p for b in q])


def bilinear_weights(z: np.ndarray, nodes=NODES) -> dict[int, float]:
    """Flat-index -> weight of bilinear interpolation at one point inside the box (written out here)."""
    h = (UPPER - LOWER) / (np.array(nodes) - 1)
    pos = (z - LOWER) / h
    i0 = np.minimum(np.floor(pos + 1e-12).astype(int), np.array(nodes) - 2)
    f = pos - i0
    out: dict[int, float] = {}
    for di, wi in ((0, 1 - f[0]), (1, f[0])):
        for dj, wj in ((0, 1 - f[1]), (1, f[1])):
            if wi * wj > 0:
                k = (i0[0] + di) * nodes[1] + (i0[1] + dj)
                out[k] = out.get(k, 0.0) + wi * wj
    return out


def exact_policy_value(z_d: np.ndarray, nodes=NODES) -> np.ndarray:
    """Fixed point of eq. 8 by a dense linear solve: V = c + W V on the live nodes.

    Valid when no successor leaves the grid (asserted) and every value stays below the penalty.
    """
    pts = grid_nodes(nodes)
    k = len(pts)
    w = np.zeros((k, k))
    c = np.zeros(k)
    for i, x in enumerate(pts):
        if np.linalg.norm(x - z_d) <= 1e-6:
            continue  # the target: V = 0
        u, xn = _id_step(x, z_d)
        c[i] = _stage(x, u, z_d)
        if np.linalg.norm(xn - z_d) <= 1e-6:
            continue  # arrives: contributes V = 0
        assert np.all(xn >= LOWER - 1e-12) and np.all(xn <= UPPER + 1e-12)
        for j, wij in bilinear_weights(xn, nodes).items():
            w[i, j] += wij
    value = np.linalg.solve(np.eye(k) - w, c)
    assert value.max() < PENALTY
    return value


def _scenario(backend, command, **kw):
    return build_scenario(parse_config(integrator_config(backend, command, **kw)))


# --------------------------------------------------------------- eq. 8 at the nodes
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("command", [(1.0, 2.0), (0.5, 3.0), (2.0, 0.0)])
def test_id_vi_value_equals_the_rollout_cost_from_every_node(backend, command):
    """Successors fall on nodes, so V(node) is exactly the cost of the ID rollout from it."""
    sc = _scenario(backend, command)
    z_d = np.asarray(command, dtype=float)
    value, _, converged = make_planner("id-vi", sc.problem).value_function(z_d, sc.theta_initial)
    assert converged
    expected = np.array([rollout_value(x, z_d) for x in grid_nodes()])
    assert expected.max() > 1.0  # far nodes cost something: the test sees V, not just zeros
    np.testing.assert_allclose(value, expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_id_vi_value_equals_the_exact_fixed_point_when_the_command_is_not_a_node(backend):
    """Off-node successors: eq. 8 interpolates, and its fixed point solves (I - W) V = c."""
    z_d = np.array([1.2, 2.3])
    sc = _scenario(backend, z_d)
    value, _, converged = make_planner("id-vi", sc.problem).value_function(z_d, sc.theta_initial)
    assert converged
    np.testing.assert_allclose(value, exact_policy_value(z_d), rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
def test_id_vmc_vi_value_on_an_axis_aligned_line_equals_the_rollout_cost(backend):
    """From x_ref = (0, 2) toward z_d = (2, 2) the 5 PCP nodes are 0.5 apart along p: one
    saturated step each, so V(v) is the rollout cost from z(v), and ID-VI's V at those nodes agrees."""
    z_d = np.array([2.0, 2.0])
    ref = np.array([0.0, 2.0])
    sc = _scenario(backend, z_d, pcp_nodes=5)
    planner = make_planner("id-vmc-vi", sc.problem)
    points, value, _, converged = planner.value_function(ref, z_d, sc.theta_initial)
    assert converged
    np.testing.assert_allclose(points, [[0.5 * i, 2.0] for i in range(5)], atol=1e-15)
    np.testing.assert_allclose(value, [rollout_value(z, z_d) for z in points], rtol=1e-9, atol=1e-9)
    id_vi_value = make_planner("id-vi", sc.problem).value_function(z_d, sc.theta_initial)[0]
    on_line = [int(np.flatnonzero(np.all(np.abs(grid_nodes() - z) < 1e-12, axis=1))[0]) for z in points]
    np.testing.assert_allclose(value, id_vi_value[on_line], rtol=1e-9, atol=1e-9)


# --------------------------------------------------- closed loop: V decides the target
def _candidates(z_d: np.ndarray) -> np.ndarray:
    """ID-VI's candidates: every grid node, and the command itself when it is not a node (issue 19 item 8)."""
    return np.vstack([grid_nodes(), z_d[None]])


def _reference_choice(x: np.ndarray, z_d: np.ndarray, value: np.ndarray) -> np.ndarray:
    """Eq. 9 written out: score(c) = cost of the ID rollout from x to candidate c + V(c), with V = 0 at
    the command (the target)."""
    cands = _candidates(z_d)
    values = np.append(value, 0.0)
    scores = np.full(len(cands), np.inf)
    for i, cand in enumerate(cands):
        if np.linalg.norm(cand - x) <= 1e-6 and np.linalg.norm(cand - z_d) > 1e-6:
            continue  # a candidate already reached is no state-to-reach, unless it is the command
        y, total = x.copy(), 0.0
        for _ in range(60):
            u, yn = _id_step(y, cand)
            total += _stage(y, u, z_d)
            y = yn
            if np.linalg.norm(y - cand) <= 1e-6:
                scores[i] = total + values[i]
                break
    return scores


@pytest.mark.parametrize("backend", BACKENDS)
def test_id_vi_closed_loop_picks_the_state_to_reach_that_the_exact_value_function_picks(backend):
    """The command (1.3, 1.6) is not a node: every step the state-to-reach is the node that
    minimises rollout cost + V. From (1.459, 0.527) the exact V picks (1.5, 1) with a margin of
    0.125 over (1.5, 2), which ``3 V + 0.5`` would pick instead."""
    z_d = np.array([1.3, 1.6])
    sc = _scenario(backend, z_d)
    planner = make_planner("id-vi", sc.problem)
    v_exact = exact_policy_value(z_d)
    x = np.array([1.459, 0.527])
    visited = []
    for _ in range(6):
        u, info = planner.plan(x, z_d, sc.theta_initial)
        scores = _reference_choice(x, z_d, v_exact)
        chosen = int(np.flatnonzero(np.all(np.abs(_candidates(z_d) - info.target) < 1e-12, axis=1))[0])
        # the chosen node scores the reference minimum (ties allowed, to round-off)
        assert scores[chosen] <= scores.min() + 1e-9, (x, info.target, _candidates(z_d)[np.argmin(scores)])
        np.testing.assert_allclose(u, _id_step(x, info.target)[0], atol=1e-12)
        visited.append(info.target.copy())
        x = _id_step(x, info.target)[1]
    # the value function matters here: the greedy rule "nearest node to the command" would differ
    nearest = grid_nodes()[np.argmin(np.linalg.norm(grid_nodes() - z_d, axis=1))]
    assert any(np.linalg.norm(t - nearest) > 1e-9 for t in visited)


# ------------------------------------------- ID-VMC-VI: eq. 15 on the line, eq. 16, eq. 18
def vmc_reference(x: np.ndarray, z_d: np.ndarray, pcp_nodes: int, v_max: float = 1.0):
    """Eq. 11-16 written out for the single integrator, reference state = current state.

    Returns the PCP nodes, their points, V (fixed point with linear interpolation over v and the
    penalty off [0, v_max]) and the lookahead score of every point (rollout cost + V)."""
    v = np.linspace(0.0, v_max, pcp_nodes)
    axis = z_d - x
    pts = x + v[:, None] * axis
    u = np.clip((z_d - pts) / T, -U_MAX, U_MAX)
    nxt = pts + T * u
    v_next = (nxt - x) @ axis / (axis @ axis)
    stage = np.array([_stage(p, q, z_d) for p, q in zip(pts, u)])
    off = (v_next < -1e-9) | (v_next > v_max + 1e-9)
    terminal = np.linalg.norm(nxt - z_d, axis=1) <= 1e-6
    at_target = np.linalg.norm(pts - z_d, axis=1) <= 1e-6
    value = np.zeros(pcp_nodes)
    for _ in range(2000):
        future = np.where(off, PENALTY, np.where(terminal, 0.0, np.interp(v_next, v, value)))
        new = np.minimum(stage + future, PENALTY)
        new[at_target] = 0.0
        if np.max(np.abs(new - value)) < 1e-13:
            break
        value = new
    scores = np.full(pcp_nodes, np.inf)
    for i, cand in enumerate(pts):
        if np.linalg.norm(cand - x) <= 1e-6 and np.linalg.norm(cand - z_d) > 1e-6:
            continue
        y, total = x.copy(), 0.0
        for _ in range(60):
            uu, yn = _id_step(y, cand)
            total += _stage(y, uu, z_d)
            y = yn
            if np.linalg.norm(y - cand) <= 1e-6:
                scores[i] = total + new[i]
                break
    return v, pts, new, scores


@pytest.mark.parametrize("backend", BACKENDS)
def test_id_vmc_vi_closed_loop_picks_the_pcp_that_eq_15_and_16_pick(backend):
    """Each step: V over the PCP line (eq. 15), rollout + V over its points (eq. 16), u toward the
    winner (eq. 18), all against the reference above; the state then moves to the winner."""
    z_d = np.array([1.3, 1.6])
    sc = _scenario(backend, z_d, pcp_nodes=11)
    planner = make_planner("id-vmc-vi", sc.problem)
    x = np.array([0.13, 0.07])
    chosen_pcp = []
    for _ in range(5):
        u, info = planner.plan(x, z_d, sc.theta_initial)
        if info.degenerate:
            np.testing.assert_allclose(x, z_d, atol=1e-9)
            break
        v, pts, value, scores = vmc_reference(x, z_d, 11)
        np.testing.assert_allclose(info.reference, x, atol=1e-15)
        best = int(np.flatnonzero(np.abs(v - info.pcp) < 1e-12)[0])
        assert scores[best] <= scores.min() + 1e-9, (x, info.pcp, v[np.argmin(scores)])
        np.testing.assert_allclose(info.target, pts[best], atol=1e-12)
        np.testing.assert_allclose(u, _id_step(x, pts[best])[0], atol=1e-12)
        assert info.feasible and info.lookahead_steps >= 1
        chosen_pcp.append(info.pcp)
        x = _id_step(x, pts[best])[1]
    assert any(p < 1.0 for p in chosen_pcp)  # the value function, not the command alone, decides
