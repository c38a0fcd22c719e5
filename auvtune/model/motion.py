"""The nonlinear model's equations of motion, compiled (numba) for one state vector.

:func:`rhs` is the right-hand side of :mod:`auvtune.model.nonlinear`'s model (its module
docstring gives the equations and symbols): Coriolis-centripetal forces of the rigid body
and the added mass (Fossen 2011, Ch. 3 and 6), damping, restoring forces (Ch. 4), the
kinematics of the Euler angles (Ch. 2) and the caudal fin's closed inner loop. It takes the
arrays of :meth:`auvtune.model.nonlinear.NonlinearModel.arrays`, so that other compiled
kernels can call it without Python objects. :mod:`auvtune.model.motion_lanes` holds the
same right-hand side for a block of state vectors at once.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from auvtune.model.hull_flow import hull_flow_forces

__all__ = ["MUNK_ENTRIES", "rhs"]


@njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):  # pragma: no cover - compiled by numba
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _coriolis(mass, nu, out):  # pragma: no cover - compiled by numba
    """out = C(nu) nu in Kirchhoff's form for the symmetric inertia ``mass``."""
    p = np.zeros(6)
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += mass[i, j] * nu[j]
        p[i] = acc
    f0, f1, f2 = _cross(nu[3], nu[4], nu[5], p[0], p[1], p[2])
    m0, m1, m2 = _cross(nu[3], nu[4], nu[5], p[3], p[4], p[5])
    n0, n1, n2 = _cross(nu[0], nu[1], nu[2], p[0], p[1], p[2])
    out[0], out[1], out[2] = f0, f1, f2
    out[3], out[4], out[5] = m0 + n0, m1 + n1, m2 + n2


# the added-mass Coriolis entries of the Munk moments in pitch and yaw and their skew-symmetric
# partners (PythonVehicleSimulator's remus100 zeroes exactly these); scaled by munk_factor
MUNK_ENTRIES = np.array([[4, 0], [0, 4], [4, 2], [2, 4], [5, 0], [0, 5], [5, 1], [1, 5]])


@njit(cache=True)
def _added_mass_coriolis(mass, nu, munk, entries, out):  # pragma: no cover - numba
    """out = C_A(nu) nu with C_A = [[0, -S(a)], [-S(a), -S(b)]], a, b = M_A nu (Fossen 2011
    Ch. 6), its Munk entries scaled by ``munk``; C_A stays skew-symmetric for every ``munk``."""
    p = np.zeros(6)
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += mass[i, j] * nu[j]
        p[i] = acc
    c = np.zeros((6, 6))
    for block_row, block_col, o in ((0, 3, 0), (3, 0, 0), (3, 3, 3)):
        a0, a1, a2 = p[o], p[o + 1], p[o + 2]
        # -S(a) = [[0, a2, -a1], [-a2, 0, a0], [a1, -a0, 0]]
        c[block_row, block_col + 1] = a2
        c[block_row, block_col + 2] = -a1
        c[block_row + 1, block_col] = -a2
        c[block_row + 1, block_col + 2] = a0
        c[block_row + 2, block_col] = a1
        c[block_row + 2, block_col + 1] = -a0
    for k in range(entries.shape[0]):
        c[entries[k, 0], entries[k, 1]] *= munk
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += c[i, j] * nu[j]
        out[i] = acc


