"""A run's settings from their sources: the schema's defaults, then a run config file, then
the command line (:func:`resolve_run`); and batch files (:func:`load_batch`).

Each source is validated on its own first, so that an error names where the bad value came
from (the file and key, or the flag); the merged settings are then validated whole, which
adds the checks that involve several options. Config files are data: they are parsed as
TOML and validated, never executed.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

# the run's settings are resolved and checked before numpy and the model are loaded (a bad
# value is answered at once): the model, the vehicle and the run folders are imported where
# they are needed
from auvtune.errors import AuvtuneError, ConfigError, UsageError
from auvtune.files import read_toml
from auvtune.limits import MAX_BATCH_RUNS, RunEstimate, admit
from auvtune.settings import RunSettings
from auvtune.settings.base import PAPER_CURRENT
from auvtune.settings.fields import Override, settings_error
from auvtune.settings.options import assignments, command_line_fields
from auvtune.settings.schema import Loop

__all__ = ["BatchRun", "PlannedRun", "command_line_settings", "load_batch", "load_run_config",
           "merged", "plan_run", "resolve_run", "validated"]

_PARTIAL = {"partial": True}  # one source of a merge: the whole-run checks come later


def merged(base: dict, update: dict) -> dict:
    """``base`` with ``update``'s keys, tables merged key by key."""
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and key != "gains":
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


def validated(raw: dict, where: str | None = None, prefix: str = "", *,
              partial: bool = False) -> RunSettings:
    """Settings from raw (nested) data; an error names ``where`` and the key, or, without
    ``where``, the command-line flag."""
    try:
        return RunSettings.model_validate(raw, context=_PARTIAL if partial else None)
    except ValidationError as exc:
        raise settings_error(exc, RunSettings, where, prefix) from None


def _file_settings(raw: Any, path: Path, what: str, prefix: str = "") -> dict:
    """The keys a config table sets, checked, with its vehicle path made relative to it."""
    if not isinstance(raw, dict):
        raise ConfigError(f"{what} {path}: key '{prefix.rstrip('.')}': expected a table")
    validated(raw, f"{what} {path}", prefix, partial=True)
    vehicle = raw.get("vehicle")
    if vehicle is not None and not Path(vehicle).is_absolute():
        raw = {**raw, "vehicle": str(Path(path).parent / vehicle)}
    return raw


def load_run_config(path: str | Path) -> dict[str, Any]:
    """The settings a run config file sets (only those, as nested data), checked.

    Raises
    ------
    ConfigError
        For a missing file, invalid TOML, an unknown key, a wrong type or an out-of-range
        value; the message names the file and the key.
    """
    path = Path(path)
    return _file_settings(read_toml(path, "config file"), path, "config file")


def command_line_settings(given: dict[str, Any]) -> dict[str, Any]:
    """Nested settings from command-line values keyed by option name (``horizon``,
    ``no_saturation``, ...; see :func:`auvtune.settings.schema.command_line_fields`), checked
    and named by their flags."""
    fields = command_line_fields()
    raw: dict[str, Any] = {}
    for name, value in given.items():
        path, inverted = fields[name]
        value = (not value) if inverted else value
        if isinstance(value, Path):
            value = str(value)
        elif isinstance(value, list):
            value = tuple(value)
        table = raw
        for part in path[:-1]:
            table = table.setdefault(part, {})
        table[path[-1]] = value
    validated(raw, partial=True)
    return raw


def resolve_run(loop: str, *, given: dict[str, Any] | None = None,
                config: str | Path | None = None, optimise: bool = True,
                base: dict | None = None, sets: list[str] | tuple[str, ...] = ()
                ) -> RunSettings:
    """A run's settings: the defaults (or ``base``, a finished run's settings for
    ``simulate --from``), then a run config file, then the command line's options, then its
    ``--set KEY=VALUE`` (:func:`auvtune.settings.options.assignments`).

    Parameters
    ----------
    loop : str
        The command's loop; a config file that names another is refused.
    given : dict
        Values given on the command line, by option name (:func:`command_line_settings`).
    config : path, optional
        A run config file (TOML).
    optimise : bool
        False for ``simulate``, which needs ``--gains``.
    sets : list of str
        ``--set KEY=VALUE`` assignments.

    Raises
    ------
    ConfigError
        Naming the first bad value, its flag or its file and key.
    """
    from_file = load_run_config(config) if config is not None else {}
    if from_file.get("loop") not in (None, loop):  # simulate's too: the loop is the command's
        command = loop if optimise else f"simulate {loop}"
        raise ConfigError(f"config file {config}: loop {from_file['loop']!r} does not match "
                          f"'auvtune {command}'")
    raw = merged(merged(base or {}, from_file), command_line_settings(given or {}))
    raw = merged(merged(raw, assignments(sets)), {"loop": loop})
    settings = validated(raw)
    if not optimise and not settings.gains:
        raise UsageError("simulate needs --gains KP,KI,KD")
    return settings


