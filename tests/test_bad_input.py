"""The bad-input catalogue: every case exits 2, names the field or token, prints no traceback and
creates no run directory. Runtime failures exit 1 and keep their rows."""

import copy
import csv
import json

import pytest
import yaml
from typer.testing import CliRunner

from vmcdp_cli.cli.app import app

from .conftest import SMOKE_TARGET_TOL, coarse_uav, load_yaml

runner = CliRunner()


def _uav():
    return coarse_uav(nodes=5, action_nodes=5, horizon=0.3, methods=["id-vmc-vi"], target_tol=SMOKE_TARGET_TOL)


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
    # an expression cost is sign-checked on the grids: a grid of the wrong length must reach the length check
    "expression system, grid.nodes of three axes": (
        lambda: _set(_expr(), "grid.nodes", [3, 3, 3]), "grid.nodes: must be one integer or 2 integers"
    ),
    "expression system, empty grid.nodes": (lambda: _set(_expr(), "grid.nodes", []), "grid.nodes: must be one integer"),
    "expression system, action_grid.nodes of three axes": (
        lambda: _set(_expr(), "action_grid.nodes", [3, 3, 3]), "action_grid.nodes: must be one integer or 2 integers"
    ),
    "expression system, empty action_grid.nodes": (
        lambda: _set(_expr(), "action_grid.nodes", []), "action_grid.nodes: must be one integer or 2 integers"
    ),
    "expression system, action_grid.lower of one entry": (
        lambda: _expr() | {"action_grid": {"nodes": 21, "lower": [0.0]}}, "action_grid.lower: must have 2 entries"
    ),
    # issue 18 item 8: sizes that overflowed a fixed-width estimate
    "2**21 nodes per axis": (lambda: _set(_uav(), "grid.nodes", 2097152), "grid.nodes: must be <= 1000000 per axis"),
    "2**32 nodes per axis": (
        lambda: _set(_uav(), "grid.nodes", [4294967296, 4294967296, 2]), "grid.nodes: must be <= 1000000 per axis"
    ),
    "huge PCP": (lambda: _set(_uav(), "pcp.nodes", 10**30), "pcp.nodes:"),
    "huge sweep limit": (lambda: _set(_uav(), "solver.max_sweeps", 10**30), "solver.max_sweeps:"),
    # issue 18 item 10: unbounded or non-finite numbers
    "infinite horizon": (lambda: _set(_uav(), "simulation.horizon", float("inf")), "simulation.horizon: Input should be a finite"),
    "time step 1e999": (lambda: _uav() | {"simulation": _uav()["simulation"] | {"dt": 1e999}}, "simulation.dt:"),
    "denormal time step": (lambda: _set(_uav(), "simulation.dt", 1e-320), "simulation.horizon: horizon / dt must give"),
    "too many steps": (lambda: _set(_uav(), "simulation.horizon", 1e9), "simulation.horizon: horizon / dt must give"),
    "NaN in a command": (lambda: _set(_uav(), "command.steps.0.value", [2.0, float("nan"), 1.0]), "command.steps.0.value.1:"),
    "infinite PCP range": (lambda: _set(_uav(), "pcp.v_max", float("inf")), "pcp.v_max: Input should be a finite"),
    # issue 18 item 16: pydantic's union labels never reach the user
    "step size of wrong type": (
        lambda: _set(_uav(), "adaptation.step_size", [[1.0, "x"]]),
        "adaptation.step_size: must be a number, a list of numbers or a list of lists of numbers",
    ),
    # issue 19 item 3
    "state bound on a state that does not exist": (
        lambda: _set(
            _expr(), "constraints", {"state_bounds": {"lower": [-1.0], "upper": [1.0], "dims": [5]}}
        ),
        "constraints.state_bounds.dims.0: must index a state component 0..1, got 5",
    ),
    # issue 19 item 5
    "initial estimate outside the adaptation bounds": (
        lambda: _set(_expr(), "adaptation.initial_estimate", [7.0]),
        "adaptation.initial_estimate.0: c = 7 lies outside [adaptation.lower, adaptation.upper] = [0, 5]",
    ),
    "adaptation bounds inverted": (lambda: _set(_expr(), "adaptation.upper", [-1.0]), "adaptation.upper.0: must exceed"),
    # issue 19 item 9: ID-VMC-VI's tolerance against the PCP spacing along the line (3 x 1/40 = 0.075), not the
    # 1.0 grid spacing of this coarse grid (which would accept 0.05)
    "reach_tol above half the PCP spacing": (
        lambda: _set(_uav(), "solver.lookahead.reach_tol", 0.05),
        "solver.lookahead.reach_tol: must be below half the PCP candidate spacing along the VMC line (0.0375",
    ),
    # issue 19 item 10: the pruning bound and the stopping rule assume l >= 0
    "negative state cost": (lambda: _set(_expr(), "cost.state", "vx - vx_d"), "cost.state: the stage cost is negative"),
    "negative control cost": (lambda: _set(_expr(), "cost.control", "fx"), "cost.control: the stage cost is negative"),
}

