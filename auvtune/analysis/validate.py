"""Replay a run's gain sets on the nonlinear 6-DOF model and compare with the linear loop.

The nonlinear loop is the linear evaluation's in every respect but the plant: the same
sample time ``dt``, the same sampled PID (forward-rectangle integrator, exactly discretised
derivative filter on the error or the measurement, the setpoint weight of the proportional
term, saturation at the loop's limit with clamping anti-windup on the measured error), the
same sensor-noise record on the measured output, the command held over each sample,
the caudal fin closed by the same pole-placement loop, and the same
scenarios (reference, current steps, seeded waves). Between samples the plant is integrated
by fixed-step RK4 with ``substeps`` steps per sample, chosen so that ``h |lambda| <= 0.5``
for the fastest fin pole; every gain set and scenario runs in one compiled (numba) kernel.

Loops on the nonlinear model
----------------------------
velocity : PID -> ``F_a_cmd``, output ``u``; starts at rest as the linear loop does.
roll : PID -> ``tau_a_cmd``, output ``phi``; pitch : PID -> ``tau_M``, output ``theta``.
    Both start at the cruise trim with ``F_a_cmd`` held at its trim value.

Disturbances: the current is a NED velocity along north (the vehicle's initial heading),
entering through ``nu_r = nu - R^T v_c``; waves are a body force (surge, velocity loop) or
moment (roll, pitch) of ``wave gain * filter output``, the linear loop's signals.

A gain set and scenario *disagree* when the nonlinear ITAE differs from the linear one by
more than :data:`ITAE_THRESHOLD` (relative), or the outputs differ somewhere by more than
:data:`OUTPUT_THRESHOLD` of the response's scale (|reference|, or the linear response's
peak when the reference is zero). Causes found in the nonlinear run are named: divergence,
saturation, thrust clipped at the fin's limits (e.g. a demand for reverse thrust), the fin's
roll moment capped, large
angles (beyond :data:`LARGE_ANGLE_DEG`), and the model difference of the loop (quadratic
drag in surge; for roll and pitch the cause is not isolated further).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from numba import njit

from auvtune.errors import ConfigError, ModelError, ResultsError
from auvtune.files import read_gains
from auvtune.loop.discrete import discretise
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LoopPlant, build_loop
from auvtune.model.caudal import inner_feedback
from auvtune.model.nonlinear import (
    INPUTS,
    STATES,
    NonlinearModel,
    _rhs,
    nonlinear_model,
    trim,
)
from auvtune.runs.config import merged, validated
from auvtune.runs.execute import is_complete, load_vehicle_for
from auvtune.settings import RunSettings
from auvtune.settings.records import read_run_record
from auvtune.sim.cost import integral_costs
from auvtune.sim.disturbances import current_step, wave_realisation
from auvtune.sim.metrics import recovery_time, step_metrics
from auvtune.sim.scenarios import build_scenarios, wave_disturbance_gain
from auvtune.sim.simulate import Scenarios
from auvtune.tuning.tune import make_evaluator

__all__ = ["ITAE_THRESHOLD", "OUTPUT_THRESHOLD", "LARGE_ANGLE_DEG", "VALIDATE_COLUMNS",
           "NonlinearScenarios", "NonlinearResult", "Validation", "nonlinear_scenarios",
           "simulate_nonlinear", "validate_run"]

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

# loop -> (index of the commanded input, index of the output state, wave force component)
_LOOP_SIGNALS = {
    "velocity": (INPUTS.index("F_a_cmd"), STATES.index("u"), 0),
    "roll": (INPUTS.index("tau_a_cmd"), STATES.index("phi"), 3),
    "pitch": (INPUTS.index("tau_M"), STATES.index("theta"), 4),
}


@dataclass(frozen=True)
class NonlinearScenarios:
    """The linear scenarios with their disturbance split into its physical parts.

    Attributes
    ----------
    linear : Scenarios
    current : (S, T) ndarray
        Current speed along north [m/s].
    wave : (S, T) ndarray
        Wave force [N] (velocity loop) or moment [N*m] (roll, pitch).
    current_time : float or None
        Time of the current step [s], if there is one.
    """

    linear: Scenarios
    current: np.ndarray
    wave: np.ndarray
    current_time: float | None


@dataclass(frozen=True)
class NonlinearResult:
    """Histories ``(P, S, T)`` of the nonlinear loop: output, command, the fin's thrust [N]
    and roll-moment [N*m] demands (before clipping), roll and pitch [rad]; ``diverged``
    ``(P, S)``."""

    outputs: np.ndarray
    controls: np.ndarray
    thrust_demand: np.ndarray
    roll_moment_demand: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    diverged: np.ndarray


def nonlinear_scenarios(loop: LoopPlant, settings: RunSettings, cruise_speed: float,
                        force_per_disturbance: float) -> NonlinearScenarios:
    """The run's scenarios (same seed, same order) with current and waves kept apart.

    ``force_per_disturbance`` turns the linear loop's wave disturbance into the nonlinear
    model's force or moment: ``-X_u`` [N*s/m] for the velocity loop, whose waves enter as an
    equivalent current, 1 for roll and pitch, whose disturbance is a moment.

    Raises
    ------
    ConfigError
        As :func:`auvtune.sim.scenarios.build_scenarios`.
    ModelError
        If current and waves do not add up to the linear scenarios' disturbance.
    """
    spec = settings.scenario
    linear = build_scenarios(loop, spec, cruise_speed, np.random.default_rng(settings.seed))
    time = linear.time
    rng = np.random.default_rng(settings.seed)  # build_scenarios draws only the waves
    currents = [current_step(time, speed, spec.current_time) for speed in spec.currents]
    waves = ([wave_realisation(spec.wave, time, rng) for _ in range(spec.wave_realisations)]
             if spec.wave is not None else [])
    zero = np.zeros(time.size)
    if currents and waves:
        pairs = [(c, w) for c in currents for w in waves]
    else:
        pairs = [(c, zero) for c in currents] or [(zero, w) for w in waves] or [(zero, zero)]
    current = np.vstack([c for c, _ in pairs])
    wave = np.vstack([w for _, w in pairs])
    gain = wave_disturbance_gain(loop, spec.wave) if spec.wave is not None else 0.0
    rebuilt = current + gain * wave
    if not np.allclose(rebuilt, linear.disturbance, rtol=0, atol=1e-12):
        raise ModelError("cannot split the run's disturbance into current and waves: "
                         "the scenarios module builds them differently from this one")
    return NonlinearScenarios(linear=linear, current=current,
                              wave=force_per_disturbance * gain * wave,
                              current_time=spec.current_time if spec.currents else None)


@njit(cache=True)
def _closed_loop(x0, held, command_index, output_index, wave_index, bias, operating, kp, ki,
                 kdn, decay, dt, substeps, limit, saturate, setpoint_weight, on_measurement,
                 noise, noisy, reference, current, wave, n_scen, bound, minv,
                 m_rb, m_a, munk, entries, d_lin, d_quad, r_g, r_b, weight, buoyancy,
                 fin_a, fin_b, fin_c, limits, outputs, controls, thrust, moment, roll, pitch,
                 diverged):  # pragma: no cover - compiled by numba
    """Sampled PID on the nonlinear plant, RK4 between samples; row = cand * n_scen + s.

    The controller is the linear kernel's (:func:`auvtune.sim.simulate._step_block`), step for
    step, on deviations from ``operating``: it sees y_m = y + noise, proportional on
    b r - y_m, integral on r - y_m (clamped when saturated with r - y_m pushing further
    out), derivative on r - y_m or -y_m; divergence is judged on the true error r - y.
    """
    rows = kp.size
    n = x0.size
    steps = reference.shape[1]
    h = dt / substeps
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    stage = np.empty(n)
    inputs = np.empty(held.size)
    vc = np.zeros(3)
    ext = np.zeros(6)
    for row in range(rows):
        s = row % n_scen
        x = x0.copy()
        integral = 0.0
        filt = 0.0
        for k in range(steps):
            y = x[output_index]
            e = reference[s, k] - y
            if not (abs(e) <= bound):  # also catches NaN and inf
                diverged[row] = True
                for j in range(k, steps):
                    outputs[row, j] = np.nan
                    controls[row, j] = np.nan
                    thrust[row, j] = np.nan
                    moment[row, j] = np.nan
                    roll[row, j] = np.nan
                    pitch[row, j] = np.nan
                break
            r = reference[s, k] - operating
            y_m = y - operating + noise[s, k] if noisy else y - operating
            e_m = r - y_m  # the error the controller sees (e itself without noise)
            e_d = -y_m if on_measurement else e_m
            u = bias + (kp[row] * (setpoint_weight * r - y_m) + ki[row] * integral
                        + kdn[row] * (e_d - filt))
            if saturate:
                u_sat = min(max(u, -limit), limit)
                if u_sat == u or e_m * u < 0.0:
                    integral += e_m * dt
                u = u_sat
            else:
                integral += e_m * dt
            filt = decay * filt + (1.0 - decay) * e_d
            for i in range(held.size):
                inputs[i] = held[i]
            inputs[command_index] = u
            vc[0] = current[s, k]
            ext[wave_index] = wave[s, k]
            demand = 0.0
            roll_demand = 0.0
            for j in range(7):
                demand += fin_c[0, j] * x[12 + j]
                roll_demand += fin_c[1, j] * x[12 + j]
            outputs[row, k] = y
            controls[row, k] = u
            thrust[row, k] = demand
            moment[row, k] = roll_demand
            roll[row, k] = x[9]
            pitch[row, k] = x[10]
            for _ in range(substeps):
                _rhs(x, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad, r_g,
                     r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, k1)
                for i in range(n):
                    stage[i] = x[i] + 0.5 * h * k1[i]
                _rhs(stage, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad,
                     r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, k2)
                for i in range(n):
                    stage[i] = x[i] + 0.5 * h * k2[i]
                _rhs(stage, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad,
                     r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, k3)
                for i in range(n):
                    stage[i] = x[i] + h * k3[i]
                _rhs(stage, inputs, vc, ext, minv, m_rb, m_a, munk, entries, d_lin, d_quad,
                     r_g, r_b, weight, buoyancy, fin_a, fin_b, fin_c, limits, k4)
                for i in range(n):
                    x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


def substeps_for(model: NonlinearModel, dt: float) -> int:
    """RK4 steps per sample so that ``h |lambda| <= 0.5`` for the fin's fastest pole."""
    fastest = float(np.max(np.abs(np.linalg.eigvals(model.fin_a))))
    return max(1, math.ceil(dt * fastest / 0.5))


