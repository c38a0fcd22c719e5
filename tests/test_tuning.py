"""Disturbances, batched evaluation, cost, GA and tuning runs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import scipy.signal

from auvtune.errors import ConfigError
from auvtune.loop.discrete import DiscreteLoop, discretise
from auvtune.loop.plants import build_loop
from auvtune.settings import GAOptions, RunSettings, ScenarioSettings
from auvtune.settings.fields import parse_current
from auvtune.sim.cost import cost_bound, integral_costs, penalised
from auvtune.sim.disturbances import wave_filter, wave_gain, wave_realisation
from auvtune.sim.reference import reference_costs
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import Scenarios, simulate_batch
from auvtune.tuning.ga import GASettings, run_ga
from auvtune.tuning.tune import tune
from auvtune.units import strip

SMALL_GA = GAOptions(population=12, generations=4)


def test_ga_finds_known_optimum():
    """Shifted sphere, optimum at (1.5, -2, 0.7) with value 0 (DEAP benchmarks style)."""
    optimum = np.array([1.5, -2.0, 0.7])
    result = run_ga(lambda x: ((x - optimum) ** 2).sum(axis=1), np.array([[-5.0, 5.0]] * 3),
                    GASettings(population=40, generations=60), seed=3)
    assert result.best == pytest.approx(optimum, rel=0.01)
    assert result.best_cost < 1e-3


def test_ga_same_seed_same_result_and_no_global_trace():
    import random

    random.seed(123)
    before = random.random()
    random.seed(123)
    f = lambda x: np.abs(x - 1).sum(axis=1)  # noqa: E731
    size = GASettings(population=12, generations=4)
    a = run_ga(f, np.array([[0.0, 3.0]] * 3), size, seed=7)
    b = run_ga(f, np.array([[0.0, 3.0]] * 3), size, seed=7)
    assert np.array_equal(a.best, b.best) and a.log == b.log
    assert random.random() == before  # the caller's random state is restored


def test_itae_of_first_order_loop_matches_closed_form():
    """Integrator plant K/s under P control: e(t) = exp(-K Kp t), ITAE = 1 / (K Kp)^2.

    Sampling at dt makes the discrete loop's ITAE (1 - c dt) / c^2 (c = K Kp), so the
    tolerance is the relative sampling effect c dt.
    """
    gain, kp, dt = 2.0, 0.5, 0.001
    model = DiscreteLoop(ad=np.array([[1.0]]), bu=np.array([gain * dt]), bd=np.array([0.0]),
                         c=np.array([1.0]), dt=dt, limit=1e9, first_column=np.array([0]))
    time = np.arange(int(20 / dt)) * dt
    scenarios = Scenarios(time=time, reference=np.ones((1, time.size)),
                          disturbance=np.zeros((1, time.size)), names=["step"], error_bound=1e3)
    result = simulate_batch(model, np.array([[kp, 0.0, 0.0]]), scenarios, filter_bandwidth=10.0)
    c = gain * kp
    assert result.costs["itae"][0, 0] == pytest.approx(1 / c**2, rel=2 * c * dt)
    assert result.costs["iae"][0, 0] == pytest.approx(1 / c, rel=2 * c * dt)
    # u_k = kp e_k with e_k = (1 - c dt)^k falling monotonically: TV = kp (e_0 - e_last)
    e_last = (1 - c * dt) ** (time.size - 1)
    assert result.costs["control_tv"][0, 0] == pytest.approx(kp * (1 - e_last), rel=1e-9)


def test_integral_costs_of_exponential():
    # e = exp(-t/tau): IAE = tau, ISE = tau/2, ITAE = tau^2, ITSE = tau^2/4 (textbook integrals)
    tau, dt = 2.0, 1e-4
    t = np.arange(int(40 / dt)) * dt
    costs = integral_costs(np.exp(-t / tau), t)
    assert costs["iae"] == pytest.approx(tau, rel=1e-3)
    assert costs["ise"] == pytest.approx(tau / 2, rel=1e-3)
    assert costs["itae"] == pytest.approx(tau**2, rel=1e-3)
    assert costs["itse"] == pytest.approx(tau**2 / 4, rel=1e-3)


def test_penalty_is_finite_and_worse_than_bounded_runs():
    bound = cost_bound("itae", 1e3, 100.0)
    costs = penalised(np.array([10.0, np.nan]), np.array([False, True]), np.array([100.0, 30.0]),
                      "itae", 1e3, 100.0)
    assert np.isfinite(costs).all() and costs[1] > bound >= costs[0]


@pytest.fixture(scope="module")
def velocity_case(vehicle):
    loop = build_loop(vehicle, "velocity")
    spec = ScenarioSettings(horizon=60.0, current="0.1-4", current_levels=3, current_time=30.0)
    scenarios = build_scenarios(loop, spec, vehicle.environment.cruise_speed,
                                np.random.default_rng(0))
    return loop, discretise(loop, spec.dt), scenarios


def test_batched_matches_reference_evaluator(velocity_case):
    loop, model, scenarios = velocity_case
    gains = np.random.default_rng(5).uniform([0, 0, 0], [80, 20, 20], size=(4, 3))
    batched = simulate_batch(model, gains, scenarios, filter_bandwidth=20.0, saturate=False)
    reference = reference_costs(loop, model.dt, gains, scenarios, filter_bandwidth=20.0)
    for name in ("itae", "iae", "ise", "itse"):
        assert batched.costs[name] == pytest.approx(reference[name], rel=1e-8)


@pytest.mark.parametrize("loop_name", ["roll", "pitch"])
@pytest.mark.parametrize("derivative", ["error", "measurement"])
def test_roll_and_pitch_match_reference_evaluator(vehicle, loop_name, derivative):
    """Against waves and against a 5 deg step (two scenarios), the batched evaluator's linear
    loop equals python-control's (auvtune.sim.reference: c2d of the full plant,
    interconnect, forced_response) for stabilising gains around the paper's scale."""
    loop = build_loop(vehicle, loop_name)
    rng = np.random.default_rng(0)
    step = build_scenarios(loop, ScenarioSettings(horizon=30.0), 0.0, rng)
    waves = build_scenarios(loop, ScenarioSettings(horizon=30.0, wave=True), 0.0, rng)
    scenarios = Scenarios(time=step.time,
                          reference=np.vstack([step.reference, waves.reference]),
                          disturbance=np.vstack([step.disturbance, waves.disturbance]),
                          names=step.names + waves.names, error_bound=step.error_bound)
    gains = np.random.default_rng(7).uniform([5, 0, 1], [40, 10, 20], size=(4, 3))
    options = dict(filter_bandwidth=20.0, setpoint_weight=0.7, derivative=derivative)
    model = discretise(loop, 0.05)
    batched = simulate_batch(model, gains, scenarios, saturate=False, **options)
    assert not batched.diverged.any()
    reference = reference_costs(loop, model.dt, gains, scenarios, **options)
    for name in ("itae", "iae", "ise", "itse"):
        assert batched.costs[name] == pytest.approx(reference[name], rel=1e-8)


