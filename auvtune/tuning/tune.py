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
from auvtune.sim.simulate import Scenarios, held_command_response
from auvtune.tuning.ga import GAResult, GASettings, run_ga
from auvtune.tuning.genes import GeneMap
from auvtune.tuning.pareto import FrontOutcome, tune_front
from auvtune.tuning.problem import (
    GENE_BOUNDS,
    TuningProblem,
    make_evaluator,
    tuning_problem,
)
from auvtune.tuning.robust import (
    RobustRun,
    prepare_robust,
    sample_summary,
    sample_table,
)

__all__ = ["RunSettings", "RunResult", "GAINS_COLUMNS", "RESPONSE_COLUMNS", "GA_LOG_COLUMNS",
           "MARGIN_COLUMNS", "Search", "evaluate_gain_sets", "reference_gains", "run_problem",
           "search_gains", "tune"]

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
    """Tune (or only evaluate) one loop: the problem, the search, then the evaluation of
    every gain set.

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
        Passed to the GA (:func:`auvtune.tuning.generations.run_generations`): its state
        after every generation, and a state to continue from.
    """
    started = clock.perf_counter()
    problem, robust, nominal = run_problem(vehicle, settings)
    search = (search_gains(problem, settings, nominal if robust is not None else None,
                           on_generation=on_generation, checkpoint=checkpoint, resume=resume)
              if optimise else Search())
    gain_sets = {**search.gain_sets, **reference_gains(problem, user_gains)}
    notes = list(search.notes)
    gains, response, matrix = evaluate_gain_sets(problem, settings, gain_sets, notes)
    front = search.front
    return RunResult(
        settings=settings, loop=problem.loop, scenarios=problem.scenarios,
        gain_sets=gain_sets, gains=gains, response=response,
        ga_log=pd.DataFrame(search.log, columns=GA_LOG_COLUMNS + (
            ["front_size"] if front is not None else [])),
        bounds=problem.gene_map.bounds, elapsed_s=clock.perf_counter() - started,
        evaluations=search.evaluations, near_bounds=_near_bounds(problem.gene_map, gain_sets),
        notes=notes, robust=_robust_record(robust, settings, list(gain_sets), matrix),
        pareto=front.table if front is not None else None,
        pareto_marks=front.marks if front is not None else None)


@dataclass
class Search:
    """What the search found: gain sets by source (``ga``; ``ga_nominal`` beside it in a
    robust run), the GA's log, its evaluations, notes and a multi-objective run's front."""

    gain_sets: dict[str, PIDGains] = field(default_factory=dict)
    log: list[dict] = field(default_factory=list)
    evaluations: int = 0
    notes: list[str] = field(default_factory=list)
    front: FrontOutcome | None = None


def run_problem(vehicle: Vehicle, settings: RunSettings
                ) -> tuple[TuningProblem, RobustRun | None, TuningProblem]:
    """The problem a run solves, its robust run (None without samples) and the nominal
    problem: robust tuning's samples are drawn and checked here, before any GA runs."""
    nominal = tuning_problem(vehicle, settings)
    if not settings.robust.samples:
        return nominal, None, nominal
    robust = prepare_robust(vehicle, settings, nominal, make_evaluator, nominal.constraints)
    return robust.problem, robust, nominal