def simulate_nonlinear(
    model: NonlinearModel,
    loop: str,
    gains: np.ndarray,
    scenarios: NonlinearScenarios,
    *,
    filter_bandwidth: float,
    limit: float,
    saturate: bool = True,
    initial: tuple[np.ndarray, np.ndarray] | None = None,
    bias: float = 0.0,
    operating: float = 0.0,
    substeps: int | None = None,
    setpoint_weight: float = 1.0,
    derivative: str = "error",
) -> NonlinearResult:
    """Simulate ``P`` gain sets on ``S`` scenarios on the nonlinear model.

    Parameters
    ----------
    model : NonlinearModel
    loop : str
        velocity, roll or pitch.
    gains : (P, 3) ndarray
        Rows ``[kp, ki, kd]``.
    scenarios : NonlinearScenarios
    filter_bandwidth : float
        Derivative filter N [rad/s].
    limit : float
        Actuator limit of the loop's command (+-) [N or N*m].
    saturate : bool
        Clip the command with clamping anti-windup, as the linear evaluation.
    initial : (state, inputs), optional
        Initial state (19,) and the inputs held on the other channels (6,); by default
        rest for the velocity loop and the cruise trim for roll and pitch.
    bias : float
        Command added to the PID's output [N or N*m] (the trim command when starting at
        trim with a PID at rest).
    operating : float
        Output at the linear loop's operating point [m/s or rad]: the PID acts on the
        deviations of reference and measured output from it, as the linear loop does.
    substeps : int, optional
        RK4 steps per sample (:func:`substeps_for` by default).
    setpoint_weight : float
        b of the proportional term Kp (b r - y_m), as :func:`auvtune.sim.simulate.simulate_batch`.
    derivative : {"error", "measurement"}
        What the derivative term differentiates, as :func:`auvtune.sim.simulate.simulate_batch`.
        The sensor noise is ``scenarios.linear.noise`` (none if ``None``), the linear
        evaluation's record.

    Raises
    ------
    ConfigError
        For an unknown loop.
    """
    if loop not in _LOOP_SIGNALS:
        raise ConfigError(f"unknown loop {loop!r}: expected one of {', '.join(_LOOP_SIGNALS)}")
    command, output, wave_index = _LOOP_SIGNALS[loop]
    if initial is None:
        initial = ((np.zeros(len(STATES)), np.zeros(len(INPUTS))) if loop == "velocity"
                   else trim(model))
    x0, held = (np.array(v, dtype=float) for v in initial)
    linear = scenarios.linear
    dt = float(linear.time[1] - linear.time[0])
    substeps = substeps_for(model, dt) if substeps is None else int(substeps)
    gains = np.atleast_2d(np.asarray(gains, dtype=float))
    n_cand, n_scen = gains.shape[0], linear.reference.shape[0]
    steps = linear.time.size
    rows = n_cand * n_scen
    histories = [np.empty((rows, steps)) for _ in range(6)]
    diverged = np.zeros(rows, dtype=np.bool_)
    noisy = linear.noise is not None
    noise = np.ascontiguousarray(linear.noise) if noisy else np.zeros((1, 1))
    _closed_loop(
        x0, held, command, output, wave_index, float(bias), float(operating),
        np.repeat(gains[:, 0], n_scen), np.repeat(gains[:, 1], n_scen),
        np.repeat(gains[:, 2] * filter_bandwidth, n_scen), math.exp(-filter_bandwidth * dt),
        dt, substeps, float(limit), saturate, float(setpoint_weight),
        derivative == "measurement", noise, noisy, np.ascontiguousarray(linear.reference),
        np.ascontiguousarray(scenarios.current),
        np.ascontiguousarray(scenarios.wave), n_scen, linear.error_bound, *model.arrays(),
        *histories, diverged)
    shape = (n_cand, n_scen, steps)
    outputs, controls, thrust, moment, roll, pitch = (a.reshape(shape) for a in histories)
    return NonlinearResult(outputs=outputs, controls=controls, thrust_demand=thrust,
                           roll_moment_demand=moment, roll=roll, pitch=pitch,
                           diverged=diverged.reshape(n_cand, n_scen))