RAW = {
    "YAML syntax error": ("grid: [1, 2\nsystem: {", "YAML syntax error"),
    "non-mapping top level": ("- 1\n- 2\n", "must be a mapping"),
    "scalar top level": ("42\n", "must be a mapping"),
    "empty file": ("", "file is empty"),
    "huge file": ("# " + "x" * 1_100_000 + "\n", "limited to"),
    "python object tag": ("!!python/object/apply:os.system ['true']\n", "YAML"),
    "duplicate key": ("name: a\nname: b\n", "line 2, column 1: duplicate key 'name'"),
    "duplicate nested key": ("grid: {nodes: 3, nodes: 4}\n", "duplicate key 'nodes'"),
    "3000-deep brackets": ("name: " + "[" * 3000 + "]" * 3000 + "\n", "nesting deeper than 64 levels"),
    "not UTF-8": ("\udcff", "is not UTF-8"),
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
    cfg.write_bytes(text.encode("utf-8", "surrogateescape"))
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
    result = runner.invoke(app, ["validate", str(write_config(data)), "--no-preflight"])
    assert result.exit_code == 2
    for text in ("cost.Q", "simulation.initial_state", "pcp.v_max"):
        assert text in result.output


def test_catalogue_cases_are_distinct_changes_of_valid_configs():
    """Each case fails because of its own change: the configs the cases start from are valid, no two
    cases are the same config, and there are at least 30 kinds (cases, raw files and 3 file tests)."""
    from vmcdp_cli.spec.build import build_scenario
    from vmcdp_cli.spec.load import parse_config

    bases = [_uav(), _expr(), load_yaml("skid_steer.yaml")]
    for base in bases:
        build_scenario(parse_config(base))  # raises ConfigError if a base were already invalid
    dumps = [yaml.safe_dump(make()) for make, _ in CASES.values()]
    assert len(set(dumps)) == len(dumps)
    assert not set(dumps) & {yaml.safe_dump(b) for b in bases}
    assert len(set(dumps)) + len({text for text, _ in RAW.values()}) + 3 >= 30


def test_memory_refusal(write_config, tmp_path, monkeypatch):
    import vmcdp_cli.experiment.estimate as est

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
    assert result.exit_code == 1, result.output  # not reaching is not complete (issue 24)
    assert "ended with status not_reached" in result.output
    with (out / "summary.csv").open() as fh:
        row = next(csv.DictReader(fh))
    assert row["reached"] == "False" and row["steps"] == "20" and row["status"] == "not_reached"


def test_configs_never_execute_code(write_config, tmp_path):
    """A YAML tag that would construct a Python object is refused by safe_load."""
    marker = tmp_path / "pwned"
    cfg = tmp_path / "evil.yaml"
    cfg.write_text(f"!!python/object/apply:os.system ['touch {marker}']\n")
    result = runner.invoke(app, ["validate", str(cfg), "--no-preflight"])
    assert result.exit_code == 2
    assert not marker.exists()
    data = _expr()
    data["system"]["drift"][0] = f"__import__('os').system('touch {marker}')"
    assert runner.invoke(app, ["validate", str(write_config(data)), "--no-preflight"]).exit_code == 2
    assert not marker.exists()
    _ = yaml  # yaml is what the config is written with


# ------------------------------------------- checks follow the methods that run (issue 18 item 7, 19 item 4)
def _skid(**sim):
    data = load_yaml("skid_steer.yaml")
    data["grid"]["nodes"], data["pcp"]["nodes"] = 25, 25
    data["simulation"].update(sim)
    return data


@pytest.mark.parametrize(
    "args, expected",
    [
        (["-m", "id-vmc-vi", "--set", "methods=[id-vi]", "--set", "pcp.v_max=0.5"], "pcp.v_max: must be >= 1"),
        (["-m", "vi", "--set", "simulation.horizon=0.3"], "vi needs the grid to cover the whole state"),
    ],
)
def test_cross_field_checks_follow_dash_m(args, expected, write_config, tmp_path):
    out = tmp_path / "run"
    _check(runner.invoke(app, ["run", str(write_config(_skid())), *args, "--out", str(out)]), expected, out)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".run")]  # no staging or lock left either


