"""Robust tuning (--robust-samples): the fitness over the nominal and perturbed plants, the
pre-GA check of samples no gains can stabilise, reproducibility, the run's records."""

from __future__ import annotations

import json
import math

import control as ct
import numpy as np
import pandas as pd
import pytest

from auvtune.errors import ConfigError
from auvtune.loop.discrete import discretise
from auvtune.loop.plants import build_loop
from auvtune.model import caudal_fin, inner_feedback
from auvtune.model.perturbation import PERTURBED, draw_factors, perturbation_seed
from auvtune.settings import run_settings
from auvtune.tuning.problem import constraints_of, make_evaluator, make_fitness, tuning_problem
from auvtune.tuning.robust import (
    check_samples,
    inner_loop_failures,
    make_robust_fitness,
    robust_plants,
    unstabilisable,
)
from auvtune.tuning.tune import tune
from auvtune.units import strip

# a short velocity run: two current levels, 40 s
SHORT = {"current": "0.5-3", "current_levels": 2, "current_time": 20.0, "horizon": 40.0}


def _settings(robust: dict | None = None, *, inner: str = "lqr", seed: int = 0,
              generations: int = 2):
    """The short run (the LQR inner loop by default: robust on the pivot offset)."""
    return run_settings(loop="velocity", inner=inner, seed=seed, scenario=SHORT,
                        ga={"population": 8, "generations": generations}, robust=robust or {},
                        idealised=True)


def _closed_loop_radius(model, gains, filter_bandwidth):
    """Largest |pole| of the sampled loop built with python-control, independently of
    auvtune.loop.sampled: C(z) = Kp + Ki dt / (z - 1) + Kd N (z - 1) / (z - a)."""
    dt = model.dt
    z = ct.tf([1, 0], [1], dt)
    a = math.exp(-filter_bandwidth * dt)
    kp, ki, kd = gains
    controller = kp + ki * dt / (z - 1) + kd * filter_bandwidth * (z - 1) / (z - a)
    plant = ct.ss(model.ad, model.bu[:, None], model.c[None, :], 0, dt)
    closed = ct.feedback(ct.series(ct.ss(controller), plant), 1)
    return float(np.abs(np.linalg.eigvals(closed.A)).max())


# three decades of every gain, zero included
WIDE_GRID = [(kp, ki, kd) for kp in (1.0, 30.0, 1e3) for ki in (0.0, 10.0, 1e3)
             for kd in (0.0, 10.0, 300.0)]


def _unstable_for_every_gain(model, filter_bandwidth) -> bool:
    return min(_closed_loop_radius(model, g, filter_bandwidth) for g in WIDE_GRID) > 1.0


@pytest.mark.parametrize("how", ["mean", "worst"])
def test_fitness_over_plants_is_each_plants_fitness_combined(vehicle, how):
    """Violation: the sum of each plant's own (single-plant) violation; cost: each plant's
    cost combined over the samples by mean or worst, and inf unless feasible on every
    plant. The per-plant figures come from the single-plant fitness, one plant at a time."""
    settings = _settings(dict(samples=3, spread=0.1, combine=how))
    problem = tuning_problem(vehicle, settings)
    plants = robust_plants(vehicle, "velocity", "lqr", settings.robust, settings.seed,
                           problem.model)
    # from cautious to aggressive: feasible everywhere, on some plants, nowhere
    gains = np.array([[25.0, 4.0, 5.0], [900.0, 1500.0, 120.0], [1200.0, 1600.0, 80.0],
                      [1e4, 1e4, 1e3], [400.0, 300.0, 60.0]])
    fitness = make_robust_fitness(plants.models, settings, constraints_of(settings.constraints),
                                  make_evaluator(plants.models, problem.scenarios, settings))
    got = fitness(gains)
    per_plant = np.stack([make_fitness(m, settings, make_evaluator(m, problem.scenarios,
                                                                   settings))(gains)
                          for m in plants.models], axis=1)  # (P, K + 1, 2)
    violations, costs = per_plant[..., 0], per_plant[..., 1]
    assert got[:, 0] == pytest.approx(violations.sum(axis=1), rel=1e-15, abs=0)
    feasible = (violations == 0).all(axis=1)
    assert feasible.any() and not feasible.all()  # both kinds among the candidates
    combined = costs.mean(axis=1) if how == "mean" else costs.max(axis=1)
    assert got[feasible, 1] == pytest.approx(combined[feasible], rel=1e-12)
    assert np.isinf(got[~feasible, 1]).all()


