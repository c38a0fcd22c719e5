"""Robust tuning: every candidate on the nominal vehicle and K perturbed vehicles at once.

The perturbed vehicles follow ``auvtune robust``'s scheme (:mod:`auvtune.model.perturbation`),
drawn once per run from a seed derived from the run's seed
(:func:`auvtune.model.perturbation.perturbation_seed`) and recorded. The caudal fin keeps the
nominal vehicle's inner loop on every sample, as a real controller would.

Fitness (``[violation, cost]`` rows, Deb's feasibility rules as for one plant):

- the violation is the sum over the nominal and every perturbed plant of
  :func:`auvtune.tuning.constraints.violation` on that plant's sampled loop, so a
  candidate is feasible only if the constraints hold on every plant, and an infeasible one
  ranks better the fewer plants it violates and the less;
- the cost is each plant's cost combined over the scenarios (``--combine``), then over the
  plants by ``mean`` or ``worst`` (``--robust-combine``); candidates infeasible on some
  plant are not simulated (cost ``inf``), unless a recovery constraint needs every run.

All plants go through the evaluator in one call, rows = candidate x plant x scenario
(:func:`auvtune.sim.simulate.simulate_batch`); plants whose minimal realisations differ in
order (the pivot offset off its nominal value under ``--inner none`` adds a mode) are
zero-padded there and stepped at their own order.

Before the GA starts, every sample is checked for a loop that no gains can stabilise: the
caudal fin's inner loop (designed on the nominal vehicle) unstable on it, or no gain of
a probe grid over the GA's bounds giving a stable sampled loop. Either is refused with
one line naming the samples (:func:`check_samples`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from auvtune.errors import ConfigError
from auvtune.loop.discrete import DiscreteLoop, discretise
from auvtune.loop.frequency import noise_gain
from auvtune.loop.plants import build_loop
from auvtune.loop.sampled import constraint_metrics, plant_on_grid, spectral_radius
from auvtune.loop.sampled_pid import run_pid
from auvtune.model import INNER_LOOPS, PolePlacement, caudal_fin, inner_feedback
from auvtune.model.perturbation import (
    PERTURBED,
    draw_factors,
    perturbation_seed,
    perturbed_vehicle,
)
from auvtune.model.vehicle import Vehicle
from auvtune.settings import RobustTuningSettings, RunSettings
from auvtune.sim.cost import combine_costs
from auvtune.tuning.constraints import Constraints, violation
from auvtune.tuning.genes import GeneMap
from auvtune.tuning.problem import screen

__all__ = ["PROBE_GENES", "RobustPlants", "RobustRun", "check_samples",
           "inner_loop_failures", "make_robust_fitness", "prepare_robust", "robust_plants",
           "sample_summary", "sample_table", "unstabilisable"]

# genes of the probe grid per gain (0 is an exact zero gain): 12**3 = 1728 probes over the
# bounds, six decades of each gain
PROBE_GENES = np.linspace(0.0, 1.0, 12)
_PROBE_SLICES = 16
_CAUDAL_LOOPS = ("velocity", "roll")


@dataclass(frozen=True)
class RobustPlants:
    """The plants of a robust run: index 0 the nominal vehicle's, then the samples'.

    Attributes
    ----------
    seed : int
        Seed of the factors (derived from the run's seed).
    factors : (K, len(PERTURBED)) ndarray
    vehicles : list of Vehicle
        The K perturbed vehicles.
    models : list of DiscreteLoop
        K + 1 loops, the nominal first.
    placement : PolePlacement or None
        The caudal fin's inner loop, designed on the nominal vehicle (None for pitch).
    """

    seed: int
    factors: np.ndarray
    vehicles: list[Vehicle]
    models: list[DiscreteLoop]
    placement: PolePlacement | None


def robust_plants(nominal: Vehicle, loop: str, inner: str | None, robust: RobustTuningSettings,
                  run_seed: int, nominal_model: DiscreteLoop) -> RobustPlants:
    """Draw the run's perturbed vehicles and discretise their loops.

    ``nominal_model`` is the run's own nominal loop (so that plant 0 is exactly it).
    """
    seed = perturbation_seed(run_seed)
    factors = draw_factors(robust.samples, robust.spread, seed)
    placement = inner_feedback(nominal, inner) if loop in _CAUDAL_LOOPS else None
    vehicles = [perturbed_vehicle(nominal, row) for row in factors]
    # the nominal loop's actuator range (as flown, or the paper's), latency and surge drag
    # (each vehicle's own coefficients) on every one
    flown, quadratic = nominal_model.lower is not None, nominal_model.surge_drag is not None
    models = [nominal_model] + [discretise(build_loop(v, loop, placement, flown=flown,
                                                      quadratic_drag=quadratic),
                                           nominal_model.dt, nominal_model.latency)
                                for v in vehicles]
    return RobustPlants(seed=seed, factors=factors, vehicles=vehicles, models=models,
                        placement=placement)


def inner_loop_failures(plants: RobustPlants) -> list[int]:
    """Samples (1-based) on which the caudal fin closed by the nominal inner loop is
    unstable: an eigenvalue of ``A - B K`` with a non-negative real part.

    Without an inner loop (``none``, or the pitch loop) there is none to fail.
    """
    placement = plants.placement
    if placement is None or placement.method == "none":
        return []
    failed = []
    for index, vehicle in enumerate(plants.vehicles, start=1):
        fin = caudal_fin(vehicle)
        poles = np.linalg.eigvals(fin.A - fin.B @ placement.gain)
        if poles.real.max() >= 0.0:
            failed.append(index)
    return failed


def unstabilisable(plants: RobustPlants, gene_map: GeneMap,
                   filter_bandwidth) -> list[int]:
    """Samples (1-based) whose sampled loop no gain of the probe grid makes stable.

    The probes are every combination of :data:`PROBE_GENES` for kp, ki and kd mapped into
    the run's bounds (zero included where the bounds reach it).
    """
    genes = np.array(np.meshgrid(PROBE_GENES, PROBE_GENES, PROBE_GENES,
                                 indexing="ij")).reshape(3, -1).T
    probes = gene_map.gains(genes)
    # interleaved slices, each spread over the whole grid: a plant that some gains
    # stabilise is usually done after the first one
    slices = [probes[start::_PROBE_SLICES] for start in range(_PROBE_SLICES)]

    def stabilisable(model: DiscreteLoop) -> bool:
        return any((spectral_radius(model, part, filter_bandwidth) < 1.0).any()
                   for part in slices)

    return [index for index, model in enumerate(plants.models[1:], start=1)
            if not stabilisable(model)]


def _listed(samples: list[int], total: int) -> str:
    shown = ", ".join(str(s) for s in samples[:10])
    more = f" and {len(samples) - 10} more" if len(samples) > 10 else ""
    return f"{len(samples)} of {total} samples ({shown}{more})"


def check_samples(plants: RobustPlants, gene_map: GeneMap, filter_bandwidth,
                  inner: str, spread: float) -> None:
    """Refuse a robust run on which some sample is unstable for every candidate.

    Raises
    ------
    ConfigError
        One line naming the samples and the inner loops to try instead.
    """
    others = " or ".join(f"--inner {name}" for name in INNER_LOOPS if name != inner)
    total = len(plants.vehicles)
    failed = inner_loop_failures(plants)
    if failed:
        raise ConfigError(
            f"--robust-samples: the caudal fin's inner loop ({inner}, designed on the nominal "
            f"vehicle) is unstable on {_listed(failed, total)} at --spread {spread * 100:g}%, so "
            f"no gains can stabilise them: use {others}, or a smaller --spread (see "
            "docs/robustness.md, Robust tuning)")
    hopeless = unstabilisable(plants, gene_map, filter_bandwidth)
    if hopeless:
        raise ConfigError(
            f"--robust-samples: no gains of a {PROBE_GENES.size ** 3}-point grid over the "
            f"bounds stabilise the sampled loop on {_listed(hopeless, total)} at --spread "
            f"{spread:.3g} (--inner {inner}): use {others}, or a smaller --spread (see "
            "docs/robustness.md, Robust tuning)")


def _combine_plants(per_plant: np.ndarray, how: str) -> np.ndarray:
    """``(P, K)`` costs over the plants: ``mean`` or ``worst``."""
    return per_plant.mean(axis=-1) if how == "mean" else per_plant.max(axis=-1)


def make_robust_fitness(models: list[DiscreteLoop], settings: RunSettings,
                        constraints: Constraints, evaluate: Callable
                        ) -> Callable[[np.ndarray], np.ndarray]:
    """``fitness(gains (P, 3)) -> (P, 2)`` rows ``[violation, cost]`` over every plant.

    ``evaluate`` is :func:`auvtune.tuning.problem.make_evaluator` of ``models`` (costs
    ``(P, K, S)`` from one call); ``constraints`` the run's
    (:func:`auvtune.tuning.problem.constraints_of`). See the module docstring.
    """
    how = settings.robust.combine
    prepared = [plant_on_grid(model) for model in models]  # once per run, not per generation

    def cost_of(gains: np.ndarray):
        result, costs = evaluate(gains)
        per_plant = combine_costs(costs[settings.cost], settings.combine)  # (P, K)
        return result, _combine_plants(per_plant, how)

    def fitness(gains: np.ndarray) -> np.ndarray:
        gains = np.atleast_2d(gains)
        if not constraints.enabled:
            cost = cost_of(gains)[1]
            return np.column_stack([np.zeros(cost.size), cost])
        metrics = [screen(plant, gains, settings, constraints) for plant in prepared]
        if constraints.needs_recovery:
            result, cost = cost_of(gains)
            recovery = result.recovery_time.max(axis=2)  # (P, K): worst scenario per plant
            excess = sum(violation(constraints, m, recovery[:, k])
                         for k, m in enumerate(metrics))
            return np.column_stack([excess, cost])
        excess = sum(violation(constraints, m) for m in metrics)
        cost = np.full(excess.size, np.inf)
        feasible = excess == 0.0
        if feasible.any():
            cost[feasible] = cost_of(gains[feasible])[1]
        return np.column_stack([excess, cost])

    return fitness


@dataclass(frozen=True)
class RobustRun:
    """A robust run's plants, its problem (the fitness over every plant) and the evaluator
    of every plant at once."""

    plants: RobustPlants
    problem: object  # auvtune.tuning.problem.TuningProblem
    evaluate_all: Callable
    constraints: Constraints


def prepare_robust(vehicle: Vehicle, settings: RunSettings, problem, make_evaluator: Callable,
                   constraints: Constraints) -> RobustRun:
    """Draw and check the samples of a run (before any GA), and its fitness over every plant.

    ``problem`` is the nominal run's :class:`~auvtune.tuning.problem.TuningProblem`: its loop,
    nominal model, evaluator and scenarios stay those of the nominal vehicle;
    ``make_evaluator`` is :func:`auvtune.tuning.problem.make_evaluator`, ``constraints`` the
    run's (:func:`auvtune.tuning.problem.constraints_of`).

    Raises
    ------
    ConfigError
        If a sample cannot be stabilised by any gains (:func:`check_samples`).
    """
    inner = settings.inner_loop if settings.inner_loop is not None else vehicle.caudal_fin.inner
    plants = robust_plants(vehicle, settings.loop, inner, settings.robust, settings.seed,
                           problem.model)
    check_samples(plants, problem.gene_map, run_pid(settings, problem.model.dt), inner,
                  settings.robust.spread)
    evaluate_all = make_evaluator(plants.models, problem.scenarios, settings)
    fitness = make_robust_fitness(plants.models, settings, constraints, evaluate_all)
    return RobustRun(plants=plants, problem=replace(problem, fitness=fitness),
                     evaluate_all=evaluate_all, constraints=constraints)


def sample_table(robust: RobustRun, settings: RunSettings, sources: list[str],
                 gains: np.ndarray) -> pd.DataFrame:
    """Per gain set and plant: the factors, stability, Ms, cost and violation.

    One row per ``sample`` (0 the nominal vehicle, factors 1) and ``source``; the cost is
    combined over the scenarios as the run's ``--combine``; the violation is that plant's
    (the run's is their sum).
    """
    plants, constraints = robust.plants, robust.constraints
    result, costs = robust.evaluate_all(gains)
    cost = combine_costs(costs[settings.cost], settings.combine)  # (P, K)
    recovery = result.recovery_time.max(axis=2)
    factors = np.vstack([np.ones(len(PERTURBED)), plants.factors])
    rows = []
    for k, model in enumerate(plants.models):
        pid = run_pid(settings, model.dt)
        metrics = constraint_metrics(model, gains, pid)
        if constraints.needs_noise:
            metrics["noise_gain"] = noise_gain(model, gains, pid)
        excess = violation(constraints, metrics,
                           recovery[:, k] if constraints.needs_recovery else None)
        for i, source in enumerate(sources):
            rows.append({"sample": k, "source": source,
                         **dict(zip(PERTURBED, factors[k].tolist(), strict=True)),
                         "stable": bool(metrics["stable"][i]),
                         "spectral_radius": float(metrics["spectral_radius"][i]),
                         "ms": float(metrics["ms"][i]), "cost": float(cost[i, k]),
                         "violation": float(excess[i])})
    return pd.DataFrame(rows)


def sample_summary(table: pd.DataFrame, plants: RobustPlants, settings: RunSettings) -> dict:
    """What run.json records of a robust run: the samples' seed and, per source, how many
    plants are stable and feasible, the worst Ms and the combined cost."""
    robust, sources = settings.robust, {}
    for source, part in table.groupby("source", sort=False):
        stable = part.loc[part["stable"], "ms"]
        sources[source] = {
            "stable_plants": int(part["stable"].sum()),
            "feasible_plants": int((part["violation"] == 0.0).sum()),
            "ms_worst": float(stable.max()) if stable.size else None,
            "cost": float(_combine_plants(part["cost"].to_numpy()[None, :],
                                          robust.combine)[0]),
        }
    return {"samples": robust.samples, "spread": robust.spread, "combine": robust.combine,
            "perturbation_seed": plants.seed, "plants": len(plants.models),
            "inner": plants.placement.method if plants.placement is not None else settings.inner,
            "perturbed": list(PERTURBED), "sources": sources}
