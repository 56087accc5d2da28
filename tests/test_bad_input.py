"""The bad-input catalogue: every case exits 2, names the field or token, prints no traceback and
creates no run directory. Runtime failures exit 1 and keep their rows."""

import copy
import csv
import json

import pytest
import yaml
from typer.testing import CliRunner

from vmcdp_cli.cli import app

from .conftest import coarse_uav, load_yaml

runner = CliRunner()


def _uav():
    return coarse_uav(nodes=5, action_nodes=5, horizon=0.3, methods=["id-vmc-vi"])


def _set(data, path, value):
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return data


def _del(data, path):
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[k]
    del node[keys[-1]]
    return data


def _expr():
    return load_yaml("drag_velocity.yaml") | {"methods": ["id-vmc-vi"]}


CASES = {
    # (config mapping or raw text, expected text in the message)
    "unknown top-level key": (lambda: _uav() | {"gird": {}}, "gird: unknown field"),
    "unknown nested key": (lambda: _set(_uav(), "solver.tolerance", 1e-3), "solver.tolerance: unknown field"),
    "wrong type": (lambda: _set(_uav(), "solver.tol", "small"), "solver.tol:"),
    "zero nodes": (lambda: _set(_uav(), "grid.nodes", 0), "grid.nodes: must be >= 2"),
    "negative nodes": (lambda: _set(_uav(), "grid.nodes", -4), "grid.nodes: must be >= 2"),
    "one PCP node": (lambda: _set(_uav(), "pcp.nodes", 1), "pcp.nodes:"),
    "inverted grid bounds": (lambda: _set(_uav(), "grid.upper", [-2.0, 3.0, 3.0]), "grid.upper: must exceed"),
    "grid of wrong dimension": (lambda: _set(_uav(), "grid.lower", [-1.0, -1.0]), "grid.lower:"),
    "target outside the grid": (lambda: _set(_uav(), "command.steps.0.value", [5.0, 2.0, 1.0]), "outside the grid"),
    "target of wrong length": (lambda: _set(_uav(), "command.steps.0.value", [2.0, 2.0]), "command.steps.0.value"),
    "command not starting at 0": (lambda: _set(_uav(), "command.steps.0.t", 1.0), "command.steps.0.t"),
    "Q of the wrong shape": (lambda: _set(_uav(), "cost.Q", [[1.0, 0.0], [0.0, 1.0]]), "cost.Q: must be 3x3"),
    "non-symmetric Q": (lambda: _set(_uav(), "cost.Q", [[1, 2, 0], [0, 1, 0], [0, 0, 1]]), "cost.Q: must be symmetric"),
    "negative-definite R": (lambda: _set(_uav(), "cost.R", [-1.0, 0.01, 0.01]), "cost.R: must be positive"),
    "unknown method": (lambda: _uav() | {"methods": ["dp"]}, "methods.0:"),
    "empty method list": (lambda: _uav() | {"methods": []}, "methods:"),
    "unknown system": (lambda: _set(_uav(), "system.kind", "quadrotor"), "system:"),
    "unknown cost kind": (lambda: _set(_uav(), "cost.kind", "linear"), "cost:"),
    "zero time step": (lambda: _set(_uav(), "simulation.dt", 0.0), "simulation.dt:"),
    "negative horizon": (lambda: _set(_uav(), "simulation.horizon", -1.0), "simulation.horizon:"),
    "missing section": (lambda: _del(_uav(), "grid"), "grid: Field required"),
    "v_max below 1": (lambda: _set(_uav(), "pcp.v_max", 0.5), "pcp.v_max: must be >= 1"),
    "v = 1 not a PCP node": (lambda: _set(_uav(), "pcp.v_max", 1.3), "pcp.v_max: v = 1"),
    "non-positive-definite inertia": (
        lambda: _set(_uav(), "adaptation.initial_estimate", [0.07, 0.07, -0.1, 0, 0, 0]),
        "adaptation.initial_estimate: inertia not positive definite",
    ),
    "parameter vector of wrong length": (lambda: _set(_uav(), "adaptation.true_values", [0.1]), "adaptation.true_values"),
    "step size of wrong shape": (lambda: _set(_uav(), "adaptation.step_size", [1e-3, 1e-3]), "adaptation.step_size"),
    "initial state of wrong length": (lambda: _set(_uav(), "simulation.initial_state", [0.0]), "simulation.initial_state"),
    "vi without action grid": (lambda: _del(_uav() | {"methods": ["vi"]}, "action_grid"), "action_grid: required"),
    "vi with the command off the grid": (
        lambda: _set(_set(_uav(), "command.steps.0.value", [2.1, 2.0, 1.0]), "methods", ["vi"]),
        "vi needs every command to be a grid node",
    ),
    "obstacle covering the start": (
        lambda: _set(load_yaml("skid_steer.yaml"), "constraints.obstacles.1.center", [0.5, 0.5]),
        "constraints.obstacles.1: covers the initial state",
    ),
    "obstacle covering the target": (
        lambda: _set(load_yaml("skid_steer.yaml"), "constraints.obstacles.0.center", [9.0, 9.0]),
        "constraints.obstacles.0: covers the target",
    ),
    "negative obstacle radius": (
        lambda: _set(load_yaml("skid_steer.yaml"), "constraints.obstacles.0.radius", -2.0),
        "constraints.obstacles.0.radius",
    ),
    "reference rule without obstacle": (
        lambda: _set(load_yaml("skid_steer.yaml"), "reference.obstacle", 7), "reference.obstacle"
    ),
    "lookahead tolerance too coarse": (
        lambda: _set(load_yaml("skid_steer.yaml"), "solver.lookahead.reach_tol", 0.1), "solver.lookahead.reach_tol"
    ),
    "expression with unknown name": (
        lambda: _set(_expr(), "system.drift.0", "vx + T * gravity"), "system.drift.0: unknown name 'gravity'"
    ),
    "expression with __import__": (
        lambda: _set(_expr(), "system.drift.1", "__import__('os').system('true')"), "system.drift.1:"
    ),
    "expression with attribute access": (
        lambda: _set(_expr(), "system.input_matrix.0.0", "T.real"), "system.input_matrix.0.0: attribute access"
    ),
    "expression with a subscript": (lambda: _set(_expr(), "system.drift.0", "vx[0]"), "system.drift.0: subscript"),
    "expression with a lambda": (lambda: _set(_expr(), "system.drift.0", "(lambda q: q)(vx)"), "system.drift.0:"),
    "expression with a comprehension": (
        lambda: _set(_expr(), "system.drift.0", "sum([vx for _ in range(9)])"), "system.drift.0:"
    ),
    "divide-by-zero constant": (lambda: _set(_expr(), "system.input_matrix.0.0", "T / 0"), "division by zero"),
    "declared name shadows a function": (lambda: _set(_expr(), "system.states.0", "sin"), "system.states.0:"),
    "cost expression with unknown name": (lambda: _set(_expr(), "cost.state", "(vx - target)**2"), "cost: unknown name"),
    "input matrix of wrong shape": (lambda: _set(_expr(), "system.input_matrix", [["T / m"]]), "system.input_matrix"),
}

