"""A warm JIT cache never runs stale code: editing a callee changes what its callers compute (issue 31).

Kind: property test on real subprocesses. The package is copied into a temporary directory and
imported from there (``PYTHONPATH``) with a private ``VMCDP_CACHE_DIR``. A run warms the cache;
then ``saturation.scale_into_box`` is edited in the copy (its ``min(s, ...)`` dropped, the bug an
auditor planted) and the copy runs again on the warm cache. Two callers are probed, both in files
that did not change: a built-in system's cached kernel (``uav._uav_scale``) and a generated kernel
module that imports ``scale_into_box`` without naming ``saturation.py`` as a dependency. Each must
give what a cold cache gives for the edited package, and that must differ from the original result.
numba alone keys a cached function by its own file only, so both callers would keep the old body.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = '''
import json

import numpy as np
import vmcdp_cli
from vmcdp_cli.expr.jit_cache import load_kernel_module
from vmcdp_cli.model.systems.uav import _uav_scale

GENERATED = """
import numpy as np
from numba import njit

from vmcdp_cli.model.saturation import scale_into_box


@njit(cache=True)
def probe(u, hi):
    scale_into_box(u, -hi, hi, np.zeros(3))
"""

u = np.array([10.0, 2.0, 0.0])  # two components out of the box, the first one the tighter
_uav_scale(u, np.array([0.1, 0.8, 0.8, 0.8]))
v = np.array([10.0, 2.0, 0.0])
load_kernel_module(GENERATED).probe(v, np.array([0.8, 0.8, 0.8]))
print(vmcdp_cli.__file__)
print(json.dumps(u.tolist()))
print(json.dumps(v.tolist()))
'''


def _run(package_root: Path, cache: Path) -> tuple[str, list, list]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(package_root)
    env["VMCDP_CACHE_DIR"] = str(cache)
    env.pop("NUMBA_CACHE_DIR", None)
    proc = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                          cwd=package_root, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    origin, built_in, generated = proc.stdout.strip().splitlines()[-3:]
    return origin, json.loads(built_in), json.loads(generated)


def test_editing_a_callee_changes_the_result_of_a_warm_run(tmp_path):
    copy = tmp_path / "src"
    shutil.copytree(ROOT / "vmcdp_cli", copy / "vmcdp_cli", ignore=shutil.ignore_patterns("__pycache__"))
    warm = tmp_path / "warm-cache"

    origin, before_built_in, before_generated = _run(copy, warm)
    assert Path(origin).resolve().is_relative_to(copy.resolve())  # the copy ran, not the installed package
    # the untouched law: s = min(1, 0.8 / 10, 0.8 / 2) = 0.08 scales both components
    assert before_built_in == before_generated
    assert abs(before_built_in[0] - 0.8) < 1e-12 and abs(before_built_in[1] - 0.16) < 1e-12

    saturation = copy / "vmcdp_cli" / "model" / "saturation.py"
    text = saturation.read_text()
    edited = text.replace("s = min(s, (hi[j] - c[j]) / d)", "s = (hi[j] - c[j]) / d")
    edited = edited.replace("s = min(s, (lo[j] - c[j]) / d)", "s = (lo[j] - c[j]) / d")
    assert edited.count("min(s,") == 0 and edited != text
    saturation.write_text(edited)

    _, warm_built_in, warm_generated = _run(copy, warm)
    _, cold_built_in, cold_generated = _run(copy, tmp_path / "cold-cache")
    assert cold_built_in == cold_generated != before_built_in  # the edit matters: s is the last ratio, 0.4
    assert warm_built_in == cold_built_in  # a built-in system's kernel picked up its edited callee
    assert warm_generated == cold_generated  # so did a generated module that did not list it


def test_the_keyed_directory_holds_vmcdp_functions_only(tmp_path):
    """vmcdp's cached functions are filed under the kernel-sources key; another library's keep numba's place."""
    import importlib.util

    from vmcdp_cli.expr.jit_cache import kernel_sources_key
    from vmcdp_cli.model.saturation import scale_into_box
    from vmcdp_cli.model.systems.uav import _uav_id_step

    key = kernel_sources_key()
    for dispatcher in (scale_into_box, _uav_id_step):
        assert key in Path(dispatcher._cache._cache_path).parts, dispatcher
    other = tmp_path / "someone_elses_kernels.py"
    other.write_text("from numba import njit\n\n\n@njit(cache=True)\ndef add_one(a):\n    return a + 1\n")
    spec = importlib.util.spec_from_file_location("someone_elses_kernels", other)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert key not in Path(module.add_one._cache._cache_path).parts
    assert module.add_one(1) == 2
