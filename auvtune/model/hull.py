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

__all__ = ["hull_surge_roll", "munk_terms"]


def munk_terms(vehicle: Vehicle) -> dict[str, float]:
    """Added-mass Coriolis terms linearised about cruise, if ``hull.munk`` (else zeros).

    For a body with diagonal added mass, ``-C_A(nu) nu`` (Fossen 2011, Ch. 6, the added-mass
    Coriolis-centripetal matrix) linearised about ``nu = (U, 0, 0, 0, 0, 0)`` gives the force
    ``-X_udot U (e_x x omega)`` and the moment ``a_1 x v`` with
    ``a_1 = -(X_udot u, Y_vdot v, Z_wdot w)``: the cross terms ``Z_q = -X_udot U`` and
    ``Y_r = X_udot U``, and the Munk moments ``M_w = -(Z_wdot - X_udot) U`` and
    ``N_v = -(X_udot - Y_vdot) U`` [SI, dimensional]. They are added to the vehicle file's
    coefficients.
    """
    h = vehicle.hull
    speed = vehicle.environment.cruise_speed
    if not h.munk:
        return {"Z_q": 0.0, "Y_r": 0.0, "M_w": 0.0, "N_v": 0.0}
    return {
        "Z_q": -h.X_udot * speed,
        "Y_r": h.X_udot * speed,
        "M_w": -(h.Z_wdot - h.X_udot) * speed,
        "N_v": -(h.X_udot - h.Y_vdot) * speed,
    }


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
