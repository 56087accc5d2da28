"""The multi-step inverse-dynamics law and the rank diagnosis (``solver.id_steps``, issue 10).

Kinds: properties (the r-step law of a linear system is deadbeat; ``auto`` is 1 for invertible systems
and the controllability index otherwise), agreement between methods (compiled kernels against the numpy
reference; the one-step configs' closed loops with ``auto`` equal to ``1`` to the last digit; the ID
methods against VI and against the saturated LQR closed loop computed here with
``scipy.linalg.solve_discrete_are``), a central-difference reference (du/dtheta of the r-step law), and
the diagnosis messages.
"""

import warnings

import numpy as np
import pytest
import scipy.linalg
import yaml
from typer.testing import CliRunner

from vmcdp_cli.model import multistep
from vmcdp_cli.cli.app import app
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.errors import ConfigError, ConfigWarning
from vmcdp_cli.expr.jit_cache import load_kernel_module
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.model.systems import LinearSystem
from vmcdp_cli.model.systems.expression import ExpressionSystem

from .conftest import coarse_uav, load_yaml


def _di(**changes) -> dict:
    data = load_yaml("double_integrator.yaml")
    for path, value in changes.items():
        node = data
        keys = path.split("__")
        for key in keys[:-1]:
            node = node[key]
        node[keys[-1]] = value
    return data


# ------------------------------------------------------------------ diagnosis
def test_auto_is_one_for_invertible_systems_and_the_controllability_index_otherwise():
    for name in ("uav.yaml", "skid_steer.yaml", "drag_velocity.yaml", "uav_expressions.yaml"):
        assert build_scenario(parse_config(load_yaml(name))).problem.system.id_steps == 1
    assert build_scenario(parse_config(_di(solver__id_steps="auto"))).problem.system.id_steps == 2
    # three integrators in a chain, one input: index 3
    chain = _di(solver__id_steps="auto")
    chain["system"] = {"kind": "linear", "A": [[1, 0.1, 0], [0, 1, 0.1], [0, 0, 1]], "B": [[0], [0], [0.1]],
                       "u_lower": [-1], "u_upper": [1]}  # fmt: skip
    chain["grid"] = {"lower": [-1, -1, -1], "upper": [1, 1, 1], "nodes": 5}
    chain["command"]["steps"] = [{"t": 0.0, "value": [0.0, 0.0, 0.0]}]
    chain["simulation"]["initial_state"] = [0.5, 0.0, 0.0]
    chain["reference"] = {"rule": "current_state"}
    chain["cost"]["Q"] = [1.0, 1.0, 1.0]
    chain["methods"] = ["id-vi"]
    assert build_scenario(parse_config(chain)).problem.system.id_steps == 3


def test_one_step_law_on_a_rank_deficient_system_gets_one_clear_warning():
    with pytest.warns(ConfigWarning) as got:
        parse_config(_di(solver__id_steps=1))
    text = " ".join(str(w.message) for w in got)
    assert "G has rank 1 < n = 2" in text and "eq. 7" in text and "solver.id_steps: auto (r = 2)" in text
    assert "vi" in text
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConfigWarning)
        parse_config(_di())  # the shipped r = 10: no warning
        parse_config(_di(solver__id_steps=1, methods=["vi"]))  # VI does not use the ID law


def test_a_system_no_r_step_law_can_steer_is_said_so_and_built_ins_keep_their_law():
    data = _di(solver__id_steps="auto")
    data["system"]["drift"] = ["p", "v"]
    data["system"]["input_matrix"] = [["0"], ["T"]]  # p never moves
    with pytest.warns(ConfigWarning, match="not controllable in that sense, so auto keeps the one-step law"):
        spec = parse_config(data)
    assert build_scenario(spec).problem.system.id_steps == 1
    uav = coarse_uav()
    uav["solver"]["id_steps"] = 2
    with pytest.raises(ConfigError, match="solver.id_steps: the multi-step law is available for expression"):
        parse_config(uav)


def test_validate_and_dry_run_say_it(tmp_path):
    cfg = tmp_path / "di.yaml"
    cfg.write_text(yaml.safe_dump(_di(solver__id_steps=1)))
    result = CliRunner().invoke(app, ["validate", str(cfg), "--no-preflight"])
    assert result.exit_code == 0
    assert "warning: solver.id_steps: G has rank 1 < n = 2" in result.output
    cfg.write_text(yaml.safe_dump(_di()))
    result = CliRunner().invoke(app, ["run", str(cfg), "--dry-run", "--no-preflight"])
    assert result.exit_code == 0 and "id law: 10-step" in result.output