def test_vi_node_commands_are_checked_for_run_and_compare(write_config, tmp_path):
    data = _set(_uav(), "command.steps.0.value", [2.1, 2.0, 1.0])  # off-node, but the config's methods skip vi
    cfg = write_config(data)
    assert runner.invoke(app, ["validate", str(cfg), "--no-preflight"]).exit_code == 0
    out = tmp_path / "run"
    _check(runner.invoke(app, ["run", str(cfg), "-m", "vi", "--out", str(out)]), "vi needs every command", out)
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "vi,id-vmc-vi", "--out", str(out)])
    _check(result, "vi needs every command", out)


def test_duplicate_methods_run_once_with_a_warning(write_config, tmp_path):
    out = tmp_path / "run"
    cfg = write_config(_uav() | {"methods": ["id-vmc-vi", "id-vmc-vi"]})
    result = runner.invoke(app, ["run", str(cfg), "-m", "id-vmc-vi", "-m", "id-vmc-vi", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "warning: --method: 'id-vmc-vi' is listed more than once; it runs once" in result.output
    with (out / "summary.csv").open() as fh:
        assert [r["method"] for r in csv.DictReader(fh)] == ["id-vmc-vi"]
    result = runner.invoke(app, ["validate", str(cfg), "--no-preflight"])
    assert "warning: methods: 'id-vmc-vi' is listed more than once" in result.output


# ------------------------------------------------------- files and paths (issue 18 items 9, 12)
def test_character_device_and_directory_are_refused():
    for path, expected in (("/dev/zero", "is not a regular file"), ("/tmp", "is a directory")):
        result = runner.invoke(app, ["validate", path, "--no-preflight"])
        assert result.exit_code == 2 and expected in result.output and "Traceback" not in result.output


@pytest.mark.parametrize("kind", ["under a file", "long name", "dangling symlink", "symlink to a directory"])
def test_unwritable_out_paths_exit_2(kind, write_config, tmp_path):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "real").mkdir()
    (tmp_path / "dangling").symlink_to(tmp_path / "missing" / "target")
    (tmp_path / "link").symlink_to(tmp_path / "real")
    out, expected = {
        "under a file": (tmp_path / "afile" / "sub", "is not a directory"),
        "long name": (tmp_path / ("x" * 300), "at most 200"),
        "dangling symlink": (tmp_path / "dangling", "symbolic link"),
        "symlink to a directory": (tmp_path / "link", "symbolic link"),
    }[kind]
    result = runner.invoke(app, ["run", str(write_config(_uav())), "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert "--out:" in result.output and expected in result.output and "Traceback" not in result.output
    assert not list((tmp_path / "real").iterdir())


def test_overwrite_never_deletes_a_directory_that_is_not_a_vmcdp_result(write_config, tmp_path):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("precious")
    result = runner.invoke(app, ["run", str(write_config(_uav())), "--out", str(out), "--overwrite"])
    assert result.exit_code == 2 and "is not a vmcdp result directory" in result.output
    assert (out / "chapter1.tex").read_text() == "precious"


# -------------------------------------------------------- inputs of plot and compare (issue 18 items 1, 5, 6, 13)
@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """One tiny complete run and a compare of it, shared by the input checks below (read-only)."""
    root = tmp_path_factory.mktemp("inputs")
    cfg = root / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(_uav()))
    run_dir = root / "R"
    assert runner.invoke(app, ["run", str(cfg), "--out", str(run_dir)]).exit_code == 0
    compare_dir = root / "C"
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "id-vmc-vi", "--from", str(run_dir), "--out", str(compare_dir)])
    assert result.exit_code == 0, result.output
    return cfg, run_dir, compare_dir


