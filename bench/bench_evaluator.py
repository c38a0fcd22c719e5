"""Benchmark: how close the batched evaluator runs to the machine's limit.

From one run, on the velocity loop (5 current levels 0.1-4 m/s, 300 s at 50 ms, saturation
off so that the python-control reference applies): row-steps per second of the parallel,
vectorised kernel, of the previous release's scalar kernel (kept below verbatim as the
baseline), and of the python-control reference (:mod:`auvtune.sim.reference`); the FLOPs per
row-step of the loop, counted from its Schur structure, times the kernel's rate against the
peak measured in the same run (a large float64 matrix product on all threads); and the
scaling over population 40, 200, 1000 x 5 scenarios x 1 and 20 plants. A row-step is one
sample of one (candidate, plant, scenario) row. Timings are the best of ``--repeat`` runs;
on a shared machine read the ratios, which are measured side by side.

Run: PYTHONPATH=. python bench/bench_evaluator.py [--threads N] [--repeat 3]
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np
from numba import njit

from auvtune.analysis.robust import PERTURBED
from auvtune.loop.discrete import DiscreteLoop, discretise
from auvtune.loop.plants import build_loop
from auvtune.model import place_caudal_poles
from auvtune.model.vehicle import load_vehicle
from auvtune.settings import ScenarioSettings
from auvtune.sim.reference import reference_costs
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import set_threads, simulate_batch

FILTER = 20.0
SCALAR_COSTS = ("iae", "ise", "itae", "itse", "control_tv")
# add, subtract or multiply per row-step of the PID, saturation and cost updates (see
# auvtune.sim.kernel._step_block): error 1, measured error 1, P, I, D terms and their sum 8,
# clamping test and integral 3, derivative filter 4, u^2 sum 2, IAE 2, ISE 3, ITAE 3,
# ITSE 4, total variation 2
PID_FLOPS = 33


@njit(cache=True)
def _simulate_rows(ad, first_column, bu, bd, c, kp, ki, kdn, decay, dt, limit, saturate,
                   reference, disturbance, n_scen, bound, record, costs, diverged,
                   divergence_step, outputs, controls):  # pragma: no cover - compiled by numba
    """Step every (candidate, scenario) row through the horizon; row = cand * n_scen + s.

    Accumulates IAE, ISE, ITAE, ITSE (rectangle rule, :mod:`auvtune.sim.cost`) and the total
    variation of the actuator command, sum |u_k - u_(k-1)|, in ``costs``.
    After divergence the error is held at ``bound`` for the rest of the horizon.
    """
    rows = kp.size
    n = ad.shape[0]
    steps = reference.shape[1]
    for row in range(rows):
        s = row % n_scen
        x = np.zeros(n)
        x_next = np.zeros(n)
        y = 0.0
        integral = 0.0
        filt = 0.0
        iae = ise = itae = itse = total_variation = 0.0
        u_previous = 0.0
        for k in range(steps):
            t = k * dt
            e = reference[s, k] - y
            if not (abs(e) <= bound):  # also catches NaN and inf
                diverged[row] = True
                divergence_step[row] = k
                for j in range(k, steps):
                    tj = j * dt
                    iae += bound * dt
                    ise += bound * bound * dt
                    itae += tj * bound * dt
                    itse += tj * bound * bound * dt
                    if record:
                        outputs[row, j] = np.nan
                        controls[row, j] = np.nan
                break
            u = kp[row] * e + ki[row] * integral + kdn[row] * (e - filt)
            if saturate:
                u_sat = min(max(u, -limit), limit)
                # clamping: integrate unless saturated with the error pushing further out
                if u_sat == u or e * u < 0.0:
                    integral += e * dt
                u = u_sat
            else:
                integral += e * dt
            filt = decay * filt + (1.0 - decay) * e
            ae = abs(e)
            iae += ae * dt
            ise += e * e * dt
            itae += t * ae * dt
            itse += t * e * e * dt
            if k > 0:
                total_variation += abs(u - u_previous)
            u_previous = u
            if record:
                outputs[row, k] = y
                controls[row, k] = u
            d = disturbance[s, k]
            y = 0.0
            for i in range(n):
                acc = bu[i] * u + bd[i] * d
                for j in range(first_column[i], n):
                    acc += ad[i, j] * x[j]
                x_next[i] = acc
                y += c[i] * acc
            x, x_next = x_next, x
        costs[row, 0] = iae
        costs[row, 1] = ise
        costs[row, 2] = itae
        costs[row, 3] = itse
        costs[row, 4] = total_variation



def scalar_costs(model: DiscreteLoop, gains, scenarios) -> dict[str, np.ndarray]:
    """The scalar kernel's costs ``(P, S)`` of the linear loop."""
    n_cand, n_scen = gains.shape[0], scenarios.reference.shape[0]
    rows = n_cand * n_scen
    costs = np.zeros((rows, len(SCALAR_COSTS)))
    dummy = np.zeros((1, 1))
    _simulate_rows(model.ad, model.first_column, model.bu, model.bd, model.c,
                   np.repeat(gains[:, 0], n_scen), np.repeat(gains[:, 1], n_scen),
                   np.repeat(gains[:, 2] * FILTER, n_scen), math.exp(-FILTER * model.dt),
                   model.dt, model.limit, False, scenarios.reference, scenarios.disturbance,
                   n_scen, scenarios.error_bound, False, costs, np.zeros(rows, np.bool_),
                   np.zeros(rows, np.int64), dummy, dummy)
    return {name: costs[:, i].reshape(n_cand, n_scen) for i, name in enumerate(SCALAR_COSTS)}


