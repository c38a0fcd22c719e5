"""The single-objective genetic algorithm: tournament selection, bounded SBX crossover,
polynomial mutation, elitism through a hall of fame, then a deterministic local refinement of
the best individual (:mod:`auvtune.tuning.refine`).

The generations run in :func:`auvtune.tuning.generations.run_generations` (its random
generator lent to DEAP, its checkpoints and resume); this module is the strategy that the
loop runs. Each generation's new individuals are evaluated in one batch call, so the whole
population is simulated together (:mod:`auvtune.sim.simulate`).

Constraints follow Deb's feasibility rules through a lexicographic fitness
``(violation, cost)``, both minimised: DEAP compares fitnesses tuple by tuple, so a feasible
individual (violation 0) beats every infeasible one, feasible ones compare by cost and
infeasible ones by their violation. Tournament selection, the hall of fame and elitism all
use that order; no penalty weight trades violation against cost.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from deap import base, tools

from auvtune.errors import ConfigError
from auvtune.tuning.generations import Strategy, run_generations
from auvtune.tuning.refine import refine

__all__ = ["FeasibilityFitness", "GASettings", "GAResult", "run_ga"]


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
    refine_iterations : int
        Iterations of the local refinement of the best individual after the last
        generation (:mod:`auvtune.tuning.refine`); 0: none.
    refine_step, refine_expand : float
        Its first step (a fraction of each variable's range) and the factor on the step
        after a successful iteration.
    refine_halvings : int
        Bisection steps with which it repairs an infeasible trial point.
    refine_starts : int
        It searches from this many of the GA's best and the seeds, the best first.
    """

    population: int  # the run's settings hold the defaults (auvtune.settings.GAOptions)
    generations: int
    crossover_prob: float = 0.9
    mutation_prob: float = 0.4
    eta_crossover: float = 15.0
    eta_mutation: float = 20.0
    tournament: int = 3
    elite: int = 2
    refine_iterations: int = 20
    refine_step: float = 0.02
    refine_expand: float = 1.0
    refine_halvings: int = 6
    refine_starts: int = 2

    def __post_init__(self) -> None:
        if self.population < 4:
            raise ConfigError(f"--population must be >= 4, got {self.population}")
        if self.generations < 1:
            raise ConfigError(f"--generations must be >= 1, got {self.generations}")
        if not 0 <= self.elite < self.population:
            raise ConfigError(f"elite must be in [0, population), got {self.elite}")
        if self.refine_iterations < 0 or self.refine_halvings < 0 or self.refine_starts < 1:
            raise ConfigError("refine_iterations and refine_halvings must be >= 0 and "
                              "refine_starts >= 1")
        if not (0 < self.refine_step <= 1 and self.refine_expand >= 1):
            raise ConfigError("refine_step must be in (0, 1] and refine_expand >= 1")


@dataclass(frozen=True)
class GAResult:
    """Best gains, their cost, the per-generation log and the number of evaluations."""

    best: np.ndarray
    best_cost: float
    log: list[dict]
    evaluations: int
    best_violation: float = 0.0
    refine_evaluations: int = 0  # of ``evaluations``, those of the local refinement
    unrefined_cost: float = float("nan")  # the GA's best cost before the refinement


def _fitnesses(values: np.ndarray, count: int) -> np.ndarray:
    """``(P, 2)`` rows ``[violation, cost]`` from an evaluator's ``(P,)`` or ``(P, 2)``."""
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = np.column_stack([np.zeros(values.size), values])
    if values.shape != (count, 2):
        raise ValueError(f"evaluate returned shape {values.shape}, expected ({count},) "
                         f"or ({count}, 2)")
    return values


def _rows(individuals) -> list[list[float]]:
    return [[*map(float, ind), *map(float, ind.fitness.values)] for ind in individuals]