RAW = {
    "YAML syntax error": ("grid: [1, 2\nsystem: {", "YAML syntax error"),
    "non-mapping top level": ("- 1\n- 2\n", "must be a mapping"),
    "scalar top level": ("42\n", "must be a mapping"),
    "empty file": ("", "file is empty"),
    "huge file": ("# " + "x" * 1_100_000 + "\n", "limited to"),
    "python object tag": ("!!python/object/apply:os.system ['true']\n", "YAML"),
}


def _check(result, expected, out_dir):
    assert result.exit_code == 2, result.output
    assert expected in result.output, result.output
    assert "Traceback" not in result.output
    assert not out_dir.exists()


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_config(name, write_config, tmp_path):
    make, expected = CASES[name]
    cfg = write_config(copy.deepcopy(make()))
    out = tmp_path / "run"
    _check(runner.invoke(app, ["run", str(cfg), "--out", str(out)]), expected, out)


@pytest.mark.parametrize("name", sorted(RAW))
def test_bad_file(name, tmp_path):
    text, expected = RAW[name]
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    out = tmp_path / "run"
    _check(runner.invoke(app, ["run", str(cfg), "--out", str(out)]), expected, out)


def test_missing_file(tmp_path):
    out = tmp_path / "run"
    _check(runner.invoke(app, ["run", str(tmp_path / "nope.yaml"), "--out", str(out)]), "no such file", out)


