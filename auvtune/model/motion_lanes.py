"""The nonlinear model's equations of motion for a block of state vectors at once (vector
lanes), the step of the batched nonlinear loop (:mod:`auvtune.sim.nonlinear_kernel`).

:func:`rhs_lanes` is :func:`auvtune.model.motion.rhs` for :data:`LANES` state vectors, written
out in scalars so that the compiler vectorises it across them; :func:`sin_cos` is the sine
and cosine it needs without a call.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from auvtune.model.hull_flow import hull_flow_forces
from auvtune.model.motion import _cross

__all__ = ["BUFFER_ROWS", "CURRENT", "DERIV", "EXTERNAL", "INPUTS", "LANES", "rhs_lanes",
           "sin_cos"]

# Cephes' sin.c (Moshier 1989, *Methods and Programs for Mathematical Functions*): pi/4 in
# three parts for the argument reduction, and the minimax coefficients on [0, pi/4]
_DP1, _DP2, _DP3 = 7.85398125648498535156e-1, 3.77489470793079817668e-8, 2.69515142907905952645e-15
_SIN = (1.58962301576546568060e-10, -2.50507477628578072866e-8, 2.75573136213857245213e-6,
        -1.98412698295895385996e-4, 8.33333333332211858878e-3, -1.66666666666666307295e-1)
_COS = (-1.13585365213876817300e-11, 2.08757008419747316778e-9, -2.75573141792967388112e-7,
        2.48015872888517045348e-5, -1.38888888888730564116e-3, 4.16666666666665929218e-2)


@njit(cache=True, error_model="numpy")
def sin_cos(angle):  # pragma: no cover - compiled by numba
    """Sine and cosine of ``angle`` [rad] without a call or a branch, so that a loop over
    lanes compiles to vector instructions (libm's are scalar calls): Cephes' algorithm,
    within 2 ulp of the exact values for |angle| < 1e8 (NaN for NaN and inf)."""
    x = abs(angle)
    octant = np.floor(x * 1.27323954473516268615)  # 4 / pi
    octant = octant + (octant - 2.0 * np.floor(0.5 * octant))  # up to the even one
    phase = octant - 8.0 * np.floor(0.125 * octant)  # 0, 2, 4 or 6
    z = ((x - octant * _DP1) - octant * _DP2) - octant * _DP3
    zz = z * z
    s = z + z * zz * (((((_SIN[0] * zz + _SIN[1]) * zz + _SIN[2]) * zz + _SIN[3]) * zz
                       + _SIN[4]) * zz + _SIN[5])
    c = 1.0 - 0.5 * zz + zz * zz * (((((_COS[0] * zz + _COS[1]) * zz + _COS[2]) * zz
                                      + _COS[3]) * zz + _COS[4]) * zz + _COS[5])
    upper = phase > 3.0  # octants 4-7: both change sign
    swap = (phase == 2.0) | (phase == 6.0)  # octants 2-3 and 6-7: sine and cosine swap
    sine = c if swap else s
    cosine = s if swap else c
    sine = -sine if upper != (angle < 0.0) else sine
    cosine = -cosine if upper != swap else cosine
    return sine, cosine


# rhs_lanes' buffer: rows of LANES lanes each, lane j of row i at b[i * LANES + j]
LANES = 16  # lanes of rhs_lanes (a compile-time constant: the offsets below are constants)
DERIV = 19  # rows 0-18 hold the state the right-hand side is evaluated at, 19-37 its rate,
INPUTS = 38  # 38-43 the inputs (INPUTS), 44-49 the external forces, 50 the current's north
EXTERNAL = 44  # component [m/s] (the only one the loops use), 51-56 the sines and cosines of
CURRENT = 50  # the Euler angles (scratch), 57-59 the relative velocity u_r, v_r, w_r (scratch)
TRIG = 51
RELATIVE = 57
BUFFER_ROWS = 60


@njit(cache=True, error_model="numpy")  # no zero-division test: it stops vectorisation
def rhs_lanes(b, minv, m_rb, m_a, munk, d_lin, d_quad, r_g, r_b, weight, buoyancy, fin_a,
              fin_b, fin_c, limits, added, lift, strips):  # pragma: no cover - compiled by numba
    """:func:`rhs` for :data:`LANES` state vectors at once, in the buffer ``b``.

    ``b`` is one flat array of :data:`BUFFER_ROWS` rows of :data:`LANES` values (lane
    ``j`` of row ``i`` at ``b[i * LANES + j]``): the states, their rates (written), the
    inputs, the external forces, the current and scratch, at the rows named above. One
    array and constant offsets let the compiler see that no row overlaps another, so the
    loops over the lanes compile to vector instructions. The equations, and the order of
    every sum, are :func:`auvtune.model.motion.rhs`'s, written out in scalars (the Munk
    entries of C_A are :data:`auvtune.model.motion.MUNK_ENTRIES`); the sines and cosines
    are :func:`sin_cos`'s (libm's are scalar calls), within 2 ulp of libm's. A lane's
    result does not depend on the other lanes. The hull's lift and strip drag, if on, are
    added after the vector loop (:func:`_add_hull_flow`).
    """
    for j in range(LANES):
        for k in range(3):
            sine, cosine = sin_cos(b[(9 + k) * LANES + j])
            b[(TRIG + 2 * k) * LANES + j] = cosine
            b[(TRIG + 2 * k + 1) * LANES + j] = sine
    low, high, low_m, high_m = limits[0], limits[1], limits[2], limits[3]
    net = weight - buoyancy
    d_lin00, d_lin01, d_lin02, d_lin03 = d_lin[0, 0], d_lin[0, 1], d_lin[0, 2], d_lin[0, 3]
    d_lin04, d_lin05, d_lin10, d_lin11 = d_lin[0, 4], d_lin[0, 5], d_lin[1, 0], d_lin[1, 1]
    d_lin12, d_lin13, d_lin14, d_lin15 = d_lin[1, 2], d_lin[1, 3], d_lin[1, 4], d_lin[1, 5]
    d_lin20, d_lin21, d_lin22, d_lin23 = d_lin[2, 0], d_lin[2, 1], d_lin[2, 2], d_lin[2, 3]
    d_lin24, d_lin25, d_lin30, d_lin31 = d_lin[2, 4], d_lin[2, 5], d_lin[3, 0], d_lin[3, 1]
    d_lin32, d_lin33, d_lin34, d_lin35 = d_lin[3, 2], d_lin[3, 3], d_lin[3, 4], d_lin[3, 5]
    d_lin40, d_lin41, d_lin42, d_lin43 = d_lin[4, 0], d_lin[4, 1], d_lin[4, 2], d_lin[4, 3]
    d_lin44, d_lin45, d_lin50, d_lin51 = d_lin[4, 4], d_lin[4, 5], d_lin[5, 0], d_lin[5, 1]
    d_lin52, d_lin53, d_lin54, d_lin55 = d_lin[5, 2], d_lin[5, 3], d_lin[5, 4], d_lin[5, 5]
    d_quad0, d_quad1, d_quad2, d_quad3 = d_quad[0], d_quad[1], d_quad[2], d_quad[3]
    d_quad4, d_quad5 = d_quad[4], d_quad[5]
    fin_a00, fin_a01, fin_a02, fin_a03 = fin_a[0, 0], fin_a[0, 1], fin_a[0, 2], fin_a[0, 3]
    fin_a04, fin_a05, fin_a06, fin_a10 = fin_a[0, 4], fin_a[0, 5], fin_a[0, 6], fin_a[1, 0]
    fin_a11, fin_a12, fin_a13, fin_a14 = fin_a[1, 1], fin_a[1, 2], fin_a[1, 3], fin_a[1, 4]
    fin_a15, fin_a16, fin_a20, fin_a21 = fin_a[1, 5], fin_a[1, 6], fin_a[2, 0], fin_a[2, 1]
    fin_a22, fin_a23, fin_a24, fin_a25 = fin_a[2, 2], fin_a[2, 3], fin_a[2, 4], fin_a[2, 5]
    fin_a26, fin_a30, fin_a31, fin_a32 = fin_a[2, 6], fin_a[3, 0], fin_a[3, 1], fin_a[3, 2]
    fin_a33, fin_a34, fin_a35, fin_a36 = fin_a[3, 3], fin_a[3, 4], fin_a[3, 5], fin_a[3, 6]
    fin_a40, fin_a41, fin_a42, fin_a43 = fin_a[4, 0], fin_a[4, 1], fin_a[4, 2], fin_a[4, 3]
    fin_a44, fin_a45, fin_a46, fin_a50 = fin_a[4, 4], fin_a[4, 5], fin_a[4, 6], fin_a[5, 0]
    fin_a51, fin_a52, fin_a53, fin_a54 = fin_a[5, 1], fin_a[5, 2], fin_a[5, 3], fin_a[5, 4]
    fin_a55, fin_a56, fin_a60, fin_a61 = fin_a[5, 5], fin_a[5, 6], fin_a[6, 0], fin_a[6, 1]
    fin_a62, fin_a63, fin_a64, fin_a65 = fin_a[6, 2], fin_a[6, 3], fin_a[6, 4], fin_a[6, 5]
    fin_a66 = fin_a[6, 6]
    fin_b00, fin_b01, fin_b10, fin_b11 = fin_b[0, 0], fin_b[0, 1], fin_b[1, 0], fin_b[1, 1]
    fin_b20, fin_b21, fin_b30, fin_b31 = fin_b[2, 0], fin_b[2, 1], fin_b[3, 0], fin_b[3, 1]
    fin_b40, fin_b41, fin_b50, fin_b51 = fin_b[4, 0], fin_b[4, 1], fin_b[5, 0], fin_b[5, 1]
    fin_b60, fin_b61 = fin_b[6, 0], fin_b[6, 1]
    fin_c00, fin_c01, fin_c02, fin_c03 = fin_c[0, 0], fin_c[0, 1], fin_c[0, 2], fin_c[0, 3]
    fin_c04, fin_c05, fin_c06, fin_c10 = fin_c[0, 4], fin_c[0, 5], fin_c[0, 6], fin_c[1, 0]
    fin_c11, fin_c12, fin_c13, fin_c14 = fin_c[1, 1], fin_c[1, 2], fin_c[1, 3], fin_c[1, 4]
    fin_c15, fin_c16 = fin_c[1, 5], fin_c[1, 6]
    m_a00, m_a01, m_a02, m_a03 = m_a[0, 0], m_a[0, 1], m_a[0, 2], m_a[0, 3]
    m_a04, m_a05, m_a10, m_a11 = m_a[0, 4], m_a[0, 5], m_a[1, 0], m_a[1, 1]
    m_a12, m_a13, m_a14, m_a15 = m_a[1, 2], m_a[1, 3], m_a[1, 4], m_a[1, 5]
    m_a20, m_a21, m_a22, m_a23 = m_a[2, 0], m_a[2, 1], m_a[2, 2], m_a[2, 3]
    m_a24, m_a25, m_a30, m_a31 = m_a[2, 4], m_a[2, 5], m_a[3, 0], m_a[3, 1]
    m_a32, m_a33, m_a34, m_a35 = m_a[3, 2], m_a[3, 3], m_a[3, 4], m_a[3, 5]
    m_a40, m_a41, m_a42, m_a43 = m_a[4, 0], m_a[4, 1], m_a[4, 2], m_a[4, 3]
    m_a44, m_a45, m_a50, m_a51 = m_a[4, 4], m_a[4, 5], m_a[5, 0], m_a[5, 1]
    m_a52, m_a53, m_a54, m_a55 = m_a[5, 2], m_a[5, 3], m_a[5, 4], m_a[5, 5]
    m_rb00, m_rb01, m_rb02, m_rb03 = m_rb[0, 0], m_rb[0, 1], m_rb[0, 2], m_rb[0, 3]
    m_rb04, m_rb05, m_rb10, m_rb11 = m_rb[0, 4], m_rb[0, 5], m_rb[1, 0], m_rb[1, 1]
    m_rb12, m_rb13, m_rb14, m_rb15 = m_rb[1, 2], m_rb[1, 3], m_rb[1, 4], m_rb[1, 5]
    m_rb20, m_rb21, m_rb22, m_rb23 = m_rb[2, 0], m_rb[2, 1], m_rb[2, 2], m_rb[2, 3]
    m_rb24, m_rb25, m_rb30, m_rb31 = m_rb[2, 4], m_rb[2, 5], m_rb[3, 0], m_rb[3, 1]
    m_rb32, m_rb33, m_rb34, m_rb35 = m_rb[3, 2], m_rb[3, 3], m_rb[3, 4], m_rb[3, 5]
    m_rb40, m_rb41, m_rb42, m_rb43 = m_rb[4, 0], m_rb[4, 1], m_rb[4, 2], m_rb[4, 3]
    m_rb44, m_rb45, m_rb50, m_rb51 = m_rb[4, 4], m_rb[4, 5], m_rb[5, 0], m_rb[5, 1]
    m_rb52, m_rb53, m_rb54, m_rb55 = m_rb[5, 2], m_rb[5, 3], m_rb[5, 4], m_rb[5, 5]
    minv00, minv01, minv02, minv03 = minv[0, 0], minv[0, 1], minv[0, 2], minv[0, 3]
    minv04, minv05, minv10, minv11 = minv[0, 4], minv[0, 5], minv[1, 0], minv[1, 1]
    minv12, minv13, minv14, minv15 = minv[1, 2], minv[1, 3], minv[1, 4], minv[1, 5]
    minv20, minv21, minv22, minv23 = minv[2, 0], minv[2, 1], minv[2, 2], minv[2, 3]
    minv24, minv25, minv30, minv31 = minv[2, 4], minv[2, 5], minv[3, 0], minv[3, 1]
    minv32, minv33, minv34, minv35 = minv[3, 2], minv[3, 3], minv[3, 4], minv[3, 5]
    minv40, minv41, minv42, minv43 = minv[4, 0], minv[4, 1], minv[4, 2], minv[4, 3]
    minv44, minv45, minv50, minv51 = minv[4, 4], minv[4, 5], minv[5, 0], minv[5, 1]
    minv52, minv53, minv54, minv55 = minv[5, 2], minv[5, 3], minv[5, 4], minv[5, 5]
    r_b0, r_b1, r_b2 = r_b[0], r_b[1], r_b[2]
    r_g0, r_g1, r_g2 = r_g[0], r_g[1], r_g[2]
    added00, added01, added02 = added[0, 0], added[0, 1], added[0, 2]
    added10, added11, added12 = added[1, 0], added[1, 1], added[1, 2]
    added20, added21, added22 = added[2, 0], added[2, 1], added[2, 2]
    added30, added31, added32 = added[3, 0], added[3, 1], added[3, 2]
    added40, added41, added42 = added[4, 0], added[4, 1], added[4, 2]
    added50, added51, added52 = added[5, 0], added[5, 1], added[5, 2]
    for j in range(LANES):
        cf, sf = b[TRIG * LANES + j], b[(TRIG + 1) * LANES + j]
        ct, st = b[(TRIG + 2) * LANES + j], b[(TRIG + 3) * LANES + j]
        cp, sp = b[(TRIG + 4) * LANES + j], b[(TRIG + 5) * LANES + j]
        # R_zyx, body to NED (Fossen 2011 Ch. 2)
        t00 = cp * ct
        t01 = -sp * cf + cp * st * sf
        t02 = sp * sf + cp * cf * st
        t10 = sp * ct
        t11 = cp * cf + sf * st * sp
        t12 = -cp * sf + st * sp * cf
        t20 = -st
        t21 = ct * sf
        t22 = ct * cf
        n0, n1, n2 = b[j], b[LANES + j], b[2 * LANES + j]
        n3, n4, n5 = b[3 * LANES + j], b[4 * LANES + j], b[5 * LANES + j]
        z0, z1, z2 = b[12 * LANES + j], b[13 * LANES + j], b[14 * LANES + j]
        z3, z4, z5 = b[15 * LANES + j], b[16 * LANES + j], b[17 * LANES + j]
        z6 = b[18 * LANES + j]
        c_n = b[CURRENT * LANES + j]  # nu_r = nu - R^T v_c, v_c = [c_n, 0, 0]
        v0 = t00 * c_n + t10 * 0.0 + t20 * 0.0  # R^T v_c
        v1 = t01 * c_n + t11 * 0.0 + t21 * 0.0
        v2 = t02 * c_n + t12 * 0.0 + t22 * 0.0
        r0 = n0 - v0
        r1 = n1 - v1
        r2 = n2 - v2
        r3, r4, r5 = n3, n4, n5
        b[RELATIVE * LANES + j] = r0
        b[(RELATIVE + 1) * LANES + j] = r1
        b[(RELATIVE + 2) * LANES + j] = r2
        demand = fin_c00 * z0 + fin_c01 * z1 + fin_c02 * z2 + fin_c03 * z3 + \
            fin_c04 * z4 + fin_c05 * z5 + fin_c06 * z6
        moment = fin_c10 * z0 + fin_c11 * z1 + fin_c12 * z2 + fin_c13 * z3 + \
            fin_c14 * z4 + fin_c15 * z5 + fin_c16 * z6
        f0 = b[(EXTERNAL + 0) * LANES + j] + min(max(demand, low), high)
        f1 = b[(EXTERNAL + 1) * LANES + j] + b[(INPUTS + 2) * LANES + j]
        f2 = b[(EXTERNAL + 2) * LANES + j] + b[(INPUTS + 4) * LANES + j]
        f3 = b[(EXTERNAL + 3) * LANES + j] + min(max(moment, low_m), high_m)
        f4 = b[(EXTERNAL + 4) * LANES + j] + b[(INPUTS + 5) * LANES + j]
        f5 = b[(EXTERNAL + 5) * LANES + j] + b[(INPUTS + 3) * LANES + j]
        # Coriolis-centripetal forces: C_RB(nu) nu in Kirchhoff's form (p = M_RB nu)
        p0 = m_rb00 * n0 + m_rb01 * n1 + m_rb02 * n2 + m_rb03 * n3 + \
            m_rb04 * n4 + m_rb05 * n5
        p1 = m_rb10 * n0 + m_rb11 * n1 + m_rb12 * n2 + m_rb13 * n3 + \
            m_rb14 * n4 + m_rb15 * n5
        p2 = m_rb20 * n0 + m_rb21 * n1 + m_rb22 * n2 + m_rb23 * n3 + \
            m_rb24 * n4 + m_rb25 * n5
        p3 = m_rb30 * n0 + m_rb31 * n1 + m_rb32 * n2 + m_rb33 * n3 + \
            m_rb34 * n4 + m_rb35 * n5
        p4 = m_rb40 * n0 + m_rb41 * n1 + m_rb42 * n2 + m_rb43 * n3 + \
            m_rb44 * n4 + m_rb45 * n5
        p5 = m_rb50 * n0 + m_rb51 * n1 + m_rb52 * n2 + m_rb53 * n3 + \
            m_rb54 * n4 + m_rb55 * n5
        c0, c1, c2 = _cross(n3, n4, n5, p0, p1, p2)
        m0, m1, m2 = _cross(n3, n4, n5, p3, p4, p5)
        g0, g1, g2 = _cross(n0, n1, n2, p0, p1, p2)
        c3, c4, c5 = m0 + g0, m1 + g1, m2 + g2
        # C_A(nu_r) nu_r from a, b = M_A nu_r, its Munk entries (MUNK_ENTRIES) scaled
        a0 = m_a00 * r0 + m_a01 * r1 + m_a02 * r2 + m_a03 * r3 + m_a04 * r4 + \
            m_a05 * r5
        a1 = m_a10 * r0 + m_a11 * r1 + m_a12 * r2 + m_a13 * r3 + m_a14 * r4 + \
            m_a15 * r5
        a2 = m_a20 * r0 + m_a21 * r1 + m_a22 * r2 + m_a23 * r3 + m_a24 * r4 + \
            m_a25 * r5
        b0 = m_a30 * r0 + m_a31 * r1 + m_a32 * r2 + m_a33 * r3 + m_a34 * r4 + \
            m_a35 * r5
        b1 = m_a40 * r0 + m_a41 * r1 + m_a42 * r2 + m_a43 * r3 + m_a44 * r4 + \
            m_a45 * r5
        b2 = m_a50 * r0 + m_a51 * r1 + m_a52 * r2 + m_a53 * r3 + m_a54 * r4 + \
            m_a55 * r5
        d0 = (a2 * munk) * r4 + (-a1 * munk) * r5
        d1 = -a2 * r3 + (a0 * munk) * r5
        d2 = a1 * r3 + (-a0 * munk) * r4
        d3 = a2 * r1 + -a1 * r2 + b2 * r4 + -b1 * r5
        d4 = (-a2 * munk) * r0 + (a0 * munk) * r2 + -b2 * r3 + b0 * r5
        d5 = (a1 * munk) * r0 + (-a0 * munk) * r1 + b1 * r3 + -b0 * r4
        # damping, linear and quadratic, on nu_r
        f0 = f0 + (d_quad0 * abs(r0) * r0 - c0 - d0 + d_lin00 * r0 + d_lin01 * r1 + \
            d_lin02 * r2 + d_lin03 * r3 + d_lin04 * r4 + d_lin05 * r5)
        f1 = f1 + (d_quad1 * abs(r1) * r1 - c1 - d1 + d_lin10 * r0 + d_lin11 * r1 + \
            d_lin12 * r2 + d_lin13 * r3 + d_lin14 * r4 + d_lin15 * r5)
        f2 = f2 + (d_quad2 * abs(r2) * r2 - c2 - d2 + d_lin20 * r0 + d_lin21 * r1 + \
            d_lin22 * r2 + d_lin23 * r3 + d_lin24 * r4 + d_lin25 * r5)
        f3 = f3 + (d_quad3 * abs(r3) * r3 - c3 - d3 + d_lin30 * r0 + d_lin31 * r1 + \
            d_lin32 * r2 + d_lin33 * r3 + d_lin34 * r4 + d_lin35 * r5)
        f4 = f4 + (d_quad4 * abs(r4) * r4 - c4 - d4 + d_lin40 * r0 + d_lin41 * r1 + \
            d_lin42 * r2 + d_lin43 * r3 + d_lin44 * r4 + d_lin45 * r5)
        f5 = f5 + (d_quad5 * abs(r5) * r5 - c5 - d5 + d_lin50 * r0 + d_lin51 * r1 + \
            d_lin52 * r2 + d_lin53 * r3 + d_lin54 * r4 + d_lin55 * r5)
        # restoring: weight W at r_g, buoyancy B at r_b (Fossen 2011 Ch. 4)
        f0 = f0 + net * t20
        f1 = f1 + net * t21
        f2 = f2 + net * t22
        g0, g1, g2 = _cross(r_g0, r_g1, r_g2, weight * t20, weight * t21, weight * t22)
        h0, h1, h2 = _cross(r_b0, r_b1, r_b2, -buoyancy * t20, -buoyancy * t21,
                            -buoyancy * t22)
        f3 = f3 + (g0 + h0)
        f4 = f4 + (g1 + h1)
        f5 = f5 + (g2 + h2)
        # the added mass on the relative acceleration: -M_A [w x R^T v_c, 0]
        w0, w1, w2 = _cross(n3, n4, n5, v0, v1, v2)
        f0 = f0 - (added00 * w0 + added01 * w1 + added02 * w2)
        f1 = f1 - (added10 * w0 + added11 * w1 + added12 * w2)
        f2 = f2 - (added20 * w0 + added21 * w1 + added22 * w2)
        f3 = f3 - (added30 * w0 + added31 * w1 + added32 * w2)
        f4 = f4 - (added40 * w0 + added41 * w1 + added42 * w2)
        f5 = f5 - (added50 * w0 + added51 * w1 + added52 * w2)
        b[(DERIV + 0) * LANES + j] = minv00 * f0 + minv01 * f1 + minv02 * f2 + minv03 * f3 + \
            minv04 * f4 + minv05 * f5
        b[(DERIV + 1) * LANES + j] = minv10 * f0 + minv11 * f1 + minv12 * f2 + minv13 * f3 + \
            minv14 * f4 + minv15 * f5
        b[(DERIV + 2) * LANES + j] = minv20 * f0 + minv21 * f1 + minv22 * f2 + minv23 * f3 + \
            minv24 * f4 + minv25 * f5
        b[(DERIV + 3) * LANES + j] = minv30 * f0 + minv31 * f1 + minv32 * f2 + minv33 * f3 + \
            minv34 * f4 + minv35 * f5
        b[(DERIV + 4) * LANES + j] = minv40 * f0 + minv41 * f1 + minv42 * f2 + minv43 * f3 + \
            minv44 * f4 + minv45 * f5
        b[(DERIV + 5) * LANES + j] = minv50 * f0 + minv51 * f1 + minv52 * f2 + minv53 * f3 + \
            minv54 * f4 + minv55 * f5
        b[(DERIV + 6) * LANES + j] = t00 * n0 + t01 * n1 + t02 * n2  # position rate, R nu_1
        b[(DERIV + 7) * LANES + j] = t10 * n0 + t11 * n1 + t12 * n2
        b[(DERIV + 8) * LANES + j] = t20 * n0 + t21 * n1 + t22 * n2
        # Euler-angle rates, T(Theta) nu_2 (Fossen 2011 Ch. 2)
        b[(DERIV + 9) * LANES + j] = n3 + (sf * n4 + cf * n5) * st / ct
        b[(DERIV + 10) * LANES + j] = cf * n4 - sf * n5
        b[(DERIV + 11) * LANES + j] = (sf * n4 + cf * n5) / ct
        # the caudal fin's closed inner loop
        u0, u1 = b[INPUTS * LANES + j], b[(INPUTS + 1) * LANES + j]
        b[(DERIV + 12) * LANES + j] = fin_b00 * u0 + fin_b01 * u1 + fin_a00 * z0 + fin_a01 * z1 + \
            fin_a02 * z2 + fin_a03 * z3 + fin_a04 * z4 + fin_a05 * z5 + \
            fin_a06 * z6
        b[(DERIV + 13) * LANES + j] = fin_b10 * u0 + fin_b11 * u1 + fin_a10 * z0 + fin_a11 * z1 + \
            fin_a12 * z2 + fin_a13 * z3 + fin_a14 * z4 + fin_a15 * z5 + \
            fin_a16 * z6
        b[(DERIV + 14) * LANES + j] = fin_b20 * u0 + fin_b21 * u1 + fin_a20 * z0 + fin_a21 * z1 + \
            fin_a22 * z2 + fin_a23 * z3 + fin_a24 * z4 + fin_a25 * z5 + \
            fin_a26 * z6
        b[(DERIV + 15) * LANES + j] = fin_b30 * u0 + fin_b31 * u1 + fin_a30 * z0 + fin_a31 * z1 + \
            fin_a32 * z2 + fin_a33 * z3 + fin_a34 * z4 + fin_a35 * z5 + \
            fin_a36 * z6
        b[(DERIV + 16) * LANES + j] = fin_b40 * u0 + fin_b41 * u1 + fin_a40 * z0 + fin_a41 * z1 + \
            fin_a42 * z2 + fin_a43 * z3 + fin_a44 * z4 + fin_a45 * z5 + \
            fin_a46 * z6
        b[(DERIV + 17) * LANES + j] = fin_b50 * u0 + fin_b51 * u1 + fin_a50 * z0 + fin_a51 * z1 + \
            fin_a52 * z2 + fin_a53 * z3 + fin_a54 * z4 + fin_a55 * z5 + \
            fin_a56 * z6
        b[(DERIV + 18) * LANES + j] = fin_b60 * u0 + fin_b61 * u1 + fin_a60 * z0 + fin_a61 * z1 + \
            fin_a62 * z2 + fin_a63 * z3 + fin_a64 * z4 + fin_a65 * z5 + \
            fin_a66 * z6
    if strips.shape[0] > 0 or lift[0] != 0.0 or lift[1] != 0.0:
        _add_hull_flow(b, minv, lift, strips)


@njit(cache=True, error_model="numpy")
def _add_hull_flow(b, minv, lift, strips):  # pragma: no cover - compiled by numba
    """Add M^-1 of the hull's lift and strip drag (:mod:`auvtune.model.hull_flow`) to the
    rates, lane by lane (scalar calls: outside the vector loop of :func:`rhs_lanes`), in the
    order of :func:`auvtune.model.motion.rhs`."""
    for j in range(LANES):
        hx, hy, hz, hm, hn = hull_flow_forces(
            b[RELATIVE * LANES + j], b[(RELATIVE + 1) * LANES + j],
            b[(RELATIVE + 2) * LANES + j], b[4 * LANES + j], b[5 * LANES + j], lift, strips)
        for i in range(6):
            b[(DERIV + i) * LANES + j] += minv[i, 0] * hx + minv[i, 1] * hy + \
                minv[i, 2] * hz + minv[i, 4] * hm + minv[i, 5] * hn
