"""Assemble an exported controller: ``vmcdp_controller.h``, ``vmcdp_controller.c``, ``main.c`` and a Makefile.

:func:`controller_sources` turns a built :class:`~vmcdp_cli.control.scenario.Scenario` into C text: the
sizes and every number of the problem as compile-time constants (fixed-size arrays, no
allocation), the model (:mod:`.model_c`, :mod:`.builtin_models_c`, :mod:`.cost_c`), the helpers it
uses (:mod:`.helpers_c`) and the algorithm (``controller_template.c``). :func:`export_refusal` says, in one sentence, why a
scenario cannot be exported; nothing is written then.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.export import builtin_models_c, cost_c, helpers_c, model_c
from vmcdp_cli.export.c_printer import c_number

TEMPLATE_PATH = Path(__file__).with_name("controller_template.c")
#: The method-specific part of the template: the planning step around the shared pieces.
METHOD_TEMPLATES = {"id-vmc-vi": Path(__file__).with_name("template_id_vmc_vi.c"),
                    "id-vi": Path(__file__).with_name("template_id_vi.c")}
FILES = ("vmcdp_controller.h", "vmcdp_controller.c", "main.c", "Makefile")
#: Methods whose compiled planning step is exported.
EXPORTABLE = ("id-vmc-vi", "id-vi")
#: Labels of the fallback's candidate kinds, in vmcdp_cli.planning.fallback's words, by C code 1..4.
FALLBACK_LABELS = {1: "id-law to command", 2: "id-law to node", 3: "action set", 4: "hold"}
#: Why an eq. 40 update was refused, by C code 1..4 (vmcdp_cli.model.adaptation's words).
REJECTIONS = {1: "non-finite estimate", 2: "below bound", 3: "above bound", 4: "not physically admissible"}


class ExportError(ConfigError):
    """A scenario or method the C export does not cover (CLI exit 2); the message says which feature."""


def export_refusal(scenario, method: str) -> tuple[str, str] | None:
    """``(field path, sentence)`` when ``method`` on ``scenario`` cannot be exported, else None."""
    from vmcdp_cli.model.constraints import CircleObstacle, StateBox
    from vmcdp_cli.model.costs import COST_KINDS
    from vmcdp_cli.model.systems.expression import ExpressionSystem
    from vmcdp_cli.model.systems.linear import LinearSystem
    from vmcdp_cli.model.systems.skid_steer import SkidSteer
    from vmcdp_cli.model.systems.uav import UAVRates

    if method in ("vi", "lqr", "nmpc"):
        why = {
            "vi": "classical VI plans over the full state x action grid, a table far too large for a controller",
            "lqr": "the LQR baseline's Riccati solve (scipy) has no C form in the export",
            "nmpc": "the NMPC baseline solves a nonlinear program with CasADi and IPOPT at every step",
        }[method]
        return "method", f"{method} cannot be exported to C: {why}; export id-vmc-vi or id-vi instead"
    if method not in EXPORTABLE:
        return "method", f"unknown method {method!r}; the export covers {', '.join(EXPORTABLE)}"
    prob = scenario.problem
    system, cost = prob.system, prob.cost
    if not isinstance(system, (UAVRates, SkidSteer, ExpressionSystem, LinearSystem)):
        return "system", f"a {type(system).__name__} system has no C model; define it with kind: expression"
    if getattr(cost, "kind", None) not in COST_KINDS:
        return "cost", f"a {type(cost).__name__} cost has no C form"
    for c in prob.constraints.items:
        if not isinstance(c, (CircleObstacle, StateBox)):
            return "constraints", f"a {type(c).__name__} constraint has no C form"
    return None


def _arr(values, shape_if_empty=(1,)) -> str:
    """A C initialiser of a float array (nested braces for 2-D); one zero for an empty array (C has no empty arrays)."""
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        a = np.zeros(shape_if_empty)
    if a.ndim == 1:
        return "{" + ", ".join(_num(v) for v in a) + "}"
    return "{" + ", ".join(_arr(row) for row in a) + "}"


def _iarr(values, shape_if_empty=(1,)) -> str:
    a = np.asarray(values, dtype=np.int64)
    if a.size == 0:
        a = np.zeros(shape_if_empty, dtype=np.int64)
    if a.ndim == 1:
        return "{" + ", ".join(str(int(v)) for v in a) + "}"
    return "{" + ", ".join(_iarr(row) for row in a) + "}"


def _num(v) -> str:
    v = float(v)
    if v == float("inf"):
        return "INFINITY"
    if v == float("-inf"):
        return "(-INFINITY)"
    return c_number(v)


def _settings(scenario) -> dict:
    """Every number of the problem the C code needs, in the compiled Python path's reading (fastpath.CompiledModel)."""
    from vmcdp_cli.model.constraints import CircleObstacle, StateBox
    from vmcdp_cli.model.pcp import DEGENERATE_LENGTH
    from vmcdp_cli.model.reference import BLOCK_TOL
    from vmcdp_cli.planning.fallback import MAX_ACTIONS, box_actions
    from vmcdp_cli.model.tracking import cost_tracked_dims, plan_angles

    prob = scenario.problem
    system, cost, st = prob.system, prob.cost, prob.settings
    k, m = len(system.plan_dims), system.m
    nonnegative = bool(cost.nonnegative)
    floor = float(cost.stage_floor(system.dt))
    circles = [c for c in prob.constraints.items if isinstance(c, CircleObstacle)]
    boxes = [c for c in prob.constraints.items if isinstance(c, StateBox)]
    rows = [(d, lo, hi, bi) for bi, b in enumerate(boxes) for d, lo, hi in zip(b.dims, b.lower, b.upper)]
    kinds, index = [], []
    for c in prob.constraints.items:
        kinds.append(0 if isinstance(c, CircleObstacle) else 1)
        index.append(circles.index(c) if isinstance(c, CircleObstacle) else boxes.index(c))
    rule = prob.reference
    grid = prob.action_grid
    actions = grid.points() if grid is not None and grid.size <= MAX_ACTIONS else box_actions(system.u_lower, system.u_upper)
    actions = system.saturate(actions)
    sg = prob.state_grid
    angles = plan_angles(system)
    return dict(
        k=k, m=m, circles=circles, boxes=boxes, rows=rows, kinds=kinds, index=index, rule=rule, actions=actions,
        grid=sg, angles=angles, tracked=cost_tracked_dims(cost, k),
        prune=bool(st.lookahead_prune and nonnegative), floor=floor,
        step_reach=float(system.max_plan_step()) if floor > 0.0 else float("inf"),
        quadratic=cost.kind == "quadratic", degenerate=DEGENERATE_LENGTH, block_tol=BLOCK_TOL,
    )


