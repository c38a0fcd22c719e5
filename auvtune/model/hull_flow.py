"""The hull's own lift and its cross-flow drag by strips, options of the nonlinear model.

Both act on the velocity relative to the water and are off unless the vehicle file turns
them on (``hull.body_lift``, ``hull.cross_flow_strips``; docs/nonlinear-plant.md):

- **Body lift**: Fossen's ``forceLiftDrag`` (PythonVehicleSimulator, ``lib/gnc.py``; the
  lift model of Beard & McLain 2012, *Small Unmanned Aircraft*, Ch. 4) with no parasitic drag
  (the surge damping carries it): ``C_L = C_La alpha``, ``C_La = pi A / (1 + sqrt(1 +
  (A/2)^2))``, induced drag ``C_D = C_L^2 / (pi e A)``, aspect ratio ``A = D^2 / S`` with span
  D and planform S, forces ``1/2 rho U_r^2 S C`` turned from flow to body axes by alpha, at
  the body origin. The heave plane as Fossen's ``remus100`` (alpha = atan2(w_r, |u_r|)),
  the sway plane alike by the hull's axial symmetry (atan2(v_r, |u_r|)); with the flow from
  astern the body is mirrored (the axial component changes sign).
- **Cross-flow drag by strips** (Fossen's ``crossFlowDrag``, Prestero 2001 for both planes):
  the drag ``-1/2 rho c_dc D(x) |c| c`` of each section of the prolate spheroid, ``D(x) = D
  sqrt(1 - (2x/L)^2)``, in the local cross-flow ``c = v_r + x r`` (sway) and ``w_r - x q``
  (heave), summed over :data:`STRIPS` strips into Y, N and Z, M. Each strip's weight is its
  exact area ``int D(x) dx`` and its position the area's centroid, so a pure sway or heave
  gives the whole hull's ``-rho c_dc pi L D / 8 |v| v`` exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from auvtune.model.vehicle import Vehicle

__all__ = ["STRIPS", "body_lift_coefficients", "cross_flow_strips", "hull_flow_forces"]

STRIPS = 20  # sections along the hull, as Fossen's crossFlowDrag


def body_lift_coefficients(vehicle: Vehicle) -> np.ndarray:
    """``[1/2 rho S C_La, 1/2 rho S C_La^2 / (pi e A)]`` [kg/m]; zeros without
    ``hull.body_lift``. Lift ``k0 U_r^2 alpha``, induced drag ``k1 U_r^2 alpha^2`` [N]."""
    h = vehicle.hull
    if not h.body_lift or h.body_lift_area <= 0.0:
        return np.zeros(2)
    aspect = h.diameter**2 / h.body_lift_area
    slope = math.pi * aspect / (1.0 + math.sqrt(1.0 + (aspect / 2.0) ** 2))
    pressure_area = 0.5 * vehicle.environment.water_density * h.body_lift_area
    return np.array([pressure_area * slope,
                     pressure_area * slope**2 / (math.pi * h.body_lift_efficiency * aspect)])


def cross_flow_strips(vehicle: Vehicle) -> np.ndarray:
    """``(STRIPS, 2)``: each strip's centroid x [m] and ``1/2 rho c_dc int D(x) dx`` [kg/m^2];
    ``(0, 2)`` without ``hull.cross_flow_strips``."""
    h = vehicle.hull
    if not h.cross_flow_strips:
        return np.zeros((0, 2))
    half = h.length / 2
    t = np.linspace(-1.0, 1.0, STRIPS + 1)
    root = np.sqrt(np.clip(1.0 - t**2, 0.0, None))
    area = np.diff(0.5 * (t * root + np.arcsin(t)))  # int sqrt(1 - t^2) dt per strip
    first = np.diff(-(root**3) / 3.0)  # int t sqrt(1 - t^2) dt
    width = h.diameter * half * area  # int D(x) dx [m^2]
    centroid = half * first / area
    weight = 0.5 * vehicle.environment.water_density * h.cross_flow_drag_coefficient * width
    return np.column_stack([centroid, weight])


@njit(cache=True, error_model="numpy")
def hull_flow_forces(u, v, w, q, r, lift, strips):  # pragma: no cover - compiled by numba
    """Body lift and strip cross-flow drag ``(X, Y, Z, M, N)`` [N, N*m] at the relative
    velocity ``u, v, w`` [m/s] and rates ``q, r`` [rad/s]; ``lift`` and ``strips`` as
    :func:`body_lift_coefficients` and :func:`cross_flow_strips` give them."""
    fx, fy, fz, fm, fn = 0.0, 0.0, 0.0, 0.0, 0.0
    if lift[0] != 0.0 or lift[1] != 0.0:
        speed2 = u * u + v * v + w * w
        ahead = abs(u)
        sense = 1.0 if u >= 0.0 else -1.0
        for plane in range(2):
            c = w if plane == 0 else v
            h = math.sqrt(ahead * ahead + c * c)
            if h > 0.0:
                alpha = math.atan2(c, ahead)
                f_lift = lift[0] * speed2 * alpha
                f_drag = lift[1] * speed2 * alpha * alpha
                cosine, sine = ahead / h, c / h
                fx += sense * (-cosine * f_drag + sine * f_lift)
                side = -sine * f_drag - cosine * f_lift
                if plane == 0:
                    fz += side
                else:
                    fy += side
    for i in range(strips.shape[0]):
        x, a = strips[i, 0], strips[i, 1]
        c_y = v + x * r
        c_z = w - x * q
        d_y = -a * abs(c_y) * c_y
        d_z = -a * abs(c_z) * c_z
        fy += d_y
        fz += d_z
        fn += x * d_y
        fm -= x * d_z
    return fx, fy, fz, fm, fn
