"""Constrained GA (feasibility rules), gene map, recovery time, sensor noise, 2-DOF PID."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auvtune.loop.discrete import DiscreteLoop, discretise
from auvtune.loop.plants import build_loop
from auvtune.loop.sampled import constraint_metrics
from auvtune.loop.sampled_pid import run_pid
from auvtune.runs.config import validated
from auvtune.settings import ConstraintSettings, ScenarioSettings
from auvtune.sim.metrics import recovery_time
from auvtune.sim.reference import reference_costs
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import Scenarios, simulate_batch
from auvtune.tuning.constraints import Constraints, violation
from auvtune.tuning.ga import FeasibilityFitness, GASettings, run_ga
from auvtune.tuning.genes import FLOOR_RATIO, ZERO_GENE, GeneMap


def _fitness(violation_value: float, cost: float) -> FeasibilityFitness:
    fitness = FeasibilityFitness()
    fitness.values = (violation_value, cost)
    return fitness


def test_feasibility_rules_order():
    """Deb (2000): feasible beats infeasible whatever the costs; feasible by cost;
    infeasible by violation whatever the costs. DEAP's 'better' is the larger fitness."""
    feasible_costly = _fitness(0.0, 1e6)
    feasible_cheap = _fitness(0.0, 1.0)
    slightly_infeasible = _fitness(1e-9, 0.0)
    very_infeasible = _fitness(5.0, -1e6)
    assert feasible_costly > slightly_infeasible  # feasible first, even at a far higher cost
    assert feasible_cheap > feasible_costly  # among feasible, the lower cost
    assert slightly_infeasible > very_infeasible  # among infeasible, the smaller violation
    ranked = sorted([very_infeasible, feasible_costly, slightly_infeasible, feasible_cheap],
                    reverse=True)
    assert ranked == [feasible_cheap, feasible_costly, slightly_infeasible, very_infeasible]


def test_violation_is_normalised_and_zero_when_feasible():
    metrics = {"spectral_radius": np.array([0.9, 0.9, 1.05]), "stable": np.array([1, 1, 0]),
               "ms": np.array([1.5, 3.0, 1.2]), "mt": np.array([1.0, 1.0, 1.0]),
               "gain_margin_db": np.array([10.0, 3.0, np.inf]),
               "phase_margin_deg": np.array([60.0, 60.0, 60.0])}
    limits = Constraints(max_ms=2.0, min_gm_db=6.0)
    # (3/2 - 1) + (6 - 3)/6 = 1.0; the unstable loop ranks after every stable one
    assert violation(limits, metrics) == pytest.approx([0.0, 1.0, 1e4 * 1.05])
    assert violation(Constraints(enabled=False), metrics) == pytest.approx([0, 0, 0])


def test_gene_map_round_trips_and_reaches_exact_zero():
    bounds = np.array([[0.0, 100.0], [0.5, 50.0], [0.0, 1e-2]])
    genes = GeneMap(bounds)
    gains = np.array([[37.0, 0.5, 1e-3], [100.0, 50.0, 0.0], [0.0, 3.0, 1e-2]])
    assert genes.gains(genes.genes(gains)) == pytest.approx(gains, rel=1e-12, abs=0)
    # every gene below ZERO_GENE is exactly zero where zero is allowed; the log segment
    # starts at the floor high * FLOOR_RATIO and is log-linear (a constant factor per step)
    low = genes.gains(np.array([ZERO_GENE * 0.99, 0.0, 0.0]))
    assert low[0] == 0.0 and low[2] == 0.0 and low[1] == 0.5
    assert genes.gains(np.array([ZERO_GENE, 0, ZERO_GENE]))[[0, 2]] == pytest.approx(
        [100 * FLOOR_RATIO, 1e-2 * FLOOR_RATIO])
    mid = (ZERO_GENE + 1) / 2
    assert genes.gains(np.array([mid, 0.5, mid])) == pytest.approx(
        [100 * math.sqrt(FLOOR_RATIO), math.sqrt(0.5 * 50), 1e-2 * math.sqrt(FLOOR_RATIO)])


