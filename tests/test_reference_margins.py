"""A table of sampled loops against python-control, every loop built here by hand.

The plant is python-control's zero-order hold (``sample_system``) of the command-to-output
channel, reduced to its minimal transfer function here; the controller is the textbook
sampled PID written out as a transfer function in z,

    C(z) = Kp + Ki dt / (z - 1) + Kd N (z - 1) / (z - exp(-N dt)),

the forward-rectangle integrator and the derivative filter N s / (s + N) = N (1 - N / (s + N))
with its lag discretised exactly (Astrom and Wittenmark, Computer-Controlled Systems, 1997,
Secs. 7.2 and 8.3); a latency of n samples is z^-n (one sample at most here: with two,
python-control 0.10's ``stability_margins`` lists gain crossovers where |L| is 0.1 and
misses the real ones). python-control's
``stability_margins(returnall=True)`` lists every crossing, but finds them as roots of a
polynomial in z whose roots crowd near z = 1: its frequencies are good to a few per cent
here (|L| = 1.02 at its gain crossover of the velocity loop at dt = 0.1 s), and it lists
spurious roots (|L| = 2.5 at one). So the crossings are found here too, on a fine grid of
the L built here refined by ``brentq``; python-control's list must agree with them (each
within 3 %, no other but spurious roots), and the margins are compared with them to 1e-8.
The closed loop is python-control's ``feedback`` of the same state-space pieces.
"""

from __future__ import annotations

import math
import warnings

import control as ct
import numpy as np
import pytest
import scipy.optimize
from test_references import FILTER, _resonant_loop

from auvtune.loop.discrete import discretise
from auvtune.loop.pid import PIDGains
from auvtune.loop.plants import build_loop, closed_loop_poles
from auvtune.loop.sampled import sampled_margins
from auvtune.model.vehicle import load_vehicle

# loop, (Kp, Ki, Kd), dt [s], latency [samples]; gains near each loop's IMC baseline
TABLE = [
    ("velocity", (25.0, 4.0, 7.0), 0.05, 0),
    ("velocity", (25.0, 4.0, 7.0), 0.05, 1),
    ("velocity", (25.0, 4.0, 7.0), 0.1, 0),
    ("roll", (65.0, 104.0, 8.3), 0.05, 0),
    ("roll", (65.0, 104.0, 8.3), 0.05, 1),
    ("roll", (65.0, 104.0, 8.3), 0.1, 0),  # three gain crossovers, two 1.5 % apart
    ("roll", (65.0, 104.0, 8.3), 0.1, 1),
    ("roll", (200.0, 300.0, 8.3), 0.1, 1),
    ("pitch", (20.0, 12.0, 3.4), 0.05, 0),
    ("pitch", (20.0, 12.0, 3.4), 0.05, 1),
    ("pitch", (20.0, 12.0, 3.4), 0.1, 0),
    ("resonant", (0.5, 0.02, 0.05), 0.05, 0),  # three; PM at the 2nd, delay at the 3rd
    ("resonant", (0.5, 0.02, 0.05), 0.05, 1),
    ("resonant", (0.5, 0.02, 0.05), 0.1, 0),
]


@pytest.fixture(scope="module")
def loops():
    vehicle = load_vehicle()
    found = {name: build_loop(vehicle, name) for name in ("velocity", "roll", "pitch")}
    found["resonant"] = _resonant_loop()
    return found


def _channel(loop) -> ct.TransferFunction:
    """The continuous command-to-output channel, its hidden modes cancelled."""
    plant = loop.plant
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ct.tf(ct.ss(plant.A, plant.B[:, :1], plant.C, 0)).minreal(1e-6)


def _pid_z(kp: float, ki: float, kd: float, n: float, dt: float) -> ct.StateSpace:
    """C(z) of the module docstring, term by term (a zero gain adds no pole)."""
    z = ct.tf([1.0, 0.0], [1.0], dt)
    terms = [ct.tf([kp], [1.0], dt)]
    if ki:
        terms.append(ki * dt / (z - 1))
    if kd:
        terms.append(kd * n * (z - 1) / (z - math.exp(-n * dt)))
    total = terms[0]
    for term in terms[1:]:
        total = total + term
    return ct.ss(total)


def _open_loop(loop, gains, dt: float, latency: int) -> ct.StateSpace:
    plant = ct.sample_system(ct.ss(_channel(loop)), dt, method="zoh")
    opened = ct.series(plant, _pid_z(*gains, FILTER, dt))
    if latency:
        opened = ct.series(ct.ss(ct.tf([1.0], [1.0] + [0.0] * latency, dt)), opened)
    return opened


