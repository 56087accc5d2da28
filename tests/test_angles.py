"""Angles wrap in every difference the planners take (issue 19 item 1), tested on a unicycle crossing +-pi.

Kinds of test: properties of the periodic grid and the VMC line, hand-computed costs, agreement of the
compiled kernels with the numpy reference, and closed loops that must turn the short way.
"""

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.model.grid import FULL_TURN_TOL, Grid
from vmcdp_cli.model.pcp import pcp_parameter, pcp_point
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.planning import make_planner
from vmcdp_cli.planning.common import lookahead
from vmcdp_cli.planning.kernels.fastpath import CompiledModel, fast_id_vi_values, fast_lookahead, fast_pcp_values
from vmcdp_cli.model.systems.base import wrap_angle

from .conftest import load_yaml

START, COMMAND = 5 * np.pi / 6, -5 * np.pi / 6  # 2.618 and -2.618: the short turn (+pi/3) crosses the seam


def _unicycle(backend="numba", **changes):
    data = load_yaml("unicycle.yaml")
    data["solver"]["backend"] = backend
    for path, value in changes.items():
        section, key = path.split("__")
        data[section][key] = value
    return build_scenario(parse_config(data))


# ------------------------------------------------------------------ grid
def test_full_turn_angle_axis_is_periodic_and_a_partial_one_is_not():
    full = Grid.uniform([0.0, -np.pi], [1.0, np.pi], [3, 13], angles=(1,))
    assert full.periodic == (1,)
    near = Grid.uniform([-3.14159], [3.14159], 13, angles=(0,))  # 5 decimals: within FULL_TURN_TOL
    assert near.periodic == (0,) and near.upper[0] - near.lower[0] == pytest.approx(2 * np.pi, abs=1e-15)
    partial = Grid.uniform([-1.0], [1.0], 5, angles=(0,))
    assert partial.periodic == ()
    # a partial turn is an ordinary interval: a point outside is outside, even one full turn away from inside
    assert not partial.contains(np.array([[2 * np.pi]]))[0]
    assert np.isnan(partial.interpolate(np.arange(5.0), np.array([[2 * np.pi]]))[0])
    not_angle = Grid.uniform([-np.pi], [np.pi], 13)
    assert not_angle.periodic == ()
    assert FULL_TURN_TOL < 1e-3


def test_interpolation_is_continuous_across_the_seam(rng):
    """Property: on a full turn, V(th) = V(th + 2 pi), and V is continuous through th = +-pi."""
    grid = Grid.uniform([0.0, -np.pi], [1.0, np.pi], [4, 13], angles=(1,))
    values = rng.normal(size=grid.nodes).copy()
    values[:, -1] = values[:, 0]  # the two seam nodes are the same heading
    flat = values.ravel()
    y = rng.uniform(0.0, 1.0, 200)
    th = rng.uniform(-np.pi, np.pi, 200)
    base = grid.interpolate(flat, np.stack([y, th], -1))
    for turns in (-2, -1, 1, 3):
        shifted = grid.interpolate(flat, np.stack([y, th + 2 * np.pi * turns], -1))
        np.testing.assert_allclose(shifted, base, atol=1e-12)
    # through the seam: points eps either side of pi give values within Lipschitz * 2 eps
    eps = 1e-7
    lip = sum(np.max(np.abs(np.diff(values, axis=a))) / grid.spacing[a] for a in (0, 1))
    left = grid.interpolate(flat, np.stack([y, np.full_like(y, np.pi - eps)], -1))
    right = grid.interpolate(flat, np.stack([y, np.full_like(y, -np.pi + eps)], -1))
    assert np.all(np.abs(left - right) <= lip * 2 * eps + 1e-12)
    assert np.all(grid.contains(np.stack([y, th + 7.0], -1)))


def test_unrolled_grid_gives_the_periodic_interpolant_and_exact_box_minima(rng):
    grid = Grid.uniform([0.0, -np.pi], [1.0, np.pi], [3, 7], angles=(1,))
    values = rng.normal(size=grid.nodes).copy()
    values[:, -1] = values[:, 0]
    flat = values.ravel()
    wide, source = grid.unrolled()
    assert wide.nodes == (3, 19) and wide.periodic == ()
    assert wide.lower[1] == pytest.approx(-3 * np.pi) and wide.upper[1] == pytest.approx(3 * np.pi)
    np.testing.assert_allclose(wide.spacing, grid.spacing, rtol=1e-14)
    pts = np.stack([rng.uniform(0, 1, 300), rng.uniform(-3 * np.pi, 3 * np.pi, 300)], -1)
    np.testing.assert_allclose(wide.interpolate(flat[source], pts), grid.interpolate(flat, pts), atol=1e-12)
    # a box of headings [pi - 0.3, pi + 0.3] crosses the seam: its nodes on the unrolled grid are those of
    # both pieces (the brute-force minimum over the nodes near the seam on the periodic grid)
    wide_v = flat[source].reshape(wide.nodes)
    cols = np.flatnonzero(np.abs(wide.axes[1] - np.pi) <= 0.3 + wide.spacing[1])
    seam = [0, 1, 5, 6]  # nodes -pi, -pi + h, pi - h, pi of the periodic grid (h = pi / 3)
    assert wide_v[:, cols].min() == pytest.approx(values[:, seam].min())