def test_near_bounds_reports_lower_and_upper():
    genes = GeneMap(np.array([[0.0, 100.0], [1.0, 10.0], [0.0, 10.0]]))
    assert genes.near_bounds(np.array([99.5, 1.005, 0.0])) == [
        (0, "upper"), (1, "lower"), (2, "lower")]
    assert genes.near_bounds(np.array([98.0, 1.02, 5.0])) == []


def test_ga_finds_known_constrained_optimum():
    """min (x-2)^2 + (y-2)^2 s.t. x + y <= 2: the optimum is (1, 1) with cost 2 (the
    projection of (2, 2) on the line), on the constraint's boundary."""

    def evaluate(points: np.ndarray) -> np.ndarray:
        cost = ((points - 2.0) ** 2).sum(axis=1)
        return np.column_stack([np.maximum(points.sum(axis=1) - 2.0, 0.0), cost])

    result = run_ga(evaluate, np.array([[0.0, 3.0]] * 2), GASettings(population=40,
                    generations=60), seed=2)
    assert result.best_violation == 0.0
    assert result.best == pytest.approx([1.0, 1.0], abs=0.03)
    assert result.best_cost == pytest.approx(2.0, rel=0.02)
    assert result.log[-1]["feasible"] > 0


PAPER_CASES = {"velocity-none": {"loop": "velocity"},
               "velocity-current": {"loop": "velocity", "scenario": {"current": "0.1-4"}},
               # the paper's waves are Table 3's set-up (configs/batch/paper.toml); with the
               # default sea state a body of revolution feels almost no roll moment (0.04 N*m
               # RMS, docs/model.md) and the roll optimum is a PD (ki = 0, a bound, reported)
               "roll-wave": {"loop": "roll", "scenario": {"wave": True, "wave_form": "paper"}},
               "pitch-wave": {"loop": "pitch", "scenario": {"wave": True, "wave_form": "paper"}}}


@pytest.mark.parametrize("case", list(PAPER_CASES))
def test_paper_cases_with_defaults_give_feasible_interior_gains(vehicle, case):
    """configs/batch/paper.toml's four cases, full default options (seed 0)."""
    from auvtune.tuning.tune import tune

    settings = validated(PAPER_CASES[case])
    result = tune(vehicle, settings)
    table = result.gains.set_index("source")
    ga = table.loc["ga", ["kp", "ki", "kd"]].to_numpy(dtype=float)
    model = discretise(result.loop, settings.scenario.dt)
    metrics = constraint_metrics(model, ga[None, :], run_pid(settings, model.dt))  # the run's
    assert metrics["stable"][0] and metrics["ms"][0] <= 2.0
    assert table.loc["ga", "feasible"]
    assert result.near_bounds == []
    for index, value in enumerate(ga):  # independently of near_bounds: 1 % off either end
        low, high = result.bounds[index]
        assert value > 0.0 and 0.0 < value < 0.99 * high
    feasible = table.loc[["baseline", "paper"]]
    feasible = feasible[feasible["feasible"].astype(bool)]
    assert (feasible["cost"] >= table.loc["ga", "cost"]).all()
    # roll: neither the IMC baseline (Ms 2.27) nor the paper's gains (unstable) is
    # feasible; the GA also beats every feasible multiple of them (1 down to 1e-2)
    from auvtune.tuning.problem import tuning_problem

    problem = tuning_problem(vehicle, settings)
    scales = np.geomspace(1.0, 1e-2, 33)[:, None]
    multiples = np.vstack([scales * table.loc[source, ["kp", "ki", "kd"]].to_numpy(float)
                           for source in ("baseline", "paper")])
    values = problem.fitness(multiples)
    assert (values[:, 0] == 0).any()
    assert table.loc["ga", "cost"] <= values[values[:, 0] == 0, 1].min()


def _integrator_loop(gain: float, dt: float, limit: float = 1e9) -> DiscreteLoop:
    """x+ = x + gain dt u + dt d, y = x: an integrator plant (rectangle-exact)."""
    return DiscreteLoop(ad=np.array([[1.0]]), bu=np.array([gain * dt]), bd=np.array([dt]),
                        c=np.array([1.0]), dt=dt, limit=limit, first_column=np.array([0]))


