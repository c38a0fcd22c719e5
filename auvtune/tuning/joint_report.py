"""What a joint velocity-roll run reports: per loop and source gains and costs, the
cross-coupling figures, the relative gain array, and both loops' responses. Pure tables.

Sources: ``joint`` (the six-gene GA), ``sequential`` (each loop tuned alone, then both
closed), ``baseline`` (each loop's IMC gains) and ``paper`` (Eqs. 61 and 62).

Per loop and source (gains.csv): ``cost`` is the loop's cost on its own scenarios with both
loops closed, ``cost_alone`` the same gains' cost with the other loop open (the single
loop's plant), ``degradation_pct = 100 (cost / cost_alone - 1)``; ``ms``/``mt`` are the
loop's peaks with the other loop closed, ``ms_alone`` with it open.

Cross-coupling (coupling.csv): the peak roll excursion |phi| [rad] in the velocity
scenarios (the roll reference and the waves are zero there, so all of it is caused by the
speed step and the current through the fin), and the peak speed error |u| [m/s] in the
wave scenarios (the speed reference and the current are zero there).

Relative gain array (rga.csv): Bristol's ``lambda_11`` of the sampled plant at zero
frequency and at each loop's highest gain crossover with the joint gains (with the other
loop closed) (``lambda_22 =
lambda_11``, ``lambda_12 = lambda_21 = 1 - lambda_11`` for two loops).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from auvtune.loop.mimo import COMMANDS, DISTURBANCES, OUTPUTS, relative_gain_array
from auvtune.loop.sampled import constraint_metrics, plant_on_grid
from auvtune.loop.sampled_pid import run_pid
from auvtune.sim.cost import combine_costs
from auvtune.sim.metrics import at_limit
from auvtune.tuning.joint_search import JointTuning, combine_loops

__all__ = ["JOINT_GAINS_COLUMNS", "COUPLING_COLUMNS", "RGA_COLUMNS", "JOINT_RESPONSE_COLUMNS",
           "JOINT_LOG_COLUMNS", "JointReport", "joint_report"]

JOINT_GAINS_COLUMNS = [
    "loop", "source", "kp", "ki", "kd", "cost_name", "cost", "cost_alone", "degradation_pct",
    "joint_cost", "ms", "mt", "ms_alone", "crossover_rad_s", "spectral_radius", "mimo_stable",
    "peak_control", "saturation_time_s", "diverged", "feasible", "violation", "seed",
]
COUPLING_COLUMNS = ["source", "peak_roll_from_velocity_rad", "peak_roll_from_velocity_deg",
                    "peak_speed_error_from_waves_m_per_s", "joint_cost", "sequential_cost"]
RGA_COLUMNS = ["frequency", "omega_rad_s", "lambda_11_real", "lambda_11_imag",
               "lambda_11_abs"]
JOINT_RESPONSE_COLUMNS = ["time_s", "source", "scenario", "reference_u", "u", "F_a_cmd",
                          "reference_phi", "phi", "tau_a_cmd", "u_c", "K_wave"]
JOINT_LOG_COLUMNS = ["stage", "generation", "evaluations", "best", "mean", "std", "worst",
                     "feasible", "best_violation"]
_RECORDED = ("joint", "sequential")  # the sources response.csv holds


@dataclass(frozen=True)
class JointReport:
    """The tables of a joint run (columns: the module constants) and its summary numbers
    for run.json (the RGA, each stage's time and evaluations, the joint and sequential
    costs)."""

    gains: pd.DataFrame
    coupling: pd.DataFrame
    rga: pd.DataFrame
    response: pd.DataFrame
    ga_log: pd.DataFrame
    summary: dict


def _crossover(loop_gain: np.ndarray, omega: np.ndarray) -> float:
    """The highest frequency [rad/s] where |L| falls through 1 (the loop's bandwidth; a slow
    integrator can add crossings below it), log-interpolated on the grid; NaN if none."""
    magnitude = np.abs(loop_gain)
    down = np.nonzero((magnitude[:-1] > 1.0) & (magnitude[1:] <= 1.0))[0]
    if down.size == 0:
        return math.nan
    i = down[-1]
    low, high = np.log(magnitude[i]), np.log(magnitude[i + 1])
    fraction = low / (low - high)
    return float(np.exp(np.log(omega[i]) + fraction * np.log(omega[i + 1] / omega[i])))


def _plant_at(model, omega: float) -> np.ndarray:
    """The ZOH plant's 2 x 2 frequency response at ``omega`` [rad/s]."""
    z = np.exp(1j * omega * model.dt)
    n = model.ad.shape[0]
    return model.c @ np.linalg.solve(z * np.eye(n) - model.ad, model.bu)


def _peak(values: np.ndarray) -> float:
    """Largest |value|, inf once a run diverged (NaN samples)."""
    return math.inf if np.isnan(values).any() else float(np.abs(values).max())