def _header(scenario, method: str, s: dict, state_fields: str, adaptation: bool) -> str:
    prob = scenario.problem
    system = prob.system
    n, m, p, k = system.n, system.m, system.p, s["k"]
    kn = _node_count(scenario, method)
    ncons = len(prob.constraints.items)
    names = [c.name for c in prob.constraints.items]
    cons_doc = "\n".join(f" *   crossed[{i}]: {name}" for i, name in enumerate(names)) or " *   (no state constraints)"
    observe_doc = (
        " * int vmcdp_observe(vmcdp_state *s, const double x[VMCDP_N], const double u[VMCDP_M],\n"
        " *                   const double x_next[VMCDP_N]);\n"
        " *     After the plant's step: one guarded eq. 40 update of s->theta from the prediction error of the\n"
        " *     nominal model (x: the state u was computed at, u: the control applied, x_next: the measured\n"
        " *     state). Returns VMCDP_ACCEPTED (0) or why the update was refused (the estimate is kept):\n"
        " *     1 non-finite, 2 below a bound, 3 above a bound, 4 not physically admissible.\n"
        if adaptation else " * (no vmcdp_observe: adaptation.enabled is false in the exported config)\n"
    )
    return f'''/* vmcdp_controller.h: {method} controller exported by vmcdp from the config "{scenario.name}".
 * Generated; do not edit (re-export instead). C99, math.h only, no allocation, no mutable globals:
 * all that changes between calls lives in the caller-owned vmcdp_state.
 *
 * Sizes: n = {n} states, m = {m} controls, p = {p} parameters, k = {k} planning coordinates
 * (state components {list(system.plan_dims)}), {kn} {'grid' if method == 'id-vi' else 'PCP'} nodes.
 *
 * Calls
 * -----
 * void vmcdp_init(vmcdp_state *s);
 *     Once, before the first step: the parameter estimate takes the config's initial estimate and the
 *     value function's warm start is cleared. vmcdp_reset(s) clears the warm start only.
 * int vmcdp_step(vmcdp_state *s, const double x[VMCDP_N], const double command[VMCDP_K], double u[VMCDP_M]);
 *     One planning step (eq. 11-18) from the measured state x toward the command (planning coordinates):
 *     writes the control u and returns
 *       VMCDP_OK (0)          u steers toward the chosen node s->best (a PCP node; for id-vi a grid node, or
 *                             VMCDP_KN for the command itself), state-to-reach s->target;
 *       VMCDP_FALLBACK (1)    no PCP node was feasible: u is the constraint-safe fallback's control
 *                             (s->fallback says which kind, 1..4 = id-law to command, id-law to node,
 *                             action set, hold);
 *       VMCDP_DEGENERATE (2)  the VMC line had zero length: u is the ID law toward the command;
 *       VMCDP_NO_SAFE_CONTROL (-1)  every admissible control's nominal step crosses a constraint
 *                             (s->crossed[c] != 0 for those crossed); u is zero and must not be applied.
 *     Also set: s->reference (the VMC reference state), s->sweeps, s->converged, s->lookahead_steps;
 *     vmcdp_pcp_of(s) gives the chosen PCP value.
{observe_doc} *
 * Constraints, in the config's order:
{cons_doc}
 */
#ifndef VMCDP_CONTROLLER_H
#define VMCDP_CONTROLLER_H

#define VMCDP_N {n}
#define VMCDP_M {m}
#define VMCDP_P {p}
#define VMCDP_P_ARR {max(p, 1)}
#define VMCDP_K {k}
#define VMCDP_KN {kn}
#define VMCDP_CORNERS {1 << k}
#define VMCDP_NCONS {ncons}
#define VMCDP_NCONS_ARR {max(ncons, 1)}
#define VMCDP_ADAPTATION {int(adaptation)}

#define VMCDP_OK 0
#define VMCDP_FALLBACK 1
#define VMCDP_DEGENERATE 2
#define VMCDP_NO_SAFE_CONTROL (-1)
#define VMCDP_FALLBACK_NONE 0
#define VMCDP_FALLBACK_COMMAND 1
#define VMCDP_FALLBACK_NODE 2
#define VMCDP_FALLBACK_ACTION 3
#define VMCDP_FALLBACK_HOLD 4
#define VMCDP_ACCEPTED 0
#define VMCDP_REJECT_NONFINITE 1
#define VMCDP_REJECT_BELOW 2
#define VMCDP_REJECT_ABOVE 3
#define VMCDP_REJECT_PHYSICAL 4

typedef struct vmcdp_state {{
{state_fields}
}} vmcdp_state;

void vmcdp_init(vmcdp_state *s);
void vmcdp_reset(vmcdp_state *s);
int vmcdp_step(vmcdp_state *s, const double x[VMCDP_N], const double command[VMCDP_K], double u[VMCDP_M]);
{"int vmcdp_observe(vmcdp_state *s, const double x[VMCDP_N], const double u[VMCDP_M], const double x_next[VMCDP_N]);" if adaptation else ""}
double vmcdp_pcp_of(const vmcdp_state *s);
unsigned long vmcdp_state_size(void);

#endif
'''


