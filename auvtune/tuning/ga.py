"""The genetic algorithm (DEAP): bounded SBX crossover, polynomial mutation, tournament
selection, elitism through a hall of fame. DEAP is imported only here.

Each generation's new individuals are evaluated in one batch call, so the whole
population is simulated together (:mod:`auvtune.sim.simulate`). DEAP's operators draw from
the global ``random`` module, which other threads of the process (a Dask worker's, say)
draw from too; a run therefore owns a private ``random.Random(seed)`` and lends it to
DEAP's operator modules only while it selects and varies, under a lock (DEAP issue #75).
The same seed gives the same result wherever it runs, and the global state is untouched.

Constraints follow Deb's feasibility rules through a lexicographic fitness
``(violation, cost)``, both minimised: DEAP compares fitnesses tuple by tuple, so a feasible
individual (violation 0) beats every infeasible one, feasible ones compare by cost and
infeasible ones by their violation. Tournament selection, the hall of fame and elitism all
use that order; no penalty weight trades violation against cost.
"""

from __future__ import annotations

import random
import threading
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from deap import base, tools
from deap.tools import crossover, mutation, selection

from auvtune.errors import ConfigError

__all__ = ["FeasibilityFitness", "GASettings", "GAResult", "run_ga"]


_OPERATOR_MODULES = (crossover, mutation, selection)
_OPERATOR_LOCK = threading.Lock()


@contextmanager
def _operators_drawing_from(rng: random.Random):
    """Make DEAP's operators draw from ``rng`` (one GA at a time per process)."""
    with _OPERATOR_LOCK:
        saved = [module.random for module in _OPERATOR_MODULES]
        for module in _OPERATOR_MODULES:
            module.random = rng
        try:
            yield
        finally:
            for module, original in zip(_OPERATOR_MODULES, saved, strict=True):
                module.random = original


class FeasibilityFitness(base.Fitness):
    """``(violation, cost)``, compared lexicographically, both minimised."""

    weights = (-1.0, -1.0)


class _Individual(list):
    """A gain vector with its fitness (defined here rather than through deap.creator)."""

    def __init__(self, values):
        super().__init__(values)
        self.fitness = FeasibilityFitness()


@dataclass(frozen=True)
class GASettings:
    """GA parameters.

    Attributes
    ----------
    population : int
        Individuals per generation (>= 4).
    generations : int
        Generations after the initial one (>= 1).
    crossover_prob, mutation_prob : float
        Probabilities of SBX crossover per pair and polynomial mutation per individual.
    eta_crossover, eta_mutation : float
        Distribution indices of SBX and polynomial mutation (Deb).
    tournament : int
        Tournament size of selection.
    elite : int
        Best individuals carried unchanged into the next generation.
    """

    population: int  # the run's settings hold the defaults (auvtune.settings.GAOptions)
    generations: int
    crossover_prob: float = 0.9
    mutation_prob: float = 0.4
    eta_crossover: float = 15.0
    eta_mutation: float = 20.0
    tournament: int = 3
    elite: int = 2

    def __post_init__(self) -> None:
        if self.population < 4:
            raise ConfigError(f"--population must be >= 4, got {self.population}")
        if self.generations < 1:
            raise ConfigError(f"--generations must be >= 1, got {self.generations}")
        if not 0 <= self.elite < self.population:
            raise ConfigError(f"elite must be in [0, population), got {self.elite}")


@dataclass(frozen=True)
class GAResult:
    """Best gains, their cost, the per-generation log and the number of evaluations."""

    best: np.ndarray
    best_cost: float
    log: list[dict]
    evaluations: int
    best_violation: float = 0.0


def _individuals(rows: list) -> list[_Individual]:
    """Individuals from ``[gene, ..., violation, cost]`` rows of a checkpoint."""
    out = []
    for row in rows:
        ind = _Individual(row[:-2])
        ind.fitness.values = (row[-2], row[-1])
        out.append(ind)
    return out


def _rows(individuals) -> list[list[float]]:
    return [[*map(float, ind), *map(float, ind.fitness.values)] for ind in individuals]


