"""Resume is byte-identical at every generation: the checkpoint restores every piece of the
GA's state in order (the hall of fame with its ties, the population, the random state).

The kill is simulated deterministically: an uninterrupted run records the checkpoint it
writes after every generation, and a folder holding only the checkpoint of generation g
is what a run killed just after writing it leaves. One test kills a real process.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from auvtune.runs import execute as runner
from auvtune.runs.config import resolve_run
from auvtune.runs.folders import MARKER
from auvtune.tuning.ga import GASettings, run_ga
from auvtune.tuning.nsga import run_nsga

RESULTS = ("gains.csv", "ga_log.csv", "response.csv")
# the run that once resumed differently: its hall of fame holds two entries of equal fitness at
# generations 5 and 6 (two genes below 0.02 both give Ki = 0, the same gains)
ACCEPTANCE = {"wave": True, "population": 16, "generations": 12, "horizon": 200.0,
              "seed": 3}


# --------------------------------------------------------------------------- the GAs alone


def _tied_cost(points: np.ndarray) -> np.ndarray:
    """A cost with many exact ties (rounded to quarters), as a gene below 0.02 gives."""
    return np.floor(4 * np.abs(points - 0.3).sum(axis=1)) / 4


def _tied_objectives(points: np.ndarray) -> np.ndarray:
    """Rows [violation, f1, f2] with ties on both objectives and some infeasible points."""
    violation = np.where(points[:, 0] > 0.9, points[:, 0] - 0.9, 0.0)
    first = np.floor(8 * points[:, 1]) / 8
    second = np.floor(8 * (1 - points[:, 1]) + 4 * points[:, 2]) / 8
    return np.column_stack([violation, first, second])


def _checkpoints(run, **kwargs) -> tuple[list[dict], object]:
    states: list[dict] = []
    result = run(checkpoint=lambda state: states.append(json.loads(json.dumps(state))),
                 **kwargs)
    return states, result


def _same_ga_result(first, second) -> None:
    assert json.dumps(first.log) == json.dumps(second.log)
    assert first.evaluations == second.evaluations
    for name in ("best", "genes", "values", "rank", "crowding"):
        if hasattr(first, name):
            assert np.array_equal(getattr(first, name), getattr(second, name)), name


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_ga_resumed_at_every_generation_equals_the_uninterrupted_one(seed):
    bounds = np.array([[0.0, 1.0]] * 3)
    settings = GASettings(population=10, generations=8, refine_iterations=3)

    def run(**kwargs):
        return run_ga(_tied_cost, bounds, settings, seed, **kwargs)

    states, whole = _checkpoints(run)
    ties = sum(len({tuple(row[-2:]) for row in state["hall_of_fame"]})
               < len(state["hall_of_fame"]) for state in states)
    assert ties, "the cost must put ties into the hall of fame for this test to mean much"
    for generation, state in enumerate(states[:-1]):
        later, resumed = _checkpoints(run, resume=state)
        assert later == states[generation + 1:], generation  # every later state, in order
        _same_ga_result(resumed, whole)


@pytest.mark.parametrize("seed", [0, 4])
def test_the_multi_objective_ga_resumed_at_every_generation_equals_the_uninterrupted_one(seed):
    bounds = np.array([[0.0, 1.0]] * 3)
    settings = GASettings(population=12, generations=6)

    def run(**kwargs):
        return run_nsga(_tied_objectives, bounds, 2, settings, seed, **kwargs)

    states, whole = _checkpoints(run)
    for generation, state in enumerate(states[:-1]):
        later, resumed = _checkpoints(run, resume=state)
        assert later == states[generation + 1:], generation
        _same_ga_result(resumed, whole)


# --------------------------------------------------------------------------- whole runs


@contextmanager
def _checkpoints_written(monkeypatch):
    """Every checkpoint the runs in the block write, in order."""
    states: list[dict] = []
    real = runner.write_json

    def spy(path, data):
        if Path(path).name == runner.CHECKPOINT:
            states.append(json.loads(json.dumps(data)))
        real(path, data)

    with monkeypatch.context() as patch:
        patch.setattr(runner, "write_json", spy)
        yield states


def _recorded_run(loop: str, given: dict, folder: Path, monkeypatch) -> list[dict]:
    """Run uninterrupted into ``folder``; return every checkpoint it wrote, in order."""
    with _checkpoints_written(monkeypatch) as states:
        runner.execute_run(resolve_run(loop, given=given), folder, plots=False)
    return states


def _killed_after(state: dict, folder: Path, kind: str = "run") -> Path:
    """The folder a run killed just after writing ``state`` leaves behind."""
    folder.mkdir()
    (folder / MARKER).write_text(json.dumps({"auvtune": "0", "kind": kind}))
    (folder / runner.CHECKPOINT).write_text(json.dumps(state))
    return folder


def _resume_at_every_generation(loop: str, given: dict, tmp_path: Path, monkeypatch) -> None:
    states = _recorded_run(loop, given, tmp_path / "whole", monkeypatch)
    assert len(states) == given["generations"] + 2  # before generation 0, then after each
    for index, state in enumerate(states):
        folder = _killed_after(state, tmp_path / f"killed{index}")
        runner.execute_run(None, folder, resume=True, plots=False)
        for name in RESULTS:
            assert (folder / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), (
                f"{name} differs after a resume from checkpoint {index}")


@pytest.mark.slow  # 14 runs of the acceptance run, some 15 s on 2 idle cores
def test_a_run_with_ties_resumed_at_every_generation_gives_the_same_bytes(tmp_path,
                                                                          monkeypatch):
    _resume_at_every_generation("roll", ACCEPTANCE, tmp_path, monkeypatch)


def test_a_small_run_resumed_at_every_generation_gives_the_same_bytes(tmp_path, monkeypatch):
    _resume_at_every_generation("pitch", {"wave": True, "population": 8, "generations": 3,
                                          "horizon": 20.0, "seed": 3}, tmp_path, monkeypatch)


@pytest.mark.slow
def test_a_multi_objective_run_resumed_at_every_generation_gives_the_same_bytes(
        tmp_path, monkeypatch):
    _resume_at_every_generation("roll", {**ACCEPTANCE, "generations": 6,
                                         "objectives": "itae,effort"}, tmp_path, monkeypatch)


@pytest.mark.slow
def test_a_robust_run_resumed_at_every_generation_gives_the_same_bytes(tmp_path, monkeypatch):
    _resume_at_every_generation("pitch", {"wave": True, "population": 8, "generations": 3,
                                          "horizon": 20.0, "seed": 3, "robust_samples": 2},
                                tmp_path, monkeypatch)


@pytest.mark.slow  # a real process, killed
def test_a_run_killed_by_sigkill_resumes_to_the_same_bytes(tmp_path, monkeypatch):
    options = [f"--{key}" if value is True else f"--{key}={value}"
               for key, value in ACCEPTANCE.items()]
    _recorded_run("roll", ACCEPTANCE, tmp_path / "whole", monkeypatch)
    out = tmp_path / "killed"
    command = [sys.executable, "-m", "auvtune", "roll", *options, "--no-plots", "--out",
               str(out)]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    checkpoint = out / runner.CHECKPOINT
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        try:
            if json.loads(checkpoint.read_text()).get("ga", {}).get("generation", -1) >= 5:
                break
        except (OSError, ValueError):
            pass
        time.sleep(0.01)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (out / "run.json").exists(), "the run finished before it was killed"
    done = subprocess.run([sys.executable, "-m", "auvtune", "roll", "--resume", str(out)],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    for name in RESULTS:
        assert (out / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name


# --------------------------------------------------------------------------- bad states


def test_an_all_zero_random_state_is_refused(run_cli, tmp_path, monkeypatch):
    states = _recorded_run("pitch", {"wave": True, "population": 8, "generations": 2,
                                     "horizon": 20.0}, tmp_path / "whole", monkeypatch)
    state = states[2]
    state["ga"]["random_state"][1] = [0] * 624 + [624]
    folder = _killed_after(state, tmp_path / "zero")
    before = (folder / runner.CHECKPOINT).read_bytes()
    code, _, err = run_cli("pitch", "--resume", str(folder))
    assert code == 1
    assert err == (f"error: checkpoint {folder / runner.CHECKPOINT}: key 'ga.random_state': "
                   "the Mersenne Twister state is all zero, which no generator reaches "
                   "(every draw would be 0)\n")
    assert (folder / runner.CHECKPOINT).read_bytes() == before
    # word 0's low 31 bits are not part of the state: a state with only them is all zero too
    state["ga"]["random_state"][1] = [0x7FFFFFFF] + [0] * 623 + [624]
    (folder / runner.CHECKPOINT).write_text(json.dumps(state))
    assert run_cli("pitch", "--resume", str(folder))[0] == 1


# --------------------------------------------------------------------------- joint runs

JOINT = {"population": 8, "generations": 3, "horizon": 20.0, "current_time": 5.0, "seed": 3}
JOINT_RESULTS = (*RESULTS, "coupling.csv", "rga.csv")


@pytest.fixture
def quick_joint(monkeypatch):
    """Joint runs whose local refinements take 2 iterations (the joint one dominates a small
    run's time; what is resumed is the GAs' state, which the refinement only reads)."""
    from dataclasses import replace

    from auvtune.tuning.joint_search import JointSettings

    real = JointSettings.ga
    monkeypatch.setattr(JointSettings, "ga",
                        property(lambda self: replace(real.fget(self), refine_iterations=2)))


def _recorded_joint(given: dict, folder: Path, monkeypatch) -> list[dict]:
    from auvtune.runs.joint_run import execute_joint, joint_settings

    with _checkpoints_written(monkeypatch) as states:
        execute_joint(joint_settings("velocity,roll", given), folder, plots=False)
    return states


@pytest.mark.slow  # 12 joint runs
def test_a_joint_run_resumed_at_every_generation_of_every_stage_gives_the_same_bytes(
        tmp_path, monkeypatch, quick_joint):
    from auvtune.runs.joint_run import execute_joint

    states = _recorded_joint(JOINT, tmp_path / "whole", monkeypatch)
    stages = [(state.get("ga") or {}).get("stage") for state in states]
    assert stages == [None] + ["velocity"] * 4 + ["roll"] * 4 + ["joint"] * 4
    for index, state in enumerate(states):
        folder = _killed_after(state, tmp_path / f"killed{index}", kind="joint")
        execute_joint(None, folder, resume=True, plots=False)
        for name in JOINT_RESULTS:
            assert (folder / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), (
                f"{name} differs after a resume from checkpoint {index} ({stages[index]})")
        assert sorted(p.name for p in folder.iterdir()) == sorted(
            [MARKER, "run.json", *JOINT_RESULTS])


@pytest.mark.slow  # three GAs twice
def test_ctrl_c_in_a_joint_run_keeps_its_checkpoint_and_resume_finishes_it(
        run_cli, tmp_path, monkeypatch, quick_joint):
    from auvtune.tuning import ga

    out = tmp_path / "joint"
    real = ga.run_ga
    calls = []

    def interrupted_in_the_roll_stage(*args, on_generation=None, **kwargs):
        calls.append(1)

        def hook(entry):
            if len(calls) == 2 and entry["generation"] == 1:
                raise KeyboardInterrupt
        return real(*args, on_generation=hook, **kwargs)

    args = ["joint", "velocity,roll", *(f"--{key.replace('_', '-')}={value}"
                                        for key, value in JOINT.items()), "--no-plots"]
    monkeypatch.setattr("auvtune.tuning.joint_search.run_ga", interrupted_in_the_roll_stage)
    code, _, err = run_cli(*args, "--out", str(out))
    assert (code, err) == (130, "error: interrupted: the checkpoint is kept; continue with "
                                f"'auvtune joint velocity,roll --resume {out}'\n")
    state = json.loads((out / runner.CHECKPOINT).read_text())["ga"]
    assert (state["stage"], state["ga"]["generation"], list(state["done"])) == (
        "roll", 0, ["velocity"])
    monkeypatch.setattr("auvtune.tuning.joint_search.run_ga", real)
    code, _, err = run_cli("joint", "velocity,roll", "--resume", str(out))
    assert code == 0, err
    code, _, err = run_cli(*args, "--out", str(tmp_path / "whole"))
    assert code == 0, err
    for name in JOINT_RESULTS:
        assert (out / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name


def test_joint_resume_refuses_other_options_and_other_checkpoints(run_cli, tmp_path,
                                                                   monkeypatch):
    states = _recorded_run("pitch", {"wave": True, "population": 8, "generations": 1,
                                     "horizon": 20.0}, tmp_path / "whole", monkeypatch)
    folder = _killed_after(states[-1], tmp_path / "single")
    before = (folder / runner.CHECKPOINT).read_bytes()
    code, _, err = run_cli("joint", "velocity,roll", "--resume", str(folder), "--seed", "2")
    assert (code, err) == (2, "error: --resume continues a run with its recorded options: "
                              "give no others\n")
    code, _, err = run_cli("joint", "velocity,roll", "--resume", str(folder))
    assert code == 1 and err.startswith(f"error: checkpoint {folder / runner.CHECKPOINT}: "
                                        "key 'kind': ")
    assert "\n" not in err[:-1]
    assert (folder / runner.CHECKPOINT).read_bytes() == before
