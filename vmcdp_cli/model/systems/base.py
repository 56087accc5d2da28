"""Discrete-time control-affine systems ``x+ = F(x, theta) + G(x, theta) u`` (paper eq. 1).

A subclass gives the drift ``F`` and the input matrix ``G``; everything the
solvers and the adaptation rule need is derived here:

* the inverse-dynamics (ID) law, eq. 7: ``u = G^+(x) [x_target - F(x)]`` with the
  Moore-Penrose pseudo-inverse, then saturated to the control box;
* ``du/dtheta`` of the ID law of eq. 7 (before saturation, as in eq. 35), by
  central differences unless a subclass gives it analytically, and
  ``dx+/du = G``, both for eq. 40.

The parameter vector ``theta`` is always passed explicitly and never stored or
mutated: adaptation simply passes a new vector.

Planning space
--------------
Solvers grid, target and interpolate over the *planning coordinates*
``z = x[planning_dims]`` (all of the state unless a system says otherwise).
A system whose planning space is smaller than its state (the skid-steer vehicle
plans over position only) says how to lift a planning point to a full target
state (:meth:`target_state`) and which full state stands at a planning node
(:meth:`node_state`).

Compiled path
-------------
A system that provides ``kernel_spec()`` (a :class:`vmcdp_cli.model.codegen.KernelSpec`: ``@njit``
``make_aux``, ``id_step`` and ``node_state``, printed or imported by module path) runs every ID
planner in compiled code (:mod:`vmcdp_cli.planning.kernels.fastpath`); the built-ins, expression systems
and ``linear`` do. A subclass without one uses the numpy reference path.

Symbolic form
-------------
:meth:`ControlAffineSystem.symbolic_model` gives F and G as sympy expressions (for the LQR and NMPC
baselines); each built-in, linear and expression system writes its own, importing sympy only when it is
called. The base class refuses with a ConfigError naming the ``system`` field.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from vmcdp_cli.model.systems.symbolic import SymbolicModel


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


class ControlAffineSystem(ABC):
    """Base class of discrete-time control-affine systems.

    Subclasses set the class attributes (or instance attributes in ``__init__``)
    and implement :meth:`drift` and :meth:`input_matrix`.

    Attributes
    ----------
    state_names, control_names, param_names : tuple of str
    u_lower, u_upper : ndarray, shape (m,)
        The control box.
    dt : float
        Time step T.
    angle_dims : tuple of int
        State components that are angles; differences of them are wrapped.
    planning_dims : tuple of int
        State components the planner grids over.
    saturation : {"per_axis", "scale"}
        How the ID law brings its control into the box (:mod:`vmcdp_cli.model.saturation`).
    """

    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    param_names: tuple[str, ...]
    u_lower: np.ndarray
    u_upper: np.ndarray
    dt: float
    angle_dims: tuple[int, ...] = ()
    planning_dims: tuple[int, ...] | None = None
    #: How the ID law saturates (``solver.saturation``, see :mod:`vmcdp_cli.model.saturation`).
    saturation: str = "per_axis"
    #: Steps r of the ID law (``solver.id_steps`` resolved; 1 is the paper's eq. 7, see :mod:`vmcdp_cli.model.multistep`).
    id_steps: int = 1

    # ------------------------------------------------------------ required
    @abstractmethod
    def drift(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """F(x, theta); x of shape (N, n), returns (N, n)."""

    @abstractmethod
    def input_matrix(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """G(x, theta); x of shape (N, n), returns (N, n, m)."""

    # ------------------------------------------------------------- sizes
    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def m(self) -> int:
        return len(self.control_names)

    @property
    def p(self) -> int:
        return len(self.param_names)

    @property
    def plan_dims(self) -> tuple[int, ...]:
        return tuple(range(self.n)) if self.planning_dims is None else tuple(self.planning_dims)

    # ----------------------------------------------------- derived pieces
    def input_matrix_pinv(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Moore-Penrose inverse G^+(x, theta), shape (N, m, n)."""
        return np.linalg.pinv(self.input_matrix(x, theta))

    def state_difference(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``a - b`` with angle components wrapped to (-pi, pi]."""
        d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
        if self.angle_dims:
            d = d.copy()
            idx = list(self.angle_dims)
            d[..., idx] = wrap_angle(d[..., idx])
        return d

    def step(self, x: np.ndarray, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """One step of eq. 1 for a batch: x (N, n), u (N, m), returns (N, n)."""
        x = np.atleast_2d(x)
        u = np.atleast_2d(u)
        g = self.input_matrix(x, theta)
        return self.drift(x, theta) + np.einsum("kij,kj->ki", g, u)

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """Clip controls to the box [u_lower, u_upper]."""
        return np.clip(u, self.u_lower, self.u_upper)

    def saturate_id(self, u_raw: np.ndarray) -> np.ndarray:
        """The ID law's saturation of ``u_raw`` (N, m): :attr:`saturation` (per-axis clipping or scaling)."""
        from vmcdp_cli.model.saturation import saturate

        return saturate(u_raw, self.u_lower, self.u_upper, self.saturation)

    def admissible(self, u: np.ndarray, rtol: float = 1e-12) -> np.ndarray:
        """Whether each control lies in the box, shape (...,)."""
        slack = rtol * np.maximum(1.0, np.abs(self.u_upper - self.u_lower))
        return np.all((u >= self.u_lower - slack) & (u <= self.u_upper + slack), axis=-1)

    def max_plan_step(self) -> float:
        """An upper bound on the planning-coordinate distance one step can cover, under any state and control.

        Only the lookahead's pruning uses it (with the minimum-time cost, a candidate ``d`` away needs at
        least ``d / max_plan_step`` steps), so it must never be too small; ``inf`` (the default) means no
        bound is known and prunes as before. Expression and linear systems derive theirs from F and G
        (:mod:`vmcdp_cli.expr.step_reach`); a built-in system states its own.
        """
        return float("inf")

    def project(self, x: np.ndarray) -> np.ndarray:
        """Planning coordinates z of full states, shape (..., k)."""
        index = self.__dict__.get("_plan_index")
        if index is None:  # cached: project runs every planning step
            index = self.__dict__["_plan_index"] = np.asarray(self.plan_dims, dtype=np.intp)
        return np.asarray(x)[..., index]

    def target_state(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Full target state for planning point(s) ``z`` seen from state(s) ``x``.

        The default, for systems that plan over their whole state, is ``z`` itself.
        """
        if len(self.plan_dims) != self.n:
            raise NotImplementedError(f"{type(self).__name__} must define target_state")
        return np.broadcast_to(np.asarray(z, dtype=float), np.broadcast_shapes(np.shape(x), np.shape(z)))

    def node_state(self, z: np.ndarray, z_goal: np.ndarray) -> np.ndarray:
        """Full state standing at planning node(s) ``z`` while heading for ``z_goal``."""
        if len(self.plan_dims) != self.n:
            raise NotImplementedError(f"{type(self).__name__} must define node_state")
        return np.asarray(z, dtype=float)

    def inverse_dynamics(self, x: np.ndarray, x_target: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Unsaturated ID control of eq. 7, ``G^+ [x_target - F(x)]``, shape (N, m).

        With :attr:`id_steps` ``r > 1``, the first control of the r-step law (:mod:`vmcdp_cli.model.multistep`).
        """
        x = np.atleast_2d(x)
        if self.id_steps > 1:
            from vmcdp_cli.model.multistep import first_control

            return first_control(self, x, x_target, theta, self.id_steps)
        x_target = np.broadcast_to(x_target, x.shape)
        diff = self.state_difference(x_target, self.drift(x, theta))
        return np.einsum("kij,kj->ki", self.input_matrix_pinv(x, theta), diff)

    def id_control(self, x: np.ndarray, z: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Saturated ID control toward planning point(s) ``z``.

        Returns
        -------
        u : ndarray, shape (N, m)
            Saturated control.
        u_raw : ndarray, shape (N, m)
            The unsaturated eq. 7 control.
        """
        x = np.atleast_2d(x)
        u_raw = self.inverse_dynamics(x, self.target_state(x, z), theta)
        return self.saturate_id(u_raw), u_raw

    # --------------------------------------------------- adaptation pieces
    def control_param_jacobian(self, x: np.ndarray, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``du/dtheta`` of the eq. 7 ID law toward ``z`` (eq. 35, before saturation), shape (m, p).

        Central differences; a subclass may override with an analytic form.
        """
        theta = np.asarray(theta, dtype=float)
        jac = np.zeros((self.m, self.p))
        for k in range(self.p):
            h = 1e-6 * max(1.0, abs(theta[k]))
            tp = theta.copy()
            tm = theta.copy()
            tp[k] += h
            tm[k] -= h
            up = self.id_control(x, z, tp)[1][0]
            um = self.id_control(x, z, tm)[1][0]
            jac[:, k] = (up - um) / (2.0 * h)
        return jac

    def state_jacobian(self, x: np.ndarray, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``d(F + G u)/dx`` at states x (N, n) and controls u (N, m), shape (N, n, n).

        Central differences; subclasses with a model in closed form override it (linear, expression).
        """
        x = np.atleast_2d(np.asarray(x, dtype=float))
        u = np.broadcast_to(np.atleast_2d(np.asarray(u, dtype=float)), (x.shape[0], self.m))
        out = np.empty((x.shape[0], self.n, self.n))
        for i in range(self.n):
            h = 1e-6 * np.maximum(1.0, np.abs(x[:, i]))
            xp, xm = x.copy(), x.copy()
            xp[:, i] += h
            xm[:, i] -= h
            out[:, :, i] = (self.step(xp, u, theta) - self.step(xm, u, theta)) / (2.0 * h[:, None])
        return out

    def param_derivatives(self, x: np.ndarray, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dF/dtheta (n, p) and dG/dtheta (n, m, p) at one state ``x`` (1, n); central differences here."""
        x = np.atleast_2d(np.asarray(x, dtype=float))[:1]
        theta = np.asarray(theta, dtype=float)
        df, dg = np.zeros((self.n, self.p)), np.zeros((self.n, self.m, self.p))
        for k in range(self.p):
            h = 1e-6 * max(1.0, abs(theta[k]))
            tp, tm = theta.copy(), theta.copy()
            tp[k] += h
            tm[k] -= h
            df[:, k] = (self.drift(x, tp)[0] - self.drift(x, tm)[0]) / (2.0 * h)
            dg[:, :, k] = (self.input_matrix(x, tp)[0] - self.input_matrix(x, tm)[0]) / (2.0 * h)
        return df, dg

    def state_control_jacobian(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """``dx+/du = G(x, theta)``, shape (n, m)."""
        return self.input_matrix(np.atleast_2d(x), theta)[0]

    # ---------------------------------------------------- symbolic form
    def symbolic_model(self) -> SymbolicModel:
        """F and G as sympy expressions (:class:`~vmcdp_cli.model.systems.symbolic.SymbolicModel`).

        The built-in, linear and expression systems give theirs; LQR and NMPC need it.

        Raises
        ------
        ConfigError
            The system has no symbolic form (a Python subclass written outside vmcdp).
        """
        from vmcdp_cli.errors import ConfigError

        raise ConfigError.single(
            "system", f"{type(self).__name__} has no symbolic model, which lqr and nmpc need; "
            "define the system with kind: expression instead"
        )  # fmt: skip

    def params_admissible(self, theta: np.ndarray) -> tuple[bool, str]:
        """Physical admissibility of a parameter vector; ``(ok, reason)``."""
        if not np.all(np.isfinite(theta)):
            return False, "non-finite estimate"
        return True, ""
