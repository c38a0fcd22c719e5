"""Vehicle files: load, validate and hold every coefficient of the model.

A vehicle file is TOML. Each coefficient is an inline table
``key = { value = ..., unit = "...", source = "..." }``; the schema below names every
key, its unit and the range it must lie in (the rules: :mod:`auvtune.model.vehicle_rules`).
Unknown keys, missing keys, another unit, a non-physical value or one the model does not
assume (docs/model.md, "Vehicle keys") are :class:`~auvtune.errors.ConfigError` naming the
file and the key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from auvtune.errors import ConfigError
from auvtune.files import read_toml
from auvtune.model.vehicle_rules import (
    AMPLITUDE,
    ANY,
    EARTH,
    FLAPPING,
    MASS,
    NONNEGATIVE,
    NONPOSITIVE,
    PHASE,
    POSITIVE,
    REMOVED_KEYS,
    SIZE,
    SIZE_SIGNED,
    SPEED,
    WATER,
    check_hull,
    check_thrust,
    check_value,
)

__all__ = ["Vehicle", "Environment", "Hull", "CaudalFin", "PectoralFin", "DorsalFin",
           "Theodorsen", "Sensors", "default_vehicle_path", "load_vehicle"]


def _coef(unit: str, rule: str = ANY, limits: tuple[float, float] | None = None, *,
          default: Any = dataclasses.MISSING) -> Any:
    """A dataclass field carrying its unit, sign rule and physical range as metadata.

    A field with a ``default`` is optional in a vehicle file (its source is then "default");
    it is keyword-only, so required fields may still follow it in the class.
    """
    metadata = {"unit": unit, "rule": rule, "limits": limits}
    if default is dataclasses.MISSING:
        return field(metadata=metadata)
    return field(default=default, kw_only=True, metadata=metadata)


def _choice(default: str, *choices: str) -> Any:
    """An optional text entry, one of ``choices``; ``default`` when the file omits it."""
    return field(default=default,
                 metadata={"unit": "-", "rule": "choice", "choices": choices, "limits": None})


@dataclass(frozen=True)
class Environment:
    """Water and cruise condition."""

    water_density: float = _coef("kg/m^3", POSITIVE, WATER)
    gravity: float = _coef("m/s^2", POSITIVE, EARTH)
    cruise_speed: float = _coef("m/s", POSITIVE, SPEED)


@dataclass(frozen=True)
class Hull:
    """Gertler-hull rigid body, added mass, damping (SNAME symbols, SI units)."""

    length: float = _coef("m", POSITIVE, SIZE)
    diameter: float = _coef("m", POSITIVE, SIZE)
    mass: float = _coef("kg", POSITIVE, MASS)
    I_x: float = _coef("kg*m^2", POSITIVE)
    I_y: float = _coef("kg*m^2", POSITIVE)
    I_z: float = _coef("kg*m^2", POSITIVE)
    x_g: float = _coef("m")
    # y_g, z_g and x_gb must be 0: the linear model's assumptions (vehicle_rules.ZERO_OFFSETS)
    y_g: float = _coef("m")
    z_g: float = _coef("m")
    z_gb: float = _coef("m", NONNEGATIVE)
    x_gb: float = _coef("m")
    X_udot: float = _coef("kg", NONPOSITIVE)
    Y_vdot: float = _coef("kg", NONPOSITIVE)
    Z_wdot: float = _coef("kg", NONPOSITIVE)
    K_pdot: float = _coef("kg*m^2", NONPOSITIVE)
    M_qdot: float = _coef("kg*m^2", NONPOSITIVE)
    N_rdot: float = _coef("kg*m^2", NONPOSITIVE)
    Y_rdot: float = _coef("kg*m")
    N_vdot: float = _coef("kg*m")
    Z_qdot: float = _coef("kg*m")
    M_wdot: float = _coef("kg*m")
    X_u: float = _coef("kg/s", NONPOSITIVE)
    K_p: float = _coef("N*m*s/rad", NONPOSITIVE)
    Y_v: float = _coef("kg/s", NONPOSITIVE)
    Y_r: float = _coef("kg*m/s")
    N_v: float = _coef("kg*m/s")
    N_r: float = _coef("kg*m^2/s", NONPOSITIVE)
    Z_w: float = _coef("kg/s", NONPOSITIVE)
    Z_q: float = _coef("kg*m/s")
    M_w: float = _coef("kg*m/s")
    M_q: float = _coef("kg*m^2/s", NONPOSITIVE)
    wall_thickness: float = _coef("m", POSITIVE)
    wave_surge_gain: float = _coef("N", NONNEGATIVE)
    wave_roll_gain: float = _coef("N*m", NONNEGATIVE)
    wave_pitch_gain: float = _coef("N*m", NONNEGATIVE)
    # Quadratic (cross-flow) drag of the nonlinear model (auvtune.model.nonlinear); zero
    # leaves the axis linear. The surge drag is split so that it equals X_u U at cruise.
    X_u_abs_u: float = _coef("kg/m", NONPOSITIVE, default=0.0)
    Y_v_abs_v: float = _coef("kg/m", NONPOSITIVE, default=0.0)
    Z_w_abs_w: float = _coef("kg/m", NONPOSITIVE, default=0.0)
    K_p_abs_p: float = _coef("kg*m^2/rad^2", NONPOSITIVE, default=0.0)
    M_q_abs_q: float = _coef("kg*m^2/rad^2", NONPOSITIVE, default=0.0)
    N_r_abs_r: float = _coef("kg*m^2/rad^2", NONPOSITIVE, default=0.0)
    # optional: spacing of the hull's stiffening rings (0: unstiffened between end closures)
    ring_spacing: float = field(default=0.0, metadata={"unit": "m", "rule": NONNEGATIVE,
                                                     "limits": (0.0, 200.0)})
    # optional: add the Munk moment and added-mass cross terms (docs/model.md)
    munk: bool = field(default=False, metadata={"unit": "-", "rule": "flag", "limits": None})
    # optional: add the pectoral and dorsal fins' lift as damping and restoring terms
    fin_lift: bool = field(default=False, metadata={"unit": "-", "rule": "flag", "limits": None})
    # optional, nonlinear model only: the hull's lift (Fossen's forceLiftDrag, planform area
    # and Oswald efficiency) and its cross-flow drag by strips (section drag coefficient)
    body_lift: bool = field(default=False, metadata={"unit": "-", "rule": "flag", "limits": None})
    body_lift_area: float = _coef("m^2", NONNEGATIVE, default=0.0)
    body_lift_efficiency: float = _coef("-", POSITIVE, (0.1, 1.0), default=0.7)
    cross_flow_strips: bool = field(default=False, metadata={"unit": "-", "rule": "flag",
                                                             "limits": None})
    cross_flow_drag_coefficient: float = _coef("-", NONNEGATIVE, (0.0, 3.0), default=0.0)


@dataclass(frozen=True)
class CaudalFin:
    """Caudal flapping foil (paper Table 4, Eqs. 16-36)."""

    chord: float = _coef("m", POSITIVE)
    span: float = _coef("m", POSITIVE)
    max_thickness: float = _coef("m", POSITIVE)
    max_frequency: float = _coef("Hz", POSITIVE, FLAPPING)
    mass: float = _coef("kg", POSITIVE)
    inertia: float = _coef("kg*m^2", POSITIVE)
    pivot_offset: float = _coef("m")
    max_force: float = _coef("N", POSITIVE)
    max_torque: float = _coef("N*m", POSITIVE)
    thrust_gain: float = _coef("N/m", POSITIVE)
    roll_moment_gain: float = _coef("N*m/rad", POSITIVE)
    roll_amplitude: float = _coef("rad", NONNEGATIVE, AMPLITUDE)
    poles: tuple[complex, ...] = _coef("1/s", "poles")
    # Output limits of the nonlinear model (auvtune.model.nonlinear): thrust in
    # [min_thrust, max_thrust], roll moment within +-max_roll_moment. The defaults leave the
    # output unlimited and reversible, as in the linear model.
    max_thrust: float = _coef("N", POSITIVE, default=math.inf)
    min_thrust: float = _coef("N", ANY, default=-math.inf)
    max_roll_moment: float = _coef("N*m", POSITIVE, default=math.inf)
    # inner loop around the fin: Sec. 4.2.1's pole placement, an LQR, or none (Sec. 6.1)
    inner: str = _choice("placement", "placement", "lqr", "none")

    @property
    def half_chord(self) -> float:
        """Half chord a [m], the length scale of Theodorsen's theory."""
        return self.chord / 2


