"""Replay on the nonlinear model: small-signal agreement with the linear loop, the
`validate` command's files, determinism, and the causes it names."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from auvtune.analysis.replay import NonlinearScenarios, simulate_nonlinear
from auvtune.loop.baseline import imc_baseline
from auvtune.loop.discrete import discretise
from auvtune.loop.plants import build_loop
from auvtune.model.nonlinear import nonlinear_model, trim
from auvtune.sim.scenarios import DEFAULT_ATTITUDE_STEP
from auvtune.sim.simulate import Scenarios, simulate_batch

DT, HORIZON, BANDWIDTH = 0.05, 30.0, 20.0


def _step(time, value):
    return Scenarios(time=time, reference=np.full((1, time.size), value),
                     disturbance=np.zeros((1, time.size)), names=["step"], error_bound=1e3)


def _small_signal_runs(vehicle, loop_name, horizon=HORIZON, noise=None, **controller):
    """A 1 % step about the cruise trim (1 % of U; 1 % of the 5 deg attitude step) on the
    linear evaluator and on the nonlinear loop, with the same controller options and the
    same sensor-noise record ``noise`` (relative to the step); returns (linear output,
    nonlinear output's deviation from trim, step). The velocity loop's linear plant takes
    the drag's tangent at cruise, X_u + X_u|u| U, the one documented difference of the
    linearisation (docs/model.md)."""
    model = nonlinear_model(vehicle)
    state, held = trim(model)
    speed = vehicle.environment.cruise_speed
    linear_vehicle = vehicle
    if loop_name == "velocity":
        h = vehicle.hull
        linear_vehicle = vehicle.with_overrides({"hull.X_u": h.X_u + h.X_u_abs_u * speed})
        step, operating, bias = 0.01 * speed, speed, held[0]
    else:
        step, operating, bias = 0.01 * DEFAULT_ATTITUDE_STEP, 0.0, 0.0
    loop = build_loop(linear_vehicle, loop_name)
    gains = imc_baseline(loop).as_array()[None, :]
    time = np.arange(round(horizon / DT)) * DT
    noise = None if noise is None else step * noise[None, :time.size]
    about_zero = dataclasses.replace(_step(time, step), noise=noise)
    linear = simulate_batch(discretise(loop, DT), gains, about_zero,
                            filter_bandwidth=BANDWIDTH, record=True, **controller)
    about_trim = dataclasses.replace(_step(time, operating + step), noise=noise)
    scenarios = NonlinearScenarios(linear=about_trim, current=np.zeros((1, time.size)),
                                   wave=np.zeros((1, time.size)), current_time=None)
    nonlinear = simulate_nonlinear(model, loop_name, gains, scenarios,
                                   filter_bandwidth=BANDWIDTH, limit=loop.limit,
                                   initial=(state, held), bias=bias, operating=operating,
                                   **controller)
    return linear.outputs[0, 0], nonlinear.outputs[0, 0] - operating, step


@pytest.mark.parametrize(("loop_name", "controller"), [
    ("velocity", {}), ("roll", {}), ("pitch", {}),
    ("velocity", {"derivative": "measurement", "setpoint_weight": 0.5}),
])
def test_small_signal_step_agrees_with_the_linear_loop(vehicle, loop_name, controller):
    """The nonlinear loop and the linear evaluator agree to 1 % of a 1 % step about trim,
    also with the derivative on the measurement and half the reference in the P term."""
    linear, deviation, step = _small_signal_runs(vehicle, loop_name, **controller)
    assert np.max(np.abs(linear)) > 0.5 * step  # the step is followed
    assert np.max(np.abs(deviation - linear)) < 0.01 * step


def test_sensor_noise_enters_the_nonlinear_loop_as_the_linear_one(vehicle):
    """With one noise record (0.3 of the step per sample) on both loops they still agree to
    1 % of the step, while the noise moves the linear output by far more than that."""
    noise = 0.3 * np.random.default_rng(5).standard_normal(round(10.0 / DT))
    options = {"derivative": "measurement", "setpoint_weight": 0.5}
    linear, deviation, step = _small_signal_runs(vehicle, "velocity", 10.0, noise, **options)
    quiet, _, _ = _small_signal_runs(vehicle, "velocity", 10.0, **options)
    assert np.max(np.abs(linear - quiet)) > 0.05 * step
    assert np.max(np.abs(deviation - linear)) < 0.01 * step


@pytest.fixture(scope="module")
def pitch_run(tmp_path_factory):
    """A short pitch run with waves (baseline, paper and one user gain set)."""
    from auvtune.cli.main import main

    folder = tmp_path_factory.mktemp("runs") / "pitch"
    with pytest.raises(SystemExit) as exit_info:
        main(["simulate", "pitch", "--wave", "--gains", "11.789,4.04,23.83", "--horizon", "20",
              "--no-plots", "--seed", "3", "--out", str(folder)])
    assert exit_info.value.code == 0
    return folder


def test_validate_writes_its_files_and_is_reproducible(pitch_run, tmp_path, run_cli):
    first, second = tmp_path / "a", tmp_path / "b"
    code, out, err = run_cli("validate", str(pitch_run), "--out", str(first))
    assert code == 0, err
    assert "linear vs nonlinear" in out
    code, _, err = run_cli("validate", str(pitch_run), "--out", str(second))
    assert code == 0, err
    assert sorted(p.name for p in first.iterdir()) == [".auvtune", "response_nonlinear.csv",
                                                        "validate.csv", "validate.png"]
    assert (first / "validate.csv").read_bytes() == (second / "validate.csv").read_bytes()
    table = pd.read_csv(first / "validate.csv")
    # README, Nonlinear validation: linear_, nonlinear_ and diff_ of each metric, then the rest
    metrics = ["itae", "overshoot_pct", "settling_time_s", "recovery_time_s", "peak_control",
               "saturation_time_s"]
    assert list(table.columns) == [
        "loop", "source", "scenario", "kp", "ki", "kd",
        *[f"{kind}_{name}" for name in metrics for kind in ("linear", "nonlinear", "diff")],
        "max_output_diff", "thrust_clipped_s", "roll_moment_capped_s", "min_thrust_demand",
        "max_roll_deg", "max_pitch_deg", "nonlinear_diverged", "disagreement", "seed"]
    assert set(table["source"]) == {"baseline", "paper", "user"}
    assert (table["diff_itae"] == table["nonlinear_itae"] - table["linear_itae"]).all()
    # an existing result is not replaced without --force
    code, out, err = run_cli("validate", str(pitch_run), "--out", str(first))
    assert code == 1 and "already exists" in err and out == ""


def test_validate_refuses_bad_input(pitch_run, tmp_path, run_cli):
    code, _, err = run_cli("validate", str(tmp_path / "missing"))
    assert code == 1 and "holds no finished run" in err
    # the run's 20 s horizon ends before its 150 s current step
    code, out, err = run_cli("validate", str(pitch_run), "--current", "2", "--out",
                             str(tmp_path / "x"))
    assert code == 2 and err == "error: --current-time must lie in [0, horizon), got 150 s\n"
    assert out == "" and not (tmp_path / "x").exists()


def test_a_current_from_astern_beyond_cruise_speed_needs_reverse_thrust(tmp_path, run_cli):
    """The linear loop holds 2.57 m/s in a 4 m/s current from astern by commanding negative
    thrust; the fin cannot reverse, so the nonlinear vehicle drifts faster and validate
    says why."""
    run = tmp_path / "velocity"
    code, _, err = run_cli("simulate", "velocity", "--idealised", "--gains",
                           "5.789,0.161,17.516",
                           "--current", "4", "--current-time", "10", "--horizon", "40",
                           "--no-plots", "--out", str(run))
    assert code == 0, err
    code, _, err = run_cli("validate", str(run))
    assert code == 0, err
    table = pd.read_csv(run / "validate" / "validate.csv")
    assert (table["min_thrust_demand"] < 0).all()
    assert table["disagreement"].str.contains("cannot reverse").all()
    response = pd.read_csv(run / "validate" / "response_nonlinear.csv")
    end = response[response["time_s"] == response["time_s"].max()]
    assert (end["output"] > end["reference"] + 0.1).all()
    baseline = end[end["source"] == "baseline"].iloc[0]  # the fastest of the three gain sets
    assert abs(baseline["output_linear"] - baseline["reference"]) < 0.1


def test_with_the_munk_moment_the_pitch_loop_is_lost(tmp_path):
    """With the Munk moment (hull.munk = true: Fossen's C_A in full in the nonlinear model,
    the same terms in the linear one) the bare hull's heave-pitch is unstable (+3.86 1/s,
    docs/model.md) and the pitch loop cannot hold it with 1 N*m: the linear run diverges and
    the nonlinear vehicle tumbles past 90 deg, which validate names."""
    from auvtune.analysis.validate import validate_run
    from auvtune.runs.execute import execute_run
    from auvtune.settings import RunSettings

    settings = RunSettings(loop="pitch", scenario={"wave": True, "horizon": 20.0},
                           gains=["11.789,4.04,23.83"])
    execute_run(settings, tmp_path / "run", optimise=False, plots=False)
    table = validate_run(tmp_path / "run", {"vehicle_overrides": {"hull.munk": True}}).table
    assert (table["max_pitch_deg"] > 90).all()
    assert table["linear_itae"].isna().all()
    assert table["disagreement"].str.contains("linear run diverged").all()


def test_validate_replays_the_runs_sensor_noise_on_both_loops(tmp_path):
    """A roll run with a 1 % attitude step about trim and sensor noise (0.3 of the step,
    derivative on the measurement, b = 0.5), replayed with the IMC baseline: validate's
    nonlinear replay agrees with its linear one to 1 % of the step although the noise
    changes the ITAE several-fold, so both see one noise record; another seed changes both
    alike. (The paper's roll gains are left out: they hold the loop in a saturated limit
    cycle, where the two plants part whatever the noise.)"""
    from auvtune.analysis.validate import validate_run
    from auvtune.runs.execute import execute_run
    from auvtune.settings import RunSettings

    step = 0.01 * DEFAULT_ATTITUDE_STEP
    settings = RunSettings(loop="roll",
                           scenario={"reference": step, "horizon": 10.0,
                                     "sensor_noise": 0.3 * step},
                           controller={"derivative": "measurement", "setpoint_weight": 0.5},
                           idealised=True)  # the nonlinear replay's controller
    execute_run(settings, tmp_path / "run", optimise=False, plots=False)

    def baseline(overrides=None):
        table = validate_run(tmp_path / "run", overrides).table
        return table[table["source"] == "baseline"].iloc[0]

    first, other, quiet = baseline(), baseline({"seed": 7}), baseline({"scenario": {"sensor_noise": 0.0}})
    assert first["linear_itae"] > 2 * quiet["linear_itae"]  # the noise matters
    for row in (first, other):
        assert row["disagreement"] == "agree"
        assert row["max_output_diff"] < 0.01 * step
        assert row["nonlinear_itae"] == pytest.approx(row["linear_itae"], rel=0.01)
    for kind in ("linear", "nonlinear"):
        assert abs(other[f"{kind}_itae"] - first[f"{kind}_itae"]) > 0.1 * first[f"{kind}_itae"]
