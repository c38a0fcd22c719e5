"""Analysis of the sampled loop against python-control and against matrices built here.

The references never use auvtune.sampled: the plant is python-control's ``c2d`` (zero-order
hold) of the full loop plant, not the simulator's reduced Schur form, and the PID is either
:func:`auvtune.pid.discrete_pid` or the difference equations written out below.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from auvtune.baseline import imc_baseline
from auvtune.loops import LOOPS, PAPER_GAINS, build_loop
from auvtune.pid import PIDGains, discrete_pid
from auvtune.sampled import constraint_metrics, loop_frequency_response, spectral_radius
from auvtune.simulate import discretise

DT = 0.05  # [s], the default sample time
FILTER = 20.0  # [rad/s], the default derivative filter


@pytest.fixture(scope="module")
def loops(vehicle):
    return {name: build_loop(vehicle, name) for name in LOOPS}


def _c2d_plant(loop) -> ct.StateSpace:
    """The full (non-minimal) command-to-output plant, discretised by python-control."""
    plant = loop.plant
    return ct.c2d(ct.ss(plant.A, plant.B[:, [0]], plant.C, 0), DT, "zoh")


def _closed_loop_matrix(plant: ct.StateSpace, gains: PIDGains) -> np.ndarray:
    """State [x, I, f] of x+ = A x + B u, e = -C x, I+ = I + dt e, f+ = a f + (1 - a) e and
    u = kp e + ki I + kd N (e - f): the loop the simulator steps (auvtune.pid)."""
    a = math.exp(-FILTER * DT)
    kdn = gains.kd * FILTER
    A, B, C = plant.A, plant.B, plant.C
    n = A.shape[0]
    # u = -(kp + kdn) C x + ki I - kdn f
    u_row = np.hstack([-(gains.kp + kdn) * C, [[gains.ki, -kdn]]])
    top = np.hstack([A, np.zeros((n, 2))]) + B @ u_row
    integral = np.hstack([-DT * C, [[1.0, 0.0]]])
    filt = np.hstack([-(1 - a) * C, [[0.0, a]]])
    return np.vstack([top, integral, filt])


def _gain_table(loops) -> list[tuple[str, PIDGains]]:
    """Baseline, paper and scaled variants on every loop (stable and unstable)."""
    table = []
    for name, loop in loops.items():
        base = imc_baseline(loop)
        paper = loop.paper_gains(True)
        for gains in (base, paper):
            table.append((name, gains))
            for factor in (0.3, 2.0):
                table.append((name, PIDGains(*(gains.as_array() * factor))))
    return table


def test_paper_roll_gains_sampled_loop_is_unstable(loops):
    """Eq. 62's roll gains: the sampled closed loop has a pole outside the unit circle."""
    loop = loops["roll"]
    gains = PAPER_GAINS[("roll", True)]
    eigenvalues = np.linalg.eigvals(_closed_loop_matrix(_c2d_plant(loop), gains))
    expected = np.abs(eigenvalues).max()
    assert expected == pytest.approx(1.062, abs=5e-4)  # issue 9's figure
    radius = spectral_radius(discretise(loop, DT), gains.as_array()[None, :], FILTER)
    assert radius[0] == pytest.approx(expected, rel=1e-9)


def test_loop_frequency_response_matches_python_control(loops):
    omega = np.geomspace(1e-3, math.pi / DT, 50)
    z = np.exp(1j * omega * DT)
    for name, loop in loops.items():
        table = [g for n, g in _gain_table(loops) if n == name]
        response = loop_frequency_response(discretise(loop, DT),
                                           np.array([g.as_array() for g in table]), FILTER, omega)
        plant = _c2d_plant(loop)
        for row, gains in zip(response, table, strict=True):
            expected = ct.series(discrete_pid(gains, FILTER, DT), plant)(z)
            np.testing.assert_allclose(row, expected, rtol=1e-8, err_msg=name)


def test_spectral_radius_matches_closed_loop_matrix_built_here(loops):
    for name, loop in loops.items():
        table = [g for n, g in _gain_table(loops) if n == name and g.ki > 0]
        plant = _c2d_plant(loop)
        radius = spectral_radius(discretise(loop, DT), np.array([g.as_array() for g in table]),
                                 FILTER)
        open_loop = np.linalg.eigvals(plant.A)
        for r, gains in zip(radius, table, strict=True):
            closed = np.linalg.eigvals(_closed_loop_matrix(plant, gains))
            expected = np.abs(closed).max()
            # the full plant's uncontrollable or unobservable modes stay where they are
            # under feedback; the simulator's minimal plant does not have them
            hidden = closed[np.abs(closed[:, None] - open_loop[None, :]).min(1) < 1e-9]
            if not math.isclose(r, expected, rel_tol=1e-9):
                assert r < expected
                assert expected == pytest.approx(np.abs(hidden).max(initial=0), rel=1e-12)


def test_integrator_without_gain_does_not_count_against_stability(loops):
    """Ki = 0: the integral state no longer reaches u; a PD loop can be stable."""
    model = discretise(loops["pitch"], DT)
    radius = spectral_radius(model, np.array([[5.0, 0.0, 2.0]]), FILTER)
    assert radius[0] < 1


def test_constraint_metrics_shapes_and_stability(loops):
    model = discretise(loops["roll"], DT)
    gains = np.array([imc_baseline(loops["roll"]).as_array(),
                      PAPER_GAINS[("roll", True)].as_array()])
    metrics = constraint_metrics(model, gains, FILTER)
    assert set(metrics) == {"spectral_radius", "stable", "ms", "mt", "gain_margin_db",
                            "phase_margin_deg"}
    assert all(v.shape == (2,) for v in metrics.values())
    assert metrics["stable"].tolist() == [True, False]
    assert np.all(metrics["ms"] >= 1)
