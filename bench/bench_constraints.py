"""Benchmark: the sampled-loop constraint metrics of a whole population against the
simulation of the same population (one GA generation), per loop.

Population 40 spread over three decades around the loop's baseline, 1 and 5 scenarios (the
reference step alone or 5 current levels for velocity, 1 or 5 wave records for roll and
pitch: the paper's cases are of both kinds), 300 s at dt = 0.05 s (6000 steps),
saturation on. Prints the best time of each over repeats and their ratio (the constraint
evaluation's share of a generation):

- the screening and violation a run with the default constraints computes
  (:func:`auvtune.tuning.problem.screen`: the stability of all by the polynomial test of
  :mod:`auvtune.loop.stability`, eigenvalues only for the candidates it does not certify,
  Ms of the stable ones; then :func:`auvtune.tuning.constraints.violation`);
- the same with the eigenvalues of every candidate (``radius_of_stable=True``), the
  reference that the polynomial test replaces; the two violations must be equal;
- every figure of every candidate (stability, Ms, Mt, GM, PM: what ``--max-mt``,
  ``--min-gm`` and ``--min-pm`` together need, and what ``robust`` computes).

Run: .venv/bin/python bench/bench_constraints.py [--population 40] [--repeats 15]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from auvtune.loop.baseline import imc_baseline
from auvtune.loop.discrete import discretise
from auvtune.loop.plants import build_loop
from auvtune.loop.sampled import constraint_metrics, plant_on_grid
from auvtune.model.vehicle import load_vehicle
from auvtune.settings import ScenarioSettings, run_settings
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import simulate_batch
from auvtune.tuning.constraints import violation
from auvtune.tuning.problem import constraints_of, screen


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
    cases = []
    for count in (1, 5):
        velocity = (ScenarioSettings(current="0.1-4", current_levels=count) if count > 1
                    else ScenarioSettings())
        waves = ScenarioSettings(wave=True, wave_realisations=count)
        cases += [("velocity", velocity), ("roll", waves), ("pitch", waves)]
    rng = np.random.default_rng(1)
    print(f"population {args.population}, best of {args.repeats} repeats")
    worst = worst_eig = 0.0
    for name, spec in cases:
        loop = build_loop(vehicle, name)
        scenarios = build_scenarios(loop, spec, vehicle.environment.cruise_speed,
                                    np.random.default_rng(0))
        model = discretise(loop, spec.dt)
        base = imc_baseline(loop).as_array()
        gains = base * 10.0 ** rng.uniform(-1.5, 1.5, size=(args.population, 3))

        # as a tuning run does: the plant's grid response once, the gains every generation
        plant = plant_on_grid(model)
        settings = run_settings(loop=name, scenario=spec.model_dump())
        constraints = constraints_of(settings.constraints)
        bandwidth = settings.filter_bandwidth

        def simulate(model=model, gains=gains, scenarios=scenarios, bandwidth=bandwidth):
            simulate_batch(model, gains, scenarios, filter_bandwidth=bandwidth)

        def default_constraints(plant=plant, gains=gains, settings=settings,
                                constraints=constraints):
            return violation(constraints, screen(plant, gains, settings, constraints))

        def every_figure(plant=plant, gains=gains, bandwidth=bandwidth):
            constraint_metrics(plant, gains, bandwidth)

        def eigenvalues_of_all(plant=plant, gains=gains, settings=settings,
                               constraints=constraints):
            return violation(constraints, constraint_metrics(
                plant, gains, settings.filter_bandwidth, figures=constraints.figures,
                stable_only=True))

        simulate()  # compile or load the kernels
        every_figure()
        np.testing.assert_array_equal(default_constraints(), eigenvalues_of_all())
        simulate_s, default_s, eig_s, every_s = _best_times(
            [simulate, default_constraints, eigenvalues_of_all, every_figure], args.repeats)
        print(f"{name:9s} simulation {1e3 * simulate_s:6.2f} ms ({len(scenarios.names)} "
              f"scenarios x {scenarios.time.size} steps); constraints: default "
              f"{1e3 * default_s:5.3f} ms, ratio {default_s / simulate_s:6.1%}; with every "
              f"eigenvalue {1e3 * eig_s:5.3f} ms, ratio {eig_s / simulate_s:6.1%}; every figure "
              f"{1e3 * every_s:5.3f} ms, ratio {every_s / simulate_s:6.1%}")
        worst = max(worst, default_s / simulate_s)
        worst_eig = max(worst_eig, eig_s / simulate_s)
    print(f"max_ratio_default_constraints: {worst:.3f}")
    print(f"max_ratio_with_every_eigenvalue: {worst_eig:.3f}")

if __name__ == "__main__":
    main()
