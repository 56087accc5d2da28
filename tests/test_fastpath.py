"""The compiled planning path against the numpy reference: random inputs and coarse closed loops."""

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.planning import make_planner
from vmcdp_cli.planning.common import lookahead
from vmcdp_cli.planning.kernels.fastpath import CompiledModel, fast_lookahead, fast_pcp_values, supports_fast_path

from .conftest import coarse_uav, load_yaml


def _scenario(name: str, backend: str = "numba"):
    if name == "uav":
        data = coarse_uav(nodes=9, horizon=3.0, methods=["id-vi", "id-vmc-vi"])
    else:
        data = load_yaml("skid_steer.yaml")
        data["grid"]["nodes"] = 25
        data["pcp"]["nodes"] = 25
    data["solver"]["backend"] = backend
    return build_scenario(parse_config(data))


def _random_state(name, rng):
    if name == "uav":
        return rng.uniform(-0.5, 2.5, 3)
    return np.array([*rng.uniform(0, 3, 2), rng.uniform(-np.pi, np.pi)])


@pytest.mark.parametrize("name", ["uav", "skid"])
def test_compiled_kernels_match_the_numpy_reference_on_random_inputs(name, rng):
    sc = _scenario(name)
    prob = sc.problem
    assert supports_fast_path(prob)
    model = CompiledModel(prob)
    reference = make_planner("id-vmc-vi", _scenario(name, "numpy").problem)
    z_d = sc.command(0.0)
    theta = sc.theta_initial
    for _ in range(8):
        x0 = _random_state(name, rng)
        ref_state = prob.reference.reference(prob.system.project(x0), z_d)
        pts_ref, v_ref, sw_ref, _ = reference.value_function(ref_state, z_d, theta)
        reference.reset()
        pts, v, sw, _ = fast_pcp_values(model, prob, ref_state, z_d, theta, reference.pcp_nodes, np.zeros(len(v_ref)))
        np.testing.assert_allclose(pts, pts_ref, atol=1e-12)
        np.testing.assert_allclose(v, v_ref, rtol=1e-10, atol=1e-12)
        assert sw == sw_ref
        # exhaustive lookahead: every score equal
        cands = np.vstack([pts, prob.state_grid.points()[:: max(1, prob.state_grid.size // 60)]])
        values = np.abs(rng.normal(size=len(cands)))
        full_ref, steps_ref = lookahead(prob, x0, z_d, theta, cands, values, prune=False)
        full, steps = fast_lookahead(model, prob, x0, z_d, theta, cands, values, prune=False)
        np.testing.assert_array_equal(np.isinf(full), np.isinf(full_ref))
        np.testing.assert_allclose(full[np.isfinite(full)], full_ref[np.isfinite(full_ref)], rtol=1e-12)
        # pruned: the same winner and the same best score
        pruned, _ = fast_lookahead(model, prob, x0, z_d, theta, cands, values, prune=True)
        if np.isfinite(full_ref).any():
            assert np.argmin(pruned) == np.argmin(full_ref)
            assert pruned.min() == pytest.approx(full_ref.min(), rel=1e-12)


@pytest.mark.parametrize("name", ["uav", "skid"])
@pytest.mark.parametrize("method", ["id-vi", "id-vmc-vi"])
def test_compiled_closed_loop_matches_the_reference(name, method):
    runs = {}
    for backend in ("numba", "numpy"):
        rows: list[dict] = []
        summary = simulate(_scenario(name, backend), method, rows.append)
        runs[backend] = (summary, rows)
    (s_fast, r_fast), (s_ref, r_ref) = runs["numba"], runs["numpy"]
    assert len(r_fast) == len(r_ref)
    u_fast = np.array([[r[k] for k in r if k.startswith("u")] for r in r_fast])
    u_ref = np.array([[r[k] for k in r if k.startswith("u")] for r in r_ref])
    np.testing.assert_allclose(u_fast, u_ref, atol=1e-9)
    t_fast = np.array([[r[k] for k in r if k.startswith("target")] for r in r_fast])
    t_ref = np.array([[r[k] for k in r if k.startswith("target")] for r in r_ref])
    np.testing.assert_allclose(t_fast, t_ref, atol=1e-12)
    assert s_fast.performance_index == pytest.approx(s_ref.performance_index, rel=1e-12)
