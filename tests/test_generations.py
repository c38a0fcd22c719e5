"""The generation loop (auvtune.tuning.generations): a strategy of its own plugged in, its
checkpoints and resume, and its random generator lent to DEAP.

DEAP's operators draw from module attributes (``random`` in its operator modules, ``numpy``
in ``emo``); a run lends its private generator by replacing them. These tests fail if DEAP
moves the operators or the attributes (a new DEAP release), instead of a run quietly drawing
from the process's global generators again.
"""

import copy
import json
import random

import numpy as np
import pytest
from deap import base, tools
from deap.tools import crossover, emo, mutation, selection

from auvtune.tuning.ga import GASettings
from auvtune.tuning.generations import (
    LENT_ATTRIBUTES,
    Strategy,
    lend_generator,
    run_generations,
)


class _Fitness(base.Fitness):
    weights = (-1.0, -1.0)


class _Individual(list):
    def __init__(self, values, scores):
        super().__init__(values)
        self.fitness = _Fitness(scores)
        self.fitness.crowding_dist = 0.0


def _population(count: int = 12) -> list[_Individual]:
    # every pair of the 12 has different scores, some dominate others
    return [_Individual([0.1 * i, 0.2], ((i * 7) % 12, (i * 5) % 12)) for i in range(count)]


# each operator of the GAs, as a run calls it, returning what it made from the draws
def _sbx():
    first, second = [0.1, 0.5, 0.9], [0.8, 0.2, 0.4]
    tools.cxSimulatedBinaryBounded(first, second, 15.0, [0.0] * 3, [1.0] * 3)
    return first + second


def _polynomial():
    ind = [0.1, 0.5, 0.9]
    tools.mutPolynomialBounded(ind, 20.0, [0.0] * 3, [1.0] * 3, 1.0)
    return ind


def _tournament():
    return [tuple(ind) for ind in tools.selTournament(_population(), 12, tournsize=3)]


def _tournament_dcd():
    return [tuple(ind) for ind in tools.selTournamentDCD(_population(), 12)]


OPERATORS = {"cxSimulatedBinaryBounded": (_sbx, crossover),
             "mutPolynomialBounded": (_polynomial, mutation),
             "selTournament": (_tournament, selection),
             "selTournamentDCD": (_tournament_dcd, emo)}


def test_deap_draws_through_the_attributes_that_are_lent():
    for module, name in LENT_ATTRIBUTES:
        assert hasattr(module, name), f"{module.__name__}.{name} is gone"
    assert (crossover.random, mutation.random, selection.random, emo.random) == (random,) * 4
    assert emo.numpy is np
    # the operators the GAs call live in the modules whose attributes are lent
    for name, (_, module) in OPERATORS.items():
        assert getattr(tools, name).__module__ == module.__name__, name
    assert tools.selNSGA3.__module__ == emo.__name__


@pytest.mark.parametrize("name", list(OPERATORS))
def test_a_lent_generator_drives_the_operator_as_the_global_one_would(name):
    """The operator with the global ``random`` seeded 5 (DEAP's own way) gives what it gives
    with ``random.Random(5)`` lent while the global generator is elsewhere, which the lent
    run leaves untouched."""
    operator, _ = OPERATORS[name]
    saved = random.getstate()
    try:
        random.seed(5)
        expected = operator()
        random.seed(99)
        before = random.getstate()
        rng = random.Random(5)
        with lend_generator(rng):
            lent = operator()
        assert random.getstate() == before
        assert lent == expected
        assert rng.getstate() != random.Random(5).getstate()  # it drew from the lent one
    finally:
        random.setstate(saved)


