"""Stress assessment (paper Sec. 5): pressures and an analytical per-part stress.

Method
------
- Static pressure ``P_s = rho g h`` (Eq. 57); dynamic pressure ``P_d = rho v^2 / 2``
  (Eq. 58 with its square restored, model-notes erratum 10).
- Hull: thin-walled cylinder under external pressure, hoop stress
  ``sigma = (P_s + P_d) D / (2 t)`` (Roark, thin-walled pressure vessels).
- Fins: cantilever foil of span s, chord c, thickness t carrying its maximum actuator
  force F uniformly along the span; root bending stress ``M / Z`` with ``M = F s / 2`` and
  the elliptical-section modulus ``Z = pi c t^2 / 32``, plus the all-round pressure
  ``P_s + P_d``.
- Total: the sum over parts, as the paper reports it (52.08 MPa); the margin compares it
  with the lower bound of the material's allowable range (conservative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from auvtune.errors import ConfigError
from auvtune.limits import MAX_CURRENT_SPEED, MAX_DEPTH, MAX_SPEED_REFERENCE
from auvtune.vehicle import Vehicle

__all__ = ["MATERIALS", "PAPER_STRESS_MPA", "Material", "StressReport", "assess_stress"]


@dataclass(frozen=True)
class Material:
    """Allowable stress range of a structural material [MPa]."""

    name: str
    allowable_min_mpa: float
    allowable_max_mpa: float
    source: str


MATERIALS = {
    "aluminium": Material(
        "aluminium alloy",
        240.0,
        503.0,
        "yield of 6061-T6-class (about 240 MPa) to 7075-T6 (503 MPa) alloys; the paper's "
        "Sec. 7.1 range is garbled",
    ),
    "titanium": Material("titanium alloy", 240.0, 1400.0, "paper Sec. 7.1 (240-1400 MPa)"),
}

PAPER_STRESS_MPA = {"hull": 47.62, "caudal": 3.15, "dorsal": 0.63, "pectoral": 0.68, "total": 52.08}


@dataclass(frozen=True)
class StressReport:
    """Pressures [Pa] and stresses [MPa] of one load case."""

    depth_m: float
    speed_m_s: float
    material: Material
    static_pressure_pa: float
    dynamic_pressure_pa: float
    part_stress_mpa: dict[str, float]
    total_mpa: float
    margin_mpa: float
    safety_factor: float
    within_allowable: bool


def _fin_stress(force: float, span: float, chord: float, thickness: float) -> float:
    moment = force * span / 2
    modulus = math.pi * chord * thickness**2 / 32
    return moment / modulus


def assess_stress(
    vehicle: Vehicle,
    *,
    depth: float = 40.0,
    speed: float | None = None,
    current: float = 0.0,
    material: str = "aluminium",
) -> StressReport:
    """Assess the stress of hull and fins at a depth and speed.

    Parameters
    ----------
    vehicle : Vehicle
    depth : float
        Water column above the vehicle [m], >= 0.
    speed : float, optional
        Vehicle speed [m/s], >= 0; the cruise speed by default.
    current : float
        Current speed added to the vehicle's [m/s], >= 0.
    material : str
        A key of :data:`MATERIALS`.
    """
    speed = vehicle.environment.cruise_speed if speed is None else speed
    for label, value, unit, most in (("depth", depth, "m", MAX_DEPTH),
                                     ("speed", speed, "m/s", MAX_SPEED_REFERENCE),
                                     ("current", current, "m/s", MAX_CURRENT_SPEED)):
        if not math.isfinite(value) or value < 0:
            raise ConfigError(f"{label} must be a number >= 0 {unit}, got {value:g}")
        if value > most:
            raise ConfigError(f"{label} must be at most {most:g} {unit} (see README, Limits), "
                              f"got {value:g}")
    if material not in MATERIALS:
        raise ConfigError(f"unknown material {material!r}: expected one of {', '.join(MATERIALS)}")
    rho, g = vehicle.environment.water_density, vehicle.environment.gravity
    flow = speed + current
    p_s = rho * g * depth
    p_d = 0.5 * rho * flow**2
    pressure = p_s + p_d
    hull = vehicle.hull
    caudal, dorsal, pectoral = vehicle.caudal_fin, vehicle.dorsal_fin, vehicle.pectoral_fin
    parts = {
        "hull": pressure * hull.diameter / (2 * hull.wall_thickness),
        "caudal": _fin_stress(caudal.max_force, caudal.span, caudal.chord, caudal.max_thickness)
        + pressure,
        "dorsal": _fin_stress(dorsal.max_force, dorsal.span, dorsal.chord, dorsal.max_thickness)
        + pressure,
        "pectoral": _fin_stress(
            pectoral.max_force, pectoral.span, pectoral.chord, pectoral.max_thickness
        )
        + pressure,
    }
    parts_mpa = {name: value / 1e6 for name, value in parts.items()}
    total = sum(parts_mpa.values())
    chosen = MATERIALS[material]
    return StressReport(
        depth_m=depth,
        speed_m_s=flow,
        material=chosen,
        static_pressure_pa=p_s,
        dynamic_pressure_pa=p_d,
        part_stress_mpa=parts_mpa,
        total_mpa=total,
        margin_mpa=chosen.allowable_min_mpa - total,
        safety_factor=chosen.allowable_min_mpa / total,
        within_allowable=total < chosen.allowable_min_mpa,
    )
