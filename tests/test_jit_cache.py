"""The JIT cache (issue 17): it hits across processes, stays bounded, survives garbage and concurrent runs.

Kind: property tests on real subprocesses (``vmcdp run`` of Example 1, short horizon) with a
private cache directory through ``VMCDP_CACHE_DIR``. The steps share one cache, in order:
two cold runs at once, then warm runs that must not add or rewrite a single file, then every
numba file of the cache overwritten by garbage, which must still run (compiling in memory), say so
once on stderr and leave a cache that hits again.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from vmcdp_cli.expr.jit_cache import cache_dir, source_key

ROOT = Path(__file__).resolve().parents[1]
# a 0.2 s run cannot come within the shipped 0.05 of the command; the tolerance counts its end as reached (these
# tests are about the cache, and a run that does not reach ends not_reached, exit 1: issue 24)
COMMAND = ["run", str(ROOT / "configs" / "uav.yaml"), "-m", "id-vmc-vi", "--set", "simulation.horizon=0.2",
           "--set", "simulation.target_tol=3.5"]  # fmt: skip


def _env(cache: Path) -> dict:
    env = dict(os.environ)
    env["VMCDP_CACHE_DIR"] = str(cache)
    env.pop("NUMBA_CACHE_DIR", None)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _start(cache: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "vmcdp_cli.cli.app", *COMMAND, "--out", str(out), "--overwrite"],
        env=_env(cache), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )  # fmt: skip


def _finish(proc: subprocess.Popen) -> tuple[int, str]:
    out, err = proc.communicate(timeout=600)
    return proc.returncode, out + err


def _files(cache: Path) -> dict:
    return {str(p.relative_to(cache)): (p.stat().st_size, p.stat().st_mtime_ns) for p in cache.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def warm_cache(tmp_path_factory):
    cache = tmp_path_factory.mktemp("jit") / "cache"
    outs = tmp_path_factory.mktemp("runs")
    procs = [_start(cache, outs / f"concurrent{i}") for i in range(2)]
    results = [_finish(p) for p in procs]
    return cache, outs, results


def test_two_cold_runs_at_once_into_one_cache_both_succeed(warm_cache):
    cache, _, results = warm_cache
    for rc, text in results:
        assert rc == 0, text
    files = _files(cache)
    assert any(name.startswith("kernels/vmcdp_kernels_") for name in files)
    assert any(name.endswith(".nbi") for name in files)  # numba's cache lives in the vmcdp cache dir
    assert not any(name.endswith(".tmp") for name in files)  # atomic writes leave no temporaries


def test_a_warm_run_compiles_nothing_and_adds_no_file(warm_cache):
    cache, outs, _ = warm_cache
    rc, text = _finish(_start(cache, outs / "settle"))  # absorbs a concurrent writer's lost index entry
    assert rc == 0, text
    before = _files(cache)
    for i in range(2):
        rc, text = _finish(_start(cache, outs / f"warm{i}"))
        assert rc == 0, text
        assert _files(cache) == before  # same files, same sizes, not rewritten: every kernel was a cache hit


def test_a_cache_full_of_garbage_still_runs_says_so_once_and_is_rebuilt(warm_cache):
    cache, outs, _ = warm_cache
    # in place: numba files its entries under the kernel module's absolute path, so a copied cache
    # would never be read
    numba_files = [p for p in cache.rglob("*") if p.is_file() and p.suffix in (".nbi", ".nbc")]
    assert any(p.suffix == ".nbi" and "kernels" in str(p) for p in numba_files)  # the generated kernels' too
    for p in numba_files:
        p.write_bytes(b"\x80\x04garbage" * 7)
    rc, text = _finish(_start(cache, outs / "garbage"))
    assert rc == 0, text
    assert text.count("the JIT cache") == 1, text  # one line, though both loading and saving met garbage
    assert "Traceback" not in text
    rc, text = _finish(_start(cache, outs / "rebuilt"))
    assert rc == 0 and "the JIT cache" not in text, text
    assert not any(p.read_bytes().startswith(b"\x80\x04garbage") for p in cache.rglob("*.nbi"))
    before = _files(cache)
    rc, text = _finish(_start(cache, outs / "warm-again"))
    assert rc == 0, text
    assert _files(cache) == before  # the rebuilt cache hits: nothing compiled, nothing rewritten


def test_kernel_files_are_rewritten_when_corrupt(tmp_path, monkeypatch, capsys):
    """A tampered generated kernel file is rewritten and said so in one line (issue 26 item 10)."""
    from vmcdp_cli.expr import jit_cache

    monkeypatch.setattr(jit_cache, "_WARNED", set())

    monkeypatch.setenv("VMCDP_CACHE_DIR", str(tmp_path))
    source = '"""probe"""\nVALUE = 41\n'
    key = source_key(source)
    path = cache_dir() / "kernels" / f"vmcdp_kernels_{key}.py"
    path.parent.mkdir(parents=True)
    path.write_text("VALUE = 'tampered'\n")
    monkeypatch.setattr(jit_cache, "_MODULES", {})
    module = jit_cache.load_kernel_module(source)
    assert module.VALUE == 41
    assert path.read_text() == source
    notice = capsys.readouterr().err.splitlines()
    assert len(notice) == 1 and "did not hold the source its name promises; rewritten" in notice[0], notice
    monkeypatch.setattr(jit_cache, "_MODULES", {})
    jit_cache.load_kernel_module(source)  # now intact: read, not rewritten, nothing said
    assert capsys.readouterr().err == ""


def test_cache_key_covers_source_and_dependencies(tmp_path):
    dep = tmp_path / "dep.py"
    dep.write_text("a = 1\n")
    k1 = source_key("x = 1\n", (str(dep),))
    assert source_key("x = 1\n", (str(dep),)) == k1
    assert source_key("x = 2\n", (str(dep),)) != k1
    dep.write_text("a = 2\n")
    assert source_key("x = 1\n", (str(dep),)) != k1


def test_generated_source_of_an_expression_system_is_the_same_in_every_process(tmp_path):
    """The cache key must not depend on hash randomisation (sympy argument order, dict order)."""
    script = (
        "import yaml\n"
        "from vmcdp_cli.spec.build import build_scenario\n"
        "from vmcdp_cli.spec.load import parse_config\n"
        "from vmcdp_cli.planning.kernels.fastpath import kernel_module_source\n"
        "from vmcdp_cli.expr.jit_cache import source_key\n"
        "from vmcdp_cli.planning.kernels.fastpath import _cost_source\n"
        "sc = build_scenario(parse_config(yaml.safe_load(open('configs/drag_velocity.yaml'))))\n"
        "s = sc.problem.system\n"
        "print(source_key(kernel_module_source(s.kernel_spec().source, _cost_source(sc.problem.cost), s.plan_dims)))\n"
    )
    keys = set()
    for seed in ("1", "2"):
        env = _env(tmp_path / "cache") | {"PYTHONHASHSEED": seed}
        proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, cwd=ROOT,
                              timeout=120)  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        keys.add(proc.stdout.strip())
    assert len(keys) == 1


def test_an_unwritable_cache_directory_still_runs_and_says_so_once(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    rc, text = _finish(_start(blocker / "cache", tmp_path / "out"))
    assert rc == 0, text
    assert text.count("cannot write the cache under") == 1, text
    assert "Traceback" not in text
