"""Long work reports its progress with correct totals.

The core takes an ``on_progress(done, total, info)`` callback (``on_generation``,
``on_start``, ``on_stage``, ``on_total`` where the GA or a batch already had one); the CLI
draws it as a rich bar. The totals are counted here independently: a GA of G generations
logs generations 0 to G, a robust assessment of N samples steps through N + 1 vehicles and
one batched simulation, a validation replays every row of gains.csv.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from auvtune.runs import execute as runner
from auvtune.units import strip

TINY = ["--wave", "--population", "8", "--generations", "3", "--horizon", "20", "--no-plots"]


@pytest.fixture(scope="module")
def pitch_run(tmp_path_factory):
    """A finished tiny pitch run (ga, baseline and paper gains)."""
    from auvtune.cli.main import main

    folder = tmp_path_factory.mktemp("runs") / "pitch"
    with pytest.raises(SystemExit) as exit_info:
        main(["pitch", *TINY, "--out", str(folder)])
    assert exit_info.value.code == 0
    return folder


def _check_reports(calls: list[tuple], total: int) -> None:
    assert calls, "no progress reported"
    assert {c[1] for c in calls} == {total}
    done = [c[0] for c in calls]
    assert done == sorted(done) and done[0] == 0 and done[-1] == total


@pytest.fixture
def interrupted(run_cli, tmp_path, monkeypatch):
    """A tiny pitch run stopped by Ctrl-C as generation 1 was logged, before its
    checkpoint: generation 0 is kept."""
    out = tmp_path / "run"
    real = runner.tune

    def tune(*args, on_generation=None, **kwargs):
        def hook(entry):
            on_generation(entry)
            if entry["generation"] == 1:
                raise KeyboardInterrupt
        return real(*args, on_generation=hook, **kwargs)

    monkeypatch.setattr(runner, "tune", tune)
    assert run_cli("pitch", *TINY, "--out", str(out))[0] == 130
    monkeypatch.setattr(runner, "tune", real)
    return out


def test_a_resumed_run_reports_its_checkpoints_total(interrupted):
    started, generations = [], []
    runner.execute_run(None, interrupted, resume=True, on_generation=generations.append,
                       on_start=lambda settings, done: started.append(
                           (settings.ga.generations, done)))
    # generations 1 to 3 run now, so the bar starts at 1 of 4
    assert started == [(3, 1)]
    assert [entry["generation"] for entry in generations] == [1, 2, 3]


def test_the_resumed_bar_shows_the_total_not_none(run_cli, interrupted):
    code, out_text, err = run_cli("pitch", "--resume", str(interrupted))
    assert code == 0, err
    assert "4/4" in out_text and "None" not in out_text


def test_robust_reports_every_vehicle_and_the_simulation(pitch_run):
    from auvtune.analysis.robust import assess_robustness

    calls = []
    report = assess_robustness(pitch_run, samples=3, spread=0.05, seed=1,
                               on_progress=lambda *args: calls.append(args))
    _check_reports(calls, 3 + 2)  # nominal + 3 vehicles, then the batched simulation
    # the same report without the callback (the progress changes nothing)
    again = assess_robustness(pitch_run, samples=3, spread=0.05, seed=1)
    pd.testing.assert_frame_equal(report.samples, again.samples)


def test_validate_reports_every_gain_set_and_replays_them_as_one_call(pitch_run):
    from auvtune.analysis import validate as module

    calls = []
    result = module.validate_run(pitch_run, on_progress=lambda *args: calls.append(args))
    sources = pd.read_csv(pitch_run / "gains.csv").rename(columns=strip)["source"].tolist()
    _check_reports(calls, len(sources))
    # one gain set at a time gives exactly what all of them in one call give: replay with
    # every gain set at once and hand each row out
    from dataclasses import fields

    full = pd.read_csv(pitch_run / "gains.csv").rename(columns=strip)[["kp", "ki", "kd"]].to_numpy(dtype=float)
    real, batched = module.simulate_nonlinear, {}

    def at_once(model, loop, matrix, *args, **kwargs):
        if "all" not in batched:
            batched["all"] = real(model, loop, full, *args, **kwargs)
        i = int(np.flatnonzero((full == matrix[0]).all(axis=1))[0])
        return module.NonlinearResult(*(getattr(batched["all"], f.name)[i:i + 1]
                                        for f in fields(module.NonlinearResult)))

    module.simulate_nonlinear = at_once
    try:
        again = module.validate_run(pitch_run)
    finally:
        module.simulate_nonlinear = real
    pd.testing.assert_frame_equal(result.table, again.table)
    np.testing.assert_array_equal(result.response["output"], again.response["output"])


def test_reproduce_reports_each_group(vehicle):
    from auvtune.analysis.reproduce import reproduce

    calls = []
    reproduce(vehicle, groups=("stress", "model"), on_progress=lambda *args: calls.append(args))
    _check_reports(calls, 2)
    assert len(calls) == 3


def test_joint_bar_counts_all_three_gas(run_cli, tmp_path):
    code, out, err = run_cli("joint", "velocity,roll", "--population", "8", "--generations",
                             "2", "--horizon", "20", "--current-time", "10", "--no-plots",
                             "--out", str(tmp_path / "joint"))
    assert code == 0, err
    assert "9/9" in out  # velocity, roll and joint GAs of generations 0 to 2


def test_a_resumed_batch_reports_its_total(tmp_path):
    from auvtune.runs.batch import run_batch
    from auvtune.runs.config import load_batch

    path = Path(tmp_path / "b.toml")
    path.write_text('[defaults.scenario]\nhorizon = 20.0\n[defaults.ga]\npopulation = 8\n'
                    'generations = 1\n[[matrix]]\nloop = ["pitch"]\ndisturbance = ["wave"]\n'
                    'seed = [0, 1]\n', encoding="utf-8")
    runs = load_batch(path)
    out = tmp_path / "batch"
    run_batch(runs, out, workers=1, batch_file=path)
    totals, done = [], []
    run_batch(runs, out, workers=1, resume=True, batch_file=path, on_total=totals.append,
              on_done=done.append)
    assert totals == [2] and [row["status"] for row in done] == ["done", "done"]


def test_progress_bar_prints_names_as_written():
    """A gain set named like rich markup ("[/]x", from a user's gains.csv) is shown as written;
    rendered as markup it raised MarkupError in the display thread."""
    import io

    from rich.console import Console

    from auvtune.cli.show import progress_bar

    console = Console(file=io.StringIO(), width=120, force_terminal=True)
    with progress_bar("replays [bold]", console=console) as report:
        report(1, 2, "[/]x")
    text = console.file.getvalue()
    assert "[/]x" in text and "replays [bold]" in text


def test_the_work_after_the_ga_is_named_in_order(run_cli, tmp_path, monkeypatch):
    """After its last generation a run checks its gains (the verdict: seconds with
    ``--checks full``) and writes its folder; the bar names both, after the last generation
    and before the folder is complete."""
    events, real = [], runner.execute_run
    folder = tmp_path / "run"

    def execute_run(*args, on_generation=None, on_phase=None, **kwargs):
        def generation(entry):
            events.append(entry["generation"])
            on_generation(entry)

        def phase(name):
            events.append((name, runner.is_complete(folder)))
            on_phase(name)
        return real(*args, on_generation=generation, on_phase=phase, **kwargs)

    monkeypatch.setattr(runner, "execute_run", execute_run)
    code, out, err = run_cli("pitch", *TINY, "--out", str(folder))
    assert code == 0, err
    assert events == [0, 1, 2, 3, ("checking the gains", False),
                      ("writing the results", False)]
    assert runner.is_complete(folder)
    # without a verdict there is nothing to check
    events.clear()
    monkeypatch.setattr(runner, "execute_run", real)
    from auvtune.runs.finished import read_finished_run

    settings = read_finished_run(folder).settings["pitch"]
    names = []
    runner.execute_run(settings, tmp_path / "again", plots=False, on_phase=names.append)
    assert names == ["writing the results"]


def test_the_joint_bar_names_the_verdict(run_cli, tmp_path, monkeypatch):
    from auvtune.runs import joint_run

    phases, real = [], joint_run.execute_joint

    def execute_joint(*args, on_phase=None, **kwargs):
        def hook(name):
            phases.append(name)
            on_phase(name)
        return real(*args, on_phase=hook, **kwargs)

    monkeypatch.setattr(joint_run, "execute_joint", execute_joint)
    code, out, err = run_cli("joint", "velocity,roll", "--population", "8", "--generations",
                             "1", "--horizon", "20", "--current-time", "10", "--no-plots",
                             "--out", str(tmp_path / "joint"))
    assert code == 0, err
    assert phases == ["checking the gains", "writing the results"]
