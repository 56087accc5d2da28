"""Size and memory estimates per method, made before anything is computed.

The table bytes follow the arrays each planner allocates (see the solvers);
the peak adds the working arrays of one planning step: the lookahead state of
every candidate for ID-VI and ID-VMC-VI, and one streamed chunk for VI.
All sizes are exact Python integers (node counts are multiplied with
:func:`math.prod`, never in fixed-width numpy integers that could overflow).
"""

from __future__ import annotations

import math
from pathlib import Path

from vmcdp_cli.control.scenario import Scenario
from vmcdp_cli.errors import ConfigError
from vmcdp_cli.model.problem import Problem
from vmcdp_cli.planning import BASELINES, method_unavailable, planner_class
from vmcdp_cli.planning.kernels.range_min import range_min_levels


def estimate_method(scenario: Scenario, method: str) -> dict:
    """Search-space size, estimated table bytes and estimated peak bytes of one method."""
    prob = scenario.problem
    system = prob.system
    if method in BASELINES:  # lqr, nmpc: no grid; refuse up front when the method cannot apply
        why = method_unavailable(method, system, prob.cost, prob.constraints)
        if why:
            raise ConfigError.single("methods", why)
        return planner_class(method, prob).estimate(prob)
    n, m, k = system.n, system.m, len(system.plan_dims)
    if method == "vi":
        states = math.prod(int(c) for c in prob.state_grid.nodes)
        actions = math.prod(int(c) for c in prob.action_grid.nodes) if prob.action_grid else 0
        table = states * 8 * (2 + n + n * m + 1 + n)
        grid = prob.state_grid
        if grid.periodic and prob.settings.backend == "numba" and not prob.constraints:
            # the compiled kernels read V on the grid unrolled over three turns (Grid.unrolled):
            # a copy of V, its source index and, for branch and bound, the range-minimum table on it
            counts = [3 * (int(c) - 1) + 1 if a in grid.periodic else int(c) for a, c in enumerate(grid.nodes)]
            table += math.prod(counts) * 8 * (2 + range_min_levels(counts))
        if prob.settings.vi_scheme == "modified_policy_iteration" and prob.settings.vi_evaluation_sweeps > 0:
            # the greedy policy and its predecessor, and the evaluation sweeps' stencil: 2^n corner indices
            # and weights, the next states, and the sparse matrix built from them (vi_policy_evaluation)
            table += states * (51 + 8 * n + 28 * 2**n)
        peak = table + int(prob.settings.chunk_bytes) + actions * 8 * (m + 1)
        return {
            "time_note": _vi_time_note(prob, states * actions),
            "search_space": f"{states} states x {actions} actions",
            "search_space_nodes": states * actions,
            "table_bytes": table,
            "peak_bytes": peak,
        }
    nodes = math.prod(int(c) for c in prob.state_grid.nodes) if method == "id-vi" else int(prob.pcp_nodes)
    corners = 2 ** (k if method == "id-vi" else 1)
    table = nodes * (8 * 3 + corners * (8 + 4) + 3 + 8 * k) + 8 * nodes
    # lookahead: per candidate, the state, control, next state, score, steps and masks (with temporaries)
    peak = table + nodes * 8 * (6 * n + 4 * m + 2 * k + 6) + nodes * corners * 8 * 3
    label = f"{nodes} state nodes" if method == "id-vi" else f"{nodes} PCP nodes"
    note = "not estimated: it depends on the sweeps to convergence and the lookahead lengths (vmcdp bench measures it)"
    return {
        "search_space": label, "search_space_nodes": nodes, "table_bytes": table, "peak_bytes": peak, "time_note": note,
    }  # fmt: skip


def _vi_time_note(prob: Problem, pairs_per_sweep: int) -> str:
    """What the state-action count says about VI's time, for the search the planner will run.

    The compiled path (with state constraints: on a grid without a periodic axis) finds each Bellman
    minimum by an exact branch and bound over action blocks (:mod:`vmcdp_cli.planning.kernels.vi_branch_bound`): it evaluates only the
    pairs of blocks whose lower bound can still beat the best total found, a number that depends on
    V and is known only once it runs. There the exhaustive count is an upper bound, and said so.
    """
    if prob.settings.backend == "numba" and (not prob.constraints or not prob.state_grid.periodic):
        return (
            f"each sweep evaluates at most {pairs_per_sweep:.3g} state-action pairs, the exhaustive scan's "
            "count (an upper bound: the branch-and-bound search skips the action blocks its bound rules out, "
            "how many depends on V); the number of sweeps is known only once it runs "
            "(vmcdp bench measures the time and reports the pairs visited beside the exhaustive count)"
        )
    return (
        f"each sweep visits {pairs_per_sweep:.3g} state-action pairs (exhaustive scan); "
        "the number of sweeps is known only once it runs (measure with vmcdp bench)"
    )


def available_memory() -> int | None:
    """MemAvailable from /proc/meminfo in bytes, when the platform has it."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_memory(estimates: dict[str, dict]) -> None:
    """Refuse (ConfigError) a method whose estimated peak exceeds the available memory."""
    avail = available_memory()
    if avail is None:  # no /proc/meminfo: refuse only what no machine has
        avail = 2**50
    problems = []
    for method, e in estimates.items():
        if int(e["peak_bytes"]) > avail:
            problems.append((
                "methods",
                f"{method} needs about {e['peak_bytes'] / 2**30:.3g} GiB at its peak but only "
                f"{avail / 2**30:.3g} GiB is available; use a coarser grid or a smaller solver.chunk_mib",
            ))
    if problems:
        raise ConfigError(problems)