def _copy(src, dst):
    import shutil

    shutil.copytree(src, dst)
    return dst


def _snapshot(directory):
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir()) if p.is_file()}


def _damage_trajectory_number(d):
    text = (d / "trajectory.csv").read_text()
    (d / "trajectory.csv").write_text(text[: len(text) - 25])  # cut inside a number of the last row


def _two_writers(d):
    text = (d / "trajectory.csv").read_text()
    (d / "trajectory.csv").write_text(text + "id-vmc-vi,9,0.9,1.0\n")  # a row of another width under one header


def _set_cell(path, column, value, row=0):
    """Write ``value`` into ``column`` of data row ``row`` (0 = the line after the header) of a CSV."""
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    rows[row + 1][rows[0].index(column)] = value
    with path.open("w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)


PLOT_INPUTS = {
    "empty trajectory.csv": (lambda d: (d / "trajectory.csv").write_text(""), "trajectory.csv: file is empty"),
    "trajectory.csv of another width": (_two_writers, "line 5 has 4 fields but the header has"),
    "trajectory.csv without columns": (lambda d: (d / "trajectory.csv").write_text("a,b\n1,2\n"), "lacks the column"),
    "bad YAML in config.yaml": (lambda d: (d / "config.yaml").write_text("a: [\n"), "config.yaml: YAML syntax error"),
    "invalid config.yaml": (lambda d: (d / "config.yaml").write_text("name: x\n"), "config.yaml: system: Field required"),
    "plots is a file": (lambda d: (d / "plots").write_text(""), "plots: exists and is not a directory"),
    # issue 18 item 13: a cell that is not a number, in a column plot reads or draws
    "text in the step column": (
        lambda d: _set_cell(d / "trajectory.csv", "step", "abc", 1), "trajectory.csv: column step: line 3 holds 'abc'"
    ),
    "text in a drawn state column": (
        lambda d: _set_cell(d / "trajectory.csv", "x1", "abc", 2), "trajectory.csv: column x1: line 4 holds 'abc'"
    ),
    "config.yaml of another system": (
        lambda d: (d / "config.yaml").write_text(yaml.safe_dump(_set(load_yaml("skid_steer.yaml"), "grid.nodes", 5))),
        "the two files come from different runs",
    ),
}


@pytest.mark.parametrize("name", sorted(PLOT_INPUTS))
def test_plot_checks_its_inputs(name, finished_run, tmp_path):
    damage, expected = PLOT_INPUTS[name]
    d = _copy(finished_run[1], tmp_path / "R")
    damage(d)
    result = runner.invoke(app, ["plot", str(d)])
    assert result.exit_code == 2, result.output
    assert expected in result.output and "Traceback" not in result.output
    assert name == "plots is a file" or not (d / "plots").exists()  # refused before any figure is drawn


@pytest.mark.parametrize(
    "damage, expected",
    [
        (lambda t: t.write_text(""), "table.csv: file is empty"),
        (lambda t: _set_cell(t, "value", "abc"), "table.csv: column value: line 2 holds 'abc', not a number"),
    ],
    ids=["empty", "text in value"],
)
def test_plot_checks_the_table_of_a_compare_directory(damage, expected, finished_run, tmp_path):
    d = _copy(finished_run[2], tmp_path / "C")
    damage(d / "table.csv")
    result = runner.invoke(app, ["plot", str(d)])
    assert result.exit_code == 2 and expected in result.output, result.output
    assert "Traceback" not in result.output and not (d / "plots").exists()


@pytest.mark.parametrize("cut", ["inside a number", "inside a method name"])
def test_plot_drops_a_cut_off_last_line_with_a_warning(cut, finished_run, tmp_path):
    d = _copy(finished_run[1], tmp_path / "R")
    if cut == "inside a number":
        _damage_trajectory_number(d)
    else:
        with (d / "trajectory.csv").open("a") as fh:
            fh.write("id-")
    result = runner.invoke(app, ["plot", str(d)])
    assert result.exit_code == 0, result.output
    assert "warning:" in result.output and "last line is incomplete" in result.output
    assert (d / "plots" / "fig1_states.png").stat().st_size > 2000


def test_compare_into_its_own_source_is_refused_and_the_source_kept(finished_run):
    cfg, run_dir, _ = finished_run
    before = _snapshot(run_dir)
    args = ["compare", str(cfg), "--methods", "id-vmc-vi", "--from", str(run_dir), "--out", str(run_dir), "--overwrite"]
    result = runner.invoke(app, args)
    assert result.exit_code == 2 and "overlaps the --from directory" in result.output
    assert _snapshot(run_dir) == before


def test_compare_with_a_missing_source_leaves_the_old_output_untouched(finished_run, tmp_path):
    cfg, _, compare_dir = finished_run
    before = _snapshot(compare_dir)
    args = ["compare", str(cfg), "--methods", "id-vmc-vi", "--from", str(tmp_path / "nope"), "--out", str(compare_dir),
            "--overwrite"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 2 and "is not a directory" in result.output
    assert _snapshot(compare_dir) == before


SOURCE_CELLS = {  # issue 18 item 13: a --from file with text where a number belongs
    "text in summary.csv": ("summary.csv", "plan_s_mean", "abc", "summary.csv: column plan_s_mean: line 2 holds 'abc'"),
    "no steps in summary.csv": ("summary.csv", "steps", "", "summary.csv: column steps: line 2 has no value"),
    "text in trajectory.csv": ("trajectory.csv", "step", "abc", "trajectory.csv: column step: line 3 holds 'abc'"),
    "text in a state of trajectory.csv": ("trajectory.csv", "x2", "1.0.0", "trajectory.csv: column x2: line 3"),
}


@pytest.mark.parametrize(
    "name", ["empty summary.csv", "summary.csv with a header only", "trajectory short of rows", *SOURCE_CELLS]
)
def test_compare_checks_each_source_file(name, finished_run, tmp_path):
    cfg, run_dir, _ = finished_run
    d = _copy(run_dir, tmp_path / "R")
    if name in SOURCE_CELLS:
        file, column, value, expected = SOURCE_CELLS[name]
        _set_cell(d / file, column, value, row=1 if file == "trajectory.csv" else 0)
    elif name == "empty summary.csv":
        (d / "summary.csv").write_text("")
        expected = "summary.csv: file is empty"
    elif name == "summary.csv with a header only":
        (d / "summary.csv").write_text((d / "summary.csv").read_text().splitlines()[0] + "\n")
        expected = "summary.csv: has no rows"
    else:
        lines = (d / "trajectory.csv").read_text().splitlines(keepends=True)
        (d / "trajectory.csv").write_text("".join(lines[:-1]))
        expected = "holds 2 rows of id-vmc-vi but summary.csv says 3"
    out = tmp_path / "C"
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "id-vmc-vi", "--from", str(d), "--out", str(out)])
    _check(result, expected, out)


