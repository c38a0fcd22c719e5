"""auvtune's command line: thin typer wrappers over the core. Only this module prints or exits."""

from __future__ import annotations

import inspect
import json
import os
import sys
from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

from auvtune import limits
from auvtune.errors import AuvtuneError, ConfigError, Interrupted

__all__ = ["app", "main"]

app = typer.Typer(
    name="auvtune",
    help="Tune PID loops of a biomimetic AUV with a genetic algorithm; analyse its model.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

VehicleOption = Annotated[
    Path | None,
    typer.Option("--vehicle", help="Vehicle TOML file (default: the shipped baauv.toml; at most "
                                   f"{limits.MAX_TEXT_FILE_BYTES >> 20} MiB)."),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print a machine-readable JSON report.")]
ForceOption = Annotated[bool, typer.Option(
    "--force", help="Replace an existing output folder (only one that auvtune wrote).")]
ThreadsOption = Annotated[int | None, typer.Option(
    help="Cores for the evaluator (default: all, or NUMBA_NUM_THREADS); results do not "
         "depend on it.")]


def _console() -> Console:
    # wide tables stay readable when the output goes to a file or a pipe
    width = None if sys.stdout.isatty() else 180
    return Console(file=sys.stdout, highlight=False, soft_wrap=True, width=width)


def _set_threads(threads: int | None) -> None:
    from auvtune.sim.simulate import set_threads

    set_threads(threads)


def _vehicle(path: Path | None):
    from auvtune.model.vehicle import load_vehicle

    return load_vehicle(path)


def parse_poles(text: str) -> tuple[complex, ...]:
    """Parse ``"-1,-2,-3+4j,-3-4j"`` into complex poles [1/s]."""
    try:
        poles = tuple(complex(item.strip().replace(" ", "")) for item in text.split(","))
    except ValueError:
        raise ConfigError(
            f"--poles {text!r}: expected comma-separated numbers such as -40,-20+20j,-20-20j"
        ) from None
    if not all(np.isfinite(p) and abs(p) <= 1e9 for p in poles):
        raise ConfigError(f"--poles {text!r}: expected finite poles within 1e9 1/s")
    return poles


def _fmt(value, digits: int = 4) -> str:
    if value is None:
        return "—"
    if isinstance(value, complex):
        if abs(value.imag) < 1e-12:
            return f"{value.real:.{digits}g}"
        return f"{value.real:.{digits}g}{value.imag:+.{digits}g}j"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


@app.command()
def analyze(
    vehicle: VehicleOption = None,
    poles: Annotated[
        str | None,
        typer.Option(help="Caudal pole-placement targets [1/s], e.g. -40,-20+20j,-20-20j,..."),
    ] = None,
    json_out: JsonOption = False,
    plots: Annotated[
        Path | None, typer.Option(help="Write Bode plots (PNG) into this new folder.")
    ] = None,
    force: ForceOption = False,
    inner: Annotated[str | None, typer.Option(
        help="Caudal fin's inner loop: placement, lqr or none (default: the vehicle file's).")
    ] = None,
) -> None:
    """Stability analysis of every subsystem and the coupled system.

    Poles, controllability rank, margins per channel, the caudal fin's transfer matrix and
    pole placement, the Lyapunov certificate and the Theodorsen approximation error
    (paper Sec. 4)."""
    from auvtune.analysis.stability import analyze as run_analysis

    model = _vehicle(vehicle)
    report = run_analysis(model, parse_poles(poles) if poles is not None else None, inner)
    if plots is not None:
        _write_bode_plots(model, report, plots, force)
    if json_out:
        print(json.dumps(report.to_dict(), indent=2))
        return
    _print_analysis(report)
    if plots is not None:
        _console().print(f"Bode plots written to {plots}")


def _write_bode_plots(model, report, folder: Path, force: bool) -> None:
    from auvtune.model import caudal_fin, coupled_system
    from auvtune.model.coupled import MAIN_CHANNELS
    from auvtune.plots import bode_png
    from auvtune.runs.folders import run_folder

    caudal = caudal_fin(model)
    coupled = coupled_system(model, stabilised=True, placement=report.pole_placement)
    with run_folder(folder, force=force, kind="plots") as staging:
        bode_png(
            caudal,
            [(i, o) for i in caudal.input_labels for o in caudal.output_labels],
            staging / "caudal_bode.png",
            "Caudal fin MIMO Bode (paper Fig. 9)",
        )
        bode_png(
            coupled,
            list(MAIN_CHANNELS),
            staging / "coupled_bode.png",
            "Coupled biomimetic AUV, stabilised caudal fin (paper Fig. 12)",
        )


def _print_analysis(report) -> None:
    from auvtune.model.coupled import MAIN_CHANNELS

    console = _console()
    table = Table(title=f"Stability analysis: {report.vehicle}")
    for column in ("system", "states", "inputs", "outputs", "stable", "ctrb rank"):
        table.add_column(column)
    for name, rep in report.systems.items():
        table.add_row(
            name,
            str(rep.n_states),
            ", ".join(rep.inputs),
            ", ".join(rep.outputs),
            "yes" if rep.asymptotically_stable else "no",
            f"{rep.controllability_rank}/{rep.n_states}",
        )
    console.print(table)
    console.print("[bold]Poles [1/s][/bold]")
    for name, rep in report.systems.items():
        console.print(f"  {name}: " + ", ".join(_fmt(p, 4) for p in rep.poles))

    pp = report.pole_placement
    console.print(f"\n[bold]Caudal fin inner loop: {pp.method} (Sec. 4.2.1)[/bold]")
    console.print("target poles:      " + ", ".join(_fmt(complex(p), 4) for p in pp.target_poles))
    console.print(
        "closed-loop poles: "
        + ", ".join(_fmt(complex(p), 4) for p in np.sort_complex(pp.closed_loop_poles))
    )
    console.print("gain K (rows F_a, tau_a):")
    for row in pp.gain:
        console.print("  [" + ", ".join(f"{v:.4g}" for v in row) + "]")

    console.print("\n[bold]Caudal fin transfer matrix G(s) (Eq. 48)[/bold]")
    for entry in report.caudal_transfer_matrix:
        num = " ".join(f"{c:+.4g}" for c in entry["num"])
        den = " ".join(f"{c:+.4g}" for c in entry["den"])
        console.print(f"  {entry['input']} → {entry['output']}: num [{num}] / den [{den}]")

    margins = Table(title="Margins per channel (caudal fin and stabilised coupled system)")
    for column in ("system", "input → output", "GM [dB]", "PM [deg]", "w_pc [rad/s]",
                   "w_gc [rad/s]"):
        margins.add_column(column)
    for name in ("caudal", "coupled_stabilised"):
        for m in report.systems[name].margins:
            if name == "coupled_stabilised" and (m.input, m.output) not in MAIN_CHANNELS:
                continue
            margins.add_row(name, f"{m.input} → {m.output}", _fmt(m.gain_margin_db),
                            _fmt(m.phase_margin_deg), _fmt(m.phase_crossover_rad_s),
                            _fmt(m.gain_crossover_rad_s))
    console.print(margins)

    _print_paper_loops(report.paper_loops, console)

    console.print("\n[bold]Lyapunov certificate (Eqs. 55-56, Q = I)[/bold]")
    for name in ("coupled", "coupled_stabilised"):
        lyap = report.systems[name].lyapunov
        detail = f"min eig(P) = {lyap.p_min_eigenvalue:.4g}; " if lyap.hurwitz else ""
        console.print(f"  {name}: {detail}{lyap.note}")
    console.print("\n[bold]Munk moment and added-mass cross terms, fins' lift (hull.munk = "
                  f"{str(report.munk['vehicle_file']).lower()}, hull.fin_lift = "
                  f"{str(report.munk['vehicle_file_fin_lift']).lower()} in the vehicle "
                  "file)[/bold]")
    for label, text in (("without", "without Munk"), ("with", "with Munk"),
                        ("with_fin_lift", "with Munk + fin lift")):
        for name, entry in report.munk[label].items():
            poles = ", ".join(_fmt(complex(re, im), 4) for re, im in entry["poles"])
            stable = "stable" if entry["asymptotically_stable"] else "UNSTABLE"
            console.print(f"  {text}, {name}: {stable}; poles {poles}")
    th = report.theodorsen
    console.print(
        f"\nTheodorsen approximation '{th['approximation']}': worst |C_approx - C| = "
        f"{th['max_abs_error']:.4f} at k = {th['at_k']:.3f} over 0 < k <= {th['k_max']:.3f}"
    )


def _print_paper_loops(entries, console: Console) -> None:
    first = entries[0]
    table = Table(title=f"Sampled loops with the paper's gains (dt = {first.dt:g} s, "
                        f"N = {first.filter_bandwidth:g} rad/s, no saturation)")
    for column in ("loop", "gains", "Kp, Ki, Kd", "stable", "max |z|", "Ms", "Mt", "GM [dB]",
                   "PM [deg]", "delay margin [s]", "w_gc [rad/s]", "bandwidth [rad/s]"):
        table.add_column(column, justify="right")
    for entry in entries:
        m = entry.margins
        table.add_row(entry.loop, entry.equation, ", ".join(f"{g:.4g}" for g in entry.gains),
                      "yes" if m.closed_loop_stable else "no",
                      *(_fmt(v) for v in (m.spectral_radius, m.ms, m.mt, m.gain_margin_db,
                                          m.phase_margin_deg, m.delay_margin_s,
                                          m.crossover_rad_s, m.bandwidth_rad_s)))
    console.print(table)


# each actuator's own channel in the stabilised coupled system (Bode plot and margins)
@app.command()
def model(
    out: Annotated[Path, typer.Option(help="New folder for the matrices (CSV).")],
    vehicle: VehicleOption = None,
    force: ForceOption = False,
) -> None:
    """Write A, B, C, D of every subsystem and the coupled system to CSV.

    Rows and columns carry the signal names."""
    from auvtune.model import coupled_system, subsystems
    from auvtune.runs.folders import run_folder, state_space_frames, write_csv

    model_ = _vehicle(vehicle)
    systems = subsystems(model_)
    systems["coupled"] = coupled_system(model_)
    systems["coupled_stabilised"] = coupled_system(model_, stabilised=True)
    with run_folder(out, force=force, kind="model") as staging:
        for name, system in systems.items():
            for matrix, frame in state_space_frames(system).items():
                write_csv(staging / f"{name}_{matrix}.csv", frame, index=True)
    _console().print(f"wrote {4 * len(systems)} matrices of {len(systems)} systems to {out}")


@app.command()
def stress(
    depth: Annotated[float, typer.Option(help="Depth below the surface [m].")] = 40.0,
    speed: Annotated[
        float | None, typer.Option(help="Vehicle speed [m/s] (default: cruise speed).")
    ] = None,
    material: Annotated[
        str, typer.Option(help="aluminium or titanium (allowable stress ranges).")
    ] = "aluminium",
    current: Annotated[
        float, typer.Option(help="Current speed added to the vehicle's [m/s].")
    ] = 0.0,
    vehicle: VehicleOption = None,
    json_out: JsonOption = False,
) -> None:
    """Stress and failure modes of hull and fins at a depth and speed.

    Static and dynamic pressure, per-part stress and the paper's total (Sec. 5); hoop
    yield, buckling (Windenburg-Trilling) and fin bending with their safety factors, the
    governing mode and the hull's collapse depth."""
    from dataclasses import asdict

    from auvtune.analysis.stress import PAPER_STRESS_MPA, assess_stress

    report = assess_stress(
        _vehicle(vehicle), depth=depth, speed=speed, current=current, material=material
    )
    if json_out:
        data = asdict(report)
        data["paper_stress_mpa"] = PAPER_STRESS_MPA
        print(json.dumps(data, indent=2))
        return
    console = _console()
    console.print(
        f"depth {report.depth_m:g} m, flow speed {report.speed_m_s:g} m/s: static pressure "
        f"{report.static_pressure_pa / 1e6:.4g} MPa, dynamic pressure "
        f"{report.dynamic_pressure_pa / 1e3:.4g} kPa"
    )
    table = Table(title=f"Stress, {report.material.name}")
    for column in ("part", "auvtune [MPa]", "paper [MPa]"):
        table.add_column(column, justify="right")
    for part, value in report.part_stress_mpa.items():
        table.add_row(part, f"{value:.3f}", f"{PAPER_STRESS_MPA[part]:.2f}")
    table.add_row("total", f"{report.total_mpa:.3f}", f"{PAPER_STRESS_MPA['total']:.2f}")
    console.print(table)
    modes = Table(title="Failure modes")
    for column in ("mode", "demand", "capacity", "safety factor", "needed", "fails at depth",
                   "method"):
        modes.add_column(column)
    for mode in report.modes.values():
        depth = "—" if mode.failure_depth_m is None else f"{mode.failure_depth_m:.1f} m"
        modes.add_row(mode.name, f"{mode.demand:.4g} {mode.unit}",
                      f"{mode.capacity:.4g} {mode.unit}", f"{mode.safety_factor:.2f}",
                      f"{mode.required_safety_factor:g}", depth, mode.method)
    console.print(modes)
    verdict = "safe" if report.within_allowable else "UNSAFE"
    console.print(
        f"{verdict}: governing mode {report.governing_mode} (safety factor "
        f"{report.safety_factor:.2f}); the hull fails at {report.collapse_depth_m:.1f} m. "
        f"Paper-style sum of part stresses {report.total_mpa:.3f} MPa against the allowable "
        f"{report.material.allowable_min_mpa:g}-{report.material.allowable_max_mpa:g} MPa "
        f"(margin {report.margin_mpa:.1f} MPa)"
    )


def _tuning_options(loop: str | None):
    """Build a tuning command for ``loop`` (``None``: the loop is an argument, for simulate)."""

    def command(
        ctx: typer.Context,
        config: Annotated[Path | None, typer.Option(
            help=f"Run config TOML (at most {limits.MAX_TEXT_FILE_BYTES >> 20} MiB); options "
                 "given here override it.")] = None,
        resume: Annotated[Path | None, typer.Option(
            help="Continue the interrupted run in this folder from its checkpoint.")] = None,
        current: Annotated[str | None, typer.Option(
            help="Current speed [m/s] stepping in at --current-time: 2, or a range 0.1-4 "
                 "evaluated at --current-levels speeds (velocity loop; at most "
                 f"{limits.MAX_CURRENT_SPEED:g} m/s).")] = None,
        current_levels: Annotated[int, typer.Option(
            help="Evenly spaced speeds across a --current range "
                 f"(at most {limits.MAX_CURRENT_LEVELS:,}).")] = 5,
        current_time: Annotated[float, typer.Option(help="Time of the current step [s].")] = 150.0,
        combine: Annotated[str, typer.Option(
            help="Combine scenario costs: mean, or max (worst case).")] = "mean",
        wave: Annotated[bool, typer.Option(
            "--wave", help="Wave disturbance (--wave-form: a sea state by default, or "
                           "Table 3's set-up): a moment on roll/pitch, a surge force on "
                           "velocity.")] = False,
        omega0: Annotated[float, typer.Option(help="Wave dominant frequency [rad/s].")] = 0.7302,
        wave_intensity: Annotated[float, typer.Option(help="Wave intensity sigma.")] = 1639.98,
        wave_damping: Annotated[float, typer.Option(help="Wave damping ratio lambda.")] = 0.1,
        wave_height: Annotated[float, typer.Option(help="Wave height [m] (recorded).")] = 4.1,
        wave_form: Annotated[str, typer.Option(
            help="sea-state (filter fitted to --hs/--tp/--spectrum, physical loads), paper "
                 "(Table 3's omega0 and intensity as sigma, the vehicle file's wave gains) or "
                 "eq46 (paper, with Eq. 46's printed numerator).")] = "sea-state",
        hs: Annotated[float, typer.Option(
            help="Significant wave height [m] (sea-state).")] = 4.1,
        tp: Annotated[float, typer.Option(
            help="Peak period [s] (sea-state; default 2 pi / 0.7302).")] = 8.604737,
        spectrum: Annotated[str, typer.Option(help="pm or jonswap (sea-state).")] = "pm",
        gamma: Annotated[float, typer.Option(
            help="JONSWAP peak-enhancement factor.")] = 3.3,
        depth: Annotated[float, typer.Option(
            help="Vehicle depth [m] for the waves' e^(-kz) attenuation (sea-state).")] = 5.0,
        wave_realisations: Annotated[int, typer.Option(
            help="Independent wave records, one scenario each (at most "
                 f"{limits.MAX_WAVE_REALISATIONS:,}; levels x records at most "
                 f"{limits.MAX_SCENARIOS:,}).")] = 1,
        reference: Annotated[float | None, typer.Option(
            help="Reference step [m/s or rad] (default: cruise speed; 0 rad with --wave, "
                 f"5 deg without; within +-{limits.MAX_SPEED_REFERENCE:g} m/s or +-pi/2 "
                 "rad).")] = None,
        seed: Annotated[int, typer.Option(
            help="Seed of the GA and the wave noise (0 to 2**63-1).")] = 0,
        population: Annotated[int, typer.Option(
            help=f"GA population size (4 to {limits.MAX_POPULATION:,}).")] = 40,
        generations: Annotated[int, typer.Option(
            help=f"GA generations (1 to {limits.MAX_GENERATIONS:,}).")] = 25,
        bounds: Annotated[str | None, typer.Option(
            help="Gain bounds LOW:HIGH for kp,ki,kd, e.g. 0:100,0:20,0:50 "
                 "(default: 0, and 1e-3x to 1000x the larger of the baseline and paper "
                 "gains on a log scale).")] = None,
        cost: Annotated[str, typer.Option(help="itae, iae, ise or itse.")] = "itae",
        effort_weight: Annotated[float, typer.Option(
            help="Add this weight times the actuator command's total variation to the cost "
                 "(a penalty on chatter).")] = 0.0,
        horizon: Annotated[float, typer.Option(
            help=f"Simulated time [s]; horizon/dt at most {limits.MAX_STEPS:,} steps, and a run "
                 f"estimated above {limits.human_bytes(limits.MEMORY_LIMIT_BYTES)} of memory "
                 "is refused.")] = 300.0,
        dt: Annotated[float, typer.Option(help="Sample time [s].")] = 0.05,
        filter_bandwidth: Annotated[float, typer.Option(
            "--filter", help="Derivative filter bandwidth N [rad/s] (at most "
                             f"{limits.MAX_FILTER_BANDWIDTH:g}).")] = 20.0,
        no_saturation: Annotated[bool, typer.Option(
            "--no-saturation", help="Linear loop: no actuator limit.")] = False,
        inner: Annotated[str | None, typer.Option(
            help="Caudal fin's inner loop: placement, lqr or none (default: the vehicle "
                 "file's caudal_fin.inner).")] = None,
        max_ms: Annotated[float, typer.Option(
            help="Constraint: sensitivity peak Ms = max|S| of the sampled loop.")] = 2.0,
        min_gm: Annotated[float | None, typer.Option(
            help="Constraint: least gain margin [dB] of the sampled loop.")] = None,
        min_pm: Annotated[float | None, typer.Option(
            help="Constraint: least phase margin [deg] of the sampled loop.")] = None,
        max_mt: Annotated[float | None, typer.Option(
            help="Constraint: complementary sensitivity peak Mt = max|T|.")] = None,
        max_recovery: Annotated[float | None, typer.Option(
            help="Constraint: recovery time [s] after the current step (|e| back within "
                 "2 % of the reference).")] = None,
        no_constraints: Annotated[bool, typer.Option(
            "--no-constraints", help="Unconstrained search: no margin, peak or stability "
                                     "constraint.")] = False,
        sensor_noise: Annotated[float, typer.Option(
            help="Std of seeded white noise on the measured output [m/s or rad].")] = 0.0,
        derivative: Annotated[str, typer.Option(
            help="Derivative on the error or on the measurement (no reference kick).")
        ] = "error",
        setpoint_weight: Annotated[float, typer.Option(
            help="Setpoint weight b in [0, 1]: proportional term on b*r - y.")] = 1.0,
        robust_samples: Annotated[int, typer.Option(
            help="Robust tuning: every candidate also on this many perturbed vehicles "
                 "(auvtune robust's scheme, seeded from --seed), the constraints on every "
                 f"one (at most {limits.MAX_ROBUST_SAMPLES:,}; 0: the nominal only).")] = 0,
        spread: Annotated[str, typer.Option(
            help="Robust tuning: each coefficient's factor uniform in [1-s, 1+s], e.g. "
                 "10%.")] = "10%",
        robust_combine: Annotated[str, typer.Option(
            help="Robust tuning: combine the vehicles' costs, mean or worst.")] = "mean",
        gains: Annotated[list[str] | None, typer.Option(
            help="Gains KP,KI,KD to evaluate beside the others (repeatable, at most "
                 f"{limits.MAX_GAIN_SETS} times; each gain at most {limits.MAX_GAIN:g}).")] = None,
        vehicle: VehicleOption = None,
        out: Annotated[Path | None, typer.Option(
            help="New run folder (default: results/LOOP-TIME-seedN).")] = None,
        force: ForceOption = False,
        no_plots: Annotated[bool, typer.Option("--no-plots", help="Skip PNG plots.")] = False,
        threads: ThreadsOption = None,
        loop_name: str = "",
    ) -> None:
        given = {k: v for k, v in locals().items()
                 if k not in ("ctx", "loop_name", "loop", "config", "resume", "out", "force",
                              "no_plots", "threads")}
        _set_threads(threads)
        explicit = {k: v for k, v in given.items() if _from_command_line(ctx, k)}
        if explicit.get("vehicle") is not None:
            explicit["vehicle"] = str(explicit["vehicle"])
        _run_tuning(loop or loop_name, optimise=loop is not None, explicit=explicit,
                    config=config, resume=resume, out=out, force=force, plots=not no_plots)

    # loop_name is the LOOP argument of simulate only; the tuning commands fix the loop
    signature = inspect.signature(command, eval_str=True)  # typer reads Annotated metadata
    params = [p for p in signature.parameters.values() if p.name != "loop_name"]
    if loop is None:
        argument = inspect.Parameter(
            "loop_name", inspect.Parameter.POSITIONAL_OR_KEYWORD,
            annotation=Annotated[str, typer.Argument(metavar="LOOP",
                                                     help="velocity, roll or pitch.")])
        params.insert(1, argument)
    command.__signature__ = signature.replace(parameters=params)
    return command


def _from_command_line(ctx: typer.Context, name: str) -> bool:
    source = ctx.get_parameter_source(name)
    return source is not None and source.name not in ("DEFAULT", "DEFAULT_MAP")


def _run_tuning(loop: str, *, optimise: bool, explicit: dict, config: Path | None,
                resume: Path | None, out: Path | None, force: bool, plots: bool) -> None:
    import time as clock

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from auvtune.model.scales import check_scales
    from auvtune.runs.config import DEFAULT_OPTIONS, load_run_config, run_estimate, run_settings
    from auvtune.runs.execute import execute_run

    if resume is not None:
        if config is not None or explicit:
            raise ConfigError("--resume continues a run with its recorded options: give no others")
        options, folder = None, resume
        generations = None
    else:
        options = dict(DEFAULT_OPTIONS)
        if config is not None:
            options.update(load_run_config(config))
        options.update(explicit)
        if options.get("loop") not in (None, loop) and optimise:
            raise ConfigError(f"config file {config}: loop {options['loop']!r} does not match "
                              f"'auvtune {loop}'")
        options["loop"] = loop
        if not optimise and not options["gains"]:
            raise ConfigError("simulate needs --gains KP,KI,KD")
        settings = run_settings(options)  # validate before anything is created
        estimate = run_estimate(settings, len(options["gains"]), optimise)
        if estimate.is_large:
            _console().print(f"note: a large run, {estimate.describe()} (estimate)")
        generations = settings.ga.generations
        folder = out
        if folder is None:
            stamp = clock.strftime("%Y%m%d-%H%M%S")
            folder = Path("results") / f"{loop}-{stamp}-seed{settings.seed}"
        check_scales(_vehicle(options["vehicle"]).with_overrides(options["vehicle_overrides"]))
    console = _console()
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                  TextColumn("{task.completed}/{task.total}"), TextColumn("{task.fields[info]}"),
                  TimeElapsedColumn(), console=console, disable=not optimise) as progress:
        task = progress.add_task(f"tuning {loop or 'resumed run'}",
                                 total=None if generations is None else generations + 1, info="")
        started = clock.perf_counter()
        evaluated = [0]

        def on_generation(entry: dict) -> None:
            evaluated[0] += entry["evaluations"]
            rate = evaluated[0] / max(clock.perf_counter() - started, 1e-9)
            progress.update(task, completed=entry["generation"] + 1,
                            info=f"best {entry['best']:.4g}  mean {entry['mean']:.3g}  "
                                 f"{rate:.0f} eval/s")

        # Ctrl-C surfaces as auvtune.errors.Interrupted, saying what was kept
        result = execute_run(options, folder, force=force, resume=resume is not None,
                             optimise=optimise, command_line=["auvtune", *sys.argv[1:]],
                             plots=plots, on_generation=on_generation, loop=loop)
    _print_gains(result, console)
    for note in result.notes:
        console.print(f"note: {note}")
    for near in result.near_bounds:
        console.print(f"note: {near['source']} {near['gain']} = {near['value']:.4g} is within "
                      f"1 % of its {near['bound']} bound {near['limit']:.4g}; change --bounds "
                      "to search further")
    console.print(f"{result.elapsed_s:.1f} s, {result.evaluations} evaluations; "
                  f"results in {folder}")


def _print_gains(result, console: Console) -> None:
    unit = result.loop.units[result.loop.output]
    table = Table(title=f"{result.loop.name} loop, scenarios: {', '.join(result.scenarios.names)}",
                  caption="stable, Ms, GM, PM: the linear sampled loop (zero-order-hold plant, "
                          "sampled PID, no saturation)")
    cost_label = f"{result.settings.cost.upper()}, {result.settings.combine}"
    columns = [("source", "source", "s"), ("kp", "Kp", ".4g"), ("ki", "Ki", ".4g"),
               ("kd", "Kd", ".4g"), ("cost", f"cost ({cost_label})", ".4g"),
               ("itae", "ITAE", ".4g"), ("overshoot_pct", "overshoot [%]", ".3g"),
               ("rise_time_s", "rise [s]", ".3g"), ("settling_time_s", "settling [s]", ".3g"),
               ("steady_state_error", f"ss error [{unit}]", ".2g"),
               ("peak_control", "peak u", ".3g"), ("saturation_time_s", "sat [s]", ".3g"),
               ("control_tv", "TV(u)", ".3g"), ("control_rms", "RMS(u)", ".3g"),
               ("recovery_time_s", "recovery [s]", ".3g"), ("feasible", "feasible", "yes/no"),
               ("closed_loop_stable", "stable", "yes/no"), ("ms", "Ms", ".3g"),
               ("gain_margin_db", "GM [dB]", ".3g"), ("phase_margin_deg", "PM [deg]", ".3g")]
    for _, title, _ in columns:
        table.add_column(title, justify="right")
    for row in result.gains.to_dict("records"):
        cells = []
        for key, _, fmt in columns:
            value = row[key]
            missing = isinstance(value, float) and np.isnan(value)
            if fmt == "yes/no":
                cells.append("yes" if value else "no")
            else:
                cells.append("—" if missing else format(value, fmt))
        table.add_row(*cells)
    console.print(table)


for _loop, _doc in (
    ("velocity", "Tune the surge-velocity PID on the caudal force command (paper Sec. 6.1)."),
    ("roll", "Tune the roll-angle PID on the caudal torque command (paper Sec. 6.2)."),
    ("pitch", "Tune the pitch-angle PID on the pectoral pitch moment (paper Sec. 6.2)."),
):
    _command = _tuning_options(_loop)
    _command.__doc__ = _doc + (
        "\n\nRuns a DEAP genetic algorithm against ITAE (or --cost) on the scenarios, then "
        "writes gains.csv, response.csv, ga_log.csv, run.json and plots to a new run folder.")
    app.command(name=_loop)(_command)

_simulate = _tuning_options(None)
_simulate.__doc__ = (
    "Evaluate given gains (--gains KP,KI,KD) on a loop's scenarios, without the GA.\n\n"
    "The baseline and the paper's gains are evaluated beside them; the same files as a "
    "tuning run are written.")
app.command(name="simulate")(_simulate)


@app.command()
def batch(
    file: Annotated[Path, typer.Argument(
        help=f"Batch TOML file (see README; at most {limits.MAX_BATCH_RUNS:,} runs and "
             f"{limits.MAX_TEXT_FILE_BYTES >> 20} MiB).")],
    out: Annotated[Path | None, typer.Option(
        help="Batch folder (default: results/batch-NAME).")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Local worker processes (default: the number of cores).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        help="Address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786.")] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Skip finished runs and continue interrupted ones; refused if the "
                         "batch or vehicle file changed (with --force: run the changed runs "
                         "again).")] = False,
    force: ForceOption = False,
) -> None:
    """Run every entry of a batch file, each in its own run folder, and write summary.csv.

    Entries are validated before any starts; a failing run is recorded and the others go
    on. The exit code is 1 if any run failed."""
    import os

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from auvtune.runs.batch import BatchStopped, run_batch
    from auvtune.runs.config import load_batch

    runs = load_batch(file)
    folder = out or Path("results") / f"batch-{file.stem}"
    console = _console()
    count = workers if workers is not None else (os.cpu_count() or 1)
    where = f"Dask scheduler {scheduler}" if scheduler else f"{count} local worker(s)"
    console.print(f"{len(runs)} runs from {file} on {where} into {folder}")
    with Progress(TextColumn("[bold]batch"), BarColumn(), TextColumn("{task.completed}/"
                  "{task.total}"), TextColumn("{task.fields[info]}"), TimeElapsedColumn(),
                  console=console) as progress:
        task = progress.add_task("batch", total=len(runs), info="")

        def on_done(row: dict) -> None:
            progress.update(task, advance=1, info=f"{row['run']}: {row['status']}")

        try:
            summary = run_batch(runs, folder, workers=count, scheduler=scheduler,
                                resume=resume, force=force, on_done=on_done)
        except BatchStopped as exc:
            stopped = exc
        else:
            stopped = None
    if stopped is not None:  # Ctrl-C or a lost scheduler: what finished, and how to go on
        _print_summary(stopped.summary, file, folder, console)
        hint = f"continue with 'auvtune batch {file} --out {folder} --resume'"
        raise (Interrupted if stopped.interrupted else AuvtuneError)(f"{stopped}; {hint}")
    _print_summary(summary, file, folder, console)
    failed = int((summary["status"] == "failed").sum())
    if failed:
        raise AuvtuneError(f"{failed} of {len(runs)} runs failed (see {folder / 'summary.csv'})")


