"""vmcdp asks OpenBLAS for one thread (its spinning idle workers slowed planning steps 2x), unless the user chose."""

import os
import subprocess
import sys

import pytest

SNIPPET = "import os, vmcdp_cli, numpy; print(os.environ.get('OPENBLAS_NUM_THREADS'), os.environ.get('MKL_NUM_THREADS'))"


@pytest.mark.parametrize(("given", "expected"), [(None, "1 1"), ("3", "3 1")])
def test_one_blas_thread_by_default_and_the_users_choice_otherwise(given, expected):
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    out = subprocess.run([sys.executable, "-c", SNIPPET], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[0].strip() == expected