@dataclass(frozen=True)
class PlannedRun:
    """A run about to start: its settings (``None``: resumed from the checkpoint), its
    folder and the memory and time it needs."""

    settings: RunSettings | None
    folder: Path
    estimate: RunEstimate | None


def plan_run(loop: str, *, given: dict[str, Any] | None = None,
             config: str | Path | None = None, resume: str | Path | None = None,
             out: str | Path | None = None, optimise: bool = True,
             base: dict | None = None, sets: list[str] | tuple[str, ...] = ()) -> PlannedRun:
    """Everything a tuning command settles before it starts: the settings
    (:func:`resolve_run`), the run folder (``out``, or ``results/LOOP-TIME-seedN``) and the
    vehicle's numerical scales; or, with ``resume``, the folder to continue.

    Raises
    ------
    ConfigError
        For bad settings or vehicle, or options given with ``resume``.
    """
    if resume is not None:
        if config is not None or given or sets:
            raise UsageError("--resume continues a run with its recorded options: give no others")
        return PlannedRun(None, _resumable(resume), None)
    settings = resolve_run(loop, given=given, config=config, optimise=optimise, base=base,
                           sets=sets)
    from auvtune.model.run_vehicle import load_vehicle_for
    from auvtune.model.scales import check_scales
    from auvtune.runs.folders import default_run_folder

    estimate = settings.estimate(optimise)
    admit(estimate)  # before anything is allocated
    folder = Path(out) if out is not None else default_run_folder(loop, settings.seed)
    check_scales(load_vehicle_for(settings))
    return PlannedRun(settings, folder, estimate)


def _resumable(resume: str | Path) -> Path:
    """``--resume``'s folder: a run folder's path, not the current, parent or root folder."""
    folder = Path(resume)
    try:
        named = folder.name not in ("", ".", "..") and bool(folder.resolve().name)
    except (ValueError, OSError):  # a NUL character, a loop of symbolic links
        named = False
    if not named:
        raise UsageError(f"--resume {str(resume)!r}: expected the folder of an interrupted "
                          "run such as results/run1, not the current, parent or root folder")
    return folder


# --------------------------------------------------------------------------- batches


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class _Matrix(_Strict):
    loop: list[Loop] = Field(min_length=1)
    disturbance: list[Literal["none", "current", "wave"]] = Field(default=["none"],
                                                                  min_length=1)
    seed: list[int] = Field(default=[0], min_length=1)
    vehicle_overrides: list[dict[str, Override]] = Field(default=[{}], min_length=1)


class BatchRun(BaseModel):
    """One resolved run of a batch: its name, its kind of disturbance and its settings."""

    model_config = ConfigDict(frozen=True)
    name: str
    disturbance: str
    settings: RunSettings


def _disturbance(raw: dict, kind: str, base: RunSettings) -> dict:
    """A matrix entry's scenario: no disturbance, the base's current (or the paper's), or
    waves."""
    scenario = dict(raw.get("scenario", {}))
    if kind == "current":
        scenario["current"] = base.scenario.current or PAPER_CURRENT
    else:
        scenario["current"] = None
    scenario["wave"] = kind == "wave"
    return {**raw, "scenario": scenario}


def _disturbance_of(settings: RunSettings) -> str:
    if settings.scenario.current is not None:
        return "current"
    return "wave" if settings.scenario.wave_enabled else "none"


def _check_batch_shape(raw: dict, path: Path) -> None:
    """``defaults`` a table, ``run`` and ``matrix`` arrays of tables, within the run limit."""
    unknown = sorted(set(raw) - {"defaults", "run", "matrix"})
    if unknown:
        raise ConfigError(f"batch file {path}: unknown key '{unknown[0]}' (expected defaults, "
                          "run, matrix)")
    if not isinstance(raw.get("defaults", {}), dict):
        raise ConfigError(f"batch file {path}: key 'defaults': expected a table [defaults]")
    for key in ("run", "matrix"):
        entries = raw.get(key, [])
        if not isinstance(entries, list):
            raise ConfigError(f"batch file {path}: key '{key}': expected tables [[{key}]]")
        for index, entry in enumerate(entries):
            if not isinstance(entry, dict):
                raise ConfigError(f"batch file {path}: key '{key}.{index}': expected a table")
    if len(raw.get("run", [])) > MAX_BATCH_RUNS:
        raise ConfigError(f"batch file {path}: {len(raw['run']):,} [[run]] tables, above the "
                          f"limit of {MAX_BATCH_RUNS:,} (see README, Limits)")