class _Elitist(Strategy):
    """Tournament selection, then the worst offspring replaced by the hall of fame's best
    ``elite``; the checkpoint keeps the hall of fame."""

    def __init__(self, bounds: np.ndarray, settings: GASettings) -> None:
        super().__init__(bounds, settings)
        self.hall = tools.HallOfFame(max(settings.elite, 1))

    def make(self, genes):
        return _Individual(genes)

    def values(self, evaluated, count):
        return _fitnesses(evaluated, count)

    def assign(self, individual, row):
        individual.fitness.values = (row[0], row[1])

    def select(self, population):
        chosen = tools.selTournament(population, len(population),
                                     tournsize=self.settings.tournament)
        return [copy.deepcopy(ind) for ind in chosen]

    def start(self, population):
        self.hall.update(population)

    def survive(self, population, offspring):
        elite = self.settings.elite
        if elite:
            offspring.sort(key=lambda ind: ind.fitness.values)  # feasibility rules order
            offspring[-elite:] = [copy.deepcopy(ind) for ind in self.hall[:elite]]
        self.hall.update(offspring)
        return offspring

    def summary(self, population):
        values = np.array([ind.fitness.values for ind in population])
        best = max(population, key=lambda ind: ind.fitness)
        costs = values[np.isfinite(values[:, 1]), 1]  # inf: not simulated (infeasible)
        if costs.size == 0:
            costs = np.array([np.nan])
        return {"best": float(best.fitness.values[1]),
                "mean": float(costs.mean()), "std": float(costs.std()),
                "worst": float(costs.max()),
                "feasible": int(np.count_nonzero(values[:, 0] == 0.0)),
                "best_violation": float(best.fitness.values[0])}

    def rows(self, population):
        return _rows(population), _rows(self.hall)

    def restore(self, population, kept):
        # DEAP inserts an individual before those of equal fitness, so inserting from the
        # last row to the first rebuilds the order an uninterrupted run had (``update``
        # would reverse ties)
        self.hall.clear()
        for ind in reversed(self._individuals(kept)):
            self.hall.insert(ind)
        return self._individuals(population)

    @staticmethod
    def _individuals(rows: list) -> list[_Individual]:
        """Individuals from ``[gene, ..., violation, cost]`` rows of a checkpoint."""
        out = []
        for row in rows:
            ind = _Individual(row[:-2])
            ind.fitness.values = (row[-2], row[-1])
            out.append(ind)
        return out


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
    violation: Callable[[np.ndarray], np.ndarray] | None = None,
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
    violation : callable, optional
        The violations ``(P,)`` alone of ``(P, d)`` candidates, cheaper than ``evaluate``;
        the local refinement's repair uses it (:func:`auvtune.tuning.refine.refine`).
    """
    strategy = _Elitist(bounds, settings)
    run = run_generations(strategy, evaluate, seed, initial=initial,
                          on_generation=on_generation, checkpoint=checkpoint, resume=resume)
    best = strategy.hall[0]
    best_violation, cost = best.fitness.values
    if settings.refine_iterations == 0:
        return GAResult(best=np.array(best, dtype=float), best_cost=cost, log=run.log,
                        evaluations=run.evaluations, best_violation=best_violation,
                        unrefined_cost=cost)
    return _refined(evaluate, strategy.bounds, settings, best, initial, violation, run)


def _refined(evaluate, bounds, settings: GASettings, best, initial, violation,
             run) -> GAResult:
    """The local refinement after the last generation, its record appended to the log."""
    # from the GA's best and the best seeds: a seed (a feasible multiple of a known gain
    # set) can lie in a better basin than the one the population converged to
    starts = np.vstack([np.array(best, dtype=float), *[np.asarray(i, float) for i in initial]])
    refined = refine(lambda points: _fitnesses(evaluate(points), len(points)), bounds, starts,
                     iterations=settings.refine_iterations, step=settings.refine_step,
                     halvings=settings.refine_halvings, expand=settings.refine_expand,
                     keep=settings.refine_starts, violation=violation)
    # the refinement is the log's last row (generation G + 1), so the log's last best is the
    # GA's answer; it has no population, hence no mean, std or worst
    log = [*run.log, {"generation": settings.generations + 1,
                      "evaluations": refined.evaluations,
                      "best": float(refined.fitness[1]), "mean": math.nan, "std": math.nan,
                      "worst": math.nan, "feasible": int(refined.fitness[0] == 0.0),
                      "best_violation": float(refined.fitness[0])}]
    return GAResult(best=refined.best, best_cost=refined.fitness[1], log=log,
                    evaluations=run.evaluations + refined.evaluations,
                    best_violation=refined.fitness[0], refine_evaluations=refined.evaluations,
                    unrefined_cost=best.fitness.values[1])