def test_unstable_candidate_gets_finite_penalty(velocity_case):
    _, model, scenarios = velocity_case
    # negative-feedback sign flipped through a huge derivative gain with a fast filter: diverges
    result = simulate_batch(model, np.array([[1e6, 1e6, 1e6], [20.0, 2.0, 1.0]]), scenarios,
                            filter_bandwidth=1e3, saturate=False)
    assert result.diverged[0].all() and not result.diverged[1].any()
    assert all(np.isfinite(v).all() for v in result.costs.values())


def test_wave_spectrum_matches_filter():
    """Welch estimate of a long record (one-sided, per Hz) against Fossen's convention: the
    one-sided spectrum per rad/s is |h(j w)|^2, i.e. 2 pi |h|^2 per Hz."""
    spec = ScenarioSettings(wave=True, wave_form="paper")
    dt = 0.1
    time = np.arange(200_000) * dt
    record = wave_realisation(spec, time, np.random.default_rng(1))
    freq, psd = scipy.signal.welch(record, fs=1 / dt, nperseg=4096)
    omega = 2 * np.pi * freq
    h = wave_filter(spec)(1j * omega)
    expected = 2 * np.pi * np.abs(np.asarray(h).ravel()) ** 2
    band = (omega > 0.4) & (omega < 1.2)  # around omega0 = 0.73 rad/s
    ratio = psd[band] / expected[band]
    assert np.median(ratio) == pytest.approx(1.0, abs=0.1)
    assert np.all(np.abs(ratio - 1) < 0.5)


def test_paper_wave_form_has_no_zero_at_origin():
    fossen = wave_filter(ScenarioSettings(wave=True, wave_form="paper"))
    paper = wave_filter(ScenarioSettings(wave=True, wave_form="eq46"))
    assert abs(np.asarray(fossen(1e-6j)).item()) < 1e-3
    assert abs(np.asarray(paper(0j)).item()) == pytest.approx(
        wave_gain(ScenarioSettings(wave=True, wave_form="paper")) / 0.7302**2)


