"""The generation loop of every GA of auvtune, in the shape of DEAP's ``eaMuPlusLambda``:
a first population, then per generation selection, variation, the evaluation of the new
individuals in one batch call, survival, a log record and a checkpoint.

What differs between the single-objective GA (:mod:`auvtune.tuning.ga`) and the
multi-objective one (:mod:`auvtune.tuning.nsga`) is a :class:`Strategy`: how an individual
is made and given its fitness, how parents are selected, how the next population survives,
what a log record says and what a checkpoint keeps. Variation is common to both (bounded SBX
crossover per pair, polynomial mutation per individual, Deb's operators) and can be
replaced too.

Randomness: DEAP's operators draw from the module ``random`` (and NSGA-III's niching from
``numpy.random``), which other threads of the process (a Dask worker's, say) draw from too;
a run therefore owns a private ``random.Random(seed)`` and lends it to DEAP's modules while
it selects, varies and survives, under a lock (:func:`lend_generator`). The same seed gives
the same result wherever it runs, and the global generators are untouched.

Checkpoints: after every generation the loop gives ``checkpoint`` the whole state as a
JSON-ready dict (:func:`loop_state`); ``resume`` with such a state continues the loop to
exactly the result of an uninterrupted run. GA runs one after another (a joint tuning's)
are checkpointed as one run by :class:`Stages`.
"""

from __future__ import annotations

import random
import threading
import time as clock
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from deap import tools
from deap.tools import crossover, emo, mutation, selection

__all__ = ["LENT_ATTRIBUTES", "Generations", "Stages", "Strategy", "first_population",
           "lend_generator", "loop_state", "run_generations"]

# The module attributes of DEAP that its operators draw through (DEAP 1.4): ``random`` in
# the operator modules, ``numpy`` (for ``numpy.random.shuffle``) in ``emo``.
LENT_ATTRIBUTES = ((crossover, "random"), (mutation, "random"), (selection, "random"),
                   (emo, "random"), (emo, "numpy"))
_LENDING = threading.Lock()


class _NumpyDrawingFrom:
    """``numpy`` as DEAP's ``emo`` module sees it, with ``random.shuffle`` from ``rng``."""

    def __init__(self, rng: random.Random) -> None:
        self.random = type("_Shuffle", (), {"shuffle": staticmethod(rng.shuffle)})

    def __getattr__(self, name: str):
        return getattr(np, name)


@contextmanager
def lend_generator(rng: random.Random) -> Iterator[None]:
    """Make DEAP's operators, selections and NSGA-III's niching draw from ``rng``.

    One lender at a time per process (a lock); the modules' own attributes are put back on
    leaving, also on an exception.

    Raises
    ------
    AttributeError
        If DEAP no longer has one of :data:`LENT_ATTRIBUTES` (its internals moved).
    """
    lent = {"random": rng, "numpy": _NumpyDrawingFrom(rng)}
    with _LENDING:
        saved = [getattr(module, name) for module, name in LENT_ATTRIBUTES]
        for module, name in LENT_ATTRIBUTES:
            setattr(module, name, lent[name])
        try:
            yield
        finally:
            for (module, name), original in zip(LENT_ATTRIBUTES, saved, strict=True):
                setattr(module, name, original)


def first_population(initial, bounds: np.ndarray, size: int, rng: random.Random,
                     make: Callable) -> list:
    """The first population: the seeds clipped to ``bounds`` (at most ``size`` of them),
    then individuals drawn uniformly within ``bounds`` from ``rng``; ``make`` builds one."""
    low, up = bounds[:, 0].tolist(), bounds[:, 1].tolist()
    population = [make(np.clip(ind, bounds[:, 0], bounds[:, 1]).tolist())
                  for ind in initial][:size]
    while len(population) < size:
        population.append(make([rng.uniform(lo, hi) for lo, hi in zip(low, up, strict=True)]))
    return population


