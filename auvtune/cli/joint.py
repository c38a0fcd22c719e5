"""``auvtune joint velocity,roll``: the thin command over :mod:`auvtune.runs.joint_run`.

Its run options are the single loops' (generated from the settings schema by
:mod:`auvtune.cli.options`) but those of one loop alone, and ``--combine``, which here
combines the two loops' costs (:class:`~auvtune.settings.options.JointOptions`).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from auvtune.cli import options as o
from auvtune.cli.show import check_threads, console_for, progress_bar, set_threads
from auvtune.errors import UsageError
from auvtune.settings.options import JOINT_LEAVES_OUT, JointOptions

__all__ = ["joint"]

_JOINT = JointOptions.model_fields
# the run options joint's --help shows (the others through --set or their hidden flags)
JOINT_SHOWN = ("current", "current_time", "seed", "population", "generations", "cost",
               "horizon", "dt", "checks", "vehicle")


@o.with_run_options(JOINT_SHOWN, leave_out=(*JOINT_LEAVES_OUT, "combine"))
def joint(
    ctx: typer.Context,
    loops: Annotated[str, typer.Argument(metavar="LOOPS", help=_JOINT["loops"].description)],
    combine: o.schema_option(_JOINT["combine"], flag="--combine") = None,
    set_: o.Set = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="New run folder (default: results/joint-TIME-seedN).")] = None,
    force: o.Force = False,
    no_plots: o.NoPlots = False,
    threads: o.Threads = None,
    resume: o.Resume = None,
    **options,
) -> None:
    """Tune the velocity and roll PIDs together on the caudal fin (six genes).

    Tunes each loop alone first (as 'auvtune velocity' and 'auvtune roll' would), then both
    at once with the same GA size and seed, seeded with the sequential pair, under joint
    (MIMO) closed-loop stability and each loop's Ms with the other loop closed: current
    steps for velocity (by default the paper's 0.1-4 m/s), waves for roll. Writes
    gains.csv, coupling.csv, rga.csv, response.csv, ga_log.csv, PNGs and run.json to a new
    run folder; --resume continues a killed joint run from its checkpoint."""
    from auvtune.runs.config import command_line_settings
    from auvtune.settings.options import assignments

    check_threads(threads)
    given = o.given_options(options)
    chosen = o.chosen(JointOptions, loops=loops, combine=combine)
    command_line_settings(given)  # the shared options checked before numpy is loaded
    assignments(set_)
    if resume is not None and (given or set_ or out is not None or combine is not None):
        raise UsageError("--resume continues a run with its recorded options: give no others")
    from auvtune.analysis.joint_verdict import joint_verdict
    from auvtune.cli.verdict import print_verdict
    from auvtune.runs.folders import default_run_folder
    from auvtune.runs.joint_run import execute_joint, joint_settings

    set_threads(threads)
    if resume is not None:
        settings, folder = None, resume
    else:
        settings = joint_settings(chosen.loops, given, combine=chosen.combine,
                                  sets=set_ or ())
        folder = out or default_run_folder("joint", settings.seed)
    console = console_for()
    # three GAs (velocity alone, roll alone, joint), each of generations 0 to G (a resumed
    # run's G is in its checkpoint: its bar counts without a total)
    per_stage = settings.ga.generations + 1 if settings is not None else None
    total = 3 * per_stage if per_stage is not None else None
    with progress_bar("joint", console, total=total) as report_progress:
        stage = ["", -1]

        def done(generation: int) -> int | None:
            return None if per_stage is None else stage[1] * per_stage + generation

        def on_stage(name: str) -> None:
            stage[0], stage[1] = f"{name}{' alone' if name != 'joint' else ''}", stage[1] + 1
            report_progress(done(0), total, f"tuning {stage[0]}")

        def on_generation(entry: dict) -> None:
            report_progress(done(entry["generation"] + 1), total,
                            f"tuning {stage[0]}: best {entry['best']:.4g}")

        def on_phase(name: str) -> None:  # the verdict (--checks full: 20 s) and the files
            report_progress(done(per_stage or 0), total, name)

        tuning, report = execute_joint(
            settings, folder, force=force, resume=resume is not None, plots=not no_plots,
            command_line=["auvtune", *sys.argv[1:]], verdict=joint_verdict,
            on_stage=on_stage, on_generation=on_generation, on_phase=on_phase)
    table = Table(title="Joint velocity-roll tuning (both loops closed)")
    for column in ("loop", "source", "kp", "ki", "kd", "cost", "alone", "change %", "Ms",
                   "rho"):
        table.add_column(column, justify="left" if column in ("loop", "source") else "right")
    for row in report.gains.itertuples():
        table.add_row(row.loop, row.source, *(f"{v:.4g}" for v in (
            row.kp, row.ki, row.kd, row.cost, row.cost_alone, row.degradation_pct, row.ms,
            row.spectral_radius)))
    console.print(table)
    print_verdict(tuning.verdict, console, "verdict, both loops closed")
    for row in report.coupling.itertuples():
        console.print(f"{row.source}: joint cost {row.joint_cost:.4g}; peak roll from the "
                      f"velocity steps {row.peak_roll_from_velocity_deg:.3g} deg; peak speed "
                      f"error from the waves {row.peak_speed_error_from_waves_m_per_s:.3g} m/s")
    for row in report.rga.itertuples():
        console.print(f"RGA lambda_11 at {row.frequency} ({row.omega_rad_s:.3g} rad/s): "
                      f"{row.lambda_11_real:.4g}{row.lambda_11_imag:+.3g}j")
    for note in tuning.notes:
        console.print(f"note: {note}")
    seconds = ", ".join(f"{stage} {s:.1f} s" for stage, s in tuning.seconds.items())
    console.print(f"{seconds}; results in {folder}")
