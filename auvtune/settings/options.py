"""The names the command line gives the settings' fields, ``--set KEY=VALUE`` for any of
them, and the settings of the other commands (``analyze``, ``robust``, ``stress``, ``joint``,
``validate``, ``reproduce``): every default of every command is here or in
:mod:`auvtune.settings.schema`."""

from __future__ import annotations

import cmath
import functools
import types
import typing
from typing import Annotated, Any, Literal

from pydantic import BaseModel, PlainValidator, ValidationError

from auvtune import limits
from auvtune.errors import UsageError
from auvtune.settings.base import JOINT_COMBINE, PAPER_CURRENT, JointCombine  # noqa: F401
from auvtune.settings.fields import (
    Count,
    Current,
    Number,
    flag_of,
    nearest_key,
    option,
    parse_spread,
    problem,
    problem_of,
    suggestion,
)
from auvtune.settings.schema import LOOPS, Inner, RunSettings, Section, Seed

__all__ = ["JOINT_COMBINE", "JOINT_LEAVES_OUT", "AnalysisSettings", "ExportSettings",
           "JointOptions", "ModelSettings", "ReproduceSettings", "RobustSettings",
           "StressSettings", "ValidateSettings",
           "assignments", "command_line_fields", "field_info", "field_kind", "parse_poles",
           "parse_spread"]


_NO_FLAG = ("loop", "vehicle_overrides")  # the command itself; config files only


@functools.cache
def command_line_fields() -> dict[str, tuple[tuple[str, ...], bool]]:
    """Each command-line option of a run, by name (its flag without ``--``, ``-`` as
    ``_``): its field's path in :class:`RunSettings` and whether the flag negates it
    (``--no-saturation`` is ``controller.saturate = false``)."""
    fields: dict[str, tuple[tuple[str, ...], bool]] = {}

    def walk(model: type[BaseModel], path: tuple[str, ...]) -> None:
        for name, info in model.model_fields.items():
            annotation = info.annotation
            if isinstance(annotation, type) and issubclass(annotation, BaseModel):
                walk(annotation, (*path, info.alias or name))
                continue
            if not path and name in _NO_FLAG:
                continue
            flag = flag_of(model, (info.alias or name,))
            fields[flag[2:].replace("-", "_")] = ((*path, info.alias or name),
                                                  flag.startswith("--no-"))

    walk(RunSettings, ())
    return fields


def field_info(path: tuple[str, ...]):
    """The schema field at ``path`` (``("scenario", "horizon")``): its default, help text
    (``description``) and unit (``json_schema_extra``)."""
    model: type[BaseModel] = RunSettings
    info = None
    for part in path:
        name = next(n for n, f in model.model_fields.items() if part in (n, f.alias))
        info = model.model_fields[name]
        model = info.annotation  # a section, until the last part
    return info


def field_kind(info) -> type:
    """The type a field's value is given in on the command line: ``bool`` (a flag),
    ``int``, ``float``, ``str`` (a choice, or a text form the schema parses: ``0.1-4``,
    ``20%``, ``0:100,0:20,0:50``) or ``list`` (repeatable: ``--gains``)."""
    if any(type(m).__name__ == "PlainValidator" for m in info.metadata):
        return list if info.default == () else str
    annotation = info.annotation
    while True:
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        if typing.get_origin(annotation) is Annotated:
            annotation = args[0]
        elif typing.get_origin(annotation) in (typing.Union, types.UnionType) and len(args) == 1:
            annotation = args[0]
        else:
            break
    if annotation in (bool, int, float):
        return annotation
    return str


_SET_FORM = "expected KEY=VALUE such as scenario.horizon=100 (the keys of a run config file)"
_OVERRIDES = "vehicle_overrides."
_TRUE, _FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")


def _choices(annotation) -> tuple:
    """The values of the ``Literal`` in a field's annotation (``()`` if none)."""
    if typing.get_origin(annotation) is Literal:
        return typing.get_args(annotation)
    return tuple(c for arg in typing.get_args(annotation) for c in _choices(arg))


