"""Skid-steer vehicle, point-mass model of paper eq. 50 (Example 2).

``x+ = x + T V cos(h)``, ``y+ = y + T V sin(h)``, ``h+ = h + T (omega + b_c)``
with state ``(x, y, h)``, control ``(V, omega)`` and the input bias ``b_c`` as the
one uncertain parameter. The planner works over position only: a planning point
``p`` is lifted to the full target ``(p, bearing(x -> p))``, so the ID law
re-aims at the point at every step.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vmcdp_cli.model.angles import wrap as _wrap
from vmcdp_cli.model.saturation import scale_into_box
from vmcdp_cli.model.systems.base import ControlAffineSystem




@njit(cache=True, inline="always")
def _coincide(dx, dy):
    """``np.hypot(dx, dy) < 1e-12`` without the hypot call in the usual case (hypot >= max(|dx|, |dy|))."""
    if abs(dx) >= 1e-12 or abs(dy) >= 1e-12:
        return False
    return np.hypot(dx, dy) < 1e-12


@njit(cache=True)
def _skid_scale(u, vmax, omax):
    """``scale`` saturation of ``u`` into ``[0, V_max] x [-omega_max, omega_max]`` about the box centre (its
    own function, so that the per-axis path of the ID step allocates nothing)."""
    scale_into_box(u, np.array([0.0, -omax]), np.array([vmax, omax]), np.array([0.5 * vmax, 0.0]))


@njit(cache=True, inline="always")
def _skid_id_step(x, z, aux, u, xn):
    """Compiled ID law toward a planar point + saturation + eq. 50 step; aux = [T, V_max, omega_max, b, scale].

    ``aux[4]`` is 1.0 for ``scale`` saturation (about the box centre (V_max / 2, 0): V = 0 is on the box's
    boundary), else 0.0.
    """
    dt, vmax, omax, b = aux[0], aux[1], aux[2], aux[3]
    dx, dy = z[0] - x[0], z[1] - x[1]
    head = x[2] if _coincide(dx, dy) else np.arctan2(dy, dx)
    c, s = np.cos(x[2]), np.sin(x[2])
    v_raw = (dx * c + dy * s) / dt
    w_raw = _wrap(head - (x[2] + dt * b)) / dt
    if aux[4] != 0.0:
        u[0], u[1] = v_raw, w_raw
        _skid_scale(u, vmax, omax)
    else:
        u[0] = min(max(v_raw, 0.0), vmax)
        u[1] = min(max(w_raw, -omax), omax)
    xn[0] = x[0] + dt * u[0] * c
    xn[1] = x[1] + dt * u[0] * s
    xn[2] = x[2] + dt * (u[1] + b)


@njit(cache=True)
def _skid_node_state(z, z_goal, aux, x):
    x[0], x[1] = z[0], z[1]
    dx, dy = z_goal[0] - z[0], z_goal[1] - z[1]
    x[2] = 0.0 if _coincide(dx, dy) else np.arctan2(dy, dx)


@njit(cache=True)
def _skid_make_aux(theta, consts):
    """aux = [T, V_max, omega_max, b_c, scale] from theta (1,) and consts = [T, V_max, omega_max, scale]."""
    return np.array([consts[0], consts[1], consts[2], theta[0], consts[3]])


def bearing(frm: np.ndarray, to: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Bearing atan2 from planar point(s) ``frm`` to ``to``; ``fallback`` where they coincide."""
    d = np.asarray(to, dtype=float) - np.asarray(frm, dtype=float)
    same = np.hypot(d[..., 0], d[..., 1]) < 1e-12
    return np.where(same, fallback, np.arctan2(d[..., 1], d[..., 0]))


class SkidSteer(ControlAffineSystem):
    """Planar vehicle with speed and turn-rate inputs and an additive turn-rate bias."""

    state_names = ("x", "y", "heading")
    control_names = ("V", "omega")
    param_names = ("b_c",)
    angle_dims = (2,)
    planning_dims = (0, 1)

    def __init__(self, dt: float = 0.1, v_max: float = 2.0, omega_max: float = np.deg2rad(30.0),
                 saturation: str = "per_axis"):  # fmt: skip
        self.dt = float(dt)
        self.saturation = saturation
        self.u_lower = np.array([0.0, -float(omega_max)])
        self.u_upper = np.array([float(v_max), float(omega_max)])

    def drift(self, x, theta):
        x = np.atleast_2d(x)
        out = x.copy()
        out[:, 2] = x[:, 2] + self.dt * float(np.asarray(theta).reshape(-1)[0])
        return out

    def input_matrix(self, x, theta):
        x = np.atleast_2d(x)
        g = np.zeros((x.shape[0], 3, 2))
        g[:, 0, 0] = self.dt * np.cos(x[:, 2])
        g[:, 1, 0] = self.dt * np.sin(x[:, 2])
        g[:, 2, 1] = self.dt
        return g

    def input_matrix_pinv(self, x, theta):
        # The columns of G are orthogonal with norm T, so G^+ = G^T / T^2.
        return np.swapaxes(self.input_matrix(x, theta), 1, 2) / self.dt**2

    def target_state(self, x, z):
        x = np.atleast_2d(x)
        z = np.broadcast_to(np.asarray(z, dtype=float), x[:, :2].shape)
        return np.column_stack([z, bearing(x[:, :2], z, x[:, 2])])

    def node_state(self, z, z_goal):
        z = np.atleast_2d(np.asarray(z, dtype=float))
        return np.column_stack([z, bearing(z, z_goal, np.zeros(len(z)))])

    def max_plan_step(self) -> float:
        """The position moves by T V (cos psi, sin psi) with 0 <= V <= V_max: at most T V_max per step."""
        return self.dt * float(self.u_upper[0])

    def kernel_spec(self):
        """The compiled path's view of the system (see :class:`vmcdp_cli.model.codegen.KernelSpec`)."""
        from vmcdp_cli.model import saturation
        from vmcdp_cli.model.codegen import KernelSpec, builtin_system_source

        src = builtin_system_source(__name__, "_skid_id_step", "_skid_node_state", "_skid_make_aux")
        scale = float(self.saturation == "scale")
        consts = np.array([self.dt, self.u_upper[0], self.u_upper[1], scale])
        return KernelSpec(src, (__file__, saturation.__file__), consts)

    def symbolic_model(self):
        """Eq. 50 as sympy: ``x+ = x + T V cos h``, ``y+ = y + T V sin h``, ``h+ = h + T (omega + b_c)``."""
        import sympy as sp

        from vmcdp_cli.model.systems.symbolic import SymbolicModel, real_symbols

        n, m, p, dt = self.n, self.m, self.p, sp.Float(self.dt)
        x, u, theta = real_symbols("x", n), real_symbols("u", m), real_symbols("theta", p)
        px, py, h = x
        drift = sp.Matrix([px, py, h + dt * theta[0]])
        g = sp.Matrix([[dt * sp.cos(h), 0], [dt * sp.sin(h), 0], [0, dt]])
        return SymbolicModel(x, u, theta, sp.Matrix(drift).reshape(n, 1), sp.Matrix(g).reshape(n, m))

    def control_param_jacobian(self, x, z, theta):
        # V does not depend on b_c; omega = wrap(bearing - h - T b_c) / T, so d omega / d b_c = -1.
        return np.array([[0.0], [-1.0]])