def _crossings(opened, residual, nyquist: float) -> list[float]:
    """Every root of ``residual(L)`` on (0, Nyquist): sign changes on a log grid (2000
    points per decade from 1e-4 rad/s), each refined by ``brentq``."""
    grid = np.geomspace(1e-4, nyquist * (1 - 1e-12), int(2000 * math.log10(nyquist / 1e-4)))
    z = np.exp(1j * grid * opened.dt)[:, None, None]
    a, b, c, d = opened.A, opened.B, opened.C, opened.D
    values = residual((c @ np.linalg.solve(z * np.eye(a.shape[0]) - a, b))[:, 0, 0] + d[0, 0])
    change = np.nonzero(np.signbit(values[:-1]) != np.signbit(values[1:]))[0]

    def scalar(w):
        return residual(complex(np.squeeze(opened(np.exp(1j * w * opened.dt)))))

    return [scipy.optimize.brentq(scalar, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
            for i in change]


def _agrees(found: list[float], listed, values) -> None:
    """python-control's crossings ``listed`` against those found here: each one found here
    is within 3 % of one it lists, and it lists no other but spurious roots, where
    ``values`` (|L| - 1 or Im L / |L| at its frequency) is far from zero."""
    listed = [w for w in np.atleast_1d(listed) if w > 0]
    for w in found:
        assert min(abs(v - w) for v in listed) <= 0.03 * w, (w, listed)
    for w in listed:
        if min([abs(v - w) for v in found], default=math.inf) > 0.03 * w:
            assert abs(values(w)) > 0.02, (w, found)


@pytest.mark.parametrize("name, gains, dt, latency", TABLE)
def test_sampled_margins_against_python_control(loops, name, gains, dt, latency):
    loop = loops[name]
    margins = sampled_margins(discretise(loop, dt, latency), PIDGains(*gains), FILTER)
    opened = _open_loop(loop, gains, dt, latency)
    nyquist = math.pi / dt

    def l_of(w: float) -> complex:
        return complex(np.squeeze(opened(np.exp(1j * w * dt))))

    # the closed loop, python-control's feedback of the pieces: stability and radius
    radius = np.abs(np.linalg.eigvals(ct.feedback(opened, 1).A)).max()
    assert margins.closed_loop_stable == (radius < 1.0)
    assert margins.spectral_radius == pytest.approx(radius, rel=1e-9)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, _, _, wpc, wgc, _ = ct.stability_margins(opened, returnall=True)
    crossings = _crossings(opened, lambda v: np.abs(v) - 1.0, nyquist)
    _agrees(crossings, wgc, lambda v: abs(l_of(v)) - 1.0)
    phase = [(w, (math.degrees(np.angle(l_of(w))) % 360.0) - 180.0) for w in crossings]
    best_w, best_pm = min(phase, key=lambda m: abs(m[1]))
    assert margins.phase_margin_deg == pytest.approx(best_pm, rel=1e-8)
    assert margins.crossover_rad_s == pytest.approx(best_w, rel=1e-8)
    # delay margin: the least PM_i / w_i (Skogestad and Postlethwaite, Sec. 2.4.3); none
    # for an unstable loop
    delay = min(math.radians(p % 360.0) / w for w, p in phase) if radius < 1.0 else 0.0
    assert margins.delay_margin_s == pytest.approx(delay, rel=1e-8)

    # gain margin: 1/|L| where L is real and negative, inside (0, Nyquist) and at the
    # Nyquist frequency itself (z = -1, L real there); w = 0 is L's integrator pole (L
    # infinite), no crossover, though python-control lists it
    found = [w for w in _crossings(opened, np.imag, nyquist) if l_of(w).real < 0]
    _agrees(found, wpc, lambda v: l_of(v).imag / abs(l_of(v)))
    values = [l_of(w).real for w in found] + [complex(np.squeeze(opened(-1.0))).real]
    db = [-20 * math.log10(-v) for v in values if v < 0]
    assert db  # every loop of the table has a phase crossover
    assert margins.gain_margin_db == pytest.approx(min(db, key=abs), rel=1e-8)


def test_the_table_has_loops_with_several_gain_crossovers(loops):
    """The delay margin and the phase margin come from different crossovers in a row of
    the table (the case a delay margin taken at the phase margin's crossover gets wrong)."""
    dt = 0.05
    opened = _open_loop(loops["resonant"], (0.5, 0.02, 0.05), dt, 0)
    # the crossings found on the hand-built L, not python-control's list: under another
    # OpenBLAS kernel (Sandybridge) its polynomial roots add a spurious one where |L| = 24
    wgc = np.array(_crossings(opened, lambda v: np.abs(v) - 1.0, math.pi / dt))
    assert wgc.size == 3
    loop = np.asarray(opened(np.exp(1j * wgc * dt)), dtype=complex).ravel()
    pm = np.degrees(np.angle(loop)) % 360 - 180
    assert np.argmin(np.abs(pm)) != np.argmin(np.radians(pm % 360) / wgc)


@pytest.mark.parametrize("name", ["velocity", "roll", "pitch", "resonant"])
@pytest.mark.parametrize("gains", [(40.0, 5.0, 2.0), (3.0, 0.2, 0.5), (0.5, 0.0, 0.1)])
def test_continuous_closed_loop_poles_are_python_controls_feedback(loops, name, gains):
    """The continuous loop's poles against ``feedback`` of the textbook PID
    Kp + Ki/s + Kd N s/(s + N) (summed here) and the minimal channel, as a set."""
    loop = loops[name]
    s = ct.tf("s")
    kp, ki, kd = gains
    pid = kp + kd * FILTER * s / (s + FILTER) + (ki / s if ki else 0)
    expected = ct.feedback(ct.ss(pid) * ct.ss(_channel(loop)), 1).poles()
    poles = closed_loop_poles(loop, PIDGains(*gains), FILTER)
    assert poles.size == expected.size
    for p in expected:
        assert np.min(np.abs(poles - p)) <= 1e-6 * max(abs(p), 1.0), (name, gains, p)
