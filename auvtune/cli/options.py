"""The command line's options as shared ``Annotated`` aliases.

A run's options take their help text and default from the settings schema
(:mod:`auvtune.settings.schema`), so neither is written twice; the others (output folder,
threads, ``--json``) are the command line's own.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace
from typing import Annotated, Any

import typer

from auvtune import limits
from auvtune.settings.options import command_line_fields, field_info

__all__ = ["DEFAULTS", "default", "run_option"]


def _info(name: str):
    path, _ = command_line_fields()[name]
    return field_info(path)


def run_option(name: str, kind: Any, flag: str | None = None) -> Any:
    """``Annotated[kind, typer.Option]`` for the run option ``name`` (its help from the
    schema)."""
    flag = flag or "--" + name.replace("_", "-")
    return Annotated[kind, typer.Option(flag, help=_info(name).description)]


def default(name: str) -> Any:
    """The schema's default of the run option ``name`` (``False`` for a ``--no-`` flag)."""
    _, inverted = command_line_fields()[name]
    value = _info(name).get_default(call_default_factory=True)
    return (not value) if inverted else value


# --------------------------------------------------------------------------- a run's options

DEFAULTS = SimpleNamespace(**{name: default(name) for name in command_line_fields()})

Current = run_option("current", str | None)
CurrentLevels = run_option("current_levels", int)
CurrentTime = run_option("current_time", float)
Combine = run_option("combine", str)
Wave = run_option("wave", bool)
Omega0 = run_option("omega0", float)
WaveIntensity = run_option("wave_intensity", float)
WaveDamping = run_option("wave_damping", float)
WaveHeight = run_option("wave_height", float)
WaveForm = run_option("wave_form", str)
Hs = run_option("hs", float)
Tp = run_option("tp", float)
Spectrum = run_option("spectrum", str)
Gamma = run_option("gamma", float)
Depth = run_option("depth", float)
WaveRealisations = run_option("wave_realisations", int)
Reference = run_option("reference", float | None)
Seed = run_option("seed", int)
Population = run_option("population", int)
Generations = run_option("generations", int)
Bounds = run_option("bounds", str | None)
Cost = run_option("cost", str)
EffortWeight = run_option("effort_weight", float)
Horizon = run_option("horizon", float)
Dt = run_option("dt", float)
Filter = run_option("filter", float)
NoSaturation = run_option("no_saturation", bool)
Inner = run_option("inner", str | None)
Plant = run_option("plant", str)
MaxMs = run_option("max_ms", float)
MaxMsRoll = run_option("max_ms_roll", float)
MinGm = run_option("min_gm", float | None)
MinPm = run_option("min_pm", float | None)
MaxMt = run_option("max_mt", float | None)
MaxRecovery = run_option("max_recovery", float | None)
NoConstraints = run_option("no_constraints", bool)
SensorNoise = run_option("sensor_noise", float | None)
Idealised = run_option("idealised", bool)
Latency = run_option("latency", int)
Antiwindup = run_option("antiwindup", str)
TrackingTime = run_option("tracking_time", float)
Discretisation = run_option("discretisation", str)
MinDelayMargin = run_option("min_delay_margin", float)
MaxNoiseRms = run_option("max_noise_rms", float)
Derivative = run_option("derivative", str)
SetpointWeight = run_option("setpoint_weight", float)
Objectives = run_option("objectives", str | None)
Pick = run_option("pick", str)
RobustSamples = run_option("robust_samples", int)
Spread = run_option("spread", str)
RobustCombine = run_option("robust_combine", str)
Gains = run_option("gains", list[str] | None)
Vehicle = run_option("vehicle", Path | None)
Checks = run_option("checks", str)
CheckMs = run_option("check_ms", float)
CheckMt = run_option("check_mt", float)
CheckGm = run_option("check_gm", float)
CheckPm = run_option("check_pm", float)
CheckDelay = run_option("check_delay", float)
CheckNoise = run_option("check_noise", float)
CheckSaturation = run_option("check_saturation", float)
CheckSamples = run_option("check_samples", int)
CheckSamplesFull = run_option("check_samples_full", int)
CheckSpread = run_option("check_spread", str)
CheckStable = run_option("check_stable", float)
CheckRobustMs = run_option("check_robust_ms", float)
CheckNonlinear = run_option("check_nonlinear", float)
CheckRecovery = run_option("check_recovery", float)
CheckPhysical = run_option("check_physical", float)

# --------------------------------------------------------------------------- the others

Config = Annotated[Path | None, typer.Option(
    help=f"Run config TOML (at most {limits.MAX_TEXT_FILE_BYTES >> 20} MiB); options given "
         "here override it.")]
Resume = Annotated[Path | None, typer.Option(
    help="Continue the interrupted run in this folder from its checkpoint.")]
RunOut = Annotated[Path | None, typer.Option(
    "--out", help="New run folder (default: results/LOOP-TIME-seedN).")]
NoPlots = Annotated[bool, typer.Option("--no-plots", help="Skip PNG plots.")]
Json = Annotated[bool, typer.Option("--json", help="Print a machine-readable JSON report.")]
Force = Annotated[bool, typer.Option(
    "--force", help="Replace an existing output folder (only one that auvtune wrote).")]
Threads = Annotated[int | None, typer.Option(
    help="Cores for the evaluator (default: all, or NUMBA_NUM_THREADS); results do not "
         "depend on it.")]
Wide = Annotated[bool, typer.Option(
    "--wide", help="Print every column of the result table (default: the key ones, which fit "
                   "100 columns).")]
RunDir = Annotated[Path, typer.Argument(metavar="RUNDIR", help="A finished run folder.")]
FromRun = Annotated[Path | None, typer.Option(
    "--from", help="simulate: a finished run whose settings and gain sets to evaluate again "
                   "(the options given here replace its settings; its gains are user, "
                   "user1, ...).")]
Source = Annotated[str | None, typer.Option(
    help="With --from: only this gain set of the run (ga, baseline, paper, ...).")]