def _print_summary(summary, file: Path, folder: Path, console: Console) -> None:
    table = Table(title=f"batch {file.name}: {folder / 'summary.csv'}")
    for column in ("run", "status", "kp", "ki", "kd", "cost", "elapsed [s]", "error"):
        table.add_column(column)
    for row in summary.to_dict("records"):
        table.add_row(row["run"], row["status"],
                      *(_fmt(row[k]) if row["status"] in ("ok", "done") else "—"
                        for k in ("kp", "ki", "kd", "cost")),
                      f"{row['elapsed_s']:.1f}", row["error"] or "")
    console.print(table)


@app.command()
def robust(
    run_dir: Annotated[Path, typer.Argument(metavar="RUNDIR", help="A finished run folder.")],
    samples: Annotated[int, typer.Option(
        help=f"Perturbed vehicles to evaluate (at most {limits.MAX_SAMPLES:,}).")] = 100,
    spread: Annotated[str, typer.Option(
        help="Coefficient spread: each factor uniform in [1-s, 1+s], e.g. 20%.")] = "20%",
    seed: Annotated[int, typer.Option(help="Seed of the perturbations.")] = 0,
    source: Annotated[list[str] | None, typer.Option(
        help="Gain set of gains.csv to assess (repeatable; default: all of them).")] = None,
    out: Annotated[Path | None, typer.Option(
        help="New folder for the results (default: RUNDIR/robust).")] = None,
    force: ForceOption = False,
    threads: ThreadsOption = None,
) -> None:
    """Evaluate a run's gains on vehicles with perturbed hydrodynamic and fin coefficients.

    For each gain set side by side (GA, baseline, paper, user): the fraction of vehicles
    whose sampled loop stays stable, the distribution of its Ms, the cost's median, 95th
    percentile and worst case, and the coefficients that hurt most; writes robust.csv,
    sensitivity.csv, summary.json and robust.png."""
    from auvtune.analysis.robust import assess_robustness, parse_spread
    from auvtune.plots import robustness_png
    from auvtune.runs.folders import refuse_existing, run_folder, write_csv, write_json

    _set_threads(threads)
    fraction = parse_spread(spread)
    folder = out or run_dir / "robust"
    refuse_existing(folder, force=force)  # before the Monte Carlo, not after it
    report = assess_robustness(run_dir, samples=samples, spread=fraction, seed=seed,
                               sources=source)
    summary = report.summary
    with run_folder(folder, force=force, kind="robust") as staging:
        write_csv(staging / "robust.csv", report.samples)
        write_csv(staging / "sensitivity.csv", report.sensitivity)
        write_json(staging / "summary.json", summary)
        robustness_png(report.samples, report.sensitivity, staging / "robust.png",
                       f"{samples} vehicles, spread ±{fraction:.0%}",
                       summary["cost_name"].upper())
    console = _console()
    cost = summary["cost_name"].upper()
    table = Table(title=f"{samples} vehicles, coefficients within ±{fraction:.0%}",
                  caption="stable and Ms: the linear sampled loop of each perturbed vehicle; "
                          "Ms over the stable ones")
    for column in ("source", "tuned on", "Kp", "Ki", "Kd", "nominal", "stable", "Ms median",
                   "Ms p95", "Ms worst", f"{cost} nominal", "median", "p95", "worst"):
        table.add_column(column, justify="right")
    for name, entry in summary["sources"].items():
        nominal = f"Ms {entry['nominal_ms']:.3g}" if entry["nominal_stable"] else "unstable"
        table.add_row(name, entry["tuned_on"] or "—", *(f"{g:.4g}" for g in entry["gains"]),
                      nominal,
                      f"{entry['stable_fraction']:.0%}",
                      *(_fmt(entry[k]) for k in ("ms_median", "ms_p95", "ms_worst",
                                                  "nominal_cost", "cost_median", "cost_p95",
                                                  "cost_worst")))
    console.print(table)
    if not summary["fresh"]:
        console.print(f"note: --seed {seed} is the seed the run tuned on: these are its own "
                      "vehicles, not fresh ones; give another --seed")
    first = next(iter(summary["sources"]))
    table = Table(title=f"coefficients that hurt most ({first}'s ranking)")
    table.add_column("coefficient")
    ranks = report.sensitivity.pivot(index="coefficient", columns="source",
                                     values="spearman_rho")
    for name in summary["sources"]:
        table.add_column(f"Spearman rho, {name}", justify="right")
    for row in report.sensitivity[report.sensitivity["source"] == first].head(8).to_dict(
            "records"):
        table.add_row(row["coefficient"], *(f"{ranks.loc[row['coefficient'], name]:+.3f}"
                                            for name in summary["sources"]))
    console.print(table)
    console.print(f"results in {folder}")


