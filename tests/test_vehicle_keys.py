"""Vehicle keys the model checks against its assumptions, keys it no longer reads, and the
shipped vehicle as package data (docs/model.md, "Vehicle keys")."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import auvtune
from auvtune.errors import ConfigError
from auvtune.model.nonlinear import STATES, derivatives, nonlinear_model
from auvtune.model.vehicle import default_vehicle_path, load_vehicle

# (the shipped line's start, its replacement, what the one-line message must say)
BAD_KEYS = [
    ("x_gb = { value = 0.0,", "x_gb = { value = 0.05,",
     "key 'hull.x_gb': must be 0 m, got 0.05: the model is linearised about level trim"),
    ("y_g = { value = 0.0,", "y_g = { value = 0.01,",
     "key 'hull.y_g': must be 0 m, got 0.01: the linear surge-roll, sway-yaw and heave-pitch "
     "subsystems (Eq. 53) are decoupled only with the centre of gravity on the body x axis"),
    ("z_g = { value = 0.0,", "z_g = { value = -0.02,",
     "key 'hull.z_g': must be 0 m, got -0.02: the linear surge-roll"),
    ("[hull]\n", '[hull]\nbare_hull_drag = { value = 26.14, unit = "N", source = "paper" }\n',
     "key 'hull.bare_hull_drag' is no longer read: hull.X_u carries the bare-hull drag"),
    ("[caudal_fin]\n", '[caudal_fin]\narea = { value = 0.0757, unit = "m^2", source = "x" }\n',
     "key 'caudal_fin.area' is no longer read: the fin's planform is chord x span"),
]


def _bad_file(tmp_path, vehicle_text, old, new) -> Path:
    assert old in vehicle_text
    path = tmp_path / "bad.toml"
    path.write_text(vehicle_text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize("old, new, message", BAD_KEYS)
def test_load_vehicle_refuses_what_the_model_does_not_assume(tmp_path, vehicle_text, old, new,
                                                             message):
    path = _bad_file(tmp_path, vehicle_text, old, new)
    with pytest.raises(ConfigError) as info:
        load_vehicle(path)
    text = str(info.value)
    assert text.startswith(f"vehicle file {path}: {message}")
    assert "\n" not in text and "docs/model.md, Vehicle keys" in text


@pytest.mark.parametrize("old, new, message", BAD_KEYS[::2])
def test_the_cli_prints_one_line_and_exits_1(run_cli, tmp_path, vehicle_text, old, new,
                                             message):
    path = _bad_file(tmp_path, vehicle_text, old, new)
    code, out, err = run_cli("analyze", "--vehicle", str(path))
    assert code == 1
    lines = (out + err).strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in out + err


def test_overrides_are_checked_alike(vehicle):
    with pytest.raises(ConfigError, match=re.escape("override hull.x_gb: must be 0 m, got 0.05")):
        vehicle.with_overrides({"hull.x_gb": 0.05})


def test_x_gb_is_a_pitch_moment_at_level_trim(vehicle):
    """Why x_gb must be 0: with the centre of buoyancy x_gb behind the centre of gravity,
    the vehicle at rest and level feels the pitch moment -x_gb W (weight W at r_g, buoyancy
    W at r_g - [x_gb, 0, z_gb]; Fossen 2011, Ch. 4): theta = 0 is no trim to linearise about."""
    x_gb = 0.05
    shifted = dataclasses.replace(vehicle, hull=dataclasses.replace(vehicle.hull, x_gb=x_gb))
    at_rest = np.zeros(len(STATES))

    def generalised_force(v):
        model = nonlinear_model(v)
        return (model.rigid_mass + model.added_mass) @ derivatives(model, at_rest, np.zeros(6))[:6]

    extra = generalised_force(shifted) - generalised_force(vehicle)
    np.testing.assert_allclose(extra, [0, 0, 0, 0, -x_gb * vehicle.weight, 0], atol=1e-9)


def test_the_default_vehicle_is_package_data():
    path = default_vehicle_path()
    package = Path(auvtune.__file__).resolve().parent
    assert path.resolve() == package / "vehicles" / "baauv.toml"
    assert path.is_file() and not path.is_symlink() and not path.parent.is_symlink()