def _manifest_status(d, status):
    manifest = json.loads((d / "manifest.json").read_text())
    manifest["status"] = status
    (d / "manifest.json").write_text(json.dumps(manifest))


# issue 26 item 9: what compare --from and plot both refuse (one check, inputs.require_finite and
# outdir.check_result_manifest); compare --from reads complete runs only, plot draws failed ones too
READ_INPUTS = {
    "NaN state": (lambda d: _set_cell(d / "trajectory.csv", "x1", "nan", 1), "column x1: line 3 holds nan, not a finite"),
    "infinite state": (lambda d: _set_cell(d / "trajectory.csv", "x0", "inf", 0), "column x0: line 2 holds inf"),
    "garbage manifest": (lambda d: (d / "manifest.json").write_text("{garbage"), "manifest.json is not a vmcdp manifest"),
    "manifest of another program": (
        lambda d: (d / "manifest.json").write_text('{"name": "my web app"}'), "manifest.json is not a vmcdp manifest"
    ),
    "running manifest": (lambda d: _manifest_status(d, "running"), "its manifest was still running or was killed"),
}
COMPARE_ONLY = {
    "infinite performance index": (
        lambda d: _set_cell(d / "summary.csv", "performance_index", "inf"), "column performance_index: line 2 holds inf"
    ),
    "missing manifest": (lambda d: (d / "manifest.json").unlink(), "holds no manifest.json"),
    "failed manifest": (lambda d: _manifest_status(d, "failed"), "its manifest says status 'failed'"),
    "interrupted manifest": (lambda d: _manifest_status(d, "interrupted"), "its manifest says status 'interrupted'"),
}