def state_layout(scenario, method: str = "id-vmc-vi") -> list[tuple[str, str, tuple[str, ...]]]:
    """Fields of ``vmcdp_state`` as ``(type, name, dims)`` (dims as header macro names); the ctypes mirror uses it too."""
    common = [
        ("double", "theta", ("VMCDP_P_ARR",)), ("double", "value", ("VMCDP_KN",)), ("int", "has_value", ()),
        ("int", "best", ()), ("int", "sweeps", ()), ("int", "converged", ()), ("int", "lookahead_steps", ()),
        ("int", "fallback", ()), ("int", "rejected", ()), ("double", "progress", ()),
        ("double", "target", ("VMCDP_K",)), ("double", "reference", ("VMCDP_K",)),
        ("int", "crossed", ("VMCDP_NCONS_ARR",)),
        ("double", "points", ("VMCDP_KN", "VMCDP_K")), ("double", "next_value", ("VMCDP_KN",)),
        ("double", "score", ("VMCDP_KN",)), ("double", "bound", ("VMCDP_KN",)), ("int", "steps", ("VMCDP_KN",)),
        ("int", "order", ("VMCDP_KN",)), ("int", "order_tmp", ("VMCDP_KN",)),
    ]  # fmt: skip
    if method == "id-vi":
        return common + [
            ("double", "base", ("VMCDP_KN",)), ("double", "frac", ("VMCDP_KN", "VMCDP_K")),
            ("double", "weight", ("VMCDP_KN", "VMCDP_CORNERS")), ("int", "corner", ("VMCDP_KN", "VMCDP_CORNERS")),
            ("int", "cell0", ("VMCDP_KN",)), ("int", "row_of", ("VMCDP_KN",)), ("char", "live", ("VMCDP_KN",)),
            ("char", "pin_zero", ("VMCDP_KN",)), ("char", "pin_pen", ("VMCDP_KN",)),
        ]  # fmt: skip
    return common + [
        ("double", "cost", ("VMCDP_KN",)), ("double", "w1", ("VMCDP_KN",)), ("int", "j0", ("VMCDP_KN",)),
        ("int", "status", ("VMCDP_KN",)),
    ]  # fmt: skip


