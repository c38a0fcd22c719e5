"""The vehicle a run's settings name: the vehicle file (the shipped one by default) with the
settings' single-coefficient overrides applied."""

from __future__ import annotations

from auvtune.model.vehicle import Vehicle, load_vehicle
from auvtune.settings import RunSettings

__all__ = ["load_vehicle_for"]


def load_vehicle_for(settings: RunSettings) -> Vehicle:
    """The settings' vehicle file with their single-coefficient overrides applied.

    Raises
    ------
    ConfigError
        For a missing or invalid vehicle file, or an override of no coefficient.
    """
    return load_vehicle(settings.vehicle).with_overrides(settings.vehicle_overrides)
