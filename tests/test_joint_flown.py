"""Joint tuning as flown: the single runs' sensor noise and anti-windup in the joint kernel,
the noise-to-command RMS of both loops closed, roll's Ms bound in the joint stage, and the
joint verdict's noise checks; ``--idealised`` keeps the paper's loop (no noise, clamping).

Independent references: the single-loop kernel and the single-loop noise gain (Smith's
doubling, :mod:`auvtune.loop.frequency`) with the other loop open; a long simulation of the
linear joint loop driven by the noise alone for the cross-coupled noise RMS; the vehicle
file's sensor specifications for the noise's standard deviations.
"""

from __future__ import annotations

import numpy as np
import pytest

from auvtune.loop.frequency import noise_gain
from auvtune.loop.mimo import joint_noise_rms
from auvtune.loop.sampled_pid import run_pid
from auvtune.runs.joint_run import joint_settings
from auvtune.sim.mimo_simulate import JointScenarios, simulate_joint
from auvtune.sim.simulate import simulate_batch
from auvtune.tuning.joint_search import joint_problem, joint_violation

OPTIONS = {"current": "0.5-3", "current_levels": 2, "current_time": 10.0, "horizon": 20.0,
           "population": 4, "generations": 1, "seed": 5}
# a velocity pair that saturates the thrust (the 3 m/s current from astern needs F < 0), and
# a stable roll pair (the waves saturate no stable roll pair's moment)
GAINS = np.array([[400.0, 60.0, 40.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 40.0, 300.0, 20.0]])


@pytest.fixture(scope="module")
def flown(vehicle):
    return joint_problem(vehicle, joint_settings("velocity,roll", OPTIONS))


@pytest.fixture(scope="module")
def idealised(vehicle):
    return joint_problem(vehicle, joint_settings("velocity,roll",
                                                 {**OPTIONS, "idealised": True}))


def test_each_loops_scenarios_keep_its_single_runs_noise_record(vehicle, flown):
    scenarios = flown.scenarios
    sensors = (vehicle.sensors.speed_noise, vehicle.sensors.roll_noise)
    np.testing.assert_array_equal(scenarios.noise_std, sensors)
    for i, single in enumerate(flown.singles):
        own = scenarios.owner == i
        assert single.scenarios.noise_std == sensors[i] > 0
        np.testing.assert_array_equal(scenarios.noise[own, i], single.scenarios.noise)
        # the other sensor's noise on these scenarios: its own std, its own draw
        other = scenarios.noise[own, 1 - i]
        assert np.std(other) == pytest.approx(sensors[1 - i], rel=0.05)
        assert not np.array_equal(other, scenarios.noise[~own, 1 - i][:other.shape[0]])


def test_the_noise_is_seeded_and_off_when_idealised(vehicle, flown, idealised):
    again = joint_problem(vehicle, joint_settings("velocity,roll", OPTIONS))
    np.testing.assert_array_equal(again.scenarios.noise, flown.scenarios.noise)
    assert idealised.scenarios.noise is None
    assert not idealised.scenarios.noise_std.any()
    assert (idealised.settings.velocity.antiwindup, flown.settings.velocity.antiwindup) == (
        "clamp", "backcalc")


def test_noise_and_back_calculation_reach_the_joint_loop_as_the_single_loop(flown):
    """With the other loop open each joint loop is the single-loop kernel with the run's own
    noise record, back-calculation and (velocity) the hull's quadratic surge drag; each
    changes the costs (they are in use)."""
    settings = flown.settings.velocity
    drag = flown.singles[0].model.surge_drag
    assert drag is not None and flown.singles[1].model.surge_drag is None
    result = flown.evaluate(GAINS)[0]
    for i, single in enumerate(flown.singles):
        own = flown.scenarios.owner == i
        options = (flown.settings.velocity, flown.settings.roll)[i].simulation_options()
        assert options["antiwindup"] == "backcalc"
        reference = simulate_batch(single.model, GAINS[i:i + 1, 3 * i:3 * i + 3],
                                   single.scenarios, record=True, **options)
        at_limit = np.isclose(reference.controls, single.model.bounds[0]) | np.isclose(
            reference.controls, single.model.bounds[1])
        assert at_limit.any() or i == 1  # the velocity loop exercises the anti-windup
        for name in ("itae", "iae", "control_tv"):
            np.testing.assert_allclose(result.costs[name][i:i + 1, own, i],
                                       reference.costs[name], rtol=1e-8)
    common = {"filter_bandwidth": run_pid(settings, flown.model.dt),
              "bounds": np.array([s.model.bounds for s in flown.singles])}
    flown_pid = {"antiwindup": "backcalc", "tracking_time": settings.tracking_time}
    quiet = simulate_joint(flown.model, GAINS, JointScenarios(**{
        **flown.scenarios.__dict__, "noise": None}), **common, **flown_pid, surge_drag=drag)
    clamped = simulate_joint(flown.model, GAINS, flown.scenarios, **common, surge_drag=drag)
    secant = simulate_joint(flown.model, GAINS, flown.scenarios, **common, **flown_pid)
    for other in (quiet, clamped, secant):
        assert not np.allclose(other.costs["itae"], result.costs["itae"], rtol=1e-6)
    # the linear drag on the velocity scenarios only: the roll loop's costs are the same
    np.testing.assert_array_equal(secant.costs["itae"][1, flown.scenarios.owner == 1, 1],
                                  result.costs["itae"][1, flown.scenarios.owner == 1, 1])


