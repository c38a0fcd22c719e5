"""A tuning run end to end: loop, scenarios, baseline, GA, evaluation of every gain set, and
the tables written to the run folder. Pure: returns data, prints nothing."""

from __future__ import annotations

import time as clock
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import control as ct
import numpy as np
import pandas as pd
import scipy.signal

from auvtune.loop.baseline import imc_baseline
from auvtune.loop.discrete import DiscreteLoop, discretise
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LoopPlant, build_loop
from auvtune.loop.sampled import constraint_metrics, plant_on_grid, sampled_margins
from auvtune.model.vehicle import Vehicle
from auvtune.settings import ConstraintSettings, RunSettings
from auvtune.sim.cost import COSTS, combine_costs, effort_term, penalised
from auvtune.sim.metrics import recovery_time, step_metrics, worst_metrics
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import Scenarios, simulate_batch
from auvtune.tuning.constraints import Constraints, violation
from auvtune.tuning.ga import GASettings, run_ga
from auvtune.tuning.genes import GeneMap
from auvtune.tuning.genes import default_bounds as gene_default_bounds
from auvtune.tuning.pareto import tune_front
from auvtune.tuning.robust import (
    prepare_robust,
    sample_summary,
    sample_table,
    tune_nominal,
)

__all__ = ["RunSettings", "RunResult", "GAINS_COLUMNS", "RESPONSE_COLUMNS", "GA_LOG_COLUMNS",
           "GENE_BOUNDS", "MARGIN_COLUMNS", "TuningProblem", "default_bounds", "make_evaluator",
           "make_fitness", "tuning_problem", "tune"]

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
# multiples of a seed's gains tried, largest first: 1e3 down to 1e-3, 1 among them
_SEED_SCALES = np.geomspace(1e3, 1e-3, 49)
GENE_BOUNDS = np.array([[0.0, 1.0]] * 3)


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


def default_bounds(baseline: PIDGains, paper: PIDGains | None) -> np.ndarray:
    """Bounds of :func:`auvtune.tuning.genes.default_bounds` around the larger of the baseline's
    and the paper's gain, gain by gain."""
    reference = baseline.as_array()
    if paper is not None:
        reference = np.maximum(reference, paper.as_array())
    return gene_default_bounds(reference)


def make_evaluator(model: DiscreteLoop | list[DiscreteLoop], scenarios: Scenarios,
                   settings: RunSettings):
    """``evaluate(gains, record=False) -> (BatchResult, costs by name)``.

    Costs are ``(P, S)``, or ``(P, K, S)`` for a list of ``K`` plants (one call).

    Each integral cost ``J`` becomes ``J + effort_weight * TV(u)`` (the actuator command's
    total variation, a penalty on chatter), then diverged runs get the finite penalty of
    :func:`auvtune.sim.cost.penalised`. Above ``2 limit steps``, the most a saturated command
    can vary, the effort term bends to stay bounded (:func:`auvtune.sim.cost.effort_term`), and
    its bound is added to the penalty's, so a diverged run costs more than every bounded one,
    with or without saturation.
    """
    models = [model] if isinstance(model, DiscreteLoop) else list(model)  # or K plants
    horizon = scenarios.time[-1] + models[0].dt
    weight = settings.effort_weight
    limit = max(m.limit for m in models)
    tv_bound = 2 * limit * scenarios.time.size

    def evaluate(gains: np.ndarray, record: bool = False):
        result = simulate_batch(model, gains, scenarios, filter_bandwidth=settings.filter_bandwidth,
                                saturate=settings.saturate, record=record,
                                setpoint_weight=settings.setpoint_weight,
                                derivative=settings.derivative)
        tv = result.costs["control_tv"]
        effort = effort_term(tv, weight, tv_bound)
        costs = {name: penalised(result.costs[name] + effort, result.diverged,
                                 result.divergence_time, name, scenarios.error_bound, horizon,
                                 extra_bound=2 * weight * tv_bound)
                 for name in COSTS}
        costs["control_tv"] = tv
        return result, costs

    return evaluate


def constraints_of(limits: ConstraintSettings) -> Constraints:
    """The constraints of :mod:`auvtune.tuning.constraints` that the settings set."""
    return Constraints(enabled=limits.enabled, max_ms=limits.max_ms, max_mt=limits.max_mt,
                       min_gm_db=limits.min_gm, min_pm_deg=limits.min_pm,
                       max_recovery_s=limits.max_recovery)


def make_fitness(model: DiscreteLoop, settings: RunSettings, evaluate):
    """``fitness(gains (P, 3)) -> (P, 2)`` rows ``[violation, cost]`` for the GA.

    The violation (:func:`auvtune.tuning.constraints.violation`) comes from the sampled loop's
    margins of the whole population at once, and the worst scenario's recovery time.
    The feasibility rules never compare the costs of candidates that violate the margin
    constraints, so those are not simulated: their cost is ``inf`` (unless a recovery
    constraint needs every simulation).
    """
    constraints = constraints_of(settings.constraints)
    plant = plant_on_grid(model)  # the gains change every generation, the plant does not

    def cost_of(gains: np.ndarray):
        result, costs = evaluate(gains)
        return result, combine_costs(costs[settings.cost], settings.combine)

    def violation_only(gains: np.ndarray) -> np.ndarray:
        gains = np.atleast_2d(gains)
        if not constraints.enabled:
            return np.zeros(len(gains))
        if constraints.needs_recovery:
            return fitness(gains)[:, 0]
        return violation(constraints, constraint_metrics(
            plant, gains, settings.filter_bandwidth, figures=constraints.figures,
            stable_only=True))

    def fitness(gains: np.ndarray) -> np.ndarray:
        gains = np.atleast_2d(gains)
        if not constraints.enabled:
            cost = cost_of(gains)[1]
            return np.column_stack([np.zeros(cost.size), cost])
        # only the constrained figures, and none of an unstable loop: its violation is
        # its spectral radius alone
        metrics = constraint_metrics(plant, gains, settings.filter_bandwidth,
                                     figures=constraints.figures, stable_only=True)
        if constraints.needs_recovery:
            result, cost = cost_of(gains)
            excess = violation(constraints, metrics, result.recovery_time.max(axis=1))
            return np.column_stack([excess, cost])
        excess = violation(constraints, metrics)
        cost = np.full(excess.size, np.inf)
        feasible = excess == 0.0
        if feasible.any():
            cost[feasible] = cost_of(gains[feasible])[1]
        return np.column_stack([excess, cost])

    fitness.violation = violation_only  # the violations alone (no simulation when possible)
    return fitness


