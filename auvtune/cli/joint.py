"""``auvtune joint velocity,roll``: the thin command over :mod:`auvtune.runs.joint`."""

from __future__ import annotations

import sys
import time as clock
from pathlib import Path
from typing import Annotated

import typer

__all__ = ["joint"]


def joint(
    ctx: typer.Context,
    loops: Annotated[str, typer.Argument(
        metavar="LOOPS", help="The loops to tune together: velocity,roll.")],
    current: Annotated[str, typer.Option(
        help="Velocity scenarios: current speed [m/s] stepping in at --current-time, 2 or "
             "a range 0.1-4 at --current-levels speeds.")] = "0.1-4",
    current_levels: Annotated[int, typer.Option(
        help="Evenly spaced speeds across a --current range.")] = 5,
    current_time: Annotated[float, typer.Option(help="Time of the current step [s].")] = 150.0,
    wave_form: Annotated[str, typer.Option(
        help="Roll scenarios' waves: sea-state, paper or eq46 (as the roll loop's).")
    ] = "sea-state",
    omega0: Annotated[float, typer.Option(help="Wave dominant frequency [rad/s].")] = 0.7302,
    wave_intensity: Annotated[float, typer.Option(help="Wave intensity sigma.")] = 1639.98,
    wave_damping: Annotated[float, typer.Option(help="Wave damping ratio lambda.")] = 0.1,
    hs: Annotated[float, typer.Option(help="Significant wave height [m].")] = 4.1,
    tp: Annotated[float, typer.Option(help="Peak period [s].")] = 8.604737,
    spectrum: Annotated[str, typer.Option(help="pm or jonswap.")] = "pm",
    gamma: Annotated[float, typer.Option(help="JONSWAP peak-enhancement factor.")] = 3.3,
    depth: Annotated[float, typer.Option(help="Vehicle depth [m] (sea-state).")] = 5.0,
    wave_realisations: Annotated[int, typer.Option(
        help="Independent wave records, one roll scenario each.")] = 1,
    seed: Annotated[int, typer.Option(help="Seed of every GA and the waves.")] = 0,
    population: Annotated[int, typer.Option(
        help="Population of each GA (each loop alone, then the joint one).")] = 40,
    generations: Annotated[int, typer.Option(help="Generations of each GA.")] = 25,
    cost: Annotated[str, typer.Option(help="itae, iae, ise or itse (each loop's).")] = "itae",
    combine: Annotated[str, typer.Option(
        help="Combine the two loops' costs: sum, or max.")] = "sum",
    horizon: Annotated[float, typer.Option(help="Simulated time [s].")] = 300.0,
    dt: Annotated[float, typer.Option(help="Sample time [s].")] = 0.05,
    filter_bandwidth: Annotated[float, typer.Option(
        "--filter", help="Derivative filter bandwidth N [rad/s] of both PIDs.")] = 20.0,
    no_saturation: Annotated[bool, typer.Option(
        "--no-saturation", help="Linear loops: no actuator limits.")] = False,
    inner: Annotated[str | None, typer.Option(
        help="Caudal fin's inner loop: placement, lqr or none.")] = None,
    max_ms: Annotated[float, typer.Option(
        help="Constraint: each loop's Ms with the other loop closed.")] = 2.0,
    max_mt: Annotated[float | None, typer.Option(
        help="Constraint: each loop's Mt with the other loop closed.")] = None,
    no_constraints: Annotated[bool, typer.Option(
        "--no-constraints", help="No stability, Ms or Mt constraint.")] = False,
    vehicle: Annotated[Path | None, typer.Option(
        help="Vehicle TOML file (default: the shipped baauv.toml).")] = None,
    out: Annotated[Path | None, typer.Option(
        help="New run folder (default: results/joint-TIME-seedN).")] = None,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace an existing output folder (only one that auvtune wrote).")
    ] = False,
    no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip PNG plots.")] = False,
    threads: Annotated[int | None, typer.Option(
        help="Cores for the evaluators; results do not depend on it.")] = None,
) -> None:
    """Tune the velocity and roll PIDs together on the caudal fin (six genes).

    Tunes each loop alone first, then both at once with the same GA budget and seed,
    seeded with the sequential pair, under joint (MIMO) closed-loop stability and each
    loop's Ms with the other loop closed. Writes gains.csv, coupling.csv, rga.csv,
    response.csv, ga_log.csv, PNGs and run.json to a new run folder."""
    from rich.console import Console
    from rich.table import Table

    from auvtune.cli.main import _from_command_line
    from auvtune.runs.joint import execute_joint
    from auvtune.sim.simulate import set_threads

    set_threads(threads)
    options = {"loop": loops, "current": current, "current_levels": current_levels,
               "current_time": current_time, "wave_form": wave_form, "omega0": omega0,
               "wave_intensity": wave_intensity, "wave_damping": wave_damping, "hs": hs,
               "tp": tp, "spectrum": spectrum, "gamma": gamma, "depth": depth,
               "wave_realisations": wave_realisations, "seed": seed,
               "population": population, "generations": generations, "cost": cost,
               "joint_combine": combine, "horizon": horizon, "dt": dt,
               "filter_bandwidth": filter_bandwidth, "no_saturation": no_saturation,
               "inner": inner, "max_ms": max_ms, "max_mt": max_mt,
               "no_constraints": no_constraints,
               "vehicle": str(vehicle) if vehicle is not None else None}
    # only what the command line gives: the rest are the single loops' defaults, exactly
    names = {"joint_combine": "combine", "loop": "loops"}  # option key -> parameter
    options = {key: value for key, value in options.items()
               if _from_command_line(ctx, names.get(key, key))}
    folder = out or Path("results") / f"joint-{clock.strftime('%Y%m%d-%H%M%S')}-seed{seed}"
    console = Console(file=sys.stdout, highlight=False, soft_wrap=True,
                      width=None if sys.stdout.isatty() else 180)
    tuning, report = execute_joint(
        options, folder, force=force, plots=not no_plots,
        command_line=["auvtune", *sys.argv[1:]],
        on_stage=lambda stage: console.print(f"tuning {stage}"
                                             f"{' alone' if stage != 'joint' else ''} ..."))
    table = Table(title="Joint velocity-roll tuning (both loops closed)")
    for column in ("loop", "source", "kp", "ki", "kd", "cost", "alone", "change %", "Ms",
                   "rho"):
        table.add_column(column, justify="left" if column in ("loop", "source") else "right")
    for row in report.gains.itertuples():
        table.add_row(row.loop, row.source, *(f"{v:.4g}" for v in (
            row.kp, row.ki, row.kd, row.cost, row.cost_alone, row.degradation_pct, row.ms,
            row.spectral_radius)))
    console.print(table)
    for row in report.coupling.itertuples():
        console.print(f"{row.source}: joint cost {row.joint_cost:.4g}; peak roll from the "
                      f"velocity steps {row.peak_roll_from_velocity_deg:.3g} deg; peak speed "
                      f"error from the waves {row.peak_speed_error_from_waves_m_s:.3g} m/s")
    for row in report.rga.itertuples():
        console.print(f"RGA lambda_11 at {row.frequency} ({row.omega_rad_s:.3g} rad/s): "
                      f"{row.lambda_11_real:.4g}{row.lambda_11_imag:+.3g}j")
    for note in tuning.notes:
        console.print(f"note: {note}")
    seconds = ", ".join(f"{stage} {s:.1f} s" for stage, s in tuning.seconds.items())
    console.print(f"{seconds}; results in {folder}")