def joint_report(tuning: JointTuning) -> JointReport:
    """Evaluate every source on the joint and the single loops and build the tables."""
    problem = tuning.problem
    settings, scenarios = problem.settings, problem.scenarios
    base = settings.velocity
    sources = list(tuning.gains)
    matrix = np.array([tuning.gains[s] for s in sources])
    result, loop_costs = problem.evaluate(matrix, record=True)
    joint_cost = combine_loops(loop_costs, settings.combine)
    fitness = problem.fitness(matrix)
    metrics = problem.metrics(matrix)
    omega = problem.grid.omega
    alone = []
    for i, single in enumerate(problem.singles):
        gains = matrix[:, 3 * i:3 * i + 3]
        _, costs = single.evaluate(gains)
        alone.append((combine_costs(costs[base.cost], base.combine),
                      constraint_metrics(plant_on_grid(single.model), gains,
                                         run_pid(base, single.model.dt))["ms"]))
    dt = float(scenarios.time[1] - scenarios.time[0])
    rows, coupling, crossovers = [], [], {}
    sequential_cost = float(joint_cost[sources.index("sequential")])
    for k, source in enumerate(sources):
        for i, loop in enumerate(problem.joint.loops):
            own = scenarios.owner == i
            controls = result.controls[k, own, i]
            crossover = _crossover(metrics["loop_gain"][k, i], omega)
            if source == "joint":
                crossovers[loop.name] = crossover
            cost, cost_alone = float(loop_costs[k, i]), float(alone[i][0][k])
            rows.append({
                "loop": loop.name, "source": source,
                **dict(zip(("kp", "ki", "kd"), map(float, matrix[k, 3 * i:3 * i + 3]),
                           strict=True)),
                "cost_name": base.cost, "cost": cost, "cost_alone": cost_alone,
                "degradation_pct": 100.0 * (cost / cost_alone - 1.0),
                "joint_cost": float(joint_cost[k]), "ms": float(metrics["ms"][k, i]),
                "mt": float(metrics["mt"][k, i]), "ms_alone": float(alone[i][1][k]),
                "crossover_rad_s": crossover,
                "spectral_radius": float(metrics["spectral_radius"][k]),
                "mimo_stable": bool(metrics["spectral_radius"][k] < 1.0),
                "peak_control": _peak(controls),
                "saturation_time_s": float(np.max(np.count_nonzero(
                    at_limit(controls, problem.singles[i].model.bounds), axis=-1)) * dt),
                "diverged": bool(result.diverged[k].any()),
                "feasible": bool(fitness[k, 0] == 0.0), "violation": float(fitness[k, 0]),
                "seed": settings.seed})
        roll = _peak(result.outputs[k, scenarios.owner == 0, 1])
        coupling.append({
            "source": source, "peak_roll_from_velocity_rad": roll,
            "peak_roll_from_velocity_deg": math.degrees(roll),
            "peak_speed_error_from_waves_m_per_s":
                _peak(result.outputs[k, scenarios.owner == 1, 0]),
            "joint_cost": float(joint_cost[k]), "sequential_cost": sequential_cost})
    rga = _rga_frame(problem, crossovers)
    summary = {"rga": rga.to_dict(orient="records"), "seconds": tuning.seconds,
               "evaluations": tuning.evaluations,
               "joint_cost": float(joint_cost[sources.index("joint")]),
               "sequential_cost": sequential_cost}
    return JointReport(
        gains=pd.DataFrame(rows, columns=JOINT_GAINS_COLUMNS),
        coupling=pd.DataFrame(coupling, columns=COUPLING_COLUMNS), rga=rga,
        response=_response_frame(scenarios, sources, result),
        ga_log=pd.DataFrame([{"stage": stage, **entry} for stage, log in tuning.logs.items()
                             for entry in log], columns=JOINT_LOG_COLUMNS),
        summary=summary)


def _rga_frame(problem, crossovers: dict[str, float]) -> pd.DataFrame:
    """lambda_11 at zero frequency and at each loop's crossover with the joint gains."""
    points = [("dc", 0.0)] + [(f"{name} crossover", w) for name, w in crossovers.items()
                              if math.isfinite(w)]
    rows = []
    for label, w in points:
        value = complex(relative_gain_array(_plant_at(problem.model, w))[0, 0])
        rows.append({"frequency": label, "omega_rad_s": w, "lambda_11_real": value.real,
                     "lambda_11_imag": value.imag, "lambda_11_abs": abs(value)})
    return pd.DataFrame(rows, columns=RGA_COLUMNS)


def _response_frame(scenarios, sources: list[str], result) -> pd.DataFrame:
    frames = []
    for k, source in enumerate(sources):
        if source not in _RECORDED:
            continue
        for s, name in enumerate(scenarios.names):
            columns = {"time_s": scenarios.time, "source": source, "scenario": name}
            for i, (output, command, disturbance) in enumerate(
                    zip(OUTPUTS, COMMANDS, DISTURBANCES, strict=True)):
                columns[f"reference_{output}"] = scenarios.reference[s, i]
                columns[output] = result.outputs[k, s, i]
                columns[command] = result.controls[k, s, i]
                columns[disturbance] = scenarios.disturbance[s, i]
            frames.append(pd.DataFrame(columns))
    return pd.concat(frames, ignore_index=True)[JOINT_RESPONSE_COLUMNS]
