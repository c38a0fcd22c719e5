"""``auvtune analyze``, ``model`` and ``stress``: the vehicle's model, its stability and its
structural limits."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from auvtune.cli import options as o
from auvtune.cli.show import console_for, fmt, vehicle_from
from auvtune.settings.options import AnalysisSettings, ModelSettings, StressSettings

__all__ = ["analyze", "model", "stress"]

_ANALYSIS = AnalysisSettings.model_fields
_STRESS = StressSettings.model_fields
_MODEL = ModelSettings.model_fields


def analyze(
    vehicle: o.Vehicle = None,
    poles: o.schema_option(_ANALYSIS["poles"]) = None,
    json_out: o.Json = False,
    plots: Annotated[
        Path | None, typer.Option(help="Write Bode plots (PNG) into this new folder.")
    ] = None,
    force: o.Force = False,
    inner: o.schema_option(_ANALYSIS["inner"]) = None,
) -> None:
    """Stability analysis of every subsystem and the coupled system.

    Poles, controllability rank, margins per channel, the caudal fin's transfer matrix and
    pole placement, the Lyapunov certificate and the Theodorsen approximation error
    (paper Sec. 4)."""
    chosen = AnalysisSettings.checked(poles=poles, inner=inner)  # before numpy is loaded
    from auvtune.analysis.stability import analyze as run_analysis
    from auvtune.analysis.stability import write_bode_plots

    model_ = vehicle_from(vehicle)
    report = run_analysis(model_, chosen.poles, chosen.inner)
    if plots is not None:
        write_bode_plots(model_, report, plots, force=force,
                         inputs=[("vehicle file", vehicle)])
    if json_out:
        print(json.dumps(report.to_dict(), indent=2))
        return
    _print_analysis(report)
    if plots is not None:
        console_for().print(f"Bode plots written to {plots}")


def _print_analysis(report) -> None:
    from auvtune.model.coupled import MAIN_CHANNELS

    console = console_for()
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
    console.print("Poles [1/s]", style="bold")
    for name, rep in report.systems.items():
        console.print(f"  {name}: " + ", ".join(fmt(p, 4) for p in rep.poles))

    pp = report.pole_placement
    console.print(f"\nCaudal fin inner loop: {pp.method} (Sec. 4.2.1)", style="bold")
    console.print("target poles:      " + ", ".join(fmt(complex(p), 4) for p in pp.target_poles))
    placed = sorted((complex(p) for p in pp.closed_loop_poles), key=lambda p: (p.real, p.imag))
    console.print("closed-loop poles: " + ", ".join(fmt(p, 4) for p in placed))
    console.print("gain K (rows F_a, tau_a):")
    for row in pp.gain:
        console.print("  [" + ", ".join(f"{v:.4g}" for v in row) + "]")

    console.print("\nCaudal fin transfer matrix G(s) (Eq. 48)", style="bold")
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
            margins.add_row(name, f"{m.input} → {m.output}", fmt(m.gain_margin_db),
                            fmt(m.phase_margin_deg), fmt(m.phase_crossover_rad_s),
                            fmt(m.gain_crossover_rad_s))
    console.print(margins)

    _print_paper_loops(report.paper_loops, console)

    console.print("\nLyapunov certificate (Eqs. 55-56, Q = I)", style="bold")
    for name in ("coupled", "coupled_stabilised"):
        lyap = report.systems[name].lyapunov
        detail = f"min eig(P) = {lyap.p_min_eigenvalue:.4g}; " if lyap.hurwitz else ""
        console.print(f"  {name}: {detail}{lyap.note}")
    console.print("\nMunk moment and added-mass cross terms, fins' lift (hull.munk = "
                  f"{str(report.munk['vehicle_file']).lower()}, hull.fin_lift = "
                  f"{str(report.munk['vehicle_file_fin_lift']).lower()} in the vehicle "
                  "file)", style="bold")
    for label, text in (("without", "without Munk"), ("with", "with Munk"),
                        ("with_fin_lift", "with Munk + fin lift")):
        for name, entry in report.munk[label].items():
            poles = ", ".join(fmt(complex(re, im), 4) for re, im in entry["poles"])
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
                        f"N = {first.filter_bandwidth:g} rad/s, {first.discretisation}, "
                        "no saturation)")
    for column in ("loop", "gains", "Kp, Ki, Kd", "stable", "max |z|", "Ms", "Mt", "GM [dB]",
                   "PM [deg]", "delay margin [s]", "w_gc [rad/s]", "bandwidth [rad/s]"):
        table.add_column(column, justify="right")
    for entry in entries:
        m = entry.margins
        table.add_row(entry.loop, entry.equation, ", ".join(f"{g:.4g}" for g in entry.gains),
                      "yes" if m.closed_loop_stable else "no",
                      *(fmt(v) for v in (m.spectral_radius, m.ms, m.mt, m.gain_margin_db,
                                          m.phase_margin_deg, m.delay_margin_s,
                                          m.crossover_rad_s, m.bandwidth_rad_s)))
    console.print(table)


def model(
    out: Annotated[Path, typer.Option(help="New folder for the matrices (CSV).")],
    vehicle: o.Vehicle = None,
    dt: o.schema_option(_MODEL["dt"]) = None,
    inner: o.schema_option(_MODEL["inner"]) = None,
    force: o.Force = False,
) -> None:
    """Write A, B, C, D of every subsystem and the coupled system to CSV.

    Rows and columns carry the signal names. Also each loop plant exactly as its PID closes
    it (with the caudal inner loop): LOOP_plant (continuous) and LOOP_plant_discrete (the
    simulator's zero-order hold at --dt)."""
    chosen = o.chosen(ModelSettings, dt=dt, inner=inner)
    from auvtune.analysis.stability import write_matrices

    systems = write_matrices(vehicle_from(vehicle), out, force=force,
                             inputs=[("vehicle file", vehicle)], dt=chosen.dt,
                             inner=chosen.inner)
    console_for().print(f"wrote {4 * len(systems)} matrices of {len(systems)} systems to {out}")


def stress(
    depth: o.schema_option(_STRESS["depth"]) = None,
    speed: o.schema_option(_STRESS["speed"]) = None,
    material: o.schema_option(_STRESS["material"]) = None,
    current: o.schema_option(_STRESS["current"]) = None,
    vehicle: o.Vehicle = None,
    json_out: o.Json = False,
) -> None:
    """Stress and failure modes of hull and fins at a depth and speed.

    Static and dynamic pressure, per-part stress and the paper's total (Sec. 5); hoop
    yield, buckling (Windenburg-Trilling) and fin bending with their safety factors, the
    governing mode and the hull's collapse depth."""
    chosen = o.chosen(StressSettings, depth=depth, speed=speed, current=current,
                      material=material)
    from auvtune.analysis.stress import PAPER_STRESS_MPA, assess_stress, stress_data

    report = assess_stress(vehicle_from(vehicle), depth=chosen.depth, speed=chosen.speed,
                           current=chosen.current, material=chosen.material)
    if json_out:
        print(json.dumps(stress_data(report), indent=2))
        return
    console = console_for()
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
