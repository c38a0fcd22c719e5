"""auvtune as a Python library: what the command line computes, returned as data.

The settings are those of :class:`auvtune.settings.RunSettings` (the keys of a run config
file), given as a model, as nested data, or as keyword arguments; nothing is written to
disk (``auvtune LOOP --out`` writes a run folder).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from auvtune.analysis.stability import AnalysisReport
from auvtune.analysis.stability import analyze as _analyze
from auvtune.limits import admit
from auvtune.loop.pid import PIDGains
from auvtune.model.vehicle import Vehicle
from auvtune.model.vehicle import load_vehicle as _load_vehicle
from auvtune.runs.export import ExportedController, load_controller
from auvtune.settings import RunSettings
from auvtune.settings.options import AnalysisSettings
from auvtune.tuning.tune import RunResult
from auvtune.tuning.tune import tune as _tune

if TYPE_CHECKING:
    from auvtune.analysis.verdict import Verdict

__all__ = ["analyse", "analyze", "controller", "load_vehicle", "simulate", "tune", "verdict"]


def load_vehicle(path: str | Path | None = None,
                 overrides: dict[str, float | bool] | None = None) -> Vehicle:
    """A vehicle file's model, with single coefficients replaced.

    Parameters
    ----------
    path : str or Path, optional
        Vehicle TOML file; the shipped ``baauv.toml`` by default.
    overrides : dict, optional
        Coefficients by dotted key (``{"hull.X_u": -12.0}``, in the file's units).

    Returns
    -------
    Vehicle

    Raises
    ------
    ConfigError
        For an unreadable file, a missing or non-physical coefficient.

    Examples
    --------
    >>> import auvtune
    >>> vehicle = auvtune.load_vehicle(overrides={"hull.X_u": -12.0})
    >>> vehicle.hull.X_u
    -12.0
    """
    return _load_vehicle(path).with_overrides(overrides or {})


def _settings(loop: str | None, settings: RunSettings | dict | None,
              values: dict[str, Any]) -> RunSettings:
    data = settings.dump() if isinstance(settings, RunSettings) else dict(settings or {})
    if loop is not None:
        data["loop"] = loop
    return RunSettings.checked(data, **values)


def _vehicle(vehicle: Vehicle | str | Path | None, settings: RunSettings) -> Vehicle:
    if isinstance(vehicle, Vehicle):
        return vehicle.with_overrides(settings.vehicle_overrides)
    return load_vehicle(vehicle if vehicle is not None else settings.vehicle,
                        settings.vehicle_overrides)


def tune(loop: str | None = None, settings: RunSettings | dict | None = None, *,
         vehicle: Vehicle | str | Path | None = None, **values: Any) -> RunResult:
    """Tune one loop's PID gains with the genetic algorithm (``auvtune LOOP``).

    Parameters
    ----------
    loop : {"velocity", "roll", "pitch"}, optional
        The loop (or ``settings``' loop).
    settings : RunSettings or dict, optional
        The run's settings; ``values`` replace its keys.
    vehicle : Vehicle, path or None
        The vehicle, its file, or ``settings.vehicle`` (the shipped one by default).
    **values
        Settings by key, as in a run config file: ``seed=3``,
        ``scenario={"current": "0.1-4"}``, ``ga={"population": 20}``.

    Returns
    -------
    RunResult
        ``gains`` (one row per gain set: the GA's, the baseline, the paper's, ``gains``),
        ``response`` and ``ga_log`` tables, as ``gains.csv``, ``response.csv`` and
        ``ga_log.csv`` of a run folder.

    Raises
    ------
    ConfigError
        For a bad setting (one line naming its flag) or vehicle, or a run needing more
        memory than the machine has available (:func:`auvtune.limits.admit`).

    Examples
    --------
    >>> import auvtune
    >>> result = auvtune.tune("pitch", scenario={"wave": True, "horizon": 20.0},
    ...                       ga={"population": 6, "generations": 1}, seed=2)
    >>> result.gains["source"].tolist()
    ['ga', 'baseline', 'paper']
    >>> result.ga_log["generation"].tolist()  # the initial population, one generation, refinement
    [0, 1, 2]
    """
    chosen = _settings(loop, settings, values)
    admit(chosen.estimate())  # before anything is allocated
    return _tune(_vehicle(vehicle, chosen), chosen,
                 user_gains=[PIDGains(*gains) for gains in chosen.gains])


def simulate(loop: str | None = None, gains: list | None = None,
             settings: RunSettings | dict | None = None, *,
             vehicle: Vehicle | str | Path | None = None, **values: Any) -> RunResult:
    """Evaluate given gains on a loop's scenarios, without the GA (``auvtune simulate``).

    Parameters
    ----------
    loop : {"velocity", "roll", "pitch"}, optional
        The loop (or ``settings``' loop).
    gains : list, optional
        Gain sets ``[kp, ki, kd]`` or ``"KP,KI,KD"`` (or ``settings.gains``); the baseline
        and the paper's gains are evaluated beside them.
    settings, vehicle, **values
        As for :func:`tune`.

    Returns
    -------
    RunResult

    Examples
    --------
    >>> import auvtune
    >>> result = auvtune.simulate("velocity", [[60.0, 5.0, 2.0]],
    ...                           scenario={"current": "1", "horizon": 60.0,
    ...                                     "current_time": 30.0})
    >>> result.gains["source"].tolist()
    ['baseline', 'paper', 'user']
    >>> result.scenarios.names
    ['current 1 m/s at 30 s']
    """
    if gains is not None:
        values["gains"] = gains
    chosen = _settings(loop, settings, values)
    admit(chosen.estimate(optimise=False))
    return _tune(_vehicle(vehicle, chosen), chosen, optimise=False,
                 user_gains=[PIDGains(*g) for g in chosen.gains])


def analyze(vehicle: Vehicle | str | Path | None = None, *, poles: Any = None,
            inner: str | None = None) -> AnalysisReport:
    """Stability analysis of every subsystem and the coupled system (``auvtune analyze``).

    Parameters
    ----------
    vehicle : Vehicle, path or None
        The vehicle or its file (the shipped one by default).
    poles : str or list, optional
        Caudal pole-placement targets [1/s], ``"-40,-20+20j,-20-20j,..."``.
    inner : {"placement", "lqr", "none"}, optional
        The caudal fin's inner loop (default: the vehicle file's).

    Returns
    -------
    AnalysisReport
        Poles, controllability, margins, Lyapunov certificates; ``to_dict()`` is
        ``auvtune analyze --json``.

    Examples
    --------
    >>> import auvtune
    >>> report = auvtune.analyze()
    >>> report.systems["caudal"].controllability_rank
    7
    """
    chosen = AnalysisSettings.checked(poles=poles, inner=inner)
    model = vehicle if isinstance(vehicle, Vehicle) else load_vehicle(vehicle)
    return _analyze(model, chosen.poles, chosen.inner)


def analyse(*args: Any, **kwargs: Any) -> AnalysisReport:
    """Deprecated spelling of :func:`analyze` (the command's)."""
    import warnings

    warnings.warn("auvtune.analyse is deprecated: use auvtune.analyze", DeprecationWarning,
                  stacklevel=2)
    return analyze(*args, **kwargs)


def verdict(result: RunResult, vehicle: Vehicle | str | Path | None = None) -> Verdict | None:
    """The verdict on every gain set of a run, as ``auvtune LOOP`` prints it after its table
    (docs/verdict.md), at the run's ``checks`` level (``None`` for ``"none"``).

    Parameters
    ----------
    result : RunResult
        From :func:`tune` or :func:`simulate`.
    vehicle : Vehicle, path or None
        The run's vehicle (by default its settings' file and overrides).

    Returns
    -------
    Verdict or None
        ``table`` (checks.csv: one row per gain set and check, PASS, WARN, FAIL, SKIP, or
        LIMIT for a scenario no gain set can hold) and ``summary`` (run.json's ``verdict``).

    Examples
    --------
    >>> import auvtune
    >>> result = auvtune.simulate("pitch", [[2.0, 0.5, 1.0]],
    ...                           scenario={"wave": True, "horizon": 20.0})
    >>> checks = auvtune.verdict(result)
    >>> sorted(checks.summary["overall"])
    ['baseline', 'paper', 'user']
    >>> checks.table.loc[0, ["check", "status"]].tolist()
    ['stable', 'PASS']
    """
    from auvtune.analysis.verdict import run_verdict

    return run_verdict(result, _vehicle(vehicle, result.settings))


def controller(run_dir: str | Path, source: str = "ga",
               loop: str | None = None) -> ExportedController:
    """A finished run's controller for python-control (what ``auvtune export`` writes).

    Parameters
    ----------
    run_dir : str or Path
        A finished run folder (single-loop or joint).
    source : str
        The gain set: ``ga``, ``baseline``, ``paper`` or another source of its gains.csv.
    loop : {"velocity", "roll"}, optional
        A joint run's loop (required there).

    Returns
    -------
    ExportedController
        ``state_space``: the linear part, a discrete ``control.StateSpace`` with ``dt`` set
        (inputs ``r``, ``y``; output ``u``); ``u_min``, ``u_max``, ``saturate``: the limits;
        ``coefficients``: every number of the controller.

    Raises
    ------
    ResultsError
        For a folder without a finished run.
    ConfigError
        For an unknown source or loop.

    Examples
    --------
    >>> import shutil, tempfile
    >>> from pathlib import Path
    >>> import auvtune
    >>> from auvtune.runs.execute import execute_run
    >>> folder = Path(tempfile.mkdtemp()) / "run"
    >>> settings = auvtune.run_settings(loop="pitch", gains=["11.789,4.04,23.83"],
    ...                                 scenario={"wave": True, "horizon": 20.0})
    >>> _ = execute_run(settings, folder, optimise=False, plots=False)  # auvtune simulate
    >>> pid = auvtune.controller(folder, "user")
    >>> pid.state_space.dt, pid.state_space.input_labels, (pid.u_min, pid.u_max)
    (0.05, ['r', 'y'], (-1.0, 1.0))
    >>> shutil.rmtree(folder.parent)
    """
    return load_controller(run_dir, source, loop)
