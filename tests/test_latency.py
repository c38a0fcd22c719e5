"""The latency in the sampled loop, checked against a loop built on its own.

The reference loop is python-control's: the loop plant's command channel discretised by
``control.c2d`` (zero-order hold), the latency a factor ``z^-n``, and the controller written
from the textbook formulas of the sampled PID (backward-rectangle integral, first-order
filtered derivative; Astrom & Murray, *Feedback Systems*, 2nd ed., Sec. 11.5 / 12.6),
``C(z) = K_p + K_i dt / (z - 1) + K_d N (z - 1) / (z - e^(-N dt))``. Nothing of auvtune's
discretisation, delay line or controller formulas is used for it.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
import scipy.optimize

from auvtune.loop.discrete import discretise
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import build_loop
from auvtune.loop.sampled import constraint_metrics, sampled_margins

DT, FILTER = 0.05, 20.0
CASES = {  # loop, gains (each stable at every latency tested, margins finite)
    "pitch": PIDGains(19.87, 12.15, 3.357),
    "roll": PIDGains(30.0, 10.0, 4.0),
}


def _reference_loop(loop, gains: PIDGains, latency: int):
    """L(z) = C(z) P(z) z^-n, from python-control alone."""
    plant = ct.ss(loop.plant.A, loop.plant.B[:, :1], loop.plant.C, np.zeros((1, 1)))
    sampled = ct.tf(ct.c2d(plant, DT, "zoh"))
    delay = ct.tf([1.0], [1.0] + [0.0] * latency, DT)
    z = ct.tf([1.0, 0.0], [1.0], DT)
    decay = math.exp(-FILTER * DT)
    controller = (gains.kp + gains.ki * DT / (z - 1)
                  + gains.kd * FILTER * (z - 1) / (z - decay))
    return controller * sampled * delay


def _on_circle(system, omega):
    return np.asarray(system(np.exp(1j * np.asarray(omega) * DT)), dtype=complex).ravel()


def _crossings(system, omega, residual):
    """Frequencies where ``residual(L)`` changes sign on the grid, refined by brentq."""
    values = residual(_on_circle(system, omega))
    found = np.flatnonzero(np.signbit(values[:-1]) != np.signbit(values[1:]))
    return [scipy.optimize.brentq(lambda w: residual(_on_circle(system, [w]))[0],
                                  omega[i], omega[i + 1], xtol=1e-14) for i in found]


def _margins(system, omega):
    """Phase margin [deg] and its crossover, delay margin [s], gain margin [-] of L."""
    gain = _crossings(system, omega, lambda v: np.abs(v) - 1.0)
    phases = [(np.degrees(np.angle(_on_circle(system, [w])[0])) % 360 - 180, w) for w in gain]
    pm, wgc = min(phases, key=lambda p: abs(p[0]))
    delay = min(math.radians(p % 360) / w for p, w in phases)
    real = [_on_circle(system, [w])[0].real
            for w in _crossings(system, omega[:-1], lambda v: v.imag)]
    real.append(_on_circle(system, [omega[-1]])[0].real)  # z = -1
    gm = min((-1.0 / r for r in real if r < 0), key=lambda g: abs(math.log(g)))
    return pm, wgc, delay, gm


@pytest.mark.parametrize("latency", [1, 2])
@pytest.mark.parametrize("name", list(CASES))
def test_sampled_loop_with_latency_matches_python_control(vehicle, name, latency):
    loop = build_loop(vehicle, name, inner="lqr")
    gains = CASES[name]
    reference = _reference_loop(loop, gains, latency)
    closed = ct.feedback(reference, 1)
    radius = float(np.max(np.abs(closed.poles())))
    assert radius < 1.0
    omega = np.geomspace(math.pi / DT * 1e-6, math.pi / DT, 200_001)
    values = _on_circle(reference, omega)
    ms = float(np.max(1.0 / np.abs(1.0 + values)))
    pm, wgc, delay, gm = _margins(reference, omega)
    model = discretise(loop, DT, latency)
    assert model.latency == latency and model.ad.shape[0] == latency + discretise(
        loop, DT).ad.shape[0]
    ours = sampled_margins(model, gains, FILTER)
    # the reference's poles are roots of the closed loop's transfer-function polynomial,
    # worse conditioned than the eigenvalues auvtune computes (poles clustered near z = 1):
    # they move by 1.4e-7 relative between OpenBLAS kernels (Sandybridge against Haswell)
    assert ours.spectral_radius == pytest.approx(radius, rel=1e-6)
    assert ours.ms == pytest.approx(ms, rel=1e-6)
    assert ours.phase_margin_deg == pytest.approx(pm, rel=1e-6)
    assert 10 ** (ours.gain_margin_db / 20) == pytest.approx(gm, rel=1e-6)
    # the delay margin is the delay on top of the latency (the reference loop has it)
    assert ours.delay_margin_s == pytest.approx(delay, rel=1e-6)
    assert ours.crossover_rad_s == pytest.approx(wgc, rel=1e-6)
    screened = constraint_metrics(model, gains.as_array()[None, :], FILTER)
    assert screened["ms"][0] == pytest.approx(ms, rel=1e-6)
    assert screened["delay_margin_s"][0] == pytest.approx(ours.delay_margin_s, rel=1e-6)
    assert screened["phase_margin_deg"][0] == pytest.approx(pm, rel=1e-6)


def test_a_latency_costs_phase_at_the_crossover(vehicle):
    """One sample of delay takes w dt of phase at the gain crossover (whose |L| it keeps)."""
    loop = build_loop(vehicle, "pitch", inner="lqr")
    gains = CASES["pitch"]
    none, one = (sampled_margins(discretise(loop, DT, n), gains, FILTER) for n in (0, 1))
    assert one.crossover_rad_s == pytest.approx(none.crossover_rad_s, rel=1e-9)
    lost = math.degrees(none.crossover_rad_s * DT)
    assert none.phase_margin_deg - one.phase_margin_deg == pytest.approx(lost, rel=1e-6)
    assert none.delay_margin_s - one.delay_margin_s == pytest.approx(DT, rel=1e-6)


@pytest.mark.parametrize("latency", [0, 1])
@pytest.mark.parametrize("name", list(CASES))
def test_noise_gain_is_the_h2_norm_of_the_noise_to_command_map(vehicle, name, latency):
    """The command's RMS per unit of white measurement noise is the H2 norm of
    ``-C S = -C / (1 + L)``: Parseval, ``(1/pi) int_0^pi |C S(e^(j theta))|^2 d theta``,
    here on python-control's loop by the midpoint rule on a uniform grid (spectrally
    accurate for a smooth periodic integrand; the midpoints avoid z = 1, the integrator's
    pole, where C S is finite but C and L are not)."""
    from auvtune.loop.frequency import noise_gain

    loop = build_loop(vehicle, name, inner="lqr")
    gains = CASES[name]
    reference = _reference_loop(loop, gains, latency)
    decay = math.exp(-FILTER * DT)
    z = ct.tf([1.0, 0.0], [1.0], DT)
    controller = (gains.kp + gains.ki * DT / (z - 1)
                  + gains.kd * FILTER * (z - 1) / (z - decay))
    theta = (np.arange(2**17) + 0.5) * math.pi / 2**17
    values = (_on_circle(controller, theta / DT) / (1.0 + _on_circle(reference, theta / DT)))
    expected = math.sqrt(np.mean(np.abs(values) ** 2))
    got = noise_gain(discretise(loop, DT, latency), gains.as_array()[None, :], FILTER)[0]
    assert got == pytest.approx(expected, rel=1e-6)
