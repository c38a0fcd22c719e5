"""Run and batch config files (TOML): schema, validation, and the options they resolve to.

A run's settings pass through one flat dict of *options*, keyed like the command-line
options (``current``, ``population``, ``wave_damping``, ...). Defaults, then a config file,
then the options given on the command line fill it in that order; :func:`run_settings`
turns it into a validated :class:`~auvtune.tuning.tune.RunSettings`. Config files are data: they
are parsed as TOML and validated, never executed.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError

from auvtune.errors import AuvtuneError, ConfigError
from auvtune.files import read_toml, schema_error
from auvtune.limits import (
    MAX_BATCH_RUNS,
    MAX_CURRENT_LEVELS,
    MAX_FILTER_BANDWIDTH,
    MAX_GAIN_SETS,
    MAX_GENERATIONS,
    MAX_POPULATION,
    MAX_SCENARIOS,
    RunEstimate,
    check_count,
    estimate_run,
)
from auvtune.loop.plants import LOOPS
from auvtune.model.perturbation import parse_spread
from auvtune.runs.folders import check_folder_name, first_collision
from auvtune.sim.disturbances import TABLE3_PEAK_PERIOD, WaveSpec
from auvtune.sim.scenarios import ScenarioSpec, parse_current
from auvtune.tuning.constraints import Constraints
from auvtune.tuning.ga import GASettings
from auvtune.tuning.robust import ROBUST_COMBINE, RobustSettings
from auvtune.tuning.tune import RunSettings, parse_bounds

__all__ = [
    "DEFAULT_OPTIONS",
    "BatchRun",
    "load_batch",
    "load_run_config",
    "run_estimate",
    "run_settings",
]

DEFAULT_OPTIONS: dict[str, Any] = {
    "loop": None,
    "current": None,
    "current_levels": 5,
    "current_time": 150.0,
    "combine": "mean",
    "wave": False,
    "omega0": 0.7302,
    "wave_intensity": 1639.98,
    "wave_damping": 0.1,
    "wave_height": 4.1,
    "wave_form": "sea-state",
    "wave_realisations": 1,
    "hs": 4.1,
    "tp": TABLE3_PEAK_PERIOD,
    "spectrum": "pm",
    "gamma": 3.3,
    "depth": 5.0,
    "reference": None,
    "seed": 0,
    "population": 40,
    "generations": 25,
    "bounds": None,
    "cost": "itae",
    "horizon": 300.0,
    "dt": 0.05,
    "filter_bandwidth": 20.0,
    "no_saturation": False,
    "vehicle": None,
    "vehicle_overrides": {},
    "gains": [],
    "effort_weight": 0.0,
    "inner": None,
    "max_ms": 2.0,
    "min_gm": None,
    "min_pm": None,
    "max_mt": None,
    "max_recovery": None,
    "no_constraints": False,
    "sensor_noise": 0.0,
    "derivative": "error",
    "setpoint_weight": 1.0,
    "robust_samples": 0,  # robust tuning (auvtune.tuning.robust): 0 = the nominal vehicle only
    "spread": "10%",
    "robust_combine": "mean",
}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


class _Scenario(_Strict):
    current: str | float | None = None
    current_levels: int = Field(default=5, ge=1)
    current_time: float = Field(default=150.0, ge=0)
    reference: float | None = None
    horizon: float = Field(default=300.0, gt=0)
    dt: float = Field(default=0.05, gt=0)
    wave: bool = False
    wave_realisations: int = Field(default=1, ge=1)
    omega0: float = Field(default=0.7302, gt=0)
    wave_intensity: float = Field(default=1639.98, gt=0)
    wave_damping: float = Field(default=0.1, gt=0)
    wave_height: float = Field(default=4.1, gt=0)
    wave_form: Literal["sea-state", "paper", "eq46"] = "sea-state"
    hs: float = Field(default=4.1, gt=0)
    tp: float = Field(default=TABLE3_PEAK_PERIOD, gt=0)
    spectrum: Literal["pm", "jonswap"] = "pm"
    gamma: float = Field(default=3.3, gt=0)
    depth: float = Field(default=5.0, ge=0)
    sensor_noise: float = Field(default=0.0, ge=0)


def _ordered(pair: list[float]) -> list[float]:
    if not 0 <= pair[0] < pair[1]:
        raise ValueError(f"expected [LOW, HIGH] with 0 <= LOW < HIGH, got {pair}")
    return pair


# one gain's search interval [LOW, HIGH]; the three of kp, ki, kd make ga.bounds
_BoundsPair = Annotated[list[float], Field(min_length=2, max_length=2), AfterValidator(_ordered)]


class _GA(_Strict):
    population: int = Field(default=40, ge=4)
    generations: int = Field(default=25, ge=1)
    bounds: list[_BoundsPair] | None = Field(default=None, min_length=3, max_length=3)


class _Controller(_Strict):
    filter_bandwidth: float = Field(default=20.0, gt=0)
    saturate: bool = True
    derivative: Literal["error", "measurement"] = "error"
    setpoint_weight: float = Field(default=1.0, ge=0, le=1)


class _Constraints(_Strict):
    enabled: bool = True
    max_ms: float | None = Field(default=2.0, gt=1)
    min_gm: float | None = Field(default=None, gt=0)
    min_pm: float | None = Field(default=None, gt=0, lt=180)
    max_mt: float | None = Field(default=None, gt=1)
    max_recovery: float | None = Field(default=None, gt=0)


class _Robust(_Strict):
    samples: int = Field(default=0, ge=0)
    spread: str | float = "10%"
    combine: Literal["mean", "worst"] = "mean"


class _RunConfig(_Strict):
    loop: Literal["velocity", "roll", "pitch"] | None = None
    seed: int = Field(default=0, ge=0)
    cost: Literal["itae", "iae", "ise", "itse"] = "itae"
    combine: Literal["mean", "max"] = "mean"
    effort_weight: float = Field(default=0.0, ge=0)
    inner: Literal["placement", "lqr", "none"] | None = None
    vehicle: str | None = None
    scenario: _Scenario = Field(default_factory=_Scenario)
    ga: _GA = Field(default_factory=_GA)
    controller: _Controller = Field(default_factory=_Controller)
    constraints: _Constraints = Field(default_factory=_Constraints)
    robust: _Robust = Field(default_factory=_Robust)
    vehicle_overrides: dict[str, float] = Field(default_factory=dict)
    gains: list[str] = Field(default_factory=list)


def _read_toml(path: Path, what: str) -> dict:
    return read_toml(path, what)


def _explain(exc: ValidationError, path: Path, what: str, prefix: str = "") -> ConfigError:
    return schema_error(exc, f"{what} {path}", prefix)


def _flatten(config: _RunConfig, base: Path, given: dict) -> dict[str, Any]:
    """Flat options from a validated config, only for the keys the file sets."""
    flat: dict[str, Any] = {}
    for key in ("loop", "seed", "cost", "combine", "gains", "effort_weight", "inner"):
        if key in given:
            flat[key] = getattr(config, key)
    if "vehicle" in given and config.vehicle is not None:
        vehicle = Path(config.vehicle)
        flat["vehicle"] = str(vehicle if vehicle.is_absolute() else base / vehicle)
    for section in ("scenario", "ga", "controller", "constraints", "robust"):
        for key in given.get(section, {}):
            value = getattr(getattr(config, section), key)
            if section == "robust":  # [robust] samples, spread, combine
                flat[{"samples": "robust_samples", "spread": "spread",
                      "combine": "robust_combine"}[key]] = value
            elif section == "controller" and key == "saturate":
                flat["no_saturation"] = not value
            elif section == "constraints" and key == "enabled":
                flat["no_constraints"] = not value
            elif key == "current" and value is not None:
                flat["current"] = str(value)
            elif key == "bounds" and value is not None:
                flat["bounds"] = [list(pair) for pair in value]  # numbers, full precision
            else:
                flat[key] = value
    if "vehicle_overrides" in given:
        flat["vehicle_overrides"] = dict(config.vehicle_overrides)
    return flat


def _validate(raw: dict, path: Path, what: str, prefix: str = "") -> dict[str, Any]:
    try:
        config = _RunConfig.model_validate(raw)
    except ValidationError as exc:
        raise _explain(exc, path, what, prefix) from None
    return _flatten(config, Path(path).parent, raw)


def load_run_config(path: str | Path) -> dict[str, Any]:
    """Options set by a run config file (only those it sets).

    Raises
    ------
    ConfigError
        For a missing file, invalid TOML, an unknown key, a wrong type or an out-of-range
        value; the message names the file and the key.
    """
    path = Path(path)
    return _validate(_read_toml(path, "config file"), path, "config file")


_MAX_SEED = 2**63 - 1  # seeds are stored in gains.csv as 64-bit integers


def run_settings(options: dict[str, Any]) -> RunSettings:
    """Validated run settings from a complete options dict (see :data:`DEFAULT_OPTIONS`).

    Every option is checked, whether or not it is used (the wave options without
    ``wave``, say), against its range and the size limits of :mod:`auvtune.limits`,
    and the whole run against the memory limit; the loop's scenario rules too, so a
    batch is refused before any run starts. Keys it lacks take their defaults.

    Raises
    ------
    ConfigError
        Naming the first bad option.
    """
    options = {**DEFAULT_OPTIONS, **options}
    loop = options.get("loop")
    if loop is None:
        raise ConfigError("no loop given: expected velocity, roll or pitch")
    if loop not in LOOPS:
        raise ConfigError(f"unknown loop {loop!r}: expected one of {', '.join(LOOPS)}")
    wave = WaveSpec(omega0=options["omega0"], intensity=options["wave_intensity"],
                    damping_ratio=options["wave_damping"], form=options["wave_form"],
                    height=options["wave_height"], hs=options.get("hs", 4.1),
                    tp=options.get("tp", TABLE3_PEAK_PERIOD),
                    spectrum=options.get("spectrum", "pm"), gamma=options.get("gamma", 3.3),
                    depth=options.get("depth", 5.0))  # checked even when unused
    check_count("--current-levels", options["current_levels"], MAX_CURRENT_LEVELS)
    check_count("--population", options["population"], MAX_POPULATION, low=4)
    check_count("--generations", options["generations"], MAX_GENERATIONS)
    check_count("--gains (given)", len(options["gains"]), MAX_GAIN_SETS, low=0)
    if options["filter_bandwidth"] > MAX_FILTER_BANDWIDTH:
        raise ConfigError(f"--filter must be at most {MAX_FILTER_BANDWIDTH:g} rad/s, got "
                          f"{options['filter_bandwidth']:g}")
    if not 0 <= options["seed"] <= _MAX_SEED:
        raise ConfigError(f"--seed must be an integer in [0, 2**63 - 1], got {options['seed']}")
    currents = (parse_current(str(options["current"]), options["current_levels"])
                if options["current"] is not None else ())
    scenario = ScenarioSpec(horizon=options["horizon"], dt=options["dt"],
                            reference=options["reference"], currents=currents,
                            current_time=options["current_time"],
                            wave=wave if options["wave"] else None,
                            wave_realisations=options["wave_realisations"],
                            sensor_noise=options["sensor_noise"])
    scenario.check_loop(loop)
    if scenario.scenario_count > MAX_SCENARIOS:
        raise ConfigError(f"--current-levels x --wave-realisations = {scenario.scenario_count:,} "
                          f"scenarios, above the limit of {MAX_SCENARIOS:,} (see README, Limits)")
    settings = RunSettings(
        loop=loop,
        scenario=scenario,
        ga=GASettings(population=options["population"], generations=options["generations"]),
        cost=options["cost"],
        combine=options["combine"],
        filter_bandwidth=options["filter_bandwidth"],
        saturate=not options["no_saturation"],
        seed=options["seed"],
        bounds=parse_bounds(options["bounds"]) if options["bounds"] is not None else None,
        effort_weight=options["effort_weight"],
        inner=options.get("inner"),
        constraints=Constraints(enabled=not options["no_constraints"],
                                max_ms=options["max_ms"], max_mt=options["max_mt"],
                                min_gm_db=options["min_gm"], min_pm_deg=options["min_pm"],
                                max_recovery_s=options["max_recovery"]),
        derivative=options["derivative"],
        setpoint_weight=options["setpoint_weight"],
        robust=_robust_settings(options),
    )
    run_estimate(settings, len(options["gains"]))  # refuses a run beyond the memory limit
    return settings


def _robust_settings(options: dict[str, Any]) -> RobustSettings | None:
    """Robust tuning's settings, or None without ``--robust-samples``; the spread and the
    combination are checked either way."""
    spread = parse_spread(options["spread"])
    if options["robust_combine"] not in ROBUST_COMBINE:
        raise ConfigError(f"--robust-combine {options['robust_combine']!r}: expected one of "
                          f"{', '.join(ROBUST_COMBINE)}")
    if options["robust_samples"] == 0:
        return None
    return RobustSettings(samples=options["robust_samples"], spread=spread,
                          combine=options["robust_combine"])


def run_estimate(settings: RunSettings, user_gains: int = 0, optimise: bool = True
                 ) -> RunEstimate:
    """Memory and time a run will need (:func:`auvtune.limits.estimate_run`).

    Raises
    ------
    ConfigError
        If it needs more memory than :data:`auvtune.limits.MEMORY_LIMIT_BYTES`.
    """
    scenario = settings.scenario
    # the GA's best (when optimising), the baseline, the paper's gains and the user's
    gain_sets = int(optimise) + 2 + user_gains
    return estimate_run(steps=scenario.steps, scenarios=scenario.scenario_count,
                        gain_sets=gain_sets, population=settings.ga.population,
                        generations=settings.ga.generations, optimise=optimise,
                        plants=1 + (settings.robust.samples if settings.robust else 0))


# --------------------------------------------------------------------------- batches


class _Matrix(_Strict):
    loop: list[Literal["velocity", "roll", "pitch"]] = Field(min_length=1)
    disturbance: list[Literal["none", "current", "wave"]] = Field(default=["none"], min_length=1)
    seed: list[int] = Field(default=[0], min_length=1)
    vehicle_overrides: list[dict[str, float]] = Field(default=[{}], min_length=1)


class BatchRun(BaseModel):
    """One resolved run of a batch: its name and complete options."""

    model_config = ConfigDict(frozen=True)
    name: str
    disturbance: str
    options: dict[str, Any]


def _disturbance_options(kind: str, options: dict[str, Any]) -> dict[str, Any]:
    out = dict(options)
    if kind == "none":
        out["current"], out["wave"] = None, False
    elif kind == "current":
        out["current"] = out["current"] if out["current"] is not None else "0.1-4"
        out["wave"] = False
    else:
        out["current"], out["wave"] = None, True
    return out


def _disturbance_of(options: dict[str, Any]) -> str:
    if options.get("current") is not None:
        return "current"
    return "wave" if options.get("wave") else "none"


def _check_batch_shape(raw: dict, path: Path) -> None:
    """``defaults`` a table, ``run`` and ``matrix`` arrays of tables, within the run limit."""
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
    path = Path(path)
    raw = _read_toml(path, "batch file")
    unknown = sorted(set(raw) - {"defaults", "run", "matrix"})
    if unknown:
        raise ConfigError(f"batch file {path}: unknown key '{unknown[0]}' (expected defaults, "
                          "run, matrix)")
    _check_batch_shape(raw, path)
    base = dict(DEFAULT_OPTIONS)
    base.update(_validate(raw.get("defaults", {}), path, "batch file", "defaults."))
    runs: list[BatchRun] = []
    for index, entry in enumerate(raw.get("run", [])):
        if not isinstance(entry, dict):
            raise ConfigError(f"batch file {path}: key 'run.{index}': expected a table")
        entry = dict(entry)
        name = entry.pop("name", None)
        options = {**base, **_validate(entry, path, "batch file", f"run.{index}.")}
        if options["loop"] is None:
            raise ConfigError(f"batch file {path}: key 'run.{index}.loop': missing")
        if name is None:
            name = f"{options['loop']}-{_disturbance_of(options)}-seed{options['seed']}"
        elif (problem := check_folder_name(name)) is not None:  # it becomes a folder
            raise ConfigError(f"batch file {path}: key 'run.{index}.name': {name!r} is not a "
                              f"safe folder name ({problem}); use letters, digits, '-', '_' "
                              "and '.'")
        runs.append(BatchRun(name=name, disturbance=_disturbance_of(options),
                             options=options))
    for index, entry in enumerate(raw.get("matrix", [])):
        try:
            matrix = _Matrix.model_validate(entry)
        except ValidationError as exc:
            raise _explain(exc, path, "batch file", f"matrix.{index}.") from None
        size = math.prod(len(values) for values in (matrix.loop, matrix.disturbance,
                                                     matrix.seed, matrix.vehicle_overrides))
        if len(runs) + size > MAX_BATCH_RUNS:  # counted before the product is expanded
            raise ConfigError(f"batch file {path}: key 'matrix.{index}': {len(runs) + size:,} "
                              f"runs, above the limit of {MAX_BATCH_RUNS:,} (see README, Limits)")
        product = itertools.product(matrix.loop, matrix.disturbance, matrix.seed,
                                    enumerate(matrix.vehicle_overrides))
        for loop, kind, seed, (variant, overrides) in product:
            if kind == "current" and loop != "velocity":  # a current makes no rotation
                continue
            options = _disturbance_options(kind, {**base, "loop": loop, "seed": seed})
            options["vehicle_overrides"] = {**base["vehicle_overrides"], **overrides}
            suffix = f"-v{variant}" if len(matrix.vehicle_overrides) > 1 else ""
            runs.append(BatchRun(name=f"{loop}-{kind}-seed{seed}{suffix}", disturbance=kind,
                                 options=options))
    if not runs:
        raise ConfigError(f"batch file {path}: no runs (add [[run]] or [[matrix]] tables)")
    collision = first_collision([run.name for run in runs])
    if collision is not None and collision[0] == collision[1]:
        raise ConfigError(f"batch file {path}: two runs are named {collision[0]!r}")
    if collision is not None:
        raise ConfigError(f"batch file {path}: runs {collision[0]!r} and {collision[1]!r} "
                          "would share one folder (names must differ beyond case and "
                          "Unicode form)")
    from auvtune.model.scales import check_scales
    from auvtune.runs.execute import load_vehicle_for

    checked: set[str] = set()
    for run in runs:  # validate every run, and every vehicle it names, before any starts
        try:
            run_settings(run.options)
            key = repr((run.options["vehicle"], sorted(run.options["vehicle_overrides"].items())))
            if key not in checked:
                check_scales(load_vehicle_for(run.options))
                checked.add(key)
        except AuvtuneError as exc:
            raise ConfigError(f"batch file {path}: run {run.name!r}: {exc}") from None
    return runs