@dataclass
class Validation:
    """What ``auvtune validate`` writes: the comparison table and the response histories."""

    table: pd.DataFrame
    response: pd.DataFrame
    loop: str
    output_unit: str
    elapsed_s: float


def _recovery_time(time, output, reference, start) -> float:
    """Seconds after ``start`` until the output is back within the band for good, as the
    linear run measures it (:func:`auvtune.sim.metrics.recovery_time`); NaN without a step."""
    if start is None or reference == 0.0:
        return float("nan")
    return recovery_time(time, output, reference, start)


def _metrics(time, output, control, reference, limit, current_time) -> dict[str, float]:
    if np.any(~np.isfinite(output)):
        nan = float("nan")
        return {name: nan for name in _METRICS}
    step = step_metrics(time, output, control, reference, limit, current_time)
    return {
        "itae": float(integral_costs(reference - output, time)["itae"]),
        "overshoot_pct": step["overshoot_pct"],
        "settling_time_s": step["settling_time_s"],
        "recovery_time_s": _recovery_time(time, output, reference, current_time),
        "peak_control": step["peak_control"],
        "saturation_time_s": step["saturation_time_s"],
    }


def _disagreement(loop, linear, nonlinear, output_diff, scale, diverged, extra, model, dt):
    """``"agree"``, or what differs by more than the thresholds and the causes found.

    ``diverged`` is ``(linear, nonlinear)``.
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
    if loop == "velocity" and quadratic != 0.0:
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


def validate_run(run_dir: Path, overrides: dict | None = None) -> Validation:
    """Replay every gain set of a finished run on the linear and the nonlinear loop.

    Parameters
    ----------
    run_dir : Path
        A folder written by a tuning command or ``simulate``.
    overrides : dict, optional
        Settings replacing the run's, as nested data (``{"scenario": {"current": "2"}}``;
        the keys of :class:`auvtune.settings.RunSettings`).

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
    _, recorded = read_run_record(run_dir / "run.json")
    settings = validated(merged(recorded.dump(), overrides or {}))
    table = read_gains(run_dir / "gains.csv")
    sources = [str(s) for s in table["source"]]
    gain_sets = {s: PIDGains(*row) for s, row in
                 zip(sources, table[["kp", "ki", "kd"]].astype(float).to_numpy(), strict=True)}
    vehicle = load_vehicle_for(settings)
    placement = inner_feedback(vehicle, settings.inner)  # the run's inner loop
    loop = build_loop(vehicle, settings.loop, placement)
    model = nonlinear_model(vehicle, placement)
    force_per_disturbance = -vehicle.hull.X_u if loop.name == "velocity" else 1.0
    scenarios = nonlinear_scenarios(loop, settings, vehicle.environment.cruise_speed,
                                    force_per_disturbance)
    linear = scenarios.linear
    matrix = np.array([gain_sets[s].as_array() for s in sources])
    dt = settings.scenario.dt
    linear_run, _ = make_evaluator(discretise(loop, dt), linear, settings)(matrix, record=True)
    nonlinear = simulate_nonlinear(model, loop.name, matrix, scenarios,
                                   filter_bandwidth=settings.filter_bandwidth, limit=loop.limit,
                                   saturate=settings.saturate,
                                   setpoint_weight=settings.setpoint_weight,
                                   derivative=settings.derivative)
    time = linear.time
    rows, frames = [], []
    low, high = model.fin_limits[:2]
    for i, source in enumerate(sources):
        gains = gain_sets[source]
        for s, name in enumerate(linear.names):
            reference = float(linear.reference[s, 0])
            y_lin, u_lin = linear_run.outputs[i, s], linear_run.controls[i, s]
            y_nl, u_nl = nonlinear.outputs[i, s], nonlinear.controls[i, s]
            lin = _metrics(time, y_lin, u_lin, reference, loop.limit, scenarios.current_time)
            nl = _metrics(time, y_nl, u_nl, reference, loop.limit, scenarios.current_time)
            diverged = bool(nonlinear.diverged[i, s])
            linear_diverged = bool(linear_run.diverged[i, s])
            demand = nonlinear.thrust_demand[i, s]
            finite = np.isfinite(demand)
            moment = np.abs(nonlinear.roll_moment_demand[i, s][finite])
            extra = {
                "min_thrust_demand": float(np.min(demand[finite])) if finite.any() else math.nan,
                "clipped_low_s": float(np.count_nonzero(demand[finite] < low) * dt),
                "clipped_high_s": float(np.count_nonzero(demand[finite] > high) * dt),
                "moment_capped_s": float(np.count_nonzero(moment > model.fin_limits[3]) * dt),
                "max_roll_deg": float(np.degrees(np.nanmax(np.abs(nonlinear.roll[i, s])))),
                "max_pitch_deg": float(np.degrees(np.nanmax(np.abs(nonlinear.pitch[i, s])))),
            }
            scale = abs(reference) if reference != 0.0 else float(np.nanmax(np.abs(y_lin)))
            scale = scale if scale > 0 else 1.0
            output_diff = (float(np.max(np.abs(y_nl - y_lin)))
                           if not (diverged or linear_diverged) else math.nan)
            row = {"loop": loop.name, "source": source, "scenario": name, "kp": gains.kp,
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
                                              (linear_diverged, diverged), extra, model, dt),
                "seed": settings.seed,
            })
            rows.append(row)
            frames.append(pd.DataFrame({
                "time_s": time, "source": source, "scenario": name,
                "reference": linear.reference[s], "output": y_nl, "control": u_nl,
                "output_linear": y_lin, "control_linear": u_lin,
                "thrust": np.clip(demand, low, high), "phi": nonlinear.roll[i, s],
                "theta": nonlinear.pitch[i, s]}))
    return Validation(table=pd.DataFrame(rows, columns=VALIDATE_COLUMNS),
                      response=pd.concat(frames, ignore_index=True)[RESPONSE_COLUMNS],
                      loop=loop.name, output_unit=loop.units[loop.output],
                      elapsed_s=clock.perf_counter() - started)
