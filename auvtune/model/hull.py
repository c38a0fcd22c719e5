"""Hull surge-roll subsystem (paper Eqs. 12-15, with a roll restoring moment).

Symbols
-------
u : surge speed [m/s]; p : roll rate [rad/s]; phi : roll angle [rad].
tau_X : surge force [N]; tau_K : roll moment [N*m], both from the caudal fin.
u_c : ocean-current speed along body x [m/s] (Eq. 45, nu_r = nu - nu_c).
K_wave : wave roll moment [N*m].

.. math::

    (m - X_{\\dot u}) \\dot u = X_u (u - u_c) + \\tau_X \\\\
    (I_x - K_{\\dot p}) \\dot p = K_p p - W z_{gb} \\phi + \\tau_K + K_{wave} \\\\
    \\dot \\phi = p
"""

from __future__ import annotations

import control as ct
import numpy as np

from auvtune.model.scales import guarded_builder
from auvtune.vehicle import Vehicle

__all__ = ["hull_surge_roll"]


@guarded_builder("hull surge-roll", "[hull] and [environment]")
def hull_surge_roll(vehicle: Vehicle) -> ct.StateSpace:
    """Surge-roll hull dynamics as a ``StateSpace``.

    The paper's Eq. 12 writes ``M_p`` in the roll row; it is the roll damping ``K_p``
    (model-notes erratum 6). The restoring moment ``W z_gb phi`` is not in the paper
    (docs/model.md explains why auvtune adds it).

    Returns
    -------
    control.StateSpace
        States ``u, p, phi``; inputs ``tau_X, tau_K, u_c, K_wave``; outputs ``u, p, phi``.
    """
    h = vehicle.hull
    m11 = h.mass - h.X_udot
    m44 = h.I_x - h.K_pdot
    restoring = vehicle.weight * h.z_gb
    a = np.array(
        [
            [h.X_u / m11, 0.0, 0.0],
            [0.0, h.K_p / m44, -restoring / m44],
            [0.0, 1.0, 0.0],
        ]
    )
    b = np.array(
        [
            [1.0 / m11, 0.0, -h.X_u / m11, 0.0],
            [0.0, 1.0 / m44, 0.0, 1.0 / m44],
            [0.0, 0.0, 0.0, 0.0],
        ]
    )
    return ct.ss(
        a,
        b,
        np.eye(3),
        np.zeros((3, 4)),
        states=["u", "p", "phi"],
        inputs=["tau_X", "tau_K", "u_c", "K_wave"],
        outputs=["u", "p", "phi"],
        name="hull",
    )