def test_feasible_on_nominal_but_unstable_on_one_sample_is_infeasible(vehicle):
    """A sample with three times the fin's thrust gain triples the loop gain: gains with
    Ms < 2 and a gain margin of 8.9 dB (2.8x) on the nominal vehicle are then unstable,
    checked independently with python-control; the robust fitness calls them infeasible,
    the nominal one does not."""
    settings = _settings(dict(samples=1))
    problem = tuning_problem(vehicle, settings)
    placement = inner_feedback(vehicle, "lqr")
    stronger = vehicle.with_overrides(
        {"caudal_fin.thrust_gain": 3.0 * vehicle.caudal_fin.thrust_gain})
    sample = discretise(build_loop(stronger, "velocity", placement), settings.scenario.dt)
    gains = np.array([[900.0, 1500.0, 120.0]])
    assert _closed_loop_radius(problem.model, gains[0], settings.filter_bandwidth) < 1.0
    assert _closed_loop_radius(sample, gains[0], settings.filter_bandwidth) > 1.0
    nominal = make_fitness(problem.model, settings, problem.evaluate)(gains)
    assert nominal[0, 0] == 0.0 and np.isfinite(nominal[0, 1])
    models = [problem.model, sample]
    robust = make_robust_fitness(models, settings, constraints_of(settings.constraints),
                                 make_evaluator(models, problem.scenarios, settings))(gains)
    assert robust[0, 0] > 1e4 and np.isinf(robust[0, 1])  # unstable: UNSTABLE x radius


ROBUST = dict(samples=3, spread=0.1)


@pytest.fixture(scope="module")
def robust_run(vehicle):
    """The short run made robust on three samples at +-10 %, seed 3 (shared: a tuning run)."""
    return tune(vehicle, _settings(ROBUST, seed=3))


def test_samples_are_seeded_by_the_run_and_recorded(vehicle, robust_run):
    """The same seed gives the same vehicles and bytes-equal results; another seed other
    vehicles. The factors are the scheme of auvtune robust at the recorded seed."""
    robust = ROBUST
    first = robust_run
    again = tune(vehicle, _settings(robust, seed=3))
    other = tune(vehicle, _settings(robust, seed=4))
    assert first.gains.equals(again.gains) and first.ga_log.equals(again.ga_log)
    assert first.robust["samples"].equals(again.robust["samples"])
    seed = first.robust["summary"]["perturbation_seed"]
    assert seed == perturbation_seed(3) != perturbation_seed(4)
    table = first.robust["samples"]
    drawn = table[table["source"] == "ga"].sort_values("sample")[list(PERTURBED)].to_numpy()
    assert (drawn[0] == 1.0).all()  # sample 0 is the nominal vehicle
    assert (drawn[1:] == draw_factors(3, 0.1, seed)).all()
    assert not other.robust["samples"][list(PERTURBED)].equals(table[list(PERTURBED)])


def test_ga_nominal_is_the_plain_runs_ga_and_ga_holds_on_every_sample(vehicle, robust_run):
    robust = robust_run
    plain = tune(vehicle, _settings(seed=3))
    row = robust.gains.set_index("source")
    assert list(robust.gains["source"][:2]) == ["ga", "ga_nominal"]
    assert row.loc["ga_nominal", ["kp", "ki", "kd"]].tolist() == \
        plain.gains.set_index("source").loc["ga", ["kp", "ki", "kd"]].tolist()
    table = robust.robust["samples"]
    ga = table[table["source"] == "ga"]
    assert len(ga) == 4 and (ga["violation"] == 0).all() and ga["stable"].all()
    assert row.loc["ga", "feasible"]


def test_inner_loop_failures_are_unstable_for_every_gain(vehicle):
    """At +-10 % the pole-placement inner loop, designed on the nominal fin, leaves some
    samples' fin unstable (its A - BK computed here from the fin model); on those no gain
    of a wide grid stabilises the loop (python-control closed loop), and the check names
    them; under the LQR no sample fails."""
    settings = _settings(dict(samples=8, spread=0.1), inner="placement")
    problem = tuning_problem(vehicle, settings)
    plants = robust_plants(vehicle, "velocity", "placement", settings.robust, settings.seed,
                           problem.model)
    placement = inner_feedback(vehicle, "placement")
    unstable = [k for k, v in enumerate(plants.vehicles, start=1)
                if np.linalg.eigvals(caudal_fin(v).A
                                     - caudal_fin(v).B @ placement.gain).real.max() > 0]
    assert unstable and inner_loop_failures(plants) == unstable
    assert all(_unstable_for_every_gain(plants.models[k], settings.filter_bandwidth)
               for k in unstable)
    with pytest.raises(ConfigError, match=r"inner loop \(placement.*unstable on "
                                          rf"{len(unstable)} of 8 samples.*--inner lqr"):
        check_samples(plants, problem.gene_map, settings.filter_bandwidth, "placement", 0.1)
    lqr = robust_plants(vehicle, "velocity", "lqr", settings.robust, settings.seed,
                        tuning_problem(vehicle, _settings()).model)
    assert inner_loop_failures(lqr) == []


