"""Benchmark: batched evaluator against the python-control reference, same population and
scenarios (velocity loop, 5 current levels 0.1-4 m/s, 300 s, saturation off so both are
linear). Prints both throughputs, their ratio and the largest relative ITAE difference.

Run: .venv/bin/python bench/bench_evaluator.py [--population 100] [--reference-sample 4]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from auvtune.loops import build_loop
from auvtune.reference import reference_costs
from auvtune.scenario import ScenarioSpec, build_scenarios, parse_current
from auvtune.simulate import discretise, simulate_batch
from auvtune.vehicle import load_vehicle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--population", type=int, default=100)
    parser.add_argument("--reference-sample", type=int, default=4,
                        help="candidates the (slow) reference evaluates; its rate is per candidate")
    args = parser.parse_args()
    vehicle = load_vehicle()
    loop = build_loop(vehicle, "velocity")
    spec = ScenarioSpec(horizon=300.0, dt=0.05, currents=parse_current("0.1-4", 5))
    scenarios = build_scenarios(loop, spec, vehicle.environment.cruise_speed,
                                np.random.default_rng(0))
    model = discretise(loop, spec.dt)
    gains = np.random.default_rng(1).uniform([0, 0, 0], [100, 30, 30], size=(args.population, 3))

    # the compiled kernel loads (or compiles) once per process: time it apart
    start = time.perf_counter()
    simulate_batch(model, gains[:1], scenarios, filter_bandwidth=20.0, saturate=False)
    warmup_s = time.perf_counter() - start
    start = time.perf_counter()
    batched = simulate_batch(model, gains, scenarios, filter_bandwidth=20.0, saturate=False)
    batched_s = time.perf_counter() - start
    sample = gains[: args.reference_sample]
    start = time.perf_counter()
    reference = reference_costs(loop, spec.dt, sample, scenarios, filter_bandwidth=20.0)
    reference_s = time.perf_counter() - start

    batched_rate = args.population / batched_s
    reference_rate = len(sample) / reference_s
    diff = np.max(np.abs(batched.costs["itae"][: len(sample)] - reference["itae"])
                  / np.abs(reference["itae"]))
    print(f"scenarios: {len(scenarios.names)} current levels, {scenarios.time.size} steps each;"
          f" plant {loop.plant.nstates} states, {model.ad.shape[0]} after reduction")
    print(f"batched:   {batched_rate:10.1f} evaluations/s ({args.population} candidates)")
    print(f"reference: {reference_rate:10.2f} evaluations/s ({len(sample)} candidates)")
    print(f"ratio:     {batched_rate / reference_rate:10.1f}")
    print(f"kernel warm-up (compile or cache load, once per process): {warmup_s:.2f} s")
    print(f"max relative ITAE difference: {diff:.2e}")


if __name__ == "__main__":
    main()