def _node_count(scenario, method: str) -> int:
    """KN: the PCP nodes (ID-VMC-VI) or the state grid's nodes (ID-VI)."""
    prob = scenario.problem
    return int(prob.state_grid.size) if method == "id-vi" else int(prob.pcp_nodes)


def macro_values(scenario, method: str = "id-vmc-vi") -> dict[str, int]:
    """The header's size macros as numbers (for the ctypes mirror)."""
    prob = scenario.problem
    system = prob.system
    ncons = len(prob.constraints.items)
    k = len(system.plan_dims)
    return {"VMCDP_P_ARR": max(system.p, 1), "VMCDP_KN": _node_count(scenario, method), "VMCDP_K": k,
            "VMCDP_NCONS_ARR": max(ncons, 1), "VMCDP_CORNERS": 1 << k}  # fmt: skip


def _constants(scenario, s: dict, adaptation: bool, method: str = "id-vmc-vi") -> str:
    from vmcdp_cli.model.systems.expression import ExpressionSystem
    from vmcdp_cli.model.systems.linear import LinearSystem
    from vmcdp_cli.model.systems.skid_steer import SkidSteer
    from vmcdp_cli.model.systems.uav import UAVRates

    prob = scenario.problem
    system, cost, st, rule = prob.system, prob.cost, prob.settings, s["rule"]
    n, m, p, k = system.n, system.m, system.p, s["k"]
    r = int(system.id_steps)
    sg = s["grid"]
    nref = len(rule.obstacles)
    lines = [
        f"#define VMCDP_NAUX {23 if isinstance(system, UAVRates) else 5 if isinstance(system, SkidSteer) else max(p, 1)}",
        f"#define VMCDP_ID_STEPS {r}", f"#define VMCDP_RM {r * m}", f"#define VMCDP_LSQ_COLS {max(m, r * m)}",
        f"#define VMCDP_NC {len(s['circles'])}", f"#define VMCDP_NR {len(s['rows'])}",
        f"#define VMCDP_NREF {nref}", f"#define VMCDP_NREF_ARR {max(nref, 1)}",
        f"#define VMCDP_NACT {len(s['actions'])}", f"#define VMCDP_NTRACK {len(s['tracked'])}",
        f"#define VMCDP_DT {_num(system.dt)}", f"#define VMCDP_TOL {_num(st.tol)}",
        f"#define VMCDP_MAX_SWEEPS {int(st.max_sweeps)}", f"#define VMCDP_PENALTY {_num(st.penalty)}",
        f"#define VMCDP_REACH_TOL {_num(st.reach_tol)}", f"#define VMCDP_MAX_STEPS {int(st.lookahead_max_steps)}",
        f"#define VMCDP_PRUNE {int(s['prune'])}", f"#define VMCDP_STAGE_FLOOR {_num(s['floor'])}",
        f"#define VMCDP_STEP_REACH {_num(s['step_reach'])}", f"#define VMCDP_V_MAX {_num(prob.v_max)}",
        f"#define VMCDP_WARM_START {int(bool(st.warm_start))}",
        f"#define VMCDP_DEGENERATE_LENGTH {_num(s['degenerate'])}", f"#define VMCDP_BLOCK_TOL {_num(s['block_tol'])}",
        f"#define VMCDP_REF_MARGIN {_num(rule.margin)}",
        f"#define VMCDP_REF_CURRENT_STATE {int(rule.kind == 'current_state')}",
        f"#define VMCDP_REF_KEEP_CLEAR {int(bool(rule.keep_clear))}",
        f"#define VMCDP_DERIVATIVE_TARGET {int(scenario.adaptation.derivative == 'target')}",
        "",
        f"static const int vmcdp_plan_dims[VMCDP_K] = {_iarr(system.plan_dims)};",
        f"static const int vmcdp_angle_plan[VMCDP_K] = {_iarr([int(a in s['angles']) for a in range(k)])};",
        f"static const double vmcdp_centers[{max(len(s['circles']), 1)}][2] = "
        f"{_arr([c.center for c in s['circles']], (1, 2))};",
        f"static const double vmcdp_radii[{max(len(s['circles']), 1)}] = {_arr([c.radius for c in s['circles']])};",
        f"static const int vmcdp_cdims[{max(len(s['circles']), 1)}][2] = {_iarr([c.dims for c in s['circles']], (1, 2))};",
        f"static const int vmcdp_bdim[{max(len(s['rows']), 1)}] = {_iarr([row[0] for row in s['rows']])};",
        f"static const double vmcdp_blo[{max(len(s['rows']), 1)}] = {_arr([row[1] for row in s['rows']])};",
        f"static const double vmcdp_bhi[{max(len(s['rows']), 1)}] = {_arr([row[2] for row in s['rows']])};",
        f"static const int vmcdp_box_of_row[{max(len(s['rows']), 1)}] = {_iarr([row[3] for row in s['rows']])};",
        f"static const int vmcdp_cons_kind[VMCDP_NCONS_ARR] = {_iarr(s['kinds'])};",
        f"static const int vmcdp_cons_index[VMCDP_NCONS_ARR] = {_iarr(s['index'])};",
        f"static const double vmcdp_ref_centers[VMCDP_NREF_ARR][2] = {_arr([o.center for o in rule.obstacles], (1, 2))};",
        f"static const double vmcdp_ref_radii[VMCDP_NREF_ARR] = {_arr([o.radius for o in rule.obstacles])};",
        f"static const int vmcdp_ref_dims[VMCDP_NREF_ARR][2] = {_iarr([o.dims for o in rule.obstacles], (1, 2))};",
        f"static const double vmcdp_grid_lower[VMCDP_K] = {_arr(sg.lower)};",
        f"static const double vmcdp_grid_spacing[VMCDP_K] = {_arr(sg.spacing)};",
        f"static const int vmcdp_grid_nodes[VMCDP_K] = {_iarr(sg.nodes)};",
        f"static const double vmcdp_actions[{max(len(s['actions']), 1)}][VMCDP_M] = {_arr(s['actions'], (1, m))};",
        f"static const int vmcdp_tracked[{max(len(s['tracked']), 1)}] = {_iarr(s['tracked'])};",
        f"static const double vmcdp_theta_initial[VMCDP_P_ARR] = {_arr(scenario.theta_initial)};",
    ]
    if method == "id-vi":
        width = max(sg.nodes)
        axes = [np.concatenate([ax, np.zeros(width - len(ax))]) for ax in sg.axes]
        lines.append(f"static const double vmcdp_grid_axes[VMCDP_K][{width}] = {_arr(np.array(axes))};")
        lines.append(f"static const double vmcdp_grid_upper[VMCDP_K] = {_arr(sg.upper)};")
        lines.append(f"static const int vmcdp_grid_strides[VMCDP_K] = {_iarr(sg.strides)};")
        lines.append(f"static const int vmcdp_grid_periodic[VMCDP_K] = {_iarr([int(a in sg.periodic) for a in range(k)])};")
    else:
        lines.append(f"static const double vmcdp_v_nodes[VMCDP_KN] = {_arr(prob.pcp_values())};")
        point = rule.point if rule.point is not None else np.zeros(k)
        lines.append(f"static const double vmcdp_ref_point[VMCDP_K] = {_arr(point)};")
    if isinstance(system, (ExpressionSystem, LinearSystem)):
        lines.append(f"static const double vmcdp_u_lower[VMCDP_M] = {_arr(system.u_lower)};")
        lines.append(f"static const double vmcdp_u_upper[VMCDP_M] = {_arr(system.u_upper)};")
        if system.saturation == "scale":
            from vmcdp_cli.model.saturation import scale_center

            lines.append(f"static const double vmcdp_scale_center[VMCDP_M] = {_arr(scale_center(system.u_lower, system.u_upper))};")
    else:
        lines.append(f"static const double vmcdp_consts[{len(system.kernel_spec().consts)}] = {_arr(system.kernel_spec().consts)};")
    if s["quadratic"]:
        q, r = cost.weights()
        lines.append(f"static const double vmcdp_q[VMCDP_K][VMCDP_K] = {_arr(np.asarray(q, float))};")
        lines.append(f"static const double vmcdp_r[VMCDP_M][VMCDP_M] = {_arr(np.asarray(r, float))};")
    if adaptation:
        ad = scenario.adaptation
        lines.append(f"#define VMCDP_HAS_LOWER {int(ad.lower is not None)}")
        lines.append(f"#define VMCDP_HAS_UPPER {int(ad.upper is not None)}")
        lines.append(f"static const double vmcdp_gain[VMCDP_P][VMCDP_P] = {_arr(ad.gain(p))};")
        lines.append(f"static const double vmcdp_theta_lower[VMCDP_P] = {_arr(ad.lower if ad.lower is not None else np.zeros(p))};")
        lines.append(f"static const double vmcdp_theta_upper[VMCDP_P] = {_arr(ad.upper if ad.upper is not None else np.zeros(p))};")
        lines.append(f"static const int vmcdp_state_angle[VMCDP_N] = {_iarr([int(i in system.angle_dims) for i in range(n)])};")
    return "\n".join(lines) + "\n"