@pytest.mark.parametrize(
    "text, levels, message",
    [
        ("4-0.1", 5, "--current '4-0.1': LOW must be below HIGH, e.g. 0.1-4"),
        ("abc", 5, "--current 'abc': expected a speed in m/s such as 2 or a range LOW-HIGH such as 0.1-4"),
        ("1-2-3", 5, "--current '1-2-3': expected a speed in m/s such as 2 or a range LOW-HIGH such as 0.1-4"),
        ("0.1-4", 0, "--current-levels must be >= 1, got 0"),
    ],
)
def test_bad_current(text, levels, message):

    with pytest.raises(ConfigError) as info:
        parse_current(text, levels)
    assert str(info.value) == message


def test_current_levels():
    assert parse_current("0.1-4", 5) == pytest.approx((0.1, 1.075, 2.05, 3.025, 4.0))
    assert parse_current("2", 5) == (2.0,)


@pytest.mark.parametrize("loop, scenario", [
    ("velocity", ScenarioSettings(horizon=80.0, current=(1.0, 3.0), current_time=40.0)),
    ("roll", ScenarioSettings(horizon=60.0, wave=True)),
    ("pitch", ScenarioSettings(horizon=60.0, wave=True)),
])
def test_ga_no_worse_than_feasible_baseline_and_paper(vehicle, loop, scenario):
    # the GA is constrained (Ms <= 2, stable): it must beat the seeds that meet the same
    # constraints (roll's IMC baseline has Ms > 2 and the paper's roll gains are unstable)
    result = tune(vehicle, RunSettings(loop=loop, scenario=scenario, ga=SMALL_GA, seed=1))
    table = result.gains.set_index("source")
    assert table.loc["ga", "feasible"]
    for source in ("baseline", "paper"):
        if table.loc[source, "feasible"]:
            assert table.loc["ga", "cost"] <= table.loc[source, "cost"]
    # the columns: tests/test_golden.py, against README's list
    assert set(result.response["source"]) == {"ga", "baseline", "paper", "open_loop"}


def test_velocity_with_current_and_waves(vehicle):
    loop = build_loop(vehicle, "velocity")
    spec = ScenarioSettings(horizon=60.0, current=(0.5, 2.0), current_time=30.0, wave=True,
                            wave_realisations=2)
    scenarios = build_scenarios(loop, spec, vehicle.environment.cruise_speed,
                                np.random.default_rng(0))
    assert scenarios.names[1] == "current 0.5 m/s at 30 s, waves #2"
    assert len(scenarios.names) == 4
    # the wave part is the surge force as an equivalent current: gain / -X_u [m/s per unit]
    assert loop.wave_gain == pytest.approx(vehicle.hull.wave_surge_gain / -vehicle.hull.X_u)
    before_step = scenarios.disturbance[:, : int(30.0 / spec.dt)]
    assert before_step.std(axis=1).min() > 0
    assert not np.array_equal(scenarios.disturbance[0], scenarios.disturbance[1])


def test_same_seed_identical_files_other_seed_other_search(vehicle, tmp_path):
    from auvtune.runs.record import write_run

    settings = RunSettings(loop="pitch", scenario=ScenarioSettings(horizon=40.0, wave=True),
                           ga=SMALL_GA, seed=11)
    for name in ("a", "b"):
        write_run(tune(vehicle, settings), tmp_path / name, command_line=[],
                  vehicle_path="default", plots=False)
    for file in ("gains.csv", "ga_log.csv", "response.csv"):
        assert (tmp_path / "a" / file).read_bytes() == (tmp_path / "b" / file).read_bytes()
    # another seed is another search (and another wave record): the GA's gains and its
    # log differ, not only the seed column
    other = RunSettings(loop="pitch", scenario=settings.scenario, ga=SMALL_GA, seed=12)
    write_run(tune(vehicle, other), tmp_path / "c", command_line=[],
              vehicle_path="default", plots=False)
    first, second = (pd.read_csv(tmp_path / name / "gains.csv").rename(columns=strip)
                     .set_index("source") for name in ("a", "c"))
    gains = ["kp", "ki", "kd"]
    assert not np.array_equal(first.loc["ga", gains], second.loc["ga", gains])
    first_log, second_log = (pd.read_csv(tmp_path / name / "ga_log.csv").rename(columns=strip)
                             for name in ("a", "c"))
    assert not first_log["mean"].equals(second_log["mean"])


def test_cli_tuning_run_writes_documented_files(run_cli, tmp_path):
    out = tmp_path / "run"
    code, stdout, err = run_cli("velocity", "--current", "0.5-2", "--current-levels", "2",
                                "--horizon", "60", "--current-time", "30", "--population", "8",
                                "--generations", "2", "--out", str(out))
    assert code == 0, err
    for name in ("gains.csv", "response.csv", "ga_log.csv", "run.json", "response.png",
                 "convergence.png"):
        assert (out / name).exists()
    gains = pd.read_csv(out / "gains.csv").rename(columns=strip)
    assert list(gains["source"]) == ["ga", "baseline", "paper"]
    import json

    manifest = json.loads((out / "run.json").read_text())
    assert manifest["seed"] == 0 and "deap" in manifest["versions"]
    assert manifest["settings"]["scenario"]["current"] == "0.5-2"
    assert manifest["currents"] == [0.5, 2.0]


