"""The kernels' named argument structures (issue 25): one type each, and ``dt`` from the system.

Kind: property. Every generated module names its structures with the classes of
``planning.kernels.kernel_args`` (so their numba types, and the cache keys, cannot differ between
modules), its entry points take plain tuples (the fast dispatch), and the stage cost scales with the
system's T read at the call. Agreement of the compiled kernels with the
numpy reference is checked, unchanged, by ``tests/test_fastpath.py`` and ``tests/test_compiled_path.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba import types

from vmcdp_cli.planning.kernels import kernel_args
from vmcdp_cli.planning.kernels.fastpath import CompiledModel, fast_lookahead
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config

from .conftest import coarse_uav, load_yaml

STRUCTURES = {
    kernel_args.KernelSystem, kernel_args.StageCost, kernel_args.Constraints, kernel_args.StateGrid,
    kernel_args.Evaluation, kernel_args.Lookahead, kernel_args.PcpLine,
}  # fmt: skip


def _scenario(name: str, backend: str = "numba"):
    if name == "uav":
        data = coarse_uav(nodes=9, horizon=1.0, methods=["id-vi", "id-vmc-vi"])
    else:
        data = load_yaml("skid_steer.yaml")
        data["grid"]["nodes"] = 9
        data["pcp"]["nodes"] = 9
        data["simulation"]["horizon"] = 1.0
    data["solver"]["backend"] = backend
    return build_scenario(parse_config(data))


def _structure_classes(signature) -> set:
    return {arg.instance_class for arg in signature if isinstance(arg, types.BaseNamedTuple)}


def test_every_generated_module_uses_the_one_class_of_each_structure():
    """Two systems' modules name their structures with the classes of kernel_args, and the plan entry
    points are compiled for plain tuples of the fields only (they name them inside)."""
    modules = []
    for name in ("uav", "skid"):
        sc = _scenario(name)
        model = CompiledModel(sc.problem)
        x = np.asarray(sc.initial_state, float)
        z_d = np.asarray(sc.command(0.0), float)
        theta = np.asarray(sc.theta_initial, float)
        nodes = sc.problem.state_grid.points()
        model.id_vi_plan(x, z_d, theta, nodes, sc.problem.state_grid, np.zeros(len(nodes)), True)
        v = sc.problem.pcp_values()
        model.vmc_plan(x, z_d, z_d + 1.0, theta, v, float(sc.problem.v_max), np.zeros(len(v)))
        modules.append(model.module)
    assert modules[0] is not modules[1]
    for module in modules:
        for cls in STRUCTURES:  # the names the kernels build their structures with: imported, not re-declared
            assert getattr(module, cls.__name__) is cls, cls.__name__
        for kernel in (module.id_vi_plan, module.vmc_plan):  # called from Python: plain tuples dispatch fast
            assert kernel.signatures
            for signature in kernel.signatures:
                tuples = [arg for arg in signature if isinstance(arg, types.BaseTuple)]
                assert len(tuples) == 6 and not _structure_classes(tuples), signature


@pytest.mark.parametrize("name", ["uav", "skid"])
def test_the_stage_cost_takes_dt_from_the_system_at_each_call(name):
    """Property: the built-ins' ID step keeps the T of their kernel constants, so with the system's T
    doubled after the model was built every rollout is the same and only ``stage`` sees the new T:
    each score doubles exactly (a quadratic stage is ``T l``, a power-of-two scale is exact in floats).
    A model that kept its own copy of T would give the same scores as before."""
    sc = _scenario(name)
    prob = sc.problem
    model = CompiledModel(prob)
    x0 = np.asarray(sc.initial_state, float)
    z_d = np.asarray(sc.command(0.0), float)
    theta = np.asarray(sc.theta_initial, float)
    cands = prob.state_grid.points()[::3]
    values = np.zeros(len(cands))
    before, steps_before = fast_lookahead(model, prob, x0, z_d, theta, cands, values, prune=False)
    assert np.isfinite(before).sum() >= 3
    dt = prob.system.dt
    prob.system.dt = 2.0 * dt
    try:
        after, steps_after = fast_lookahead(model, prob, x0, z_d, theta, cands, values, prune=False)
        kernel_dt = model.system.dt
    finally:
        prob.system.dt = dt
    np.testing.assert_array_equal(steps_after, steps_before)
    finite = np.isfinite(before)
    np.testing.assert_array_equal(np.isfinite(after), finite)
    np.testing.assert_array_equal(after[finite], 2.0 * before[finite])
    assert kernel_dt == 2.0 * dt