# ------------------------------------------------------------------ costs
def test_quadratic_cost_wraps_the_heading_error():
    sc = _unicycle()
    cost = sc.problem.cost
    x = np.array([[0.2, -0.1, START]])
    z_d = np.array([0.0, 0.3, COMMAND])
    # by hand: e = (-0.2, 0.4, pi/3) (the heading error the short way), Q = I, R = 0.1 I
    hand = 0.04 + 0.16 + (np.pi / 3) ** 2
    assert cost.state_part(x, z_d)[0] == pytest.approx(hand, rel=1e-12)
    u = np.array([[0.5, -1.0]])
    stage_hand = 0.1 * (hand + 0.1 * (0.25 + 1.0))
    assert cost.stage(x, u, z_d, sc.problem.system.dt)[0] == pytest.approx(stage_hand, rel=1e-12)
    compiled = CompiledModel(sc.problem).module.stage(x[0], u[0], z_d, cost.q, cost.r, 0.1)
    assert compiled == pytest.approx(stage_hand, rel=1e-12)
    plain = _unicycle(system__angles=[]).problem.cost  # without angles: the long way, 5 pi / 3
    assert plain.state_part(x, z_d)[0] == pytest.approx(0.2 + (5 * np.pi / 3) ** 2, rel=1e-12)


def test_expression_cost_reads_the_angle_in_the_branch_nearest_the_command():
    cost_spec = {"kind": "expression", "state": "(x_d - x)**2 + 2 * (th_d - th)**2 + y**2 + (1 - cos(th))",
                 "control": "0.1 * w**2"}
    data = load_yaml("unicycle.yaml")
    data["cost"] = cost_spec
    sc = build_scenario(parse_config(data))
    cost = sc.problem.cost
    x = np.array([[0.2, -0.1, START + 2 * np.pi]])  # one turn on: the same heading
    z_d = np.array([0.0, 0.3, COMMAND])
    # by hand: th read as the branch nearest th_d, -5 pi / 6 - pi / 3 - ... = th_d - pi/3 (wrapped difference)
    hand = 0.04 + 2 * (np.pi / 3) ** 2 + 0.01 + (1 - np.cos(START))
    assert cost.state_part(x, z_d)[0] == pytest.approx(hand, rel=1e-12)
    u = np.array([[0.5, -1.0]])
    compiled = CompiledModel(sc.problem).module.stage(x[0], u[0], z_d, np.zeros((3, 3)), np.zeros((2, 2)), 0.1)
    assert compiled == pytest.approx(cost.stage(x, u, z_d, sc.problem.system.dt)[0], rel=1e-14)
    assert compiled == pytest.approx(0.1 * (hand + 0.1), rel=1e-12)


# ------------------------------------------------------------------ VMC line
def test_vmc_line_takes_the_short_way_round():
    ref = np.array([0.0, 0.0, START])
    z_d = np.array([0.0, 0.0, COMMAND])
    v = np.linspace(0.0, 1.0, 11)
    pts = pcp_point(v, ref, z_d, angles=(2,))
    # the heading advances by +pi/30 per node through pi, never the long way through 0
    steps = wrap_angle(np.diff(pts[:, 2]))
    np.testing.assert_allclose(steps, np.pi / 30, atol=1e-12)
    assert np.all(np.abs(pts[:, 2]) >= START - 1e-12)
    assert np.all((pts[:, 2] > -np.pi) & (pts[:, 2] <= np.pi))
    np.testing.assert_allclose(pts[-1], z_d, atol=1e-12)
    # eq. 12 inverts eq. 11 on the line, also for points past the seam
    np.testing.assert_allclose(pcp_parameter(pts, ref, z_d, (2,), near=v), v, atol=1e-12)
    # the compiled kernel puts its PCP nodes at the same points
    sc = _unicycle()
    model = CompiledModel(sc.problem)
    out = fast_pcp_values(model, sc.problem, ref, z_d, sc.theta_initial, v, np.zeros(11))
    np.testing.assert_allclose(out[0], pts, atol=1e-12)


