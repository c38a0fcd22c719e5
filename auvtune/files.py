"""Every file auvtune reads goes through here: bounded, decoded, parsed and validated.

Vehicle, run config and batch files (TOML), a run's ``checkpoint.json`` and ``run.json``
(JSON) and its ``gains.csv`` are untrusted input. Each reader refuses, with one
:class:`~auvtune.errors.ConfigError` naming the file and the problem:

- a missing file, a directory, a file that cannot be opened;
- anything but a regular file (a named pipe, whose ``open`` would wait for a writer, a
  device such as ``/dev/zero``, a socket), before it is read;
- more than a size limit (:mod:`auvtune.limits`): at most the limit plus one byte is read;
- UTF-16 (a byte-order mark), binary data (NUL bytes), bytes that are not UTF-8;
- invalid TOML/JSON/CSV, nesting too deep for the parser;
- content that does not match the schema of what auvtune writes (wrong shape or type,
  NaN or infinity, an empty population).

The settings inside run configs, ``checkpoint.json`` and ``run.json`` are validated by the
settings schema (:mod:`auvtune.settings`; :mod:`auvtune.settings.records` reads the two
JSON files through :func:`read_json` and :class:`GAState`).
"""

from __future__ import annotations

import io
import json
import math
import os
import stat
import sys
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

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
from auvtune.units import plain_columns

if TYPE_CHECKING:  # pandas is loaded by read_gains: reading settings stays light
    import pandas as pd

__all__ = [
    "GAINS_REQUIRED_COLUMNS",
    "GAState",
    "JointGAState",
    "JointStage",
    "read_bytes",
    "read_gains",
    "read_json",
    "read_text",
    "read_toml",
    "schema_error",
]

_BOMS_UTF16 = (b"\xff\xfe", b"\xfe\xff")


def _size(limit: int) -> str:
    return f"{limit >> 20} MiB" if limit >= 1 << 20 else f"{limit >> 10} kB"


