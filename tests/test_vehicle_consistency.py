"""Impossible hulls are refused on loading: a wall at least as thick as the radius (no hull
is left inside it) and a diameter at least the length (the Gertler hull is a slender body
of revolution). A wall beyond the thin-wall range (t/r > 0.1) is accepted, but the stress
report says that its hoop formula is then an approximation."""

from __future__ import annotations

from pathlib import Path

import pytest

from auvtune.analysis.stress import THIN_WALL_RATIO, assess_stress
from auvtune.errors import ConfigError
from auvtune.model.vehicle import load_vehicle


def _edited(tmp_path: Path, vehicle_text: str, key: str, old: str, new: str) -> Path:
    line = f"{key} = {{ value = {old},"
    assert line in vehicle_text  # the shipped file spells it so
    path = tmp_path / "boat.toml"
    path.write_text(vehicle_text.replace(line, f"{key} = {{ value = {new},"), encoding="utf-8")
    return path


# the shipped hull: length 1.2 m, diameter 0.30 m (radius 0.15 m), wall 3 mm
WALL = ("must be < hull.diameter / 2 = 0.15 m (the wall lies inside the hull; the stress "
        "formulas need it much thinner, docs/model.md), got {value}")
SLENDER = ("must be < hull.length = 1.2 m (the Gertler hull is a slender body of "
           "revolution), got {value}")
CASES = [("wall_thickness", "0.003", "1.0", WALL.format(value=1)),
         ("wall_thickness", "0.003", "0.15", WALL.format(value=0.15)),  # strictly inside
         ("diameter", "0.30", "5.0", SLENDER.format(value=5)),
         ("diameter", "0.30", "1.2", SLENDER.format(value=1.2))]


@pytest.mark.parametrize("key, old, new, message", CASES)
def test_an_impossible_hull_file_is_refused(tmp_path, vehicle_text, key, old, new, message):
    path = _edited(tmp_path, vehicle_text, key, old, new)
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    assert str(info.value) == f"vehicle file {path}: key 'hull.{key}': {message}"


@pytest.mark.parametrize("key, value, message", [
    ("hull.wall_thickness", 0.2, WALL.format(value=0.2)),
    ("hull.diameter", 2.0, SLENDER.format(value=2)),
    ("hull.length", 0.25, SLENDER.replace("1.2", "0.25").format(value=0.3))])
def test_an_impossible_hull_override_is_refused(vehicle, key, value, message):
    with pytest.raises(ConfigError) as info:
        vehicle.with_overrides({key: value})
    name = "hull.diameter" if key == "hull.length" else key
    assert str(info.value) == f"override {name}: {message}"


def test_stress_refuses_an_impossible_hull(run_cli, tmp_path, vehicle_text):
    path = _edited(tmp_path, vehicle_text, "wall_thickness", "0.003", "1.0")
    code, out, err = run_cli("stress", "--vehicle", str(path))
    assert (code, out) == (1, "")
    assert err == f"error: vehicle file {path}: key 'hull.wall_thickness': {WALL.format(value=1)}\n"


def test_a_thick_wall_is_reported_beyond_the_thin_wall_formula(vehicle):
    method = "thin-cylinder hoop stress p D / (2 t) against the allowable"
    shipped = assess_stress(vehicle).modes["hull_hoop_yield"]
    assert shipped.method == method  # t/r = 0.003 / 0.15 = 0.02
    thick = assess_stress(vehicle.with_overrides({"hull.wall_thickness": 0.03}))
    assert THIN_WALL_RATIO == 0.1
    assert thick.modes["hull_hoop_yield"].method == (
        method + "; t/r = 0.2 > 0.1: beyond the thin-wall formula, which then underestimates "
        "the stress")  # 0.03 / 0.15
