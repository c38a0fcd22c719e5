"""A tuning run end to end: loop, scenarios, baseline, GA, evaluation of every gain set, and
the tables written to the run folder. Pure: returns data, prints nothing."""

from __future__ import annotations

import math
import time as clock
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import control as ct
import numpy as np
import pandas as pd
import scipy.signal

from auvtune.loop.discrete import DiscreteLoop
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LoopPlant
from auvtune.loop.sampled import sampled_margins
from auvtune.loop.sampled_pid import run_pid
from auvtune.model.vehicle import Vehicle
from auvtune.settings import RunSettings
from auvtune.sim.cost import COSTS, combine_costs
from auvtune.sim.metrics import recovery_time, step_metrics, worst_metrics
from auvtune.sim.simulate import Scenarios
from auvtune.tuning.ga import GASettings, run_ga
from auvtune.tuning.genes import GeneMap
from auvtune.tuning.pareto import tune_front
from auvtune.tuning.problem import (
    GENE_BOUNDS,
    make_evaluator,
    tuning_problem,
)
from auvtune.tuning.robust import (
    prepare_robust,
    sample_summary,
    sample_table,
    tune_nominal,
)

__all__ = ["RunSettings", "RunResult", "GAINS_COLUMNS", "RESPONSE_COLUMNS", "GA_LOG_COLUMNS",
           "MARGIN_COLUMNS", "UNIT_SUFFIX", "file_columns", "tune"]

# the sampled loop's figures (fields of auvtune.loop.sampled.SampledMargins)
MARGIN_COLUMNS = ["closed_loop_stable", "spectral_radius", "ms", "mt", "gain_margin_db",
                  "phase_margin_deg", "delay_margin_s", "crossover_rad_s"]
GAINS_COLUMNS = [
    "loop", "source", "kp", "ki", "kd", "cost", "cost_name", "itae", "iae", "ise", "itse",
    "control_tv", "overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error",
    "peak_control", "saturation_time_s", *MARGIN_COLUMNS, "diverged",
    "recovery_time_s", "control_rms", "feasible", "violation", "seed",
]
RESPONSE_COLUMNS = ["time_s", "source", "scenario", "reference", "output", "control",
                    "disturbance"]
GA_LOG_COLUMNS = ["generation", "evaluations", "best", "mean", "std", "worst", "feasible",
                  "best_violation"]

# The files name the columns of a loop's signals with the loop's units (SI, as in run.json's
# "units"), written as a suffix: output_m_s for the velocity loop, output_rad for roll and
# pitch, control_N or control_N_m. The frames in memory keep the plain names above.
UNIT_SUFFIX = {"m/s": "m_s", "rad": "rad", "N": "N", "N*m": "N_m"}
_SIGNAL_OF = {"reference": "output", "output": "output", "steady_state_error": "output",
              "control": "command", "peak_control": "command", "control_tv": "command",
              "control_rms": "command", "disturbance": "disturbance"}


def file_columns(loop: LoopPlant) -> dict[str, str]:
    """The name in gains.csv and response.csv of each column that carries one of ``loop``'s
    signals (``{"output": "output_m_s", ...}``); the other names are the same."""
    return {name: f"{name}_{UNIT_SUFFIX[loop.units[getattr(loop, signal)]]}"
            for name, signal in _SIGNAL_OF.items()}


@dataclass
class RunResult:
    """What a run produced."""

    settings: RunSettings
    loop: LoopPlant
    scenarios: Scenarios
    gain_sets: dict[str, PIDGains]
    gains: pd.DataFrame
    response: pd.DataFrame
    ga_log: pd.DataFrame
    bounds: np.ndarray
    elapsed_s: float
    evaluations: int
    near_bounds: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    pareto: pd.DataFrame | None = None  # multi-objective runs: pareto.csv
    pareto_marks: dict | None = None  # objectives of the chosen, baseline and paper gains
    robust: dict | None = None  # robust tuning: "samples" (DataFrame) and "summary"
    verdict: Any = None  # the verdict on the gains, set by the caller (auvtune.analysis.verdict)


