"""``solver.saturation`` (issue 15): per-axis clipping or scaling the ID control back into the box.

Kinds: properties (``scale`` stays in the box and keeps the direction from its centre, leaves admissible
controls alone), agreement between methods (compiled kernels against the numpy reference, for built-in,
expression and linear systems, along a closed loop), a central-difference reference (the adaptation
derivative under ``scale``), and a closed-loop check that the option reaches the run.
"""

import numpy as np
import pytest

from vmcdp_cli.model.adaptation import AdaptationRule
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.expr.jit_cache import load_kernel_module
from vmcdp_cli.model.saturation import saturate, scale_center, scale_into_box
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.planning import make_planner
from vmcdp_cli.model.systems import LinearSystem, SkidSteer, UAVRates, inertia_params

from .conftest import coarse_uav, load_yaml

I_TRUE = inertia_params(np.array([[0.09, 0, 0.01], [0, 0.05, 0], [0.01, 0, 0.3]]))
I_HAT = inertia_params(np.diag([0.07, 0.07, 0.1]))


def _random_boxes(rng, count):
    """Boxes with 0 inside, 0 on a face (like the skid-steer speed) and 0 outside."""
    for i in range(count):
        m = int(rng.integers(1, 5))
        lo = rng.uniform(-3, 1, m)
        hi = lo + rng.uniform(0.1, 4, m)
        if i % 3 == 1:
            lo[0], hi[0] = 0.0, rng.uniform(0.1, 4)
        yield lo, hi


def test_scale_center_is_the_origin_only_strictly_inside_the_box_and_is_always_float():
    """The origin on a face (an upper bound of 0) is not a centre: every control leaving through that face
    would scale to it. Integer bounds, as a script might pass them, still give a float centre (issue 31:
    mutmut survivors ``hi >= 0`` and a dropped ``dtype=float``)."""
    np.testing.assert_array_equal(scale_center(np.array([-1.0, -1.0]), np.array([1.0, 0.0])), [0.0, -0.5])
    np.testing.assert_array_equal(scale_center(np.array([0.0, -1.0]), np.array([1.0, 1.0])), [0.5, 0.0])
    np.testing.assert_array_equal(scale_center(np.array([-1.0, -2.0]), np.array([1.0, 2.0])), [0.0, 0.0])
    for lo, hi in (([-1, -2], [1, 2]), ([0, -2], [2, 2])):
        centre = scale_center(lo, hi)
        assert centre.dtype == np.float64, (lo, hi)


def test_saturate_rows_are_independent_and_admissible_rows_come_back_bit_for_bit():
    """Each row is saturated on its own: a non-finite row (clipped per axis, both bounds) does not turn the
    finite rows of the batch into per-axis clips; an admissible control is returned as it is, not as
    ``c + 1 (u - c)`` (which differs in the last digit for a box away from 0, centre 0.5: 0.11 -> 0.10999...),
    and an unknown mode is named (issue 31: mutmut survivors of ``saturate``)."""
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    batch = np.array([[4.0, 1.0], [-np.inf, 0.5], [np.nan, 0.25]])
    out = saturate(batch, lo, hi, "scale")
    np.testing.assert_array_equal(out[0], [1.0, 0.25])  # scaled along the ray from 0, s = 1/4
    np.testing.assert_array_equal(out[1], [-1.0, 0.5])  # -inf clipped to the lower bound
    assert np.isnan(out[2, 0]) and out[2, 1] == 0.25
    lo_far, hi_far = np.array([0.1]), np.array([0.9])
    assert scale_center(lo_far, hi_far)[0] == 0.5
    inside = np.array([[0.11]])
    assert 0.5 + 1.0 * (0.11 - 0.5) != 0.11  # the rounding the test relies on
    assert saturate(inside, lo_far, hi_far, "scale")[0, 0] == 0.11
    with pytest.raises(ValueError, match=r"^unknown saturation 'radial'; expected one of per_axis, scale$"):
        saturate(batch, lo, hi, "radial")