def loop_state(generation: int, population: list, kept: list, log: list, evaluations: int,
               rng: random.Random) -> dict:
    """A checkpoint of the loop: what :func:`run_generations` resumes from.

    ``population`` and ``kept`` (the hall of fame, or the front) are a strategy's rows.
    """
    version, internal, gauss = rng.getstate()
    return {"generation": generation, "population": population, "hall_of_fame": kept,
            "log": log, "evaluations": evaluations,
            "random_state": [version, list(internal), gauss]}


class Strategy:
    """What a kind of GA plugs into :func:`run_generations`.

    Subclasses define how an individual is made (:meth:`make`) and given its fitness
    (:meth:`values`, :meth:`assign`), the selection of parents, the survival, the log record
    and the checkpoint's rows. The variation is bounded SBX crossover and polynomial
    mutation with the settings' probabilities and indices.

    Parameters
    ----------
    bounds : (d, 2) ndarray
    settings : GASettings
        Population, generations, operator probabilities and distribution indices.
    """

    def __init__(self, bounds: np.ndarray, settings) -> None:
        self.bounds = np.asarray(bounds, dtype=float)
        self.settings = settings
        self.low, self.up = self.bounds[:, 0].tolist(), self.bounds[:, 1].tolist()

    def make(self, genes: list[float]):
        """A new individual of ``genes``, without a fitness."""
        raise NotImplementedError

    def values(self, evaluated: np.ndarray, count: int) -> np.ndarray:
        """The ``count`` rows of fitness values from the evaluator's answer (checked)."""
        raise NotImplementedError

    def assign(self, individual, row: list[float]) -> None:
        """Give ``individual`` the fitness of one row of :meth:`values`."""
        raise NotImplementedError

    def select(self, population: list) -> list:
        """Copies of the parents of the next generation, as many as the population."""
        raise NotImplementedError

    def vary(self, offspring: list, rng: random.Random) -> None:
        """SBX crossover of consecutive pairs, then polynomial mutation, in place (DEAP's
        ``varAnd``); a changed individual loses its fitness."""
        settings = self.settings
        for first, second in zip(offspring[::2], offspring[1::2], strict=False):
            if rng.random() < settings.crossover_prob:
                tools.cxSimulatedBinaryBounded(first, second, settings.eta_crossover,
                                               self.low, self.up)
                del first.fitness.values, second.fitness.values
        for ind in offspring:
            if rng.random() < settings.mutation_prob:
                tools.mutPolynomialBounded(ind, settings.eta_mutation, self.low, self.up,
                                           1.0 / len(self.low))
                del ind.fitness.values

    def start(self, population: list) -> None:
        """Note the evaluated first population (a hall of fame, ranks)."""

    def survive(self, population: list, offspring: list) -> list:
        """The next population from the parents and the evaluated offspring."""
        raise NotImplementedError

    def summary(self, population: list) -> dict:
        """A log record's figures of ``population`` (beside generation and evaluations)."""
        raise NotImplementedError

    def rows(self, population: list) -> tuple[list, list]:
        """The checkpoint's rows of the population and of what the strategy keeps."""
        raise NotImplementedError

    def restore(self, population: list, kept: list) -> list:
        """The population of checkpoint rows (:meth:`rows`); restores what is kept too."""
        raise NotImplementedError


@dataclass(frozen=True)
class Generations:
    """The last population, the log (one record per generation) and the evaluations."""

    population: list
    log: list[dict]
    evaluations: int


def _assess(strategy: Strategy, evaluate: Callable, individuals: list) -> int:
    """Evaluate, in one call, the individuals without a fitness; how many they were."""
    pending = [ind for ind in individuals if not ind.fitness.valid]
    if pending:
        values = strategy.values(evaluate(np.array(pending, dtype=float)), len(pending))
        for ind, row in zip(pending, values.tolist(), strict=True):
            strategy.assign(ind, row)
    return len(pending)