@dataclass(frozen=True)
class _SideFin:
    """Geometry and actuator limits shared by the pectoral and dorsal fins."""

    chord: float = _coef("m", POSITIVE)
    span: float = _coef("m", POSITIVE)
    max_thickness: float = _coef("m", POSITIVE)
    max_frequency: float = _coef("Hz", POSITIVE, FLAPPING)
    max_force: float = _coef("N", POSITIVE)
    max_moment: float = _coef("N*m", POSITIVE)
    # Lift of the fins held at zero incidence (used with hull.fin_lift; zero: no lift): total
    # planform area of the fins, lift-curve slope (at most thin-airfoil theory's 2 pi) and
    # longitudinal position of their centre of pressure from the body origin.
    lift_area: float = _coef("m^2", NONNEGATIVE, default=0.0)
    lift_slope: float = _coef("1/rad", NONNEGATIVE, (0.0, 2 * math.pi), default=0.0)
    x_cp: float = _coef("m", ANY, SIZE_SIGNED, default=0.0)

    @property
    def half_chord(self) -> float:
        """Half chord a [m]."""
        return self.chord / 2


@dataclass(frozen=True)
class PectoralFin(_SideFin):
    """Pectoral fins, heave-pitch actuation (paper Table 6, Eqs. 41-44)."""

    heave_amplitude: float = _coef("m", NONNEGATIVE)
    pitch_amplitude: float = _coef("rad", NONNEGATIVE, AMPLITUDE)
    phase: float = _coef("rad", ANY, PHASE)