def test_recovery_time_against_hand_computed_trajectory():
    """P control of an integrator, reference 1, disturbance step D at sample k0.

    e_(k+1) = (1 - c dt) e_k - dt D for k >= k0 (c = gain kp), so after the step
    e_k = e_inf + (e_k0 - e_inf) q^(k - k0), q = 1 - c dt, e_inf = -D / c. With
    |e_inf| < 2 % the error leaves the band once and re-enters it for good after
    the last k with |e_k| > 0.02; recovery = (that k + 1 - k0) dt.
    """
    gain, kp, dt, k0, steps, d = 1.0, 2.0, 0.01, 1000, 3000, 1.0
    model = _integrator_loop(gain, dt)
    time = np.arange(steps) * dt
    disturbance = np.where(np.arange(steps) >= k0, d, 0.0)[None, :]
    scenarios = Scenarios(time=time, reference=np.ones((1, steps)), disturbance=disturbance,
                          names=["step"], error_bound=1e3, step_index=k0)
    result = simulate_batch(model, np.array([[kp, 0.0, 0.0]]), scenarios, filter_bandwidth=10.0,
                            record=True)
    c, q = gain * kp, 1 - gain * kp * dt
    e_k0 = q**k0  # the reference transient before the step
    e_inf = -d / c
    k = np.arange(k0, steps)
    error = e_inf + (e_k0 - e_inf) * q ** (k - k0)
    # |e_inf| = 0.5 > 2 %: never recovers, inf from the kernel and NaN in the table
    assert np.isinf(result.recovery_time[0, 0])
    assert np.isnan(recovery_time(time, result.outputs[0, 0], 1.0, k0 * dt))
    # a smaller disturbance, early, while the reference transient is still outside the
    # band: the error falls through the band to e_inf = -0.01 and stays
    d, k0 = 0.02, 50
    k = np.arange(k0, steps)
    e_k0 = q**k0
    disturbance = np.where(np.arange(steps) >= k0, d, 0.0)[None, :]
    scenarios = Scenarios(time=time, reference=np.ones((1, steps)), disturbance=disturbance,
                          names=["step"], error_bound=1e3, step_index=k0)
    result = simulate_batch(model, np.array([[kp, 0.0, 0.0]]), scenarios, filter_bandwidth=10.0,
                            record=True)
    e_inf = -d / c
    error = e_inf + (e_k0 - e_inf) * q ** (k - k0)
    last = k[np.abs(error) > 0.02][-1]
    expected = (last + 1 - k0) * dt
    assert result.recovery_time[0, 0] == pytest.approx(expected, abs=1e-12)
    assert recovery_time(time, result.outputs[0, 0], 1.0, k0 * dt) == pytest.approx(expected)
    # continuous crossing of +0.02: q^j = (0.02 - e_inf) / (e_k0 - e_inf)
    crossing = math.log((0.02 - e_inf) / (e_k0 - e_inf)) / math.log(q)
    assert expected == pytest.approx(math.ceil(crossing) * dt, abs=1e-12)


def _plain_python_loop(gains, b, on_measurement, noise, reference, disturbance, dt, n_filter,
                       limit, plant):
    """Textbook 2-DOF PID on a scalar-state plant, one step at a time, written afresh:
    u = Kp (b r - ym) + Ki I + Kd N (ed - f), ym = y + n, ed = -ym or r - ym,
    f+ = a f + (1 - a) ed, I+ = I + (r - ym) dt unless clamped."""
    kp, ki, kd = gains
    a_d, b_u, b_d = plant
    a = math.exp(-n_filter * dt)
    x = integral = filt = 0.0
    outputs, controls = [], []
    for r, d, n in zip(reference, disturbance, noise, strict=True):
        y = x
        measured = y + n
        derivative_input = -measured if on_measurement else r - measured
        u = kp * (b * r - measured) + ki * integral + kd * n_filter * (derivative_input - filt)
        clipped = max(-limit, min(limit, u))
        if clipped == u or (r - measured) * u < 0:
            integral += (r - measured) * dt
        filt = a * filt + (1 - a) * derivative_input
        outputs.append(y)
        controls.append(clipped)
        x = a_d * x + b_u * clipped + b_d * d
    return np.array(outputs), np.array(controls)


@pytest.mark.parametrize("b, derivative", [(1.0, "error"), (0.4, "measurement"),
                                           (1.0, "measurement"), (0.0, "error")])
