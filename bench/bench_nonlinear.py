"""Benchmark: the nonlinear 6-DOF loop (RK4, compiled) against the batched linear evaluator,
same gain sets and scenarios (velocity loop, 5 current levels 0.1-4 m/s, 300 s, with
saturation). Prints both throughputs in evaluations (gain set x scenario) per second and
their ratio, and the nonlinear loop's RK4 steps per second.

Run: .venv/bin/python bench/bench_nonlinear.py [--candidates 8]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from auvtune.analysis.replay import nonlinear_scenarios, simulate_nonlinear, substeps_for
from auvtune.loop.discrete import discretise
from auvtune.loop.plants import build_loop
from auvtune.model import place_caudal_poles
from auvtune.model.nonlinear import nonlinear_model
from auvtune.model.vehicle import load_vehicle
from auvtune.settings import RunSettings, ScenarioSettings
from auvtune.sim.simulate import simulate_batch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=8)
    args = parser.parse_args()
    vehicle = load_vehicle()
    placement = place_caudal_poles(vehicle)
    loop = build_loop(vehicle, "velocity", placement)
    settings = RunSettings(loop="velocity", scenario=ScenarioSettings(
        horizon=300.0, dt=0.05, current="0.1-4", current_levels=5))
    scenarios = nonlinear_scenarios(loop, settings, vehicle.environment.cruise_speed,
                                    -vehicle.hull.X_u)
    model = nonlinear_model(vehicle, placement)
    linear = discretise(loop, settings.scenario.dt)
    gains = np.random.default_rng(1).uniform([1, 0, 0], [100, 20, 30], size=(args.candidates, 3))

    def nonlinear(g):
        return simulate_nonlinear(model, "velocity", g, scenarios, filter_bandwidth=20.0,
                                  limit=loop.limit)

    def batched(g):
        return simulate_batch(linear, g, scenarios.linear, filter_bandwidth=20.0)

    timings = {}
    for name, run in (("nonlinear", nonlinear), ("linear", batched)):
        run(gains[:1])  # compile or load the kernel once, outside the timing
        start = time.perf_counter()
        run(gains)
        timings[name] = time.perf_counter() - start
    evaluations = args.candidates * len(scenarios.linear.names)
    steps = scenarios.linear.time.size * substeps_for(model, settings.scenario.dt)
    print(f"{evaluations} evaluations of {scenarios.linear.time.size} samples; nonlinear RK4 "
          f"with {substeps_for(model, settings.scenario.dt)} steps per sample")
    for name, seconds in timings.items():
        print(f"{name:10s} {evaluations / seconds:10.1f} evaluations/s")
    print(f"ratio linear/nonlinear: {timings['nonlinear'] / timings['linear']:.1f}")
    print(f"nonlinear RK4 steps/s:  {evaluations * steps / timings['nonlinear']:.3g}")


if __name__ == "__main__":
    main()