_SPECIAL = ((stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
            (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def _refuse_special(mode: int, where: str) -> None:
    """Raise unless ``mode`` is a regular file's: a pipe or device may never end or block."""
    if stat.S_ISDIR(mode):
        raise ConfigError(f"{where}: is a directory, expected a file")
    if not stat.S_ISREG(mode):
        kind = next((name for test, name in _SPECIAL if test(mode)), "not a regular file")
        raise ConfigError(f"{where}: is {kind}, expected a regular file")


def read_bytes(path: str | Path, what: str, *, limit: int = MAX_TEXT_FILE_BYTES) -> bytes:
    """The content of a regular file of at most ``limit`` bytes: the guard of every read.

    Raises
    ------
    ConfigError
        If the file is missing, not a regular file (a directory, named pipe, device or
        socket: refused before it is read), unreadable or larger than ``limit``.
    """
    where = f"{what} {path}"
    try:
        _refuse_special(os.stat(path).st_mode, where)  # a FIFO without a writer blocks open()
        # O_NONBLOCK: should the path become a FIFO after the check, open() does not wait
        with os.fdopen(os.open(path, os.O_RDONLY | os.O_NONBLOCK), "rb") as handle:
            _refuse_special(os.fstat(handle.fileno()).st_mode, where)
            data = handle.read(limit + 1)
    except FileNotFoundError:
        raise ConfigError(f"{where}: not found") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot be read ({exc.strerror})") from None
    except ConfigError:  # not a regular file (a ValueError too, unlike the one below)
        raise
    except ValueError:  # a NUL character in the path
        raise ConfigError(f"{what} {path!r}: not a valid path") from None
    if len(data) > limit:
        raise ConfigError(f"{where}: larger than the limit of {_size(limit)} (see README, Limits)")
    return data


def read_text(path: str | Path, what: str, *, limit: int = MAX_TEXT_FILE_BYTES) -> str:
    """The UTF-8 text of a file of at most ``limit`` bytes (a UTF-8 byte-order mark is dropped).

    Raises
    ------
    ConfigError
        For what :func:`read_bytes` refuses, and UTF-16, binary or not UTF-8 content.
    """
    where = f"{what} {path}"
    data = read_bytes(path, what, limit=limit)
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
    except ValueError as exc:  # Python's limit on an integer's digits, or a bad literal
        problem = (f"an integer of more than {sys.get_int_max_str_digits()} digits"
                   if "digits" in str(exc) else str(exc).splitlines()[0])
        raise ConfigError(f"{where}: not valid {kind} ({problem})") from None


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
    # validators are built at the first validation: a new run never reads a checkpoint
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False,
                              defer_build=True)


_Word = Annotated[int, Field(ge=0, lt=2**32)]


def _not_nan(value: float) -> float:
    if math.isnan(value):
        raise PydanticCustomError("nan_number", "expected a number, got NaN")
    return value


# a cost or violation: inf is a candidate that was not simulated (infeasible), NaN is corrupt
_Score = Annotated[float, Field(allow_inf_nan=True), AfterValidator(_not_nan)]
_GENES = 3  # kp, ki, kd of one loop, each a gene in [0, 1] (auvtune.tuning.genes)
_ROW_FORM = ("a row is three genes in [0, 1], a violation >= 0, then the cost (or two or "
             "three objectives)")


def _valid_row(row: list[float]) -> list[float]:
    for index, gene in enumerate(row[:_GENES]):
        if not 0.0 <= gene <= 1.0:
            raise PydanticCustomError("gene_range", "gene {index} is {value}, outside [0, 1]: "
                                      "{form}", {"index": index, "value": gene,
                                                 "form": _ROW_FORM})
    if row[_GENES] < 0.0:
        raise PydanticCustomError("negative_violation", "violation {value} is negative: {form}",
                                  {"value": row[_GENES], "form": _ROW_FORM})
    return row


# a GA individual as the checkpoint stores it: its three genes (auvtune.tuning.genes), then its
# fitness (constraint violation, cost) as auvtune.tuning.ga writes it
# (or violation, two or three objectives, as auvtune.tuning.nsga writes it)
_Row = Annotated[list[_Score], Field(min_length=_GENES + 2, max_length=_GENES + 4),
                 AfterValidator(_valid_row)]


def _nonzero_twister(state: tuple) -> tuple:
    # the generator's 19937 bits are the top bit of word 0 and words 1-623: all zero is the
    # one state it never leaves (every draw 0, so a resumed GA would stall)
    words = state[1]
    if not (words[0] & 0x80000000 or any(words[1:624])):
        raise PydanticCustomError("zero_state", "the Mersenne Twister state is all zero, "
                                  "which no generator reaches (every draw would be 0)")
    return state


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
    front_size: int | None = Field(default=None, ge=0)  # multi-objective runs


class GAState(_Schema):
    """The GA's state as ``checkpoint.json`` stores it (:func:`auvtune.tuning.ga.run_ga`)."""

    generation: int = Field(ge=0)
    population: list[_Row] = Field(min_length=1)
    hall_of_fame: list[_Row] = Field(min_length=1)
    log: list[_LogEntry] = Field(min_length=1)
    evaluations: int = Field(ge=0)
    # Python's random.getstate(): version 3, 624 32-bit words of the Mersenne Twister and
    # its position (<= 624), gauss_next
    random_state: Annotated[tuple[Literal[3], Annotated[list[_Word], Field(min_length=625,
                                                                           max_length=625)],
                                  float | None], Field(strict=False),
                            AfterValidator(_nonzero_twister)]

    @model_validator(mode="after")
    def _position(self) -> GAState:
        if self.random_state[1][-1] > 624:
            raise ValueError("random_state: the Mersenne Twister position must be <= 624")
        # the GA logs generations 0 to `generation`, one row each, counting its evaluations
        if [entry.generation for entry in self.log] != list(range(self.generation + 1)):
            raise ValueError(f"log holds generations {_span(self.log)}, expected "
                             f"{_span(range(self.generation + 1))} (one row per generation up "
                             f"to generation {self.generation})")
        logged = sum(entry.evaluations for entry in self.log)
        if self.evaluations != logged:
            raise ValueError(f"evaluations is {self.evaluations}, expected {logged}, the sum "
                             "of the log's evaluations")
        return self


def _valid_joint_row(row: list[float]) -> list[float]:
    # a joint individual: six genes (velocity's kp, ki, kd, then roll's), violation, cost
    for index, gene in enumerate(row[:2 * _GENES]):
        if not 0.0 <= gene <= 1.0:
            raise PydanticCustomError("gene_range", "gene {index} is {value}, outside [0, 1]",
                                      {"index": index, "value": gene})
    if row[2 * _GENES] < 0.0:
        raise PydanticCustomError("negative_violation", "violation {value} is negative",
                                  {"value": row[2 * _GENES]})
    return row


_JointRow = Annotated[list[_Score], Field(min_length=2 * _GENES + 2,
                                          max_length=2 * _GENES + 2),
                      AfterValidator(_valid_joint_row)]


class JointGAState(GAState):
    """The joint GA's state (six genes per individual) in a joint run's checkpoint."""

    population: list[_JointRow] = Field(min_length=1)
    hall_of_fame: list[_JointRow] = Field(min_length=1)


class JointStage(_Schema):
    """A finished stage of a joint run, as its checkpoint stores it
    (:func:`auvtune.tuning.joint_search.tune_joint`)."""

    best: list[Annotated[float, Field(ge=0.0, le=1.0)]] = Field(min_length=_GENES,
                                                                max_length=2 * _GENES)
    log: list[_LogEntry] = Field(min_length=1)
    evaluations: int = Field(ge=0)
    best_violation: float = Field(ge=0.0)
    seconds: float = Field(ge=0.0)
    notes: list[str]


def _span(log) -> str:
    """``"0 to 2"`` for log entries (or generation numbers) 0, 1, 2."""
    numbers = [getattr(entry, "generation", entry) for entry in log]
    if numbers == list(range(numbers[0], numbers[0] + len(numbers))):
        return f"{numbers[0]} to {numbers[-1]}" if len(numbers) > 1 else str(numbers[0])
    return ", ".join(map(str, numbers[:6])) + (", ..." if len(numbers) > 6 else "")


GAINS_REQUIRED_COLUMNS = ("loop", "source", "kp", "ki", "kd", "cost", "itae")


def read_gains(path: str | Path, loop: str | None = None) -> pd.DataFrame:
    """A run's ``gains.csv``: one row per gain set with finite gains >= 0 and costs.

    Parameters
    ----------
    path : path
    loop : str, optional
        The loop its run's ``run.json`` records: every row must be of that loop.

    Raises
    ------
    ConfigError
        For an unreadable file, missing columns, no rows, repeated sources, gains and
        costs that are not finite numbers (gains also >= 0), or rows of another loop.
    """
    import pandas as pd

    where = f"gains table {path}"
    text = read_text(path, "gains table", limit=MAX_CSV_FILE_BYTES)
    try:
        frame = pd.read_csv(io.StringIO(text))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else "no data"
        raise ConfigError(f"{where}: not a valid CSV table ({message})") from None
    frame = frame.rename(columns=plain_columns(frame.columns))  # kp_N_s_per_m -> kp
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
    other = frame["loop"].astype(str) != loop
    if loop is not None and other.any():
        row = int(other.to_numpy().nonzero()[0][0])
        raise ConfigError(f"{where}: row {row + 1} holds {frame['loop'].iloc[row]!r} gains, but "
                          f"run.json records a {loop} run: the run folder's files disagree")
    return frame
