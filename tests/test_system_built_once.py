"""The system is built once per load, with ``solver.id_steps`` resolved before construction, and never
changes afterwards (issue 25 part 2): the checks and the scenario get the same object."""

from __future__ import annotations

import numpy as np
import pytest

import vmcdp_cli.model.systems.expression as expression_module
import vmcdp_cli.spec.load as load_module
from vmcdp_cli.errors import ConfigError
from vmcdp_cli.experiment.simulate import simulate
from vmcdp_cli.model.systems.expression import ExpressionSystem
from vmcdp_cli.model.systems.expression_dynamics import ExpressionDynamics
from vmcdp_cli.model.systems.linear import LinearSystem
from vmcdp_cli.spec.build import build_scenario
from vmcdp_cli.spec.load import parse_config, scenario_from_mapping

from .conftest import load_yaml


def _double_integrator(id_steps="auto") -> dict:
    """The shipped double integrator (G of rank 1 < n = 2): ``auto`` resolves to its index, 2."""
    data = load_yaml("double_integrator.yaml")
    data["solver"]["id_steps"] = id_steps
    data["grid"]["nodes"] = 21
    data["pcp"]["nodes"] = 11
    data["simulation"]["horizon"] = 0.3
    data["methods"] = ["id-vi"]
    return data


def _linear_chain() -> dict:
    """Two integrators as a linear system, one input: ``auto`` resolves to 2."""
    data = _double_integrator()
    data["system"] = {"kind": "linear", "A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]], "u_lower": [-1], "u_upper": [1]}
    return data


def _count_instances(monkeypatch, cls) -> list:
    """Every instance of ``cls`` constructed from now on."""
    built: list = []
    original = cls.__init__

    def counting_init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        built.append(self)

    monkeypatch.setattr(cls, "__init__", counting_init)
    return built


def _count_constructions(monkeypatch, cls) -> list:
    """Every instance of ``cls`` constructed from now on, with its kernel source (if any) right after ``__init__``."""
    built: list = []
    original = cls.__init__

    def counting_init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        built.append((self, self.kernel_spec().source))

    monkeypatch.setattr(cls, "__init__", counting_init)
    return built


def test_an_expression_system_is_parsed_and_constructed_once_with_its_resolved_r(monkeypatch):
    parsed = _count_instances(monkeypatch, ExpressionDynamics)
    built = _count_constructions(monkeypatch, ExpressionSystem)
    printed: list = []
    printer = expression_module.expression_system_source
    monkeypatch.setattr(expression_module, "expression_system_source", lambda *a: printed.append(a[-1]) or printer(*a))
    checked: list = []
    check = load_module.check_with_system
    monkeypatch.setattr(load_module, "check_with_system", lambda spec, system, methods=None: checked.append(system)
                        or check(spec, system, methods))  # fmt: skip

    scenario = scenario_from_mapping(_double_integrator())

    system = scenario.problem.system
    assert len(parsed) == 1 and len(built) == 1 and built[0][0] is system
    assert printed == [2], "the kernel source is printed once, for the resolved r"
    assert checked == [system], "the checks ran on the very object the scenario holds"
    assert system.id_steps == 2 and system.dynamics is parsed[0]
    assert built[0][1] == system.kernel_spec().source


def test_a_linear_system_is_constructed_once_with_its_resolved_r(monkeypatch):
    built = _count_constructions(monkeypatch, LinearSystem)
    scenario = scenario_from_mapping(_linear_chain())
    assert len(built) == 1 and built[0][0] is scenario.problem.system
    assert scenario.problem.system.id_steps == 2


def test_the_kernel_source_of_a_built_system_never_changes(monkeypatch):
    """Neither the load nor a closed-loop run change the system after construction (no set_id_steps)."""
    built = _count_constructions(monkeypatch, ExpressionSystem)
    scenario = scenario_from_mapping(_double_integrator())
    system = scenario.problem.system
    at_construction = built[0][1]
    rows: list = []
    simulate(scenario, "id-vi", rows.append)
    assert rows, "the closed loop ran"
    assert system.kernel_spec().source == at_construction
    assert system.id_steps == 2
    assert not hasattr(ExpressionSystem, "set_id_steps")


@pytest.mark.parametrize("make", [_double_integrator, _linear_chain, lambda: _double_integrator(id_steps=3)])
def test_one_load_builds_what_parse_then_build_builds(make):
    """The one-construction path and ``build_scenario(parse_config(...))`` give the same system and numbers."""
    once = scenario_from_mapping(make())
    twice = build_scenario(parse_config(make()))
    a, b = once.problem.system, twice.problem.system
    assert type(a) is type(b) and a.id_steps == b.id_steps
    assert a.kernel_spec().source == b.kernel_spec().source
    x = np.array([[0.3, -0.2]])
    np.testing.assert_array_equal(a.id_control(x, np.zeros(2), np.zeros(0))[0], b.id_control(x, np.zeros(2), np.zeros(0))[0])
    np.testing.assert_array_equal(once.command_values, twice.command_values)


@pytest.mark.parametrize(
    "change",
    [
        lambda d: d["grid"].update(lower=[-1.0]),  # a grid of the wrong length: diagnosis skipped, refused
        lambda d: d["system"].update(drift=["p + T * v", "v +"]),  # an expression that does not parse
        lambda d: d["simulation"].update(initial_state=[0.0]),
        lambda d: d["cost"].update(Q=[1.0]),
    ],
)
def test_one_load_refuses_what_parse_config_refuses_with_the_same_paths(change):
    data = _double_integrator()
    change(data)
    with pytest.raises(ConfigError) as by_parse:
        parse_config(data)
    with pytest.raises(ConfigError) as by_load:
        scenario_from_mapping(data)
    assert by_load.value.problems == by_parse.value.problems


@pytest.mark.parametrize("name", ["pendulum_swingup", "cartpole", "planar_quadrotor", "dubins_disc"])
def test_the_diagnosis_on_the_dynamics_is_the_one_on_the_compiled_system(name):
    """``auto`` is resolved on the interpreted dynamics before construction; the compiled system it is then
    constructed as diagnoses the same ranks and index, so the r (and every number after it) is unchanged."""
    import warnings

    from vmcdp_cli.spec.id_steps import id_law_diagnosis
    from vmcdp_cli.spec.load import validate_schema

    data = load_yaml(f"benchmarks/{name}.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = scenario_from_mapping(data)
    spec = validate_schema(data)
    system = scenario.problem.system
    assert system.compiled and spec.solver.id_steps == "auto"
    assert id_law_diagnosis(spec, system.dynamics) == id_law_diagnosis(spec, system)
