"""ID-VI's ``plan``, ``warm_up`` and byte count on both paths (added for mutmut survivors, docs/testing.md).

Kinds: agreement between methods (the compiled planner's every ``PlanInfo`` field against the
numpy planner's, call after call, so warm starts carry over on both) and properties (a warm start
from the fixed point needs fewer sweeps; ``warm_up`` compiles without touching the planner's
state; the command is a candidate exactly when no node lies within ``reach_tol`` of it).
The system is the drag-velocity expression system of ``configs/drag_velocity.yaml`` on a 15-node
grid (spacing 0.25: the command (1, 0.5) is a node); it is small, so every test runs in well
under a second once the kernels are cached.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba.core import types

from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.planning import make_planner

from .conftest import load_yaml

ON_NODE = np.array([1.0, 0.5])
OFF_NODE = np.array([1.1, 0.4])  # between nodes of the 15-node grid


def _scenario(backend: str, **lookahead):
    data = load_yaml("drag_velocity.yaml")
    data["grid"]["nodes"] = 15
    data["solver"]["backend"] = backend
    data["solver"]["lookahead"].update(lookahead)
    return build_scenario(parse_config(data))


def _planners(**lookahead):
    fast_sc, ref_sc = _scenario("numba", **lookahead), _scenario("numpy", **lookahead)
    fast, ref = make_planner("id-vi", fast_sc.problem), make_planner("id-vi", ref_sc.problem)
    assert fast.path == "compiled" and ref.path == "numpy"
    return fast, ref, ref_sc.theta_initial


def _assert_same_plan(fast_out, ref_out):
    (u_f, info_f), (u_r, info_r) = fast_out, ref_out
    np.testing.assert_allclose(u_f, u_r, rtol=0, atol=1e-9)
    assert info_f.feasible == info_r.feasible
    assert info_f.sweeps == info_r.sweeps
    assert info_f.converged == info_r.converged
    assert info_f.lookahead_steps == info_r.lookahead_steps
    np.testing.assert_allclose(info_f.target, info_r.target, rtol=0, atol=1e-12)


@pytest.mark.parametrize("command", [ON_NODE, OFF_NODE], ids=["on-node", "off-node"])
def test_compiled_plan_gives_the_numpy_plan_call_after_call(command, rng):
    """Every PlanInfo field agrees over five calls; the later calls start warm from the fixed point."""
    fast, ref, theta = _planners()
    states = [np.array([0.0, 0.0]), command + [0.05, -0.05], *rng.uniform(-1.0, 1.5, (3, 2))]
    sweeps = []
    for x in states:
        out_f, out_r = fast.plan(x, command, theta), ref.plan(x, command, theta)
        _assert_same_plan(out_f, out_r)
        assert out_f[1].feasible
        sweeps.append(out_r[1].sweeps)
        # the state-to-reach is returned as a copy: changing it leaves the planner's nodes alone
        out_f[1].target[:] = 99.0
        out_r[1].target[:] = 99.0
    assert not np.any(fast.nodes == 99.0) and not np.any(ref.nodes == 99.0)
    # V depends on (z_d, theta) only, so after the first call the warm start is the fixed point
    assert sweeps[0] > 2 and all(s <= 2 for s in sweeps[1:])
    # one step from x lands within reach_tol of the off-node command, which is then the target
    u, info = fast.plan(command + [0.05, -0.05], command, theta)
    if command is OFF_NODE:
        np.testing.assert_allclose(info.target, OFF_NODE, rtol=0, atol=1e-15)
        assert info.lookahead_steps == 1
    else:
        assert any(np.allclose(info.target, node, rtol=0, atol=1e-15) for node in fast.nodes)


def test_without_warm_start_every_call_starts_from_zero():
    fast_sc, ref_sc = _scenario("numba"), _scenario("numpy")
    for sc in (fast_sc, ref_sc):
        object.__setattr__(sc.problem.settings, "warm_start", False)
    fast, ref = make_planner("id-vi", fast_sc.problem), make_planner("id-vi", ref_sc.problem)
    theta = ref_sc.theta_initial
    first = [p.plan(np.zeros(2), ON_NODE, theta)[1].sweeps for p in (fast, ref)]
    second = [p.plan(np.zeros(2), ON_NODE, theta)[1].sweeps for p in (fast, ref)]
    assert first == second and first[0] > 2


def test_reset_forgets_the_warm_start():
    fast, ref, theta = _planners()
    for planner in (fast, ref):
        first = planner.plan(np.zeros(2), ON_NODE, theta)[1].sweeps
        planner.reset()
        assert planner.plan(np.zeros(2), ON_NODE, theta)[1].sweeps == first > 2


def test_no_reachable_candidate_takes_the_fallback_with_the_evaluation_counts():
    """From far outside the grid with a 1-step lookahead no candidate is reachable: both paths fall back."""
    fast, ref, theta = _planners(max_steps=1)
    x = np.array([10.0, 10.0])
    out_f, out_r = fast.plan(x, OFF_NODE, theta), ref.plan(x, OFF_NODE, theta)
    _assert_same_plan(out_f, out_r)
    info = out_f[1]
    assert not info.feasible
    _, sweeps, converged = make_planner("id-vi", _scenario("numpy").problem).value_function(OFF_NODE, theta)
    assert (info.sweeps, info.converged) == (sweeps, converged) and sweeps > 2
    # the fallback steps toward the command: both force components push down (toward 1.1 and 0.4)
    assert np.all(out_f[0] < 0)


def test_the_command_is_a_candidate_only_when_no_node_is_within_reach_tol():
    fast, ref, _ = _planners()
    tol = fast.problem.settings.reach_tol
    for planner in (fast, ref):
        assert planner._command_off_grid(OFF_NODE) is True
        assert planner._command_off_grid(ON_NODE) is False
        assert planner._command_off_grid(ON_NODE + [0.5 * tol, 0.0]) is False
        assert planner._command_off_grid(ON_NODE + [2.0 * tol, 0.0]) is True


def test_compiled_table_bytes_count_its_arrays():
    """Per node, the kernel's arrays: V, its successor value, the stage-cost base and the cell index
    (4 x 8 bytes), the d cell fractions (d x 8 bytes), three one-byte flags; plus the node coordinates."""
    fast, _, theta = _planners()
    assert fast.table_bytes == 0
    fast.plan(np.zeros(2), ON_NODE, theta)
    k, d = len(fast.nodes), fast.nodes.shape[1]
    assert fast.table_bytes == k * (4 * 8 + d * 8 + 3) + k * d * 8


def test_warm_up_compiles_and_leaves_the_planner_as_it_was():
    fast, ref, theta = _planners()
    x = np.array([0.0, 0.0])
    fast.warm_up(x, ON_NODE, theta)
    assert fast.path == "compiled" and fast.fast is not None
    assert len(fast.fast.module.id_vi_plan.signatures) >= 1
    assert fast._value is None and fast.table_bytes == 0
    ref.warm_up(x, ON_NODE, theta)  # the numpy path has nothing to compile
    assert ref.path == "numpy" and ref._value is None
    _assert_same_plan(fast.plan(x, ON_NODE, theta), ref.plan(x, ON_NODE, theta))


def test_the_first_grid_node_can_be_the_state_to_reach():
    """Node 0 (the grid corner (-1.5, -1.5)) as the command: both paths pick it, feasible (index 0 is a node)."""
    fast, ref, theta = _planners()
    corner = fast.nodes[0]
    np.testing.assert_array_equal(corner, [-1.5, -1.5])
    x = corner + [0.05, 0.05]
    out_f, out_r = fast.plan(x, corner, theta), ref.plan(x, corner, theta)
    _assert_same_plan(out_f, out_r)
    assert out_f[1].feasible
    np.testing.assert_array_equal(out_f[1].target, corner)


def test_a_compile_failure_in_warm_up_switches_to_the_numpy_path():
    from numba.core.errors import TypingError

    fast, ref, theta = _planners()

    def planted(*args, **kwargs):
        raise TypingError("planted")

    fast.fast.id_vi_plan = planted
    fast.warm_up(np.zeros(2), ON_NODE, theta)
    assert fast.path == "numpy" and fast.fast is None
    _assert_same_plan(fast.plan(np.zeros(2), ON_NODE, theta), ref.plan(np.zeros(2), ON_NODE, theta))


def _assert_float_inputs(kernel):
    """Every specialisation the kernel holds takes x, z_d and theta as float64 arrays (the signatures
    accumulate over the process, so this does not depend on which test ran first)."""
    for signature in kernel.signatures:
        for arg in signature[:3]:
            assert isinstance(arg, types.Array) and arg.dtype == types.float64, signature


def test_warm_up_and_plan_take_array_likes_and_compile_one_specialisation():
    """Lists of ints are read as float arrays: after warm_up, plan compiles nothing new and gives
    the control of float inputs (warm_up exists to keep compilation out of the timed steps)."""
    fast, ref, theta = _planners()
    kernel = fast.fast.module.id_vi_plan
    fast.warm_up([0, 0], [1, 0], [int(t) for t in theta])
    compiled = len(kernel.signatures)
    _assert_float_inputs(kernel)
    u, info = fast.plan([0, 0], [1, 0], [int(t) for t in theta])
    assert len(kernel.signatures) == compiled
    _assert_float_inputs(kernel)
    assert info.target.dtype == np.float64
    u_ref, info_ref = ref.plan([0, 0], [1, 0], [int(t) for t in theta])
    _assert_same_plan((u, info), (u_ref, info_ref))
    fast.reset()
    _assert_same_plan((u, info), fast.plan(np.zeros(2), np.array([1.0, 0.0]), np.floor(theta)))
    assert len(kernel.signatures) == compiled