def tune(
    vehicle: Vehicle,
    settings: RunSettings,
    *,
    user_gains: list[PIDGains] = (),
    optimise: bool = True,
    on_generation: Callable[[dict], None] | None = None,
    checkpoint: Callable[[dict], None] | None = None,
    resume: dict | None = None,
) -> RunResult:
    """Tune (or only evaluate) one loop.

    Parameters
    ----------
    vehicle : Vehicle
    settings : RunSettings
    user_gains : list of PIDGains
        Gain sets to evaluate beside the GA's and the baseline (source ``user``).
    optimise : bool
        Run the GA; without it only the baseline, the paper's and the user's gains are
        evaluated (``auvtune simulate``).
    on_generation : callable, optional
        Progress callback with each generation's log record.
    checkpoint, resume :
        Passed to :func:`auvtune.tuning.ga.run_ga`: the GA's state after every generation, and
        a state to continue from.
    """
    started = clock.perf_counter()
    problem = tuning_problem(vehicle, settings)
    # robust tuning: the samples are drawn and checked before any GA runs
    robust = (prepare_robust(vehicle, settings, problem, make_evaluator, problem.constraints)
              if settings.robust.samples else None)
    nominal_problem, problem = problem, robust.problem if robust is not None else problem
    loop, model, scenarios = problem.loop, problem.model, problem.scenarios
    evaluate, fitness, gene_map = problem.evaluate, problem.fitness, problem.gene_map
    baseline, paper, bounds = problem.baseline, problem.paper, gene_map.bounds
    gain_sets: dict[str, PIDGains] = {}
    log: list[dict] = []
    notes: list[str] = []
    evaluations = 0
    front = None
    if optimise and settings.objectives:
        seeds, notes = problem.seeds()
        front = tune_front(problem, settings, seeds, problem.constraints,
                           on_generation=on_generation, checkpoint=checkpoint, resume=resume)
        gain_sets["ga"], log, evaluations = front.chosen, front.log, front.evaluations
        notes += front.notes
    elif optimise:
        seeds, notes = problem.seeds()
        size = GASettings(population=settings.ga.population,
                          generations=settings.ga.generations)
        ga = run_ga(problem.gene_fitness, GENE_BOUNDS, size, settings.seed,
                    initial=seeds, on_generation=on_generation, checkpoint=checkpoint,
                    resume=resume, violation=problem.gene_violation)
        gain_sets["ga"] = PIDGains(*gene_map.gains(ga.best))
        log, evaluations = ga.log, ga.evaluations
        if ga.refine_evaluations and ga.best_cost < ga.unrefined_cost:
            notes.append(f"local refinement lowered the GA's best cost from "
                         f"{ga.unrefined_cost:.6g} to {ga.best_cost:.6g} "
                         f"({ga.refine_evaluations} of {ga.evaluations} evaluations)")
        if robust is not None:  # the nominal-tuned gains beside them, as a plain run finds them
            nominal = tune_nominal(nominal_problem, size, settings.seed, GENE_BOUNDS)
            gain_sets["ga_nominal"] = PIDGains(*gene_map.gains(nominal.best))
            evaluations += nominal.evaluations
        if ga.best_violation > 0:
            notes.append(f"no feasible gains found: the GA's best violates the constraints "
                         f"by {ga.best_violation:.3g}")
    gain_sets["baseline"] = baseline
    if paper is not None:
        gain_sets["paper"] = paper
    for index, gains in enumerate(user_gains):
        gain_sets["user" if len(user_gains) == 1 else f"user{index + 1}"] = gains

    sources = list(gain_sets)
    matrix = np.array([gain_sets[s].as_array() for s in sources])
    result, costs = evaluate(matrix, record=True)
    fitness_values = fitness(matrix)
    reference = float(scenarios.reference[0, 0])
    window = settings.scenario.current_time if settings.scenario.currents else None
    rows = []
    for i, source in enumerate(sources):
        gains = gain_sets[source]
        per_scenario = [step_metrics(scenarios.time, result.outputs[i, s], result.controls[i, s],
                                     reference, loop.limit, window)
                        for s in range(len(scenarios.names))]
        worst = worst_metrics(per_scenario)
        margins = _margins(model, gains, run_pid(settings, model.dt), source, notes)
        recovery = [recovery_time(scenarios.time, result.outputs[i, s], reference,
                                  settings.scenario.current_time)
                    for s in range(len(scenarios.names))] if settings.scenario.currents else []
        row = {"loop": loop.name, "source": source, "kp": gains.kp, "ki": gains.ki,
               "kd": gains.kd, "cost_name": settings.cost,
               "cost": float(combine_costs(costs[settings.cost][i:i + 1], settings.combine)[0]),
               **{name: float(result.costs[name][i].mean()) for name in (*COSTS, "control_tv")},
               **worst,
               **{name: margins[name] for name in MARGIN_COLUMNS},
               "diverged": bool(result.diverged[i].any()),
               # NaN: no current step, or not recovered within the horizon
               "recovery_time_s": float(np.max(recovery)) if recovery else float("nan"),
               "control_rms": float(result.costs["control_rms"][i].max()),
               "feasible": bool(fitness_values[i, 0] == 0.0),
               "violation": float(fitness_values[i, 0]), "seed": settings.seed}
        rows.append(row)
    gains_frame = pd.DataFrame(rows, columns=GAINS_COLUMNS)
    response = _response_frame(loop, scenarios, sources, result, model)
    multi = front is not None
    ga_log = pd.DataFrame(log, columns=GA_LOG_COLUMNS + (["front_size"] if multi else []))
    near = [{"source": source, "gain": ("kp", "ki", "kd")[index], "bound": side,
             "value": float(gain_sets[source].as_array()[index]),
             "limit": _bound_value(gene_map, gain_sets[source].as_array(), index, side)}
            for source in sources if source == "ga" or source.startswith("user")
            for index, side in gene_map.near_bounds(gain_sets[source].as_array())]
    robust_record = None
    if robust is not None:
        samples = sample_table(robust, settings, sources, matrix)
        robust_record = {"samples": samples,
                         "summary": sample_summary(samples, robust.plants, settings)}
    return RunResult(settings=settings, loop=loop, scenarios=scenarios, gain_sets=gain_sets,
                     gains=gains_frame, response=response, ga_log=ga_log, bounds=bounds,
                     elapsed_s=clock.perf_counter() - started, evaluations=evaluations,
                     near_bounds=near, notes=notes, robust=robust_record,
                     pareto=front.table if multi else None,
                     pareto_marks=front.marks if multi else None)