def test_two_dof_kernel_matches_plain_python_loop(b, derivative):
    plant = (0.98, 0.05, 0.02)
    model = DiscreteLoop(ad=np.array([[plant[0]]]), bu=np.array([plant[1]]),
                         bd=np.array([plant[2]]), c=np.array([1.0]), dt=0.05, limit=3.0,
                         first_column=np.array([0]))
    steps = 400
    time = np.arange(steps) * 0.05
    rng = np.random.default_rng(4)
    noise = 0.01 * rng.standard_normal((1, steps))
    disturbance = np.where(time >= 10.0, 0.5, 0.0)[None, :]
    scenarios = Scenarios(time=time, reference=np.ones((1, steps)), disturbance=disturbance,
                          names=["step"], error_bound=1e3, noise=noise)
    gains = (4.0, 1.5, 0.8)
    result = simulate_batch(model, np.array([gains]), scenarios, filter_bandwidth=20.0,
                            record=True, setpoint_weight=b, derivative=derivative)
    y, u = _plain_python_loop(gains, b, derivative == "measurement", noise[0], np.ones(steps),
                              disturbance[0], 0.05, 20.0, 3.0, plant)
    assert result.outputs[0, 0] == pytest.approx(y, rel=1e-12, abs=1e-14)
    assert result.controls[0, 0] == pytest.approx(u, rel=1e-12, abs=1e-14)
    # the first command: Kp b r, plus the kick Kd N r only when the derivative sees r
    kick = 0.0 if derivative == "measurement" else gains[2] * 20.0
    assert result.controls[0, 0, 0] == pytest.approx(min(3.0, gains[0] * b + kick
                                                         - gains[0] * noise[0, 0]
                                                         - gains[2] * 20.0 * noise[0, 0]))


def test_default_two_dof_options_reproduce_the_error_form_exactly(vehicle):
    loop = build_loop(vehicle, "velocity")
    spec = ScenarioSettings(horizon=30.0, current=1.0, current_time=10.0)
    scenarios = build_scenarios(loop, spec, 2.57, np.random.default_rng(0))
    model = discretise(loop, spec.dt)
    gains = np.array([[40.0, 8.0, 15.0]])
    # the python-control reference (no saturation) in both forms
    for derivative, b in (("error", 1.0), ("measurement", 0.5)):
        batched = simulate_batch(model, gains, scenarios, filter_bandwidth=20.0, saturate=False,
                                 setpoint_weight=b, derivative=derivative)
        reference = reference_costs(loop, spec.dt, gains, scenarios, filter_bandwidth=20.0,
                                    setpoint_weight=b, derivative=derivative)
        assert batched.costs["itae"] == pytest.approx(reference["itae"], rel=1e-8)
    # velocity reference step of 2.57 m/s with kd = 15: a kick of Kd N r on the first
    # sample in the error form, none on the measurement
    error_form = simulate_batch(model, gains, scenarios, filter_bandwidth=20.0,
                                saturate=False, record=True)
    on_measurement = simulate_batch(model, gains, scenarios, filter_bandwidth=20.0,
                                    saturate=False, record=True, derivative="measurement")
    assert error_form.controls[0, 0, 0] == pytest.approx((40.0 + 15.0 * 20.0) * 2.57)
    assert on_measurement.controls[0, 0, 0] == pytest.approx(40.0 * 2.57)


def test_sensor_noise_is_seeded_and_the_same_for_every_candidate(vehicle):
    loop = build_loop(vehicle, "pitch")
    spec = ScenarioSettings(horizon=30.0, reference=0.1, sensor_noise=0.002)
    first = build_scenarios(loop, spec, 2.57, np.random.default_rng(3))
    again = build_scenarios(loop, spec, 2.57, np.random.default_rng(3))
    other = build_scenarios(loop, spec, 2.57, np.random.default_rng(4))
    assert np.array_equal(first.noise, again.noise)
    assert not np.array_equal(first.noise, other.noise)
    assert first.noise.std() == pytest.approx(0.002, rel=0.05)
    model = discretise(loop, spec.dt)
    gains = np.array([[20.0, 5.0, 1.0], [20.0, 5.0, 30.0]])
    together = simulate_batch(model, gains, first, filter_bandwidth=20.0)
    alone = simulate_batch(model, gains[1:], first, filter_bandwidth=20.0)
    assert together.costs["itae"][1] == alone.costs["itae"][0]  # bit for bit
    # a high derivative gain pays for the noise in the command's RMS (linear loop: the
    # noise adds its own power, roughly ((Kp + Kd N) sigma)^2 at high frequency)
    quiet = build_scenarios(loop, ScenarioSettings(horizon=30.0, reference=0.1), 2.57,
                            np.random.default_rng(3))
    noisy = simulate_batch(model, gains, first, filter_bandwidth=20.0, saturate=False)
    silent = simulate_batch(model, gains, quiet, filter_bandwidth=20.0, saturate=False)
    added_power = noisy.costs["control_rms"] ** 2 - silent.costs["control_rms"] ** 2
    assert added_power[1, 0] > 10 * added_power[0, 0] > 0


