"""Fast answers: ``--help``, ``--version`` and a bad command-line value are answered before
numpy, scipy, numba, pandas or matplotlib are loaded (their import is most of a second of
CPU), in a fresh process as a user starts it; usage errors exit 2 with a suggestion."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from auvtune import __version__

HEAVY = ("numpy", "scipy", "numba", "pandas", "matplotlib", "control", "deap")


def _auvtune(*args: str) -> tuple[int, str, set[str]]:
    """Exit code, standard error without the import lines, and the top-level packages the
    process imported (``-X importtime`` reports every import on standard error)."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-m", "auvtune", *args],
                          capture_output=True, text=True, timeout=120)
    imported, other = set(), []
    for line in done.stderr.splitlines():
        found = re.match(r"import time:\s+\d+ \|\s+\d+ \|\s*([\w.]+)$", line)
        if found:
            imported.add(found.group(1).split(".")[0])
        elif not line.startswith("import time:"):
            other.append(line)
    return done.returncode, done.stdout + "\n".join(other), imported


@pytest.mark.parametrize("args, code, message", [
    (["velocity", "--current", "4-0.1"], 2, "error: --current '4-0.1': LOW must be below HIGH"),
    (["--version"], 0, f"auvtune {__version__}"),
    (["simulate", "veloctiy"], 2, "Did you mean 'velocity'?"),
    (["velocity", "--cost", "itea"], 2, "did you mean 'itae'?"),
    (["--help"], 0, "--version"),
    (["velocity", "--set", "scenario.horizn=1"], 2, "did you mean 'scenario.horizon'?"),
    (["roll", "--set", "scenario.tp=-1"], 2, "error: --set scenario.tp=-1: must be > 0 s"),
    (["joint", "velocity,rol"], 2, "did you mean 'roll'?"),
    (["stress", "--material", "titanum"], 2, "did you mean 'titanium'?"),
])
def test_answered_without_numpy(args, code, message):
    got, output, imported = _auvtune(*args)
    assert got == code, output
    assert message in output
    assert "Traceback" not in output
    assert "typer" in imported  # the import report is read (a check that can fail)
    assert not imported & set(HEAVY), sorted(imported & set(HEAVY))


def test_a_run_imports_numpy_as_seen_by_the_check(tmp_path):
    """The same check sees numpy in a process that gets past its settings (to the vehicle
    file, which the model loads)."""
    got, output, imported = _auvtune("simulate", "pitch", "--gains", "1,2,3", "--vehicle",
                                     str(tmp_path / "no.toml"))
    assert got == 1 and "vehicle file" in output
    assert "numpy" in imported


def test_misspelt_choices_get_a_suggestion(run_cli):
    code, _, err = run_cli("simulate", "rol")
    assert code == 2 and "Did you mean 'roll'?" in err
    code, _, err = run_cli("velocity", "--combine", "maxx")
    assert code == 2 and err.startswith("error: --combine 'maxx': expected one of mean, max; "
                                        "did you mean 'max'?")
    code, _, err = run_cli("velocity", "--cost", "zzz")  # nothing close: no suggestion
    assert code == 2 and "did you mean" not in err
