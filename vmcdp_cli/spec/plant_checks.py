"""The cross-field rules of the ``plant:`` section (issue 27), on the system the spec built.

A gymnasium plant is checked by opening its environment once (gymnasium installed, a registered id,
arguments ``gymnasium.make`` accepts, 1-D box spaces, maps of the right lengths whose expressions parse)
and closing it again; the closed loop opens its own.
"""

from __future__ import annotations

from vmcdp_cli.errors import ConfigError
from vmcdp_cli.model.plant import GymPlant
from vmcdp_cli.model.systems.base import ControlAffineSystem
from vmcdp_cli.spec.build import plant_settings
from vmcdp_cli.spec.schema import ConfigSpec, ExpressionSystemSpec


def plant_problems(spec: ConfigSpec, system: ControlAffineSystem) -> list[tuple[str, str]]:
    """Every problem of ``spec.plant`` as (field path, message); none for ``kind: model``.

    Parameters
    ----------
    spec : ConfigSpec
    system : ControlAffineSystem
        The system built from ``spec`` (its state and control names size the maps).
    """
    settings = plant_settings(spec)
    if settings is None:
        return []
    constants = spec.system.constants if isinstance(spec.system, ExpressionSystemSpec) else {}
    try:
        plant = GymPlant(settings, system.state_names, system.control_names, constants)
    except ConfigError as exc:
        return list(exc.problems)
    try:
        out = []
        if plant.dt is not None and abs(plant.dt - spec.simulation.dt) > 1e-12 * max(1.0, plant.dt):
            out.append(("simulation.dt", f"is {spec.simulation.dt:g} s but {settings.env_id} steps {plant.dt:g} s; the model "
                        "must step as the environment does"))  # fmt: skip
        return out
    finally:
        plant.close()