def _converted(text: str, kind: type, info) -> Any:
    """``--set``'s text as the field's type (the schema then checks its range); ``none``
    clears an optional field, unless it is one of its choices (``inner=none``)."""
    optional = type(None) in typing.get_args(info.annotation)
    if (optional and text.strip().lower() in ("none", "null")
            and "none" not in _choices(info.annotation)):
        return None
    try:
        if kind is bool:
            word = text.strip().lower()
            if word not in _TRUE + _FALSE:
                raise ValueError
            return word in _TRUE
        return kind(text) if kind in (int, float) else text
    except ValueError:
        form = {bool: "true or false", int: "an integer", float: "a number"}[kind]
        none = " (or none)" if optional else ""
        raise ValueError(f"expected {form}{none}, got {text!r}") from None


def _override(text: str) -> bool | float:
    word = text.strip().lower()
    if word in ("true", "false"):
        return word == "true"
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"expected a number (or true/false for a switch), got {text!r}"
                         ) from None
    return value


def assignments(texts: list[str] | tuple[str, ...] | None) -> dict[str, Any]:
    """``--set KEY=VALUE`` (repeatable) as nested settings data, each checked by the schema.

    ``KEY`` is a run config file's key (``scenario.horizon``, ``seed``,
    ``vehicle_overrides.hull.X_u``); a repeated list key (``gains``) adds an item.

    Raises
    ------
    UsageError
        In one line naming the assignment: a malformed one, an unknown key (with the nearest
        one) or a bad value (with the expected form).
    """
    raw: dict[str, Any] = {}
    paths = {".".join(path): path for path, _ in command_line_fields().values()}
    for text in texts or ():
        key, sep, value = text.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UsageError(f"--set {text!r}: {_SET_FORM}")
        try:
            if key.startswith(_OVERRIDES) and len(key) > len(_OVERRIDES):
                overrides = raw.setdefault("vehicle_overrides", {})
                overrides[key[len(_OVERRIDES):]] = _override(value)
                continue
            if key not in paths:
                raise UsageError(f"--set {key}: unknown key{nearest_key(key, RunSettings)}")
            path = paths[key]
            info = field_info(path)
            kind = field_kind(info)
            table = raw
            for part in path[:-1]:
                table = table.setdefault(part, {})
            if kind is list:
                table[path[-1]] = (*table.get(path[-1], ()), value)
            else:
                table[path[-1]] = _converted(value, kind, info)
            RunSettings.model_validate(raw, context={"partial": True})
        except UsageError:
            raise
        except ValueError as exc:
            if isinstance(exc, ValidationError):
                exc = problem_of(exc.errors()[0])
            raise UsageError(f"--set {key}={value}: {exc}") from None
    return raw


def parse_poles(value: object) -> tuple[complex, ...] | None:
    """``"-1,-2,-3+4j,-3-4j"`` (or a list of numbers) -> complex poles [1/s]."""
    if value is None:
        return None
    items = value.split(",") if isinstance(value, str) else value
    try:
        poles = tuple(complex(str(item).strip().replace(" ", "")) for item in items)
    except (TypeError, ValueError):
        raise problem(f"{value!r}: expected comma-separated numbers such as "
                      "-40,-20+20j,-20-20j") from None
    if not all(cmath.isfinite(p) and abs(p) <= 1e9 for p in poles):
        raise problem(f"{value!r}: expected finite poles within 1e9 1/s")
    return poles


class AnalysisSettings(Section):
    """What ``auvtune analyze`` places: the caudal fin's poles and inner loop."""

    poles: Annotated[tuple[complex, ...] | None, PlainValidator(parse_poles)] = option(
        None, "Caudal pole-placement targets [1/s], e.g. -40,-20+20j,-20-20j,...", unit="1/s")
    inner: Inner | None = option(
        None, "Caudal fin's inner loop: placement, lqr or none (default: the vehicle file's).")


class RobustSettings(Section):
    """How ``auvtune robust`` perturbs a run's vehicle."""

    samples: Count(1, limits.MAX_SAMPLES) = option(
        100, f"Perturbed vehicles to evaluate (at most {limits.MAX_SAMPLES:,}).")
    spread: Annotated[float, PlainValidator(parse_spread)] = option(
        0.2, "Coefficient spread: each factor uniform in [1-s, 1+s], e.g. 20%.")
    seed: Seed = option(0, "Seed of the perturbations.")
    source: tuple[str, ...] | None = option(
        None, "Gain set of gains.csv to assess (repeatable; default: all of them).",
        strict=False)