def _model(scenario, adaptation: bool) -> str:
    from vmcdp_cli.model.systems.skid_steer import SkidSteer
    from vmcdp_cli.model.systems.uav import UAVRates

    prob = scenario.problem
    system, cost = prob.system, prob.cost
    if isinstance(system, UAVRates):
        text = builtin_models_c.UAV_C
    elif isinstance(system, SkidSteer):
        text = builtin_models_c.SKID_C
    else:
        text = model_c.expression_system_c(system, adaptation)
    if cost.kind == "minimum_time":
        text += cost_c.MINIMUM_TIME_C
    elif cost.kind == "expression":
        text += cost_c.expression_cost_c(cost.symbolic_cost())
    else:
        text += cost_c.QUADRATIC_C
    return text


def _helpers(model_text: str, builtin: bool, expression: bool) -> str:
    parts = [helpers_c.ALWAYS]
    if "vmcdp_sq(" in model_text:
        parts.append(helpers_c.SQ)
    if "vmcdp_sign(" in model_text:
        parts.append(helpers_c.SIGN)
    if "vmcdp_heaviside(" in model_text:
        parts.append(helpers_c.HEAVISIDE)
    for name, text in helpers_c.NP_MINMAX.items():
        if name + "(" in model_text:
            parts.append(text)
    if builtin or "vmcdp_scale_into_box(" in model_text:
        parts.append(helpers_c.SCALE_INTO_BOX)
    if expression:
        parts.append(helpers_c.LSTSQ)
    return "\n".join(parts)


