"""The default (as-flown) runs against the deployability acceptance: robustness to model
errors, the sensor noise in every replay, the roll loop's Ms bound. The thresholds are the
acceptance's (docs/model.md, "The loop as it will fly"), not figures of this code."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auvtune.settings import RunSettings
from auvtune.tuning.problem import constraints_of
from auvtune.units import strip


def test_the_roll_loop_as_flown_has_the_tighter_ms_bound():
    """max_ms_roll bounds roll's Ms as flown, the smaller of the two bounds holds, and
    neither the other loops nor the idealised roll loop are touched."""
    limits = RunSettings(loop="roll").constraints
    assert constraints_of(limits, flown_loop="roll").max_ms == 1.8
    assert constraints_of(limits, flown_loop="velocity").max_ms == 2.0
    assert constraints_of(limits).max_ms == 2.0  # idealised: no flown loop
    tighter = RunSettings(loop="roll", constraints={"max_ms": 1.5}).constraints
    assert constraints_of(tighter, flown_loop="roll").max_ms == 1.5
    off = RunSettings(loop="roll", constraints={"max_ms_roll": None}).constraints
    assert constraints_of(off, flown_loop="roll").max_ms == 2.0
    unbounded = RunSettings(loop="roll", constraints={"max_ms": None}).constraints
    assert constraints_of(unbounded, flown_loop="roll").max_ms == 1.8


def test_a_default_roll_problem_uses_the_roll_bound_and_the_idealised_one_not(vehicle):
    from auvtune.tuning.problem import tuning_problem

    short = {"wave": True, "horizon": 5.0}
    flown = tuning_problem(vehicle, RunSettings(loop="roll", scenario=short))
    paper = tuning_problem(vehicle, RunSettings(loop="roll", scenario=short, idealised=True))
    assert flown.constraints.max_ms == 1.8
    assert paper.constraints.max_ms == 2.0


def test_validate_replays_the_vehicles_default_sensor_noise(tmp_path):
    """With the vehicle file's sensor noise (no --sensor-noise), validate's linear replay is
    the run's own evaluation: the same ITAE as gains.csv, which the noise changes (the
    replay once dropped the default noise and reported the noiseless ITAE)."""
    from auvtune.analysis.validate import validate_run
    from auvtune.runs.execute import execute_run

    settings = RunSettings(loop="velocity", scenario={"current": "1", "horizon": 40.0,
                                                      "current_time": 20.0},
                           gains=["234.9,194.4,31.72"])  # the default run's GA gains
    result = execute_run(settings, tmp_path / "run", optimise=False, plots=False)
    run_itae = result.gains.set_index("source")["itae"]
    table = validate_run(tmp_path / "run").table.set_index("source")
    quiet = validate_run(tmp_path / "run", {"scenario": {"sensor_noise": 0.0}}).table
    quiet = quiet.set_index("source")
    for source in ("baseline", "paper", "user"):
        assert table.loc[source, "linear_itae"] == pytest.approx(run_itae[source], rel=1e-9)
    # 3 mm/s of speed noise moves these fast gains' true speed by about 1 mm/s RMS: +10 %
    assert abs(quiet.loc["user", "linear_itae"] - run_itae["user"]) > 0.05 * run_itae["user"]


def _default_run(tmp_path, args):
    folder = tmp_path / args[0]
    subprocess.run([sys.executable, "-m", "auvtune", *args, "--out", str(folder),
                    "--no-plots", "--checks", "none"], check=True, capture_output=True)
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("args", [["velocity", "--current", "0.1-4"], ["roll", "--wave"],
                                  ["pitch", "--wave"]], ids=lambda a: a[0])
def test_default_gains_hold_on_perturbed_vehicles(tmp_path, args):
    """``auvtune robust RUNDIR --samples 200 --spread 10%`` on each default run: the GA's
    gains stable on at least 99 % of the vehicles and Ms <= 2.2 on at least 95 % (the
    acceptance of the loop as flown; 2.2 is the verdict's worst-Ms threshold)."""
    from auvtune.analysis.robust import assess_robustness

    report = assess_robustness(_default_run(tmp_path, args), samples=200, spread=0.1,
                               sources=["ga"])
    ga = report.samples[report.samples["source"] == "ga"]
    assert len(ga) == 200
    assert ga["stable"].mean() >= 0.99
    assert np.mean(ga["ms"] <= 2.2) >= 0.95


def test_the_joint_loop_is_flown_by_default_and_one_loop_is_the_single_loop_kernel(vehicle):
    """Joint tuning as flown: the LQR inner loop, one sample of latency, the fin's thrust
    range [0, 127] N. With the other loop open the joint kernel is the single-loop kernel
    (an independent implementation: its own delay line in auvtune.loop.discrete, its own
    per-side clamping) on the same loop as flown, so latency, asymmetric limits, sensor
    noise, back-calculation and the hull's quadratic surge drag reach the joint loop
    exactly; --idealised gives the paper's loop (no delay states, the linear drag)."""
    from auvtune.runs.joint_run import joint_settings
    from auvtune.sim.simulate import simulate_batch
    from auvtune.tuning.joint_search import joint_problem

    options = {"current": "0.5-3", "current_levels": 2, "current_time": 10.0,
               "horizon": 20.0, "population": 4, "generations": 1}
    flown = joint_problem(vehicle, joint_settings("velocity,roll", options))
    paper = joint_problem(vehicle, joint_settings("velocity,roll",
                                                  {**options, "idealised": True}))
    assert flown.singles[0].model.bounds == pytest.approx((0.0, 127.0), abs=0.5)
    assert flown.model.ad.shape[0] > paper.model.ad.shape[0]  # the inner loop, the delay
    assert flown.singles[0].model.surge_drag is not None  # the quadratic drag, as flown
    assert paper.singles[0].model.surge_drag is None
    for i, single in enumerate(flown.singles):
        assert single.model.latency == 1
        gains = np.zeros((2, 6))
        gains[:, 3 * i:3 * i + 3] = [[30.0, 5.0, 8.0], [400.0, 60.0, 40.0]]
        settings = (flown.settings.velocity, flown.settings.roll)[i]
        # as the single run flies it: its sensor's noise record and back-calculation
        assert single.scenarios.noise is not None and settings.antiwindup == "backcalc"
        result = flown.evaluate(gains)[0]  # a 3 m/s current from astern needs F < 0
        reference = simulate_batch(single.model, gains[:, 3 * i:3 * i + 3], single.scenarios,
                                   **settings.simulation_options())
        own = flown.scenarios.owner == i
        for name in ("itae", "iae", "control_tv"):
            np.testing.assert_allclose(result.costs[name][:, own, i], reference.costs[name],
                                       rtol=1e-8)


def _holdable(folder) -> list[str]:
    """The run's scenarios that the verdict does not name a physical limit."""
    import pandas as pd

    checks = pd.read_csv(folder / "checks.csv")
    limits = set(checks.loc[checks["status"] == "LIMIT", "check"])
    names = pd.read_csv(folder / "validate" / "validate.csv")["scenario"].unique()
    return [name for name in names if name not in limits]


def _validated(tmp_path, args):
    from auvtune.analysis.validate import validate_run

    folder = tmp_path / args[0]
    subprocess.run([sys.executable, "-m", "auvtune", *args, "--out", str(folder),
                    "--no-plots"], check=True, capture_output=True)
    table = validate_run(folder).table
    (folder / "validate").mkdir()
    table.to_csv(folder / "validate" / "validate.csv", index=False)
    return folder, table[table["source"] == "ga"].set_index("scenario")


@pytest.mark.slow
@pytest.mark.parametrize("args", [["roll", "--wave"], ["pitch", "--wave"]],
                         ids=lambda a: a[0])
def test_default_attitude_gains_agree_with_the_nonlinear_model(tmp_path, args):
    """The GA's roll and pitch gains: nonlinear ITAE within 10 % of the linear one on the
    run's scenarios, noise and all (the acceptance; 10 % is validate's agreement bound)."""
    _, ga = _validated(tmp_path, args)
    ratio = ga["nonlinear_itae"] / ga["linear_itae"]
    assert ratio.between(0.9, 1.1).all(), ratio.to_dict()


@pytest.mark.slow
def test_nonlinear_tuning_beats_linear_tuning_on_the_nonlinear_model(tmp_path):
    """``--plant nonlinear``: over the current levels the fin can hold, the GA's mean
    nonlinear ITAE is lower than that of the gains tuned on the linear loop with the
    paper's linear surge drag (``--surge-drag linear``; measured 196.3 against 311.6). The
    default linear loop simulates the vehicle's quadratic drag and agrees with the
    nonlinear model within 0.1 % in surge, so its gains do as well as those tuned on the
    nonlinear model, within the GA's spread (measured 195.7 against 196.3; 5 % allowed)."""
    linear_run, linear = _validated(tmp_path, ["velocity", "--current", "0.1-4"])
    _, secant = _validated(tmp_path / "secant", ["velocity", "--current", "0.1-4",
                                                 "--surge-drag", "linear"])
    _, nonlinear = _validated(tmp_path / "nl", ["velocity", "--current", "0.1-4",
                                               "--plant", "nonlinear"])
    holdable = _holdable(linear_run)
    assert len(holdable) == 3  # 3.02 and 4 m/s from astern need reverse thrust
    tuned_nonlinear = nonlinear.loc[holdable, "nonlinear_itae"].mean()
    assert tuned_nonlinear < secant.loc[holdable, "nonlinear_itae"].mean()
    assert linear.loc[holdable, "nonlinear_itae"].mean() <= 1.05 * tuned_nonlinear


@pytest.mark.slow
def test_default_velocity_gains_within_twice_their_linear_itae_where_holdable(tmp_path):
    """The acceptance: at every current level the fin can hold, the GA's nonlinear ITAE
    within 2 times its linear ITAE. Measured at 0.1, 1.07, 2.05 m/s: 1.00, 1.00, 1.00 with
    the quadratic surge drag in the evaluator (the default); 0.98, 1.12, 12.0 with the linear
    secant (4.3 at 2.05 m/s without noise), five times the quadratic drag at the 0.52 m/s of
    water speed a 2.05 m/s current from astern leaves (docs/model.md, "Surge drag as
    flown")."""
    folder, ga = _validated(tmp_path, ["velocity", "--current", "0.1-4"])
    holdable = _holdable(folder)
    ratio = ga.loc[holdable, "nonlinear_itae"] / ga.loc[holdable, "linear_itae"]
    assert (ratio <= 2.0).all(), ratio.to_dict()


@pytest.mark.slow
@pytest.mark.parametrize("args", [["velocity", "--current", "0.1-4"], ["roll", "--wave"],
                                  ["pitch", "--wave"]], ids=lambda a: a[0])
def test_default_gains_under_the_default_sensor_noise(tmp_path, args, vehicle):
    """The default sensor noise: the GA's command RMS from it within max_noise_rms (5 % of
    the actuator range, the constraint), and the run's ITAE (the mean over its scenarios,
    gains.csv) with the noise within 2 times the ITAE of the same gains without it."""
    import pandas as pd

    from auvtune.loop.sampled import plant_on_grid
    from auvtune.settings.records import read_run_record
    from auvtune.tuning.problem import screen, tuning_problem

    folder = _default_run(tmp_path, args)
    _, settings = read_run_record(folder / "run.json")
    ga = pd.read_csv(folder / "gains.csv").rename(columns=strip).set_index("source").loc["ga"]
    gains = ga[["kp", "ki", "kd"]].to_numpy(dtype=float)[None, :]
    problem = tuning_problem(vehicle, settings)
    sigma = problem.scenarios.noise_std
    assert sigma > 0
    low, high = problem.model.bounds
    rms = sigma * screen(plant_on_grid(problem.model), gains, settings, problem.constraints,
                         also=("noise_gain",))["noise_gain"][0]
    assert rms <= settings.constraints.max_noise_rms * (high - low)
    quiet = settings.model_copy(update={"scenario": settings.scenario.model_copy(
        update={"sensor_noise": 0.0})})
    without = tuning_problem(vehicle, quiet).evaluate(gains)[1]["itae"].mean()
    assert ga["itae"] <= 2.0 * without


@pytest.mark.slow
def test_the_papers_four_cases_pass_their_verdicts_or_name_a_physical_limit(tmp_path):
    """configs/batch/paper.toml's four cases (seed 0) with the defaults: the GA's gains
    fail no FAIL-level check of their own verdict, and summary.csv says for every run how
    many of its scenarios are physical limits (measured: velocity with currents 2, the
    paper's wave set-up on roll and pitch 1 each, a wave moment above the fin's limit)."""
    import pandas as pd

    paper = (Path(__file__).parents[1] / "configs" / "batch" / "paper.toml").read_text()
    assert paper.count("seed = [0, 1, 2]") == 2
    config = tmp_path / "paper0.toml"
    config.write_text(paper.replace("seed = [0, 1, 2]", "seed = [0]"))
    subprocess.run([sys.executable, "-m", "auvtune", "batch", str(config), "--out",
                    str(tmp_path / "batch")], check=True, capture_output=True)
    summary = pd.read_csv(tmp_path / "batch" / "summary.csv").set_index("run")
    assert len(summary) == 4 and (summary["status"] == "ok").all()
    assert summary["verdict"].isin(["PASS", "WARN"]).all(), summary["verdict"].to_dict()
    assert summary["physical_limits"].to_dict() == {
        "velocity-none-seed0": 0, "velocity-current-seed0": 2, "roll-wave-seed0": 1,
        "pitch-wave-seed0": 1}
    for run in summary.index:
        checks = pd.read_csv(tmp_path / "batch" / run / "checks.csv")
        ga = checks[checks["source"] == "ga"]
        assert not (ga["status"] == "FAIL").any(), (run, ga[ga["status"] == "FAIL"])
