"""The default (as-flown) runs against the deployability acceptance: robustness to model
errors, the sensor noise in every replay, the roll loop's Ms bound. The thresholds are the
acceptance's (docs/model.md, "The loop as it will fly"), not figures of this code."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from auvtune.settings import RunSettings
from auvtune.tuning.problem import constraints_of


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
    per-side clamping) on the same loop as flown, so latency and asymmetric limits reach
    the joint loop exactly; --idealised gives the paper's loop (no delay states)."""
    from auvtune.runs.joint import joint_settings
    from auvtune.sim.simulate import simulate_batch
    from auvtune.tuning.joint import as_the_joint_kernel_steps, joint_problem

    options = {"current": "0.5-3", "current_levels": 2, "current_time": 10.0,
               "horizon": 20.0, "population": 4, "generations": 1}
    flown = joint_problem(vehicle, joint_settings("velocity,roll", options))
    paper = joint_problem(vehicle, joint_settings("velocity,roll",
                                                  {**options, "idealised": True}))
    assert flown.singles[0].model.bounds == pytest.approx((0.0, 127.0), abs=0.5)
    assert flown.model.ad.shape[0] > paper.model.ad.shape[0]  # the inner loop, the delay
    for i, single in enumerate(flown.singles):
        assert single.model.latency == 1
        gains = np.zeros((2, 6))
        gains[:, 3 * i:3 * i + 3] = [[30.0, 5.0, 8.0], [400.0, 60.0, 40.0]]
        settings = as_the_joint_kernel_steps((flown.settings.velocity,
                                              flown.settings.roll)[i])
        result = flown.evaluate(gains)[0]  # a 3 m/s current from astern needs F < 0
        reference = simulate_batch(single.model, gains[:, 3 * i:3 * i + 3], single.scenarios,
                                   **settings.simulation_options())
        own = flown.scenarios.owner == i
        for name in ("itae", "iae", "control_tv"):
            np.testing.assert_allclose(result.costs[name][:, own, i], reference.costs[name],
                                       rtol=1e-8)
