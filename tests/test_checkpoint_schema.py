"""A ``checkpoint.json`` is untrusted input: a corrupted one is refused on ``--resume``.

One real checkpoint is made by interrupting a tiny run (Ctrl-C as generation 3 is logged,
so the file holds generation 2); each case edits one key of a copy the way a damaged or
hand-edited file would hold it. The untouched copy resumes (exit 0), so each refusal is the
edit's doing; a refusal is one line naming the file, the key and the expected form, exit 1,
and leaves the tree byte for byte as it was.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from auvtune.runs import execute as runner

TINY = ["--population", "8", "--generations", "4", "--horizon", "20", "--no-plots"]


def _snapshot(root: Path) -> dict[str, bytes | str]:
    return {str(p.relative_to(root)): p.read_bytes() if p.is_file() else "folder"
            for p in sorted(root.rglob("*"))}


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory) -> Path:
    """A run folder holding the checkpoint of generation 2 (of 4) as the runner wrote it."""
    from auvtune.cli.main import main

    real = runner.tune

    def tune(*args, on_generation=None, **kwargs):
        def hook(entry):
            if entry["generation"] == 3:
                raise KeyboardInterrupt

        return real(*args, on_generation=hook, **kwargs)

    folder = tmp_path_factory.mktemp("checkpoint") / "run"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(runner, "tune", tune)
        with pytest.raises(SystemExit) as info:
            main(["pitch", *TINY, "--seed", "3", "--out", str(folder)])
    assert info.value.code == 130
    saved = json.loads((folder / "checkpoint.json").read_text())
    assert saved["ga"]["generation"] == 2 and len(saved["ga"]["log"]) == 3
    return folder


def _copy(interrupted: Path, tmp_path: Path, edit) -> Path:
    folder = tmp_path / "run"
    shutil.copytree(interrupted, folder)
    saved = json.loads((folder / "checkpoint.json").read_text())
    edit(saved)
    (folder / "checkpoint.json").write_text(json.dumps(saved))
    return folder


def _set_gene(saved):
    saved["ga"]["population"][3][1] = 1.25


def _set_violation(saved):
    saved["ga"]["hall_of_fame"][0][3] = -0.5


def _set_plots(saved):
    saved["plots"] = "yes"


def _drop_inputs(saved):
    del saved["inputs"]


def _short_hash(saved):
    saved["inputs"]["vehicle_sha256"] = "abc"


def _rewind(saved):
    saved["ga"]["generation"] = 0  # its log still holds generations 0, 1 and 2


def _miscount(saved):
    saved["ga"]["evaluations"] += 1


def _other_kind(saved):
    saved["kind"] = "simulate"


def _unknown_key(saved):
    saved["note"] = "edited"


ROW_FORM = ("a row is three genes in [0, 1], a violation >= 0, then the cost (or two or three "
            "objectives)")
CASES = [
    (_set_gene, f"key 'ga.population.3': gene 1 is 1.25, outside [0, 1]: {ROW_FORM}"),
    (_set_violation, f"key 'ga.hall_of_fame.0': violation -0.5 is negative: {ROW_FORM}"),
    (_set_plots, "key 'plots': got 'yes', expected true or false (whether the run writes "
                 "plots)"),
    (_drop_inputs, "key 'inputs': missing, expected {\"vehicle_sha256\": ..., "
                   "\"settings_sha256\": ...}, the SHA-256 hex digests of the vehicle file and "
                   "of the settings"),
    (_short_hash, "key 'inputs.vehicle_sha256': String should match pattern '^[0-9a-f]{64}$'"),
    (_rewind, "key 'ga': Value error, log holds generations 0 to 2, expected 0 (one row per "
              "generation up to generation 0)"),
    (_miscount, "key 'ga': Value error, evaluations is {count}, expected {logged}, the sum of "
                "the log's evaluations"),
    (_other_kind, "key 'kind': got 'simulate', expected \"tuning\" (only tuning runs keep one)"),
    (_unknown_key, "key 'note': unknown key"),
]


def test_the_untouched_checkpoint_resumes(run_cli, interrupted, tmp_path):
    folder = _copy(interrupted, tmp_path, lambda saved: None)
    code, _, err = run_cli("pitch", "--resume", str(folder))
    assert code == 0, err
    assert not (folder / "checkpoint.json").exists() and (folder / "run.json").is_file()


@pytest.mark.parametrize("edit, message", CASES, ids=[case[0].__name__ for case in CASES])
def test_a_corrupted_checkpoint_is_refused(run_cli, interrupted, tmp_path, edit, message):
    folder = _copy(interrupted, tmp_path, edit)
    saved = json.loads((folder / "checkpoint.json").read_text())
    if edit is _miscount:
        message = message.format(count=saved["ga"]["evaluations"],
                                 logged=sum(row["evaluations"] for row in saved["ga"]["log"]))
    before = _snapshot(tmp_path)
    code, out, err = run_cli("pitch", "--resume", str(folder))
    assert (code, err) == (1, f"error: checkpoint {folder / 'checkpoint.json'}: {message}\n")
    assert "Traceback" not in out
    assert _snapshot(tmp_path) == before, "a refused resume wrote or deleted files"