def test_directory_instead_of_file(tmp_path):
    out = tmp_path / "run"
    _check(runner.invoke(app, ["run", str(tmp_path), "--out", str(out)]), "is a directory", out)


def test_bad_override(write_config, tmp_path):
    out = tmp_path / "run"
    cfg = write_config(_uav())
    _check(runner.invoke(app, ["run", str(cfg), "--set", "grid.nodes=1", "--out", str(out)]), "grid.nodes", out)
    _check(runner.invoke(app, ["run", str(cfg), "--set", "gridnodes", "--out", str(out)]), "--set", out)
    _check(runner.invoke(app, ["run", str(cfg), "--set", "grid.knots=3", "--out", str(out)]), "grid.knots", out)


def test_validate_reports_every_problem_at_once(write_config):
    data = _uav()
    _set(data, "cost.Q", [[1.0, 0.0], [0.0, 1.0]])
    _set(data, "simulation.initial_state", [0.0])
    _set(data, "pcp.v_max", 1.3)
    result = runner.invoke(app, ["validate", str(write_config(data))])
    assert result.exit_code == 2
    for text in ("cost.Q", "simulation.initial_state", "pcp.v_max"):
        assert text in result.output


def test_catalogue_cases_are_distinct_changes_of_valid_configs():
    """Each case fails because of its own change: the configs the cases start from are valid, no two
    cases are the same config, and there are at least 30 kinds (cases, raw files and 3 file tests)."""
    from vmcdp_cli.config import build_scenario, parse_config

    bases = [_uav(), _expr(), load_yaml("skid_steer.yaml")]
    for base in bases:
        build_scenario(parse_config(base))  # raises ConfigError if a base were already invalid
    dumps = [yaml.safe_dump(make()) for make, _ in CASES.values()]
    assert len(set(dumps)) == len(dumps)
    assert not set(dumps) & {yaml.safe_dump(b) for b in bases}
    assert len(set(dumps)) + len({text for text, _ in RAW.values()}) + 3 >= 30


def test_memory_refusal(write_config, tmp_path, monkeypatch):
    import vmcdp_cli.estimate as est

    monkeypatch.setattr(est, "available_memory", lambda: 1000)
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(write_config(_uav())), "--out", str(out)])
    _check(result, "available", out)
    assert "GiB" in result.output


# ----------------------------------------------------------------- runtime
def test_diverging_estimate_exits_1_and_keeps_rows(write_config, tmp_path):
    data = coarse_uav(nodes=5, action_nodes=5, horizon=5.0, methods=["id-vmc-vi"])
    data["adaptation"]["step_size"] = 50.0
    data["adaptation"]["max_consecutive_rejections"] = 3
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(write_config(data)), "--out", str(out)])
    assert result.exit_code == 1, result.output
    assert "diverged" in result.output
    with (out / "trajectory.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows and all(r["adapt_rejected"] for r in rows[-3:])
    assert json.loads((out / "manifest.json").read_text())["status"] == "failed"
    with (out / "summary.csv").open() as fh:
        assert next(csv.DictReader(fh))["status"] == "failed"


def test_unreachable_target_is_reported_not_reached(write_config, tmp_path):
    data = load_yaml("skid_steer.yaml")
    data["grid"]["nodes"] = 25
    data["pcp"]["nodes"] = 25
    data["simulation"]["horizon"] = 2.0  # far too short to arrive
    data["methods"] = ["id-vmc-vi"]
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(write_config(data)), "--out", str(out)])
    assert result.exit_code == 0, result.output
    with (out / "summary.csv").open() as fh:
        row = next(csv.DictReader(fh))
    assert row["reached"] == "False" and row["steps"] == "20"


def test_configs_never_execute_code(write_config, tmp_path):
    """A YAML tag that would construct a Python object is refused by safe_load."""
    marker = tmp_path / "pwned"
    cfg = tmp_path / "evil.yaml"
    cfg.write_text(f"!!python/object/apply:os.system ['touch {marker}']\n")
    result = runner.invoke(app, ["validate", str(cfg)])
    assert result.exit_code == 2
    assert not marker.exists()
    data = _expr()
    data["system"]["drift"][0] = f"__import__('os').system('touch {marker}')"
    assert runner.invoke(app, ["validate", str(write_config(data))]).exit_code == 2
    assert not marker.exists()
    _ = yaml  # yaml is what the config is written with
