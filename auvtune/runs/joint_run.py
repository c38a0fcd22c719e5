"""A joint velocity-roll run into its folder: options to settings, tuning, tables, plots.

The folder holds gains.csv (one row per loop and source), coupling.csv, rga.csv,
response.csv (both outputs and both commands), ga_log.csv (each stage's GA), PNGs and
run.json, written as a single-loop run's folder is (:mod:`auvtune.runs.execute`): locked,
with auvtune's marker (kind ``joint``), a replacement staged until complete, and
``checkpoint.json`` after every generation of each of its three GAs, so that a killed
joint run resumes (``--resume``) to exactly the uninterrupted run's result.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from auvtune.errors import UsageError
from auvtune.limits import admit
from auvtune.model.run_vehicle import load_vehicle_for
from auvtune.model.vehicle import default_vehicle_path
from auvtune.runs.config import resolve_run
from auvtune.runs.execute import (
    changed_inputs,
    complete_settings,
    fill,
    input_digest,
    new_run,
    replacing_after_resume,
    resumed,
)
from auvtune.runs.folders import csv_text, write_csv, write_json, write_text
from auvtune.runs.record import _versions
from auvtune.settings.base import JOINT_COMBINE, PAPER_CURRENT
from auvtune.settings.options import JOINT_LEAVES_OUT, command_line_fields
from auvtune.settings.records import read_joint_checkpoint
from auvtune.tuning.joint_report import JointReport, joint_report
from auvtune.tuning.joint_search import (
    JointSettings,
    JointTuning,
    parse_joint_loops,
    tune_joint,
)

__all__ = ["JOINT_CURRENT", "KIND", "joint_settings", "execute_joint"]

KIND = "joint"  # the checkpoint's and the folder marker's kind

JOINT_CURRENT = PAPER_CURRENT  # the velocity scenarios without --current


def joint_settings(loops: str, given: dict[str, Any] | None = None,
                   combine: str = JOINT_COMBINE[0], sets: tuple[str, ...] = ()
                   ) -> JointSettings:
    """Each loop's run settings from one set of command-line values (by option name, as
    :func:`auvtune.runs.config.resolve_run` takes them): the schema's defaults, then
    ``given``; the velocity loop's scenarios are the current steps (``--current``,
    :data:`JOINT_CURRENT` by default), the roll loop's the waves.

    Raises
    ------
    ConfigError
        For a loop pair other than velocity,roll, a single-loop option, or any bad value.
    """
    parse_joint_loops(loops)
    given = dict(given or {})
    fields = command_line_fields()
    set_keys = {text.partition("=")[0].strip() for text in sets}
    for name in JOINT_LEAVES_OUT:
        key = ".".join(fields[name][0])
        if name in given or key in set_keys:
            shown = f"--{name.replace('_', '-')}" if name in given else f"--set {key}"
            raise UsageError(f"{shown} applies to single-loop runs, not to joint tuning")
    velocity = resolve_run("velocity", given={"current": JOINT_CURRENT, **given, "wave": False},
                           sets=sets)
    roll = resolve_run("roll", given={**{k: v for k, v in given.items() if k != "current"},
                                      "wave": True},
                       sets=tuple(t for t in sets
                                  if t.partition("=")[0].strip() != "scenario.current"))
    for single in (velocity, roll):  # each loop's share, before anything is allocated
        admit(single.estimate())
    return JointSettings(velocity=complete_settings(velocity), roll=complete_settings(roll),
                         combine=combine)


def _write(folder: Path, tuning: JointTuning, report: JointReport, *,
           command_line: list[str], plots: bool, checks=None) -> None:
    """The tables and plots, then run.json last."""
    write_csv(folder / "gains.csv", report.gains)
    if checks is not None:
        write_csv(folder / "checks.csv", checks.table)
    write_csv(folder / "coupling.csv", report.coupling)
    write_csv(folder / "rga.csv", report.rga)
    write_text(folder / "response.csv", csv_text(report.response))
    write_csv(folder / "ga_log.csv", report.ga_log)
    settings = tuning.problem.settings
    if plots:
        from auvtune.plots import convergence_png, response_png

        names = tuning.problem.scenarios.names
        ranges = tuning.problem.command_ranges  # (S, 2, 2): the range as flown per scenario
        for index, (output, unit, command, unit_of) in enumerate((
                ("u", "m/s", "F_a_cmd", "N"), ("phi", "rad", "tau_a_cmd", "N*m"))):
            # the speed reference and the current step move both outputs
            frame = report.response.rename(columns={output: "output", command: "control",
                                                    f"reference_{output}": "reference",
                                                    "u_c": "disturbance"})
            limits = ({name: tuple(ranges[s, index]) for s, name in enumerate(names)}
                      if settings.velocity.saturate else None)
            response_png(frame, folder / f"response_{output}.png",
                         f"joint velocity-roll: {output} response, both loops closed",
                         f"{output} [{unit}]", command_label=f"{command} [{unit_of}]",
                         limits=limits, start_step=True)
        log = report.ga_log[report.ga_log["stage"] == "joint"]
        convergence_png(log, folder / "convergence.png", "joint GA convergence",
                        f"{settings.velocity.cost.upper()} ({settings.combine} of both loops)")
    resolved = {"velocity": settings.velocity.dump(), "roll": settings.roll.dump(),
                "combine": settings.combine,
                "bounds": tuning.problem.gene_map.bounds.tolist(),
                "scenario_names": tuning.problem.scenarios.names}
    write_json(folder / "run.json", {
        "kind": "joint", "settings": resolved, "seed": settings.seed,
        "vehicle": settings.velocity.vehicle or str(default_vehicle_path()),
        "versions": _versions(), "seconds": tuning.seconds, "evaluations": tuning.evaluations,
        "command_line": command_line, "notes": tuning.notes, **report.summary,
        **({"verdict": checks.summary} if checks is not None else {}),
    })


def execute_joint(settings: JointSettings | None, folder: Path, *, force: bool = False,
                  resume: bool = False, plots: bool = True, command_line: list[str] = (),
                  on_stage=None, on_generation=None, verdict=None,
                  on_phase=None) -> tuple[JointTuning, JointReport]:
    """Tune (or resume) a joint run and write its folder atomically.

    ``settings`` ``None`` with ``resume`` takes them from the checkpoint; with ``resume``,
    ``force`` starts the run again if its vehicle file or settings changed.

    ``verdict(tuning, report)``: the verdict on the gains (an object with ``table`` and
    ``summary``, :func:`auvtune.analysis.joint_verdict.joint_verdict`, or None), written as
    checks.csv and run.json's ``verdict``, kept as ``tuning.verdict``. ``on_phase(name)``:
    what the run does once its gains are found (``"checking the gains"``, ``"writing the
    results"``), for progress.

    Raises
    ------
    ResultsError
        If the folder exists (without ``force``) or is not a joint run's, holds the vehicle
        file, is in use, cannot be written, or there is nothing to resume.
    ConfigError
        For a checkpoint of another kind of run.
    """
    folder = Path(folder)
    if resume:
        with resumed(folder) as path:
            data, velocity, roll, combine = read_joint_checkpoint(path)
            settings = JointSettings(velocity=velocity, roll=roll, combine=combine)
            state = data.get("ga")
            if any(changed_inputs(folder, data["inputs"][name], input_digest(loop), loop,
                                  force=force)
                   for name, loop in (("velocity", velocity), ("roll", roll))):
                state = None
            staging = replacing_after_resume(path, folder, velocity.vehicle, KIND)
            return _fill(settings, staging, folder, state=state, created=False,
                         created_run=False, plots=plots and data["plots"],
                         command_line=command_line, on_stage=on_stage,
                         on_generation=on_generation, verdict=verdict, on_phase=on_phase)
    vehicle = [("vehicle file", settings.velocity.vehicle)]
    with new_run(folder, force=force, inputs=vehicle, kind=KIND) as (staging, created):
        return _fill(settings, staging, folder, state=None, created=created, created_run=True,
                     plots=plots, command_line=command_line, on_stage=on_stage,
                     on_generation=on_generation, verdict=verdict, on_phase=on_phase)


def _fill(settings: JointSettings, staging: Path, folder: Path, *, state, created: bool,
          created_run: bool, plots: bool, command_line, on_stage, on_generation, verdict=None,
          on_phase=None) -> tuple[JointTuning, JointReport]:
    vehicle = load_vehicle_for(settings.velocity)
    saved = {"kind": KIND, "plots": plots,
             "settings": {"velocity": settings.velocity.dump(), "roll": settings.roll.dump(),
                          "combine": settings.combine},
             "inputs": {"velocity": input_digest(settings.velocity),
                        "roll": input_digest(settings.roll)}}

    def work(checkpoint):
        tuning = tune_joint(vehicle, settings, on_stage=on_stage, on_generation=on_generation,
                            checkpoint=checkpoint, resume=state)
        report = joint_report(tuning)
        phase = on_phase or (lambda name: None)
        if verdict is not None:
            phase("checking the gains")
        tuning.verdict = checks = verdict(tuning, report) if verdict is not None else None
        phase("writing the results")
        _write(staging, tuning, report, command_line=list(command_line), plots=plots,
               checks=checks)
        return tuning, report

    return fill(staging, folder, work, saved=saved, first=state is None, created=created,
                created_run=created_run, hint=f"auvtune joint velocity,roll --resume {folder}")
