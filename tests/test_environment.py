"""The environment is input too: a bad NUMBA_NUM_THREADS is refused in one line.

numba reads the variable once, when it is first imported, so these run the command in a
fresh process (in this one numba is loaded already).
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

RUN = ["velocity", "--generations", "2", "--population", "8", "--no-plots"]


@pytest.mark.parametrize("value", ["0", "-3", "abc"])
def test_a_bad_numba_thread_count_is_one_line_and_writes_nothing(tmp_path, value):
    env = {**os.environ, "NUMBA_NUM_THREADS": value}
    done = subprocess.run([sys.executable, "-m", "auvtune", *RUN, "--out", "o1"], cwd=tmp_path,
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1
    assert done.stderr == (f"error: environment variable NUMBA_NUM_THREADS={value!r}: "
                           "expected a positive integer (the threads numba may use), or "
                           "leave it unset\n")
    assert list(tmp_path.iterdir()) == []


def test_a_positive_numba_thread_count_is_accepted(run_cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("NUMBA_NUM_THREADS", " 1")  # numba reads it with int(): spaces allowed
    code, _, err = run_cli("simulate", "velocity", "--gains", "1,2,3", "--no-plots",
                           "--out", "o1")
    assert code == 0, err


def test_out_of_memory_is_one_line(run_cli, monkeypatch, tmp_path):
    """A MemoryError anywhere in a command: one line, exit 1, no folder."""
    import auvtune.runs.execute as execute

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(execute, "execute_run", exhausted)
    code, _, err = run_cli("pitch", "--generations", "2", "--population", "8", "--no-plots",
                           "--out", str(tmp_path / "run"))
    assert code == 1 and err.startswith("error: out of memory") and err.count("\n") == 1
    assert not (tmp_path / "run").exists()
