"""The batched nonlinear evaluator (``--plant nonlinear``): against the per-row replay it
replaced, independent of the batch, the controller options, and tuning on it end to end."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from auvtune.loop.plants import build_loop
from auvtune.model import place_caudal_poles
from auvtune.model.motion_lanes import (
    BUFFER_ROWS,
    CURRENT,
    DERIV,
    EXTERNAL,
    INPUTS,
    LANES,
    rhs_lanes,
    sin_cos,
)
from auvtune.model.nonlinear import derivatives, nonlinear_model, trim
from auvtune.runs import execute as runner
from auvtune.settings import RunSettings, ScenarioSettings
from auvtune.sim.cost import integral_costs
from auvtune.sim.nonlinear import (
    controller_options,
    nonlinear_scenarios,
    simulate_nonlinear_batch,
    substeps_for,
)
from auvtune.sim.nonlinear_reference import replay_rows
from auvtune.sim.simulate import set_threads

HISTORIES = (("outputs", "outputs"), ("controls", "controls"), ("thrust", "thrust_demand"),
             ("moment", "roll_moment_demand"), ("roll", "roll"), ("pitch", "pitch"))
# velocity gains: gentle, the default run's saturating optimum, the paper's, hard ones
VELOCITY_GAINS = np.array([[25.0, 4.0, 7.0], [1478.0, 1993.0, 96.2], [5.8, 0.16, 17.5],
                           [4000.0, 9000.0, 0.0], [300.0, 80.0, 20.0]])


def _setup(vehicle, loop_name, scenario, **controller):
    placement = place_caudal_poles(vehicle)
    loop = build_loop(vehicle, loop_name, placement)
    settings = RunSettings(loop=loop_name, scenario=ScenarioSettings(**scenario),
                           controller=controller)
    force = -vehicle.hull.X_u if loop_name == "velocity" else 1.0
    scenarios = nonlinear_scenarios(loop, settings, vehicle.environment.cruise_speed, force)
    return nonlinear_model(vehicle, placement), loop, settings, scenarios


@pytest.fixture(scope="module")
def velocity(vehicle):
    """Velocity loop, 30 s, currents 0.5 m/s and 3.5 m/s from astern at 15 s (the second
    needs reverse thrust, so the fin clips at 0 N)."""
    return _setup(vehicle, "velocity", {"horizon": 30.0, "current": "0.5-3.5",
                                        "current_levels": 2, "current_time": 15.0})


def test_sin_cos_is_within_two_ulp_of_libm():
    """The vectorisable sine and cosine against libm's (math.sin, math.cos) over angles up
    to 1e6 rad: within 2 units in the last place of the result (Cephes' stated accuracy
    is about 1 ulp on [-pi/4, pi/4]), or near a zero of the function within the residual of
    the three-part reduction by pi/4, about 1e-31 per unit of the angle."""
    angles = np.concatenate([np.random.default_rng(2).uniform(-s, s, 4000)
                             for s in (1e-3, 1.0, 10.0, 1e6)])
    angles = np.concatenate([angles, [0.0, np.pi / 4, np.pi / 2, -np.pi, 3 * np.pi / 4]])
    for angle in angles:
        sine, cosine = sin_cos(angle)
        for got, exact in ((sine, math.sin(angle)), (cosine, math.cos(angle))):
            bound = 2 * np.spacing(abs(exact)) + 1e-30 * max(1.0, abs(angle))
            assert abs(got - exact) <= bound, angle


@pytest.mark.parametrize("munk", [0.0, 1.0])
def test_rhs_lanes_is_rhs_in_every_lane(vehicle, munk):
    """Random states, inputs, currents and forces: each lane of the vector right-hand side
    equals the scalar one (:func:`auvtune.model.motion.rhs`) to 1e-13 of each rate's
    scale: the same operations in the same order, but for sine and cosine (2 ulp). With and
    without the Munk entries of C_A (``hull.munk``), which the shipped vehicle drops."""
    model = dataclasses.replace(nonlinear_model(vehicle), munk_factor=munk)
    x0, u0 = trim(model)
    rng = np.random.default_rng(3)
    buffer = np.zeros((BUFFER_ROWS, LANES))
    buffer[:19] = x0[:, None] + 0.3 * rng.normal(size=(19, LANES))
    buffer[INPUTS:INPUTS + 6] = u0[:, None] + 10 * rng.normal(size=(6, LANES))
    buffer[EXTERNAL:EXTERNAL + 6] = 5 * rng.normal(size=(6, LANES))
    buffer[CURRENT] = rng.normal(size=LANES)
    flat = buffer.ravel().copy()
    arrays = model.arrays()
    rhs_lanes(flat, *arrays[:4], *arrays[5:])
    rates = flat.reshape(BUFFER_ROWS, LANES)[DERIV:DERIV + 19]
    for lane in range(LANES):
        expected = derivatives(model, buffer[:19, lane], buffer[INPUTS:INPUTS + 6, lane],
                               np.array([buffer[CURRENT, lane], 0.0, 0.0]),
                               buffer[EXTERNAL:EXTERNAL + 6, lane])
        np.testing.assert_allclose(rates[:, lane], expected, rtol=1e-13,
                                   atol=1e-13 * np.max(np.abs(expected)))


@pytest.mark.parametrize("case", ["velocity", "pitch"])
def test_batched_rows_equal_the_per_row_replay(vehicle, velocity, case):
    """Every history of every row equals the replay's (the per-row loop on the scalar
    right-hand side that ``validate`` ran before) to 1e-9 of its scale (only sine and cosine
    differ, by 2 ulp at most; on these runs the histories are in fact the same bits, their
    angles being small): velocity with saturation,
    reverse-thrust clipping; pitch with waves, sensor noise, derivative
    on the measurement and a setpoint weight. The kernel's costs equal those integrated
    from the histories (:func:`auvtune.sim.cost.integral_costs`) to 1e-12 relative, the
    summation order being the only difference."""
    if case == "velocity":
        model, loop, settings, scenarios = velocity
        gains = VELOCITY_GAINS
    else:
        model, loop, settings, scenarios = _setup(
            vehicle, "pitch", {"horizon": 40.0, "wave": True, "sensor_noise": 0.002},
            derivative="measurement", setpoint_weight=0.5)
        gains = np.array([[225.6, 282.5, 12.41], [19.9, 12.2, 3.4], [11.8, 4.0, 23.8]])
    options = {"filter_bandwidth": 20.0, "limit": loop.limit,
               "setpoint_weight": settings.setpoint_weight, "derivative": settings.derivative}
    batch = simulate_nonlinear_batch(model, loop.name, gains, scenarios, record=True,
                                     **options)
    steps = substeps_for(model, float(scenarios.linear.time[1]))  # the batch's, by default
    reference = replay_rows(model, loop.name, gains, scenarios, substeps=steps, **options)
    for name, field in HISTORIES:
        holder = batch.result if field in ("outputs", "controls") else batch
        got = getattr(holder, field)
        scale = np.nanmax(np.abs(reference[name])) or 1.0
        np.testing.assert_allclose(got, reference[name], rtol=0, atol=1e-9 * scale,
                                   equal_nan=True, err_msg=name)
    assert np.array_equal(batch.result.diverged, reference["diverged"])
    if case == "velocity":
        assert np.nanmin(reference["thrust"]) < 0.0  # the clipping is exercised
    time = scenarios.linear.time
    for i in range(len(gains)):
        for s in range(scenarios.linear.reference.shape[0]):
            if reference["diverged"][i, s]:
                continue
            error = scenarios.linear.reference[s] - reference["outputs"][i, s]
            itae = integral_costs(error, time)["itae"]
            np.testing.assert_allclose(batch.result.costs["itae"][i, s], itae, rtol=1e-12)


@pytest.mark.parametrize("case, itae_tolerance, output_tolerance",
                         [("velocity", 2e-4, 5e-5), ("roll", 2e-6, 2e-6)])
def test_the_integration_step_against_a_fine_step(vehicle, velocity, case, itae_tolerance,
                                                  output_tolerance):
    """The default RK4 step (``STEP_BOUND``, 3 steps per 50 ms sample) against 60 steps per
    sample, a converged integration of the same loop (60 and 120 steps agree to 1e-7 on
    the ITAE), on tuned gains with the controller as flown (latency, back-calculation,
    Tustin's filter): velocity with currents of 0.5 and 3.5 m/s, ITAE within 2e-4 relative
    (measured 4.9e-5; the fin's thrust clip at 0 N, which RK4 steps across, sets most of
    it), outputs within 5e-5 of their excursion (1.1e-5); roll with waves, 2e-6 on both
    (3.2e-7, 5.1e-7). One step per sample misses every bound (3.2e-4, 8.1e-5; 1.7e-5,
    4.3e-5)."""
    if case == "velocity":
        model, loop, settings, scenarios = velocity
        gains = np.array([[1478.0, 1993.0, 96.2], [233.5, 194.2, 48.89],
                          [863.9, 402.6, 157.8]])
    else:
        model, loop, settings, scenarios = _setup(vehicle, "roll", {"horizon": 40.0,
                                                                    "wave": True})
        gains = np.array([[15.97, 135.0, 8.703], [30.0, 200.0, 12.0]])
    options = controller_options(settings, loop)

    def run(substeps):
        return simulate_nonlinear_batch(model, loop.name, gains, scenarios, record=True,
                                        substeps=substeps, **options).result

    default, fine = run(None), run(60)
    assert not fine.diverged.any()
    np.testing.assert_allclose(default.costs["itae"], fine.costs["itae"], rtol=itae_tolerance)
    excursion = np.max(np.abs(fine.outputs - fine.outputs[..., :1]), axis=-1, keepdims=True)
    assert np.all(np.abs(default.outputs - fine.outputs) <= output_tolerance * excursion)


def test_rows_do_not_depend_on_the_batch_or_the_threads(velocity):
    """40 gain sets (several blocks, run in parallel) against each alone, in reverse order
    and on one thread: every cost the same bits."""
    model, loop, _, scenarios = velocity
    gains = np.random.default_rng(5).uniform([10, 0, 0], [2000, 2500, 120], size=(40, 3))

    def costs(g):
        result = simulate_nonlinear_batch(model, "velocity", g, scenarios,
                                          filter_bandwidth=20.0, limit=loop.limit).result
        return np.stack([result.costs[name] for name in ("itae", "iae", "control_tv")])

    together = costs(gains)
    assert np.array_equal(costs(gains[::-1])[:, ::-1], together)
    for i in (0, 17, 39):
        assert np.array_equal(costs(gains[i:i + 1])[:, 0], together[:, i])
    used = set_threads(None)
    try:
        set_threads(1)
        assert np.array_equal(costs(gains), together)
    finally:
        set_threads(used)


def test_latency_delays_the_command_by_whole_samples(velocity):
    """With one sample of latency the vehicle still rests at sample 1 (the command of sample
    0 has not arrived: the actuator holds the PID's zero), and from then on lags the loop
    without latency by one sample until the first command that depends on the output."""
    model, loop, _, scenarios = velocity
    gains = np.array([[50.0, 0.0, 0.0]])
    runs = [simulate_nonlinear_batch(model, "velocity", gains, scenarios, filter_bandwidth=20.0,
                                     limit=loop.limit, record=True, latency=n).result
            for n in (0, 1)]
    prompt, late = runs[0].outputs[0, 0], runs[1].outputs[0, 0]
    assert prompt[1] > 0.0 and late[1] == 0.0
    assert late[2] == prompt[1]  # both received kp * r at sample 0 from rest
    assert runs[1].controls[0, 0, 0] == runs[0].controls[0, 0, 0]


def test_back_calculation_is_the_integral_where_nothing_saturates(velocity):
    """Unsaturated, back-calculation integrates ki e (the term) where clamping integrates e
    and multiplies by ki: the same loop up to rounding (1e-9 relative on ITAE); saturated,
    it winds up less than no anti-windup at all. Asymmetric limits bound the command."""
    model, loop, _, scenarios = velocity
    gains = np.array([[20.0, 3.0, 5.0]])
    common = {"filter_bandwidth": 20.0, "limit": 1e6}
    clamp = simulate_nonlinear_batch(model, "velocity", gains, scenarios, **common).result
    back = simulate_nonlinear_batch(model, "velocity", gains, scenarios, antiwindup="backcalc",
                                    tracking_time=1.0, **common).result
    np.testing.assert_allclose(back.costs["itae"], clamp.costs["itae"], rtol=1e-9)
    bounded = simulate_nonlinear_batch(model, "velocity", VELOCITY_GAINS[1:2], scenarios,
                                       filter_bandwidth=20.0, limit=(0.0, 127.0),
                                       record=True).result
    assert np.nanmin(bounded.controls) >= 0.0 and np.nanmax(bounded.controls) <= 127.0
    symmetric = simulate_nonlinear_batch(model, "velocity", VELOCITY_GAINS[1:2], scenarios,
                                         filter_bandwidth=20.0, limit=127.0,
                                         record=True).result
    assert np.nanmin(symmetric.controls) < 0.0


@pytest.mark.parametrize("options, message", [
    ({"antiwindup": "backcalc"}, "back-calculation needs a tracking time > 0 s, got None"),
    ({"antiwindup": "reset"}, "unknown anti-windup 'reset': expected clamp or backcalc"),
    ({"latency": -1}, "latency must be >= 0 samples, got -1"),
])
def test_bad_controller_options_are_refused(velocity, options, message):
    from auvtune.errors import ConfigError

    model, loop, _, scenarios = velocity
    with pytest.raises(ConfigError) as caught:
        simulate_nonlinear_batch(model, "velocity", VELOCITY_GAINS[:1], scenarios,
                                 filter_bandwidth=20.0, limit=loop.limit, **options)
    assert str(caught.value) == message


TUNE = ["velocity", "--plant", "nonlinear", "--current", "2", "--current-time", "10",
        "--horizon", "20", "--population", "8", "--generations", "2", "--no-plots"]
RESULTS = ("gains.csv", "ga_log.csv", "response.csv")


def test_tuning_on_the_nonlinear_model_end_to_end(run_cli, tmp_path, monkeypatch):
    """``--plant nonlinear`` through the command line: recorded in run.json, the same bytes
    for the same seed, and an interrupted run resumed from its checkpoint gives them too.
    The run's costs are the nonlinear loop's, not the linear one's."""
    first, second, resumed = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for folder in (first, second):
        code, _, err = run_cli(*TUNE, "--out", str(folder))
        assert code == 0, err
    for name in RESULTS:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    assert json.loads((first / "run.json").read_text())["settings"]["plant"] == "nonlinear"
    linear = tmp_path / "linear"
    code, _, err = run_cli(*[a for a in TUNE if a not in ("--plant", "nonlinear")],
                           "--out", str(linear))
    assert code == 0, err
    assert (linear / "gains.csv").read_bytes() != (first / "gains.csv").read_bytes()

    real = runner.tune

    def interrupted(*args, on_generation=None, **kwargs):
        def hook(entry):
            if on_generation is not None:
                on_generation(entry)
            if entry["generation"] == 1:
                raise KeyboardInterrupt
        return real(*args, on_generation=hook, **kwargs)

    monkeypatch.setattr(runner, "tune", interrupted)
    code, _, _ = run_cli(*TUNE, "--out", str(resumed))
    assert code == 130 and (resumed / "checkpoint.json").exists()
    monkeypatch.setattr(runner, "tune", real)
    code, _, err = run_cli("velocity", "--resume", str(resumed))
    assert code == 0, err
    for name in RESULTS:
        assert (resumed / name).read_bytes() == (first / name).read_bytes(), name


@pytest.mark.parametrize("extra, message", [
    (["--plant", "quadratic"], "error: --plant 'quadratic': expected one of linear, nonlinear"),
    (["--plant", "nonlinear", "--robust-samples", "2"],
     "error: --plant nonlinear cannot be combined with --robust-samples: robust tuning "
     "perturbs the linear model (use one of the two)"),
])
def test_bad_plant_combinations_are_refused_in_one_line(run_cli, tmp_path, extra, message):
    """A bad command-line value: exit 2 (a usage error), one line, nothing written."""
    code, out, err = run_cli("velocity", *extra, "--out", str(tmp_path / "run"))
    assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith(message)
    assert "Traceback" not in err and not (tmp_path / "run").exists()


def test_joint_tuning_refuses_the_nonlinear_plant():
    """Joint tuning has its own (linear, two-input) evaluator: a nonlinear plant is refused."""
    from auvtune.errors import ConfigError
    from auvtune.tuning.joint_search import JointSettings

    with pytest.raises(ConfigError, match="joint tuning runs on the linear loop"):
        JointSettings(velocity=RunSettings(loop="velocity", plant="nonlinear"),
                      roll=RunSettings(loop="roll", plant="nonlinear"))
