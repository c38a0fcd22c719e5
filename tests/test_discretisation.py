"""The derivative filter's discretisation (settings ``controller.discretisation``): the
controller that a run exports, simulates and analyses has the derivative term of the chosen
discretisation, and the default is the one closest to the continuous controller.

Oracles: the continuous derivative term ``Kd s / (1 + s/N)`` evaluated by hand at ``s = jw``;
each discretisation of ``N s/(s + N)`` by python-control's ``sample_system`` (zoh, tustin
with and without prewarping, backward_diff), not by auvtune's coefficients; and the first
command of a reference step, ``(Kp + Kd g) r`` with ``g`` of each textbook substitution
written out here.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from auvtune.loop.controller import ControllerCoefficients, controller_state_space
from auvtune.loop.discrete import discretise
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import build_loop
from auvtune.loop.sampled import sampled_margins
from auvtune.loop.sampled_pid import SampledPID
from auvtune.settings import RunSettings, ScenarioSettings
from auvtune.settings.schema import ControllerSettings
from auvtune.sim.reference import reference_costs
from auvtune.sim.scenarios import build_scenarios
from auvtune.sim.simulate import simulate_batch

DT = ScenarioSettings().dt  # the default sample time, 0.05 s
N = ControllerSettings().filter_bandwidth  # the default filter, 20 rad/s
# the band of the tuned loops: their gain crossovers lie between 0.15 and 10.5 rad/s
BAND = np.geomspace(0.01, 10.0, 301)
# python-control's name for each discretisation
METHODS = {"step-invariant": {"method": "zoh"}, "tustin": {"method": "tustin"},
           "tustin-prewarp": {"method": "tustin", "prewarp_frequency": N},
           "backward-euler": {"method": "backward_diff"}}


def _derivative_term(discretisation: str, kd: float = 1.0) -> np.ndarray:
    """``u/r`` of the exported controller with only ``Kd`` (no latency) on ``BAND``."""
    c = ControllerCoefficients(
        loop="velocity", command="F_a_cmd", output="u", command_unit="N", output_unit="m/s",
        dt=DT, kp=0.0, ki=0.0, kd=kd, filter_bandwidth=N, setpoint_weight=0.0,
        derivative="error", saturate=False, u_min=-1.0, u_max=1.0,
        discretisation=discretisation)
    system = controller_state_space(c)
    z = np.exp(1j * BAND * DT)
    return np.array([system(point)[0, 0] for point in z])


def _continuous(kd: float = 1.0) -> np.ndarray:
    s = 1j * BAND
    return kd * s / (1.0 + s / N)


@pytest.mark.parametrize("discretisation", sorted(METHODS))
def test_exported_derivative_term_is_python_controls_discretisation(discretisation):
    """The exported controller's derivative term equals python-control's discretisation of
    ``N s/(s + N)`` (times Kd) at every frequency of the band, to rounding."""
    got = _derivative_term(discretisation, kd=2.5)
    oracle = ct.sample_system(ct.tf([N, 0.0], [1.0, N]), DT, **METHODS[discretisation])
    expected = 2.5 * np.array([oracle(point) for point in np.exp(1j * BAND * DT)]) / N
    # Kd N s/(s+N) is Kd s/(1 + s/N) times N: compare per unit of Kd N
    assert np.max(np.abs(got / N - expected) / np.abs(expected)) < 1e-9


def test_step_invariant_derivative_is_58_percent_too_large():
    """The step-invariant filter with N dt = 1 has the low-frequency gain
    N dt/(1 - exp(-N dt)) = 1.582 of the continuous term."""
    ratio = np.abs(_derivative_term("step-invariant") / _continuous())
    expected = N * DT / (1.0 - math.exp(-N * DT))
    assert ratio[0] == pytest.approx(expected, rel=1e-5)
    assert expected == pytest.approx(1.582, abs=1e-3)


def test_default_discretisation_is_the_closest_to_the_continuous_controller():
    """Over the loops' band at the default dt and N, the default's largest gain error
    |20 log10 |D(e^(jw dt)) / D(jw)|| is the smallest of all discretisations."""
    error_db = {name: float(np.max(np.abs(20.0 * np.log10(
        np.abs(_derivative_term(name) / _continuous()))))) for name in METHODS}
    default = ControllerSettings().discretisation
    assert default == min(error_db, key=error_db.get), error_db
    assert error_db[default] < 0.2  # Tustin: 0.15 dB at 10 rad/s
    assert error_db["step-invariant"] == pytest.approx(20 * math.log10(1.582), abs=0.01)


def test_idealised_keeps_the_step_invariant_filter():
    assert RunSettings(loop="roll", idealised=True).discretisation == "step-invariant"
    assert RunSettings(loop="roll").discretisation == ControllerSettings().discretisation


@pytest.mark.parametrize("discretisation, g", [
    ("step-invariant", N),
    ("tustin", 2.0 * N / (2.0 + N * DT)),  # s -> (2/dt)(z - 1)/(z + 1)
    ("backward-euler", N / (1.0 + N * DT)),  # s -> (z - 1)/(z dt)
])
def test_kernel_steps_the_chosen_discretisation(vehicle, discretisation, g):
    """The simulator's first command of a 2.57 m/s reference step is (Kp + Kd g) r, and its
    linear loop's costs are python-control's with that controller; the sampled-loop
    analysis differs between discretisations."""
    loop = build_loop(vehicle, "velocity")
    spec = ScenarioSettings(horizon=20.0, current=1.0, current_time=10.0)
    scenarios = build_scenarios(loop, spec, 2.57, np.random.default_rng(0))
    model = discretise(loop, spec.dt)
    gains = np.array([[40.0, 8.0, 15.0]])
    result = simulate_batch(model, gains, scenarios, filter_bandwidth=N, saturate=False,
                            record=True, discretisation=discretisation)
    assert result.controls[0, 0, 0] == pytest.approx((40.0 + 15.0 * g) * 2.57, rel=1e-12)
    pid = SampledPID(N, spec.dt, discretisation)
    reference = reference_costs(loop, spec.dt, gains, scenarios, filter_bandwidth=pid)
    assert result.costs["itae"] == pytest.approx(reference["itae"], rel=1e-8)
    margins = sampled_margins(model, PIDGains(40.0, 8.0, 15.0), pid)
    baseline = sampled_margins(model, PIDGains(40.0, 8.0, 15.0), N)
    assert (margins.ms == baseline.ms) == (discretisation == "step-invariant")


@pytest.mark.parametrize("args, message", [
    (["--discretisation", "foo"], "error: --discretisation 'foo': expected one of "
                                  "step-invariant, tustin, tustin-prewarp, backward-euler"),
    (["--discretisation", "tustin-prewarp", "--filter", "100"],
     "error: --discretisation tustin-prewarp needs --filter below the Nyquist frequency "
     "pi/dt = 62.8319 rad/s, got 100"),
])
def test_bad_discretisation_is_one_line_and_writes_nothing(run_cli, tmp_path, args, message):
    out = tmp_path / "run"
    code, _, err = run_cli("roll", *args, "--no-plots", "--out", str(out))
    assert code == 2  # a usage error
    assert err.strip() == message
    assert not out.exists()
