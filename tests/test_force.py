"""``--force`` never removes what a command reads, and a batch never merges into a folder
of another kind nor drops the records of its runs (README, Reliability: "What --force
replaces"). Every refusal is checked to leave the whole tree byte for byte as it was."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd
import pytest
from test_reliability import TINY, _batch_file, _run_table, interrupt_at, snapshot

from auvtune.errors import ResultsError
from auvtune.model.vehicle import default_vehicle_path
from auvtune.runs.execute import find_checkpoint, input_digest
from auvtune.runs.folders import MARKER
from auvtune.runs.inputs import refuse_inputs
from auvtune.settings.records import read_checkpoint

__all__ = ["interrupt_at"]  # a fixture of test_reliability, used here


def _refused(folder: Path, verb: str, what: str, item: Path | str) -> str:
    return (f"error: --force would replace {folder}, which {verb} the {what} {item} this "
            "command reads: choose another --out\n")


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished tiny pitch run ``v1`` and a finished batch ``b3`` of runs r1, r2 (copy
    them before a test could change them)."""
    from auvtune.cli.main import main

    root = tmp_path_factory.mktemp("force")
    for args in (["pitch", *TINY, "--out", str(root / "v1")],
                 ["batch", str(_batch_file(root, _run_table("r1") + _run_table("r2"),
                                           "two.toml")),
                  "--out", str(root / "b3"), "--workers", "1"]):
        with pytest.raises(SystemExit) as info:
            main(args)
        assert info.value.code == 0
    return root


@pytest.fixture
def work(finished, tmp_path, monkeypatch):
    """A copy of ``finished`` as the current folder."""
    for name in ("v1", "b3", "two.toml"):
        copy = shutil.copytree if (finished / name).is_dir() else shutil.copy
        copy(finished / name, tmp_path / name)
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("command", ["robust", "validate"])
@pytest.mark.parametrize("out", ["v1", "v1/.", "./v1"])
def test_an_analysis_never_replaces_the_run_it_reads(run_cli, work, command, out):
    before = snapshot(work)
    code, _, err = run_cli(command, "v1", *(["--samples", "3"] if command == "robust" else []),
                           "--out", out, "--force")
    assert (code, err) == (1, _refused(Path("v1"), "is", "run folder", "v1"))
    assert snapshot(work) == before


def test_an_analysis_never_replaces_a_folder_holding_the_run(run_cli, work):
    before = snapshot(work)
    code, _, err = run_cli("robust", "b3/r1", "--samples", "3", "--out", "b3", "--force")
    assert (code, err) == (1, _refused(Path("b3"), "holds", "run folder", "b3/r1"))
    assert snapshot(work) == before


def test_the_default_analysis_folder_inside_the_run_is_still_replaced(run_cli, work):
    """RUNDIR/robust lies inside the run folder but holds none of what robust reads."""
    assert run_cli("robust", "v1", "--samples", "2")[0] == 0
    first = (work / "v1" / "robust" / "robust.csv").read_bytes()
    code, _, err = run_cli("robust", "v1", "--samples", "3", "--force")
    assert code == 0, err
    assert (work / "v1" / "robust" / "robust.csv").read_bytes() != first
    assert (work / "v1" / "gains.csv").is_file()


@pytest.mark.parametrize("command", ["pitch", "simulate", "joint", "model", "analyze",
                                     "reproduce"])
def test_force_never_removes_the_vehicle_file_it_reads(run_cli, work, command):
    vehicle = work / "v1" / "veh.toml"
    shutil.copy(default_vehicle_path(), vehicle)
    given = ["--vehicle", "v1/veh.toml"]
    args = {
        "pitch": ["pitch", *TINY, *given, "--out", "v1"],
        "simulate": ["simulate", "pitch", "--gains", "1,0,1", *TINY, *given, "--out", "v1"],
        "joint": ["joint", "velocity,roll", "--population", "8", "--generations", "1",
                  "--horizon", "20", "--current-time", "5", "--no-plots", *given,
                  "--out", "v1"],
        "model": ["model", *given, "--out", "v1"],
        "analyze": ["analyze", *given, "--plots", "v1"],
        "reproduce": ["reproduce", *given, "--out", "v1"],
    }[command]
    before = snapshot(work)
    code, _, err = run_cli(*args, "--force")
    # the tuning commands record (and so name) the vehicle file by its absolute path
    named = vehicle if command in ("pitch", "simulate", "joint") else "v1/veh.toml"
    assert (code, err) == (1, _refused(Path("v1"), "holds", "vehicle file", named))
    assert snapshot(work) == before


def test_resume_never_finishes_a_replacement_that_removes_its_vehicle_file(
        run_cli, work, interrupt_at):
    """A staged --force replacement (as an earlier release could leave) whose vehicle file
    lies in the folder it replaces: resuming it must not replace that folder."""
    interrupt_at(1)
    assert run_cli("pitch", *TINY, "--seed", "5", "--out", "v1", "--force")[0] == 130
    vehicle = work / "v1" / "veh.toml"
    shutil.copy(default_vehicle_path(), vehicle)
    path = find_checkpoint(work / "v1")
    saved, settings = read_checkpoint(path)
    settings = settings.model_copy(update={"vehicle": str(vehicle)})
    saved.update(settings=settings.dump(), inputs=input_digest(settings))
    path.write_text(json.dumps(saved), encoding="utf-8")
    before = snapshot(work)
    code, _, err = run_cli("pitch", "--resume", "v1")
    assert (code, err) == (1, _refused(Path("v1"), "holds", "vehicle file", vehicle))
    assert snapshot(work) == before


