"""Benchmark: multi-objective tuning against the single-objective GA on the same run.

The README's default case (velocity loop, current steps 0.1-4 m/s, the default population
and generations, seed 0), tuned with the single cost (itae), with two objectives (itae,effort:
NSGA-II) and three (itae,effort,ms: NSGA-III). Prints each tuning's best wall time over
repeats, its number of evaluations, the share of it spent outside the evaluator (DEAP's
sorting, crowding, niching and variation), and its ratio to the single-objective run.

Run: .venv/bin/python bench/bench_pareto.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

from auvtune.model.vehicle import load_vehicle
from auvtune.settings import run_settings
from auvtune.tuning import problem
from auvtune.tuning import tune as tuning


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    vehicle = load_vehicle()
    cases = {name: run_settings(loop="velocity", scenario={"current": "0.1-4"},
                                ga={"objectives": name if "," in name else None})
             for name in ("itae", "itae,effort", "itae,effort,ms")}
    real = problem.make_evaluator
    spent = [0.0]

    def timed_evaluator(*a, **k):  # time spent in the evaluator (simulation)
        evaluate = real(*a, **k)

        def timed(*b, **c):
            start = time.perf_counter()
            try:
                return evaluate(*b, **c)
            finally:
                spent[0] += time.perf_counter() - start

        return timed

    problem.make_evaluator = timed_evaluator  # what tuning_problem calls
    tuning.tune(vehicle, cases["itae"])  # compile and warm the caches
    best = {}
    for _ in range(args.repeats):
        for name, settings in cases.items():
            spent[0] = 0.0
            start = time.perf_counter()
            result = tuning.tune(vehicle, settings)
            elapsed = time.perf_counter() - start
            if name not in best or elapsed < best[name][0]:
                best[name] = (elapsed, spent[0], result.evaluations)
    reference = best["itae"][0]
    ga = cases["itae"].ga
    print(f"velocity --current 0.1-4, population {ga.population}, {ga.generations} generations "
          f"(single objective: and the local refinement), best of {args.repeats}")
    for name, (elapsed, evaluating, evaluations) in best.items():
        print(f"{name:16s} {elapsed:6.2f} s  {evaluations:5d} evaluations  "
              f"outside the simulation {1 - evaluating / elapsed:5.1%}  "
              f"ratio_vs_single {elapsed / reference:5.2f}")


if __name__ == "__main__":
    main()
