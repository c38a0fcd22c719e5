"""The GA's local refinement (auvtune.tuning.refine) on problems whose optimum is known in
closed form."""

from __future__ import annotations

import numpy as np
import pytest

from auvtune.tuning.ga import GASettings, run_ga
from auvtune.tuning.refine import refine

BOX = np.array([[0.0, 3.0]] * 2)


def _projection_problem(points: np.ndarray) -> np.ndarray:
    """min (x-2)^2 + (y-2)^2 s.t. x + y <= 2: the optimum is (1, 1), cost 2, the projection
    of (2, 2) on the boundary line, oblique to both coordinates."""
    cost = ((points - 2.0) ** 2).sum(axis=1)
    return np.column_stack([np.maximum(points.sum(axis=1) - 2.0, 0.0), cost])


class _Counter:
    def __init__(self, function):
        self.function, self.points = function, 0

    def __call__(self, points):
        self.points += len(points)
        return self.function(points)


def test_refinement_follows_an_oblique_constraint_boundary_to_the_optimum():
    counted = _Counter(_projection_problem)
    result = refine(counted, BOX, np.array([[0.2, 0.5]]), iterations=40, step=0.05,
                    halvings=12, expand=1.0)
    assert result.fitness[0] == 0.0
    assert result.best == pytest.approx([1.0, 1.0], abs=2e-3)
    assert result.fitness[1] == pytest.approx(2.0, rel=1e-3)
    assert result.evaluations == counted.points  # every point given to evaluate counts


def test_refinement_is_deterministic_and_never_worse_than_its_start():
    starts = np.array([[0.2, 0.5], [1.5, 0.1]])
    first = refine(_projection_problem, BOX, starts, iterations=10, step=0.05, halvings=6,
                   expand=2.0)
    second = refine(_projection_problem, BOX, starts, iterations=10, step=0.05, halvings=6,
                    expand=2.0)
    assert first.best.tolist() == second.best.tolist() and first.fitness == second.fitness
    assert first.evaluations == second.evaluations
    start_costs = _projection_problem(starts)[:, 1]
    assert first.fitness[1] <= start_costs.min()


def test_refinement_keeps_the_best_of_several_starts():
    """Two basins, (x - 0.5)^2 + 0.1 and (x - 2.5)^2, unconstrained: the start in the
    second basin wins, at x = 2.5, cost 0."""

    def two_basins(points):
        x = points[:, 0]
        return np.column_stack([np.zeros(x.size), np.minimum((x - 0.5) ** 2 + 0.1,
                                                             (x - 2.5) ** 2)])

    result = refine(two_basins, np.array([[0.0, 3.0]]), np.array([[0.6], [2.2]]),
                    iterations=30, step=0.02, halvings=4, expand=1.0)
    assert result.best[0] == pytest.approx(2.5, abs=1e-4)
    assert result.fitness[1] == pytest.approx(0.0, abs=1e-8)


def test_ga_with_refinement_counts_its_evaluations_and_can_be_switched_off():
    plain = run_ga(_projection_problem, BOX,
                   GASettings(population=20, generations=5, refine_iterations=0), seed=1)
    assert plain.refine_evaluations == 0
    assert plain.evaluations == sum(entry["evaluations"] for entry in plain.log)
    refined = run_ga(_projection_problem, BOX,
                     GASettings(population=20, generations=5, refine_iterations=30), seed=1)
    assert refined.unrefined_cost == plain.best_cost
    assert refined.evaluations == plain.evaluations + refined.refine_evaluations
    assert refined.best_cost <= plain.best_cost
    # the repair's bisection (6 halvings) leaves a trial point up to 1/32 of a step inside
    # the boundary, which bounds how close the search gets
    distance = [np.abs(result.best - 1.0).max() for result in (plain, refined)]
    assert distance[1] < distance[0] and distance[1] < 2e-2
