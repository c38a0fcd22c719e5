"""The problem a tuning run solves: the loop's evaluator of a population on its scenarios,
the fitness under the constraints (Deb's feasibility rules), the GA's seeds and genes.
Pure: returns data, prints nothing."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from auvtune.loop.baseline import imc_baseline
from auvtune.loop.discrete import DiscreteLoop, discretise
from auvtune.loop.frequency import noise_gain
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LoopPlant, build_loop
from auvtune.loop.sampled import constraint_metrics, plant_on_grid
from auvtune.loop.sampled_pid import run_pid
from auvtune.loop.screening import FIGURES
from auvtune.model.vehicle import Vehicle
from auvtune.settings import ConstraintSettings, RunSettings
from auvtune.settings.checks import CheckSettings
from auvtune.sim.cost import COSTS, combine_costs, effort_term, penalised
from auvtune.sim.nonlinear import nonlinear_evaluation
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import Scenarios, simulate_batch
from auvtune.tuning.constraints import Constraints, violation
from auvtune.tuning.genes import GeneMap
from auvtune.tuning.genes import default_bounds as gene_default_bounds

__all__ = ["GENE_BOUNDS", "TuningProblem", "constraints_of", "default_bounds",
           "make_evaluator", "make_fitness", "run_loop", "run_model", "run_scenarios", "screen",
           "seed_scalings", "tuning_problem"]

# multiples of a seed's gains tried, largest first: 1e3 down to 1e-3, 1 among them
_SEED_SCALES = np.geomspace(1e3, 1e-3, 49)
GENE_BOUNDS = np.array([[0.0, 1.0]] * 3)


def default_bounds(baseline: PIDGains, paper: PIDGains | None) -> np.ndarray:
    """Bounds of :func:`auvtune.tuning.genes.default_bounds` around the larger of the baseline's
    and the paper's gain, gain by gain."""
    reference = baseline.as_array()
    if paper is not None:
        reference = np.maximum(reference, paper.as_array())
    return gene_default_bounds(reference)


def make_evaluator(model: DiscreteLoop | list[DiscreteLoop], scenarios: Scenarios,
                   settings: RunSettings, simulate: Callable | None = None):
    """``evaluate(gains, record=False) -> (BatchResult, costs by name)``.

    Costs are ``(P, S)``, or ``(P, K, S)`` for a list of ``K`` plants (one call).
    ``simulate(gains, record) -> BatchResult`` replaces the linear evaluator
    (:func:`auvtune.sim.simulate.simulate_batch` of ``model``), e.g. with the nonlinear
    model's (:func:`auvtune.sim.nonlinear.nonlinear_evaluation`); the costs are formed alike.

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
        if simulate is not None:
            result = simulate(gains, record)
        else:
            result = simulate_batch(model, gains, scenarios, record=record,
                                    **settings.simulation_options())
        tv = result.costs["control_tv"]
        effort = effort_term(tv, weight, tv_bound)
        costs = {name: penalised(result.costs[name] + effort, result.diverged,
                                 result.divergence_time, name, scenarios.error_bound, horizon,
                                 extra_bound=2 * weight * tv_bound)
                 for name in COSTS}
        costs["control_tv"] = tv
        return result, costs

    return evaluate


def constraints_of(limits: ConstraintSettings, model: DiscreteLoop | None = None,
                   noise_std: float = 0.0, flown_loop: str | None = None,
                   verdict: CheckSettings | None = None) -> Constraints:
    """The constraints of :mod:`auvtune.tuning.constraints` that the settings set.

    The deployability limits need the sampled loop ``model``: the delay margin at least
    ``min_delay_margin`` times its latency (none without latency), the command's RMS from
    sensor noise of std ``noise_std`` at most ``max_noise_rms`` of its range (none without
    noise). ``flown_loop`` names the loop tuned as flown (``None`` when idealised): the roll
    loop's Ms is then also bounded by ``max_ms_roll``, and with ``verdict_margins`` and the
    verdict's thresholds ``verdict``, Mt and PM by the verdict's WARN levels.
    """
    delay = noise = None
    max_ms = limits.max_ms
    if flown_loop == "roll" and limits.max_ms_roll is not None:
        max_ms = limits.max_ms_roll if max_ms is None else min(max_ms, limits.max_ms_roll)
    if model is not None and limits.min_delay_margin is not None and model.latency:
        delay = limits.min_delay_margin * model.latency * model.dt
    if model is not None and limits.max_noise_rms is not None and noise_std > 0:
        low, high = model.bounds
        noise = limits.max_noise_rms * (high - low) / noise_std
    max_mt, min_pm = limits.max_mt, limits.min_pm
    if flown_loop is not None and limits.verdict_margins and verdict is not None:
        max_mt = verdict.mt if max_mt is None else min(max_mt, verdict.mt)
        min_pm = verdict.pm if min_pm is None else max(min_pm, verdict.pm)
    return Constraints(enabled=limits.enabled, max_ms=max_ms, max_mt=max_mt,
                       min_gm_db=limits.min_gm, min_pm_deg=min_pm,
                       max_recovery_s=limits.max_recovery, min_delay_margin_s=delay,
                       max_noise_gain=noise)


def screen(plant, gains: np.ndarray, settings: RunSettings, constraints: Constraints,
           also: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """What the fitness needs of :func:`auvtune.loop.sampled.constraint_metrics` for a
    population ``gains (P, 3)`` on one prepared plant: only the figures ``constraints``
    limit (and those in ``also``, e.g. an objective), none of an unstable loop (its
    violation is its spectral radius alone), and the spectral radius of none that the
    polynomial test certifies stable."""
    figures = tuple(name for name in FIGURES if name in constraints.figures or name in also)
    pid = run_pid(settings, plant.model.dt)
    metrics = constraint_metrics(plant, gains, pid, figures=figures, stable_only=True,
                                 radius_of_stable=False)
    if constraints.needs_noise or "noise_gain" in also:
        gain = np.full(len(gains), np.nan)
        stable = np.asarray(metrics["stable"], dtype=bool)
        gain[stable] = noise_gain(plant.model, np.atleast_2d(gains)[stable], pid)
        metrics["noise_gain"] = gain
    return metrics


def make_fitness(model: DiscreteLoop, settings: RunSettings, evaluate,
                 constraints: Constraints | None = None):
    """``fitness(gains (P, 3)) -> (P, 2)`` rows ``[violation, cost]`` for the GA.

    The violation (:func:`auvtune.tuning.constraints.violation`) comes from the sampled loop's
    margins of the whole population at once, and the worst scenario's recovery time.
    The feasibility rules never compare the costs of candidates that violate the margin
    constraints, so those are not simulated: their cost is ``inf`` (unless a recovery
    constraint needs every simulation).
    """
    constraints = constraints if constraints is not None else constraints_of(settings.constraints)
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
        return violation(constraints, screen(plant, gains, settings, constraints))

    def fitness(gains: np.ndarray) -> np.ndarray:
        gains = np.atleast_2d(gains)
        if not constraints.enabled:
            cost = cost_of(gains)[1]
            return np.column_stack([np.zeros(cost.size), cost])
        metrics = screen(plant, gains, settings, constraints)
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
    constraints: Constraints = Constraints()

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


def run_loop(vehicle: Vehicle, settings: RunSettings, placement=None) -> LoopPlant:
    """The run's loop plant: its inner loop (``placement``, else the settings'), and the
    command's range and the surge drag as flown unless ``--idealised``."""
    return build_loop(vehicle, settings.loop, placement, inner=settings.inner_loop,
                      flown=settings.flown_limits, quadratic_drag=settings.quadratic_drag)


