"""ID-VMC-VI's ``plan``, degenerate line, ``warm_up`` and byte counts on both paths (added for mutmut
survivors, docs/testing.md).

Kinds: agreement between methods (the compiled planner's every ``PlanInfo`` field against the
numpy planner's, call after call, so warm starts carry over on both) and properties (a zero-length
VMC line applies the ID law toward the command, eq. 11 with ``z_ref = z_d``; the chosen point lies
on the line ``z(v) = z_ref + v (z_d - z_ref)`` of eq. 11; ``warm_up`` compiles without touching the
planner's state). Systems: the drag-velocity expression system of ``configs/drag_velocity.yaml``
(reference rule ``current_state`` or a fixed point, 11 PCP nodes), the unicycle of
``configs/unicycle.yaml``, whose heading is an angle, and ``configs/point_obstacle.yaml``, whose
blocked VMC line is re-chosen.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from numba.core import types

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning import make_planner

from .conftest import load_yaml

COMMAND = np.array([1.0, 0.5])
PCP_NODES = 11


def _scenario(backend: str, config: str = "drag_velocity.yaml", reference=None, **lookahead):
    data = load_yaml(config)
    if reference is not None:
        data["reference"] = reference
    data["grid"]["nodes"] = 15 if config == "drag_velocity.yaml" else [5, 5, 13]
    data["pcp"]["nodes"] = PCP_NODES
    data["solver"]["backend"] = backend
    data["solver"]["lookahead"].update(lookahead)
    return build_scenario(parse_config(data))


def _planners(config: str = "drag_velocity.yaml", reference=None, **lookahead):
    fast_sc = _scenario("numba", config, reference, **lookahead)
    ref_sc = _scenario("numpy", config, reference, **lookahead)
    fast, ref = make_planner("id-vmc-vi", fast_sc.problem), make_planner("id-vmc-vi", ref_sc.problem)
    assert fast.path == "compiled" and ref.path == "numpy"
    return fast, ref, ref_sc.theta_initial


def _assert_same_plan(fast_out, ref_out):
    (u_f, info_f), (u_r, info_r) = fast_out, ref_out
    np.testing.assert_allclose(u_f, u_r, rtol=0, atol=1e-9)
    for field in ("feasible", "sweeps", "converged", "lookahead_steps", "degenerate"):
        assert getattr(info_f, field) == getattr(info_r, field), field
    assert info_f.pcp == pytest.approx(info_r.pcp, rel=0, abs=1e-12, nan_ok=True)
    np.testing.assert_allclose(info_f.target, info_r.target, rtol=0, atol=1e-12)
    np.testing.assert_allclose(info_f.reference, info_r.reference, rtol=0, atol=1e-15)


def test_compiled_plan_gives_the_numpy_plan_call_after_call(rng):
    """Every PlanInfo field agrees; the target is the PCP point z(v*) of eq. 11 (current-state reference)."""
    fast, ref, theta = _planners()
    states = [np.array([0.0, 0.0]), np.array([0.9, 0.45]), *rng.uniform(-1.0, 1.5, (3, 2))]
    for x in states:
        out_f, out_r = fast.plan(x, COMMAND, theta), ref.plan(x, COMMAND, theta)
        _assert_same_plan(out_f, out_r)
        info = out_r[1]
        assert info.feasible and not info.degenerate
        np.testing.assert_allclose(info.reference, x, rtol=0, atol=1e-15)  # rule current_state
        assert info.pcp in set(ref.pcp_nodes)
        np.testing.assert_allclose(info.target, x + info.pcp * (COMMAND - x), rtol=0, atol=1e-12)
        for out in (out_f, out_r):  # copies: changing them leaves the planner alone
            out[1].target[:] = 99.0
            out[1].reference[:] = 99.0
    assert not np.any(ref.pcp_nodes == 99.0)


def test_warm_start_carries_over_and_reset_forgets_it():
    """From the same state the line and V are the same, so the second call starts at the fixed point."""
    fast, ref, theta = _planners()
    x = np.array([0.0, 0.0])
    for planner in (fast, ref):
        first = planner.plan(x, COMMAND, theta)[1].sweeps
        assert first > 2
        assert planner.plan(x, COMMAND, theta)[1].sweeps <= 2
        planner.reset()
        assert planner.plan(x, COMMAND, theta)[1].sweeps == first


def test_without_warm_start_every_call_starts_from_zero():
    fast_sc, ref_sc = _scenario("numba"), _scenario("numpy")
    for sc in (fast_sc, ref_sc):
        object.__setattr__(sc.problem.settings, "warm_start", False)
    for sc in (fast_sc, ref_sc):
        planner = make_planner("id-vmc-vi", sc.problem)
        first = planner.plan(np.zeros(2), COMMAND, sc.theta_initial)[1].sweeps
        assert planner.plan(np.zeros(2), COMMAND, sc.theta_initial)[1].sweeps == first > 2


@pytest.mark.parametrize("offset", [0.0, 0.5e-12], ids=["at-command", "within-degenerate-length"])
def test_a_zero_length_line_applies_the_id_law_toward_the_command(offset):
    fast, ref, theta = _planners()
    x = COMMAND + offset
    expected_u = ref.problem.system.id_control(x[None], COMMAND, theta)[0][0]
    for planner in (fast, ref):
        u, info = planner.plan(x, COMMAND, theta)
        np.testing.assert_allclose(u, expected_u, rtol=0, atol=1e-15)
        assert info.degenerate and info.feasible and info.converged
        assert (info.sweeps, info.lookahead_steps, info.pcp) == (0, 1, 1.0)
        np.testing.assert_array_equal(info.target, COMMAND)
        np.testing.assert_array_equal(info.reference, x)
        info.target[:] = 99.0  # a copy
        assert planner._value is None and planner.table_bytes == 0  # no evaluation ran
    # just above the degenerate length the line is evaluated
    u, info = ref.plan(COMMAND + 2e-12, COMMAND, theta)
    assert not info.degenerate and info.sweeps >= 1


def test_a_heading_one_turn_away_is_a_degenerate_line():
    """Unicycle: the reference (current state) differs from the command by 2 pi in heading only."""
    fast, ref, theta = _planners("unicycle.yaml")
    z_d = np.array([0.0, 0.0, -5.0 * np.pi / 6.0])
    x = z_d + [0.0, 0.0, 2.0 * np.pi]
    for planner in (fast, ref):
        u, info = planner.plan(x, z_d, theta)
        assert info.degenerate
        np.testing.assert_allclose(u, 0.0, atol=1e-12)  # already there: no speed, no turn


def test_the_line_turns_the_short_way_across_the_seam():
    """Unicycle from heading 5 pi / 6 to -5 pi / 6: the line spans +pi / 3 through pi, not -5 pi / 3."""
    fast, ref, theta = _planners("unicycle.yaml")
    z_d = np.array([0.0, 0.0, -5.0 * np.pi / 6.0])
    x = np.array([0.0, 0.0, 5.0 * np.pi / 6.0])  # the config's start: turn on the spot
    out_f, out_r = fast.plan(x, z_d, theta), ref.plan(x, z_d, theta)
    _assert_same_plan(out_f, out_r)
    info = out_r[1]
    assert not info.degenerate and info.feasible
    turned = np.angle(np.exp(1j * (info.target[2] - x[2])))  # wrapped, written out here
    assert turned == pytest.approx(info.pcp * np.pi / 3.0, abs=1e-9)
    assert info.pcp > 0.0
    np.testing.assert_allclose(info.target[:2], 0.0, atol=1e-12)


def test_a_line_past_half_a_turn_reads_successor_headings_from_their_nodes():
    """v_max = 1.5 on a line spanning 0.9 pi of heading: nodes beyond v = 10 / 9 lie more than pi from the
    reference, so a successor's heading must be unwrapped from the node it left (``near``);
    the numpy evaluation must still equal the compiled one, node by node."""
    data = load_yaml("unicycle.yaml")
    data["grid"]["nodes"] = [5, 5, 13]
    data["pcp"] = {"nodes": 16, "v_max": 1.5}
    values = {}
    z_d = np.array([0.2, 0.1, 0.45 * np.pi])
    x = np.array([0.0, 0.0, -0.45 * np.pi])
    for backend in ("numba", "numpy"):
        data["solver"]["backend"] = backend
        planner = make_planner("id-vmc-vi", build_scenario(parse_config(data)).problem)
        u, info = planner.plan(x, z_d, np.zeros(0))
        values[backend] = (u, info, planner._value.copy())
    (u_f, info_f, v_f), (u_r, info_r, v_r) = values["numba"], values["numpy"]
    np.testing.assert_allclose(v_f, v_r, rtol=1e-10, atol=1e-10)
    assert v_r.max() < data["solver"]["penalty"]  # no node beyond v = 10 / 9 read as off the line
    _assert_same_plan((u_f, info_f), (u_r, info_r))


def test_no_reachable_candidate_takes_the_fallback_with_the_evaluation_counts():
    """A fixed reference (-1.5, -1.5): from (-1.5, 2), 2.7 away from the line to (1, 0.5), a 1-step
    lookahead (the force changes the velocity by at most 0.2 per axis, the drag by about 0.13)
    reaches no PCP point, so both paths fall back."""
    data = {"rule": "point", "point": [-1.5, -1.5]}
    fast, ref, theta = _planners(max_steps=1, reference=data)
    x = np.array([-1.5, 2.0])
    out_f, out_r = fast.plan(x, COMMAND, theta), ref.plan(x, COMMAND, theta)
    _assert_same_plan(out_f, out_r)
    info = out_r[1]
    assert not info.feasible
    np.testing.assert_array_equal(info.reference, data["point"])
    fresh = make_planner("id-vmc-vi", _scenario("numpy", max_steps=1, reference=data).problem)
    _, _, sweeps, converged = fresh.value_function(np.array(data["point"]), COMMAND, theta)
    assert (info.sweeps, info.converged) == (sweeps, converged) and sweeps > 2


def test_the_first_pcp_node_can_be_the_one_chosen():
    """At the wind velocity (0.4, -0.2) the drag is zero and one step changes the velocity by at
    most 0.2 per axis; the line from there (a fixed reference) to the node (-1.5, 2) has its
    v = 0.1 point (-0.19, +0.22) away, so with a 1-step lookahead only v = 0 (PCP index 0) is
    reachable: both paths choose it, feasible."""
    data = {"rule": "point", "point": [0.4, -0.2]}
    fast, ref, theta = _planners(max_steps=1, reference=data)
    x, z_d = np.array([0.41, -0.19]), np.array([-1.5, 2.0])
    out_f, out_r = fast.plan(x, z_d, theta), ref.plan(x, z_d, theta)
    _assert_same_plan(out_f, out_r)
    assert out_r[1].feasible and out_r[1].pcp == 0.0
    np.testing.assert_allclose(out_r[1].target, data["point"], atol=1e-12)


def test_a_blocked_line_takes_the_reference_chosen_for_the_command():
    """configs/point_obstacle.yaml: from (0, 0) the line to (5, 5) crosses O1 (centre (2.5, 2.5),
    radius 1), so the reference is re-chosen for the command; the new line misses O1
    (segment-to-centre distance computed here)."""
    runs = {}
    z_d = np.array([5.0, 5.0])
    x = np.array([0.0, 0.0])
    for backend in ("numba", "numpy"):
        data = load_yaml("point_obstacle.yaml")
        data["grid"]["nodes"] = 11
        data["pcp"]["nodes"] = 11
        data["solver"]["backend"] = backend
        prob = build_scenario(parse_config(data)).problem
        runs[backend] = make_planner("id-vmc-vi", prob).plan(x, z_d, np.zeros(0))
    _assert_same_plan(runs["numba"], runs["numpy"])
    ref_state = runs["numpy"][1].reference
    assert np.linalg.norm(ref_state - x) > 0.1
    centre, radius = np.array([2.5, 2.5]), 1.0
    d = z_d - ref_state
    s = np.clip((centre - ref_state) @ d / (d @ d), 0.0, 1.0)
    assert np.linalg.norm(ref_state + s * d - centre) > radius


def test_table_bytes_count_their_arrays():
    """numpy: the policy evaluation's arrays (V twice, stage cost, CSR transition with 2 weights per
    node, three flag columns), the PCP nodes and the points; compiled: V and its successor, the
    points, the PCP nodes and four float64 columns per node."""
    fast, ref, theta = _planners()
    assert fast.table_bytes == 0 and ref.table_bytes == 0
    x = np.array([0.0, 0.0])
    fast.plan(x, COMMAND, theta)
    ref.plan(x, COMMAND, theta)
    k, d, s = PCP_NODES, 2, 2
    csr = sp.csr_matrix((np.zeros(k * s), np.zeros(k * s, np.int64), np.arange(0, k * s + 1, s)), shape=(k, k))
    policy = 8 * k * 2 + 8 * k + 8 * k * s + csr.indices.nbytes + csr.indptr.nbytes + 3 * k
    assert ref.table_bytes == policy + 8 * k + 8 * k * d
    assert fast.table_bytes == 8 * k * 2 + 8 * k * d + 8 * k + 8 * k * 4


def test_warm_up_compiles_and_leaves_the_planner_as_it_was():
    fast, ref, theta = _planners()
    x = np.array([0.0, 0.0])
    fast.warm_up(x, COMMAND, theta)
    assert fast.path == "compiled" and fast.fast is not None
    assert len(fast.fast.module.vmc_plan.signatures) >= 1
    assert fast._value is None and fast.table_bytes == 0
    ref.warm_up(x, COMMAND, theta)
    assert ref.path == "numpy" and ref._value is None
    _assert_same_plan(fast.plan(x, COMMAND, theta), ref.plan(x, COMMAND, theta))


def test_a_compile_failure_in_warm_up_switches_to_the_numpy_path():
    from numba.core.errors import TypingError

    fast, ref, theta = _planners()

    def planted(*args, **kwargs):
        raise TypingError("planted")

    fast.fast.vmc_plan = planted
    fast.warm_up(np.zeros(2), COMMAND, theta)
    assert fast.path == "numpy" and fast.fast is None
    _assert_same_plan(fast.plan(np.zeros(2), COMMAND, theta), ref.plan(np.zeros(2), COMMAND, theta))


def _assert_float_inputs(kernel):
    """Every specialisation the kernel holds takes x, z_d, z_ref and theta as float64 arrays (the
    signatures accumulate over the process, so this does not depend on which test ran first)."""
    for signature in kernel.signatures:
        for arg in signature[:4]:
            assert isinstance(arg, types.Array) and arg.dtype == types.float64, signature


def test_warm_up_and_plan_take_array_likes_and_compile_one_specialisation():
    """Lists of ints are read as float arrays: after warm_up, plan compiles nothing new and gives
    the control of float inputs (warm_up exists to keep compilation out of the timed steps)."""
    fast, ref, theta = _planners()
    kernel = fast.fast.module.vmc_plan
    theta_int = [int(t) for t in theta]
    fast.warm_up([0, 0], [1, 0], theta_int)
    compiled = len(kernel.signatures)
    _assert_float_inputs(kernel)
    u, info = fast.plan([0, 0], [1, 0], theta_int)
    assert len(kernel.signatures) == compiled
    _assert_float_inputs(kernel)
    assert info.target.dtype == np.float64 and info.reference.dtype == np.float64
    _assert_same_plan((u, info), ref.plan([0, 0], [1, 0], theta_int))
    fast.reset()
    _assert_same_plan((u, info), fast.plan(np.zeros(2), np.array([1.0, 0.0]), np.floor(theta)))
    assert len(kernel.signatures) == compiled