def test_nsga3_niching_draws_from_the_lent_generator_not_numpys():
    points = tools.uniform_reference_points(2, 4)

    def survivors(seed: int):
        rng = random.Random(seed)
        # numpy's legacy global generator: what ``numpy.random.shuffle`` would draw from
        numpy_state = np.random.get_state()  # noqa: NPY002
        with lend_generator(rng):
            chosen = tools.selNSGA3(_population(), 5, points, nd="standard")
        after = np.random.get_state()  # noqa: NPY002
        assert after[0] == numpy_state[0] and np.array_equal(after[1], numpy_state[1])
        assert after[2:] == numpy_state[2:]
        assert rng.getstate() != random.Random(seed).getstate()  # the niching drew
        return [tuple(ind) for ind in chosen]

    assert survivors(3) == survivors(3)


def test_the_originals_are_back_after_lending_even_on_an_error():
    with pytest.raises(RuntimeError), lend_generator(random.Random(1)):
        assert crossover.random is not random
        raise RuntimeError
    assert (crossover.random, mutation.random, selection.random, emo.random) == (random,) * 4
    assert emo.numpy is np


def test_lending_refuses_a_deap_whose_attribute_moved(monkeypatch):
    monkeypatch.delattr(emo, "numpy")
    with pytest.raises(AttributeError), lend_generator(random.Random(1)):
        pass
    assert crossover.random is random  # nothing was replaced


class _Cost(base.Fitness):
    weights = (-1.0,)


class _Point(list):
    def __init__(self, genes):
        super().__init__(genes)
        self.fitness = _Cost()


class _Truncation(Strategy):
    """(mu + lambda) on one cost: random parents, the best of parents and offspring
    survive; the checkpoint keeps the best."""

    def make(self, genes):
        return _Point(genes)

    def values(self, evaluated, count):
        return np.asarray(evaluated, dtype=float).reshape(count, 1)

    def assign(self, individual, row):
        individual.fitness.values = tuple(row)

    def select(self, population):
        return [copy.deepcopy(ind) for ind in tools.selRandom(population, len(population))]

    def survive(self, population, offspring):
        pool = population + offspring
        return sorted(pool, key=lambda ind: ind.fitness.values)[:len(population)]

    def summary(self, population):
        return {"best": min(ind.fitness.values[0] for ind in population)}

    def rows(self, population):
        rows = [[*ind, *ind.fitness.values] for ind in population]
        return rows, rows[:1]

    def restore(self, population, kept):
        out = []
        for row in population:
            ind = _Point(row[:-1])
            ind.fitness.values = (row[-1],)
            out.append(ind)
        return out


def _sphere(points: np.ndarray) -> np.ndarray:
    return ((points - 0.3) ** 2).sum(axis=1)


def _run(**kwargs):
    settings = GASettings(population=8, generations=6)
    return run_generations(_Truncation(np.array([[-1.0, 1.0]] * 3), settings), _sphere, 11,
                           **kwargs)


def test_a_strategy_of_its_own_runs_and_resumes_from_every_checkpoint_to_the_same_end():
    global_state = random.getstate()
    states = []
    whole = _run(checkpoint=lambda state: states.append(json.loads(json.dumps(state))))
    assert random.getstate() == global_state  # the run drew from its own generator only
    assert [entry["generation"] for entry in whole.log] == list(range(7))
    assert [state["generation"] for state in states] == list(range(7))
    # 8 individuals in the first generation; crossover 0.9 per pair and mutation 0.4 each
    # leave few offspring unchanged, and only the changed ones are evaluated
    assert whole.log[0]["evaluations"] == 8
    assert whole.evaluations == sum(entry["evaluations"] for entry in whole.log)
    bests = [entry["best"] for entry in whole.log]
    assert bests == sorted(bests, reverse=True)  # truncation survival never loses the best
    assert bests[-1] < bests[0]
    for state in states:
        resumed = _run(resume=state)
        assert resumed.log == whole.log
        assert resumed.evaluations == whole.evaluations
        assert [list(ind) for ind in resumed.population] == [list(i) for i in whole.population]
    assert [list(ind) for ind in _run().population] == [list(i) for i in whole.population]