# ------------------------------------------------------------------ compiled vs numpy
def test_compiled_and_numpy_agree_with_angles(rng):
    sc, ref_sc = _unicycle(), _unicycle("numpy")
    prob, ref_prob = sc.problem, ref_sc.problem
    model = CompiledModel(prob)
    theta = sc.theta_initial
    z_d = sc.command(0.0)
    # ID-VI policy evaluation over the periodic grid
    id_vi = make_planner("id-vi", ref_prob)
    v_ref, sw_ref, _ = id_vi.value_function(z_d, theta)
    v, sw, _ = fast_id_vi_values(model, prob, z_d, theta, np.zeros(prob.state_grid.size))
    assert sw == sw_ref
    np.testing.assert_allclose(v, v_ref, rtol=1e-9, atol=1e-9)
    # the seam nodes th = -pi and th = pi are the same heading: equal values (to round-off)
    table = v.reshape(prob.state_grid.nodes)
    np.testing.assert_allclose(table[..., 0], table[..., -1], atol=1e-9)
    # ID-VMC-VI's PCP values and the lookahead from states on either side of the seam
    vmc = make_planner("id-vmc-vi", ref_prob)
    for _ in range(5):
        # at the commanded position, heading on either side of the seam (the rank-2 G turns in place)
        x0 = np.array([0.0, 0.0, rng.choice([-1, 1]) * rng.uniform(2.5, 3.1) + rng.choice([0.0, 2 * np.pi])])
        z_ref = prob.reference.reference(prob.system.project(x0), z_d)
        pts_ref, val_ref, _, _ = vmc.value_function(z_ref, z_d, theta)
        vmc.reset()
        pts, val, _, _ = fast_pcp_values(model, prob, z_ref, z_d, theta, vmc.pcp_nodes, np.zeros(len(val_ref)))
        np.testing.assert_allclose(pts, pts_ref, atol=1e-12)
        np.testing.assert_allclose(val, val_ref, rtol=1e-9, atol=1e-9)
        cands = np.vstack([pts, prob.state_grid.points()[::7]])
        values = np.abs(rng.normal(size=len(cands)))
        full_ref, _ = lookahead(ref_prob, x0, z_d, theta, cands, values, prune=False)
        full, _ = fast_lookahead(model, prob, x0, z_d, theta, cands, values, prune=False)
        np.testing.assert_array_equal(np.isinf(full), np.isinf(full_ref))
        np.testing.assert_allclose(full[np.isfinite(full)], full_ref[np.isfinite(full_ref)], rtol=1e-10)
        assert np.isfinite(full_ref).any()


@pytest.mark.parametrize("heading", [COMMAND, -np.pi + 0.01])
def test_vi_kernels_match_the_numpy_reference_across_the_seam(heading):
    """Also with a target 0.01 past the seam and a reach_tol of 0.05: nodes at th = pi reach it in one step."""
    changes = dict(grid__nodes=[5, 5, 13], action_grid__nodes=[3, 11], solver__max_sweeps=40)
    if heading != COMMAND:
        changes["solver__lookahead"] = {"max_steps": 60, "reach_tol": 0.05}
    numpy_vi = make_planner("vi", _unicycle("numpy", **changes).problem)
    sc = _unicycle(**changes)
    z_d = np.array([0.0, 0.0, heading])
    v_ref, sweeps_ref, _ = numpy_vi.value_function(z_d, sc.theta_initial)
    for search in ("branch_and_bound", "exhaustive"):
        vi = make_planner("vi", sc.problem)
        vi.search = search
        v, sweeps, _ = vi.value_function(z_d, sc.theta_initial)
        assert sweeps == sweeps_ref
        np.testing.assert_allclose(v, v_ref, rtol=1e-9, atol=1e-9)
    table = v_ref.reshape(sc.problem.state_grid.nodes)
    np.testing.assert_allclose(table[..., 0], table[..., -1], atol=1e-9)
    # from the start heading the greedy control turns the short way (w > 0), also two turns on
    u, _ = vi.plan(np.array([0.0, 0.0, START]), z_d, sc.theta_initial)
    assert u[1] > 0.0
    u_turned, _ = vi.plan(np.array([0.0, 0.0, START + 4 * np.pi]), z_d, sc.theta_initial)
    np.testing.assert_array_equal(u_turned, u)
    u_ref, _ = numpy_vi.plan(np.array([0.0, 0.0, START + 4 * np.pi]), z_d, sc.theta_initial)
    np.testing.assert_array_equal(u_ref, u)


