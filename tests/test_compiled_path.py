"""One compiled path for every system (issue 9): built-ins, expression systems and costs, linear, boxes.

Kind of every test: agreement between methods. The numpy implementation (``solver.backend: numpy``,
whose expression systems use the interpreter :func:`vmcdp_cli.expr.expressions.evaluate`) is the
reference; along the reference closed loop the compiled kernels must give the same values, every
lookahead score (pruning off), the same state-to-reach and control.
"""

import numpy as np
import pytest

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.model.constraints import ConstraintSet, StateBox
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.planning import make_planner
from vmcdp_cli.planning.common import lookahead
from vmcdp_cli.planning.kernels.fastpath import fast_id_vi_values, fast_lookahead, fast_pcp_values

from .conftest import coarse_uav, load_yaml


def _data(name: str, backend: str) -> dict:
    if name == "uav":
        data = coarse_uav(nodes=9, horizon=1.5, methods=["id-vi", "id-vmc-vi"])
    elif name == "uav_expressions":
        data = load_yaml("uav_expressions.yaml")
        data["grid"]["nodes"] = 9
        data["simulation"]["horizon"] = 1.5
    elif name == "skid":
        data = load_yaml("skid_steer.yaml")
        data["grid"]["nodes"] = 25
        data["pcp"]["nodes"] = 25
        data["simulation"]["horizon"] = 2.0
    else:
        data = load_yaml("drag_velocity.yaml")
        data["grid"]["nodes"] = 15  # commands (1, 0.5) and (-0.5, 1) stay nodes
        data["simulation"]["horizon"] = 1.5
        data["methods"] = ["id-vi", "id-vmc-vi"]
    data["solver"]["backend"] = backend
    return data


def _scenario(name, backend):
    return build_scenario(parse_config(_data(name, backend)))


def _columns(rows, prefix):
    return np.array([[r[k] for k in r if k.startswith(prefix) and k[len(prefix) :].isdigit()] for r in rows])


CASES = ["uav", "uav_expressions", "skid", "drag"]


