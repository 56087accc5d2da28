"""A system's model as formulas: what each system hands to the symbolic baselines and to the code printers.

* :class:`SymbolicModel`: ``x+ = F(x, theta) + G(x, theta) u`` as sympy matrices over real symbols
  ``x_i``, ``u_j``, ``theta_k``; every system that has one returns it from
  :meth:`~vmcdp_cli.model.systems.base.ControlAffineSystem.symbolic_model` (LQR differentiates it,
  NMPC translates it to CasADi, :mod:`vmcdp_cli.planning.baselines.symbolic`).
* :class:`SystemTrees`: the expression trees a system defined by formulas (an expression or linear
  system) is printed from, with their parameter derivatives; the numba kernels
  (:mod:`vmcdp_cli.model.codegen`) and the C export (:mod:`vmcdp_cli.export.model_c`) print the same trees.

sympy is imported on first use only (:mod:`vmcdp_cli.expr._lazy`): a run of a built-in system never
builds either.
"""

from __future__ import annotations

from dataclasses import dataclass

from vmcdp_cli.expr._lazy import sympy as sp


def real_symbols(prefix: str, count: int) -> tuple:
    """``(prefix_0, ..., prefix_{count-1})`` as real sympy symbols (so that ``|.|`` differentiates to ``sign``)."""
    return tuple(sp.Symbol(f"{prefix}_{i}", real=True) for i in range(count))


@dataclass(frozen=True)
class SymbolicModel:
    """``x+ = F(x, theta) + G(x, theta) u`` as sympy expressions.

    Attributes
    ----------
    x : tuple of sympy.Symbol, length n
    u : tuple of sympy.Symbol, length m
    theta : tuple of sympy.Symbol, length p
    drift : sympy.Matrix, shape (n, 1)
        F(x, theta).
    input_matrix : sympy.Matrix, shape (n, m)
        G(x, theta).
    """

    x: tuple
    u: tuple
    theta: tuple
    drift: sp.Matrix
    input_matrix: sp.Matrix

    @property
    def next_state(self) -> sp.Matrix:
        """F + G u, shape (n, 1)."""
        return self.drift + self.input_matrix * sp.Matrix(self.u)

    def state_jacobian(self) -> sp.Matrix:
        """d(F + G u)/dx, shape (n, n), analytic."""
        return self.next_state.jacobian(sp.Matrix(self.x))


@dataclass(frozen=True)
class SystemTrees:
    """The expression trees of a system written as formulas, as the code printers take them.

    Attributes
    ----------
    x : sequence of sympy.Symbol, length n
        The state symbols the trees are written over.
    theta : sequence of sympy.Symbol, length p
        The parameter symbols.
    drift : list of n trees
        F(x, theta).
    input_matrix : n lists of m trees
        G(x, theta).
    drift_param_derivatives : n lists of p trees
        dF/dtheta.
    input_param_derivatives : n lists of m lists of p trees
        dG/dtheta.
    """

    x: list
    theta: list
    drift: list
    input_matrix: list
    drift_param_derivatives: list
    input_param_derivatives: list

    def symbolic_model(self, m: int) -> SymbolicModel:
        """The trees moved onto the real symbols of :class:`SymbolicModel`, with ``m`` control symbols."""
        n, p = len(self.drift), len(self.theta)
        x, u, theta = real_symbols("x", n), real_symbols("u", m), real_symbols("theta", p)
        swap = dict(zip(self.x, x)) | dict(zip(self.theta, theta))
        drift = sp.Matrix([sp.sympify(f).xreplace(swap) for f in self.drift])
        g = sp.Matrix([[sp.sympify(e).xreplace(swap) for e in row] for row in self.input_matrix])
        return SymbolicModel(x, u, theta, sp.Matrix(drift).reshape(n, 1), sp.Matrix(g).reshape(n, m))