def test_config_file_sets_constraints_noise_and_derivative(tmp_path):
    from auvtune.runs.config import load_run_config
    from auvtune.tuning.problem import constraints_of

    path = tmp_path / "run.toml"
    path.write_text('loop = "velocity"\n[scenario]\ncurrent = "1"\nsensor_noise = 0.01\n'
                    '[controller]\nderivative = "measurement"\nsetpoint_weight = 0.5\n'
                    '[constraints]\nmax_ms = 1.5\nmin_pm = 45.0\nmax_recovery = 20.0\n',
                    encoding="utf-8")
    settings = validated(load_run_config(path))
    assert settings.constraints == ConstraintSettings(max_ms=1.5, min_pm=45.0,
                                                      max_recovery=20.0)
    assert constraints_of(settings.constraints) == Constraints(max_ms=1.5, min_pm_deg=45.0,
                                                               max_recovery_s=20.0)
    assert (settings.derivative, settings.setpoint_weight) == ("measurement", 0.5)
    assert settings.scenario.sensor_noise == 0.01
    path.write_text('loop = "roll"\n[constraints]\nenabled = false\n', encoding="utf-8")
    assert not validated(load_run_config(path)).constraints.enabled
    path.write_text('[constraints]\nmax_ms = 0.5\n', encoding="utf-8")
    with pytest.raises(Exception, match="key 'constraints.max_ms'"):
        load_run_config(path)


def test_note_reports_user_gains_at_either_bound(run_cli, tmp_path):
    import json

    out = tmp_path / "run"
    code, stdout, _ = run_cli("simulate", "pitch", "--wave", "--horizon", "20",
                              "--gains", "100,0,5", "--bounds", "0:100,0:10,1:50",
                              "--out", str(out), "--no-plots")
    assert code == 0
    assert "user kp = 100 is within 1 % of its upper bound 100" in stdout
    assert "user ki = 0 is within 1 % of its lower bound 0" in stdout
    near = json.loads((out / "run.json").read_text(encoding="utf-8"))["near_bounds"]
    assert [(n["gain"], n["bound"]) for n in near] == [("kp", "upper"), ("ki", "lower")]


def test_flown_constraints_hold_the_verdicts_mt_and_pm_warn_levels():
    """As flown the GA also holds the verdict's WARN levels on Mt and PM (Ms <= 2 alone
    allows Mt 3 and PM 29 deg: Astrom & Murray 2008, Sec. 9.3); the tighter of a set
    constraint and the WARN level holds; not when idealised, nor with verdict_margins off."""
    from auvtune.settings import ConstraintSettings
    from auvtune.settings.checks import CheckSettings
    from auvtune.tuning.problem import constraints_of

    verdict = CheckSettings(mt=1.9, pm=35.0)
    flown = constraints_of(ConstraintSettings(), flown_loop="velocity", verdict=verdict)
    assert (flown.max_mt, flown.min_pm_deg) == (1.9, 35.0)
    tighter = constraints_of(ConstraintSettings(max_mt=1.5, min_pm=20.0),
                             flown_loop="pitch", verdict=verdict)
    assert (tighter.max_mt, tighter.min_pm_deg) == (1.5, 35.0)
    idealised = constraints_of(ConstraintSettings(), flown_loop=None, verdict=verdict)
    assert (idealised.max_mt, idealised.min_pm_deg) == (None, None)
    off = constraints_of(ConstraintSettings(verdict_margins=False), flown_loop="roll",
                         verdict=verdict)
    assert (off.max_mt, off.min_pm_deg) == (None, None)