@app.command()
def validate(
    run_dir: Annotated[Path, typer.Argument(metavar="RUNDIR", help="A finished run folder.")],
    current: Annotated[str | None, typer.Option(
        help="Replace the run's current: a speed [m/s] such as 2, or a range 0.1-4.")] = None,
    wave: Annotated[bool, typer.Option(
        "--wave", help="Add the run's wave disturbance (seeded as the run).")] = False,
    reference: Annotated[float | None, typer.Option(
        help="Replace the run's reference step [m/s or rad].")] = None,
    out: Annotated[Path | None, typer.Option(
        help="New folder for the results (default: RUNDIR/validate).")] = None,
    force: ForceOption = False,
) -> None:
    """Replay every gain set of a run on the nonlinear 6-DOF model and compare.

    Same sampled PID, saturation, inner loop and scenarios as the linear evaluation; writes
    validate.csv (linear and nonlinear metrics, their differences and where they disagree),
    response_nonlinear.csv and validate.png."""
    from auvtune.analysis.validate import ITAE_THRESHOLD, OUTPUT_THRESHOLD, validate_run
    from auvtune.plots import validation_png
    from auvtune.runs.folders import refuse_existing, run_folder, write_csv

    folder = out or run_dir / "validate"
    refuse_existing(folder, force=force)  # before the simulation, not after it
    overrides = {key: value for key, value in
                 (("current", current), ("reference", reference)) if value is not None}
    if wave:
        overrides["wave"] = True
    result = validate_run(run_dir, overrides)
    with run_folder(folder, force=force) as staging:
        write_csv(staging / "validate.csv", result.table)
        write_csv(staging / "response_nonlinear.csv", result.response)
        validation_png(result.response, staging / "validate.png",
                       f"{result.loop} loop: nonlinear (solid) and linear (dashed)",
                       f"output [{result.output_unit}]")
    console = _console()
    table = Table(title=f"{result.loop} loop: linear vs nonlinear 6-DOF "
                        f"(disagree: ITAE beyond {ITAE_THRESHOLD:.0%} or outputs beyond "
                        f"{OUTPUT_THRESHOLD:.0%} of scale)")
    for column in ("source", "scenario", "ITAE linear", "ITAE nonlinear", "overshoot lin/nl [%]",
                   "verdict"):
        table.add_column(column)
    for row in result.table.to_dict("records"):
        table.add_row(row["source"], row["scenario"], _fmt(row["linear_itae"]),
                      _fmt(row["nonlinear_itae"]),
                      f"{_fmt(row['linear_overshoot_pct'], 3)} / "
                      f"{_fmt(row['nonlinear_overshoot_pct'], 3)}",
                      row["disagreement"])
    console.print(table)
    console.print(f"{result.elapsed_s:.1f} s; results in {folder}")


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option(
        help="New folder for report.md, report.json and the figures.")] = Path(
            "results/reproduce"),
    vehicle: VehicleOption = None,
    force: ForceOption = False,
) -> None:
    """Check every verifiable claim of the paper on auvtune's model.

    For each claim: the paper's value, auvtune's value under each inner-loop reading, a
    verdict and the explanation; writes report.md, report.json and the analogues of the
    paper's Figs. 9 and 12-16 (short GA runs included; well under two minutes)."""
    from auvtune.analysis.reproduce import reproduce as run_reproduce
    from auvtune.analysis.reproduce import write_report
    from auvtune.runs.folders import refuse_existing

    refuse_existing(out, force=force)  # before the work, not after it
    report = run_reproduce(_vehicle(vehicle))
    write_report(report, out, force=force)
    counts = report.to_dict()["verdicts"]
    _console().print(f"{len(report.claims)} claims in {report.elapsed_s:.0f} s: "
                     + ", ".join(f"{n} {v}" for v, n in counts.items() if n)
                     + f"; report in {out / 'report.md'}")


