"""The bench directory behind ``vmcdp bench``: step times, the scaling study, or whole runs cold and warm.

:func:`bench_directory` claims the output directory (:mod:`vmcdp_cli.store.outdir`), writes the
manifest and ``config.yaml`` (:func:`vmcdp_cli.experiment.bench.bench_manifest`), then one of three
kinds of result, and publishes the directory only when it is complete:

* ``bench``: ``bench.csv`` / ``bench.md``, one row per method (and per further config, and per
  backend with ``--backend c``: the C step through ctypes, and the same loops' steps timed inside C,
  :func:`timed_in_c`), from :func:`vmcdp_cli.experiment.bench.bench_method`;
* ``scaling``: ``scaling.csv``, ``slopes.csv``, ``scaling.png`` and ``scaling.md``;
* ``startup``: ``startup.csv`` / ``startup.md``, whole ``vmcdp run`` commands in fresh processes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vmcdp_cli.control.scenario import Scenario
from vmcdp_cli.experiment.bench import (
    bench_manifest, bench_method, plot_scaling, relative_to_first_config, scaling_study, step_time_fields,
    write_bench_markdown, write_scaling_markdown,
)  # fmt: skip
from vmcdp_cli.experiment.runner import backend_planners
from vmcdp_cli.spec.build import config_dict
from vmcdp_cli.spec.schema import ConfigSpec


@dataclass
class BenchResult:
    """What a bench wrote.

    Attributes
    ----------
    kind : {"bench", "scaling", "startup"}
    out : Path
        The published directory.
    rows : list of dict
        The rows of ``bench.csv``, ``scaling.csv`` or ``startup.csv``.
    slopes : list of dict
        The fitted log-log slopes per method (``scaling`` only).
    """

    kind: str
    out: Path
    rows: list[dict]
    slopes: list[dict] = field(default_factory=list)


@dataclass(frozen=True)
class OtherConfig:
    """A further config timed back to back with the first (``--also``)."""

    path: str
    spec: ConfigSpec
    scenario: Scenario


def timed_in_c(scenario: Scenario, directory, timed: dict, loops: list) -> dict:
    """The timing fields of ``timed`` (a ``(c)`` bench row) replaced by the same closed loops' steps timed inside C.

    Each repeat's states and commands (``loops``: its trajectory rows) are replayed through the exported
    ``vmcdp_step`` by :func:`vmcdp_cli.export.replay.replay_step_seconds`; ``replayed_fallback_steps`` counts
    the replayed steps that did not return status 0.
    """
    from vmcdp_cli.export.replay import ReplayDriver

    system = scenario.problem.system
    k = len(system.plan_dims)
    driver = ReplayDriver(directory)  # compiled once for every repeat
    times, first, off = [], [], 0
    for rows in loops:
        states = np.array([[r[f"x{i}"] for i in range(system.n)] for r in rows], dtype=float)
        commands = np.array([[r[f"xd{i}"] for i in range(k)] for r in rows], dtype=float)
        seconds, statuses, _ = driver.run(states, commands, system.m)
        times.extend(seconds.tolist())
        first.append(float(seconds[0]))
        off += int(np.count_nonzero(statuses))
    return {**timed, **step_time_fields(np.asarray(times), first, system.dt), "replayed_fallback_steps": off}


def bench_directory(
    config_path: str,
    spec: ConfigSpec,
    scenario: Scenario,
    methods: list[str],
    target: Path,
    kind: str,
    *,
    steps: int,
    repeat: int,
    overwrite: bool = False,
    command_line: list[str] | None = None,
    others: list[OtherConfig] | None = None,
    backend: str = "python",
    requested: list[str] | None = None,
    overrides: list[str] | None = None,
) -> BenchResult:
    """Time ``methods`` and publish the result directory ``target``.

    Parameters
    ----------
    config_path : str
        The config file (recorded, and run again by ``startup``).
    spec, scenario
        That config, validated and built.
    kind : {"bench", "scaling", "startup"}
    steps, repeat : int
        Closed-loop steps per repeat and repeats (``startup``: warm runs).
    others : list of OtherConfig, optional
        Configs timed after the first one with the same methods (``bench`` only).
    backend : {"python", "c"}
        ``c`` also times the exported C controller of each method (``bench`` only).
    requested, overrides : list of str, optional
        The methods and overrides as given, passed on to the ``vmcdp run`` commands of ``startup``.

    Raises
    ------
    ResultsExistError
        ``target`` holds results and ``overwrite`` is False.
    ConfigError
        An unknown backend or a method the backend cannot run.
    """
    import pandas as pd

    from vmcdp_cli.experiment.startup_bench import startup_rows, write_startup_markdown
    from vmcdp_cli.store.outdir import OutputDirectory

    others = others or []
    slopes: list[dict] = []
    claim = OutputDirectory(target, overwrite)
    stage = claim.open()
    try:
        manifest = bench_manifest(stage, command_line or [], config_path, spec, methods, kind)
        if kind == "startup":
            rows = startup_rows(config_path, list(requested or []), list(overrides or []), repeat)
            pd.DataFrame(rows).to_csv(stage / "startup.csv", index=False)
            write_startup_markdown(rows, stage / "startup.md")
        elif kind == "scaling":
            rows, slopes = scaling_study(spec, methods, steps)
            pd.DataFrame(rows).to_csv(stage / "scaling.csv", index=False)
            pd.DataFrame(slopes).to_csv(stage / "slopes.csv", index=False)
            plot_scaling(rows, slopes, stage / "scaling.png")
            write_scaling_markdown(rows, slopes, stage / "scaling.md")
        else:
            if others:
                manifest.data["also"] = [{"config_path": o.path, "resolved_config": config_dict(o.spec)} for o in others]
                manifest.save()
            rows = [{"config": config_path, **bench_method(scenario, m, steps, repeat)} for m in methods]
            factory = backend_planners(backend, scenario, methods)
            if factory is not None:
                from vmcdp_cli.export.library import object_bytes

                for r in rows:
                    r["backend"] = "python"
                for m in methods:  # the exported controller, timed in the same run right after the Python step
                    loops: list = []
                    timed = bench_method(scenario, m, steps, repeat, factory, loops)
                    extra = {"backend": "c", "object_bytes": object_bytes(factory.directories[m]),
                             "state_bytes": factory(m).table_bytes}  # fmt: skip
                    rows.append({"config": config_path, **timed, "method": f"{m} (c)", **extra})
                    rows.append({"config": config_path, **timed_in_c(scenario, factory.directories[m], timed, loops),
                                 "method": f"{m} (c, timed in C)", **extra})  # fmt: skip
            for other in others:
                rows += [{"config": other.path, **bench_method(other.scenario, m, steps, repeat)} for m in methods]
            rows = relative_to_first_config(rows)
            pd.DataFrame(rows).to_csv(stage / "bench.csv", index=False)
            write_bench_markdown(rows, stage / "bench.md")
        manifest.finish("complete")
        claim.publish()  # a bench is published only when it is complete
    finally:
        claim.discard()
        claim.release()
    return BenchResult(kind, Path(target), rows, slopes)
