"""The hull's surge-roll matrices against their equations solved by hand (docs/model.md,
"Hull surge-roll"; paper Eqs. 12-15 with the roll restoring moment):

    (m - X_udot) udot = X_u (u - u_c) + tau_X
    (I_x - K_pdot) pdot = K_p p - W z_gb phi + tau_K + K_wave,   phidot = p

A first-order surge lag and a damped roll pendulum: their poles and steady-state gains
follow from the vehicle file's coefficients alone.
"""

from __future__ import annotations

import numpy as np
import pytest

from auvtune.model.hull import hull_surge_roll
from auvtune.model.vehicle import load_vehicle


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


def test_hull_poles_are_the_surge_lag_and_the_roll_pendulum(vehicle):
    h = vehicle.hull
    m11, m44 = h.mass - h.X_udot, h.I_x - h.K_pdot
    restoring = h.mass * vehicle.environment.gravity * h.z_gb  # W z_gb [N*m/rad]
    expected = np.sort_complex(np.concatenate([[h.X_u / m11],
                                               np.roots([m44, -h.K_p, restoring])]))
    poles = np.sort_complex(np.linalg.eigvals(hull_surge_roll(vehicle).A))
    np.testing.assert_allclose(poles, expected, rtol=1e-12)


def test_hull_steady_state_gains(vehicle):
    """With udot = pdot = 0: u = u_c - tau_X / X_u (the hull drifts with the current),
    phi = (tau_K + K_wave) / (W z_gb)."""
    h = vehicle.hull
    restoring = h.mass * vehicle.environment.gravity * h.z_gb
    plant = hull_surge_roll(vehicle)
    dc = plant.C @ np.linalg.solve(-plant.A, plant.B) + plant.D  # outputs u, p, phi
    expected = np.array([[-1.0 / h.X_u, 0.0, 1.0, 0.0],
                         [0.0, 0.0, 0.0, 0.0],
                         [0.0, 1.0 / restoring, 0.0, 1.0 / restoring]])
    np.testing.assert_allclose(dc, expected, rtol=1e-12, atol=1e-15)
