"""Units in the CSV files' column names (auvtune.units, auvtune.tuning.columns).

The expected units are worked out by hand from the definitions: a PID's Kp maps the output's
unit to the command's, Ki per second of it, Kd times a second; the integral costs of an
error e(t) in the output's unit are ITAE = int t|e| dt, IAE = int |e| dt, ISE = int e^2 dt and
ITSE = int t e^2 dt.
"""

import pandas as pd
import pytest

from auvtune import units
from auvtune.files import read_gains
from auvtune.loop.plants import build_loop
from auvtune.tuning.columns import file_columns, log_columns, quantity_units

# loop: (output, command, Kp, Ki, Kd, ITAE, IAE, ISE, ITSE), written out by hand
BY_HAND = {
    "velocity": ("m/s", "N", "N s/m", "N/m", "N s²/m", "m s", "m", "m²/s", "m²"),
    "roll": ("rad", "N m", "N m/rad", "N m/(rad s)", "N m s/rad", "rad s²", "rad s", "rad² s",
             "rad² s²"),
    "pitch": ("rad", "N m", "N m/rad", "N m/(rad s)", "N m s/rad", "rad s²", "rad s",
              "rad² s", "rad² s²"),
}


@pytest.mark.parametrize("loop", sorted(BY_HAND))
def test_every_quantity_has_its_unit(vehicle, loop):
    plant = build_loop(vehicle, loop)
    shown = {name: units.text(unit) for name, unit in quantity_units(plant).items()}
    output, command, *rest = BY_HAND[loop]
    assert (shown["output"], shown["control"]) == (output, command)
    names = ("kp", "ki", "kd", "itae", "iae", "ise", "itse")
    assert tuple(shown[name] for name in names) == tuple(rest)
    assert shown["cost"] == shown["itae"]  # the default cost
    assert units.text(quantity_units(plant, "ise")["cost"]) == shown["ise"]
    assert set(quantity_units(plant)) == set(units.QUANTITIES)  # the readers strip these


def test_suffixes_are_unambiguous_and_read_back(vehicle):
    names = file_columns(build_loop(vehicle, "velocity"))
    assert names["output"] == "output_m_per_s" and names["kp"] == "kp_N_s_per_m"
    assert names["kd"] == "kd_N_s2_per_m" and names["itae"] == "itae_m_s"  # m s, not m/s
    roll = file_columns(build_loop(vehicle, "roll"))
    assert roll["control"] == "control_N_m" and roll["ki"] == "ki_N_m_per_rad_s"
    for table in (names, roll):  # every suffixed name maps back to its plain name
        assert units.plain_columns(table.values()) == {v: k for k, v in table.items() if v != k}
    # names that merely start like a quantity stay as they are
    assert units.plain_columns(["cost_name", "control_tv_extra", "kp", "seed"]) == {}
    assert log_columns(build_loop(vehicle, "roll"), "itae")["best"] == "best_rad_s2"


def test_a_gains_file_reads_back_with_or_without_units(vehicle, tmp_path):
    row = {"loop": "velocity", "source": "ga", "cost_name": "itae"}
    values = {"kp": 1.0, "ki": 2.0, "kd": 3.0, "cost": 4.0, "itae": 4.0}
    names = file_columns(build_loop(vehicle, "velocity"))
    for label, renamed in (("units", names), ("plain", {})):
        path = tmp_path / f"{label}.csv"
        frame = pd.DataFrame([{**row, **values}]).rename(columns=renamed)
        frame.to_csv(path, index=False)
        read = read_gains(path, "velocity")
        assert {k: read[k].iloc[0] for k in values} == values
