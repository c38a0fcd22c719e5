"""Loop-at-a-time margins of the joint loop: each loop broken at its command with the other
loop closed, its GM, PM and delay margin in the joint verdict.

Independent references: the single loop's sampled margins (``auvtune.loop.sampled``, on
the single run's own plant) with the other loop's gains zero; and the broken loop built here
with python-control alone (``sample_system`` of the two-input plant, the latency as z^-1 on
both commands, the other loop's textbook Tustin PID closed around its channel by
``feedback``), its crossings found on a fine grid of that L and refined by ``brentq``
(tests/test_reference_margins.py explains why not python-control's polynomial roots).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
from test_joint_flown import _verdict
from test_reference_margins import _crossings

from auvtune.loop.mimo import joint_noise_rms, joint_spectral_radius
from auvtune.loop.mimo_margins import MARGINS, broken_loop, loop_delay_margins, loop_margins
from auvtune.loop.pid import PIDGains
from auvtune.loop.sampled import sampled_margins
from auvtune.loop.sampled_pid import run_pid
from auvtune.runs.joint_run import joint_settings
from auvtune.tuning.joint_search import joint_problem

OPTIONS = {"current": "0.5-3", "current_levels": 2, "current_time": 10.0, "horizon": 20.0,
           "population": 4, "generations": 1, "seed": 5}
# one loop closed and the other open, in each order; then both closed (near the default
# joint run's gains)
ALONE = np.array([[400.0, 60.0, 40.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 40.0, 300.0, 20.0]])
BOTH = np.array([[216.0, 177.0, 41.0, 12.6, 123.0, 8.0], [60.0, 20.0, 5.0, 20.0, 40.0, 5.0]])


@pytest.fixture(scope="module", params=[False, True], ids=["flown", "idealised"])
def problem(request, vehicle):
    return joint_problem(vehicle, joint_settings("velocity,roll",
                                                 {**OPTIONS, "idealised": request.param}))


def test_with_the_other_loop_open_each_loop_has_its_single_loops_margins(problem):
    pid = run_pid(problem.settings.velocity, problem.model.dt)
    exact = loop_margins(problem.model, ALONE, pid)
    screened = loop_delay_margins(problem.grid, ALONE, pid)
    for i, single in enumerate(problem.singles):
        alone = sampled_margins(single.model, PIDGains(*ALONE[i, 3 * i:3 * i + 3]), pid)
        assert alone.closed_loop_stable and math.isfinite(alone.delay_margin_s)
        for name in MARGINS:
            assert exact[name][i, i] == pytest.approx(getattr(alone, name), rel=1e-8), name
        assert screened[i, i] == pytest.approx(alone.delay_margin_s, rel=1e-8)


def test_the_broken_loop_closed_again_is_the_joint_loop(problem):
    pid = run_pid(problem.settings.velocity, problem.model.dt)
    radius = joint_spectral_radius(problem.model, BOTH, pid)
    for k, gains in enumerate(BOTH):
        for i in range(2):
            found = sampled_margins(broken_loop(problem.model, gains, pid, i),
                                    PIDGains(*gains[3 * i:3 * i + 3]), pid)
            assert found.spectral_radius == pytest.approx(radius[k], rel=1e-9)
    # the GA's screening finds the verdict's delay margins
    np.testing.assert_allclose(loop_delay_margins(problem.grid, BOTH, pid),
                               loop_margins(problem.model, BOTH, pid)["delay_margin_s"],
                               rtol=1e-8)


def _tustin_pid(kp, ki, kd, n, dt) -> ct.TransferFunction:
    """Kp + Ki dt/(z - 1) + Kd N s/(s + N) under s = (2/dt)(z - 1)/(z + 1)."""
    z = ct.tf([1.0, 0.0], [1.0], dt)
    s = (2.0 / dt) * (z - 1) / (z + 1)
    return kp + ki * dt / (z - 1) + kd * n * s / (s + n)


@pytest.mark.parametrize("loop", [0, 1], ids=["velocity", "roll"])
def test_loop_at_a_time_margins_against_python_control(vehicle, loop):
    problem = joint_problem(vehicle, joint_settings("velocity,roll", OPTIONS))
    settings, dt = problem.settings.velocity, problem.model.dt
    assert (settings.discretisation, settings.latency) == ("tustin", 1)
    gains = BOTH[0]
    plant = problem.joint.plant
    sampled = ct.sample_system(ct.ss(plant.A, plant.B[:, :2], plant.C, 0), dt, method="zoh")
    delayed = ct.series(ct.ss(np.zeros((2, 2)), np.eye(2), np.eye(2), np.zeros((2, 2)), dt),
                        sampled)  # z^-1 on both commands
    pids = [ct.ss(_tustin_pid(*gains[3 * i:3 * i + 3], settings.filter_bandwidth, dt))
            for i in range(2)]
    i, j = loop, 1 - loop

    def channel(out, into):
        return ct.ss(delayed.A, delayed.B[:, into:into + 1], delayed.C[out:out + 1], 0, dt)

    seen = channel(i, i) - channel(i, j) * ct.feedback(pids[j], channel(j, j)) * channel(j, i)
    opened = pids[i] * seen
    nyquist = math.pi / dt

    def l_of(w: float) -> complex:
        return complex(np.squeeze(opened(np.exp(1j * w * dt))))

    crossings = _crossings(opened, lambda v: np.abs(v) - 1.0, nyquist)
    phase = [(w, (math.degrees(np.angle(l_of(w))) % 360.0) - 180.0) for w in crossings]
    best_w, best_pm = min(phase, key=lambda m: abs(m[1]))
    delay = min(math.radians(p % 360.0) / w for w, p in phase)
    found = [w for w in _crossings(opened, np.imag, nyquist) if l_of(w).real < 0]
    values = [l_of(w).real for w in found] + [complex(np.squeeze(opened(-1.0))).real]
    gm = min((-20 * math.log10(-v) for v in values if v < 0), key=abs)
    margins = loop_margins(problem.model, gains,
                           run_pid(settings, dt))
    assert margins["phase_margin_deg"][0, i] == pytest.approx(best_pm, rel=1e-8)
    assert margins["crossover_rad_s"][0, i] == pytest.approx(best_w, rel=1e-8)
    assert margins["delay_margin_s"][0, i] == pytest.approx(delay, rel=1e-8)
    assert margins["gain_margin_db"][0, i] == pytest.approx(gm, rel=1e-8)
    # and closing the other loop moves them (the coupling is in use)
    alone = sampled_margins(problem.singles[i].model, PIDGains(*gains[3 * i:3 * i + 3]),
                            run_pid(settings, dt))
    assert abs(alone.delay_margin_s / delay - 1.0) > 1e-4


def test_the_joint_verdict_judges_the_margins_as_the_single_verdict(problem):
    from auvtune.settings.checks import CheckSettings

    thresholds = CheckSettings()
    _, verdict = _verdict(problem)
    table = verdict.table.set_index(["source", "check"])
    pid = run_pid(problem.settings.velocity, problem.model.dt)
    latency_s = max(problem.settings.velocity.latency, 1) * problem.model.dt
    gains = np.array([[60.0, 20.0, 5.0, 20.0, 40.0, 5.0], [60.0, 20.0, 5.0, 40.0, 300.0, 20.0]])
    margins = loop_margins(problem.model, gains, pid)
    for k, source in enumerate(("joint", "sequential")):
        for i, loop in enumerate(("velocity", "roll")):
            gm = table.loc[(f"{source} {loop}", "GM")]
            assert (gm["group"], gm["warn"], gm["unit"]) == ("both loops", thresholds.gm, "dB")
            assert gm["value"] == margins["gain_margin_db"][k, i]
            pm = table.loc[(f"{source} {loop}", "PM")]
            assert (pm["warn"], pm["value"]) == (thresholds.pm, margins["phase_margin_deg"][k, i])
            delay = table.loc[(f"{source} {loop}", "delay margin")]
            assert (delay["warn"], delay["fail"]) == (thresholds.delay, 1.0)
            assert delay["value"] == pytest.approx(margins["delay_margin_s"][k, i] / latency_s,
                                                   rel=1e-12)
            expected = ("FAIL" if delay["value"] < 1 else "WARN" if delay["value"] <
                        thresholds.delay else "PASS")
            assert delay["status"] == expected
    # as flown, the sequential roll pair (Kp 40, Ki 300) is nearly unstable: its delay
    # margin, 0.0098 s, is a fraction of the one-sample latency
    if not problem.settings.velocity.idealised:
        assert table.loc[("sequential roll", "delay margin"), "status"] == "FAIL"


def _excess(value, limit, upper):
    """One constraint's normalised term (auvtune.tuning.constraints, written out)."""
    return max(0.0, value / limit - 1.0 if upper else (limit - value) / limit)


