"""The result table: at 80 and 100 columns of terminal every key number is printed whole
(rich sizes the columns; no cell is cut to '…'), with the units in the headers."""

from __future__ import annotations

import io
from pathlib import Path

import pandas as pd
import pytest
from rich.console import Console

from auvtune.cli.table import print_table, result_table
from auvtune.loop.plants import build_loop
from auvtune.tuning.columns import file_columns

GOLDEN = Path(__file__).parent / "golden"  # real gains.csv rows of the golden runs


def _render(loop: str, vehicle, width: int, wide: bool = False) -> tuple[str, pd.Series]:
    plant = build_loop(vehicle, loop)
    in_memory = {name: plain for plain, name in file_columns(plant).items()}
    gains = pd.read_csv(GOLDEN / loop / "gains.csv").rename(columns=in_memory)
    table = result_table(gains, loop=plant, scenarios=["step"],
                         cost="itae", combine="mean", wide=wide)
    console = Console(width=width, file=io.StringIO())
    print_table(console, table, wide=wide)
    return console.file.getvalue(), gains.set_index("source").loc["ga"]


@pytest.mark.parametrize("width", [80, 100])
@pytest.mark.parametrize("loop", ["velocity", "roll", "pitch"])
def test_key_columns_print_whole_at_80_and_100_columns(vehicle, loop, width):
    text, ga = _render(loop, vehicle, width)
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= width
    assert "…" not in text
    ga_line = next(line for line in lines if line.lstrip().startswith("ga "))
    for key in ("kp", "ki", "kd"):
        assert f" {ga[key]:.5g} " in f"{ga_line} "
    assert f" {ga['cost']:.4g} " in ga_line
    assert "Ms" in text and "stable/" in text and "verdict" in text
    kp_unit = "N s/m" if loop == "velocity" else "N m/rad"  # command per output
    assert kp_unit in text  # the units are in the headers


def test_wide_prints_every_column_at_its_own_width(vehicle):
    text, ga = _render("velocity", vehicle, 100, wide=True)
    for header in ("overshoot [%]", "settling [s]", "GM [dB]", "PM [deg]", "recovery [s]"):
        assert header in text
    assert "…" not in text
    assert f"{ga['gain_margin_db']:.3g}" in text