def search_gains(problem: TuningProblem, settings: RunSettings,
                 nominal: TuningProblem | None = None, *,
                 on_generation: Callable[[dict], None] | None = None,
                 checkpoint: Callable[[dict], None] | None = None,
                 resume: dict | None = None) -> Search:
    """The GA's gains of ``problem``: the front's chosen point with objectives, else the
    single-objective GA's best; ``nominal`` (robust tuning) also gets the GA of the
    nominal vehicle alone, its gains as ``ga_nominal``."""
    seeds, notes = problem.seeds()
    if settings.objectives:
        front = tune_front(problem, settings, seeds, problem.constraints,
                           on_generation=on_generation, checkpoint=checkpoint, resume=resume)
        return Search({"ga": front.chosen}, front.log, front.evaluations,
                      [*notes, *front.notes], front)
    ga = _single_objective(problem, settings, seeds, on_generation=on_generation,
                           checkpoint=checkpoint, resume=resume)
    search = Search({"ga": PIDGains(*problem.gene_map.gains(ga.best))}, ga.log,
                    ga.evaluations, [*notes, *_ga_notes(ga)])
    if nominal is not None:  # the nominal-tuned gains beside them, as a plain run finds them
        found = _single_objective(nominal, settings, nominal.seeds()[0])
        search.gain_sets["ga_nominal"] = PIDGains(*problem.gene_map.gains(found.best))
        search.evaluations += found.evaluations
    return search


def _single_objective(problem: TuningProblem, settings: RunSettings, seeds: list[np.ndarray],
                      **loop) -> GAResult:
    """The single-objective GA on ``problem``'s genes from ``seeds``; ``loop`` holds the
    generation loop's callbacks and state to resume (:func:`auvtune.tuning.ga.run_ga`)."""
    size = GASettings(population=settings.ga.population, generations=settings.ga.generations)
    return run_ga(problem.gene_fitness, GENE_BOUNDS, size, settings.seed, initial=seeds,
                  violation=problem.gene_violation, **loop)


def _ga_notes(ga: GAResult) -> list[str]:
    """What the run's notes say of the GA: a refinement that helped, no feasible gains."""
    notes = []
    if ga.refine_evaluations and ga.best_cost < ga.unrefined_cost:
        notes.append(f"local refinement lowered the GA's best cost from "
                     f"{ga.unrefined_cost:.6g} to {ga.best_cost:.6g} "
                     f"({ga.refine_evaluations} of {ga.evaluations} evaluations)")
    if ga.best_violation > 0:
        notes.append(f"no feasible gains found: the GA's best violates the constraints "
                     f"by {ga.best_violation:.3g}")
    return notes


def reference_gains(problem: TuningProblem, user_gains: list[PIDGains] = ()
                    ) -> dict[str, PIDGains]:
    """The gain sets evaluated beside the GA's: the baseline, the paper's (where it has
    some) and the user's (``user``, or ``user1``, ``user2``, ...)."""
    gain_sets = {"baseline": problem.baseline}
    if problem.paper is not None:
        gain_sets["paper"] = problem.paper
    for index, gains in enumerate(user_gains):
        gain_sets["user" if len(user_gains) == 1 else f"user{index + 1}"] = gains
    return gain_sets


def evaluate_gain_sets(problem: TuningProblem, settings: RunSettings,
                       gain_sets: dict[str, PIDGains], notes: list[str]
                       ) -> tuple[pd.DataFrame, pd.DataFrame, np.ndarray]:
    """Every gain set simulated on the run's scenarios in one batch: gains.csv's table
    (figures, margins, feasibility), response.csv's traces (and the open loop's) and the
    gains ``(N, 3)`` in the order of ``gain_sets``. Margins that cannot be computed are
    NaN, with a note appended to ``notes``."""
    sources = list(gain_sets)
    matrix = np.array([gain_sets[s].as_array() for s in sources])
    result, costs = problem.evaluate(matrix, record=True)
    fitness = problem.fitness(matrix)
    rows = [{"loop": problem.loop.name, "source": source, "kp": gains.kp, "ki": gains.ki,
             "kd": gains.kd, "cost_name": settings.cost,
             "cost": float(combine_costs(costs[settings.cost][i:i + 1], settings.combine)[0]),
             **_simulated_figures(problem, settings, result, i),
             **_margins(problem.model, gains, run_pid(settings, problem.model.dt), source,
                        notes),
             "feasible": bool(fitness[i, 0] == 0.0), "violation": float(fitness[i, 0]),
             "seed": settings.seed}
            for i, (source, gains) in enumerate(gain_sets.items())]
    response = _response_frame(problem.loop, problem.scenarios, sources, result, problem.model)
    return pd.DataFrame(rows, columns=GAINS_COLUMNS), response, matrix


