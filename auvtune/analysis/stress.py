"""Structural assessment (paper Sec. 5): pressures, stresses and failure modes of hull and fins.

Method
------
- Static pressure ``P_s = rho g h`` (Eq. 57); dynamic pressure ``P_d = rho v^2 / 2``
  (Eq. 58 with its square restored, docs/model.md); the hull carries ``p = P_s + P_d``.
- Hull, yield: thin-walled cylinder hoop stress ``sigma = p D / (2 t)`` (Roark's Formulas
  for Stress and Strain, thin-walled pressure vessels) against the material's allowable
  stress (lower bound of its range).
- Hull, elastic buckling under external pressure, the larger of
  Windenburg & Trilling's approximation of von Mises' collapse pressure for a cylinder of
  unsupported length L between stiffening rings or end closures (Windenburg & Trilling
  1934, Trans. ASME 56:819)::

      p_WT = 2.42 E (t/D)^(5/2) / ((1 - nu^2)^(3/4) (L/D - 0.45 (t/D)^(1/2)))

  and the long-tube (two-lobe) limit it cannot fall below (Bresse-Bryan; Roark's Formulas for
  Stress and Strain, elastic stability of shells: thin tube under uniform lateral external
  pressure, very long)::

      p_long = E / (4 (1 - nu^2)) (t/r)^3 = 2 E / (1 - nu^2) (t/D)^3

  L is ``hull.ring_spacing`` when the vehicle file gives one (> 0), else the hull length.
  The formula is for a perfect shell; real shells collapse below it, so the verdict asks
  for a safety factor of :data:`BUCKLING_SAFETY_FACTOR`.
- Fins, bending: a cantilever foil of span s, chord c, thickness t carrying its peak
  hydrodynamic force uniformly along the span; root stress ``M / Z`` with ``M = F s / 2``
  and the elliptical-section modulus ``Z = pi c t^2 / 32``. The force is the amplitude of
  Theodorsen's lift for the fin's prescribed motion at its maximum frequency (Eqs. 1-5 and
  18), taking ``|C(k)| <= 1`` as an upper bound: with heave amplitude h0, pitch amplitude
  alpha0, half chord a, frequency w and flow speed U, ::

      F = 2 pi rho a U s (U alpha0 + w h0) + pi rho a^2 s (w^2 h0 + U w alpha0)

  The caudal fin's heave is its flapping roll amplitude times half its span (the
  mid-span arc). The all-round hydrostatic pressure adds no deviatoric stress to a solid
  fin (von Mises), so it is not added to the bending stress.
- Total: the sum over parts, as the paper reports it (52.08 MPa), kept for comparison.

Each mode has a safety factor (capacity over demand) and, for the hull, the depth at which
it would fail. The governing mode is the one with the smallest safety factor relative to
the factor it needs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from auvtune.model.vehicle import Vehicle
from auvtune.settings.options import StressSettings

_DEFAULTS = StressSettings.model_fields  # the command's defaults, written once

__all__ = [
    "BUCKLING_SAFETY_FACTOR",
    "MATERIALS",
    "PAPER_STRESS_MPA",
    "THIN_WALL_RATIO",
    "FailureMode",
    "Material",
    "StressReport",
    "assess_stress",
    "stress_data",
    "buckling_pressure",
    "fin_hydrodynamic_force",
]

# Required margin on the perfect-shell collapse pressure: test collapse pressures of
# machined cylinders scatter down to about 0.7 of von Mises' value (Windenburg & Trilling
# 1934), so 1.5 is asked for, as classification rules for pressure hulls do.
BUCKLING_SAFETY_FACTOR = 1.5
# above this wall thickness over radius the thin-wall hoop formula p D / (2 t) is an
# approximation (thick-walled Lame stress is higher at the bore), which the report says
THIN_WALL_RATIO = 0.1


@dataclass(frozen=True)
class Material:
    """Allowable stress range [MPa] and elastic constants of a structural material."""

    name: str
    allowable_min_mpa: float
    allowable_max_mpa: float
    source: str
    elastic_modulus_gpa: float
    poisson_ratio: float


MATERIALS = {
    "aluminium": Material(
        "aluminium alloy",
        240.0,
        503.0,
        "yield of 6061-T6-class (about 240 MPa) to 7075-T6 (503 MPa) alloys; the paper's "
        "Sec. 7.1 range is garbled (docs/errata.md#E17). E = 68.9 GPa, nu = 0.33 (6061-T6, "
        "ASM Handbook Vol. 2)",
        68.9,
        0.33,
    ),
    "titanium": Material("titanium alloy", 240.0, 1400.0,
                         "paper Sec. 7.1 (240-1400 MPa). E = 113.8 GPa, nu = 0.342 "
                         "(Ti-6Al-4V, ASM Handbook Vol. 2)", 113.8, 0.342),
}

PAPER_STRESS_MPA = {"hull": 47.62, "caudal": 3.15, "dorsal": 0.63, "pectoral": 0.68, "total": 52.08}


@dataclass(frozen=True)
class FailureMode:
    """One way the structure can fail.

    Attributes
    ----------
    name : str
    part : str
    demand, capacity : float
        Load and what the part can take, in ``unit`` (MPa for stresses, MPa for pressures).
    unit : str
    safety_factor : float
        capacity / demand.
    required_safety_factor : float
    failure_depth_m : float or None
        Depth at which demand reaches capacity (hull modes; None for fins).
    method : str
    safe : bool
        ``safety_factor >= required_safety_factor``.
    """

    name: str
    part: str
    demand: float
    capacity: float
    unit: str
    safety_factor: float
    required_safety_factor: float
    failure_depth_m: float | None
    method: str
    safe: bool


@dataclass(frozen=True)
class StressReport:
    """Pressures [Pa], stresses [MPa] and failure modes of one load case."""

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
    fin_force_n: dict[str, float]
    modes: dict[str, FailureMode]
    governing_mode: str
    collapse_depth_m: float


def stress_data(report: StressReport) -> dict:
    """The report as JSON data (``auvtune stress --json``), with the paper's stresses [MPa]
    beside it."""
    return {**asdict(report), "paper_stress_mpa": PAPER_STRESS_MPA}


def buckling_pressure(diameter: float, thickness: float, length: float, elastic_modulus: float,
                      poisson_ratio: float) -> tuple[float, str]:
    """Elastic collapse pressure [Pa] of a thin cylinder under external pressure, and which
    formula governs (``"windenburg-trilling"`` or ``"long-tube"``); see the module docstring.
    """
    ratio = thickness / diameter
    denominator = (1 - poisson_ratio**2) ** 0.75 * (length / diameter - 0.45 * math.sqrt(ratio))
    p_wt = 2.42 * elastic_modulus * ratio**2.5 / denominator if denominator > 0 else math.inf
    p_long = 2 * elastic_modulus / (1 - poisson_ratio**2) * ratio**3
    return (p_wt, "windenburg-trilling") if p_wt >= p_long else (p_long, "long-tube")


def fin_hydrodynamic_force(rho: float, speed: float, half_chord: float, span: float,
                           frequency_hz: float, heave: float, pitch: float) -> float:
    """Peak lift [N] of a heaving and pitching foil, Theodorsen with ``|C(k)| <= 1``."""
    omega = 2 * math.pi * frequency_hz
    circulatory = 2 * math.pi * rho * half_chord * speed * span * (speed * pitch + omega * heave)
    added_mass = math.pi * rho * half_chord**2 * span * (omega**2 * heave + speed * omega * pitch)
    return circulatory + added_mass


def _bending_stress(force: float, span: float, chord: float, thickness: float) -> float:
    moment = force * span / 2
    modulus = math.pi * chord * thickness**2 / 32
    return moment / modulus


def assess_stress(
    vehicle: Vehicle,
    *,
    depth: float = _DEFAULTS["depth"].default,
    speed: float | None = _DEFAULTS["speed"].default,
    current: float = _DEFAULTS["current"].default,
    material: str = _DEFAULTS["material"].default,
) -> StressReport:
    """Assess hull and fins at a depth and speed.

    Raises
    ------
    UsageError
        For a value out of range (:class:`~auvtune.settings.options.StressSettings`).

    Parameters
    ----------
    vehicle : Vehicle
    depth : float
        Water column above the vehicle [m], >= 0.
    speed : float, optional
        Vehicle speed [m/s], >= 0; the cruise speed by default.
    current : float
        Current speed [m/s] along the vehicle's heading, as the tuning loops take it:
        positive from astern (it carries the vehicle, the flow past it is ``speed -
        current``), negative a head current (it adds to the flow).
    material : str
        A key of :data:`MATERIALS`.
    """
    given = {"depth": depth, "speed": speed, "current": current, "material": material}
    checked = StressSettings.checked(**given)  # the command line's checks and messages
    depth, current, material = checked.depth, checked.current, checked.material
    speed = vehicle.environment.cruise_speed if checked.speed is None else checked.speed
    chosen = MATERIALS[material]
    rho, g = vehicle.environment.water_density, vehicle.environment.gravity
    flow = abs(speed - current)  # the water's speed past the vehicle
    p_s = rho * g * depth
    p_d = 0.5 * rho * flow**2
    pressure = p_s + p_d
    hull = vehicle.hull
    caudal, dorsal, pectoral = vehicle.caudal_fin, vehicle.dorsal_fin, vehicle.pectoral_fin
    forces = {
        "caudal": fin_hydrodynamic_force(rho, flow, caudal.half_chord, caudal.span,
                                         caudal.max_frequency,
                                         caudal.roll_amplitude * caudal.span / 2, 0.0),
        "dorsal": fin_hydrodynamic_force(rho, flow, dorsal.half_chord, dorsal.span,
                                         dorsal.max_frequency, dorsal.sway_amplitude,
                                         dorsal.yaw_amplitude),
        "pectoral": fin_hydrodynamic_force(rho, flow, pectoral.half_chord, pectoral.span,
                                           pectoral.max_frequency, pectoral.heave_amplitude,
                                           pectoral.pitch_amplitude),
    }
    fins = {"caudal": caudal, "dorsal": dorsal, "pectoral": pectoral}
    parts = {"hull": pressure * hull.diameter / (2 * hull.wall_thickness)}
    parts.update({name: _bending_stress(forces[name], fin.span, fin.chord, fin.max_thickness)
                  for name, fin in fins.items()})
    parts_mpa = {name: value / 1e6 for name, value in parts.items()}
    total = sum(parts_mpa.values())
    allowable = chosen.allowable_min_mpa

    length = hull.ring_spacing if hull.ring_spacing > 0 else hull.length
    p_collapse, formula = buckling_pressure(hull.diameter, hull.wall_thickness, length,
                                            chosen.elastic_modulus_gpa * 1e9,
                                            chosen.poisson_ratio)
    p_yield = allowable * 1e6 * 2 * hull.wall_thickness / hull.diameter
    support = (f"ring spacing {length:g} m" if hull.ring_spacing > 0
               else f"unstiffened, length {length:g} m")
    ratio = hull.wall_thickness / (hull.diameter / 2)
    thin = (f"; t/r = {ratio:.2g} > {THIN_WALL_RATIO:g}: beyond the thin-wall formula, which "
            "then underestimates the stress" if ratio > THIN_WALL_RATIO else "")
    modes = {
        "hull_hoop_yield": _mode("hull_hoop_yield", "hull", parts_mpa["hull"], allowable, "MPa",
                                 1.0, max((p_yield - p_d) / (rho * g), 0.0),
                                 "thin-cylinder hoop stress p D / (2 t) against the allowable"
                                 + thin),
        "hull_buckling": _mode("hull_buckling", "hull", pressure / 1e6, p_collapse / 1e6, "MPa",
                               BUCKLING_SAFETY_FACTOR, max((p_collapse - p_d) / (rho * g), 0.0),
                               f"elastic collapse pressure, {formula} ({support})"),
    }
    for name in fins:
        modes[f"{name}_bending"] = _mode(
            f"{name}_bending", name, parts_mpa[name], allowable, "MPa", 1.0, None,
            f"root bending under the peak Theodorsen lift {forces[name]:.4g} N")
    governing = min(modes.values(), key=lambda m: m.safety_factor / m.required_safety_factor)
    return StressReport(
        depth_m=depth,
        speed_m_s=flow,
        material=chosen,
        static_pressure_pa=p_s,
        dynamic_pressure_pa=p_d,
        part_stress_mpa=parts_mpa,
        total_mpa=total,
        margin_mpa=allowable - total,
        safety_factor=governing.safety_factor,
        within_allowable=all(mode.safe for mode in modes.values()),
        fin_force_n=forces,
        modes=modes,
        governing_mode=governing.name,
        collapse_depth_m=min(m.failure_depth_m for m in modes.values()
                             if m.failure_depth_m is not None),
    )


def _mode(name: str, part: str, demand: float, capacity: float, unit: str, required: float,
          depth: float | None, method: str) -> FailureMode:
    factor = capacity / demand if demand > 0 else math.inf
    return FailureMode(name=name, part=part, demand=demand, capacity=capacity, unit=unit,
                       safety_factor=factor, required_safety_factor=required,
                       failure_depth_m=depth, method=method, safe=factor >= required)