@dataclass(frozen=True)
class DorsalFin(_SideFin):
    """Dorsal fins, sway-yaw actuation (paper Table 5 is missing; Eqs. 37-40)."""

    sway_amplitude: float = _coef("m", NONNEGATIVE)
    yaw_amplitude: float = _coef("rad", NONNEGATIVE, AMPLITUDE)
    phase: float = _coef("rad", ANY, PHASE)


@dataclass(frozen=True)
class Sensors:
    """Noise of the measured outputs (standard deviation of white noise per sample), used by
    default in the simulated loop; an optional section, zero (ideal sensors) when omitted."""

    speed_noise: float = _coef("m/s", NONNEGATIVE, default=0.0)
    roll_noise: float = _coef("rad", NONNEGATIVE, default=0.0)
    pitch_noise: float = _coef("rad", NONNEGATIVE, default=0.0)

    def of_loop(self, loop: str) -> float:
        """The noise std of the loop's measured output [m/s or rad]."""
        return {"velocity": self.speed_noise, "roll": self.roll_noise,
                "pitch": self.pitch_noise}[loop]


@dataclass(frozen=True)
class Theodorsen:
    """Rational approximation of Theodorsen's function in the reduced variable s a / U (Eq. 20)."""

    approximation: str = _coef("-", "text")
    a3: float = _coef("-")
    a2: float = _coef("-")
    a1: float = _coef("-")
    a0: float = _coef("-")
    b2: float = _coef("-", POSITIVE)
    b1: float = _coef("-", POSITIVE)
    b0: float = _coef("-", POSITIVE)


@dataclass(frozen=True)
class Vehicle:
    """Every coefficient of the model, validated. Build one with :func:`load_vehicle`."""

    name: str
    environment: Environment
    hull: Hull
    caudal_fin: CaudalFin
    pectoral_fin: PectoralFin
    dorsal_fin: DorsalFin
    theodorsen: Theodorsen
    sensors: Sensors = field(default_factory=Sensors)
    sources: dict[str, str] = field(default_factory=dict, compare=False, repr=False)

    @property
    def weight(self) -> float:
        """Weight W = m g [N] (neutrally buoyant: W = B)."""
        return self.hull.mass * self.environment.gravity

    def with_overrides(self, overrides: dict[str, float]) -> Vehicle:
        """Return a copy with single coefficients replaced, keys as ``"section.key"``.

        Raises
        ------
        ConfigError
            If a key does not exist or the value breaks its range.
        """
        vehicle = self
        for dotted, value in overrides.items():
            section_name, _, key = dotted.partition(".")
            section = getattr(vehicle, section_name, None) if section_name in _SECTIONS else None
            names = {f.name: f for f in dataclasses.fields(section)} if section else {}
            if key not in names:
                raise ConfigError(
                    f"unknown vehicle coefficient {dotted!r}: expected 'section.key', "
                    f"sections {', '.join(_SECTIONS)}"
                )
            checked = check_value(names[key], value, f"override {dotted}")
            vehicle = dataclasses.replace(
                vehicle, **{section_name: dataclasses.replace(section, **{key: checked})}
            )
        check_hull(vehicle.hull, None)
        check_thrust(vehicle.caudal_fin, None)
        return vehicle