# ------------------------------------------------------------------ the law
@pytest.mark.parametrize("r", [2, 3])
def test_the_r_step_law_of_a_linear_system_is_deadbeat(r, rng):
    """Unsaturated, applied at every step (receding horizon), it lands on an equilibrium target in r steps."""
    if r == 2:
        a, b = [[1.0, 0.1], [0.0, 1.0]], [[0.005], [0.1]]
    else:
        a, b = [[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0]], [[0.0], [0.0], [0.1]]
    n = len(a)
    for backend in ("numpy", "compiled"):
        lin = LinearSystem(a, b, [-1e9], [1e9], 0.1, id_steps=r)
        spec = lin.kernel_spec()
        module = load_kernel_module(spec.source, spec.dependencies)
        aux = module.make_aux(np.zeros(0), spec.consts)
        for _ in range(5):
            x = rng.normal(size=n)
            z = np.zeros(n)
            z[0] = rng.normal()  # a position at rest: an equilibrium
            for step in range(r + 2):
                if backend == "numpy":
                    u = lin.id_control(x[None], z, np.zeros(0))[0][0]
                    x = lin.step(x[None], u[None], None)[0]
                else:
                    u, xn = np.empty(1), np.empty(n)
                    module.id_step(x, z, aux, u, xn)
                    x = xn
                if step == r - 2:
                    assert np.linalg.norm(x - z) > 1e-3  # not there one step early
                if step >= r - 1:
                    np.testing.assert_allclose(x, z, rtol=0, atol=1e-9)


def _pendulum(compiled: bool, r: int) -> ExpressionSystem:
    data = load_yaml("pendulum.yaml")["system"]
    return ExpressionSystem.from_expressions(
        data["states"], data["controls"], data["parameters"], data["constants"], data["drift"], data["input_matrix"],
        data["u_lower"], data["u_upper"], 0.05, data["angles"], compiled=compiled, id_steps=r,
    )  # fmt: skip


@pytest.mark.parametrize("r", [2, 6])
def test_compiled_r_step_law_matches_the_numpy_reference_and_reaches_in_r_steps(r, rng):
    fast, ref = _pendulum(True, r), _pendulum(False, r)
    theta = np.array([0.3])
    x = np.column_stack([rng.uniform(-0.5, 1.0, 40), rng.uniform(-2, 1, 40)])
    z = np.column_stack([rng.uniform(-0.5, 1.0, 40), rng.uniform(-1, 1, 40)])
    spec = fast.kernel_spec()
    module = load_kernel_module(spec.source, spec.dependencies)
    useq_c = module.id_sequence_batch(x, z, theta, spec.consts).reshape(40, r, 1)
    useq_n = multistep.control_sequence(ref, x, z, theta, r)
    np.testing.assert_allclose(useq_c, useq_n, rtol=1e-9, atol=1e-8)
    # the sequence takes the nominal (nonlinear) model to the target in r steps
    np.testing.assert_allclose(multistep.rollout(ref, x, useq_n, theta)[:, -1], z, rtol=0, atol=1e-9)
    u_f, raw_f = fast.id_control(x, z, theta)
    u_r, raw_r = ref.id_control(x, z, theta)
    np.testing.assert_allclose(u_f, u_r, rtol=0, atol=1e-9)
    aux = module.make_aux(theta, spec.consts)
    u, xn = np.empty(1), np.empty(2)
    for k in range(10):
        module.id_step(x[k], z[k], aux, u, xn)
        np.testing.assert_allclose(u, u_r[k], rtol=0, atol=1e-9)
        np.testing.assert_allclose(xn, ref.step(x[k][None], u[None], theta)[0], rtol=0, atol=1e-12)
    assert np.any(u_r != raw_r)  # some of them saturate


@pytest.mark.parametrize("r", [2, 6])
def test_du_dtheta_of_the_r_step_law_matches_central_differences(r, rng):
    sys_ = _pendulum(True, r)
    theta = np.array([0.3])
    for _ in range(4):
        x = np.array([rng.uniform(-0.4, 0.8), rng.uniform(-1, 1)])
        z = np.array([rng.uniform(-0.4, 0.8), 0.0])
        h = 1e-5
        # written out here: u_0 of Gauss-Newton on the r-step map with numpy's lstsq
        def law(th):
            useq = np.zeros((r, 1))
            for _ in range(30):
                states = multistep.rollout(sys_, x[None], useq[None], th)
                res = sys_.state_difference(z, states[0, -1])
                jac = multistep.input_jacobian(sys_, states, useq[None], th)[0]
                useq += np.linalg.lstsq(jac, res, rcond=None)[0].reshape(r, 1)
            return useq[0]

        numeric = (law(theta + h) - law(theta - h)) / (2 * h)
        analytic = sys_.control_param_jacobian(x[None], z, theta)
        np.testing.assert_allclose(analytic[:, 0], numeric, rtol=1e-5, atol=1e-6)


