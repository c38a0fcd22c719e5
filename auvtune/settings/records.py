"""A run's ``checkpoint.json`` and ``run.json``: the settings as the schema dumps them, read
back through it (untrusted input: every value is validated again)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError, model_validator

from auvtune.errors import ConfigError
from auvtune.files import GAState, read_json
from auvtune.settings.fields import settings_error
from auvtune.settings.schema import RunSettings

__all__ = ["read_checkpoint", "read_run_record"]


class _Checkpoint(BaseModel):
    # further keys are allowed: they describe the run (input hashes, its kind) for resume
    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False)
    settings: RunSettings
    ga: GAState | None = None

    @model_validator(mode="after")
    def _consistent(self) -> _Checkpoint:
        if self.ga is not None:
            if len(self.ga.population) != self.settings.ga.population:
                raise ValueError(f"population holds {len(self.ga.population)} individuals, "
                                 f"settings.ga.population is {self.settings.ga.population}")
            if self.ga.generation > self.settings.ga.generations:
                raise ValueError(f"generation {self.ga.generation} is beyond "
                                 f"settings.ga.generations {self.settings.ga.generations}")
        return self


class _RunRecord(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False)
    settings: RunSettings


def _read(path: str | Path, schema: type[BaseModel], what: str) -> tuple[dict, BaseModel]:
    where = f"{what} {path}"
    data = read_json(path, what)
    if isinstance(data, dict) and "options" in data and "settings" not in data:
        raise ConfigError(f"{where}: written by auvtune 0.1 (flat 'options', before the "
                          "settings schema): run it again with this release")
    try:
        return data, schema.model_validate(data)
    except ValidationError as exc:
        raise settings_error(exc, schema, where) from None


def read_checkpoint(path: str | Path) -> tuple[dict[str, Any], RunSettings]:
    """A run's ``checkpoint.json`` as written, and its validated settings.

    Raises
    ------
    ConfigError
        For an unreadable file, one of an earlier release, or one that does not match what
        the runner writes (NaN costs, an empty population, a population of another size
        than the settings').
    """
    data, record = _read(path, _Checkpoint, "checkpoint")
    return data, record.settings


def read_run_record(path: str | Path) -> tuple[dict[str, Any], RunSettings]:
    """A finished run's ``run.json`` as written, and its validated settings."""
    data, record = _read(path, _RunRecord, "run record")
    return data, record.settings
