"""The documentation's numbers come from fresh runs (docs/generate.py).

The slow test regenerates every table of README.md and docs/ and docs/reproduce/'s report
and compares them numerically with what is committed; the others check the comparison and
the markers themselves, without runs.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
_SPEC = importlib.util.spec_from_file_location("generate", ROOT / "docs" / "generate.py")
generate = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(generate)


@pytest.mark.parametrize(("old", "new"), [
    ("ITAE 46.5 s", "ITAE 46.6 s"),          # one unit of the last printed digit
    ("Kp 1470, Ki 2.02e+03", "Kp 1471, Ki 2.03e+03"),
    ("miss 1.7e-08 1/s", "miss 6e-08 1/s"),  # residues below 1e-6
    ("| ga | 2.00 |", "| ga | 2.00 |"),
])
def test_numbers_agree_within_their_last_printed_digit(old, new):
    assert generate.differences(old, new) == []


@pytest.mark.parametrize(("old", "new"), [
    ("ITAE 46.5 s", "ITAE 46.7 s"),                       # two units
    ("Kp 585, Ki 171: ITAE 27.74", "Kp 1.47e+03, Ki 2.02e+03: ITAE 5.761"),  # the report of an old release
    ("12 match, 12 mismatch", "13 match, 11 mismatch"),  # counts are exact
    ("placement: stable", "placement: not stable"),      # words are exact
    ("| 1/1 |", "| 0/1 |"),
])
def test_a_changed_number_or_word_is_a_difference(old, new):
    assert generate.differences(old, new)


def test_every_marker_names_a_table_and_every_table_is_used():
    used = [match["name"] for path in generate.markdown_files(ROOT)
            for match in generate._BLOCK.finditer(path.read_text(encoding="utf-8"))]
    assert set(used) == set(generate.TABLES)
    assert len(used) == len(set(used))  # one place per table
    # README's main table is among them
    assert "<!-- generated: results-velocity" in (ROOT / "README.md").read_text("utf-8")


def test_check_fails_on_a_stale_table_and_passes_on_a_current_one(tmp_path, monkeypatch,
                                                                   capsys):
    # a stand-in table, so that no run is needed: the check compares what the table
    # function returns with what the file holds
    monkeypatch.setattr(generate, "TABLES", {"demo": lambda runs: "| a | 1.25 |"})
    page = tmp_path / "README.md"
    block = "<!-- generated: demo (docs/generate.py) -->\n{}\n<!-- end generated: demo -->\n"
    page.write_text("Intro.\n\n" + block.format("| a | 1.21 |"), encoding="utf-8")
    argv = ["--root", str(tmp_path), "--only", "demo"]
    assert generate.main(["--check", *argv]) == 1
    assert "1.21 -> 1.25" in capsys.readouterr().out
    assert "1.21" in page.read_text(encoding="utf-8")  # --check writes nothing
    assert generate.main(argv) == 0  # rewrites in place and says what changed
    assert "README.md: rewritten" in capsys.readouterr().out
    assert page.read_text(encoding="utf-8") == "Intro.\n\n" + block.format("| a | 1.25 |")
    assert generate.main(["--check", *argv]) == 0


@pytest.mark.slow
def test_committed_tables_and_report_agree_with_fresh_runs():
    done = subprocess.run([sys.executable, str(ROOT / "docs" / "generate.py"), "--check"],
                          capture_output=True, text=True, cwd=ROOT, timeout=1800)
    assert done.returncode == 0, (
        "the documentation is stale: run 'python docs/generate.py' and commit\n"
        + done.stdout[-4000:] + done.stderr[-2000:])
