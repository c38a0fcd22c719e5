"""Objectives of multi-objective tuning (``--objectives``), per candidate, all minimised.

- ``itae``, ``iae``, ``ise``, ``itse``: the integral cost of the single-objective run
  (with ``--effort-weight`` and the divergence penalty of :mod:`auvtune.sim.cost`),
  combined over the scenarios by ``--combine``;
- ``effort``: the total variation of the actuator command, sum |u_k - u_(k-1)|
  [actuator unit], combined over the scenarios by ``--combine``;
- ``ms``: the sensitivity peak max |1/(1 + L)| of the sampled loop
  (:func:`auvtune.loop.sampled.constraint_metrics`);
- ``recovery``: the worst scenario's recovery time after the current step [s]
  (``--current``); a candidate still outside the band at the end counts as the rest of the
  horizon plus one sample, more than any candidate that recovered;
- ``noise``: the worst scenario's control RMS [actuator unit] under the sensor noise of
  ``--sensor-noise`` (which must be > 0).

The names and their text form are the settings' (:mod:`auvtune.settings.objectives`).

A diverged simulation's effort and noise get the finite penalty of the integral costs:
``bound * (2 - t_div / T)``, with ``bound`` what a saturated command can reach
(``2 limit`` per step for the variation, ``limit`` for the RMS), so it stays worse than
every run that did not diverge and prefers the later divergence. An unstable sampled
loop's ``ms`` is ``UNSTABLE`` times its spectral radius (the constraint violation's figure).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from auvtune.loop.sampled import plant_on_grid
from auvtune.settings.objectives import OBJECTIVES, parse_objectives
from auvtune.sim.cost import COSTS, combine_costs
from auvtune.tuning.constraints import UNSTABLE, Constraints, violation
from auvtune.tuning.problem import screen

__all__ = ["OBJECTIVES", "make_objectives", "parse_objectives"]

def _penalised(value, result, bound: float, horizon: float) -> np.ndarray:
    late = np.clip(result.divergence_time, 0.0, horizon) / horizon
    return np.where(result.diverged, bound * (2.0 - late), value)


def make_objectives(model, settings, evaluate, scenarios, constraints: Constraints
                    ) -> Callable[..., np.ndarray]:
    """``objectives(gains (P, 3), every=False) -> (P, 1 + M)`` rows
    ``[violation, f_1, ..., f_M]`` for ``settings.objectives``.

    The violation is the single-objective fitness's (:func:`auvtune.tuning.problem.make_fitness`),
    and as there only candidates that meet the margin constraints are simulated (the others'
    objectives are ``inf``: constrained domination never compares them) unless ``every``
    (for the gains marked on the front) or a recovery constraint needs every simulation.
    """
    names = settings.objectives
    plant = plant_on_grid(model)
    horizon = float(scenarios.time[-1] + model.dt)
    steps = scenarios.time.size
    not_recovered = horizon - settings.scenario.current_time + model.dt
    also = ("ms",) if "ms" in names else ()  # beside what the constraints read

    def simulated(gains: np.ndarray, metrics: dict) -> tuple[np.ndarray, np.ndarray]:
        result, costs = evaluate(gains)
        columns = []
        for name in names:
            if name in COSTS:
                value = combine_costs(costs[name], settings.combine)
            elif name == "effort":
                value = combine_costs(_penalised(costs["control_tv"], result,
                                                 2.0 * model.limit * steps, horizon),
                                      settings.combine)
            elif name == "noise":
                value = _penalised(result.costs["control_rms"], result, model.limit,
                                   horizon).max(axis=1)
            elif name == "recovery":
                worst = result.recovery_time.max(axis=1)
                value = np.where(np.isfinite(worst), worst, not_recovered)
            else:  # ms
                value = _ms(metrics)
            columns.append(value)
        return np.column_stack(columns), result.recovery_time

    def objectives(gains: np.ndarray, every: bool = False) -> np.ndarray:
        gains = np.atleast_2d(np.asarray(gains, dtype=float))
        metrics = screen(plant, gains, settings, constraints, also)
        if not constraints.enabled or constraints.needs_recovery or every:
            values, recovery = simulated(gains, metrics)
            worst = recovery.max(axis=1) if constraints.needs_recovery else None
            return np.column_stack([violation(constraints, metrics, worst), values])
        excess = violation(constraints, metrics)
        values = np.full((excess.size, len(names)), np.inf)
        feasible = excess == 0.0
        if feasible.any():
            part = {key: np.asarray(value)[feasible] for key, value in metrics.items()}
            values[feasible] = simulated(gains[feasible], part)[0]
        return np.column_stack([excess, values])

    return objectives


def _ms(metrics: dict) -> np.ndarray:
    rho = np.asarray(metrics["spectral_radius"], dtype=float)  # NaN where certified stable
    stable = np.asarray(metrics["stable"], dtype=bool)
    ms = np.asarray(metrics["ms"], dtype=float)
    return np.where(stable, np.where(np.isfinite(ms), ms, UNSTABLE),
                    UNSTABLE * np.nan_to_num(rho, nan=1e3, posinf=1e3))