def _fitnesses(values: np.ndarray, count: int) -> np.ndarray:
    """``(P, 2)`` rows ``[violation, cost]`` from an evaluator's ``(P,)`` or ``(P, 2)``."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = np.column_stack([np.zeros(values.size), values])
    if values.shape != (count, 2):
        raise ValueError(f"evaluate returned shape {values.shape}, expected ({count},) "
                         f"or ({count}, 2)")
    return values


def run_ga(
    evaluate: Callable[[np.ndarray], np.ndarray],
    bounds: np.ndarray,
    settings: GASettings,
    seed: int,
    *,
    initial: list[np.ndarray] = (),
    on_generation: Callable[[dict], None] | None = None,
    checkpoint: Callable[[dict], None] | None = None,
    resume: dict | None = None,
) -> GAResult:
    """Minimise ``evaluate`` over the box ``bounds``.

    Parameters
    ----------
    evaluate : callable
        Maps a ``(P, d)`` array of candidates to their ``(P,)`` finite costs, or to
        ``(P, 2)`` rows ``[violation, cost]`` (violation >= 0, 0 = feasible) for a
        constrained problem.
    bounds : (d, 2) ndarray
        Lower and upper bound of each variable.
    settings : GASettings
    seed : int
    initial : list of ndarray
        Individuals placed in the initial population (clipped into the bounds).
    on_generation : callable, optional
        Called with each generation's log record: best (cost of the best individual by
        the feasibility rules), mean, std and worst of the finite costs (an evaluator may
        leave an infeasible candidate's cost at ``inf``), the number of feasible
        individuals, the best individual's violation.
    checkpoint : callable, optional
        Called after each generation with the GA's whole state as a JSON-ready dict
        (population, hall of fame, log, evaluations, ``random`` state).
    resume : dict, optional
        A state given to ``checkpoint`` earlier: the run continues from it and reaches
        exactly the result of an uninterrupted run.
    """
    bounds = np.asarray(bounds, dtype=float)
    low, up = bounds[:, 0].tolist(), bounds[:, 1].tolist()
    rng = random.Random(seed)
    toolbox = base.Toolbox()
    toolbox.register("mate", tools.cxSimulatedBinaryBounded, eta=settings.eta_crossover,
                     low=low, up=up)
    toolbox.register("mutate", tools.mutPolynomialBounded, eta=settings.eta_mutation,
                     low=low, up=up, indpb=1.0 / len(low))
    toolbox.register("select", tools.selTournament, tournsize=settings.tournament)

    hall = tools.HallOfFame(max(settings.elite, 1))
    log: list[dict] = []
    evaluations = 0

    def assess(individuals) -> int:
        pending = [ind for ind in individuals if not ind.fitness.valid]
        if pending:
            values = _fitnesses(evaluate(np.array(pending, dtype=float)), len(pending))
            for ind, (violation, cost) in zip(pending, values, strict=True):
                ind.fitness.values = (float(violation), float(cost))
        return len(pending)

    def record(generation: int, count: int) -> None:
        values = np.array([ind.fitness.values for ind in population])
        best = max(population, key=lambda ind: ind.fitness)
        costs = values[np.isfinite(values[:, 1]), 1]  # inf: not simulated (infeasible)
        if costs.size == 0:
            costs = np.array([np.nan])
        entry = {"generation": generation, "evaluations": count,
                 "best": float(best.fitness.values[1]),
                 "mean": float(costs.mean()), "std": float(costs.std()),
                 "worst": float(costs.max()),
                 "feasible": int(np.count_nonzero(values[:, 0] == 0.0)),
                 "best_violation": float(best.fitness.values[0])}
        log.append(entry)
        if on_generation is not None:
            on_generation(entry)

    def save(generation: int) -> None:
        if checkpoint is not None:
            version, internal, gauss = rng.getstate()
            checkpoint({"generation": generation, "population": _rows(population),
                        "hall_of_fame": _rows(hall), "log": log,
                        "evaluations": evaluations,
                        "random_state": [version, list(internal), gauss]})

    if resume is None:
        population = [_Individual(np.clip(ind, bounds[:, 0], bounds[:, 1]).tolist())
                      for ind in initial][: settings.population]
        while len(population) < settings.population:
            population.append(_Individual(
                [rng.uniform(lo, hi) for lo, hi in zip(low, up, strict=True)]))
        evaluations += (count := assess(population))
        hall.update(population)
        record(0, count)
        save(0)
        first = 1
    else:
        population = _individuals(resume["population"])
        hall.update(_individuals(resume["hall_of_fame"]))
        log.extend(resume["log"])
        evaluations = int(resume["evaluations"])
        version, internal, gauss = resume["random_state"]
        rng.setstate((version, tuple(internal), gauss))
        first = int(resume["generation"]) + 1
    for generation in range(first, settings.generations + 1):
        with _operators_drawing_from(rng):
            offspring = [toolbox.clone(ind)
                         for ind in toolbox.select(population, len(population))]
            for first, second in zip(offspring[::2], offspring[1::2], strict=False):
                if rng.random() < settings.crossover_prob:
                    toolbox.mate(first, second)
                    del first.fitness.values, second.fitness.values
            for ind in offspring:
                if rng.random() < settings.mutation_prob:
                    toolbox.mutate(ind)
                    del ind.fitness.values
        evaluations += (count := assess(offspring))
        if settings.elite:
            offspring.sort(key=lambda ind: ind.fitness.values)  # feasibility rules order
            offspring[-settings.elite:] = [toolbox.clone(ind)
                                           for ind in hall[: settings.elite]]
        population = offspring
        hall.update(population)
        record(generation, count)
        save(generation)
    best = hall[0]
    return GAResult(best=np.array(best, dtype=float), best_cost=best.fitness.values[1],
                    log=log, evaluations=evaluations, best_violation=best.fitness.values[0])