def test_force_never_removes_the_config_file_it_reads(run_cli, work):
    config = work / "v1" / "run.toml"
    config.write_text("[ga]\npopulation = 8\ngenerations = 3\n", encoding="utf-8")
    before = snapshot(work)
    code, _, err = run_cli("pitch", "--config", "v1/run.toml", "--wave", "--horizon", "20",
                           "--no-plots", "--out", "v1", "--force")
    assert (code, err) == (1, _refused(Path("v1"), "holds", "config file", "v1/run.toml"))
    assert snapshot(work) == before


def test_an_analysis_never_removes_the_vehicle_file_the_run_records(run_cli, work):
    assert run_cli("model", "--out", "m")[0] == 0  # an auvtune folder --force may replace
    shutil.copy(default_vehicle_path(), work / "m" / "veh.toml")
    assert run_cli("pitch", *TINY, "--vehicle", "m/veh.toml", "--out", "run")[0] == 0
    before = snapshot(work)
    code, _, err = run_cli("validate", "run", "--out", "m", "--force")
    assert (code, err) == (1, _refused(Path("m"), "holds", "vehicle file",
                                       work / "m" / "veh.toml"))
    assert snapshot(work) == before


def test_a_batch_never_replaces_a_run_folder_holding_its_batch_or_vehicle_file(run_cli,
                                                                              work):
    shutil.copy(work / "two.toml", work / "b3" / "r1" / "two.toml")
    shutil.copy(default_vehicle_path(), work / "b3" / "r2" / "veh.toml")
    with_vehicle = _batch_file(work, _run_table("r1") + _run_table("r2")
                               + f'vehicle = "{work / "b3" / "r2" / "veh.toml"}"\n', "v.toml")
    before = snapshot(work)
    code, _, err = run_cli("batch", "b3/r1/two.toml", "--out", "b3", "--force", "--workers",
                           "1")
    assert (code, err) == (1, _refused(Path("b3/r1"), "holds", "batch file", "b3/r1/two.toml"))
    code, _, err = run_cli("batch", str(with_vehicle), "--out", "b3", "--force", "--workers",
                           "1")
    assert (code, err) == (1, _refused(Path("b3/r2"), "holds", "vehicle file",
                                       work / "b3" / "r2" / "veh.toml"))
    assert snapshot(work) == before


DIFFERS = ("the batch differs from the one recorded in batch.json ({}): choose another --out, "
           "or pass --force to run the changed and new runs and keep the others")


def test_a_resume_with_another_run_set_is_refused_and_force_keeps_every_record(run_cli,
                                                                              work):
    one = _batch_file(work, _run_table("r3"), "one.toml")
    before = snapshot(work)
    code, _, err = run_cli("batch", str(one), "--out", "b3", "--resume", "--workers", "1")
    assert (code, err) == (1, "error: b3: " + DIFFERS.format(
        "new: 'r3'; missing from the batch file: 'r1', 'r2'") + "\n")
    assert snapshot(work) == before
    code, _, err = run_cli("batch", str(one), "--out", "b3", "--resume", "--force",
                           "--workers", "1")
    assert code == 0, err
    summary = pd.read_csv(work / "b3" / "summary.csv").set_index("run")
    assert summary["status"].to_dict() == {"r3": "ok", "r1": "done", "r2": "done"}
    record = json.loads((work / "b3" / "batch.json").read_text())
    assert sorted(run["name"] for run in record["runs"]) == ["r1", "r2", "r3"]
    assert sorted(record["inputs"]) == ["r1", "r2", "r3"]
    for name in ("r1", "r2"):  # kept as they were
        assert (work / "b3" / name / "gains.csv").read_bytes() == before[f"b3/{name}/gains.csv"]
        assert record["inputs"][name] == json.loads(before["b3/batch.json"])["inputs"][name]
    # the original file is now a subset of the batch: refused again, not silently narrowed
    code, _, err = run_cli("batch", "two.toml", "--out", "b3", "--resume", "--workers", "1")
    assert (code, err) == (1, "error: b3: " + DIFFERS.format(
        "missing from the batch file: 'r3'") + "\n")


@pytest.mark.parametrize("flag", ["--resume", "--force"])
def test_a_batch_never_writes_into_a_run_folder(run_cli, work, flag):
    before = snapshot(work)
    code, _, err = run_cli("batch", "two.toml", "--out", "v1", flag, "--workers", "1")
    assert (code, err) == (1, "error: v1 holds an auvtune run folder, not a batch: a batch "
                              "writes only into a new or a batch folder; choose another --out\n")
    assert snapshot(work) == before
    assert json.loads((work / "v1" / MARKER).read_text())["kind"] == "run"


@pytest.mark.parametrize("out", [".", "../b3/.."])
def test_a_batch_into_the_current_folder_is_a_clean_error(run_cli, work, monkeypatch, out):
    monkeypatch.chdir(work / "b3")
    before = snapshot(work)
    code, _, err = run_cli("batch", "../two.toml", "--out", out, "--force", "--workers", "1")
    assert (code, err) == (1, f"error: --out {out!r}: expected a new folder's name such as "
                              "results/run1, not the current, parent or root folder\n")
    assert snapshot(work) == before


def test_inputs_reached_through_symbolic_links_are_protected(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "veh.toml").write_text("x")
    (tmp_path / "link.toml").symlink_to(out / "veh.toml")  # removing out loses its target
    (out / "inner.toml").symlink_to(tmp_path / "elsewhere.toml")  # ... or the link itself
    for item in (tmp_path / "link.toml", out / "inner.toml"):
        with pytest.raises(ResultsError, match="which holds the vehicle file"):
            refuse_inputs(out, [("vehicle file", item)])
    refuse_inputs(out, [("vehicle file", tmp_path / "elsewhere.toml"), ("config file", None),
                        ("run folder", tmp_path)])  # outside it, or holding it: harmless
