"""Example 2 pieces: the tangent rule, angle wrapping, the collision check and a coarse closed loop."""

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.model.constraints import CircleObstacle
from vmcdp_cli.model.reference import tangent_to_obstacle
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.model.systems import SkidSteer, wrap_angle

from .conftest import load_yaml


def test_tangent_rule_matches_the_closed_form():
    # The line through (10, 10) and (a, 0) is at distance 2 from (7, 7) when a^2 + 16 a - 160 = 0,
    # so the upper tangent meets y = 0 at a = 4 sqrt(14) - 8.
    point = tangent_to_obstacle(np.array([10.0, 10.0]), np.array([7.0, 7.0]), 2.0, line_dim=1, line_value=0.0)
    np.testing.assert_allclose(point, [4 * np.sqrt(14) - 8, 0.0], atol=1e-12)
    lower = tangent_to_obstacle(np.array([10.0, 10.0]), np.array([7.0, 7.0]), 2.0, 1, 0.0, side="lower")
    np.testing.assert_allclose(lower, [-4 * np.sqrt(14) - 8, 0.0], atol=1e-10)


def test_tangent_line_touches_the_obstacle():
    point = tangent_to_obstacle(np.array([10.0, 10.0]), np.array([7.0, 7.0]), 2.0, 1, 0.0)
    ob = CircleObstacle((7.0, 7.0), 2.0)
    clearance = ob.segment_clearance(point[None], np.array([[10.0, 10.0]]))[0]
    assert abs(clearance) < 1e-12


def test_tangent_rule_refuses_a_target_inside_the_obstacle():
    with pytest.raises(ValueError):
        tangent_to_obstacle(np.array([7.5, 7.0]), np.array([7.0, 7.0]), 2.0, 1, 0.0)


@pytest.mark.parametrize(
    "angle,expected",
    [(np.pi + 0.1, -np.pi + 0.1), (-np.pi - 0.1, np.pi - 0.1), (-np.pi, np.pi), (np.pi, np.pi), (3 * np.pi, np.pi),
     (0.5, 0.5), (-7.0, -7.0 + 2 * np.pi)],
)  # fmt: skip
def test_wrap_to_minus_pi_pi(angle, expected):
    assert wrap_angle(angle) == pytest.approx(expected, abs=1e-12)
    assert -np.pi < wrap_angle(angle) <= np.pi


def test_id_law_turns_the_short_way_across_pi():
    s = SkidSteer()
    heading = np.deg2rad(179.0)
    x = np.array([[0.0, 0.0, heading]])
    target = np.array([[-1.0, -np.tan(np.deg2rad(1.0))]])  # bearing -179 deg: 2 deg counter-clockwise
    _, u_raw = s.id_control(x, target, np.array([0.0]))
    assert u_raw[0, 1] == pytest.approx(np.deg2rad(2.0) / 0.1, rel=1e-9)


def test_state_difference_wraps_the_heading_only():
    s = SkidSteer()
    d = s.state_difference(np.array([1.0, 2.0, np.pi - 0.05]), np.array([0.5, -1.0, -np.pi + 0.05]))
    np.testing.assert_allclose(d, [0.5, 3.0, -0.1], atol=1e-12)


def test_segment_check_against_dense_sampling(rng):
    """Brute-force reference: sample each segment densely and test the samples."""
    ob = CircleObstacle((4.0, 3.0), 2.0)
    a = rng.uniform(0, 8, (400, 2))
    b = a + rng.normal(scale=1.5, size=(400, 2))
    pad = np.zeros((400, 1))
    fast = ob.segment_violated(np.hstack([a, pad]), np.hstack([b, pad]))
    t = np.linspace(0, 1, 4001)[None, :, None]
    pts = a[:, None, :] + t * (b - a)[:, None, :]
    dist = np.hypot(pts[..., 0] - 4.0, pts[..., 1] - 3.0).min(axis=1)
    clear = np.abs(dist - 2.0) > 1e-3  # skip grazing segments, where sampling is not a reference
    np.testing.assert_array_equal(fast[clear], (dist < 2.0)[clear])
    # both end points outside, middle inside: only the segment check sees it
    assert ob.segment_violated(np.array([[1.0, 3.0, 0.0]]), np.array([[7.0, 3.0, 0.0]]))[0]
    assert not ob.violated(np.array([[1.0, 3.0, 0.0], [7.0, 3.0, 0.0]])).any()


def test_shipped_reference_point_is_the_tangent_point():
    sc = build_scenario(parse_config(load_yaml("skid_steer.yaml")))
    np.testing.assert_allclose(sc.reference_point, [4 * np.sqrt(14) - 8, 0.0], atol=1e-12)


@pytest.fixture(scope="module")
def coarse_runs():
    data = load_yaml("skid_steer.yaml")
    data["grid"]["nodes"] = 25
    data["pcp"]["nodes"] = 25
    sc = build_scenario(parse_config(data))
    out = {}
    for method in ("id-vmc-vi", "id-vi"):
        rows: list[dict] = []
        out[method] = (simulate(sc, method, rows.append), rows)
    return sc, out


@pytest.mark.parametrize("method", ["id-vmc-vi", "id-vi"])
def test_coarse_closed_loop_reaches_the_target_around_both_obstacles(coarse_runs, method):
    _, out = coarse_runs
    summary, rows = out[method]
    assert summary.reached
    assert summary.arrival_time < 20.0
    assert summary.min_clearance["O1"] > 0 and summary.min_clearance["O2"] > 0
    # no sample inside an obstacle either
    xy = np.array([[r["x0"], r["x1"]] for r in rows])
    for c in ((7.0, 7.0), (4.0, 3.0)):
        assert np.hypot(*(xy - c).T).min() > 2.0
    u = np.array([[r["u0"], r["u1"]] for r in rows])
    assert np.all((u[:, 0] >= 0) & (u[:, 0] <= 2.0))
    assert np.all(np.abs(u[:, 1]) <= np.deg2rad(30.0) + 1e-15)


@pytest.mark.parametrize("method", ["id-vmc-vi", "id-vi"])
def test_bias_estimate_converges_toward_minus_3_deg_per_s(coarse_runs, method):
    _, out = coarse_runs
    rows = out[method][1]
    errors = np.abs([r["theta_err0"] for r in rows])
    assert errors[0] == pytest.approx(np.deg2rad(3.0))
    assert errors[-1] < 0.05 * errors[0]