def _gauss_newton_sequence(sys_, x, aim, theta, r, iterations=30):
    """The r-step law written out here: Gauss-Newton from U = 0 on the r-step map with numpy's lstsq, (r, m)."""
    useq = np.zeros((r, sys_.m))
    for _ in range(iterations):
        states = multistep.rollout(sys_, x[None], useq[None], theta)
        res = sys_.state_difference(aim, states[0, -1])
        jac = multistep.input_jacobian(sys_, states, useq[None], theta)[0]
        useq += np.linalg.lstsq(jac, res, rcond=None)[0].reshape(r, sys_.m)
    return useq


@pytest.mark.parametrize("r", [2, 6])
def test_the_r_step_adaptation_step_is_eq_34_35_at_the_applied_control(r):
    """Eq. 40 with the r-step law, the paper's derivative form, on a saturated step (issue 24's planted bug).

    Brute-force reference written here: the aim is the r-step nominal rollout of (applied u_0, the law's own
    u_1 .. u_{r-1} toward the state-to-reach), with the applied (saturated) u_0 substituted as the text after
    eq. 35 does; du_0/dtheta is a central difference of the law aimed there (aim held fixed); the step is
    theta - alpha (du_0/dtheta)^T G^T (x_measured - x_predicted). Without the substitution the aim is the
    state-to-reach itself and the step differs. For r m = n (r = 2) the law aimed there returns the applied
    control exactly (the property that makes it the paper's derivative at the applied control).
    """
    from vmcdp_cli.model.adaptation import AdaptationRule

    # the pendulum of configs/pendulum.yaml with its unknown parameter in G (the inverse inertia k = 1 / (m l^2)),
    # so that du_0/dtheta depends on where the law aims (with b in the drift alone it would not)
    data = load_yaml("pendulum.yaml")["system"]
    sys_ = ExpressionSystem.from_expressions(
        data["states"], data["controls"], ["k"], {"g": 9.81, "l": 1.0, "b": 0.5},
        ["th + T * w + T**2 * (g / l * sin(th) - b * w)", "w + T * (g / l * sin(th) - b * w)"],
        [["T**2 * k"], ["T * k"]], data["u_lower"], data["u_upper"], 0.05, data["angles"], compiled=False, id_steps=r,
    )  # fmt: skip
    theta_hat, theta_true = np.array([0.8]), np.array([1.0])
    x = np.array([0.6, -0.8])
    z = np.array([0.0, 0.0])
    useq = _gauss_newton_sequence(sys_, x, z, theta_hat, r)
    applied = np.clip(useq[0], sys_.u_lower, sys_.u_upper)
    assert np.all(np.abs(useq[0]) > sys_.u_upper)  # the premise: the law's first control saturates
    x_pred = sys_.step(x[None], applied[None], theta_hat)[0]
    x_meas = sys_.step(x[None], applied[None], theta_true)[0]
    useq_applied = useq.copy()
    useq_applied[0] = applied
    aim = multistep.rollout(sys_, x[None], useq_applied[None], theta_hat)[0, -1]
    assert np.max(np.abs(aim - z)) > 1e-3  # the saturated rollout does not end at the state-to-reach
    if r * sys_.m == sys_.n:
        np.testing.assert_allclose(_gauss_newton_sequence(sys_, x, aim, theta_hat, r)[0], applied, atol=1e-9)
    h = 1e-6
    du = (_gauss_newton_sequence(sys_, x, aim, theta_hat + h, r)[0]
          - _gauss_newton_sequence(sys_, x, aim, theta_hat - h, r)[0]) / (2 * h)  # fmt: skip
    g = sys_.input_matrix(x[None], theta_hat)[0]
    alpha = 0.5
    expected = -alpha * du[:, None].T @ g.T @ (x_meas - x_pred)  # the step of theta, (p,)
    got, why = AdaptationRule(np.asarray(alpha)).update(sys_, theta_hat, x, z, x_meas, x_pred)
    assert why == ""
    np.testing.assert_allclose(got - theta_hat, expected, rtol=1e-4, atol=1e-12)
    # the unsubstituted aim (the state-to-reach) gives a measurably different step: the test can tell them apart
    du_target = (_gauss_newton_sequence(sys_, x, z, theta_hat + h, r)[0]
                 - _gauss_newton_sequence(sys_, x, z, theta_hat - h, r)[0]) / (2 * h)  # fmt: skip
    wrong = -alpha * du_target[:, None].T @ g.T @ (x_meas - x_pred)
    assert abs(float(wrong[0] - expected[0])) > 0.05 * abs(float(expected[0]))