def test_the_joint_ga_constrains_the_delay_margin_and_the_noise_rms_as_flown(problem):
    """The violation of two stable candidates, term by term: each loop's Ms (not the verdict's
    Mt level, which single runs hold as flown), and as flown its loop-at-a-time delay margin against
    ``min_delay_margin`` latencies and its command's RMS from both sensors' noise against
    ``max_noise_rms`` of its range; neither under ``--idealised``."""
    settings = problem.settings.velocity
    limits, dt = settings.constraints, problem.model.dt
    # a roll pair whose delay margin (0.0098 s) is a fraction of the latency; a velocity
    # pair whose thrust RMS from the speed sensor's noise (8.1 N) exceeds 5 % of 127 N
    gains = np.array([[60.0, 20.0, 5.0, 40.0, 300.0, 20.0],
                      [216.0, 177.0, 150.0, 12.6, 123.0, 8.0]])
    pid = run_pid(settings, dt)
    found = problem.metrics(gains)
    assert (found["spectral_radius"] < 1).all()
    delay = loop_margins(problem.model, gains, pid)["delay_margin_s"]
    sigma = problem.scenarios.noise_std
    rms = joint_noise_rms(problem.model, gains, pid, sigma)
    flown = not settings.idealised
    ms_bounds = (limits.max_ms, min(limits.max_ms, limits.max_ms_roll) if flown else
                 limits.max_ms)
    expected = np.zeros(2)
    for k in range(2):
        for i, single in enumerate(problem.singles):
            expected[k] += _excess(found["ms"][k, i], ms_bounds[i], True)
            # the single runs' constraints without the verdict's Mt/PM levels (none set here)
            assert limits.max_mt is None and settings.constraints.verdict_margins
            if flown:
                low, high = single.model.bounds
                expected[k] += _excess(delay[k, i], limits.min_delay_margin * dt, False)
                expected[k] += _excess(rms[k, i], limits.max_noise_rms * (high - low), True)
    np.testing.assert_allclose(problem.fitness(gains)[:, 0], expected, rtol=1e-8)
    if flown:  # both deployability terms are active
        assert delay[0, 1] < limits.min_delay_margin * dt
        assert rms[1, 0] > limits.max_noise_rms * 127.0
        assert [c.min_delay_margin_s for c in (s.constraints for s in problem.singles)] == [
            limits.min_delay_margin * dt] * 2
    else:
        assert sigma.max() == 0.0 and problem.settings.velocity.latency == 0


