"""Built-in systems, looked up by name from configs."""

from .base import ControlAffineSystem, wrap_angle
from .linear import LinearSystem
from .skid_steer import SkidSteer
from .uav import UAVRates, inertia_matrix, inertia_params

__all__ = [
    "ControlAffineSystem",
    "LinearSystem",
    "SkidSteer",
    "UAVRates",
    "inertia_matrix",
    "inertia_params",
    "wrap_angle",
]