@pytest.mark.parametrize("name", CASES)
@pytest.mark.parametrize("method", ["id-vmc-vi", "id-vi"])
def test_compiled_path_is_taken_and_matches_the_numpy_reference_along_the_closed_loop(name, method):
    fast_sc, ref_sc = _scenario(name, "numba"), _scenario(name, "numpy")
    fast, ref = make_planner(method, fast_sc.problem), make_planner(method, ref_sc.problem)
    assert fast.path == "compiled" and ref.path == "numpy"
    rows: list[dict] = []
    summary_ref = simulate(ref_sc, method, rows.append)
    prob_f, prob_r = fast_sc.problem, ref_sc.problem
    model = fast.fast
    for row in rows[:: max(1, len(rows) // 6)]:
        x = np.array([row[f"x{i}"] for i in range(prob_r.system.n)])
        theta = np.array([row[f"theta{k}"] for k in range(prob_r.system.p)])
        z_d = np.array([row[f"xd{i}"] for i in range(len(prob_r.system.plan_dims))])
        if method == "id-vmc-vi":
            z_ref = prob_r.reference.reference(prob_r.system.project(x), z_d)
            if np.linalg.norm(z_ref - z_d) < 1e-9:
                continue
            pts_r, v_r, sw_r, _ = ref.value_function(z_ref, z_d, theta)
            ref.reset()
            pts, v, sw, _ = fast_pcp_values(model, prob_f, z_ref, z_d, theta, fast.pcp_nodes, np.zeros(len(v_r)))
            np.testing.assert_allclose(pts, pts_r, rtol=0, atol=1e-12)
        else:
            v_r, sw_r, _ = ref.value_function(z_d, theta)
            ref.reset()
            pts_r = pts = prob_r.state_grid.points()
            v, sw, _ = fast_id_vi_values(model, prob_f, z_d, theta, np.zeros(len(v_r)))
        np.testing.assert_allclose(v, v_r, rtol=1e-10, atol=1e-10)
        assert sw == sw_r
        s_r, l_r = lookahead(prob_r, x, z_d, theta, pts_r, v_r, prune=False)
        s_f, l_f = fast_lookahead(model, prob_f, x, z_d, theta, pts, v, prune=False)
        np.testing.assert_array_equal(np.isfinite(s_f), np.isfinite(s_r))
        np.testing.assert_allclose(s_f[np.isfinite(s_f)], s_r[np.isfinite(s_r)], rtol=1e-10, atol=1e-12)
        np.testing.assert_array_equal(l_f[np.isfinite(s_f)], l_r[np.isfinite(s_r)])
    fast_rows: list[dict] = []
    summary_fast = simulate(fast_sc, method, fast_rows.append)
    assert len(fast_rows) == len(rows)
    np.testing.assert_allclose(_columns(fast_rows, "target"), _columns(rows, "target"), rtol=0, atol=1e-9)
    np.testing.assert_allclose(_columns(fast_rows, "u"), _columns(rows, "u"), rtol=0, atol=1e-9)
    assert summary_fast.performance_index == pytest.approx(summary_ref.performance_index, rel=1e-10)


@pytest.mark.parametrize("method", ["id-vmc-vi", "id-vi"])
def test_expression_uav_gives_the_performance_index_of_the_built_in(method):
    runs = {}
    for name in ("uav", "uav_expressions"):
        data = _data(name, "numba")
        data["grid"]["nodes"] = 9
        data["simulation"]["horizon"] = 1.5
        runs[name] = simulate(build_scenario(parse_config(data)), method, lambda row: None).performance_index
    assert runs["uav_expressions"] == pytest.approx(runs["uav"], rel=0, abs=1e-9)


def test_state_box_and_expression_cost_on_the_compiled_path_match_numpy():
    """A box that cuts the grid: penalised nodes and blocked rollouts agree between the two paths."""
    results = {}
    for backend in ("numba", "numpy"):
        sc = _scenario("drag", backend)
        box = StateBox((-0.2,), (0.8,), (1,))
        prob = sc.problem
        object.__setattr__(prob, "constraints", ConstraintSet((box,)))
        planner = make_planner("id-vi", prob)
        assert planner.path == ("compiled" if backend == "numba" else "numpy")
        x, z_d, theta = np.array([0.0, 0.0]), np.array([1.0, 0.5]), sc.theta_initial
        u, info = planner.plan(x, z_d, theta)
        planner.reset()
        value = planner.value_function(z_d, theta)[0] if backend == "numpy" else None
        results[backend] = (u, info.target, value, planner)
    (u_f, t_f, _, p_f), (u_r, t_r, v_r, _) = results["numba"], results["numpy"]
    v_f, _, _ = fast_id_vi_values(p_f.fast, p_f.problem, np.array([1.0, 0.5]), _scenario("drag", "numba").theta_initial,
                                  np.zeros(len(v_r)))  # fmt: skip
    assert np.any(v_r == 1000.0)  # the box does penalise nodes
    np.testing.assert_allclose(v_f, v_r, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(t_f, t_r, atol=1e-12)
    np.testing.assert_allclose(u_f, u_r, atol=1e-9)


def test_linear_system_runs_compiled_like_numpy(rng):
    from vmcdp_cli.model.systems import LinearSystem

    lin = LinearSystem([[1.0, 0.1], [0.0, 1.0]], [[0.005], [0.1]], [-1.0], [1.0], 0.1)
    from vmcdp_cli.expr.jit_cache import load_kernel_module

    module = load_kernel_module(lin.kernel_spec().source + "\n")
    x = rng.normal(size=(20, 2))
    np.testing.assert_allclose(module.drift_batch(x, np.zeros(0), np.zeros(0)), lin.drift(x, None), atol=1e-14)
    np.testing.assert_allclose(module.input_matrix_batch(x, np.zeros(0), np.zeros(0)), lin.input_matrix(x, None))


def test_compiled_expression_batches_and_derivatives_match_the_interpreter(rng):
    sc_f, sc_r = _scenario("uav_expressions", "numba"), _scenario("uav_expressions", "numpy")
    fs, rs = sc_f.problem.system, sc_r.problem.system
    assert fs.compiled and not rs.compiled
    theta = np.array([0.09, 0.05, 0.3, 0.002, 0.01, -0.003])
    x = rng.uniform(-1, 3, (50, 3))
    u = rng.uniform(-0.8, 0.8, (50, 3))
    np.testing.assert_allclose(fs.drift(x, theta), rs.drift(x, theta), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(fs.input_matrix(x, theta), rs.input_matrix(x, theta), rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(fs.step(x, u, theta), rs.step(x, u, theta), rtol=1e-13, atol=1e-14)
    for i in range(5):
        z = x[i] + 0.1
        np.testing.assert_allclose(fs.control_param_jacobian(x[i : i + 1], z, theta),
                                   rs.control_param_jacobian(x[i : i + 1], z, theta), rtol=1e-10, atol=1e-12)  # fmt: skip


def test_id_vi_takes_an_off_node_command_as_a_candidate_on_both_paths():
    """Issue 19 item 8: the command itself is a candidate, so ID-VI can settle on it instead of chattering."""
    runs = {}
    for backend in ("numba", "numpy"):
        data = _data("drag", backend)
        data["command"]["steps"] = [{"t": 0.0, "value": [1.1, 0.4]}]  # between nodes of the 15-node grid
        rows: list[dict] = []
        summary = simulate(build_scenario(parse_config(data)), "id-vi", rows.append)
        runs[backend] = (summary, rows)
    (s_f, r_f), (s_r, r_r) = runs["numba"], runs["numpy"]
    np.testing.assert_allclose(_columns(r_f, "target"), _columns(r_r, "target"), atol=1e-12)
    np.testing.assert_allclose(_columns(r_f, "u"), _columns(r_r, "u"), atol=1e-9)
    assert s_f.performance_index == pytest.approx(s_r.performance_index, rel=1e-10)
    targets = _columns(r_r, "target")
    assert np.any(np.all(np.abs(targets - [1.1, 0.4]) < 1e-12, axis=1))  # the command was chosen
    # once near, the planner keeps aiming at the command (no chatter between the surrounding nodes)
    np.testing.assert_allclose(targets[-5:], np.broadcast_to([1.1, 0.4], (5, 2)), atol=1e-12)


def test_every_allow_listed_function_compiles_and_matches_the_interpreter(rng):
    """Each function of the whitelist (and the derivatives they produce: sign, Heaviside, DiracDelta)."""
    from vmcdp_cli.model.systems.expression import ExpressionSystem

    drift = [
        "a + T * (sin(a) + cos(b) + tan(0.3 * a) + asin(0.2 * tanh(b)) + acos(0.1 * tanh(a)) + atan(k * b))",
        "b + T * (atan2(a, b + 3) + sinh(0.1 * a) + cosh(0.1 * b) + exp(-a**2) + log(1 + a**2) + sqrt(1 + b**2))",
        "c + T * (abs(k) * a + sign(k - 0.5) * b + min(a, k) + max(b, k) + a**3 / (1 + c**2) + c**0.5 * 0)",
    ]
    gmat = [["T * (1 + abs(k))", "0"], ["0", "T"], ["T * min(k, 1)", "T * max(k, 0.2)"]]
    args = (["a", "b", "c"], ["u", "v"], ["k"], {}, drift, gmat, [-1.0, -1.0], [1.0, 1.0], 0.1)
    fast, ref = ExpressionSystem.from_expressions(*args), ExpressionSystem.from_expressions(*args, compiled=False)
    x = rng.uniform(-1, 1, (40, 3))
    for theta in (np.array([0.4]), np.array([0.6]), np.array([-0.3])):
        np.testing.assert_allclose(fast.drift(x, theta), ref.drift(x, theta), rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(fast.input_matrix(x, theta), ref.input_matrix(x, theta), rtol=1e-13, atol=1e-14)
        for i in range(3):
            np.testing.assert_allclose(fast.control_param_jacobian(x[i : i + 1], x[i] + 0.05, theta),
                                       ref.control_param_jacobian(x[i : i + 1], x[i] + 0.05, theta),
                                       rtol=1e-9, atol=1e-11)  # fmt: skip


@pytest.mark.parametrize("method", ["id-vmc-vi", "id-vi"])
def test_a_compile_failure_falls_back_to_the_numpy_path_and_says_so(method, capsys, monkeypatch):
    from numba.core.errors import TypingError

    from vmcdp_cli.expr import jit_cache

    # the message is printed once per process: start from a process that has printed none, so an earlier
    # test's compile failure (test_id_vi_planner, test_id_vmc_vi_planner run first) cannot hide it
    monkeypatch.setattr(jit_cache, "_WARNED", set())
    sc = _scenario("uav", "numba")
    planner = make_planner(method, sc.problem)

    def planted(*args, **kwargs):
        raise TypingError("planted")

    setattr(planner.fast, "vmc_plan" if method == "id-vmc-vi" else "id_vi_plan", planted)
    planner.warm_up(sc.initial_state, sc.command(0.0), sc.theta_initial)
    assert planner.path == "numpy" and planner.fast is None
    u, info = planner.plan(sc.initial_state, sc.command(0.0), sc.theta_initial)
    reference = make_planner(method, _scenario("uav", "numpy").problem)
    np.testing.assert_allclose(u, reference.plan(sc.initial_state, sc.command(0.0), sc.theta_initial)[0], atol=1e-12)
    assert "failed to compile" in capsys.readouterr().err