# ------------------------------------------------------------------ closed loop
@pytest.mark.parametrize("method", ["id-vi", "id-vmc-vi", "vi", "nmpc", "lqr"])
def test_unicycle_turns_the_short_way_across_pi(method):
    """Issue 19 item 1: start heading 2.618, command -2.618; the wrapped error at step 0 is pi/3 = 1.047."""
    if method == "nmpc":
        pytest.importorskip("casadi")
    sc = _unicycle(grid__nodes=[5, 5, 13], action_grid__nodes=[3, 11]) if method == "vi" else _unicycle()
    rows: list[dict] = []
    summary = simulate(sc, method, rows.append)
    assert rows[0]["error_norm"] == pytest.approx(np.pi / 3, abs=1e-9)
    turn = np.array([r["u1"] for r in rows])
    assert turn[0] > 0.0 and np.all(turn >= 0.0)  # the turn rate is +: through pi, not the long way
    assert summary.reached
    assert len(rows) <= 15  # pi/3 at 1 rad/s is 10.5 steps of 0.1 s (the baselines ease in: 14 steps)


def test_shipped_unicycle_config_reaches_across_pi_from_the_cli(tmp_path):
    """The user's path: ``vmcdp run configs/unicycle.yaml`` with ID-VI and a coarse VI."""
    import csv

    from typer.testing import CliRunner

    from vmcdp_cli.cli.app import app

    from .conftest import CONFIGS

    out = tmp_path / "run"
    result = CliRunner().invoke(app, [
        "run", str(CONFIGS / "unicycle.yaml"), "-m", "id-vi", "-m", "vi", "--out", str(out),
        "--set", "grid.nodes=[5, 5, 13]", "--set", "action_grid.nodes=[3, 11]",
    ])  # fmt: skip
    assert result.exit_code == 0, result.output
    summary = {row["method"]: row for row in csv.DictReader((out / "summary.csv").open())}
    assert summary["id-vi"]["reached"] == "True" and summary["vi"]["reached"] == "True"
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    for method in ("id-vi", "vi"):
        first = next(r for r in rows if r["method"] == method)
        assert float(first["error_norm"]) == pytest.approx(np.pi / 3, abs=1e-9)
        assert float(first["u1"]) > 0.0


def test_compiled_vi_refuses_a_step_that_turns_half_a_circle():
    """The unrolled grid is exact below pi - reach_tol per step; beyond it the compiled VI says so."""
    from vmcdp_cli.errors import SimulationError

    changes = dict(grid__nodes=[3, 3, 13], action_grid__nodes=[3, 3], solver__max_sweeps=3)
    fast_turn = dict(system__u_lower=[-1.0, -40.0], system__u_upper=[1.0, 40.0])  # 4 rad per 0.1 s step
    sc = _unicycle(**changes, **fast_turn)
    with pytest.raises(SimulationError, match="turn th by 4 rad"):
        make_planner("vi", sc.problem).value_function(sc.command(0.0), sc.theta_initial)
    ref = _unicycle("numpy", **changes, **fast_turn)
    value, _, _ = make_planner("vi", ref.problem).value_function(ref.command(0.0), ref.theta_initial)
    assert np.all(np.isfinite(value))
    ok = _unicycle(**changes)  # 1 rad/s for 0.1 s: 0.1 rad per step
    make_planner("vi", ok.problem).value_function(ok.command(0.0), ok.theta_initial)


def test_a_command_given_a_turn_away_names_the_heading_within_the_grid():
    """A command outside a periodic axis is refused with the same heading given within the grid's turn."""
    from vmcdp_cli.errors import ConfigError

    data = load_yaml("unicycle.yaml")
    data["command"]["steps"][0]["value"] = [0.0, 0.0, -2.6179938779914944 + 2 * np.pi]
    with pytest.raises(ConfigError) as info:
        parse_config(data)
    text = str(info.value)
    assert text.startswith("command.steps.0.value: target lies outside the grid; th is a periodic angle")
    assert "[0.0, 0.0, -2.617993878]" in text
    data["grid"]["upper"][2] = 3.0  # not a full turn: no hint, only the plain refusal
    with pytest.raises(ConfigError) as info:
        parse_config(data)
    assert "periodic" not in str(info.value)


def test_vi_memory_estimate_counts_the_unrolled_grid():
    """The dry-run estimate of VI's tables agrees with the planner's own count on a periodic grid
    (the unrolled copy of V, its source index and the range-minimum table included): within 10 %."""
    from vmcdp_cli.experiment.estimate import estimate_method

    scenario = _unicycle()
    planner = make_planner("vi", scenario.problem)
    x0 = np.asarray(scenario.initial_state, dtype=float)
    planner.plan(x0, scenario.command(0.0), scenario.theta_initial)
    counted = planner.table_bytes
    estimated = estimate_method(scenario, "vi")["table_bytes"]
    assert abs(estimated - counted) <= 0.10 * counted, (estimated, counted)
