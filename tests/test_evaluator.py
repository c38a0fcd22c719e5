"""The parallel, vectorised evaluator against the scalar kernel it replaces, across thread
counts, row orders and stacked plants.

The reference is the scalar kernel of the previous release, kept here verbatim (one
(candidate, scenario) row at a time, one core): an independent implementation of the
same sampled loop with the same operation order per row.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from numba import njit

from auvtune.loop.discrete import discretise
from auvtune.loop.plants import build_loop
from auvtune.model import place_caudal_poles
from auvtune.settings import ScenarioSettings
from auvtune.sim.metrics import RECOVERY_BAND
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import simulate_batch

NAMES = ("iae", "ise", "itae", "itse", "control_tv", "control_rms")


@njit(cache=True)
def _simulate_rows(ad, first_column, bu, bd, c, kp, ki, kdn, decay, dt, limit, saturate,
                   reference, disturbance, n_scen, bound, record, costs, diverged,
                   divergence_step, outputs, controls, setpoint_weight, on_measurement,
                   noise, noisy, step_index, band, last_outside):  # pragma: no cover - numba
    """Step every (candidate, scenario) row through the horizon; row = cand * n_scen + s.

    Accumulates IAE, ISE, ITAE, ITSE of the true error r - y (rectangle rule,
    :mod:`auvtune.sim.cost`), the total variation of the actuator command,
    sum |u_k - u_(k-1)|, and sum u_k^2 in ``costs``.
    After divergence the error is held at ``bound`` for the rest of the horizon.
    The controller sees y_m = y + noise: proportional on b r - y_m, integral on r - y_m,
    derivative on r - y_m (error) or -y_m (measurement). ``last_outside[row]`` is the
    last sample at or after ``step_index`` with |r - y| > band |r| (-1: none).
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
        iae = ise = itae = itse = total_variation = square_sum = 0.0
        u_previous = 0.0
        for k in range(steps):
            t = k * dt
            r = reference[s, k]
            e = r - y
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
            if step_index >= 0 and k >= step_index and abs(e) > band * abs(r):
                last_outside[row] = k
            y_m = y + noise[s, k] if noisy else y
            e_m = r - y_m  # the error the controller sees (e itself without noise)
            e_d = -y_m if on_measurement else e_m
            u = kp[row] * (setpoint_weight * r - y_m) + ki[row] * integral + kdn[row] * (
                e_d - filt)
            if saturate:
                u_sat = min(max(u, -limit), limit)
                # clamping: integrate unless saturated with the error pushing further out
                if u_sat == u or e_m * u < 0.0:
                    integral += e_m * dt
                u = u_sat
            else:
                integral += e_m * dt
            filt = decay * filt + (1.0 - decay) * e_d
            square_sum += u * u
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
        costs[row, 5] = square_sum



def scalar_batch(model, gains, scenarios, *, filter_bandwidth, saturate, setpoint_weight,
                 derivative):
    """Costs ``(P, S)`` by name, diverged and last-outside samples from the scalar kernel."""
    n_cand, n_scen = gains.shape[0], scenarios.reference.shape[0]
    steps = scenarios.time.size
    rows = n_cand * n_scen
    costs = np.zeros((rows, len(NAMES)))
    diverged = np.zeros(rows, dtype=np.bool_)
    divergence_step = np.full(rows, steps, dtype=np.int64)
    outputs = np.zeros((rows, steps))
    controls = np.zeros((rows, steps))
    noisy = scenarios.noise is not None
    noise = scenarios.noise if noisy else np.zeros((1, 1))
    last_outside = np.full(rows, -1, dtype=np.int64)
    _simulate_rows(model.ad, model.first_column, model.bu, model.bd, model.c,
                   np.repeat(gains[:, 0], n_scen), np.repeat(gains[:, 1], n_scen),
                   np.repeat(gains[:, 2] * filter_bandwidth, n_scen),
                   math.exp(-filter_bandwidth * model.dt), model.dt, model.limit, saturate,
                   scenarios.reference, scenarios.disturbance, n_scen, scenarios.error_bound,
                   True, costs, diverged, divergence_step, outputs, controls,
                   float(setpoint_weight), derivative == "measurement", noise, noisy,
                   scenarios.step_index, RECOVERY_BAND, last_outside)
    costs[:, 5] = np.sqrt(costs[:, 5] / steps)
    shape = (n_cand, n_scen)
    out = {name: costs[:, i].reshape(shape) for i, name in enumerate(NAMES)}
    out["diverged"] = diverged.reshape(shape)
    out["divergence_step"] = divergence_step.reshape(shape)
    out["outputs"] = outputs.reshape(n_cand, n_scen, steps)
    return out