def controller_sources(scenario, method: str = "id-vmc-vi") -> dict[str, str]:
    """The exported files' text, by file name.

    Raises
    ------
    ExportError
        The method or a feature of the scenario is not exported (the message names it).
    """
    from vmcdp_cli.model.systems.skid_steer import SkidSteer
    from vmcdp_cli.model.systems.uav import UAVRates

    refusal = export_refusal(scenario, method)
    if refusal is not None:
        raise ExportError.single(*refusal)
    system = scenario.problem.system
    adaptation = bool(scenario.adaptation.enabled and system.p > 0)
    s = _settings(scenario)
    fields = []
    for ctype, name, dims in state_layout(scenario, method):
        fields.append(f"    {ctype} {name}{''.join(f'[{d}]' for d in dims)};")
    header = _header(scenario, method, s, "\n".join(fields), adaptation)
    model = _model(scenario, adaptation)
    builtin = isinstance(system, (UAVRates, SkidSteer))
    source = (
        f'/* vmcdp_controller.c: generated by vmcdp (vmcdp_cli.export); do not edit. */\n'
        f'#include <math.h>\n#include "vmcdp_controller.h"\n\n'
        "#ifndef INFINITY\n#define INFINITY HUGE_VAL\n#endif\n#ifndef NAN\n#define NAN (0.0 / 0.0)\n#endif\n\n"
        + _constants(scenario, s, adaptation, method)
        + "\nstatic int vmcdp_finite(double a);\n"
        + _helpers(model, builtin, not builtin)
        + model
        + TEMPLATE_PATH.read_text(encoding="utf-8")
        + METHOD_TEMPLATES[method].read_text(encoding="utf-8")
        + (helpers_c.OBSERVE if adaptation else "")
        + "\nunsigned long vmcdp_state_size(void) { return (unsigned long)sizeof(vmcdp_state); }\n"
    )
    return {
        "vmcdp_controller.h": header,
        "vmcdp_controller.c": source,
        "main.c": _main_c(scenario, adaptation),
        "Makefile": MAKEFILE,
    }