def test_joint_robustness_with_the_other_loop_open_is_the_single_verdicts(vehicle, problem):
    """On the single verdict's perturbed vehicles (its count, spread and seed), each loop
    closed alone: joint stability and the loop's Ms are those of the single loop's own
    perturbed plants (auvtune.analysis.robust.perturbed_models, the single verdict's)."""
    from auvtune.analysis.joint_verdict import _joint_robustness
    from auvtune.analysis.robust import perturbed_models
    from auvtune.analysis.verdict import verdict_seed
    from auvtune.loop.screening import constraint_metrics
    from auvtune.model import inner_feedback
    from auvtune.model.perturbation import draw_factors

    thresholds = problem.settings.velocity.verdict
    seed = verdict_seed(problem.settings.seed)
    # each loop's pair of the default joint run, the other loop open (Ms 1.2 to 2.5: peaks
    # both refinements resolve to 1e-6)
    gains = np.array([[216.0, 177.0, 41.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 12.6, 123.0, 8.0]])
    stable, ms, _ = _joint_robustness(problem, vehicle, gains, thresholds.samples,
                                      thresholds.spread, seed)
    assert stable.shape == (thresholds.samples, 2) == (10, 2)
    factors = draw_factors(thresholds.samples, thresholds.spread, seed)
    loops = (problem.settings.velocity, problem.settings.roll)
    for i, (single, settings) in enumerate(zip(problem.singles, loops, strict=True)):
        placement = inner_feedback(vehicle, settings.inner_loop)
        models = perturbed_models(vehicle, settings, placement, factors, single.loop)[1:]
        pid = run_pid(settings, problem.model.dt)
        alone = [constraint_metrics(m, gains[i:i + 1, 3 * i:3 * i + 3], pid) for m in models]
        np.testing.assert_array_equal(stable[:, i], [a["stable"][0] for a in alone])
        np.testing.assert_allclose(ms[:, i, i], [a["ms"][0] for a in alone], rtol=1e-6)
    assert not np.allclose(ms[:, 0, 0], ms[0, 0, 0])  # the vehicles differ


def test_the_joint_verdict_judges_robustness_as_the_single_verdict(problem):
    from auvtune.analysis.verdict import verdict_seed
    from auvtune.settings.checks import CheckSettings

    thresholds = CheckSettings()
    _, verdict = _verdict(problem)
    table = verdict.table.set_index(["source", "check"])
    robust = verdict.summary["robust"]
    assert (robust["samples"], robust["spread"]) == (thresholds.samples, thresholds.spread)
    assert robust["seed"] == verdict_seed(problem.settings.seed)
    for source in ("joint", "sequential"):
        fractions = [table.loc[(f"{source} {loop}", "stable fraction")] for loop in
                     ("velocity", "roll")]
        assert fractions[0]["value"] == fractions[1]["value"]  # one joint loop
        assert (fractions[0]["fail"], fractions[0]["detail"][:20]) == (
            thresholds.stable, "10 vehicles at ±10 %")
        for loop in ("velocity", "roll"):
            worst = table.loc[(f"{source} {loop}", "worst Ms")]
            assert (worst["group"], worst["warn"]) == ("robustness", thresholds.robust_ms)
            assert worst["status"] == ("WARN" if worst["value"] > thresholds.robust_ms
                                       else "PASS")