def test_samples_no_gain_stabilises_are_refused_under_no_inner_loop(vehicle):
    """Under --inner none most samples with the pivot offset below nominal are unstable for
    every gain (no inner loop fails: the fin is free); the probe grid finds them, and a
    wide grid of gains closed with python-control confirms it."""
    settings = _settings(dict(samples=8, spread=0.1), inner="none")
    problem = tuning_problem(vehicle, settings)
    plants = robust_plants(vehicle, "velocity", "none", settings.robust, settings.seed,
                           problem.model)
    assert inner_loop_failures(plants) == []
    hopeless = unstabilisable(plants, problem.gene_map, settings.filter_bandwidth)
    assert hopeless
    assert all(_unstable_for_every_gain(plants.models[k], settings.filter_bandwidth)
               for k in hopeless)
    with pytest.raises(ConfigError, match=r"no gains of a 1728-point grid .* on "
                                          rf"{len(hopeless)} of 8 samples.*--inner none\): "
                                          "use --inner placement or --inner lqr"):
        check_samples(plants, problem.gene_map, settings.filter_bandwidth, "none", 0.1)


def test_robust_settings_are_checked():
    for robust, message in (({"samples": -1}, "--robust-samples must be >= 0, got -1"),
                            ({"samples": 1001}, "--robust-samples 1001 is above the limit"),
                            ({"combine": "max"}, "--robust-combine 'max': expected one of "
                                                 "mean, worst"),
                            ({"spread": 1.5}, r"--spread 1.5: expected a fraction in \(0, 1\) such as "
                                              r"0.05, or a percentage such as 5% \(1.5 "
                                              r"without % is a fraction: write 1.5% for 1.5 "
                                              r"per cent\)$")):
        with pytest.raises(ConfigError, match=message):
            _settings(robust)
    assert _settings({"spread": "5%"}).robust.spread == 0.05


def test_resume_of_a_robust_run_gives_the_uninterrupted_result(vehicle):
    settings = _settings(dict(samples=2, spread=0.1), generations=3)
    states = []  # as checkpoint.json holds them
    whole = tune(vehicle, settings, checkpoint=lambda s: states.append(json.dumps(s)))
    resumed = tune(vehicle, settings, resume=json.loads(states[1]))
    assert resumed.gains.equals(whole.gains) and resumed.ga_log.equals(whole.ga_log)


CLI_SHORT = ["velocity", "--idealised", "--current", "0.5-3", "--current-levels", "2", "--current-time",
             "20", "--horizon", "40", "--population", "6", "--generations", "2", "--no-plots"]


def test_cli_refuses_samples_the_inner_loop_cannot_hold_before_tuning(run_cli, tmp_path):
    out = tmp_path / "run"
    code, _, err = run_cli(*CLI_SHORT, "--robust-samples", "20", "--spread", "10%",
                           "--out", str(out))
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert err.startswith("error: --robust-samples: the caudal fin's inner loop (placement, "
                          "designed on the nominal vehicle) is unstable on ")
    assert "use --inner lqr or --inner none" in err
    assert not out.exists()  # refused before the GA: nothing written
    for bad, message in ((["--robust-combine", "max"], "--robust-combine 'max': expected"),
                         (["--spread", "0%"], "--spread '0%': expected a fraction in (0, 1)"),
                         (["--robust-samples", "1001"], "--robust-samples 1001 is above")):
        code, _, err = run_cli(*CLI_SHORT, "--robust-samples", "2", *bad, "--out", str(out))
        assert code == 2 and message in err and not out.exists()


def test_cli_robust_run_and_robust_report_side_by_side(run_cli, tmp_path):
    out = tmp_path / "run"
    config = tmp_path / "robust.toml"
    config.write_text('inner = "lqr"\n[robust]\nsamples = 3\nspread = "10%"\n'
                      'combine = "worst"\n', encoding="utf-8")
    code, stdout, err = run_cli(*CLI_SHORT, "--config", str(config), "--out", str(out))
    assert code == 0, err
    gains = pd.read_csv(out / "gains.csv").rename(columns=strip)
    assert list(gains["source"]) == ["ga", "ga_nominal", "baseline", "paper"]
    record = json.loads((out / "run.json").read_text())
    assert record["settings"]["robust"] == {"samples": 3, "spread": 0.1, "combine": "worst"}
    assert record["robust"]["perturbation_seed"] == perturbation_seed(0)
    assert record["robust"]["combine"] == "worst" and record["robust"]["plants"] == 4
    samples = pd.read_csv(out / "robust_samples.csv").rename(columns=strip)
    assert len(samples) == 4 * 4 and samples.groupby("source")["sample"].nunique().eq(4).all()
    code, stdout, err = run_cli("robust", str(out), "--samples", "4", "--spread", "10%",
                                "--seed", "1")
    assert code == 0, err
    summary = json.loads((out / "robust" / "summary.json").read_text())
    assert summary["fresh"] and summary["tuning_perturbation_seed"] == perturbation_seed(0)
    sources = summary["sources"]
    assert sources["ga"]["tuned_on"] == "nominal + 3 at ±10 %, worst"
    assert sources["ga_nominal"]["tuned_on"] == "nominal"
    assert "ga_nominal" in stdout and "not fresh" not in stdout
    code, stdout, _ = run_cli("robust", str(out), "--samples", "4", "--spread", "10%",
                              "--seed", str(perturbation_seed(0)), "--out", str(tmp_path / "r"))
    assert code == 0 and "these are its own vehicles, not fresh ones" in stdout