def test_cli_simulate_paper_gains(run_cli, tmp_path):
    out = tmp_path / "sim"
    code, _, err = run_cli("simulate", "roll", "--wave", "--gains", "78.35,0.249,131.53",
                           "--horizon", "40", "--out", str(out), "--no-plots")
    assert code == 0, err
    gains = pd.read_csv(out / "gains.csv").rename(columns=strip).set_index("source")
    assert list(gains.index) == ["baseline", "paper", "user"]
    # the user's gains are Eq. 62's, which the paper row carries too: same loop, same results
    columns = ["kp", "ki", "kd", "cost", "itae", "control_tv", "spectral_radius", "diverged"]
    assert gains.loc["user", columns].equals(gains.loc["paper", columns])


@pytest.mark.parametrize("args, message", [
    (["velocity", "--current", "4-0.1"], "error: --current '4-0.1': LOW must be below HIGH"),
    (["velocity", "--current", "abc"], "error: --current 'abc': expected a speed"),
    (["velocity", "--population", "0"], "error: --population must be >= 4, got 0"),
    (["simulate", "pitch", "--wave", "--gains", "1,2"], "error: --gains '1,2': expected three numbers"),
    (["simulate", "pitch", "--wave", "--gains", "nan,1,2"], "error: --gains 'nan,1,2': gain kp must be a finite number >= 0, got nan"),
    (["roll", "--current", "1"], "error: --current applies to the velocity loop"),
    (["velocity", "--cost", "foo"], "error: --cost 'foo': expected one of itae, iae, ise, itse"),
    (["velocity", "--bounds", "1:0,0:1,0:1"], "error: --bounds '1:0,0:1,0:1': need 0 <= LOW < HIGH"),
    (["velocity", "--cost", "itea"], "error: --cost 'itea': expected one of itae, iae, ise, itse; did you mean 'itae'?"),
])
def test_bad_tuning_options_write_nothing(run_cli, tmp_path, args, message):
    out = tmp_path / "never"
    code, stdout, err = run_cli(*args, "--out", str(out))
    assert code == 2  # a command-line value: a usage error
    assert err.startswith(message) and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_minimal_realisation_keeps_the_input_output_map(vehicle):
    from auvtune.model.linalg import minimal_realisation

    loop = build_loop(vehicle, "velocity")
    a, b, c = minimal_realisation(loop.plant.A, loop.plant.B, loop.plant.C)
    # the hull's roll rate and angle never reach the surge speed: 10 -> 8 states
    assert (loop.plant.nstates, a.shape[0]) == (10, 8)
    for omega in (1e-3, 0.2, 3.0, 40.0):
        s = 1j * omega
        full = loop.plant.C @ np.linalg.solve(s * np.eye(10) - loop.plant.A, loop.plant.B)
        reduced = c @ np.linalg.solve(s * np.eye(8) - a, b)
        assert reduced == pytest.approx(full, rel=1e-9)


@pytest.mark.parametrize("loop_name", ["velocity", "roll", "pitch"])
def test_discretised_loop_is_the_zero_order_hold_of_the_plant(vehicle, loop_name):
    """The kernel steps ``ad`` row i from ``first_column[i]`` on. Whatever was dropped below
    the quasi-triangle, the stepped loop must be the plant's zero-order hold: its Markov
    parameters c ad^k b equal those of python-control's c2d of the full (unreduced,
    untransformed) plant, for the command and the disturbance."""
    import control as ct

    loop = build_loop(vehicle, loop_name)
    dt = 0.05
    model = discretise(loop, dt)
    full = ct.c2d(ct.ss(loop.plant.A, loop.plant.B, loop.plant.C, loop.plant.D), dt, "zoh")
    stepped = np.zeros_like(model.ad)  # the matrix the kernel multiplies by
    for i, first in enumerate(model.first_column):
        stepped[i, first:] = model.ad[i, first:]
    for column, b in ((0, model.bu), (1, model.bd)):
        x_ref = full.B[:, column]
        x = b
        scale = abs(full.C @ x_ref).max() + 1e-300
        for _ in range(400):  # 20 s of impulse response
            assert float(model.c @ x) == pytest.approx(float((full.C @ x_ref)[0]),
                                                       abs=1e-9 * scale)
            x, x_ref = stepped @ x, full.A @ x_ref
