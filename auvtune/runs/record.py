"""What a tuning run's folder holds: gains.csv, response.csv, ga_log.csv (pareto.csv for
multi-objective runs, robust_samples.csv for robust tuning, checks.csv with a verdict), the
plots and run.json, each written atomically, run.json last."""

from __future__ import annotations

import platform
import threading
from importlib import metadata
from pathlib import Path

from auvtune.files import read_json
from auvtune.runs.folders import csv_chunks, write_csv, write_json, write_text
from auvtune.tuning.columns import file_columns, log_columns
from auvtune.tuning.tune import RunResult

__all__ = ["read_verdict", "verdict_columns", "write_run"]

# Matplotlib is not thread-safe (its text parser is shared): runs in the threads of one
# process (a Dask worker's) draw their figures one at a time
_DRAWING = threading.Lock()


def _versions() -> dict[str, str]:
    names = ["auvtune", "numpy", "scipy", "control", "deap", "pandas", "typer", "rich",
             "matplotlib", "pydantic"]
    versions = {"python": platform.python_version()}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def write_run(result: RunResult, folder: Path, *, command_line: list[str], vehicle_path: str,
              plots: bool = True) -> Path:
    """Write gains.csv, response.csv, ga_log.csv, checks.csv (``result.verdict``), plots,
    then run.json, each atomically.

    ``run.json`` comes last: a folder that has it holds a complete run.
    """
    settings = result.settings
    folder.mkdir(parents=True, exist_ok=True)
    names = file_columns(result.loop, settings.cost)  # every quantity with its unit
    write_csv(folder / "gains.csv", result.gains.rename(columns=names))
    write_text(folder / "response.csv", csv_chunks(result.response.rename(columns=names)))
    write_csv(folder / "ga_log.csv", result.ga_log.rename(
        columns=log_columns(result.loop, settings.cost) if not settings.objectives else {}))
    if result.pareto is not None:
        write_csv(folder / "pareto.csv", result.pareto.rename(columns=names))
    if result.robust is not None:  # robust tuning: every gain set on every plant
        write_csv(folder / "robust_samples.csv", result.robust["samples"].rename(columns=names))
    verdict = getattr(result, "verdict", None)  # none under --checks none
    if verdict is not None:
        write_csv(folder / "checks.csv", verdict.table)
    if plots:
        from auvtune.loop.sampled import sampled_margins
        from auvtune.loop.sampled_pid import run_pid
        from auvtune.plots import convergence_png, loop_png, pareto_png, response_png
        from auvtune.tuning.problem import run_model

        loop = result.loop
        unit = loop.units[loop.output]
        model = run_model(loop, settings)  # with the latency, as gains.csv's margins
        pid = run_pid(settings, model.dt)
        margins = {source: sampled_margins(model, gains, pid)
                   for source, gains in result.gain_sets.items()}
        with _DRAWING:
            response_png(result.response, folder / "response.png",
                         f"{loop.name} loop: {loop.output} response",
                         f"{loop.output} [{unit}]",
                         command_label=f"{loop.command} [{loop.units[loop.command]}]",
                         limits=(loop.u_min, loop.u_max) if settings.saturate else None)
            loop_png(model, result.gain_sets, margins, pid,
                     folder / "loop.png", f"{loop.name} loop: the sampled loop gain L of "
                     f"each gain set (dt {settings.scenario.dt:g} s)")
            if not result.ga_log.empty:
                convergence_png(result.ga_log, folder / "convergence.png",
                                f"GA convergence ({result.loop.name})",
                                (settings.objectives or (settings.cost,))[0].upper())
            if result.pareto is not None:
                pareto_png(result.pareto, result.pareto_marks, settings.objectives,
                           folder / "pareto.png", f"{result.loop.name} loop: Pareto front")
    write_json(folder / "run.json", {
        "settings": settings.dump(), "bounds": result.bounds.tolist(),
        "currents": list(settings.scenario.currents), "scenarios": result.scenarios.names,
        "seed": settings.seed,
        "vehicle": vehicle_path, "versions": _versions(), "elapsed_s": result.elapsed_s,
        "evaluations": result.evaluations, "command_line": command_line,
        "units": result.loop.units, "near_bounds": result.near_bounds, "notes": result.notes,
        **({"robust": result.robust["summary"]} if result.robust is not None else {}),
        **({"verdict": verdict.summary} if verdict is not None else {}),
    })
    return folder


def verdict_columns(verdict: dict | None) -> dict:
    """summary.csv's columns of a run's verdict (run.json's ``verdict``): the GA gains'
    overall status and how many scenarios no gain set can hold; none without a verdict."""
    if not isinstance(verdict, dict) or not isinstance(verdict.get("overall"), dict):
        return {}
    return {"verdict": str(verdict["overall"].get("ga", "")),
            "physical_limits": len(verdict.get("physical_limits") or [])}


def read_verdict(folder: Path) -> dict | None:
    """The verdict a finished run folder's run.json records (None if it has none).

    Raises
    ------
    ConfigError
        For an unreadable run.json (:func:`auvtune.files.read_json`).
    """
    record = read_json(Path(folder) / "run.json", "run record")
    return record.get("verdict") if isinstance(record, dict) else None