def _main_c(scenario, adaptation: bool) -> str:
    system = scenario.problem.system
    return f'''/* main.c: example driver of the exported controller (generated by vmcdp).
 *
 * Reads one line per control period from stdin: the measured state (VMCDP_N = {system.n} numbers) and
 * the command (VMCDP_K = {len(system.plan_dims)} numbers), separated by blanks. Writes one line per input line:
 * the control (VMCDP_M = {system.m} numbers, %.17g) and the step's status (0 ok, 1 fallback, 2 degenerate,
 * -1 no safe control).{" Before each step after the first it calls vmcdp_observe (eq. 40) with the previous state, the previous control and the new state." if adaptation else ""}
 */
#include <stdio.h>
#include <stdlib.h>

#include "vmcdp_controller.h"

int main(void)
{{
    static vmcdp_state s; /* the example's one controller state (large for id-vi: not on the stack) */
    double x[VMCDP_N], command[VMCDP_K], u[VMCDP_M], x_prev[VMCDP_N], u_prev[VMCDP_M];
    char line[8192];
    int have_prev = 0, i;
    vmcdp_init(&s);
    while (fgets(line, sizeof line, stdin) != NULL) {{
        char *p = line, *end;
        int status, ok = 1;
        for (i = 0; i < VMCDP_N + VMCDP_K; ++i) {{
            double v = strtod(p, &end);
            if (end == p) {{
                ok = 0;
                break;
            }}
            if (i < VMCDP_N) x[i] = v;
            else command[i - VMCDP_N] = v;
            p = end;
        }}
        if (!ok) {{
            fprintf(stderr, "expected %d numbers (state, then command) per line\\n", VMCDP_N + VMCDP_K);
            return 2;
        }}
{"        if (have_prev) (void)vmcdp_observe(&s, x_prev, u_prev, x);" if adaptation else "        (void)u_prev;"}
        status = vmcdp_step(&s, x, command, u);
        for (i = 0; i < VMCDP_M; ++i) printf(i ? " %.17g" : "%.17g", u[i]);
        printf(" %d\\n", status);
        for (i = 0; i < VMCDP_N; ++i) x_prev[i] = x[i];
        for (i = 0; i < VMCDP_M; ++i) u_prev[i] = u[i];
        have_prev = 1;
    }}
    (void)have_prev;
    (void)x_prev;
    return 0;
}}
'''


MAKEFILE = """# Makefile of the exported controller (generated by vmcdp). `make` builds the example driver.
CC ?= cc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -pedantic
LDLIBS = -lm

all: vmcdp_controller

vmcdp_controller: main.c vmcdp_controller.c vmcdp_controller.h
\t$(CC) $(CFLAGS) -o $@ main.c vmcdp_controller.c $(LDLIBS)

libvmcdp_controller.so: vmcdp_controller.c vmcdp_controller.h
\t$(CC) $(CFLAGS) -fPIC -shared -o $@ vmcdp_controller.c $(LDLIBS)

vmcdp_controller.o: vmcdp_controller.c vmcdp_controller.h
\t$(CC) $(CFLAGS) -c -o $@ vmcdp_controller.c

clean:
\trm -f vmcdp_controller libvmcdp_controller.so vmcdp_controller.o

.PHONY: all clean
"""


def write_controller(scenario, method: str, out_dir: str | Path, overwrite: bool = False) -> list[Path]:
    """Write the four files into ``out_dir``; returns their paths.

    Raises
    ------
    ExportError
        Not exportable (nothing is written).
    ResultsExistError
        ``out_dir`` already holds an exported file and ``overwrite`` is false.
    """
    from vmcdp_cli.errors import ResultsExistError

    files = controller_sources(scenario, method)
    out = Path(out_dir)
    existing = [name for name in files if (out / name).exists()]
    if existing and not overwrite:
        raise ResultsExistError.single("--out", f"{out} already holds {', '.join(existing)}; pass --overwrite to replace them")
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in files.items():
        path = out / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths
