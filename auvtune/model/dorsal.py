"""Dorsal-fin sway-yaw subsystem (paper Eqs. 37-40).

Symbols
-------
v : sway speed [m/s]; r : yaw rate [rad/s].
tau_Y : dorsal sway force [N]; tau_N : dorsal yaw moment [N*m].

.. math::

    \\begin{bmatrix} m - Y_{\\dot v} & m x_g - Y_{\\dot r} \\\\
                     m x_g - N_{\\dot v} & I_z - N_{\\dot r} \\end{bmatrix}
    \\begin{bmatrix} \\dot v \\\\ \\dot r \\end{bmatrix} =
    \\begin{bmatrix} Y_v & Y_r - m U \\\\ N_v & N_r - m x_g U \\end{bmatrix}
    \\begin{bmatrix} v \\\\ r \\end{bmatrix} +
    \\begin{bmatrix} \\tau_Y \\\\ \\tau_N \\end{bmatrix}
"""

from __future__ import annotations

import control as ct
import numpy as np

from auvtune.model.hull import fin_lift_terms, munk_terms
from auvtune.model.scales import guarded_builder
from auvtune.model.vehicle import Vehicle

__all__ = ["dorsal_fin"]


@guarded_builder("dorsal sway-yaw", "[hull] and [environment]")
def dorsal_fin(vehicle: Vehicle) -> ct.StateSpace:
    """Sway-yaw dynamics driven by the dorsal fins, linearised about cruise speed U.

    Eq. 38 keeps the Coriolis terms ``m U r`` and ``m x_g U r`` but drops the linear damping;
    auvtune keeps both (docs/errata.md#E7). The coefficients are dimensional, so the
    ``rho/2 l^n`` factors of Eq. 38's primed coefficients are already in them.

    Returns
    -------
    control.StateSpace
        States ``v, r``; inputs ``tau_Y, tau_N``; outputs ``v, r``.
    """
    h = vehicle.hull
    speed = vehicle.environment.cruise_speed
    mass_matrix = np.array(
        [
            [h.mass - h.Y_vdot, h.mass * h.x_g - h.Y_rdot],
            [h.mass * h.x_g - h.N_vdot, h.I_z - h.N_rdot],
        ]
    )
    munk = munk_terms(vehicle)  # zeros unless hull.munk
    lift = fin_lift_terms(vehicle)  # zeros unless hull.fin_lift
    forces = np.array(
        [
            [h.Y_v + lift["Y_v"], h.Y_r + munk["Y_r"] + lift["Y_r"] - h.mass * speed],
            [h.N_v + munk["N_v"] + lift["N_v"], h.N_r + lift["N_r"] - h.mass * h.x_g * speed],
        ]
    )
    return ct.ss(
        np.linalg.solve(mass_matrix, forces),
        np.linalg.inv(mass_matrix),
        np.eye(2),
        np.zeros((2, 2)),
        states=["v", "r"],
        inputs=["tau_Y", "tau_N"],
        outputs=["v", "r"],
        name="dorsal",
    )
