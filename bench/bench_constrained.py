"""Benchmark: the constrained GA against scipy's differential evolution, per paper case.

For each of the paper's four cases (configs/batch/paper.toml: velocity without disturbance,
velocity with a 0.1-4 m/s current step, roll with waves, pitch with waves) with the default
options (Ms <= 2 and a stable sampled loop, default bounds and gene map), it runs

- the GA (auvtune's defaults: population 40, 15 generations, seeds of the run, then the
  local refinement of :mod:`auvtune.tuning.refine`, whose evaluations count), and
- ``scipy.optimize.differential_evolution`` on the same genes, the same constraints handled
  by the same feasibility rules (an infeasible candidate scores the cost bound of
  :func:`auvtune.sim.cost.cost_bound` doubled plus its violation, above every feasible cost),
  the same seeds in its initial population, at ``--factor`` (10) times the GA's evaluations,

and prints both costs and the GA's relative gap. Then it times the constraint evaluation
two ways: in the GA itself (its generations run again, the time in ``screen`` and
``violation`` against everything else, DEAP's work included: what a generation costs), and,
stricter, each generation's fitness alone (every population of the GA, 40 candidates)
without constraints (every candidate simulated) and with them
(:func:`auvtune.loop.sampled.constraint_metrics` for all, then only the feasible ones
simulated), for the first and the last generation, the whole run and the worst generation.

Run: PYTHONPATH=. python bench/bench_constrained.py [--factor 10] [--seed 0] [--repeat 15]
     [--generations 25]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
import scipy.optimize

from auvtune.model.vehicle import load_vehicle
from auvtune.settings import GAOptions, run_settings
from auvtune.sim.cost import combine_costs, cost_bound
from auvtune.tuning import problem as problem_module
from auvtune.tuning.ga import GASettings, run_ga
from auvtune.tuning.problem import GENE_BOUNDS, tuning_problem

CASES = {
    "velocity, no disturbance": {"loop": "velocity"},
    "velocity, current 0.1-4 m/s": {"loop": "velocity", "scenario": {"current": "0.1-4"}},
    "roll, waves": {"loop": "roll", "scenario": {"wave": True}},
    "pitch, waves": {"loop": "pitch", "scenario": {"wave": True}},
}


def _differential_evolution(problem, settings, evaluations: int, seed: int):
    """DE with the feasibility rules as a static order: feasible cost < bound < infeasible."""
    scenarios = problem.scenarios
    horizon = scenarios.time[-1] + problem.model.dt
    infeasible = 2.0 * cost_bound(settings.cost, scenarios.error_bound, horizon)

    count = [0]

    def objective(genes_by_column: np.ndarray) -> np.ndarray:
        values = problem.gene_fitness(np.atleast_2d(genes_by_column.T))
        count[0] += values.shape[0]
        return np.where(values[:, 0] > 0, infeasible + values[:, 0], values[:, 1])

    seeds, _ = problem.seeds()
    popsize = 15
    size = popsize * GENE_BOUNDS.shape[0]
    rng = np.random.default_rng(seed)
    init = np.vstack([*seeds, rng.uniform(0, 1, (size - len(seeds), GENE_BOUNDS.shape[0]))])
    maxiter = max(1, evaluations // size - 1)
    result = scipy.optimize.differential_evolution(
        objective, GENE_BOUNDS, maxiter=maxiter, popsize=popsize, init=init, tol=0,
        seed=seed, polish=False, vectorized=True, updating="deferred")
    return result.fun, problem.gene_map.gains(result.x), count[0]


def _generation_times(problem, settings, genes: np.ndarray, repeat: int) -> tuple[float, float]:
    """Least times [s] of one generation's fitness without and with the constraints, over
    ``repeat`` alternating runs (the least is the least disturbed by a loaded machine).

    Without: every candidate simulated. With: the constraint metrics of all, then only the
    candidates that meet them simulated (the run's fitness,
    :func:`auvtune.tuning.problem.make_fitness`).
    """
    gains = problem.gene_map.gains(genes)
    plain, constrained = [], []
    for _ in range(repeat):
        start = time.perf_counter()
        combine_costs(problem.evaluate(gains)[1][settings.cost], settings.combine)
        plain.append(time.perf_counter() - start)
        start = time.perf_counter()
        problem.fitness(gains)
        constrained.append(time.perf_counter() - start)
    return float(np.min(plain)), float(np.min(constrained))


def _constraint_share(vehicle, settings, seeds) -> tuple[float, float, float]:
    """The GA's generations run again (same seed, same result), timed: the seconds spent
    in the constraint evaluation (``screen`` and ``violation`` of
    :mod:`auvtune.tuning.problem`) and in everything else, up to the last generation's
    checkpoint (the refinement after it apart), and the largest ratio of the two in one
    generation (between two checkpoints; the first, the seeds' evaluation, apart)."""
    spent = [0.0]
    real = {name: getattr(problem_module, name) for name in ("screen", "violation")}

    def timed(function):
        def call(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[0] += time.perf_counter() - start
        return call

    marks = []
    size = GASettings(population=settings.ga.population, generations=settings.ga.generations)
    try:
        for name, function in real.items():
            setattr(problem_module, name, timed(function))
        fitness = tuning_problem(vehicle, settings)  # a fresh closure, calling the timed names
        start = time.perf_counter()
        run_ga(fitness.gene_fitness, GENE_BOUNDS, size, settings.seed, initial=seeds,
               checkpoint=lambda state: marks.append((time.perf_counter(), spent[0])),
               violation=fitness.gene_violation)
    finally:
        for name, function in real.items():
            setattr(problem_module, name, function)
    end, constraints = marks[-1]
    times = [(start, 0.0), *marks]
    worst = max((c1 - c0) / ((t1 - t0) - (c1 - c0))
                for (t0, c0), (t1, c1) in zip(times[1:-1], times[2:], strict=True))
    return constraints, end - start - constraints, worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--factor", type=int, default=10, help="DE evaluations / GA's")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=15, help="timings per case")
    parser.add_argument("--generations", type=int,
                        default=GAOptions.model_fields["generations"].default,
                        help="GA generations (the DE budget follows)")
    args = parser.parse_args()
    vehicle = load_vehicle()
    print(f"{'case':30s} {'GA cost':>10s} {'DE cost':>10s} {'gap':>8s} {'GA evals':>9s} "
          f"{'DE evals':>9s} {'unrefined':>10s}  GA gains (kp, ki, kd)")
    timings, shares = [], []
    for name, case in CASES.items():
        settings = run_settings(case, seed=args.seed, ga={"generations": args.generations})
        problem = tuning_problem(vehicle, settings)
        seeds, _ = problem.seeds()
        states = []
        size = GASettings(population=settings.ga.population,
                          generations=settings.ga.generations)
        ga = run_ga(problem.gene_fitness, GENE_BOUNDS, size, settings.seed,
                    initial=seeds, checkpoint=states.append,
                    violation=problem.gene_violation)
        ga_cost = ga.best_cost if ga.best_violation == 0 else float("nan")
        de_cost, _, de_evals = _differential_evolution(problem, settings,
                                                       args.factor * ga.evaluations, args.seed)
        gap = (ga_cost - de_cost) / abs(de_cost)
        gains = problem.gene_map.gains(ga.best)
        print(f"{name:30s} {ga_cost:10.5g} {de_cost:10.5g} {gap:+8.2%} {ga.evaluations:9d} "
              f"{de_evals:9d} {ga.unrefined_cost:10.5g}  {', '.join(f'{g:.4g}' for g in gains)}")
        generations = []
        for state in states:
            genes = np.array(state["population"])[:, :GENE_BOUNDS.shape[0]]
            feasible = sum(row[-2] == 0 for row in state["population"])
            generations.append((feasible, len(genes),
                                *_generation_times(problem, settings, genes, args.repeat)))
        timings.append((name, generations))
        shares.append((name, *min((_constraint_share(vehicle, settings, seeds)
                                   for _ in range(args.repeat // 3 or 1)),
                                  key=lambda pair: pair[0] + pair[1])))
    print("\none generation's fitness alone (stricter than the GA's generation: DEAP's work "
          "not counted), each population of the GA, least times:")
    print(f"{'case':30s} {'generation':>10s} {'feasible':>9s} {'cost only':>10s} "
          f"{'constrained':>11s} {'overhead':>9s}")
    worst_run = worst_generation = -math.inf
    for name, generations in timings:
        rows = [("first", *generations[0]), ("last", *generations[-1])]
        total_plain = sum(g[2] for g in generations)
        total_constrained = sum(g[3] for g in generations)
        rows.append((f"all {len(generations)}", sum(g[0] for g in generations),
                     sum(g[1] for g in generations), total_plain, total_constrained))
        worst = max(generations, key=lambda g: g[3] / g[2])
        rows.append(("worst", *worst))
        for label, feasible, size, plain, constrained in rows:
            print(f"{name:30s} {label:>10s} {feasible:4d}/{size:<4d} {plain * 1e3:8.1f}ms "
                  f"{constrained * 1e3:9.1f}ms {constrained / plain - 1:+9.1%}")
        worst_run = max(worst_run, total_constrained / total_plain - 1)
        worst_generation = max(worst_generation, worst[3] / worst[2] - 1)
    print(f"max_overhead_of_a_run: {worst_run:.3f}")
    print(f"max_overhead_of_a_generation: {worst_generation:.3f}")
    print("\nin the GA itself (its generations, DEAP's work included; least of repeated runs):")
    print(f"{'case':30s} {'constraints':>12s} {'the rest':>9s} {'added':>7s} "
          f"{'worst generation':>17s}")
    for name, constraints, rest, worst in shares:
        print(f"{name:30s} {constraints * 1e3:10.1f}ms {rest * 1e3:7.1f}ms "
              f"{constraints / rest:+7.1%} {worst:+17.1%}")
    print(f"max_constraint_share_of_the_ga: {max(c / r for _, c, r, _ in shares):.3f}")
    print(f"max_constraint_share_of_a_ga_generation: {max(w for *_, w in shares):.3f}")

if __name__ == "__main__":
    main()
