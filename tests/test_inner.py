"""The caudal fin's inner loop under each reading: placement, LQR, none (Sec. 6.1 literally)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auvtune.errors import ConfigError, ModelError
from auvtune.loop.plants import PAPER_GAINS, build_loop, closed_loop_poles
from auvtune.model import caudal_fin, inner_feedback
from auvtune.model.vehicle import load_vehicle
from auvtune.settings import RunSettings, ScenarioSettings
from auvtune.sim.metrics import recovery_time
from auvtune.tuning.tune import tune


def test_literal_reading_recovers_eq61_within_80_s_of_every_current_step(vehicle):
    """Paper Sec. 7.2: with Eq. 61 the speed is back at steady state about 70 s after each
    0.1-4 m/s current step. Read literally (the PID drives F_a, no inner state feedback),
    auvtune's model does so within 80 s (2 % band around the 2.57 m/s cruise speed)."""
    settings = RunSettings(loop="velocity", inner="none", idealised=True,
                           scenario=ScenarioSettings(current="0.1-4", current_levels=5))
    run = tune(vehicle, settings, user_gains=[PAPER_GAINS[("velocity", True)]], optimise=False)
    frame = run.response[run.response["source"] == "user"]
    recoveries = [recovery_time(group["time_s"].to_numpy(), group["output"].to_numpy(), 2.57,
                                150.0) for _, group in frame.groupby("scenario", sort=False)]
    assert len(recoveries) == 5
    assert all(0.0 <= t <= 80.0 for t in recoveries), recoveries
    assert recoveries[-1] > 30.0  # the 4 m/s step does disturb the speed


def test_eq60_and_eq61_imply_different_inner_loops(vehicle):
    """Under the literal reading Eq. 60's linear loop is unstable and Eq. 61's is stable;
    with the pole placement inside, both are stable."""
    for inner, eq60_stable in (("none", False), ("placement", True)):
        loop = build_loop(vehicle, "velocity", inner=inner)
        eq60 = closed_loop_poles(loop, PAPER_GAINS[("velocity", False)], 20.0)
        eq61 = closed_loop_poles(loop, PAPER_GAINS[("velocity", True)], 20.0)
        assert bool(np.all(eq60.real < 0)) is eq60_stable
        assert np.all(eq61.real < 0)


def _worst_pole_with_pivot(vehicle, feedback, factor):
    perturbed = vehicle.with_overrides(
        {"caudal_fin.pivot_offset": vehicle.caudal_fin.pivot_offset * factor})
    plant = caudal_fin(perturbed)
    return float(np.max(np.linalg.eigvals(plant.A - plant.B @ feedback.gain).real))


@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_lqr_tolerates_ten_percent_on_the_pivot_offset(vehicle, factor):
    """The nominal LQR gain keeps the fin stable with b off by 10 %; the pole placement's
    does not (docs/model.md, inner-loop fragility)."""
    assert _worst_pole_with_pivot(vehicle, inner_feedback(vehicle, "lqr"), factor) < -1.0
    assert _worst_pole_with_pivot(vehicle, inner_feedback(vehicle, "placement"), factor) > 0.0


def test_lqr_is_the_riccati_optimum(vehicle):
    """K = R^-1 B^T P with P from scipy's CARE for Bryson's weights (built here)."""
    import scipy.linalg

    plant = caudal_fin(vehicle)
    fin = vehicle.caudal_fin
    q = plant.C.T @ np.diag([1 / fin.thrust_gain**2, 1 / fin.roll_moment_gain**2]) @ plant.C
    q += 1e-6 * np.eye(7)
    r = np.diag([1 / fin.max_force**2, 1 / fin.max_torque**2])
    p = scipy.linalg.solve_continuous_are(plant.A, plant.B, q, r)
    expected = np.linalg.solve(r, plant.B.T @ p)
    assert inner_feedback(vehicle, "lqr").gain == pytest.approx(expected, rel=1e-6, abs=1e-6)


def test_none_passes_the_command_through(vehicle):
    feedback = inner_feedback(vehicle, "none")
    assert not feedback.gain.any() and np.array_equal(feedback.reference_gain, np.eye(2))
    with pytest.raises(ModelError, match="unknown inner loop"):
        inner_feedback(vehicle, "pid")


def test_vehicle_file_inner_entry(tmp_path, vehicle_text):
    assert load_vehicle().caudal_fin.inner == "placement"
    path = tmp_path / "v.toml"
    path.write_text(vehicle_text.replace('inner = { value = "placement"', 'inner = { value = "lqr"'))
    assert load_vehicle(path).caudal_fin.inner == "lqr"
    path.write_text(vehicle_text.replace('inner = { value = "placement"', 'inner = { value = "pd"'))
    with pytest.raises(ConfigError, match="caudal_fin.inner.*placement, lqr, none"):
        load_vehicle(path)
    omitted = "\n".join(line for line in vehicle_text.splitlines()
                        if not line.startswith("inner = "))
    path.write_text(omitted)
    assert load_vehicle(path).caudal_fin.inner == "placement"


def test_cli_inner_option(run_cli, tmp_path):
    code, out, _ = run_cli("analyze", "--inner", "lqr", "--json")
    assert code == 0
    assert json.loads(out)["systems"]["caudal"]["pole_placement"]["method"] == "lqr"
    code, _, err = run_cli("simulate", "velocity", "--gains", "1,1,1", "--inner", "pid",
                           "--out", str(tmp_path / "x"))
    assert code == 2 and "--inner 'pid'" in err and not (tmp_path / "x").exists()