@pytest.mark.parametrize("name", sorted(READ_INPUTS) + sorted(COMPARE_ONLY))
def test_compare_from_refuses_non_finite_values_and_runs_not_complete(name, finished_run, tmp_path):
    cfg, run_dir, _ = finished_run
    damage, expected = {**READ_INPUTS, **COMPARE_ONLY}[name]
    d = _copy(run_dir, tmp_path / "R")
    damage(d)
    out = tmp_path / "C"
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "id-vmc-vi", "--from", str(d), "--out", str(out)])
    _check(result, expected, out)


@pytest.mark.parametrize("name", sorted(READ_INPUTS))
def test_plot_refuses_what_compare_from_refuses(name, finished_run, tmp_path):
    damage, expected = READ_INPUTS[name]
    d = _copy(finished_run[1], tmp_path / "R")
    damage(d)
    result = runner.invoke(app, ["plot", str(d)])
    assert result.exit_code == 2 and expected in result.output and "Traceback" not in result.output, result.output
    assert not (d / "plots").exists()


@pytest.mark.parametrize("which", ["run", "compare"])
def test_run_and_compare_write_what_plot_needs_so_plot_builds_nothing(which, finished_run, tmp_path, monkeypatch):
    """Issue 25: the manifest holds the problem's facts; plot draws from them with every builder made to raise."""
    import vmcdp_cli.spec.build

    d = _copy(finished_run[1 if which == "run" else 2], tmp_path / "D")
    assert set(json.loads((d / "manifest.json").read_text())["problem"]) >= {"state_names", "plan_dims", "kind"}

    def refuse(*args, **kwargs):
        raise AssertionError("plot built a scenario")

    import vmcdp_cli.spec.checks
    import vmcdp_cli.spec.load

    for module, names in ((vmcdp_cli.spec.build, ("build_scenario", "build_system", "make_system")),
                          (vmcdp_cli.spec.load, ("parse_config", "load_config", "check_and_build", "load_scenario")),
                          (vmcdp_cli.spec.checks, ("check_consistency",))):
        for name in names:
            monkeypatch.setattr(module, name, refuse)
    result = runner.invoke(app, ["plot", str(d)])
    assert result.exit_code == 0, result.output
    assert "warning" not in result.output and (d / "plots" / "fig1_states.png").stat().st_size > 2000


def test_plot_draws_a_failed_run(finished_run, tmp_path):
    d = _copy(finished_run[1], tmp_path / "R")
    _manifest_status(d, "failed")
    result = runner.invoke(app, ["plot", str(d)])
    assert result.exit_code == 0, result.output