def _bound_value(gene_map: GeneMap, gains: np.ndarray, index: int, side: str) -> float:
    """The bound a gain is near: the upper bound, zero, or the log segment's floor."""
    if side == "upper":
        return float(gene_map.high[index])
    return 0.0 if gains[index] == 0.0 else float(gene_map.floor[index])


def _open_loop(loop: LoopPlant, model: DiscreteLoop, scenarios: Scenarios):
    """Command held at the value that gives the reference in steady state (clipped)."""
    dc = float(ct.dcgain(loop.plant[0, 0]))
    command = float(np.clip(scenarios.reference[0, 0] / dc, -loop.limit, loop.limit))
    # every scenario at once: one block of the block-diagonal system per scenario
    blocks = np.eye(len(scenarios.disturbance))
    system = (np.kron(blocks, model.ad), np.kron(blocks, np.column_stack([model.bu, model.bd])),
              np.kron(blocks, model.c[None, :]), np.zeros((len(blocks), 2 * len(blocks))),
              model.dt)
    inputs = np.column_stack([column for disturbance in scenarios.disturbance
                              for column in (np.full(disturbance.size, command), disturbance)])
    outputs = scipy.signal.dlsim(system, inputs)[1].T
    return outputs, np.full(scenarios.reference.shape, command)


def _response_frame(loop, scenarios, sources, result, model) -> pd.DataFrame:
    frames = []
    open_y, open_u = _open_loop(loop, model, scenarios)
    traces = [(s, result.outputs[i], result.controls[i]) for i, s in enumerate(sources)]
    traces.append(("open_loop", open_y, open_u))
    for source, outputs, controls in traces:
        for s, name in enumerate(scenarios.names):
            frames.append(pd.DataFrame({
                "time_s": scenarios.time, "source": source, "scenario": name,
                "reference": scenarios.reference[s], "output": outputs[s],
                "control": controls[s], "disturbance": scenarios.disturbance[s]}))
    return pd.concat(frames, ignore_index=True)[RESPONSE_COLUMNS]


def _margins(model, gains: PIDGains, filter_bandwidth, source: str,
             notes: list[str]) -> dict:
    """:func:`sampled_margins` of one gain set; NaN (and a note) where a degenerate loop's
    analysis fails numerically: after the GA, such a failure must not lose the run."""
    try:
        return asdict(sampled_margins(model, gains, filter_bandwidth))
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        notes.append(f"the sampled-loop margins of the {source} gains could not be computed "
                     f"({detail}); they are NaN in gains.csv")
        return {name: math.nan for name in MARGIN_COLUMNS} | {"closed_loop_stable": False}
