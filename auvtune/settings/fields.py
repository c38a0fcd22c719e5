"""Building blocks of the settings schema: checked numbers and counts, the text forms of
``--current``, ``--bounds`` and ``--gains``, and one-line messages for validation errors.

Every check raises the *problem* only ("must be > 0 s, got nan"); :func:`settings_error`
names the place: the command-line flag (``--horizon must be > 0 s, got nan``) or the file
and key (``config file c.toml: key 'scenario.horizon': must be > 0 s, got nan``).
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    BaseModel,
    Field,
    PlainSerializer,
    PlainValidator,
    ValidationError,
)
from pydantic_core import PydanticCustomError

from auvtune.errors import ConfigError, UsageError, exact
from auvtune.limits import (
    MAX_CURRENT_LEVELS,
    MAX_CURRENT_SPEED,
    MAX_GAIN,
    MAX_GAIN_SETS,
    check_count,
)
from auvtune.settings.suggest import nearest_key, suggestion

__all__ = ["Count", "Number", "flag_of", "option", "parse_bounds", "parse_current",
           "parse_current_text", "parse_spread", "parse_gains_text", "nearest_key", "problem",
           "problem_of", "settings_error", "suggestion"]

_PROBLEM = "auvtune"  # the type of the errors raised here: their message is the problem


def problem(text: str) -> PydanticCustomError:
    """A validation error whose message is ``text`` (the problem, without its place)."""
    return PydanticCustomError(_PROBLEM, "{problem}", {"problem": text})


def parse_spread(value: object) -> float:
    """``"20%"`` or ``"0.2"`` (or ``0.2``) -> 0.2; must lie in (0, 1)."""
    raw = str(value).strip()
    form = "expected a fraction in (0, 1) such as 0.05, or a percentage such as 5%"
    try:
        fraction = float(raw[:-1]) / 100 if raw.endswith("%") else float(raw)
    except ValueError:
        raise problem(f"{value!r}: {form}") from None
    if not (math.isfinite(fraction) and 0 < fraction < 1):
        # "50" meant as per cent is the likely slip: say how it was read
        slip = (f" ({raw} without % is a fraction: write {raw}% for {raw} per cent)"
                if not raw.endswith("%") and 1 <= fraction < 100 else "")
        raise problem(f"{value!r}: {form}{slip}")
    return fraction


def option(default: Any, help: str, *, unit: str = "", flag: str | None = None,
           **constraints: Any) -> Any:
    """A schema field: its default, help text, unit and (when it differs from the field's
    name) its command-line flag; the help text is what ``auvtune --help`` shows."""
    extra = {"unit": unit} | ({"flag": flag} if flag else {})
    return Field(default, description=help, json_schema_extra=extra, **constraints)


def _number_check(low: float | None, high: float | None, *, low_open: bool,
                  high_open: bool, unit: str, why: str, interval: bool):
    unit_text = f" {unit}" if unit else ""

    def check(value: float) -> float:
        below = not math.isfinite(value) or (low is not None and (
            value <= low if low_open else value < low))
        above = high is not None and (value >= high if high_open else value > high)
        if interval and (below or above):
            raise problem(f"must be in [{low:g}, {high:g}]{unit_text}, got {exact(value)}")
        if below and low is not None:
            raise problem(f"must be {'>' if low_open else '>='} {low:g}{unit_text}, "
                          f"got {exact(value)}")
        if below:
            raise problem(f"must be a finite number, got {exact(value)}")
        if above:
            reason = f" ({why})" if why else ""
            word = "below" if high_open else "at most"
            raise problem(f"must be {word} {high:g}{unit_text}{reason}, got {exact(value)}")
        return float(value)

    return check


def Number(low: float | None = None, high: float | None = None, *, low_open: bool = False,
           high_open: bool = False, unit: str = "", why: str = "", interval: bool = False):
    """A finite float within ``[low, high]`` (``low_open``/``high_open``: strict), checked
    with one message style; NaN and infinity are refused as out of range."""
    return Annotated[float, Field(allow_inf_nan=True),
                     AfterValidator(_number_check(low, high, low_open=low_open,
                                                  high_open=high_open, unit=unit, why=why,
                                                  interval=interval))]


def Count(low: int, high: int):
    """An integer in ``[low, high]``; above ``high`` is a size limit (README, Limits)."""

    def check(value: int) -> int:
        if value < low:
            raise problem(f"must be >= {low}, got {value}")
        if value > high:
            raise problem(f"{value} is above the limit of {high:,} (see README, Limits)")
        return value

    return Annotated[int, AfterValidator(check)]


# --------------------------------------------------------------------------- text forms


def _as_lists(value: Any) -> Any:
    """Tuples (of tuples) as JSON lists."""
    if isinstance(value, tuple):
        return [_as_lists(item) for item in value]
    return value


# a speed is a plain or scientific decimal without sign; a range is two joined by "-"
_NUMBER = r"(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_CURRENT = re.compile(rf"({_NUMBER})(?:-({_NUMBER}))?")
_CURRENT_FORM = "expected a speed in m/s such as 2 or a range LOW-HIGH such as 0.1-4"


def _speed_limit(text: str, values: list[float]) -> None:
    if any(v > MAX_CURRENT_SPEED for v in values):
        raise problem(f"{text!r}: speeds must be at most {MAX_CURRENT_SPEED:g} m/s (the "
                      "strongest tidal currents reach about 11 m/s)")


def parse_current_text(text: str) -> tuple[float, ...]:
    """``"0.1-4"`` -> ``(0.1, 4.0)`` (a range), ``"2"`` -> ``(2.0,)``; a problem otherwise."""
    match = _CURRENT.fullmatch(text.strip())
    if match is None:
        if text.strip().startswith("-") or "--" in text:
            raise problem(f"{text!r}: speeds must be >= 0 m/s (a range is LOW-HIGH)")
        raise problem(f"{text!r}: {_CURRENT_FORM}")
    values = [float(v) for v in match.groups() if v is not None]
    _speed_limit(text, values)
    if len(values) == 2 and values[0] >= values[1]:
        raise problem(f"{text!r}: LOW must be below HIGH, e.g. 0.1-4")
    return tuple(values)


def parse_current(text: str, levels: int) -> tuple[float, ...]:
    """``"0.1-4"`` -> ``levels`` evenly spaced speeds [m/s]; ``"2"`` -> one level.

    Raises
    ------
    ConfigError
        On a malformed range, a reversed range or a negative speed.
    """
    check_count("--current-levels", levels, MAX_CURRENT_LEVELS)
    try:
        values = parse_current_text(text)
    except PydanticCustomError as exc:
        raise ConfigError(f"--current {exc.message()}") from None
    if len(values) == 1:
        return values
    import numpy as np

    return tuple(float(v) for v in np.linspace(values[0], values[1], levels))


def _current(value: Any) -> Any:
    """A current as given: text (``"0.1-4"``), one speed, or a list of speeds [m/s]."""
    if value is None or isinstance(value, str):
        if value is not None:
            parse_current_text(value)
        return value
    speeds = value if isinstance(value, list | tuple) else [value]
    if not speeds or not all(isinstance(v, int | float) and not isinstance(v, bool)
                             for v in speeds):
        raise problem(f"{value!r}: {_CURRENT_FORM}, or a list of speeds")
    speeds = [_float(v) for v in speeds]
    if not all(math.isfinite(v) and v >= 0 for v in speeds):
        raise problem(f"{value!r}: speeds must be finite and >= 0 m/s")
    _speed_limit(str(value), speeds)
    return value if not isinstance(value, list | tuple) else tuple(float(v) for v in value)


# text, one speed or speeds, as given (checked here; the levels come from the scenario)
Current = Annotated[str | float | tuple[float, ...] | None, PlainValidator(_current),
                    PlainSerializer(_as_lists, when_used="json")]

_BOUNDS_FORM = "expected LOW:HIGH for kp,ki,kd such as 0:100,0:20,0:50"
_BOUNDS_PAIRS = ("expected three [LOW, HIGH] pairs for kp, ki, kd such as "
                 "[[0, 100], [0, 20], [0, 50]]")


def parse_bounds(value: Any) -> tuple[tuple[float, float], ...] | None:
    """``"0:100,0:20,0:50"`` or ``[[0, 100], [0, 20], [0, 50]]`` -> pairs for kp, ki, kd.

    A config file's pairs are numbers, kept at full precision.
    """
    if value is None:
        return None
    shown = repr(value)
    form = _BOUNDS_FORM if isinstance(value, str) else _BOUNDS_PAIRS
    try:
        if isinstance(value, str):
            pairs = [tuple(float(v) for v in part.split(":")) for part in value.split(",")]
        else:
            if not all(isinstance(v, int | float) and not isinstance(v, bool)
                       for pair in value for v in pair):
                raise TypeError
            pairs = [tuple(_float(v) for v in pair) for pair in value]
    except (TypeError, ValueError):
        raise problem(f"{shown}: {form}") from None
    if len(pairs) != 3 or any(len(p) != 2 for p in pairs):
        raise problem(f"{shown}: {form}")
    for low, high in pairs:
        if not (math.isfinite(low) and math.isfinite(high) and 0 <= low < high):
            raise problem(f"{shown}: need 0 <= LOW < HIGH, finite")
        if high > MAX_GAIN:
            raise problem(f"{shown}: HIGH must be at most {MAX_GAIN:g}")
        if low > 0 and not math.isfinite(high / low):  # the genes' log scale would overflow
            raise problem(f"{shown}: HIGH / LOW overflows (the GA searches between them on a "
                          "log scale): raise LOW, or give 0 to search from zero")
    return tuple(pairs)  # type: ignore[return-value]


Bounds = Annotated[tuple[tuple[float, float], ...] | None, PlainValidator(parse_bounds),
                   PlainSerializer(_as_lists, when_used="json")]


def parse_gains_text(value: Any) -> tuple[float, float, float]:
    """``"2.8879,3.0501,10.0419"`` or ``[kp, ki, kd]`` -> ``(kp, ki, kd)``."""
    shown = repr(value)
    try:
        if isinstance(value, str):
            parts = [p.strip() for p in value.split(",")]
        elif isinstance(value, list | tuple) and not any(isinstance(v, bool) for v in value):
            parts = list(value)
        else:
            raise ValueError
        if len(parts) != 3:
            raise ValueError
        gains = tuple(_float(p) for p in parts)
    except (TypeError, ValueError):
        raise problem(f"{shown}: expected three numbers KP,KI,KD such as 2.89,3.05,10.04"
                      ) from None
    for name, v in zip(("kp", "ki", "kd"), gains, strict=True):
        if not (math.isfinite(v) and v >= 0):  # as PIDGains requires, checked before any work
            raise problem(f"{shown}: gain {name} must be a finite number >= 0, got {v!r}")
    if any(v > MAX_GAIN for v in gains):
        raise problem(f"{shown}: each gain must be at most {MAX_GAIN:g}")
    return gains  # type: ignore[return-value]


def _float(value: Any) -> float:
    """``float(value)``, an integer beyond the float range (a 401-digit one) as +-inf
    rather than an OverflowError, to be refused as not finite."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def _gain_sets(value: Any) -> tuple[tuple[float, float, float], ...]:
    if not isinstance(value, list | tuple):
        raise problem(f"{value!r}: expected a list of KP,KI,KD gain sets")
    if len(value) > MAX_GAIN_SETS:
        raise problem(f"{len(value)} gain sets are above the limit of {MAX_GAIN_SETS:,} "
                      "(see README, Limits)")
    return tuple(parse_gains_text(gains) for gains in value)


