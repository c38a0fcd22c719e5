"""Benchmark: the joint velocity-roll evaluator against python-control, candidate by candidate.

From one run, on the joint plant (5 current levels 0.1-4 m/s and one wave record, 300 s at
50 ms, saturation off so that python-control's linear closed loop applies): candidates per
second of the batched two-PID kernel (:func:`auvtune.sim.mimo_simulate.simulate_joint`) and of the
batched constraint metrics (MIMO spectral radius and each loop's Ms with the other closed),
against python-control building and simulating (``interconnect`` + ``forced_response``) or
building and taking the eigenvalues of each candidate's closed loop in turn. Read the
ratios: they are measured side by side on a possibly shared machine.

Run: PYTHONPATH=. python bench/bench_joint.py [--population 40] [--reference 3]
"""

from __future__ import annotations

import argparse
import time

import control as ct
import numpy as np

from auvtune.loop.mimo import (
    build_joint_plant,
    discretise_joint,
    joint_on_grid,
    joint_spectral_radius,
    loop_at_a_time,
)
from auvtune.loop.pid import PIDGains, discrete_pid
from auvtune.model.vehicle import load_vehicle
from auvtune.sim.disturbances import WaveSpec
from auvtune.sim.mimo_simulate import joint_scenarios, simulate_joint
from auvtune.sim.scenarios import ScenarioSpec, build_scenarios, parse_current

FILTER, DT = 20.0, 0.05


def _python_control_loop(plant, gains: np.ndarray):
    sampled = ct.c2d(ct.ss(plant.A, plant.B, plant.C, plant.D), DT, "zoh")
    sampled = ct.ss(sampled.A, sampled.B, sampled.C, sampled.D, DT,
                    inputs=["F", "T", "uc", "K"], outputs=["u", "phi"])
    parts = [sampled]
    for i, (error, command) in enumerate((("e_u", "F"), ("e_phi", "T"))):
        pid = ct.tf(discrete_pid(PIDGains(*gains[3 * i:3 * i + 3]), FILTER, DT))
        parts.append(ct.tf(pid.num, pid.den, DT, inputs=[error], outputs=[command]))
    parts += [ct.summing_junction(["r_u", "-u"], "e_u"),
              ct.summing_junction(["r_phi", "-phi"], "e_phi")]
    return ct.interconnect(parts, inplist=["r_u", "r_phi", "uc", "K"], outlist=["u", "phi"])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--population", type=int, default=40)
    parser.add_argument("--reference", type=int, default=3, help="candidates for python-control")
    args = parser.parse_args()
    vehicle = load_vehicle()
    joint = build_joint_plant(vehicle)
    model = discretise_joint(joint, DT)
    rng = np.random.default_rng(0)
    velocity = build_scenarios(joint.loops[0], ScenarioSpec(currents=parse_current("0.1-4", 5)),
                               vehicle.environment.cruise_speed, np.random.default_rng(0))
    roll = build_scenarios(joint.loops[1], ScenarioSpec(wave=WaveSpec()),
                           vehicle.environment.cruise_speed, np.random.default_rng(0))
    scenarios = joint_scenarios(velocity, roll)
    gains = np.array([600.0, 100.0, 150.0, 50.0, 0.5, 8.0]) * rng.uniform(
        0.8, 1.2, (args.population, 6))
    simulate_joint(model, gains[:1], scenarios, filter_bandwidth=FILTER, saturate=False)  # jit
    grid = joint_on_grid(model)

    started = time.perf_counter()
    simulate_joint(model, gains, scenarios, filter_bandwidth=FILTER, saturate=False)
    kernel = args.population / (time.perf_counter() - started)
    started = time.perf_counter()
    joint_spectral_radius(model, gains, FILTER)
    loop_at_a_time(grid, gains, FILTER)
    metrics = args.population / (time.perf_counter() - started)

    started = time.perf_counter()
    for row in gains[:args.reference]:
        closed = _python_control_loop(joint.plant, row)
        for s in range(len(scenarios.names)):
            ct.forced_response(closed, T=scenarios.time,
                               U=np.vstack([scenarios.reference[s], scenarios.disturbance[s]]))
    reference = args.reference / (time.perf_counter() - started)
    started = time.perf_counter()
    for row in gains[:args.reference]:
        np.abs(np.linalg.eigvals(_python_control_loop(joint.plant, row).A)).max()
    reference_metrics = args.reference / (time.perf_counter() - started)

    print(f"simulation, {len(scenarios.names)} scenarios x {scenarios.time.size} steps: "
          f"kernel {kernel:.1f} candidates/s, python-control {reference:.2f} candidates/s, "
          f"ratio {kernel / reference:.0f}x")
    print(f"constraint metrics: batched {metrics:.0f} candidates/s (radius and both loops' Ms "
          f"on {grid.omega.size} frequencies), python-control {reference_metrics:.1f} "
          f"candidates/s (radius only), ratio {metrics / reference_metrics:.0f}x")


if __name__ == "__main__":
    main()
