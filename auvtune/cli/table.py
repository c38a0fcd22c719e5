"""The result table of a tuning run: the key columns by default (they fit 100 columns of
terminal, 80 with the headers wrapped), every column with ``--wide``; units in the headers.

Rich sizes the columns: numbers never wrap and keep their width (``no_wrap``,
``min_width``), and only the headers and the verdict fold when the terminal is narrow.
"""

from __future__ import annotations

import math

from rich import box
from rich.console import Console
from rich.measure import Measurement
from rich.table import Table
from rich.text import Text

__all__ = ["print_table", "result_table"]

# (key of gains.csv, header, format); KEY are printed by default, WIDE only with --wide
_KEY = [("source", "source", "s"), ("kp", "Kp", ".5g"), ("ki", "Ki", ".5g"),
        ("kd", "Kd", ".5g"), ("cost", "cost", ".4g"), ("ms", "Ms", ".3g"),
        ("stable_feasible", "stable/\nfeasible", "s")]
_WIDE = [("itae", "ITAE", ".4g"), ("overshoot_pct", "overshoot [%]", ".3g"),
         ("rise_time_s", "rise [s]", ".3g"), ("settling_time_s", "settling [s]", ".3g"),
         ("steady_state_error", "ss error", ".2g"), ("peak_control", "peak u", ".3g"),
         ("saturation_time_s", "sat [s]", ".3g"), ("control_tv", "TV(u)", ".3g"),
         ("control_rms", "RMS(u)", ".3g"), ("recovery_time_s", "recovery [s]", ".3g"),
         ("gain_margin_db", "GM [dB]", ".3g"), ("phase_margin_deg", "PM [deg]", ".3g")]
_VERDICT = ("verdict", "verdict", "s")  # filled by a verdict column of gains.csv, if any


def _cell(row: dict, key: str, fmt: str) -> str:
    if key == "stable_feasible":
        return "/".join("yes" if row[k] else "no" for k in ("closed_loop_stable", "feasible"))
    value = row.get(key)
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    return format(value, fmt)


def result_table(gains, *, loop, scenarios: list[str], cost: str, combine: str,
                 wide: bool = False) -> Table:
    """The table of a run's gains.csv rows.

    Parameters
    ----------
    gains : pandas.DataFrame
        gains.csv's rows.
    loop : auvtune.loop.plants.LoopPlant
        The tuned loop (its name and signal units).
    scenarios : list of str
        The scenarios' names, for the title.
    cost, combine : str
        The run's cost (itae, ...) and how scenarios combine (mean, max).
    wide : bool
        Every column instead of the key ones.
    """
    from auvtune import units
    from auvtune.tuning.columns import quantity_units

    unit = {name: units.text(value) for name, value in quantity_units(loop, cost).items()}
    itae = units.text(quantity_units(loop, "itae")["itae"])
    headers = {"kp": f"Kp\n[{unit['kp']}]", "ki": f"Ki\n[{unit['ki']}]",
               "kd": f"Kd\n[{unit['kd']}]", "cost": f"{cost.upper()}\n{combine}\n[{unit['cost']}]",
               "itae": f"ITAE\n[{itae}]", "steady_state_error": f"ss error\n[{unit['output']}]",
               "peak_control": f"peak u\n[{unit['control']}]",
               "control_tv": f"TV(u)\n[{unit['control']}]",
               "control_rms": f"RMS(u)\n[{unit['control']}]"}
    columns = [*_KEY, *(_WIDE if wide else []), _VERDICT]
    table = Table(title=f"{loop.name} loop, scenarios: {', '.join(scenarios)}",
                  caption="stable, Ms: the linear sampled loop (zero-order-hold plant, sampled "
                          "PID, no saturation)" + ("" if wide else "; --wide: every column"),
                  box=box.SIMPLE_HEAD, pad_edge=False, collapse_padding=True)
    rows = [[_cell(row, key, fmt) for key, _, fmt in columns]
            for row in gains.to_dict("records")]
    for index, (key, title, _) in enumerate(columns):
        # a column is never narrower than its cells (numbers stay whole); the headers wrap
        widest = max((len(row[index]) for row in rows), default=1)
        table.add_column(Text(headers.get(key, title)), min_width=widest, overflow="fold",
                         justify="left" if key in ("source", "verdict") else "right")
    for row in rows:
        table.add_row(*(Text(cell) for cell in row))  # text, not markup: "[rad s]" is a unit
    return table


def print_table(console: Console, table: Table, *, wide: bool = False) -> None:
    """Print ``table`` at the console's width, or (``wide``) at its own, however wide (a
    terminal then folds its lines; a file or a pipe keeps them)."""
    if not wide:
        console.print(table)
        return
    natural = Measurement.get(console, console.options.update(max_width=10_000), table)
    width = console.width
    console.width = max(width, natural.maximum)  # print(width=...) would clamp to it
    try:
        console.print(table, crop=False)
    finally:
        console.width = width
