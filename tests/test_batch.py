"""Config files, batches (local and Dask), checkpoints and resume, robustness."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from auvtune.errors import ConfigError
from auvtune.runs.batch import run_batch
from auvtune.runs.config import load_batch, load_run_config
from auvtune.units import strip

REPO = Path(__file__).resolve().parents[1]

SMALL_BATCH = """
[defaults.scenario]
horizon = 40.0
current = "0.5-2"
current_levels = 2
current_time = 20.0

[defaults.ga]
population = 8
generations = 2

[[matrix]]
loop = ["velocity", "pitch"]
disturbance = ["current", "wave"]
seed = [0, 1]
"""


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_paper_batch_expands_to_the_four_cases():
    runs = load_batch(REPO / "configs" / "batch" / "paper.toml")
    by_name = {run.name: run for run in runs}
    assert len(runs) == 12  # 4 cases x 3 seeds
    assert by_name["velocity-none-seed0"].settings.scenario.current is None
    assert by_name["velocity-current-seed1"].settings.scenario.current == "0.1-4"
    assert by_name["velocity-current-seed1"].settings.scenario.current_time == 150.0
    assert by_name["roll-wave-seed2"].settings.scenario.wave_enabled is True
    assert {run.settings.loop for run in runs} == {"velocity", "roll", "pitch"}


def test_run_config_and_command_line_override(run_cli, tmp_path):
    config = _write(tmp_path / "run.toml", """
