"""Integrating plants: the paper's literal hull (no roll restoring) and the SIMC baseline."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from auvtune.errors import ModelError
from auvtune.loop.baseline import imc_baseline, integrator_count
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import LoopPlant, build_loop
from auvtune.settings import RunSettings, ScenarioSettings
from auvtune.sim.reference import reference_costs
from auvtune.tuning.tune import tune


def _loop(plant: ct.StateSpace) -> LoopPlant:
    plant = ct.ss(plant, inputs=["u", "d"], outputs=["y"])
    return LoopPlant(name="test", plant=plant, limit=1.0, command="u", output="y",
                     disturbance="d", units={}, wave_gain=1.0)


def test_literal_hull_roll_itae_is_positive_and_matches_python_control(vehicle):
    """hull.z_gb = 0 makes the roll plant integrate; the ITAE of a stabilising gain set
    against waves must equal python-control's c2d of the full (unreduced) plant stepped with
    the same sampled PID (auvtune.sim.reference), not collapse to zero. (The paper's Eq. 62
    gains destabilise the unsaturated sampled loop here.)"""
    literal = vehicle.with_overrides({"hull.z_gb": 0.0})
    assert integrator_count(build_loop(literal, "roll")) == 1
    settings = RunSettings(loop="roll", scenario=ScenarioSettings(horizon=40.0, wave=True),
                           controller={"saturate": False})
    gains = PIDGains(20.0, 2.0, 10.0)
    result = tune(literal, settings, user_gains=[gains], optimise=False)
    table = result.gains.set_index("source")
    for source in ("user", "baseline"):
        expected = reference_costs(result.loop, settings.scenario.dt,
                                   table.loc[source, ["kp", "ki", "kd"]].to_numpy(float),
                                   result.scenarios,
                                   filter_bandwidth=settings.filter_bandwidth)["itae"]
        assert not table.loc[source, "diverged"]
        assert table.loc[source, "itae"] > 1e-3
        assert table.loc[source, "itae"] == pytest.approx(float(expected.mean()), rel=1e-6)


def test_simc_rule_for_an_integrating_plant():
    """k' / (s (tau s + 1)), no dead time: the rate fit gives k' and tau exactly, theta = 0,
    so SIMC (Skogestad 2003) with tau_c = tau / 2 gives Kc = 2 / (k' tau), tau_I = 2 tau,
    tau_D = tau, i.e. Kp = 1.5 Kc, Ki = Kc / (2 tau), Kd = Kc tau."""
    k, tau = 0.3, 2.0
    plant = ct.ss(ct.tf([k], [tau, 1.0, 0.0]))
    plant = ct.ss(plant.A, np.hstack([plant.B, plant.B]), plant.C, [[0.0, 0.0]])
    gains = imc_baseline(_loop(plant))
    kc = 2 / (k * tau)
    # Smith's two-point fit on the time grid: tau within a grid step, theta ~ 0
    assert gains.kp == pytest.approx(1.5 * kc, rel=2e-3)
    assert gains.ki == pytest.approx(kc / (2 * tau), rel=2e-3)
    assert gains.kd == pytest.approx(kc * tau, rel=2e-3)


def test_double_integrator_and_unstable_plants_are_refused():
    double = ct.ss(ct.tf([1.0], [1.0, 0.0, 0.0]))
    double = ct.ss(double.A, np.hstack([double.B, double.B]), double.C, [[0.0, 0.0]])
    with pytest.raises(ModelError, match="2 integrators"):
        imc_baseline(_loop(double))
    unstable = ct.ss([[0.5]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]])
    with pytest.raises(ModelError, match="unstable"):
        imc_baseline(_loop(unstable))
