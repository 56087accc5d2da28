"""The registry of methods: one row per method, read by the CLI, the config schema, compare, bench and plots.

Each row says what a method is called on the command line and in configs (``name``), how tables and
plot legends label it (``label``), whether it is one of the paper's methods or a baseline outside the
paper (``paper``: baselines get no paper column), which planner class runs it (``planner``, a
``module:Class`` path under :mod:`vmcdp_cli.planning`), the line it is drawn with (``style``), and,
for the NMPC family, which NLP/QP solver it uses (``nmpc_solver``: ``"config"`` takes
``nmpc.solver``; a fixed name pins it). The table order is the order of tables, legends and bar plots.

Adding a method is adding a row here (and its planner): nothing else keeps a list of names. This module
imports nothing from the package, so everything can import it.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class MethodRow:
    """One method of the registry.

    Attributes
    ----------
    name : str
        The method's name in configs (``methods:``), on the command line and in result files.
    label : str
        Its label in tables and plot legends.
    paper : bool
        True for the paper's methods (eq. 4-18), False for the baselines outside the paper.
    planner : str
        ``"module:Class"`` of its planner under ``vmcdp_cli.planning``.
    style : dict
        Matplotlib line style (``linestyle``, ``color``) of its curves.
    nmpc_solver : str or None
        NMPC family only: ``"config"`` (the solver named by ``nmpc.solver``) or a fixed solver
        (``"ipopt"``, ``"fatrop"``, ``"sqp_rti"``); None for every other method.
    summary : str
        One line on what it is (README table, ``--help``).
    """

    name: str
    label: str
    paper: bool
    planner: str
    style: dict = field(default_factory=dict)
    nmpc_solver: str | None = None
    summary: str = ""


#: Every method, in table order: the paper's three, then the baselines.
METHOD_TABLE: tuple[MethodRow, ...] = (
    MethodRow("vi", "VI", True, "vi:VIPlanner", {"linestyle": ":", "color": "tab:green"},
              summary="value iteration over state grid x action grid (eq. 4-6)"),
    MethodRow("id-vi", "ID-VI", True, "id_vi:IDVIPlanner", {"linestyle": "-", "color": "tab:blue"},
              summary="inverse-dynamics value iteration over the state grid (eq. 7-10)"),
    MethodRow("id-vmc-vi", "ID-VMC-VI", True, "id_vmc_vi:IDVMCVIPlanner", {"linestyle": "--", "color": "tab:orange"},
              summary="inverse dynamics with virtual motion camouflage over the 1-D PCP (eq. 11-18)"),
    MethodRow("lqr", "LQR", False, "baselines.lqr:LQRPlanner", {"linestyle": (0, (3, 1, 1, 1)), "color": "tab:red"},
              summary="discrete-time LQR of the nominal model linearised about the command"),
    MethodRow("nmpc", "NMPC", False, "baselines.nmpc:NMPCPlanner", {"linestyle": (0, (6, 2)), "color": "tab:purple"},
              nmpc_solver="config",
              summary="multiple-shooting NMPC on CasADi, solved by nmpc.solver (default IPOPT)"),
    MethodRow("nmpc-fatrop", "NMPC-FATROP", False, "baselines.nmpc_fatrop:FatropNMPCPlanner",
              {"linestyle": (0, (6, 2, 1, 2)), "color": "tab:brown"}, nmpc_solver="fatrop",
              summary="the same multiple-shooting NLP in stage-wise form, solved by FATROP"),
    MethodRow("nmpc-rti", "NMPC-RTI", False, "baselines.nmpc_rti:RTINMPCPlanner",
              {"linestyle": (0, (1, 1)), "color": "tab:pink"}, nmpc_solver="sqp_rti",
              summary="real-time iteration: one Gauss-Newton SQP step per planning step, QP by nmpc.qp_solver"),
)  # fmt: skip

_BY_NAME = {row.name: row for row in METHOD_TABLE}
#: Method names in table order.
METHOD_NAMES: tuple[str, ...] = tuple(_BY_NAME)
#: Labels of tables and legends, by name.
METHOD_LABELS: dict[str, str] = {row.name: row.label for row in METHOD_TABLE}
#: The methods outside the paper (no paper column in the tables).
BASELINE_NAMES: tuple[str, ...] = tuple(row.name for row in METHOD_TABLE if not row.paper)
#: The paper's methods.
PAPER_NAMES: tuple[str, ...] = tuple(row.name for row in METHOD_TABLE if row.paper)
#: Methods of the NMPC family (they read the ``nmpc:`` section).
NMPC_NAMES: tuple[str, ...] = tuple(row.name for row in METHOD_TABLE if row.nmpc_solver is not None)
#: The method compare takes time and memory ratios against: the paper's headline method (eq. 11-18).
RATIO_REFERENCE: str = "id-vmc-vi"
#: The NLP/QP schemes an NMPC can use (``nmpc.solver``).
NMPC_SOLVERS: tuple[str, ...] = ("ipopt", "fatrop", "sqp_rti")
#: The QP plugins of CasADi the real-time iteration can use (``nmpc.qp_solver``); the first is the default.
QP_SOLVERS: tuple[str, ...] = ("hpipm", "qpoases", "osqp")


def method_row(name: str) -> MethodRow:
    """The registry row of ``name``; KeyError for an unknown name."""
    return _BY_NAME[name]


def nmpc_solver_of(name: str, configured: str) -> str | None:
    """The solver method ``name`` runs with when the config says ``nmpc.solver: configured``.

    None for a method outside the NMPC family.
    """
    row = _BY_NAME.get(name)
    if row is None or row.nmpc_solver is None:
        return None
    return configured if row.nmpc_solver == "config" else row.nmpc_solver