seed = 4
[scenario]
horizon = 40.0
wave = true
[ga]
population = 6
generations = 3
""")
    out = tmp_path / "run"
    code, _, err = run_cli("pitch", "--config", str(config), "--generations", "1",
                           "--out", str(out), "--no-plots")
    assert code == 0, err
    settings = json.loads((out / "run.json").read_text())["settings"]
    assert settings["seed"] == 4 and settings["ga"]["population"] == 6  # from the file
    assert settings["ga"]["generations"] == 1  # the command line wins
    # generations 0 and 1, then the local refinement's row
    assert pd.read_csv(out / "ga_log.csv")["generation"].tolist() == [0, 1, 2]


@pytest.mark.parametrize("text, message", [
    ("populaton = 3", "key 'populaton': unknown key"),
    ("[ga]\npopulation = 'many'", "key 'ga.population': Input should be a valid integer"),
    ("[ga]\npopulation = 2", "key 'ga.population': must be >= 4, got 2"),
    ("[scenario]\nwave_form = 'sine'", "key 'scenario.wave_form': 'sine': expected one of sea-state, paper, eq46"),
    ("[scenario]\ndt = -0.1", "key 'scenario.dt': must be > 0 s, got -0.1"),
    ("[vehicle_overrides]\n'hull.X_u' = 'big'", "key 'vehicle_overrides.hull.X_u': 'big': expected a finite number (or true/false for a switch)"),
    ("loop = ", "not valid TOML"),
])
def test_bad_run_config(tmp_path, text, message):
    path = _write(tmp_path / "bad.toml", text)
    with pytest.raises(ConfigError) as info:
        load_run_config(path)
    assert str(info.value).startswith(f"config file {path}: ")
    assert message in str(info.value)


def test_bad_config_on_the_command_line_writes_nothing(run_cli, tmp_path):
    out = tmp_path / "never"
    code, _, err = run_cli("velocity", "--config", str(tmp_path / "missing.toml"),
                           "--out", str(out))
    assert code == 1 and err.strip() == f"error: config file {tmp_path / 'missing.toml'}: not found"
    overrides = _write(tmp_path / "o.toml", "[vehicle_overrides]\n'hull.nope' = 1.0\n")
    code, _, err = run_cli("velocity", "--config", str(overrides), "--out", str(out))
    assert code == 1 and "unknown vehicle coefficient 'hull.nope'" in err
    assert not out.exists()


def test_batch_with_a_bad_entry_does_not_start(run_cli, tmp_path):
    bad = _write(tmp_path / "bad.toml", SMALL_BATCH + "\n[[matrix]]\nloop = ['yaw']\n")
    out = tmp_path / "batch"
    code, _, err = run_cli("batch", str(bad), "--out", str(out))
    assert code == 1
    assert err.startswith(f"error: batch file {bad}: key 'matrix.1.loop.0': 'yaw': expected one of velocity, roll, pitch")
    assert not out.exists()


# two runs of SMALL_BATCH's settings, for the tests that need a batch but not its matrix
TWO_RUN_BATCH = SMALL_BATCH.split("[[matrix]]")[0] + """[[matrix]]
loop = ["pitch"]
disturbance = ["wave"]
seed = [0, 1]
"""


def test_batch_with_a_broken_run_finishes_the_others(run_cli, tmp_path):
    # validates, but fails when it runs: waves on the velocity loop of a vehicle that
    # takes no wave surge force
    broken = TWO_RUN_BATCH + '\n[[run]]\nname = "broken"\nloop = "velocity"\n' \
        'scenario = { wave = true }\nvehicle_overrides = { "hull.wave_surge_gain" = 0.0 }\n'
    path = _write(tmp_path / "b.toml", broken)
    out = tmp_path / "batch"
    code, _, err = run_cli("batch", str(path), "--out", str(out), "--workers", "1")
    assert code == 1 and err.startswith("error: 1 of 3 runs failed")
    summary = pd.read_csv(out / "summary.csv")
    # README, Config files and batches: summary.csv's documented columns
    assert list(summary.columns) == ["run", "loop", "disturbance", "seed", "kp", "ki", "kd",
                                     "cost", "itae", "ms", "closed_loop_stable", "feasible",
                                     "verdict", "physical_limits", "status", "error",
                                     "elapsed_s"]
    ok = summary[summary["status"] == "ok"].iloc[0]
    gains = pd.read_csv(out / ok["run"] / "gains.csv").rename(columns=strip).set_index("source").loc["ga"]
    assert ok["ms"] == gains["ms"] and ok["feasible"] == gains["feasible"]
    assert ok["closed_loop_stable"] == gains["closed_loop_stable"]
    assert (summary["status"] == "ok").sum() == 2
    failed = summary[summary["status"] == "failed"].iloc[0]
    assert failed["run"] == "broken" and "wave_surge_gain" in failed["error"]
    assert (out / "pitch-wave-seed1" / "gains.csv").exists()


def _ga_gains(summary: pd.DataFrame) -> pd.DataFrame:
    return summary.set_index("run")[["kp", "ki", "kd", "cost"]].sort_index()


@pytest.mark.slow  # a process pool and a Dask cluster: about a minute on 2 cores
def test_batch_identical_on_one_two_workers_and_dask(tmp_path):
    from distributed import LocalCluster

    runs = load_batch(_write(tmp_path / "b.toml", SMALL_BATCH))
    one = run_batch(runs, tmp_path / "one", workers=1)
    two = run_batch(runs, tmp_path / "two", workers=2)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        dask = run_batch(runs, tmp_path / "dask", scheduler=cluster.scheduler_address)
    assert (one["status"] == "ok").all()
    pd.testing.assert_frame_equal(_ga_gains(one), _ga_gains(two))
    pd.testing.assert_frame_equal(_ga_gains(one), _ga_gains(dask))
    for run in runs:
        first = (tmp_path / "one" / run.name / "gains.csv").read_bytes()
        assert first == (tmp_path / "dask" / run.name / "gains.csv").read_bytes()


def test_batch_resume_skips_finished_runs(tmp_path):
    runs = load_batch(_write(tmp_path / "b.toml", TWO_RUN_BATCH))
    first = run_batch(runs, tmp_path / "batch", workers=1)
    again = run_batch(runs, tmp_path / "batch", workers=1, resume=True)
    assert (again["status"] == "done").all()
    pd.testing.assert_frame_equal(_ga_gains(first), _ga_gains(again))


# long enough per generation (two wave records, 6000 steps, 40 candidates) that the process
# is still running when its first checkpoint appears; short enough to finish in-process
TUNE_ARGS = ["pitch", "--wave", "--wave-realisations", "2", "--dt", "0.02", "--horizon", "120",
             "--population", "40", "--generations", "4", "--seed", "3", "--no-plots"]


def _auvtune(*args: str) -> list[str]:
    return [sys.executable, "-m", "auvtune", *args]


def test_killed_run_resumes_to_the_uninterrupted_result(run_cli, tmp_path):
    """The one SIGKILL test (the deterministic interrupts are in-process, in
    test_reliability): a process killed after a checkpoint leaves no results, and resuming
    it removes any temporary file the kill left and gives the bytes of an uninterrupted
    run."""
    killed = tmp_path / "killed"
    process = subprocess.Popen(_auvtune(*TUNE_ARGS, "--out", str(killed)),
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    checkpoint = killed / "checkpoint.json"
    deadline = time.monotonic() + 120
    generation = -1
    while time.monotonic() < deadline and process.poll() is None:
        try:
            generation = json.loads(checkpoint.read_text())["ga"]["generation"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            generation = -1
        if generation >= 1:
            break
        time.sleep(0.01)
    assert process.poll() is None, "the run finished before it could be interrupted"
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (killed / "gains.csv").exists() and checkpoint.exists()
    # a kill during a write may leave its temporary file; the resumed run removes it
    code, _, err = run_cli("pitch", "--resume", str(killed))
    assert code == 0, err
    assert not [p for p in killed.iterdir() if p.name.endswith(".tmp")]
    whole = tmp_path / "whole"
    code, _, err = run_cli(*TUNE_ARGS, "--out", str(whole))
    assert code == 0, err
    for name in ("gains.csv", "ga_log.csv"):
        assert (killed / name).read_bytes() == (whole / name).read_bytes()
    assert not checkpoint.exists()


def test_resume_checks_the_loop(run_cli, tmp_path):
    from auvtune.runs.folders import write_json

    folder = tmp_path / "pitch-run"
    folder.mkdir()
    from auvtune.runs.execute import input_digest
    from auvtune.settings import RunSettings

    settings = RunSettings(loop="pitch")
    write_json(folder / "checkpoint.json", {"kind": "tuning", "ga": None, "plots": False,
                                            "settings": settings.dump(),
                                            "inputs": input_digest(settings)})
    code, _, err = run_cli("velocity", "--resume", str(folder))
    assert code == 1
    assert err.strip() == (f"error: {folder} holds a pitch run, not velocity: resume it with "
                           f"'auvtune pitch --resume {folder}'")
    code, _, err = run_cli("pitch", "--resume", str(tmp_path / "none"))
    assert code == 1 and "has no checkpoint.json: nothing to resume" in err


def test_batch_with_a_bad_vehicle_override_does_not_start(run_cli, tmp_path):
    bad = _write(tmp_path / "bad.toml", SMALL_BATCH.replace(
        "seed = [0, 1]", "seed = [0]\nvehicle_overrides = [{}, { 'hull.mass' = -3.0 }]"))
    out = tmp_path / "batch"
    code, _, err = run_cli("batch", str(bad), "--out", str(out))
    assert code == 1
    assert err.startswith(f"error: batch file {bad}: run 'velocity-current-seed0-v1': "
                          "override hull.mass: must be > 0 kg, got -3")
    assert not out.exists()


def test_existing_run_folder_is_not_overwritten(run_cli, tmp_path):
    out = tmp_path / "run"
    args = ["pitch", "--wave", "--horizon", "30", "--population", "4", "--generations", "1",
            "--no-plots", "--out", str(out)]
    assert run_cli(*args)[0] == 0
    before = (out / "gains.csv").read_bytes()
    code, _, err = run_cli(*args)
    assert code == 1 and "already exists" in err
    assert (out / "gains.csv").read_bytes() == before
    assert run_cli(*args, "--force", "--seed", "5")[0] == 0
    assert (out / "gains.csv").read_bytes() != before


def test_robustness(run_cli, tmp_path):
    out = tmp_path / "run"
    assert run_cli("velocity", "--current", "1", "--horizon", "40", "--current-time", "20",
                   "--population", "6", "--generations", "2", "--no-plots",
                   "--out", str(out))[0] == 0
    code, stdout, err = run_cli("robust", str(out), "--samples", "6", "--spread", "1%")
    assert code == 0, err
    summary = json.loads((out / "robust" / "summary.json").read_text())
    # at +-1 % every sample stays stable and the cost stays near the nominal
    ga = summary["sources"]["ga"]
    assert ga["stable_fraction"] == 1.0
    assert ga["cost_worst"] == pytest.approx(ga["nominal_cost"], rel=0.1)
    assert ga["ms_worst"] == pytest.approx(ga["nominal_ms"], rel=0.1)
    samples = pd.read_csv(out / "robust" / "robust.csv")
    assert set(summary["sources"]) == {"ga", "baseline", "paper"}
    assert len(samples) == 6 * 3 and samples["hull.X_u"].between(0.99, 1.01).all()
    # the same vehicles for every source
    by_source = [part["hull.X_u"].to_numpy() for _, part in samples.groupby("source")]
    assert all((x == by_source[0]).all() for x in by_source)
    assert (out / "robust" / "robust.png").exists()
    code, _, err = run_cli("robust", str(out), "--samples", "6", "--spread", "150%",
                           "--out", str(tmp_path / "r2"))
    assert (code, err) == (2, "error: --spread '150%': expected a fraction in (0, 1) such as "
                              "0.05, or a percentage such as 5%\n")



def test_local_workers_share_the_cores(monkeypatch):
    """Each of W worker processes gets cores // W evaluator threads (at least 1), so that
    workers do not wait on each other's threads."""
    import numba

    from auvtune.sim.simulate import threads_per_worker

    monkeypatch.setattr(numba.config, "NUMBA_NUM_THREADS", 8)
    assert [threads_per_worker(w) for w in (1, 2, 3, 8, 16)] == [8, 4, 2, 1, 1]