# gain sets given as text "KP,KI,KD" or as [kp, ki, kd]
GainSets = Annotated[tuple[tuple[float, float, float], ...], PlainValidator(_gain_sets),
                     PlainSerializer(_as_lists, when_used="json")]


def _override(value: Any) -> bool | float:
    if isinstance(value, bool):
        return value
    if isinstance(value, int | float) and math.isfinite(_float(value)):
        return float(value) if isinstance(value, float) else value
    raise problem(f"{value!r}: expected a finite number (or true/false for a switch)")


# a vehicle coefficient replacing the file's: a number, or a switch such as hull.munk
Override = Annotated[bool | float, PlainValidator(_override)]


# --------------------------------------------------------------------------- messages


def _field(model: type[BaseModel], loc: tuple) -> tuple[str, Any] | None:
    """The (name, FieldInfo) that a validation error's location points at."""
    found = None
    for part in loc:
        if isinstance(part, int) or model is None:
            continue
        fields = model.model_fields
        name = next((n for n, f in fields.items() if n == part or f.alias == part), None)
        if name is None:
            return None
        found = (part, fields[name])
        annotation = fields[name].annotation
        model = annotation if isinstance(annotation, type) and issubclass(
            annotation, BaseModel) else None
    return found


def flag_of(model: type[BaseModel], loc: tuple) -> str:
    """The command-line flag of the field at ``loc`` (``--`` and its name by default)."""
    found = _field(model, loc)
    if found is None:
        names = [str(p) for p in loc if not isinstance(p, int)]
        return "--" + (names[-1] if names else "").replace("_", "-")
    name, info = found
    extra = info.json_schema_extra or {}
    return extra.get("flag") or "--" + str(name).replace("_", "-")


