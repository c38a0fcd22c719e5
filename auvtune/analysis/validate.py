"""Compare a run's gain sets on the nonlinear 6-DOF model with the linear loop.

:mod:`auvtune.analysis.replay` runs the run's gain sets and scenarios on the nonlinear
model; this module measures both runs alike and names their disagreements.

A gain set and scenario *disagree* when the nonlinear ITAE differs from the linear one by
more than :data:`ITAE_THRESHOLD` (relative), or the outputs differ somewhere by more than
:data:`OUTPUT_THRESHOLD` of the response's scale (|reference|, or the linear response's
peak when the reference is zero). Causes found in the nonlinear run are named: divergence,
saturation, thrust clipped at the fin's limits (e.g. a demand for reverse thrust), the fin's
roll moment capped, large
angles (beyond :data:`LARGE_ANGLE_DEG`), and the model difference of the loop (quadratic
drag in surge unless the linear loop simulates it too; for roll and pitch the cause is not
isolated further).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from auvtune.analysis.replay import NonlinearResult, nonlinear_scenarios, simulate_nonlinear
from auvtune.errors import ResultsError
from auvtune.files import read_gains, read_json
from auvtune.loop.pid import PIDGains
from auvtune.model.caudal import inner_feedback
from auvtune.model.nonlinear import nonlinear_model
from auvtune.model.run_vehicle import load_vehicle_for
from auvtune.runs.config import merged, validated
from auvtune.runs.execute import is_complete
from auvtune.settings.records import read_run_record
from auvtune.sim.cost import integral_costs
from auvtune.sim.metrics import recovery_time, step_metrics
from auvtune.sim.nonlinear import controller_options
from auvtune.tuning.problem import make_evaluator, run_loop, run_model

__all__ = ["ITAE_THRESHOLD", "OUTPUT_THRESHOLD", "LARGE_ANGLE_DEG", "VALIDATE_COLUMNS",
           "Validation", "compare_loops", "replay_row", "validate_run", "write_validation"]

ITAE_THRESHOLD = 0.10
OUTPUT_THRESHOLD = 0.05
LARGE_ANGLE_DEG = 10.0

_METRICS = ("itae", "overshoot_pct", "settling_time_s", "recovery_time_s", "peak_control",
            "saturation_time_s")
VALIDATE_COLUMNS = [
    "loop", "source", "scenario", "kp", "ki", "kd",
    *[f"{kind}_{name}" for name in _METRICS for kind in ("linear", "nonlinear", "diff")],
    "max_output_diff", "thrust_clipped_s", "roll_moment_capped_s", "min_thrust_demand",
    "max_roll_deg", "max_pitch_deg", "nonlinear_diverged", "disagreement", "seed",
]
RESPONSE_COLUMNS = ["time_s", "source", "scenario", "reference", "output", "control",
                    "output_linear", "control_linear", "thrust", "phi", "theta"]

@dataclass
class Validation:
    """What ``auvtune validate`` writes: the comparison table and the response histories
    (``loop`` is ``joint`` for a joint run, whose ``output_units`` give each loop's)."""

    table: pd.DataFrame
    response: pd.DataFrame
    loop: str
    output_unit: str
    elapsed_s: float
    output_units: dict[str, str] | None = None  # a joint run's, per loop


def _recovery_time(time, output, reference, start) -> float:
    """Seconds after ``start`` until the output is back within the band for good, as the
    linear run measures it (:func:`auvtune.sim.metrics.recovery_time`); NaN without a step."""
    if start is None or reference == 0.0:
        return float("nan")
    return recovery_time(time, output, reference, start)


def _metrics(time, output, control, reference, limits, current_time) -> dict[str, float]:
    if np.any(~np.isfinite(output)):
        nan = float("nan")
        return {name: nan for name in _METRICS}
    step = step_metrics(time, output, control, reference, limits, current_time)
    return {
        "itae": float(integral_costs(reference - output, time)["itae"]),
        "overshoot_pct": step["overshoot_pct"],
        "settling_time_s": step["settling_time_s"],
        "recovery_time_s": _recovery_time(time, output, reference, current_time),
        "peak_control": step["peak_control"],
        "saturation_time_s": step["saturation_time_s"],
    }


def _disagreement(loop, linear, nonlinear, output_diff, scale, diverged, extra, model, dt,
                  drag_in_linear=False):
    """``"agree"``, or what differs by more than the thresholds and the causes found.

    ``diverged`` is ``(linear, nonlinear)``; ``drag_in_linear``: the linear loop simulated
    the quadratic surge drag too (``--surge-drag quadratic``), so it is no cause.
    """
    if all(diverged):
        return "agree: both diverged"
    if any(diverged):
        return f"disagree: the {'linear' if diverged[0] else 'nonlinear'} run diverged"
    reasons = []
    lin_itae, nl_itae = linear["itae"], nonlinear["itae"]
    relative = abs(nl_itae - lin_itae) / max(abs(lin_itae), 1e-12)
    if relative > ITAE_THRESHOLD:
        reasons.append(f"ITAE {100 * (nl_itae - lin_itae) / max(abs(lin_itae), 1e-12):+.0f} %")
    if output_diff > OUTPUT_THRESHOLD * scale:
        reasons.append(f"outputs differ by up to {100 * output_diff / scale:.0f} % of scale")
    if not reasons:
        return "agree"
    causes = []
    if abs(nonlinear["saturation_time_s"] - linear["saturation_time_s"]) > dt:
        causes.append(f"saturation {linear['saturation_time_s']:.3g} s linear, "
                      f"{nonlinear['saturation_time_s']:.3g} s nonlinear")
    low, high = model.fin_limits[:2]
    if extra["min_thrust_demand"] < low:
        causes.append(f"thrust demand down to {extra['min_thrust_demand']:.3g} N clipped at "
                      f"{low:g} N (the fin cannot reverse) for {extra['clipped_low_s']:.3g} s")
    if extra["clipped_high_s"] > 0:
        causes.append(f"thrust capped at {high:g} N for {extra['clipped_high_s']:.3g} s")
    if extra["moment_capped_s"] > 0:
        causes.append(f"fin roll moment capped at ±{model.fin_limits[3]:g} N*m for "
                      f"{extra['moment_capped_s']:.3g} s")
    if max(extra["max_roll_deg"], extra["max_pitch_deg"]) > LARGE_ANGLE_DEG:
        causes.append(f"large angles (roll {extra['max_roll_deg']:.3g} deg, pitch "
                      f"{extra['max_pitch_deg']:.3g} deg)")
    linear_part, quadratic = model.linear_damping[0, 0], model.quadratic_damping[0]
    if loop == "velocity" and quadratic != 0.0 and not drag_in_linear:
        speed = model.cruise_speed
        ratio = (linear_part + 2 * quadratic * speed) / (linear_part + quadratic * speed)
        causes.append(f"quadratic surge drag (its slope at cruise is {ratio:.3g} times the "
                      "linear secant)")
    elif loop == "velocity":
        causes.append("not isolated: the nonlinear model adds 6-DOF coupling and the fin's "
                      "thrust limits")
    else:
        causes.append("not isolated: the nonlinear model adds quadratic damping, "
                      "trigonometric restoring and 6-DOF coupling")
    return "disagree: " + "; ".join(reasons) + " — " + "; ".join(causes)


def validate_run(run_dir: Path, overrides: dict | None = None,
                 on_progress: Callable[[int, int, str], None] | None = None) -> Validation:
    """Replay every gain set of a finished run on the linear and the nonlinear loop.

    Parameters
    ----------
    run_dir : Path
        A folder written by a tuning command or ``simulate``, or by ``auvtune joint``
        (:func:`auvtune.analysis.validate_joint.validate_joint_run`: both loops closed).
    overrides : dict, optional
        Settings replacing the run's, as nested data (``{"scenario": {"current": "2"}}``;
        the keys of :class:`auvtune.settings.RunSettings`).
    on_progress : callable, optional
        ``on_progress(done, total, info)``: ``done`` of the run's ``total`` gain sets
        replayed on the nonlinear model (each on every scenario).

    Returns
    -------
    Validation
        ``table`` with :data:`VALIDATE_COLUMNS`, one row per gain set and scenario;
        ``response`` with the histories of both loops (``RESPONSE_COLUMNS``).

    Raises
    ------
    ResultsError
        If ``run_dir`` holds no finished run.
    ConfigError
        For bad overrides.
    """
    import time as clock

    started = clock.perf_counter()
    run_dir = Path(run_dir)
    if not is_complete(run_dir):
        raise ResultsError(f"{run_dir} holds no finished run (run.json is missing)")
    record = read_json(run_dir / "run.json", "run record")
    if isinstance(record, dict) and record.get("kind") == "joint":
        from auvtune.analysis.validate_joint import validate_joint_run

        return validate_joint_run(run_dir, overrides, on_progress)
    _, recorded = read_run_record(run_dir / "run.json")
    settings = validated(merged(recorded.dump(), overrides or {}))
    table = read_gains(run_dir / "gains.csv", settings.loop)
    sources = [str(s) for s in table["source"]]
    gain_sets = {s: PIDGains(*row) for s, row in
                 zip(sources, table[["kp", "ki", "kd"]].astype(float).to_numpy(), strict=True)}
    return compare_loops(settings, gain_sets, started=started, on_progress=on_progress)


def write_validation(result: Validation, folder: Path, *, force: bool = False,
                     inputs=()) -> None:
    """validate.csv, response_nonlinear.csv and validate.png (a joint run's
    validate_velocity.png and validate_roll.png) into a new folder, staged and moved into
    place whole (:func:`auvtune.runs.folders.run_folder`)."""
    from auvtune.plots import validation_png
    from auvtune.runs.folders import run_folder, write_csv

    with run_folder(folder, force=force, kind="validate", inputs=inputs) as staging:
        write_csv(staging / "validate.csv", result.table)
        write_csv(staging / "response_nonlinear.csv", result.response)
        if result.output_units is None:
            validation_png(result.response, staging / "validate.png",
                           f"{result.loop} loop: nonlinear (solid) and linear (dashed)",
                           f"output [{result.output_unit}]")
            return
        for loop, unit in result.output_units.items():  # a joint run: a figure per loop
            validation_png(result.response[result.response["loop"] == loop],
                           staging / f"validate_{loop}.png",
                           f"{loop} loop, both loops closed: nonlinear (solid) and linear "
                           "(dashed)", f"output [{unit}]")


def replay_row(loop, source: str, scenario: str, gains: PIDGains, time: np.ndarray,
               reference: float, linear: tuple, nonlinear: tuple, fin: tuple, model,
               current_time: float | None, seed: int) -> dict:
    """One row of the comparison (:data:`VALIDATE_COLUMNS`): a gain set on a scenario.

    ``loop`` is the :class:`~auvtune.loop.plants.LoopPlant`; ``linear`` and ``nonlinear``
    are ``(output, command, diverged)`` of each run, ``fin`` the nonlinear run's
    ``(thrust demand [N], roll-moment demand [N*m], roll [rad], pitch [rad])`` histories
    (NaN from divergence on), ``model`` the nonlinear model.
    """
    (y_lin, u_lin, linear_diverged), (y_nl, u_nl, diverged) = linear, nonlinear
    demand, moment_demand, roll, pitch = fin
    dt = float(time[1] - time[0])
    limits = (loop.u_min, loop.u_max)  # a loop's rows are on its own scenarios: its range
    lin = _metrics(time, y_lin, u_lin, reference, limits, current_time)
    nl = _metrics(time, y_nl, u_nl, reference, limits, current_time)
    low, high = model.fin_limits[:2]
    finite = np.isfinite(demand)
    moment = np.abs(moment_demand[finite])
    extra = {
        "min_thrust_demand": float(np.min(demand[finite])) if finite.any() else math.nan,
        "clipped_low_s": float(np.count_nonzero(demand[finite] < low) * dt),
        "clipped_high_s": float(np.count_nonzero(demand[finite] > high) * dt),
        "moment_capped_s": float(np.count_nonzero(moment > model.fin_limits[3]) * dt),
        "max_roll_deg": float(np.degrees(np.nanmax(np.abs(roll)))),
        "max_pitch_deg": float(np.degrees(np.nanmax(np.abs(pitch)))),
    }
    scale = abs(reference) if reference != 0.0 else float(np.nanmax(np.abs(y_lin)))
    scale = scale if scale > 0 else 1.0
    output_diff = (float(np.max(np.abs(y_nl - y_lin)))
                   if not (diverged or linear_diverged) else math.nan)
    row = {"loop": loop.name, "source": source, "scenario": scenario, "kp": gains.kp,
           "ki": gains.ki, "kd": gains.kd}
    for metric in _METRICS:
        row[f"linear_{metric}"] = lin[metric]
        row[f"nonlinear_{metric}"] = nl[metric]
        row[f"diff_{metric}"] = nl[metric] - lin[metric]
    row.update({
        "max_output_diff": output_diff,
        "thrust_clipped_s": extra["clipped_low_s"] + extra["clipped_high_s"],
        "roll_moment_capped_s": extra["moment_capped_s"],
        "min_thrust_demand": extra["min_thrust_demand"],
        "max_roll_deg": extra["max_roll_deg"], "max_pitch_deg": extra["max_pitch_deg"],
        "nonlinear_diverged": diverged,
        "disagreement": _disagreement(loop.name, lin, nl, output_diff, scale,
                                      (linear_diverged, diverged), extra, model, dt,
                                      loop.surge_drag is not None),
        "seed": seed,
    })
    return row


def compare_loops(settings, gain_sets: dict[str, PIDGains], *, vehicle=None,
                  started: float | None = None, on_progress=None) -> Validation:
    """:func:`validate_run` on settings and gain sets in memory (``vehicle``: the settings'
    by default; ``started``: the ``perf_counter`` time ``elapsed_s`` counts from;
    ``on_progress`` as :func:`validate_run`'s)."""
    import time as clock

    started = clock.perf_counter() if started is None else started
    sources = list(gain_sets)
    vehicle = load_vehicle_for(settings) if vehicle is None else vehicle
    placement = inner_feedback(vehicle, settings.inner_loop)  # the run's inner loop
    loop = run_loop(vehicle, settings, placement)
    model = nonlinear_model(vehicle, placement)
    force_per_disturbance = -vehicle.hull.X_u if loop.name == "velocity" else 1.0
    scenarios = nonlinear_scenarios(loop, settings, vehicle.environment.cruise_speed,
                                    force_per_disturbance,
                                    settings.noise_std(vehicle.sensors.of_loop(loop.name)))
    linear = scenarios.linear
    matrix = np.array([gain_sets[s].as_array() for s in sources])
    linear_run, _ = make_evaluator(run_model(loop, settings), linear, settings)(
        matrix, record=True)
    replays = []
    for i, source in enumerate(sources):  # one gain set at a time, to report progress
        if on_progress is not None:
            on_progress(i, len(sources), f"replaying {source}")
        replays.append(simulate_nonlinear(model, loop.name, matrix[i:i + 1], scenarios,
                                          **controller_options(settings, loop)))
    nonlinear = NonlinearResult(*(np.concatenate([getattr(r, f.name) for r in replays])
                                  for f in fields(NonlinearResult)))
    if on_progress is not None:
        on_progress(len(sources), len(sources), f"{len(sources)} gain sets")
    time = linear.time
    rows, frames = [], []
    low, high = model.fin_limits[:2]
    for i, source in enumerate(sources):
        for s, name in enumerate(linear.names):
            demand = nonlinear.thrust_demand[i, s]
            rows.append(replay_row(
                loop, source, name, gain_sets[source], time, float(linear.reference[s, 0]),
                (linear_run.outputs[i, s], linear_run.controls[i, s],
                 bool(linear_run.diverged[i, s])),
                (nonlinear.outputs[i, s], nonlinear.controls[i, s],
                 bool(nonlinear.diverged[i, s])),
                (demand, nonlinear.roll_moment_demand[i, s], nonlinear.roll[i, s],
                 nonlinear.pitch[i, s]), model, scenarios.current_time, settings.seed))
            frames.append(pd.DataFrame({
                "time_s": time, "source": source, "scenario": name,
                "reference": linear.reference[s], "output": nonlinear.outputs[i, s],
                "control": nonlinear.controls[i, s],
                "output_linear": linear_run.outputs[i, s],
                "control_linear": linear_run.controls[i, s],
                "thrust": np.clip(demand, low, high), "phi": nonlinear.roll[i, s],
                "theta": nonlinear.pitch[i, s]}))
    return Validation(table=pd.DataFrame(rows, columns=VALIDATE_COLUMNS),
                      response=pd.concat(frames, ignore_index=True)[RESPONSE_COLUMNS],
                      loop=loop.name, output_unit=loop.units[loop.output],
                      elapsed_s=clock.perf_counter() - started)