def test_scale_stays_in_the_box_and_keeps_the_direction_from_its_centre(rng):
    saturated_cases = 0
    for lo, hi in _random_boxes(rng, 300):
        c = scale_center(lo, hi)
        inside0 = np.all(lo < 0) and np.all(hi > 0)
        np.testing.assert_array_equal(c, 0.0 if inside0 else 0.5 * (lo + hi))
        raw = rng.uniform(-8, 8, (40, len(lo)))
        u = saturate(raw, lo, hi, "scale")
        assert np.all(u >= lo) and np.all(u <= hi)
        ok = np.all((raw >= lo) & (raw <= hi), axis=-1)
        np.testing.assert_array_equal(u[ok], raw[ok])  # admissible controls are left alone
        # direction: u - c = s (raw - c) with one s in (0, 1] per row, and u on the boundary when raw is not
        d_raw, d_u = raw - c, u - c
        s = np.sum(d_u * d_raw, axis=-1) / np.sum(d_raw * d_raw, axis=-1)
        assert np.all(s > 0) and np.all(s <= 1 + 1e-12)
        np.testing.assert_allclose(d_u, s[:, None] * d_raw, rtol=0, atol=1e-12)
        on_face = np.any(np.isclose(u, lo, rtol=0, atol=1e-12) | np.isclose(u, hi, rtol=0, atol=1e-12), axis=-1)
        assert np.all(on_face[~ok])
        saturated_cases += int(np.sum(~ok))
        # per-axis clipping differs from scaling whenever some but not all components leave the box
        assert np.all(saturate(raw, lo, hi, "per_axis") == np.clip(raw, lo, hi))
    assert saturated_cases > 1000


def test_compiled_scaling_equals_the_numpy_reference_to_the_last_digit(rng):
    for lo, hi in _random_boxes(rng, 100):
        c = scale_center(lo, hi)
        raw = rng.uniform(-8, 8, (20, len(lo)))
        ref = saturate(raw, lo, hi, "scale")
        for k in range(len(raw)):
            u = raw[k].copy()
            scale_into_box(u, lo, hi, c)
            np.testing.assert_array_equal(u, ref[k])
    u = np.array([np.inf, 0.5])  # non-finite: clipped per axis, both paths
    scale_into_box(u, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.zeros(2))
    np.testing.assert_array_equal(u, [1.0, 0.5])
    np.testing.assert_array_equal(saturate(np.array([np.inf, 0.5]), [-1, -1], [1, 1], "scale"), [1.0, 0.5])


def _drag(saturation):
    data = load_yaml("drag_velocity.yaml")
    data["solver"]["saturation"] = saturation
    return build_scenario(parse_config(data)).problem.system


