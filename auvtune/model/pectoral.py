"""Pectoral-fin heave-pitch subsystem (paper Eqs. 41-44).

Symbols
-------
w : heave speed [m/s]; q : pitch rate [rad/s]; theta : pitch angle [rad].
tau_Z : pectoral heave force [N]; tau_M : pectoral pitch moment [N*m];
M_wave : wave pitch moment [N*m].

.. math::

    \\begin{bmatrix} m - Z_{\\dot w} & -m x_g - Z_{\\dot q} \\\\
                     -m x_g - M_{\\dot w} & I_y - M_{\\dot q} \\end{bmatrix}
    \\begin{bmatrix} \\dot w \\\\ \\dot q \\end{bmatrix} =
    \\begin{bmatrix} Z_w & Z_q + m U \\\\ M_w & M_q - m x_g U \\end{bmatrix}
    \\begin{bmatrix} w \\\\ q \\end{bmatrix}
    + \\begin{bmatrix} 0 \\\\ -W z_{gb} \\theta \\end{bmatrix}
    + \\begin{bmatrix} \\tau_Z \\\\ \\tau_M + M_{wave} \\end{bmatrix}, \\qquad \\dot\\theta = q
"""

from __future__ import annotations

import control as ct
import numpy as np

from auvtune.model.hull import fin_lift_terms, munk_terms
from auvtune.model.scales import guarded_builder
from auvtune.model.vehicle import Vehicle

__all__ = ["pectoral_fin"]


@guarded_builder("pectoral heave-pitch", "[hull] and [environment]")
def pectoral_fin(vehicle: Vehicle) -> ct.StateSpace:
    """Heave-pitch dynamics driven by the pectoral fins, linearised about cruise speed U.

    ``Z_w`` and ``M_w`` in the vehicle file are the absolute coefficients that Eq. 42 writes
    as ``Z_w U`` and ``M_w U``. The mass matrix is the symmetric one of Eq. 41 (Eq. 42
    prints ``+m x_g`` in the heave row). The restoring moment is Eq. 41's
    ``x_gb W cos(theta) + z_gb W sin(theta)`` linearised; ``x_gb W`` is a trim moment and
    must be zero for the linearisation about level flight to hold.

    Returns
    -------
    control.StateSpace
        States ``w, q, theta``; inputs ``tau_Z, tau_M, M_wave``; outputs ``w, q, theta``.
    """
    h = vehicle.hull
    speed = vehicle.environment.cruise_speed
    mass_matrix = np.array(
        [
            [h.mass - h.Z_wdot, -h.mass * h.x_g - h.Z_qdot],
            [-h.mass * h.x_g - h.M_wdot, h.I_y - h.M_qdot],
        ]
    )
    munk = munk_terms(vehicle)  # zeros unless hull.munk
    lift = fin_lift_terms(vehicle)  # zeros unless hull.fin_lift
    forces = np.array(
        [
            [h.Z_w + lift["Z_w"], h.Z_q + munk["Z_q"] + lift["Z_q"] + h.mass * speed, 0.0],
            [h.M_w + munk["M_w"] + lift["M_w"],
             h.M_q + lift["M_q"] - h.mass * h.x_g * speed, -vehicle.weight * h.z_gb],
        ]
    )
    a = np.zeros((3, 3))
    a[:2, :] = np.linalg.solve(mass_matrix, forces)
    a[2, 1] = 1.0
    b = np.zeros((3, 3))
    b[:2, :2] = np.linalg.inv(mass_matrix)
    b[:2, 2] = b[:2, 1]
    return ct.ss(
        a,
        b,
        np.eye(3),
        np.zeros((3, 3)),
        states=["w", "q", "theta"],
        inputs=["tau_Z", "tau_M", "M_wave"],
        outputs=["w", "q", "theta"],
        name="pectoral",
    )