_SECTIONS: dict[str, type] = {
    "environment": Environment,
    "hull": Hull,
    "caudal_fin": CaudalFin,
    "pectoral_fin": PectoralFin,
    "dorsal_fin": DorsalFin,
    "theodorsen": Theodorsen,
    "sensors": Sensors,
}
_OPTIONAL_SECTIONS = ("sensors",)


class _Entry(BaseModel):
    """One coefficient as written in the file."""

    model_config = ConfigDict(extra="forbid", strict=True)
    value: bool | float | int | str | list[list[float | int]]
    unit: str
    source: str


def default_vehicle_path() -> Path:
    """Path of the shipped default vehicle, the package data file ``auvtune/vehicles/baauv.toml``.

    Found with :mod:`importlib.resources`, so it is the installed copy in a wheel install.
    """
    return Path(str(resources.files("auvtune").joinpath("vehicles", "baauv.toml")))


def _parse_section(cls: type, raw: Any, path: Path, name: str, sources: dict[str, str]) -> Any:
    if not isinstance(raw, dict):
        raise ConfigError(f"vehicle file {path}: [{name}] must be a table")
    specs = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(raw) - set(specs))
    removed = [key for key in unknown if f"{name}.{key}" in REMOVED_KEYS]
    if removed:
        raise ConfigError(f"vehicle file {path}: key '{name}.{removed[0]}' is no longer read: "
                          f"{REMOVED_KEYS[f'{name}.{removed[0]}']}; remove it "
                          "(docs/model.md, Vehicle keys)")
    if unknown:
        raise ConfigError(
            f"vehicle file {path}: unknown key '{name}.{unknown[0]}' (expected one of: "
            f"{', '.join(specs)})"
        )
    missing = [key for key, spec in specs.items()
               if key not in raw and spec.default is dataclasses.MISSING]
    if missing:
        raise ConfigError(f"vehicle file {path}: missing key '{name}.{missing[0]}'")
    values = {}
    for key, spec in specs.items():
        where = f"vehicle file {path}: key '{name}.{key}'"
        if key not in raw:  # an optional entry keeps its default
            values[key] = spec.default
            sources[f"{name}.{key}"] = "default"
            continue
        try:
            entry = _Entry.model_validate(raw[key])
        except ValidationError:
            raise ConfigError(
                f"{where}: expected {{ value = ..., unit = \"{spec.metadata['unit']}\", "
                f"source = \"...\" }}"
            ) from None
        if entry.unit != spec.metadata["unit"]:
            raise ConfigError(
                f"{where}: unit must be \"{spec.metadata['unit']}\", got \"{entry.unit}\""
            )
        if not entry.source.strip():
            raise ConfigError(f"{where}: source must name where the value comes from")
        values[key] = check_value(spec, entry.value, where)
        sources[f"{name}.{key}"] = entry.source
    return cls(**values)


def load_vehicle(path: str | Path | None = None) -> Vehicle:
    """Load and validate a vehicle file.

    Parameters
    ----------
    path : str or Path, optional
        TOML vehicle file; the shipped ``baauv.toml`` when omitted.

    Returns
    -------
    Vehicle

    Raises
    ------
    ConfigError
        If the file is missing, is not TOML, or any key is unknown, missing, in another
        unit or out of range. The message names the file and the key.
    """
    path = Path(path) if path is not None else default_vehicle_path()
    raw = read_toml(path, "vehicle file")
    unknown = sorted(set(raw) - set(_SECTIONS) - {"name"})
    if unknown:
        raise ConfigError(
            f"vehicle file {path}: unknown key '{unknown[0]}' (expected sections: "
            f"name, {', '.join(_SECTIONS)})"
        )
    for name in _SECTIONS:
        if name not in raw and name not in _OPTIONAL_SECTIONS:
            raise ConfigError(f"vehicle file {path}: missing section [{name}]")
    sources: dict[str, str] = {}
    sections = {
        name: _parse_section(cls, raw.get(name, {}), path, name, sources)
        for name, cls in _SECTIONS.items()
    }
    check_hull(sections["hull"], path)
    check_thrust(sections["caudal_fin"], path)
    return Vehicle(name=str(raw.get("name", path.stem)), sources=sources, **sections)