def _case(vehicle, loop_name, noise=0.01):
    loop = build_loop(vehicle, loop_name)
    current = "0.1-4" if loop_name == "velocity" else None
    spec = ScenarioSettings(horizon=40.0, current=current, current_levels=3, current_time=20.0,
                            sensor_noise=noise)
    scenarios = build_scenarios(loop, spec, vehicle.environment.cruise_speed,
                                np.random.default_rng(3))
    return loop, discretise(loop, spec.dt), scenarios


def _gains(loop, count=13, seed=0):
    """Random gains around the paper's scale, one set of huge gains (saturates, or diverges
    on the linear loop) and one of positive feedback (diverges on the linear loop)."""
    scale = np.array([80.0, 20.0, 20.0]) if loop.name == "velocity" else np.array([5, 1, 1.0])
    gains = np.random.default_rng(seed).uniform(0, 1, size=(count, 3)) * scale
    gains[4] = [1e6, 1e6, 1e6]
    gains[7] = -scale
    return gains


OPTIONS = dict(filter_bandwidth=20.0, saturate=True, setpoint_weight=0.6,
               derivative="measurement")


@pytest.mark.parametrize("loop_name", ["velocity", "roll", "pitch"])
@pytest.mark.parametrize("saturate,derivative", [(True, "error"), (True, "measurement"),
                                                 (False, "error")])
def test_parallel_kernel_equals_scalar_kernel(vehicle, loop_name, saturate, derivative):
    loop, model, scenarios = _case(vehicle, loop_name)
    gains = _gains(loop)
    options = {**OPTIONS, "saturate": saturate, "derivative": derivative}
    new = simulate_batch(model, gains, scenarios, record=True, **options)
    old = scalar_batch(model, gains, scenarios, **options)
    assert not old["diverged"].all()
    assert old["diverged"].any() != saturate  # the linear loop has diverging rows
    for name in NAMES:
        assert new.costs[name] == pytest.approx(old[name], rel=1e-12, abs=0.0)
    assert np.array_equal(new.diverged, old["diverged"])
    assert np.array_equal(new.divergence_time, old["divergence_step"] * model.dt)
    np.testing.assert_allclose(new.outputs, old["outputs"], rtol=1e-12, atol=0.0)


def _bits(result) -> bytes:
    parts = [result.costs[name] for name in NAMES]
    parts += [result.diverged, result.divergence_time, result.recovery_time]
    return b"".join(np.ascontiguousarray(p).tobytes() for p in parts)


def test_one_and_two_threads_give_identical_bits(vehicle):
    loop, model, scenarios = _case(vehicle, "velocity")
    gains = _gains(loop, count=37)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = simulate_batch(model, gains, scenarios, **OPTIONS)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = simulate_batch(model, gains, scenarios, **OPTIONS)
    finally:
        numba.set_num_threads(before)
    assert _bits(one) == _bits(two)