def _choices(expected: str) -> str:
    return ", ".join(re.findall(r"'([^']*)'", expected))


def problem_of(error: dict) -> str:
    """The problem of one of a ``ValidationError``'s errors, without its place."""
    if error["type"] == _PROBLEM:
        return error["ctx"]["problem"]
    if error["type"] == "extra_forbidden":
        return "unknown key"
    if error["type"] == "literal_error":
        choices = _choices(error["ctx"]["expected"])
        return (f"{error['input']!r}: expected one of {choices}"
                f"{suggestion(error['input'], choices.split(', '))}")
    if error["type"] == "finite_number":
        return "expected a finite number, got NaN or infinity"
    return error["msg"]


def settings_error(exc: ValidationError, model: type[BaseModel], where: str | None = None,
                   prefix: str = "", *, usage: bool = True) -> ConfigError:
    """One line for the first problem of a validation.

    ``where`` (a file, ``"config file c.toml"``) names the key; without it the problem came
    from the command line or a Python call and is named by its flag. A check of the whole
    run (:class:`~auvtune.errors.ConfigError` raised by a model validator) says its own
    message. A problem named by its flag, and an unknown key, is a
    :class:`~auvtune.errors.UsageError`; a bad value in a file a :class:`ConfigError`, and
    so is every problem with ``usage=False`` (a record auvtune wrote, not a user's input).
    """
    error = exc.errors()[0]
    cause = (error.get("ctx") or {}).get("error")
    if not usage:
        return ConfigError(str(settings_error(exc, model, where, prefix)))
    if isinstance(cause, ConfigError):
        return (UsageError if where is None else ConfigError)(str(cause))
    loc = tuple(error["loc"])
    text = problem_of(error)
    dotted = ".".join(map(str, loc))
    if error["type"] == "extra_forbidden":
        hint = nearest_key(dotted, model)
        if where is None:
            return UsageError(f"unknown option {dotted!r}{hint}")
        return UsageError(f"{where}: key '{prefix}{dotted}': unknown key{hint}")
    if where is None:
        return UsageError(f"{flag_of(model, loc)} {text}")
    if not loc:
        return ConfigError(f"{where}: {text}")
    return ConfigError(f"{where}: key '{prefix}{dotted}': {text}")
