"""Config text never reaches generated code, and no expression can hang or crash vmcdp (issue 9 section 3).

Kinds: property tests (token whitelist of generated source; random whitelisted trees validate or
are refused within a time bound, and a validated one evaluates and compiles cleanly) and a
bad-input catalogue (each hostile expression refused at validation, naming field and token).
"""

import io
import subprocess
import sys
import time
import tokenize
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
import yaml

from vmcdp_cli.model.expression_printer import CodegenError, ExpressionPrinter, check_tokens
from vmcdp_cli.spec.load import parse_config
from vmcdp_cli.errors import ConfigError
from vmcdp_cli.expr.expressions import ExpressionError, evaluate, parse
from vmcdp_cli.model.systems.expression import ExpressionSystem

from .conftest import load_yaml

ROOT = Path(__file__).resolve().parents[1]
HOSTILE_NAMES = ["os", "subprocess", "evil", "open_file", "builtins", "globals_", "system"]


def _name_tokens(source: str) -> set[str]:
    return {t.string for t in tokenize.generate_tokens(io.StringIO(source).readline) if t.type == tokenize.NAME}


def test_hostile_names_never_reach_the_generated_source():
    states, params = HOSTILE_NAMES[:3], HOSTILE_NAMES[3:5]
    consts = {HOSTILE_NAMES[5]: 1.5, HOSTILE_NAMES[6]: -0.25}
    drift = ["os + T * subprocess", "subprocess - T * open_file * os * globals_", "evil + system * builtins"]
    gmat = [["T"], ["T * open_file"], ["T * abs(os)"]]
    s = ExpressionSystem.from_expressions(states, ["u"], params, consts, drift, gmat, [-1.0], [1.0], 0.1)
    names = _name_tokens(s.kernel_spec().source)
    assert not names & set(HOSTILE_NAMES)
    # and the printed trees still compute the right thing (compiled against the interpreter)
    ref = ExpressionSystem.from_expressions(
        states, ["u"], params, consts, drift, gmat, [-1.0], [1.0], 0.1, compiled=False
    )
    x, theta = np.random.default_rng(1).normal(size=(7, 3)), np.array([0.3, -0.7])
    np.testing.assert_allclose(s.drift(x, theta), ref.drift(x, theta), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize(
    "code",
    [
        "__import__('os')", "x[0] + open", "np.load(x)", "x[0]; y", "lambda: 1", "'a'", "x[0] if u[0] else 1",
        "x[0] @ u[0]", "exec", "1j * x[0]", "x[0] % 2", "c_1.__class__", "getattr(np, 'sin')",
    ],
)  # fmt: skip
def test_token_check_rejects_anything_outside_the_printer_whitelist(code):
    with pytest.raises(CodegenError):
        check_tokens(code)


def test_token_check_accepts_printer_output():
    check_tokens("np.sqrt(_sq((x[0] + (-0.4))) + aux[3]) * np.arctan2(u[1], zd[0]) + c_12 ** 1.5e-07")


def test_printer_refuses_symbols_without_a_slot_and_unknown_functions():
    x = sp.Symbol("x_0", real=True)
    with pytest.raises(CodegenError, match="no slot"):
        ExpressionPrinter({x: "x[0]"}).expr(x + sp.Symbol("os"))
    with pytest.raises(CodegenError, match="cannot compile"):
        ExpressionPrinter({x: "x[0]"}).expr(sp.gamma(x))


HOSTILE = [
    ("9**9**9**9", "9**9**9"),
    ("10**10**8", "10**10**8"),
    ("2**2**2**2**2**2", "2**2**2**2**2"),
    ("sqrt(-1) * vx", "sqrt(-1)"),
    ("log(-1) + vx", "log(-1)"),
    ("(-8)**(1/3) * vx", "(-8)**(1/3)"),
    ("exp(exp(exp(1000)))", "exp(1000)"),
    ("vx**1e308", "1e308"),
    ("vx * 1e200 * 1e200", "1e200"),
    ("1e999 + vx", "1e999"),
    ("log(0) * vx", "log(0)"),
    ("0**-1 + vx", "0**-1"),
    ("asin(2) * vx", "asin(2)"),
    ("vx / (vy - vy)", "division by zero"),
    ("-" * 20000 + "vx", "longer than"),
    ("(" * 3000 + "vx" + ")" * 3000, "nested"),
]


@pytest.mark.parametrize("text,token", HOSTILE)
def test_hostile_expressions_are_refused_at_validation_naming_field_and_token(text, token):
    data = load_yaml("drag_velocity.yaml")
    data["system"]["drift"][0] = text
    start = time.perf_counter()
    with pytest.raises(ConfigError) as err:
        parse_config(data)
    assert time.perf_counter() - start < 1.0
    message = str(err.value)
    assert "system.drift.0" in message
    assert token in message


def test_hostile_expression_in_a_cost_is_refused_too():
    data = load_yaml("drag_velocity.yaml")
    data["cost"]["state"] = "(vx_d - vx)**2 * sqrt(-2)"
    with pytest.raises(ConfigError) as err:
        parse_config(data)
    assert "cost" in str(err.value) and "sqrt(-2)" in str(err.value)


def test_cli_validate_exits_2_without_a_traceback(tmp_path):
    data = load_yaml("drag_velocity.yaml")
    data["system"]["drift"][1] = "9**9**9**9 * vy"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.run([sys.executable, "-m", "vmcdp_cli.cli.app", "validate", str(path), "--no-preflight"], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)  # fmt: skip
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "system.drift.1" in proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr


def _random_expression(rng, depth: int) -> str:
    leaves = ["vx", "vy", "c", "T", "pi", "2", "9", "0", "-1", "0.5", "1e300", "1e-300", "123456789", "1e308"]
    if depth == 0 or rng.random() < 0.25:
        return str(rng.choice(leaves))
    kind = rng.integers(0, 4)
    if kind == 0:
        op = str(rng.choice(["+", "-", "*", "/", "**", "**", "**"]))
        return f"({_random_expression(rng, depth - 1)}) {op} ({_random_expression(rng, depth - 1)})"
    if kind == 1:  # power towers
        return " ** ".join(_random_expression(rng, 0) for _ in range(int(rng.integers(2, 6))))
    if kind == 2:
        fn = str(rng.choice(["sin", "exp", "log", "sqrt", "abs", "tanh", "asin", "cosh", "sign"]))
        return f"{fn}({_random_expression(rng, depth - 1)})"
    fn = str(rng.choice(["atan2", "min", "max"]))
    return f"{fn}({_random_expression(rng, depth - 1)}, {_random_expression(rng, depth - 1)})"


def test_random_whitelisted_trees_validate_or_are_refused_quickly_and_validated_ones_evaluate_and_print():
    rng = np.random.default_rng(2026)
    syms = {"vx": sp.Symbol("x_0", real=True), "vy": sp.Symbol("x_1", real=True),
            "c": sp.Symbol("theta_0", real=True), "T": sp.Float(0.1)}  # fmt: skip
    slots = {syms["vx"]: "x[0]", syms["vy"]: "x[1]", syms["c"]: "aux[0]"}
    xs = rng.normal(size=(16, 2)) * 3
    accepted = refused = 0
    for _ in range(250):
        text = _random_expression(rng, 4)
        start = time.perf_counter()
        try:
            expr = parse(text, syms)
        except ExpressionError:
            refused += 1
        else:
            accepted += 1
            values = evaluate(expr, {syms["vx"]: xs[:, 0], syms["vy"]: xs[:, 1], syms["c"]: 0.3}, (16,))
            assert values.shape == (16,)
            printer = ExpressionPrinter(slots)
            printer.count([expr])
            check_tokens(printer.expr(expr))
            for line in printer.lines:
                check_tokens(line.split(" = ", 1)[1])
            d = sp.diff(expr, syms["c"])  # derivatives print too (abs -> sign, min -> Heaviside) ...
            if not d.has(sp.nan, sp.zoo, sp.oo, -sp.oo):  # ... or ExpressionSystem refuses them (tested below)
                check_tokens(ExpressionPrinter(slots).expr(d))
        assert time.perf_counter() - start < 1.0, text
    assert accepted > 20 and refused > 20


def test_an_undefined_parameter_derivative_is_a_config_error():
    data = load_yaml("drag_velocity.yaml")
    data["system"]["drift"][0] = "vx + 0**c"
    with pytest.raises(ConfigError) as err:
        parse_config(data)
    assert "drift.0" in str(err.value) and "'c'" in str(err.value)


def test_abs_of_a_parameter_adapts_without_crashing(rng):
    """Issue 19 item 2: d|theta|/dtheta is sign(theta) (real symbols), compiled and interpreted alike."""
    args = (["a"], ["u"], ["k"], {}, ["a - T * abs(k) * a"], [["T"]], [-5.0], [5.0], 0.1)
    fast, ref = ExpressionSystem.from_expressions(*args), ExpressionSystem.from_expressions(*args, compiled=False)
    x = np.array([[0.7]])
    for theta in (np.array([0.4]), np.array([-0.4])):
        jf = fast.control_param_jacobian(x, np.array([0.2]), theta)
        jr = ref.control_param_jacobian(x, np.array([0.2]), theta)
        # u = (z - a + T |k| a) / T, so du/dk = sign(k) a
        np.testing.assert_allclose(jf, [[np.sign(theta[0]) * 0.7]], rtol=1e-12)
        np.testing.assert_allclose(jr, jf, rtol=1e-12)


def test_a_validated_system_that_blows_up_runs_or_fails_cleanly(tmp_path):
    """Finite-escape dynamics on the compiled path: exit 0 or 1 with a sentence, never a traceback."""
    data = load_yaml("drag_velocity.yaml")
    data["system"]["drift"] = ["vx + T * exp(40 * vx) / (vy - 0.3)", "vy + T * vx**9 * 1e250"]
    data["grid"]["nodes"] = 15
    data["simulation"]["horizon"] = 0.5
    data["methods"] = ["id-vmc-vi", "id-vi"]
    path = tmp_path / "wild.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = subprocess.run([sys.executable, "-m", "vmcdp_cli.cli.app", "run", str(path), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)  # fmt: skip
    text = proc.stdout + proc.stderr
    assert proc.returncode in (0, 1), text
    assert "Traceback" not in text
