"""The command line as a user meets it: help, reports, files, one-line errors."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from auvtune.cli.main import app

COMMANDS = [c.name or c.callback.__name__ for c in app.registered_commands]


def test_commands_registered():
    assert {"analyze", "model", "stress"} <= set(COMMANDS)


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(run_cli, command):
    code, out, _ = run_cli(command, "--help")
    assert code == 0
    assert "Usage:" in out and "--help" in out


def test_every_option_explains_itself():
    import typer

    group = typer.main.get_command(app)
    for name, command in group.commands.items():
        assert command.help, name
        for param in command.params:
            assert getattr(param, "help", None), f"{name} {param.name} has no help"


def test_analyze_json(run_cli):
    code, out, _ = run_cli("analyze", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["systems"]["caudal"]["controllability_rank"] == 7
    assert data["theodorsen"]["max_abs_error"] < 0.025


def test_analyze_poles_option(run_cli):
    code, out, _ = run_cli("analyze", "--json", "--poles", "-9,-8,-7,-6,-5,-4+1j,-4-1j")
    assert code == 0
    placed = json.loads(out)["systems"]["caudal"]["pole_placement"]["closed_loop_poles"]
    assert sorted(round(re, 6) for re, _ in placed) == [-9, -8, -7, -6, -5, -4, -4]


@pytest.mark.slow  # drawing the coupled system's Bode plots takes most of 10 s
def test_analyze_plots(run_cli, tmp_path):
    code, _, _ = run_cli("analyze", "--plots", str(tmp_path / "plots"))
    assert code == 0
    for name in ("caudal_bode.png", "coupled_bode.png"):
        assert (tmp_path / "plots" / name).read_bytes()[:4] == b"\x89PNG"


def test_model_export(run_cli, tmp_path):
    out = tmp_path / "matrices"
    code, _, _ = run_cli("model", "--out", str(out))
    assert code == 0
    a = pd.read_csv(out / "caudal_A.csv", index_col=0)
    assert list(a.index) == ["Z", "alpha", "Z_dot", "alpha_dot", "phi_1", "phi_2", "phi_3"]
    assert list(a.columns) == list(a.index)
    # what the written matrix means, not that it reads back: the kinematic rows, and the
    # Theodorsen lag states in companion form of s^3 + b2 r s^2 + b1 r^2 s + b0 r^3 with
    # r = U / a = 2.57 / 0.08 = 32.125 1/s (Eqs. 29-30; b_i of the shipped vehicle file):
    # b2 r = 1.133 * 32.125 = 36.3976, b1 r^2 = 0.285192 * 1032.0156 = 294.3226,
    # b0 r^3 = 0.015034 * 33153.502 = 498.4297
    assert a.loc["Z", "Z_dot"] == 1.0 and a.loc["alpha", "alpha_dot"] == 1.0
    assert a.loc["phi_1", "phi_2"] == 1.0 and a.loc["phi_2", "phi_3"] == 1.0
    lag = a.loc["phi_3", ["phi_1", "phi_2", "phi_3"]].to_numpy()
    assert lag == pytest.approx([-498.4297, -294.3226, -36.3976], rel=1e-6)
    b = pd.read_csv(out / "coupled_B.csv", index_col=0)
    assert b.shape == (15, 9) and "u_c" in b.columns
    # never silently overwritten
    code, _, err = run_cli("model", "--out", str(out))
    assert code == 1
    assert err.strip() == f"error: {out} already exists: choose another --out or pass --force"
    assert run_cli("model", "--out", str(out), "--force")[0] == 0


def test_stress_report(run_cli):
    code, out, _ = run_cli("stress", "--json", "--depth", "40")
    assert code == 0
    data = json.loads(out)
    assert data["static_pressure_pa"] == pytest.approx(392400.0)
    assert data["paper_stress_mpa"]["total"] == 52.08


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["stress", "--depth", "-5"], 2, "error: --depth must be >= 0 m, got -5"),
        (["stress", "--material", "wood"], 2,
         "error: --material 'wood': expected one of aluminium, titanium"),
        (["stress", "--depth", "abc"], 2, "error: Invalid value for '--depth'"),
        (["analyze", "--vehicle", "missing.toml"], 1, "error: vehicle file missing.toml: not found"),
        (["analyze", "--poles", "a,b"], 2,
         "error: --poles 'a,b': expected comma-separated numbers such as -40,-20+20j,-20-20j"),
        (["analyze", "--poles", "-1,-2"], 1, "error: pole placement needs 7 poles, got 2"),
        (["analyze", "--bogus"], 2, "error: No such option: --bogus"),
    ],
)
def test_bad_arguments(run_cli, args, code, message):
    got, out, err = run_cli(*args)
    assert got == code
    assert err.startswith(message)
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err + out


def test_atomic_write_leaves_nothing_on_failure(tmp_path, monkeypatch):
    import os

    from auvtune.runs.folders import run_folder, write_text

    target = tmp_path / "out.csv"
    write_text(target, "old\n")

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        write_text(target, "new\n")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]
    monkeypatch.undo()
    with pytest.raises(RuntimeError), run_folder(tmp_path / "run") as staging:
        write_text(staging / "half.csv", "a\n")
        raise RuntimeError("interrupted")
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]