def test_noise_rms_with_one_loop_open_is_the_single_loops(flown):
    pid = run_pid(flown.settings.velocity, flown.model.dt)
    sigma = flown.scenarios.noise_std
    rms = joint_noise_rms(flown.model, GAINS, pid, sigma)
    for i, single in enumerate(flown.singles):
        alone = sigma[i] * noise_gain(single.model, GAINS[i:i + 1, 3 * i:3 * i + 3], pid)
        assert rms[i, i] == pytest.approx(float(alone[0]), rel=1e-8)
        assert rms[i, 1 - i] == 0.0  # the open loop's command is zero


def test_noise_rms_with_both_loops_closed_matches_a_long_simulation(flown):
    """Both loops closed, the noise alone drives the linear loop: the commands' sample RMS
    over 10 records of 20 000 samples (after the first 1 000) is the Lyapunov figure within
    3 % (the estimate's relative spread is about 1/sqrt(2 x effective samples))."""
    pid = run_pid(flown.settings.velocity, flown.model.dt)
    gains = np.array([[60.0, 20.0, 5.0, 20.0, 40.0, 5.0]])
    sigma = np.array([0.01, 0.002])
    rms = joint_noise_rms(flown.model, gains, pid, sigma)[0]
    count, steps = 10, 21000
    rng = np.random.default_rng(1)
    time = np.arange(steps) * flown.model.dt
    scenarios = JointScenarios(
        time=time, reference=np.zeros((count, 2, steps)),
        disturbance=np.zeros((count, 2, steps)), owner=np.zeros(count, dtype=int),
        names=[str(k) for k in range(count)], error_bound=np.array([1e3, 1e3]),
        noise=sigma[None, :, None] * rng.standard_normal((count, 2, steps)), noise_std=sigma)
    result = simulate_joint(flown.model, gains, scenarios, filter_bandwidth=pid,
                            saturate=False, record=True)
    sample = np.sqrt(np.mean(result.controls[0, :, :, 1000:] ** 2, axis=(0, 2)))
    np.testing.assert_allclose(sample, rms, rtol=0.03)
    assert np.all(rms > 0)


def test_the_roll_loop_meets_max_ms_roll_in_the_joint_stage(flown, idealised):
    velocity, roll = flown.constraints
    assert (velocity.max_ms, roll.max_ms) == (2.0, 1.8)
    assert [c.max_ms for c in idealised.constraints] == [2.0, 2.0]
    radius, mt = np.array([0.9]), np.array([[1.2, 1.2]])
    ms = np.array([[1.5, 1.9]])  # roll above 1.8, below 2
    assert joint_violation(flown.constraints, radius, ms, mt)[0] > 0
    assert joint_violation(idealised.constraints, radius, ms, mt)[0] == 0


def _verdict(problem):
    """The joint verdict on two gain sets of ``problem`` (no GA: the report's own tables)."""
    from auvtune.analysis.joint_verdict import joint_verdict
    from auvtune.tuning.joint_report import joint_report
    from auvtune.tuning.joint_search import STAGES, JointTuning

    gains = {"joint": np.array([60.0, 20.0, 5.0, 20.0, 40.0, 5.0]),
             "sequential": np.array([60.0, 20.0, 5.0, 40.0, 300.0, 20.0])}
    tuning = JointTuning(problem=problem, gains=gains, logs={s: [] for s in STAGES},
                         evaluations={s: 0 for s in STAGES}, seconds={s: 0.0 for s in STAGES})
    report = joint_report(tuning)
    return report, joint_verdict(tuning, report)


def test_the_joint_verdict_judges_the_noise_rms_and_roll_bound_as_the_single_verdict(flown):
    from auvtune.settings.checks import CheckSettings

    thresholds = CheckSettings()
    report, verdict = _verdict(flown)
    table = verdict.table.set_index(["source", "check"])
    pid = run_pid(flown.settings.velocity, flown.model.dt)
    for k, source in enumerate(("joint", "sequential")):
        gains = np.array([[60.0, 20.0, 5.0, 20.0, 40.0, 5.0],
                          [60.0, 20.0, 5.0, 40.0, 300.0, 20.0]])[k:k + 1]
        rms = joint_noise_rms(flown.model, gains, pid, flown.scenarios.noise_std)[0]
        for i, loop in enumerate(("velocity", "roll")):
            low, high = flown.singles[i].model.bounds
            row = table.loc[(f"{source} {loop}", "control RMS")]
            assert (row["group"], row["fail"]) == ("noise", thresholds.noise)
            assert row["value"] == pytest.approx(rms[i] / ((high - low) / 2), rel=1e-12)
            assert row["status"] == ("FAIL" if row["value"] > thresholds.noise else "PASS")
            assert table.loc[(f"{source} {loop}", "saturated"), "warn"] == \
                thresholds.saturation
            ms = table.loc[(f"{source} {loop}", "Ms")]
            assert ms["warn"] == (1.8 if loop == "roll" else thresholds.ms)
            assert (ms["status"] == "WARN") == (ms["value"] > ms["warn"])
    # the 3 m/s current from astern needs reverse thrust: a physical limit, left out of the
    # saturation share (which the thrust's lower end, 0 N, counts)
    limits = verdict.table[verdict.table["status"] == "LIMIT"]["check"].tolist()
    assert limits == [name for name in flown.scenarios.names if "3 m/s" in name]
    # there the command sits at 0 N for most of the 10 s after the step (gains.csv counts
    # every own scenario)
    velocity = report.gains[report.gains["loop"] == "velocity"]
    assert (velocity["saturation_time_s"] > 0.5 * (20.0 - 10.0)).all()


