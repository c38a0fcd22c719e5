"""The verdict after a run (auvtune/analysis/checks.py, verdict.py): each check's judgement
on constructed figures, the noise figure against an independent time-domain computation,
physical limits, what a run folder holds, and determinism."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

import auvtune
from auvtune.analysis import checks as c
from auvtune.analysis.verdict import physical_limits, run_verdict
from auvtune.loop.discrete import discretise
from auvtune.runs.execute import execute_run
from auvtune.settings import RunSettings
from auvtune.settings.checks import CheckSettings

T = CheckSettings()  # the default thresholds
SMALL = {"ga": {"population": 6, "generations": 1}, "seed": 3}


def _figures(**changes) -> dict:
    base = {"spectral_radius": 0.9, "ms": 1.5, "mt": 1.2, "gain_margin_db": 10.0,
            "phase_margin_deg": 50.0, "delay_margin_s": 1.0}
    return {**base, **changes}


def _status(checks, name):
    return next(check.status for check in checks if check.check == name)


# ------------------------------------------------------------------ judgements, thresholds exact

@pytest.mark.parametrize("changes, name, status", [
    ({"spectral_radius": 0.999999}, "stable", "PASS"),
    ({"spectral_radius": 1.0}, "stable", "FAIL"),  # on the unit circle: not stable
    ({"ms": 2.0}, "Ms", "PASS"),  # on the threshold passes
    ({"ms": 2.0 + 1e-12}, "Ms", "WARN"),
    ({"mt": 2.0}, "Mt", "PASS"),
    ({"mt": 2.01}, "Mt", "WARN"),
    ({"gain_margin_db": 6.0}, "GM", "PASS"),
    ({"gain_margin_db": 5.99}, "GM", "WARN"),
    ({"gain_margin_db": -7.25}, "GM", "PASS"),  # a gain reduction of 7.25 dB: margin enough
    ({"gain_margin_db": -5.0}, "GM", "WARN"),  # ... 5 dB is not
    ({"gain_margin_db": math.inf}, "GM", "PASS"),
    ({"phase_margin_deg": 30.0}, "PM", "PASS"),
    ({"phase_margin_deg": 29.9}, "PM", "WARN"),
    ({"delay_margin_s": 0.1}, "delay margin", "PASS"),  # 2 x the 0.05 s latency
    ({"delay_margin_s": 0.0999}, "delay margin", "WARN"),
    ({"delay_margin_s": 0.05}, "delay margin", "WARN"),  # exactly the latency: stable still
    ({"delay_margin_s": 0.0499}, "delay margin", "FAIL"),
])
def test_sampled_loop_checks_at_their_thresholds(changes, name, status):
    checks = c.sampled_checks("ga", _figures(**changes), T, latency_s=0.05)
    assert _status(checks, name) == status


def test_an_unstable_loop_fails_every_sampled_check():
    checks = c.sampled_checks("ga", _figures(spectral_radius=1.2), T, latency_s=0.05)
    assert {check.status for check in checks} == {"FAIL"}


def test_thresholds_come_from_the_settings():
    strict = CheckSettings(ms=1.4, delay=3.0)
    checks = c.sampled_checks("ga", _figures(ms=1.5, delay_margin_s=0.12), strict, 0.05)
    assert _status(checks, "Ms") == "WARN" and _status(checks, "delay margin") == "WARN"
    assert _status(c.sampled_checks("ga", _figures(ms=1.5, delay_margin_s=0.12), T, 0.05),
                   "Ms") == "PASS"


@pytest.mark.parametrize("rms, status", [(25.4, "PASS"), (25.41, "FAIL")])
def test_noise_check_against_the_half_range(rms, status):
    # 0.2 of a 127 N half range is 25.4 N
    assert c.noise_check("ga", rms, 127.0, 0.01, T.noise, "m/s", "N").status == status
    assert c.noise_check("ga", rms, 127.0, 0.0, T.noise, "m/s", "N").status == "SKIP"


@pytest.mark.parametrize("share, status", [(0.1, "PASS"), (0.1001, "WARN")])
def test_saturation_check(share, status):
    assert c.saturation_check("ga", share, "current 1 m/s", T.saturation).status == status


@pytest.mark.parametrize("fraction, status", [(0.95, "PASS"), (0.94, "FAIL")])
def test_stable_fraction_check(fraction, status):
    assert c.stable_fraction_check("ga", fraction, 100, 0.1, T.stable).status == status


def test_robust_ms_check():
    assert c.robust_ms_check("ga", 2.2, T.robust_ms).status == "PASS"
    assert c.robust_ms_check("ga", 2.21, T.robust_ms).status == "WARN"
    assert c.robust_ms_check("ga", None, T.robust_ms).status == "SKIP"


@pytest.mark.parametrize("ratio, diverged, status", [
    (1.1, False, "PASS"), (1.11, False, "WARN"), (2.0, False, "WARN"), (2.01, False, "FAIL"),
    (1.0, True, "FAIL")])
def test_nonlinear_itae_check(ratio, diverged, status):
    assert c.nonlinear_check("ga", ratio, diverged, "s", T.nonlinear, "").status == status


@pytest.mark.parametrize("nonlinear, linear, status", [
    (11.0, 5.0, "PASS"), (11.01, 5.0, "WARN"), (math.nan, 5.0, "FAIL"),
    (math.nan, math.nan, "SKIP")])
def test_recovery_check(nonlinear, linear, status):
    # WARN beyond 2 x linear + 1 s
    assert c.recovery_check("ga", nonlinear, linear, T.recovery, "s").status == status


def test_overall_is_the_worst_judgement():
    assert c.overall(["PASS", "SKIP"]) == "PASS"
    assert c.overall(["PASS", "WARN", "SKIP"]) == "WARN"
    assert c.overall(["WARN", "FAIL"]) == "FAIL"


# ------------------------------------------------------------------ the noise figure

def test_noise_gain_is_the_rms_of_the_impulse_response(vehicle):
    """||C S||_2 against the loop stepped by hand from the equations of
    auvtune/loop/frequency.py's docstring: the command's response to a unit noise impulse,
    whose sum of squares is the H2 norm squared (Parseval)."""
    from auvtune.loop.plants import build_loop

    model = discretise(build_loop(vehicle, "pitch"), 0.05)
    kp, ki, kd, n = 2.0, 0.5, 1.0, 20.0
    a = math.exp(-n * model.dt)
    x, integral, filt, total = np.zeros(model.ad.shape[0]), 0.0, 0.0, 0.0
    for k in range(20000):
        e = -(model.c @ x + (1.0 if k == 0 else 0.0))
        u = kp * e + ki * integral + kd * n * (e - filt)
        integral += model.dt * e
        filt = a * filt + (1 - a) * e
        x = model.ad @ x + model.bu * u
        total += u * u
    from auvtune.loop.frequency import noise_gain  # the constraints' and the verdict's

    assert noise_gain(model, np.array([[kp, ki, kd]]), n)[0] == pytest.approx(
        math.sqrt(total), rel=1e-9)


# ------------------------------------------------------------------ physical limits

def test_a_current_that_needs_reverse_thrust_is_a_physical_limit(vehicle):
    result = auvtune.tune("velocity", scenario={"current": "1-4", "current_levels": 2,
                                                "horizon": 60.0, "current_time": 30.0},
                          checks="fast", **SMALL)
    verdict = run_verdict(result, vehicle)
    limits = verdict.table[verdict.table["status"] == "LIMIT"]
    assert limits["check"].tolist() == ["current 4 m/s at 30 s"]
    assert set(limits["source"]) == {"all"}
    # the paper's Sec. 2 drag, 26.14 N at 2.57 m/s, at the water speed 2.57 - 4 m/s (astern)
    assert limits["value"].iloc[0] == pytest.approx(-26.14 * (1.43 / 2.57) ** 2, rel=1e-3)
    assert verdict.summary["physical_limits"][0]["scenario"] == "current 4 m/s at 30 s"
    # the scenario is no gain set's failure: the saturation check judges the 1 m/s one only
    saturation = verdict.table[verdict.table["check"] == "saturated"]
    assert saturation["detail"].str.contains("current 1 m/s").all()


def test_a_wave_moment_above_the_fins_limit_is_a_physical_limit(vehicle):
    weak = vehicle.with_overrides({"pectoral_fin.max_moment": 0.05})
    settings = {"scenario": {"wave": True, "horizon": 60.0}, **SMALL}
    strong = auvtune.tune("pitch", vehicle=vehicle, **settings)
    assert physical_limits(strong, vehicle, T.physical) == []
    limited = physical_limits(strong, weak, T.physical)
    assert [item["scenario"] for item in limited] == strong.scenarios.names
    assert all(abs(item["needed"]) > 0.05 for item in limited)


# ------------------------------------------------------------------ the run folder

def _run(tmp_path, name, **values):
    settings = RunSettings.checked(loop="pitch", scenario={"wave": True, "horizon": 30.0},
                                   **SMALL, **values)
    return execute_run(settings, tmp_path / name, plots=False, verdict=run_verdict)


def test_checks_csv_and_run_json_hold_the_verdict(tmp_path):
    result = _run(tmp_path, "run")
    table = pd.read_csv(tmp_path / "run" / "checks.csv", keep_default_na=False,
                        na_values=[""])
    assert list(table.columns) == c.CHECK_COLUMNS
    assert set(table["source"]) == set(result.gains["source"])
    assert set(table["status"]) <= set(c.STATUSES)
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    verdict = record["verdict"]
    assert verdict["level"] == "fast" and verdict["robust"]["samples"] == T.samples
    for source, status in verdict["overall"].items():
        assert status == c.overall(table.loc[table["source"] == source, "status"].tolist())
    assert "nonlinear" not in set(table["group"])  # the replay belongs to --checks full


def test_checks_none_writes_no_checks(tmp_path):
    result = _run(tmp_path, "run", checks="none")
    assert result.verdict is None
    assert not (tmp_path / "run" / "checks.csv").exists()
    assert "verdict" not in json.loads((tmp_path / "run" / "run.json").read_text())


def test_the_same_seed_gives_the_same_verdict(tmp_path):
    first, second = _run(tmp_path, "a"), _run(tmp_path, "b")
    assert (tmp_path / "a" / "checks.csv").read_bytes() == \
        (tmp_path / "b" / "checks.csv").read_bytes()
    drop = lambda v: {k: v for k, v in v.summary.items() if k != "elapsed_s"}  # noqa: E731
    assert drop(first.verdict) == drop(second.verdict)


def test_full_adds_the_nonlinear_replay(tmp_path, vehicle):
    settings = RunSettings.checked(loop="pitch", scenario={"wave": True, "horizon": 30.0},
                                   checks="full", **SMALL)
    result = auvtune.tune(settings=settings, vehicle=vehicle)
    table = run_verdict(result, vehicle).table
    ratio = table[table["check"] == "ITAE ratio"]
    assert set(ratio["source"]) == set(result.gains["source"])
    assert (ratio["value"] > 0).all()
    assert (table[table["check"] == "stable fraction"]["detail"]
            .str.startswith(f"{T.samples_full} vehicles")).all()


def test_the_cli_prints_the_panel_within_100_columns(run_cli, tmp_path):
    code, out, err = run_cli("simulate", "pitch", "--gains", "2,0.5,1", "--wave",
                             "--horizon", "30", "--out", str(tmp_path / "sim"), "--no-plots")
    assert code == 0, err
    panel = out[out.index("verdict (--checks fast"):]
    assert "FAIL" in panel or "PASS" in panel
    assert max(len(line) for line in panel.splitlines()[:-1]) <= 100
    assert (tmp_path / "sim" / "checks.csv").is_file()


def test_a_joint_run_judges_each_loop_with_both_closed(tmp_path):
    from auvtune.analysis.joint_verdict import joint_verdict
    from auvtune.runs.joint_run import execute_joint, joint_settings

    options = {"current": "0.5-2", "current_levels": 2, "current_time": 15.0,
               "horizon": 30.0, "population": 8, "generations": 2, "seed": 3}
    tuning, report = execute_joint(joint_settings("velocity,roll", options), tmp_path / "j",
                                   plots=False, verdict=joint_verdict)
    table = pd.read_csv(tmp_path / "j" / "checks.csv")
    ms = table[table["check"] == "Ms"].set_index("source")["value"]
    expected = report.gains.assign(key=report.gains["source"] + " " + report.gains["loop"])
    assert ms.to_dict() == pytest.approx(expected.set_index("key")["ms"].to_dict())
    statuses = table[table["check"] == "Ms"].set_index("source")["status"]
    # roll's bound as flown is max_ms_roll (1.8, the joint stage's constraint too)
    bound = np.where(ms.index.str.endswith("roll"), 1.8, T.ms)
    assert ((statuses == "WARN") == (ms > bound)).all()
    assert json.loads((tmp_path / "j" / "run.json").read_text())["verdict"]["overall"] == \
        tuning.verdict.summary["overall"]


def test_a_batch_summary_has_each_runs_verdict(tmp_path):
    from auvtune.runs.batch import run_batch
    from auvtune.runs.config import BatchRun

    settings = RunSettings.checked(loop="velocity", scenario={"current": "1-4",
                                   "current_levels": 2, "horizon": 60.0,
                                   "current_time": 30.0}, **SMALL)
    summary = run_batch([BatchRun(name="v", settings=settings, disturbance="current")],
                        tmp_path / "batch", verdict=run_verdict)
    assert summary["verdict"].tolist() == [pd.read_csv(tmp_path / "batch" / "summary.csv")
                                           ["verdict"].iloc[0]]
    record = json.loads((tmp_path / "batch" / "v" / "run.json").read_text())["verdict"]
    row = pd.read_csv(tmp_path / "batch" / "summary.csv").iloc[0]
    assert row["verdict"] == record["overall"]["ga"]
    assert row["physical_limits"] == 1  # the 4 m/s current needs reverse thrust


@pytest.mark.parametrize("args, message", [
    (["--checks", "bogus"], "error: --checks 'bogus': expected one of none, fast, full\n"),
    (["--check-ms", "0.5"], "error: --check-ms must be > 1, got 0.5\n"),
    (["--check-samples", "0"], "error: --check-samples must be >= 1, got 0\n"),
])
def test_bad_thresholds_are_one_line_errors_and_write_nothing(run_cli, tmp_path, args, message):
    code, _, err = run_cli("pitch", "--wave", *args, "--out", str(tmp_path / "run"))
    assert (code, err) == (2, message)  # a command-line value: a usage error
    assert not (tmp_path / "run").exists()
