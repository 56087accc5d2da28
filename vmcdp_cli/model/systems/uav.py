"""UAV body-rate dynamics, paper eq. 47: ``w+ = w - T I^-1 (w x I w) + T I^-1 u``.

The uncertain parameters are the six unique entries of the symmetric inertia
``I``, ordered ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` in kg m^2.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vmcdp_cli.model.saturation import scale_into_box
from vmcdp_cli.model.systems.base import ControlAffineSystem


@njit(cache=True)
def _uav_scale(u, aux):
    """``scale`` saturation of ``u`` into the symmetric box ``|u_i| <= aux[1 + i]`` (its own function, so
    that the per-axis path of :func:`_uav_id_step` allocates nothing)."""
    hi = aux[1:4]
    scale_into_box(u, -hi, hi, np.zeros(3))


@njit(cache=True)
def _uav_id_step(x, z, aux, u, xn):
    """Compiled eq. 7 + saturation + eq. 47 step; aux = [T, u_max (3), I (9), I^-1 (9), scale (1)].

    ``aux[22]`` is 1.0 for ``scale`` saturation (about the origin: the box is symmetric), else 0.0.
    """
    dt = aux[0]
    iw0 = aux[4] * x[0] + aux[5] * x[1] + aux[6] * x[2]
    iw1 = aux[7] * x[0] + aux[8] * x[1] + aux[9] * x[2]
    iw2 = aux[10] * x[0] + aux[11] * x[1] + aux[12] * x[2]
    g0 = x[1] * iw2 - x[2] * iw1
    g1 = x[2] * iw0 - x[0] * iw2
    g2 = x[0] * iw1 - x[1] * iw0
    d0, d1, d2 = (z[0] - x[0]) / dt, (z[1] - x[1]) / dt, (z[2] - x[2]) / dt
    raw0 = aux[4] * d0 + aux[5] * d1 + aux[6] * d2 + g0
    raw1 = aux[7] * d0 + aux[8] * d1 + aux[9] * d2 + g1
    raw2 = aux[10] * d0 + aux[11] * d1 + aux[12] * d2 + g2
    if aux[22] != 0.0:
        u[0], u[1], u[2] = raw0, raw1, raw2
        _uav_scale(u, aux)
    else:
        u[0] = min(max(raw0, -aux[1]), aux[1])
        u[1] = min(max(raw1, -aux[2]), aux[2])
        u[2] = min(max(raw2, -aux[3]), aux[3])
    r0, r1, r2 = u[0] - g0, u[1] - g1, u[2] - g2
    xn[0] = x[0] + dt * (aux[13] * r0 + aux[14] * r1 + aux[15] * r2)
    xn[1] = x[1] + dt * (aux[16] * r0 + aux[17] * r1 + aux[18] * r2)
    xn[2] = x[2] + dt * (aux[19] * r0 + aux[20] * r1 + aux[21] * r2)


@njit(cache=True)
def _uav_node_state(z, z_goal, aux, x):
    for a in range(3):
        x[a] = z[a]


@njit(cache=True)
def _uav_make_aux(theta, consts):
    """The aux array of :func:`_uav_id_step` from theta (6,) and consts = [T, u_max (3), scale]."""
    inertia = np.empty((3, 3))
    inertia[0, 0], inertia[1, 1], inertia[2, 2] = theta[0], theta[1], theta[2]
    inertia[0, 1] = inertia[1, 0] = theta[3]
    inertia[0, 2] = inertia[2, 0] = theta[4]
    inertia[1, 2] = inertia[2, 1] = theta[5]
    inv = np.linalg.inv(inertia)
    aux = np.empty(23)
    for a in range(4):
        aux[a] = consts[a]
    aux[22] = consts[4]
    for i in range(3):
        for j in range(3):
            aux[4 + 3 * i + j] = inertia[i, j]
            aux[13 + 3 * i + j] = inv[i, j]
    return aux

#: Symmetric basis matrices E_k with I = sum_k theta_k E_k.
_BASIS = np.zeros((6, 3, 3))
for _k, (_i, _j) in enumerate([(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]):
    _BASIS[_k, _i, _j] = _BASIS[_k, _j, _i] = 1.0


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (N, 3) arrays (faster than np.cross for tall arrays)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def inertia_matrix(theta: np.ndarray) -> np.ndarray:
    """Symmetric inertia (3, 3) from its six unique entries."""
    return np.tensordot(np.asarray(theta, dtype=float), _BASIS, axes=1)


def inertia_params(inertia: np.ndarray) -> np.ndarray:
    """The six unique entries (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of a symmetric inertia."""
    a = np.asarray(inertia, dtype=float)
    return np.array([a[0, 0], a[1, 1], a[2, 2], a[0, 1], a[0, 2], a[1, 2]])


class UAVRates(ControlAffineSystem):
    """Angular-rate dynamics of a rigid body under torque input (Example 1)."""

    state_names = ("wx", "wy", "wz")
    control_names = ("ux", "uy", "uz")
    param_names = ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")

    def __init__(self, dt: float = 0.1, u_max: float | list[float] = 0.8, saturation: str = "per_axis"):
        self.dt = float(dt)
        self.saturation = saturation
        self.u_upper = np.broadcast_to(np.asarray(u_max, dtype=float), (3,)).copy()
        self.u_lower = -self.u_upper

    def drift(self, x, theta):
        x = np.atleast_2d(x)
        inertia = inertia_matrix(theta)
        inv = np.linalg.inv(inertia)  # symmetric, so row vectors can be multiplied on the right
        return x - self.dt * (_cross(x, x @ inertia) @ inv)

    def input_matrix(self, x, theta):
        x = np.atleast_2d(x)
        g = self.dt * np.linalg.inv(inertia_matrix(theta))
        return np.broadcast_to(g, (x.shape[0], 3, 3))

    def input_matrix_pinv(self, x, theta):
        x = np.atleast_2d(x)
        return np.broadcast_to(inertia_matrix(theta) / self.dt, (x.shape[0], 3, 3))

    def step(self, x, u, theta):
        # F + G u with the state-independent G = T I^-1, as one matrix product per batch
        x = np.atleast_2d(x)
        inertia = inertia_matrix(theta)
        inv = np.linalg.inv(inertia)
        return x + self.dt * ((np.atleast_2d(u) - _cross(x, x @ inertia)) @ inv)

    def inverse_dynamics(self, x, x_target, theta):
        # G^+ [x_t - F] = I (x_t - w) / T + w x (I w): exact, no solve needed.
        x = np.atleast_2d(x)
        inertia = inertia_matrix(theta)
        return (np.asarray(x_target) - x) @ inertia / self.dt + _cross(x, x @ inertia)

    def control_param_jacobian(self, x, z, theta):
        w = np.atleast_2d(x)[0]
        z = np.asarray(z, dtype=float).reshape(-1)
        # u is linear in I: du/dtheta_k = E_k (z - w) / T + w x (E_k w)
        return (_BASIS @ (z - w)).T / self.dt + np.cross(w, _BASIS @ w).T

    def kernel_spec(self):
        """The compiled path's view of the system (see :class:`vmcdp_cli.model.codegen.KernelSpec`)."""
        from vmcdp_cli.model import saturation
        from vmcdp_cli.model.codegen import KernelSpec, builtin_system_source

        src = builtin_system_source(__name__, "_uav_id_step", "_uav_node_state", "_uav_make_aux")
        scale = float(self.saturation == "scale")
        return KernelSpec(src, (__file__, saturation.__file__), np.array([self.dt, *self.u_upper, scale]))

    def symbolic_model(self):
        """Eq. 47 as sympy: ``w+ = w - T I^-1 (w x I w) + T I^-1 u``, I symmetric from (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)."""
        import sympy as sp

        from vmcdp_cli.model.systems.symbolic import SymbolicModel, real_symbols

        n, m, p, dt = self.n, self.m, self.p, sp.Float(self.dt)
        x, u, theta = real_symbols("x", n), real_symbols("u", m), real_symbols("theta", p)
        ixx, iyy, izz, ixy, ixz, iyz = theta
        inertia = sp.Matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        inv = inertia.adjugate() / inertia.det()
        w = sp.Matrix(x)
        drift = w - dt * inv * w.cross(inertia * w)
        g = dt * inv
        return SymbolicModel(x, u, theta, sp.Matrix(drift).reshape(n, 1), sp.Matrix(g).reshape(n, m))

    def params_admissible(self, theta):
        ok, why = super().params_admissible(theta)
        if not ok:
            return ok, why
        eig = np.linalg.eigvalsh(inertia_matrix(theta))
        if eig[0] <= 0.0:
            return False, f"inertia not positive definite (smallest eigenvalue {eig[0]:.3g})"
        return True, ""
