"""Local refinement of the GA's best candidate: a pattern search in the GA's variables under
the same feasibility rules, with infeasible trial points repaired onto the constraint
boundary.

Why: with the default constraint (Ms <= 2) the constrained optimum of a loop often lies on
the constraint's boundary, and along it the cost can fall for a long way along a thin ridge
oblique to every coordinate (pitch: from the GA's 16.0 to 14.0 over a factor 1.8 in Ki).
The GA's operators, and a plain pattern search, step off the ridge into infeasibility and
stall there. Here each iteration

1. tries the compass points ``x +- h e_i`` and ``x +- h (1, ..., 1)/sqrt(d)`` (``h``: the
   step, a fraction of each variable's range);
2. repairs each trial point that is infeasible by moving it back along the diagonal
   towards the lower bounds (in the log-scaled genes of :mod:`auvtune.tuning.genes`, a
   common factor < 1 on every gain, which lowers the loop gain and with it Ms) by the
   smallest offset in ``(0, 2 h]`` that bisection finds feasible (``halvings`` calls of
   ``violation``, every infeasible trial point at once), then evaluates the costs of all
   trial points in one call of ``evaluate``;
3. moves to the best trial point by the feasibility rules (lexicographic ``(violation,
   cost)``) if it beats the current one, and multiplies the step by ``expand`` (at most
   :data:`MAX_STEP`); otherwise halves the step, and stops below :data:`MIN_STEP`.

The search runs from several starts side by side (the GA's best and its seeds, of which the
``keep`` best), all trial points of an iteration in one call, and returns the best end
point.

It draws no random numbers, so it is deterministic given its start. Every point given to
``evaluate`` counts as an evaluation, including the bisection's, although an infeasible
point costs only its constraint metrics (the fitness does not simulate it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["MAX_STEP", "MIN_STEP", "Refinement", "refine"]

MAX_STEP = 0.1  # largest step, as a fraction of each variable's range
MIN_STEP = 1e-4  # a start stops when its step falls below this fraction of the range


@dataclass(frozen=True)
class Refinement:
    """The refined point, its ``(violation, cost)``, and the evaluations it took."""

    best: np.ndarray
    fitness: tuple[float, float]
    evaluations: int


def refine(evaluate: Callable[[np.ndarray], np.ndarray], bounds: np.ndarray,
           starts: np.ndarray, *, iterations: int, step: float, halvings: int,
           expand: float, keep: int | None = None,
           violation: Callable[[np.ndarray], np.ndarray] | None = None) -> Refinement:
    """Pattern search from each of ``starts`` side by side (see the module docstring); the
    best end point by the feasibility rules.

    Parameters
    ----------
    evaluate : callable
        ``(P, d)`` points to ``(P, 2)`` rows ``[violation, cost]`` (violation 0: feasible).
    bounds : (d, 2) ndarray
        The box the points stay in.
    starts : (S, d) ndarray
        Start points (evaluated once first). Every iteration evaluates the trial points of
        all starts in one call.
    keep : int, optional
        Search from only the ``keep`` best starts by the feasibility rules.
    violation : callable, optional
        ``(P, d)`` points to their ``(P,)`` violations alone, for the repair (cheaper than
        ``evaluate`` when a cost needs a simulation and a violation does not); by default
        ``evaluate``'s first column. Its points count as evaluations too.
    iterations : int
        Pattern-search iterations (each one call, plus ``halvings`` + 1 when a trial point
        is infeasible).
    step : float
        First step, as a fraction of each variable's range.
    halvings : int
        Bisection steps of the repair.
    expand : float
        Factor on the step after a successful iteration (>= 1).
    """
    low, high = bounds[:, 0], bounds[:, 1]
    span = high - low
    d = low.size
    diagonal = np.ones(d) / np.sqrt(d)
    directions = np.vstack([np.eye(d), -np.eye(d), diagonal, -diagonal]) * span
    down = -span * diagonal  # the diagonal towards the lower bounds
    k = len(directions)
    evaluations = 0

    def assess(points: np.ndarray) -> np.ndarray:
        nonlocal evaluations
        evaluations += len(points)
        return np.asarray(evaluate(points), dtype=float).reshape(len(points), 2)

    def feasible(points: np.ndarray) -> np.ndarray:
        nonlocal evaluations
        if violation is None:
            return assess(points)[:, 0] == 0
        evaluations += len(points)
        return np.asarray(violation(points), dtype=float).reshape(len(points)) == 0

    x = np.unique(np.clip(np.atleast_2d(np.asarray(starts, dtype=float)), low, high), axis=0)
    fx = assess(x)
    order = sorted(range(len(x)), key=lambda i: (fx[i, 0], fx[i, 1]))[:keep]
    x, fx = x[order], fx[order]
    steps = np.full(len(x), float(step))
    for _ in range(iterations):
        active = steps >= MIN_STEP  # a start whose step has shrunk this far has converged
        if not active.any():
            break
        current = np.flatnonzero(active)
        trial = np.clip((x[current, None, :] + steps[current, None, None] * directions[None])
                        .reshape(-1, d), low, high)
        bad = np.flatnonzero(~feasible(trial))
        if bad.size:
            lo, hi = np.zeros(bad.size), 2.0 * np.repeat(steps[current], k)[bad]
            for _ in range(halvings):
                mid = 0.5 * (lo + hi)
                ok = feasible(np.clip(trial[bad] + mid[:, None] * down, low, high))
                lo, hi = np.where(ok, lo, mid), np.where(ok, mid, hi)
            trial[bad] = np.clip(trial[bad] + hi[:, None] * down, low, high)
        values = assess(trial)  # the costs of all trial points, repaired ones included
        for row, start in enumerate(current):
            rows = range(row * k, (row + 1) * k)
            best = min(rows, key=lambda i: (values[i, 0], values[i, 1]))
            if (values[best, 0], values[best, 1]) < (fx[start, 0], fx[start, 1]):
                x[start], fx[start] = trial[best], values[best]
                steps[start] = min(steps[start] * expand, MAX_STEP)
            else:
                steps[start] *= 0.5
    best = min(range(len(x)), key=lambda i: (fx[i, 0], fx[i, 1]))
    return Refinement(best=x[best], fitness=(float(fx[best, 0]), float(fx[best, 1])),
                      evaluations=evaluations)