def _named_runs(raw: dict, defaults: dict, path: Path) -> list[tuple[str, str, dict]]:
    from auvtune.runs.folders import check_folder_name

    runs = []
    for index, entry in enumerate(raw.get("run", [])):
        entry = dict(entry)
        name = entry.pop("name", None)
        options = merged(defaults, _file_settings(entry, path, "batch file", f"run.{index}."))
        if options.get("loop") is None:
            raise ConfigError(f"batch file {path}: key 'run.{index}.loop': missing")
        partial = validated(options, partial=True)
        if name is None:
            name = f"{partial.loop}-{_disturbance_of(partial)}-seed{partial.seed}"
        elif (problem := check_folder_name(name)) is not None:  # it becomes a folder
            raise ConfigError(f"batch file {path}: key 'run.{index}.name': {name!r} is not a "
                              f"safe folder name ({problem}); use letters, digits, '-', '_' "
                              "and '.'")
        runs.append((name, _disturbance_of(partial), options))
    return runs


def _matrix_runs(raw: dict, defaults: dict, path: Path, before: int
                 ) -> list[tuple[str, str, dict]]:
    base = validated(defaults, partial=True)
    runs = []
    for index, entry in enumerate(raw.get("matrix", [])):
        try:
            matrix = _Matrix.model_validate(entry)
        except ValidationError as exc:
            raise settings_error(exc, _Matrix, f"batch file {path}", f"matrix.{index}.") from None
        size = math.prod(len(values) for values in (matrix.loop, matrix.disturbance,
                                                     matrix.seed, matrix.vehicle_overrides))
        if before + len(runs) + size > MAX_BATCH_RUNS:  # counted before it is expanded
            raise ConfigError(f"batch file {path}: key 'matrix.{index}': "
                              f"{before + len(runs) + size:,} runs, above the limit of "
                              f"{MAX_BATCH_RUNS:,} (see README, Limits)")
        product = itertools.product(matrix.loop, matrix.disturbance, matrix.seed,
                                    enumerate(matrix.vehicle_overrides))
        for loop, kind, seed, (variant, overrides) in product:
            if kind == "current" and loop != "velocity":  # a current makes no rotation
                continue
            options = _disturbance(merged(defaults, {"loop": loop, "seed": seed}), kind, base)
            options["vehicle_overrides"] = {**base.vehicle_overrides, **overrides}
            suffix = f"-v{variant}" if len(matrix.vehicle_overrides) > 1 else ""
            runs.append((f"{loop}-{kind}-seed{seed}{suffix}", kind, options))
    return runs


def load_batch(path: str | Path) -> list[BatchRun]:
    """Expand a batch file into its runs, all validated before anything runs.

    The file has optional ``[defaults]`` (a run config), any number of ``[[run]]`` tables
    (a run config with a ``name``) and ``[[matrix]]`` tables (``loop``, ``disturbance`` among
    none/current/wave, ``seed``, ``vehicle_overrides``: lists whose product is run).
    A current only applies to the velocity loop (it makes no rotation); the matrix leaves
    out roll and pitch with a current.

    Raises
    ------
    ConfigError
        For any bad entry (naming the file and the key), or a batch with no runs.
    """
    from auvtune.model.run_vehicle import load_vehicle_for
    from auvtune.model.scales import check_scales
    from auvtune.runs.folders import first_collision

    path = Path(path)
    raw = read_toml(path, "batch file")
    _check_batch_shape(raw, path)
    defaults = _file_settings(raw.get("defaults", {}), path, "batch file", "defaults.")
    named = _named_runs(raw, defaults, path)
    entries = named + _matrix_runs(raw, defaults, path, len(named))
    if not entries:
        raise ConfigError(f"batch file {path}: no runs (add [[run]] or [[matrix]] tables)")
    collision = first_collision([name for name, _, _ in entries])
    if collision is not None and collision[0] == collision[1]:
        raise ConfigError(f"batch file {path}: two runs are named {collision[0]!r}")
    if collision is not None:
        raise ConfigError(f"batch file {path}: runs {collision[0]!r} and {collision[1]!r} "
                          "would share one folder (names must differ beyond case and "
                          "Unicode form)")
    runs, checked = [], set()
    for name, kind, options in entries:  # every run, and every vehicle, before any starts
        try:
            settings = validated(options)
            key = repr((settings.vehicle, sorted(settings.vehicle_overrides.items())))
            if key not in checked:
                check_scales(load_vehicle_for(settings))
                checked.add(key)
        except AuvtuneError as exc:
            raise ConfigError(f"batch file {path}: run {name!r}: {exc}") from None
        runs.append(BatchRun(name=name, disturbance=kind, settings=settings))
    return runs