def seed_scalings(fitness, gains: np.ndarray) -> dict[str, tuple[float, float]]:
    """Feasible multiples ``s * gains`` (s geometric from 1e3 down to 1e-3) to seed the GA.

    Returns ``{"feasible": (s, violation), "best": (s, violation)}``: the largest
    ``s <= 1`` that is feasible (the gains made feasible), and the feasible ``s`` of least
    cost (a one-dimensional search that places a seed near the constraint boundary). With
    no feasible ``s``, both are the least violating one, with its positive violation.
    """
    values = fitness(np.outer(_SEED_SCALES, gains))
    feasible = values[:, 0] == 0.0
    if not feasible.any():
        least = int(np.argmin(values[:, 0]))
        pick = (float(_SEED_SCALES[least]), float(values[least, 0]))
        return {"feasible": pick, "best": pick}
    down = np.flatnonzero(feasible & (_SEED_SCALES <= 1.0))
    index = int(down[0]) if down.size else int(np.flatnonzero(feasible)[-1])
    best = int(np.argmin(np.where(feasible, values[:, 1], np.inf)))
    return {"feasible": (float(_SEED_SCALES[index]), 0.0),
            "best": (float(_SEED_SCALES[best]), 0.0)}


@dataclass(frozen=True)
class TuningProblem:
    """A run's optimisation problem: the sampled loop, scenarios, reference gains, genes.

    ``fitness(gains (P, 3)) -> (P, 2)`` rows ``[violation, cost]`` (:func:`make_fitness`);
    ``evaluate`` is :func:`make_evaluator`'s.
    """

    loop: LoopPlant
    model: DiscreteLoop
    scenarios: Scenarios
    evaluate: Callable
    fitness: Callable[[np.ndarray], np.ndarray]
    baseline: PIDGains
    paper: PIDGains | None
    gene_map: GeneMap

    def gene_fitness(self, genes: np.ndarray) -> np.ndarray:
        """The fitness of genes ``(P, 3)`` (:mod:`auvtune.tuning.genes`)."""
        return self.fitness(self.gene_map.gains(genes))

    def gene_violation(self, genes: np.ndarray) -> np.ndarray:
        """The violations ``(P,)`` alone of genes ``(P, 3)``: the constraint metrics without a
        simulation (unless a recovery-time constraint needs one)."""
        gains = self.gene_map.gains(genes)
        only = getattr(self.fitness, "violation", None)
        return only(gains) if only is not None else self.fitness(gains)[:, 0]

    def seeds(self) -> tuple[list[np.ndarray], list[str]]:
        """Genes of the GA's seeds (:func:`seed_scalings` of the baseline and the paper's
        gains) and notes on how they were made feasible."""
        genes, notes = [], []
        for name, gains in (("baseline", self.baseline), ("paper", self.paper)):
            if gains is None:
                continue
            picks = seed_scalings(self.fitness, gains.as_array())
            scale, excess = picks["feasible"]
            if excess > 0:
                notes.append(f"no feasible seed from the {name} gains (least violation "
                             f"{excess:.3g} at {scale:.3g}x); the GA seeds that one")
            elif scale != 1:
                notes.append(f"{name} gains scaled by {scale:.3g} to seed the GA feasibly")
            genes += [self.gene_map.genes(s * gains.as_array())
                      for s in dict.fromkeys(scale for scale, _ in picks.values())]
        return genes, notes


def tuning_problem(vehicle: Vehicle, settings: RunSettings) -> TuningProblem:
    """Build the loop, scenarios, evaluator, fitness, baseline and gene map of a run."""
    loop = build_loop(vehicle, settings.loop, inner=settings.inner)
    rng = np.random.default_rng(settings.seed)
    scenarios = build_scenarios(loop, settings.scenario, vehicle.environment.cruise_speed, rng)
    model = discretise(loop, settings.scenario.dt)
    evaluate = make_evaluator(model, scenarios, settings)
    disturbed = bool(settings.scenario.currents) or settings.scenario.wave is not None
    baseline = imc_baseline(loop)
    paper = loop.paper_gains(disturbed)
    bounds = (np.array(settings.bounds, dtype=float) if settings.bounds is not None
              else default_bounds(baseline, paper))
    return TuningProblem(loop=loop, model=model, scenarios=scenarios, evaluate=evaluate,
                         fitness=make_fitness(model, settings, evaluate), baseline=baseline,
                         paper=paper, gene_map=GeneMap(bounds))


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
    robust = (prepare_robust(vehicle, settings, problem, make_evaluator,
                             constraints_of(settings.constraints))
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
        front = tune_front(problem, settings, seeds, constraints_of(settings.constraints),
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
        margins = asdict(sampled_margins(model, gains, settings.filter_bandwidth))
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
