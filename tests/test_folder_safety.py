"""What auvtune creates, locks, stages or removes is never followed through a symbolic
link; ``--force`` replaces only a folder of the kind the same command writes, never the
working directory; what a killed command staged never breaks a later one.

Every refusal is checked for its exit code, its exact one-line message and an unchanged
tree (every file's bytes, the planted links' targets included).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest
from test_force import finished, work
from test_reliability import TINY, _batch_file, _run_table, interrupt_at, snapshot

from auvtune.runs.folders import MARKER

__all__ = ["finished", "interrupt_at", "work"]  # fixtures of other test modules, used here

USER_TEXT = b"a user's file, which must keep these bytes\n"


def _link_refused(link: Path, what: str) -> str:
    return (f"error: {link} is a symbolic link, not auvtune's {what}: auvtune never follows "
            "links for what it creates or removes; remove it and try again\n")


def _victim(root: Path) -> Path:
    victim = root / "thesis.txt"
    victim.write_bytes(USER_TEXT)
    return victim


# --------------------------------------------------------------------------- planted links


def test_a_new_runs_planted_lock_link_is_refused(run_cli, tmp_path):
    victim = _victim(tmp_path)
    lock = tmp_path / ".run1.lock"
    lock.symlink_to(victim)
    before = snapshot(tmp_path)
    code, _, err = run_cli("pitch", *TINY, "--out", str(tmp_path / "run1"))
    assert (code, err) == (1, _link_refused(lock, "lock file"))
    assert snapshot(tmp_path) == before
    assert victim.read_bytes() == USER_TEXT


def test_a_dangling_lock_link_is_refused_and_creates_nothing(run_cli, tmp_path):
    lock = tmp_path / ".run1.lock"
    lock.symlink_to(tmp_path / "created-through-the-link")
    code, _, err = run_cli("model", "--out", str(tmp_path / "run1"))
    assert (code, err) == (1, _link_refused(lock, "lock file"))
    assert sorted(p.name for p in tmp_path.iterdir()) == [".run1.lock"]


def test_a_lock_hard_linked_to_a_users_file_is_refused(run_cli, tmp_path):
    victim = _victim(tmp_path)
    lock = tmp_path / ".run1.lock"
    os.link(victim, lock)
    before = snapshot(tmp_path)
    code, _, err = run_cli("pitch", *TINY, "--out", str(tmp_path / "run1"))
    assert (code, err) == (1, f"error: {lock} has another name (a hard link), so it is not "
                              "auvtune's lock file: remove it and try again\n")
    assert snapshot(tmp_path) == before


def test_a_resumes_planted_lock_link_is_refused(run_cli, tmp_path, interrupt_at):
    out = tmp_path / "it"
    interrupt_at(1)
    assert run_cli("pitch", *TINY, "--out", str(out))[0] == 130
    victim = _victim(tmp_path)
    lock = tmp_path / ".it.lock"
    lock.symlink_to(victim)
    before = snapshot(tmp_path)
    code, _, err = run_cli("pitch", "--resume", str(out))
    assert (code, err) == (1, _link_refused(lock, "lock file"))
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("planted", [".bout.lock", "bout/.p.lock"])
def test_a_batch_resumes_planted_lock_links_are_refused(run_cli, tmp_path, interrupt_at,
                                                         planted):
    batch = _batch_file(tmp_path, _run_table("p"))
    out = tmp_path / "bout"
    interrupt_at(1)
    assert run_cli("batch", str(batch), "--out", str(out), "--workers", "1")[0] == 130
    victim = _victim(tmp_path)
    lock = tmp_path / planted
    lock.symlink_to(victim)
    before = snapshot(tmp_path)
    code, _, err = run_cli("batch", str(batch), "--out", str(out), "--resume", "--workers", "1")
    assert victim.read_bytes() == USER_TEXT
    if planted == ".bout.lock":  # the batch's own lock: refused before anything
        assert (code, err) == (1, _link_refused(lock, "lock file"))
        assert snapshot(tmp_path) == before
        return
    # a run's lock: that run fails with the one-line reason, the batch says so
    assert (code, err) == (1, f"error: 1 of 1 runs failed (see {out / 'summary.csv'})\n")
    summary = pd.read_csv(out / "summary.csv")
    assert summary["status"].tolist() == ["failed"]
    assert summary["error"].tolist() == [_link_refused(lock, "lock file")[7:-1]]
    after = snapshot(tmp_path)
    assert {key: value for key, value in after.items() if key != "bout/summary.csv"} == {
        key: value for key, value in before.items() if key != "bout/summary.csv"}


@pytest.mark.parametrize("command", ["pitch", "model"])
def test_a_planted_staging_link_is_refused_before_anything_runs(run_cli, tmp_path, command):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_bytes(USER_TEXT)
    staging = tmp_path / ".it.staging"
    staging.symlink_to(elsewhere)
    before = snapshot(tmp_path)
    args = [*TINY] if command == "pitch" else []
    code, _, err = run_cli(command, *args, "--out", str(tmp_path / "it"))
    assert (code, err) == (1, _link_refused(staging, "staging folder"))
    assert snapshot(tmp_path) == before


def test_a_planted_staging_link_is_refused_on_force_and_resume(run_cli, work,
                                                               interrupt_at):
    elsewhere = work / "elsewhere"
    elsewhere.mkdir()
    staging = work / ".v1.staging"
    staging.symlink_to(elsewhere)
    before = snapshot(work)
    code, _, err = run_cli("pitch", *TINY, "--out", "v1", "--force")
    assert (code, err) == (1, _link_refused(Path(".v1.staging"), "staging folder"))
    code, _, err = run_cli("pitch", "--resume", "v1")
    assert (code, err) == (1, _link_refused(Path(".v1.staging"), "staging folder"))
    assert snapshot(work) == before


# --------------------------------------------------------------------------- --force's kinds


def _kind_refused(folder: str, holds: str, writes: str) -> str:
    return (f"error: {folder} holds {holds}, not {writes}: --force replaces only a folder of "
            "the kind this command writes; choose another --out\n")


@pytest.mark.parametrize("args, folder, holds, writes", [
    (["pitch", *TINY, "--out", "b3"], "b3", "a batch", "a tuning run"),
    (["simulate", "pitch", "--gains", "1,0,1", *TINY, "--out", "b3"], "b3", "a batch",
     "a tuning run"),
    (["reproduce", "--out", "b3"], "b3", "a batch", "a reproduction report"),
    (["model", "--out", "v1"], "v1", "a tuning run", "a model export"),
    (["analyze", "--plots", "v1"], "v1", "a tuning run", "Bode plots"),
    (["validate", "v1", "--out", "b3/r1"], "b3/r1", "a tuning run", "a validation"),
    (["robust", "v1", "--samples", "2", "--out", "b3/r2"], "b3/r2", "a tuning run",
     "a robustness analysis"),
    (["joint", "velocity,roll", "--population", "8", "--generations", "1", "--horizon", "20",
      "--current-time", "5", "--no-plots", "--out", "v1"], "v1", "a tuning run",
     "a joint run"),
])
def test_force_replaces_only_a_folder_of_the_kind_the_command_writes(run_cli, work, args,
                                                                      folder, holds, writes):
    before = snapshot(work)
    code, _, err = run_cli(*args, "--force")
    assert (code, err) == (1, _kind_refused(folder, holds, writes))
    assert snapshot(work) == before


def test_force_replaces_a_folder_the_same_command_wrote(run_cli, work):
    for _ in range(2):
        code, _, err = run_cli("model", "--out", "m", "--force")
        assert code == 0, err
    assert json.loads((work / "m" / MARKER).read_text())["kind"] == "model"
    assert not [p.name for p in work.iterdir() if p.name.startswith(".m.")]


def test_an_unknown_kind_is_named_in_the_refusal(run_cli, work):
    (work / "v1" / MARKER).write_text(json.dumps({"auvtune": "0.1", "kind": "results"}))
    before = snapshot(work)
    code, _, err = run_cli("model", "--out", "v1", "--force")
    assert (code, err) == (1, _kind_refused("v1", "results", "a model export"))
    (work / "v1" / MARKER).write_text("{}")
    code, _, err = run_cli("model", "--out", "v1", "--force")
    assert (code, err) == (1, _kind_refused("v1", "an auvtune folder of unknown kind",
                                            "a model export"))
    (work / "v1" / MARKER).write_text(before["v1/" + MARKER].decode())
    assert snapshot(work) == before


# --------------------------------------------------------------------------- the working dir


@pytest.mark.parametrize("inside, out, verb", [("v1", "../v1", "is"),
                                                ("v1/deeper", "../../v1", "holds")])
def test_force_never_replaces_the_working_directory(run_cli, work, monkeypatch, inside, out,
                                                    verb):
    (work / inside).mkdir(exist_ok=True)
    before = snapshot(work)
    monkeypatch.chdir(work / inside)
    code, _, err = run_cli("pitch", *TINY, "--out", out, "--force")
    assert (code, err) == (1, f"error: {out} {verb} the working directory {work / 'v1'}"
                              f"{'/deeper' if verb == 'holds' else ''}: auvtune never "
                              "replaces it; run the command from outside it or choose "
                              "another --out\n")
    assert snapshot(work) == before


def test_an_empty_working_directory_is_not_replaced_by_a_staged_command(run_cli, tmp_path,
                                                                       monkeypatch):
    (tmp_path / "F").mkdir()
    monkeypatch.chdir(tmp_path / "F")
    code, _, err = run_cli("model", "--out", "../F")
    assert (code, err) == (1, f"error: ../F is the working directory {tmp_path / 'F'}: "
                              "auvtune never replaces it; run the command from outside it "
                              "or choose another --out\n")
    assert (tmp_path / "F").is_dir() and not any((tmp_path / "F").iterdir())


# --------------------------------------------------------------------------- killed commands


def _killed_staging(root: Path, name: str, kind: str, pid: int = 999_999) -> Path:
    """What a command killed while it filled ``root/name`` leaves behind."""
    staged = root / f".{name}.staging" / f"{pid}.new"
    staged.mkdir(parents=True)
    (staged / MARKER).write_text(json.dumps({"auvtune": "0", "kind": kind}))
    (staged / "half.csv").write_text("a,b\n1,")
    return staged


@pytest.mark.parametrize("command, kind", [("robust", "robust"), ("validate", "validate")])
def test_a_killed_analysis_leaves_nothing_that_breaks_later_commands(run_cli, work, command,
                                                                      kind):
    _killed_staging(work / "v1", command, kind)
    # what earlier versions left: a hidden staging folder inside the run folder
    legacy = work / "v1" / f".{command}.k3j2x.tmp"
    legacy.mkdir()
    (legacy / MARKER).write_text(json.dumps({"auvtune": "0", "kind": kind}))
    args = [command, "v1", *(["--samples", "2"] if command == "robust" else [])]
    code, _, err = run_cli(*args)
    assert code == 0, err
    assert not (work / "v1" / f".{command}.staging").exists()  # its own staging cleaned
    code, _, err = run_cli("pitch", *TINY, "--out", "v1", "--force")
    assert code == 0, err  # used to end in IsADirectoryError
    assert sorted(p.name for p in work.iterdir()) == ["b3", "two.toml", "v1"]


@pytest.mark.parametrize("args, name, kind", [
    (["model", "--out", "m"], "m", "model"),
    (["analyze", "--plots", "m"], "m", "plots"),
    (["reproduce", "--out", "m"], "m", "reproduce"),
    (["joint", "velocity,roll", "--population", "8", "--generations", "1", "--horizon", "20",
      "--current-time", "5", "--no-plots", "--out", "m"], "m", "joint"),
])
def test_every_staging_command_cleans_its_stale_staging(run_cli, work, monkeypatch, args,
                                                        name, kind):
    if args[0] == "reproduce":  # the claims themselves are tested elsewhere: a short report
        from auvtune.analysis import reproduce as module

        real = module.reproduce
        monkeypatch.setattr(module, "reproduce", lambda vehicle, **options: real(vehicle, groups=(), **options))
    _killed_staging(work, name, kind)
    code, _, err = run_cli(*args)
    assert code == 0, err
    assert json.loads((work / name / MARKER).read_text())["kind"] == kind
    assert not [p.name for p in work.iterdir() if p.name.startswith(f".{name}.")]


def test_a_replacement_killed_between_its_renames_loses_nothing(run_cli, work):
    """Killed after moving the old folder aside and before moving the new one in: the next
    command puts the old one back, and refuses to overwrite it without --force."""
    old = work / ".v1.staging" / "999999.old"
    old.parent.mkdir()
    shutil.copytree(work / "v1", old)
    shutil.rmtree(work / "v1")
    new = _killed_staging(work, "v1", "run")
    expected = snapshot(old)
    code, _, err = run_cli("pitch", *TINY, "--out", "v1")
    assert (code, err) == (1, "error: v1 already exists: choose another --out or pass "
                              "--force\n")
    assert snapshot(work / "v1") == expected
    assert new.is_dir()  # kept until a command may replace the folder
    code, _, err = run_cli("pitch", *TINY, "--out", "v1", "--force")
    assert code == 0, err
    assert not (work / ".v1.staging").exists()


def test_a_refused_replacement_leaves_no_staging_behind(run_cli, work, monkeypatch):
    from auvtune.errors import ConfigError
    from auvtune.runs import execute as runner

    def refused(*args, **kwargs):
        raise ConfigError("no scenario to tune on")  # as a run refused at its start is

    monkeypatch.setattr(runner, "tune", refused)
    before = snapshot(work)
    code, _, err = run_cli("pitch", *TINY, "--out", "v1", "--force")
    assert (code, err) == (1, "error: no scenario to tune on\n")
    assert snapshot(work) == before
    assert not (work / ".v1.staging").exists()
