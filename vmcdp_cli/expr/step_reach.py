"""How far one step can move the planning coordinates, derived from a system's expressions.

The minimum-time lookahead bound (:func:`vmcdp_cli.planning.kernels.template.lookahead_kernel`)
needs an upper bound ``s`` on the planning-coordinate distance of one step, under every state,
every parameter estimate and every admissible control: a candidate ``d`` away then needs at least
``ceil((d - reach_tol) / s)`` steps. Built-in systems state theirs
(:meth:`vmcdp_cli.model.systems.base.ControlAffineSystem.max_plan_step`); a system written in YAML gets
its bound here, from its own expressions, so that it prunes exactly as a built-in one does.

For a planning coordinate ``p`` the displacement of one step is
``F_p(x, theta) - x_p + sum_j G_pj(x, theta) u_j``, so by the triangle inequality

    |step_p| <= sup |F_p - x_p| + sum_j sup |G_pj| * max(|u_lower_j|, |u_upper_j|)

and the distance moved is at most the Euclidean norm of these component bounds (a wrapped
angle difference is never longer than the raw one). Each ``sup`` is taken over all real values
of every state and parameter by sympy's interval arithmetic (``AccumBounds``), which over-
approximates. It is trusted only for trees built from numbers, symbols, sums, products,
non-negative integer powers, ``sin`` and ``cos`` (the functions sympy encloses);
any other tree, or an unbounded result, gives ``inf`` (no bound: the lookahead prunes with V
alone, exactly as before). A bound that is only loose costs pruning, never the exact winner.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from vmcdp_cli.expr._lazy import sympy as sp


def _trusted(expr) -> bool:
    """Whether every node of ``expr`` is one whose interval evaluation is known to enclose it."""
    bounded = (sp.sin, sp.cos)
    for node in sp.preorder_traversal(expr):
        if node.is_Number or node.is_Symbol or node.is_Add or node.is_Mul:
            continue
        if node.is_Pow and node.exp.is_Integer and node.exp >= 0:
            continue
        if isinstance(node, bounded):
            continue
        return False
    return True


def sup_abs(expr) -> float:
    """An upper bound of ``|expr|`` over all real values of its symbols (``inf`` if none is known)."""
    expr = sp.sympify(expr)
    if not expr.free_symbols:
        value = complex(expr)
        return abs(value.real) if value.imag == 0 else math.inf
    if not _trusted(expr):
        return math.inf
    whole_line = sp.AccumBounds(-sp.oo, sp.oo)
    try:
        enclosure = expr.subs({s: whole_line for s in expr.free_symbols})
    except (TypeError, ValueError, ArithmeticError):
        return math.inf
    if isinstance(enclosure, sp.AccumBounds):
        low, high = enclosure.min, enclosure.max
    elif enclosure.is_Number:
        low = high = enclosure
    else:
        return math.inf
    if not (low.is_finite and high.is_finite):
        return math.inf
    return max(abs(float(low)), abs(float(high)))


def plan_step_bound(drift: Sequence, input_matrix: Sequence[Sequence], states: Sequence, plan_dims: Sequence[int],
                    u_lower: np.ndarray, u_upper: np.ndarray) -> float:  # fmt: skip
    """Upper bound of the planning-coordinate distance of one step ``x+ = F + G u`` (see the module docstring).

    Parameters
    ----------
    drift : sequence of sympy expressions, length n
        ``F(x, theta)``.
    input_matrix : sequence of rows, shape (n, m)
        ``G(x, theta)`` as sympy expressions.
    states : sequence of sympy symbols, length n
        The state symbols, in order.
    plan_dims : sequence of int
        The planning coordinates.
    u_lower, u_upper : ndarray, shape (m,)
        The control box.

    Returns
    -------
    float
        The bound, ``inf`` where some term has no known bound.
    """
    reach = np.maximum(np.abs(np.asarray(u_lower, float)), np.abs(np.asarray(u_upper, float)))
    total = 0.0
    for p in plan_dims:
        component = sup_abs(sp.sympify(drift[p]) - states[p])
        for j, entry in enumerate(input_matrix[p]):
            if reach[j] > 0.0:
                component += sup_abs(entry) * float(reach[j])
        if not math.isfinite(component):
            return math.inf
        total += component * component
    return math.sqrt(total)