def test_the_idealised_joint_verdict_has_no_noise_and_the_shared_ms_bound(idealised):
    _, verdict = _verdict(idealised)
    table = verdict.table.set_index(["source", "check"])
    assert (table.xs("control RMS", level="check")["status"] == "SKIP").all()
    assert (table.xs("Ms", level="check")["warn"] == 2.0).all()


def test_the_cruise_trim_is_the_papers_drag_through_the_fins_gain(vehicle, flown):
    """The thrust command that holds the cruise speed: the paper's CFD bare-hull drag at
    U = 2.57 m/s, 26.14 N (Sec. 2), as a command through the inner loop's steady gain
    thrust_gain / max_force (100 N per 127 N, Table 2 and Sec. 3.2): 33.198 N, to the 4
    digits the paper gives (the vehicle file's X_u is that drag's secant, -10.171 kg/s)."""
    from auvtune.loop.mimo import cruise_command

    fin = vehicle.caudal_fin
    trim = cruise_command(flown.model, vehicle.environment.cruise_speed)
    assert trim == pytest.approx(26.14 * fin.max_force / fin.thrust_gain, rel=2e-4)
    assert trim == pytest.approx(-vehicle.hull.X_u * 2.57 * fin.max_force / fin.thrust_gain,
                                 rel=1e-9)


def test_each_scenarios_command_range_is_the_fins_as_flown(vehicle, flown, idealised):
    """The velocity command's range is the fin's [0, 127] N on the current steps (they
    start at rest and hold the thrust itself) and that range less the cruise trim on the
    wave scenarios (they hold the deviation from cruise); roll's is +-its moment range on
    every scenario. Under --idealised both are the paper's symmetric +-limit."""
    from auvtune.loop.mimo import cruise_command

    trim = cruise_command(flown.model, vehicle.environment.cruise_speed)
    ranges, owner = flown.command_ranges, flown.scenarios.owner
    np.testing.assert_array_equal(ranges[owner == 0, 0], [[0.0, 127.0]] * int((owner == 0).sum()))
    np.testing.assert_allclose(ranges[owner == 1, 0], [[-trim, 127.0 - trim]] * int((owner == 1).sum()),
                               rtol=0, atol=1e-12)
    roll = flown.singles[1].loop
    np.testing.assert_array_equal(ranges[:, 1], [[roll.u_min, roll.u_max]] * len(owner))
    assert roll.u_min == -roll.u_max
    np.testing.assert_array_equal(idealised.command_ranges[:, 0], [[-127.0, 127.0]] * len(owner))


def test_the_joint_figures_draw_each_scenarios_range(run_cli, tmp_path, monkeypatch):
    """response_u.png's limits are each scenario's own velocity range as flown (not the
    paper's +-127 N), response_phi.png's roll's on every scenario."""
    import auvtune.plots

    seen, draw = [], auvtune.plots.response_png

    def response_png(frame, path, *args, limits=None, **kwargs):
        seen.append((path.name, limits))
        draw(frame, path, *args, limits=limits, **kwargs)

    monkeypatch.setattr(auvtune.plots, "response_png", response_png)
    out = tmp_path / "joint"
    code, _, err = run_cli("joint", "velocity,roll", "--current", "0.5-3", "--current-levels",
                           "2", "--current-time", "10", "--horizon", "20", "--population", "4",
                           "--generations", "1", "--checks", "none", "--out", str(out))
    assert code == 0, err
    limits = dict(seen)
    velocity, roll = limits["response_u.png"], limits["response_phi.png"]
    currents = [name for name in velocity if name.startswith("velocity:")]
    waves = [name for name in velocity if name.startswith("roll:")]
    assert currents and waves
    assert all(velocity[name] == (0.0, 127.0) for name in currents)
    assert all(velocity[name][0] == pytest.approx(-33.197, abs=1e-3)
               and velocity[name][1] - velocity[name][0] == pytest.approx(127.0) for name in waves)
    assert len(set(roll.values())) == 1 and roll[waves[0]][0] == -roll[waves[0]][1]
