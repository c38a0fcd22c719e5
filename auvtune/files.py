"""Every file auvtune reads goes through here: bounded, decoded, parsed and validated.

Vehicle, run config and batch files (TOML), a run's ``checkpoint.json`` and ``run.json``
(JSON) and its ``gains.csv`` are untrusted input. Each reader refuses, with one
:class:`~auvtune.errors.ConfigError` naming the file and the problem:

- a missing file, a directory, a file that cannot be opened;
- more than a size limit (:mod:`auvtune.limits`): at most the limit plus one byte is read,
  so a device such as ``/dev/zero`` is refused without reading it whole;
- UTF-16 (a byte-order mark), binary data (NUL bytes), bytes that are not UTF-8;
- invalid TOML/JSON/CSV, nesting too deep for the parser;
- content that does not match the schema of what auvtune writes (wrong shape or type,
  NaN or infinity, an empty population).
"""

from __future__ import annotations

import io
import json
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import pandas as pd
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)
from pydantic_core import PydanticCustomError

from auvtune.errors import ConfigError
from auvtune.limits import (
    MAX_CSV_FILE_BYTES,
    MAX_GAIN,
    MAX_JSON_FILE_BYTES,
    MAX_TEXT_FILE_BYTES,
)

__all__ = [
    "GAINS_REQUIRED_COLUMNS",
    "OptionsSchema",
    "read_checkpoint",
    "read_gains",
    "read_json",
    "read_run_record",
    "read_text",
    "read_toml",
    "schema_error",
]

_BOMS_UTF16 = (b"\xff\xfe", b"\xfe\xff")


def _size(limit: int) -> str:
    return f"{limit >> 20} MiB" if limit >= 1 << 20 else f"{limit >> 10} kB"


def read_text(path: str | Path, what: str, *, limit: int = MAX_TEXT_FILE_BYTES) -> str:
    """The UTF-8 text of a file of at most ``limit`` bytes (a UTF-8 byte-order mark is dropped).

    Raises
    ------
    ConfigError
        If the file is missing, unreadable, too large, UTF-16, binary or not UTF-8.
    """
    where = f"{what} {path}"
    try:
        with open(path, "rb") as handle:
            data = handle.read(limit + 1)
    except FileNotFoundError:
        raise ConfigError(f"{where}: not found") from None
    except IsADirectoryError:
        raise ConfigError(f"{where}: is a directory, expected a file") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot be read ({exc.strerror})") from None
    except ValueError:  # a NUL character in the path
        raise ConfigError(f"{what} {path!r}: not a valid path") from None
    if len(data) > limit:
        raise ConfigError(f"{where}: larger than the limit of {_size(limit)} (see README, Limits)")
    if data.startswith(_BOMS_UTF16):
        raise ConfigError(f"{where}: is UTF-16 encoded: save it as UTF-8")
    if b"\x00" in data:
        raise ConfigError(f"{where}: contains NUL bytes: not a text file")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"{where}: line {line}: byte 0x{data[exc.start]:02x} is not UTF-8: "
                          "save the file as UTF-8") from None


def _parse(text: str, parse, syntax_error: type[Exception], kind: str, where: str) -> Any:
    try:
        return parse(text)
    except syntax_error as exc:
        raise ConfigError(f"{where}: not valid {kind} ({exc})") from None
    except RecursionError:  # the parsers recurse once per level of nesting
        raise ConfigError(f"{where}: nested too deeply") from None


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """A TOML file's table (see :func:`read_text` for what is refused)."""
    return _parse(read_text(path, what), tomllib.loads, tomllib.TOMLDecodeError, "TOML",
                  f"{what} {path}")


def read_json(path: str | Path, what: str, *, limit: int = MAX_JSON_FILE_BYTES) -> Any:
    """A JSON file's value (see :func:`read_text` for what is refused)."""
    return _parse(read_text(path, what, limit=limit), json.loads, json.JSONDecodeError, "JSON",
                  f"{what} {path}")


def schema_error(exc: ValidationError, where: str, prefix: str = "") -> ConfigError:
    """One line for the first error pydantic found: ``"<where>: key 'a.b': <problem>"``."""
    error = exc.errors()[0]
    key = ".".join(str(part) for part in error["loc"])
    message = error["msg"]
    if error["type"] == "extra_forbidden":
        message = "unknown key"
    elif error["type"] == "literal_error":
        message = f"expected {error['ctx']['expected']}"
    elif error["type"] == "finite_number":
        message = "expected a finite number, got NaN or infinity"
    if not key:
        return ConfigError(f"{where}: {message}")
    return ConfigError(f"{where}: key '{prefix}{key}': {message}")


# --------------------------------------------------------------------------- schemas


