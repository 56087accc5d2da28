"""Built-in systems, looked up by name from configs."""

from vmcdp_cli.model.systems.base import ControlAffineSystem, wrap_angle
from vmcdp_cli.model.systems.linear import LinearSystem
from vmcdp_cli.model.systems.skid_steer import SkidSteer
from vmcdp_cli.model.systems.uav import UAVRates, inertia_matrix, inertia_params

__all__ = [
    "ControlAffineSystem",
    "LinearSystem",
    "SkidSteer",
    "UAVRates",
    "inertia_matrix",
    "inertia_params",
    "wrap_angle",
]