def test_compare_refuses_a_run_of_another_config_unless_allowed(finished_run, tmp_path):
    cfg, run_dir, _ = finished_run
    out = tmp_path / "C"
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump(_set(_uav(), "pcp.nodes", 81)))
    args = ["compare", str(other), "--methods", "id-vmc-vi", "--from", str(run_dir), "--out", str(out)]
    result = runner.invoke(app, args)
    _check(result, "was run with a different config: pcp.nodes (81 here, 41 there)", out)
    result = runner.invoke(app, [*args, "--allow-mismatch"])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config_mismatches"]["id-vmc-vi"] == ["pcp.nodes (81 here, 41 there)"]
    skid = tmp_path / "skid.yaml"
    skid.write_text(yaml.safe_dump(_set(load_yaml("skid_steer.yaml"), "grid.nodes", 25)))
    out2 = tmp_path / "C2"
    result = runner.invoke(app, ["compare", str(skid), "--methods", "id-vmc-vi", "--from", str(run_dir), "--out", str(out2)])
    _check(result, "was run with a different config", out2)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("", "paper_tables.yaml: file is empty"),
        ("table1:\n  title: t\n", "paper_tables.yaml: table1.methods: Field required"),
        ("- 1\n", "must be a mapping of table names"),
        ("table1:\n  title: t\n  methods:\n    vi: {search_space: s, cpu_time_per_step: 1, memory: lots, "
         "performance_index: 1}\n", "table1.methods.vi.memory: cannot read 'lots'"),
    ],
)
def test_compare_checks_paper_tables(text, expected, finished_run, tmp_path):
    _, run_dir, _ = finished_run
    (tmp_path / "paper_tables.yaml").write_text(text)
    cfg = tmp_path / "uav.yaml"
    cfg.write_text(yaml.safe_dump(_uav() | {"paper_reference": "table1"}))
    out = tmp_path / "C"
    result = runner.invoke(app, ["compare", str(cfg), "--methods", "id-vmc-vi", "--out", str(out)])
    _check(result, expected, out)


def test_bench_with_nothing_to_time_exits_2(tmp_path):
    from .conftest import CONFIGS

    out = tmp_path / "bench"
    result = runner.invoke(app, ["bench", str(CONFIGS / "skid_steer.yaml"), "-m", "id-vmc-vi", "--set", "grid.nodes=25",
                                 "--set", "pcp.nodes=25", "--set", "simulation.initial_state=[9.95,9.95,0.0]",
                                 "--steps", "5", "--repeat", "1", "--out", str(out)])  # fmt: skip
    _check(result, "simulation.stop_at_target: id-vmc-vi reached the target after its first step", out)


def test_memory_estimates_are_exact_integers(write_config, tmp_path):
    """A million x a million x 2 ID-VI nodes: the estimate exceeds int64 and must not wrap (issue 18 item 8)."""
    from vmcdp_cli.spec.build import build_scenario
    from vmcdp_cli.spec.load import parse_config
    from vmcdp_cli.experiment.estimate import estimate_method

    data = _set(_uav(), "grid.nodes", [1_000_000, 1_000_000, 2])
    scenario = build_scenario(parse_config(data, methods=["id-vi"]))
    e = estimate_method(scenario, "id-vi")
    assert isinstance(e["peak_bytes"], int) and e["search_space_nodes"] == 2 * 10**12
    assert e["peak_bytes"] > 2 * 10**12 * 8  # at least one float per node, no wrap-around
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", str(write_config(data)), "-m", "id-vi", "--out", str(out)])
    _check(result, "is available", out)


def test_pcp_reach_tol_uses_the_tangent_reference_line(write_config, tmp_path):
    """Skid steer: the line from the tangent point (~(6.97, 0)) to (10, 10) is ~10.45 long; 25 PCP nodes on [0, 1]
    space candidates ~0.435 apart, so reach_tol 0.3 is refused for id-vmc-vi alone, 0.2 accepted."""
    data = _set(load_yaml("skid_steer.yaml"), "pcp.nodes", 25)
    out = tmp_path / "run"
    cfg = write_config(_set(data, "solver.lookahead.reach_tol", 0.3))
    result = runner.invoke(app, ["validate", str(cfg), "-m", "id-vmc-vi", "--no-preflight"])
    assert result.exit_code == 2 and "half the PCP candidate spacing along the VMC line (0.2177" in result.output
    cfg = write_config(_set(data, "solver.lookahead.reach_tol", 0.2))
    assert runner.invoke(app, ["validate", str(cfg), "-m", "id-vmc-vi", "--no-preflight"]).exit_code == 0
    assert not out.exists()


def test_compare_accepts_the_overrides_a_source_run_names(finished_run, tmp_path):
    """A VI run shortened with --set simulation.horizon=... is the intended --from source (README, Table 1); the
    fields its own --set named may differ, nothing else."""
    cfg, _, _ = finished_run
    short = tmp_path / "short"
    result = runner.invoke(app, ["run", str(cfg), "--set", "simulation.horizon=0.2", "--out", str(short)])
    assert result.exit_code == 0, result.output
    out = tmp_path / "C"
    args = ["compare", str(cfg), "--methods", "id-vmc-vi", "--from", str(short), "--out", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "2 steps run (0.2 s horizon)" in (out / "table.md").read_text()
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump(_set(_set(_uav(), "pcp.nodes", 81), "simulation.horizon", 0.3)))
    out2 = tmp_path / "C2"
    result = runner.invoke(app, ["compare", str(other), "--methods", "id-vmc-vi", "--from", str(short), "--out", str(out2)])
    _check(result, "was run with a different config: pcp.nodes (81 here, 41 there)", out2)