def run_model(loop: LoopPlant, settings: RunSettings) -> DiscreteLoop:
    """The run's sampled loop plant, with its latency (:func:`auvtune.loop.discrete.discretise`)."""
    return discretise(loop, settings.scenario.dt, settings.latency)


def run_scenarios(loop: LoopPlant, vehicle: Vehicle, settings: RunSettings) -> Scenarios:
    """The run's scenarios, seeded from the run, with the sensor noise of the settings (the
    vehicle file's sensor for the loop's output by default)."""
    return build_scenarios(loop, settings.scenario, vehicle.environment.cruise_speed,
                           np.random.default_rng(settings.seed),
                           noise_std=settings.noise_std(vehicle.sensors.of_loop(loop.name)))


def tuning_problem(vehicle: Vehicle, settings: RunSettings) -> TuningProblem:
    """Build the loop, scenarios, evaluator, fitness, baseline and gene map of a run."""
    loop = run_loop(vehicle, settings)
    simulate = None
    if settings.plant == "nonlinear":  # candidates on the 6-DOF model, same scenarios
        simulate, scenarios = nonlinear_evaluation(vehicle, loop, settings)
    else:
        scenarios = run_scenarios(loop, vehicle, settings)
    model = run_model(loop, settings)
    evaluate = make_evaluator(model, scenarios, settings, simulate)
    disturbed = bool(settings.scenario.currents) or settings.scenario.wave is not None
    baseline = imc_baseline(loop)
    paper = loop.paper_gains(disturbed)
    bounds = (np.array(settings.bounds, dtype=float) if settings.bounds is not None
              else default_bounds(baseline, paper))
    constraints = constraints_of(settings.constraints, model, scenarios.noise_std,
                                 None if settings.idealised else loop.name, settings.verdict)
    return TuningProblem(loop=loop, model=model, scenarios=scenarios, evaluate=evaluate,
                         fitness=make_fitness(model, settings, evaluate, constraints),
                         baseline=baseline, paper=paper, gene_map=GeneMap(bounds),
                         constraints=constraints)
