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
from auvtune.model.vehicle import Vehicle

__all__ = ["fin_lift_terms", "hull_surge_roll", "munk_terms"]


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


def fin_lift_terms(vehicle: Vehicle) -> dict[str, float]:
    """The pectoral and dorsal fins' lift linearised about cruise, if ``hull.fin_lift``.

    Zeros when ``hull.fin_lift`` is false.

    A fin of planform area ``S`` and lift-curve slope ``a`` with its centre of pressure at
    ``r_f = (x_f, 0, 0)`` from the body origin meets the water at the velocity of that point,
    ``v + omega x r_f`` (Fossen 2011, Ch. 2): heave ``w - x_f q`` for a horizontal (pectoral)
    fin, sway ``v + x_f r`` for a vertical (dorsal) one. At cruise speed ``U`` its angle of
    attack is ``alpha = (w - x_f q) / U`` and its lift ``1/2 rho S a U^2 alpha`` opposes the
    cross-flow (Prestero 2001, fin lift; Fossen 2011, Ch. 7), so with ``k = 1/2 rho S a U``

    * heave force ``Z = -k (w - x_f q)``: ``Z_w = -k``, ``Z_q = +k x_f``;
    * pitch moment ``M = (r_f x F)_y = -x_f Z``: ``M_w = +k x_f``, ``M_q = -k x_f^2``;
    * sway force ``Y = -k (v + x_f r)``: ``Y_v = -k``, ``Y_r = -k x_f``;
    * yaw moment ``N = (r_f x F)_z = +x_f Y``: ``N_v = -k x_f``, ``N_r = -k x_f^2``

    [SI, dimensional, SNAME signs], with the pectoral fins' ``S, a, x_f`` in heave-pitch and
    the dorsal fins' in sway-yaw. A fin aft of the origin (``x_f < 0``) gives ``M_w < 0`` and
    ``N_v > 0``, restoring against the Munk moments of :func:`munk_terms`. A pair of fins at
    ``y = +-b`` has no roll-induced cross-flow in sum; the fins' own lift-slope change with
    incidence, stall and the hull's interference are not modelled.
    """
    names = ("Z_w", "Z_q", "M_w", "M_q", "Y_v", "Y_r", "N_v", "N_r")
    if not vehicle.hull.fin_lift:
        return dict.fromkeys(names, 0.0)
    half_rho_u = 0.5 * vehicle.environment.water_density * vehicle.environment.cruise_speed
    pec, dor = vehicle.pectoral_fin, vehicle.dorsal_fin
    k_p = half_rho_u * pec.lift_area * pec.lift_slope
    k_d = half_rho_u * dor.lift_area * dor.lift_slope
    return {
        "Z_w": -k_p, "Z_q": k_p * pec.x_cp, "M_w": k_p * pec.x_cp, "M_q": -k_p * pec.x_cp**2,
        "Y_v": -k_d, "Y_r": -k_d * dor.x_cp, "N_v": -k_d * dor.x_cp, "N_r": -k_d * dor.x_cp**2,
    }


@guarded_builder("hull surge-roll", "[hull] and [environment]")
def hull_surge_roll(vehicle: Vehicle) -> ct.StateSpace:
    """Surge-roll hull dynamics as a ``StateSpace``.

    The paper's Eq. 12 writes ``M_p`` in the roll row; it is the roll damping ``K_p``
    (docs/errata.md#E6). The restoring moment ``W z_gb phi`` is not in the paper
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