# ------------------------------------------------------------------ closed loops
def _run(data, method):
    sc = build_scenario(parse_config(data))
    return simulate(sc, method, lambda row: None), sc


def _lqr_saturated(sc) -> float:
    """Closed loop of the saturated infinite-horizon LQR, u = clip(-K x), with the same stage cost."""
    sysm, cost = sc.problem.system, sc.problem.cost
    a = np.array([[1.0, sysm.dt], [0.0, 1.0]])
    b = np.array([[sysm.dt**2 / 2], [sysm.dt]])
    q, r = np.asarray(cost.q) * sysm.dt, np.asarray(cost.r) * sysm.dt
    p = scipy.linalg.solve_discrete_are(a, b, q, r)
    k = np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
    x, total = sc.initial_state.copy(), 0.0
    z = sc.command(0.0)
    for _ in range(sc.steps):
        u = np.clip(-k @ (x - z), sysm.u_lower, sysm.u_upper)
        total += float(cost.stage(x[None], u[None], z, sysm.dt)[0])
        x = a @ x + b @ u
    return total


def test_double_integrator_id_methods_arrive_feasibly_near_vi_and_the_saturated_lqr():
    data = _di(grid__nodes=21, simulation__horizon=6.0)
    vi, sc = _run(data, "vi")
    lqr = _lqr_saturated(sc)
    for method in ("id-vi", "id-vmc-vi"):
        s, _ = _run(data, method)
        assert s.infeasible_steps == 0 and s.nonconverged_steps == 0
        assert s.final_error < 1e-4 and not np.isnan(s.arrival_time)
        assert s.performance_index <= 1.5 * vi.performance_index
        assert s.performance_index <= 1.5 * lqr
    # the paper's one-step law on the same problem: the failure the issue reports
    one, _ = _run(_di(grid__nodes=21, simulation__horizon=6.0, solver__id_steps=1), "id-vmc-vi")
    assert one.infeasible_steps > 10


def test_pendulum_held_upright_from_an_offset_both_id_methods_arrive():
    data = load_yaml("pendulum.yaml")
    data["grid"]["nodes"] = 16  # 0 and 0.5 rad stay nodes
    data["simulation"]["horizon"] = 3.0
    for method in ("id-vi", "id-vmc-vi"):
        s, _ = _run(data, method)
        assert s.infeasible_steps == 0
        assert s.final_error < 1e-4 and not np.isnan(s.arrival_time)


@pytest.mark.parametrize("name", ["uav", "skid", "drag"])
def test_one_step_configs_are_unchanged_by_auto(name):
    """``auto`` resolves to 1 on Examples 1, 2 and drag_velocity, and the closed loop is the same to the last digit."""
    if name == "uav":
        data = coarse_uav(nodes=9, horizon=1.0, methods=["id-vi", "id-vmc-vi"])
    elif name == "skid":
        data = load_yaml("skid_steer.yaml")
        data["grid"]["nodes"] = 25
        data["pcp"]["nodes"] = 25
        data["simulation"]["horizon"] = 2.0
    else:
        data = load_yaml("drag_velocity.yaml")
        data["grid"]["nodes"] = 15
        data["simulation"]["horizon"] = 1.0
    rows = {}
    for setting in ("auto", 1):
        data["solver"]["id_steps"] = setting
        sc = build_scenario(parse_config(data))
        assert sc.problem.system.id_steps == 1
        assert "id_sequence" not in sc.problem.system.kernel_spec().source  # the one-step module text
        for method in ("id-vi", "id-vmc-vi"):
            got: list[dict] = []
            simulate(sc, method, got.append)
            rows[setting, method] = np.array([[v for k, v in r.items() if k[0] in "xut" and isinstance(v, float)]
                                              for r in got])  # fmt: skip
    for method in ("id-vi", "id-vmc-vi"):
        np.testing.assert_array_equal(rows["auto", method], rows[1, method])