def run_generations(
    strategy: Strategy,
    evaluate: Callable[[np.ndarray], np.ndarray],
    seed: int,
    *,
    initial: list[np.ndarray] = (),
    on_generation: Callable[[dict], None] | None = None,
    checkpoint: Callable[[dict], None] | None = None,
    resume: dict | None = None,
) -> Generations:
    """Run ``strategy``'s GA for its settings' generations after the first population.

    Parameters
    ----------
    strategy : Strategy
    evaluate : callable
        Maps a ``(P, d)`` array of candidates to what :meth:`Strategy.values` takes.
    seed : int
        Seed of the run's private generator.
    initial : list of ndarray
        Individuals placed in the first population (clipped into the bounds).
    on_generation : callable, optional
        Called with each generation's log record: ``generation``, ``evaluations`` (of that
        generation), then the strategy's :meth:`~Strategy.summary`.
    checkpoint : callable, optional
        Called after each generation with the loop's whole state (:func:`loop_state`).
    resume : dict, optional
        A state given to ``checkpoint`` earlier: the loop continues from it.
    """
    rng = random.Random(seed)
    log: list[dict] = []

    def record(generation: int, count: int) -> None:
        entry = {"generation": generation, "evaluations": count,
                 **strategy.summary(population)}
        log.append(entry)
        if on_generation is not None:
            on_generation(entry)
        if checkpoint is not None:
            checkpoint(loop_state(generation, *strategy.rows(population), log, evaluations,
                                  rng))

    if resume is None:
        population = first_population(initial, strategy.bounds, strategy.settings.population,
                                      rng, strategy.make)
        evaluations = count = _assess(strategy, evaluate, population)
        strategy.start(population)
        record(0, count)
        first = 1
    else:
        population = strategy.restore(resume["population"], resume["hall_of_fame"])
        log.extend(resume["log"])
        evaluations = int(resume["evaluations"])
        version, internal, gauss = resume["random_state"]
        rng.setstate((version, tuple(internal), gauss))
        first = int(resume["generation"]) + 1
    for generation in range(first, strategy.settings.generations + 1):
        with lend_generator(rng):
            offspring = strategy.select(population)
            strategy.vary(offspring, rng)
        evaluations += (count := _assess(strategy, evaluate, offspring))
        with lend_generator(rng):  # NSGA-III's niching draws
            population = strategy.survive(population, offspring)
        record(generation, count)
    return Generations(population=population, log=log, evaluations=evaluations)


class Stages:
    """GA runs one after another (a joint tuning's stages), checkpointed and resumed as one.

    After every generation of a stage, ``checkpoint`` gets ``{"stage": name, "ga": that
    stage's loop state, "done": {stage: its result}}`` for the finished stages, a result
    being the GA's best genes, log, evaluations, best violation, the stage's seconds and
    notes. ``resume``, such a state, gives the finished stages' results back and continues
    the interrupted stage from its loop state; ``on_stage`` is called with the name of each
    stage that runs.
    """

    def __init__(self, checkpoint: Callable[[dict], None] | None = None,
                 resume: dict | None = None,
                 on_stage: Callable[[str], None] | None = None) -> None:
        self.checkpoint, self.resume, self.on_stage = checkpoint, resume, on_stage
        self.done: dict[str, dict] = dict(resume["done"]) if resume else {}

    def run(self, name: str, run: Callable[[Callable | None, dict | None], tuple]) -> dict:
        """Stage ``name``'s result: from the checkpoint if it finished, else from
        ``run(checkpoint, resume) -> (GAResult, notes)`` with the stage's checkpoint
        callback and the loop state to resume from (None: from the start)."""
        if name in self.done:
            return self.done[name]
        if self.on_stage is not None:
            self.on_stage(name)
        started = clock.perf_counter()
        saving = None if self.checkpoint is None else (
            lambda state: self.checkpoint({"stage": name, "ga": state, "done": dict(self.done)}))
        resume = self.resume["ga"] if self.resume and self.resume["stage"] == name else None
        ga, notes = run(saving, resume)
        self.done[name] = {"best": [float(g) for g in ga.best], "log": ga.log,
                           "evaluations": ga.evaluations,
                           "best_violation": float(ga.best_violation),
                           "seconds": clock.perf_counter() - started, "notes": notes}
        return self.done[name]