# ----------------------------------------- sweep values and sweep files read like configs (issue 18 items 11, 16)
DEEP = "[" * 3000 + "]" * 3000


def _sweep_file(tmp_path, body):
    path = tmp_path / "study.yaml"
    path.write_bytes(body.encode("utf-8", "surrogateescape"))
    return path


SWEEP_CASES = {
    # name: (extra arguments given a base config and tmp_path, expected text in the message)
    "3000-deep --grid value": (
        lambda cfg, tmp: [str(cfg), "--grid", f"adaptation.step_size={DEEP}"],
        "--grid: adaptation.step_size: '[[[[",
    ),
    "3000-deep --random argument": (
        lambda cfg, tmp: [str(cfg), "--random", f"adaptation.initial_estimate=uniform({DEEP}, 2)", "--samples", "2"],
        "nesting deeper than 64 levels",
    ),
    "duplicate key in a --grid value": (
        lambda cfg, tmp: [str(cfg), "--grid", "adaptation.step_size=[{a: 1, a: 2}]"],
        "--grid: adaptation.step_size: '[{a: 1, a: 2}]' is not valid YAML (YAML error at line 1, column 9: "
        "duplicate key 'a')",
    ),
    "3000-deep sweep file": (
        lambda cfg, tmp: ["--sweep", str(_sweep_file(tmp, f"config: {cfg}\ngrid: {{simulation.horizon: {DEEP}}}\n"))],
        "study.yaml: YAML error at line 2, column 90: nesting deeper than 64 levels",
    ),
    "duplicate key in a sweep file": (
        lambda cfg, tmp: ["--sweep", str(_sweep_file(
            tmp, f"config: {cfg}\ngrid: {{simulation.horizon: [0.2]}}\ngrid: {{simulation.horizon: [0.3]}}\n"))],
        "study.yaml: YAML error at line 3, column 1: duplicate key 'grid'",
    ),  # fmt: skip
    "duplicate nested key in a sweep file": (
        lambda cfg, tmp: ["--sweep", str(_sweep_file(
            tmp, f"config: {cfg}\ngrid: {{simulation.horizon: [0.2], simulation.horizon: [0.3]}}\n"))],
        "duplicate key 'simulation.horizon'",
    ),  # fmt: skip
    "huge sweep file": (
        lambda cfg, tmp: ["--sweep", str(_sweep_file(tmp, "# " + "x" * 1_100_000 + "\n"))],
        "study.yaml: file is 1100003 bytes; files read here are limited to 1000000",
    ),
    "empty sweep file": (lambda cfg, tmp: ["--sweep", str(_sweep_file(tmp, ""))], "study.yaml: file is empty"),
    "sweep file not UTF-8": (lambda cfg, tmp: ["--sweep", str(_sweep_file(tmp, "\udcff"))], "study.yaml: is not UTF-8"),
    "sweep file is a directory": (lambda cfg, tmp: ["--sweep", str(tmp)], "is a directory, not a file"),
    "sweep file is a character device": (lambda cfg, tmp: ["--sweep", "/dev/zero"], "/dev/zero: is not a regular file"),
    "missing sweep file": (lambda cfg, tmp: ["--sweep", str(tmp / "nope.yaml")], "nope.yaml: no such sweep file"),
}


@pytest.mark.parametrize("name", sorted(SWEEP_CASES))
def test_bad_sweep_input(name, write_config, tmp_path):
    make, expected = SWEEP_CASES[name]
    cfg = write_config(_uav())
    out = tmp_path / "sweep"
    result = runner.invoke(app, ["sweep", *make(cfg, tmp_path), "--out", str(out), "--workers", "1"])
    _check(result, expected, out)
