"""Compile an exported controller and call it from Python through :mod:`ctypes`.

* :func:`find_c_compiler`: ``$CC``, else ``cc``, ``gcc`` or ``clang`` on the ``PATH``; a missing
  compiler raises :class:`CompilerNotFoundError`, whose message says what to install.
* :func:`build_library`: the exported files -> a shared library (``-std=c99 -Wall -Wextra -Werror
  -pedantic``, so a warning is an error, as in the tests).
* :class:`CController`: the C state (a ctypes mirror of ``vmcdp_state``, laid out from the same
  field list as the header, its size checked against ``vmcdp_state_size()``) and the calls.
* :class:`CPlanner`: a :class:`~vmcdp_cli.planning.base.Planner` planning through the C step, so
  :func:`vmcdp_cli.experiment.simulate.simulate` closes the loop through the exported code.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from vmcdp_cli.errors import ConfigError, SimulationError
from vmcdp_cli.planning.base import PlanInfo, Planner
from vmcdp_cli.export.writer import FALLBACK_LABELS, REJECTIONS, controller_sources, macro_values, state_layout

#: Flags of every build: strict C99; a warning is an error.
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
#: Flags of the sanitizer build the tests run once.
SANITIZE_FLAGS = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-g", "-O1")


class CompilerNotFoundError(ConfigError):
    """No C compiler on this machine (CLI exit 2); the message says what to install."""


def find_c_compiler() -> str:
    """Path of the C compiler: ``$CC`` if set, else the first of ``cc``, ``gcc``, ``clang`` on the PATH.

    Raises
    ------
    CompilerNotFoundError
        None found.
    """
    given = os.environ.get("CC")
    if given:
        found = shutil.which(given)
        if found:
            return found
        raise CompilerNotFoundError.single("CC", f"the C compiler {given!r} named by $CC was not found on the PATH")
    for name in ("cc", "gcc", "clang"):
        found = shutil.which(name)
        if found:
            return found
    raise CompilerNotFoundError.single(
        "", "no C compiler found (looked for $CC, cc, gcc and clang on the PATH): install one, e.g. "
        "`apt-get install gcc` (Debian/Ubuntu), `dnf install gcc` (Fedora), `xcode-select --install` (macOS), "
        "or set CC to its path"
    )  # fmt: skip


def compile_sources(directory: Path, output: Path, sources: list[str], flags=(), shared: bool = True) -> Path:
    """Run the compiler on ``sources`` in ``directory``; raises :class:`SimulationError` with its messages on failure."""
    cc = find_c_compiler()
    cmd = [cc, *STRICT_FLAGS, "-O2", *flags]
    if shared:
        cmd += ["-fPIC", "-shared"]
    cmd += ["-o", str(output), *sources, "-lm"]
    proc = subprocess.run(cmd, cwd=directory, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SimulationError(f"compiling the exported controller failed ({' '.join(cmd)}):\n{proc.stderr.strip()}")
    return output


def build_library(scenario, method: str = "id-vmc-vi", directory: str | Path | None = None) -> "CController":
    """Export ``scenario`` into ``directory`` (a new temporary one by default), compile and load it."""
    out = Path(tempfile.mkdtemp(prefix="vmcdp_c_")) if directory is None else Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    files = controller_sources(scenario, method)
    for name, text in files.items():
        (out / name).write_text(text, encoding="utf-8")
    lib = compile_sources(out, out / "libvmcdp_controller.so", ["vmcdp_controller.c"])
    return CController(scenario, lib, method)


def _state_struct(scenario, method: str) -> type[ctypes.Structure]:
    values = macro_values(scenario, method)
    fields = []
    for ctype, name, dims in state_layout(scenario, method):
        t = {"double": ctypes.c_double, "int": ctypes.c_int, "char": ctypes.c_byte}[ctype]
        for d in reversed(dims):
            t = t * values[d]
        fields.append((name, t))
    return type("vmcdp_state", (ctypes.Structure,), {"_fields_": fields})


class CController:
    """A loaded exported controller with one caller-owned state.

    Parameters
    ----------
    scenario : Scenario
        The scenario it was exported from (sizes, constraint names).
    library : path
        The compiled shared library.
    """

    def __init__(self, scenario, library: str | Path, method: str = "id-vmc-vi"):
        system = scenario.problem.system
        self.method = method
        self.n, self.m, self.p, self.k = system.n, system.m, system.p, len(system.plan_dims)
        self.names = [c.name for c in scenario.problem.constraints.items]
        self.v_nodes = scenario.problem.pcp_values()
        self.path = Path(library)
        self.lib = ctypes.CDLL(str(self.path))
        self.State = _state_struct(scenario, method)
        dp = ctypes.POINTER(ctypes.c_double)
        sp_ = ctypes.POINTER(self.State)
        self.lib.vmcdp_state_size.restype = ctypes.c_ulong
        if self.lib.vmcdp_state_size() != ctypes.sizeof(self.State):
            raise SimulationError("the ctypes mirror of vmcdp_state does not match the compiled layout")
        self.lib.vmcdp_init.argtypes = [sp_]
        self.lib.vmcdp_reset.argtypes = [sp_]
        self.lib.vmcdp_step.argtypes = [sp_, dp, dp, dp]
        self.lib.vmcdp_step.restype = ctypes.c_int
        self.lib.vmcdp_pcp_of.argtypes = [sp_]
        self.lib.vmcdp_pcp_of.restype = ctypes.c_double
        self.adaptive = hasattr(self.lib, "vmcdp_observe")
        if self.adaptive:
            self.lib.vmcdp_observe.argtypes = [sp_, dp, dp, dp]
            self.lib.vmcdp_observe.restype = ctypes.c_int
        self.state = self.State()
        self.lib.vmcdp_init(ctypes.byref(self.state))
        self._u = np.zeros(self.m)

    @staticmethod
    def _ptr(a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    @property
    def theta(self) -> np.ndarray:
        return np.array(self.state.theta[: self.p], dtype=float)

    def set_theta(self, theta) -> None:
        for i, v in enumerate(np.asarray(theta, dtype=float)):
            self.state.theta[i] = float(v)

    def reset(self) -> None:
        self.lib.vmcdp_reset(ctypes.byref(self.state))

    def step(self, x, command) -> tuple[np.ndarray, int]:
        """``(u (m,), status)`` of one ``vmcdp_step``."""
        x = np.ascontiguousarray(x, dtype=float)
        command = np.ascontiguousarray(command, dtype=float)
        u = np.zeros(self.m)
        status = self.lib.vmcdp_step(ctypes.byref(self.state), self._ptr(x), self._ptr(command), self._ptr(u))
        return u, int(status)

    def observe(self, x, u, x_next) -> str:
        """One ``vmcdp_observe`` (eq. 40); returns why it was refused, or ``""``."""
        if not self.adaptive:
            return ""
        args = [np.ascontiguousarray(a, dtype=float) for a in (x, u, x_next)]
        code = self.lib.vmcdp_observe(ctypes.byref(self.state), *[self._ptr(a) for a in args])
        return REJECTIONS.get(int(code), "")

    def info(self, status: int, command) -> PlanInfo:
        """The :class:`PlanInfo` of the last step, as the Python planner reports it."""
        s = self.state
        reference = np.array(s.reference[: self.k], dtype=float) if self.method == "id-vmc-vi" else None
        if status == 2:
            return PlanInfo(0, True, 1, np.asarray(command, float).copy(), pcp=1.0, degenerate=True, reference=reference)
        target = np.array(s.target[: self.k], dtype=float)
        if status == 1:
            return PlanInfo(int(s.sweeps), bool(s.converged), 1, target, feasible=False, reference=reference,
                            extra={"fallback": FALLBACK_LABELS[int(s.fallback)], "progress": float(s.progress)})  # fmt: skip
        pcp = float(self.v_nodes[int(s.best)]) if self.method == "id-vmc-vi" else float("nan")
        return PlanInfo(int(s.sweeps), bool(s.converged), int(s.lookahead_steps), target, pcp=pcp, reference=reference)

    def crossed(self) -> list[str]:
        return [name for i, name in enumerate(self.names) if self.state.crossed[i]]


class CPlanner(Planner):
    """ID-VMC-VI or ID-VI planning through the exported C controller (``--backend c``).

    The estimate ``theta_hat`` the closed loop passes in is copied into the C state before each
    step, so the loop's own eq. 40 updates (Python) drive the C planner exactly as they drive the
    compiled Python one.
    """

    path = "c"

    def __init__(self, problem, controller: CController):
        super().__init__(problem)
        self.controller = controller
        self.name = controller.method
        self._table_bytes = ctypes.sizeof(controller.State)

    @classmethod
    def from_scenario(cls, scenario, directory=None, method: str = "id-vmc-vi") -> "CPlanner":
        return cls(scenario.problem, build_library(scenario, method, directory))

    @property
    def search_space_nodes(self) -> int:
        return self.problem.state_grid.size if self.name == "id-vi" else self.problem.pcp_nodes

    def reset(self) -> None:
        self.controller.reset()

    def plan(self, x, z_d, theta_hat):
        from vmcdp_cli.planning.fallback import NoSafeControlError

        self.controller.set_theta(theta_hat)
        u, status = self.controller.step(x, z_d)
        if status < 0:
            raise NoSafeControlError(self.controller.crossed() or ["a finite next state"])
        return u, self.controller.info(status, z_d)


def c_planner_factory(scenario, methods, directory: str | Path | None = None):
    """``factory(method) -> CPlanner`` for ``--backend c``: the controller is exported and compiled once,
    and each call gives a planner with a fresh C state.

    Raises
    ------
    ExportError
        A method in ``methods`` is not exported (the message says why).
    CompilerNotFoundError
        No C compiler.
    """
    from vmcdp_cli.export.writer import ExportError, export_refusal

    for method in methods:
        refusal = export_refusal(scenario, method)
        if refusal is not None:
            path, message = refusal
            raise ExportError.single("--backend" if path == "method" else path, message)
    root = Path(tempfile.mkdtemp(prefix="vmcdp_c_")) if directory is None else Path(directory)
    built = {m: build_library(scenario, m, root / m) for m in dict.fromkeys(methods)}

    def factory(method: str) -> CPlanner:
        return CPlanner(scenario.problem, CController(scenario, built[method].path, method))

    factory.directories = {m: c.path.parent for m, c in built.items()}
    return factory


def object_bytes(directory: str | Path) -> int:
    """Bytes of ``vmcdp_controller.o`` compiled (``-O2``, strict flags) from the exported files in ``directory``."""
    directory = Path(directory)
    cc = find_c_compiler()
    obj = directory / "vmcdp_controller.o"
    cmd = [cc, *STRICT_FLAGS, "-O2", "-c", "-o", str(obj), "vmcdp_controller.c"]
    proc = subprocess.run(cmd, cwd=directory, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SimulationError(f"compiling the exported controller failed ({' '.join(cmd)}):\n{proc.stderr.strip()}")
    return obj.stat().st_size
