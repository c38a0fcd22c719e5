"""``auvtune joint velocity,roll``: the thin command over :mod:`auvtune.runs.joint`.

Its run options are the single loops' (help and defaults from the settings schema, through
:mod:`auvtune.cli.options`), except ``--combine``, which here combines the two loops' costs.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from auvtune.cli import options as o
from auvtune.cli.show import check_threads, console_for, progress_bar, set_threads
from auvtune.cli.tuning import _given

D = o.DEFAULTS
__all__ = ["joint"]


def joint(
    ctx: typer.Context,
    loops: Annotated[str, typer.Argument(
        metavar="LOOPS", help="The loops to tune together: velocity,roll.")],
    current: o.Current = "0.1-4",
    current_levels: o.CurrentLevels = D.current_levels,
    current_time: o.CurrentTime = D.current_time,
    loop_combine: Annotated[str, typer.Option(
        "--combine", help="Combine the two loops' costs: sum, or max.")] = "sum",
    omega0: o.Omega0 = D.omega0,
    wave_intensity: o.WaveIntensity = D.wave_intensity,
    wave_damping: o.WaveDamping = D.wave_damping,
    wave_height: o.WaveHeight = D.wave_height,
    wave_form: o.WaveForm = D.wave_form,
    hs: o.Hs = D.hs,
    tp: o.Tp = D.tp,
    spectrum: o.Spectrum = D.spectrum,
    gamma: o.Gamma = D.gamma,
    depth: o.Depth = D.depth,
    wave_realisations: o.WaveRealisations = D.wave_realisations,
    seed: o.Seed = D.seed,
    population: o.Population = D.population,
    generations: o.Generations = D.generations,
    cost: o.Cost = D.cost,
    horizon: o.Horizon = D.horizon,
    dt: o.Dt = D.dt,
    filter: o.Filter = D.filter,
    no_saturation: o.NoSaturation = D.no_saturation,
    inner: o.Inner = D.inner,
    max_ms: o.MaxMs = D.max_ms,
    max_mt: o.MaxMt = D.max_mt,
    no_constraints: o.NoConstraints = D.no_constraints,
    idealised: o.Idealised = D.idealised,
    latency: o.Latency = D.latency,
    vehicle: o.Vehicle = D.vehicle,
    checks: o.Checks = D.checks,
    check_ms: o.CheckMs = D.check_ms,
    check_mt: o.CheckMt = D.check_mt,
    check_saturation: o.CheckSaturation = D.check_saturation,
    out: Annotated[Path | None, typer.Option(
        "--out", help="New run folder (default: results/joint-TIME-seedN).")] = None,
    force: o.Force = False,
    no_plots: o.NoPlots = False,
    threads: o.Threads = None,
    resume: o.Resume = None,
) -> None:
    """Tune the velocity and roll PIDs together on the caudal fin (six genes).

    Tunes each loop alone first (as 'auvtune velocity' and 'auvtune roll' would), then both
    at once with the same GA size and seed, seeded with the sequential pair, under joint
    (MIMO) closed-loop stability and each loop's Ms with the other loop closed: current
    steps for velocity, waves for roll. Writes gains.csv, coupling.csv, rga.csv,
    response.csv, ga_log.csv, PNGs and run.json to a new run folder; --resume continues a
    killed joint run from its checkpoint."""
    from auvtune.runs.config import command_line_settings

    check_threads(threads)
    command_line_settings(_given(ctx))  # the shared options checked before numpy is loaded
    from auvtune.analysis.verdict import joint_verdict
    from auvtune.cli.verdict import print_verdict
    from auvtune.errors import ConfigError
    from auvtune.runs.folders import default_run_folder
    from auvtune.runs.joint import execute_joint, joint_settings
    from auvtune.tuning.joint import parse_joint_loops

    set_threads(threads)
    if resume is not None:
        parse_joint_loops(loops)
        given = _given(ctx)
        if given or out is not None or loop_combine != "sum":
            raise ConfigError("--resume continues a run with its recorded options: give no "
                              "others")
        settings, folder = None, resume
    else:
        settings = joint_settings(loops, _given(ctx), combine=loop_combine)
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

        tuning, report = execute_joint(
            settings, folder, force=force, resume=resume is not None, plots=not no_plots,
            command_line=["auvtune", *sys.argv[1:]], verdict=joint_verdict,
            on_stage=on_stage, on_generation=on_generation)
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