def flops_per_row_step(model: DiscreteLoop) -> int:
    """Multiply-adds of x+ = Ad x + bu u + bd d on the quasi-triangle, y = c x, and the PID."""
    n = model.ad.shape[0]
    triangle = int(sum(n - j for j in model.first_column))
    return 2 * triangle + 3 * n + 2 * n + PID_FLOPS


def best_time(function, repeat: int, clock=time.perf_counter) -> float:
    times = []
    for _ in range(repeat):
        start = clock()
        function()
        times.append(clock() - start)
    return min(times)


def per_core_speedup(model, gains, scenarios, repeat: int) -> tuple[float, float]:
    """Row-steps per CPU-second of both kernels on one thread (less sensitive to other
    processes on a shared machine than wall time), population 40."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        row_steps = gains.shape[0] * scenarios.reference.size
        new = best_time(lambda: simulate_batch(model, gains, scenarios, filter_bandwidth=FILTER,
                                               saturate=False), repeat, time.process_time)
        old = best_time(lambda: scalar_costs(model, gains, scenarios), repeat,
                        time.process_time)
    finally:
        numba.set_num_threads(threads)
    return row_steps / new, row_steps / old


def peak_flops(repeat: int, size: int = 3000) -> float:
    """Float64 matrix product on all threads: 2 n^3 / time [FLOP/s]."""
    a = np.random.default_rng(0).standard_normal((size, size))
    b = np.random.default_rng(1).standard_normal((size, size))
    a @ b
    return 2.0 * size**3 / best_time(lambda: a @ b, repeat)


def perturbed_models(vehicle, count: int, dt: float) -> list[DiscreteLoop]:
    """The nominal velocity loop and ``count - 1`` with coefficients scaled by U(0.8, 1.2)."""
    placement = place_caudal_poles(vehicle)
    factors = np.random.default_rng(2).uniform(0.8, 1.2, size=(count - 1, len(PERTURBED)))
    models = [discretise(build_loop(vehicle, "velocity", placement), dt)]
    for row in factors:
        overrides = {}
        for key, factor in zip(PERTURBED, row, strict=True):
            section, name = key.split(".")
            overrides[key] = getattr(getattr(vehicle, section), name) * factor
        loop = build_loop(vehicle.with_overrides(overrides), "velocity", placement)
        models.append(discretise(loop, dt))
    return models


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=None, help="default: all cores")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--reference-sample", type=int, default=2,
                        help="candidates the (slow) reference evaluates; its rate is per row")
    args = parser.parse_args()
    threads = set_threads(args.threads)
    vehicle = load_vehicle()
    loop = build_loop(vehicle, "velocity")
    spec = ScenarioSettings(horizon=300.0, dt=0.05, current="0.1-4", current_levels=5)
    scenarios = build_scenarios(loop, spec, vehicle.environment.cruise_speed,
                                np.random.default_rng(0))
    model = discretise(loop, spec.dt)
    steps, n_scen = scenarios.time.size, len(scenarios.names)
    gains = np.random.default_rng(1).uniform([0, 0, 0], [100, 30, 30], size=(1000, 3))
    flops = flops_per_row_step(model)
    peak = peak_flops(args.repeat)
    print(f"velocity loop: {loop.plant.nstates} states, {model.ad.shape[0]} after reduction; "
          f"{n_scen} scenarios x {steps} steps; {threads} threads, "
          f"{numba.threading_layer() if threads else ''} layer")

    def batched(population: int, models):
        return lambda: simulate_batch(models, gains[:population], scenarios,
                                      filter_bandwidth=FILTER, saturate=False)

    start = time.perf_counter()
    batched(1, model)()
    scalar_costs(model, gains[:1], scenarios)
    print(f"kernel warm-up (compile or cache load, once per process): "
          f"{time.perf_counter() - start:.2f} s")

    row_steps = 40 * n_scen * steps
    new_rate = row_steps / best_time(batched(40, model), args.repeat)
    scalar_rate = row_steps / best_time(lambda: scalar_costs(model, gains[:40], scenarios),
                                        args.repeat)
    sample = gains[: args.reference_sample]
    start = time.perf_counter()
    reference = reference_costs(loop, spec.dt, sample, scenarios, filter_bandwidth=FILTER)
    reference_rate = len(sample) * n_scen * steps / (time.perf_counter() - start)

    new = simulate_batch(model, gains[:200], scenarios, filter_bandwidth=FILTER, saturate=False)
    old = scalar_costs(model, gains[:200], scenarios)
    difference = max(float(np.max(np.abs(new.costs[name] - old[name]) / np.abs(old[name])))
                     for name in SCALAR_COSTS)
    versus_reference = max(float(np.max(np.abs(new.costs[name][: len(sample)] - reference[name])
                                        / np.abs(reference[name])))
                           for name in ("iae", "ise", "itae", "itse"))

    print(f"peak (float64 matrix product, all threads): {peak / 1e9:8.1f} GFLOP/s")
    print(f"FLOPs per row-step (Schur structure + PID): {flops}")
    print("population 40 x 5 scenarios x 1 plant:")
    for name, rate in (("parallel kernel", new_rate), ("scalar kernel", scalar_rate),
                       ("python-control", reference_rate)):
        print(f"  {name:16s} {rate / 1e6:10.3f} M row-steps/s  {rate * flops / 1e9:7.2f} GFLOP/s"
              f"  {rate * flops / peak:6.1%} of peak")
    print("scaling (parallel kernel):")
    print(f"  {'population':>10} {'plants':>6} {'rows':>7} {'time [s]':>9} "
          f"{'M row-steps/s':>14} {'of peak':>8} {'time / 1 plant':>15}")
    sustained = new_rate
    models = perturbed_models(vehicle, 20, spec.dt)
    for population in (40, 200, 1000):
        single = None
        for plants in (1, 20):
            elapsed = best_time(batched(population, models[:plants]), args.repeat)
            rate = population * plants * n_scen * steps / elapsed
            single = elapsed if plants == 1 else single
            if population == 1000 and plants == 1:
                sustained = rate
            print(f"  {population:10d} {plants:6d} {population * plants * n_scen:7d} "
                  f"{elapsed:9.3f} {rate / 1e6:14.2f} {rate * flops / peak:8.1%} "
                  f"{elapsed / single:15.2f}")
    new_cpu, old_cpu = per_core_speedup(model, gains[:40], scenarios, args.repeat)
    print(f"per core (CPU time, 1 thread, population 40): parallel kernel {new_cpu / 1e6:.1f}, "
          f"scalar kernel {old_cpu / 1e6:.1f} M row-steps/CPU-s, {new_cpu / old_cpu:.2f}x")
    print(f"max relative difference vs python-control reference: {versus_reference:.2e}")
    print(f"ratio_vs_reference: {new_rate / reference_rate:.1f}")
    print(f"speedup_vs_scalar: {new_rate / scalar_rate:.2f}")
    print(f"fraction_of_peak: {sustained * flops / peak:.3f}")
    print(f"max_relative_difference: {difference:.2e}")


if __name__ == "__main__":
    main()