class _Schema(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class OptionsSchema(_Schema):
    """A run's resolved options as the runner records them (keys of ``DEFAULT_OPTIONS``).

    Values are checked for type and finiteness here; their ranges by
    :func:`auvtune.runs.config.run_settings` when the run is rebuilt from them.
    """

    loop: Literal["velocity", "roll", "pitch"] | None
    current: str | float | None
    current_levels: int
    current_time: float
    combine: str
    wave: bool
    omega0: float
    wave_intensity: float
    wave_damping: float
    wave_height: float
    wave_form: str
    wave_realisations: int
    hs: float
    tp: float
    spectrum: str
    gamma: float
    depth: float
    reference: float | None
    seed: int
    population: int
    generations: int
    bounds: str | list[list[float]] | None
    cost: str
    horizon: float
    dt: float
    filter_bandwidth: float
    no_saturation: bool
    vehicle: str | None
    vehicle_overrides: dict[str, float]
    gains: list[str]
    effort_weight: float
    inner: Literal["placement", "lqr", "none"] | None
    max_ms: float | None
    min_gm: float | None
    min_pm: float | None
    max_mt: float | None
    max_recovery: float | None
    no_constraints: bool
    sensor_noise: float
    derivative: Literal["error", "measurement"]
    setpoint_weight: float
    # robust tuning; absent from the records of earlier versions
    robust_samples: int = 0
    spread: str | float = "10%"
    robust_combine: str = "mean"


_Word = Annotated[int, Field(ge=0, lt=2**32)]


def _not_nan(value: float) -> float:
    if math.isnan(value):
        raise PydanticCustomError("nan_number", "expected a number, got NaN")
    return value


# a cost or violation: inf is a candidate that was not simulated (infeasible), NaN is corrupt
_Score = Annotated[float, Field(allow_inf_nan=True), AfterValidator(_not_nan)]
# a GA individual as the checkpoint stores it: its three genes (auvtune.tuning.genes), then its
# fitness (constraint violation, cost) as auvtune.tuning.ga writes it
_Row = Annotated[list[_Score], Field(min_length=5, max_length=5)]


class _LogEntry(_Schema):
    generation: int = Field(ge=0)
    evaluations: int = Field(ge=0)
    best: _Score
    # statistics of the simulated (feasible) candidates: NaN when there is none yet
    mean: Annotated[float, Field(allow_inf_nan=True)]
    std: Annotated[float, Field(allow_inf_nan=True)]
    worst: Annotated[float, Field(allow_inf_nan=True)]
    feasible: int = Field(ge=0)
    best_violation: _Score


class _GAState(_Schema):
    generation: int = Field(ge=0)
    population: list[_Row] = Field(min_length=1)
    hall_of_fame: list[_Row] = Field(min_length=1)
    log: list[_LogEntry] = Field(min_length=1)
    evaluations: int = Field(ge=0)
    # Python's random.getstate(): version 3, 624 32-bit words of the Mersenne Twister and
    # its position (<= 624), gauss_next
    random_state: Annotated[tuple[Literal[3], Annotated[list[_Word], Field(min_length=625,
                                                                           max_length=625)],
                                  float | None], Field(strict=False)]

    @model_validator(mode="after")
    def _position(self) -> _GAState:
        if self.random_state[1][-1] > 624:
            raise ValueError("random_state: the Mersenne Twister position must be <= 624")
        return self


class _Checkpoint(BaseModel):
    # further keys are allowed: they describe the run (input hashes, its kind) for resume
    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False)
    options: OptionsSchema
    ga: _GAState | None = None

    @model_validator(mode="after")
    def _consistent(self) -> _Checkpoint:
        if self.ga is not None:
            if len(self.ga.population) != self.options.population:
                raise ValueError(f"population holds {len(self.ga.population)} individuals, "
                                 f"options.population is {self.options.population}")
            if self.ga.generation > self.options.generations:
                raise ValueError(f"generation {self.ga.generation} is beyond "
                                 f"options.generations {self.options.generations}")
        return self


class _RunRecord(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False)
    options: OptionsSchema


def _validated(data: Any, schema: type[BaseModel], where: str) -> Any:
    try:
        schema.model_validate(data)
    except ValidationError as exc:
        raise schema_error(exc, where) from None
    return data


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """A run's ``checkpoint.json``, as written: ``{"options": ..., "ga": ...}``.

    Raises
    ------
    ConfigError
        For an unreadable file or one that does not match what the runner writes
        (NaN costs, an empty population, a population of another size than the options').
    """
    return _validated(read_json(path, "checkpoint"), _Checkpoint, f"checkpoint {path}")


def read_run_record(path: str | Path) -> dict[str, Any]:
    """A finished run's ``run.json`` (at least its ``options``)."""
    return _validated(read_json(path, "run record"), _RunRecord, f"run record {path}")


GAINS_REQUIRED_COLUMNS = ("loop", "source", "kp", "ki", "kd", "cost", "itae")


def read_gains(path: str | Path) -> pd.DataFrame:
    """A run's ``gains.csv``: one row per gain set with finite gains >= 0 and costs.

    Raises
    ------
    ConfigError
        For an unreadable file, missing columns, no rows, repeated sources, or gains and
        costs that are not finite numbers (gains also >= 0).
    """
    where = f"gains table {path}"
    text = read_text(path, "gains table", limit=MAX_CSV_FILE_BYTES)
    try:
        frame = pd.read_csv(io.StringIO(text))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else "no data"
        raise ConfigError(f"{where}: not a valid CSV table ({message})") from None
    missing = [c for c in GAINS_REQUIRED_COLUMNS if c not in frame.columns]
    if missing:
        raise ConfigError(f"{where}: missing column '{missing[0]}'")
    if frame.empty:
        raise ConfigError(f"{where}: no rows")
    repeated = frame["source"][frame["source"].duplicated()]
    if not repeated.empty:
        raise ConfigError(f"{where}: source {repeated.iloc[0]!r} appears twice")
    for column in ("kp", "ki", "kd", "cost", "itae"):
        values = pd.to_numeric(frame[column], errors="coerce")
        gain = column in ("kp", "ki", "kd")
        bad = ~values.map(math.isfinite) | (((values < 0) | (values > MAX_GAIN)) if gain
                                            else False)
        if bad.any():
            row = int(bad.to_numpy().nonzero()[0][0])
            raw = frame[column].iloc[row]
            shown = repr(raw) if isinstance(raw, str) else str(raw)
            sign = f" in [0, {MAX_GAIN:g}]" if gain else ""
            raise ConfigError(f"{where}: row {row + 1}, column '{column}': expected a finite "
                              f"number{sign}, got {shown}")
        frame[column] = values.astype(float)
    return frame
