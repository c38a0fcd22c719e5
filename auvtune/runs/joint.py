"""A joint velocity-roll run into its folder: options to settings, tuning, tables, plots.

The folder holds gains.csv (one row per loop and source), coupling.csv, rga.csv,
response.csv (both outputs and both commands), ga_log.csv (each stage's GA), PNGs and
run.json, written in a staging folder with auvtune's marker and moved into place in one
rename (:func:`auvtune.runs.folders.run_folder`): complete or absent, and ``--force``
replaces only a folder auvtune wrote.
"""

from __future__ import annotations

import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

from auvtune.errors import ConfigError
from auvtune.model.vehicle import default_vehicle_path
from auvtune.runs.config import DEFAULT_OPTIONS, run_settings
from auvtune.runs.execute import load_vehicle_for
from auvtune.runs.folders import csv_text, run_folder, write_csv, write_json, write_text
from auvtune.runs.record import _versions
from auvtune.tuning.joint import JointSettings, JointTuning, parse_joint_loops, tune_joint
from auvtune.tuning.joint_report import JointReport, joint_report

__all__ = ["JOINT_DEFAULTS", "joint_settings", "execute_joint"]

# the single-loop defaults, with the paper's current range for velocity and waves for roll
JOINT_DEFAULTS: dict[str, Any] = {**DEFAULT_OPTIONS, "loop": "velocity,roll",
                                  "current": "0.1-4", "wave": True, "joint_combine": "sum"}
_SINGLE_ONLY = ("gains", "bounds")


def joint_settings(options: dict[str, Any]) -> JointSettings:
    """Each loop's run settings from one set of options (the loops' own scenarios: the
    current steps for velocity, the waves for roll), validated as single runs' are.

    Raises
    ------
    ConfigError
        For a loop pair other than velocity,roll, or any bad option.
    """
    options = {**JOINT_DEFAULTS, **options}
    parse_joint_loops(str(options["loop"]))
    for name in _SINGLE_ONLY:
        if options[name] not in (None, [], ()):
            raise ConfigError(f"--{name} applies to single-loop runs, not to joint tuning")
    if options["current"] is None:
        raise ConfigError("joint tuning needs --current: the velocity loop's scenarios are "
                          "current steps")
    velocity = run_settings({**options, "loop": "velocity", "wave": False})
    roll = run_settings({**options, "loop": "roll", "current": None, "wave": True})
    return JointSettings(velocity=velocity, roll=roll, combine=options["joint_combine"])


def _write(folder: Path, tuning: JointTuning, report: JointReport, *, options: dict,
           command_line: list[str], plots: bool) -> None:
    """The tables and plots, then run.json last."""
    write_csv(folder / "gains.csv", report.gains)
    write_csv(folder / "coupling.csv", report.coupling)
    write_csv(folder / "rga.csv", report.rga)
    write_text(folder / "response.csv", csv_text(report.response))
    write_csv(folder / "ga_log.csv", report.ga_log)
    settings = tuning.problem.settings
    if plots:
        from auvtune.plots import convergence_png, response_png

        for output, unit in (("u", "m/s"), ("phi", "rad")):
            frame = report.response.rename(columns={output: "output",
                                                    f"reference_{output}": "reference"})
            response_png(frame, folder / f"response_{output}.png",
                         f"joint velocity-roll: {output} response, both loops closed",
                         f"{output} [{unit}]")
        log = report.ga_log[report.ga_log["stage"] == "joint"]
        convergence_png(log, folder / "convergence.png", "joint GA convergence",
                        f"{settings.velocity.cost.upper()} ({settings.combine} of both loops)")
    resolved = {"velocity": asdict(settings.velocity), "roll": asdict(settings.roll),
                "combine": settings.combine,
                "bounds": tuning.problem.gene_map.bounds.tolist(),
                "scenario_names": tuning.problem.scenarios.names}
    write_json(folder / "run.json", {
        "kind": "joint", "settings": resolved, "options": options, "seed": settings.seed,
        "vehicle": str(options.get("vehicle") or default_vehicle_path()),
        "versions": _versions(), "seconds": tuning.seconds, "evaluations": tuning.evaluations,
        "command_line": command_line, "notes": tuning.notes, **report.summary,
    })


def execute_joint(options: dict[str, Any], folder: Path, *, force: bool = False,
                  plots: bool = True, command_line: list[str] = (),
                  on_stage=None, on_generation=None) -> tuple[JointTuning, JointReport]:
    """Validate the options, tune, and write the run folder atomically.

    Raises
    ------
    ConfigError
        For bad options (before anything is created).
    ResultsError
        If the folder exists (without ``force``) or is not auvtune's, is in use, or cannot
        be written.
    """
    options = {**JOINT_DEFAULTS, **options}
    if options.get("vehicle") is not None:
        options["vehicle"] = os.path.abspath(options["vehicle"])
    settings = joint_settings(options)
    vehicle = load_vehicle_for(options)
    with run_folder(Path(folder), force=force, kind="joint") as staging:
        tuning = tune_joint(vehicle, settings, on_stage=on_stage, on_generation=on_generation)
        report = joint_report(tuning)
        _write(staging, tuning, report, options=options, command_line=list(command_line),
               plots=plots)
    return tuning, report