def test_a_single_block_gives_the_bits_of_the_parallel_kernel(vehicle):
    """One block of LANES rows runs in the calling thread (_run_block); the same
    rows as part of a larger, parallel batch have the same bits."""
    from auvtune.sim.simulate import LANES

    loop, model, scenarios = _case(vehicle, "velocity")
    gains = _gains(loop, count=LANES // len(scenarios.names) + 40)
    part = gains[:LANES // len(scenarios.names)]
    alone = simulate_batch(model, part, scenarios, **OPTIONS)  # one block
    together = simulate_batch(model, gains, scenarios, **OPTIONS)  # several, in parallel
    for name in NAMES:
        assert np.array_equal(alone.costs[name], together.costs[name][:len(part)]), name
    assert np.array_equal(alone.recovery_time, together.recovery_time[:len(part)])


def test_row_order_does_not_change_a_row(vehicle):
    loop, model, scenarios = _case(vehicle, "velocity")
    gains = _gains(loop, count=21)
    order = np.random.default_rng(9).permutation(len(gains))
    straight = simulate_batch(model, gains, scenarios, **OPTIONS)
    shuffled = simulate_batch(model, gains[order], scenarios, **OPTIONS)
    for name in NAMES:
        assert straight.costs[name][order].tobytes() == shuffled.costs[name].tobytes()
    assert np.array_equal(straight.recovery_time[order], shuffled.recovery_time)
    # a population of one (seven padding rows) gives the same row too
    alone = simulate_batch(model, gains[2:3], scenarios, **OPTIONS)
    assert alone.costs["itae"][0].tobytes() == straight.costs["itae"][2].tobytes()


def test_many_plants_in_one_call_equal_per_plant_calls(vehicle):
    """A nominal and two perturbed velocity loops, plus the roll loop (other order and
    limit: zero-padded) on the same scenarios, in one call."""
    loop, model, scenarios = _case(vehicle, "velocity")
    placement = place_caudal_poles(vehicle)
    perturbed = [vehicle.with_overrides({"hull.X_u": vehicle.hull.X_u * f,
                                         "hull.mass": vehicle.hull.mass / f})
                 for f in (0.8, 1.25)]
    models = [model] + [discretise(build_loop(v, "velocity", placement), model.dt)
                        for v in perturbed]
    models.append(discretise(build_loop(vehicle, "roll"), model.dt))
    assert len({m.ad.shape[0] for m in models}) > 1  # padding is exercised
    gains = _gains(loop, count=11)
    stacked = simulate_batch(models, gains, scenarios, record=True, **OPTIONS)
    assert stacked.costs["itae"].shape == (11, len(models), len(scenarios.names))
    for p, single_model in enumerate(models):
        single = simulate_batch(single_model, gains, scenarios, record=True, **OPTIONS)
        for name in NAMES:
            assert stacked.costs[name][:, p].tobytes() == single.costs[name].tobytes()
        assert np.array_equal(stacked.diverged[:, p], single.diverged)
        assert np.array_equal(stacked.outputs[:, p], single.outputs, equal_nan=True)


def test_fast_csv_writer_gives_the_bytes_of_pandas():
    import pandas as pd

    from auvtune.runs.folders import CSV_CHUNK_ROWS, csv_text

    rng = np.random.default_rng(4)
    values = rng.standard_normal(500) * 10.0 ** rng.integers(-300, 300, 500)
    values[[3, 7]] = [np.nan, -0.0]
    frame = pd.DataFrame({
        "time_s": np.arange(500) * 0.05, "count": np.arange(500),
        "scenario": rng.choice(['current 1 m/s', 'waves #1, current 2 m/s', 'a "b"'], 500),
        "value": values, "same": np.full(500, 2.57),
    })
    assert csv_text(frame) == frame.to_csv(index=False)
    # written in chunks of rows: the same bytes across chunk boundaries, and with no rows
    long = pd.concat([frame] * 70, ignore_index=True)  # 35 000 rows: three chunks
    assert len(long) > 2 * CSV_CHUNK_ROWS and csv_text(long) == long.to_csv(index=False)
    assert csv_text(frame.iloc[:0]) == frame.iloc[:0].to_csv(index=False)


def test_a_file_written_in_pieces_is_whole_or_absent(tmp_path):
    import pandas as pd
    import pytest

    from auvtune.runs.folders import CSV_CHUNK_ROWS, csv_chunks, write_text

    frame = pd.DataFrame({"time_s": np.arange(3 * CSV_CHUNK_ROWS) * 0.05, "source": "ga"})
    done = tmp_path / "response.csv"
    write_text(done, csv_chunks(frame))
    assert done.read_text() == frame.to_csv(index=False)

    def failing():
        yield "time_s,source\n"
        raise RuntimeError("the writer failed after its first piece")

    with pytest.raises(RuntimeError):
        write_text(tmp_path / "half.csv", failing())
    assert [p.name for p in tmp_path.iterdir()] == ["response.csv"]  # no half file, no temp


def test_envelope_keeps_each_pixel_columns_extremes():
    from auvtune.plots import envelope

    time = np.arange(100_003) * 0.01
    signal = np.sin(time * 7.0) + np.random.default_rng(2).standard_normal(time.size)
    signal[500] = np.nan
    t, y = envelope(time, signal, 200)
    assert y.size <= 3 * 200 + 1 and np.all(np.diff(t) > 0)
    assert t[0] == time[0] and t[-1] == time[-1]
    width = -(-time.size // 200)  # equal runs of samples, one per pixel column
    for low in range(0, time.size, width):
        part = signal[low:low + width]
        inside = (t >= time[low]) & (t <= time[min(low + width, time.size) - 1])
        assert np.nanmax(y[inside]) == np.nanmax(part)
        assert np.nanmin(y[inside]) == np.nanmin(part)
    assert np.nanmax(y) == np.nanmax(signal) and np.nanmin(y) == np.nanmin(signal)


def test_threads_option_out_of_range_is_one_line_error(run_cli, tmp_path):
    code, _, err = run_cli("velocity", "--threads", "0", "--out", str(tmp_path / "run"))
    assert code == 2 and "--threads must be between 1 and" in err  # a usage error
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "run").exists()