@pytest.mark.parametrize("name", ["uav", "skid", "expression", "linear"])
def test_every_systems_compiled_law_saturates_like_its_numpy_law(name, rng):
    def make(sat):
        if name == "uav":
            return UAVRates(saturation=sat), I_HAT, rng.uniform(-1, 3, (200, 3)), rng.uniform(-6, 6, (200, 3))
        if name == "skid":
            x = np.column_stack([rng.uniform(0, 10, (200, 2)), rng.uniform(-np.pi, np.pi, 200)])
            return SkidSteer(saturation=sat), np.array([0.05]), x, rng.uniform(-5, 15, (200, 2))
        if name == "expression":
            return _drag(sat), np.array([0.2]), rng.uniform(-1.5, 2, (200, 2)), rng.uniform(-3, 3, (200, 2))
        lin = LinearSystem([[1.0, 0.1], [0.0, 1.0]], [[0.005, 0.0], [0.1, 0.05]], [-1.0, -0.5], [1.0, 2.0], 0.1,
                           saturation=sat)  # fmt: skip
        return lin, np.zeros(0), rng.uniform(-2, 2, (200, 2)), rng.uniform(-3, 3, (200, 2))

    diffs = 0
    for sat in ("per_axis", "scale"):
        system, theta, x, z = make(sat)
        spec = system.kernel_spec()
        module = load_kernel_module(spec.source, spec.dependencies)
        aux = module.make_aux(theta, spec.consts)
        u_np, _ = system.id_control(x, z, theta)
        assert np.all(system.admissible(u_np))
        u_c = np.empty_like(u_np)
        xn = np.empty(system.n)
        for k in range(len(x)):
            module.id_step(x[k], z[k], aux, u_c[k], xn)
            np.testing.assert_allclose(xn, system.step(x[k][None], u_c[k][None], theta)[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(u_c, u_np, rtol=0, atol=1e-12)
        if sat == "scale":
            diffs = int(np.sum(np.any(np.abs(u_np - per_axis) > 1e-6, axis=-1)))
        per_axis = u_np
    assert diffs > 10  # the two modes give different controls where the law saturates


def test_scale_runs_compiled_like_numpy_along_the_closed_loop():
    runs = {}
    for backend in ("numba", "numpy"):
        data = coarse_uav(nodes=9, horizon=1.0, methods=["id-vi", "id-vmc-vi"])
        data["solver"]["saturation"] = "scale"
        data["solver"]["backend"] = backend
        sc = build_scenario(parse_config(data))
        for method in ("id-vi", "id-vmc-vi"):
            assert make_planner(method, sc.problem).path == ("compiled" if backend == "numba" else "numpy")
            rows: list[dict] = []
            runs[backend, method] = (simulate(sc, method, rows.append), rows)
    for method in ("id-vi", "id-vmc-vi"):
        (s_f, r_f), (s_r, r_r) = runs["numba", method], runs["numpy", method]
        u_f = np.array([[r[f"u{j}"] for j in range(3)] for r in r_f])
        u_r = np.array([[r[f"u{j}"] for j in range(3)] for r in r_r])
        np.testing.assert_allclose(u_f, u_r, rtol=0, atol=1e-9)
        assert s_f.performance_index == pytest.approx(s_r.performance_index, rel=1e-10)


def test_scale_reaches_the_closed_loop_of_example_1():
    """Coarse Example 1: from rest toward (2, 2, 1) the law saturates, so scaling changes the run."""
    out = {}
    for sat in ("per_axis", "scale"):
        data = coarse_uav(nodes=9, horizon=1.0, methods=["id-vi"])
        data["solver"]["saturation"] = sat
        rows: list[dict] = []
        out[sat] = (simulate(build_scenario(parse_config(data)), "id-vi", rows.append), rows)
    u0 = {sat: np.array([out[sat][1][0][f"u{j}"] for j in range(3)]) for sat in out}
    np.testing.assert_allclose(np.abs(u0["per_axis"]), 0.8)  # every axis clipped at step 0
    assert np.max(np.abs(u0["scale"])) == pytest.approx(0.8)  # scaled: the largest component on the face ...
    assert np.min(np.abs(u0["scale"])) < 0.8 - 1e-3  # ... the others below it
    assert abs(out["scale"][0].performance_index - out["per_axis"][0].performance_index) > 1e-4


def _law(system, x, aim, theta):
    g = system.input_matrix(x[None], theta)[0]
    return np.linalg.pinv(g) @ system.state_difference(aim, system.drift(x[None], theta)[0])


def test_adaptation_derivative_under_scale_matches_central_differences():
    """The paper's form differentiates the law toward the prediction under the applied (here scaled) control."""
    s = UAVRates(saturation="scale")
    x, z = np.array([0.2, -0.1, 0.05]), np.array([2.0, 2.0, 1.0])
    u, u_raw = s.id_control(x[None], z, I_HAT)
    assert np.any(np.abs(u_raw) > 0.8)
    assert not np.allclose(u, s.saturate(u_raw))  # scaling, not clipping
    x_pred = s.step(x[None], u, I_HAT)[0]
    x_meas = s.step(x[None], u, I_TRUE)[0]
    np.testing.assert_allclose(_law(s, x, x_pred, I_HAT), u[0], atol=1e-12)  # the substitution after eq. 35
    h = 1e-6
    jac = np.zeros((3, 6))
    for k in range(6):
        tp, tm = I_HAT.copy(), I_HAT.copy()
        tp[k] += h
        tm[k] -= h
        jac[:, k] = (_law(s, x, x_pred, tp) - _law(s, x, x_pred, tm)) / (2 * h)
    np.testing.assert_allclose(s.control_param_jacobian(x[None], x_pred, I_HAT), jac, rtol=1e-6, atol=1e-8)
    alpha = np.array([1e-3] * 3 + [1e-4] * 3)
    new, why = AdaptationRule(alpha).update(s, I_HAT, x, z, x_meas, x_pred)
    assert why == ""
    g = s.input_matrix(x[None], I_HAT)[0]
    np.testing.assert_allclose(new, I_HAT - np.diag(alpha) @ jac.T @ g.T @ (x_meas - x_pred), rtol=0, atol=1e-10)