# typer re-exports click's BadParameter; its base is the UsageError that option parsing raises
# (click's own class or the copy newer typer releases vendor).
_USAGE_ERROR = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")


_INTERRUPTED = 130  # the shell's code for a process ended by SIGINT


def _error(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> None:
    """Console entry point: runs the app and turns known errors into one line and an exit code.

    Exit codes: 0 success, 1 an auvtune error (bad file, bad value, existing output),
    2 a command-line usage error, 130 interrupted.
    """
    # idle evaluator threads sleep instead of spinning between GA generations (CPU time)
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    try:
        command = typer.main.get_command(app)
        code = command.main(args=argv, prog_name="auvtune", standalone_mode=False)
    except _USAGE_ERROR as exc:
        message = exc.format_message().strip().replace("\n", " ")
        _error(f"{message} (see 'auvtune --help')")
        sys.exit(2)
    except (KeyboardInterrupt, typer.Abort):
        code = _INTERRUPTED
    except Interrupted as exc:
        _error(str(exc))
        sys.exit(_INTERRUPTED)
    except AuvtuneError as exc:
        _error(str(exc))
        sys.exit(1)
    if code == _INTERRUPTED:  # typer turns a KeyboardInterrupt into this code, silently
        _error("interrupted")
    sys.exit(code if isinstance(code, int) else 0)
