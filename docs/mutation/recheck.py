"""Re-run the mutants of one module that mutmut did not settle (signal exits, "not checked") by hand.

mutmut counts a mutant as killed only when its tests fail (exit 1); on the shared machine some forked
mutmut workers ended with SIGTERM (-15, "suspicious") and a stopped run leaves "not checked" mutants.
This runs each such mutant's tests (the ones mutmut's stats run mapped to its function, from
``mutants/mutmut-stats.json``) in a fresh pytest process inside ``mutants/`` with ``MUTANT_UNDER_TEST``
set, and prints one tab-separated line per mutant: name, mutmut's exit code, pytest's exit code
(1 = killed, 0 = survived; anything else is neither) and pytest's last line.

Usage, from the repository root after ``mutmut run``::

    nice -n 15 python docs/mutation/recheck.py saturation [TIMEOUT_S] > docs/mutation/saturation.recheck.txt
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

SETTLED = (0, 1, 3, 5, 33)  # survived, killed, killed (internal error), no tests (twice)


def main(module: str, timeout_s: float = 900.0) -> None:
    meta = json.loads(Path(f"mutants/vmcdp_cli/{module.replace('.', '/')}.py.meta").read_text())
    tests_by_function = json.loads(Path("mutants/mutmut-stats.json").read_text())["tests_by_mangled_function_name"]
    for name, code in sorted(meta["exit_code_by_key"].items()):
        if code in SETTLED:
            continue
        tests = sorted(tests_by_function.get(name.partition("__mutmut_")[0], ()))
        command = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-p", "no:warnings", *tests]
        try:
            proc = subprocess.run(command, cwd="mutants", env=dict(os.environ, MUTANT_UNDER_TEST=name),
                                  capture_output=True, text=True, timeout=timeout_s)  # fmt: skip
            result, last = str(proc.returncode), (proc.stdout.strip().splitlines() or [""])[-1]
        except subprocess.TimeoutExpired:
            result, last = "timeout", f"no result within {timeout_s:.0f} s"
        print(f"{name}\tmutmut={code}\trecheck={result}\t{last}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], *(float(a) for a in sys.argv[2:3]))
