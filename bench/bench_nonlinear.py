"""Benchmark: the batched nonlinear evaluator (``--plant nonlinear``) against the per-gain-set
replay it replaced and against the batched linear evaluator, in the same run.

Velocity loop, 5 current levels 0.1-4 m/s, 300 s at 50 ms, with saturation; random gain
sets. A row-step is one sample of one (gain set, scenario) row (the nonlinear loops do
``substeps`` RK4 steps of the 6-DOF model per sample: the batched loop its own,
:data:`auvtune.sim.nonlinear.STEP_BOUND`, the replay the count it always took,
:data:`auvtune.sim.nonlinear_reference.REPLAY_STEP_BOUND`). Prints the row-steps per second of
the three, and ``speedup_vs_replay`` (batched nonlinear / replay, :mod:`auvtune.sim.
nonlinear_reference`, the loop ``auvtune validate`` ran before) and ``ratio_vs_linear``
(batched nonlinear / batched linear). Timings are the best of ``--repeat`` rounds that
interleave the three; on a shared machine read the ratios, which are measured side by side.

Run: PYTHONPATH=. python bench/bench_nonlinear.py [--candidates 64] [--threads N]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from auvtune.loop.discrete import discretise
from auvtune.loop.plants import build_loop
from auvtune.model import place_caudal_poles
from auvtune.model.nonlinear import nonlinear_model
from auvtune.model.vehicle import load_vehicle
from auvtune.settings import RunSettings, ScenarioSettings
from auvtune.sim.nonlinear import nonlinear_scenarios, simulate_nonlinear_batch, substeps_for
from auvtune.sim.nonlinear_reference import REPLAY_STEP_BOUND, replay_rows
from auvtune.sim.simulate import set_threads, simulate_batch

FILTER = 20.0


def best_of(runs: dict, gains: np.ndarray, repeat: int) -> dict[str, float]:
    """Least wall time [s] of each of ``runs`` (name -> (run, gain sets)) over ``repeat``
    rounds, after one call each that compiles or loads. The rounds interleave the runs, so
    that a change of the machine's load during the bench falls on all of them alike."""
    for run, _ in runs.values():
        run(gains[:1])
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(repeat):
        for name, (run, count) in runs.items():
            start = time.perf_counter()
            run(gains[:count])
            best[name] = min(best[name], time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", type=int, default=64,
                        help="gain sets of the batched evaluators")
    parser.add_argument("--replay-candidates", type=int, default=4,
                        help="gain sets of the (slow) replay")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    threads = set_threads(args.threads)
    vehicle = load_vehicle()
    placement = place_caudal_poles(vehicle)
    loop = build_loop(vehicle, "velocity", placement)
    settings = RunSettings(loop="velocity", scenario=ScenarioSettings(
        horizon=300.0, dt=0.05, current="0.1-4", current_levels=5))
    scenarios = nonlinear_scenarios(loop, settings, vehicle.environment.cruise_speed,
                                    -vehicle.hull.X_u)
    model = nonlinear_model(vehicle, placement)
    linear = discretise(loop, settings.scenario.dt)
    # gains around the default run's optimum (1478 / 1993 / 96.2), some saturating hard
    gains = np.random.default_rng(1).uniform([10, 1, 0], [2000, 2500, 120],
                                             size=(args.candidates, 3))
    runs = {
        "replay": (lambda g: replay_rows(model, "velocity", g, scenarios,
                                         filter_bandwidth=FILTER, limit=loop.limit),
                   args.replay_candidates),
        "nonlinear": (lambda g: simulate_nonlinear_batch(model, "velocity", g, scenarios,
                                                         filter_bandwidth=FILTER,
                                                         limit=loop.limit),
                      args.candidates),
        "linear": (lambda g: simulate_batch(linear, g, scenarios.linear,
                                            filter_bandwidth=FILTER), args.candidates),
    }
    samples, scenario_count = scenarios.linear.time.size, len(scenarios.linear.names)
    seconds = best_of(runs, gains, args.repeat)
    rates = {name: count * scenario_count * samples / seconds[name]
             for name, (_, count) in runs.items()}
    dt = settings.scenario.dt
    print(f"velocity loop, {scenario_count} scenarios x {samples} samples, RK4 steps per "
          f"sample on the nonlinear model: batched {substeps_for(model, dt)}, replay "
          f"{substeps_for(model, dt, REPLAY_STEP_BOUND)}; {threads} thread(s); replay "
          f"{args.replay_candidates}, batched {args.candidates} gain sets")
    for name, rate in rates.items():
        print(f"{name:10s} {rate:12.4g} row-steps/s")
    print(f"speedup_vs_replay {rates['nonlinear'] / rates['replay']:.1f}")
    print(f"ratio_vs_linear   {rates['nonlinear'] / rates['linear']:.4f}")


if __name__ == "__main__":
    main()
