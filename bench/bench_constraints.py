"""Benchmark: the sampled-loop constraint metrics of a whole population against the
simulation of the same population (one GA generation), per loop.

Population 40 spread over three decades around the loop's baseline, 5 scenarios (current
levels for velocity, wave records for roll and pitch), 300 s at dt = 0.05 s (6000 steps),
saturation on. Prints the best time of each over repeats and
their ratio (the constraint evaluation's share of a generation).

Run: .venv/bin/python bench/bench_constraints.py [--population 40] [--repeats 15]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from auvtune.loop.baseline import imc_baseline
from auvtune.loop.discrete import discretise
from auvtune.loop.plants import LOOPS, build_loop
from auvtune.loop.sampled import constraint_metrics, plant_on_grid
from auvtune.model.vehicle import load_vehicle
from auvtune.settings import ScenarioSettings
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import simulate_batch


def _best_times(functions, repeats: int) -> list[float]:
    """Fastest of ``repeats`` runs of each function, run in turn so that the load of a
    shared machine falls on all of them alike."""
    best = [float("inf")] * len(functions)
    for _ in range(repeats):
        for i, function in enumerate(functions):
            start = time.perf_counter()
            function()
            best[i] = min(best[i], time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    vehicle = load_vehicle()
    specs = {"velocity": ScenarioSettings(current="0.1-4", current_levels=5),
             "roll": ScenarioSettings(wave=True, wave_realisations=5)}
    specs["pitch"] = specs["roll"]
    rng = np.random.default_rng(1)
    print(f"population {args.population}, best of {args.repeats} repeats")
    for name in LOOPS:
        loop = build_loop(vehicle, name)
        spec = specs[name]
        scenarios = build_scenarios(loop, spec, vehicle.environment.cruise_speed,
                                    np.random.default_rng(0))
        model = discretise(loop, spec.dt)
        base = imc_baseline(loop).as_array()
        gains = base * 10.0 ** rng.uniform(-1.5, 1.5, size=(args.population, 3))

        def simulate(model=model, gains=gains, scenarios=scenarios):
            simulate_batch(model, gains, scenarios, filter_bandwidth=20.0)

        # as a tuning run does: the plant's grid response once, the gains every generation
        plant = plant_on_grid(model)

        def constraints(plant=plant, gains=gains):
            constraint_metrics(plant, gains, 20.0)

        simulate()  # compile or load the kernel
        constraints()
        simulate_s, constraints_s = _best_times([simulate, constraints], args.repeats)
        print(f"{name:9s} simulation {1e3 * simulate_s:8.2f} ms ({len(scenarios.names)} "
              f"scenarios x {scenarios.time.size} steps), constraint metrics "
              f"{1e3 * constraints_s:7.2f} ms, ratio {constraints_s / simulate_s:6.1%}")


if __name__ == "__main__":
    main()
