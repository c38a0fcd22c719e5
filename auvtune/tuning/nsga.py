"""The multi-objective GA (DEAP): NSGA-II for two objectives, NSGA-III for three, under
Deb's constrained domination.

Candidate ``a`` *constrained-dominates* ``b`` (Deb et al. 2002, IEEE TEC 6(2), sec. VI) when

- ``a`` is feasible (violation 0) and ``b`` is not; or
- both are infeasible and ``a`` has the smaller violation; or
- both are feasible and ``a`` Pareto-dominates ``b`` (no objective worse, one better).

The violation is the single-objective GA's (:mod:`auvtune.tuning.constraints`), so both
algorithms rank the same candidates feasible. An infeasible candidate's objectives are
never compared: they are stored as ``inf`` (most are not even simulated).

Each generation: parents by DEAP's ``selTournamentDCD`` (constrained domination, then the
larger crowding distance), the single-objective GA's operators (bounded SBX crossover per
pair, polynomial mutation per individual, with :class:`~auvtune.tuning.ga.GASettings`'
probabilities and indices), every new individual evaluated in one batch call, then
survival of the best ``population`` of parents and offspring together: ``selNSGA2``
(non-dominated fronts, then crowding distance) or ``selNSGA3`` (fronts, then niching on
``uniform_reference_points``). NSGA-III's normalisation needs finite objectives, so it
runs on the feasible candidates when they fill the population; otherwise every feasible
one survives and the rest are the least violating (what constrained domination gives).
Rank and crowding distance of the survivors are computed from the survivors alone, so
they are a function of the population that a checkpoint stores.

The generations run in :func:`auvtune.tuning.generations.run_generations` (its random
generator lent to DEAP's operators, tournament and niching, its checkpoints and resume), as
the single-objective GA's do; this module is the strategy that the loop runs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from deap import base, tools

from auvtune.errors import ConfigError
from auvtune.tuning.ga import GASettings
from auvtune.tuning.generations import Strategy, run_generations

__all__ = ["ALGORITHMS", "FrontResult", "check_population", "front_ranks", "rank_and_crowding",
           "reference_points", "run_nsga"]

ALGORITHMS = {2: "NSGA-II", 3: "NSGA-III"}


class ConstrainedFitness(base.Fitness):
    """Objectives (all minimised) and the constraint violation, under constrained
    domination (see the module docstring)."""

    weights = (-1.0, -1.0)

    def __init__(self, values=(), violation: float = 0.0) -> None:
        super().__init__(values)
        self.violation = violation
        self.rank = 0
        self.crowding_dist = 0.0

    def dominates(self, other, obj=slice(None)) -> bool:
        if self.violation != other.violation:
            return self.violation < other.violation
        if self.violation > 0:  # infeasible ones compare by violation alone
            return False
        return super().dominates(other, obj)

    # equal objectives with different violations are different fitnesses (DEAP groups
    # individuals by fitness when it sorts them into fronts)
    def __hash__(self) -> int:
        return hash((self.violation, self.wvalues))

    def __eq__(self, other) -> bool:
        return (self.violation, self.wvalues) == (other.violation, other.wvalues)

    def __ne__(self, other) -> bool:
        return not self.__eq__(other)

    def __deepcopy__(self, memo):
        copy_ = self.__class__()
        copy_.wvalues, copy_.violation = self.wvalues, self.violation
        copy_.rank, copy_.crowding_dist = self.rank, self.crowding_dist
        return copy_


class _ThreeObjectiveFitness(ConstrainedFitness):
    weights = (-1.0, -1.0, -1.0)


_FITNESS = {2: ConstrainedFitness, 3: _ThreeObjectiveFitness}


def _individual_class(count: int):
    fitness = _FITNESS[count]

    class Individual(list):
        def __init__(self, values):
            super().__init__(values)
            self.fitness = fitness()

    return Individual


@dataclass(frozen=True)
class FrontResult:
    """The final population: genes ``(P, d)``, ``values`` ``(P, 1 + M)`` rows
    ``[violation, objective, ...]`` (``inf`` objectives for infeasible ones), the rank
    (1 = non-dominated) and crowding distance of each, the per-generation log and the
    number of evaluations."""

    genes: np.ndarray
    values: np.ndarray
    rank: np.ndarray
    crowding: np.ndarray
    log: list[dict]
    evaluations: int


def reference_points(objectives: int, population: int) -> np.ndarray:
    """NSGA-III's reference points: DEAP's ``uniform_reference_points`` with the most
    divisions ``p`` whose ``C(p + M - 1, M - 1)`` points do not outnumber the population
    (Deb & Jain 2014 size the population to the number of points)."""
    divisions = 1
    while math.comb(divisions + objectives, objectives - 1) <= population:
        divisions += 1
    return tools.uniform_reference_points(objectives, divisions)


def rank_and_crowding(individuals: list) -> None:
    """Set ``fitness.rank`` (1 = non-dominated) and ``fitness.crowding_dist`` of each
    individual from its front under constrained domination."""
    for rank, front in enumerate(tools.sortNondominated(individuals, len(individuals)), 1):
        tools.emo.assignCrowdingDist(front)
        for ind in front:
            ind.fitness.rank = rank


def _survivors(pool: list, count: int, points: np.ndarray | None) -> list:
    if points is None:
        return tools.selNSGA2(pool, count)
    feasible = [ind for ind in pool if ind.fitness.violation == 0.0]
    if len(feasible) >= count:
        return tools.selNSGA3(feasible, count, points, nd="standard")
    infeasible = sorted((ind for ind in pool if ind.fitness.violation > 0.0),
                        key=lambda ind: ind.fitness.violation)  # stable: pool order on ties
    return feasible + infeasible[: count - len(feasible)]


def _rows(individuals) -> list[list[float]]:
    return [[*map(float, ind), float(ind.fitness.violation), *map(float, ind.fitness.values)]
            for ind in individuals]


def check_population(settings: GASettings, objectives: int) -> None:
    """Refuse what :func:`run_nsga` cannot run: other than 2 or 3 objectives, or a
    population that is not a multiple of 4 (DEAP's ``selTournamentDCD`` draws fours)."""
    if objectives not in ALGORITHMS:
        raise ConfigError(f"multi-objective tuning takes 2 or 3 objectives, got {objectives}")
    if settings.population % 4:
        raise ConfigError(f"--population must be a multiple of 4 with --objectives (the "
                          f"tournament of {ALGORITHMS[objectives]} draws fours), got "
                          f"{settings.population}")


class _Dominance(Strategy):
    """Tournament on constrained domination and crowding (``selTournamentDCD``), survival of
    the best of parents and offspring together (:func:`_survivors`); the checkpoint keeps
    the feasible non-dominated individuals."""

    def __init__(self, bounds: np.ndarray, settings: GASettings, objectives: int) -> None:
        super().__init__(bounds, settings)
        self.objectives = objectives
        self.individual = _individual_class(objectives)
        self.points = (reference_points(objectives, settings.population) if objectives == 3
                       else None)

    def make(self, genes):
        return self.individual(genes)

    def values(self, evaluated, count):
        values = np.asarray(evaluated, dtype=float)
        if values.shape != (count, 1 + self.objectives):
            raise ValueError(f"evaluate returned shape {values.shape}, expected "
                             f"({count}, {1 + self.objectives})")
        return values

    def assign(self, individual, row):
        violation, *scores = row
        individual.fitness.violation = violation
        individual.fitness.values = scores if violation == 0.0 else [math.inf] * len(scores)

    def select(self, population):
        return [_clone(ind, self.individual)
                for ind in tools.selTournamentDCD(population, len(population))]

    def start(self, population):
        rank_and_crowding(population)

    def survive(self, population, offspring):
        survivors = _survivors(population + offspring, self.settings.population, self.points)
        rank_and_crowding(survivors)
        return survivors

    def summary(self, population):
        feasible = [ind.fitness.values[0] for ind in population if ind.fitness.violation == 0]
        first = np.array(feasible) if feasible else np.array([np.nan])
        return {"best": float(first.min()) if feasible else math.inf,
                "mean": float(first.mean()), "std": float(first.std()),
                "worst": float(first.max()), "feasible": len(feasible),
                "best_violation": min(ind.fitness.violation for ind in population),
                "front_size": len(_front(population))}

    def rows(self, population):
        return _rows(population), _rows(_front(population) or population[:1])

    def restore(self, population, kept):
        genes = len(self.low)
        out = []
        for row in population:
            ind = self.individual(row[:genes])
            ind.fitness.violation = row[genes]
            ind.fitness.values = row[genes + 1:]
            out.append(ind)
        rank_and_crowding(out)
        return out


def _front(population: list) -> list:
    """The feasible non-dominated individuals (rank 1) of ``population``."""
    return [ind for ind in population if ind.fitness.rank == 1 and ind.fitness.violation == 0.0]


def run_nsga(
    evaluate: Callable[[np.ndarray], np.ndarray],
    bounds: np.ndarray,
    objectives: int,
    settings: GASettings,
    seed: int,
    *,
    initial: list[np.ndarray] = (),
    on_generation: Callable[[dict], None] | None = None,
    checkpoint: Callable[[dict], None] | None = None,
    resume: dict | None = None,
) -> FrontResult:
    """Minimise ``objectives`` (2: NSGA-II, 3: NSGA-III) over the box ``bounds``.

    Parameters
    ----------
    evaluate : callable
        Maps a ``(P, d)`` array of candidates to ``(P, 1 + objectives)`` rows
        ``[violation, f_1, ...]`` (violation >= 0, 0 = feasible; objectives finite for
        feasible candidates).
    bounds : (d, 2) ndarray
    objectives : int
        2 or 3.
    settings : GASettings
        Population (a multiple of 4, for the tournament), generations, operator
        probabilities and indices; ``tournament`` and ``elite`` are not used (survival
        of parents and offspring together is elitist).
    seed : int
    initial, on_generation, checkpoint, resume :
        As for :func:`auvtune.tuning.ga.run_ga`. A log record has the single-objective
        GA's keys for the first objective over the feasible candidates, and
        ``front_size``, the number of feasible non-dominated ones. The state has
        ``population`` rows ``[gene, ..., violation, f_1, ...]`` and ``hall_of_fame``
        the rows of its non-dominated feasible ones.
    """
    check_population(settings, objectives)
    strategy = _Dominance(bounds, settings, objectives)
    run = run_generations(strategy, evaluate, seed, initial=initial,
                          on_generation=on_generation, checkpoint=checkpoint, resume=resume)
    population, genes = run.population, len(strategy.low)
    rows = np.array(_rows(population))
    return FrontResult(genes=rows[:, :genes], values=rows[:, genes:],
                       rank=np.array([ind.fitness.rank for ind in population]),
                       crowding=np.array([ind.fitness.crowding_dist for ind in population]),
                       log=run.log, evaluations=run.evaluations)


def _clone(ind, individual):
    copy_ = individual(ind)
    copy_.fitness = ind.fitness.__deepcopy__(None)
    return copy_


def front_ranks(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rank (1 = non-dominated) and crowding distance of rows ``[violation, f_1, ...]``
    under constrained domination, as :func:`run_nsga` computes them."""
    values = np.asarray(values, dtype=float)
    individual = _individual_class(values.shape[1] - 1)
    individuals = []
    for violation, *scores in values.tolist():
        ind = individual([])
        ind.fitness.violation = violation
        ind.fitness.values = scores
        individuals.append(ind)
    rank_and_crowding(individuals)
    return (np.array([ind.fitness.rank for ind in individuals]),
            np.array([ind.fitness.crowding_dist for ind in individuals]))