class StressSettings(Section):
    """Where ``auvtune stress`` assesses the vehicle (:func:`auvtune.analysis.stress.
    assess_stress` takes them through this section)."""

    depth: Number(0, limits.MAX_DEPTH, unit="m", why="see README, Limits") = option(
        40.0, "Depth below the surface [m].", unit="m")
    speed: Number(0, limits.MAX_SPEED_REFERENCE, unit="m/s",
                  why="see README, Limits") | None = option(
        None, "Vehicle speed [m/s] (default: cruise speed).", unit="m/s")
    material: Literal["aluminium", "titanium"] = option(
        "aluminium", "aluminium or titanium (allowable stress ranges).")
    current: Number(-limits.MAX_CURRENT_SPEED, limits.MAX_CURRENT_SPEED, unit="m/s",
                    interval=True) = option(
        0.0, "Current speed [m/s] along the heading, as the loops take it: positive from "
             "astern, negative a head current (adds to the flow).", unit="m/s")


class ModelSettings(Section):
    """What ``auvtune model`` writes: the loop plants sampled at a run's sample time."""

    dt: Number(0, low_open=True, unit="s") = option(
        RunSettings.model_fields["scenario"].default_factory().dt,
        "Sample time [s] of the discretised loop plants (a run's dt).", unit="s")
    inner: Inner | None = option(
        None, "Caudal fin's inner loop: placement, lqr or none (default: the vehicle file's).")


def _joint_loops(value: object) -> str:
    """``"velocity,roll"`` (either order, spaces allowed); a misspelt loop is suggested."""
    expected = "expected velocity,roll (the two loops the caudal fin drives)"
    if not isinstance(value, str):
        raise problem(f"{value!r}: {expected}")
    names = [part.strip() for part in value.split(",")]
    for name in names:
        if name not in LOOPS:
            raise problem(f"{value!r}: unknown loop {name!r}; {expected}"
                          f"{suggestion(name, LOOPS)}")
    if "pitch" in names:
        raise problem(f"{value!r}: pitch is driven by the pectoral fins, not the caudal fin; "
                      f"{expected}")
    if sorted(names) != ["roll", "velocity"]:
        raise problem(f"{value!r}: {expected}")
    return value


# a single loop's options that joint tuning does not take (each loop's own scenario is set)
JOINT_LEAVES_OUT = ("gains", "bounds", "wave", "reference", "effort_weight", "sensor_noise",
                    "derivative", "setpoint_weight", "min_gm", "min_pm", "max_recovery")


class JointOptions(Section):
    """What ``auvtune joint`` adds to a run's settings: the loops and how their costs
    combine (the velocity loop's current steps default to :data:`PAPER_CURRENT`)."""

    loops: Annotated[str, PlainValidator(_joint_loops)] = option(
        "velocity,roll", "The loops to tune together: velocity,roll (the caudal fin drives "
                         "both).", flag="joint")
    combine: JointCombine = option("sum", "Combine the two loops' costs: sum, or max.")


class ValidateSettings(Section):
    """What ``auvtune validate`` replaces in a run's scenarios for the nonlinear replay."""

    current: Current = option(
        None, "Replace the run's current: a speed [m/s] such as 2, or a range 0.1-4.",
        unit="m/s")
    wave: bool = option(False, "Add the run's wave disturbance (seeded as the run).")
    reference: Number() | None = option(
        None, "Replace the run's reference step [m/s or rad].", unit="m/s or rad")

    def scenario(self) -> dict:
        """The run settings' ``scenario`` entries these replace."""
        chosen = {"current": self.current, "reference": self.reference}
        return {k: v for k, v in chosen.items() if v is not None} | (
            {"wave": True} if self.wave else {})


class ReproduceSettings(Section):
    """Where ``auvtune reproduce`` writes its report."""

    out: str = option("results/reproduce",
                      "New folder for report.md, report.json and the figures.")



class ExportSettings(Section):
    """What ``auvtune export`` writes of a finished run."""

    source: str = option("ga", "The gain set: ga, baseline, paper or another source of the "
                               "run's gains.csv (a joint run's ga is its joint gains).")
    format: Literal["c", "json", "yaml"] = option(
        "c", "c (a C99 header and source per loop), json or yaml (every coefficient with its "
             "unit, and the run's provenance).", flag="--format")