@njit(cache=True)
def rhs(x, inputs, current, external, minv, m_rb, m_a, munk, entries, d_lin, d_quad, r_g, r_b,
         weight, buoyancy, fin_a, fin_b, fin_c, limits, added, lift, strips,
         out):  # pragma: no cover - numba
    """Time derivative of one state vector ``x`` (19,) into ``out``; returns the fin's
    unclipped thrust demand [N].

    The added mass ``added`` (M_A) acts on the relative acceleration,
    ``M_A nu_r' = M_A nu' - M_A [-w x R^T v_c, 0]`` for a current constant in NED (Fossen
    2021, Sec. 10.3, the equations of motion in relative velocity); ``m_a``, its symmetric
    part, forms C_A. ``lift`` and ``strips`` add the hull's lift and strip cross-flow drag
    (:mod:`auvtune.model.hull_flow`) when either is non-empty."""
    phi, theta, psi = x[9], x[10], x[11]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    rot = np.empty((3, 3))  # body to NED, R_zyx (Fossen 2011 Ch. 2)
    rot[0, 0] = cp * ct
    rot[0, 1] = -sp * cf + cp * st * sf
    rot[0, 2] = sp * sf + cp * cf * st
    rot[1, 0] = sp * ct
    rot[1, 1] = cp * cf + sf * st * sp
    rot[1, 2] = -cp * sf + st * sp * cf
    rot[2, 0] = -st
    rot[2, 1] = ct * sf
    rot[2, 2] = ct * cf
    nu = x[:6]
    nu_r = nu.copy()
    flow = np.empty(3)  # the current in body axes, R^T v_c
    for i in range(3):
        flow[i] = rot[0, i] * current[0] + rot[1, i] * current[1] + rot[2, i] * current[2]
        nu_r[i] -= flow[i]
    fin = x[12:19]
    demand = 0.0
    moment = 0.0
    for j in range(7):
        demand += fin_c[0, j] * fin[j]
        moment += fin_c[1, j] * fin[j]
    thrust = min(max(demand, limits[0]), limits[1])
    moment = min(max(moment, limits[2]), limits[3])
    force = np.empty(6)
    for i in range(6):
        force[i] = external[i]
    force[0] += thrust
    force[1] += inputs[2]
    force[2] += inputs[4]
    force[3] += moment
    force[4] += inputs[5]
    force[5] += inputs[3]
    c_rb = np.empty(6)
    c_a = np.empty(6)
    _coriolis(m_rb, nu, c_rb)
    _added_mass_coriolis(m_a, nu_r, munk, entries, c_a)
    for i in range(6):
        acc = d_quad[i] * abs(nu_r[i]) * nu_r[i] - c_rb[i] - c_a[i]
        for j in range(6):
            acc += d_lin[i, j] * nu_r[j]
        force[i] += acc
    # restoring: weight W down at r_g, buoyancy B up at r_b, in body axes (Fossen 2011 Ch. 4)
    e0, e1, e2 = rot[2, 0], rot[2, 1], rot[2, 2]  # R^T [0, 0, 1]
    net = weight - buoyancy
    force[0] += net * e0
    force[1] += net * e1
    force[2] += net * e2
    g0, g1, g2 = _cross(r_g[0], r_g[1], r_g[2], weight * e0, weight * e1, weight * e2)
    b0, b1, b2 = _cross(r_b[0], r_b[1], r_b[2], -buoyancy * e0, -buoyancy * e1,
                        -buoyancy * e2)
    force[3] += g0 + b0
    force[4] += g1 + b1
    force[5] += g2 + b2
    # M_A nu_r' = M_A nu' + M_A [w x R^T v_c, 0]: the second part moves to the right-hand side
    w0, w1, w2 = _cross(nu[3], nu[4], nu[5], flow[0], flow[1], flow[2])
    for i in range(6):
        force[i] -= added[i, 0] * w0 + added[i, 1] * w1 + added[i, 2] * w2
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += minv[i, j] * force[j]
        out[i] = acc
    if strips.shape[0] > 0 or lift[0] != 0.0 or lift[1] != 0.0:
        # the hull's lift and strip drag, their rate added as rhs_lanes adds it
        hx, hy, hz, hm, hn = hull_flow_forces(nu_r[0], nu_r[1], nu_r[2], nu_r[4], nu_r[5],
                                              lift, strips)
        for i in range(6):
            out[i] += minv[i, 0] * hx + minv[i, 1] * hy + minv[i, 2] * hz + \
                minv[i, 4] * hm + minv[i, 5] * hn
    for i in range(3):  # position rate, R nu_1
        out[6 + i] = rot[i, 0] * nu[0] + rot[i, 1] * nu[1] + rot[i, 2] * nu[2]
    p, q, r = nu[3], nu[4], nu[5]  # Euler-angle rates, T(Theta) nu_2 (Fossen 2011 Ch. 2)
    out[9] = p + (sf * q + cf * r) * st / ct
    out[10] = cf * q - sf * r
    out[11] = (sf * q + cf * r) / ct
    for i in range(7):
        acc = fin_b[i, 0] * inputs[0] + fin_b[i, 1] * inputs[1]
        for j in range(7):
            acc += fin_a[i, j] * fin[j]
        out[12 + i] = acc
    return demand
