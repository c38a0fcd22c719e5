"""A run's ``checkpoint.json`` and ``run.json``: the settings as the schema dumps them, read
back through it (untrusted input: every value is validated again)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from auvtune.errors import ConfigError
from auvtune.files import GAState, JointGAState, JointStage, read_json
from auvtune.settings.fields import settings_error
from auvtune.settings.schema import RunSettings

__all__ = ["read_checkpoint", "read_joint_checkpoint", "read_joint_run_record",
           "read_run_record"]


_SHA256 = Annotated[str, Field(pattern="^[0-9a-f]{64}$")]


class _InputHashes(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    vehicle_sha256: _SHA256
    settings_sha256: _SHA256


class _Checkpoint(BaseModel):
    # every key auvtune.runs.execute writes; the GA state only after the first generation
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)
    kind: Literal["tuning"] = Field(description='"tuning" (only tuning runs keep one)')
    settings: RunSettings
    inputs: _InputHashes = Field(
        description='{"vehicle_sha256": ..., "settings_sha256": ...}, the SHA-256 hex '
                    "digests of the vehicle file and of the settings")
    plots: bool = Field(description="true or false (whether the run writes plots)")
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
            count = len(self.settings.objectives) or 1
            for row in self.ga.population + self.ga.hall_of_fame:
                if len(row) != 4 + count:  # genes, violation, cost or objectives
                    raise ValueError(f"an individual has {len(row)} numbers, expected "
                                     f"{4 + count} for {count} objective(s)")
        return self


_STAGES = ("velocity", "roll", "joint")  # a joint run's GAs, in order


class _JointState(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)
    stage: Literal["velocity", "roll", "joint"]
    ga: dict
    done: dict[Literal["velocity", "roll", "joint"], JointStage]

    @model_validator(mode="after")
    def _consistent(self) -> _JointState:
        earlier = list(_STAGES[:_STAGES.index(self.stage)])
        if list(self.done) != earlier:
            raise ValueError(f"done holds stages {list(self.done)}, expected {earlier} "
                             f"before stage {self.stage!r}")
        try:
            (JointGAState if self.stage == "joint" else GAState).model_validate(self.ga)
        except ValidationError as exc:
            error = exc.errors()[0]
            where = ".".join(map(str, error["loc"]))
            raise ValueError(f"ga.{where}: {error['msg']}") from None
        return self


class _JointSettings(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)
    velocity: RunSettings
    roll: RunSettings
    combine: Literal["sum", "max"]


class _JointCheckpoint(BaseModel):
    # every key auvtune.runs.joint_run writes; the state only after the first generation
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)
    kind: Literal["joint"] = Field(description='"joint" (a joint velocity-roll run)')
    settings: _JointSettings
    inputs: dict[Literal["velocity", "roll"], _InputHashes] = Field(
        description='{"velocity": ..., "roll": ...}, each loop\'s input hashes')
    plots: bool = Field(description="true or false (whether the run writes plots)")
    ga: _JointState | None = None

    @model_validator(mode="after")
    def _consistent(self) -> _JointCheckpoint:
        if self.ga is not None:
            population = self.settings.velocity.ga.population
            if len(self.ga.ga.get("population", [])) != population:
                raise ValueError(f"the {self.ga.stage} GA's population is not of "
                                 f"settings.ga.population {population} individuals")
        return self


def read_joint_checkpoint(path: str | Path) -> tuple[dict[str, Any], RunSettings,
                                                     RunSettings, str]:
    """A joint run's ``checkpoint.json`` as written, both loops' validated settings and how
    their costs combine.

    Raises
    ------
    ConfigError
        As :func:`read_checkpoint`, and for stages out of order.
    """
    data, record = _read(path, _JointCheckpoint, "checkpoint")
    chosen = record.settings
    return data, chosen.velocity, chosen.roll, chosen.combine


class _RunRecord(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False)
    settings: RunSettings


class _JointRunSettings(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False)
    velocity: RunSettings
    roll: RunSettings


class _JointRunRecord(BaseModel):
    model_config = ConfigDict(extra="allow", strict=True, allow_inf_nan=False)
    settings: _JointRunSettings


def _shown(value: Any, limit: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _read(path: str | Path, schema: type[BaseModel], what: str,
          data: Any = None) -> tuple[dict, BaseModel]:
    """``data`` (read from ``path`` unless given) validated by ``schema``."""
    where = f"{what} {path}"
    data = read_json(path, what) if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: got {_shown(data)}, expected a JSON object with the "
                          "run's 'settings'")
    if "options" in data and "settings" not in data:
        raise ConfigError(f"{where}: written by auvtune 0.1 (flat 'options', before the "
                          "settings schema): run it again with this release")
    settings = data.get("settings")
    if isinstance(settings, dict):
        if "loop" in settings and "idealised" not in settings:
            # a run recorded before the loop as flown became the default: the paper's loop
            settings = {**settings, "idealised": True}
        controller = settings.get("controller")
        if isinstance(controller, dict) and "discretisation" not in controller:
            # recorded before the derivative filter's discretisation was a choice
            settings = {**settings, "controller": {**controller,
                                                   "discretisation": "step-invariant"}}
        data = {**data, "settings": _before_surge_drag(settings)}
    try:
        return data, schema.model_validate(data)
    except ValidationError as exc:
        error = exc.errors()[0]
        field = schema.model_fields.get(str(error["loc"][0])) if error["loc"] else None
        if field is not None and field.description and len(error["loc"]) == 1:
            # a top-level key: say what it holds (a bare "Input should be ..." does not)
            problem = "missing" if error["type"] == "missing" else f"got {_shown(error['input'])}"
            raise ConfigError(f"{where}: key '{error['loc'][0]}': {problem}, expected "
                              f"{field.description}") from None
        raise settings_error(exc, schema, where, usage=False) from None


def read_checkpoint(path: str | Path) -> tuple[dict[str, Any], RunSettings]:
    """A run's ``checkpoint.json`` as written, and its validated settings.

    Raises
    ------
    ConfigError
        For an unreadable file, one of an earlier release, or one that does not match what
        the runner writes (NaN costs, an empty population, a population of another size
        than the settings', genes outside [0, 1], a negative violation, a log that is not
        one row per generation, a missing key such as the input hashes).
    """
    data, record = _read(path, _Checkpoint, "checkpoint")
    return data, record.settings


def read_run_record(path: str | Path) -> tuple[dict[str, Any], RunSettings]:
    """A finished single-loop run's ``run.json`` as written, and its validated settings.

    Raises
    ------
    ConfigError
        For an unreadable record, one of an earlier release, one that does not match what a
        run writes, or the record of a joint run (two loops' settings; ``robust``, which
        reads this, assesses one loop; ``validate`` reads a joint run another way).
    """
    data = read_json(path, "run record")
    if isinstance(data, dict) and data.get("kind") == "joint":
        raise ConfigError(f"run record {path}: a joint run (auvtune joint): robust accepts "
                          "single-loop runs only (auvtune velocity, roll, pitch)")
    data, record = _read(path, _RunRecord, "run record", data)
    return data, record.settings


def read_joint_run_record(path: str | Path, data: Any = None
                          ) -> tuple[dict[str, Any], RunSettings, RunSettings]:
    """A finished joint run's ``run.json`` (``data``, if already read) and both loops'
    validated settings.

    Raises
    ------
    ConfigError
        For an unreadable record, or one whose ``settings.velocity`` or ``settings.roll``
        does not match what a run writes (the message names the key).
    """
    data = read_json(path, "run record") if data is None else data
    settings = data.get("settings") if isinstance(data, dict) else None
    if isinstance(data, dict) and not (isinstance(settings, dict) and all(
            isinstance(settings.get(name), dict) for name in ("velocity", "roll"))):
        raise ConfigError(f"run record {path}: key 'settings': expected the velocity and "
                          "roll loops' settings")
    for name in ("velocity", "roll") if isinstance(settings, dict) else ():
        loop = settings[name].get("loop")
        if loop != name:  # before validation: another loop's settings fail on its options
            raise ConfigError(f"run record {path}: key 'settings.{name}.loop': got "
                              f"{_shown(loop)}, expected '{name}'")
    data, record = _read(path, _JointRunRecord, "run record", data)
    return data, record.settings.velocity, record.settings.roll


def _before_surge_drag(settings: dict) -> dict:
    """A loop's recorded settings (or a joint run's, each loop's) written before the quadratic
    surge drag and the verdict's margin levels were defaults: the linear drag, Ms alone."""
    if "loop" not in settings:
        return {key: _before_surge_drag(value) if isinstance(value, dict) and "loop" in value
                else value for key, value in settings.items()}
    if "surge_drag" not in settings:
        settings = {**settings, "surge_drag": "linear"}
    constraints = settings.get("constraints")
    if isinstance(constraints, dict) and "verdict_margins" not in constraints:
        settings = {**settings, "constraints": {**constraints, "verdict_margins": False}}
    return settings

