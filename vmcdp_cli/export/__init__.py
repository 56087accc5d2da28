"""Export a planner as a dependency-free C99 controller (issue 29) and load it back (ctypes).

* :func:`~.writer.controller_sources` / :func:`~.writer.write_controller`: the C files of an ID-VMC-VI
  controller for a built scenario;
* :func:`~.library.build_library` and :class:`~.library.CController`: compile them into a shared
  library and call it from Python; :class:`~.library.CPlanner` is a :class:`~vmcdp_cli.planning.base.Planner`
  that plans through the C code, so the closed loop of :func:`vmcdp_cli.experiment.simulate.simulate` runs through it.
"""

from vmcdp_cli.export.writer import ExportError, controller_sources, export_refusal, write_controller

__all__ = ["ExportError", "controller_sources", "export_refusal", "write_controller"]