def _simulated_figures(problem: TuningProblem, settings: RunSettings, result,
                       index: int) -> dict:
    """Gain set ``index``'s figures of the simulation: the mean integral costs over the
    scenarios, the worst step figures, divergence, recovery time and control RMS."""
    scenarios, scenario = problem.scenarios, settings.scenario
    reference = float(scenarios.reference[0, 0])
    window = scenario.current_time if scenario.currents else None
    runs = range(len(scenarios.names))
    per_scenario = [step_metrics(scenarios.time, result.outputs[index, s],
                                 result.controls[index, s], reference,
                                 (problem.loop.u_min, problem.loop.u_max), window) for s in runs]
    recovery = [recovery_time(scenarios.time, result.outputs[index, s], reference,
                              scenario.current_time) for s in runs] if scenario.currents else []
    return {**{name: float(result.costs[name][index].mean()) for name in (*COSTS, "control_tv")},
            **worst_metrics(per_scenario),
            "diverged": bool(result.diverged[index].any()),
            # NaN: no current step, or not recovered within the horizon
            "recovery_time_s": float(np.max(recovery)) if recovery else float("nan"),
            "control_rms": float(result.costs["control_rms"][index].max())}


def _near_bounds(gene_map: GeneMap, gain_sets: dict[str, PIDGains]) -> list[dict]:
    """The GA's and the user's gains that lie near a bound of the genes."""
    return [{"source": source, "gain": ("kp", "ki", "kd")[index], "bound": side,
             "value": float(gain_sets[source].as_array()[index]),
             "limit": _bound_value(gene_map, gain_sets[source].as_array(), index, side)}
            for source in gain_sets if source == "ga" or source.startswith("user")
            for index, side in gene_map.near_bounds(gain_sets[source].as_array())]


def _robust_record(robust: RobustRun | None, settings: RunSettings, sources: list[str],
                   gains: np.ndarray) -> dict | None:
    """A robust run's table of every gain set on every plant, and its summary."""
    if robust is None:
        return None
    samples = sample_table(robust, settings, sources, gains)
    return {"samples": samples, "summary": sample_summary(samples, robust.plants, settings)}


def _bound_value(gene_map: GeneMap, gains: np.ndarray, index: int, side: str) -> float:
    """The bound a gain is near: the upper bound, zero, or the log segment's floor."""
    if side == "upper":
        return float(gene_map.high[index])
    return 0.0 if gains[index] == 0.0 else float(gene_map.floor[index])


def _open_loop(loop: LoopPlant, model: DiscreteLoop, scenarios: Scenarios):
    """Command held at the value that gives the reference in steady state (clipped)."""
    dc = float(ct.dcgain(loop.plant[0, 0]))
    command = float(np.clip(scenarios.reference[0, 0] / dc, -loop.limit, loop.limit))
    if model.surge_drag is not None:  # the drag as the evaluator steps it
        return (held_command_response(model, command, scenarios),
                np.full(scenarios.reference.shape, command))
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


def _margins(model, gains: PIDGains, pid, source: str,
             notes: list[str]) -> dict:
    """:func:`sampled_margins` of one gain set; NaN (and a note) where a degenerate loop's
    analysis fails numerically: after the GA, such a failure must not lose the run."""
    try:
        margins = asdict(sampled_margins(model, gains, pid))
        return {name: margins[name] for name in MARGIN_COLUMNS}
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
        detail = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        notes.append(f"the sampled-loop margins of the {source} gains could not be computed "
                     f"({detail}); they are NaN in gains.csv")
        return {name: math.nan for name in MARGIN_COLUMNS} | {"closed_loop_stable": False}
